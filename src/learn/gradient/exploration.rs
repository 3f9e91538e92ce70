//! Exploration while training, as keras-rl's policies and processes do it: Boltzmann
//! (softmax of `Q / tau`, clipped to [-500, 500] before the exponential: the paper's DQN),
//! epsilon-greedy with a linearly annealed epsilon, and the Ornstein-Uhlenbeck process added to
//! a continuous action (the paper's DDPG: theta 0.15, mu 0, sigma 0.3, keras-rl's dt 0.01).
//! Every draw comes from the rng the caller passes; the exponential is our deterministic one,
//! so the same seed explores the same way on every machine.
//!
//! Not here: the greedy choice at test time (argmax, as the crate's policies take it).

use crate::detmath::exp;
use crate::rng::{Rng, below, standard_normal, unit_f64};

/// How a discrete-action learner picks its actions while training.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum DiscreteExploration {
    /// Sample from `softmax(clip(Q / tau, -clip, clip))` (keras-rl's `BoltzmannQPolicy`).
    Boltzmann { tau: f64, clip: f64 },
    /// A random action with probability epsilon, else the greedy one; epsilon falls linearly
    /// from `start` to `end` over the first `steps` env steps, then stays (keras-rl's
    /// `LinearAnnealedPolicy` over `EpsGreedyQPolicy`).
    EpsilonGreedy { start: f64, end: f64, steps: u64 },
}

impl Default for DiscreteExploration {
    fn default() -> Self {
        DiscreteExploration::Boltzmann { tau: 1.0, clip: 500.0 }
    }
}

/// The first index of the largest value: the greedy action, chosen as the crate's policies
/// choose it.
pub fn argmax(values: &[f32]) -> usize {
    crate::policy::argmax(values.len(), |i| values[i]) as usize
}

impl DiscreteExploration {
    /// The exploration parameter at env step `step` (tau or epsilon), as logged.
    pub fn parameter(&self, step: u64) -> f64 {
        match *self {
            DiscreteExploration::Boltzmann { tau, .. } => tau,
            DiscreteExploration::EpsilonGreedy { start, end, steps } => {
                let slope = -(start - end) / steps.max(1) as f64;
                (slope * step as f64 + start).max(end)
            }
        }
    }

    /// The action to take at env step `step` given the Q-values `q`.
    pub fn choose(&self, q: &[f32], step: u64, rng: &mut Rng) -> usize {
        match *self {
            DiscreteExploration::Boltzmann { tau, clip } => {
                let weights: Vec<f64> = q.iter().map(|&v| exp((v as f64 / tau).clamp(-clip, clip))).collect();
                let total: f64 = weights.iter().sum();
                let mut draw = unit_f64(rng) * total;
                for (action, w) in weights.iter().enumerate() {
                    if draw < *w {
                        return action;
                    }
                    draw -= w;
                }
                q.len() - 1
            }
            DiscreteExploration::EpsilonGreedy { .. } => {
                if unit_f64(rng) < self.parameter(step) {
                    below(q.len(), rng)
                } else {
                    argmax(q)
                }
            }
        }
    }
}

/// keras-rl's `OrnsteinUhlenbeckProcess` (its sigma not annealed):
/// `x += theta (mu - x) dt + sigma sqrt(dt) N(0, 1)`, from `x = 0` at every episode's start.
#[derive(Debug, Clone, PartialEq)]
pub struct OrnsteinUhlenbeck {
    pub theta: f64,
    pub mu: f64,
    pub sigma: f64,
    pub dt: f64,
    x: Vec<f64>,
}

impl OrnsteinUhlenbeck {
    pub fn new(size: usize, theta: f64, mu: f64, sigma: f64, dt: f64) -> Self {
        Self { theta, mu, sigma, dt, x: vec![0.0; size] }
    }

    /// The paper's: theta 0.15, mu 0, sigma 0.3, dt 0.01.
    pub fn paper(size: usize) -> Self {
        Self::new(size, 0.15, 0.0, 0.3, 1e-2)
    }

    /// Back to the process's start (keras-rl resets it with every episode).
    pub fn reset(&mut self) {
        self.x.iter_mut().for_each(|x| *x = 0.0);
    }

    /// The next sample, one value per action component.
    pub fn sample(&mut self, rng: &mut Rng) -> &[f64] {
        let scale = self.sigma * self.dt.sqrt();
        for x in &mut self.x {
            *x += self.theta * (self.mu - *x) * self.dt + scale * standard_normal(rng);
        }
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    #[test]
    fn boltzmann_picks_actions_in_proportion_to_exp_q_over_tau() {
        let policy = DiscreteExploration::Boltzmann { tau: 1.0, clip: 500.0 };
        let q = [0.0f32, 1.0, 2.0];
        let mut rng = rng_for(1);
        let mut counts = [0usize; 3];
        for _ in 0..60_000 {
            counts[policy.choose(&q, 0, &mut rng)] += 1;
        }
        let total: f64 = q.iter().map(|&v| (v as f64).exp()).sum();
        for (a, &count) in counts.iter().enumerate() {
            let expected = (q[a] as f64).exp() / total;
            assert!((count as f64 / 60_000.0 - expected).abs() < 0.01, "action {a}: {count}");
        }
        // Q-values far beyond the clip still give finite weights: the clipped ones tie.
        let huge = [1e9f32, 1e9, -1e9];
        assert!((0..100).all(|_| policy.choose(&huge, 0, &mut rng) < 2));
    }

    #[test]
    fn epsilon_falls_linearly_then_stays_and_greedy_wins_the_rest() {
        let policy = DiscreteExploration::EpsilonGreedy { start: 1.0, end: 0.1, steps: 100 };
        assert_eq!(policy.parameter(0), 1.0);
        assert!((policy.parameter(50) - 0.55).abs() < 1e-12);
        assert_eq!(policy.parameter(100), 0.1);
        assert_eq!(policy.parameter(10_000), 0.1);
        let mut rng = rng_for(2);
        let greedy = (0..10_000).filter(|_| policy.choose(&[0.0, 5.0, 1.0], 1_000, &mut rng) == 1).count();
        // 90 % greedy, plus a third of the 10 % random.
        assert!((greedy as f64 / 10_000.0 - (0.9 + 0.1 / 3.0)).abs() < 0.015, "{greedy}");
    }

    #[test]
    fn the_ou_process_reverts_to_its_mean_with_the_stationary_spread() {
        let mut process = OrnsteinUhlenbeck::new(1, 0.15, 0.0, 0.3, 1e-2);
        let mut rng = rng_for(3);
        let samples: Vec<f64> = (0..400_000).map(|_| process.sample(&mut rng)[0]).collect();
        let tail = &samples[100_000..];
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        let var = tail.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / tail.len() as f64;
        // Stationary variance of the discretised process: sigma^2 dt / (1 - (1 - theta dt)^2).
        let expected = 0.09 * 1e-2 / (1.0 - (1.0 - 0.15 * 1e-2f64).powi(2));
        assert!(mean.abs() < 0.1, "{mean}");
        assert!((var / expected - 1.0).abs() < 0.2, "{var} against {expected}");
        process.reset();
        let first = process.sample(&mut rng_for(4))[0];
        let again = {
            let mut p = OrnsteinUhlenbeck::paper(1);
            p.sample(&mut rng_for(4))[0]
        };
        assert_eq!(first, again, "a reset process starts over from 0");
    }
}
