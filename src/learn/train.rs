//! The gradient learners as [`Learner`]s of the engine: DQN and DDPG train one task's network
//! as keras-rl's `fit` does (an episode at a time, one explored action per env step, every
//! transition into the replay memory, updates after a warm-up every `train_interval` steps)
//! and, every `eval_every` env steps and at the end, evaluate the current network greedily
//! with the experiment's fitness protocol (`episodes` episodes capped at `max_steps`, on the
//! evaluator's engine). `dql-transfer` chains such trainings, one [`Phase`] per task: the
//! source's from scratch, then each target's from copied layers ([`copy_layers`]).
//!
//! An iteration is one stretch of a phase and its evaluation (or a target's start, evaluated
//! as it starts). Every evaluated network is a policy with the next id, reported as a genome
//! with its weights (raw f32, in the order of `Mlp::parameters`), then its evaluation and the
//! iteration's end; training episodes and updates in between are reported as they happen.
//! Iteration 0 is every task's initial network, before any training.
//!
//! Seeds, for task `t`: training episode `e` resets from `derive_seed(run_seed, LearnerEpisode,
//! [t, e])`; initialisation, exploration and replay sampling draw from one stream,
//! `derive_seed(run_seed, LearnerStream, [t])`, in that order step by step; policy `k`'s
//! evaluation episode `e` resets from `episode_seed(run_seed, LearnerEvaluation, k, t, e)`.
//! Training itself is sequential and so the same on any thread count; evaluations are
//! bit-identical whatever the engine and threads (see `eval`). A Gymnasium task's training
//! episodes run in a bridge `Session` (a worker of the run's own), reset from the same seeds.

use super::agent::Agent;
use super::gradient::{Batch, DdpgUpdate, DqnUpdate, Network, OrnsteinUhlenbeck, ReplayMemory};
use super::networks::{action_bounds, copy_layers, initial_networks};
use super::settings::{DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, Phase};
use super::stepper::Stepper;
use super::trunk::SharedTrunk;
use crate::engine::{
    Best, Divergence, Event, FinishedEvent, GenerationEvent, GenomeEvent, Operator, TrainingEpisode,
    UpdateEvent, UpdateSummary,
};
use crate::engine::{Learner, Observer};
use crate::env::{NonFinite, StepFlags};
use crate::eval::{Evaluation, Evaluator, needs_episodes};
use crate::policy::{Activation, Mlp, NetworkShape};
use crate::rng::{Purpose, Rng, derive_seed, rng_for};
use crate::{Error, Result};

/// A training episode in progress (in its run's stepper).
struct Ongoing {
    obs: Vec<f32>,
    index: u64,
    seed: u64,
    ret: f64,
    length: u32,
}

/// A task's networks as initialised, and its stream, until its phase starts.
struct Fresh {
    policy: Network,
    /// DDPG's critic.
    critic: Option<Network>,
    rng: Rng,
}

/// The phase being trained.
struct PhaseRun<'e> {
    agent: Agent,
    stepper: Stepper<'e>,
    memory: ReplayMemory,
    rng: Rng,
    /// Env steps of this phase so far.
    step: u64,
    episode: Option<Ongoing>,
    /// Episodes of this phase's task so far.
    episodes: u64,
}

/// Everything a gradient learner carries from one iteration to the next.
pub struct TrainingState<'e> {
    /// The current phase (one after another); 0 when every task trains at once.
    phase: usize,
    /// The current phase's run; when every task trains at once, every task's, in task order.
    runs: Vec<PhaseRun<'e>>,
    /// `multitask-dql`'s shared trunk.
    trunk: Option<SharedTrunk>,
    /// Per task: its initial networks, until its phase starts.
    fresh: Vec<Option<Fresh>>,
    /// Per task: its policy network at the end of its phase.
    finals: Vec<Option<Network>>,
    /// Env steps of training so far, every phase's.
    step: u64,
    iteration: u32,
    next_id: u64,
    updates: u64,
    evaluations: u64,
    /// Per task: the latest policy and its evaluation's mean.
    latest: Vec<Best>,
    /// Set when training diverged: the run ends with this iteration.
    diverged: Option<Divergence>,
}

impl<'e> TrainingState<'e> {
    /// A run before iteration 0: `runs` started, nothing evaluated; `finals` has one slot per task.
    fn start(runs: Vec<PhaseRun<'e>>, trunk: Option<SharedTrunk>, finals: Vec<Option<Network>>) -> Self {
        let tasks = finals.len();
        Self {
            phase: 0,
            runs,
            trunk,
            fresh: Vec::new(),
            finals,
            step: 0,
            iteration: 0,
            next_id: 0,
            updates: 0,
            evaluations: 0,
            latest: vec![Best { fitness: f64::NAN, genome_id: 0 }; tasks],
            diverged: None,
        }
    }

    /// The network that acts in the current (or last) phase, as it is now (training every task
    /// at once: the first task's).
    pub fn network(&self) -> &Network {
        self.runs[0].agent.policy()
    }

    /// The network of the `k`-th task trained at once (the current phase's for `k = 0`).
    #[cfg(test)]
    pub(crate) fn network_of(&self, k: usize) -> &Network {
        self.runs[k].agent.policy()
    }

    /// Training episodes finished in the current (or last) phase, the one cut by the budget
    /// included (training every task at once: the first task's).
    pub fn episodes(&self) -> u64 {
        self.runs[0].episodes
    }

    /// Updates of every phase.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Run `which`'s DQN update, if its learner is DQN.
    pub(super) fn dqn_mut(&mut self, which: usize) -> Option<&mut DqnUpdate> {
        match &mut self.runs[which].agent {
            Agent::Dqn { update, .. } => Some(update),
            Agent::Ddpg { .. } => None,
        }
    }

    /// The event of run `which`'s DQN update made with others, at its current env step.
    pub(super) fn dqn_updated(&self, which: usize, task: usize, summary: UpdateSummary) -> UpdateEvent {
        let run = &self.runs[which];
        run.agent.dqn_updated(task, run.step, summary)
    }

    /// Run `which`'s update of its own (the ones not made with others).
    pub(super) fn update_alone(&mut self, which: usize, task: usize, batch: &Batch) -> UpdateEvent {
        let run = &mut self.runs[which];
        run.agent.update(task, batch, run.step)
    }
}

/// A gradient learner (DQN, DDPG, or both in turn under `dql-transfer`) bound to its
/// settings, its tasks' evaluator and the run seed.
pub struct GradientLearner<'e> {
    settings: GradientSettings,
    evaluator: &'e Evaluator,
    run_seed: u64,
    phases: Vec<Phase>,
}

/// Which learner trains a task, with its options.
enum TaskLearner<'s> {
    Dqn(&'s DqnSettings),
    Ddpg(&'s DdpgSettings, usize),
}

impl<'e> GradientLearner<'e> {
    /// Refuses what the learner cannot train: several tasks for DQN or DDPG (one for
    /// `dql-transfer`), the wrong action space, a tanh network, settings of zero, a source or
    /// layer count that does not exist.
    pub fn new(settings: GradientSettings, evaluator: &'e Evaluator, run_seed: u64) -> Result<Self> {
        settings.training.validate()?;
        let name = settings.algorithm.name();
        let tasks = evaluator.tasks();
        if let Some(function) = tasks.iter().find(|t| !t.has_episodes()) {
            return Err(needs_episodes(function, "gradient learners"));
        }
        let invalid = |name, value: String, rule| Err(Error::InvalidSetting { name, value, rule });
        // Every learner by name, so that a new one is asked what it checks.
        match &settings.algorithm {
            GradientAlgorithm::Dqn(_) | GradientAlgorithm::Ddpg(_) => {
                if tasks.len() != 1 {
                    return invalid(
                        "tasks",
                        format!("{} tasks with algorithm {name}", tasks.len()),
                        "one task per experiment with a gradient learner (train several tasks as several experiments)",
                    );
                }
                let dqn = matches!(settings.algorithm, GradientAlgorithm::Dqn(_));
                if dqn != tasks[0].discrete_actions().is_some() {
                    let [(learner, takes), (instead, has)] = match dqn {
                        true => [("dqn", "discrete"), ("ddpg", "continuous")],
                        false => [("ddpg", "continuous"), ("dqn", "discrete")],
                    };
                    return Err(Error::WrongActions { learner, takes, task: tasks[0].name(), has, instead });
                }
            }
            GradientAlgorithm::Multitask(m) => {
                if m.ddpg_memory == 0 {
                    return invalid("memory", "0".into(), "at least 1");
                }
            }
            GradientAlgorithm::Transfer(t) => {
                if tasks.len() < 2 {
                    return invalid(
                        "tasks",
                        tasks.len().to_string(),
                        "at least 2 with algorithm dql-transfer",
                    );
                }
                if t.source >= tasks.len() {
                    return invalid("source", t.source.to_string(), "one of the experiment's tasks");
                }
                let layers = evaluator.layout().tasks[0].shape.hidden.len() + 1;
                if t.layers > layers {
                    return invalid(
                        "transfer_layers",
                        t.layers.to_string(),
                        "at most the network's layers (the hidden ones and the output)",
                    );
                }
                for (what, steps) in [("source_steps", t.source_steps), ("target_steps", t.target_steps)] {
                    if steps == 0 {
                        return invalid(what, "0".into(), "at least 1");
                    }
                }
                if t.ddpg_memory == 0 {
                    return invalid("memory", "0".into(), "at least 1");
                }
            }
        }
        if let Some(layout) = evaluator.layout().tasks.iter().find(|l| l.shape.activation != Activation::Relu)
        {
            return invalid(
                "activation",
                format!("{} with algorithm {name}", layout.shape.activation.name()),
                "relu (the gradient learners' networks are ReLU networks)",
            );
        }
        let phases = settings.phases(tasks.len());
        Ok(Self { phases, settings, evaluator, run_seed })
    }

    pub fn settings(&self) -> &GradientSettings {
        &self.settings
    }

    fn shape(&self, task: usize) -> &NetworkShape {
        &self.evaluator.layout().tasks[task].shape
    }

    fn learner_of(&self, task: usize) -> TaskLearner<'_> {
        let discrete = self.evaluator.tasks()[task].discrete_actions().is_some();
        match &self.settings.algorithm {
            GradientAlgorithm::Dqn(dqn) => TaskLearner::Dqn(dqn),
            GradientAlgorithm::Ddpg(ddpg) => TaskLearner::Ddpg(ddpg, self.settings.training.memory),
            GradientAlgorithm::Transfer(t) if discrete => TaskLearner::Dqn(&t.dqn),
            GradientAlgorithm::Transfer(t) => TaskLearner::Ddpg(&t.ddpg, t.ddpg_memory),
            GradientAlgorithm::Multitask(m) if discrete => TaskLearner::Dqn(&m.dqn),
            GradientAlgorithm::Multitask(m) => TaskLearner::Ddpg(&m.ddpg, m.ddpg_memory),
        }
    }

    /// Task `task`'s networks, Glorot-uniform with zero biases (Keras' initialisation), drawn
    /// from its stream `derive_seed(run_seed, LearnerStream, [task])`: the policy, then DDPG's
    /// critic.
    fn fresh(&self, task: usize) -> Fresh {
        let mut rng = rng_for(derive_seed(self.run_seed, Purpose::LearnerStream, &[task as u64]));
        let critic_hidden = match self.learner_of(task) {
            TaskLearner::Dqn(_) => None,
            TaskLearner::Ddpg(ddpg, _) => Some(&ddpg.critic_hidden[..]),
        };
        let (policy, critic) = initial_networks(self.shape(task), critic_hidden, &mut rng);
        Fresh { policy, critic, rng }
    }

    /// Phase `phase`'s learner, from its task's fresh networks with the copied layers (if any)
    /// of their source's final network.
    fn start(&self, phase: usize, fresh: Fresh, finals: &[Option<Network>]) -> Result<PhaseRun<'e>> {
        let Phase { task, copy, .. } = self.phases[phase];
        let Fresh { mut policy, critic, rng } = fresh;
        let mut frozen = 0;
        if let Some(c) = copy {
            let source = finals[c.source].as_ref().expect("the source's phase comes first");
            copy_layers(source, &mut policy, c.layers);
            frozen = if c.freeze { c.layers } else { 0 };
        }
        let NetworkShape { inputs, outputs, .. } = *self.shape(task);
        let (agent, memory, action_width) = match self.learner_of(task) {
            TaskLearner::Dqn(dqn) => {
                let mut update = DqnUpdate::new(policy, dqn.update);
                update.adam.frozen = frozen;
                (Agent::Dqn { update, exploration: dqn.exploration }, self.settings.training.memory, 1)
            }
            TaskLearner::Ddpg(ddpg, memory) => {
                let critic = critic.expect("a DDPG task has a critic");
                let mut update = DdpgUpdate::new(policy, critic, ddpg.update);
                update.actor_adam.frozen = frozen;
                update.bounds = action_bounds(&self.evaluator.tasks()[task]);
                let noise =
                    OrnsteinUhlenbeck::new(outputs, ddpg.noise_theta, 0.0, ddpg.noise_sigma, ddpg.noise_dt);
                let agent = Agent::Ddpg { update, noise, updates: 0, actor_warmup: ddpg.actor_warmup };
                (agent, memory, outputs)
            }
        };
        Ok(PhaseRun {
            agent,
            stepper: Stepper::open(&self.evaluator.tasks()[task])?,
            memory: ReplayMemory::new(memory, inputs, action_width),
            rng,
            step: 0,
            episode: None,
            episodes: 0,
        })
    }

    /// Reports `network` as a new policy of `task`, evaluates it and makes it the task's latest.
    fn snapshot(
        &self,
        state: &mut TrainingState,
        task: usize,
        network: &Network,
        operator: Operator,
        parents: Vec<u64>,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        // A network that is not finite is not evaluated: the run has diverged.
        if let Some(value) =
            network.layers.iter().flat_map(|l| l.weights.iter().chain(l.bias.iter())).find(|w| !w.is_finite())
        {
            state.diverged.get_or_insert(Divergence {
                iteration: state.iteration,
                task,
                update: 0,
                quantity: "policy weights".into(),
                value: *value as f64,
            });
            return Ok(());
        }
        let id = state.next_id;
        state.next_id += 1;
        let mlp: Mlp = network.to_mlp(self.shape(task));
        observer.observe(Event::Genome(&GenomeEvent {
            id,
            generation: state.iteration,
            operator,
            parents,
            skill_factor: task,
            genes: &[],
            weights: mlp.parameters(),
        }))?;
        let evaluation: Evaluation =
            self.evaluator.evaluate_network(self.run_seed, Purpose::LearnerEvaluation, id, task, &mlp)?;
        observer.observe(Event::Evaluation { generation: state.iteration, evaluation: &evaluation })?;
        state.evaluations += 1;
        if !evaluation.mean.is_finite() {
            state.diverged.get_or_insert(Divergence {
                iteration: state.iteration,
                task,
                update: 0,
                quantity: "evaluation return".into(),
                value: evaluation.mean,
            });
            return Ok(());
        }
        state.latest[task] = Best { fitness: evaluation.mean, genome_id: id };
        Ok(())
    }

    /// Ends the iteration: every task's latest policy is its best (a learner has no population).
    fn report(&self, state: &TrainingState, observer: &mut dyn Observer) -> Result<()> {
        observer.observe(Event::Generation(&GenerationEvent {
            generation: state.iteration,
            best: state.latest.clone(),
            evaluations: state.evaluations,
            env_steps: state.step,
            population: None,
        }))
    }

    /// One env step of run `which` (the current phase's, or when every task trains at once the
    /// `which`-th task's): act, store, update when due (and then spread the shared trunk);
    /// reports the episode if it ends.
    fn train_step(
        &self,
        state: &mut TrainingState<'e>,
        which: usize,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let stepped = self.take_step(state, which)?;
        if stepped.updating {
            for _ in 0..self.settings.training.gradient_steps {
                let batch = self.sample(state, which);
                let update = state.update_alone(which, stepped.task, &batch);
                if self.record_update(state, update, observer)? {
                    break;
                }
            }
        }
        self.finish_step(state, which, stepped, observer)
    }

    /// The first part of [`GradientLearner::train_step`]: act, step the environment, store the
    /// transition; says whether updates are due.
    pub(super) fn take_step(&self, state: &mut TrainingState<'e>, which: usize) -> Result<Stepped> {
        let training = &self.settings.training;
        let phase = if self.settings.algorithm.concurrent() { which } else { state.phase };
        let Phase { task, .. } = self.phases[phase];
        let max_steps = self.evaluator.settings().max_steps;
        let run = &mut state.runs[which];
        let mut ongoing = match run.episode.take() {
            Some(ongoing) => ongoing,
            None => {
                let index = run.episodes;
                let seed = derive_seed(self.run_seed, Purpose::LearnerEpisode, &[task as u64, index]);
                let obs = run.stepper.reset(seed, max_steps)?;
                run.agent.new_episode();
                let ongoing = Ongoing { obs, index, seed, ret: 0.0, length: 0 };
                if let Some(cut) = NonFinite::of_observation(0, &ongoing.obs) {
                    return Ok(Self::cut_by(state, phase, task, ongoing, cut));
                }
                ongoing
            }
        };
        let (action, stored) = run.agent.action(&ongoing.obs, run.step, &mut run.rng);
        let (reward, next, flags, non_finite) = run.stepper.step(&action)?;
        if let Some(cut) = non_finite {
            // Nothing of the step is learned from: the run ends with this iteration.
            return Ok(Self::cut_by(state, phase, task, ongoing, cut));
        }
        let terminal = flags.terminated || (flags.truncated && training.truncation_is_terminal);
        run.memory.push(&ongoing.obs, &stored, reward as f32, &next, terminal);
        run.step += 1;
        state.step += 1;
        ongoing.length += 1;
        ongoing.ret += reward;
        ongoing.obs = next;
        let updating = run.step > training.warmup && run.step.is_multiple_of(training.train_interval);
        Ok(Stepped { task, phase, ongoing, flags, updating, cut: false })
    }

    /// The step that met a non-finite value of the environment: the run diverged there, and the
    /// cut episode is not reported (its return is no number of the task's).
    fn cut_by(
        state: &mut TrainingState<'e>,
        phase: usize,
        task: usize,
        ongoing: Ongoing,
        cut: NonFinite,
    ) -> Stepped {
        state.diverged.get_or_insert(Divergence {
            iteration: state.iteration,
            task,
            update: 0,
            quantity: format!("{} (training episode from seed {})", cut.quantity_at(), ongoing.seed),
            value: cut.value,
        });
        Stepped { task, phase, ongoing, flags: StepFlags::default(), updating: false, cut: true }
    }

    /// A batch for run `which`'s next update, from its memory and stream.
    pub(super) fn sample(&self, state: &mut TrainingState<'e>, which: usize) -> Batch {
        let run = &mut state.runs[which];
        run.memory.sample(self.settings.training.batch, &mut run.rng)
    }

    /// Counts and reports an update (every `log_every`-th, and the one that diverged); says
    /// whether it diverged, which ends the run.
    pub(super) fn record_update(
        &self,
        state: &mut TrainingState<'e>,
        update: UpdateEvent,
        observer: &mut dyn Observer,
    ) -> Result<bool> {
        state.updates += 1;
        let diverged = update.divergence(state.iteration);
        // The update that diverged is recorded whatever `log_every` says.
        if state.updates.is_multiple_of(self.settings.training.log_every) || diverged.is_some() {
            observer.observe(Event::Update { iteration: state.iteration, update: &update })?;
        }
        let stop = diverged.is_some();
        if stop {
            state.diverged = diverged;
        }
        Ok(stop)
    }

    /// The last part of [`GradientLearner::train_step`], after the updates: reports the episode
    /// if it ended, spreads the shared trunk after an update.
    pub(super) fn finish_step(
        &self,
        state: &mut TrainingState<'e>,
        which: usize,
        stepped: Stepped,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let Stepped { task, phase, ongoing, flags, updating, cut } = stepped;
        let run = &mut state.runs[which];
        if cut {
            return Ok(());
        }
        if flags.terminated || flags.truncated || run.step == self.phases[phase].steps {
            observer.observe(Event::TrainingEpisode {
                iteration: state.iteration,
                episode: &TrainingEpisode {
                    task,
                    index: ongoing.index,
                    seed: ongoing.seed,
                    ret: ongoing.ret,
                    length: ongoing.length,
                    steps: state.step,
                    terminated: flags.terminated,
                    truncated: flags.truncated,
                },
            })?;
            run.episodes += 1;
        } else {
            run.episode = Some(ongoing);
        }
        if updating && let Some(trunk) = &mut state.trunk {
            let mut networks: Vec<&mut Network> =
                state.runs.iter_mut().map(|r| r.agent.policy_mut()).collect();
            trunk.spread(which, &mut networks);
        }
        Ok(())
    }

    /// Begins an iteration of a learner that trains one phase at a time: starts the next phase
    /// if the current one is done (with copied layers, its start evaluated is the whole
    /// iteration: `None`); else the env step the iteration trains up to.
    pub(super) fn begin_iteration(
        &self,
        state: &mut TrainingState<'e>,
        observer: &mut dyn Observer,
    ) -> Result<Option<u64>> {
        let training = &self.settings.training;
        state.iteration += 1;
        if state.runs[0].step >= self.phases[state.phase].steps {
            let done = self.phases[state.phase].task;
            state.finals[done] = Some(state.runs[0].agent.policy().clone());
            state.phase += 1;
            let phase = self.phases[state.phase];
            let fresh = state.fresh[phase.task].take().expect("a task's phase starts once");
            state.runs = vec![self.start(state.phase, fresh, &state.finals)?];
            if let Some(copy) = phase.copy {
                let parents = vec![state.latest[copy.source].genome_id, state.latest[phase.task].genome_id];
                let network = state.runs[0].agent.policy().clone();
                self.snapshot(state, phase.task, &network, Operator::Transfer, parents, observer)?;
                self.report(state, observer)?;
                return Ok(None);
            }
        }
        let steps = self.phases[state.phase].steps;
        Ok(Some(
            ((state.runs[0].step / training.eval_every + 1).saturating_mul(training.eval_every)).min(steps),
        ))
    }

    /// Whether an iteration begun with [`GradientLearner::begin_iteration`] trains on: its phase
    /// below `until` env steps and nothing diverged.
    pub(super) fn trains_on(&self, state: &TrainingState<'e>, until: u64) -> bool {
        state.runs[0].step < until && state.diverged.is_none()
    }

    /// Ends an iteration begun with [`GradientLearner::begin_iteration`]: the network as
    /// trained, evaluated (unless training diverged), and the iteration's report.
    pub(super) fn end_iteration(
        &self,
        state: &mut TrainingState<'e>,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        if state.diverged.is_none() {
            let task = self.phases[state.phase].task;
            let parents = vec![state.latest[task].genome_id];
            let network = state.runs[0].agent.policy().clone();
            self.snapshot(state, task, &network, Operator::Gradient, parents, observer)?;
        }
        self.report(state, observer)
    }
}

/// An env step taken by [`GradientLearner::take_step`], its updates not made yet.
pub(super) struct Stepped {
    pub(super) task: usize,
    phase: usize,
    ongoing: Ongoing,
    flags: StepFlags,
    pub(super) updating: bool,
    /// A value of the environment was not finite: the episode ends unreported, the run diverged.
    cut: bool,
}

impl<'e> Learner for GradientLearner<'e> {
    type State = TrainingState<'e>;

    /// Iteration 0: every task's initial network, evaluated; then the first phase starts (or,
    /// training every task at once, all of them, their trunk shared from the start).
    fn init(&self, observer: &mut dyn Observer) -> Result<TrainingState<'e>> {
        let tasks = self.evaluator.tasks().len();
        if let GradientAlgorithm::Multitask(m) = &self.settings.algorithm {
            let finals = vec![None; tasks];
            let mut runs: Vec<PhaseRun<'e>> =
                (0..tasks).map(|k| self.start(k, self.fresh(k), &finals)).collect::<Result<_>>()?;
            let trunk = (m.shared_trunk && !self.evaluator.layout().slots.is_empty()).then(|| {
                let mut networks: Vec<&mut Network> = runs.iter_mut().map(|r| r.agent.policy_mut()).collect();
                SharedTrunk::new(self.evaluator.layout(), &mut networks)
            });
            let mut state = TrainingState::start(runs, trunk, finals);
            for task in 0..tasks {
                let network = state.runs[task].agent.policy().clone();
                self.snapshot(&mut state, task, &network, Operator::Initial, Vec::new(), observer)?;
            }
            self.report(&state, observer)?;
            return Ok(state);
        }
        let mut fresh: Vec<Option<Fresh>> = (0..tasks).map(|task| Some(self.fresh(task))).collect();
        let finals = vec![None; tasks];
        let first = fresh[self.phases[0].task].take().expect("a task's phase starts once");
        let mut state = TrainingState::start(vec![self.start(0, first, &finals)?], None, finals);
        for (task, waiting) in fresh.iter().enumerate() {
            // The first phase's task has its networks in the learner already.
            let network =
                waiting.as_ref().map_or_else(|| state.runs[0].agent.policy().clone(), |f| f.policy.clone());
            self.snapshot(&mut state, task, &network, Operator::Initial, Vec::new(), observer)?;
        }
        state.fresh = fresh;
        self.report(&state, observer)?;
        Ok(state)
    }

    /// When the current phase is done, the next one starts: with copied layers its network is
    /// first evaluated as it starts (operator transfer, parents: the source's final policy and
    /// the task's initial one), which is the iteration. Otherwise trains up to the phase's next
    /// multiple of `eval_every` env steps (or its budget) and evaluates.
    fn next_iter(
        &self,
        mut state: TrainingState<'e>,
        observer: &mut dyn Observer,
    ) -> Result<TrainingState<'e>> {
        if self.settings.algorithm.concurrent() {
            let training = &self.settings.training;
            state.iteration += 1;
            // A step of every task in turn, up to the next multiple of `eval_every`.
            let steps = self.phases[0].steps;
            let until = ((state.runs[0].step / training.eval_every + 1).saturating_mul(training.eval_every))
                .min(steps);
            'steps: while state.runs[0].step < until {
                for k in 0..state.runs.len() {
                    self.train_step(&mut state, k, observer)?;
                    if state.diverged.is_some() {
                        break 'steps;
                    }
                }
            }
            if state.diverged.is_some() {
                self.report(&state, observer)?;
                return Ok(state);
            }
            for task in 0..state.runs.len() {
                let parents = vec![state.latest[task].genome_id];
                let network = state.runs[task].agent.policy().clone();
                self.snapshot(&mut state, task, &network, Operator::Gradient, parents, observer)?;
            }
            self.report(&state, observer)?;
            return Ok(state);
        }
        let Some(until) = self.begin_iteration(&mut state, observer)? else { return Ok(state) };
        while self.trains_on(&state, until) {
            self.train_step(&mut state, 0, observer)?;
        }
        self.end_iteration(&mut state, observer)?;
        Ok(state)
    }

    fn terminate(&self, state: &TrainingState<'e>) -> bool {
        if state.diverged.is_some() {
            return true;
        }
        if self.settings.algorithm.concurrent() {
            return state.runs[0].step >= self.phases[0].steps;
        }
        state.phase + 1 == self.phases.len() && state.runs[0].step >= self.phases[state.phase].steps
    }

    fn summary(&self, state: &TrainingState<'e>) -> FinishedEvent {
        FinishedEvent {
            generations: state.iteration,
            evaluations: state.evaluations,
            env_steps: state.step,
            best: state.latest.clone(),
            diverged: state.diverged.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{NoObserver, execute};
    use crate::env::TaskSpec;
    use crate::eval::EpisodeSettings;
    use crate::policy::UnifiedLayout;

    /// Records what a training run reports.
    #[derive(Default)]
    struct Collect {
        episodes: Vec<(u32, TrainingEpisode)>,
        updates: Vec<u64>,
        /// (iteration, env steps, mean) per evaluation.
        evaluations: Vec<(u32, u64, f64)>,
        snapshots: Vec<(u64, Operator, Vec<u64>, usize)>,
    }

    impl Observer for Collect {
        fn observe(&mut self, event: Event<'_>) -> Result<()> {
            if let Event::TrainingEpisode { iteration, episode: e } = event {
                self.episodes.push((iteration, *e));
            } else if let Event::Update { update: u, .. } = event {
                self.updates.push(u.number());
            } else if let Event::Genome(g) = event {
                self.snapshots.push((g.id, g.operator, g.parents.clone(), g.weights.len()));
            } else if let Event::Generation(e) = event {
                self.evaluations.push((e.generation, e.env_steps, e.best[0].fitness));
            }
            Ok(())
        }
    }

    /// The paper's network (16-16-16 relu, every hidden layer shared, weights in [-1, 1]) and
    /// `episodes` episodes of at most 300 steps.
    fn evaluator(task: &str, episodes: u32) -> Evaluator {
        evaluator_sharing(&[task], 3, episodes)
    }

    /// The paper's network on `tasks`, its first `shared_layers` layers shared.
    fn evaluator_sharing(tasks: &[&str], shared_layers: usize, episodes: u32) -> Evaluator {
        let tasks: Vec<TaskSpec> = tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
        let layout =
            UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, shared_layers, (-1.0, 1.0))
                .unwrap();
        Evaluator::new(tasks, layout, EpisodeSettings::new(episodes, 300).unwrap()).unwrap()
    }

    fn short(algorithm: &str) -> GradientSettings {
        let mut settings = GradientSettings::new(GradientAlgorithm::parse(algorithm).unwrap());
        settings.training.steps = 1_500;
        settings.training.eval_every = 500;
        settings
    }

    #[test]
    fn dqn_training_reports_every_episode_update_and_evaluation_and_repeats_from_its_seed() {
        let evaluator = evaluator("cartpole:A", 3);
        let learner = GradientLearner::new(short("dqn"), &evaluator, 42).unwrap();
        let mut seen = Collect::default();
        let (state, finished) = execute(&learner, None, &mut seen).unwrap();
        assert_eq!(seen.episodes.last().unwrap().1.steps, 1_500);
        assert_eq!(seen.episodes.iter().map(|(_, e)| e.length as u64).sum::<u64>(), 1_500);
        assert_eq!(seen.updates, (1..=1_400).collect::<Vec<u64>>(), "one update per step after the warm-up");
        let steps: Vec<(u32, u64)> = seen.evaluations.iter().map(|&(i, s, _)| (i, s)).collect();
        assert_eq!(steps, [(0, 0), (1, 500), (2, 1_000), (3, 1_500)], "the initial network, then every 500");
        // 4-16-16-16-2: 80 + 272 + 272 + 34 weights and biases.
        let expected_snapshots: Vec<(u64, Operator, Vec<u64>, usize)> = vec![
            (0, Operator::Initial, vec![], 658),
            (1, Operator::Gradient, vec![0], 658),
            (2, Operator::Gradient, vec![1], 658),
            (3, Operator::Gradient, vec![2], 658),
        ];
        assert_eq!(seen.snapshots, expected_snapshots);
        // An episode is reported in the iteration it ends in.
        assert!(
            seen.episodes.iter().all(|(i, e)| e.steps <= *i as u64 * 500 && e.steps > (*i as u64 - 1) * 500)
        );
        assert_eq!((finished.generations, finished.evaluations, finished.env_steps), (3, 4, 1_500));
        assert_eq!(finished.best[0].genome_id, 3, "the final network is the run's policy");
        let (again, _) = execute(&learner, None, &mut NoObserver).unwrap();
        assert_eq!(again.network(), state.network(), "the same seed trains the same network");
        let other = GradientLearner::new(short("dqn"), &evaluator, 43).unwrap();
        assert_ne!(execute(&other, None, &mut NoObserver).unwrap().0.network(), state.network());
    }

    #[test]
    fn dqn_and_ddpg_train_the_same_bits_on_every_kernel_level_of_this_cpu() {
        use crate::learn::gradient::{KernelLevel, kernels_at};
        for (task, algorithm) in [("cartpole:A", "dqn"), ("pendulum:A", "ddpg")] {
            let evaluator = evaluator(task, 1);
            let mut settings = short(algorithm);
            settings.training.steps = 400;
            settings.training.eval_every = 400;
            let learner = GradientLearner::new(settings, &evaluator, 11).unwrap();
            let trained: Vec<(KernelLevel, Network)> = KernelLevel::available()
                .into_iter()
                .map(|level| {
                    let network = kernels_at(level, || {
                        execute(&learner, None, &mut NoObserver).unwrap().0.network().clone()
                    });
                    (level, network)
                })
                .collect();
            let bits = |n: &Network| -> Vec<u32> {
                n.layers
                    .iter()
                    .flat_map(|l| l.weights.iter().chain(l.bias.iter()))
                    .map(|w| w.to_bits())
                    .collect()
            };
            for (level, network) in &trained[1..] {
                assert_eq!(bits(network), bits(&trained[0].1), "{algorithm} on {}", level.name());
            }
        }
    }

    #[test]
    fn log_every_thins_the_reported_updates_but_not_the_training() {
        let evaluator = evaluator("cartpole:A", 2);
        let mut thinned = short("dqn");
        thinned.training.log_every = 100;
        let mut seen = Collect::default();
        let (state, _) =
            execute(&GradientLearner::new(thinned, &evaluator, 1).unwrap(), None, &mut seen).unwrap();
        assert_eq!(seen.updates, (1..=14).map(|k| 100 * k).collect::<Vec<u64>>());
        let (every, _) =
            execute(&GradientLearner::new(short("dqn"), &evaluator, 1).unwrap(), None, &mut NoObserver)
                .unwrap();
        assert_eq!(state.network(), every.network());
    }

    #[test]
    fn settings_that_cannot_train_are_refused_by_name() {
        let evaluator = evaluator("cartpole:A", 2);
        let mut zero_batch = short("dqn");
        zero_batch.training.batch = 0;
        let error = GradientLearner::new(zero_batch, &evaluator, 1).err().unwrap();
        assert_eq!(error.to_string(), "setting `batch` must be at least 1, got 0");
        let mut never = short("dqn");
        never.training.eval_every = 0;
        let error = GradientLearner::new(never, &evaluator, 1).err().unwrap();
        assert_eq!(error.to_string(), "setting `eval_every` must be at least 1, got 0");
    }

    #[test]
    fn multitask_dql_trains_every_task_at_once_on_one_trunk_or_on_their_own() {
        let trained = |shared_trunk: bool| {
            let mut settings = short("multitask-dql");
            if let GradientAlgorithm::Multitask(m) = &mut settings.algorithm {
                m.shared_trunk = shared_trunk;
            }
            let evaluator = evaluator_sharing(&["cartpole:A", "cartpole:C"], 2, 2);
            let mut seen = Collect::default();
            let (state, finished) =
                execute(&GradientLearner::new(settings, &evaluator, 5).unwrap(), None, &mut seen).unwrap();
            (state.network_of(0).clone(), state.network_of(1).clone(), seen, finished)
        };
        let (a, b, seen, finished) = trained(true);
        // Both tasks step in turn: 1,500 env steps each, 3,000 in all; four evaluations each.
        assert_eq!((finished.generations, finished.evaluations, finished.env_steps), (3, 8, 3_000));
        assert_eq!(seen.episodes.iter().map(|(_, e)| e.length as u64).sum::<u64>(), 3_000);
        assert_eq!(seen.snapshots.len(), 8);
        assert_eq!(
            seen.snapshots[6].2,
            vec![seen.snapshots[4].0],
            "each snapshot's parent is its task's last"
        );
        assert_eq!(a.layers[..2], b.layers[..2], "the two shared layers are one trunk");
        assert_ne!(a.layers[2], b.layers[2], "the output layers are each task's own");
        let (a, b, _, _) = trained(false);
        assert_ne!(a.layers[0], b.layers[0], "without the trunk each task trains its own layers");
    }

    #[test]
    fn ddpg_trains_on_pendulum_and_each_learner_refuses_the_other_action_space_and_several_tasks() {
        let pendulum = evaluator("pendulum:A", 2);
        let mut seen = Collect::default();
        let (state, _) =
            execute(&GradientLearner::new(short("ddpg"), &pendulum, 1).unwrap(), None, &mut seen).unwrap();
        // Pendulum episodes last 200 steps; the budget cuts the eighth at 100.
        let lengths: Vec<u32> = seen.episodes.iter().map(|(_, e)| e.length).collect();
        assert_eq!(lengths, [200, 200, 200, 200, 200, 200, 200, 100]);
        let last = seen.episodes.last().unwrap().1;
        assert!(!last.terminated && !last.truncated, "the cut episode is neither terminated nor truncated");
        assert!(state.network().layers.iter().all(|l| l.weights.iter().all(|w| w.is_finite())));
        let wrong = GradientLearner::new(short("dqn"), &pendulum, 1).err().unwrap();
        assert!(wrong.to_string().contains("pendulum:A has continuous ones: use `ddpg`"), "{wrong}");
        let wrong = GradientLearner::new(short("ddpg"), &evaluator("cartpole:A", 2), 1).err().unwrap();
        assert!(wrong.to_string().contains("cartpole:A has discrete ones: use `dqn`"), "{wrong}");
        let two = evaluator_sharing(&["cartpole:A", "cartpole:B"], 3, 50);
        let wrong = GradientLearner::new(short("dqn"), &two, 1).err().unwrap();
        assert!(wrong.to_string().contains("one task per experiment"), "{wrong}");
    }
}
