//! The environments: CartPole, Acrobot, Pendulum, MountainCar and MountainCarContinuous,
//! re-implemented from Gymnasium 1.x (CartPole-v1, Acrobot-v1, Pendulum-v1, MountainCar-v0,
//! MountainCarContinuous-v0) so that the same state and action give the same next state, reward
//! and flags bit for bit; the registry that lists them (`registry`); the task specifications
//! (`cartpole:A`, `pendulum(max_torque=2.5)`) that name a configured environment; and the
//! episode runner that applies time limits.
//!
//! Pure: nothing here reads or writes files. Not here: policies, fitness, seeds (see `rng`).

#[macro_use]
mod registry;
mod acrobot;
mod cartpole;
mod gymnasium;
mod mountain_car;
mod params;
mod pendulum;
mod spec;

pub use acrobot::{Acrobot, AcrobotParams};
pub use cartpole::{CartPole, CartPoleParams};
pub use gymnasium::{GYMNASIUM, GymActions, GymSpaces, GymTask, KwValue};
pub use mountain_car::{
    CarState, MountainCar, MountainCarContinuous, MountainCarContinuousParams, MountainCarParams,
};
pub use params::ParamSpec;
pub use pendulum::{Pendulum, PendulumParams};
pub use registry::{ActionSpace, Builtin, Env, EnvKind, EnvSpec, PhysicalParams};
pub use spec::{Runner, TaskSpec};

use crate::rng::Uniform;
use crate::vecmath::VectorLibm;
use crate::{Error, Result};

/// What one step returns besides the new state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub reward: f64,
    pub terminated: bool,
}

/// One environment's dynamics, statically typed so that hot loops monomorphise.
///
/// The observation and the step of a state often need the same trigonometry; [`Shared`] holds
/// it so the hot loop computes it once. The same libm call on the same input gives the same
/// bits, so sharing changes speed, never a result; [`observe`] and [`step`] are defined through
/// the shared versions, so the golden tests check the very code the hot loop runs.
///
/// [`Shared`]: Dynamics::Shared
/// [`observe`]: Dynamics::observe
/// [`step`]: Dynamics::step
pub trait Dynamics {
    type State: Copy + std::fmt::Debug + AsRef<[f64]> + AsMut<[f64]> + Default;
    type Obs: Copy + std::fmt::Debug + AsRef<[f32]>;
    type Action: Copy + std::fmt::Debug;
    /// Values of a state that both the observation and the step use.
    type Shared: Copy + std::fmt::Debug;
    const KIND: EnvKind;

    /// A state from Gymnasium's reset distribution, drawn from `rng`.
    fn reset(&self, rng: &mut impl Uniform) -> Self::State;
    fn shared(&self, state: &Self::State) -> Self::Shared;
    /// The observation Gymnasium returns for `state` (float64 state cast to float32).
    fn observe_shared(&self, state: &Self::State, shared: &Self::Shared) -> Self::Obs;
    /// Advances `state` by one action; `shared` must be `self.shared(state)`.
    fn step_shared(&self, state: &mut Self::State, shared: &Self::Shared, action: Self::Action)
    -> Transition;

    /// Steps every episode of `group` by its action and refreshes its shared values: the same
    /// bits as [`Dynamics::step_shared`] then [`Dynamics::shared`] on each, which is what this
    /// default does. Environments with a four-lane step override it and take it when `physics`
    /// allows.
    fn step_group(
        &self,
        group: &mut [(Self::State, Self::Shared)],
        actions: &[Self::Action],
        out: &mut [Transition],
        physics: Physics,
    ) {
        let _ = physics;
        step_each(self, group, actions, out);
    }

    fn observe(&self, state: &Self::State) -> Self::Obs {
        self.observe_shared(state, &self.shared(state))
    }

    fn step(&self, state: &mut Self::State, action: Self::Action) -> Transition {
        let shared = self.shared(state);
        self.step_shared(state, &shared, action)
    }
}

/// [`Dynamics::step_group`] one episode at a time: the reference every lane step must equal.
pub(crate) fn step_each<D: Dynamics + ?Sized>(
    dynamics: &D,
    group: &mut [(D::State, D::Shared)],
    actions: &[D::Action],
    out: &mut [Transition],
) {
    for (((state, shared), &action), transition) in group.iter_mut().zip(actions).zip(out) {
        *transition = dynamics.step_shared(state, shared, action);
        *shared = dynamics.shared(state);
    }
}

/// [`Dynamics::step_group`] on the lane path for environments whose shared values are `cos`
/// and `sin` of one angle of the state: each episode steps alone (its own arithmetic is cheap),
/// then the new angles' `cos` and `sin` come sixteen at a time.
pub(crate) fn step_then_trig<D: Dynamics + ?Sized>(
    dynamics: &D,
    group: &mut [(D::State, D::Shared)],
    actions: &[D::Action],
    out: &mut [Transition],
    lanes: VectorLibm,
    angle: impl Fn(&D::State) -> f64,
    trig: impl Fn(f64, f64) -> D::Shared,
) {
    for (((state, shared), &action), transition) in group.iter_mut().zip(actions).zip(out) {
        *transition = dynamics.step_shared(state, shared, action);
    }
    for chunk in group.chunks_mut(16) {
        // Lanes past the group's end take 0, whose cos and sin are as good as any.
        let mut x = [0.0; 16];
        for (x, (state, _)) in x.iter_mut().zip(chunk.iter()) {
            *x = angle(state);
        }
        let (cos, sin) = lanes.cos_sin(x);
        for (i, (_, shared)) in chunk.iter_mut().enumerate() {
            *shared = trig(cos[i], sin[i]);
        }
    }
}

/// How a group of episodes steps: through libm one value at a time (the reference), or, where
/// an environment has a four-lane step, four at a time through the four-lane math (the same
/// bits, proven by [`VectorLibm`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Physics {
    Libm,
    Lanes(VectorLibm),
}

impl Physics {
    /// Four lanes where this machine allows them.
    pub fn best() -> Self {
        VectorLibm::detect().map_or(Physics::Libm, Physics::Lanes)
    }
}

/// An action of any environment, as it arrives from outside (a file, the CLI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    Discrete(u32),
    Continuous(f64),
}

impl From<u32> for Action {
    fn from(a: u32) -> Self {
        Action::Discrete(a)
    }
}

impl From<f64> for Action {
    fn from(u: f64) -> Self {
        Action::Continuous(u)
    }
}

/// A discrete environment's own action; refuses a continuous one.
impl TryFrom<Action> for u32 {
    type Error = Action;
    fn try_from(action: Action) -> std::result::Result<u32, Action> {
        match action {
            Action::Discrete(a) => Ok(a),
            Action::Continuous(_) => Err(action),
        }
    }
}

/// A continuous environment's own action; an integer is that number.
impl TryFrom<Action> for f64 {
    type Error = Action;
    fn try_from(action: Action) -> std::result::Result<f64, Action> {
        match action {
            Action::Continuous(u) => Ok(u),
            Action::Discrete(a) => Ok(a as f64),
        }
    }
}

/// Why an episode ended, if it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepFlags {
    pub terminated: bool,
    /// Gymnasium's `TimeLimit`: set when the step count reaches the limit, even on a
    /// terminating step.
    pub truncated: bool,
}

/// One episode: a state, a step counter and the time limit, which is the environment's own
/// (500 / 500 / 200) or a smaller `max_steps` cap.
#[derive(Debug, Clone)]
pub struct Episode<'a, D: Dynamics> {
    dynamics: &'a D,
    state: D::State,
    steps: u32,
    limit: u32,
}

impl<'a, D: Dynamics> Episode<'a, D> {
    /// An episode from `state`, stopping after `max_steps` steps if that is sooner than the
    /// environment's own limit.
    pub fn new(dynamics: &'a D, state: D::State, max_steps: Option<u32>) -> Self {
        let own = D::KIND.time_limit();
        Self { dynamics, state, steps: 0, limit: max_steps.map_or(own, |cap| cap.min(own)) }
    }

    pub fn state(&self) -> &D::State {
        &self.state
    }

    pub fn observe(&self) -> D::Obs {
        self.dynamics.observe(&self.state)
    }

    pub fn steps(&self) -> u32 {
        self.steps
    }

    pub fn step(&mut self, action: D::Action) -> (Transition, StepFlags) {
        let transition = self.dynamics.step(&mut self.state, action);
        self.steps += 1;
        let flags = StepFlags { terminated: transition.terminated, truncated: self.steps >= self.limit };
        (transition, flags)
    }
}

/// An episode of any environment behind one type, for code off the hot path that holds
/// episodes of several environments at once.
pub(crate) trait AnyEpisode {
    fn observation(&self) -> Vec<f32>;
    /// One step with an outside action; `Err` gives back an action of the wrong kind.
    fn step_action(&mut self, action: Action) -> std::result::Result<(Transition, StepFlags), Action>;
}

impl<D: Dynamics> AnyEpisode for Episode<'_, D>
where
    D::Action: TryFrom<Action, Error = Action>,
{
    fn observation(&self) -> Vec<f32> {
        self.observe().as_ref().to_vec()
    }

    fn step_action(&mut self, action: Action) -> std::result::Result<(Transition, StepFlags), Action> {
        Ok(self.step(D::Action::try_from(action)?))
    }
}

/// Checks a raw state from outside: the right number of finite components.
pub(crate) fn check_state(kind: EnvKind, values: &[f64]) -> Result<()> {
    let names = kind.state_names();
    if values.len() != names.len() {
        return Err(Error::StateLength {
            env: kind.name(),
            expected: names.len(),
            names: names.join(", "),
            got: values.len(),
        });
    }
    match values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(Error::NonFiniteState { env: kind.name(), index, value }),
        None => Ok(()),
    }
}

/// A checked raw state as an environment's own state type.
pub(crate) fn checked_state<S: Default + AsMut<[f64]>>(kind: EnvKind, values: &[f64]) -> Result<S> {
    check_state(kind, values)?;
    let mut state = S::default();
    state.as_mut().copy_from_slice(values);
    Ok(state)
}

/// Converts an outside action into the environment's own type, refusing what it cannot take.
pub(crate) fn checked_action(kind: EnvKind, action: Action) -> Result<Action> {
    let invalid = |reason, shown: String| Error::InvalidAction { env: kind.name(), reason, action: shown };
    match (kind.discrete_actions(), action) {
        (Some(n), Action::Discrete(a)) if a < n => Ok(action),
        (Some(n), _) => Err(invalid(format!("actions are the integers {}", listed(n)), show(action))),
        (None, Action::Continuous(u)) if u.is_finite() => Ok(action),
        (None, Action::Discrete(a)) => Ok(Action::Continuous(a as f64)),
        (None, _) => Err(invalid("actions are finite numbers".to_string(), show(action))),
    }
}

/// `0 and 1`, `0, 1 and 2`.
fn listed(n: u32) -> String {
    let all: Vec<String> = (0..n).map(|a| a.to_string()).collect();
    match all.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        _ => all.join(""),
    }
}

fn show(action: Action) -> String {
    match action {
        Action::Discrete(a) => a.to_string(),
        Action::Continuous(u) => u.to_string(),
    }
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeResult {
    pub index: u32,
    pub seed: u64,
    /// The sum of rewards in step order.
    pub ret: f64,
    pub length: u32,
    pub terminated: bool,
    /// The episode ended at a step whose reward or observation was not finite (it is neither
    /// terminated nor truncated): its return is no fitness.
    pub non_finite: Option<NonFinite>,
}

/// A value an environment gave that is not a finite number. It ends its episode there, and
/// the run the way a diverging learner's ends: a non-finite value is an outcome, never a number
/// to rank, average or tabulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFinite {
    /// The step that gave it, from 1; 0 for the observation after reset.
    pub step: u32,
    /// `None`: the reward; `Some(i)`: component `i` of the observation.
    pub observation: Option<u32>,
    pub value: f64,
}

impl NonFinite {
    /// The first value of a step (its reward, then its observation's components) that is not
    /// finite.
    pub(crate) fn of_step(step: u32, reward: f64, obs: &[f32]) -> Option<Self> {
        if !reward.is_finite() {
            return Some(Self { step, observation: None, value: reward });
        }
        Self::of_observation(step, obs)
    }

    /// The first component of an observation that is not finite.
    pub(crate) fn of_observation(step: u32, obs: &[f32]) -> Option<Self> {
        let (i, &v) = obs.iter().enumerate().find(|(_, v)| !v.is_finite())?;
        Some(Self { step, observation: Some(i as u32), value: f64::from(v) })
    }

    /// What gave it and when: `the environment's reward at step 3`, `the environment's
    /// observation component 2 after reset`.
    pub(crate) fn quantity_at(&self) -> String {
        let what = match self.observation {
            None => "reward".to_string(),
            Some(i) => format!("observation component {i}"),
        };
        match self.step {
            0 => format!("the environment's {what} after reset"),
            step => format!("the environment's {what} at step {step}"),
        }
    }
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} was {}", self.quantity_at(), self.value)
    }
}

/// One step as an episode's observer sees it (`eval::run_episode`'s callback, the bridge's).
#[derive(Debug, Clone)]
pub struct StepView<'a> {
    pub step: u32,
    /// The observation after the step.
    pub obs: &'a [f32],
    /// The internal state after the step (empty for a Gymnasium task).
    pub state: &'a [f64],
    pub action: Action,
    /// Every component of a continuous action (one for a built-in environment, one per
    /// component of a Gymnasium Box); empty for a discrete one.
    pub components: &'a [f64],
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// The step's reward or observation was not finite: the episode ends here.
    pub non_finite: Option<NonFinite>,
}

impl StepView<'_> {
    /// Whether the episode ends with this step (its observation is read by no policy).
    pub(crate) fn is_last(&self) -> bool {
        self.terminated || self.truncated || self.non_finite.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    fn cartpole() -> CartPole {
        CartPole::new(CartPoleParams::default())
    }

    #[test]
    fn an_episode_truncates_at_the_smaller_of_its_cap_and_the_time_limit() {
        let env = cartpole();
        let mut episode = Episode::new(&env, [0.0; 4], Some(2));
        assert!(!episode.step(1).1.truncated);
        assert!(episode.step(0).1.truncated);

        let pendulum = Pendulum::new(PendulumParams::default());
        let mut episode = Episode::new(&pendulum, [0.0; 2], Some(10_000));
        let last = (0..200).map(|_| episode.step(0.0).1).last().unwrap();
        assert!(last.truncated && episode.steps() == 200);
    }

    #[test]
    fn a_terminating_step_at_the_limit_is_both_terminated_and_truncated() {
        let env = cartpole();
        // Already past the angle limit: the first step terminates, and the cap of 1 truncates it.
        let mut episode = Episode::new(&env, [0.0, 0.0, 0.5, 0.0], Some(1));
        let (transition, flags) = episode.step(1);
        assert_eq!(transition.reward, 1.0);
        assert!(flags.terminated && flags.truncated);
    }

    #[test]
    fn resets_follow_gymnasiums_distributions() {
        let mut rng = rng_for(3);
        let (cart, acro, pend) =
            (cartpole(), Acrobot::new(AcrobotParams::default()), Pendulum::new(PendulumParams::default()));
        for _ in 0..1000 {
            assert!(cart.reset(&mut rng).iter().all(|v| (-0.05..0.05).contains(v)));
            let a = acro.reset(&mut rng);
            assert!(a.iter().all(|&v| (-0.1..=0.1).contains(&v) && v == v as f32 as f64), "{a:?}");
            let [th, thdot] = pend.reset(&mut rng);
            assert!(
                (-std::f64::consts::PI..std::f64::consts::PI).contains(&th) && (-1.0..1.0).contains(&thdot)
            );
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_initial_state() {
        let env = Acrobot::new(AcrobotParams::default());
        assert_eq!(env.reset(&mut rng_for(11)), env.reset(&mut rng_for(11)));
        assert_ne!(env.reset(&mut rng_for(11)), env.reset(&mut rng_for(12)));
        // Pinned: the reset stream is part of the log format (replay re-derives it).
        assert_eq!(cartpole().reset(&mut rng_for(0)).map(f64::to_bits), PINNED_CARTPOLE_RESET);
    }

    // A regression pin, recorded from this code: it fails if rand, ChaCha8 or `rng_for` change.
    const PINNED_CARTPOLE_RESET: [u64; 4] =
        [4582815841312612236, 13806859747358438775, 13806541563114362890, 13809400144732645466];
}
