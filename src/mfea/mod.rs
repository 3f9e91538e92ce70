//! The Multifactorial Evolutionary Algorithm (Gupta et al.; the paper's Algorithms 1 and 2):
//! one population over the unified search space, factorial ranks, scalar fitness and skill
//! factors, assortative mating with `rmp`, SBX and polynomial mutation, vertical cultural
//! transmission and elitist selection. With one task it is a plain generational GA (RQ1).
//!
//! Every algorithm is its own [`Learner`](crate::engine::Learner) (`mfea.rs`, `mfea2.rs`,
//! `amfea.rs`, `sequential.rs`), made of the machinery they share (`generation`: one generation's pairing, offspring, evaluation and selection); [`Evolution`]
//! builds the one [`MfeaSettings::algorithm`] names. Each reports every decision to an
//! [`Observer`]: every genome created, every evaluation, every mating (with the effectiveness of
//! its crossover children) and every generation. Generation `g`'s random stream is
//! `rng_for(derive_seed(run_seed, Generation, [g]))`, drawn in a fixed order, so a run can be
//! resumed from any completed generation's population without saved RNG state.
//!
//! Beyond the paper: MFEA-II's learned rmp matrix, A-MFEA-RL's per-layer adaptive rmp (their
//! arithmetic in `transfer`), the traditional sequential transfer, and mfea-dql (`hybrid`):
//! MFEA with a gradient learner per task, migrated and refined into the population.
//!
//! Pure: no I/O (the MCAP recorder is an observer in `log`). Not here: fitness (see `eval`).

mod amfea;
mod evolution;
mod generation;
mod hybrid;
#[allow(clippy::module_inception)]
mod mfea;
mod mfea2;
pub(crate) mod operators;
mod ranking;
mod sequential;
mod transfer;

pub use evolution::Evolution;
pub use generation::{RunState, best_per_task};
pub use hybrid::{HYBRID_NAME, Hybrid, HybridSettings, HybridState, fit_to_range};
pub use operators::{below, permutation, polynomial_mutation, sbx};
pub use ranking::{assign as assign_ranks, factorial_ranks, select};
pub use sequential::{Phase, Schedule, SequentialOptions};
pub use transfer::{AmfeaOptions, LayerTransfer, TaskSample, learn_rmp};

pub use crate::engine::{NoObserver, Observer, Observers};
use crate::{Error, Result};

/// How the initial population is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum InitialEvaluation {
    /// As the paper's code: individual `i` gets skill factor `i mod K` and is evaluated on
    /// that task only.
    #[default]
    Paper,
    /// As Gupta et al.: every initial individual on every task; skill factors from the ranks.
    All,
}

impl InitialEvaluation {
    pub fn name(self) -> &'static str {
        match self {
            InitialEvaluation::Paper => "paper",
            InitialEvaluation::All => "all",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [InitialEvaluation::Paper, InitialEvaluation::All].into_iter().find(|v| v.name() == name)
    }
}

/// How parents + offspring are cut back to the population size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Selection {
    /// The paper's: the best by scalar fitness.
    #[default]
    Global,
    /// MToP's: each task keeps an equal share of its best skill-factor members.
    PerTask,
}

impl Selection {
    pub fn name(self) -> &'static str {
        match self {
            Selection::Global => "global",
            Selection::PerTask => "per_task",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Selection::Global, Selection::PerTask].into_iter().find(|v| v.name() == name)
    }
}

/// The variation operators of the MFEA.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Operators {
    /// Gupta et al.'s, the paper's and the CEC 2017 benchmark kit's: SBX on every gene (no
    /// variable swap), both crossover children mutated, each imitating a random parent's task;
    /// polynomial mutation in its simple form.
    #[default]
    Mfea,
    /// DDMTOLab 1.0.10's MFEA: SBX crossing each gene with probability 0.5 and with a random
    /// sign of the spread (variable swap), crossover children not mutated, the first taking a
    /// random parent's task and the second the other's; polynomial mutation in Deb's bounded
    /// form.
    Ddmtolab,
}

impl Operators {
    pub fn name(self) -> &'static str {
        match self {
            Operators::Mfea => "mfea",
            Operators::Ddmtolab => "ddmtolab",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Operators::Mfea, Operators::Ddmtolab].into_iter().find(|v| v.name() == name)
    }
}

crate::names::algorithms! {
    /// Which algorithm evolves the tasks, with its own options.
    #[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
    pub enum Algorithm {
        /// The paper's MFEA: one fixed `rmp` for every pair of tasks.
        #[default]
        Mfea = "mfea",
        /// MFEA-II (Bali et al. 2019): the rmp matrix is learned each generation from the
        /// population; a pair across tasks that does not cross over crosses each parent within
        /// its own task.
        Mfea2 = "mfea2",
        /// A-MFEA-RL style (Martinez et al. 2022): crossover across tasks only in the shared
        /// layers, with an rmp per ordered task pair and layer, adapted by the crossovers'
        /// outcomes; the child's other layers cross within its own task (`within_task`).
        Amfea(AmfeaOptions) = "amfea",
        /// The traditional method: the source task alone, then each other task from a copy of
        /// the source's best shared layers.
        SequentialTransfer(SequentialOptions) = "sequential-transfer",
    }
}

impl Algorithm {
    /// Whether the algorithm records a learned rmp every generation.
    pub(crate) fn uses_rmp(&self) -> bool {
        matches!(self, Algorithm::Mfea2 | Algorithm::Amfea(_))
    }
}

/// What the evaluations' policies read.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub enum Observations {
    /// The environment's observations as they are (the paper).
    #[default]
    Raw,
    /// Normalised by the running statistics of the observations every policy of the run read
    /// in the generations before (OpenAI ES's normalisation; generation 0 reads them raw), then
    /// clipped to `[-clip, clip]`. Gymnasium tasks only.
    Normalised { clip: f32 },
}

impl Observations {
    /// The clip OpenAI ES uses.
    pub(crate) const DEFAULT_CLIP: f32 = 5.0;

    /// The clip in force, if normalising.
    pub fn clip(self) -> Option<f32> {
        match self {
            Observations::Raw => None,
            Observations::Normalised { clip } => Some(clip),
        }
    }
}

/// The algorithm's settings; [`MfeaSettings::default`] is the paper's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MfeaSettings {
    /// The whole population (not per task): 100.
    pub population: usize,
    pub generations: u32,
    /// Stop before a generation would take the evaluations past this budget.
    pub max_evaluations: Option<u64>,
    pub rmp: f64,
    pub sbx_eta: f64,
    pub pm_eta: f64,
    /// Per-gene mutation probability; `None` is 1 / |X^U|.
    pub pm_prob: Option<f64>,
    pub initial_evaluation: InitialEvaluation,
    pub selection: Selection,
    pub operators: Operators,
    pub algorithm: Algorithm,
    pub observations: Observations,
}

impl MfeaSettings {
    /// Evaluations of the initial population: one per member, or one per member and task.
    pub(crate) fn initial_evaluations(&self, tasks: usize) -> u64 {
        match self.initial_evaluation {
            InitialEvaluation::Paper => self.population as u64,
            InitialEvaluation::All => self.population as u64 * tasks as u64,
        }
    }

    /// The most generations a run can make: `generations`, or as many as `max_evaluations`
    /// allows after the initial population (the engine stops before a generation would take
    /// the evaluations past the budget).
    pub fn generation_limit(&self, tasks: usize) -> u32 {
        match self.max_evaluations {
            None => self.generations,
            Some(budget) => {
                let after_initial = budget.saturating_sub(self.initial_evaluations(tasks));
                (after_initial / self.population as u64).min(self.generations as u64) as u32
            }
        }
    }
}

impl Default for MfeaSettings {
    fn default() -> Self {
        Self {
            population: 100,
            generations: 60,
            max_evaluations: None,
            rmp: 0.3,
            sbx_eta: 2.0,
            pm_eta: 5.0,
            pm_prob: None,
            initial_evaluation: InitialEvaluation::Paper,
            selection: Selection::Global,
            operators: Operators::Mfea,
            algorithm: Algorithm::Mfea,
            observations: Observations::Raw,
        }
    }
}

/// The largest population accepted: far above any useful size, low enough that a typo cannot
/// exhaust memory.
pub(crate) const MAX_POPULATION: usize = 100_000;

impl MfeaSettings {
    /// Checks that the tasks can be evaluated as `observations` says: normalisation needs
    /// Gymnasium tasks.
    pub(crate) fn validate_observations(&self, tasks: &[crate::env::TaskSpec]) -> Result<()> {
        match (self.observations, tasks.iter().find(|t| t.gym().is_none())) {
            (Observations::Normalised { .. }, Some(task)) => Err(crate::eval::builtin_normalised(task)),
            _ => Ok(()),
        }
    }

    /// Checks every value; `tasks` is K, `shared_layers` the layers in shared slots.
    pub(crate) fn validate(&self, tasks: usize, shared_layers: usize) -> Result<()> {
        let invalid = |name, value: String, rule| Err(Error::InvalidSetting { name, value, rule });
        if self.population < 2 || !self.population.is_multiple_of(2) || self.population > MAX_POPULATION {
            return invalid("population", self.population.to_string(), "an even number from 2 to 100000");
        }
        if self.population < tasks {
            return invalid("population", self.population.to_string(), "at least the number of tasks");
        }
        if !(0.0..=1.0).contains(&self.rmp) {
            return invalid("rmp", self.rmp.to_string(), "a number in [0, 1]");
        }
        for (name, eta) in [("sbx_eta", self.sbx_eta), ("pm_eta", self.pm_eta)] {
            if !(0.0..=1000.0).contains(&eta) {
                return invalid(name, eta.to_string(), "a number in [0, 1000]");
            }
        }
        if let Some(p) = self.pm_prob
            && !(0.0..=1.0).contains(&p)
        {
            return invalid("pm_prob", p.to_string(), "a number in [0, 1]");
        }
        if let Some(budget) = self.max_evaluations {
            let least = self.initial_evaluations(tasks) + self.population as u64;
            if budget < least {
                return Err(Error::InvalidSetting {
                    name: "max_evaluations",
                    value: budget.to_string(),
                    rule: "at least one generation after the initial population: the initial evaluations plus `population`",
                });
            }
        }
        if let Some(clip) = self.observations.clip()
            && !(clip.is_finite() && clip > 0.0 && clip <= 1e6)
        {
            return invalid("observation_clip", clip.to_string(), "a number in (0, 1000000]");
        }
        if self.operators != Operators::Mfea && self.algorithm != Algorithm::Mfea {
            return Err(Error::InvalidSetting {
                name: "operators",
                value: self.operators.name().into(),
                rule: "mfea (ddmtolab goes with algorithm mfea only)",
            });
        }
        match &self.algorithm {
            Algorithm::Mfea | Algorithm::Mfea2 => Ok(()),
            Algorithm::Amfea(options) => {
                if shared_layers == 0 {
                    return invalid("shared_layers", "0".into(), "at least 1 with algorithm amfea");
                }
                options.validate(self.rmp)
            }
            Algorithm::SequentialTransfer(options) => {
                if self.initial_evaluation != InitialEvaluation::Paper {
                    return invalid(
                        "initial_evaluation",
                        self.initial_evaluation.name().into(),
                        "paper with algorithm sequential-transfer",
                    );
                }
                if self.selection != Selection::Global {
                    return invalid(
                        "selection",
                        self.selection.name().into(),
                        "global with algorithm sequential-transfer",
                    );
                }
                Schedule::new(self, options, tasks).map(|_| ())
            }
        }
    }
}
