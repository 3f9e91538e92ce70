//! What configures a gradient learner: the settings every learner shares ([`TrainingSettings`]),
//! each learner's own (DQN's, DDPG's, `dql-transfer`'s, `multitask-dql`'s), which learner runs
//! ([`GradientAlgorithm`], with its name), and the phases a run's tasks train in.
//!
//! Pure data. Not here: the pipeline file's keys for them (see `config/gradient.rs`), or the
//! training (see `train`).

use super::gradient::{DdpgOptions, DiscreteExploration, DqnOptions};
use crate::{Error, Result};

/// The settings every gradient learner shares; see [`GradientSettings::new`] for defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrainingSettings {
    /// The training budget in env steps.
    pub steps: u64,
    /// Replay memory size (transitions).
    pub memory: usize,
    /// Env steps before the first update.
    pub warmup: u64,
    pub batch: usize,
    /// Updates happen every this many env steps...
    pub train_interval: u64,
    /// ...this many at a time.
    pub gradient_steps: u32,
    /// keras-rl counts an episode's end by its step cap as terminal (no bootstrap); `false`
    /// bootstraps through time-limit ends.
    pub truncation_is_terminal: bool,
    /// A greedy evaluation every this many env steps (and at the end).
    pub eval_every: u64,
    /// Every this many updates one is reported (1: every update).
    pub log_every: u64,
}

impl Default for TrainingSettings {
    /// The paper's code's DQN settings.
    fn default() -> Self {
        Self {
            steps: 50_000,
            memory: 50_000,
            warmup: 100,
            batch: 32,
            train_interval: 1,
            gradient_steps: 1,
            truncation_is_terminal: true,
            eval_every: 1_000,
            log_every: 1,
        }
    }
}

impl TrainingSettings {
    /// Refuses settings that cannot train, naming the first such setting.
    pub(crate) fn validate(&self) -> Result<()> {
        let counts = [
            ("steps", self.steps),
            ("memory", self.memory as u64),
            ("batch", self.batch as u64),
            ("train_interval", self.train_interval),
            ("gradient_steps", self.gradient_steps as u64),
            ("eval_every", self.eval_every),
            ("log_every", self.log_every),
        ];
        match counts.iter().find(|(_, value)| *value == 0) {
            Some(&(name, _)) => Err(Error::InvalidSetting { name, value: "0".into(), rule: "at least 1" }),
            None => Ok(()),
        }
    }
}

/// The DQN learner's own settings; the defaults are the paper's code's.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct DqnSettings {
    pub update: DqnOptions,
    pub exploration: DiscreteExploration,
}

/// The DDPG learner's own settings; the defaults are the paper's code's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DdpgSettings {
    pub update: DdpgOptions,
    /// The critic's hidden widths over [action, observation].
    pub critic_hidden: Vec<usize>,
    /// Env steps before the actor's first update (keras-rl's `nb_steps_warmup_actor`; the
    /// critic's is the shared `warmup`).
    pub actor_warmup: u64,
    pub noise_theta: f64,
    pub noise_sigma: f64,
    pub noise_dt: f64,
}

impl Default for DdpgSettings {
    fn default() -> Self {
        Self {
            update: DdpgOptions::default(),
            critic_hidden: vec![32, 32, 32],
            actor_warmup: 100,
            noise_theta: 0.15,
            noise_sigma: 0.3,
            noise_dt: 1e-2,
        }
    }
}

crate::names::algorithms! {
    /// Which gradient learner, with its own options.
    #[derive(Debug, Clone, PartialEq, serde::Serialize)]
    pub enum GradientAlgorithm {
        Dqn(DqnSettings) = "dqn",
        Ddpg(DdpgSettings) = "ddpg",
        /// The paper's traditional transfer learning: the source task trained alone, then each
        /// other task trained from a copy of the source's first layers.
        Transfer(Box<TransferSettings>) = "dql-transfer",
        /// Every task trained at once, a step of each in turn, their first `shared_layers`
        /// layers one shared trunk (a multi-task DQN; DDPG for continuous tasks).
        Multitask(Box<MultitaskSettings>) = "multitask-dql",
    }
}

/// `multitask-dql`'s options: each task is trained by the learner of its action space with the
/// run's shared training settings (`steps` per task).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MultitaskSettings {
    /// The first `shared_layers` layers are one trunk (see `trunk`); false: independent tasks.
    pub shared_trunk: bool,
    pub dqn: DqnSettings,
    pub ddpg: DdpgSettings,
    /// The replay memory of DDPG tasks (the shared `memory` is DQN's).
    pub ddpg_memory: usize,
}

impl Default for MultitaskSettings {
    fn default() -> Self {
        Self {
            shared_trunk: true,
            dqn: DqnSettings::default(),
            ddpg: DdpgSettings::default(),
            ddpg_memory: 100_000,
        }
    }
}

/// `dql-transfer`'s options. Each task is trained by the learner of its action space (DQN for
/// discrete actions, DDPG for continuous ones) with the run's shared training settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TransferSettings {
    /// The source task's index.
    pub source: usize,
    /// Env steps of the source's training, and of each target's.
    pub source_steps: u64,
    pub target_steps: u64,
    /// The first this many layers of the source's final network are copied into each target's.
    pub layers: usize,
    /// The copied layers are not trained (Keras' `trainable = False`).
    pub freeze: bool,
    pub dqn: DqnSettings,
    pub ddpg: DdpgSettings,
    /// The replay memory of DDPG tasks (the shared `memory` is DQN's).
    pub ddpg_memory: usize,
}

impl Default for TransferSettings {
    /// As the paper's code: 50,000 steps each, three layers copied and frozen.
    fn default() -> Self {
        Self {
            source: 0,
            source_steps: 50_000,
            target_steps: 50_000,
            layers: 3,
            freeze: true,
            dqn: DqnSettings::default(),
            ddpg: DdpgSettings::default(),
            ddpg_memory: 100_000,
        }
    }
}

impl GradientAlgorithm {
    /// Whether every task trains at once (else one phase after another).
    pub fn concurrent(&self) -> bool {
        matches!(self, GradientAlgorithm::Multitask(_))
    }

    /// Whether it learns one task from scratch, alone: what a comparison takes as a task's
    /// learner without transfer.
    pub fn learns_one_task_alone(&self) -> bool {
        match self {
            GradientAlgorithm::Dqn(_) | GradientAlgorithm::Ddpg(_) => true,
            GradientAlgorithm::Transfer(_) | GradientAlgorithm::Multitask(_) => false,
        }
    }
}

/// A gradient learner's whole configuration.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GradientSettings {
    /// Shared by every task's training; under `dql-transfer` its `steps` is unused (the
    /// phases' budgets are `source_steps` and `target_steps`).
    pub training: TrainingSettings,
    pub algorithm: GradientAlgorithm,
}

impl GradientSettings {
    /// The paper's code's settings for `algorithm`: DDPG keeps 100,000 transitions, DQN 50,000.
    pub fn new(algorithm: GradientAlgorithm) -> Self {
        let memory = match algorithm {
            GradientAlgorithm::Ddpg(_) => 100_000,
            GradientAlgorithm::Dqn(_) | GradientAlgorithm::Transfer(_) | GradientAlgorithm::Multitask(_) => {
                50_000
            }
        };
        Self { training: TrainingSettings { memory, ..TrainingSettings::default() }, algorithm }
    }

    /// The most replay-memory transitions a run holds at once, its tasks' action spaces given in
    /// order (`true`: discrete): one task's memory, the larger of the two for `dql-transfer`'s
    /// phases, and every task's for `multitask-dql`, which trains them all at once.
    pub fn transitions_held(&self, discrete: impl IntoIterator<Item = bool>) -> usize {
        let memory = self.training.memory;
        match &self.algorithm {
            GradientAlgorithm::Dqn(_) | GradientAlgorithm::Ddpg(_) => memory,
            GradientAlgorithm::Transfer(t) => memory.max(t.ddpg_memory),
            GradientAlgorithm::Multitask(m) => {
                discrete.into_iter().map(|discrete| if discrete { memory } else { m.ddpg_memory }).sum()
            }
        }
    }

    /// The phases of a run of `tasks` tasks: one for DQN and DDPG; the source's, then each
    /// target's in task order for `dql-transfer`; one per task, all at once, for
    /// `multitask-dql`.
    pub fn phases(&self, tasks: usize) -> Vec<Phase> {
        match &self.algorithm {
            GradientAlgorithm::Multitask(_) => {
                (0..tasks).map(|task| Phase { task, steps: self.training.steps, copy: None }).collect()
            }
            GradientAlgorithm::Dqn(_) | GradientAlgorithm::Ddpg(_) => {
                vec![Phase { task: 0, steps: self.training.steps, copy: None }]
            }
            GradientAlgorithm::Transfer(t) => {
                std::iter::once(Phase { task: t.source, steps: t.source_steps, copy: None })
                    .chain((0..tasks).filter(|&k| k != t.source).map(|task| Phase {
                        task,
                        steps: t.target_steps,
                        copy: Some(CopiedLayers { source: t.source, layers: t.layers, freeze: t.freeze }),
                    }))
                    .collect()
            }
        }
    }

    /// How many iterations (greedy evaluations after the initial ones) a run of `tasks` tasks
    /// makes: one per `eval_every` steps of each phase, and one per transfer.
    pub fn iteration_limit(&self, tasks: usize) -> u32 {
        let every = self.training.eval_every;
        if self.algorithm.concurrent() {
            return self.training.steps.div_ceil(every).min(u32::MAX as u64) as u32;
        }
        let total: u64 =
            self.phases(tasks).iter().map(|p| p.steps.div_ceil(every) + u64::from(p.copy.is_some())).sum();
        total.min(u32::MAX as u64) as u32
    }
}

/// One task's turn in a run: `steps` env steps of training, from scratch or from copied layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Phase {
    pub task: usize,
    pub steps: u64,
    pub copy: Option<CopiedLayers>,
}

/// A phase starts from the final network of `source`'s phase: its first `layers` layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CopiedLayers {
    pub source: usize,
    pub layers: usize,
    pub freeze: bool,
}
