//! Learning by gradient: the building blocks ([`gradient`]: dense networks with their backward
//! pass, Adam, the replay memory, exploration, the DQN and DDPG updates) and the learners made
//! of them, DQN, DDPG, the traditional transfer learning that chains them (`dql-transfer`) and
//! every task at once on a shared trunk (`multitask-dql`, `trunk`), as learners of the engine
//! (`train`), also many runs at once in lockstep (`together`). Pure: no I/O, every random draw from an explicit [`Rng`](crate::rng::Rng).
//!
//! Not here: recording (the recorder observes these learners as it observes MFEA).

mod agent;
pub mod gradient;
mod networks;
mod settings;
mod stepper;
mod together;
mod train;
mod trunk;

pub use networks::{action_bounds, copy_layers, initial_networks};
pub use settings::{
    CopiedLayers, DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, MultitaskSettings, Phase,
    TrainingSettings, TransferSettings,
};
pub use together::{TogetherRun, execute_together};
pub use train::{GradientLearner, TrainingState};
pub use trunk::SharedTrunk;
