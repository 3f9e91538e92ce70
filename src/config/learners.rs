//! Whether a learner takes a settings key (each family's file lists its learners' keys beside
//! how they apply, `keys_of`; mfea-dql's are here), and the settings of the learners made of
//! several families' keys (dql-transfer, multitask-dql, mfea-dql: DQN's and DDPG's keys each
//! to the learner they fit). This is the one authority on whether a key of an experiment's own table
//! applies to the algorithm it runs, and on who takes a key it refuses: every refusal of a key
//! for not applying is made here, worded from the same table, so no error message lists
//! algorithm names by hand and none can disagree with what is accepted.
//!
//! `[defaults]` is not checked here: it may hold the keys of several algorithms, each reaching
//! the experiments it fits. Keys every experiment has (its network and its evaluation) are
//! always taken. Not here: the values' checks (see `locator` and each family's file).

use super::evolution::{self, EVOLUTION};
use super::gradient::{self, DDPG, DQN, PHASES, TRAINING};
use super::locator::Locator;
use super::table::SettingsTable;
use super::{AlgorithmSettings, Draft, Family};
use crate::Result;
use crate::env::TaskSpec;
use crate::learn::{
    DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, MultitaskSettings, TransferSettings,
};
use crate::mfea::{Algorithm, HYBRID_NAME, HybridSettings};

/// The keys every experiment has, whatever its algorithm: its network and its evaluation.
const EVERY_EXPERIMENT: &[&str] =
    &["algorithm", "hidden", "activation", "episodes", "max_steps", "test_episodes", "runs"];
const HYBRID: &[&str] = &[
    "updates_per_generation",
    "memory_per_generation",
    "migration_period",
    "refine",
    "refine_steps",
    "refinement",
];
/// What a learner that acts and keeps its own schedule has, and mfea-dql's learners do not.
const ACTING: &[&str] = &[
    "steps",
    "warmup",
    "train_interval",
    "gradient_steps",
    "eval_every",
    "exploration",
    "boltzmann_tau",
    "q_clip",
    "epsilon",
    "epsilon_steps",
    "actor_warmup",
    "ou_theta",
    "ou_sigma",
    "ou_dt",
];

/// Why a learner refuses a key its kind would take.
#[derive(Debug, Clone, Copy)]
enum Refusal {
    /// mfea-dql's learners learn from the population's episodes.
    NeverActs,
    /// mfea-dql trains every task's learner at once.
    AllTasksAtOnce,
    /// dql-transfer's budget is its phases'.
    PhaseBudgets,
}

/// A learner as the `algorithm` key chooses it.
#[derive(Debug, Clone, Copy)]
enum Learner<'a> {
    Evolution(&'a Algorithm),
    Hybrid,
    Gradient(&'a GradientAlgorithm),
}

impl Learner<'_> {
    fn name(&self) -> &'static str {
        match self {
            Learner::Evolution(algorithm) => algorithm.name(),
            Learner::Hybrid => HYBRID_NAME,
            Learner::Gradient(algorithm) => algorithm.name(),
        }
    }

    /// Whether an experiment running it may set `key` in its own table (beyond the keys every
    /// experiment has): the groups its family's file gives it, and mfea-dql's.
    fn takes(&self, key: &str) -> bool {
        let groups: &[&[&str]] = match self {
            Learner::Evolution(algorithm) => evolution::keys_of(algorithm),
            Learner::Hybrid => &[EVOLUTION, HYBRID, &["shared_trunk"], TRAINING, DQN, DDPG],
            Learner::Gradient(algorithm) => gradient::keys_of(algorithm),
        };
        groups.iter().any(|group| group.contains(&key)) && self.refusal(key).is_none()
    }

    /// Why it refuses a key that a learner of its kind would take: said instead of who takes
    /// the key, as the likelier mistake.
    fn refusal(&self, key: &str) -> Option<Refusal> {
        match self {
            Learner::Hybrid if ACTING.contains(&key) => Some(Refusal::NeverActs),
            Learner::Hybrid if PHASES.contains(&key) => Some(Refusal::AllTasksAtOnce),
            Learner::Gradient(GradientAlgorithm::Transfer(_)) if key == "steps" => {
                Some(Refusal::PhaseBudgets)
            }
            Learner::Evolution(_) | Learner::Hybrid | Learner::Gradient(_) => None,
        }
    }

    /// Every learner, in the order of [`AlgorithmSettings::names`].
    fn every(visit: &mut dyn FnMut(Learner<'_>)) {
        for name in AlgorithmSettings::names() {
            match (Algorithm::parse(name), GradientAlgorithm::parse(name)) {
                (Some(algorithm), _) => visit(Learner::Evolution(&algorithm)),
                (None, Some(algorithm)) => visit(Learner::Gradient(&algorithm)),
                (None, None) => visit(Learner::Hybrid),
            }
        }
    }
}

/// Who takes `key`: `algorithm X` or `algorithms X, Y and Z`.
fn takers(key: &str) -> String {
    let mut names = Vec::new();
    Learner::every(&mut |learner| {
        if learner.takes(key) {
            names.push(learner.name());
        }
    });
    match names.as_slice() {
        [] => "no algorithm".to_string(),
        [one] => format!("algorithm {one}"),
        [rest @ .., last] => format!("algorithms {} and {last}", rest.join(", ")),
    }
}

/// Refuses the first key of an experiment's own table (in file order) that the algorithm of
/// `draft` does not take, naming who takes it or why this one does not.
pub(super) fn check_own_keys(
    draft: &Draft,
    present: &[(&'static str, usize)],
    experiment: &str,
    at: &Locator,
) -> Result<()> {
    let learner = match &draft.family {
        Family::Evolution => Learner::Evolution(&draft.mfea.algorithm),
        Family::Hybrid(_) => Learner::Hybrid,
        Family::Gradient(gradient) => Learner::Gradient(&gradient.algorithm),
    };
    let Some(&(key, offset)) =
        present.iter().find(|(key, _)| !EVERY_EXPERIMENT.contains(key) && !learner.takes(key))
    else {
        return Ok(());
    };
    let algorithm = learner.name();
    let why = match learner.refusal(key) {
        None => {
            let message = format!(
                "`{key}` applies to {} only; experiment `{experiment}` runs {algorithm}",
                takers(key)
            );
            return Err(at.error(offset, message));
        }
        Some(Refusal::NeverActs) => {
            "its learners never act, they learn from the population's evaluation episodes between generations"
                .into()
        }
        Some(Refusal::AllTasksAtOnce) => format!(
            "it is a key of {}, whose phases train one task after another; here every task's learner learns at once beside the evolution (the knowledge between tasks moves through the population)",
            takers(key)
        ),
        Some(Refusal::PhaseBudgets) => {
            "set `source_steps` and `target_steps`, the budgets of its phases".into()
        }
    };
    let message =
        format!("`{key}` does not apply to algorithm {algorithm} (experiment `{experiment}`): {why}");
    Err(at.error(offset, message))
}

/// `dql-transfer`'s settings from `[defaults]` then the experiment's table: the keys of DQN
/// and of DDPG go to the learner they fit (both take the shared ones), then its own keys;
/// `steps` is refused (each phase has its budget). `transfer_layers` defaults to the
/// `shared_layers` in force.
pub(super) fn transfer_settings(
    at: &Locator,
    defaults: Option<&SettingsTable>,
    e: &SettingsTable,
    tasks: &[TaskSpec],
    name: &str,
    shared_layers: usize,
    layers: usize,
) -> Result<GradientSettings> {
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut t = TransferSettings {
        layers: shared_layers.min(layers),
        dqn: dqn_settings,
        ddpg: ddpg_settings,
        ddpg_memory: ddpg.training.memory,
        ..TransferSettings::default()
    };
    if let Some(d) = defaults {
        d.gradient.apply_transfer(&mut t, d.evolution.freeze.as_ref(), layers, at)?;
    }
    e.gradient.apply_transfer(&mut t, e.evolution.freeze.as_ref(), layers, at)?;
    if let Some(v) = e.evolution.source.as_ref().or(defaults.and_then(|d| d.evolution.source.as_ref())) {
        t.source = at.source_task(v, tasks, name)?;
    }
    Ok(GradientSettings { training: dqn.training, algorithm: GradientAlgorithm::Transfer(Box::new(t)) })
}

/// A DQN and a DDPG learner, each with the keys of `[defaults]` then of the experiment's table
/// that fit it (both take the shared ones): the two learners of an experiment that trains tasks
/// of both action spaces. Returns both settings whole and their own parts.
pub(super) fn both_learners(
    at: &Locator,
    defaults: Option<&SettingsTable>,
    e: &SettingsTable,
) -> Result<(GradientSettings, GradientSettings, DqnSettings, DdpgSettings)> {
    let learner = |algorithm: GradientAlgorithm| -> Result<GradientSettings> {
        let mut g = GradientSettings::new(algorithm);
        if let Some(d) = defaults {
            d.gradient.apply(&mut g, at, false)?;
        }
        e.gradient.apply(&mut g, at, false)?;
        Ok(g)
    };
    let (dqn, ddpg) = (
        learner(GradientAlgorithm::Dqn(DqnSettings::default()))?,
        learner(GradientAlgorithm::Ddpg(DdpgSettings::default()))?,
    );
    let (GradientAlgorithm::Dqn(dqn_settings), GradientAlgorithm::Ddpg(ddpg_settings)) =
        (dqn.algorithm.clone(), ddpg.algorithm.clone())
    else {
        unreachable!("applying keys keeps a learner's kind")
    };
    Ok((dqn, ddpg, dqn_settings, ddpg_settings))
}

/// multitask-dql's settings from `[defaults]` then the experiment's table: as dql-transfer's
/// learners (the keys of DQN and DDPG to the learner they fit), `steps` per task, and
/// `shared_trunk`.
pub(super) fn multitask_settings(
    at: &Locator,
    defaults: Option<&SettingsTable>,
    e: &SettingsTable,
) -> Result<GradientSettings> {
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut m = MultitaskSettings {
        dqn: dqn_settings,
        ddpg: ddpg_settings,
        ddpg_memory: ddpg.training.memory,
        ..Default::default()
    };
    if let Some(v) = e.hybrid.shared_trunk.as_ref().or(defaults.and_then(|d| d.hybrid.shared_trunk.as_ref()))
    {
        m.shared_trunk = *v.get_ref();
    }
    Ok(GradientSettings { training: dqn.training, algorithm: GradientAlgorithm::Multitask(Box::new(m)) })
}

/// mfea-dql's settings from `[defaults]` then the experiment's table: the keys of DQN and of
/// DDPG go to the learner they fit (both take the shared ones), then its own keys. (The keys of
/// the learners' own acting and schedule, which they never use, are refused by `learners`.)
pub(super) fn hybrid_settings(
    at: &Locator,
    defaults: Option<&SettingsTable>,
    e: &SettingsTable,
) -> Result<HybridSettings> {
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut h = HybridSettings { dqn: dqn_settings, ddpg: ddpg_settings, ..HybridSettings::default() };
    // The learners' defaults differ from the hybrid's: take only what a table sets.
    let set = |key: fn(&SettingsTable) -> bool| key(e) || defaults.is_some_and(key);
    if set(|t| t.gradient.memory.is_some()) {
        (h.memory, h.ddpg_memory) = (dqn.training.memory, ddpg.training.memory);
    }
    if set(|t| t.gradient.log_every.is_some()) {
        h.log_every = dqn.training.log_every;
    }
    (h.batch, h.truncation_is_terminal) = (dqn.training.batch, dqn.training.truncation_is_terminal);
    if let Some(d) = defaults {
        d.hybrid.apply(&mut h, at)?;
    }
    e.hybrid.apply(&mut h, at)?;
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::super::evolution::{AMFEA, SEQUENTIAL};
    use super::*;

    #[test]
    fn every_settings_key_is_taken_by_some_learner_and_every_listed_key_exists() {
        let keys = super::super::table::settings_keys();
        let mut taken = Vec::new();
        Learner::every(&mut |learner| {
            taken.extend(keys.iter().copied().filter(|key| learner.takes(key)));
        });
        for key in &keys {
            assert!(EVERY_EXPERIMENT.contains(key) || taken.contains(key), "no learner takes `{key}`");
        }
        for group in [EVOLUTION, AMFEA, SEQUENTIAL, TRAINING, DQN, DDPG, PHASES, HYBRID, ACTING] {
            for key in group {
                assert!(keys.contains(key), "`{key}` is listed but no settings table has it");
            }
        }
    }

    #[test]
    fn a_refused_key_names_who_takes_it() {
        assert_eq!(takers("rmp_raise"), "algorithm amfea");
        assert_eq!(takers("shared_trunk"), "algorithms mfea-dql and multitask-dql");
        assert_eq!(takers("source_steps"), "algorithm dql-transfer");
    }
}
