//! mfea-rl: evolutionary multitask reinforcement learning with a Multifactorial Evolutionary
//! Algorithm, reproducing "MFEA for deep Q-learning" style experiments on Gymnasium's classic
//! control tasks, with every decision recorded for offline audit.
//!
//! The public surface: [`env`] (faithful physics and task specifications), [`rng`] (the one RNG
//! and seed derivation), [`simulate`] (open-loop audit runs), [`fsutil`] (safe output files) and
//! the [`Error`] type.

pub mod analyse;
pub mod bench;
pub mod config;
mod detmath;
pub mod env;
mod error;
pub mod eval;
pub mod evolve;
pub mod fsutil;
pub mod log;
pub mod mfea;
pub mod pipeline;
pub mod rng;
pub mod simulate;

pub use error::{Error, Result};
pub mod policy;
pub mod replay;
