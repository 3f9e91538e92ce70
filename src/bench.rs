//! The evaluation benchmark: env steps per second of fitness evaluation (network pass
//! included) on each environment, for every engine side by side in one run, single-threaded and
//! on all cores. Each configuration's results are checked equal to the scalar reference's, so a
//! faster engine can never be a different one.
//!
//! Not here: printing (the `bench` subcommand does that).

use std::time::Instant;

use crate::env::{Physics, TaskSpec};
use crate::eval::{Candidate, Engine, EpisodeSettings, Evaluation, Evaluator};
use crate::policy::{Activation, Kernel, UnifiedLayout};
use crate::rng::{Purpose, Rng, derive_seed, rng_for, unit_f64};
use crate::{Error, Result};

/// The least time one timed repetition of a configuration takes (its evaluation repeated as
/// often as that needs; the per-evaluation time is reported).
const MIN_TIMED_SECONDS: f64 = 0.1;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchSettings {
    pub tasks: Vec<TaskSpec>,
    pub genomes: usize,
    pub episodes: u32,
    pub max_steps: u32,
    pub hidden: Vec<usize>,
    pub activation: Activation,
    /// Timed repetitions; the fastest is reported.
    pub repeat: usize,
    /// Engine names to measure (`scalar`, `lockstep-avx512`, ...); empty for all. Every
    /// measured engine is checked against the first one measured.
    pub engines: Vec<String>,
    pub seed: u64,
    /// Evolved genomes to measure instead of random ones (`tasks`, `genomes`, `hidden` and
    /// `activation` then come from their run).
    pub population: Option<Population>,
}

/// An evolved population, on the tasks and unified layout of the run it comes from: the steady
/// state of an evolution, whose episodes mostly run to the cap, where random genomes' mostly
/// end within a few steps (cartpole's after about 15) and measure resets more than steps.
#[derive(Debug, Clone)]
pub struct Population {
    pub tasks: Vec<TaskSpec>,
    pub layout: UnifiedLayout,
    /// Each member's genes and the task it is evaluated on (its skill factor).
    pub members: Vec<(Vec<f64>, usize)>,
}

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct BenchRow {
    pub task: String,
    pub engine: String,
    pub threads: usize,
    pub env_steps: u64,
    pub seconds: f64,
}

impl BenchRow {
    pub fn steps_per_second(&self) -> f64 {
        self.env_steps as f64 / self.seconds
    }
}

fn engine_name(engine: Engine) -> String {
    match engine {
        Engine::Scalar => "scalar".to_string(),
        Engine::Lockstep(kernel, Physics::Lanes(_)) => format!("lockstep-{}", kernel.name()),
        Engine::Lockstep(kernel, Physics::Libm) => format!("lockstep-{}-libm", kernel.name()),
    }
}

/// Runs the benchmark, calling `report` after each row.
pub fn run(settings: &BenchSettings, report: &mut dyn FnMut(&BenchRow)) -> Result<Vec<BenchRow>> {
    if settings.genomes == 0 || settings.repeat == 0 {
        return Err(Error::InvalidSetting { name: "genomes/repeat", value: "0".into(), rule: "at least 1" });
    }
    let mut engines = vec![Engine::Scalar];
    // Every kernel with the best physics, and the best kernel with libm one value at a time
    // beside it, to show what the four-lane physics gains.
    let physics = Physics::best();
    engines.extend(Kernel::available().into_iter().map(|kernel| Engine::Lockstep(kernel, physics)));
    if physics != Physics::Libm {
        engines.push(Engine::Lockstep(Kernel::best(), Physics::Libm));
    }
    let known: Vec<String> = engines.iter().map(|&e| engine_name(e)).collect();
    if let Some(unknown) = settings.engines.iter().find(|name| !known.contains(name)) {
        return Err(Error::InvalidSetting {
            name: "engines",
            value: unknown.clone(),
            rule: "engines this CPU has (see `mfea-rl bench` without --engines)",
        });
    }
    engines.retain(|&e| settings.engines.is_empty() || settings.engines.contains(&engine_name(e)));
    let mut rows = Vec::new();
    let episodes = EpisodeSettings::new(settings.episodes, settings.max_steps)?;
    if let Some(population) = &settings.population {
        let base = Evaluator::new(population.tasks.clone(), population.layout.clone(), episodes)?;
        for (t, task) in population.tasks.iter().enumerate() {
            let candidates: Vec<Candidate> = population
                .members
                .iter()
                .enumerate()
                .filter(|(_, (_, on))| *on == t)
                .map(|(i, (genes, _))| Candidate { genome_id: i as u64, genes, task: t })
                .collect();
            if !candidates.is_empty() {
                let label = format!("{}/evolved", task.name());
                measure(settings, &engines, &base, &candidates, &label, report, &mut rows)?;
            }
        }
        return Ok(rows);
    }
    for task in &settings.tasks {
        let tasks = vec![task.clone()];
        let layout = UnifiedLayout::for_tasks(&tasks, &settings.hidden, settings.activation, 0, (-1.0, 1.0))?;
        let mut rng: Rng = rng_for(derive_seed(settings.seed, Purpose::Simulation, &[]));
        let genomes: Vec<Vec<f64>> = (0..settings.genomes)
            .map(|_| (0..layout.dimension).map(|_| unit_f64(&mut rng)).collect())
            .collect();
        let candidates: Vec<Candidate> = genomes
            .iter()
            .enumerate()
            .map(|(i, genes)| Candidate { genome_id: i as u64, genes, task: 0 })
            .collect();
        let base = Evaluator::new(tasks, layout, episodes)?;
        measure(settings, &engines, &base, &candidates, &task.name(), report, &mut rows)?;
    }
    Ok(rows)
}

/// Every engine on `candidates`, on one thread and on all, each checked against the first.
fn measure(
    settings: &BenchSettings,
    engines: &[Engine],
    base: &Evaluator,
    candidates: &[Candidate],
    label: &str,
    report: &mut dyn FnMut(&BenchRow),
    rows: &mut Vec<BenchRow>,
) -> Result<()> {
    let all_threads = rayon::current_num_threads();
    let mut reference: Option<Vec<Evaluation>> = None;
    for &engine in engines {
        let evaluator = base.clone().with_engine(engine);
        let mut threads = vec![1];
        if all_threads > 1 && engine != Engine::Scalar {
            threads.push(all_threads);
        }
        for threads in threads {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
            let evaluate =
                || pool.install(|| evaluator.evaluate(settings.seed, Purpose::TrainingEpisode, candidates));
            // A short task (random cartpole genomes fall within a few milliseconds) is timed
            // over enough back-to-back evaluations to fill MIN_TIMED_SECONDS, so that thread
            // wake-ups and timer resolution do not decide its figure.
            let start = Instant::now();
            let mut result = evaluate()?;
            let once = start.elapsed().as_secs_f64();
            let passes = (MIN_TIMED_SECONDS / once.max(1e-9)).ceil().clamp(1.0, 1000.0) as usize;
            let mut best = f64::INFINITY;
            for _ in 0..settings.repeat {
                let start = Instant::now();
                for _ in 0..passes {
                    result = evaluate()?;
                }
                best = best.min(start.elapsed().as_secs_f64() / passes as f64);
            }
            match &reference {
                None => reference = Some(result.clone()),
                Some(expected) => assert!(
                    *expected == result,
                    "engine {} on {threads} threads differs from the first engine measured",
                    engine_name(engine)
                ),
            }
            let row = BenchRow {
                task: label.to_string(),
                engine: engine_name(engine),
                threads,
                env_steps: result.iter().map(|e| e.env_steps).sum(),
                seconds: best,
            };
            report(&row);
            rows.push(row);
        }
    }
    Ok(())
}

/// The cost of recording: the same run evolved with no observer and with the MCAP recorder
/// (into `scratch_dir`), alternately, `repeat` times each; the fastest of each is reported.
#[derive(Debug, Clone)]
pub struct RecordingCost {
    pub seconds_without: f64,
    pub seconds_with: f64,
    pub log_bytes: u64,
    pub messages: u64,
}

impl RecordingCost {
    pub fn overhead(&self) -> f64 {
        self.seconds_with / self.seconds_without - 1.0
    }
}

pub fn recording_cost(
    pipeline: &crate::config::Pipeline,
    experiment: usize,
    repeat: usize,
    scratch_dir: &std::path::Path,
) -> Result<RecordingCost> {
    use crate::engine::NoObserver;
    use crate::log::{Recorder, RecorderOptions, RunHeader};
    use crate::mfea::Evolution;
    if repeat == 0 {
        return Err(Error::InvalidSetting { name: "--repeat", value: "0".into(), rule: "at least 1" });
    }
    let e = &pipeline.experiments[experiment];
    let header = RunHeader::new(&pipeline.name, pipeline.seed, e, 0);
    let evaluator = e.evaluator()?;
    let Some(settings) = e.settings.mfea() else {
        return Err(Error::InvalidSetting {
            name: "--experiment",
            value: format!("{} (algorithm {})", e.name, e.settings.algorithm_name()),
            rule: "an experiment that evolves: bench-recording times an evolution with and without its recorder",
        });
    };
    let mfea = Evolution::new(settings.clone(), &evaluator, header.run_seed)?;
    let path = scratch_dir.join(format!(".bench-recording-{}.mcap", std::process::id()));
    let (mut without, mut with, mut log_bytes) = (f64::INFINITY, f64::INFINITY, 0);
    for _ in 0..repeat {
        let start = Instant::now();
        mfea.run(&mut NoObserver)?;
        without = without.min(start.elapsed().as_secs_f64());

        crate::fsutil::remove_if_present(&path)?;
        let start = Instant::now();
        let mut recorder = Recorder::create(&path, &header, &pipeline.source, &RecorderOptions::default())?;
        mfea.run(&mut recorder)?;
        recorder.finish()?;
        with = with.min(start.elapsed().as_secs_f64());
        log_bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    }
    let messages = crate::log::read_log(&path)
        .map(|l| (2 + l.genomes.len() + l.evaluations.len() + l.matings.len() + l.generations.len()) as u64);
    let _ = std::fs::remove_file(&path);
    Ok(RecordingCost { seconds_without: without, seconds_with: with, log_bytes, messages: messages? })
}

/// One measured group of gradient learners trained together in lockstep.
#[derive(Debug, Clone)]
pub struct LockstepRow {
    pub learner: &'static str,
    pub task: String,
    /// Learners in the group, each its own run (run seeds 1, 2, ...).
    pub learners: usize,
    /// Env steps of every learner together.
    pub env_steps: u64,
    pub seconds: f64,
}

impl LockstepRow {
    /// Env steps per second of the whole group.
    pub fn steps_per_second(&self) -> f64 {
        self.env_steps as f64 / self.seconds
    }

    pub fn steps_per_second_per_learner(&self) -> f64 {
        self.steps_per_second() / self.learners as f64
    }
}

/// Training throughput of groups of `counts` learners trained together in lockstep
/// (`execute_together`): DQN on `cartpole:A` and `acrobot:A`, DDPG on `pendulum:A`, the paper's
/// settings, each learner `steps` env steps with a greedy evaluation of one episode at the
/// start and one at the end; the fastest of `repeat` runs of each group, everything on a pool of `threads`.
pub fn lockstep_throughput(
    steps: u64,
    repeat: usize,
    counts: &[usize],
    threads: usize,
    report: &mut dyn FnMut(&LockstepRow),
) -> Result<Vec<LockstepRow>> {
    use crate::config::{AlgorithmSettings, Experiment, ExperimentSettings};
    use crate::engine::NoObserver;
    use crate::learn::{GradientAlgorithm, GradientLearner, GradientSettings, TogetherRun, execute_together};
    if steps == 0 || repeat == 0 || threads == 0 || counts.contains(&0) {
        return Err(Error::InvalidSetting {
            name: "--steps/--repeat/--threads/--learners",
            value: "0".into(),
            rule: "at least 1",
        });
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
    let mut rows = Vec::new();
    for (learner, task) in [("dqn", "cartpole:A"), ("dqn", "acrobot:A"), ("ddpg", "pendulum:A")] {
        let mut settings = GradientSettings::new(GradientAlgorithm::parse(learner).expect("a learner"));
        settings.training.steps = steps;
        settings.training.eval_every = steps;
        let experiment = Experiment {
            name: format!("bench-{learner}"),
            tasks: vec![TaskSpec::parse(task)?],
            // One greedy episode per evaluation: the training is what is measured.
            settings: ExperimentSettings {
                algorithm: AlgorithmSettings::Gradient(settings.clone()),
                episodes: 1,
                ..ExperimentSettings::default()
            },
        };
        for &count in counts {
            let mut best = f64::INFINITY;
            for _ in 0..repeat {
                let seconds = pool.install(|| -> Result<f64> {
                    let evaluator = experiment.evaluator()?;
                    let learners: Vec<GradientLearner> = (1..=count as u64)
                        .map(|seed| GradientLearner::new(settings.clone(), &evaluator, seed))
                        .collect::<Result<_>>()?;
                    let mut observers: Vec<NoObserver> = (0..count).map(|_| NoObserver).collect();
                    let mut group: Vec<TogetherRun> = learners
                        .iter()
                        .zip(observers.iter_mut())
                        .map(|(learner, observer)| TogetherRun { learner, observer })
                        .collect();
                    let started = Instant::now();
                    execute_together(&mut group)?;
                    Ok(started.elapsed().as_secs_f64())
                })?;
                best = best.min(seconds);
            }
            let row = LockstepRow {
                learner,
                task: task.to_string(),
                learners: count,
                env_steps: steps * count as u64,
                seconds: best,
            };
            report(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// One measured training configuration of a gradient learner.
#[derive(Debug, Clone)]
pub struct TrainingRow {
    pub learner: &'static str,
    pub task: String,
    /// The settings' name: `paper` (keras-rl's, the authors') or `zoo` (the rl-zoo's CartPole
    /// DQN settings, the ones Stable-Baselines3 was measured with).
    pub settings: &'static str,
    pub env_steps: u64,
    pub updates: u64,
    pub seconds: f64,
}

impl TrainingRow {
    pub fn steps_per_second(&self) -> f64 {
        self.env_steps as f64 / self.seconds
    }
}

/// Training throughput (env steps per second, updates included) of DQN on `cartpole:A` under
/// the paper's settings and the rl-zoo's, and of DDPG on `pendulum:A` under the paper's, each
/// `steps` env steps long with one greedy evaluation at the start and one at the end, the
/// fastest of `repeat` runs. Training is sequential; the evaluations use rayon's threads.
pub fn training_throughput(
    steps: u64,
    repeat: usize,
    report: &mut dyn FnMut(&TrainingRow),
) -> Result<Vec<TrainingRow>> {
    use crate::config::{AlgorithmSettings, Experiment, ExperimentSettings};
    use crate::engine::{NoObserver, execute};
    use crate::learn::gradient::{AdamOptions, DiscreteExploration, DqnOptions, TargetUpdate};
    use crate::learn::{DqnSettings, GradientAlgorithm, GradientLearner, GradientSettings};
    if steps == 0 || repeat == 0 {
        return Err(Error::InvalidSetting {
            name: "--steps/--repeat",
            value: "0".into(),
            rule: "at least 1",
        });
    }
    let paper = |algorithm| {
        let mut settings = GradientSettings::new(algorithm);
        settings.training.steps = steps;
        settings.training.eval_every = steps;
        settings
    };
    // rl-zoo's CartPole-v1 DQN: batch 64, memory 100,000, 1,000 warm-up steps, 128 gradient steps
    // every 256 env steps, hard target update every 10 updates, epsilon 1 -> 0.04 over 16 %.
    let mut zoo = paper(GradientAlgorithm::Dqn(DqnSettings {
        update: DqnOptions {
            double: false,
            target: TargetUpdate::Hard(10),
            adam: AdamOptions { learning_rate: 2.3e-3, ..AdamOptions::default() },
            ..DqnOptions::default()
        },
        exploration: DiscreteExploration::EpsilonGreedy { start: 1.0, end: 0.04, steps: steps * 16 / 100 },
    }));
    zoo.training = crate::learn::TrainingSettings {
        memory: 100_000,
        warmup: 1_000,
        batch: 64,
        train_interval: 256,
        gradient_steps: 128,
        ..zoo.training
    };
    let configurations = [
        ("cartpole:A", "paper", paper(GradientAlgorithm::parse("dqn").expect("a learner"))),
        ("cartpole:A", "zoo", zoo),
        ("pendulum:A", "paper", paper(GradientAlgorithm::parse("ddpg").expect("a learner"))),
    ];
    let mut rows = Vec::new();
    for (task, settings_name, gradient) in configurations {
        let name = gradient.algorithm.name();
        let experiment = Experiment {
            name: format!("bench-{name}"),
            tasks: vec![TaskSpec::parse(task)?],
            settings: ExperimentSettings {
                algorithm: AlgorithmSettings::Gradient(gradient.clone()),
                ..ExperimentSettings::default()
            },
        };
        let evaluator = experiment.evaluator()?;
        let learner = GradientLearner::new(gradient, &evaluator, 1)?;
        let mut best = f64::INFINITY;
        let mut updates = 0;
        for _ in 0..repeat {
            let started = Instant::now();
            let (state, _) = execute(&learner, None, &mut NoObserver)?;
            best = best.min(started.elapsed().as_secs_f64());
            updates = state.updates();
        }
        let row = TrainingRow {
            learner: name,
            task: task.to_string(),
            settings: settings_name,
            env_steps: steps,
            updates,
            seconds: best,
        };
        report(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// One network's forward throughput on the batched kernel, single-threaded.
#[derive(Debug, Clone)]
pub struct ForwardRow {
    pub inputs: usize,
    pub hidden: Vec<usize>,
    pub outputs: usize,
    pub kernel: String,
    /// Network passes (one per lane) per second.
    pub passes_per_second: f64,
    /// Multiplies and adds per second, in billions: `2 * inputs * outputs + outputs` a layer.
    pub gflops: f64,
}

/// Flops of one forward pass: a multiply and an add per weight, an add per bias.
pub(crate) fn forward_flops(inputs: usize, hidden: &[usize], outputs: usize) -> u64 {
    let widths: Vec<usize> = std::iter::once(inputs).chain(hidden.iter().copied()).chain([outputs]).collect();
    widths.windows(2).map(|w| (2 * w[0] * w[1] + w[1]) as u64).sum()
}

/// Forward throughput of `inputs -> hidden -> outputs` ReLU networks with random weights, each
/// run for about `seconds`, on the best kernel of this CPU.
pub fn forward_throughput(
    networks: &[(usize, Vec<usize>, usize)],
    seconds: f64,
    report: &mut dyn FnMut(&ForwardRow),
) -> Result<Vec<ForwardRow>> {
    use crate::policy::{LANES, LaneBuffers, Mlp, NetworkShape};
    let kernel = Kernel::best();
    let mut rows = Vec::new();
    for (inputs, hidden, outputs) in networks {
        let shape = NetworkShape {
            inputs: *inputs,
            hidden: hidden.clone(),
            outputs: *outputs,
            activation: Activation::Relu,
        };
        let count: usize = shape.layer_params().iter().sum();
        let mut rng: Rng = rng_for(derive_seed(1, Purpose::Simulation, &[count as u64]));
        let weights: Vec<f32> = (0..count).map(|_| (unit_f64(&mut rng) * 2.0 - 1.0) as f32 * 0.1).collect();
        let mlp = Mlp::from_parameters(&shape, &weights).ok_or(Error::InvalidSetting {
            name: "hidden",
            value: format!("{hidden:?}"),
            rule: "widths from 1 to 4096",
        })?;
        let x: Vec<crate::policy::Lanes> =
            (0..*inputs).map(|i| std::array::from_fn(|l| ((i * LANES + l) % 7) as f32 * 0.1)).collect();
        let mut buffers = LaneBuffers::default();
        let (mut batches, started) = (0u64, Instant::now());
        while started.elapsed().as_secs_f64() < seconds {
            for _ in 0..64 {
                std::hint::black_box(mlp.forward_lanes_on(kernel, std::hint::black_box(&x), &mut buffers));
            }
            batches += 64;
        }
        let elapsed = started.elapsed().as_secs_f64();
        let passes = (batches * LANES as u64) as f64 / elapsed;
        let row = ForwardRow {
            inputs: *inputs,
            hidden: hidden.clone(),
            outputs: *outputs,
            kernel: kernel.name().to_string(),
            passes_per_second: passes,
            gflops: passes * forward_flops(*inputs, hidden, *outputs) as f64 / 1e9,
        };
        report(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The measured peak of separate multiplies and adds on the best kernel, one thread, in GFLOP/s.
pub fn mul_add_peak(seconds: f64) -> f64 {
    let kernel = Kernel::best();
    let (mut flops, started) = (0u64, Instant::now());
    while started.elapsed().as_secs_f64() < seconds {
        let (done, keep) = kernel.peak_mul_add(std::hint::black_box(1 << 20));
        std::hint::black_box(keep);
        flops += done;
    }
    flops as f64 / started.elapsed().as_secs_f64() / 1e9
}

/// The Gymnasium bridge at one pool size: evaluation through the workers, network included.
#[derive(Debug, Clone)]
pub struct BridgeRow {
    pub workers: usize,
    pub env_steps: u64,
    pub episodes: u64,
    pub seconds: f64,
    /// The workers' own account of the same seconds, summed over them.
    pub clock: crate::bridge::WorkerClock,
}

impl BridgeRow {
    pub fn steps_per_second(&self) -> f64 {
        self.env_steps as f64 / self.seconds
    }

    /// What one env step costs a worker: wall time times workers, per step.
    pub fn worker_seconds_per_step(&self) -> f64 {
        self.seconds * self.workers as f64 / self.env_steps as f64
    }

    /// The bridge's cost over Gymnasium's own for the same steps and resets, per worker:
    /// `0.25` is 25 % more.
    pub fn overhead(&self, plain: &crate::bridge::PlainCosts) -> f64 {
        let own = self.env_steps as f64 * plain.step_seconds + self.episodes as f64 * plain.reset_seconds;
        self.seconds * self.workers as f64 / own - 1.0
    }

    /// The bridge's cost over the time Gymnasium's own `step` and `reset` took in this very run,
    /// per worker (the same steps, actions and moment, so no drift of the machine's speed).
    pub fn overhead_in_run(&self) -> f64 {
        let own = self.clock.step_seconds + self.clock.reset_seconds;
        self.seconds * self.workers as f64 / own - 1.0
    }
}

/// A gradient learner's way through the bridge: one [`crate::bridge::Session`] stepping one
/// episode at a time, one step per request, for `steps` steps (fixed actions as in the plain
/// loop: cycling through a discrete space, zeros for a Box), a reset from a new seed whenever an
/// episode ends.
pub fn session_throughput(task: &crate::env::GymTask, steps: u64, seed: u64) -> Result<BridgeRow> {
    let mut session = crate::bridge::Session::open(task)?;
    let limit = if task.spaces.time_limit == 0 { u32::MAX } else { task.spaces.time_limit };
    let action = |step: u64| -> Vec<f64> {
        match &task.spaces.actions {
            crate::env::GymActions::Discrete(n) => vec![(step % u64::from(*n)) as f64],
            crate::env::GymActions::Box { low, .. } => vec![0.0; low.len()],
        }
    };
    // A warm-up episode: the first steps of a fresh environment are not the steady state.
    session.reset(seed, limit)?;
    for step in 0..100 {
        if session.step(&action(step))?.truncated {
            break;
        }
    }
    session.clock()?;
    let start = Instant::now();
    let mut episodes = 1;
    session.reset(seed + 1, limit)?;
    for step in 0..steps {
        let stepped = session.step(&action(step))?;
        if (stepped.terminated || stepped.truncated) && step + 1 < steps {
            session.reset(seed + 1 + episodes, limit)?;
            episodes += 1;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(BridgeRow { workers: 1, env_steps: steps, episodes, seconds, clock: session.clock()? })
}

/// Evaluates random genomes on a Gymnasium task through `workers` workers (each count in turn,
/// after a warm-up that starts them), the evaluation's rayon threads as many as the workers.
pub fn bridge_throughput(
    settings: &BenchSettings,
    task: &TaskSpec,
    workers: &[usize],
) -> Result<Vec<BridgeRow>> {
    let tasks = vec![task.clone()];
    let layout = UnifiedLayout::for_tasks(&tasks, &settings.hidden, settings.activation, 0, (-1.0, 1.0))?;
    let mut rng: Rng = rng_for(derive_seed(settings.seed, Purpose::Simulation, &[]));
    let genomes: Vec<Vec<f64>> =
        (0..settings.genomes).map(|_| (0..layout.dimension).map(|_| unit_f64(&mut rng)).collect()).collect();
    let candidates: Vec<Candidate> = genomes
        .iter()
        .enumerate()
        .map(|(i, genes)| Candidate { genome_id: i as u64, genes, task: 0 })
        .collect();
    let evaluator =
        Evaluator::new(tasks, layout, EpisodeSettings::new(settings.episodes, settings.max_steps)?)?;
    let mut rows = Vec::new();
    let mut reference: Option<Vec<Evaluation>> = None;
    for &count in workers {
        crate::bridge::set_workers(count)?;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(count).build().expect("a thread pool");
        pool.install(|| {
            evaluator.evaluate(
                settings.seed,
                Purpose::TrainingEpisode,
                &candidates[..count.min(candidates.len())],
            )
        })?;
        let (mut best, mut clock) = (f64::INFINITY, crate::bridge::WorkerClock::default());
        let mut result = Vec::new();
        for _ in 0..settings.repeat {
            crate::bridge::pool_clock()?;
            let start = Instant::now();
            result =
                pool.install(|| evaluator.evaluate(settings.seed, Purpose::TrainingEpisode, &candidates))?;
            let seconds = start.elapsed().as_secs_f64();
            let clocked = crate::bridge::pool_clock()?;
            if seconds < best {
                (best, clock) = (seconds, clocked);
            }
        }
        match &reference {
            None => reference = Some(result.clone()),
            Some(expected) => {
                assert!(
                    *expected == result,
                    "the bridge on {count} workers differs from {} workers",
                    workers[0]
                )
            }
        }
        let row = BridgeRow {
            workers: count,
            env_steps: result.iter().map(|e| e.env_steps).sum(),
            episodes: result.iter().map(|e| e.episodes.len() as u64).sum(),
            seconds: best,
            clock,
        };
        rows.push(row);
    }
    Ok(rows)
}
