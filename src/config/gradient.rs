//! The keys of the gradient learners: training (`steps`, `memory`, `batch`, ...), the update
//! (`learning_rate`, `gamma`, `target_update`, `huber_delta`), DQN's (`double_dqn`, the
//! exploration and its parameters), DDPG's (`critic_hidden`, `actor_warmup`, the noise,
//! `clipnorm`) and dql-transfer's phases (`source_steps`, `target_steps`, `transfer_layers`);
//! and the settings of the learners that train tasks of both action spaces (dql-transfer,
//! multitask-dql), each learner taking the keys that fit it; and which of them each gradient
//! learner takes (`keys_of`, beside how it applies them, so that a learner's keys are written
//! in one file).
//!
//! Not here: refusing a key an experiment's learner does not take (see `learners`).

use serde::Deserialize;
use toml::Spanned;

use super::locator::Locator;
use crate::Result;
use crate::learn::gradient::{DiscreteExploration, TargetUpdate};
use crate::learn::{DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, TransferSettings};

/// The keys every gradient learner shares.
pub(super) const TRAINING: &[&str] = &[
    "steps",
    "memory",
    "warmup",
    "batch",
    "train_interval",
    "gradient_steps",
    "eval_every",
    "log_every",
    "truncation_is_terminal",
    "learning_rate",
    "gamma",
    "target_update",
    "huber_delta",
];
pub(super) const DQN: &[&str] =
    &["double_dqn", "exploration", "boltzmann_tau", "q_clip", "epsilon", "epsilon_steps"];
pub(super) const DDPG: &[&str] =
    &["critic_hidden", "actor_warmup", "ou_theta", "ou_sigma", "ou_dt", "clipnorm"];
/// dql-transfer's phases; beside them it takes `source` and `freeze`, as sequential transfer
/// names them.
pub(super) const PHASES: &[&str] = &["source_steps", "target_steps", "transfer_layers"];

/// The keys an experiment running `algorithm` may set beyond those every experiment has, in
/// groups; every learner by name, so that a new one is asked for its keys.
pub(super) fn keys_of(algorithm: &GradientAlgorithm) -> &'static [&'static [&'static str]] {
    match algorithm {
        GradientAlgorithm::Dqn(_) => &[TRAINING, DQN],
        GradientAlgorithm::Ddpg(_) => &[TRAINING, DDPG],
        GradientAlgorithm::Transfer(_) => &[TRAINING, DQN, DDPG, PHASES, &["source", "freeze"]],
        // The trunk is the layers the unified layout shares.
        GradientAlgorithm::Multitask(_) => &[TRAINING, DQN, DDPG, &["shared_layers", "shared_trunk"]],
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct GradientKeys {
    pub steps: Option<Spanned<i64>>,
    pub memory: Option<Spanned<i64>>,
    pub warmup: Option<Spanned<i64>>,
    pub batch: Option<Spanned<i64>>,
    pub train_interval: Option<Spanned<i64>>,
    pub gradient_steps: Option<Spanned<i64>>,
    pub eval_every: Option<Spanned<i64>>,
    pub log_every: Option<Spanned<i64>>,
    pub truncation_is_terminal: Option<Spanned<bool>>,
    pub learning_rate: Option<Spanned<f64>>,
    pub gamma: Option<Spanned<f64>>,
    pub target_update: Option<Spanned<f64>>,
    pub huber_delta: Option<Spanned<f64>>,
    pub double_dqn: Option<Spanned<bool>>,
    pub exploration: Option<Spanned<String>>,
    pub boltzmann_tau: Option<Spanned<f64>>,
    pub q_clip: Option<Spanned<f64>>,
    pub epsilon: Option<Spanned<Vec<f64>>>,
    pub epsilon_steps: Option<Spanned<i64>>,
    pub critic_hidden: Option<Spanned<Vec<i64>>>,
    pub actor_warmup: Option<Spanned<i64>>,
    pub ou_theta: Option<Spanned<f64>>,
    pub ou_sigma: Option<Spanned<f64>>,
    pub ou_dt: Option<Spanned<f64>>,
    pub clipnorm: Option<Spanned<f64>>,
    pub source_steps: Option<Spanned<i64>>,
    pub target_steps: Option<Spanned<i64>>,
    pub transfer_layers: Option<Spanned<i64>>,
}

impl GradientKeys {
    /// Applies the gradient learners' keys present to `g`. A key of the other learner (or
    /// exploration) is refused when `strict` (an experiment's own table) and left for the
    /// experiments it fits otherwise (`[defaults]`).
    pub fn apply(&self, g: &mut GradientSettings, at: &Locator, strict: bool) -> Result<()> {
        let t = &mut g.training;
        if let Some(v) = &self.steps {
            t.steps = at.count(v, "steps", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.memory {
            t.memory = at.count(v, "memory", 1, 10_000_000)?;
        }
        if let Some(v) = &self.warmup {
            t.warmup = at.count(v, "warmup", 0, 1_000_000_000)?;
        }
        if let Some(v) = &self.batch {
            t.batch = at.count(v, "batch", 1, 65_536)?;
        }
        if let Some(v) = &self.train_interval {
            t.train_interval = at.count(v, "train_interval", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.gradient_steps {
            t.gradient_steps = at.count(v, "gradient_steps", 1, 1_000_000)?;
        }
        if let Some(v) = &self.eval_every {
            t.eval_every = at.count(v, "eval_every", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.log_every {
            t.log_every = at.count(v, "log_every", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.truncation_is_terminal {
            t.truncation_is_terminal = *v.get_ref();
        }
        let learner = g.algorithm.name();
        let misplaced = |key: &str, span: usize, owner: &str| -> Result<()> {
            match strict {
                true => Err(at
                    .error(span, format!("`{key}` applies to {owner} only; this experiment runs {learner}"))),
                false => Ok(()),
            }
        };
        // The other learner's keys are refused by `learners`; here they are left.
        match &mut g.algorithm {
            GradientAlgorithm::Dqn(dqn) => self.apply_dqn(dqn, at, &misplaced)?,
            GradientAlgorithm::Ddpg(ddpg) => self.apply_ddpg(ddpg, at, strict)?,
            // Their two learners take these keys one at a time (see `both_learners`).
            GradientAlgorithm::Transfer(_) | GradientAlgorithm::Multitask(_) => {}
        }
        Ok(())
    }

    fn apply_dqn(
        &self,
        dqn: &mut DqnSettings,
        at: &Locator,
        misplaced: &dyn Fn(&str, usize, &str) -> Result<()>,
    ) -> Result<()> {
        let u = &mut dqn.update;
        if let Some(v) = &self.learning_rate {
            u.adam.learning_rate = at.positive(v, "learning_rate", 1.0)? as f32;
        }
        if let Some(v) = &self.gamma {
            u.gamma = at.unit(v, "gamma")? as f32;
        }
        if let Some(v) = &self.target_update {
            u.target = at.target_update(v)?;
        }
        if let Some(v) = &self.huber_delta {
            u.huber_delta = at.positive(v, "huber_delta", f64::INFINITY)? as f32;
        }
        if let Some(v) = &self.double_dqn {
            u.double = *v.get_ref();
        }
        if let Some(v) = &self.exploration {
            dqn.exploration =
                at.choice(v, "exploration", &["boltzmann", "epsilon_greedy"], |name| match name {
                    "boltzmann" => Some(DiscreteExploration::default()),
                    _ => Some(DiscreteExploration::EpsilonGreedy { start: 1.0, end: 0.05, steps: 10_000 }),
                })?;
        }
        match &mut dqn.exploration {
            DiscreteExploration::Boltzmann { tau, clip } => {
                if let Some(v) = &self.boltzmann_tau {
                    *tau = at.positive(v, "boltzmann_tau", 1e6)?;
                }
                if let Some(v) = &self.q_clip {
                    *clip = at.positive(v, "q_clip", 1e6)?;
                }
                for (key, span) in present_keys!(self, epsilon, epsilon_steps) {
                    misplaced(key, span, "exploration epsilon_greedy")?;
                }
            }
            DiscreteExploration::EpsilonGreedy { start, end, steps } => {
                if let Some(v) = &self.epsilon {
                    (*start, *end) = at.epsilon(v)?;
                }
                if let Some(v) = &self.epsilon_steps {
                    *steps = at.count(v, "epsilon_steps", 1, 1_000_000_000)?;
                }
                for (key, span) in present_keys!(self, boltzmann_tau, q_clip) {
                    misplaced(key, span, "exploration boltzmann")?;
                }
            }
        }
        Ok(())
    }

    fn apply_ddpg(&self, ddpg: &mut DdpgSettings, at: &Locator, strict: bool) -> Result<()> {
        let u = &mut ddpg.update;
        if let Some(v) = &self.learning_rate {
            let rate = at.positive(v, "learning_rate", 1.0)? as f32;
            (u.actor_adam.learning_rate, u.critic_adam.learning_rate) = (rate, rate);
        }
        if let Some(v) = &self.gamma {
            u.gamma = at.unit(v, "gamma")? as f32;
        }
        if let Some(v) = &self.target_update {
            match at.target_update(v)? {
                TargetUpdate::Soft(tau) => u.tau = tau,
                // DQN's hard copies, left to the DQN tasks of dql-transfer.
                TargetUpdate::Hard(_) if !strict => {}
                TargetUpdate::Hard(_) => {
                    return Err(at.at(
                        v,
                        "target_update",
                        "must be a soft update rate below 1 with algorithm ddpg",
                    ));
                }
            }
        }
        if let Some(v) = &self.huber_delta {
            u.huber_delta = at.positive(v, "huber_delta", f64::INFINITY)? as f32;
        }
        if let Some(v) = &self.clipnorm {
            let clip = at.positive(v, "clipnorm", f64::INFINITY)?;
            let clip = clip.is_finite().then_some(clip as f32);
            (u.actor_adam.clipnorm, u.critic_adam.clipnorm) = (clip, clip);
        }
        if let Some(v) = &self.critic_hidden {
            ddpg.critic_hidden = at.hidden(v)?;
        }
        if let Some(v) = &self.actor_warmup {
            ddpg.actor_warmup = at.count(v, "actor_warmup", 0, 1_000_000_000)?;
        }
        if let Some(v) = &self.ou_theta {
            ddpg.noise_theta = at.range(v, "ou_theta", 0.0, 1e3)?;
        }
        if let Some(v) = &self.ou_sigma {
            ddpg.noise_sigma = at.range(v, "ou_sigma", 0.0, 1e3)?;
        }
        if let Some(v) = &self.ou_dt {
            ddpg.noise_dt = at.positive(v, "ou_dt", 1e3)?;
        }
        Ok(())
    }

    /// Applies `dql-transfer`'s own keys present to `t` (`source` names a task: the caller
    /// resolves it); `freeze` is the key sequential transfer shares.
    pub(crate) fn apply_transfer(
        &self,
        t: &mut TransferSettings,
        freeze: Option<&Spanned<bool>>,
        layers: usize,
        at: &Locator,
    ) -> Result<()> {
        if let Some(v) = &self.source_steps {
            t.source_steps = at.count(v, "source_steps", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.target_steps {
            t.target_steps = at.count(v, "target_steps", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.transfer_layers {
            t.layers = at.count(v, "transfer_layers", 0, layers as i64)?;
        }
        if let Some(v) = freeze {
            t.freeze = *v.get_ref();
        }
        Ok(())
    }
}
