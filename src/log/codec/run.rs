//! The `/run` message: a run's header (where it comes from, its tasks, every setting in force,
//! its layout) and its fingerprint, and the settings of each learner inside it.

use super::super::{FORMAT, proto};
use crate::Result;
use crate::config::{AlgorithmSettings, Experiment, ExperimentSettings};
use crate::env::{GymActions, GymSpaces, GymTask, TaskSpec};
use crate::functions::FunctionTask;
use crate::learn::gradient::{DiscreteExploration, TargetUpdate};
use crate::learn::{
    DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, MultitaskSettings, TrainingSettings,
    TransferSettings,
};
use crate::mfea::{
    Algorithm, AmfeaOptions, HYBRID_NAME, HybridSettings, InitialEvaluation, MfeaSettings, Observations,
    Operators, Schedule, Selection, SequentialOptions,
};
use crate::policy::{ActionRule, Activation, NetworkShape};

/// Everything a run's log starts with: where it comes from and how to interpret it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunHeader {
    pub pipeline: String,
    pub experiment: String,
    pub run_index: u32,
    pub root_seed: u64,
    pub run_seed: u64,
    pub tasks: Vec<TaskSpec>,
    pub settings: ExperimentSettings,
    pub crate_version: String,
    /// The log writes its genes compactly (see `genes`); a resumed run keeps its log's encoding.
    pub compact_genes: bool,
}

impl RunHeader {
    pub fn new(pipeline: &str, root_seed: u64, experiment: &Experiment, run_index: u32) -> Self {
        Self {
            pipeline: pipeline.to_string(),
            experiment: experiment.name.clone(),
            run_index,
            root_seed,
            run_seed: experiment.run_seed(root_seed, run_index),
            tasks: experiment.tasks.clone(),
            settings: experiment.settings.clone(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            compact_genes: false,
        }
    }

    /// The experiment this run belongs to, rebuilt from the header alone.
    pub fn experiment(&self) -> Experiment {
        Experiment {
            name: self.experiment.clone(),
            tasks: self.tasks.clone(),
            settings: self.settings.clone(),
        }
    }

    pub fn task_names(&self) -> Vec<String> {
        self.tasks.iter().map(TaskSpec::name).collect()
    }

    pub fn to_proto(&self) -> Result<proto::Run> {
        let s = &self.settings;
        let layout = self.experiment().layout()?;
        // Options of the other algorithms stay at 0, unencoded: an MFEA log's /run message
        // (and fingerprint) is what it was before there were other algorithms.
        // The flat fields of the protobuf `Algorithm` are the variants' options, as they were
        // written before the options moved into the variants.
        let amfea = match s.mfea().map(|mfea| mfea.algorithm) {
            Some(Algorithm::Amfea(options)) => Some(options),
            _ => None,
        };
        let sequential = match s.mfea() {
            Some(mfea @ MfeaSettings { algorithm: Algorithm::SequentialTransfer(options), .. }) => {
                Some((*options, Schedule::new(mfea, options, self.tasks.len())?))
            }
            _ => None,
        };
        let range =
            |r: &crate::policy::GeneRange| proto::GeneRange { start: r.start as u32, end: r.end as u32 };
        let mut run = proto::Run {
            format: FORMAT.to_string(),
            crate_version: self.crate_version.clone(),
            pipeline: self.pipeline.clone(),
            experiment: self.experiment.clone(),
            run_index: self.run_index,
            root_seed: self.root_seed,
            run_seed: self.run_seed,
            tasks: self
                .tasks
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let shape = NetworkShape::for_task(t, &s.hidden, s.activation)?;
                    Ok(proto::Task {
                        index: i as u32,
                        name: t.name(),
                        env: t.family().to_string(),
                        params: t
                            .params()
                            .into_iter()
                            .map(|(name, value)| proto::Param { name: name.to_string(), value })
                            .collect(),
                        obs_dim: t.obs_dim() as u32,
                        outputs: shape.outputs as u32,
                        action_rule: match t.has_episodes() {
                            true => ActionRule::for_task(t).name().to_string(),
                            false => String::new(),
                        },
                        time_limit: t.time_limit().unwrap_or(0),
                        gymnasium: t.gym().map(proto::GymnasiumTask::from),
                        function: t.function_task().map(proto::FunctionTask::from),
                    })
                })
                .collect::<Result<_>>()?,
            algorithm: Some(match s.mfea() {
                None => proto::Algorithm { name: s.algorithm_name().to_string(), ..Default::default() },
                Some(mfea) => proto::Algorithm {
                    name: s.algorithm_name().to_string(),
                    population: mfea.population as u32,
                    generations: mfea.generations,
                    max_evaluations: mfea.max_evaluations.unwrap_or(0),
                    rmp: mfea.rmp,
                    sbx_eta: mfea.sbx_eta,
                    pm_eta: mfea.pm_eta,
                    pm_prob: mfea.pm_prob.unwrap_or(1.0 / layout.dimension as f64),
                    initial_evaluation: mfea.initial_evaluation.name().to_string(),
                    selection: mfea.selection.name().to_string(),
                    // The default is written as nothing, so logs made before the key read the same.
                    operators: match mfea.operators {
                        Operators::Mfea => String::new(),
                        other => other.name().to_string(),
                    },
                    rmp_min: amfea.map_or(0.0, |a| a.rmp_min),
                    rmp_max: amfea.map_or(0.0, |a| a.rmp_max),
                    rmp_raise: amfea.map_or(0.0, |a| a.raise),
                    rmp_lower: amfea.map_or(0.0, |a| a.lower),
                    within_task: amfea.is_some_and(|a| a.within_task),
                    source_task: sequential.as_ref().map_or(0, |(o, _)| o.source as u32),
                    source_share: sequential
                        .as_ref()
                        .map_or(0.0, |(o, _)| o.source_share.unwrap_or(1.0 / self.tasks.len() as f64)),
                    freeze: sequential.as_ref().is_some_and(|(o, _)| o.freeze),
                    phase_population: sequential.as_ref().map_or(0, |(_, s)| s.phase_population as u32),
                    observation_clip: mfea.observations.clip().unwrap_or(0.0),
                },
            }),
            network: Some(proto::Network {
                hidden: s.hidden.iter().map(|&h| h as u32).collect(),
                activation: s.activation.name().to_string(),
                shared_layers: s.shared_layers as u32,
                weight_lo: s.weight_range.0,
                weight_hi: s.weight_range.1,
            }),
            layout: Some(proto::Layout {
                dimension: layout.dimension as u32,
                slots: layout.slots.iter().map(range).collect(),
                tasks: layout
                    .tasks
                    .iter()
                    .enumerate()
                    .map(|(i, t)| proto::TaskLayout {
                        task: i as u32,
                        layers: t
                            .layers
                            .iter()
                            .map(|l| proto::LayerGenes {
                                inputs: l.inputs as u32,
                                outputs: l.outputs as u32,
                                weights: Some(range(&l.weights)),
                                bias: Some(range(&l.bias)),
                                shared: l.shared,
                            })
                            .collect(),
                    })
                    .collect(),
            }),
            episodes: s.episodes,
            max_steps: s.max_steps,
            test_episodes: s.test_episodes,
            runs: s.runs,
            learner: match &s.algorithm {
                AlgorithmSettings::Evolution(_) => None,
                AlgorithmSettings::Hybrid { hybrid, .. } => Some(proto::Learner::from(hybrid)),
                AlgorithmSettings::Gradient(gradient) => Some(proto::Learner::from(gradient)),
            },
            fingerprint: String::new(),
            compact_genes: self.compact_genes,
        };
        run.fingerprint = fingerprint(&run);
        Ok(run)
    }

    /// Rebuilds a header from its message, checking it against what this build would write.
    pub(crate) fn from_proto(run: &proto::Run) -> std::result::Result<Self, String> {
        if run.format != FORMAT {
            return Err(format!("format is `{}`, expected `{FORMAT}`", run.format));
        }
        let algorithm = run.algorithm.as_ref().ok_or("the /run message has no algorithm")?;
        let network = run.network.as_ref().ok_or("the /run message has no network")?;
        let tasks = run
            .tasks
            .iter()
            .map(|t| TaskSpec::try_from(t).map_err(|e| format!("task {}: {e}", t.index)))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let hybrid = algorithm.name == HYBRID_NAME;
        let (gradient, hybrid) = match (GradientAlgorithm::parse(&algorithm.name), &run.learner) {
            (Some(learner), Some(options)) => (Some(learner_from_proto(learner, options)?), None),
            (None, Some(options)) if hybrid => (None, Some(HybridSettings::try_from(options)?)),
            (Some(_), None) => return Err(format!("algorithm `{}` has no learner options", algorithm.name)),
            (None, None) if hybrid => {
                return Err(format!("algorithm `{}` has no learner options", algorithm.name));
            }
            (None, Some(_)) => return Err(format!("algorithm `{}` has learner options", algorithm.name)),
            (None, None) => (None, None),
        };
        // These become folder and file names (analysis tables, TensorBoard folders): a log is
        // held to the rule a pipeline file is.
        crate::run_folder::check_portable(&run.pipeline)
            .map_err(|rule| format!("its pipeline name {rule}"))?;
        crate::run_folder::check_portable(&run.experiment)
            .map_err(|rule| format!("its experiment name {rule}"))?;
        let recorded_pm_prob = algorithm.pm_prob;
        let kind = match gradient {
            Some(_) => Algorithm::default(),
            None if hybrid.is_some() => Algorithm::Mfea,
            None => Algorithm::parse(&algorithm.name)
                .ok_or_else(|| format!("unknown algorithm `{}`", algorithm.name))?,
        };
        let kind = match kind {
            Algorithm::Amfea(_) => Algorithm::Amfea(AmfeaOptions {
                rmp_min: algorithm.rmp_min,
                rmp_max: algorithm.rmp_max,
                raise: algorithm.rmp_raise,
                lower: algorithm.rmp_lower,
                within_task: algorithm.within_task,
            }),
            Algorithm::SequentialTransfer(_) => Algorithm::SequentialTransfer(SequentialOptions {
                source: algorithm.source_task as usize,
                source_share: Some(algorithm.source_share),
                freeze: algorithm.freeze,
            }),
            other => other,
        };
        let mfea = || -> std::result::Result<MfeaSettings, String> {
            Ok(MfeaSettings {
                population: algorithm.population as usize,
                generations: algorithm.generations,
                max_evaluations: (algorithm.max_evaluations > 0).then_some(algorithm.max_evaluations),
                rmp: algorithm.rmp,
                sbx_eta: algorithm.sbx_eta,
                pm_eta: algorithm.pm_eta,
                pm_prob: Some(recorded_pm_prob),
                initial_evaluation: InitialEvaluation::parse(&algorithm.initial_evaluation).ok_or_else(
                    || format!("unknown initial evaluation `{}`", algorithm.initial_evaluation),
                )?,
                selection: Selection::parse(&algorithm.selection)
                    .ok_or_else(|| format!("unknown selection `{}`", algorithm.selection))?,
                operators: match algorithm.operators.as_str() {
                    "" => Operators::Mfea,
                    other => Operators::parse(other).ok_or_else(|| format!("unknown operators `{other}`"))?,
                },
                algorithm: kind,
                observations: match algorithm.observation_clip {
                    0.0 => Observations::Raw,
                    clip if clip.is_finite() && clip > 0.0 => Observations::Normalised { clip },
                    clip => return Err(format!("observation_clip {clip} is not a positive number")),
                },
            })
        };
        let algorithm_settings = match (gradient, hybrid) {
            (Some(gradient), _) => AlgorithmSettings::Gradient(gradient),
            (None, Some(hybrid)) => AlgorithmSettings::Hybrid { mfea: mfea()?, hybrid },
            (None, None) => AlgorithmSettings::Evolution(mfea()?),
        };
        let settings = ExperimentSettings {
            algorithm: algorithm_settings,
            hidden: network.hidden.iter().map(|&h| h as usize).collect(),
            activation: Activation::parse(&network.activation).map_err(|e| e.to_string())?,
            shared_layers: network.shared_layers as usize,
            weight_range: (network.weight_lo, network.weight_hi),
            episodes: run.episodes,
            max_steps: run.max_steps,
            test_episodes: run.test_episodes,
            runs: run.runs,
        };
        let mut header = Self {
            pipeline: run.pipeline.clone(),
            experiment: run.experiment.clone(),
            run_index: run.run_index,
            root_seed: run.root_seed,
            run_seed: run.run_seed,
            tasks,
            settings,
            crate_version: run.crate_version.clone(),
            compact_genes: run.compact_genes,
        };
        // The recorded pm_prob is 1/D when the pipeline left it unset; keep the settings as the
        // pipeline would give them so that fingerprints compare equal.
        let layout = header.experiment().layout().map_err(|e| e.to_string())?;
        if let Some(mfea) = header.settings.algorithm.mfea_mut() {
            if recorded_pm_prob == 1.0 / layout.dimension as f64 {
                mfea.pm_prob = None;
            }
            // Likewise the recorded source share is 1/K when the pipeline left it unset.
            if let Algorithm::SequentialTransfer(options) = &mut mfea.algorithm
                && algorithm.source_share == 1.0 / run.tasks.len() as f64
            {
                options.source_share = None;
            }
            mfea.validate(header.tasks.len(), layout.slots.len()).map_err(|e| e.to_string())?;
        }
        let rebuilt = header.to_proto().map_err(|e| e.to_string())?;
        if rebuilt.fingerprint != run.fingerprint {
            return Err(format!(
                "its settings do not match its fingerprint (recorded {}, rebuilt {}): written by another version?",
                run.fingerprint, rebuilt.fingerprint
            ));
        }
        Ok(header)
    }
}

/// FNV-1a of the encoded message with the version and fingerprint blanked: what determines a
/// run's content.
fn fingerprint(run: &proto::Run) -> String {
    let mut content = run.clone();
    content.crate_version.clear();
    content.fingerprint.clear();
    content.compact_genes = false;
    format!("{:016x}", crate::rng::fnv1a64(&prost::Message::encode_to_vec(&content)))
}

impl From<&GymTask> for proto::GymnasiumTask {
    fn from(task: &GymTask) -> Self {
        let (discrete, low, high) = match &task.spaces.actions {
            GymActions::Discrete(n) => (*n, Vec::new(), Vec::new()),
            GymActions::Box { low, high } => (0, low.clone(), high.clone()),
        };
        proto::GymnasiumTask {
            id: task.id.clone(),
            kwargs_json: GymTask::kwargs_json(&task.kwargs).to_string(),
            discrete_actions: discrete,
            action_low: low,
            action_high: high,
            gymnasium_version: task.spaces.gymnasium_version.clone(),
        }
    }
}

impl From<&FunctionTask> for proto::FunctionTask {
    fn from(task: &FunctionTask) -> Self {
        proto::FunctionTask {
            problem: task.problem.name().to_string(),
            index: task.index,
            function: task.function.name().to_string(),
            dim: task.dim as u32,
            lower: task.lower,
            upper: task.upper,
            rotated: task.rotated,
            shift: task.shift.to_vec(),
            rotation: task.rotation.to_vec(),
        }
    }
}

/// A task of a `/run` message: a built-in one from its name, a Gymnasium one from its recorded
/// spaces (so that reading a log never needs Python), a function task from its name, checked
/// against the recorded definition (a log made with other data is refused, not re-scored).
impl TryFrom<&proto::Task> for TaskSpec {
    type Error = String;

    fn try_from(t: &proto::Task) -> std::result::Result<Self, String> {
        if let Some(recorded) = &t.function {
            let spec = TaskSpec::parse(&t.name).map_err(|e| e.to_string())?;
            let ours = spec.function_task().map(proto::FunctionTask::from);
            if ours.as_ref() != Some(recorded) {
                return Err(format!(
                    "function task `{}` records another definition than this build's data/cec17",
                    t.name
                ));
            }
            return Ok(spec);
        }
        let Some(gym) = &t.gymnasium else { return TaskSpec::parse(&t.name).map_err(|e| e.to_string()) };
        // The name holds the id and the keywords in their order (`kwargs_json` is for outside readers).
        let (id, kwargs) = GymTask::parse_name(&t.name).map_err(|e| e.to_string())?;
        if id != gym.id {
            return Err(format!("Gymnasium task `{}` records the id `{}`", t.name, gym.id));
        }
        let actions = match gym.discrete_actions {
            0 if !gym.action_low.is_empty() && gym.action_low.len() == gym.action_high.len() => {
                GymActions::Box { low: gym.action_low.clone(), high: gym.action_high.clone() }
            }
            0 => return Err("a Gymnasium Box task without matching action bounds".to_string()),
            n => GymActions::Discrete(n),
        };
        let task = GymTask {
            id,
            kwargs,
            spaces: GymSpaces {
                obs_dim: t.obs_dim as usize,
                actions,
                time_limit: t.time_limit,
                gymnasium_version: gym.gymnasium_version.clone(),
            },
        };
        if task.name() != t.name || t.obs_dim == 0 {
            return Err(format!("Gymnasium task `{}` does not match its recorded fields", t.name));
        }
        Ok(TaskSpec::gymnasium(task))
    }
}

impl From<&DqnSettings> for proto::DqnOptions {
    fn from(dqn: &DqnSettings) -> Self {
        let u = &dqn.update;
        let (target_soft, target_hard_every) = match u.target {
            TargetUpdate::Soft(tau) => (tau as f64, 0),
            TargetUpdate::Hard(every) => (0.0, every),
        };
        let mut options =
            proto::DqnOptions { double_dqn: u.double, target_soft, target_hard_every, ..Default::default() };
        match dqn.exploration {
            DiscreteExploration::Boltzmann { tau, clip } => {
                options.exploration = "boltzmann".into();
                (options.boltzmann_tau, options.q_clip) = (tau, clip);
            }
            DiscreteExploration::EpsilonGreedy { start, end, steps } => {
                options.exploration = "epsilon_greedy".into();
                (options.epsilon_start, options.epsilon_end, options.epsilon_steps) = (start, end, steps);
            }
        }
        options
    }
}

impl From<&DdpgSettings> for proto::DdpgOptions {
    fn from(ddpg: &DdpgSettings) -> Self {
        let u = &ddpg.update;
        proto::DdpgOptions {
            tau: u.tau as f64,
            clipnorm: u.critic_adam.clipnorm.map_or(0.0, f64::from),
            critic_hidden: ddpg.critic_hidden.iter().map(|&h| h as u32).collect(),
            actor_warmup: ddpg.actor_warmup,
            ou_theta: ddpg.noise_theta,
            ou_sigma: ddpg.noise_sigma,
            ou_dt: ddpg.noise_dt,
        }
    }
}

impl From<&GradientSettings> for proto::Learner {
    fn from(g: &GradientSettings) -> Self {
        use proto::learner::Options;
        let t = &g.training;
        let (learning_rate, gamma, huber_delta, options) = match &g.algorithm {
            GradientAlgorithm::Dqn(dqn) => {
                let u = &dqn.update;
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Dqn(proto::DqnOptions::from(dqn)))
            }
            GradientAlgorithm::Ddpg(ddpg) => {
                let u = &ddpg.update;
                (
                    u.critic_adam.learning_rate,
                    u.gamma,
                    u.huber_delta,
                    Options::Ddpg(proto::DdpgOptions::from(ddpg)),
                )
            }
            GradientAlgorithm::Transfer(transfer) => {
                let (u, d) = (&transfer.dqn.update, &transfer.ddpg.update);
                let options = proto::TransferOptions {
                    source: transfer.source as u32,
                    source_steps: transfer.source_steps,
                    target_steps: transfer.target_steps,
                    layers: transfer.layers as u32,
                    freeze: transfer.freeze,
                    dqn: Some(proto::DqnOptions::from(&transfer.dqn)),
                    ddpg: Some(proto::DdpgOptions::from(&transfer.ddpg)),
                    ddpg_memory: transfer.ddpg_memory as u64,
                    ddpg_learning_rate: d.critic_adam.learning_rate as f64,
                    ddpg_gamma: d.gamma as f64,
                    ddpg_huber_delta: d.huber_delta as f64,
                };
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Transfer(options))
            }
            GradientAlgorithm::Multitask(m) => {
                let (u, d) = (&m.dqn.update, &m.ddpg.update);
                let options = proto::MultitaskOptions {
                    shared_trunk: m.shared_trunk,
                    dqn: Some(proto::DqnOptions::from(&m.dqn)),
                    ddpg: Some(proto::DdpgOptions::from(&m.ddpg)),
                    ddpg_memory: m.ddpg_memory as u64,
                    ddpg_learning_rate: d.critic_adam.learning_rate as f64,
                    ddpg_gamma: d.gamma as f64,
                    ddpg_huber_delta: d.huber_delta as f64,
                };
                (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Multitask(options))
            }
        };
        proto::Learner {
            steps: t.steps,
            memory: t.memory as u64,
            warmup: t.warmup,
            batch: t.batch as u32,
            train_interval: t.train_interval,
            gradient_steps: t.gradient_steps,
            truncation_is_terminal: t.truncation_is_terminal,
            eval_every: t.eval_every,
            log_every: t.log_every,
            learning_rate: learning_rate as f64,
            gamma: gamma as f64,
            huber_delta: huber_delta as f64,
            options: Some(options),
        }
    }
}

/// DQN's options from their message and the shared (rate, gamma, Huber delta).
fn dqn_from_proto(
    o: &proto::DqnOptions,
    (rate, gamma, delta): (f32, f32, f32),
) -> std::result::Result<DqnSettings, String> {
    let mut dqn = DqnSettings::default();
    let u = &mut dqn.update;
    (u.adam.learning_rate, u.gamma, u.huber_delta, u.double) = (rate, gamma, delta, o.double_dqn);
    u.target = match o.target_hard_every {
        0 => TargetUpdate::Soft(o.target_soft as f32),
        every => TargetUpdate::Hard(every),
    };
    dqn.exploration = match o.exploration.as_str() {
        "boltzmann" => DiscreteExploration::Boltzmann { tau: o.boltzmann_tau, clip: o.q_clip },
        "epsilon_greedy" => DiscreteExploration::EpsilonGreedy {
            start: o.epsilon_start,
            end: o.epsilon_end,
            steps: o.epsilon_steps,
        },
        other => return Err(format!("unknown exploration `{other}`")),
    };
    Ok(dqn)
}

/// DDPG's options from their message and the (rate, gamma, Huber delta) of its optimisers.
fn ddpg_from_proto(o: &proto::DdpgOptions, (rate, gamma, delta): (f32, f32, f32)) -> DdpgSettings {
    let mut ddpg = DdpgSettings::default();
    let u = &mut ddpg.update;
    (u.gamma, u.huber_delta, u.tau) = (gamma, delta, o.tau as f32);
    let clip = (o.clipnorm > 0.0).then_some(o.clipnorm as f32);
    for adam in [&mut u.actor_adam, &mut u.critic_adam] {
        (adam.learning_rate, adam.clipnorm) = (rate, clip);
    }
    ddpg.critic_hidden = o.critic_hidden.iter().map(|&h| h as usize).collect();
    ddpg.actor_warmup = o.actor_warmup;
    (ddpg.noise_theta, ddpg.noise_sigma, ddpg.noise_dt) = (o.ou_theta, o.ou_sigma, o.ou_dt);
    ddpg
}

impl From<&HybridSettings> for proto::Learner {
    fn from(h: &HybridSettings) -> Self {
        let (u, d) = (&h.dqn.update, &h.ddpg.update);
        let options = proto::HybridOptions {
            updates_per_generation: h.updates_per_generation,
            memory_per_generation: h.memory_per_generation,
            migration_period: h.migration_period,
            refine: h.refine as u32,
            refine_steps: h.refine_steps,
            lamarckian: h.lamarckian,
            shared_trunk: h.shared_trunk,
            dqn: Some(proto::DqnOptions::from(&h.dqn)),
            ddpg: Some(proto::DdpgOptions::from(&h.ddpg)),
            ddpg_memory: h.ddpg_memory as u64,
            ddpg_learning_rate: d.critic_adam.learning_rate as f64,
            ddpg_gamma: d.gamma as f64,
            ddpg_huber_delta: d.huber_delta as f64,
        };
        proto::Learner {
            memory: h.memory as u64,
            batch: h.batch as u32,
            truncation_is_terminal: h.truncation_is_terminal,
            log_every: h.log_every,
            learning_rate: u.adam.learning_rate as f64,
            gamma: u.gamma as f64,
            huber_delta: u.huber_delta as f64,
            options: Some(proto::learner::Options::Hybrid(options)),
            ..Default::default()
        }
    }
}

impl TryFrom<&proto::Learner> for HybridSettings {
    type Error = String;

    fn try_from(l: &proto::Learner) -> std::result::Result<Self, String> {
        let Some(proto::learner::Options::Hybrid(o)) = &l.options else {
            return Err(format!("the learner options are not those of algorithm `{HYBRID_NAME}`"));
        };
        let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
            return Err(format!("the {HYBRID_NAME} options lack DQN's or DDPG's"));
        };
        let shared = (l.learning_rate as f32, l.gamma as f32, l.huber_delta as f32);
        let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
        let settings = HybridSettings {
            memory: l.memory as usize,
            ddpg_memory: o.ddpg_memory as usize,
            batch: l.batch as usize,
            log_every: l.log_every,
            truncation_is_terminal: l.truncation_is_terminal,
            updates_per_generation: o.updates_per_generation,
            memory_per_generation: o.memory_per_generation,
            migration_period: o.migration_period,
            refine: o.refine as usize,
            refine_steps: o.refine_steps,
            lamarckian: o.lamarckian,
            shared_trunk: o.shared_trunk,
            dqn: dqn_from_proto(dqn, shared)?,
            ddpg: ddpg_from_proto(ddpg, ddpg_shared),
        };
        settings.validate().map_err(|e| e.to_string())?;
        Ok(settings)
    }
}

fn learner_from_proto(
    algorithm: GradientAlgorithm,
    l: &proto::Learner,
) -> std::result::Result<GradientSettings, String> {
    use proto::learner::Options;
    let training = TrainingSettings {
        steps: l.steps,
        memory: l.memory as usize,
        warmup: l.warmup,
        batch: l.batch as usize,
        train_interval: l.train_interval,
        gradient_steps: l.gradient_steps,
        truncation_is_terminal: l.truncation_is_terminal,
        eval_every: l.eval_every,
        log_every: l.log_every,
    };
    training.validate().map_err(|e| e.to_string())?;
    let shared = (l.learning_rate as f32, l.gamma as f32, l.huber_delta as f32);
    let algorithm = match (&algorithm, &l.options) {
        (GradientAlgorithm::Dqn(_), Some(Options::Dqn(o))) => {
            GradientAlgorithm::Dqn(dqn_from_proto(o, shared)?)
        }
        (GradientAlgorithm::Ddpg(_), Some(Options::Ddpg(o))) => {
            GradientAlgorithm::Ddpg(ddpg_from_proto(o, shared))
        }
        (GradientAlgorithm::Transfer(_), Some(Options::Transfer(o))) => {
            let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
                return Err("the dql-transfer options lack DQN's or DDPG's".into());
            };
            let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
            GradientAlgorithm::Transfer(Box::new(TransferSettings {
                source: o.source as usize,
                source_steps: o.source_steps,
                target_steps: o.target_steps,
                layers: o.layers as usize,
                freeze: o.freeze,
                dqn: dqn_from_proto(dqn, shared)?,
                ddpg: ddpg_from_proto(ddpg, ddpg_shared),
                ddpg_memory: o.ddpg_memory as usize,
            }))
        }
        (GradientAlgorithm::Multitask(_), Some(Options::Multitask(o))) => {
            let (Some(dqn), Some(ddpg)) = (&o.dqn, &o.ddpg) else {
                return Err("the multitask-dql options lack DQN's or DDPG's".into());
            };
            let ddpg_shared = (o.ddpg_learning_rate as f32, o.ddpg_gamma as f32, o.ddpg_huber_delta as f32);
            GradientAlgorithm::Multitask(Box::new(MultitaskSettings {
                shared_trunk: o.shared_trunk,
                dqn: dqn_from_proto(dqn, shared)?,
                ddpg: ddpg_from_proto(ddpg, ddpg_shared),
                ddpg_memory: o.ddpg_memory as usize,
            }))
        }
        _ => return Err(format!("the learner options are not those of algorithm `{}`", algorithm.name())),
    };
    Ok(GradientSettings { training, algorithm })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_learners_header_survives_its_message_with_every_option() {
        let text = "name = \"p\"\nseed = 3\n[[experiment]]\nname = \"d\"\ntasks = [\"acrobot:C\"]\nalgorithm = \"dqn\"\n\
             exploration = \"epsilon_greedy\"\nepsilon = [0.9, 0.02]\nepsilon_steps = 777\ntarget_update = 40\nhuber_delta = 1.0\n\
             double_dqn = false\nsteps = 4321\nmemory = 999\nwarmup = 7\nbatch = 5\ntrain_interval = 3\ngradient_steps = 2\n\
             truncation_is_terminal = false\neval_every = 50\nlog_every = 9\nlearning_rate = 0.01\ngamma = 0.9\n\
             [[experiment]]\nname = \"c\"\ntasks = [\"pendulum:B\"]\nalgorithm = \"ddpg\"\nclipnorm = inf\ncritic_hidden = [8, 4]\n\
             actor_warmup = 11\nou_theta = 0.2\nou_sigma = 0.1\nou_dt = 0.05\ntarget_update = 0.25\n\
             [[experiment]]\nname = \"t\"\ntasks = [\"pendulum:B\", \"acrobot:C\"]\nalgorithm = \"dql-transfer\"\nsource = \"acrobot:C\"\n\
             freeze = false\nsource_steps = 12\ntarget_steps = 34\ntransfer_layers = 1\nlearning_rate = 0.05\nmemory = 77\n\
             exploration = \"epsilon_greedy\"\nou_sigma = 0.7\n";
        let pipeline = crate::config::Pipeline::parse(std::path::Path::new("p.toml"), text.into()).unwrap();
        for experiment in &pipeline.experiments {
            let header = RunHeader::new("p", 3, experiment, 1);
            let message = header.to_proto().unwrap();
            assert_eq!(RunHeader::from_proto(&message).unwrap(), header, "{}", experiment.name);
        }
        // A learner's name without its options, or options with an evolutionary name: refused.
        let header = RunHeader::new("p", 3, &pipeline.experiments[0], 0);
        let mut message = header.to_proto().unwrap();
        message.learner = None;
        assert!(RunHeader::from_proto(&message).unwrap_err().contains("has no learner options"));
    }
}
