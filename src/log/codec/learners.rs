//! The learners' options inside the `/run` message: DQN's and DDPG's, a gradient learner's
//! (`Learner`), and mfea-dql's learners', both ways.

use super::super::proto;
use crate::learn::gradient::{DiscreteExploration, TargetUpdate};
use crate::learn::{
    DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, MultitaskSettings, TrainingSettings,
    TransferSettings,
};
use crate::mfea::{HYBRID_NAME, HybridSettings};

impl From<&DqnSettings> for proto::DqnOptions {
    fn from(dqn: &DqnSettings) -> Self {
        let u = &dqn.update;
        let (target_soft, target_hard_every) = match u.target {
            TargetUpdate::Soft(tau) => (tau as f64, 0),
            TargetUpdate::Hard(every) => (0.0, every),
        };
        let mut options =
            proto::DqnOptions { double_dqn: u.double, target_soft, target_hard_every, ..Default::default() };
        match dqn.exploration {
            DiscreteExploration::Boltzmann { tau, clip } => {
                options.exploration = "boltzmann".into();
                (options.boltzmann_tau, options.q_clip) = (tau, clip);
            }
            DiscreteExploration::EpsilonGreedy { start, end, steps } => {
                options.exploration = "epsilon_greedy".into();
                (options.epsilon_start, options.epsilon_end, options.epsilon_steps) = (start, end, steps);
            }
        }
        options
    }
}

impl From<&DdpgSettings> for proto::DdpgOptions {
    fn from(ddpg: &DdpgSettings) -> Self {
        let u = &ddpg.update;
        proto::DdpgOptions {
            tau: u.tau as f64,
            clipnorm: u.critic_adam.clipnorm.map_or(0.0, f64::from),
            critic_hidden: ddpg.critic_hidden.iter().map(|&h| h as u32).collect(),
            actor_warmup: ddpg.actor_warmup,
            ou_theta: ddpg.noise_theta,
            ou_sigma: ddpg.noise_sigma,
            ou_dt: ddpg.noise_dt,
        }
    }
}

impl From<&GradientSettings> for proto::Learner {
    fn from(g: &GradientSettings) -> Self {
        use proto::learner::Options;
        let t = &g.training;
        let (learning_rate, gamma, huber_delta, options) = match &g.algorithm {
            GradientAlgorithm::Dqn(dqn) => {
                let u = &dqn.update;
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Dqn(proto::DqnOptions::from(dqn)))
            }
            GradientAlgorithm::Ddpg(ddpg) => {
                let u = &ddpg.update;
                (
                    u.critic_adam.learning_rate,
                    u.gamma,
                    u.huber_delta,
                    Options::Ddpg(proto::DdpgOptions::from(ddpg)),
                )
            }
            GradientAlgorithm::Transfer(transfer) => {
                let u = &transfer.dqn.update;
                let (ddpg_learning_rate, ddpg_gamma, ddpg_huber_delta) = ddpg_rates(&transfer.ddpg);
                let options = proto::TransferOptions {
                    source: transfer.source as u32,
                    source_steps: transfer.source_steps,
                    target_steps: transfer.target_steps,
                    layers: transfer.layers as u32,
                    freeze: transfer.freeze,
                    dqn: Some(proto::DqnOptions::from(&transfer.dqn)),
                    ddpg: Some(proto::DdpgOptions::from(&transfer.ddpg)),
                    ddpg_memory: transfer.ddpg_memory as u64,
                    ddpg_learning_rate,
                    ddpg_gamma,
                    ddpg_huber_delta,
                };
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Transfer(options))
            }
            GradientAlgorithm::Multitask(m) => {
                let u = &m.dqn.update;
                let (ddpg_learning_rate, ddpg_gamma, ddpg_huber_delta) = ddpg_rates(&m.ddpg);
                let options = proto::MultitaskOptions {
                    shared_trunk: m.shared_trunk,
                    dqn: Some(proto::DqnOptions::from(&m.dqn)),
                    ddpg: Some(proto::DdpgOptions::from(&m.ddpg)),
                    ddpg_memory: m.ddpg_memory as u64,
                    ddpg_learning_rate,
                    ddpg_gamma,
                    ddpg_huber_delta,
                };
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Multitask(options))
            }
        };
        proto::Learner {
            steps: t.steps,
            memory: t.memory as u64,
            warmup: t.warmup,
            batch: t.batch as u32,
            train_interval: t.train_interval,
            gradient_steps: t.gradient_steps,
            truncation_is_terminal: t.truncation_is_terminal,
            eval_every: t.eval_every,
            log_every: t.log_every,
            learning_rate: learning_rate as f64,
            gamma: gamma as f64,
            huber_delta: huber_delta as f64,
            options: Some(options),
        }
    }
}

/// DQN's options from their message and the shared (rate, gamma, Huber delta).
fn dqn_from_proto(
    o: &proto::DqnOptions,
    (rate, gamma, delta): (f32, f32, f32),
) -> std::result::Result<DqnSettings, String> {
    let mut dqn = DqnSettings::default();
    let u = &mut dqn.update;
    (u.adam.learning_rate, u.gamma, u.huber_delta, u.double) = (rate, gamma, delta, o.double_dqn);
    u.target = match o.target_hard_every {
        0 => TargetUpdate::Soft(o.target_soft as f32),
        every => TargetUpdate::Hard(every),
    };
    dqn.exploration = match o.exploration.as_str() {
        "boltzmann" => DiscreteExploration::Boltzmann { tau: o.boltzmann_tau, clip: o.q_clip },
        "epsilon_greedy" => DiscreteExploration::EpsilonGreedy {
            start: o.epsilon_start,
            end: o.epsilon_end,
            steps: o.epsilon_steps,
        },
        other => return Err(format!("unknown exploration `{other}`")),
    };
    Ok(dqn)
}

/// The (rate, gamma, Huber delta) of DDPG's optimisers, which the options of a learner that
/// trains DDPG beside DQN (dql-transfer, multitask-dql, mfea-dql) write apart from DQN's.
fn ddpg_rates(ddpg: &DdpgSettings) -> (f64, f64, f64) {
    let u = &ddpg.update;
    (u.critic_adam.learning_rate as f64, u.gamma as f64, u.huber_delta as f64)
}

/// DDPG's options from their message and the (rate, gamma, Huber delta) of its optimisers.
fn ddpg_from_proto(o: &proto::DdpgOptions, (rate, gamma, delta): (f32, f32, f32)) -> DdpgSettings {
    let mut ddpg = DdpgSettings::default();
    let u = &mut ddpg.update;
    (u.gamma, u.huber_delta, u.tau) = (gamma, delta, o.tau as f32);
    let clip = (o.clipnorm > 0.0).then_some(o.clipnorm as f32);
    for adam in [&mut u.actor_adam, &mut u.critic_adam] {
        (adam.learning_rate, adam.clipnorm) = (rate, clip);
    }
    ddpg.critic_hidden = o.critic_hidden.iter().map(|&h| h as usize).collect();
    ddpg.actor_warmup = o.actor_warmup;
    (ddpg.noise_theta, ddpg.noise_sigma, ddpg.noise_dt) = (o.ou_theta, o.ou_sigma, o.ou_dt);
    ddpg
}

impl From<&HybridSettings> for proto::Learner {
    fn from(h: &HybridSettings) -> Self {
        let u = &h.dqn.update;
        let (ddpg_learning_rate, ddpg_gamma, ddpg_huber_delta) = ddpg_rates(&h.ddpg);
        let options = proto::HybridOptions {
            updates_per_generation: h.updates_per_generation,
            memory_per_generation: h.memory_per_generation,
            migration_period: h.migration_period,
            refine: h.refine as u32,
            refine_steps: h.refine_steps,
            lamarckian: h.lamarckian,
            shared_trunk: h.shared_trunk,
            dqn: Some(proto::DqnOptions::from(&h.dqn)),
            ddpg: Some(proto::DdpgOptions::from(&h.ddpg)),
            ddpg_memory: h.ddpg_memory as u64,
            ddpg_learning_rate,
            ddpg_gamma,
            ddpg_huber_delta,
        };
        proto::Learner {
            memory: h.memory as u64,
            batch: h.batch as u32,
            truncation_is_terminal: h.truncation_is_terminal,
            log_every: h.log_every,
            learning_rate: u.adam.learning_rate as f64,
            gamma: u.gamma as f64,
            huber_delta: u.huber_delta as f64,
            options: Some(proto::learner::Options::Hybrid(options)),
            ..Default::default()
        }
    }
}

impl TryFrom<&proto::Learner> for HybridSettings {
    type Error = String;

    fn try_from(l: &proto::Learner) -> std::result::Result<Self, String> {
        let Some(proto::learner::Options::Hybrid(o)) = &l.options else {
            return Err(format!("the learner options are not those of algorithm `{HYBRID_NAME}`"));
        };
        let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
            return Err(format!("the {HYBRID_NAME} options lack DQN's or DDPG's"));
        };
        let shared = (l.learning_rate as f32, l.gamma as f32, l.huber_delta as f32);
        let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
        let settings = HybridSettings {
            memory: l.memory as usize,
            ddpg_memory: o.ddpg_memory as usize,
            batch: l.batch as usize,
            log_every: l.log_every,
            truncation_is_terminal: l.truncation_is_terminal,
            updates_per_generation: o.updates_per_generation,
            memory_per_generation: o.memory_per_generation,
            migration_period: o.migration_period,
            refine: o.refine as usize,
            refine_steps: o.refine_steps,
            lamarckian: o.lamarckian,
            shared_trunk: o.shared_trunk,
            dqn: dqn_from_proto(dqn, shared)?,
            ddpg: ddpg_from_proto(ddpg, ddpg_shared),
        };
        settings.validate().map_err(|e| e.to_string())?;
        Ok(settings)
    }
}

pub(super) fn learner_from_proto(
    algorithm: GradientAlgorithm,
    l: &proto::Learner,
) -> std::result::Result<GradientSettings, String> {
    use proto::learner::Options;
    let training = TrainingSettings {
        steps: l.steps,
        memory: l.memory as usize,
        warmup: l.warmup,
        batch: l.batch as usize,
        train_interval: l.train_interval,
        gradient_steps: l.gradient_steps,
        truncation_is_terminal: l.truncation_is_terminal,
        eval_every: l.eval_every,
        log_every: l.log_every,
    };
    training.validate().map_err(|e| e.to_string())?;
    let shared = (l.learning_rate as f32, l.gamma as f32, l.huber_delta as f32);
    let mismatch = || format!("the learner options are not those of algorithm `{}`", algorithm.name());
    // Every learner by name (the compiler asks for a new one), then its options' kind.
    let algorithm = match &algorithm {
        GradientAlgorithm::Dqn(_) => {
            let Some(Options::Dqn(o)) = &l.options else { return Err(mismatch()) };
            GradientAlgorithm::Dqn(dqn_from_proto(o, shared)?)
        }
        GradientAlgorithm::Ddpg(_) => {
            let Some(Options::Ddpg(o)) = &l.options else { return Err(mismatch()) };
            GradientAlgorithm::Ddpg(ddpg_from_proto(o, shared))
        }
        GradientAlgorithm::Transfer(_) => {
            let Some(Options::Transfer(o)) = &l.options else { return Err(mismatch()) };
            let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
                return Err("the dql-transfer options lack DQN's or DDPG's".into());
            };
            let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
            GradientAlgorithm::Transfer(Box::new(TransferSettings {
                source: o.source as usize,
                source_steps: o.source_steps,
                target_steps: o.target_steps,
                layers: o.layers as usize,
                freeze: o.freeze,
                dqn: dqn_from_proto(dqn, shared)?,
                ddpg: ddpg_from_proto(ddpg, ddpg_shared),
                ddpg_memory: o.ddpg_memory as usize,
            }))
        }
        GradientAlgorithm::Multitask(_) => {
            let Some(Options::Multitask(o)) = &l.options else { return Err(mismatch()) };
            let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
                return Err("the multitask-dql options lack DQN's or DDPG's".into());
            };
            let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
            GradientAlgorithm::Multitask(Box::new(MultitaskSettings {
                shared_trunk: o.shared_trunk,
                dqn: dqn_from_proto(dqn, shared)?,
                ddpg: ddpg_from_proto(ddpg, ddpg_shared),
                ddpg_memory: o.ddpg_memory as usize,
            }))
        }
    };
    Ok(GradientSettings { training, algorithm })
}
