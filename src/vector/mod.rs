//! The built-in environments as a batch that steps like Gymnasium's `SyncVectorEnv`: the same
//! resets from the same seeds (numpy's generator, [`NumpyRng`]), the same physics, the same
//! time limits and the same autoreset (Gymnasium's default, next-step: the step after an
//! episode ends returns the reset observation with reward 0, neither terminated nor
//! truncated), so that the same seeds and actions give the same float bits.
//!
//! Stepping writes into caller-owned buffers (the Python package hands numpy arrays), on one
//! thread or several: environments never share state, so the bits do not depend on how many.
//!
//! Not here: Python (`python/` wraps this), spaces (Gymnasium's objects, built in Python), or
//! rendering.

mod numpy;

use crate::env::{
    Acrobot, Builtin, CartPole, Dynamics, EnvKind, MountainCar, MountainCarContinuous, Pendulum, Physics,
    TaskSpec, Transition,
};
use crate::{Error, Result};

pub use numpy::NumpyRng;

/// One step's actions, one per environment, in the dtype the caller holds them in: Gymnasium's
/// arithmetic depends on it (a float32 torque is multiplied in float32).
#[derive(Debug, Clone, Copy)]
pub enum Actions<'a> {
    Int(&'a [i64]),
    F32(&'a [f32]),
    F64(&'a [f64]),
}

impl Actions<'_> {
    fn len(&self) -> usize {
        match self {
            Actions::Int(a) => a.len(),
            Actions::F32(a) => a.len(),
            Actions::F64(a) => a.len(),
        }
    }

    fn dtype(&self) -> &'static str {
        match self {
            Actions::Int(_) => "int64",
            Actions::F32(_) => "float32",
            Actions::F64(_) => "float64",
        }
    }
}

/// Where a step writes: per environment its observation (`obs_dim` values), reward, and
/// whether it terminated or was truncated.
pub struct StepOutput<'a> {
    pub observations: &'a mut [f32],
    pub rewards: &'a mut [f64],
    pub terminations: &'a mut [bool],
    pub truncations: &'a mut [bool],
}

/// A batch of one built-in environment family, all of one configuration.
pub struct VectorEnv {
    batch: Box<dyn AnyBatch>,
    kind: EnvKind,
    params: Vec<(&'static str, f64)>,
    pool: Option<rayon::ThreadPool>,
}

impl VectorEnv {
    /// `num_envs` copies of a built-in task (`cartpole:B`, `pendulum(max_torque=2.5)`), stepped
    /// on `threads` threads (1: the caller's).
    pub fn new(task: &TaskSpec, num_envs: usize, threads: usize) -> Result<Self> {
        let Some(env) = task.env() else {
            return Err(Error::VectorTask {
                task: task.to_string(),
                reason: "only built-in environments step in a batch".into(),
            });
        };
        if num_envs == 0 {
            return Err(Error::VectorTask {
                task: task.to_string(),
                reason: "num_envs must be at least 1".into(),
            });
        }
        let batch: Box<dyn AnyBatch> = with_env!(env, d => Box::new(Batch::new(d.clone(), num_envs)));
        let pool = match threads {
            0 | 1 => None,
            n => Some(rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| {
                Error::VectorTask { task: task.to_string(), reason: format!("cannot start {n} threads: {e}") }
            })?),
        };
        Ok(Self { batch, kind: env.kind(), params: env.params(), pool })
    }

    pub fn num_envs(&self) -> usize {
        self.batch.len()
    }

    pub fn kind(&self) -> EnvKind {
        self.kind
    }

    /// The environments' physical parameters (one configuration for all), by name.
    pub fn params(&self) -> Vec<(&'static str, f64)> {
        self.params.clone()
    }

    /// Values per observation.
    pub fn obs_dim(&self) -> usize {
        self.kind.obs_dim()
    }

    /// Resets the environments `mask` selects (every one without a mask), environment `i` from
    /// `seeds[i]` where given, else continuing its generator (seeded from the operating system
    /// the first time, as Gymnasium's is). Writes their observations; others keep theirs.
    pub fn reset(
        &mut self,
        seeds: &[Option<u128>],
        mask: Option<&[bool]>,
        observations: &mut [f32],
    ) -> Result<()> {
        let n = self.num_envs();
        self.check_len("seeds", seeds.len())?;
        if let Some(mask) = mask {
            self.check_len("reset_mask", mask.len())?;
        }
        self.check_observations(observations.len())?;
        for i in 0..n {
            if mask.is_none_or(|m| m[i]) {
                self.batch.reset(
                    i,
                    seeds[i],
                    &mut observations[i * self.obs_dim()..(i + 1) * self.obs_dim()],
                );
            }
        }
        Ok(())
    }

    /// One step of every environment (a reset for each that ended at the step before).
    pub fn step(&mut self, actions: Actions<'_>, out: StepOutput<'_>) -> Result<()> {
        self.check_len("actions", actions.len())?;
        self.check_len("rewards", out.rewards.len())?;
        self.check_len("terminations", out.terminations.len())?;
        self.check_len("truncations", out.truncations.len())?;
        self.check_observations(out.observations.len())?;
        // Checked before anything moves, so that a refused step changes nothing.
        self.batch
            .check(actions)
            .map_err(|reason| Error::VectorAction { env: self.kind.spec().gym_id, reason })?;
        match &self.pool {
            // One chunk: handing it to a pool thread and back would only add the hand-over.
            Some(pool) if self.num_envs() > self.batch.chunk() => {
                let batch = &mut self.batch;
                pool.install(|| batch.step_parallel(actions, out));
            }
            _ => self.batch.step(actions, out),
        }
        Ok(())
    }

    fn check_observations(&self, len: usize) -> Result<()> {
        if len == self.num_envs() * self.obs_dim() {
            return Ok(());
        }
        Err(Error::VectorAction {
            env: self.kind.spec().gym_id,
            reason: format!(
                "observations hold {len} values, expected {} ({} environments of {})",
                self.num_envs() * self.obs_dim(),
                self.num_envs(),
                self.obs_dim()
            ),
        })
    }

    fn check_len(&self, what: &str, len: usize) -> Result<()> {
        if len == self.num_envs() {
            return Ok(());
        }
        Err(Error::VectorAction {
            env: self.kind.spec().gym_id,
            reason: format!("{what} holds {len} environments' worth, expected {}", self.num_envs()),
        })
    }
}

/// One environment of a batch.
#[derive(Clone)]
struct Lane<D: Dynamics> {
    state: D::State,
    shared: D::Shared,
    /// Steps since the last reset (Gymnasium's `TimeLimit`).
    steps: u32,
    /// The episode ended at the last step: the next one resets.
    ended: bool,
    rng: Option<NumpyRng>,
}

struct Batch<D: Dynamics> {
    dynamics: D,
    lanes: Vec<Lane<D>>,
    time_limit: u32,
    physics: Physics,
}

/// A batch with its family erased.
trait AnyBatch: Send {
    fn len(&self) -> usize;
    /// Environments per thread's task ([`GymStep::CHUNK`]).
    fn chunk(&self) -> usize;
    fn reset(&mut self, i: usize, seed: Option<u128>, observation: &mut [f32]);
    fn check(&self, actions: Actions<'_>) -> std::result::Result<(), String>;
    fn step(&mut self, actions: Actions<'_>, out: StepOutput<'_>);
    fn step_parallel(&mut self, actions: Actions<'_>, out: StepOutput<'_>);
}

impl<D: Builtin + GymStep> Batch<D> {
    fn new(dynamics: D, n: usize) -> Self {
        let state = D::State::default();
        let lane = Lane { state, shared: dynamics.shared(&state), steps: 0, ended: false, rng: None };
        Self { time_limit: D::SPEC.time_limit, dynamics, lanes: vec![lane; n], physics: Physics::best() }
    }
}

/// How a chunk of lanes steps: the shared settings of its batch.
struct Stepping<'a, D> {
    dynamics: &'a D,
    time_limit: u32,
    physics: Physics,
}

impl<D: Builtin + GymStep> Stepping<'_, D> {
    /// Steps `lanes` (the first has index `first`), writing into the matching output slices:
    /// the lanes that ended reset, the others step together through the environment's lane
    /// step (the same bits as one at a time, as the evaluation's lockstep loop relies on).
    fn step(&self, lanes: &mut [Lane<D>], first: usize, actions: Actions<'_>, out: StepOutput<'_>) {
        let width = D::KIND.obs_dim();
        let d = self.dynamics;
        let mut active = Vec::with_capacity(lanes.len());
        for (j, lane) in lanes.iter_mut().enumerate() {
            if lane.ended {
                reset_lane(d, lane, None, &mut out.observations[j * width..(j + 1) * width]);
                (out.rewards[j], out.terminations[j], out.truncations[j]) = (0.0, false, false);
            } else {
                active.push(j);
            }
        }
        let mut transitions = vec![Transition { reward: 0.0, terminated: false }; active.len()];
        match active.iter().map(|&j| D::action(actions, first + j)).collect::<Option<Vec<_>>>() {
            Some(taken) => {
                let mut group: Vec<(D::State, D::Shared)> =
                    active.iter().map(|&j| (lanes[j].state, lanes[j].shared)).collect();
                d.step_group(&mut group, &taken, &mut transitions, self.physics);
                for (&j, (state, shared)) in active.iter().zip(group) {
                    (lanes[j].state, lanes[j].shared) = (state, shared);
                }
            }
            None => {
                for (&j, transition) in active.iter().zip(&mut transitions) {
                    let lane = &mut lanes[j];
                    *transition = d.step_as_gymnasium(&mut lane.state, actions, first + j);
                    lane.shared = d.shared(&lane.state);
                }
            }
        }
        for (&j, Transition { reward, terminated }) in active.iter().zip(transitions) {
            let lane = &mut lanes[j];
            lane.steps += 1;
            let truncated = lane.steps >= self.time_limit;
            out.observations[j * width..(j + 1) * width]
                .copy_from_slice(d.observe_shared(&lane.state, &lane.shared).as_ref());
            (out.rewards[j], out.terminations[j], out.truncations[j]) = (reward, terminated, truncated);
            lane.ended = terminated || truncated;
        }
    }
}

fn reset_lane<D: Dynamics>(dynamics: &D, lane: &mut Lane<D>, seed: Option<u128>, observation: &mut [f32]) {
    if let Some(seed) = seed {
        lane.rng = Some(NumpyRng::from_seed(seed));
    }
    let rng = lane.rng.get_or_insert_with(|| NumpyRng::from_seed(entropy()));
    lane.state = dynamics.reset(rng);
    lane.shared = dynamics.shared(&lane.state);
    lane.steps = 0;
    lane.ended = false;
    observation.copy_from_slice(dynamics.observe_shared(&lane.state, &lane.shared).as_ref());
}

/// 128 bits from the operating system's randomness (std's hasher keys), for an unseeded
/// reset, which Gymnasium does not make reproducible either.
fn entropy() -> u128 {
    use std::hash::{BuildHasher, Hasher};
    let half = || {
        let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
        hasher.write_u128(
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos()),
        );
        hasher.finish()
    };
    (u128::from(half()) << 64) | u128::from(half())
}

impl<D: Builtin + GymStep> AnyBatch for Batch<D>
where
    D::State: Send,
    D::Shared: Send,
{
    fn len(&self) -> usize {
        self.lanes.len()
    }

    fn chunk(&self) -> usize {
        D::CHUNK
    }

    fn reset(&mut self, i: usize, seed: Option<u128>, observation: &mut [f32]) {
        reset_lane(&self.dynamics, &mut self.lanes[i], seed, observation);
    }

    fn check(&self, actions: Actions<'_>) -> std::result::Result<(), String> {
        D::check(actions)
    }

    fn step(&mut self, actions: Actions<'_>, out: StepOutput<'_>) {
        let stepping =
            Stepping { dynamics: &self.dynamics, time_limit: self.time_limit, physics: self.physics };
        stepping.step(&mut self.lanes, 0, actions, out);
    }

    fn step_parallel(&mut self, actions: Actions<'_>, out: StepOutput<'_>) {
        use rayon::prelude::*;
        let width = D::KIND.obs_dim();
        let stepping =
            Stepping { dynamics: &self.dynamics, time_limit: self.time_limit, physics: self.physics };
        self.lanes
            .par_chunks_mut(D::CHUNK)
            .zip(out.observations.par_chunks_mut(D::CHUNK * width))
            .zip(out.rewards.par_chunks_mut(D::CHUNK))
            .zip(out.terminations.par_chunks_mut(D::CHUNK))
            .zip(out.truncations.par_chunks_mut(D::CHUNK))
            .enumerate()
            .for_each(|(c, ((((lanes, observations), rewards), terminations), truncations))| {
                let out = StepOutput { observations, rewards, terminations, truncations };
                stepping.step(lanes, c * D::CHUNK, actions, out);
            });
    }
}

/// How Gymnasium's environment takes one action of each dtype.
trait GymStep: Dynamics {
    /// Environments per task handed to a thread: enough that handing it over costs little
    /// beside the steps (measured: `analysis/bench/python_package.py`). A chunk's bits do not
    /// depend on its size.
    const CHUNK: usize;
    /// Whether every action is one this environment takes (checked before any steps).
    fn check(actions: Actions<'_>) -> std::result::Result<(), String>;
    /// Action `i` (already checked) as the dynamics take it, where Gymnasium's arithmetic for
    /// its dtype is theirs; `None` where it is not (see [`GymStep::step_as_gymnasium`]).
    fn action(actions: Actions<'_>, i: usize) -> Option<Self::Action>;
    /// One step with action `i` in Gymnasium's arithmetic for a dtype the dynamics do not take
    /// as such (Pendulum's float32 torque).
    fn step_as_gymnasium(&self, state: &mut Self::State, actions: Actions<'_>, i: usize) -> Transition {
        let action = Self::action(actions, i).expect("an action the dynamics take");
        self.step(state, action)
    }
}

fn check_discrete(n: u32, actions: Actions<'_>) -> std::result::Result<(), String> {
    let Actions::Int(actions) = actions else {
        return Err(format!("takes integer actions in 0..{n}, got {}", actions.dtype()));
    };
    match actions.iter().position(|&a| !(0..i64::from(n)).contains(&a)) {
        None => Ok(()),
        Some(i) => Err(format!("takes actions in 0..{n}; environment {i} got {}", actions[i])),
    }
}

macro_rules! discrete_gym_step {
    ($($ty:ty: $chunk:expr),*) => {$(
        impl GymStep for $ty {
            const CHUNK: usize = $chunk;

            fn check(actions: Actions<'_>) -> std::result::Result<(), String> {
                check_discrete(Self::KIND.discrete_actions().expect("a discrete environment"), actions)
            }

            fn action(actions: Actions<'_>, i: usize) -> Option<u32> {
                let Actions::Int(actions) = actions else { unreachable!("checked") };
                Some(actions[i] as u32)
            }
        }
    )*};
}

// CartPole's and MountainCar's steps are a few nanoseconds: below some thousands of
// environments a second thread costs more than it saves. Acrobot's four-stage integration is not.
discrete_gym_step!(CartPole: 16_384, Acrobot: 256, MountainCar: 16_384);

impl GymStep for Pendulum {
    const CHUNK: usize = 1024;

    fn check(actions: Actions<'_>) -> std::result::Result<(), String> {
        match actions {
            Actions::Int(_) => Err("takes float32 (or float64) torques, got int64".into()),
            Actions::F32(_) | Actions::F64(_) => Ok(()),
        }
    }

    fn action(actions: Actions<'_>, i: usize) -> Option<f64> {
        match actions {
            Actions::F64(torques) => Some(torques[i]),
            _ => None,
        }
    }

    fn step_as_gymnasium(&self, state: &mut Self::State, actions: Actions<'_>, i: usize) -> Transition {
        match actions {
            Actions::F32(torques) => self.step_float32_torque(state, torques[i]),
            _ => self.step(state, Self::action(actions, i).expect("checked")),
        }
    }
}

impl GymStep for MountainCarContinuous {
    const CHUNK: usize = 16_384;

    fn check(actions: Actions<'_>) -> std::result::Result<(), String> {
        match actions {
            Actions::F32(_) => Ok(()),
            // Its step keeps numpy's float32 arithmetic of a float32 action; float64 would differ.
            other => Err(format!("takes float32 actions (its action space's dtype), got {}", other.dtype())),
        }
    }

    fn action(actions: Actions<'_>, i: usize) -> Option<f64> {
        let Actions::F32(actions) = actions else { unreachable!("checked") };
        Some(f64::from(actions[i]))
    }
}
