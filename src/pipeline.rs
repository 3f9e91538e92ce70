//! The whole pipeline: evolve, replay, analyse, each stage skipped where its outputs are
//! already complete, so an interrupted pipeline resumes where it stopped. `--shard I/N` runs a
//! deterministic share of the (experiment, run) pairs: the k-th pair in pipeline order belongs
//! to shard k mod N, so N machines (the tasks of a Slurm job array, a Kubernetes Indexed Job,
//! an AWS Batch array job) each run one shard, into one shared output folder or each into its
//! own, writing only their own runs' folders. A shard holds a lock in the output folder while
//! it runs, so the same shard started twice stops at once; the merge ([`unfinished`]) refuses
//! until every run of the pipeline is done.
//!
//! Not here: any stage's work (see `evolve`, `replay`, `analyse`).

use std::path::{Path, PathBuf};

use crate::config::Pipeline;
use crate::evolve::{EvolveOptions, RunJob, check_same_run, plan};
use crate::fsutil::{RunLock, Writer, occupied, remove_stale_temporaries, writer};
use crate::log::{RunHeader, read_header};
use crate::replay::{OutputsState, ReplaySettings, outputs_state};
use crate::run_folder::{partial_log, shard_lock};
use crate::shard::Shard;
use crate::{Error, Result};

/// What is left to do for a job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    NeedsEvolve,
    NeedsReplay,
    Done,
}

/// A job's progress from the files in its folder. A log made under other settings than the
/// pipeline's is refused (as `evolve --resume` refuses it); replay outputs count as done only
/// when they are a complete set made from this log's bytes with the pipeline's `test_episodes` and the
/// default selection (each task's final best). A run of function tasks is done once evolved.
pub fn progress(pipeline: &Pipeline, job: &RunJob) -> Result<Progress> {
    if !occupied(&job.log) {
        return Ok(Progress::NeedsEvolve);
    }
    let experiment = &pipeline.experiments[job.experiment];
    let expected = RunHeader::new(&pipeline.name, pipeline.seed, experiment, job.run);
    let found = read_header(&job.log)?;
    check_same_run(&job.log, &found, &expected)?;
    // A function task's run has no episodes to replay: its log is all there is.
    if experiment.tasks.iter().any(|t| !t.has_episodes()) {
        return Ok(Progress::Done);
    }
    let dir = job.log.parent().expect("a run log lives in a run folder");
    let (log_sha256, _) = crate::log::file_sha256(&job.log)?;
    let wanted = ReplaySettings::new(&found, log_sha256, experiment.settings.test_episodes, None, None)?;
    Ok(match outputs_state(dir) {
        OutputsState::Complete(settings) if settings == wanted => Progress::Done,
        _ => Progress::NeedsReplay,
    })
}

/// The folders of `out` that hold runs of experiments the pipeline no longer has (renamed or
/// removed from its file since): the analysis of the folder takes them too, so the user is told.
pub fn strays(pipeline: &Pipeline, out: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(out) else { return Vec::new() };
    let mut found: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|name| !pipeline.experiments.iter().any(|e| &e.name == name))
        .filter(|name| {
            let runs = std::fs::read_dir(out.join(name)).into_iter().flatten().filter_map(|e| e.ok());
            runs.into_iter().any(|run| run.path().join(crate::run_folder::LOG).is_file())
        })
        .collect();
    found.sort();
    found
}

/// Takes a started run folder's lock for a moment and removes the temporary files dead processes
/// left there (a replay killed while writing, whose old set may still be whole); refuses at once
/// a folder another process is writing.
pub fn tidy(job: &RunJob) -> Result<()> {
    let dir = job.log.parent().expect("a run log lives in a run folder");
    if occupied(dir) {
        let _lock = RunLock::acquire(dir)?;
        remove_stale_temporaries(dir)?;
    }
    Ok(())
}

/// Locks shard `shard` of the pipeline whose output folder is `out` for as long as the lock
/// lives; a second process running the same shard is refused at once, naming the holder. The
/// whole study takes no such lock (`None`): runs of different `--experiment`s may share a folder,
/// and each run folder has its own lock.
pub fn lock_shard(out: &Path, shard: Shard) -> Result<Option<RunLock>> {
    if shard == Shard::ALL {
        return Ok(None);
    }
    let lock =
        RunLock::acquire_named(out, &shard_lock(shard.index, shard.count)).map_err(|error| match error {
            Error::RunInUse { holder, .. } => {
                Error::ShardInUse { out: out.to_path_buf(), shard: shard.to_string(), holder }
            }
            other => other,
        })?;
    Ok(Some(lock))
}

/// The runs among `jobs` that are not done (evolved to the end and replayed as the pipeline
/// says), each named with what is left: what a merge waits for.
pub fn unfinished(pipeline: &Pipeline, jobs: &[RunJob]) -> Vec<String> {
    jobs.iter()
        .filter_map(|job| {
            let name = format!("{} run {}", pipeline.experiments[job.experiment].name, job.run);
            let dir = job.log.parent().expect("a run log lives in a run folder");
            let state = match progress(pipeline, job) {
                Ok(Progress::Done) => return None,
                Ok(Progress::NeedsReplay) => replay_state(pipeline, job),
                Ok(Progress::NeedsEvolve) => match (writer(dir), occupied(&partial_log(&job.log))) {
                    (Writer::Alive(pid), _) => format!("being evolved now by process {pid}"),
                    (_, true) => {
                        format!("interrupted, `{}` waits to be resumed", partial_log(&job.log).display())
                    }
                    (_, false) => "not started".to_string(),
                },
                Err(error) => error.to_string(),
            };
            Some(format!("{name} ({state})"))
        })
        .collect()
}

/// What differs between an evolved run's replay outputs and what the pipeline asks of them.
fn replay_state(pipeline: &Pipeline, job: &RunJob) -> String {
    let dir = job.log.parent().expect("a run log lives in a run folder");
    let test_episodes = pipeline.experiments[job.experiment].settings.test_episodes;
    match outputs_state(dir) {
        OutputsState::Absent => "evolved, not replayed".to_string(),
        OutputsState::Incomplete(state) => format!("evolved; its replay outputs are {state}"),
        OutputsState::Complete(settings) if crate::replay::check_made_from(&job.log, &settings).is_err() => {
            "evolved; replayed from another log (evolved again since)".to_string()
        }
        OutputsState::Complete(settings) if settings.test_episodes != test_episodes => format!(
            "evolved; replayed with {} test episodes where the pipeline asks {test_episodes}",
            settings.test_episodes
        ),
        OutputsState::Complete(_) => {
            "evolved; replayed another selection (--genome or --generation) than each task's final best"
                .to_string()
        }
    }
}

/// The jobs of a shard of a pipeline (of the named experiments and runs, or all where none are
/// named), with every existing log kept (stages skip finished work).
pub fn jobs(
    pipeline: &Pipeline,
    out_dir: PathBuf,
    experiments: &[String],
    runs: &[u32],
    shard: Shard,
) -> Result<(EvolveOptions, Vec<RunJob>)> {
    let options = EvolveOptions {
        out_dir,
        resume: true,
        experiments: experiments.to_vec(),
        runs: runs.to_vec(),
        ..EvolveOptions::default()
    };
    let jobs = shard.select(plan(pipeline, &options)?);
    Ok((options, jobs))
}
