//! Where a task's training episodes run, one step at a time: a built-in environment in this
//! process, or a Gymnasium environment in a bridge session of the run's own.
//!
//! Not here: what acts in them (see `agent`).

use crate::Result;
use crate::bridge::Session;
use crate::env::{Action, AnyEpisode, Dynamics, Env, Episode, NonFinite, Runner, StepFlags, TaskSpec};
use crate::eval::needs_episodes;
use crate::rng::rng_for;

/// Where a task's training episodes run, one after another: a built-in environment, or a
/// Gymnasium session (a worker of its own for the whole training).
pub(super) enum Stepper<'e> {
    Builtin { env: &'e Env, discrete: bool, episode: Option<Box<dyn AnyEpisode + 'e>> },
    Gymnasium(Box<Session>),
}

impl<'e> Stepper<'e> {
    pub(super) fn open(spec: &'e TaskSpec) -> Result<Self> {
        match spec.runner() {
            Runner::Builtin(env) => {
                Ok(Stepper::Builtin { env, discrete: spec.discrete_actions().is_some(), episode: None })
            }
            Runner::Gymnasium(task) => Ok(Stepper::Gymnasium(Box::new(Session::open(task)?))),
            Runner::Function(_) => Err(needs_episodes(spec, "gradient learners")),
        }
    }

    /// Starts an episode from `seed`, capped at `max_steps`; its first observation.
    pub(super) fn reset(&mut self, seed: u64, max_steps: u32) -> Result<Vec<f32>> {
        match self {
            Stepper::Builtin { env, episode, .. } => {
                let env: &'e Env = env;
                let running: Box<dyn AnyEpisode + 'e> = with_env!(env, d => Box::new(
                    Episode::new(d, d.reset(&mut rng_for(seed)), Some(max_steps))
                ));
                Ok(episode.insert(running).observation())
            }
            Stepper::Gymnasium(session) => session.reset(seed, max_steps),
        }
    }

    /// One step with `action` (a discrete action's index, or each continuous component): the
    /// reward, the next observation and how the episode stands, and the first of them that is
    /// not finite (a built-in environment's never are).
    pub(super) fn step(&mut self, action: &[f64]) -> Result<(f64, Vec<f32>, StepFlags, Option<NonFinite>)> {
        match self {
            Stepper::Builtin { discrete, episode, .. } => {
                let episode = episode.as_mut().expect("an episode is reset before it steps");
                let action = if *discrete {
                    Action::Discrete(action[0] as u32)
                } else {
                    Action::Continuous(action[0])
                };
                let (transition, flags) =
                    episode.step_action(action).expect("the learner matches the action space");
                Ok((transition.reward, episode.observation(), flags, None))
            }
            Stepper::Gymnasium(session) => {
                let step = session.step(action)?;
                let flags = StepFlags { terminated: step.terminated, truncated: step.truncated };
                Ok((step.reward, step.obs, flags, step.non_finite))
            }
        }
    }
}
