//! `mfea-rl bench-training`: training throughput of the gradient learners (see
//! `mfea_rl::bench::training_throughput`).

use clap::Args;
use mfea_rl::bench::training_throughput;

/// Measure how fast DQN (cartpole, the paper's keras-rl settings and the rl-zoo's) and DDPG
/// (pendulum, the paper's settings) train: env steps per second, updates included, one thread.
/// Build with --release.
#[derive(Debug, Args)]
pub struct BenchTrainingCommand {
    /// Env steps of each training run (the paper trains 50,000).
    #[arg(long, default_value_t = 20_000, value_parser = super::bench::at_least_one_u64)]
    steps: u64,
    /// Runs of each configuration; the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = super::bench::at_least_one)]
    repeat: usize,
}

impl BenchTrainingCommand {
    pub fn run(self) -> anyhow::Result<()> {
        if cfg!(debug_assertions) {
            eprintln!("warning: a debug build; measure with `cargo run --release -- bench-training`");
        }
        println!(
            "{:<8} {:<12} {:<8} {:>10} {:>10} {:>9} {:>12}",
            "learner", "task", "settings", "env steps", "updates", "seconds", "steps/s"
        );
        training_throughput(self.steps, self.repeat, &mut |row| {
            println!(
                "{:<8} {:<12} {:<8} {:>10} {:>10} {:>9.3} {:>12.0}",
                row.learner,
                row.task,
                row.settings,
                row.env_steps,
                row.updates,
                row.seconds,
                row.steps_per_second()
            );
        })?;
        Ok(())
    }
}
