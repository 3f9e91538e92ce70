//! Learning by gradient: the building blocks the DQN and DDPG learners are made of (dense
//! networks with their backward pass, the Adam optimiser, the replay memory) and the
//! double-DQN update. Pure: no I/O, every random draw from an explicit [`Rng`](crate::rng::Rng).
//!
//! Not here yet: the learners' loops over environments, their recording and resumption (the
//! engine's learner seam). What is here is complete and tested on its own.

pub mod gradient;
