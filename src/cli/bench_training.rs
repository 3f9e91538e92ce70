//! `mfea-rl bench-training`: training throughput of the gradient learners (see
//! `mfea_rl::bench::training_throughput`).

use clap::Args;
use mfea_rl::bench::{lockstep_throughput, training_throughput};

/// Measure how fast DQN (cartpole, the paper's keras-rl settings and the rl-zoo's) and DDPG
/// (pendulum, the paper's settings) train: env steps per second, updates included, one thread;
/// with --learners, also groups of learners trained together in lockstep. Build with --release.
#[derive(Debug, Args)]
pub struct BenchTrainingCommand {
    /// Env steps of each training run (the paper trains 50,000).
    #[arg(long, default_value_t = 20_000, value_parser = super::bench::at_least_one_u64)]
    steps: u64,
    /// Runs of each configuration; the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = super::bench::at_least_one)]
    repeat: usize,
    /// Also train groups of this many learners together in lockstep (comma-separated, such as
    /// 1,5,20,80), each learner its own run: DQN on cartpole and acrobot, DDPG on pendulum. The
    /// last column sets each group's total against the first count's, so list 1 first.
    #[arg(long, value_delimiter = ',', value_parser = super::bench::at_least_one)]
    learners: Vec<usize>,
    /// Threads of the lockstep groups (their packs of eight learners run in parallel).
    #[arg(long, default_value_t = 1, value_parser = super::bench::at_least_one)]
    threads: usize,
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
        if self.learners.is_empty() {
            return Ok(());
        }
        println!();
        println!(
            "{:<8} {:<12} {:>8} {:>10} {:>9} {:>12} {:>12} {:>9}",
            "learner", "task", "learners", "env steps", "seconds", "steps/s", "per learner", "vs first"
        );
        let mut first: Option<(&str, String, f64)> = None;
        lockstep_throughput(self.steps, self.repeat, &self.learners, self.threads, &mut |row| {
            let total = row.steps_per_second();
            if first.as_ref().is_none_or(|(l, t, _)| (*l, t.as_str()) != (row.learner, row.task.as_str())) {
                first = Some((row.learner, row.task.clone(), total));
            }
            let against = first.as_ref().map_or(1.0, |(_, _, f)| total / f);
            println!(
                "{:<8} {:<12} {:>8} {:>10} {:>9.3} {:>12.0} {:>12.0} {:>8.2}x",
                row.learner,
                row.task,
                row.learners,
                row.env_steps,
                row.seconds,
                total,
                row.steps_per_second_per_learner(),
                against
            );
        })?;
        Ok(())
    }
}
