//! The `/run` message: a run's header (where it comes from, its tasks, every setting in force,
//! its layout) and its fingerprint; the learners' options inside it are `learners`'.

use super::super::{FORMAT, RunHeader, proto};
use super::learners::learner_from_proto;
use crate::Result;
use crate::config::{AlgorithmSettings, ExperimentSettings};
use crate::env::{GymActions, GymSpaces, GymTask, TaskSpec};
use crate::functions::FunctionTask;
use crate::learn::GradientAlgorithm;
use crate::mfea::{
    Algorithm, AmfeaOptions, HYBRID_NAME, HybridSettings, InitialEvaluation, MfeaSettings, Observations,
    Operators, Schedule, Selection, SequentialOptions,
};
use crate::policy::{ActionRule, Activation, NetworkShape};

impl RunHeader {
    pub fn to_proto(&self) -> Result<proto::Run> {
        let s = &self.settings;
        let layout = self.experiment().layout()?;
        // Options of the other algorithms stay at 0, unencoded: an MFEA log's /run message
        // (and fingerprint) is what it was before there were other algorithms.
        // The flat fields of the protobuf `Algorithm` are the variants' options, as they were
        // written before the options moved into the variants.
        let amfea = match s.mfea().map(|mfea| mfea.algorithm) {
            Some(Algorithm::Amfea(options)) => Some(options),
            Some(Algorithm::Mfea | Algorithm::Mfea2 | Algorithm::SequentialTransfer(_)) | None => None,
        };
        let sequential = match s.mfea() {
            Some(mfea @ MfeaSettings { algorithm: Algorithm::SequentialTransfer(options), .. }) => {
                Some((*options, Schedule::new(mfea, options, self.tasks.len())?))
            }
            Some(MfeaSettings {
                algorithm: Algorithm::Mfea | Algorithm::Mfea2 | Algorithm::Amfea(_),
                ..
            })
            | None => None,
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
            // Every algorithm by name: one with options of its own is asked to read them.
            Algorithm::Mfea | Algorithm::Mfea2 => kind,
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
