//! The DQN update as keras-rl 0.4.2 computes it for the paper's authors: for a batch of
//! transitions, the target `y = r + gamma * Q_target(s', a')` (no bootstrap where the
//! transition is terminal), with `a'` the online network's greedy action (double DQN) or the
//! target network's own maximum; the loss is the Huber loss of `Q(s, a) - y` on the taken
//! action only (an infinite `huber_delta`, keras-rl's default, makes it half the squared
//! error), summed over actions and averaged over the batch; one Adam step; then the target
//! network follows (softly after every update, or copied every N updates).
//!
//! Not here: acting, exploration and when to update (the training loop decides).

use nalgebra::DMatrix;

use crate::engine::UpdateSummary;

use super::adam::{Adam, AdamOptions};
use super::exploration::argmax;
use super::memory::Batch;
use super::nets::Network;

/// How the target network follows the online one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetUpdate {
    /// After every update: `target = (1 - tau) target + tau online` (keras-rl's
    /// `target_model_update < 1`; the paper's code: 0.01).
    Soft(f32),
    /// A copy every this many updates (keras-rl's `target_model_update >= 1`).
    Hard(u64),
}

/// The update's settings; the default is the paper's code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnOptions {
    pub gamma: f32,
    /// Double DQN: the online network picks the next action, the target network values it.
    pub double: bool,
    /// Where the Huber loss turns from quadratic to linear; infinite: always quadratic.
    pub huber_delta: f32,
    pub target: TargetUpdate,
    pub adam: AdamOptions,
}

impl Default for DqnOptions {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            double: true,
            huber_delta: f32::INFINITY,
            target: TargetUpdate::Soft(0.01),
            adam: AdamOptions::default(),
        }
    }
}

/// The networks and optimiser state of a DQN learner.
#[derive(Debug, Clone, PartialEq)]
pub struct DqnUpdate {
    pub online: Network,
    pub target: Network,
    pub adam: Adam,
    pub options: DqnOptions,
    /// Updates made so far.
    pub updates: u64,
}

/// The Huber loss of an error and its derivative.
pub(super) fn huber(error: f32, delta: f32) -> (f32, f32) {
    if error.abs() <= delta {
        (0.5 * error * error, error)
    } else {
        (delta * (error.abs() - 0.5 * delta), delta * error.signum())
    }
}

/// The first index of each column's largest value (numpy's `argmax`).
fn argmax_columns(q: &DMatrix<f32>) -> Vec<usize> {
    q.column_iter().map(|c| argmax(c.as_slice())).collect()
}

impl DqnUpdate {
    /// A learner starting from `online`, its target network a copy.
    pub fn new(online: Network, options: DqnOptions) -> Self {
        let adam = Adam::new(&online, options.adam);
        Self { target: online.clone(), online, adam, options, updates: 0 }
    }

    /// One update on `batch` (its actions: one row of action indices).
    pub fn update(&mut self, batch: &Batch) -> UpdateSummary {
        let o = self.options;
        let size = batch.rewards.len();
        let next_target = self.target.forward(&batch.next_observations);
        let next_actions = if o.double {
            argmax_columns(&self.online.forward(&batch.next_observations))
        } else {
            argmax_columns(&next_target)
        };
        let (q, tape) = self.online.forward_tape(&batch.observations);
        let mut d_q = DMatrix::zeros(q.nrows(), size);
        let mut loss = 0.0;
        for c in 0..size {
            let action = batch.actions[(0, c)] as usize;
            let bootstrap = if batch.terminal[c] { 0.0 } else { o.gamma * next_target[(next_actions[c], c)] };
            let (l, slope) = huber(q[(action, c)] - (batch.rewards[c] + bootstrap), o.huber_delta);
            loss += l;
            d_q[(action, c)] = slope / size as f32;
        }
        let mean_q = q.column_iter().map(|c| c.max()).sum::<f32>() / size as f32;
        let gradients = self.online.gradients(&tape, &d_q);
        let gradient_norm = self.adam.step(&mut self.online, &gradients);
        self.updates += 1;
        match o.target {
            TargetUpdate::Soft(tau) => self.target.blend_towards(&self.online, tau),
            TargetUpdate::Hard(every) if self.updates.is_multiple_of(every) => {
                self.target = self.online.clone()
            }
            TargetUpdate::Hard(_) => {}
        }
        UpdateSummary { loss: loss / size as f32, mean_q, gradient_norm }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gradient::ReplayMemory;
    use crate::rng::rng_for;

    /// Two states, two actions, gamma 0.9, Q* by hand:
    /// s0: a0 -> s1 (r 0), a1 -> end (r 1); s1: a0 -> end (r 2), a1 -> s0 (r 0).
    /// V(s1) = max(2, 0.9 V(s0)) = 2, so Q*(s0) = [1.8, 1] and Q*(s1) = [2, 0.9 * 1.8 = 1.62].
    fn two_state_memory() -> ReplayMemory {
        let (s0, s1) = ([1.0, 0.0], [0.0, 1.0]);
        let mut memory = ReplayMemory::new(1000, 2, 1);
        for _ in 0..50 {
            memory.push(&s0, &[0.0], 0.0, &s1, false);
            memory.push(&s0, &[1.0], 1.0, &s0, true);
            memory.push(&s1, &[0.0], 2.0, &s1, true);
            memory.push(&s1, &[1.0], 0.0, &s0, false);
        }
        memory
    }

    fn learned_q(double: bool, target: TargetUpdate) -> DMatrix<f32> {
        let mut rng = rng_for(4);
        let options = DqnOptions {
            gamma: 0.9,
            double,
            target,
            adam: AdamOptions { learning_rate: 5e-3, ..AdamOptions::default() },
            ..DqnOptions::default()
        };
        let mut dqn = DqnUpdate::new(Network::glorot_uniform(&[2, 16, 16, 2], &mut rng), options);
        let memory = two_state_memory();
        for _ in 0..4000 {
            dqn.update(&memory.sample(32, &mut rng));
        }
        dqn.online.forward(&DMatrix::identity(2, 2))
    }

    #[test]
    fn the_update_converges_to_the_hand_computed_optimal_q_values() {
        let optimal = DMatrix::from_column_slice(2, 2, &[1.8, 1.0, 2.0, 1.62]);
        for (double, target) in [
            (true, TargetUpdate::Soft(0.01)),
            (false, TargetUpdate::Soft(0.01)),
            (true, TargetUpdate::Hard(100)),
        ] {
            let q = learned_q(double, target);
            let worst = (&q - &optimal).abs().max();
            assert!(worst < 1e-3, "double {double}, {target:?}: Q = {q}, Q* = {optimal}");
        }
    }

    #[test]
    fn the_loss_is_half_the_squared_error_on_the_taken_action_or_huber_past_delta() {
        assert_eq!(huber(3.0, f32::INFINITY), (4.5, 3.0));
        assert_eq!(huber(-3.0, 1.0), (2.5, -1.0));
        assert_eq!(huber(0.5, 1.0), (0.125, 0.5));
        // A batch of one terminal transition: loss = 0.5 (Q(s, 1) - r)^2, only action 1 moves.
        let net = Network::glorot_uniform(&[2, 4, 3], &mut rng_for(2));
        let mut dqn = DqnUpdate::new(net.clone(), DqnOptions::default());
        let batch = Batch {
            observations: DMatrix::from_column_slice(2, 1, &[0.3, -0.7]),
            actions: DMatrix::from_element(1, 1, 1.0),
            rewards: vec![2.0],
            next_observations: DMatrix::from_column_slice(2, 1, &[0.0, 0.0]),
            terminal: vec![true],
        };
        let q = net.forward(&batch.observations);
        let summary = dqn.update(&batch);
        assert!((summary.loss - 0.5 * (q[(1, 0)] - 2.0).powi(2)).abs() < 1e-6);
        assert!((summary.mean_q - q.max()).abs() < 1e-6);
        let last = net.layers.len() - 1;
        let (before, after) = (&net.layers[last], &dqn.online.layers[last]);
        assert_eq!(before.weights.row(0), after.weights.row(0), "untaken actions get no gradient");
        assert_eq!(before.weights.row(2), after.weights.row(2));
        assert_ne!(before.weights.row(1), after.weights.row(1));
    }

    #[test]
    fn double_dqn_values_the_online_networks_choice_with_the_target_network() {
        let mut rng = rng_for(8);
        let online = Network::glorot_uniform(&[2, 3], &mut rng);
        let mut dqn = DqnUpdate::new(online, DqnOptions { gamma: 1.0, ..DqnOptions::default() });
        dqn.target = Network::glorot_uniform(&[2, 3], &mut rng);
        let next = DMatrix::from_column_slice(2, 1, &[1.0, 0.5]);
        let choice = argmax_columns(&dqn.online.forward(&next))[0];
        let value = dqn.target.forward(&next)[(choice, 0)];
        let batch = Batch {
            observations: DMatrix::from_column_slice(2, 1, &[0.2, 0.1]),
            actions: DMatrix::from_element(1, 1, 0.0),
            rewards: vec![0.0],
            next_observations: next,
            terminal: vec![false],
        };
        let q = dqn.online.forward(&batch.observations)[(0, 0)];
        let summary = dqn.update(&batch);
        assert!(
            (summary.loss - 0.5 * (q - value).powi(2)).abs() < 1e-6,
            "{} {}",
            summary.loss,
            0.5 * (q - value).powi(2)
        );
    }
}
