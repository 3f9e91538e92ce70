//! The DDPG update as keras-rl 0.4.2 computes it for the paper's pendulum: a critic `Q(a, s)`
//! over the action and the observation stacked (action rows first, keras-rl's
//! `Concatenate([action, observation])`) and an actor `mu(s)`. The critic moves towards
//! `y = r + gamma * Q_target(mu_target(s'), s')` (no bootstrap where terminal) under the Huber
//! loss (infinite delta: half the squared error, averaged over the batch); then the actor
//! moves to raise `mean Q(mu(s), s)` under the updated critic, its gradient taken through the
//! critic's input; each network has its own Adam, and each target follows softly after its
//! network's step.
//!
//!
//! With [`ActionBounds`] (a Gymnasium `Box`), the actor's action is its output clipped to the
//! bounds, in training as in evaluation: the targets' next actions are clipped, and the actor's
//! gradient through a component outside its bounds is zero (a hard tanh). Without them (the
//! built-in pendulum) actions are as keras-rl's, unclipped.
//!
//! Not here: noise and when to update (the training loop decides; keras-rl warms up both
//! networks for 100 steps).

use nalgebra::DMatrix;

use crate::engine::DdpgSummary;

use super::adam::{Adam, AdamOptions};
use super::dqn::huber;
use super::memory::Batch;
use super::nets::{Gradients, Network};

/// The update's settings; the default is the paper's code.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DdpgOptions {
    pub gamma: f32,
    /// Soft target updates: `target = (1 - tau) target + tau online` after each step.
    pub tau: f32,
    pub huber_delta: f32,
    pub actor_adam: AdamOptions,
    pub critic_adam: AdamOptions,
}

impl Default for DdpgOptions {
    fn default() -> Self {
        // One optimiser configuration for both networks: Adam lr 1e-3, clipnorm 1.
        let adam = AdamOptions { clipnorm: Some(1.0), ..AdamOptions::default() };
        Self { gamma: 0.99, tau: 1e-3, huber_delta: f32::INFINITY, actor_adam: adam, critic_adam: adam }
    }
}

/// The networks and optimiser states of a DDPG learner.
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgUpdate {
    pub actor: Network,
    pub critic: Network,
    pub target_actor: Network,
    pub target_critic: Network,
    pub actor_adam: Adam,
    pub critic_adam: Adam,
    pub options: DdpgOptions,
    /// The action space's bounds; `None`: unclipped actions (keras-rl's pendulum).
    pub bounds: Option<ActionBounds>,
}

/// The bounds of a continuous action, per component (infinite where the space has none).
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBounds {
    pub low: Vec<f32>,
    pub high: Vec<f32>,
}

impl ActionBounds {
    /// `actions` (one column per action) clipped into the bounds, component by component.
    pub fn clip(&self, actions: &DMatrix<f32>) -> DMatrix<f32> {
        DMatrix::from_fn(actions.nrows(), actions.ncols(), |r, c| {
            actions[(r, c)].max(self.low[r]).min(self.high[r])
        })
    }

    /// Zeroes the gradient of every component of `raw` outside its bounds: clipping passes
    /// nothing back from there.
    fn mask(&self, raw: &DMatrix<f32>, gradient: &mut DMatrix<f32>) {
        for c in 0..raw.ncols() {
            for r in 0..raw.nrows() {
                if !(self.low[r]..=self.high[r]).contains(&raw[(r, c)]) {
                    gradient[(r, c)] = 0.0;
                }
            }
        }
    }
}

/// The actions of `actor` on `observations`, clipped to `bounds` if any.
pub fn act(actor: &Network, observations: &DMatrix<f32>, bounds: Option<&ActionBounds>) -> DMatrix<f32> {
    let actions = actor.forward(observations);
    match bounds {
        Some(b) => b.clip(&actions),
        None => actions,
    }
}

/// The critic's input: the actions' rows, then the observations'.
pub fn critic_input(actions: &DMatrix<f32>, observations: &DMatrix<f32>) -> DMatrix<f32> {
    let (a, o) = (actions.nrows(), observations.nrows());
    DMatrix::from_fn(
        a + o,
        actions.ncols(),
        |r, c| if r < a { actions[(r, c)] } else { observations[(r - a, c)] },
    )
}

/// `mean Q(mu(s), s)` of any actor `mu` (clipped to `bounds` if any) under `critic` over
/// `observations`, and its gradient with respect to the actor's parameters (the direction that
/// raises it).
pub fn actor_objective(
    actor: &Network,
    critic: &Network,
    observations: &DMatrix<f32>,
    bounds: Option<&ActionBounds>,
) -> (f32, Gradients) {
    let size = observations.ncols();
    let (raw, actor_tape) = actor.forward_tape(observations);
    let actions = bounds.map_or_else(|| raw.clone(), |b| b.clip(&raw));
    let (q, critic_tape) = critic.forward_tape(&critic_input(&actions, observations));
    let d_q = DMatrix::from_element(1, size, 1.0 / size as f32);
    let d_input = critic.input_gradient(&critic_tape, &d_q);
    let mut d_actions = d_input.rows(0, actions.nrows()).into_owned();
    if let Some(b) = bounds {
        b.mask(&raw, &mut d_actions);
    }
    let gradients = actor.gradients(&actor_tape, &d_actions);
    (q.sum() / size as f32, gradients)
}

impl DdpgUpdate {
    /// A learner from an actor (observation -> action) and a critic (action and observation ->
    /// one value); the targets start as copies.
    pub fn new(actor: Network, critic: Network, options: DdpgOptions) -> Self {
        assert_eq!(
            critic.inputs(),
            actor.outputs() + actor.inputs(),
            "the critic reads the action and observation"
        );
        assert_eq!(critic.outputs(), 1, "the critic gives one value");
        Self {
            actor_adam: Adam::new(&actor, options.actor_adam),
            critic_adam: Adam::new(&critic, options.critic_adam),
            target_actor: actor.clone(),
            target_critic: critic.clone(),
            actor,
            critic,
            options,
            bounds: None,
        }
    }

    /// `mean Q(mu(s), s)` over `observations` and its gradient with respect to the actor's
    /// parameters (the direction that raises it).
    pub(crate) fn actor_objective(&self, observations: &DMatrix<f32>) -> (f32, Gradients) {
        actor_objective(&self.actor, &self.critic, observations, self.bounds.as_ref())
    }

    /// One update on `batch` (its actions: the actions taken, noise included); the actor moves
    /// too if `train_actor`.
    pub fn update(&mut self, batch: &Batch, train_actor: bool) -> DdpgSummary {
        let o = self.options;
        let size = batch.rewards.len();
        let next_actions = act(&self.target_actor, &batch.next_observations, self.bounds.as_ref());
        let next_q = self.target_critic.forward(&critic_input(&next_actions, &batch.next_observations));
        let (q, tape) = self.critic.forward_tape(&critic_input(&batch.actions, &batch.observations));
        let mut d_q = DMatrix::zeros(1, size);
        let mut loss = 0.0;
        for c in 0..size {
            let bootstrap = if batch.terminal[c] { 0.0 } else { o.gamma * next_q[(0, c)] };
            let (l, slope) = huber(q[(0, c)] - (batch.rewards[c] + bootstrap), o.huber_delta);
            loss += l;
            d_q[(0, c)] = slope / size as f32;
        }
        let gradients = self.critic.gradients(&tape, &d_q);
        let critic_gradient_norm = self.critic_adam.step(&mut self.critic, &gradients);
        self.target_critic.blend_towards(&self.critic, o.tau);
        let (mean_q, mut ascent) = self.actor_objective(&batch.observations);
        let actor_gradient_norm = train_actor.then(|| {
            // Adam descends: give it the gradient of -mean Q.
            ascent.scale(-1.0);
            let norm = self.actor_adam.step(&mut self.actor, &ascent);
            self.target_actor.blend_towards(&self.actor, o.tau);
            norm
        });
        DdpgSummary { critic_loss: loss / size as f32, mean_q, critic_gradient_norm, actor_gradient_norm }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gradient::nets::assert_matches_finite_differences;
    use crate::rng::{rng_for, uniform};

    fn learner(seed: u64, options: DdpgOptions) -> DdpgUpdate {
        let mut rng = rng_for(seed);
        let actor = Network::glorot_uniform(&[2, 8, 1], &mut rng);
        let critic = Network::glorot_uniform(&[3, 16, 16, 1], &mut rng);
        DdpgUpdate::new(actor, critic, options)
    }

    #[test]
    fn the_actor_gradient_matches_finite_differences_through_the_critic() {
        let mut ddpg = learner(1, DdpgOptions::default());
        for layer in &mut ddpg.actor.layers {
            layer.bias.iter_mut().enumerate().for_each(|(i, b)| *b = 0.1 * i as f32 - 0.05);
        }
        let mut rng = rng_for(2);
        let observations = DMatrix::from_fn(2, 5, |_, _| uniform(&mut rng, -1.0, 1.0) as f32);
        let (_, gradients) = ddpg.actor_objective(&observations);
        let objective = |actor: &Network| {
            let actions = actor.forward(&observations);
            ddpg.critic.forward(&critic_input(&actions, &observations)).iter().map(|&q| q as f64).sum::<f64>()
                / observations.ncols() as f64
        };
        assert_matches_finite_differences(&ddpg.actor, &gradients, objective, 3e-2);
    }

    #[test]
    fn with_bounds_the_actor_acts_clipped_and_no_gradient_comes_back_from_outside_them() {
        let mut rng = rng_for(5);
        let actor = Network::glorot_uniform(&[2, 8, 2], &mut rng);
        let critic = Network::glorot_uniform(&[4, 16, 1], &mut rng);
        let observations = DMatrix::from_fn(2, 6, |_, _| uniform(&mut rng, -2.0, 2.0) as f32);
        let raw = actor.forward(&observations);
        // Bounds that cut some of the actions and not others.
        let (lo, hi) = (raw.row(0).mean(), raw.row(1).mean());
        let bounds = ActionBounds { low: vec![lo, f32::NEG_INFINITY], high: vec![f32::INFINITY, hi] };
        let acted = act(&actor, &observations, Some(&bounds));
        let cut = (0..6).filter(|&c| raw[(0, c)] < lo || raw[(1, c)] > hi).count();
        assert!(cut > 0 && cut < 6, "some actions cut, some not: {raw}");
        for c in 0..6 {
            assert_eq!(acted[(0, c)], raw[(0, c)].max(lo));
            assert_eq!(acted[(1, c)], raw[(1, c)].min(hi));
        }
        let (_, gradients) = actor_objective(&actor, &critic, &observations, Some(&bounds));
        let objective = |actor: &Network| {
            let actions = act(actor, &observations, Some(&bounds));
            critic.forward(&critic_input(&actions, &observations)).iter().map(|&q| q as f64).sum::<f64>()
                / 6.0
        };
        assert_matches_finite_differences(&actor, &gradients, objective, 3e-2);
        let (_, unbounded) = actor_objective(&actor, &critic, &observations, None);
        assert_ne!(gradients.weights, unbounded.weights, "the cut components pass no gradient");
    }

    #[test]
    fn the_critic_learns_a_one_step_reward_and_the_actor_climbs_to_its_best_action() {
        // One-step episodes with reward -(a - 0.8)^2: the best action is 0.8 from every state.
        let options = DdpgOptions {
            tau: 0.05,
            actor_adam: AdamOptions { learning_rate: 3e-3, ..DdpgOptions::default().actor_adam },
            critic_adam: AdamOptions { learning_rate: 3e-3, ..DdpgOptions::default().critic_adam },
            ..DdpgOptions::default()
        };
        let mut ddpg = learner(3, options);
        let mut rng = rng_for(4);
        let mut memory = super::super::ReplayMemory::new(5000, 2, 1);
        for _ in 0..5000 {
            let s = [uniform(&mut rng, -1.0, 1.0) as f32, uniform(&mut rng, -1.0, 1.0) as f32];
            let a = uniform(&mut rng, -1.5, 1.5) as f32;
            memory.push(&s, &[a], -(a - 0.8) * (a - 0.8), &s, true);
        }
        let probe = DMatrix::from_column_slice(2, 3, &[0.0, 0.0, 0.7, -0.4, -0.9, 0.9]);
        let start = ddpg.actor.forward(&probe);
        assert!(start.iter().all(|a| (a - 0.8).abs() > 0.3), "the actor starts far from 0.8: {start}");
        for step in 0..8000 {
            ddpg.update(&memory.sample(64, &mut rng), step >= 300);
        }
        let actions = ddpg.actor.forward(&probe);
        assert!(actions.iter().all(|a| (a - 0.8).abs() < 0.1), "actions {actions}");
        let q = ddpg.critic.forward(&critic_input(&DMatrix::from_element(1, 3, -0.5), &probe));
        assert!(q.iter().all(|q| (q + 1.69).abs() < 0.1), "Q(-0.5, s) should be -1.69: {q}");
    }
}
