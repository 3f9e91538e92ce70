//! Training loops of the gradient learners on the crate's environments, as keras-rl's `fit`
//! runs them: an episode at a time, one action per env step (explored), every transition into
//! the replay memory, updates after a warm-up every `train_interval` steps, and a greedy
//! evaluation of the current network every `eval_every` steps with the fitness protocol
//! (`episodes` episodes capped at `max_steps`). What happens is reported to a
//! [`TrainingObserver`], as the evolutionary engine reports to its observers.
//!
//! Seeds: training episode `e` of task `t` resets from `derive_seed(run_seed, LearnerEpisode,
//! [t, e])`; initialisation, exploration and replay sampling draw from one stream,
//! `derive_seed(run_seed, LearnerStream, [t])`, in that order step by step; evaluation `k`'s
//! episode `e` resets from `derive_seed(run_seed, LearnerEvaluation, [t, k, e])`. Training is
//! single-threaded and so the same on any machine and thread count.
//!
//! Not here: recording, resumption and the pipeline's learner seam.

use nalgebra::DMatrix;

use super::gradient::{
    Batch, DdpgOptions, DdpgSummary, DdpgUpdate, DiscreteExploration, DqnOptions, DqnUpdate, Network,
    OrnsteinUhlenbeck, ReplayMemory, UpdateSummary,
};
use crate::env::{Action, Dynamics, Env, EnvKind, Episode, StepFlags, TaskSpec, Transition};
use crate::eval::{EpisodeResult, run_env_episode};
use crate::policy::{Activation, Mlp, NetworkShape};
use crate::rng::{Purpose, Rng, derive_seed, rng_for};
use crate::{Error, Result};

/// The settings every gradient learner shares; the defaults are the paper's code's.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSettings {
    /// The training budget in env steps.
    pub steps: u64,
    /// Replay memory size (transitions).
    pub memory: usize,
    /// Env steps before the first update.
    pub warmup: u64,
    pub batch: usize,
    /// Updates happen every this many env steps...
    pub train_interval: u64,
    /// ...this many at a time.
    pub gradient_steps: u32,
    /// Hidden layer widths of the network (the actor's, for DDPG).
    pub hidden: Vec<usize>,
    /// Episode cap on top of the environment's own time limit.
    pub max_steps: u32,
    /// keras-rl counts an episode's end by its step cap as terminal (no bootstrap); `false`
    /// bootstraps through time-limit ends.
    pub truncation_is_terminal: bool,
    /// A greedy evaluation every this many env steps (and at the end); `None`: only at the end.
    pub eval_every: Option<u64>,
    /// Episodes of each greedy evaluation.
    pub eval_episodes: u32,
}

impl Default for TrainingSettings {
    fn default() -> Self {
        Self {
            steps: 50_000,
            memory: 50_000,
            warmup: 100,
            batch: 32,
            train_interval: 1,
            gradient_steps: 1,
            hidden: vec![16, 16, 16],
            max_steps: 300,
            truncation_is_terminal: true,
            eval_every: None,
            eval_episodes: 50,
        }
    }
}

impl TrainingSettings {
    /// Refuses settings that cannot train, naming the first such setting.
    pub fn validate(&self) -> Result<()> {
        let counts = [
            ("steps", self.steps),
            ("memory", self.memory as u64),
            ("batch", self.batch as u64),
            ("train_interval", self.train_interval),
            ("gradient_steps", self.gradient_steps as u64),
            ("max_steps", self.max_steps as u64),
            ("eval_episodes", self.eval_episodes as u64),
            ("eval_every", self.eval_every.unwrap_or(1)),
        ];
        match counts.iter().find(|(_, value)| *value == 0) {
            Some(&(name, _)) => Err(Error::InvalidSetting { name, value: "0".into(), rule: "at least 1" }),
            None => Ok(()),
        }
    }
}

/// One finished training episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingEpisode {
    pub index: u64,
    pub seed: u64,
    pub ret: f64,
    pub length: u32,
    /// Env steps taken so far, this episode's included.
    pub steps: u64,
}

/// One update of a learner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateEvent {
    Dqn { number: u64, step: u64, summary: UpdateSummary, exploration: f64 },
    Ddpg { number: u64, step: u64, summary: DdpgSummary },
}

/// A greedy evaluation of the current network.
#[derive(Debug, Clone, PartialEq)]
pub struct GreedyEvaluation {
    pub index: u64,
    /// Env steps of training behind the network evaluated.
    pub steps: u64,
    pub episodes: Vec<EpisodeResult>,
    pub mean: f64,
    /// The network evaluated (the actor, for DDPG).
    pub network: Network,
}

/// Watches a training run; every method defaults to nothing.
pub trait TrainingObserver {
    fn episode(&mut self, _episode: &TrainingEpisode) -> Result<()> {
        Ok(())
    }
    fn update(&mut self, _update: &UpdateEvent) -> Result<()> {
        Ok(())
    }
    fn evaluation(&mut self, _evaluation: &GreedyEvaluation) -> Result<()> {
        Ok(())
    }
}

/// Observes nothing.
pub struct NoTrainingObserver;
impl TrainingObserver for NoTrainingObserver {}

/// What training left: the final network (the actor, for DDPG) and the last evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Trained {
    pub network: Network,
    pub last_evaluation: GreedyEvaluation,
    pub episodes: u64,
    pub updates: u64,
}

/// One running episode of any environment, with f32 observations and outside actions.
enum Running<'a> {
    CartPole(Episode<'a, crate::env::CartPole>),
    Acrobot(Episode<'a, crate::env::Acrobot>),
    Pendulum(Episode<'a, crate::env::Pendulum>),
}

impl<'a> Running<'a> {
    fn reset(env: &'a Env, seed: u64, max_steps: u32) -> Self {
        fn start<D: Dynamics>(d: &D, seed: u64, max_steps: u32) -> Episode<'_, D> {
            Episode::new(d, d.reset(&mut rng_for(seed)), Some(max_steps))
        }
        match env {
            Env::CartPole(d) => Running::CartPole(start(d, seed, max_steps)),
            Env::Acrobot(d) => Running::Acrobot(start(d, seed, max_steps)),
            Env::Pendulum(d) => Running::Pendulum(start(d, seed, max_steps)),
        }
    }

    fn observe(&self) -> Vec<f32> {
        match self {
            Running::CartPole(e) => e.observe().as_ref().to_vec(),
            Running::Acrobot(e) => e.observe().as_ref().to_vec(),
            Running::Pendulum(e) => e.observe().as_ref().to_vec(),
        }
    }

    fn step(&mut self, action: Action) -> (Transition, StepFlags) {
        match (self, action) {
            (Running::CartPole(e), Action::Discrete(a)) => e.step(a),
            (Running::Acrobot(e), Action::Discrete(a)) => e.step(a),
            (Running::Pendulum(e), Action::Continuous(u)) => e.step(u),
            _ => unreachable!("the learner matches the action space"),
        }
    }
}

/// One column of an observation.
fn column(obs: &[f32]) -> DMatrix<f32> {
    DMatrix::from_column_slice(obs.len(), 1, obs)
}

/// Greedy episodes of `mlp` on `task` with the evaluation seeds of evaluation `index`.
fn evaluate(
    task: &TaskSpec,
    mlp: &Mlp,
    run_seed: u64,
    task_index: usize,
    index: u64,
    settings: &TrainingSettings,
) -> (Vec<EpisodeResult>, f64) {
    let episodes: Vec<EpisodeResult> = (0..settings.eval_episodes)
        .map(|e| {
            let seed =
                derive_seed(run_seed, Purpose::LearnerEvaluation, &[task_index as u64, index, e as u64]);
            run_env_episode(task.env(), mlp, e, seed, settings.max_steps, &mut |_| {})
        })
        .collect();
    let mean = episodes.iter().fold(0.0, |acc, e| acc + e.ret) / episodes.len() as f64;
    (episodes, mean)
}

/// What differs between DQN and DDPG inside the shared loop.
trait Agent {
    fn action(&mut self, obs: &[f32], step: u64, rng: &mut Rng) -> Action;
    fn stored_action(action: Action) -> f32;
    fn new_episode(&mut self) {}
    fn update(&mut self, batch: &Batch, step: u64) -> UpdateEvent;
    fn policy(&self) -> &Network;
}

struct Dqn {
    update: DqnUpdate,
    exploration: DiscreteExploration,
}

impl Agent for Dqn {
    fn action(&mut self, obs: &[f32], step: u64, rng: &mut Rng) -> Action {
        let q = self.update.online.forward(&column(obs));
        Action::Discrete(self.exploration.choose(q.as_slice(), step, rng) as u32)
    }
    fn stored_action(action: Action) -> f32 {
        match action {
            Action::Discrete(a) => a as f32,
            Action::Continuous(_) => unreachable!("DQN acts discretely"),
        }
    }
    fn update(&mut self, batch: &Batch, step: u64) -> UpdateEvent {
        let summary = self.update.update(batch);
        UpdateEvent::Dqn {
            number: self.update.updates,
            step,
            summary,
            exploration: self.exploration.parameter(step),
        }
    }
    fn policy(&self) -> &Network {
        &self.update.online
    }
}

struct Ddpg {
    update: DdpgUpdate,
    noise: OrnsteinUhlenbeck,
    updates: u64,
    actor_warmup: u64,
}

impl Agent for Ddpg {
    fn action(&mut self, obs: &[f32], _step: u64, rng: &mut Rng) -> Action {
        let mu = self.update.actor.forward(&column(obs))[(0, 0)] as f64;
        Action::Continuous(mu + self.noise.sample(rng)[0])
    }
    fn stored_action(action: Action) -> f32 {
        match action {
            Action::Continuous(u) => u as f32,
            Action::Discrete(_) => unreachable!("DDPG acts continuously"),
        }
    }
    fn new_episode(&mut self) {
        self.noise.reset();
    }
    fn update(&mut self, batch: &Batch, step: u64) -> UpdateEvent {
        let summary = self.update.update(batch, step > self.actor_warmup);
        self.updates += 1;
        UpdateEvent::Ddpg { number: self.updates, step, summary }
    }
    fn policy(&self) -> &Network {
        &self.update.actor
    }
}

/// The DQN learner's own settings; the defaults are the paper's code's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DqnSettings {
    pub update: DqnOptions,
    pub exploration: DiscreteExploration,
}

/// The DDPG learner's own settings; the defaults are the paper's code's.
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgSettings {
    pub update: DdpgOptions,
    /// The critic's hidden widths over [action, observation].
    pub critic_hidden: Vec<usize>,
    /// Env steps before the actor's first update (keras-rl's `nb_steps_warmup_actor`; the
    /// critic's is the shared `warmup`).
    pub actor_warmup: u64,
    pub noise_theta: f64,
    pub noise_sigma: f64,
    pub noise_dt: f64,
}

impl Default for DdpgSettings {
    fn default() -> Self {
        Self {
            update: DdpgOptions::default(),
            critic_hidden: vec![32, 32, 32],
            actor_warmup: 100,
            noise_theta: 0.15,
            noise_sigma: 0.3,
            noise_dt: 1e-2,
        }
    }
}

fn widths(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    std::iter::once(inputs).chain(hidden.iter().copied()).chain([outputs]).collect()
}

/// Trains a DQN on task `task_index`, `task`, of a run (a discrete-action task).
pub fn train_dqn(
    task: &TaskSpec,
    task_index: usize,
    run_seed: u64,
    settings: &TrainingSettings,
    dqn: &DqnSettings,
    observer: &mut dyn TrainingObserver,
) -> Result<Trained> {
    settings.validate()?;
    let kind = task.kind();
    let actions = kind.discrete_actions().ok_or_else(|| Error::InvalidSetting {
        name: "algorithm",
        value: format!("dqn on {task}"),
        rule: "a task with discrete actions (cartpole, acrobot); pendulum takes ddpg",
    })? as usize;
    let mut rng = rng_for(derive_seed(run_seed, Purpose::LearnerStream, &[task_index as u64]));
    let online = Network::glorot_uniform(&widths(kind.obs_dim(), &settings.hidden, actions), &mut rng);
    let mut agent = Dqn { update: DqnUpdate::new(online, dqn.update), exploration: dqn.exploration };
    run(task, task_index, run_seed, settings, &mut agent, &mut rng, observer)
}

/// Trains a DDPG actor-critic on task `task_index`, `task`, of a run (a continuous task).
pub fn train_ddpg(
    task: &TaskSpec,
    task_index: usize,
    run_seed: u64,
    settings: &TrainingSettings,
    ddpg: &DdpgSettings,
    observer: &mut dyn TrainingObserver,
) -> Result<Trained> {
    settings.validate()?;
    let kind = task.kind();
    if kind.discrete_actions().is_some() {
        return Err(Error::InvalidSetting {
            name: "algorithm",
            value: format!("ddpg on {task}"),
            rule: "a task with continuous actions (pendulum); cartpole and acrobot take dqn",
        });
    }
    let mut rng = rng_for(derive_seed(run_seed, Purpose::LearnerStream, &[task_index as u64]));
    let actor = Network::glorot_uniform(&widths(kind.obs_dim(), &settings.hidden, 1), &mut rng);
    let critic = Network::glorot_uniform(&widths(1 + kind.obs_dim(), &ddpg.critic_hidden, 1), &mut rng);
    let mut agent = Ddpg {
        update: DdpgUpdate::new(actor, critic, ddpg.update),
        noise: OrnsteinUhlenbeck::new(1, ddpg.noise_theta, 0.0, ddpg.noise_sigma, ddpg.noise_dt),
        updates: 0,
        actor_warmup: ddpg.actor_warmup,
    };
    run(task, task_index, run_seed, settings, &mut agent, &mut rng, observer)
}

fn run<A: Agent>(
    task: &TaskSpec,
    task_index: usize,
    run_seed: u64,
    settings: &TrainingSettings,
    agent: &mut A,
    rng: &mut Rng,
    observer: &mut dyn TrainingObserver,
) -> Result<Trained> {
    let kind: EnvKind = task.kind();
    let shape = NetworkShape::for_env(kind, &settings.hidden, Activation::Relu)?;
    // One number per action: DQN's action index, DDPG's torque.
    let mut memory = ReplayMemory::new(settings.memory, kind.obs_dim(), 1);
    let (mut episode_index, mut updates, mut evaluations) = (0u64, 0u64, 0u64);
    let mut last_evaluation = None;
    let mut step = 0u64;
    while step < settings.steps {
        let seed = derive_seed(run_seed, Purpose::LearnerEpisode, &[task_index as u64, episode_index]);
        let mut running = Running::reset(task.env(), seed, settings.max_steps);
        agent.new_episode();
        let mut obs = running.observe();
        let mut ret = 0.0;
        let mut length = 0u32;
        loop {
            let action = agent.action(&obs, step, rng);
            let (transition, flags) = running.step(action);
            let next = running.observe();
            let terminal = flags.terminated || (flags.truncated && settings.truncation_is_terminal);
            memory.push(&obs, &[A::stored_action(action)], transition.reward as f32, &next, terminal);
            step += 1;
            length += 1;
            ret += transition.reward;
            if step > settings.warmup && step.is_multiple_of(settings.train_interval) {
                for _ in 0..settings.gradient_steps {
                    let batch = memory.sample(settings.batch, rng);
                    observer.update(&agent.update(&batch, step))?;
                    updates += 1;
                }
            }
            if settings.eval_every.is_some_and(|every| step.is_multiple_of(every)) || step == settings.steps {
                let mlp = agent.policy().to_mlp(&shape);
                let (episodes, mean) = evaluate(task, &mlp, run_seed, task_index, evaluations, settings);
                let evaluation = GreedyEvaluation {
                    index: evaluations,
                    steps: step,
                    episodes,
                    mean,
                    network: agent.policy().clone(),
                };
                observer.evaluation(&evaluation)?;
                evaluations += 1;
                last_evaluation = Some(evaluation);
            }
            obs = next;
            if flags.terminated || flags.truncated || step == settings.steps {
                break;
            }
        }
        observer.episode(&TrainingEpisode { index: episode_index, seed, ret, length, steps: step })?;
        episode_index += 1;
    }
    Ok(Trained {
        network: agent.policy().clone(),
        last_evaluation: last_evaluation.expect("the last step evaluates"),
        episodes: episode_index,
        updates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records what a training run reports.
    #[derive(Default)]
    struct Collect {
        episodes: Vec<TrainingEpisode>,
        updates: u64,
        evaluations: Vec<(u64, f64)>,
    }

    impl TrainingObserver for Collect {
        fn episode(&mut self, e: &TrainingEpisode) -> Result<()> {
            self.episodes.push(*e);
            Ok(())
        }
        fn update(&mut self, _: &UpdateEvent) -> Result<()> {
            self.updates += 1;
            Ok(())
        }
        fn evaluation(&mut self, e: &GreedyEvaluation) -> Result<()> {
            self.evaluations.push((e.steps, e.mean));
            Ok(())
        }
    }

    fn short() -> TrainingSettings {
        TrainingSettings {
            steps: 1_500,
            eval_every: Some(500),
            eval_episodes: 3,
            ..TrainingSettings::default()
        }
    }

    #[test]
    fn dqn_training_reports_every_episode_update_and_evaluation_and_repeats_from_its_seed() {
        let task = TaskSpec::parse("cartpole:A").unwrap();
        let mut seen = Collect::default();
        let trained = train_dqn(&task, 0, 42, &short(), &DqnSettings::default(), &mut seen).unwrap();
        assert_eq!(seen.episodes.last().unwrap().steps, 1_500);
        assert_eq!(seen.episodes.iter().map(|e| e.length as u64).sum::<u64>(), 1_500);
        assert_eq!(seen.updates, 1_500 - 100, "one update per step after the warm-up");
        assert_eq!(seen.evaluations.iter().map(|e| e.0).collect::<Vec<_>>(), [500, 1_000, 1_500]);
        assert_eq!(trained.last_evaluation.episodes.len(), 3);
        let again =
            train_dqn(&task, 0, 42, &short(), &DqnSettings::default(), &mut NoTrainingObserver).unwrap();
        assert_eq!(again, trained, "the same seed trains the same network");
        let other =
            train_dqn(&task, 0, 43, &short(), &DqnSettings::default(), &mut NoTrainingObserver).unwrap();
        assert_ne!(other.network, trained.network);
    }

    #[test]
    fn settings_that_cannot_train_are_refused_by_name() {
        let task = TaskSpec::parse("cartpole:A").unwrap();
        let zero_batch = TrainingSettings { batch: 0, ..short() };
        let error = train_dqn(&task, 0, 1, &zero_batch, &DqnSettings::default(), &mut NoTrainingObserver);
        assert_eq!(error.unwrap_err().to_string(), "setting `batch` must be at least 1, got 0");
        let never = TrainingSettings { eval_every: Some(0), ..short() };
        let error = train_dqn(&task, 0, 1, &never, &DqnSettings::default(), &mut NoTrainingObserver);
        assert_eq!(error.unwrap_err().to_string(), "setting `eval_every` must be at least 1, got 0");
    }

    #[test]
    fn ddpg_trains_on_pendulum_and_each_learner_refuses_the_other_action_space() {
        let pendulum = TaskSpec::parse("pendulum:A").unwrap();
        let mut seen = Collect::default();
        let trained = train_ddpg(&pendulum, 0, 1, &short(), &DdpgSettings::default(), &mut seen).unwrap();
        // Pendulum episodes last 200 steps; the budget cuts the eighth at 100.
        let lengths: Vec<u32> = seen.episodes.iter().map(|e| e.length).collect();
        assert_eq!(lengths, [200, 200, 200, 200, 200, 200, 200, 100]);
        assert!(trained.network.layers.iter().all(|l| l.weights.iter().all(|w| w.is_finite())));
        let wrong = train_dqn(&pendulum, 0, 1, &short(), &DqnSettings::default(), &mut NoTrainingObserver);
        assert!(wrong.unwrap_err().to_string().contains("pendulum takes ddpg"));
        let cartpole = TaskSpec::parse("cartpole:A").unwrap();
        let wrong = train_ddpg(&cartpole, 0, 1, &short(), &DdpgSettings::default(), &mut NoTrainingObserver);
        assert!(wrong.unwrap_err().to_string().contains("cartpole and acrobot take dqn"));
    }
}
