//! mfea-rl: evolutionary multitask reinforcement learning with a Multifactorial Evolutionary
//! Algorithm, reproducing the MFEA deep-Q-learning paper on Gymnasium's classic control tasks,
//! with every decision recorded for offline audit and replay.
//!
//! Data flows one way: a pipeline file ([`config`]) drives the engine ([`mfea`]), which
//! evaluates genomes ([`eval`], on [`policy`] networks in [`env`](mod@env) physics, or in any Gymnasium
//! environment through the worker processes of [`bridge`]) and reports to
//! observers, one of which records the MCAP log ([`log`]); [`evolve`], [`replay`] and
//! [`analyse`] are the three stages, and [`pipeline`] runs them in sequence. [`simulate`] and
//! [`bench`](mod@bench) are audit and measurement tools; [`export`] writes policies as ONNX models or
//! safetensors for other tools; [`rng`] holds the one RNG and seed derivation;
//! [`fsutil`] writes output files atomically and locks run folders; `footprint` estimates what a
//! stage needs before it starts; [`interrupt`] turns Ctrl-C into a clean stop. [`engine`] is
//! the seam every learner plugs into: the evolutionary ones ([`mfea`]) and the gradient ones
//! ([`learn`]: DQN, DDPG, traditional transfer learning). The modules `env`, `policy`,
//! `engine`, `mfea` and `learn` never touch files; `eval` neither, but a Gymnasium task's
//! episodes run in worker processes through [`bridge`].

// First, so that its `with_env!` dispatch over every built-in environment is in scope below.
#[macro_use]
pub mod env;
pub mod analyse;
pub mod bench;
pub mod bridge;
pub mod config;
mod detmath;
pub mod engine;
mod error;
pub mod eval;
pub mod evolve;
pub mod export;
pub(crate) mod footprint;
pub mod fsutil;
pub mod functions;
pub mod interrupt;
pub mod learn;
pub mod log;
pub mod mfea;
mod names;
pub mod pipeline;
pub mod policy;
pub mod render;
pub mod replay;
pub mod rng;
pub mod run_folder;
pub mod shard;
pub mod simulate;
pub mod vecmath;
pub mod vector;

pub use error::{Error, Result};
