//! The replay stage: reads an evolve log, picks policies (by default the best genome per task of
//! the final population, the ones the paper tests), verifies that recorded fitness episodes
//! re-run to exactly the logged returns and lengths, tests each policy on fresh episodes, and
//! writes `trajectories.parquet`, `episodes.parquet` and `policies.json` next to the log.
//!
//! Test episode `e` of genome `g` on task `t` starts from `derive_seed(run_seed, TestEpisode,
//! [g, t, e])`, disjoint from every training seed (which use the TrainingEpisode purpose).
//! Episodes run in parallel, a chunk at a time, and are gathered in order, so outputs are
//! identical for any thread count; each chunk's steps go to the tables and are dropped, so
//! memory does not grow with the number of test episodes.
//!
//! The three outputs and `replay.json` are one set (see `manifest`): written together under the
//! run folder's lock, published only when all are complete, and recognised as incomplete or
//! stale when they are not. Not here: the Parquet and JSON encodings (see `tables` and
//! `policies`).

pub(crate) mod columns;
mod manifest;
mod policies;
mod read;
mod tables;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

pub use manifest::{OutputsState, ReplaySettings, check_current, check_made_from, outputs_state};
pub use policies::{POLICIES_FORMAT, POLICIES_FORMAT_NORMALISED, write_policies};
pub use read::{EpisodeChoice, StoredEpisode, StoredPolicy, read_episode, read_policies};
pub use tables::{EpisodeKey, StepRow, TableOptions, write_episodes};
pub(crate) use tables::{TableFile, dictionary};

use crate::env::Action;
use crate::env::EpisodeResult;
use crate::eval::{Evaluation, Evaluator, episode_seed};
use crate::fsutil::{Overwrite, RunLock, remove_if_present, remove_stale_temporaries};
use crate::log::{RunLog, read_log};
use crate::policy::{InputNormaliser, Mlp};
use crate::rng::Purpose;
use crate::run_folder::{EPISODES, LOG, MANIFEST, POLICIES, TRAJECTORIES};
use crate::{Error, Result};

/// Which policies to replay and how.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Test episodes per policy; `None`: the run's `test_episodes` (the paper: 250).
    pub episodes: Option<u32>,
    /// Replay this genome (on its skill factor) instead of the best per task.
    pub genome: Option<u64>,
    /// Take the best per task of this generation's population instead of the final one.
    pub generation: Option<u32>,
    /// Verify every recorded evaluation, not only the selected policies' own.
    pub verify_all: bool,
    pub overwrite: Overwrite,
    pub tables: TableOptions,
}

/// A policy chosen for replay.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectedPolicy {
    pub task: usize,
    pub genome_id: u64,
    pub generation: u32,
    /// Its network on `task` (decoded from its genes, or its learned weights).
    pub network: Mlp,
    /// What it reads its observations through, as its evaluation did (runs with observation
    /// normalisation).
    pub normaliser: Option<InputNormaliser>,
    /// Its recorded training fitness on `task`.
    pub training_fitness: f64,
}

/// One tested policy's episodes, in episode order.
#[derive(Debug, Clone)]
pub struct PolicyTest {
    pub policy: SelectedPolicy,
    pub episodes: Vec<EpisodeResult>,
}

impl PolicyTest {
    /// The first test episode a non-finite value of the environment ended, and how many did.
    pub fn non_finite(&self) -> Option<(&EpisodeResult, usize)> {
        let mut cut = self.episodes.iter().filter(|e| e.non_finite.is_some());
        let first = cut.next()?;
        Some((first, 1 + cut.count()))
    }

    /// NaN where an episode was cut (see [`PolicyTest::non_finite`]).
    pub fn mean_return(&self) -> f64 {
        if self.non_finite().is_some() {
            return f64::NAN;
        }
        self.episodes.iter().map(|e| e.ret).sum::<f64>() / self.episodes.len() as f64
    }

    pub fn std_return(&self) -> f64 {
        let mean = self.mean_return();
        (self.episodes.iter().map(|e| (e.ret - mean).powi(2)).sum::<f64>() / self.episodes.len() as f64)
            .sqrt()
    }
}

/// What a replay of one log did.
#[derive(Debug, Clone)]
pub struct ReplaySummary {
    pub log: PathBuf,
    pub task_names: Vec<String>,
    pub tests: Vec<PolicyTest>,
    pub verified_episodes: u64,
    pub trajectory_rows: u64,
    /// Seconds spent testing the policies and writing the tables (they stream together).
    pub write_seconds: f64,
    /// The folder held a complete set made from another log (one evolved again since), which
    /// this replay replaced.
    pub replaced_stale: bool,
    /// The run's learner diverged (its policies are the last finite ones): where and how.
    pub diverged: Option<String>,
}

/// How deep below the folder given a search for logs looks (a study is three levels deep).
const SEARCH_DEPTH: usize = 16;

/// Every `evolve.mcap` at `path` (a log, or a folder searched recursively), sorted. The search
/// never follows a symbolic link to a folder (so a link loop cannot make it run for ever, and
/// no log is found twice) and stops 16 levels down; `path` itself may be a link.
pub fn find_logs(path: &Path) -> Result<Vec<PathBuf>> {
    let io = |source| Error::Io { what: "cannot read", path: path.to_path_buf(), cause: source };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut found = Vec::new();
    let mut pending = vec![(path.to_path_buf(), 0)];
    while let Some((dir, depth)) = pending.pop() {
        for entry in std::fs::read_dir(&dir).map_err(|source| Error::Io {
            what: "cannot list",
            path: dir.clone(),
            cause: source,
        })? {
            let entry = entry.map_err(|source| Error::Io {
                what: "cannot list",
                path: dir.clone(),
                cause: source,
            })?;
            let p = entry.path();
            // The entry's own type: a link to a folder is not a folder here.
            let kind = entry.file_type().map_err(|source| Error::Io {
                what: "cannot list",
                path: dir.clone(),
                cause: source,
            })?;
            if kind.is_dir() {
                if depth < SEARCH_DEPTH {
                    pending.push((p, depth + 1));
                }
            } else if p.file_name().is_some_and(|n| n == LOG) {
                found.push(p);
            }
        }
    }
    found.sort();
    if found.is_empty() {
        return Err(Error::NothingToDo { path: path.to_path_buf(), what: "no evolve.mcap below it" });
    }
    Ok(found)
}

/// The policies `options` select from a log.
pub fn select_policies(
    log: &RunLog,
    evaluator: &Evaluator,
    options: &ReplayOptions,
) -> Result<Vec<SelectedPolicy>> {
    let corrupt = |message: String| Error::Corrupt { path: log.path.clone(), message };
    let evaluation_of = |genome: u64, task: usize| {
        log.evaluations
            .iter()
            .find(|(_, e)| e.genome_id == genome && e.task == task)
            .map(|(g, e)| (*g, e.mean))
    };
    let policy = |task: usize, genome_id: u64| -> Result<SelectedPolicy> {
        let genome =
            log.genome(genome_id).ok_or_else(|| corrupt(format!("genome {genome_id} is not in the log")))?;
        let (evaluated_in, training_fitness) = evaluation_of(genome_id, task)
            .ok_or_else(|| corrupt(format!("genome {genome_id} has no evaluation on task {task}")))?;
        let normaliser = log.normaliser(evaluated_in, task)?;
        let network = evaluator.network(genome.parameters(), task).ok_or_else(|| {
            corrupt(format!("genome {genome_id}'s weights do not fit the network of task {task}"))
        })?;
        Ok(SelectedPolicy {
            task,
            genome_id,
            generation: genome.generation,
            network,
            normaliser,
            training_fitness,
        })
    };
    if let Some(id) = options.genome {
        let genome = log.genome(id).ok_or(Error::InvalidSetting {
            name: "--genome",
            value: id.to_string(),
            rule: "a genome id recorded in the log",
        })?;
        return Ok(vec![policy(genome.skill_factor, id)?]);
    }
    let generation = match options.generation {
        Some(g) => log.generations.iter().find(|r| r.generation == g).ok_or(Error::InvalidSetting {
            name: "--generation",
            value: g.to_string(),
            rule: "a generation recorded in the log",
        })?,
        None if log.is_complete() => log
            .generations
            .last()
            .ok_or_else(|| corrupt("it is marked finished but has no generation".into()))?,
        None => {
            return Err(corrupt(
                "the run did not finish (no /finished message); pass --generation to replay a completed generation".into(),
            ));
        }
    };
    generation.best.iter().enumerate().map(|(task, best)| policy(task, best.genome_id)).collect()
}

/// Re-runs every recorded episode of `evaluations` (each with its generation) on the scalar
/// path and checks its return and length against the log, exactly. Returns how many episodes
/// were checked.
pub fn verify(log: &RunLog, evaluator: &Evaluator, evaluations: &[(u32, &Evaluation)]) -> Result<u64> {
    let checks: Vec<(usize, usize)> = evaluations
        .iter()
        .enumerate()
        .flat_map(|(i, (_, e))| (0..e.episodes.len()).map(move |k| (i, k)))
        .collect();
    let corrupt = |message: String| Error::Corrupt { path: log.path.clone(), message };
    let policies: Vec<(Mlp, Option<InputNormaliser>)> = evaluations
        .iter()
        .map(|&(generation, e)| {
            let genome = log
                .genome(e.genome_id)
                .ok_or_else(|| corrupt(format!("genome {} is evaluated but not recorded", e.genome_id)))?;
            let network = evaluator.network(genome.parameters(), e.task).ok_or_else(|| {
                corrupt(format!("genome {}'s weights do not fit the network of task {}", e.genome_id, e.task))
            })?;
            Ok((network, log.normaliser(generation, e.task)?))
        })
        .collect::<Result<_>>()?;
    let failure = checks.par_iter().find_map_first(|&(i, k)| {
        let e = evaluations[i].1;
        let logged = &e.episodes[k];
        let (network, normaliser) = &policies[i];
        let replayed =
            match evaluator.run_episode(network, normaliser.as_ref(), e.task, logged.seed, &mut |_| {}) {
                Ok(replayed) => replayed,
                Err(error) => return Some(error),
            };
        (replayed.ret.to_bits() != logged.ret.to_bits() || replayed.length != logged.length).then(|| {
            Error::Mismatch {
                path: log.path.clone(),
                genome: e.genome_id,
                task: log.header.tasks[e.task].name(),
                episode: k as u32,
                logged: format!("return {:?} in {} steps", logged.ret, logged.length),
                replayed: format!("return {:?} in {} steps", replayed.ret, replayed.length),
            }
        })
    });
    match failure {
        Some(error) => Err(error),
        None => Ok(checks.len() as u64),
    }
}

/// Where tested episodes go, in order: the policy, the episode and its steps.
pub(crate) type EpisodeSink<'a> = dyn FnMut(&SelectedPolicy, &EpisodeResult, Vec<StepRow>) -> Result<()> + 'a;

/// Test episodes computed at once (in parallel) before their steps are handed on.
const TEST_CHUNK: usize = 256;

/// Tests each policy on `episodes` fresh episodes, recording every step. `sink` gets each
/// episode with its steps, in order (policy by policy, episode by episode), one parallel chunk
/// at a time; the results are returned without the steps.
pub fn test_policies(
    log: &RunLog,
    evaluator: &Evaluator,
    policies: &[SelectedPolicy],
    episodes: u32,
    sink: &mut EpisodeSink,
) -> Result<Vec<PolicyTest>> {
    let run_seed = log.header.run_seed;
    let per_policy = episodes as usize;
    let mut tests: Vec<PolicyTest> =
        policies.iter().map(|p| PolicyTest { policy: p.clone(), episodes: Vec::new() }).collect();
    let total = policies.len() * per_policy;
    for start in (0..total).step_by(TEST_CHUNK) {
        let chunk = start..(start + TEST_CHUNK).min(total);
        let results: Vec<(EpisodeResult, Vec<StepRow>)> = chunk
            .clone()
            .into_par_iter()
            .map(|unit| {
                let (policy, e) = (&policies[unit / per_policy], (unit % per_policy) as u32);
                let seed = episode_seed(run_seed, Purpose::TestEpisode, policy.genome_id, policy.task, e);
                let mut steps = Vec::new();
                let normaliser = policy.normaliser.as_ref();
                let result =
                    evaluator.run_episode(&policy.network, normaliser, policy.task, seed, &mut |view| {
                        let (discrete, continuous) = match view.action {
                            Action::Discrete(a) => (Some(a as i32), None),
                            Action::Continuous(u) => (None, Some(u)),
                        };
                        steps.push(StepRow {
                            step: view.step,
                            obs: view.obs.to_vec(),
                            state: view.state.to_vec(),
                            action_discrete: discrete,
                            action_continuous: continuous,
                            action_components: view.components.get(1..).unwrap_or(&[]).to_vec(),
                            reward: view.reward,
                            terminated: view.terminated,
                            truncated: view.truncated,
                        });
                    });
                let mut result = result?;
                result.index = e;
                Ok((result, steps))
            })
            .collect::<Result<_>>()?;
        for (unit, (result, steps)) in chunk.zip(results) {
            let test = &mut tests[unit / per_policy];
            sink(&test.policy, &result, steps)?;
            test.episodes.push(result);
        }
    }
    Ok(tests)
}

/// About how many bytes a replay holds: the log read whole (its genes do not compress, so about
/// its file size, twice for decoding) and every test episode's result; the steps are streamed.
fn replay_bytes(log_path: &Path, policies: usize, episodes: u32) -> u64 {
    let log_bytes = std::fs::metadata(log_path).map_or(0, |m| m.len());
    let results = policies as u64 * episodes as u64 * std::mem::size_of::<EpisodeResult>() as u64;
    2 * log_bytes + results
}

/// Replays one log and writes its outputs beside it.
pub fn replay_log(path: &Path, options: &ReplayOptions) -> Result<ReplaySummary> {
    let dir = crate::run_folder::folder_of(path);
    // Held until this function returns: no other process writes this run's files meanwhile.
    let _lock = RunLock::acquire(dir)?;
    remove_stale_temporaries(dir)?;
    // What the input is comes first: a policies file is not refused for the outputs beside it.
    let header = crate::log::read_header(path)?;
    let (log_sha256, _) = crate::log::file_sha256(path)?;
    let outputs = [TRAJECTORIES, EPISODES, POLICIES].map(|name| dir.join(name));
    let mut overwrite = options.overwrite;
    let mut replaced_stale = false;
    if options.overwrite == Overwrite::Refuse {
        match outputs_state(dir) {
            OutputsState::Absent => {}
            // Outputs of a log that is no longer there are not the user's to keep: made again.
            OutputsState::Complete(settings) if settings.log_sha256 != log_sha256 => {
                (overwrite, replaced_stale) = (Overwrite::Replace, true);
            }
            OutputsState::Complete(_) => {
                return Err(Error::WouldOverwrite { path: outputs[0].clone() });
            }
            OutputsState::Incomplete(state) => {
                return Err(Error::ReplayOutputs { path: dir.to_path_buf(), state });
            }
        }
    }
    if options.episodes == Some(0) {
        return Err(Error::InvalidSetting { name: "--episodes", value: "0".into(), rule: "at least 1" });
    }
    if let Some(task) = header.tasks.iter().find(|t| !t.has_episodes()) {
        return Err(Error::NothingToReplay { path: path.to_path_buf(), task: task.name() });
    }
    let log = read_log(path)?;
    let experiment = log.header.experiment();
    let evaluator = experiment.evaluator()?;
    let policies = select_policies(&log, &evaluator, options)?;
    let episodes = options.episodes.unwrap_or(log.header.settings.test_episodes);
    crate::footprint::check(
        &format!("replaying {} policies on {episodes} test episodes each", policies.len()),
        replay_bytes(path, policies.len(), episodes),
        crate::footprint::limit(),
        "lower --episodes (or the pipeline's `test_episodes`)",
    )?;
    let to_verify: Vec<(u32, &Evaluation)> = log
        .evaluations
        .iter()
        .map(|(g, e)| (*g, e))
        .filter(|(_, e)| {
            options.verify_all || policies.iter().any(|p| p.genome_id == e.genome_id && p.task == e.task)
        })
        .collect();
    let verified_episodes = verify(&log, &evaluator, &to_verify)?;
    let settings =
        ReplaySettings::new(&log.header, log_sha256, episodes, options.genome, options.generation)?;
    let started = std::time::Instant::now();
    let [trajectories, episodes_path, policies_path] = &outputs;
    let mut tables =
        tables::ReplayTables::create(&log, trajectories, episodes_path, overwrite, &options.tables)?;
    let tests = test_policies(&log, &evaluator, &policies, episodes, &mut |policy, episode, steps| {
        tables.push(policy, episode, &steps)
    })?;
    let trajectory_rows = tables.rows;
    let (trajectories, episodes_file) = tables.close()?;
    let policies_file =
        write_policies(crate::fsutil::AtomicFile::create(policies_path, overwrite)?, &log, &tests)?;
    // Everything is written: publish. From the first rename until the manifest is written the
    // folder holds a mix of two sets, which without a manifest reads as incomplete.
    remove_if_present(&dir.join(MANIFEST))?;
    trajectories.commit()?;
    episodes_file.commit()?;
    policies_file.commit()?;
    manifest::write_manifest(dir, &settings)?;
    Ok(ReplaySummary {
        log: path.to_path_buf(),
        task_names: log.header.task_names(),
        tests,
        verified_episodes,
        trajectory_rows,
        write_seconds: started.elapsed().as_secs_f64(),
        replaced_stale,
        diverged: log.divergence().map(|d| {
            let task = log.header.task_names().get(d.task).cloned().unwrap_or_default();
            format!("the learner of {task} {d}")
        }),
    })
}
