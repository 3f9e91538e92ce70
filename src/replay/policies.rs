//! `policies.json`: the decoded networks, so anyone can run a policy without our code.
//!
//! `{"format": "mfea-rl/policies/1", "policies": [{"experiment", "run", "task", "env", "params",
//! "max_steps", "genome_id", "activation", "action", "layers": [{"weights": [[...]], "bias":
//! [...]}]}]}`: `weights` is outputs x inputs (row i feeds unit i: y = W x + b), hidden layers
//! apply `activation`, the last layer is linear; `action` is `argmax` (ties to the lowest index)
//! or `identity` (the outputs are the action, clipped to `action_low`..`action_high`). Weights
//! are f32, printed shortest round-trip. A policy that normalises its observations has
//! `"observation_normaliser": {"mean", "std", "clip"}`: the network reads
//! `clamp((obs - mean) / std, -clip, clip)` (f32); a file with such a policy is format 2, so that
//! a reader of format 1 refuses it rather than feed raw observations to its networks.

use std::io::Write;

use serde::Serialize;

use super::PolicyTest;
use crate::fsutil::AtomicFile;
use crate::log::RunLog;
use crate::policy::ActionRule;
use crate::{Error, Result};

pub const POLICIES_FORMAT: &str = "mfea-rl/policies/1";

/// The format of a file with a policy that normalises its observations.
pub const POLICIES_FORMAT_NORMALISED: &str = "mfea-rl/policies/2";

#[derive(Serialize)]
struct PoliciesFile<'a> {
    format: &'static str,
    policies: Vec<PolicyJson<'a>>,
}

#[derive(Serialize)]
struct PolicyJson<'a> {
    experiment: &'a str,
    run: u32,
    task: String,
    env: &'static str,
    /// A built-in environment's parameters, or a Gymnasium task's keyword arguments.
    params: serde_json::Map<String, serde_json::Value>,
    /// The id to `gymnasium.make` (Gymnasium tasks only).
    #[serde(skip_serializing_if = "Option::is_none")]
    gymnasium_id: Option<&'a str>,
    max_steps: u32,
    genome_id: u64,
    activation: &'static str,
    action: &'static str,
    /// A continuous action's clipping bounds, per component.
    #[serde(skip_serializing_if = "Option::is_none")]
    action_low: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    action_high: Option<Vec<f64>>,
    /// The mean training return recorded in the log, and the replayed test return; null where
    /// a non-finite value of the environment left none.
    training_fitness: Option<f64>,
    test_mean_return: Option<f64>,
    test_episodes: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    observation_normaliser: Option<NormaliserJson<'a>>,
    layers: Vec<LayerJson>,
}

#[derive(Serialize)]
struct NormaliserJson<'a> {
    mean: &'a [f32],
    std: &'a [f32],
    clip: f32,
}

#[derive(Serialize)]
struct LayerJson {
    weights: Vec<Vec<f32>>,
    bias: Vec<f32>,
}

/// Writes the tested policies into `file` (still to commit).
pub fn write_policies(mut file: AtomicFile, log: &RunLog, tests: &[PolicyTest]) -> Result<AtomicFile> {
    let header = &log.header;
    let policies = tests
        .iter()
        .map(|test| -> Result<PolicyJson> {
            let task = &header.tasks[test.policy.task];
            let mlp = &test.policy.network;
            // JSON has no infinity or NaN (serde would write null): refuse rather than mislead.
            if let Some(l) = mlp.non_finite_layer() {
                return Err(Error::Corrupt {
                    path: log.path.clone(),
                    message: format!(
                        "genome {} has a non-finite weight in layer {l} ({})",
                        test.policy.genome_id,
                        match header.settings.gradient() {
                            Some(_) => "its training diverged".to_string(),
                            None => format!("weight_range {:?}", header.settings.weight_range),
                        }
                    ),
                });
            }
            let layers = (0..mlp.layer_count())
                .map(|l| {
                    let inputs = mlp.weights(l).len() / mlp.bias(l).len();
                    LayerJson {
                        weights: mlp.weights(l).chunks(inputs).map(<[f32]>::to_vec).collect(),
                        bias: mlp.bias(l).to_vec(),
                    }
                })
                .collect();
            Ok(PolicyJson {
                experiment: &header.experiment,
                run: header.run_index,
                task: task.name(),
                env: task.family(),
                params: match task.gym() {
                    None => task
                        .params()
                        .into_iter()
                        .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
                        .collect(),
                    Some(gym) => gym.kwargs.iter().map(|(k, v)| (k.clone(), v.to_json())).collect(),
                },
                gymnasium_id: task.gym().map(|gym| gym.id.as_str()),
                max_steps: task.episode_limit(header.settings.max_steps),
                genome_id: test.policy.genome_id,
                activation: header.settings.activation.name(),
                action: ActionRule::for_task(task).name(),
                action_low: task.action_bounds().map(|(low, _)| low),
                action_high: task.action_bounds().map(|(_, high)| high),
                training_fitness: Some(test.policy.training_fitness).filter(|f| f.is_finite()),
                test_mean_return: Some(test.mean_return()).filter(|f| f.is_finite()),
                test_episodes: test.episodes.len(),
                observation_normaliser: test.policy.normaliser.as_ref().map(|n| NormaliserJson {
                    mean: &n.mean,
                    std: &n.std,
                    clip: n.clip,
                }),
                layers,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let format = match tests.iter().any(|t| t.policy.normaliser.is_some()) {
        true => POLICIES_FORMAT_NORMALISED,
        false => POLICIES_FORMAT,
    };
    let text = serde_json::to_string_pretty(&PoliciesFile { format, policies })
        .expect("policies hold finite numbers");
    let path = file.target().to_path_buf();
    file.write_all(text.as_bytes()).map_err(|cause| Error::Io { what: "cannot write", path, cause })?;
    Ok(file)
}
