//! The replay memory: the last `capacity` transitions in a ring, and batches drawn from them
//! uniformly without replacement (keras-rl's `SequentialMemory` with a window of one draws the
//! same way), from an explicit rng so that a run's updates are reproducible from its seed.
//!
//! Not here: what a transition's numbers mean (the learner decides: a discrete action as its
//! index, a continuous one as its value).

use super::kernels::copy_short;
use crate::rng::{Rng, below};
use nalgebra::DMatrix;

/// A ring of transitions `(observation, action, reward, next observation, terminal)`, each one
/// record of consecutive f32 (`observation, next observation, action, reward, terminal as 0 or
/// 1`): a sampled transition is one or two cache lines, not one per field, which matters once
/// the memory outgrows the cache (and with many learners at once).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayMemory {
    capacity: usize,
    observation_width: usize,
    action_width: usize,
    records: Vec<f32>,
    /// Where the next transition goes.
    next: usize,
    /// Transitions stored, at most `capacity`.
    len: usize,
}

/// A batch, one column per transition.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// `observation width x batch`.
    pub observations: DMatrix<f32>,
    /// `action width x batch`.
    pub actions: DMatrix<f32>,
    pub rewards: Vec<f32>,
    pub next_observations: DMatrix<f32>,
    /// Whether the episode ended at the transition by termination (not by truncation): then
    /// the next state has no value.
    pub terminal: Vec<bool>,
}

impl ReplayMemory {
    pub fn new(capacity: usize, observation_width: usize, action_width: usize) -> Self {
        assert!(capacity > 0, "a memory holds at least one transition");
        let mut memory =
            Self { capacity, observation_width, action_width, records: Vec::new(), next: 0, len: 0 };
        memory.records = vec![0.0; capacity * memory.record_width()];
        memory
    }

    /// The f32 of one stored transition.
    fn record_width(&self) -> usize {
        2 * self.observation_width + self.action_width + 2
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores a transition, replacing the oldest once full.
    pub fn push(
        &mut self,
        observation: &[f32],
        action: &[f32],
        reward: f32,
        next_observation: &[f32],
        terminal: bool,
    ) {
        let (o, a, i) = (self.observation_width, self.action_width, self.next);
        assert_eq!((observation.len(), action.len(), next_observation.len()), (o, a, o), "transition widths");
        let width = self.record_width();
        let record = &mut self.records[i * width..(i + 1) * width];
        record[..o].copy_from_slice(observation);
        record[o..2 * o].copy_from_slice(next_observation);
        record[2 * o..2 * o + a].copy_from_slice(action);
        record[2 * o + a] = reward;
        record[2 * o + a + 1] = if terminal { 1.0 } else { 0.0 };
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// `size` distinct stored transitions drawn uniformly (with repeats only if fewer are
    /// stored), in the order drawn.
    pub fn sample(&self, size: usize, rng: &mut Rng) -> Batch {
        assert!(!self.is_empty(), "sampling an empty memory");
        let mut picked: Vec<usize> = Vec::with_capacity(size);
        while picked.len() < size {
            let i = below(self.len, rng);
            if self.len < size || !picked.contains(&i) {
                picked.push(i);
            }
        }
        self.batch(&picked)
    }

    /// The stored transitions at `slots` (0 = oldest kept), as a batch.
    fn batch(&self, picked: &[usize]) -> Batch {
        let (o, a, width) = (self.observation_width, self.action_width, self.record_width());
        let start = if self.len < self.capacity { 0 } else { self.next };
        let size = picked.len();
        let mut observations = vec![0.0; o * size];
        let mut next_observations = vec![0.0; o * size];
        let mut actions = vec![0.0; a * size];
        let (mut rewards, mut terminal) = (Vec::with_capacity(size), Vec::with_capacity(size));
        // Slot of the k-th oldest transition kept (k below the capacity).
        let slot = |k: usize| if start + k >= self.capacity { start + k - self.capacity } else { start + k };
        // A full memory outgrows the caches: ask for every record before copying any, so that
        // the batch waits for the memory once, not once per transition.
        #[cfg(target_arch = "x86_64")]
        for &k in picked {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            let slot = slot(k);
            let record = &self.records[slot * width..(slot + 1) * width];
            for at in [record.as_ptr(), record[width - 1..].as_ptr()] {
                // SAFETY: a prefetch is a hint; it reads nothing and cannot fault.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(at.cast()) };
            }
        }
        for (n, &k) in picked.iter().enumerate() {
            let slot = slot(k);
            let record = &self.records[slot * width..(slot + 1) * width];
            copy_short(&mut observations[n * o..(n + 1) * o], &record[..o]);
            copy_short(&mut next_observations[n * o..(n + 1) * o], &record[o..2 * o]);
            copy_short(&mut actions[n * a..(n + 1) * a], &record[2 * o..2 * o + a]);
            rewards.push(record[2 * o + a]);
            terminal.push(record[2 * o + a + 1] != 0.0);
        }
        Batch {
            observations: DMatrix::from_vec(o, size, observations),
            actions: DMatrix::from_vec(a, size, actions),
            rewards,
            next_observations: DMatrix::from_vec(o, size, next_observations),
            terminal,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    fn filled(capacity: usize, count: usize) -> ReplayMemory {
        let mut memory = ReplayMemory::new(capacity, 2, 1);
        for t in 0..count {
            let x = t as f32;
            memory.push(&[x, -x], &[t as f32 % 3.0], x * 10.0, &[x + 1.0, -x - 1.0], t % 5 == 4);
        }
        memory
    }

    #[test]
    fn a_full_memory_keeps_the_newest_transitions() {
        let memory = filled(4, 10);
        assert_eq!(memory.len(), 4);
        let all = memory.batch(&[0, 1, 2, 3]);
        assert_eq!(all.rewards, [60.0, 70.0, 80.0, 90.0]);
        assert_eq!(all.observations.column(0).as_slice(), [6.0, -6.0]);
        assert_eq!(all.next_observations.column(3).as_slice(), [10.0, -10.0]);
        assert_eq!(all.terminal, [false, false, false, true]);
        assert_eq!(all.actions.row(0).iter().copied().collect::<Vec<_>>(), [0.0, 1.0, 2.0, 0.0]);
    }

    #[test]
    fn batches_are_distinct_transitions_and_the_same_for_the_same_seed() {
        let memory = filled(100, 60);
        let a = memory.sample(32, &mut rng_for(5));
        let mut rewards = a.rewards.clone();
        rewards.sort_by(f32::total_cmp);
        rewards.dedup();
        assert_eq!(rewards.len(), 32, "no transition twice in a batch");
        assert_eq!(a, memory.sample(32, &mut rng_for(5)));
        assert_ne!(a, memory.sample(32, &mut rng_for(6)));
        // Fewer stored than asked: repeats are allowed, every draw is a stored transition.
        let few = filled(100, 3).sample(8, &mut rng_for(1));
        assert!(few.rewards.iter().all(|r| [0.0, 10.0, 20.0].contains(r)));
    }
}
