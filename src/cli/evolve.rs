//! `mfea-rl evolve`: runs a pipeline's experiments and records each run to MCAP.

use std::path::PathBuf;

use clap::Args;
use mfea_rl::config::Pipeline;
use mfea_rl::evolve::{EvolveOptions, evolve_run, plan};
use mfea_rl::fsutil::Overwrite;
use mfea_rl::log::RecorderOptions;
use mfea_rl::pipeline::lock_shard;
use mfea_rl::shard::Shard;

use super::args::{Quiet, Selection, Sharding};
use super::progress::{GenerationProgress, generation_bar};

/// Evolve every (experiment, run) of a pipeline, each into
/// DIR/<experiment>/run-<N>/evolve.mcap.
#[derive(Debug, Args)]
pub struct EvolveCommand {
    /// The pipeline file (TOML).
    pipeline: PathBuf,
    /// Output folder [default: out/<pipeline name>].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    selection: Selection,
    #[command(flatten)]
    sharding: Sharding,
    /// Replace existing logs.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Continue interrupted runs from their last complete generation; leave complete ones.
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    quiet: Quiet,
    /// Write genes compactly: as the few genes where a child differs from its parent or from
    /// what its crossover sibling predicts (lossless; schemas/evolve-log.md).
    #[arg(long)]
    compact_genes: bool,
    /// Mirror every run's scalars live into TensorBoard event files below DIR
    /// (DIR/<experiment>/run-<N>/; `tensorboard --logdir DIR` shows them as they grow).
    #[arg(long, value_name = "DIR")]
    tensorboard: Option<PathBuf>,
}

impl EvolveCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let pipeline = Pipeline::load_only(&self.pipeline, &self.selection.experiments)?;
        let options = EvolveOptions {
            out_dir: self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&pipeline.name)),
            experiments: self.selection.experiments.clone(),
            runs: self.selection.runs.clone(),
            overwrite: if self.force { Overwrite::Replace } else { Overwrite::Refuse },
            resume: self.resume,
            recorder: RecorderOptions { compact_genes: self.compact_genes, ..RecorderOptions::default() },
            tensorboard: self.tensorboard.clone(),
            placement: Some(self.sharding.placement()?),
        };
        let shard = options.placement.as_ref().map_or(Shard::ALL, |p| p.shard);
        let jobs = plan(&pipeline, &options)?;
        // Held to the end: the same shard started again meanwhile stops at once.
        let _shard_lock = lock_shard(&options.out_dir, shard)?;
        let _ctrl_c = mfea_rl::interrupt::CatchInterrupts::install();
        for job in &jobs {
            let experiment = &pipeline.experiments[job.experiment];
            let bar = generation_bar(experiment.iteration_limit() as u64, self.quiet.quiet);
            bar.set_prefix(format!("{} run {}", experiment.name, job.run));
            let tasks: Vec<String> = experiment.tasks.iter().map(|t| t.name()).collect();
            let mut progress = GenerationProgress::new(&bar, tasks, self.quiet.quiet);
            let summary = evolve_run(&pipeline, job, &options, &mut progress)?;
            bar.finish_and_clear();
            // Even quiet: these say the run was not simply continued.
            for note in &summary.notes {
                eprintln!("warning: {} run {}: {note}", experiment.name, job.run);
            }
            if summary.already_complete {
                if !self.quiet.quiet {
                    eprintln!(
                        "{} run {}: already complete in {}",
                        experiment.name,
                        job.run,
                        summary.log.display()
                    );
                }
                continue;
            }
            if let (Some(generation), false) = (summary.resumed_from, self.quiet.quiet) {
                eprintln!("{} run {}: resumed after generation {generation}", experiment.name, job.run);
            }
            if summary.restarted && !self.quiet.quiet {
                eprintln!(
                    "{} run {}: the interrupted run ran again from its start (a learner's run repeats exactly)",
                    experiment.name, job.run
                );
            }
            if !self.quiet.quiet {
                let best: Vec<String> = summary
                    .finished
                    .best
                    .iter()
                    .zip(&experiment.tasks)
                    .map(|(b, t)| match b.fitness.is_finite() {
                        true => format!("{t} {:.1}", b.fitness),
                        false => format!("{t} none finite"),
                    })
                    .collect();
                let algorithm = &experiment.settings.algorithm;
                let unit = if algorithm.gradient().is_some() { "iterations" } else { "generations" };
                eprintln!(
                    "{} run {}: {} in {} {unit}, {} evaluations, {:.2} M env steps, {:.1} s -> {}\n  best: {}",
                    experiment.name,
                    job.run,
                    algorithm.verb(),
                    summary.finished.generations,
                    summary.finished.evaluations,
                    summary.finished.env_steps as f64 / 1e6,
                    summary.seconds,
                    summary.log.display(),
                    best.join(", ")
                );
            }
            // Even quiet: the run ended early, and every table will count it apart.
            if let Some(d) = &summary.finished.diverged {
                let task = experiment.tasks.get(d.task).map(|t| t.name()).unwrap_or_default();
                eprintln!(
                    "warning: {} run {}: the learner of {task} {d}; the run ended there (recorded as diverged)",
                    experiment.name, job.run
                );
            }
        }
        Ok(())
    }
}
