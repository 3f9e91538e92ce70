//! The gradient side: [`Network`] (batched forward and backward passes on nalgebra), [`Adam`]
//! (Keras' Adam, with Keras' global-norm clipping), [`ReplayMemory`], exploration
//! ([`DiscreteExploration`], [`OrnsteinUhlenbeck`]), and the DQN and DDPG updates
//! ([`DqnUpdate`], [`DdpgUpdate`]), as keras-rl configures them for the paper's authors; many
//! DQN learners' updates computed together, eight networks to a pack ([`update_together`]).
//!
//! Not here: environments and the training loop.

mod adam;
mod ddpg;
mod dqn;
mod exploration;
mod kernels;
mod memory;
mod nets;
mod pack;

pub use adam::{Adam, AdamOptions};
pub use ddpg::{ActionBounds, DdpgOptions, DdpgUpdate, act, actor_objective, critic_input};
pub use dqn::{DqnOptions, DqnUpdate, TargetUpdate, update_together};
pub use exploration::{DiscreteExploration, OrnsteinUhlenbeck, argmax};
pub use kernels::Level as KernelLevel;
#[cfg(test)]
pub(crate) use kernels::with_level as kernels_at;
pub use memory::{Batch, ReplayMemory};
pub use nets::{Dense, Gradients, Network, Tape};
