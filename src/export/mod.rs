//! `export`: policies out of mfea-rl, as files other tools load. An ONNX model per policy (the
//! network, its activation and its action rule as standard operators, with the task, genome and
//! log in the model's metadata), or the raw weights as safetensors.
//!
//! A policy comes from a run folder (the policies its replay selected), a `policies.json`, or
//! an evolve log (the final best per task, or one genome). Every exported file is written
//! atomically, and none replaces an existing file unless asked.
//!
//! Not here: running a model (that is the outside runtime's job; the tests check it with ONNX
//! Runtime), and the replay that selects and tests the policies (see `replay`).

mod onnx;
mod safetensors;

pub use onnx::Arithmetic;

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::fsutil::{AtomicFile, Overwrite, create_dir};
use crate::log::read_log;
use crate::policy::{ActionRule, InputNormaliser, Mlp};
use crate::replay::{
    OutputsState, ReplayOptions, StoredPolicy, outputs_state, read_policies, select_policies,
};
use crate::run_folder::{LOG, POLICIES};
use crate::{Error, Result};

/// The file formats a policy can be exported to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// An ONNX model (opset 17): the network and its action rule.
    Onnx,
    /// The layers' weights and biases as safetensors, with the same metadata.
    Safetensors,
}

impl ExportFormat {
    pub fn extension(self) -> &'static str {
        match self {
            ExportFormat::Onnx => "onnx",
            ExportFormat::Safetensors => "safetensors",
        }
    }
}

/// What to export and where.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    pub format: ExportFormat,
    /// From an evolve log or a run folder: this genome (on its skill factor) instead of the
    /// selected policies.
    pub genome: Option<u64>,
    /// Only the policies of these tasks (by name, as the log names them); empty: all.
    pub tasks: Vec<String>,
    /// ONNX only: how each layer's sums are laid out.
    pub arithmetic: Arithmetic,
    pub overwrite: Overwrite,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            format: ExportFormat::Onnx,
            genome: None,
            tasks: Vec::new(),
            arithmetic: Arithmetic::Gemm,
            overwrite: Overwrite::Refuse,
        }
    }
}

/// A policy ready to export: its network, how its outputs become an action, and where it
/// comes from.
#[derive(Debug, Clone)]
pub struct ExportedPolicy {
    pub experiment: String,
    pub run: u32,
    pub task: String,
    pub env: String,
    pub genome_id: u64,
    pub network: Mlp,
    /// What the network's inputs are made from the observation (observation normalisation).
    pub normaliser: Option<InputNormaliser>,
    pub action: ActionRule,
    /// A continuous action's clipping bounds per component.
    pub action_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// The observation's components by name, in input order.
    pub observation: Vec<String>,
    /// The discrete actions by name, in output order; empty for continuous actions.
    pub actions: Vec<String>,
    /// The fingerprint of the evolve log it comes from, when known.
    pub log_fingerprint: Option<String>,
    /// The SHA-256 of that log's bytes, when known: which file, not only which settings.
    pub log_sha256: Option<String>,
}

impl ExportedPolicy {
    /// The metadata every exported file carries, as (key, value) pairs in a fixed order.
    pub fn metadata(&self) -> Vec<(String, String)> {
        let mut pairs = vec![
            ("mfea-rl.format", "mfea-rl/exported-policy/1".to_string()),
            ("mfea-rl.version", env!("CARGO_PKG_VERSION").to_string()),
            ("mfea-rl.experiment", self.experiment.clone()),
            ("mfea-rl.run", self.run.to_string()),
            ("mfea-rl.task", self.task.clone()),
            ("mfea-rl.env", self.env.clone()),
            ("mfea-rl.genome_id", self.genome_id.to_string()),
            ("mfea-rl.activation", self.network.shape().activation.name().to_string()),
            ("mfea-rl.action_rule", self.action.name().to_string()),
            ("mfea-rl.observation", json(&self.observation)),
        ];
        if !self.actions.is_empty() {
            pairs.push(("mfea-rl.actions", json(&self.actions)));
        }
        if let Some((low, high)) = &self.action_bounds {
            pairs.push(("mfea-rl.action_low", json(low)));
            pairs.push(("mfea-rl.action_high", json(high)));
        }
        if let Some(n) = &self.normaliser {
            pairs.push(("mfea-rl.observation_mean", json(&n.mean)));
            pairs.push(("mfea-rl.observation_std", json(&n.std)));
            pairs.push(("mfea-rl.observation_clip", json(&n.clip)));
        }
        if let Some(fingerprint) = &self.log_fingerprint {
            pairs.push(("mfea-rl.log_fingerprint", fingerprint.clone()));
        }
        if let Some(digest) = &self.log_sha256 {
            pairs.push(("mfea-rl.log_sha256", digest.clone()));
        }
        pairs.push((
            "mfea-rl.arithmetic",
            "f32; each unit sums w[o][i] * x[i] for i ascending, a rounding after every multiply and add (no fused multiply-add), then adds b[o]".to_string(),
        ));
        pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
    }

    /// The file name of its export: task and genome, in characters every file system takes.
    pub fn file_name(&self, format: ExportFormat) -> String {
        let mut slug = String::new();
        for c in self.task.chars() {
            let c = if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' };
            if !(c == '_' && slug.ends_with('_')) {
                slug.push(c);
            }
        }
        format!("{}.genome-{}.{}", slug.trim_matches('_'), self.genome_id, format.extension())
    }
}

/// The JSON text of a metadata list.
fn json(value: &impl serde::Serialize) -> String {
    serde_json::to_string(value).expect("lists of names and numbers serialise")
}

/// The policies at `path` (a run folder, a `policies.json` or an evolve log) that `options`
/// ask for.
pub fn policies_at(path: &Path, options: &ExportOptions) -> Result<Vec<ExportedPolicy>> {
    let io = |cause| Error::Io { what: "cannot read", path: path.to_path_buf(), cause };
    let meta = std::fs::metadata(path).map_err(io)?;
    let policies = if meta.is_dir() {
        let policies_file = path.join(POLICIES);
        match (options.genome, outputs_state(path)) {
            (None, OutputsState::Complete(_)) => from_policies_file(&policies_file)?,
            (None, _) if !path.join(LOG).exists() => {
                return Err(Error::NothingToDo {
                    path: path.to_path_buf(),
                    what: "neither a replayed policies.json nor an evolve.mcap in it",
                });
            }
            _ => from_log(&path.join(LOG), options.genome)?,
        }
    } else if path.extension().is_some_and(|e| e == "json") {
        if options.genome.is_some() {
            return Err(Error::InvalidSetting {
                name: "--genome",
                value: format!("{} with {}", options.genome.unwrap_or_default(), path.display()),
                rule: "a genome of an evolve log or a run folder (a policies.json holds its own)",
            });
        }
        from_policies_file(path)?
    } else {
        from_log(path, options.genome)?
    };
    let known = || policies.iter().map(|p| p.task.clone()).collect::<Vec<_>>().join(", ");
    if let Some(missing) = options.tasks.iter().find(|t| !policies.iter().any(|p| &p.task == *t)) {
        return Err(Error::NoSuchPolicy { path: path.to_path_buf(), task: missing.clone(), known: known() });
    }
    Ok(policies.into_iter().filter(|p| options.tasks.is_empty() || options.tasks.contains(&p.task)).collect())
}

/// A `policies.json`'s policies; the log's fingerprint from the replay manifest beside it.
fn from_policies_file(path: &Path) -> Result<Vec<ExportedPolicy>> {
    let dir = crate::run_folder::folder_of(path);
    if dir.join(POLICIES) == path {
        crate::replay::check_current(dir)?;
    }
    let (fingerprint, digest) = match outputs_state(dir) {
        OutputsState::Complete(settings) if dir.join(POLICIES) == path => {
            (Some(settings.log_fingerprint), Some(settings.log_sha256))
        }
        _ => (None, None),
    };
    read_policies(path)?
        .into_iter()
        .map(|p: StoredPolicy| {
            let spec = crate::env::TaskSpec::parse(&p.task).ok();
            let bounds = match (&p.action_bounds, p.action, &spec) {
                (Some(bounds), _, _) => Some(bounds.clone()),
                (None, ActionRule::Identity, Some(spec)) => spec.action_bounds(),
                _ => None,
            };
            if p.action == ActionRule::Identity && bounds.is_none() {
                return Err(Error::Corrupt {
                    path: path.to_path_buf(),
                    message: format!(
                        "policy of {} has continuous actions but no `action_low` and `action_high` (replay it again to add them)",
                        p.task
                    ),
                });
            }
            let width = p.network.shape().inputs;
            let observation = spec
                .as_ref()
                .map(|s| s.observation_names())
                .filter(|names| names.len() == width)
                .unwrap_or_else(|| (0..width).map(|i| format!("obs_{i}")).collect());
            let actions = match p.action {
                ActionRule::Argmax => spec
                    .as_ref()
                    .map(|s| s.action_names())
                    .filter(|names| names.len() == p.network.shape().outputs)
                    .unwrap_or_else(|| (0..p.network.shape().outputs).map(|a| a.to_string()).collect()),
                ActionRule::Identity => Vec::new(),
            };
            Ok(ExportedPolicy {
                experiment: p.experiment,
                run: p.run,
                task: p.task,
                env: p.env,
                genome_id: p.genome_id,
                network: p.network,
                normaliser: p.normaliser,
                action: p.action,
                action_bounds: bounds,
                observation,
                actions,
                log_fingerprint: fingerprint.clone(),
                log_sha256: digest.clone(),
            })
        })
        .collect()
}

/// An evolve log's final best per task, or its genome `genome`.
fn from_log(path: &Path, genome: Option<u64>) -> Result<Vec<ExportedPolicy>> {
    if let Some(task) = crate::log::read_header(path)?.tasks.iter().find(|t| !t.has_episodes()) {
        return Err(Error::FunctionTask {
            task: task.name(),
            message: format!(
                "`{}` holds decision variables, not a policy: there is no network to export (the genes are in the log)",
                path.display()
            ),
        });
    }
    let log = read_log(path)?;
    let evaluator = log.header.experiment().evaluator()?;
    let selected = select_policies(&log, &evaluator, &ReplayOptions { genome, ..ReplayOptions::default() })?;
    let fingerprint = log.header.to_proto()?.fingerprint;
    let (digest, _) = crate::log::file_sha256(path)?;
    Ok(selected
        .into_iter()
        .map(|policy| {
            let task = &log.header.tasks[policy.task];
            ExportedPolicy {
                experiment: log.header.experiment.clone(),
                run: log.header.run_index,
                task: task.name(),
                env: task.family().to_string(),
                genome_id: policy.genome_id,
                network: policy.network,
                normaliser: policy.normaliser,
                action: ActionRule::for_task(task),
                action_bounds: task.action_bounds(),
                observation: task.observation_names(),
                actions: task.action_names(),
                log_fingerprint: Some(fingerprint.clone()),
                log_sha256: Some(digest.clone()),
            }
        })
        .collect())
}

/// The bytes of `policy` in the format of `options`.
pub fn encode(policy: &ExportedPolicy, options: &ExportOptions) -> Result<Vec<u8>> {
    if let Some(l) = policy.network.non_finite_layer() {
        return Err(Error::InvalidSetting {
            name: "policy",
            value: format!("{} genome {} (layer {l} has a non-finite weight)", policy.task, policy.genome_id),
            rule: "finite weights",
        });
    }
    Ok(match options.format {
        ExportFormat::Onnx => onnx::model(policy, options.arithmetic),
        ExportFormat::Safetensors => safetensors::tensors(policy)?,
    })
}

/// Writes every policy into `dir` as `options` say; returns the files written. Nothing is
/// written when any of them exists and `options` refuse to overwrite.
pub fn write_all(policies: &[ExportedPolicy], dir: &Path, options: &ExportOptions) -> Result<Vec<PathBuf>> {
    let overwrite = options.overwrite;
    let targets: Vec<PathBuf> = policies.iter().map(|p| dir.join(p.file_name(options.format))).collect();
    if overwrite == Overwrite::Refuse
        && let Some(existing) = targets.iter().find(|t| crate::fsutil::occupied(t))
    {
        return Err(Error::WouldOverwrite { path: existing.clone() });
    }
    create_dir(dir)?;
    for (policy, target) in policies.iter().zip(&targets) {
        let bytes = encode(policy, options)?;
        let mut file = AtomicFile::create(target, overwrite)?;
        file.write_all(&bytes).map_err(|cause| Error::Io {
            what: "cannot write",
            path: target.clone(),
            cause,
        })?;
        file.commit()?;
    }
    Ok(targets)
}
