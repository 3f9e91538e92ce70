//! `mfea-rl plan`: which (experiment, run) pairs each shard of a pipeline runs, and the array
//! size to submit, so that no one splits a study by hand.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use mfea_rl::config::Pipeline;
use mfea_rl::pipeline::{Progress, jobs, progress};
use mfea_rl::shard::Shard;

use super::args::Selection;

/// Show how a pipeline splits into N shards: the array size to submit to the scheduler (Slurm,
/// Kubernetes, AWS Batch) and the (experiment, run) pairs of each shard, marking those already
/// done in the output folder.
#[derive(Debug, Args)]
pub struct PlanCommand {
    /// The pipeline file (TOML).
    pipeline: PathBuf,
    /// How many shards (array tasks) to split it into.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    shards: u32,
    /// Output folder the shards share [default: out/<pipeline name>].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    selection: Selection,
    /// Print only the array size (the number of shards that get runs), for scripts.
    #[arg(long)]
    array_size: bool,
}

impl PlanCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let pipeline = Pipeline::load_only(&self.pipeline, &self.selection.experiments)?;
        let out = self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&pipeline.name));
        let (_, all) =
            jobs(&pipeline, out.clone(), &self.selection.experiments, &self.selection.runs, Shard::ALL)?;
        let count = Shard::useful(self.shards as usize, all.len());
        if self.array_size {
            println!("{count}");
            return Ok(());
        }
        let mut text = format!(
            "pipeline {}: {} in {} shards, into {}\n",
            pipeline.name,
            super::plural(all.len() as u64, "run", None),
            count,
            out.display()
        );
        if count < self.shards as usize {
            let _ = writeln!(text, "({} shards asked; only {count} would get runs)", self.shards);
        }
        let _ = writeln!(
            text,
            "submit an array of {count}: Slurm `sbatch --array=0-{}`, Kubernetes `completions: {count}` \
             (and --shards {count}), AWS Batch `arrayProperties.size: {count}`",
            count - 1
        );
        if count == 1 {
            let _ =
                writeln!(text, "(AWS Batch arrays have 2 tasks at least: submit one job with --shard 0/1)");
        }
        let mut done = 0;
        for index in 0..count {
            let shard = Shard { index, count };
            let runs: Vec<String> = shard
                .select(all.clone())
                .iter()
                .map(|job| {
                    let finished = matches!(progress(&pipeline, job), Ok(Progress::Done));
                    done += usize::from(finished);
                    let name = format!("{} run {}", pipeline.experiments[job.experiment].name, job.run);
                    if finished { format!("{name} (done)") } else { name }
                })
                .collect();
            let _ = writeln!(text, "shard {shard}: {}", runs.join(", "));
        }
        let _ = writeln!(text, "{done} of the {} runs are done already", all.len());
        print!("{text}");
        Ok(())
    }
}
