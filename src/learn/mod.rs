//! Learning by gradient: the building blocks the DQN and DDPG learners are made of
//! ([`gradient`]: dense networks with their backward pass, Adam, the replay memory,
//! exploration, the DQN and DDPG updates) and their training loops on the crate's environments
//! ([`train`]). Pure: no I/O, every random draw from an explicit [`Rng`](crate::rng::Rng).
//!
//! Not here yet: recording, resumption and the pipeline's learner seam (a DQN or DDPG run
//! cannot be asked for in a pipeline file yet). What is here is complete and tested on its own.

pub mod gradient;
pub mod train;
