//! Gymnasium environments out of process: a pool of Python worker processes that mfea-rl
//! starts and owns, stepping any environment the user's Python can make, for networks that
//! stay on our side.
//!
//! - Workers run a small script shipped in the binary (`gym_worker.py`) and speak a binary,
//!   batched protocol over pipes: one request resets or steps every episode a worker has in
//!   flight (a unit of evaluation: up to 64 episodes of one candidate).
//! - A [`Session`] steps one episode at a time, an action per request, on a worker of its own
//!   (a gradient learner's training, whose next action depends on the last step).
//! - Episode seeds are our derived seeds, passed to `reset(seed=...)`, so an evaluation is
//!   reproducible and `replay --verify` re-runs it as for a built-in environment.
//! - A worker that dies or does not answer within the timeout is stopped; the episode's error
//!   names the task and episode and stops the run, whose partial log `--resume` continues.
//! - Configuration comes from the environment, the same for every stage: `MFEA_RL_PYTHON`
//!   (default `python3`), `MFEA_RL_GYM_WORKERS` (default: the cores), `MFEA_RL_GYM_TIMEOUT`
//!   (seconds a reply may take, default 60).
//!
//! Not here: the task's description (see `env::GymTask`), which this module fills by asking
//! Python once ([`probe`]) when a pipeline is read.

mod worker;

use std::sync::{Condvar, Mutex, OnceLock};
use std::time::Duration;

use worker::{Failure, Worker};

use crate::env::{Action, EpisodeResult, GymActions, GymSpaces, GymTask, KwValue, NonFinite, StepView};
use crate::policy::{InputNormaliser, Mlp, argmax};
use crate::{Error, Result};

/// How the workers are started, from the environment variables above.
#[derive(Debug, Clone)]
pub(crate) struct BridgeConfig {
    pub python: String,
    pub workers: usize,
    pub timeout: Duration,
}

impl BridgeConfig {
    pub fn from_env() -> Result<Self> {
        let python = std::env::var("MFEA_RL_PYTHON").unwrap_or_else(|_| "python3".to_string());
        let number = |name: &'static str, rule: &'static str| -> Result<Option<f64>> {
            match std::env::var(name) {
                Err(_) => Ok(None),
                Ok(text) => match text.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() && v > 0.0 => Ok(Some(v)),
                    _ => Err(Error::InvalidSetting { name, value: text, rule }),
                },
            }
        };
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let workers = match number("MFEA_RL_GYM_WORKERS", "a whole number of workers from 1 to 256")? {
            None => cores,
            Some(n) if n.fract() == 0.0 && n <= 256.0 => n as usize,
            Some(n) => {
                return Err(Error::InvalidSetting {
                    name: "MFEA_RL_GYM_WORKERS",
                    value: n.to_string(),
                    rule: "a whole number of workers from 1 to 256",
                });
            }
        };
        const TIMEOUT_RULE: &str = "seconds from 0.001 to 1000000";
        let timeout = match number("MFEA_RL_GYM_TIMEOUT", TIMEOUT_RULE)? {
            None => 60.0,
            Some(t) if (1e-3..=1e6).contains(&t) => t,
            Some(_) => {
                return Err(Error::InvalidSetting {
                    name: "MFEA_RL_GYM_TIMEOUT",
                    value: std::env::var("MFEA_RL_GYM_TIMEOUT").unwrap_or_default(),
                    rule: TIMEOUT_RULE,
                });
            }
        };
        Ok(Self { python, workers, timeout: Duration::from_secs_f64(timeout) })
    }
}

/// The workers of this process, started on first use and reused by every evaluation.
struct Pool {
    config: BridgeConfig,
    /// How many workers may live: `config.workers` unless a benchmark changes it.
    limit: std::sync::atomic::AtomicUsize,
    idle: Mutex<PoolState>,
    freed: Condvar,
    /// Tasks by key: the name and the request that makes one.
    tasks: Mutex<Vec<(String, String)>>,
}

struct PoolState {
    idle: Vec<Worker>,
    live: usize,
}

static POOL: OnceLock<std::result::Result<Pool, String>> = OnceLock::new();

fn pool() -> Result<&'static Pool> {
    let pool = POOL.get_or_init(|| {
        BridgeConfig::from_env().map_err(|e| e.to_string()).map(|config| Pool {
            limit: config.workers.into(),
            config,
            idle: Mutex::new(PoolState { idle: Vec::new(), live: 0 }),
            freed: Condvar::new(),
            tasks: Mutex::new(Vec::new()),
        })
    });
    pool.as_ref().map_err(|message| Error::Gymnasium { task: "gymnasium".into(), message: message.clone() })
}

impl Pool {
    fn lock(&self) -> std::sync::MutexGuard<'_, PoolState> {
        self.idle.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// An idle worker, a new one while fewer than `workers` live, or the next one freed.
    fn checkout(&self) -> std::result::Result<Worker, String> {
        let mut state = self.lock();
        loop {
            if let Some(worker) = state.idle.pop() {
                return Ok(worker);
            }
            if state.live < self.limit.load(std::sync::atomic::Ordering::Relaxed) {
                state.live += 1;
                drop(state);
                let started = Worker::start(&self.config.python, self.config.timeout);
                if started.is_err() {
                    self.lose();
                }
                return started;
            }
            state = self.freed.wait(state).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn checkin(&self, worker: Worker) {
        let mut state = self.lock();
        if state.live > self.limit.load(std::sync::atomic::Ordering::Relaxed) {
            state.live -= 1;
        } else {
            state.idle.push(worker);
        }
        drop(state);
        self.freed.notify_one();
    }

    /// Returns `worker` after a request: to the idle ones if it is usable, to nothing if lost.
    fn settle<T>(
        &self,
        worker: Worker,
        result: std::result::Result<T, Failure>,
    ) -> std::result::Result<T, String> {
        match result {
            Ok(value) => {
                self.checkin(worker);
                Ok(value)
            }
            Err(Failure::Refused(message)) => {
                self.checkin(worker);
                Err(message)
            }
            Err(Failure::Lost(message)) => {
                drop(worker);
                self.lose();
                Err(message)
            }
        }
    }

    /// A worker is gone: another may start in its place.
    fn lose(&self) {
        self.lock().live -= 1;
        self.freed.notify_one();
    }

    /// The key of `task` in every worker, and the request that makes it.
    fn key(&self, task: &GymTask) -> (u32, String) {
        let name = task.name();
        let mut tasks = self.tasks.lock().unwrap_or_else(|e| e.into_inner());
        let index = match tasks.iter().position(|(known, _)| *known == name) {
            Some(index) => index,
            None => {
                tasks.push((name, make_request(&task.id, &task.kwargs)));
                tasks.len() - 1
            }
        };
        (index as u32, tasks[index].1.clone())
    }
}

fn make_request(id: &str, kwargs: &[(String, KwValue)]) -> String {
    serde_json::json!({ "id": id, "kwargs": GymTask::kwargs_json(kwargs) }).to_string()
}

/// Lets at most `workers` workers live from now on (for benchmarks of several pool sizes).
pub(crate) fn set_workers(workers: usize) -> Result<()> {
    let pool = pool()?;
    pool.limit.store(workers.max(1), std::sync::atomic::Ordering::Relaxed);
    let mut state = pool.lock();
    while state.live > workers.max(1) && !state.idle.is_empty() {
        state.idle.pop();
        state.live -= 1;
    }
    Ok(())
}

/// Gymnasium's own costs of `task`, from plain Python loops in one worker: seconds per step and
/// per reset (with a fresh seed, as every episode here has).
#[derive(Debug, Clone, Copy)]
pub struct PlainCosts {
    pub step_seconds: f64,
    pub reset_seconds: f64,
}

/// Measures [`PlainCosts`] over `steps` steps and `resets` resets.
pub fn plain_loop(task: &GymTask, steps: u64, resets: u64, seed: u64) -> Result<PlainCosts> {
    let fail = |message: String| Error::Gymnasium { task: task.name(), message };
    let pool = pool()?;
    let mut worker = pool.checkout().map_err(fail)?;
    let request = serde_json::json!({
        "id": task.id, "kwargs": GymTask::kwargs_json(&task.kwargs), "steps": steps, "resets": resets,
        "seed": seed,
    });
    let reply = worker.request(b'B', request.to_string().as_bytes());
    let reply = pool.settle(worker, reply).map_err(fail)?;
    let reply: serde_json::Value = serde_json::from_slice(&reply).map_err(|e| fail(e.to_string()))?;
    let per = |seconds: &str, count: &str| {
        reply[seconds].as_f64().unwrap_or(f64::NAN) / reply[count].as_u64().unwrap_or(0).max(1) as f64
    };
    Ok(PlainCosts {
        step_seconds: per("step_seconds", "steps"),
        reset_seconds: per("reset_seconds", "resets"),
    })
}

/// Where a worker's time went since it was last asked (see [`pool_clock`], [`Session::clock`]):
/// inside Gymnasium's `step` and `reset`, handling requests (those calls included: the rest is
/// the protocol's work in Python), and waiting for our next request.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WorkerClock {
    pub step_seconds: f64,
    pub reset_seconds: f64,
    pub busy_seconds: f64,
    pub idle_seconds: f64,
}

impl WorkerClock {
    fn from_reply(reply: &[u8]) -> std::result::Result<Self, String> {
        let value: serde_json::Value =
            serde_json::from_slice(reply).map_err(|e| format!("the worker's clock is not JSON ({e})"))?;
        let seconds =
            |key: &str| value[key].as_f64().ok_or_else(|| format!("the worker's clock has no {key}"));
        Ok(Self {
            step_seconds: seconds("step_seconds")?,
            reset_seconds: seconds("reset_seconds")?,
            busy_seconds: seconds("busy_seconds")?,
            idle_seconds: seconds("idle_seconds")?,
        })
    }

    fn add(&mut self, other: WorkerClock) {
        self.step_seconds += other.step_seconds;
        self.reset_seconds += other.reset_seconds;
        self.busy_seconds += other.busy_seconds;
        self.idle_seconds += other.idle_seconds;
    }
}

/// The clocks of every idle worker of the pool, summed, each started again from zero (for
/// benchmarks: call it before and after the work it times, with no evaluation running).
pub fn pool_clock() -> Result<WorkerClock> {
    let fail = |message: String| Error::Gymnasium { task: "gymnasium".into(), message };
    let pool = pool()?;
    let mut state = pool.lock();
    let mut total = WorkerClock::default();
    for worker in &mut state.idle {
        let reply = worker.request(b'C', &[]).map_err(|f| fail(failure_text(f)))?;
        total.add(WorkerClock::from_reply(&reply).map_err(fail)?);
    }
    Ok(total)
}

/// Asks Python for the spaces of `gymnasium.make(id, **kwargs)`. The message of a failure says
/// what to install: Python, Gymnasium, or the extra the environment needs.
pub fn probe(id: &str, kwargs: Vec<(String, KwValue)>) -> Result<GymTask> {
    GymTask::check_request(id, &kwargs)?;
    static PROBED: Mutex<Vec<GymTask>> = Mutex::new(Vec::new());
    let probed = |t: &GymTask| t.id == id && t.kwargs == kwargs;
    if let Some(known) = PROBED.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|t| probed(t)) {
        return Ok(known.clone());
    }
    let task = ask_spaces(id, kwargs)?;
    PROBED.lock().unwrap_or_else(|e| e.into_inner()).push(task.clone());
    Ok(task)
}

fn ask_spaces(id: &str, kwargs: Vec<(String, KwValue)>) -> Result<GymTask> {
    let name = format!("gymnasium:{id}");
    let fail = |message: String| Error::Gymnasium { task: name.clone(), message };
    let pool = pool()?;
    let mut worker = pool.checkout().map_err(fail)?;
    let hello: serde_json::Value = serde_json::from_str(&worker.hello).unwrap_or_default();
    let reply = worker.request(b'P', make_request(id, &kwargs).as_bytes());
    let reply = pool.settle(worker, reply).map_err(|message| fail(explain(&message)))?;
    let spaces: serde_json::Value = serde_json::from_slice(&reply)
        .map_err(|e| fail(format!("the worker's spaces are not JSON ({e})")))?;
    let bound = |v: &serde_json::Value, infinite: f64| v.as_f64().unwrap_or(infinite);
    let actions = match &spaces["action"] {
        a if a["discrete"].is_u64() => GymActions::Discrete(a["discrete"].as_u64().unwrap_or(0) as u32),
        a => {
            let side = |key: &str, infinite: f64| -> Vec<f64> {
                a[key].as_array().map_or_else(Vec::new, |v| v.iter().map(|x| bound(x, infinite)).collect())
            };
            GymActions::Box { low: side("low", f64::NEG_INFINITY), high: side("high", f64::INFINITY) }
        }
    };
    let task = GymTask {
        id: id.to_string(),
        kwargs,
        spaces: GymSpaces {
            obs_dim: spaces["obs_dim"].as_u64().unwrap_or(0) as usize,
            actions,
            time_limit: spaces["max_episode_steps"].as_u64().unwrap_or(0).min(u32::MAX as u64) as u32,
            gymnasium_version: hello["gymnasium"].as_str().unwrap_or("").to_string(),
        },
    };
    let outputs_ok = match &task.spaces.actions {
        GymActions::Discrete(n) => (2..=4096).contains(n),
        GymActions::Box { low, high } => !low.is_empty() && low.len() == high.len() && low.len() <= 4096,
    };
    if task.spaces.obs_dim == 0 || task.spaces.obs_dim > 1 << 16 || !outputs_ok {
        return Err(fail(format!("unsupported spaces: {}", String::from_utf8_lossy(&reply))));
    }
    Ok(task)
}

/// Adds what to install to Gymnasium's own messages where it does not say it.
fn explain(message: &str) -> String {
    if message.contains("NameNotFound") || message.contains("doesn't exist") {
        format!(
            "{message} (not a registered Gymnasium id: check the id, or install the package that registers it)"
        )
    } else {
        message.to_string()
    }
}

/// Runs one episode per `(index, seed)` of `mlp` on a Gymnasium task, all in flight on one
/// worker, each observation through `normaliser` (if any) before the network;
/// `on_reset(i, observation)` sees the first observation of episode `seeds[i]`, then
/// `on_step(i, view)` sees it step by step. Results are in `seeds` order. An episode ends when
/// Gymnasium terminates or truncates it, or after `max_steps`.
pub(crate) fn run_episodes(
    task: &GymTask,
    mlp: &Mlp,
    normaliser: Option<&InputNormaliser>,
    seeds: &[(u32, u64)],
    max_steps: u32,
    on_reset: &mut dyn FnMut(usize, &[f32]),
    on_step: &mut dyn FnMut(usize, &StepView),
) -> Result<Vec<EpisodeResult>> {
    let episode_error = |i: usize, message: String| {
        let others = match seeds.len() {
            1 => String::new(),
            n => format!(", with {} more of its episodes in flight on the worker", n - 1),
        };
        Error::Gymnasium {
            task: task.name(),
            message: format!("episode {} (seed {}){others}: {message}", seeds[i].0, seeds[i].1),
        }
    };
    let pool = pool()?;
    let mut worker = pool.checkout().map_err(|m| episode_error(0, m))?;
    let mut failed_at = 0;
    let result = step_all(&mut worker, pool, task, (mlp, normaliser), seeds, max_steps, on_reset, on_step)
        .map_err(|(i, failure)| {
            failed_at = i;
            failure
        });
    pool.settle(worker, result).map_err(|message| episode_error(failed_at, message))
}

struct Running {
    ret: f64,
    steps: u32,
}

#[allow(clippy::too_many_arguments)]
fn step_all(
    worker: &mut Worker,
    pool: &Pool,
    task: &GymTask,
    (mlp, normaliser): (&Mlp, Option<&InputNormaliser>),
    seeds: &[(u32, u64)],
    max_steps: u32,
    on_reset: &mut dyn FnMut(usize, &[f32]),
    on_step: &mut dyn FnMut(usize, &StepView),
) -> std::result::Result<Vec<EpisodeResult>, (usize, Failure)> {
    let (key, make) = pool.key(task);
    if !worker.made.contains(&key) {
        let mut payload = key.to_le_bytes().to_vec();
        payload.extend_from_slice(make.as_bytes());
        worker.request(b'M', &payload).map_err(|f| (0, f))?;
        worker.made.insert(key);
    }
    let n = seeds.len();
    let obs_dim = task.spaces.obs_dim;
    let mut payload = Vec::with_capacity(8 + 8 * n);
    payload.extend_from_slice(&key.to_le_bytes());
    payload.extend_from_slice(&(n as u32).to_le_bytes());
    for &(_, seed) in seeds {
        payload.extend_from_slice(&seed.to_le_bytes());
    }
    let reply = worker.request(b'R', &payload).map_err(|f| (0, f))?;
    let mut obs = floats32(&reply, n * obs_dim).ok_or((0, garbled("reset")))?;
    let mut results = vec![None; n];
    for (i, result) in results.iter_mut().enumerate() {
        let first = &obs[i * obs_dim..(i + 1) * obs_dim];
        match NonFinite::of_observation(0, first) {
            // An episode whose first observation is not finite ends before its first step.
            Some(cut) => {
                let (index, seed) = seeds[i];
                *result = Some(EpisodeResult {
                    index,
                    seed,
                    ret: 0.0,
                    length: 0,
                    terminated: false,
                    non_finite: Some(cut),
                });
            }
            None => on_reset(i, first),
        }
    }
    let mut episodes = Episodes {
        task,
        seeds,
        mlp,
        normaliser,
        key,
        obs_dim,
        max_steps,
        running: (0..n).map(|_| Running { ret: 0.0, steps: 0 }).collect(),
        results,
        actions: vec![Vec::new(); n],
        scratch: Vec::new(),
        normalised: Vec::new(),
    };
    // Two groups of episodes in flight: while the worker steps one, the reply to the other is
    // read and its next actions computed, so neither side waits for the other to wake up.
    let mut groups: Vec<Vec<usize>> = vec![(0..n).step_by(2).collect(), (1..n).step_by(2).collect()];
    for group in &mut groups {
        group.retain(|&slot| episodes.results[slot].is_none());
    }
    groups.retain(|g| !g.is_empty());
    let mut in_flight = std::collections::VecDeque::new();
    for (g, slots) in groups.iter().enumerate() {
        worker.send(b'S', &episodes.step_request(slots, &obs)).map_err(|f| (slots[0], f))?;
        in_flight.push_back(g);
    }
    while let Some(g) = in_flight.pop_front() {
        let slots = &mut groups[g];
        let reply = worker.reply().map_err(|f| (slots[0], f))?;
        episodes.take_reply(slots, &reply, &mut obs, on_step).map_err(|f| (slots[0], f))?;
        slots.retain(|&slot| episodes.results[slot].is_none());
        if !slots.is_empty() {
            worker.send(b'S', &episodes.step_request(slots, &obs)).map_err(|f| (slots[0], f))?;
            in_flight.push_back(g);
        }
    }
    Ok(episodes.results.into_iter().map(|r| r.expect("every episode ends")).collect())
}

/// The episodes of one unit on a worker: their returns, actions and results so far.
struct Episodes<'a> {
    task: &'a GymTask,
    seeds: &'a [(u32, u64)],
    mlp: &'a Mlp,
    normaliser: Option<&'a InputNormaliser>,
    key: u32,
    obs_dim: usize,
    max_steps: u32,
    running: Vec<Running>,
    results: Vec<Option<EpisodeResult>>,
    /// The last action of each slot, as sent (every component of a Box).
    actions: Vec<Vec<f64>>,
    scratch: Vec<f32>,
    normalised: Vec<f32>,
}

impl Episodes<'_> {
    /// The step request of `slots`: the network's action for each one's observation.
    fn step_request(&mut self, slots: &[usize], obs: &[f32]) -> Vec<u8> {
        let d = self.obs_dim;
        let mut payload = Vec::with_capacity(8 + 12 * slots.len());
        payload.extend_from_slice(&self.key.to_le_bytes());
        payload.extend_from_slice(&(slots.len() as u32).to_le_bytes());
        for &slot in slots {
            payload.extend_from_slice(&(slot as u32).to_le_bytes());
        }
        for &slot in slots {
            let mut x = &obs[slot * d..(slot + 1) * d];
            if let Some(normaliser) = self.normaliser {
                normaliser.apply_into(x, &mut self.normalised);
                x = &self.normalised;
            }
            let y = self.mlp.forward(x, &mut self.scratch);
            let action = &mut self.actions[slot];
            action.clear();
            match &self.task.spaces.actions {
                GymActions::Discrete(_) => {
                    let a = argmax(y.len(), |o| y[o]);
                    payload.extend_from_slice(&(a as i64).to_le_bytes());
                    action.push(a as f64);
                }
                GymActions::Box { low, high } => {
                    for (o, &v) in y.iter().enumerate() {
                        let clipped = v.max(low[o] as f32).min(high[o] as f32);
                        payload.extend_from_slice(&clipped.to_le_bytes());
                        action.push(clipped as f64);
                    }
                }
            }
        }
        payload
    }

    /// Applies a step reply of `slots`: observations, returns, flags, and the finished episodes.
    fn take_reply(
        &mut self,
        slots: &[usize],
        reply: &[u8],
        obs: &mut [f32],
        on_step: &mut dyn FnMut(usize, &StepView),
    ) -> std::result::Result<(), Failure> {
        let (d, m) = (self.obs_dim, slots.len());
        if reply.len() != m * (4 * d + 9) {
            return Err(garbled("step"));
        }
        let stepped = floats32(reply, m * d).ok_or_else(|| garbled("step"))?;
        let (rewards, flags) = reply[4 * m * d..].split_at(8 * m);
        for (j, &slot) in slots.iter().enumerate() {
            obs[slot * d..(slot + 1) * d].copy_from_slice(&stepped[j * d..(j + 1) * d]);
            let reward = f64::from_le_bytes(rewards[8 * j..8 * j + 8].try_into().expect("8 bytes"));
            let episode = &mut self.running[slot];
            episode.ret += reward;
            episode.steps += 1;
            let terminated = flags[j] & 1 != 0;
            let truncated = flags[j] & 2 != 0 || episode.steps >= self.max_steps;
            let non_finite = NonFinite::of_step(episode.steps, reward, &obs[slot * d..(slot + 1) * d]);
            let action = &self.actions[slot];
            let (action_value, components) = match self.task.spaces.actions {
                GymActions::Discrete(_) => (Action::Discrete(action[0] as u32), &[][..]),
                GymActions::Box { .. } => (Action::Continuous(action[0]), &action[..]),
            };
            on_step(
                slot,
                &StepView {
                    step: episode.steps,
                    obs: &obs[slot * d..(slot + 1) * d],
                    state: &[],
                    action: action_value,
                    components,
                    reward,
                    terminated,
                    truncated,
                    non_finite,
                },
            );
            if terminated || truncated || non_finite.is_some() {
                let (ret, length) = (episode.ret, episode.steps);
                let (index, seed) = self.seeds[slot];
                self.results[slot] = Some(EpisodeResult { index, seed, ret, length, terminated, non_finite });
            }
        }
        Ok(())
    }
}

/// Episodes of one Gymnasium task stepped an action at a time by our side, one after another,
/// as a gradient learner trains. A session has a worker of its own, outside the pool: a
/// training holds it for its whole length while its evaluations take pool workers, and with
/// the pool's it could leave none for them.
pub struct Session {
    worker: Worker,
    task: GymTask,
    /// The episode in progress: its seed, steps so far and step cap.
    seed: u64,
    steps: u32,
    max_steps: u32,
    payload: Vec<u8>,
}

/// What a [`Session`]'s step gives back.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionStep {
    pub obs: Vec<f32>,
    pub reward: f64,
    pub terminated: bool,
    /// Gymnasium truncated the episode, or it reached the session's `max_steps`.
    pub truncated: bool,
    /// The reward or the observation is not finite: the episode cannot go on.
    pub non_finite: Option<NonFinite>,
}

impl Session {
    /// Starts a worker and makes `task` in it.
    pub fn open(task: &GymTask) -> Result<Self> {
        let fail = |message: String| Error::Gymnasium { task: task.name(), message };
        let config = &pool()?.config;
        let mut worker = Worker::start(&config.python, config.timeout).map_err(fail)?;
        let mut payload = 0u32.to_le_bytes().to_vec();
        payload.extend_from_slice(make_request(&task.id, &task.kwargs).as_bytes());
        worker.request(b'M', &payload).map_err(|f| fail(failure_text(f)))?;
        Ok(Self { worker, task: task.clone(), seed: 0, steps: 0, max_steps: 0, payload: Vec::new() })
    }

    fn fail(&self, message: String) -> Error {
        Error::Gymnasium {
            task: self.task.name(),
            message: format!("the training episode from seed {} (step {}): {message}", self.seed, self.steps),
        }
    }

    /// Where this session's worker spent its time since the last call (or its start).
    pub fn clock(&mut self) -> Result<WorkerClock> {
        let reply = self.worker.request(b'C', &[]).map_err(|f| self.fail(failure_text(f)))?;
        WorkerClock::from_reply(&reply).map_err(|m| self.fail(m))
    }

    /// Resets the environment from `seed` for an episode of at most `max_steps` steps; its
    /// first observation.
    pub fn reset(&mut self, seed: u64, max_steps: u32) -> Result<Vec<f32>> {
        (self.seed, self.steps, self.max_steps) = (seed, 0, max_steps);
        let mut payload = Vec::with_capacity(16);
        payload.extend_from_slice(&0u32.to_le_bytes());
        payload.extend_from_slice(&1u32.to_le_bytes());
        payload.extend_from_slice(&seed.to_le_bytes());
        let reply = self.worker.request(b'R', &payload).map_err(|f| self.fail(failure_text(f)))?;
        floats32(&reply, self.task.spaces.obs_dim).ok_or_else(|| self.fail(failure_text(garbled("reset"))))
    }

    /// One step with `action`: a discrete action's index, or every component of a Box action
    /// (clipped to the space's bounds, as the evaluations send it).
    pub fn step(&mut self, action: &[f64]) -> Result<SessionStep> {
        let payload = &mut self.payload;
        payload.clear();
        payload.extend_from_slice(&0u32.to_le_bytes());
        match &self.task.spaces.actions {
            GymActions::Discrete(n) => match action {
                &[a] if a >= 0.0 && a < f64::from(*n) && a.fract() == 0.0 => {
                    payload.extend_from_slice(&(a as i64).to_le_bytes())
                }
                _ => return Err(self.fail(format!("{action:?} is not one of the {n} discrete actions"))),
            },
            GymActions::Box { low, high } => {
                if action.len() != low.len() {
                    return Err(self.fail(format!(
                        "an action of {} components for a Box of {}",
                        action.len(),
                        low.len()
                    )));
                }
                for (o, &v) in action.iter().enumerate() {
                    let clipped = (v as f32).max(low[o] as f32).min(high[o] as f32);
                    payload.extend_from_slice(&clipped.to_le_bytes());
                }
            }
        }
        let reply = self.worker.request(b'T', payload).map_err(|f| self.fail(failure_text(f)))?;
        let d = self.task.spaces.obs_dim;
        if reply.len() != 4 * d + 9 {
            return Err(self.fail(failure_text(garbled("step"))));
        }
        let obs = floats32(&reply, d).expect("the size is checked");
        let reward = f64::from_le_bytes(reply[4 * d..4 * d + 8].try_into().expect("8 bytes"));
        let flags = reply[4 * d + 8];
        self.steps += 1;
        Ok(SessionStep {
            non_finite: NonFinite::of_step(self.steps, reward, &obs),
            obs,
            reward,
            terminated: flags & 1 != 0,
            truncated: flags & 2 != 0 || self.steps >= self.max_steps,
        })
    }
}

fn failure_text(failure: Failure) -> String {
    match failure {
        Failure::Refused(message) | Failure::Lost(message) => message,
    }
}

fn garbled(what: &str) -> Failure {
    Failure::Lost(format!("the worker's {what} reply has the wrong size"))
}

fn floats32(bytes: &[u8], count: usize) -> Option<Vec<f32>> {
    let bytes = bytes.get(..4 * count)?;
    Some(bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect())
}
