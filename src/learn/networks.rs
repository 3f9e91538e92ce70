//! A learner's networks as it starts them: Keras' initialisation, the layers `dql-transfer`
//! copies from its source, and the bounds DDPG keeps its actions in.
//!
//! Pure. Not here: training them (see `train`).

use super::gradient::{ActionBounds, Network};
use crate::env::{GymActions, GymSpaces, GymTask, Runner, TaskSpec};
use crate::policy::NetworkShape;
use crate::rng::Rng;

/// Copies the first `layers` layers of `source` into `target` as the unified layout shares a
/// slot: each layer's parameters in order (weights row by row, then biases) fill the target
/// layer's in the same order as far as both go. Where the target's layer is larger (another
/// environment's first layer reads more inputs, its output layer has more actions), its
/// remaining parameters keep their own initial values; where it is smaller, it takes the
/// source's first ones.
pub fn copy_layers(source: &Network, target: &mut Network, layers: usize) {
    let flat = |d: &super::gradient::Dense| -> Vec<f32> {
        let (rows, cols) = d.weights.shape();
        (0..rows)
            .flat_map(|o| (0..cols).map(move |i| (o, i)))
            .map(|(o, i)| d.weights[(o, i)])
            .chain(d.bias.iter().copied())
            .collect()
    };
    for (from, to) in source.layers.iter().zip(target.layers.iter_mut()).take(layers) {
        let (values, (rows, cols)) = (flat(from), to.weights.shape());
        for (k, &v) in values.iter().enumerate().take(rows * cols + rows) {
            if k < rows * cols {
                to.weights[(k / cols, k % cols)] = v;
            } else {
                to.bias[k - rows * cols] = v;
            }
        }
    }
}

/// A task's networks as a gradient learner starts them, Glorot-uniform with zero biases
/// (Keras' initialisation), drawn from `rng` in this order: the policy of `shape`, then (with
/// `critic_hidden`, DDPG) the critic over [action, observation] with one output.
pub fn initial_networks(
    shape: &NetworkShape,
    critic_hidden: Option<&[usize]>,
    rng: &mut Rng,
) -> (Network, Option<Network>) {
    let widths = |inputs: usize, hidden: &[usize], outputs: usize| -> Vec<usize> {
        std::iter::once(inputs).chain(hidden.iter().copied()).chain([outputs]).collect()
    };
    let policy = Network::glorot_uniform(&widths(shape.inputs, &shape.hidden, shape.outputs), rng);
    let critic = critic_hidden
        .map(|hidden| Network::glorot_uniform(&widths(shape.outputs + shape.inputs, hidden, 1), rng));
    (policy, critic)
}

/// The bounds DDPG keeps its actions in on `spec`: a Gymnasium `Box`'s (infinite where it has
/// none); none on a built-in environment, whose DDPG is keras-rl's (unclipped actions, as the
/// paper's code).
pub fn action_bounds(spec: &TaskSpec) -> Option<ActionBounds> {
    match spec.runner() {
        Runner::Gymnasium(GymTask {
            spaces: GymSpaces { actions: GymActions::Box { low, high }, .. },
            ..
        }) => Some(ActionBounds {
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
        }),
        _ => None,
    }
}
