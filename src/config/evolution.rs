//! The keys of the evolutionary algorithms: the MFEA's (population, budget, rmp, operators,
//! initial evaluation, selection, observation normalisation), `algorithm` itself, and the options of A-MFEA
//! (`rmp_bounds`, `rmp_raise`, `rmp_lower`, `within_task`) and of sequential transfer
//! (`source`, `source_share`, `freeze`; dql-transfer shares `source` and `freeze`); and which
//! of them each algorithm takes (`keys_of`, beside how they are applied, so that an
//! algorithm's keys are written in one file).
//!
//! Not here: refusing a key an experiment's algorithm does not take (see `learners`).

use serde::Deserialize;
use toml::Spanned;

use super::locator::Locator;
use super::{AlgorithmSettings, Draft, Family, MAX_GENERATIONS};
use crate::Result;
use crate::learn::{GradientAlgorithm, GradientSettings};
use crate::mfea::{
    Algorithm, HYBRID_NAME, HybridSettings, InitialEvaluation, MAX_POPULATION, Observations, Operators,
    Selection,
};

/// The keys of every evolution: the MFEA's, and the unified layout's that only an evolved
/// genome has.
pub(super) const EVOLUTION: &[&str] = &[
    "population",
    "generations",
    "max_evaluations",
    "rmp",
    "sbx_eta",
    "pm_eta",
    "pm_prob",
    "initial_evaluation",
    "selection",
    "operators",
    "normalise_observations",
    "observation_clip",
    "weight_range",
    "shared_layers",
];
pub(super) const AMFEA: &[&str] = &["rmp_bounds", "rmp_raise", "rmp_lower", "within_task"];
pub(super) const SEQUENTIAL: &[&str] = &["source", "source_share", "freeze"];

/// The keys an experiment running `algorithm` may set beyond those every experiment has, in
/// groups; every algorithm by name, so that a new one is asked for its keys.
pub(super) fn keys_of(algorithm: &Algorithm) -> &'static [&'static [&'static str]] {
    match algorithm {
        Algorithm::Mfea | Algorithm::Mfea2 => &[EVOLUTION],
        Algorithm::Amfea(_) => &[EVOLUTION, AMFEA],
        Algorithm::SequentialTransfer(_) => &[EVOLUTION, SEQUENTIAL],
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EvolutionKeys {
    pub population: Option<Spanned<i64>>,
    pub generations: Option<Spanned<i64>>,
    pub max_evaluations: Option<Spanned<i64>>,
    pub rmp: Option<Spanned<f64>>,
    pub sbx_eta: Option<Spanned<f64>>,
    pub pm_eta: Option<Spanned<f64>>,
    pub pm_prob: Option<Spanned<f64>>,
    pub initial_evaluation: Option<Spanned<String>>,
    pub selection: Option<Spanned<String>>,
    pub operators: Option<Spanned<String>>,
    pub normalise_observations: Option<Spanned<bool>>,
    pub observation_clip: Option<Spanned<f64>>,
    pub algorithm: Option<Spanned<String>>,
    pub rmp_bounds: Option<Spanned<Vec<f64>>>,
    pub rmp_raise: Option<Spanned<f64>>,
    pub rmp_lower: Option<Spanned<f64>>,
    pub within_task: Option<Spanned<bool>>,
    pub source: Option<Spanned<String>>,
    pub source_share: Option<Spanned<f64>>,
    pub freeze: Option<Spanned<bool>>,
}

impl EvolutionKeys {
    /// Applies the keys present to `s`; `algorithm` also picks the learner, whose own options
    /// are applied once the experiment's learner is known.
    pub fn apply(&self, s: &mut Draft, at: &Locator) -> Result<()> {
        if let Some(v) = &self.population {
            s.mfea.population = at.count(v, "population", 2, MAX_POPULATION as i64)?;
        }
        // Two ways to give the budget: a table sets one, replacing what it inherits.
        match (&self.generations, &self.max_evaluations) {
            (Some(_), Some(v)) => {
                return Err(at.at(
                    v,
                    "max_evaluations",
                    "and `generations` are two ways to set the budget: set one of them",
                ));
            }
            (Some(v), None) => {
                s.mfea.generations = at.count(v, "generations", 0, MAX_GENERATIONS as i64)?;
                s.mfea.max_evaluations = None;
            }
            (None, Some(v)) => {
                s.mfea.max_evaluations = Some(at.count(v, "max_evaluations", 1, i64::MAX)?);
                s.mfea.generations = MAX_GENERATIONS;
            }
            (None, None) => {}
        }
        if let Some(v) = &self.rmp {
            s.mfea.rmp = at.unit(v, "rmp")?;
        }
        if let Some(v) = &self.sbx_eta {
            s.mfea.sbx_eta = at.range(v, "sbx_eta", 0.0, 1000.0)?;
        }
        if let Some(v) = &self.pm_eta {
            s.mfea.pm_eta = at.range(v, "pm_eta", 0.0, 1000.0)?;
        }
        if let Some(v) = &self.pm_prob {
            s.mfea.pm_prob = Some(at.unit(v, "pm_prob")?);
        }
        if let Some(v) = &self.initial_evaluation {
            s.mfea.initial_evaluation =
                at.choice(v, "initial_evaluation", &["paper", "all"], InitialEvaluation::parse)?;
        }
        if let Some(v) = &self.selection {
            s.mfea.selection = at.choice(v, "selection", &["global", "per_task"], Selection::parse)?;
        }
        if let Some(v) = &self.operators {
            s.mfea.operators = at.choice(v, "operators", &["mfea", "ddmtolab"], Operators::parse)?;
        }
        if let Some(v) = &self.normalise_observations {
            s.mfea.observations = match v.get_ref() {
                true => Observations::Normalised { clip: s.observation_clip },
                false => Observations::Raw,
            };
        }
        if let Some(v) = &self.observation_clip {
            s.observation_clip = at.range(v, "observation_clip", 1e-6, 1e6)? as f32;
            if let Observations::Normalised { clip } = &mut s.mfea.observations {
                *clip = s.observation_clip;
            }
        }
        if let Some(v) = &self.algorithm {
            let known: Vec<&str> = AlgorithmSettings::names().collect();
            let name = crate::names::find(v.get_ref(), known.iter().copied()).unwrap_or_default();
            match (Algorithm::parse(name), GradientAlgorithm::parse(name)) {
                (Some(algorithm), _) => {
                    s.mfea.algorithm = algorithm;
                    s.family = Family::Evolution;
                }
                // Its options are applied once the experiment's learner is known.
                (None, Some(learner)) => {
                    s.family = Family::Gradient(GradientSettings::new(learner));
                }
                (None, None) if name == HYBRID_NAME => {
                    s.mfea.algorithm = Algorithm::Mfea;
                    s.family = Family::Hybrid(HybridSettings::default());
                }
                (None, None) => return Err(at.unknown(v, "algorithm", &known)),
            }
        }
        Ok(())
    }

    /// Applies the keys of `algorithm`'s own options present (A-MFEA's, sequential transfer's
    /// but `source`, which names a task); keys of other algorithms are left (the caller refuses
    /// them in an experiment's own table).
    pub(crate) fn apply_algorithm_options(&self, algorithm: &mut Algorithm, at: &Locator) -> Result<()> {
        match algorithm {
            Algorithm::Amfea(o) => {
                if let Some(v) = &self.rmp_bounds {
                    (o.rmp_min, o.rmp_max) = at.rmp_bounds(v)?;
                }
                if let Some(v) = &self.rmp_raise {
                    o.raise = at.unit(v, "rmp_raise")?;
                }
                if let Some(v) = &self.rmp_lower {
                    o.lower = at.unit(v, "rmp_lower")?;
                }
                if let Some(v) = &self.within_task {
                    o.within_task = *v.get_ref();
                }
            }
            Algorithm::SequentialTransfer(o) => {
                if let Some(v) = &self.source_share {
                    let share = *v.get_ref();
                    if !(share > 0.0 && share < 1.0) {
                        let message = format!("must be a number strictly between 0 and 1, got {share}");
                        return Err(at.at(v, "source_share", message));
                    }
                    o.source_share = Some(share);
                }
                if let Some(v) = &self.freeze {
                    o.freeze = *v.get_ref();
                }
            }
            Algorithm::Mfea | Algorithm::Mfea2 => {}
        }
        Ok(())
    }
}
