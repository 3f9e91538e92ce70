//! The two learners inside the shared training loop: DQN (an explored action index, its online
//! network's updates) and DDPG (the actor's action with Ornstein-Uhlenbeck noise, the critic's
//! and the actor's updates). `dql-transfer` and `multitask-dql` train each task with the agent of
//! its action space.
//!
//! Pure: every draw from the run's stream. Not here: the loop (see `train`).

use nalgebra::DMatrix;

use super::gradient::{Batch, DdpgUpdate, DiscreteExploration, DqnUpdate, Network, OrnsteinUhlenbeck, act};
use crate::engine::{UpdateEvent, UpdateSummary};
use crate::rng::Rng;

/// One column of an observation.
fn column(obs: &[f32]) -> DMatrix<f32> {
    DMatrix::from_column_slice(obs.len(), 1, obs)
}

/// What differs between DQN and DDPG inside the shared loop. One lives per run, so the size
/// difference of the variants costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
pub(super) enum Agent {
    Dqn { update: DqnUpdate, exploration: DiscreteExploration },
    Ddpg { update: DdpgUpdate, noise: OrnsteinUhlenbeck, updates: u64, actor_warmup: u64 },
}

impl Agent {
    /// The explored action (DQN's action index, DDPG's components) and the numbers the replay
    /// memory keeps for it (the same as f32; with bounds, clipped as the environment executes it).
    pub(super) fn action(&mut self, obs: &[f32], step: u64, rng: &mut Rng) -> (Vec<f64>, Vec<f32>) {
        match self {
            Agent::Dqn { update, exploration } => {
                let q = update.online.forward(&column(obs));
                let a = exploration.choose(q.as_slice(), step, rng);
                (vec![a as f64], vec![a as f32])
            }
            Agent::Ddpg { update, noise, .. } => {
                let bounds = update.bounds.as_ref();
                let mu = act(&update.actor, &column(obs), bounds);
                let u: Vec<f64> = mu.iter().zip(noise.sample(rng)).map(|(&m, &n)| m as f64 + n).collect();
                // With bounds, the memory keeps the action the environment executed.
                let stored = match bounds {
                    Some(b) => {
                        u.iter().enumerate().map(|(k, &v)| (v as f32).max(b.low[k]).min(b.high[k])).collect()
                    }
                    None => u.iter().map(|&v| v as f32).collect(),
                };
                (u, stored)
            }
        }
    }

    /// A DQN update's event, once made (by [`DqnUpdate::update`] or with others).
    pub(super) fn dqn_updated(&self, task: usize, step: u64, summary: UpdateSummary) -> UpdateEvent {
        let Agent::Dqn { update, exploration } = self else { unreachable!("a DQN agent") };
        UpdateEvent::Dqn {
            task,
            number: update.updates,
            step,
            summary,
            exploration: exploration.parameter(step),
        }
    }

    pub(super) fn new_episode(&mut self) {
        if let Agent::Ddpg { noise, .. } = self {
            noise.reset();
        }
    }

    pub(super) fn update(&mut self, task: usize, batch: &Batch, step: u64) -> UpdateEvent {
        match self {
            Agent::Dqn { update, .. } => {
                let summary = update.update(batch);
                self.dqn_updated(task, step, summary)
            }
            Agent::Ddpg { update, noise, updates, actor_warmup } => {
                let summary = update.update(batch, step > *actor_warmup);
                *updates += 1;
                UpdateEvent::Ddpg { task, number: *updates, step, summary, exploration: noise.sigma }
            }
        }
    }

    /// The network that acts: DQN's online network, DDPG's actor.
    pub(super) fn policy(&self) -> &Network {
        match self {
            Agent::Dqn { update, .. } => &update.online,
            Agent::Ddpg { update, .. } => &update.actor,
        }
    }

    pub(super) fn policy_mut(&mut self) -> &mut Network {
        match self {
            Agent::Dqn { update, .. } => &mut update.online,
            Agent::Ddpg { update, .. } => &mut update.actor,
        }
    }
}
