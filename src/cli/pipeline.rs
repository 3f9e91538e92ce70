//! `mfea-rl pipeline`: evolve, replay and analyse in sequence, resuming where outputs exist.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use clap::Args;
use mfea_rl::analyse::{AnalyseOptions, analyse, check_output_folder};
use mfea_rl::config::Pipeline;
use mfea_rl::evolve::{EvolveOptions, evolve_run};
use mfea_rl::fsutil::Overwrite;
use mfea_rl::pipeline::{Progress, jobs, lock_shard, progress, tidy, unfinished};
use mfea_rl::replay::{ReplayOptions, replay_log};
use mfea_rl::shard::Shard;

use super::args::{Quiet, Selection, Sharding};
use super::progress::{GenerationProgress, generation_bar};

/// Runs evolved (and replayed) at the same time.
const CONCURRENT_RUNS: usize = 2;

/// Run a whole pipeline: evolve every run, replay its best policies, analyse. Each stage is
/// skipped where its outputs are complete, so running again resumes an interrupted pipeline.
#[derive(Debug, Args)]
pub struct PipelineCommand {
    /// The pipeline file (TOML).
    pipeline: PathBuf,
    /// Output folder [default: out/<pipeline name>].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    selection: Selection,
    #[command(flatten)]
    sharding: Sharding,
    /// Merge the shards: analyse the output folder once every run of the pipeline is evolved
    /// and replayed (by its shards), running nothing; refuses, naming each run not done yet.
    #[arg(long, conflicts_with_all = ["shard", "force", "tensorboard", "compact_genes"])]
    merge: bool,
    /// Evolve again the runs whose logs were made under other settings (replacing them)
    /// instead of refusing them, and analyse into an analysis folder holding other files.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
    /// Write genes compactly (see `evolve --compact-genes`).
    #[arg(long)]
    compact_genes: bool,
    /// Mirror every run's scalars into TensorBoard event files below DIR, live while it evolves
    /// (a run already evolved gets its file from its log).
    #[arg(long, value_name = "DIR")]
    tensorboard: Option<PathBuf>,
}

impl PipelineCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let started = std::time::Instant::now();
        let pipeline = Pipeline::load_only(&self.pipeline, &self.selection.experiments)?;
        let out = self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&pipeline.name));
        if self.merge {
            return self.merge(&pipeline, &out, started);
        }
        let placement = self.sharding.placement()?;
        let shard = placement.shard;
        // The analysis folder is ours to update only if an analysis made it: checked before
        // any work (a shard does not analyse; its merge checks for itself).
        if shard == mfea_rl::shard::Shard::ALL {
            check_output_folder(&mfea_rl::run_folder::analysis_dir(&out), self.force)?;
        }
        let (mut options, jobs) =
            jobs(&pipeline, out.clone(), &self.selection.experiments, &self.selection.runs, shard)?;
        // Held to the end: the same shard started again meanwhile stops at once.
        let _shard_lock = lock_shard(&out, shard)?;
        options.recorder.compact_genes = self.compact_genes;
        options.tensorboard = self.tensorboard.clone();
        options.placement = Some(placement);
        let replay_options = ReplayOptions { overwrite: Overwrite::Replace, ..ReplayOptions::default() };
        let limits: Vec<u64> =
            jobs.iter().map(|job| pipeline.experiments[job.experiment].iteration_limit() as u64).collect();
        let bar = generation_bar(limits.iter().sum(), self.quiet.quiet);
        let tally = Mutex::new(Tally::default());
        let say = |text: String| {
            if !self.quiet.quiet {
                bar.suspend(|| eprintln!("{text}"));
            }
        };
        let run_job = |i: usize| -> anyhow::Result<()> {
            let job = &jobs[i];
            let experiment = &pipeline.experiments[job.experiment];
            let name = &experiment.name;
            bar.set_prefix(format!("run {}/{} ({name} run {})", i + 1, jobs.len(), job.run));
            tidy(job)?;
            let mut watch = GenerationProgress::new(
                &bar,
                experiment.tasks.iter().map(|t| t.name()).collect(),
                self.quiet.quiet,
            );
            // A run of other settings is replaced only when asked to.
            let replace = EvolveOptions { resume: false, overwrite: Overwrite::Replace, ..options.clone() };
            let foreign = |e: &mfea_rl::Error| matches!(e, mfea_rl::Error::ForeignLog { .. });
            let (needed, options) = match progress(&pipeline, job) {
                Err(e) if self.force && foreign(&e) => (Progress::NeedsEvolve, &replace),
                other => (other?, &options),
            };
            if needed == Progress::NeedsEvolve {
                let _ctrl_c = mfea_rl::interrupt::CatchInterrupts::install();
                let summary = match evolve_run(&pipeline, job, options, &mut watch) {
                    Err(e) if self.force && foreign(&e) => evolve_run(&pipeline, job, &replace, &mut watch),
                    other => other,
                }?;
                for note in &summary.notes {
                    bar.suspend(|| eprintln!("warning: {name} run {}: {note}", job.run));
                }
                let resumed = summary
                    .resumed_from
                    .map_or(String::new(), |g| format!(" (resumed after generation {g})"));
                let verb = experiment.settings.algorithm.verb();
                say(format!("{verb} {name} run {} in {:.1} s{resumed}", job.run, summary.seconds));
                tally.lock().unwrap_or_else(|p| p.into_inner()).ran(verb, summary.seconds);
                if let Some(d) = &summary.finished.diverged {
                    let task = experiment.tasks.get(d.task).map(|t| t.name()).unwrap_or_default();
                    bar.suspend(|| eprintln!("warning: {name} run {}: the learner of {task} {d}", job.run));
                }
            } else if let Some(root) = &self.tensorboard {
                let header = mfea_rl::log::read_header(&job.log)?;
                if !mfea_rl::fsutil::occupied(
                    &mfea_rl::log::run_dir(root, &header).join(mfea_rl::log::EVENT_FILE),
                ) {
                    mfea_rl::log::mirror_log(&job.log, root, Overwrite::Refuse)?;
                }
            }
            watch.complete(limits[i]);
            if progress(&pipeline, job)? == Progress::NeedsReplay {
                let options = ReplayOptions {
                    episodes: Some(experiment.settings.test_episodes),
                    ..replay_options.clone()
                };
                let replaying = std::time::Instant::now();
                let summary = replay_log(&job.log, &options)?;
                tally.lock().unwrap_or_else(|p| p.into_inner()).replayed(replaying.elapsed().as_secs_f64());
                say(format!(
                    "replayed {name} run {} ({} test episodes)",
                    job.run,
                    summary.tests.iter().map(|t| t.episodes.len()).sum::<usize>()
                ));
            }
            Ok(())
        };
        // Runs side by side: one run's serial stretches (its operators, the end of each
        // generation) leave the cores to the other's evaluations. Each run's results depend on
        // its seeds alone, not on what runs beside it.
        let (next, finished) = (AtomicUsize::new(0), AtomicUsize::new(0));
        // Every run's failure: a Ctrl-C interrupts each run in progress, and each is named.
        let failures: Mutex<Vec<anyhow::Error>> = Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..CONCURRENT_RUNS.min(jobs.len()) {
                scope.spawn(|| {
                    loop {
                        let stopped = !failures.lock().unwrap_or_else(|p| p.into_inner()).is_empty();
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        if stopped || mfea_rl::interrupt::requested() || i >= jobs.len() {
                            break;
                        }
                        if let Err(error) = run_job(i) {
                            failures.lock().unwrap_or_else(|p| p.into_inner()).push(error);
                            break;
                        }
                        finished.fetch_add(1, Ordering::SeqCst);
                    }
                });
            }
        });
        let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
        let interrupted = |e: &anyhow::Error| {
            matches!(e.downcast_ref::<mfea_rl::Error>(), Some(mfea_rl::Error::Interrupted { .. }))
        };
        if let Some(error) = failures.iter().position(|e| !interrupted(e)) {
            bar.finish_and_clear();
            return Err(failures.into_iter().nth(error).expect("a failure at that position"));
        }
        // Ctrl-C: the runs in progress are left partial, those not started for the next
        // invocation; nothing is analysed as if complete.
        let done = finished.load(Ordering::SeqCst);
        if done < jobs.len() {
            bar.finish_and_clear();
            let mut runs: Vec<String> = failures
                .iter()
                .filter_map(|e| match e.downcast_ref::<mfea_rl::Error>() {
                    Some(mfea_rl::Error::Interrupted { path, kept }) => {
                        Some(format!("`{}` keeps {kept}", path.display()))
                    }
                    _ => None,
                })
                .collect();
            let left = jobs.len() - done - failures.len();
            runs.push(format!(
                "{done} of the {} runs are complete, {left} not started (in `{}`)",
                jobs.len(),
                out.display()
            ));
            return Err(mfea_rl::Error::PipelineInterrupted { runs: runs.join("; ") }.into());
        }
        bar.finish_and_clear();
        if shard != Shard::ALL {
            // Other shards may still write beside this one: the analysis waits for the merge.
            say(format!(
                "pipeline {} shard {shard}: {} done in {} in {:.1} s; once every shard is done, merge them: \
                 mfea-rl pipeline {} --merge --out {}",
                pipeline.name,
                super::plural(jobs.len() as u64, "run", None),
                out.display(),
                started.elapsed().as_secs_f64(),
                self.pipeline.display(),
                out.display(),
            ));
            return Ok(());
        }
        let tally = tally.into_inner().unwrap_or_else(|p| p.into_inner());
        self.analyse(&pipeline, &out, started, &tally)
    }

    /// `--merge`: the analysis of every run of the pipeline, once all are done.
    fn merge(&self, pipeline: &Pipeline, out: &Path, started: std::time::Instant) -> anyhow::Result<()> {
        let (_, jobs) =
            jobs(pipeline, out.to_path_buf(), &self.selection.experiments, &self.selection.runs, Shard::ALL)?;
        let missing = unfinished(pipeline, &jobs);
        if !missing.is_empty() {
            return Err(mfea_rl::Error::RunsMissing {
                out: out.to_path_buf(),
                pipeline: pipeline.name.clone(),
                missing: missing.len(),
                total: jobs.len(),
                runs: missing.join(", "),
            }
            .into());
        }
        self.analyse(pipeline, out, started, &Tally::default())
    }

    /// The pipeline's own analysis, of every run in its output folder.
    fn analyse(
        &self,
        pipeline: &Pipeline,
        out: &Path,
        started: std::time::Instant,
        tally: &Tally,
    ) -> anyhow::Result<()> {
        // A folder of other files than an earlier analysis is the user's: refused unless forced.
        let options = AnalyseOptions { force: self.force };
        let dir = mfea_rl::run_folder::analysis_dir(out);
        for stray in mfea_rl::pipeline::strays(pipeline, out) {
            eprintln!(
                "note: `{}` holds runs of experiment `{stray}`, which {} no longer has; they are analysed too (move them away to leave them out)",
                out.join(&stray).display(),
                self.pipeline.display()
            );
        }
        let analysing = std::time::Instant::now();
        let analysis = analyse(&[out.to_path_buf()], &dir, &options)?;
        if !self.quiet.quiet {
            for problem in &analysis.problems {
                eprintln!("note: {problem}");
            }
            eprintln!(
                "pipeline {}: {}{} analysed into {} in {:.1} s ({:.1} s in all); open {}",
                pipeline.name,
                tally.stages(),
                super::plural(analysis.runs as u64, "run", None),
                dir.display(),
                analysing.elapsed().as_secs_f64(),
                started.elapsed().as_secs_f64(),
                dir.join(mfea_rl::run_folder::analysis::REPORT).display(),
            );
        }
        Ok(())
    }
}

/// What this invocation's runs did, for the closing line: how many were evolved, trained or
/// both, and replayed, with the seconds each stage took (summed over runs, which go side by side).
#[derive(Debug, Default)]
struct Tally {
    /// (what the runs were, how many, their seconds), in the order first met.
    ran: Vec<(&'static str, usize, f64)>,
    replayed: usize,
    replay_seconds: f64,
}

impl Tally {
    fn ran(&mut self, verb: &'static str, seconds: f64) {
        match self.ran.iter_mut().find(|(v, _, _)| *v == verb) {
            Some((_, n, s)) => (*n, *s) = (*n + 1, *s + seconds),
            None => self.ran.push((verb, 1, seconds)),
        }
    }

    fn replayed(&mut self, seconds: f64) {
        (self.replayed, self.replay_seconds) = (self.replayed + 1, self.replay_seconds + seconds);
    }

    /// `3 runs evolved in 2.1 s, 1 trained in 4.0 s, 4 replayed in 0.8 s; ` (empty where this
    /// invocation found every run done).
    fn stages(&self) -> String {
        let mut parts: Vec<String> = self
            .ran
            .iter()
            .enumerate()
            .map(|(i, (verb, n, seconds))| match i {
                0 => format!("{} {verb} in {seconds:.1} s", super::plural(*n as u64, "run", None)),
                _ => format!("{n} {verb} in {seconds:.1} s"),
            })
            .collect();
        if self.replayed > 0 {
            let replayed = match parts.is_empty() {
                true => super::plural(self.replayed as u64, "run", None),
                false => self.replayed.to_string(),
            };
            parts.push(format!("{replayed} replayed in {:.1} s", self.replay_seconds));
        }
        match parts.is_empty() {
            true => String::new(),
            false => format!("{}; ", parts.join(", ")),
        }
    }
}
