//! Conversions between the engine's events and the log's protobuf messages, both ways.

use super::genes::CompactGenes;
use super::{FORMAT, proto};
use crate::Result;
use crate::config::{AlgorithmSettings, Experiment, ExperimentSettings};
use crate::engine::{
    Best, ChildOutcome, Divergence, FinishedEvent, GenerationEvent, GenomeEvent, InjectionEvent, MatingEvent,
    Operator, RmpMatrices, TransferCounts,
};
use crate::engine::{TrainingEpisode, UpdateEvent};
use crate::env::EpisodeResult;
use crate::env::{GymActions, GymSpaces, GymTask, TaskSpec};
use crate::eval::Evaluation;
use crate::learn::gradient::{DiscreteExploration, TargetUpdate};
use crate::learn::{
    DdpgSettings, DqnSettings, GradientAlgorithm, GradientSettings, MultitaskSettings, TrainingSettings,
    TransferSettings,
};
use crate::mfea::{
    Algorithm, AmfeaOptions, HYBRID_NAME, HybridSettings, InitialEvaluation, MfeaSettings, Schedule,
    Selection, SequentialOptions,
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
                        action_rule: ActionRule::for_task(t).name().to_string(),
                        time_limit: t.time_limit().unwrap_or(0),
                        gymnasium: t.gym().map(gym_to_proto),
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
                AlgorithmSettings::Hybrid { hybrid, .. } => Some(hybrid_to_proto(hybrid)),
                AlgorithmSettings::Gradient(gradient) => Some(learner_to_proto(gradient)),
            },
            fingerprint: String::new(),
            compact_genes: self.compact_genes,
        };
        run.fingerprint = fingerprint(&run);
        Ok(run)
    }

    /// Rebuilds a header from its message, checking it against what this build would write.
    pub fn from_proto(run: &proto::Run) -> std::result::Result<Self, String> {
        if run.format != FORMAT {
            return Err(format!("format is `{}`, expected `{FORMAT}`", run.format));
        }
        let algorithm = run.algorithm.as_ref().ok_or("the /run message has no algorithm")?;
        let network = run.network.as_ref().ok_or("the /run message has no network")?;
        let tasks = run
            .tasks
            .iter()
            .map(|t| task_from_proto(t).map_err(|e| format!("task {}: {e}", t.index)))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        let hybrid = algorithm.name == HYBRID_NAME;
        let (gradient, hybrid) = match (GradientAlgorithm::parse(&algorithm.name), &run.learner) {
            (Some(learner), Some(options)) => (Some(learner_from_proto(learner, options)?), None),
            (None, Some(options)) if hybrid => (None, Some(hybrid_from_proto(options)?)),
            (Some(_), None) => return Err(format!("algorithm `{}` has no learner options", algorithm.name)),
            (None, None) if hybrid => {
                return Err(format!("algorithm `{}` has no learner options", algorithm.name));
            }
            (None, Some(_)) => return Err(format!("algorithm `{}` has learner options", algorithm.name)),
            (None, None) => (None, None),
        };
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
                algorithm: kind,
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

/// A genome as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenomeRecord {
    pub id: u64,
    pub generation: u32,
    pub operator: Operator,
    pub parents: Vec<u64>,
    pub skill_factor: usize,
    /// An evolved genome's genes; empty for a learned network.
    pub genes: Vec<f64>,
    /// A learned network's weights; empty for an evolved genome.
    pub weights: Vec<f32>,
}

impl GenomeRecord {
    /// What the policy is made of.
    pub fn parameters(&self) -> crate::eval::Parameters<'_> {
        if self.weights.is_empty() {
            crate::eval::Parameters::Genes(&self.genes)
        } else {
            crate::eval::Parameters::Weights(&self.weights)
        }
    }
}

/// A survivor of a generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct SurvivorRecord {
    pub genome_id: u64,
    pub skill_factor: usize,
    pub scalar_fitness: f64,
    /// Per task: -fitness, or NaN where not evaluated.
    pub factorial_costs: Vec<f64>,
    /// Per task: 1 = best, 0 where not evaluated.
    pub factorial_ranks: Vec<u32>,
}

/// A completed generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationRecord {
    pub generation: u32,
    pub survivors: Vec<SurvivorRecord>,
    pub best: Vec<Best>,
    pub evaluations: u64,
    pub env_steps: u64,
    pub transfer: TransferCounts,
}

fn operator_to_proto(op: Operator) -> proto::Operator {
    match op {
        Operator::Initial => proto::Operator::Initial,
        Operator::Crossover => proto::Operator::Crossover,
        Operator::Mutation => proto::Operator::Mutation,
        Operator::Transfer => proto::Operator::Transfer,
        Operator::Gradient => proto::Operator::Gradient,
        Operator::Migration => proto::Operator::Migration,
        Operator::Refinement => proto::Operator::Refinement,
    }
}

fn gym_to_proto(task: &GymTask) -> proto::GymnasiumTask {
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

/// A task of a `/run` message: a built-in one from its name, a Gymnasium one from its recorded
/// spaces (so that reading a log never needs Python).
fn task_from_proto(t: &proto::Task) -> std::result::Result<TaskSpec, String> {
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

#[cfg(test)]
fn genome_to_proto(e: &GenomeEvent, compact: Option<&CompactGenes>) -> proto::Genome {
    proto::Genome {
        id: e.id,
        generation: e.generation,
        operator: operator_to_proto(e.operator) as i32,
        parents: e.parents.clone(),
        skill_factor: e.skill_factor as u32,
        genes: if compact.is_some() { Vec::new() } else { e.genes.to_vec() },
        weights: e.weights.to_vec(),
        compact: compact.map(compact_to_proto),
    }
}

fn compact_to_proto(c: &CompactGenes) -> proto::CompactGenes {
    proto::CompactGenes {
        base: c.base,
        sibling: c.sibling,
        positions: c.positions.clone(),
        values: c.values.clone(),
        residual: c.residual.clone(),
    }
}

/// The bytes of `genome_to_proto(e, compact).encode_to_vec()`, written straight from the
/// borrowed genes (one copy instead of two: genomes are most of a log). Follows prost's proto3
/// rules: fields at their default are skipped, repeated numbers are packed. With `compact`, the
/// genes are left out for it.
pub(super) fn encode_genome(e: &GenomeEvent, compact: Option<&CompactGenes>, buf: &mut Vec<u8>) {
    use prost::encoding::{double, float, int32, uint32, uint64};
    let operator = operator_to_proto(e.operator) as i32;
    let skill_factor = e.skill_factor as u32;
    buf.reserve(32 + 10 * e.parents.len() + 8 * e.genes.len() + 4 * e.weights.len());
    if e.id != 0 {
        uint64::encode(1, &e.id, buf);
    }
    if e.generation != 0 {
        uint32::encode(2, &e.generation, buf);
    }
    if operator != 0 {
        int32::encode(3, &operator, buf);
    }
    uint64::encode_packed(4, &e.parents, buf);
    if skill_factor != 0 {
        uint32::encode(5, &skill_factor, buf);
    }
    if compact.is_none() {
        double::encode_packed(6, e.genes, buf);
    }
    float::encode_packed(7, e.weights, buf);
    if let Some(compact) = compact {
        prost::encoding::message::encode(8, &compact_to_proto(compact), buf);
    }
}

/// A genome as stored, and its compact genes if it has them instead of `genes`.
pub(super) fn genome_from_proto(
    g: proto::Genome,
) -> std::result::Result<(GenomeRecord, Option<CompactGenes>), String> {
    let operator = match proto::Operator::try_from(g.operator) {
        Ok(proto::Operator::Initial) => Operator::Initial,
        Ok(proto::Operator::Crossover) => Operator::Crossover,
        Ok(proto::Operator::Mutation) => Operator::Mutation,
        Ok(proto::Operator::Transfer) => Operator::Transfer,
        Ok(proto::Operator::Gradient) => Operator::Gradient,
        Ok(proto::Operator::Migration) => Operator::Migration,
        Ok(proto::Operator::Refinement) => Operator::Refinement,
        _ => return Err(format!("genome {} has an unknown operator {}", g.id, g.operator)),
    };
    if g.compact.is_some() && !g.genes.is_empty() {
        return Err(format!("genome {} has both genes and compact genes", g.id));
    }
    let compact = g.compact.map(|c| CompactGenes {
        base: c.base,
        sibling: c.sibling,
        positions: c.positions,
        values: c.values,
        residual: c.residual,
    });
    let record = GenomeRecord {
        id: g.id,
        generation: g.generation,
        operator,
        parents: g.parents,
        skill_factor: g.skill_factor as usize,
        genes: g.genes,
        weights: g.weights,
    };
    Ok((record, compact))
}

pub(super) fn evaluation_to_proto(generation: u32, e: &Evaluation) -> proto::Evaluation {
    proto::Evaluation {
        genome_id: e.genome_id,
        generation,
        task: e.task as u32,
        mean_return: e.mean,
        env_steps: e.env_steps,
        episode_seeds: e.episodes.iter().map(|p| p.seed).collect(),
        episode_returns: e.episodes.iter().map(|p| p.ret).collect(),
        episode_lengths: e.episodes.iter().map(|p| p.length).collect(),
        episode_terminated: e.episodes.iter().map(|p| p.terminated).collect(),
    }
}

pub(super) fn evaluation_from_proto(e: proto::Evaluation) -> std::result::Result<(u32, Evaluation), String> {
    let n = e.episode_seeds.len();
    if e.episode_returns.len() != n || e.episode_lengths.len() != n || e.episode_terminated.len() != n {
        return Err(format!("evaluation of genome {} has episode lists of different lengths", e.genome_id));
    }
    let episodes = (0..n)
        .map(|i| EpisodeResult {
            index: i as u32,
            seed: e.episode_seeds[i],
            ret: e.episode_returns[i],
            length: e.episode_lengths[i],
            terminated: e.episode_terminated[i],
        })
        .collect();
    Ok((
        e.generation,
        Evaluation {
            genome_id: e.genome_id,
            task: e.task as usize,
            episodes,
            mean: e.mean_return,
            env_steps: e.env_steps,
        },
    ))
}

pub(super) fn mating_to_proto(m: &MatingEvent) -> proto::Mating {
    proto::Mating {
        generation: m.generation,
        index: m.index,
        parent_a: m.parents[0],
        parent_b: m.parents[1],
        skill_factor_a: m.skill_factors[0] as u32,
        skill_factor_b: m.skill_factors[1] as u32,
        rmp_draw: m.rmp_draw,
        crossover: m.crossover,
        children: m
            .children
            .iter()
            .map(|c| proto::Child {
                genome_id: c.genome_id,
                skill_factor: c.skill_factor as u32,
                imitated_parent: c.imitated_parent,
                fitness: c.fitness,
                imitated_parent_fitness: c.imitated_parent_fitness,
                effective: c.effective,
                donor_layers: c.donor_layers.clone(),
            })
            .collect(),
    }
}

pub(super) fn mating_from_proto(m: proto::Mating) -> MatingEvent {
    MatingEvent {
        generation: m.generation,
        index: m.index,
        parents: [m.parent_a, m.parent_b],
        skill_factors: [m.skill_factor_a as usize, m.skill_factor_b as usize],
        rmp_draw: m.rmp_draw,
        crossover: m.crossover,
        children: m
            .children
            .into_iter()
            .map(|c| ChildOutcome {
                genome_id: c.genome_id,
                skill_factor: c.skill_factor as usize,
                imitated_parent: c.imitated_parent,
                fitness: c.fitness,
                imitated_parent_fitness: c.imitated_parent_fitness,
                effective: c.effective,
                donor_layers: c.donor_layers,
            })
            .collect(),
    }
}

pub(super) fn rmp_to_proto(generation: u32, rmp: &RmpMatrices) -> proto::Rmp {
    proto::Rmp { generation, layers: rmp.layers as u32, values: rmp.values.clone() }
}

pub(super) fn rmp_from_proto(r: proto::Rmp, tasks: usize) -> std::result::Result<(u32, RmpMatrices), String> {
    let layers = r.layers as usize;
    if layers == 0
        || r.values.len() != layers * tasks * tasks
        || r.values.iter().any(|v| !(0.0..=1.0).contains(v))
    {
        return Err(format!(
            "the rmp of generation {} is not {} layer(s) of {tasks} x {tasks} values in [0, 1]",
            r.generation, r.layers
        ));
    }
    Ok((r.generation, RmpMatrices { tasks, layers, values: r.values }))
}

/// A learner without a population (the gradient learners) is written as the format has always
/// written it: each task's latest policy as a survivor of that task, evaluated on it alone, rank
/// 1 and scalar fitness 1, and no crossover.
pub(super) fn generation_to_proto(e: &GenerationEvent) -> proto::Generation {
    let tasks = e.best.len();
    let (survivors, crossover_attempts, crossover_effective) = match &e.population {
        Some(population) => (
            population
                .members
                .iter()
                .map(|p| proto::Survivor {
                    genome_id: p.id,
                    skill_factor: p.skill_factor as u32,
                    scalar_fitness: p.scalar_fitness,
                    factorial_costs: p.fitness.iter().map(|f| f.map_or(f64::NAN, |f| -f)).collect(),
                    factorial_ranks: p.ranks.iter().map(|r| r.unwrap_or(0)).collect(),
                })
                .collect(),
            population.transfer.attempts.clone(),
            population.transfer.effective.clone(),
        ),
        None => (
            e.best
                .iter()
                .enumerate()
                .map(|(task, best)| proto::Survivor {
                    genome_id: best.genome_id,
                    skill_factor: task as u32,
                    scalar_fitness: 1.0,
                    factorial_costs: (0..tasks)
                        .map(|t| if t == task { -best.fitness } else { f64::NAN })
                        .collect(),
                    factorial_ranks: (0..tasks).map(|t| u32::from(t == task)).collect(),
                })
                .collect(),
            vec![0; tasks * tasks],
            vec![0; tasks * tasks],
        ),
    };
    proto::Generation {
        generation: e.generation,
        survivors,
        best_fitness: e.best.iter().map(|b| b.fitness).collect(),
        best_genome: e.best.iter().map(|b| b.genome_id).collect(),
        evaluations: e.evaluations,
        env_steps: e.env_steps,
        crossover_attempts,
        crossover_effective,
    }
}

pub(super) fn generation_from_proto(
    g: proto::Generation,
    tasks: usize,
) -> std::result::Result<GenerationRecord, String> {
    if g.best_fitness.len() != tasks
        || g.best_genome.len() != tasks
        || g.crossover_attempts.len() != tasks * tasks
        || g.crossover_effective.len() != tasks * tasks
    {
        return Err(format!("generation {} does not describe {tasks} tasks", g.generation));
    }
    if let Some(s) = g.survivors.iter().find(|s| {
        s.skill_factor as usize >= tasks
            || s.factorial_costs.len() != tasks
            || s.factorial_ranks.len() != tasks
    }) {
        return Err(format!(
            "generation {}: survivor {} does not describe {tasks} tasks",
            g.generation, s.genome_id
        ));
    }
    Ok(GenerationRecord {
        generation: g.generation,
        survivors: g
            .survivors
            .into_iter()
            .map(|s| SurvivorRecord {
                genome_id: s.genome_id,
                skill_factor: s.skill_factor as usize,
                scalar_fitness: s.scalar_fitness,
                factorial_costs: s.factorial_costs,
                factorial_ranks: s.factorial_ranks,
            })
            .collect(),
        best: bests(&g.best_fitness, &g.best_genome),
        evaluations: g.evaluations,
        env_steps: g.env_steps,
        transfer: TransferCounts { tasks, attempts: g.crossover_attempts, effective: g.crossover_effective },
    })
}

/// Per-task best (fitness, genome) pairs from their two parallel lists.
fn bests(fitness: &[f64], genomes: &[u64]) -> Vec<Best> {
    fitness.iter().zip(genomes).map(|(&fitness, &genome_id)| Best { fitness, genome_id }).collect()
}

pub(super) fn finished_to_proto(f: &FinishedEvent) -> proto::Finished {
    proto::Finished {
        generations: f.generations,
        evaluations: f.evaluations,
        env_steps: f.env_steps,
        best_genome: f.best.iter().map(|b| b.genome_id).collect(),
        best_fitness: f.best.iter().map(|b| b.fitness).collect(),
        diverged: f.diverged.as_ref().map(|d| proto::Divergence {
            iteration: d.iteration,
            task: d.task as u32,
            update: d.update,
            quantity: d.quantity.to_string(),
            value: d.value,
        }),
    }
}

pub(super) fn finished_from_proto(f: proto::Finished) -> FinishedEvent {
    FinishedEvent {
        generations: f.generations,
        evaluations: f.evaluations,
        env_steps: f.env_steps,
        best: bests(&f.best_fitness, &f.best_genome),
        diverged: f.diverged.map(|d| Divergence {
            iteration: d.iteration,
            task: d.task as usize,
            update: d.update,
            quantity: d.quantity,
            value: d.value,
        }),
    }
}

fn dqn_to_proto(dqn: &DqnSettings) -> proto::DqnOptions {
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

fn ddpg_to_proto(ddpg: &DdpgSettings) -> proto::DdpgOptions {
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

fn learner_to_proto(g: &GradientSettings) -> proto::Learner {
    use proto::learner::Options;
    let t = &g.training;
    let (learning_rate, gamma, huber_delta, options) = match &g.algorithm {
        GradientAlgorithm::Dqn(dqn) => {
            let u = &dqn.update;
            (u.adam.learning_rate, u.gamma, u.huber_delta, Options::Dqn(dqn_to_proto(dqn)))
        }
        GradientAlgorithm::Ddpg(ddpg) => {
            let u = &ddpg.update;
            (u.critic_adam.learning_rate, u.gamma, u.huber_delta, Options::Ddpg(ddpg_to_proto(ddpg)))
        }
        GradientAlgorithm::Transfer(transfer) => {
            let (u, d) = (&transfer.dqn.update, &transfer.ddpg.update);
            let options = proto::TransferOptions {
                source: transfer.source as u32,
                source_steps: transfer.source_steps,
                target_steps: transfer.target_steps,
                layers: transfer.layers as u32,
                freeze: transfer.freeze,
                dqn: Some(dqn_to_proto(&transfer.dqn)),
                ddpg: Some(ddpg_to_proto(&transfer.ddpg)),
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
                dqn: Some(dqn_to_proto(&m.dqn)),
                ddpg: Some(ddpg_to_proto(&m.ddpg)),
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

fn hybrid_to_proto(h: &HybridSettings) -> proto::Learner {
    let (u, d) = (&h.dqn.update, &h.ddpg.update);
    let options = proto::HybridOptions {
        updates_per_generation: h.updates_per_generation,
        memory_per_generation: h.memory_per_generation,
        migration_period: h.migration_period,
        refine: h.refine as u32,
        refine_steps: h.refine_steps,
        lamarckian: h.lamarckian,
        shared_trunk: h.shared_trunk,
        dqn: Some(dqn_to_proto(&h.dqn)),
        ddpg: Some(ddpg_to_proto(&h.ddpg)),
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

fn hybrid_from_proto(l: &proto::Learner) -> std::result::Result<HybridSettings, String> {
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

pub(super) fn training_episode_to_proto(e: &TrainingEpisode) -> proto::TrainingEpisode {
    proto::TrainingEpisode {
        task: e.task as u32,
        index: e.index,
        seed: e.seed,
        episode_return: e.ret,
        length: e.length,
        steps: e.steps,
        terminated: e.terminated,
        truncated: e.truncated,
    }
}

pub(super) fn training_episode_from_proto(e: proto::TrainingEpisode) -> TrainingEpisode {
    TrainingEpisode {
        task: e.task as usize,
        index: e.index,
        seed: e.seed,
        ret: e.episode_return,
        length: e.length,
        steps: e.steps,
        terminated: e.terminated,
        truncated: e.truncated,
    }
}

/// An update as stored: the learner's summary flattened into the shared fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateRecord {
    /// The task whose learner updated.
    pub task: usize,
    pub number: u64,
    pub step: u64,
    pub loss: f32,
    pub mean_q: f32,
    pub gradient_norm: f32,
    pub exploration: f64,
    /// DDPG: the actor's gradient norm if it moved.
    pub actor_gradient_norm: Option<f32>,
}

pub(super) fn update_to_proto(u: &UpdateEvent) -> proto::Update {
    match *u {
        UpdateEvent::Dqn { task, number, step, summary, exploration } => proto::Update {
            task: task as u32,
            number,
            step,
            loss: summary.loss,
            mean_q: summary.mean_q,
            gradient_norm: summary.gradient_norm,
            exploration,
            actor_updated: false,
            actor_gradient_norm: 0.0,
        },
        UpdateEvent::Ddpg { task, number, step, summary, exploration } => proto::Update {
            task: task as u32,
            number,
            step,
            loss: summary.critic_loss,
            mean_q: summary.mean_q,
            gradient_norm: summary.critic_gradient_norm,
            exploration,
            actor_updated: summary.actor_gradient_norm.is_some(),
            actor_gradient_norm: summary.actor_gradient_norm.unwrap_or(0.0),
        },
    }
}

pub(super) fn injection_to_proto(i: &InjectionEvent) -> proto::Injection {
    proto::Injection {
        generation: i.generation,
        operator: operator_to_proto(i.operator) as i32,
        genome_id: i.genome_id,
        source_id: i.source_id,
        replaced_id: i.replaced_id.unwrap_or(0),
        task: i.task as u32,
        steps: i.steps,
        loss_before: i.loss_before,
        loss_after: i.loss_after,
        fitness_before: i.fitness_before,
        fitness_after: i.fitness_after,
        clipped: i.clipped as u32,
    }
}

pub(super) fn injection_from_proto(i: proto::Injection) -> std::result::Result<InjectionEvent, String> {
    let operator = match proto::Operator::try_from(i.operator) {
        Ok(proto::Operator::Migration) => Operator::Migration,
        Ok(proto::Operator::Refinement) => Operator::Refinement,
        _ => {
            return Err(format!(
                "injection of genome {} has operator {}, not migration or refinement",
                i.genome_id, i.operator
            ));
        }
    };
    Ok(InjectionEvent {
        generation: i.generation,
        operator,
        genome_id: i.genome_id,
        source_id: i.source_id,
        replaced_id: (operator == Operator::Migration).then_some(i.replaced_id),
        task: i.task as usize,
        steps: i.steps,
        loss_before: i.loss_before,
        loss_after: i.loss_after,
        fitness_before: i.fitness_before,
        fitness_after: i.fitness_after,
        clipped: i.clipped as usize,
    })
}

pub(super) fn update_from_proto(u: proto::Update) -> UpdateRecord {
    UpdateRecord {
        task: u.task as usize,
        number: u.number,
        step: u.step,
        loss: u.loss,
        mean_q: u.mean_q,
        gradient_norm: u.gradient_norm,
        exploration: u.exploration,
        actor_gradient_norm: u.actor_updated.then_some(u.actor_gradient_norm),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    #[test]
    fn the_hand_encoded_genome_is_exactly_prosts_encoding() {
        let genes = [0.25, 1.0, 0.0, 0.123456789];
        for (id, generation, operator, parents, skill_factor, genes) in [
            (0, 0, Operator::Initial, vec![], 0, &genes[..]),
            (17, 3, Operator::Crossover, vec![4, 9], 2, &genes[..]),
            (300, 60, Operator::Mutation, vec![0], 1, &genes[..0]),
        ] {
            let event = GenomeEvent { id, generation, operator, parents, skill_factor, genes, weights: &[] };
            let mut ours = Vec::new();
            encode_genome(&event, None, &mut ours);
            assert_eq!(ours, genome_to_proto(&event, None).encode_to_vec());
            let compact = CompactGenes {
                base: 3,
                sibling: true,
                positions: vec![1, 700],
                values: vec![0.5, 1.0],
                residual: vec![0, 1 << 40, 3],
            };
            let mut ours = Vec::new();
            encode_genome(&event, Some(&compact), &mut ours);
            assert_eq!(ours, genome_to_proto(&event, Some(&compact)).encode_to_vec());
        }
        let weights = [0.5f32, -1.25, 3e-8];
        let learned = GenomeEvent {
            id: 4,
            generation: 4,
            operator: Operator::Gradient,
            parents: vec![3],
            skill_factor: 0,
            genes: &[],
            weights: &weights,
        };
        let mut ours = Vec::new();
        encode_genome(&learned, None, &mut ours);
        assert_eq!(ours, genome_to_proto(&learned, None).encode_to_vec());
    }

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
