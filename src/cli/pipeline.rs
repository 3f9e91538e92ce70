//! `mfea-rl pipeline`: evolve, replay and analyse in sequence, resuming where outputs exist.
//! The stages are the library's (`mfea_rl::pipeline::run`); this file turns the flags into its
//! options and shows its progress: a bar over every run's generations, a line per stage done.

use std::path::PathBuf;
use std::sync::OnceLock;

use clap::Args;
use indicatif::ProgressBar;
use mfea_rl::config::Pipeline;
use mfea_rl::pipeline::{PlannedRun, Reporter, RunOptions, RunWatch, Summary, merge, run};
use mfea_rl::shard::Shard;

use super::args::{Quiet, Selection, Sharding};
use super::progress::{GenerationProgress, generation_bar};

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
        let mut options = RunOptions::new(&out);
        options.experiments = self.selection.experiments.clone();
        options.runs = self.selection.runs.clone();
        options.force = self.force;
        let printer = Printer::new(self.quiet.quiet);
        if self.merge {
            let summary = merge(&pipeline, &options, &printer)?;
            printer.analysed(&pipeline, &summary, started);
            return Ok(());
        }
        options.placement = self.sharding.placement()?;
        options.compact_genes = self.compact_genes;
        options.tensorboard = self.tensorboard.clone();
        let summary = run(&pipeline, &options, &printer);
        printer.bar().finish_and_clear();
        let summary = summary?;
        let shard = options.placement.shard;
        if shard != Shard::ALL {
            printer.done(&format!(
                "pipeline {} shard {shard}: {} done in {} in {:.1} s; once every shard is done, merge them: \
                 mfea-rl pipeline {} --merge --out {}",
                pipeline.name,
                super::plural(summary.runs as u64, "run", None),
                out.display(),
                started.elapsed().as_secs_f64(),
                self.pipeline.display(),
                out.display(),
            ));
            return Ok(());
        }
        printer.analysed(&pipeline, &summary, started);
        Ok(())
    }
}

/// Shows a pipeline's progress on stderr: a bar over the generations of every run (plain lines
/// in a pipe), a line per stage done unless quiet, and warnings and notes always.
struct Printer {
    quiet: bool,
    /// Made once the runs are known.
    bar: OnceLock<ProgressBar>,
    runs: OnceLock<Vec<PlannedRun>>,
}

impl Printer {
    fn new(quiet: bool) -> Self {
        Self { quiet, bar: OnceLock::new(), runs: OnceLock::new() }
    }

    fn bar(&self) -> &ProgressBar {
        self.bar.get_or_init(ProgressBar::hidden)
    }

    fn print(&self, text: String) {
        self.bar().suspend(|| eprintln!("{text}"));
    }

    /// The closing lines of an analysed study.
    fn analysed(&self, pipeline: &Pipeline, summary: &Summary, started: std::time::Instant) {
        if !self.quiet {
            for line in closing_lines(pipeline, summary, started.elapsed().as_secs_f64()) {
                eprintln!("{line}");
            }
        }
    }
}

/// What the command says once it has analysed a study: the analysis' notes, then what this
/// invocation did and where the report is.
pub fn closing_lines(pipeline: &Pipeline, summary: &Summary, seconds_in_all: f64) -> Vec<String> {
    let Some((analysis, dir, seconds)) = &summary.analysis else { return Vec::new() };
    let mut lines: Vec<String> = analysis.problems.iter().map(|p| format!("note: {p}")).collect();
    lines.push(format!(
        "pipeline {}: {}{} analysed into {} in {seconds:.1} s ({seconds_in_all:.1} s in all); open {}",
        pipeline.name,
        stages(summary),
        super::plural(analysis.runs as u64, "run", None),
        dir.display(),
        dir.join(mfea_rl::run_folder::analysis::REPORT).display(),
    ));
    lines
}

impl Reporter for Printer {
    fn plan(&self, runs: &[PlannedRun]) {
        let total = runs.iter().map(|r| r.iterations).sum();
        let _ = self.bar.set(generation_bar(total, self.quiet));
        let _ = self.runs.set(runs.to_vec());
    }

    fn watch(&self, index: usize) -> Box<dyn RunWatch + '_> {
        let runs = self.runs.get().map_or(&[][..], Vec::as_slice);
        let Some(run) = runs.get(index) else { return Box::new(mfea_rl::engine::NoObserver) };
        self.bar().set_prefix(format!(
            "run {}/{} ({} run {})",
            index + 1,
            runs.len(),
            run.experiment,
            run.run
        ));
        Box::new(GenerationProgress::new(self.bar(), run.tasks.clone(), self.quiet))
    }

    fn done(&self, line: &str) {
        if !self.quiet {
            self.print(line.to_string());
        }
    }

    fn warning(&self, text: &str) {
        self.print(format!("warning: {text}"));
    }

    fn note(&self, text: &str) {
        self.print(format!("note: {text}"));
    }
}

/// `3 runs evolved in 2.1 s, 1 trained in 4.0 s, 4 replayed in 0.8 s; ` (empty where this
/// invocation found every run done).
fn stages(summary: &Summary) -> String {
    let mut parts: Vec<String> = summary
        .ran
        .iter()
        .enumerate()
        .map(|(i, (verb, n, seconds))| match i {
            0 => format!("{} {verb} in {seconds:.1} s", super::plural(*n as u64, "run", None)),
            _ => format!("{n} {verb} in {seconds:.1} s"),
        })
        .collect();
    if summary.replayed > 0 {
        let replayed = match parts.is_empty() {
            true => super::plural(summary.replayed as u64, "run", None),
            false => summary.replayed.to_string(),
        };
        parts.push(format!("{replayed} replayed in {:.1} s", summary.replay_seconds));
    }
    match parts.is_empty() {
        true => String::new(),
        false => format!("{}; ", parts.join(", ")),
    }
}
