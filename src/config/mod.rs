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

use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use crate::env::{EnvKind, GYMNASIUM, GymTask, KwValue, TaskSpec};
use crate::eval::{EpisodeSettings, Evaluator};
use crate::learn::gradient::{DiscreteExploration, TargetUpdate};
use crate::learn::{GradientAlgorithm, GradientLearner, GradientSettings, TransferSettings};
use crate::mfea::{
    Algorithm, HYBRID_NAME, Hybrid, HybridSettings, InitialEvaluation, MfeaSettings, Selection,
};
use crate::policy::{Activation, MAX_LAYER_WIDTH, UnifiedLayout};
use crate::rng::{Purpose, derive_seed};
use crate::{Error, Result};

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
#[derive(Debug, Clone, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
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
            _ => None,
        }
    }

    /// mfea-dql's own settings.
    pub fn hybrid(&self) -> Option<&HybridSettings> {
        match self {
            AlgorithmSettings::Hybrid { hybrid, .. } => Some(hybrid),
            _ => None,
        }
    }

    /// Whether a gradient learner trains, alone (`Gradient`) or beside the evolution (`Hybrid`).
    pub fn learns_by_gradient(&self) -> bool {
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
    pub fn algorithm_names() -> impl Iterator<Item = &'static str> {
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
    mfea: MfeaSettings,
    gradient: Option<GradientSettings>,
    hybrid: Option<HybridSettings>,
    hidden: Vec<usize>,
    activation: Activation,
    shared_layers: usize,
    weight_range: (f64, f64),
    episodes: u32,
    max_steps: u32,
    test_episodes: u32,
    runs: u32,
}

impl Default for Draft {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            mfea: MfeaSettings::default(),
            gradient: None,
            hybrid: None,
            hidden: vec![16, 16, 16],
            activation: Activation::Relu,
            shared_layers: 3,
            weight_range: (-1.0, 1.0),
            episodes: 50,
            max_steps: 300,
            test_episodes: 250,
            runs: 5,
        }
    }
}

impl Draft {
    fn algorithm_name(&self) -> &'static str {
        match (&self.gradient, &self.hybrid) {
            (Some(gradient), _) => gradient.algorithm.name(),
            (None, Some(_)) => HYBRID_NAME,
            (None, None) => self.mfea.algorithm.name(),
        }
    }

    /// The settings of the algorithm the tables chose, the others' dropped.
    fn finish(self) -> ExperimentSettings {
        let algorithm = match (self.gradient, self.hybrid) {
            (Some(gradient), _) => AlgorithmSettings::Gradient(gradient),
            (None, Some(hybrid)) => AlgorithmSettings::Hybrid { mfea: self.mfea, hybrid },
            (None, None) => AlgorithmSettings::Evolution(self.mfea),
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

    /// About how many bytes one generation holds at once: the evaluations of its candidates
    /// (every episode's result, in memory and encoded for the log) and the genes of parents,
    /// offspring and their queued log messages.
    pub fn generation_bytes(&self) -> Result<u64> {
        let s = &self.settings;
        let (mfea, hybrid) = match &s.algorithm {
            AlgorithmSettings::Evolution(mfea) => (mfea, None),
            AlgorithmSettings::Hybrid { mfea, hybrid } => (mfea, Some(hybrid)),
            AlgorithmSettings::Gradient(gradient) => {
                // The replay memory (two observations, an action, a reward and a flag per
                // transition) and one evaluation's episodes.
                let obs = self.tasks.iter().map(|t| t.obs_dim() as u64).max().unwrap_or(0);
                // multitask-dql keeps every task's memory at once.
                let transitions = match &gradient.algorithm {
                    GradientAlgorithm::Transfer(t) => gradient.training.memory.max(t.ddpg_memory),
                    GradientAlgorithm::Multitask(m) => self
                        .tasks
                        .iter()
                        .map(|t| match t.discrete_actions() {
                            Some(_) => gradient.training.memory,
                            None => m.ddpg_memory,
                        })
                        .sum(),
                    _ => gradient.training.memory,
                };
                let memory = (transitions as u64).saturating_mul(4 * (2 * obs + 3));
                let episodes = (s.episodes as u64).saturating_mul(crate::memory::EVALUATION_EPISODE_BYTES);
                return Ok(memory.saturating_add(episodes));
            }
        };
        let dimension = self.layout()?.dimension as u64;
        let population = mfea.population as u64;
        let candidates = mfea.initial_evaluations(self.tasks.len()).max(population);
        let episodes = candidates.saturating_mul(s.episodes as u64);
        // mfea-dql: every task's replay memory, and a generation's stored episodes re-run.
        let learners = hybrid.map_or(0, |h| {
            let per_transition = |t: &TaskSpec| 4 * (2 * t.obs_dim() as u64 + 3);
            let generation = match h.memory_per_generation {
                0 => episodes.saturating_mul(s.max_steps as u64),
                stored => stored,
            };
            self.tasks
                .iter()
                .map(|t| {
                    let ring = if t.discrete_actions().is_some() { h.memory } else { h.ddpg_memory };
                    (ring as u64).saturating_add(generation).saturating_mul(per_transition(t))
                })
                .fold(0u64, u64::saturating_add)
        });
        Ok(episodes
            .saturating_mul(crate::memory::EVALUATION_EPISODE_BYTES)
            .saturating_add(3 * population * dimension * 8)
            .saturating_add(learners))
    }
}

/// The most generations a run may have; also the limit a `max_evaluations` budget runs under.
pub const MAX_GENERATIONS: u32 = 1_000_000;

/// FNV-1a, 64 bits: a stable hash of a name for seed keys.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The keys among `$key`s a table sets, each with the offset of its value.
macro_rules! present_keys {
    ($table:expr, $($key:ident),+ $(,)?) => {
        [$((stringify!($key), $table.$key.as_ref().map(|v| v.span().start))),+]
            .into_iter()
            .filter_map(|(key, at)| at.map(|at| (key, at)))
            .collect::<Vec<(&'static str, usize)>>()
    };
}

/// Declares a settings table: the optional keys shared by `[defaults]` and `[[experiment]]`.
macro_rules! settings_table {
    ($(#[$meta:meta])* struct $name:ident { $($field:ident: $ty:ty,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct $name {
            $($field: $ty,)*
            population: Option<Spanned<i64>>,
            generations: Option<Spanned<i64>>,
            max_evaluations: Option<Spanned<i64>>,
            rmp: Option<Spanned<f64>>,
            sbx_eta: Option<Spanned<f64>>,
            pm_eta: Option<Spanned<f64>>,
            pm_prob: Option<Spanned<f64>>,
            episodes: Option<Spanned<i64>>,
            max_steps: Option<Spanned<i64>>,
            test_episodes: Option<Spanned<i64>>,
            runs: Option<Spanned<i64>>,
            hidden: Option<Spanned<Vec<i64>>>,
            activation: Option<Spanned<String>>,
            shared_layers: Option<Spanned<i64>>,
            initial_evaluation: Option<Spanned<String>>,
            selection: Option<Spanned<String>>,
            weight_range: Option<Spanned<Vec<f64>>>,
            algorithm: Option<Spanned<String>>,
            rmp_bounds: Option<Spanned<Vec<f64>>>,
            rmp_raise: Option<Spanned<f64>>,
            rmp_lower: Option<Spanned<f64>>,
            within_task: Option<Spanned<bool>>,
            source: Option<Spanned<String>>,
            source_share: Option<Spanned<f64>>,
            freeze: Option<Spanned<bool>>,
            steps: Option<Spanned<i64>>,
            memory: Option<Spanned<i64>>,
            warmup: Option<Spanned<i64>>,
            batch: Option<Spanned<i64>>,
            train_interval: Option<Spanned<i64>>,
            gradient_steps: Option<Spanned<i64>>,
            eval_every: Option<Spanned<i64>>,
            log_every: Option<Spanned<i64>>,
            truncation_is_terminal: Option<Spanned<bool>>,
            learning_rate: Option<Spanned<f64>>,
            gamma: Option<Spanned<f64>>,
            target_update: Option<Spanned<f64>>,
            huber_delta: Option<Spanned<f64>>,
            double_dqn: Option<Spanned<bool>>,
            exploration: Option<Spanned<String>>,
            boltzmann_tau: Option<Spanned<f64>>,
            q_clip: Option<Spanned<f64>>,
            epsilon: Option<Spanned<Vec<f64>>>,
            epsilon_steps: Option<Spanned<i64>>,
            critic_hidden: Option<Spanned<Vec<i64>>>,
            actor_warmup: Option<Spanned<i64>>,
            ou_theta: Option<Spanned<f64>>,
            ou_sigma: Option<Spanned<f64>>,
            ou_dt: Option<Spanned<f64>>,
            clipnorm: Option<Spanned<f64>>,
            source_steps: Option<Spanned<i64>>,
            target_steps: Option<Spanned<i64>>,
            transfer_layers: Option<Spanned<i64>>,
            updates_per_generation: Option<Spanned<i64>>,
            memory_per_generation: Option<Spanned<i64>>,
            migration_period: Option<Spanned<i64>>,
            refine: Option<Spanned<i64>>,
            refine_steps: Option<Spanned<i64>>,
            refinement: Option<Spanned<String>>,
            shared_trunk: Option<Spanned<bool>>,
        }

        impl $name {
            /// Applies the keys present to `s`.
            fn apply(&self, s: &mut Draft, at: &Locator) -> Result<()> {
                if let Some(v) = &self.population { s.mfea.population = at.count(v, "population", 2, crate::mfea::MAX_POPULATION as i64)?; }
                // Two ways to give the budget: a table sets one, replacing what it inherits.
                match (&self.generations, &self.max_evaluations) {
                    (Some(_), Some(v)) => {
                        return Err(at.at(v, "max_evaluations", "and `generations` are two ways to set the budget: set one of them"));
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
                if let Some(v) = &self.rmp { s.mfea.rmp = at.unit(v, "rmp")?; }
                if let Some(v) = &self.sbx_eta { s.mfea.sbx_eta = at.range(v, "sbx_eta", 0.0, 1000.0)?; }
                if let Some(v) = &self.pm_eta { s.mfea.pm_eta = at.range(v, "pm_eta", 0.0, 1000.0)?; }
                if let Some(v) = &self.pm_prob { s.mfea.pm_prob = Some(at.unit(v, "pm_prob")?); }
                if let Some(v) = &self.episodes { s.episodes = at.count(v, "episodes", 1, 100_000)?; }
                if let Some(v) = &self.max_steps { s.max_steps = at.count(v, "max_steps", 1, 100_000)?; }
                if let Some(v) = &self.test_episodes { s.test_episodes = at.count(v, "test_episodes", 1, 1_000_000)?; }
                if let Some(v) = &self.runs { s.runs = at.count(v, "runs", 1, 10_000)?; }
                if let Some(v) = &self.hidden { s.hidden = at.hidden(v)?; }
                if let Some(v) = &self.activation {
                    s.activation = at.choice(v, "activation", Activation::parse(v.get_ref()).ok(), "relu, tanh")?;
                }
                if let Some(v) = &self.shared_layers { s.shared_layers = at.count(v, "shared_layers", 0, 64)?; }
                if let Some(v) = &self.initial_evaluation {
                    s.mfea.initial_evaluation = at.choice(v, "initial_evaluation", InitialEvaluation::parse(v.get_ref()), "paper, all")?;
                }
                if let Some(v) = &self.selection {
                    s.mfea.selection = at.choice(v, "selection", Selection::parse(v.get_ref()), "global, per_task")?;
                }
                if let Some(v) = &self.weight_range { s.weight_range = at.weight_range(v)?; }
                if let Some(v) = &self.algorithm {
                    let known: Vec<&str> = AlgorithmSettings::names().collect();
                    let name = v.get_ref();
                    match (Algorithm::parse(name), GradientAlgorithm::parse(name)) {
                        (Some(algorithm), _) => {
                            s.mfea.algorithm = algorithm;
                            (s.gradient, s.hybrid) = (None, None);
                        }
                        // Its options are applied once the experiment's learner is known.
                        (None, Some(learner)) => {
                            (s.gradient, s.hybrid) = (Some(GradientSettings::new(learner)), None);
                        }
                        (None, None) if name == HYBRID_NAME => {
                            s.mfea.algorithm = Algorithm::Mfea;
                            (s.gradient, s.hybrid) = (None, Some(HybridSettings::default()));
                        }
                        (None, None) => return Err(at.unknown(v, "algorithm", &known.join(", "))),
                    }
                }
                Ok(())
            }

            /// Applies the keys of `algorithm`'s own options present (A-MFEA's, sequential
            /// transfer's but `source`, which names a task); keys of other algorithms are left
            /// (the caller refuses them in an experiment's own table).
            fn apply_algorithm_options(&self, algorithm: &mut Algorithm, at: &Locator) -> Result<()> {
                match algorithm {
                    Algorithm::Amfea(o) => {
                        if let Some(v) = &self.rmp_bounds { (o.rmp_min, o.rmp_max) = at.rmp_bounds(v)?; }
                        if let Some(v) = &self.rmp_raise { o.raise = at.unit(v, "rmp_raise")?; }
                        if let Some(v) = &self.rmp_lower { o.lower = at.unit(v, "rmp_lower")?; }
                        if let Some(v) = &self.within_task { o.within_task = *v.get_ref(); }
                    }
                    Algorithm::SequentialTransfer(o) => {
                        if let Some(v) = &self.source_share {
                            let share = *v.get_ref();
                            if !(share > 0.0 && share < 1.0) {
                                return Err(at.at(v, "source_share", format!("must be a number strictly between 0 and 1, got {share}")));
                            }
                            o.source_share = Some(share);
                        }
                        if let Some(v) = &self.freeze { o.freeze = *v.get_ref(); }
                    }
                    Algorithm::Mfea | Algorithm::Mfea2 => {}
                }
                Ok(())
            }

            /// Applies the gradient learners' keys present to `g`. A key of the other learner
            /// (or exploration) is refused when `strict` (an experiment's own table) and left
            /// for the experiments it fits otherwise (`[defaults]`).
            fn apply_gradient(&self, g: &mut GradientSettings, at: &Locator, strict: bool) -> Result<()> {
                let t = &mut g.training;
                if let Some(v) = &self.steps { t.steps = at.count(v, "steps", 1, 1_000_000_000)?; }
                if let Some(v) = &self.memory { t.memory = at.count(v, "memory", 1, 10_000_000)?; }
                if let Some(v) = &self.warmup { t.warmup = at.count(v, "warmup", 0, 1_000_000_000)?; }
                if let Some(v) = &self.batch { t.batch = at.count(v, "batch", 1, 65_536)?; }
                if let Some(v) = &self.train_interval { t.train_interval = at.count(v, "train_interval", 1, 1_000_000_000)?; }
                if let Some(v) = &self.gradient_steps { t.gradient_steps = at.count(v, "gradient_steps", 1, 1_000_000)?; }
                if let Some(v) = &self.eval_every { t.eval_every = at.count(v, "eval_every", 1, 1_000_000_000)?; }
                if let Some(v) = &self.log_every { t.log_every = at.count(v, "log_every", 1, 1_000_000_000)?; }
                if let Some(v) = &self.truncation_is_terminal { t.truncation_is_terminal = *v.get_ref(); }
                let learner = g.algorithm.name();
                let misplaced = |key: &str, span: usize, owner: &str| -> Result<()> {
                    if strict {
                        Err(at.error(span, format!("`{key}` applies to {owner} only; this experiment runs {learner}")))
                    } else {
                        Ok(())
                    }
                };
                match &mut g.algorithm {
                    GradientAlgorithm::Dqn(dqn) => {
                        let u = &mut dqn.update;
                        if let Some(v) = &self.learning_rate { u.adam.learning_rate = at.positive(v, "learning_rate", 1.0)? as f32; }
                        if let Some(v) = &self.gamma { u.gamma = at.unit(v, "gamma")? as f32; }
                        if let Some(v) = &self.target_update { u.target = at.target_update(v)?; }
                        if let Some(v) = &self.huber_delta { u.huber_delta = at.positive(v, "huber_delta", f64::INFINITY)? as f32; }
                        if let Some(v) = &self.double_dqn { u.double = *v.get_ref(); }
                        if let Some(v) = &self.exploration {
                            dqn.exploration = match v.get_ref().as_str() {
                                "boltzmann" => DiscreteExploration::default(),
                                "epsilon_greedy" => DiscreteExploration::EpsilonGreedy { start: 1.0, end: 0.05, steps: 10_000 },
                                _ => return Err(at.unknown(v, "exploration", "boltzmann, epsilon_greedy")),
                            };
                        }
                        match &mut dqn.exploration {
                            DiscreteExploration::Boltzmann { tau, clip } => {
                                if let Some(v) = &self.boltzmann_tau { *tau = at.positive(v, "boltzmann_tau", 1e6)?; }
                                if let Some(v) = &self.q_clip { *clip = at.positive(v, "q_clip", 1e6)?; }
                                for (key, span) in [("epsilon", self.epsilon.as_ref().map(|v| v.span().start)), ("epsilon_steps", self.epsilon_steps.as_ref().map(|v| v.span().start))] {
                                    if let Some(span) = span { misplaced(key, span, "exploration epsilon_greedy")?; }
                                }
                            }
                            DiscreteExploration::EpsilonGreedy { start, end, steps } => {
                                if let Some(v) = &self.epsilon { (*start, *end) = at.epsilon(v)?; }
                                if let Some(v) = &self.epsilon_steps { *steps = at.count(v, "epsilon_steps", 1, 1_000_000_000)?; }
                                for (key, span) in [("boltzmann_tau", self.boltzmann_tau.as_ref().map(|v| v.span().start)), ("q_clip", self.q_clip.as_ref().map(|v| v.span().start))] {
                                    if let Some(span) = span { misplaced(key, span, "exploration boltzmann")?; }
                                }
                            }
                        }
                        for (key, span) in self.ddpg_keys() {
                            misplaced(key, span, "algorithm ddpg")?;
                        }
                    }
                    GradientAlgorithm::Ddpg(ddpg) => {
                        let u = &mut ddpg.update;
                        if let Some(v) = &self.learning_rate {
                            let rate = at.positive(v, "learning_rate", 1.0)? as f32;
                            (u.actor_adam.learning_rate, u.critic_adam.learning_rate) = (rate, rate);
                        }
                        if let Some(v) = &self.gamma { u.gamma = at.unit(v, "gamma")? as f32; }
                        if let Some(v) = &self.target_update {
                            match at.target_update(v)? {
                                TargetUpdate::Soft(tau) => u.tau = tau,
                                // DQN's hard copies, left to the DQN tasks of dql-transfer.
                                TargetUpdate::Hard(_) if !strict => {}
                                TargetUpdate::Hard(_) => return Err(at.at(v, "target_update", "must be a soft update rate below 1 with algorithm ddpg")),
                            }
                        }
                        if let Some(v) = &self.huber_delta { u.huber_delta = at.positive(v, "huber_delta", f64::INFINITY)? as f32; }
                        if let Some(v) = &self.clipnorm {
                            let clip = at.positive(v, "clipnorm", f64::INFINITY)?;
                            let clip = clip.is_finite().then_some(clip as f32);
                            (u.actor_adam.clipnorm, u.critic_adam.clipnorm) = (clip, clip);
                        }
                        if let Some(v) = &self.critic_hidden { ddpg.critic_hidden = at.hidden(v)?; }
                        if let Some(v) = &self.actor_warmup { ddpg.actor_warmup = at.count(v, "actor_warmup", 0, 1_000_000_000)?; }
                        if let Some(v) = &self.ou_theta { ddpg.noise_theta = at.range(v, "ou_theta", 0.0, 1e3)?; }
                        if let Some(v) = &self.ou_sigma { ddpg.noise_sigma = at.range(v, "ou_sigma", 0.0, 1e3)?; }
                        if let Some(v) = &self.ou_dt { ddpg.noise_dt = at.positive(v, "ou_dt", 1e3)?; }
                        for (key, span) in self.dqn_keys() {
                            misplaced(key, span, "algorithm dqn")?;
                        }
                    }
                    // Their two learners take these keys one at a time (see `both_learners`).
                    GradientAlgorithm::Transfer(_) | GradientAlgorithm::Multitask(_) => {}
                }
                Ok(())
            }

            /// Applies `dql-transfer`'s own keys present to `t` (`source` names a task: the
            /// caller resolves it).
            fn apply_transfer(&self, t: &mut TransferSettings, layers: usize, at: &Locator) -> Result<()> {
                if let Some(v) = &self.source_steps { t.source_steps = at.count(v, "source_steps", 1, 1_000_000_000)?; }
                if let Some(v) = &self.target_steps { t.target_steps = at.count(v, "target_steps", 1, 1_000_000_000)?; }
                if let Some(v) = &self.transfer_layers { t.layers = at.count(v, "transfer_layers", 0, layers as i64)?; }
                if let Some(v) = &self.freeze { t.freeze = *v.get_ref(); }
                Ok(())
            }

            /// Applies mfea-dql's own keys present to `h`.
            fn apply_hybrid(&self, h: &mut HybridSettings, at: &Locator) -> Result<()> {
                if let Some(v) = &self.updates_per_generation { h.updates_per_generation = at.count(v, "updates_per_generation", 0, 1_000_000_000)?; }
                if let Some(v) = &self.memory_per_generation { h.memory_per_generation = at.count(v, "memory_per_generation", 0, 1_000_000_000)?; }
                if let Some(v) = &self.migration_period { h.migration_period = at.count(v, "migration_period", 0, MAX_GENERATIONS as i64)?; }
                if let Some(v) = &self.refine { h.refine = at.count(v, "refine", 0, crate::mfea::MAX_POPULATION as i64)?; }
                if let Some(v) = &self.refine_steps { h.refine_steps = at.count(v, "refine_steps", 1, 1_000_000_000)?; }
                if let Some(v) = &self.shared_trunk { h.shared_trunk = *v.get_ref(); }
                if let Some(v) = &self.refinement {
                    h.lamarckian = at.choice(v, "refinement", match v.get_ref().as_str() {
                        "lamarckian" => Some(true),
                        "baldwinian" => Some(false),
                        _ => None,
                    }, "lamarckian, baldwinian")?;
                }
                Ok(())
            }

            /// DQN's own keys present, with their offsets.
            fn dqn_keys(&self) -> Vec<(&'static str, usize)> {
                present_keys!(self, double_dqn, exploration, boltzmann_tau, q_clip, epsilon, epsilon_steps)
            }

            /// DDPG's own keys present, with their offsets.
            fn ddpg_keys(&self) -> Vec<(&'static str, usize)> {
                present_keys!(self, critic_hidden, actor_warmup, ou_theta, ou_sigma, ou_dt, clipnorm)
            }
        }
    };
}

settings_table! {
    struct RawDefaults {}
}

settings_table! {
    struct RawExperiment {
        name: Spanned<String>,
        tasks: Spanned<Vec<Spanned<toml::Value>>>,
    }
}

impl RawExperiment {
    /// The keys of a gradient learner's own acting and schedule, which mfea-dql's learners
    /// (they never act) do not take, with their offsets.
    fn acting_keys(&self) -> Vec<(&'static str, usize)> {
        present_keys!(
            self,
            steps,
            warmup,
            train_interval,
            gradient_steps,
            eval_every,
            exploration,
            boltzmann_tau,
            q_clip,
            epsilon,
            epsilon_steps,
            actor_warmup,
            ou_theta,
            ou_sigma,
            ou_dt,
        )
    }

    /// `shared_trunk`, which mfea-dql and multitask-dql take, with its offset.
    fn trunk_keys(&self) -> Vec<(&'static str, usize)> {
        present_keys!(self, shared_trunk)
    }

    /// mfea-dql's own keys present, with their offsets.
    fn hybrid_keys(&self) -> Vec<(&'static str, usize)> {
        present_keys!(
            self,
            updates_per_generation,
            memory_per_generation,
            migration_period,
            refine,
            refine_steps,
            refinement
        )
    }

    /// `dql-transfer`'s own keys present (`source` and `freeze` it shares with
    /// sequential-transfer), with their offsets.
    fn transfer_keys(&self) -> Vec<(&'static str, usize)> {
        present_keys!(self, source_steps, target_steps, transfer_layers)
    }

    /// The keys of the gradient learners present, with their offsets.
    fn gradient_keys(&self) -> Vec<(&'static str, usize)> {
        let shared = present_keys!(
            self,
            steps,
            memory,
            warmup,
            batch,
            train_interval,
            gradient_steps,
            eval_every,
            log_every,
            truncation_is_terminal,
            learning_rate,
            gamma,
            target_update,
            huber_delta,
        );
        [shared, self.transfer_keys(), self.dqn_keys(), self.ddpg_keys()].concat()
    }

    /// The evolutionary algorithms' keys present, with their offsets.
    fn evolution_keys(&self) -> Vec<(&'static str, usize)> {
        present_keys!(
            self,
            population,
            generations,
            max_evaluations,
            rmp,
            sbx_eta,
            pm_eta,
            pm_prob,
            initial_evaluation,
            selection,
            weight_range,
            shared_layers,
        )
        .into_iter()
        .chain(self.algorithm_options().into_iter().map(|(key, at, _)| (key, at)))
        .collect()
    }

    /// The options of A-MFEA and sequential transfer this table sets, with their offsets and
    /// the algorithm each belongs to.
    fn algorithm_options(&self) -> Vec<(&'static str, usize, &'static str)> {
        let owned =
            |keys: Vec<(&'static str, usize)>, owner| keys.into_iter().map(move |(k, at)| (k, at, owner));
        owned(present_keys!(self, rmp_bounds, rmp_raise, rmp_lower, within_task), "amfea")
            .chain(owned(present_keys!(self, source, source_share, freeze), "sequential-transfer"))
            .collect()
    }

    /// The first option this table sets that `algorithm` does not use, with its offset and
    /// the algorithm it belongs to.
    fn foreign_option(&self, algorithm: &Algorithm) -> Option<(&'static str, usize, &'static str)> {
        self.algorithm_options().into_iter().find(|(_, _, owner)| *owner != algorithm.name())
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPipeline {
    name: Spanned<String>,
    seed: Spanned<i64>,
    defaults: Option<RawDefaults>,
    experiment: Option<Vec<RawExperiment>>,
}

/// Turns byte offsets into `file line N` messages.
struct Locator<'a> {
    path: &'a Path,
    source: &'a str,
}

impl Locator<'_> {
    fn line_of(&self, offset: usize) -> usize {
        self.source[..offset.min(self.source.len())].matches('\n').count() + 1
    }

    fn error(&self, offset: usize, message: String) -> Error {
        Error::Pipeline { path: self.path.to_path_buf(), line: self.line_of(offset), message }
    }

    fn at<T>(&self, value: &Spanned<T>, key: &str, message: impl std::fmt::Display) -> Error {
        self.error(value.span().start, format!("`{key}` {message}"))
    }

    fn count<T: TryFrom<i64>>(&self, v: &Spanned<i64>, key: &str, min: i64, max: i64) -> Result<T> {
        let n = *v.get_ref();
        if n < min || n > max {
            return Err(self.at(v, key, format!("must be an integer from {min} to {max}, got {n}")));
        }
        T::try_from(n).map_err(|_| self.at(v, key, format!("is out of range: {n}")))
    }

    fn range(&self, v: &Spanned<f64>, key: &str, min: f64, max: f64) -> Result<f64> {
        let x = *v.get_ref();
        if !(x >= min && x <= max) {
            return Err(self.at(v, key, format!("must be a number in [{min}, {max}], got {x}")));
        }
        Ok(x)
    }

    fn unit(&self, v: &Spanned<f64>, key: &str) -> Result<f64> {
        self.range(v, key, 0.0, 1.0)
    }

    /// A number in (0, max].
    fn positive(&self, v: &Spanned<f64>, key: &str, max: f64) -> Result<f64> {
        let x = *v.get_ref();
        if !(x > 0.0 && x <= max) {
            return Err(self.at(v, key, format!("must be a number in (0, {max}], got {x}")));
        }
        Ok(x)
    }

    /// keras-rl's `target_model_update`: below 1 a soft update rate, from 1 up a whole number
    /// of updates between hard copies.
    fn target_update(&self, v: &Spanned<f64>) -> Result<TargetUpdate> {
        let x = *v.get_ref();
        if x > 0.0 && x < 1.0 {
            Ok(TargetUpdate::Soft(x as f32))
        } else if x >= 1.0 && x.fract() == 0.0 && x <= 1e9 {
            Ok(TargetUpdate::Hard(x as u64))
        } else {
            Err(self.at(
                v,
                "target_update",
                format!("must be a soft rate in (0, 1) or a whole number of updates from 1 to 1e9, got {x}"),
            ))
        }
    }

    fn epsilon(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [start, end] if (0.0..=1.0).contains(&start) && (0.0..=1.0).contains(&end) => Ok((start, end)),
            _ => Err(self.at(
                v,
                "epsilon",
                format!("must be [start, end], both in [0, 1], got {:?}", v.get_ref()),
            )),
        }
    }

    fn choice<T>(&self, v: &Spanned<String>, key: &str, parsed: Option<T>, known: &str) -> Result<T> {
        parsed.ok_or_else(|| self.unknown(v, key, known))
    }

    /// `key`'s value names none of `known`.
    fn unknown(&self, v: &Spanned<String>, key: &str, known: &str) -> Error {
        self.at(v, key, format!("must be one of {known}, got `{}`", v.get_ref()))
    }

    fn hidden(&self, v: &Spanned<Vec<i64>>) -> Result<Vec<usize>> {
        let widths = v.get_ref();
        if widths.len() > 16 {
            return Err(self.at(v, "hidden", format!("allows at most 16 layers, got {}", widths.len())));
        }
        widths
            .iter()
            .map(|&w| {
                if (1..=MAX_LAYER_WIDTH as i64).contains(&w) {
                    Ok(w as usize)
                } else {
                    Err(self.at(
                        v,
                        "hidden",
                        format!("layer widths must be from 1 to {MAX_LAYER_WIDTH}, got {w}"),
                    ))
                }
            })
            .collect()
    }

    fn rmp_bounds(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [lo, hi] if 0.0 <= lo && lo <= hi && hi <= 1.0 => Ok((lo, hi)),
            _ => Err(self.at(
                v,
                "rmp_bounds",
                format!("must be [min, max] with 0 <= min <= max <= 1, got {:?}", v.get_ref()),
            )),
        }
    }

    fn weight_range(&self, v: &Spanned<Vec<f64>>) -> Result<(f64, f64)> {
        match v.get_ref()[..] {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi && lo.abs() <= f32::MAX as f64 && hi.abs() <= f32::MAX as f64 => Ok((lo, hi)),
            _ => Err(self.at(
                v,
                "weight_range",
                format!("must be [lo, hi] with lo < hi, both finite and within f32's range (|x| <= 3.4028235e38: weights are f32), got {:?}", v.get_ref()),
            )),
        }
    }

    fn task(&self, value: &Spanned<toml::Value>) -> Result<TaskSpec> {
        let fail = |message: String| self.error(value.span().start, format!("task: {message}"));
        match value.get_ref() {
            toml::Value::String(text) if text.trim().starts_with(GYMNASIUM) => {
                let (id, kwargs) = GymTask::parse_name(text).map_err(|e| fail(e.to_string()))?;
                gymnasium_task(&id, kwargs).map_err(|e| fail(e.to_string()))
            }
            toml::Value::String(text) => TaskSpec::parse(text).map_err(|e| fail(e.to_string())),
            toml::Value::Table(table)
                if table.get("env").and_then(toml::Value::as_str) == Some(GYMNASIUM) =>
            {
                self.gymnasium_table(table).map_err(fail)
            }
            toml::Value::Table(table) => {
                let env = match table.get("env") {
                    Some(toml::Value::String(env)) => EnvKind::parse(env).map_err(|e| fail(e.to_string()))?,
                    _ => {
                        let known: Vec<String> = EnvKind::ALL.iter().map(|k| format!("\"{k}\"")).collect();
                        return Err(fail(format!(
                            "a task table needs `env = {} | \"{GYMNASIUM}\"`",
                            known.join(" | ")
                        )));
                    }
                };
                let preset = match table.get("preset") {
                    None => None,
                    Some(toml::Value::String(p)) => Some(p.as_str()),
                    Some(other) => {
                        return Err(fail(format!("`preset` must be a string, got {}", kind_of(other))));
                    }
                };
                let overrides = table
                    .iter()
                    .filter(|(key, _)| *key != "env" && *key != "preset")
                    .map(|(key, v)| match v {
                        toml::Value::Float(x) => Ok((key.clone(), *x)),
                        toml::Value::Integer(n) => Ok((key.clone(), *n as f64)),
                        other => {
                            Err(fail(format!("parameter `{key}` must be a number, got {}", kind_of(other))))
                        }
                    })
                    .collect::<Result<Vec<_>>>()?;
                TaskSpec::new(env, preset, overrides).map_err(|e| fail(e.to_string()))
            }
            other => {
                Err(fail(format!("must be a string like \"cartpole:A\" or a table, got {}", kind_of(other))))
            }
        }
    }
}

impl Locator<'_> {
    /// `{ env = "gymnasium", id = "...", kwargs = { ... } }`: its spaces asked of Python.
    fn gymnasium_table(&self, table: &toml::Table) -> std::result::Result<TaskSpec, String> {
        if let Some(key) = table.keys().find(|k| !["env", "id", "kwargs"].contains(&k.as_str())) {
            return Err(format!("a Gymnasium task takes `id` and `kwargs`, not `{key}`"));
        }
        let id = match table.get("id") {
            Some(toml::Value::String(id)) => id.clone(),
            Some(other) => return Err(format!("`id` must be a string, got {}", kind_of(other))),
            None => return Err("a Gymnasium task needs `id`, such as `id = \"LunarLander-v3\"`".to_string()),
        };
        let kwargs = match table.get("kwargs") {
            None => Vec::new(),
            Some(toml::Value::Table(kwargs)) => kwargs
                .iter()
                .map(|(key, value)| {
                    let value = match value {
                        toml::Value::Boolean(b) => KwValue::Bool(*b),
                        toml::Value::Integer(n) => KwValue::Int(*n),
                        toml::Value::Float(x) => KwValue::Float(*x),
                        toml::Value::String(s) => KwValue::Str(s.clone()),
                        other => {
                            return Err(format!(
                                "keyword `{key}` must be a boolean, number or string, got {}",
                                kind_of(other)
                            ));
                        }
                    };
                    Ok((key.clone(), value))
                })
                .collect::<std::result::Result<_, String>>()?,
            Some(other) => return Err(format!("`kwargs` must be a table, got {}", kind_of(other))),
        };
        gymnasium_task(&id, kwargs).map_err(|e| e.to_string())
    }
}

fn gymnasium_task(id: &str, kwargs: Vec<(String, KwValue)>) -> Result<TaskSpec> {
    crate::bridge::probe(id, kwargs).map(TaskSpec::gymnasium)
}

fn kind_of(value: &toml::Value) -> &'static str {
    match value {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// Names become folder names: keep them portable.
fn check_name(at: &Locator, v: &Spanned<String>, key: &str) -> Result<String> {
    let name = v.get_ref();
    let portable = !name.is_empty()
        && name.len() <= 100
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && !name.starts_with('.');
    if !portable {
        return Err(at.at(
            v,
            key,
            format!("must be 1 to 100 letters, digits, `-`, `_` or `.` (not first), got `{name}`"),
        ));
    }
    Ok(name.clone())
}

/// `dql-transfer`'s settings from `[defaults]` then the experiment's table: the keys of DQN
/// and of DDPG go to the learner they fit (both take the shared ones), then its own keys;
/// `steps` is refused (each phase has its budget). `transfer_layers` defaults to the
/// `shared_layers` in force.
fn transfer_settings(
    at: &Locator,
    defaults: Option<&RawDefaults>,
    e: &RawExperiment,
    tasks: &[TaskSpec],
    name: &str,
    shared_layers: usize,
    layers: usize,
) -> Result<GradientSettings> {
    if let Some(v) = &e.steps {
        return Err(at.at(
            v,
            "steps",
            "does not apply to dql-transfer: set `source_steps` and `target_steps`",
        ));
    }
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut t = TransferSettings {
        layers: shared_layers.min(layers),
        dqn: dqn_settings,
        ddpg: ddpg_settings,
        ddpg_memory: ddpg.training.memory,
        ..TransferSettings::default()
    };
    if let Some(d) = defaults {
        d.apply_transfer(&mut t, layers, at)?;
    }
    e.apply_transfer(&mut t, layers, at)?;
    if let Some(v) = e.source.as_ref().or(defaults.and_then(|d| d.source.as_ref())) {
        t.source = source_task(v, tasks, name, at)?;
    }
    Ok(GradientSettings { training: dqn.training, algorithm: GradientAlgorithm::Transfer(Box::new(t)) })
}

/// The position among `tasks` of the task a `source` key names: a built-in task in any of its
/// spellings, or a Gymnasium task by its name (`gymnasium:ID`, with its keyword arguments as
/// the experiment's task list writes them).
fn source_task(v: &Spanned<String>, tasks: &[TaskSpec], experiment: &str, at: &Locator) -> Result<usize> {
    let text = v.get_ref().trim();
    let names: Vec<String> = tasks.iter().map(TaskSpec::name).collect();
    let wanted = if text.starts_with(GYMNASIUM) {
        let (id, kwargs) = GymTask::parse_name(text).map_err(|err| at.at(v, "source", err))?;
        tasks.iter().position(|t| t.gym().is_some_and(|g| g.id == id && g.kwargs == kwargs))
    } else {
        let spec = TaskSpec::parse(text).map_err(|err| at.at(v, "source", err))?;
        tasks.iter().position(|t| t.name() == spec.name())
    };
    wanted.ok_or_else(|| {
        at.at(v, "source", format!("`{text}` is not a task of `{experiment}` ({})", names.join(", ")))
    })
}

/// A DQN and a DDPG learner, each with the keys of `[defaults]` then of the experiment's table
/// that fit it (both take the shared ones): the two learners of an experiment that trains tasks
/// of both action spaces. Returns both settings whole and their own parts.
fn both_learners(
    at: &Locator,
    defaults: Option<&RawDefaults>,
    e: &RawExperiment,
) -> Result<(GradientSettings, GradientSettings, crate::learn::DqnSettings, crate::learn::DdpgSettings)> {
    let learner = |algorithm: &str| -> Result<GradientSettings> {
        let mut g = GradientSettings::new(GradientAlgorithm::parse(algorithm).expect("a learner's name"));
        if let Some(d) = defaults {
            d.apply_gradient(&mut g, at, false)?;
        }
        e.apply_gradient(&mut g, at, false)?;
        Ok(g)
    };
    let (dqn, ddpg) = (learner("dqn")?, learner("ddpg")?);
    let (GradientAlgorithm::Dqn(dqn_settings), GradientAlgorithm::Ddpg(ddpg_settings)) =
        (dqn.algorithm.clone(), ddpg.algorithm.clone())
    else {
        unreachable!("parsed by name")
    };
    Ok((dqn, ddpg, dqn_settings, ddpg_settings))
}

/// multitask-dql's settings from `[defaults]` then the experiment's table: as dql-transfer's
/// learners (the keys of DQN and DDPG to the learner they fit), `steps` per task, and
/// `shared_trunk`.
fn multitask_settings(
    at: &Locator,
    defaults: Option<&RawDefaults>,
    e: &RawExperiment,
) -> Result<GradientSettings> {
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut m = crate::learn::MultitaskSettings {
        dqn: dqn_settings,
        ddpg: ddpg_settings,
        ddpg_memory: ddpg.training.memory,
        ..Default::default()
    };
    if let Some(v) = e.shared_trunk.as_ref().or(defaults.and_then(|d| d.shared_trunk.as_ref())) {
        m.shared_trunk = *v.get_ref();
    }
    Ok(GradientSettings { training: dqn.training, algorithm: GradientAlgorithm::Multitask(Box::new(m)) })
}

/// mfea-dql's settings from `[defaults]` then the experiment's table: the keys of DQN and of
/// DDPG go to the learner they fit (both take the shared ones), then its own keys. Keys of the
/// learners' own acting and schedule (they never act: they learn from the population's
/// episodes) are refused in the experiment's table.
fn hybrid_settings(
    at: &Locator,
    defaults: Option<&RawDefaults>,
    e: &RawExperiment,
    name: &str,
) -> Result<HybridSettings> {
    let acting = e.acting_keys();
    let transfer = e.transfer_keys();
    if let Some(&(key, offset)) = acting.iter().chain(&transfer).min_by_key(|(_, offset)| *offset) {
        // Each refused key with its own reason.
        let why = if transfer.iter().any(|(k, _)| *k == key) {
            "it is a key of dql-transfer, whose phases train one task after another; here every task's learner learns at once beside the evolution (the knowledge between tasks moves through the population)"
        } else {
            "its learners never act, they learn from the population's evaluation episodes between generations"
        };
        return Err(at.error(
            offset,
            format!("`{key}` does not apply to algorithm {HYBRID_NAME} (experiment `{name}`): {why}"),
        ));
    }
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut h = HybridSettings { dqn: dqn_settings, ddpg: ddpg_settings, ..HybridSettings::default() };
    // The learners' defaults differ from the hybrid's: take only what a table sets.
    if e.memory.is_some() || defaults.is_some_and(|d| d.memory.is_some()) {
        (h.memory, h.ddpg_memory) = (dqn.training.memory, ddpg.training.memory);
    }
    if e.log_every.is_some() || defaults.is_some_and(|d| d.log_every.is_some()) {
        h.log_every = dqn.training.log_every;
    }
    (h.batch, h.truncation_is_terminal) = (dqn.training.batch, dqn.training.truncation_is_terminal);
    if let Some(d) = defaults {
        d.apply_hybrid(&mut h, at)?;
    }
    e.apply_hybrid(&mut h, at)?;
    Ok(h)
}

impl Pipeline {
    /// Reads and validates a pipeline file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let source = std::fs::read_to_string(path).map_err(|source| Error::Io {
            what: "cannot read the pipeline",
            path: path.to_path_buf(),
            cause: source,
        })?;
        Self::parse(path, source)
    }

    /// Validates a pipeline's text; `path` names it in errors.
    pub fn parse(path: &Path, source: String) -> Result<Self> {
        let at = Locator { path, source: &source };
        let raw: RawPipeline = toml::from_str(&source).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            let line = at.line_of(offset);
            let text = source.lines().nth(line - 1).unwrap_or("").trim();
            Error::Pipeline {
                path: path.to_path_buf(),
                line,
                message: format!("{} (at `{text}`)", e.message().trim()),
            }
        })?;
        let name = check_name(&at, &raw.name, "name")?;
        let seed = u64::try_from(*raw.seed.get_ref()).map_err(|_| {
            at.at(&raw.seed, "seed", format!("must be a non-negative integer, got {}", raw.seed.get_ref()))
        })?;
        let mut defaults = Draft::default();
        if let Some(d) = &raw.defaults {
            d.apply(&mut defaults, &at)?;
        }
        let raw_experiments = raw.experiment.unwrap_or_default();
        if raw_experiments.is_empty() {
            return Err(Error::Pipeline {
                path: path.to_path_buf(),
                line: 1,
                message: "no `[[experiment]]`".into(),
            });
        }
        let mut experiments: Vec<Experiment> = Vec::new();
        for e in &raw_experiments {
            let name = check_name(&at, &e.name, "name")?;
            if experiments.iter().any(|other| other.name == name) {
                return Err(at.at(&e.name, "name", format!("`{name}` is used by an earlier experiment")));
            }
            if e.tasks.get_ref().is_empty() {
                return Err(at.at(&e.tasks, "tasks", "must list at least one task"));
            }
            let tasks = e.tasks.get_ref().iter().map(|t| at.task(t)).collect::<Result<Vec<_>>>()?;
            for (i, task) in tasks.iter().enumerate() {
                if tasks[..i].iter().any(|t| t.name() == task.name()) {
                    return Err(
                        at.error(e.tasks.get_ref()[i].span().start, format!("task `{task}` is listed twice"))
                    );
                }
            }
            let mut settings = defaults.clone();
            e.apply(&mut settings, &at)?;
            if let Some(gradient) = &settings.gradient {
                // The learner's options from `[defaults]` then this table, onto its defaults.
                let g = match &gradient.algorithm {
                    GradientAlgorithm::Multitask(_) => {
                        if let Some(&(key, offset)) = e.transfer_keys().iter().chain(&e.hybrid_keys()).next()
                        {
                            return Err(at.error(
                                offset,
                                format!(
                                    "`{key}` does not apply to algorithm multitask-dql (experiment `{name}`)"
                                ),
                            ));
                        }
                        multitask_settings(&at, raw.defaults.as_ref(), e)?
                    }
                    GradientAlgorithm::Transfer(_) => transfer_settings(
                        &at,
                        raw.defaults.as_ref(),
                        e,
                        &tasks,
                        &name,
                        settings.shared_layers,
                        settings.hidden.len() + 1,
                    )?,
                    other => {
                        let mut g = GradientSettings::new(other.clone());
                        if let Some(d) = &raw.defaults {
                            d.apply_gradient(&mut g, &at, false)?;
                        }
                        e.apply_gradient(&mut g, &at, true)?;
                        if let Some(&(key, offset)) = e.transfer_keys().iter().chain(&e.hybrid_keys()).next()
                        {
                            return Err(at.error(
                                offset,
                                format!(
                                    "`{key}` applies to algorithm {} only; experiment `{name}` runs {}",
                                    if e.hybrid_keys().iter().any(|(k, _)| *k == key) {
                                        HYBRID_NAME
                                    } else {
                                        "dql-transfer"
                                    },
                                    g.algorithm.name()
                                ),
                            ));
                        }
                        g
                    }
                };
                let own = |key: &str| match g.algorithm {
                    GradientAlgorithm::Transfer(_) => key == "source" || key == "freeze",
                    // The trunk is the layers the unified layout shares.
                    GradientAlgorithm::Multitask(_) => key == "shared_layers",
                    _ => false,
                };
                if let (false, Some(&(key, offset))) = (g.algorithm.concurrent(), e.trunk_keys().first()) {
                    return Err(at.error(
                        offset,
                        format!("`{key}` applies to algorithms multitask-dql and {HYBRID_NAME} only; experiment `{name}` runs {}", g.algorithm.name()),
                    ));
                }
                if let Some(&(key, offset)) = e.evolution_keys().iter().find(|(key, _)| !own(key)) {
                    return Err(at.error(
                        offset,
                        format!(
                            "`{key}` applies to the evolutionary algorithms only; experiment `{name}` runs {}",
                            g.algorithm.name()
                        ),
                    ));
                }
                // Evolution's settings mean nothing to a learner: keep them at their defaults so
                // that the log's header says only what is in force (multitask-dql's trunk is the
                // `shared_layers` in force).
                if !g.algorithm.concurrent() {
                    settings.shared_layers = 0;
                }
                settings.gradient = Some(g);
                settings.mfea = MfeaSettings::default();
                settings.weight_range = Draft::default().weight_range;
            } else if settings.hybrid.is_some() {
                settings.hybrid = Some(hybrid_settings(&at, raw.defaults.as_ref(), e, &name)?);
            } else if let Some(&(key, offset)) = e.gradient_keys().first() {
                return Err(at.error(
                    offset,
                    format!(
                        "`{key}` applies to algorithms dqn, ddpg, dql-transfer{} only; experiment `{name}` runs {}",
                        if e.acting_keys().iter().any(|(k, _)| *k == key) { " and multitask-dql".to_string() } else { format!(", multitask-dql and {HYBRID_NAME}") },
                        settings.mfea.algorithm.name()
                    ),
                ));
            } else if let Some(&(key, offset)) = e.hybrid_keys().iter().chain(&e.trunk_keys()).next() {
                return Err(at.error(
                    offset,
                    format!(
                        "`{key}` applies to algorithm {HYBRID_NAME} only; experiment `{name}` runs {}",
                        settings.mfea.algorithm.name()
                    ),
                ));
            }
            let layers = settings.hidden.len() + 1;
            if settings.shared_layers > layers {
                // Point at the key the user wrote: this experiment's, else the defaults'.
                let defaults_table = raw.defaults.as_ref();
                let hidden = e.hidden.as_ref().or(defaults_table.and_then(|d| d.hidden.as_ref()));
                let shared =
                    e.shared_layers.as_ref().or(defaults_table.and_then(|d| d.shared_layers.as_ref()));
                let message = match (hidden, shared) {
                    (Some(v), _) => (
                        v.span().start,
                        format!(
                            "`hidden` = {:?} makes {layers} layer(s) (the hidden ones and the output), fewer than {}; set `shared_layers` to at most {layers}",
                            settings.hidden,
                            match shared {
                                Some(_) => format!("`shared_layers` = {}", settings.shared_layers),
                                None => format!("the default `shared_layers` = {}", settings.shared_layers),
                            }
                        ),
                    ),
                    (None, shared) => (
                        shared.map_or(e.name.span().start, |v| v.span().start),
                        format!(
                            "`shared_layers` must be at most the number of layers ({layers}: {} hidden and the output), got {}",
                            settings.hidden.len(),
                            settings.shared_layers
                        ),
                    ),
                };
                return Err(at.error(message.0, message.1));
            }
            if settings.gradient.is_none() {
                // The algorithm's own options: its defaults, then `[defaults]`' keys that fit
                // it, then this table's, which must all fit it.
                let mut algorithm =
                    Algorithm::parse(settings.mfea.algorithm.name()).expect("a known algorithm's name");
                if let Some(d) = &raw.defaults {
                    d.apply_algorithm_options(&mut algorithm, &at)?;
                }
                if let Some((key, offset, owner)) = e.foreign_option(&algorithm) {
                    return Err(at.error(
                        offset,
                        format!(
                            "`{key}` applies to algorithm {owner} only; experiment `{name}` runs {}",
                            settings.algorithm_name()
                        ),
                    ));
                }
                e.apply_algorithm_options(&mut algorithm, &at)?;
                settings.mfea.algorithm = algorithm;
            }
            let source = e.source.as_ref().or(raw.defaults.as_ref().and_then(|d| d.source.as_ref()));
            if let (Some(v), Algorithm::SequentialTransfer(options)) = (source, &mut settings.mfea.algorithm)
            {
                options.source = source_task(v, &tasks, &name, &at)?;
            }
            let experiment = Experiment { name, tasks, settings: settings.finish() };
            let checked = experiment.layout().and_then(|layout| {
                let mfea = match &experiment.settings.algorithm {
                    AlgorithmSettings::Gradient(gradient) => {
                        return GradientLearner::new(gradient.clone(), &experiment.evaluator()?, 0).map(drop);
                    }
                    AlgorithmSettings::Hybrid { mfea, hybrid } => {
                        Hybrid::new(mfea.clone(), hybrid.clone(), &experiment.evaluator()?, 0)?;
                        mfea
                    }
                    AlgorithmSettings::Evolution(mfea) => mfea,
                };
                mfea.validate(experiment.tasks.len(), layout.slots.len())?;
                let bytes = 16 * layout.dimension as u128 * mfea.population as u128;
                if bytes > 4 << 30 {
                    return Err(Error::InvalidSetting {
                        name: "population",
                        value: format!("{} genomes of {} genes", mfea.population, layout.dimension),
                        rule: "small enough for parents and offspring to fit in 4 GiB",
                    });
                }
                Ok(())
            });
            if let Err(error) = checked {
                return Err(at.at(&e.name, "experiment", format!("`{}`: {error}", experiment.name)));
            }
            experiments.push(experiment);
        }
        Ok(Self { path: path.to_path_buf(), source: source.clone(), name, seed, experiments })
    }
}
