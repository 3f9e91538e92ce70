//! The evolve stage: every selected (experiment, run) of a pipeline, each into
//! `<out>/<experiment>/run-<N>/evolve.mcap`. A run writes `evolve.mcap.partial` and renames it
//! when complete, so a file under the final name is always a finished log.
//!
//! Not here: command-line parsing and progress display (the `evolve` subcommand).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::config::Pipeline;
use crate::fsutil::Overwrite;
use crate::log::{Recorder, RecorderOptions, RunHeader};
use crate::mfea::{Mfea, Observer, Observers, RunState};
use crate::{Error, Result};

/// The log's file name inside a run folder.
pub const LOG_NAME: &str = "evolve.mcap";

/// What to run and how.
#[derive(Debug, Clone, Default)]
pub struct EvolveOptions {
    pub out_dir: PathBuf,
    /// Experiment names to run; empty for all.
    pub experiments: Vec<String>,
    /// Run indices to run; empty for all.
    pub runs: Vec<u32>,
    pub overwrite: Overwrite,
    pub recorder: RecorderOptions,
}

/// One (experiment, run) to evolve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunJob {
    pub experiment: usize,
    pub run: u32,
    pub log: PathBuf,
}

/// The folder of one run.
pub fn run_dir(out_dir: &Path, experiment: &str, run: u32) -> PathBuf {
    out_dir.join(experiment).join(format!("run-{run}"))
}

/// The jobs the options select, in pipeline order; refuses unknown names and existing logs
/// (unless overwriting) before anything runs.
pub fn plan(pipeline: &Pipeline, options: &EvolveOptions) -> Result<Vec<RunJob>> {
    for name in &options.experiments {
        if !pipeline.experiments.iter().any(|e| &e.name == name) {
            let known: Vec<&str> = pipeline.experiments.iter().map(|e| e.name.as_str()).collect();
            return Err(Error::UnknownExperiment { name: name.clone(), known: known.join(", ") });
        }
    }
    let mut jobs = Vec::new();
    for (index, experiment) in pipeline.experiments.iter().enumerate() {
        if !options.experiments.is_empty() && !options.experiments.contains(&experiment.name) {
            continue;
        }
        for run in 0..experiment.settings.runs {
            if options.runs.is_empty() || options.runs.contains(&run) {
                jobs.push(RunJob {
                    experiment: index,
                    run,
                    log: run_dir(&options.out_dir, &experiment.name, run).join(LOG_NAME),
                });
            }
        }
    }
    if let Some(&missing) = options.runs.iter().find(|&&r| !jobs.iter().any(|j| j.run == r)) {
        return Err(Error::InvalidSetting {
            name: "--run",
            value: missing.to_string(),
            rule: "a run index below the selected experiments' `runs`",
        });
    }
    if options.overwrite == Overwrite::Refuse
        && let Some(existing) = jobs.iter().find(|j| j.log.exists())
    {
        return Err(Error::WouldOverwrite { path: existing.log.clone() });
    }
    Ok(jobs)
}

/// What one finished run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub log: PathBuf,
    pub state: RunState,
    pub seconds: f64,
}

/// Evolves one job into its log, with `extra` watching too (progress display, tests).
pub fn evolve_run(
    pipeline: &Pipeline,
    job: &RunJob,
    options: &EvolveOptions,
    extra: &mut dyn Observer,
) -> Result<RunSummary> {
    let started = Instant::now();
    let experiment = &pipeline.experiments[job.experiment];
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, job.run);
    let evaluator = experiment.evaluator()?;
    let mfea = Mfea::new(experiment.settings.mfea.clone(), &evaluator, header.run_seed)?;
    let dir = job.log.parent().expect("a run log lives in a run folder");
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        what: "cannot create the folder",
        path: dir.into(),
        cause: source,
    })?;
    let partial = job.log.with_extension("mcap.partial");
    let mut recorder = Recorder::create(&partial, &header, &pipeline.source, &options.recorder)?;
    let state = mfea.run(&mut Observers(vec![&mut recorder, extra]))?;
    recorder.finish()?;
    std::fs::rename(&partial, &job.log).map_err(|source| Error::Io {
        what: "cannot move the finished log to",
        path: job.log.clone(),
        cause: source,
    })?;
    Ok(RunSummary { log: job.log.clone(), state, seconds: started.elapsed().as_secs_f64() })
}
