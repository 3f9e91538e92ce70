//! Pipeline files: the only place raw TOML is seen. A pipeline has a name, a root seed,
//! `[defaults]` and a list of `[[experiment]]`s, each with its tasks and any overrides:
//!
//! ```toml
//! name = "quickstart"
//! seed = 1
//! [defaults]
//! population = 100
//! [[experiment]]
//! name = "rq3"
//! tasks = ["cartpole:A", "acrobot:A", { env = "pendulum", max_torque = 2.5 }]
//! generations = 10
//! ```
//!
//! `algorithm` picks `mfea` (the default), `mfea2`, `amfea` (with `rmp_bounds`, `rmp_raise`,
//! `rmp_lower`, `within_task`) or `sequential-transfer` (with `source`, a task of the experiment,
//! `source_share` and `freeze`), or a gradient learner, `dqn` or `ddpg`, with its own keys
//! (`steps`, `memory`, `learning_rate`, ...; see the user guide's table). An experiment that sets
//! another algorithm's option is refused; `[defaults]` may hold options of several, each
//! reaching the experiments it fits.
//!
//! Parsing turns the file into a validated [`Pipeline`]; every error names the file, the line
//! and the key (unknown keys, wrong types, empty task lists, duplicate names, impossible values).
//! Not here: running anything.

use std::path::PathBuf;

use crate::Result;
use crate::env::TaskSpec;
use crate::eval::{EpisodeSettings, Evaluator};
use crate::learn::{GradientAlgorithm, GradientSettings};
use crate::mfea::{Algorithm, HYBRID_NAME, HybridSettings, MfeaSettings};
use crate::policy::{Activation, UnifiedLayout};
use crate::rng::{Purpose, derive_seed, fnv1a64};

/// The keys among `$key`s a table sets, each with the offset of its value.
macro_rules! present_keys {
    ($table:expr, $($key:ident),+ $(,)?) => {
        [$((stringify!($key), $table.$key.as_ref().map(|v| v.span().start))),+]
            .into_iter()
            .filter_map(|(key, at)| at.map(|at| (key, at)))
            .collect::<Vec<(&'static str, usize)>>()
    };
}

mod estimate;
mod evolution;
mod gradient;
mod hybrid;
mod learners;
mod load;
mod locator;
mod network;
mod table;
mod tasks;

/// A validated pipeline.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub path: PathBuf,
    /// The file's text, recorded with every run.
    pub source: String,
    pub name: String,
    pub seed: u64,
    pub experiments: Vec<Experiment>,
}

/// One experiment: tasks evolved together, `runs` times.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    pub tasks: Vec<TaskSpec>,
    pub settings: ExperimentSettings,
}

/// Every setting of an experiment, defaults applied.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExperimentSettings {
    /// The learner the experiment runs, with its own settings only.
    pub algorithm: AlgorithmSettings,
    pub hidden: Vec<usize>,
    pub activation: Activation,
    pub shared_layers: usize,
    pub weight_range: (f64, f64),
    pub episodes: u32,
    pub max_steps: u32,
    pub test_episodes: u32,
    pub runs: u32,
}

/// Which learner an experiment runs, carrying that learner's settings and no other's.
// One per experiment, read far more than moved: boxing the hybrid's would only add a deref.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum AlgorithmSettings {
    /// MFEA or one of its variants (`mfea`, `mfea2`, `amfea`, `sequential-transfer`: see
    /// [`MfeaSettings::algorithm`]).
    Evolution(MfeaSettings),
    /// `mfea-dql`: the paper's MFEA with a gradient learner per task beside it.
    Hybrid { mfea: MfeaSettings, hybrid: HybridSettings },
    /// A gradient learner (`dqn`, `ddpg`, `dql-transfer`, `multitask-dql`) instead of evolution.
    Gradient(GradientSettings),
}

impl AlgorithmSettings {
    /// What a run of the algorithm does to its policies, as messages say it: `evolved`,
    /// `trained`, or `evolved and trained` (mfea-dql).
    pub fn verb(&self) -> &'static str {
        match self {
            AlgorithmSettings::Evolution(_) => "evolved",
            AlgorithmSettings::Gradient(_) => "trained",
            AlgorithmSettings::Hybrid { .. } => "evolved and trained",
        }
    }

    /// Every algorithm's name (the registry of the `algorithm` key): evolutionary, the hybrid,
    /// then gradient, in the order comparisons list them.
    pub fn names() -> impl Iterator<Item = &'static str> {
        Algorithm::NAMES.into_iter().chain([HYBRID_NAME]).chain(GradientAlgorithm::NAMES)
    }

    /// The name of the algorithm, as the `algorithm` key writes it.
    pub fn name(&self) -> &'static str {
        match self {
            AlgorithmSettings::Evolution(mfea) => mfea.algorithm.name(),
            AlgorithmSettings::Hybrid { .. } => HYBRID_NAME,
            AlgorithmSettings::Gradient(gradient) => gradient.algorithm.name(),
        }
    }

    /// The evolution's settings: an evolutionary algorithm's, or the hybrid's MFEA.
    pub fn mfea(&self) -> Option<&MfeaSettings> {
        match self {
            AlgorithmSettings::Evolution(mfea) | AlgorithmSettings::Hybrid { mfea, .. } => Some(mfea),
            AlgorithmSettings::Gradient(_) => None,
        }
    }

    pub fn mfea_mut(&mut self) -> Option<&mut MfeaSettings> {
        match self {
            AlgorithmSettings::Evolution(mfea) | AlgorithmSettings::Hybrid { mfea, .. } => Some(mfea),
            AlgorithmSettings::Gradient(_) => None,
        }
    }

    /// A gradient learner's settings.
    pub fn gradient(&self) -> Option<&GradientSettings> {
        match self {
            AlgorithmSettings::Gradient(gradient) => Some(gradient),
            AlgorithmSettings::Evolution(_) | AlgorithmSettings::Hybrid { .. } => None,
        }
    }

    /// mfea-dql's own settings.
    pub fn hybrid(&self) -> Option<&HybridSettings> {
        match self {
            AlgorithmSettings::Hybrid { hybrid, .. } => Some(hybrid),
            AlgorithmSettings::Evolution(_) | AlgorithmSettings::Gradient(_) => None,
        }
    }

    /// Whether a gradient learner trains, alone (`Gradient`) or beside the evolution (`Hybrid`).
    pub(crate) fn learns_by_gradient(&self) -> bool {
        !matches!(self, AlgorithmSettings::Evolution(_))
    }
}

impl Default for ExperimentSettings {
    /// The paper's settings.
    fn default() -> Self {
        Draft::default().finish()
    }
}

impl ExperimentSettings {
    /// Every algorithm's name; see [`AlgorithmSettings::names`].
    pub(crate) fn algorithm_names() -> impl Iterator<Item = &'static str> {
        AlgorithmSettings::names()
    }

    /// The name of the algorithm in force.
    pub fn algorithm_name(&self) -> &'static str {
        self.algorithm.name()
    }

    /// The evolution's settings, if the experiment evolves (see [`AlgorithmSettings::mfea`]).
    pub fn mfea(&self) -> Option<&MfeaSettings> {
        self.algorithm.mfea()
    }

    /// The gradient learner's settings, if a gradient learner runs alone.
    pub fn gradient(&self) -> Option<&GradientSettings> {
        self.algorithm.gradient()
    }

    /// mfea-dql's settings, if it runs.
    pub fn hybrid(&self) -> Option<&HybridSettings> {
        self.algorithm.hybrid()
    }
}

/// An experiment's settings while its tables are applied: `[defaults]` may hold keys of
/// several algorithms, each kept until the experiment's own table says which one runs
/// ([`Draft::finish`] keeps only that one's).
#[derive(Debug, Clone, PartialEq)]
struct Draft {
    /// The evolution's settings, kept whatever the family (`[defaults]` may set them for the
    /// experiments that evolve).
    mfea: MfeaSettings,
    family: Family,
    hidden: Vec<usize>,
    activation: Activation,
    shared_layers: usize,
    weight_range: (f64, f64),
    episodes: u32,
    max_steps: u32,
    test_episodes: u32,
    runs: u32,
    /// `observation_clip`, kept apart so that `normalise_observations` may come in a later
    /// table.
    observation_clip: f32,
}

/// The family of learner the tables chose so far, with its own settings where it has them.
#[derive(Debug, Clone, PartialEq)]
enum Family {
    Evolution,
    Hybrid(HybridSettings),
    Gradient(GradientSettings),
}

impl Default for Draft {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            mfea: MfeaSettings::default(),
            family: Family::Evolution,
            hidden: vec![16, 16, 16],
            activation: Activation::Relu,
            shared_layers: 3,
            weight_range: (-1.0, 1.0),
            episodes: 50,
            max_steps: 300,
            test_episodes: 250,
            runs: 5,
            observation_clip: crate::mfea::Observations::DEFAULT_CLIP,
        }
    }
}

impl Draft {
    /// The settings of the algorithm the tables chose, the others' dropped.
    fn finish(self) -> ExperimentSettings {
        let algorithm = match self.family {
            Family::Gradient(gradient) => AlgorithmSettings::Gradient(gradient),
            Family::Hybrid(hybrid) => AlgorithmSettings::Hybrid { mfea: self.mfea, hybrid },
            Family::Evolution => AlgorithmSettings::Evolution(self.mfea),
        };
        ExperimentSettings {
            algorithm,
            hidden: self.hidden,
            activation: self.activation,
            shared_layers: self.shared_layers,
            weight_range: self.weight_range,
            episodes: self.episodes,
            max_steps: self.max_steps,
            test_episodes: self.test_episodes,
            runs: self.runs,
        }
    }
}

impl Experiment {
    /// The seed of run `run`: `derive_seed(root, Run, [fnv1a64(experiment name), run])`.
    pub fn run_seed(&self, root_seed: u64, run: u32) -> u64 {
        derive_seed(root_seed, Purpose::Run, &[fnv1a64(self.name.as_bytes()), run as u64])
    }

    pub fn layout(&self) -> Result<UnifiedLayout> {
        let s = &self.settings;
        UnifiedLayout::for_tasks(&self.tasks, &s.hidden, s.activation, s.shared_layers, s.weight_range)
    }

    pub fn evaluator(&self) -> Result<Evaluator> {
        let s = &self.settings;
        Evaluator::new(self.tasks.clone(), self.layout()?, EpisodeSettings::new(s.episodes, s.max_steps)?)
    }

    /// The most iterations a run makes: generations, or a learner's evaluations after the
    /// initial one.
    pub fn iteration_limit(&self) -> u32 {
        match &self.settings.algorithm {
            AlgorithmSettings::Gradient(gradient) => gradient.iteration_limit(self.tasks.len()),
            AlgorithmSettings::Evolution(mfea) | AlgorithmSettings::Hybrid { mfea, .. } => {
                mfea.generation_limit(self.tasks.len())
            }
        }
    }
}

/// The most generations a run may have; also the limit a `max_evaluations` budget runs under.
pub(crate) const MAX_GENERATIONS: u32 = 1_000_000;
