//! Fitness evaluation: run a genome's decoded policy on a task for a number of episodes and
//! report each episode's seed, return and length, their mean, and the env steps spent.
//!
//! Episode `e` of genome `g` on task `t` starts from the reset drawn with the seed
//! [`episode_seed`]`(run_seed, purpose, g, t, e)`, so any single episode can be re-run alone
//! ([`run_episode`]). A candidate's episodes are stepped in lockstep, the network evaluated over
//! 16 episodes at once, finished episodes compacted out; every episode computes exactly the
//! sequence of operations of the scalar path, so results are bit-identical to it. Work is split
//! into fixed units (a candidate and up to [`EPISODE_CHUNK`] of its episodes), independent of
//! the thread count, and results are gathered in order: any number of rayon threads gives the
//! same bits.
//!
//! A function task (`cec17:...`) has no episodes: a candidate's evaluation is the negated
//! objective of its genes, with no episodes and no env steps, computed in fixed units of
//! [`FUNCTION_CHUNK`] candidates and gathered in order.
//!
//! With observation normalisation ([`Evaluator::evaluate_normalised`], Gymnasium tasks only),
//! each policy reads its observations through a normaliser fixed before the evaluation starts,
//! and the observations read are counted per episode and summed in unit order.
//!
//! Pure: no I/O. Not here: choosing candidates (see `mfea`).

mod lockstep;
mod observations;

use rayon::prelude::*;

use crate::env::{Dynamics, Env, Episode, EpisodeResult, NonFinite, Physics, Runner, StepView, TaskSpec};
use crate::policy::{InputNormaliser, Kernel, Lanes, Mlp, NetworkShape, UnifiedLayout, argmax};
use crate::rng::{Purpose, derive_seed, rng_for};
use crate::{Error, Result};

pub use lockstep::run_lockstep;
pub use observations::{ObservationStats, VARIANCE_FLOOR};

/// Episodes per unit of parallel work.
pub const EPISODE_CHUNK: usize = 64;

/// Candidates per unit of parallel work on function tasks.
pub const FUNCTION_CHUNK: usize = 64;

/// The seed of one episode's reset, by a fixed formula (see `rng::derive_seed`):
/// `derive_seed(run_seed, purpose, [genome_id, task, episode])`.
pub fn episode_seed(run_seed: u64, purpose: Purpose, genome_id: u64, task: usize, episode: u32) -> u64 {
    derive_seed(run_seed, purpose, &[genome_id, task as u64, episode as u64])
}

/// One genome evaluated on one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub genome_id: u64,
    pub task: usize,
    pub episodes: Vec<EpisodeResult>,
    /// The sum of the returns in episode order, divided by the episode count; NaN when an
    /// episode met a value of the environment that is not finite (see [`Evaluation::non_finite`]).
    pub mean: f64,
    /// Steps actually simulated: the sum of the episode lengths.
    pub env_steps: u64,
}

impl Evaluation {
    /// The first value of the environment that was not finite, with the episode it ended; `None`
    /// for an evaluation read from a log (which keeps only its NaN mean) or a healthy one.
    pub fn non_finite(&self) -> Option<(&EpisodeResult, NonFinite)> {
        self.episodes.iter().find_map(|e| e.non_finite.map(|n| (e, n)))
    }
}

/// What a policy is made of: genes of the unified search space (evolved; decoded through the
/// layout into the task's network) or the task network's own weights (learned by gradient; in
/// the order of [`Mlp::parameters`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parameters<'a> {
    Genes(&'a [f64]),
    Weights(&'a [f32]),
}

/// A genome to evaluate on one task.
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    pub genome_id: u64,
    pub genes: &'a [f64],
    pub task: usize,
}

/// How episodes are run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeSettings {
    pub episodes: u32,
    /// A cap on top of each environment's own time limit.
    pub max_steps: u32,
}

impl EpisodeSettings {
    pub fn new(episodes: u32, max_steps: u32) -> Result<Self> {
        if episodes == 0 {
            return Err(Error::InvalidSetting { name: "episodes", value: "0".into(), rule: "at least 1" });
        }
        if max_steps == 0 {
            return Err(Error::InvalidSetting { name: "max_steps", value: "0".into(), rule: "at least 1" });
        }
        Ok(Self { episodes, max_steps })
    }
}

/// How episodes are computed. Every engine gives the same bits; they differ in speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// One episode at a time, one network pass per step: the reference.
    Scalar,
    /// A candidate's episodes in lockstep, the network batched over lanes on this kernel, the
    /// physics stepped as `Physics` says.
    Lockstep(Kernel, Physics),
}

impl Default for Engine {
    fn default() -> Self {
        Engine::Lockstep(Kernel::best(), Physics::best())
    }
}

/// Tasks, their unified layout and episode settings: everything fitness depends on.
#[derive(Debug, Clone)]
pub struct Evaluator {
    tasks: Vec<TaskSpec>,
    layout: UnifiedLayout,
    settings: EpisodeSettings,
    engine: Engine,
}

impl Evaluator {
    pub fn new(tasks: Vec<TaskSpec>, layout: UnifiedLayout, settings: EpisodeSettings) -> Result<Self> {
        let fits = |task: &TaskSpec, shape: &NetworkShape| {
            NetworkShape::for_task(task, &shape.hidden, shape.activation).is_ok_and(|s| s == *shape)
        };
        let shapes_fit = layout.tasks.len() == tasks.len()
            && tasks.iter().zip(&layout.tasks).all(|(task, l)| fits(task, &l.shape));
        if !shapes_fit {
            return Err(Error::InvalidSetting {
                name: "layout",
                value: format!("{} task layouts for {} tasks", layout.tasks.len(), tasks.len()),
                rule: "one network per task, shaped for its environment",
            });
        }
        let functions = tasks.iter().filter(|t| !t.has_episodes()).count();
        if functions != 0 && functions != tasks.len() {
            return Err(Error::InvalidSetting {
                name: "tasks",
                value: tasks.iter().map(|t| t.name()).collect::<Vec<_>>().join(", "),
                rule: "all function tasks or none",
            });
        }
        Ok(Self { tasks, layout, settings, engine: Engine::default() })
    }

    /// The same evaluator on another engine.
    pub(crate) fn with_engine(mut self, engine: Engine) -> Self {
        self.engine = engine;
        self
    }

    pub fn tasks(&self) -> &[TaskSpec] {
        &self.tasks
    }

    pub fn layout(&self) -> &UnifiedLayout {
        &self.layout
    }

    pub fn settings(&self) -> EpisodeSettings {
        self.settings
    }

    /// Evaluates every candidate, in parallel, returning the evaluations in candidate order.
    /// Only a Gymnasium task can fail (its worker died or refused).
    pub fn evaluate(
        &self,
        run_seed: u64,
        purpose: Purpose,
        candidates: &[Candidate],
    ) -> Result<Vec<Evaluation>> {
        if self.tasks.first().is_some_and(|t| !t.has_episodes()) {
            return Ok(self.evaluate_functions(candidates));
        }
        let units = self.units(candidates);
        let results: Vec<Vec<EpisodeResult>> = units
            .par_iter()
            .map(|&(c, k)| {
                let candidate = &candidates[c];
                let mlp = self.layout.decode(candidate.genes, candidate.task);
                self.run_unit(run_seed, purpose, candidate.genome_id, candidate.task, (&mlp, None), k, None)
            })
            .collect::<Result<_>>()?;
        Ok(self.gather(candidates, results))
    }

    /// [`Evaluator::evaluate`] with observation normalisation: each candidate's policy reads
    /// its observations through the normaliser of its task's `stats` (raw before any), and the
    /// observations its policies read are counted per task, in unit order: the statistics of
    /// this evaluation alone. Gymnasium tasks only.
    pub fn evaluate_normalised(
        &self,
        run_seed: u64,
        purpose: Purpose,
        candidates: &[Candidate],
        stats: &[ObservationStats],
        clip: f32,
    ) -> Result<(Vec<Evaluation>, Vec<ObservationStats>)> {
        let normalisers: Vec<Option<InputNormaliser>> = stats.iter().map(|s| s.normaliser(clip)).collect();
        let units = self.units(candidates);
        let observed: Vec<(Vec<EpisodeResult>, ObservationStats)> = units
            .par_iter()
            .map(|&(c, k)| {
                let Candidate { genome_id, genes, task } = candidates[c];
                let mlp = self.layout.decode(genes, task);
                let mut seen = ObservationStats::new(self.tasks[task].obs_dim());
                let policy = (&mlp, normalisers[task].as_ref());
                let results =
                    self.run_unit(run_seed, purpose, genome_id, task, policy, k, Some(&mut seen))?;
                Ok((results, seen))
            })
            .collect::<Result<_>>()?;
        let mut this_evaluation: Vec<ObservationStats> =
            self.tasks.iter().map(|t| ObservationStats::new(t.obs_dim())).collect();
        for (&(c, _), (_, seen)) in units.iter().zip(&observed) {
            this_evaluation[candidates[c].task].merge(seen);
        }
        let results = observed.into_iter().map(|(results, _)| results).collect();
        Ok((self.gather(candidates, results), this_evaluation))
    }

    /// The units of work of `candidates`, as (candidate, unit of it), in order.
    fn units(&self, candidates: &[Candidate]) -> Vec<(usize, usize)> {
        let chunks = self.chunks();
        (0..candidates.len()).flat_map(|c| (0..chunks).map(move |k| (c, k))).collect()
    }

    /// Each candidate's evaluation from its units' episodes, in candidate order.
    fn gather(&self, candidates: &[Candidate], units: Vec<Vec<EpisodeResult>>) -> Vec<Evaluation> {
        let mut chunks = units.into_iter();
        candidates
            .iter()
            .map(|candidate| {
                let episodes: Vec<EpisodeResult> = chunks.by_ref().take(self.chunks()).flatten().collect();
                summarise(candidate.genome_id, candidate.task, episodes)
            })
            .collect()
    }

    /// Evaluates one network as the policy `genome_id` of `task`, as [`Evaluator::evaluate`]
    /// evaluates a genome: the same episode seeds, units and engine.
    pub fn evaluate_network(
        &self,
        run_seed: u64,
        purpose: Purpose,
        genome_id: u64,
        task: usize,
        mlp: &Mlp,
    ) -> Result<Evaluation> {
        let results: Vec<Vec<EpisodeResult>> = (0..self.chunks())
            .into_par_iter()
            .map(|k| self.run_unit(run_seed, purpose, genome_id, task, (mlp, None), k, None))
            .collect::<Result<_>>()?;
        Ok(summarise(genome_id, task, results.into_iter().flatten().collect()))
    }

    /// Function tasks' candidates: fitness is the negated objective; no episodes.
    fn evaluate_functions(&self, candidates: &[Candidate]) -> Vec<Evaluation> {
        candidates
            .par_chunks(FUNCTION_CHUNK)
            .flat_map_iter(|chunk| {
                let mut scratch = Vec::new();
                chunk
                    .iter()
                    .map(|c| {
                        let function = self.tasks[c.task].function_task().expect("all tasks are functions");
                        let objective = function.objective(c.genes, &mut scratch);
                        Evaluation {
                            genome_id: c.genome_id,
                            task: c.task,
                            episodes: Vec::new(),
                            mean: -objective,
                            env_steps: 0,
                        }
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Units of work per candidate.
    fn chunks(&self) -> usize {
        (self.settings.episodes as usize).div_ceil(EPISODE_CHUNK)
    }

    /// Unit `k` of a candidate: its episodes `k * EPISODE_CHUNK` onwards, up to a chunk, the
    /// observations its policy reads added to `seen` (if given).
    #[allow(clippy::too_many_arguments)]
    fn run_unit(
        &self,
        run_seed: u64,
        purpose: Purpose,
        genome_id: u64,
        task: usize,
        policy: (&Mlp, Option<&InputNormaliser>),
        k: usize,
        seen: Option<&mut ObservationStats>,
    ) -> Result<Vec<EpisodeResult>> {
        let first = k * EPISODE_CHUNK;
        let last = (first + EPISODE_CHUNK).min(self.settings.episodes as usize);
        let seeds: Vec<(u32, u64)> = (first as u32..last as u32)
            .map(|e| (e, episode_seed(run_seed, purpose, genome_id, task, e)))
            .collect();
        self.run_chunk(task, policy, &seeds, seen).map_err(|e| match e {
            Error::Gymnasium { task, message } => {
                Error::Gymnasium { task, message: format!("genome {genome_id}, {message}") }
            }
            other => other,
        })
    }

    /// The network of `parameters` on `task`; `None` if learned weights do not fit its shape.
    pub fn network(&self, parameters: Parameters, task: usize) -> Option<Mlp> {
        match parameters {
            Parameters::Genes(genes) => Some(self.layout.decode(genes, task)),
            Parameters::Weights(weights) => Mlp::from_parameters(&self.layout.tasks[task].shape, weights),
        }
    }

    fn run_chunk(
        &self,
        task: usize,
        (mlp, normaliser): (&Mlp, Option<&InputNormaliser>),
        seeds: &[(u32, u64)],
        seen: Option<&mut ObservationStats>,
    ) -> Result<Vec<EpisodeResult>> {
        fn on<D: Actor>(
            d: &D,
            engine: Engine,
            mlp: &Mlp,
            seeds: &[(u32, u64)],
            max_steps: u32,
        ) -> Vec<EpisodeResult>
        where
            D::Action: Into<crate::env::Action>,
        {
            match engine {
                Engine::Lockstep(kernel, physics) => run_lockstep(d, kernel, physics, mlp, seeds, max_steps),
                Engine::Scalar => seeds
                    .iter()
                    .map(|&(index, seed)| run_episode(d, mlp, index, seed, max_steps, &mut |_| {}))
                    .collect(),
            }
        }
        let max_steps = self.settings.max_steps;
        let observing = normaliser.is_some() || seen.is_some();
        match self.tasks[task].runner() {
            Runner::Builtin(_) if observing => Err(builtin_normalised(&self.tasks[task])),
            Runner::Builtin(env) => Ok(with_env!(env, d => on(d, self.engine, mlp, seeds, max_steps))),
            Runner::Gymnasium(gym) => {
                let Some(seen) = seen else {
                    return crate::bridge::run_episodes(
                        gym,
                        mlp,
                        normaliser,
                        seeds,
                        max_steps,
                        &mut |_, _| {},
                        &mut |_, _| {},
                    );
                };
                // Per episode, then in episode order: the sums do not depend on how the
                // worker's replies interleave.
                let mut episodes = vec![ObservationStats::new(gym.spaces.obs_dim); seeds.len()];
                let mut steps = episodes.clone();
                let results = crate::bridge::run_episodes(
                    gym,
                    mlp,
                    normaliser,
                    seeds,
                    max_steps,
                    &mut |i, obs| episodes[i].add(obs),
                    // The last observation of an episode is never read by its policy.
                    &mut |i, step| {
                        if !step.is_last() {
                            steps[i].add(step.obs)
                        }
                    },
                )?;
                for (episode, steps) in episodes.iter_mut().zip(&steps) {
                    episode.merge(steps);
                    seen.merge(episode);
                }
                Ok(results)
            }
            Runner::Function(_) => Err(no_episodes(&self.tasks[task])),
        }
    }

    /// Re-runs one episode of `mlp` on `task` alone on the scalar path, its observations
    /// through `normaliser` (Gymnasium tasks only), calling `on_step` after every step.
    pub fn run_episode(
        &self,
        mlp: &Mlp,
        normaliser: Option<&InputNormaliser>,
        task: usize,
        seed: u64,
        on_step: &mut dyn FnMut(&StepView),
    ) -> Result<EpisodeResult> {
        let max_steps = self.settings.max_steps;
        match self.tasks[task].runner() {
            Runner::Builtin(_) if normaliser.is_some() => Err(builtin_normalised(&self.tasks[task])),
            Runner::Builtin(env) => Ok(run_env_episode(env, mlp, 0, seed, max_steps, on_step)),
            Runner::Gymnasium(gym) => {
                let mut results = crate::bridge::run_episodes(
                    gym,
                    mlp,
                    normaliser,
                    &[(0, seed)],
                    max_steps,
                    &mut |_, _| {},
                    &mut |_, view| on_step(view),
                )?;
                Ok(results.remove(0))
            }
            Runner::Function(_) => Err(no_episodes(&self.tasks[task])),
        }
    }
}

/// One episode's transitions, as a replay memory takes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Experience {
    /// The `length + 1` observations, one after another (`observation width` floats each).
    pub observations: Vec<f32>,
    /// Per step, the action as numbers: a discrete action's index; a continuous action's
    /// components (one for a built-in environment, as the policy gave it and the environment
    /// clips it; a Gymnasium Box's as sent, clipped to its bounds).
    pub actions: Vec<f32>,
    pub rewards: Vec<f64>,
    pub terminated: bool,
    pub truncated: bool,
}

impl Experience {
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Numbers per step in `actions`.
    pub(crate) fn action_width(&self) -> usize {
        self.actions.len() / self.len().max(1)
    }

    fn record(&mut self, step: &StepView) {
        self.observations.extend_from_slice(step.obs);
        match step.action {
            crate::env::Action::Discrete(a) => self.actions.push(a as f32),
            crate::env::Action::Continuous(_) => {
                self.actions.extend(step.components.iter().map(|&u| u as f32))
            }
        }
        self.rewards.push(step.reward);
        (self.terminated, self.truncated) = (step.terminated, step.truncated);
    }
}

impl Evaluator {
    /// Re-runs one episode of `mlp` on `task` from `seed` and keeps its transitions: a built-in
    /// environment's on the scalar path (the engines agree bit for bit, so the transitions are
    /// the evaluation's), a Gymnasium task's through the workers (its reset from the seed makes
    /// the same episode).
    pub(crate) fn experience(&self, mlp: &Mlp, task: usize, seed: u64) -> Result<Experience> {
        fn first_observation<D: Dynamics>(d: &D, seed: u64) -> Vec<f32> {
            Episode::new(d, d.reset(&mut rng_for(seed)), None).observe().as_ref().to_vec()
        }
        let spec = &self.tasks[task];
        let mut experience = Experience {
            observations: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: false,
            truncated: false,
        };
        let max_steps = self.settings.max_steps;
        match spec.runner() {
            Runner::Builtin(env) => {
                experience.observations = with_env!(env, d => first_observation(d, seed));
                run_env_episode(env, mlp, 0, seed, max_steps, &mut |step| experience.record(step));
            }
            Runner::Gymnasium(gym) => {
                let mut first = Vec::new();
                crate::bridge::run_episodes(
                    gym,
                    mlp,
                    None,
                    &[(0, seed)],
                    max_steps,
                    &mut |_, obs| first.extend_from_slice(obs),
                    &mut |_, step| experience.record(step),
                )?;
                first.append(&mut experience.observations);
                experience.observations = first;
            }
            Runner::Function(_) => return Err(no_episodes(spec)),
        }
        Ok(experience)
    }
}

/// The error for a function task asked for episodes.
fn no_episodes(spec: &TaskSpec) -> Error {
    Error::FunctionTask { task: spec.name(), message: "a function has no episodes to run".to_string() }
}

/// The error for observation normalisation on a built-in environment.
pub(crate) fn builtin_normalised(spec: &TaskSpec) -> Error {
    Error::InvalidSetting {
        name: "normalise_observations",
        value: format!("true with task {}", spec.name()),
        rule: "Gymnasium tasks only (the built-in environments' observations are already of unit scale)",
    }
}

/// The error for a function task given to `what`, which needs episodes.
pub(crate) fn needs_episodes(spec: &TaskSpec, what: &str) -> Error {
    Error::FunctionTask {
        task: spec.name(),
        message: format!(
            "{what} need an environment's episodes; a function task runs under the evolutionary algorithms"
        ),
    }
}

/// [`run_episode`] on any environment: one episode of `mlp` on `env` from `seed`.
pub fn run_env_episode(
    env: &Env,
    mlp: &Mlp,
    index: u32,
    seed: u64,
    max_steps: u32,
    on_step: &mut dyn FnMut(&StepView),
) -> EpisodeResult {
    with_env!(env, d => run_episode(d, mlp, index, seed, max_steps, on_step))
}

fn summarise(genome_id: u64, task: usize, episodes: Vec<EpisodeResult>) -> Evaluation {
    let total: f64 = episodes.iter().fold(0.0, |acc, e| acc + e.ret);
    let env_steps = episodes.iter().map(|e| e.length as u64).sum();
    // An episode cut by a non-finite value has a return that is no fitness (a short one, if an
    // observation cut it): the evaluation has none either.
    let cut = episodes.iter().any(|e| e.non_finite.is_some());
    let mean = if cut { f64::NAN } else { total / episodes.len() as f64 };
    Evaluation { genome_id, task, episodes, mean, env_steps }
}

/// What a network's outputs mean for an environment: every environment whose action type
/// says how to read outputs.
pub trait Actor: Dynamics {
    /// The action for lane `lane` of batched outputs `y[o][lane]`.
    fn act_lane(y: &[Lanes], lane: usize) -> Self::Action;
    /// The action for one output vector.
    fn act(y: &[f32]) -> Self::Action;
}

/// How a network's outputs become an action of this type.
pub(crate) trait FromOutputs: Sized {
    fn from_lane(y: &[Lanes], lane: usize) -> Self;
    fn from_outputs(y: &[f32]) -> Self;
}

/// A discrete action: the greedy choice over the outputs.
impl FromOutputs for u32 {
    #[inline]
    fn from_lane(y: &[Lanes], lane: usize) -> u32 {
        argmax(y.len(), |o| y[o][lane])
    }
    fn from_outputs(y: &[f32]) -> u32 {
        argmax(y.len(), |o| y[o])
    }
}

/// A continuous action: the first output, which the environment bounds.
impl FromOutputs for f64 {
    #[inline]
    fn from_lane(y: &[Lanes], lane: usize) -> f64 {
        y[0][lane] as f64
    }
    fn from_outputs(y: &[f32]) -> f64 {
        y[0] as f64
    }
}

impl<D: Dynamics> Actor for D
where
    D::Action: FromOutputs,
{
    #[inline]
    fn act_lane(y: &[Lanes], lane: usize) -> D::Action {
        D::Action::from_lane(y, lane)
    }
    fn act(y: &[f32]) -> D::Action {
        D::Action::from_outputs(y)
    }
}

/// The scalar reference: one episode from `seed`, one network pass per step.
pub fn run_episode<D: Actor>(
    dynamics: &D,
    mlp: &Mlp,
    index: u32,
    seed: u64,
    max_steps: u32,
    on_step: &mut dyn FnMut(&StepView),
) -> EpisodeResult
where
    D::Action: Into<crate::env::Action>,
{
    let initial = dynamics.reset(&mut rng_for(seed));
    let mut episode = Episode::new(dynamics, initial, Some(max_steps));
    let mut scratch = Vec::new();
    let mut ret = 0.0;
    loop {
        let obs = episode.observe();
        let action = D::act(mlp.forward(obs.as_ref(), &mut scratch));
        let (transition, flags) = episode.step(action);
        ret += transition.reward;
        let obs = episode.observe();
        let action: crate::env::Action = action.into();
        let component = match action {
            crate::env::Action::Continuous(u) => Some(u),
            crate::env::Action::Discrete(_) => None,
        };
        on_step(&StepView {
            step: episode.steps(),
            obs: obs.as_ref(),
            state: episode.state().as_ref(),
            action,
            components: component.as_slice(),
            reward: transition.reward,
            terminated: flags.terminated,
            truncated: flags.truncated,
            non_finite: None,
        });
        if flags.terminated || flags.truncated {
            let length = episode.steps();
            return EpisodeResult {
                index,
                seed,
                ret,
                length,
                terminated: flags.terminated,
                non_finite: None,
            };
        }
    }
}
