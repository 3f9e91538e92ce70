//! Reading replay outputs back: one episode of `trajectories.parquet` as frames to draw, and
//! the networks of `policies.json`. The report and `render` read them; nothing here writes.

use std::path::Path;

use arrow_array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::Deserialize;

use super::{POLICIES_FORMAT, POLICIES_FORMAT_NORMALISED};
use crate::env::Action;
use crate::policy::{ActionRule, Activation, InputNormaliser, Mlp, NetworkShape};
use crate::render::Frame;
use crate::{Error, Result};

/// Which episode of a trajectories table to read: by default the first task's first genome's
/// episode 0.
#[derive(Debug, Clone, Default)]
pub struct EpisodeChoice {
    pub task: Option<String>,
    pub genome: Option<u64>,
    pub episode: u32,
}

/// One episode read back from `trajectories.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredEpisode {
    pub experiment: String,
    pub run: u32,
    pub task: String,
    pub genome_id: u64,
    pub episode: u32,
    pub episode_seed: u64,
    pub frames: Vec<Frame>,
}

fn bad(path: &Path, message: impl Into<String>) -> Error {
    Error::BadFile { path: path.to_path_buf(), message: message.into() }
}

/// The steps of one episode, in order, with their states, actions and running return.
pub fn read_episode(path: &Path, choice: &EpisodeChoice) -> Result<StoredEpisode> {
    let file = std::fs::File::open(path).map_err(|cause| Error::Io {
        what: "cannot open the trajectories",
        path: path.to_path_buf(),
        cause,
    })?;
    let parquet = |e: parquet::errors::ParquetError| bad(path, format!("not a readable Parquet file: {e}"));
    let reader = ParquetRecordBatchReaderBuilder::try_new(file).map_err(parquet)?.build().map_err(parquet)?;
    let mut found: Option<StoredEpisode> = None;
    let mut tasks_seen: Vec<String> = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| bad(path, e.to_string()))?;
        let columns = Columns::of(&batch).map_err(|e| bad(path, e))?;
        for row in 0..batch.num_rows() {
            let task = columns.task[row].as_str();
            if !tasks_seen.iter().any(|t| t == task) {
                tasks_seen.push(task.to_string());
            }
            let wanted_task = choice.task.as_deref().unwrap_or(&tasks_seen[0]);
            let genome = columns.genome[row];
            let matches = task == wanted_task
                && choice.genome.is_none_or(|g| g == genome)
                && found.as_ref().is_none_or(|f| f.genome_id == genome)
                && columns.episode[row] == u64::from(choice.episode);
            if !matches {
                continue;
            }
            let narrow = |name: &str, value: u64| {
                u32::try_from(value)
                    .map_err(|_| bad(path, format!("column `{name}` row {row} holds {value}, beyond u32")))
            };
            let run = narrow("run", columns.run[row])?;
            let step = narrow("step", columns.step[row])?;
            let discrete = columns.discrete[row].map(|a| narrow("action_discrete", a)).transpose()?;
            let episode = found.get_or_insert_with(|| StoredEpisode {
                experiment: columns.experiment[row].clone().unwrap_or_default(),
                run,
                task: task.to_string(),
                genome_id: genome,
                episode: choice.episode,
                episode_seed: columns.seed[row],
                frames: Vec::new(),
            });
            let state = columns.state.iter().map_while(|c| c[row]).collect();
            let action = match discrete {
                Some(action) => Action::Discrete(action),
                None => Action::Continuous(columns.continuous[row].ok_or_else(|| {
                    bad(path, format!("row {row} has neither `action_discrete` nor `action_continuous`"))
                })?),
            };
            let ret = episode.frames.last().map_or(0.0, |f| f.ret) + columns.reward[row];
            episode.frames.push(Frame { step, state, action, ret });
        }
    }
    found.ok_or_else(|| {
        let wanted = choice.task.clone().unwrap_or_else(|| "its first task".into());
        let genome = choice.genome.map_or(String::new(), |g| format!(", genome {g}"));
        bad(
            path,
            format!(
                "no episode {} of {wanted}{genome} (tasks in the file: {})",
                choice.episode,
                if tasks_seen.is_empty() { "none".to_string() } else { tasks_seen.join(", ") }
            ),
        )
    })
}

/// The columns of a trajectories batch that an episode needs, read by name as any writer
/// encodes them (see `columns`).
struct Columns {
    experiment: Vec<Option<String>>,
    task: Vec<String>,
    run: Vec<u64>,
    genome: Vec<u64>,
    episode: Vec<u64>,
    seed: Vec<u64>,
    step: Vec<u64>,
    state: Vec<Vec<Option<f64>>>,
    discrete: Vec<Option<u64>>,
    continuous: Vec<Option<f64>>,
    reward: Vec<f64>,
}

impl Columns {
    fn of(batch: &RecordBatch) -> std::result::Result<Self, String> {
        use super::columns::{column, naturals, numbers, required, texts};
        let whole = |name: &str| required(name, naturals(name, column(batch, name)?)?);
        let mut state = Vec::new();
        while let Some(c) = batch.column_by_name(&format!("state_{}", state.len())) {
            state.push(numbers(&format!("state_{}", state.len()), c)?);
        }
        Ok(Self {
            experiment: texts("experiment", column(batch, "experiment")?)?,
            task: required("task", texts("task", column(batch, "task")?)?)?,
            run: whole("run")?,
            genome: whole("genome_id")?,
            episode: whole("episode")?,
            seed: whole("episode_seed")?,
            step: whole("step")?,
            state,
            discrete: naturals("action_discrete", column(batch, "action_discrete")?)?,
            continuous: numbers("action_continuous", column(batch, "action_continuous")?)?,
            reward: required("reward", numbers("reward", column(batch, "reward")?)?)?,
        })
    }
}

/// A policy of `policies.json`, ready to run.
#[derive(Debug, Clone)]
pub struct StoredPolicy {
    pub experiment: String,
    pub run: u32,
    pub task: String,
    pub env: String,
    pub genome_id: u64,
    pub max_steps: u32,
    pub network: Mlp,
    pub action: ActionRule,
    /// A continuous action's clipping bounds per component (`action_low`, `action_high`).
    pub action_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// `observation_normaliser`, if the policy normalises its observations.
    pub normaliser: Option<InputNormaliser>,
}

#[derive(Deserialize)]
struct PoliciesJson {
    format: String,
    policies: Vec<PolicyJson>,
}

#[derive(Deserialize)]
struct PolicyJson {
    experiment: String,
    run: u32,
    task: String,
    env: String,
    genome_id: u64,
    max_steps: u32,
    activation: String,
    action: String,
    #[serde(default)]
    action_low: Option<Vec<f64>>,
    #[serde(default)]
    action_high: Option<Vec<f64>>,
    #[serde(default)]
    observation_normaliser: Option<NormaliserJson>,
    layers: Vec<LayerJson>,
}

#[derive(Deserialize)]
struct NormaliserJson {
    mean: Vec<f32>,
    std: Vec<f32>,
    clip: f32,
}

#[derive(Deserialize)]
struct LayerJson {
    weights: Vec<Vec<f32>>,
    bias: Vec<f32>,
}

/// Every policy of a `policies.json`, its network rebuilt exactly (the file's f32 values
/// round-trip).
pub fn read_policies(path: &Path) -> Result<Vec<StoredPolicy>> {
    let text = std::fs::read_to_string(path).map_err(|cause| Error::Io {
        what: "cannot read the policies",
        path: path.to_path_buf(),
        cause,
    })?;
    let file: PoliciesJson =
        serde_json::from_str(&text).map_err(|e| bad(path, format!("not a policies file: {e}")))?;
    if file.format != POLICIES_FORMAT && file.format != POLICIES_FORMAT_NORMALISED {
        return Err(bad(
            path,
            format!(
                "format `{}`, expected `{POLICIES_FORMAT}` or `{POLICIES_FORMAT_NORMALISED}`",
                file.format
            ),
        ));
    }
    file.policies
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let fault = |e: String| bad(path, format!("policy {i} ({}): {e}", p.task));
            let network = network(&p).map_err(fault)?;
            // A built-in task says what its network must take and give (a Gymnasium task's spaces
            // are known only to Gymnasium): a policy of another task is refused, not run.
            if let Ok(spec) = crate::env::TaskSpec::parse(&p.task)
                && spec.kind().is_some()
                && (network.shape().inputs, network.shape().outputs) != (spec.obs_dim(), spec.outputs())
            {
                return Err(fault(format!(
                    "its network takes {} inputs and gives {} outputs, but task `{}` has {} observations and takes {} outputs",
                    network.shape().inputs,
                    network.shape().outputs,
                    p.task,
                    spec.obs_dim(),
                    spec.outputs()
                )));
            }
            let action = ActionRule::parse(&p.action).map_err(|e| fault(e.to_string()))?;
            let action_bounds = match (p.action_low, p.action_high) {
                (Some(low), Some(high))
                    if low.len() == high.len() && low.len() == network.shape().outputs =>
                {
                    Some((low, high))
                }
                (None, None) => None,
                _ => {
                    return Err(fault(
                        "`action_low` and `action_high` must both be given, one per output".into(),
                    ));
                }
            };
            let normaliser = match p.observation_normaliser {
                None => None,
                Some(NormaliserJson { mean, std, clip }) => {
                    let normaliser = InputNormaliser { mean, std, clip };
                    if let Some(problem) = normaliser.fault(network.shape().inputs) {
                        return Err(fault(format!("`observation_normaliser`: {problem}")));
                    }
                    Some(normaliser)
                }
            };
            Ok(StoredPolicy {
                normaliser,
                experiment: p.experiment,
                run: p.run,
                task: p.task,
                env: p.env,
                genome_id: p.genome_id,
                max_steps: p.max_steps,
                network,
                action,
                action_bounds,
            })
        })
        .collect()
}

fn network(p: &PolicyJson) -> std::result::Result<Mlp, String> {
    let activation = Activation::parse(&p.activation).map_err(|e| e.to_string())?;
    let (Some(first), Some(last)) = (p.layers.first(), p.layers.last()) else {
        return Err("no layers".into());
    };
    let inputs = first.weights.first().map_or(0, Vec::len);
    let hidden = p.layers[..p.layers.len() - 1].iter().map(|l| l.bias.len()).collect();
    let shape = NetworkShape { inputs, hidden, outputs: last.bias.len(), activation };
    let mut parameters: Vec<f32> = Vec::new();
    let mut width = inputs;
    for (l, layer) in p.layers.iter().enumerate() {
        if layer.weights.len() != layer.bias.len() || layer.weights.iter().any(|row| row.len() != width) {
            return Err(format!(
                "layer {l} has {} weight rows and {} biases, expected one row of {width} weights per bias",
                layer.weights.len(),
                layer.bias.len()
            ));
        }
        parameters.extend(layer.weights.iter().flatten());
        parameters.extend(&layer.bias);
        width = layer.bias.len();
    }
    if parameters.iter().any(|w| !w.is_finite()) {
        return Err("a weight is not finite".into());
    }
    Mlp::from_parameters(&shape, &parameters).ok_or_else(|| "its layers do not form a network".into())
}
