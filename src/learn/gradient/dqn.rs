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
use rayon::prelude::*;

use crate::engine::UpdateSummary;

use super::adam::{Adam, AdamOptions};
use super::exploration::argmax;
use super::kernels::PACK;
use super::memory::Batch;
use super::nets::{Gradients, Network};
use super::pack::{Pack, interleave, lane_matrix, shape_of};

/// How the target network follows the online one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum TargetUpdate {
    /// After every update: `target = (1 - tau) target + tau online` (keras-rl's
    /// `target_model_update < 1`; the paper's code: 0.01).
    Soft(f32),
    /// A copy every this many updates (keras-rl's `target_model_update >= 1`).
    Hard(u64),
}

/// The update's settings; the default is the paper's code.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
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
        let next_target = self.target.forward(&batch.next_observations);
        let next_online = self.options.double.then(|| self.online.forward(&batch.next_observations));
        let (q, tape) = self.online.forward_tape(&batch.observations);
        let loss = self.loss(batch, &q, &next_target, next_online.as_ref());
        let gradients = self.online.gradients(&tape, &loss.d_q);
        self.step(&loss, &gradients)
    }

    /// The loss of `batch` given the online network's `q` on its observations, the target
    /// network's values of its next observations and (double DQN) the online network's.
    fn loss(
        &self,
        batch: &Batch,
        q: &DMatrix<f32>,
        next_target: &DMatrix<f32>,
        next_online: Option<&DMatrix<f32>>,
    ) -> Loss {
        let o = self.options;
        let size = batch.rewards.len();
        let next_actions = argmax_columns(next_online.unwrap_or(next_target));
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
        Loss { value: loss / size as f32, mean_q, d_q }
    }

    /// The Adam step with the online network's `gradients` of `loss`, then the target network's.
    fn step(&mut self, loss: &Loss, gradients: &Gradients) -> UpdateSummary {
        let gradient_norm = self.adam.step(&mut self.online, gradients);
        self.updates += 1;
        match self.options.target {
            TargetUpdate::Soft(tau) => self.target.blend_towards(&self.online, tau),
            TargetUpdate::Hard(every) if self.updates.is_multiple_of(every) => {
                self.target = self.online.clone()
            }
            TargetUpdate::Hard(_) => {}
        }
        UpdateSummary { loss: loss.value, mean_q: loss.mean_q, gradient_norm }
    }
}

/// An update's loss, its mean greedy value and its gradient with respect to the online
/// network's outputs.
struct Loss {
    value: f32,
    mean_q: f32,
    d_q: DMatrix<f32>,
}

/// [`DqnUpdate::update`] of each learner on its batch (`batches[k]` for `learners[k]`), the
/// networks' passes computed eight learners at a time: learners of one network shape and batch
/// size share packs, in order. Each learner ends as its own `update` leaves it, bit for bit,
/// whatever the others are and on any thread count (the packs run in parallel on rayon's pool);
/// returns each learner's summary, in order.
pub fn update_together(learners: &mut [&mut DqnUpdate], batches: &[&Batch]) -> Vec<UpdateSummary> {
    assert_eq!(learners.len(), batches.len(), "one batch per learner");
    // Packs: learners of one shape and batch size, in order, eight at most.
    let key = |k: usize| (shape_of(&learners[k].online), batches[k].rewards.len());
    let mut packs: Vec<Vec<usize>> = Vec::new();
    for k in 0..learners.len() {
        match packs.iter_mut().find(|members| members.len() < PACK && key(members[0]) == key(k)) {
            Some(members) => members.push(k),
            None => packs.push(vec![k]),
        }
    }
    let count = learners.len();
    let mut slots: Vec<Option<&mut DqnUpdate>> = learners.iter_mut().map(|l| Some(&mut **l)).collect();
    let work: Vec<Vec<(usize, &mut DqnUpdate)>> = packs
        .iter()
        .map(|members| members.iter().map(|&k| (k, slots[k].take().expect("in one pack"))).collect())
        .collect();
    let mut summaries: Vec<Option<UpdateSummary>> = vec![None; count];
    let done: Vec<Vec<(usize, UpdateSummary)>> = work
        .into_par_iter()
        .map(|mut members| {
            let indices: Vec<usize> = members.iter().map(|(k, _)| *k).collect();
            let mut pack: Vec<&mut DqnUpdate> = members.iter_mut().map(|(_, l)| &mut **l).collect();
            let pack_batches: Vec<&Batch> = indices.iter().map(|&k| batches[k]).collect();
            indices.into_iter().zip(update_pack(&mut pack, &pack_batches)).collect()
        })
        .collect();
    for (k, summary) in done.into_iter().flatten() {
        summaries[k] = Some(summary);
    }
    summaries.into_iter().map(|s| s.expect("every learner updated")).collect()
}

/// [`DqnUpdate::update`] of one to eight learners of one shape and batch size, their passes
/// in packs.
fn update_pack(learners: &mut [&mut DqnUpdate], batches: &[&Batch]) -> Vec<UpdateSummary> {
    if let ([learner], [batch]) = (&mut *learners, batches) {
        // A pack of one would compute seven empty lanes: its own update is the same, faster.
        return vec![learner.update(batch)];
    }
    let size = batches[0].rewards.len();
    let (inputs, lanes) = (learners[0].online.inputs(), learners.len());
    let online = Pack::new(&learners.iter().map(|l| &l.online).collect::<Vec<_>>());
    let target = Pack::new(&learners.iter().map(|l| &l.target).collect::<Vec<_>>());
    let packed =
        |of: fn(&Batch) -> &DMatrix<f32>| interleave(batches.iter().map(|b| of(b).as_slice()), inputs * size);
    let next = packed(|b| &b.next_observations);
    let outputs = online.outputs();
    let next_target = target.forward(next.clone(), size);
    let next_online = learners[0].options.double.then(|| online.forward(next, size));
    let (q, tape) = online.forward_tape(packed(|b| &b.observations), size);
    let lane = |values: &[f32], n| lane_matrix(values, outputs, size, n);
    let losses: Vec<Loss> = (0..lanes)
        .map(|n| {
            // A learner's own options decide (learners of one pack may differ in them).
            let own_next_online = learners[n].options.double.then(|| match &next_online {
                Some(values) => lane(values, n),
                None => learners[n].online.forward(&batches[n].next_observations),
            });
            learners[n].loss(batches[n], &lane(&q, n), &lane(&next_target, n), own_next_online.as_ref())
        })
        .collect();
    let d_q = interleave(losses.iter().map(|l| l.d_q.as_slice()), outputs * size);
    let gradients = online.gradients(&tape, d_q, size);
    learners.iter_mut().zip(&losses).zip(&gradients).map(|((l, loss), g)| l.step(loss, g)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gradient::ReplayMemory;
    use crate::rng::{below, rng_for, uniform};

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

    /// Learner `k` of a mixed group: cartpole's, acrobot's or a smaller network, double DQN or
    /// not, soft or hard target updates, with its memory of random transitions.
    fn mixed_learner(k: usize) -> (DqnUpdate, ReplayMemory) {
        let mut rng = rng_for(100 + k as u64);
        let widths: &[usize] = [&[4, 16, 16, 16, 2][..], &[6, 16, 16, 16, 3], &[3, 8, 5]][k % 3];
        let options = DqnOptions {
            double: k % 4 != 3,
            target: if k % 5 == 4 { TargetUpdate::Hard(3) } else { TargetUpdate::Soft(0.01) },
            ..DqnOptions::default()
        };
        let (inputs, actions) = (widths[0], widths[widths.len() - 1]);
        let mut memory = ReplayMemory::new(500, inputs, 1);
        for _ in 0..200 {
            let mut state = || (0..inputs).map(|_| uniform(&mut rng, -1.0, 1.0) as f32).collect::<Vec<_>>();
            let (s, next) = (state(), state());
            let action = below(actions, &mut rng) as f32;
            memory.push(&s, &[action], uniform(&mut rng, -1.0, 1.0) as f32, &next, below(10, &mut rng) == 0);
        }
        (DqnUpdate::new(Network::glorot_uniform(widths, &mut rng), options), memory)
    }

    fn summary_bits(s: &UpdateSummary) -> [u32; 3] {
        [s.loss.to_bits(), s.mean_q.to_bits(), s.gradient_norm.to_bits()]
    }

    #[test]
    fn learners_updated_together_end_bit_for_bit_as_each_alone_on_any_thread_count() {
        for group in [1, 2, 5, 13] {
            // Alone: each learner's own updates, one after another.
            let alone: Vec<(DqnUpdate, Vec<[u32; 3]>)> = (0..group)
                .map(|k| {
                    let (mut dqn, memory) = mixed_learner(k);
                    let mut rng = rng_for(k as u64);
                    let summaries =
                        (0..12).map(|_| summary_bits(&dqn.update(&memory.sample(32, &mut rng)))).collect();
                    (dqn, summaries)
                })
                .collect();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a pool");
                let (mut learners, memories): (Vec<DqnUpdate>, Vec<ReplayMemory>) =
                    (0..group).map(mixed_learner).unzip();
                let mut rngs: Vec<_> = (0..group).map(|k| rng_for(k as u64)).collect();
                let mut summaries = vec![Vec::new(); group];
                for _ in 0..12 {
                    let batches: Vec<Batch> =
                        memories.iter().zip(&mut rngs).map(|(m, r)| m.sample(32, r)).collect();
                    let mut refs: Vec<&mut DqnUpdate> = learners.iter_mut().collect();
                    let done =
                        pool.install(|| update_together(&mut refs, &batches.iter().collect::<Vec<_>>()));
                    for (k, s) in done.iter().enumerate() {
                        summaries[k].push(summary_bits(s));
                    }
                }
                for k in 0..group {
                    let what = format!("learner {k} of {group} on {threads} threads");
                    assert_eq!(summaries[k], alone[k].1, "{what}: summaries");
                    assert_eq!(learners[k], alone[k].0, "{what}: networks, moments, counts");
                }
            }
        }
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
