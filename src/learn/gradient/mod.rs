//! The gradient side: [`Network`] (batched forward and backward passes on nalgebra), [`Adam`]
//! (Keras' Adam, with Keras' global-norm clipping), [`ReplayMemory`] and the DQN update
//! ([`DqnUpdate`]), as keras-rl configures them for the paper's authors.
//!
//! Not here: environments, exploration schedules and the training loop.

mod adam;
mod dqn;
mod memory;
mod nets;

pub use adam::{Adam, AdamOptions};
pub use dqn::{DqnOptions, DqnUpdate, TargetUpdate, UpdateSummary};
pub use memory::{Batch, ReplayMemory};
pub use nets::{Dense, Gradients, Network, Tape};
