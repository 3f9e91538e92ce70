//! The whole pipeline: evolve, replay, analyse, each stage skipped where its outputs are
//! already complete, so an interrupted pipeline resumes where it stopped. `--shard I/N` runs a
//! deterministic share of the (experiment, run) pairs: the k-th pair in pipeline order belongs
//! to shard k mod N, so N machines (the tasks of a Slurm job array, a Kubernetes Indexed Job,
//! an AWS Batch array job) each run one shard, into one shared output folder or each into its
//! own, writing only their own runs' folders. A shard holds a lock in the output folder while
//! it runs, so the same shard started twice stops at once; the merge ([`unfinished`]) refuses
//! until every run of the pipeline is done.
//!
//! [`run`] is the pipeline as `mfea-rl pipeline` runs it (the command line, the Python package
//! and `examples/run_pipeline.rs` all call it): the stage order, two runs side by side, Ctrl-C
//! leaving each run in progress resumable, and the analysis once every run is done. What it
//! says as it goes goes to a [`Reporter`]; it prints nothing itself.
//!
//! Not here: any stage's work (see `evolve`, `replay`, `analyse`), or how progress is shown.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::analyse::{AnalyseOptions, Analysis, analyse, check_output_folder};
use crate::config::Pipeline;
use crate::engine::{NoObserver, Observer};
use crate::evolve::{EvolveOptions, RunJob, check_same_run, evolve_run, plan};
use crate::fsutil::{Overwrite, RunLock, Writer, occupied, remove_stale_temporaries, writer};
use crate::log::{RunHeader, read_header};
use crate::replay::{OutputsState, ReplayOptions, ReplaySettings, outputs_state, replay_log};
use crate::run_folder::{analysis_dir, partial_log, shard_lock};
use crate::shard::{Placement, Shard};
use crate::{Error, Result};

/// Runs evolved (and replayed) at the same time: one run's serial stretches (its operators, the
/// end of each generation) leave the cores to the other's evaluations.
const CONCURRENT_RUNS: usize = 2;

/// How [`run`] goes about a pipeline: the flags of `mfea-rl pipeline`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The output folder.
    pub out: PathBuf,
    /// Only these experiments (all where empty).
    pub experiments: Vec<String>,
    /// Only these run indices (all where empty).
    pub runs: Vec<u32>,
    /// This process's shard of the study (and where it runs, for the provenance file).
    pub placement: Placement,
    /// Evolve again the runs whose logs were made under other settings (replacing them), and
    /// analyse into an analysis folder holding other files.
    pub force: bool,
    /// Write genes compactly (see `RecorderOptions::compact_genes`).
    pub compact_genes: bool,
    /// Mirror every run's scalars into TensorBoard event files below this folder.
    pub tensorboard: Option<PathBuf>,
}

impl RunOptions {
    /// The whole study into `out`, every experiment and run, on this machine.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        Self {
            out: out.into(),
            experiments: Vec::new(),
            runs: Vec::new(),
            placement: Placement::given(Shard::ALL),
            force: false,
            compact_genes: false,
            tensorboard: None,
        }
    }
}

/// One run as [`run`] plans it, before any starts.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    pub experiment: String,
    pub run: u32,
    pub tasks: Vec<String>,
    /// Its budget of iterations (generations, or a learner's evaluations).
    pub iterations: u64,
}

/// What a pipeline tells whoever runs it, as it goes; every method does nothing unless given.
/// Called from the runs' threads, hence `Sync`.
pub trait Reporter: Sync {
    /// The runs this invocation goes through, in order, before the first starts.
    fn plan(&self, _runs: &[PlannedRun]) {}

    /// The observer of run `index` (of the plan) while it evolves.
    fn watch(&self, _index: usize) -> Box<dyn RunWatch + '_> {
        Box::new(NoObserver)
    }

    /// A stage of a run is done: `evolved cartpole run 0 in 1.2 s`, `replayed ...`.
    fn done(&self, _line: &str) {}

    /// Something the user should know that does not stop the pipeline (a run that diverged, a
    /// log that was replaced).
    fn warning(&self, _text: &str) {}

    /// A fact about the output folder (runs of an experiment the pipeline no longer has).
    fn note(&self, _text: &str) {}
}

/// A run's observer, told when nothing more of the run will evolve.
pub trait RunWatch: Observer {
    /// Every iteration of the run's budget is done (it ended early, or had run before).
    fn complete(&mut self, _iterations: u64) {}
}

impl RunWatch for NoObserver {}

/// What an invocation of [`run`] (or [`merge`]) did.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// The runs it went through (evolved, replayed, or found done).
    pub runs: usize,
    /// (what the runs were, how many, their seconds), in the order first met: `evolved`,
    /// `trained`, `evolved and trained`.
    pub ran: Vec<(&'static str, usize, f64)>,
    pub replayed: usize,
    pub replay_seconds: f64,
    /// The study's analysis, with its folder and seconds; `None` for a shard, which leaves it
    /// to the merge.
    pub analysis: Option<(Analysis, PathBuf, f64)>,
}

impl Summary {
    fn ran(&mut self, verb: &'static str, seconds: f64) {
        match self.ran.iter_mut().find(|(v, _, _)| *v == verb) {
            Some((_, n, s)) => (*n, *s) = (*n + 1, *s + seconds),
            None => self.ran.push((verb, 1, seconds)),
        }
    }
}

/// Runs the pipeline's stages for every run of `options`' shard: each run evolved (resumed
/// where a partial log is left), replayed, then the study analysed (a shard leaves the analysis
/// to [`merge`]). Each stage is skipped where its outputs are complete, so running again resumes
/// an interrupted pipeline. Ctrl-C (or SIGTERM) stops each run in progress after its generation,
/// leaves it resumable and returns [`Error::PipelineInterrupted`]. The results of a run depend on
/// its seeds alone, not on what runs beside it.
pub fn run(pipeline: &Pipeline, options: &RunOptions, reporter: &dyn Reporter) -> Result<Summary> {
    let out = &options.out;
    let shard = options.placement.shard;
    // The analysis folder is ours to update only if an analysis made it: checked before any
    // work (a shard does not analyse; its merge checks for itself).
    if shard == Shard::ALL {
        check_output_folder(&analysis_dir(out), options.force)?;
    }
    let (mut evolve, jobs) = jobs(pipeline, out.clone(), &options.experiments, &options.runs, shard)?;
    // Held to the end: the same shard started again meanwhile stops at once.
    let _shard_lock = lock_shard(out, shard)?;
    evolve.recorder.compact_genes = options.compact_genes;
    evolve.tensorboard = options.tensorboard.clone();
    evolve.placement = Some(options.placement.clone());
    let planned: Vec<PlannedRun> = jobs
        .iter()
        .map(|job| {
            let experiment = &pipeline.experiments[job.experiment];
            PlannedRun {
                experiment: experiment.name.clone(),
                run: job.run,
                tasks: experiment.tasks.iter().map(|t| t.name()).collect(),
                iterations: experiment.iteration_limit() as u64,
            }
        })
        .collect();
    reporter.plan(&planned);
    let summary = Mutex::new(Summary { runs: jobs.len(), ..Summary::default() });
    let run_job = |i: usize| -> Result<()> {
        let mut watch = reporter.watch(i);
        run_one(pipeline, &jobs[i], &evolve, options, reporter, &mut *watch, &summary)?;
        watch.complete(planned[i].iterations);
        Ok(())
    };
    let (next, finished) = (AtomicUsize::new(0), AtomicUsize::new(0));
    // Every run's failure: a Ctrl-C interrupts each run in progress, and each is named.
    let failures: Mutex<Vec<Error>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..CONCURRENT_RUNS.min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let stopped = !lock(&failures).is_empty();
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if stopped || crate::interrupt::requested() || i >= jobs.len() {
                        break;
                    }
                    if let Err(error) = run_job(i) {
                        lock(&failures).push(error);
                        break;
                    }
                    finished.fetch_add(1, Ordering::SeqCst);
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    let interrupted = |e: &Error| matches!(e, Error::Interrupted { .. });
    if let Some(error) = failures.iter().position(|e| !interrupted(e)) {
        return Err(failures.into_iter().nth(error).expect("a failure at that position"));
    }
    // Ctrl-C: the runs in progress are left partial, those not started for the next invocation;
    // nothing is analysed as if complete.
    let done = finished.load(Ordering::SeqCst);
    if done < jobs.len() {
        let mut runs: Vec<String> = failures
            .iter()
            .filter_map(|e| match e {
                Error::Interrupted { path, kept } => Some(format!("`{}` keeps {kept}", path.display())),
                _ => None,
            })
            .collect();
        let left = jobs.len() - done - failures.len();
        runs.push(format!(
            "{done} of the {} runs are complete, {left} not started (in `{}`)",
            jobs.len(),
            out.display()
        ));
        return Err(Error::PipelineInterrupted { runs: runs.join("; ") });
    }
    let mut summary = summary.into_inner().unwrap_or_else(|p| p.into_inner());
    // Other shards may still write beside this one: the analysis waits for the merge.
    if shard == Shard::ALL {
        summary.analysis = Some(analyse_study(pipeline, out, options.force, reporter)?);
    }
    Ok(summary)
}

/// Merges the shards: the analysis of every run of the pipeline in `options.out`, once all are
/// evolved and replayed (by their shards), running nothing; refuses, naming each run not done.
pub fn merge(pipeline: &Pipeline, options: &RunOptions, reporter: &dyn Reporter) -> Result<Summary> {
    let out = &options.out;
    let (_, jobs) = jobs(pipeline, out.clone(), &options.experiments, &options.runs, Shard::ALL)?;
    let missing = unfinished(pipeline, &jobs);
    if !missing.is_empty() {
        return Err(Error::RunsMissing {
            out: out.clone(),
            pipeline: pipeline.name.clone(),
            missing: missing.len(),
            total: jobs.len(),
            runs: missing.join(", "),
        });
    }
    let analysis = analyse_study(pipeline, out, options.force, reporter)?;
    Ok(Summary { runs: jobs.len(), analysis: Some(analysis), ..Summary::default() })
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|p| p.into_inner())
}

/// One run's stages: evolved where it needs to be (or its TensorBoard mirror made from its
/// log), then replayed where it needs to be.
fn run_one(
    pipeline: &Pipeline,
    job: &RunJob,
    options: &EvolveOptions,
    run: &RunOptions,
    reporter: &dyn Reporter,
    watch: &mut dyn Observer,
    summary: &Mutex<Summary>,
) -> Result<()> {
    let experiment = &pipeline.experiments[job.experiment];
    let name = &experiment.name;
    tidy(job)?;
    // A run of other settings is replaced only when asked to.
    let replace = EvolveOptions { resume: false, overwrite: Overwrite::Replace, ..options.clone() };
    let foreign = |e: &Error| matches!(e, Error::ForeignLog { .. });
    let (needed, options) = match progress(pipeline, job) {
        Err(e) if run.force && foreign(&e) => (Progress::NeedsEvolve, &replace),
        other => (other?, options),
    };
    if needed == Progress::NeedsEvolve {
        let _ctrl_c = crate::interrupt::CatchInterrupts::install();
        let evolved = match evolve_run(pipeline, job, options, watch) {
            Err(e) if run.force && foreign(&e) => evolve_run(pipeline, job, &replace, watch),
            other => other,
        }?;
        for note in &evolved.notes {
            reporter.warning(&format!("{name} run {}: {note}", job.run));
        }
        let resumed =
            evolved.resumed_from.map_or(String::new(), |g| format!(" (resumed after generation {g})"));
        let verb = experiment.settings.algorithm.verb();
        reporter.done(&format!("{verb} {name} run {} in {:.1} s{resumed}", job.run, evolved.seconds));
        lock(summary).ran(verb, evolved.seconds);
        if let Some(d) = &evolved.finished.diverged {
            let task = experiment.tasks.get(d.task).map(|t| t.name()).unwrap_or_default();
            reporter.warning(&format!("{name} run {}: the learner of {task} {d}", job.run));
        }
    } else if let Some(root) = &run.tensorboard {
        let header = read_header(&job.log)?;
        if !occupied(&crate::log::run_dir(root, &header).join(crate::log::EVENT_FILE)) {
            crate::log::mirror_log(&job.log, root, Overwrite::Refuse)?;
        }
    }
    if progress(pipeline, job)? == Progress::NeedsReplay {
        let options = ReplayOptions {
            episodes: Some(experiment.settings.test_episodes),
            overwrite: Overwrite::Replace,
            ..ReplayOptions::default()
        };
        let replaying = std::time::Instant::now();
        let replayed = replay_log(&job.log, &options)?;
        {
            let mut summary = lock(summary);
            summary.replayed += 1;
            summary.replay_seconds += replaying.elapsed().as_secs_f64();
        }
        reporter.done(&format!(
            "replayed {name} run {} ({} test episodes)",
            job.run,
            replayed.tests.iter().map(|t| t.episodes.len()).sum::<usize>()
        ));
    }
    Ok(())
}

/// The pipeline's own analysis, of every run in its output folder: the analysis, its folder and
/// its seconds.
fn analyse_study(
    pipeline: &Pipeline,
    out: &Path,
    force: bool,
    reporter: &dyn Reporter,
) -> Result<(Analysis, PathBuf, f64)> {
    let dir = analysis_dir(out);
    for stray in strays(pipeline, out) {
        reporter.note(&format!(
            "`{}` holds runs of experiment `{stray}`, which pipeline `{}` no longer has; they are analysed too (move them away to leave them out)",
            out.join(&stray).display(),
            pipeline.name
        ));
    }
    let analysing = std::time::Instant::now();
    // A folder of other files than an earlier analysis is the user's: refused unless forced.
    let analysis = analyse(&[out.to_path_buf()], &dir, &AnalyseOptions { force })?;
    Ok((analysis, dir, analysing.elapsed().as_secs_f64()))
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
pub(crate) fn strays(pipeline: &Pipeline, out: &Path) -> Vec<String> {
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
