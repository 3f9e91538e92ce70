//! The whole pipeline: evolve, replay, analyse, each stage skipped where its outputs are
//! already complete, so an interrupted pipeline resumes where it stopped. `--shard I/N` runs a
//! deterministic share of the (experiment, run) pairs: the k-th pair in pipeline order belongs
//! to shard k mod N, so N machines (a Slurm job array, a Kubernetes indexed Job) each run one
//! shard into their own folder, and `mfea-rl analyse` merges the folders.
//!
//! Not here: any stage's work (see `evolve`, `replay`, `analyse`).

use std::path::PathBuf;

use crate::config::Pipeline;
use crate::evolve::{EvolveOptions, RunJob, check_same_run, plan};
use crate::fsutil::{RunLock, occupied, remove_stale_temporaries};
use crate::log::{RunHeader, read_header};
use crate::replay::{OutputsState, ReplaySettings, outputs_state};
use crate::{Error, Result};

/// A share of the runs: this machine runs the pairs whose position is `index` mod `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with `0 <= I < N`.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || Error::InvalidSetting {
            name: "--shard",
            value: text.to_string(),
            rule: "I/N with 0 <= I < N, e.g. 0/4",
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// The jobs of this shard, of all the pipeline's jobs in pipeline order.
    pub fn select(self, jobs: Vec<RunJob>) -> Vec<RunJob> {
        jobs.into_iter()
            .enumerate()
            .filter(|(k, _)| k % self.count == self.index)
            .map(|(_, job)| job)
            .collect()
    }
}

/// What is left to do for a job.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    NeedsEvolve,
    NeedsReplay,
    Done,
}

/// A job's progress from the files in its folder. A log made under other settings than the
/// pipeline's is refused (as `evolve --resume` refuses it); replay outputs count as done only
/// when they are a complete set made from this log with the pipeline's `test_episodes` and the
/// default selection (each task's final best).
pub fn progress(pipeline: &Pipeline, job: &RunJob) -> Result<Progress> {
    if !occupied(&job.log) {
        return Ok(Progress::NeedsEvolve);
    }
    let experiment = &pipeline.experiments[job.experiment];
    let expected = RunHeader::new(&pipeline.name, pipeline.seed, experiment, job.run);
    let found = read_header(&job.log)?;
    check_same_run(&job.log, &found, &expected)?;
    let dir = job.log.parent().expect("a run log lives in a run folder");
    let wanted = ReplaySettings::new(&found, experiment.settings.test_episodes, None, None)?;
    Ok(match outputs_state(dir) {
        OutputsState::Complete(settings) if settings == wanted => Progress::Done,
        _ => Progress::NeedsReplay,
    })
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
