//! `mfea-rl bench-recording`: what recording costs evolve (see `mfea_rl::bench::recording_cost`).

use std::path::PathBuf;

use clap::Args;
use mfea_rl::bench::recording_cost;
use mfea_rl::config::Pipeline;

/// Evolve one run of an experiment with and without recording, side by side, and report the
/// recording overhead. Build with --release.
#[derive(Debug, Args)]
pub struct BenchRecordingCommand {
    /// The pipeline file.
    pipeline: PathBuf,
    /// The experiment to run [default: the first].
    #[arg(long)]
    experiment: Option<String>,
    /// Runs of each kind; the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = super::bench::at_least_one)]
    repeat: usize,
    /// The folder the scratch log is written into (and removed from).
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
}

impl BenchRecordingCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let pipeline = Pipeline::load(&self.pipeline)?;
        let index = match &self.experiment {
            None => 0,
            Some(name) => pipeline.experiments.iter().position(|e| &e.name == name).ok_or_else(|| {
                mfea_rl::Error::UnknownExperiment {
                    name: name.clone(),
                    known: pipeline
                        .experiments
                        .iter()
                        .map(|e| e.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                }
            })?,
        };
        mfea_rl::fsutil::create_dir(&self.out)?;
        let cost = recording_cost(&pipeline, index, self.repeat, &self.out)?;
        println!("experiment {} (run 0), best of {}:", pipeline.experiments[index].name, self.repeat);
        println!("  without recording {:8.3} s", cost.seconds_without);
        println!("  with recording    {:8.3} s", cost.seconds_with);
        println!("  overhead          {:8.2} %", 100.0 * cost.overhead());
        println!("  log               {:8.2} MB, {} messages", cost.log_bytes as f64 / 1e6, cost.messages);
        Ok(())
    }
}
