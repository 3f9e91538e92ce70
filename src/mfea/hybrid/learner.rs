//! A task's gradient learner inside mfea-dql: its networks, replay memory and stream, its
//! updates; and how a learned network is brought into the search space's range.
//!
//! Pure: every draw from the learner's stream.

use crate::engine::UpdateEvent;
use crate::learn::gradient::{DdpgUpdate, DqnUpdate, Network, ReplayMemory};
use crate::rng::Rng;

/// One task's networks and optimiser state.
#[allow(clippy::large_enum_variant)]
pub(super) enum Model {
    Dqn(DqnUpdate),
    Ddpg(DdpgUpdate),
}

/// One task's learner, its memory and its stream.
pub(super) struct TaskLearner {
    pub(super) model: Model,
    pub(super) memory: ReplayMemory,
    pub(super) rng: Rng,
    pub(super) updates: u64,
    /// The id of its last snapshot in the log.
    pub(super) snapshot: Option<u64>,
    /// An update of it was not finite: it trains no more (the run ends this generation).
    pub(super) diverged: bool,
}

impl TaskLearner {
    /// The network that would act: DQN's online network, DDPG's actor.
    pub(super) fn policy(&self) -> &Network {
        match &self.model {
            Model::Dqn(u) => &u.online,
            Model::Ddpg(u) => &u.actor,
        }
    }

    pub(super) fn policy_mut(&mut self) -> &mut Network {
        match &mut self.model {
            Model::Dqn(u) => &mut u.online,
            Model::Ddpg(u) => &mut u.actor,
        }
    }

    /// `count` updates on batches of `batch` from the memory (none while it is empty); the
    /// reported ones (every `log_every`-th) are returned.
    /// A DDPG actor is projected into `range` after each step.
    pub(super) fn train(
        &mut self,
        task: usize,
        (count, batch, step, log_every): (u64, usize, u64, u64),
        range: (f32, f32),
    ) -> Vec<UpdateEvent> {
        let mut reported = Vec::new();
        if self.memory.is_empty() || self.diverged {
            return reported;
        }
        for _ in 0..count {
            let sample = self.memory.sample(batch, &mut self.rng);
            self.updates += 1;
            let number = self.updates;
            let event = match &mut self.model {
                Model::Dqn(u) => {
                    UpdateEvent::Dqn { task, number, step, summary: u.update(&sample), exploration: 0.0 }
                }
                Model::Ddpg(u) => {
                    let summary = u.update(&sample, true);
                    project(&mut u.actor, range);
                    UpdateEvent::Ddpg { task, number, step, summary, exploration: 0.0 }
                }
            };
            // The update that diverged is reported whatever `log_every` says, and ends training.
            let diverged = event.non_finite().is_some();
            if number.is_multiple_of(log_every) || diverged {
                reported.push(event);
            }
            if diverged {
                self.diverged = true;
                break;
            }
        }
        reported
    }
}

/// Rescales a ReLU network into `[-bound, bound]` where that keeps what it does (see the module
/// docs); `argmax_output`: the output layer may be scaled too. Where it may not (a continuous
/// action), the layers' largest weights are first balanced to their geometric mean: layer l's
/// weights times `r_l = mean / max|W_l|` and its biases times the product of `r_1..r_l`, which
/// with the product of every `r_l` being 1 leaves the outputs as they were.
pub fn fit_to_range(network: &Network, bound: f32, argmax_output: bool) -> Network {
    let mut fitted = network.clone();
    let inside = |n: &Network| {
        n.layers.iter().all(|l| l.weights.iter().chain(l.bias.iter()).all(|w| w.abs() <= bound))
    };
    if inside(&fitted) {
        return fitted;
    }
    let last = fitted.layers.len() - 1;
    let largest_weight =
        |layer: &crate::learn::gradient::Dense| layer.weights.iter().fold(0.0f32, |m, w| m.max(w.abs()));
    let maxima: Vec<f64> = fitted.layers.iter().map(|l| largest_weight(l) as f64).collect();
    if !argmax_output && maxima.iter().all(|m| m.is_finite() && *m > 0.0) {
        let mean = (maxima.iter().map(|m| m.ln()).sum::<f64>() / maxima.len() as f64).exp();
        let mut product = 1.0f64;
        for (layer, largest) in fitted.layers.iter_mut().zip(&maxima) {
            let r = mean / largest;
            product *= r;
            layer.weights *= r as f32;
            layer.bias *= product as f32;
        }
    }
    let mut carried = 1.0f32;
    for (l, layer) in fitted.layers.iter_mut().enumerate() {
        layer.weights *= carried;
        carried = 1.0;
        if l < last || argmax_output {
            let largest = layer.weights.iter().chain(layer.bias.iter()).fold(0.0f32, |m, w| m.max(w.abs()));
            if largest > bound && largest.is_finite() {
                let c = largest / bound;
                layer.weights /= c;
                layer.bias /= c;
                carried = c;
            }
        }
    }
    fitted
}

/// Clamps every weight and bias of `network` into `[lo, hi]`: a continuous task's actor is
/// kept inside the search space after every step (projected gradient descent), so that it
/// encodes into genes exactly; argmax tasks need not be (see [`fit_to_range`]).
pub(super) fn project(network: &mut Network, (lo, hi): (f32, f32)) {
    for layer in &mut network.layers {
        layer.weights.iter_mut().chain(layer.bias.iter_mut()).for_each(|w| *w = w.clamp(lo, hi));
    }
}
