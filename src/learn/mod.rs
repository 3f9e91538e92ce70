//! Learning by gradient: the building blocks ([`gradient`]: dense networks with their backward
//! pass, Adam, the replay memory, exploration, the DQN and DDPG updates) and the two learners
//! made of them, DQN and DDPG, as learners of the engine (`train`). Pure: no I/O, every random
//! draw from an explicit [`Rng`](crate::rng::Rng).
//!
//! Not here: recording (the recorder observes these learners as it observes MFEA).

pub mod gradient;
mod train;

pub use train::{
    DdpgSettings, DqnSettings, GradientAlgorithm, GradientLearner, GradientSettings, TrainingEpisode,
    TrainingSettings, TrainingState, UpdateEvent,
};
