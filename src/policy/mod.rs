//! Policies: the feed-forward networks that act in the environments, and the unified search
//! space (the paper's encoding) that maps one genome to every task's network.
//!
//! A network is f32 throughout (as the paper's Keras models) and is evaluated in one fixed,
//! documented order of operations, so a genome gives the same actions on every machine and for
//! any batch size or SIMD width:
//!
//! ```text
//! for each layer, for each output unit o:
//!     acc = 0.0;  for i in 0..inputs (ascending): acc = acc + w[o][i] * x[i]   (two roundings: no FMA)
//!     y[o] = activation(acc + b[o])          (the last layer is linear)
//! ```
//!
//! Batched evaluation ([`Mlp::forward_lanes`]) runs that same sequence in each of [`LANES`]
//! lanes; lanes never mix, so every lane equals the scalar [`Mlp::forward`] bit for bit.
//! Rust never contracts `a * b + c` into an FMA, so dispatching the batched kernel to wider
//! vector units (AVX2, AVX-512) changes speed only, never a result.
//!
//! Pure: no I/O. Not here: fitness (see `eval`).

mod layout;
mod mlp;
mod normaliser;
mod simd;

pub use layout::{GeneRange, LayerGenes, TaskLayout, UnifiedLayout};
pub use mlp::{Kernel, LaneBuffers, Mlp, tanh_f32};
pub use normaliser::InputNormaliser;
pub use simd::{LANES, Lanes};

#[cfg(test)]
use crate::env::EnvKind;
use crate::env::TaskSpec;
use crate::{Error, Result};

/// The hidden layers' activation; the output layer is always linear.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize)]
pub enum Activation {
    #[default]
    Relu,
    /// A deterministic rational approximation of tanh (see [`tanh_f32`]), not libm's.
    Tanh,
}

impl Activation {
    pub fn name(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
        }
    }

    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "relu" => Ok(Activation::Relu),
            "tanh" => Ok(Activation::Tanh),
            _ => Err(Error::InvalidSetting {
                name: "activation",
                value: name.to_string(),
                rule: "one of relu, tanh",
            }),
        }
    }
}

/// How a network's outputs become an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ActionRule {
    /// Greedy over Q-values: the index of the largest output, ties to the lowest index.
    Argmax,
    /// The outputs are the action itself (pendulum's torque, which the environment clips; a
    /// Gymnasium Box's components, which mfea-rl clips to the box).
    Identity,
}

impl ActionRule {
    pub(crate) fn for_task(task: &TaskSpec) -> Self {
        match task.discrete_actions() {
            Some(_) => ActionRule::Argmax,
            None => ActionRule::Identity,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ActionRule::Argmax => "argmax",
            ActionRule::Identity => "identity",
        }
    }

    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "argmax" => Ok(ActionRule::Argmax),
            "identity" => Ok(ActionRule::Identity),
            _ => Err(Error::InvalidSetting {
                name: "action",
                value: name.to_string(),
                rule: "argmax or identity",
            }),
        }
    }
}

/// A network's architecture: obs -> hidden... -> outputs.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct NetworkShape {
    pub inputs: usize,
    pub hidden: Vec<usize>,
    pub outputs: usize,
    pub activation: Activation,
}

/// The largest hidden layer we accept: far above anything useful here, low enough that a typo
/// cannot ask for gigabytes.
pub(crate) const MAX_LAYER_WIDTH: usize = 4096;

impl NetworkShape {
    /// The network for an environment: its observation in, one output per discrete action (or
    /// one torque).
    #[cfg(test)]
    pub(crate) fn for_env(kind: EnvKind, hidden: &[usize], activation: Activation) -> Result<Self> {
        Self::with_ends(kind.obs_dim(), kind.discrete_actions().map_or(1, |n| n as usize), hidden, activation)
    }

    /// The network for a task of any environment, built-in or Gymnasium. A function task's
    /// "network" has no inputs and no hidden layers: its one layer's biases are the decision
    /// variables, which is how the unified layout lays them out (one shared slot); nothing
    /// ever evaluates it as a network.
    pub(crate) fn for_task(task: &TaskSpec, hidden: &[usize], activation: Activation) -> Result<Self> {
        match task.function_task() {
            Some(function) => Ok(Self { inputs: 0, hidden: Vec::new(), outputs: function.dim, activation }),
            None => Self::with_ends(task.obs_dim(), task.outputs(), hidden, activation),
        }
    }

    fn with_ends(inputs: usize, outputs: usize, hidden: &[usize], activation: Activation) -> Result<Self> {
        if let Some(&bad) = hidden.iter().find(|&&w| w == 0 || w > MAX_LAYER_WIDTH) {
            return Err(Error::InvalidSetting {
                name: "hidden",
                value: format!("{hidden:?} (a layer of {bad})"),
                rule: "layer widths from 1 to 4096",
            });
        }
        Ok(Self { inputs, hidden: hidden.to_vec(), outputs, activation })
    }

    /// `(inputs, outputs)` of every layer, first to last.
    pub fn layers(&self) -> Vec<(usize, usize)> {
        let widths: Vec<usize> =
            std::iter::once(self.inputs).chain(self.hidden.iter().copied()).chain([self.outputs]).collect();
        widths.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// Parameters of each layer: weights then biases, `inputs * outputs + outputs`.
    pub(crate) fn layer_params(&self) -> Vec<usize> {
        self.layers().iter().map(|&(i, o)| i * o + o).collect()
    }
}
/// Greedy choice; ties go to the lowest index (numpy's `argmax`).
#[inline]
pub fn argmax(n: usize, y: impl Fn(usize) -> f32) -> u32 {
    let mut best = 0;
    for o in 1..n {
        if y(o) > y(best) {
            best = o;
        }
    }
    best as u32
}
