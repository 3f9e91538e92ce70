//! `mfea-rl bench-bridge`: the Gymnasium bridge's overhead (see `mfea_rl::bench`).

use clap::Args;
use mfea_rl::bench::{BenchSettings, bridge_throughput};
use mfea_rl::env::{KwValue, TaskSpec};
use mfea_rl::policy::Activation;

use super::bench::{at_least_one, at_least_one_u64};

/// Measure what the Gymnasium worker bridge costs per env step, side by side in one run: the
/// environment stepped in a plain Python loop (Gymnasium's own cost), then evaluated through the
/// workers with the network on our side, for each worker count, then stepped one step per
/// request as a gradient learner trains. Each row is also accounted for by the workers
/// themselves (time inside Gymnasium's step and reset, their protocol, their waiting for us), and
/// its overhead over Gymnasium's own calls of the same run given, which the machine's drift
/// between rows cannot bias. Needs MFEA_RL_PYTHON (or python3) with gymnasium. Build with
/// --release.
#[derive(Debug, Args)]
pub struct BenchBridgeCommand {
    /// The Gymnasium id to measure.
    #[arg(long, default_value = "CartPole-v1")]
    id: String,
    /// Keyword arguments, KEY=JSON each (`continuous=true`).
    #[arg(long, value_delimiter = ',')]
    kwargs: Vec<String>,
    /// Worker counts to measure, in turn.
    #[arg(long, value_delimiter = ',', default_values = ["1", "2"])]
    workers: Vec<usize>,
    /// Random genomes evaluated per configuration.
    #[arg(long, default_value_t = 20, value_parser = at_least_one)]
    genomes: usize,
    /// Episodes per genome.
    #[arg(long, default_value_t = 64, value_parser = at_least_one)]
    episodes: usize,
    /// Episode cap on top of the environment's time limit.
    #[arg(long, default_value_t = 300, value_parser = at_least_one)]
    max_steps: usize,
    /// Steps of the plain Python loop (and a twentieth as many resets).
    #[arg(long, default_value_t = 100_000, value_parser = at_least_one_u64)]
    python_steps: u64,
    /// Timed repetitions, each of every configuration in turn; the fastest of each is reported.
    #[arg(long, default_value_t = 2, value_parser = at_least_one)]
    repeat: usize,
}

impl BenchBridgeCommand {
    pub fn run(self) -> anyhow::Result<()> {
        if self.workers.contains(&0) {
            anyhow::bail!("--workers: a worker count must be at least 1");
        }
        let kwargs = self
            .kwargs
            .iter()
            .map(|item| {
                let (key, value) = item
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--kwargs: `{item}` is not KEY=VALUE"))?;
                let value: serde_json::Value = serde_json::from_str(value)
                    .map_err(|_| anyhow::anyhow!("--kwargs: the value of `{key}` is not JSON"))?;
                let value = KwValue::from_json(&value).ok_or_else(|| {
                    anyhow::anyhow!("--kwargs: `{key}` must be a boolean, number or string")
                })?;
                Ok((key.to_string(), value))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let gym = mfea_rl::bridge::probe(&self.id, kwargs)?;
        let task = TaskSpec::gymnasium(gym.clone());
        if cfg!(debug_assertions) {
            eprintln!("warning: a debug build; measure with `cargo run --release -- bench-bridge`");
        }
        println!("{}: Gymnasium {}", task.name(), gym.spaces.gymnasium_version);
        // This machine's speed drifts within minutes: each repetition runs the plain loop, the
        // bridge at every worker count and the session in turn, and every row keeps its fastest.
        let settings = BenchSettings {
            tasks: vec![task.clone()],
            genomes: self.genomes,
            episodes: u32::try_from(self.episodes)?,
            max_steps: u32::try_from(self.max_steps)?,
            hidden: vec![16, 16, 16],
            activation: Activation::Relu,
            repeat: 1,
            engines: Vec::new(),
            seed: 1,
            population: None,
        };
        let mut plain: Option<mfea_rl::bridge::PlainCosts> = None;
        let mut rows: Vec<mfea_rl::bench::BridgeRow> = Vec::new();
        for _ in 0..self.repeat {
            let costs = mfea_rl::bridge::plain_loop(&gym, self.python_steps, self.python_steps / 20, 1)?;
            plain = Some(match plain {
                None => costs,
                Some(p) => mfea_rl::bridge::PlainCosts {
                    step_seconds: p.step_seconds.min(costs.step_seconds),
                    reset_seconds: p.reset_seconds.min(costs.reset_seconds),
                },
            });
            let mut these = bridge_throughput(&settings, &task, &self.workers)?;
            // The gradient learners' way: one step per round trip, the next action waiting for it.
            these.push(mfea_rl::bench::session_throughput(&gym, self.python_steps, 1)?);
            if rows.is_empty() {
                rows = these;
            } else {
                for (kept, row) in rows.iter_mut().zip(these) {
                    if row.seconds < kept.seconds {
                        *kept = row;
                    }
                }
            }
        }
        let plain = plain.expect("at least one repetition");
        println!(
            "plain Python loops, one process: {:.2} µs per step, {:.2} µs per reset with a new seed",
            plain.step_seconds * 1e6,
            plain.reset_seconds * 1e6
        );
        println!(
            "{:>7} {:>12} {:>9} {:>12} {:>16} {:>9}",
            "workers", "env steps", "seconds", "k steps/s", "µs/step/worker", "overhead"
        );
        let last = rows.len() - 1;
        for (k, row) in rows.iter().enumerate() {
            println!(
                "{:>7} {:>12} {:>9.3} {:>12.1} {:>16.2} {:>8.0}%{}",
                row.workers,
                row.env_steps,
                row.seconds,
                row.steps_per_second() / 1e3,
                row.worker_seconds_per_step() * 1e6,
                100.0 * row.overhead(&plain),
                if k == last { "  (a learner's session: one step per request)" } else { "" }
            );
        }
        // The same seconds as the workers account for them: the overhead over Gymnasium's own
        // step and reset in this very run (same actions, same moment: no drift between rows).
        println!("where a worker's time goes, µs per env step:");
        println!(
            "{:>7} {:>15} {:>16} {:>15} {:>15} {:>11} {:>15}",
            "workers",
            "Gymnasium step",
            "Gymnasium reset",
            "worker protocol",
            "waiting for us",
            "elsewhere",
            "overhead in run"
        );
        for (k, row) in rows.iter().enumerate() {
            let per_step = |seconds: f64| seconds * 1e6 / row.env_steps as f64;
            let c = &row.clock;
            let elsewhere = row.seconds * row.workers as f64 - c.busy_seconds - c.idle_seconds;
            println!(
                "{:>7} {:>15.2} {:>16.2} {:>15.2} {:>15.2} {:>11.2} {:>14.1}%{}",
                row.workers,
                per_step(c.step_seconds),
                per_step(c.reset_seconds),
                per_step(c.busy_seconds - c.step_seconds - c.reset_seconds),
                per_step(c.idle_seconds),
                per_step(elsewhere),
                100.0 * row.overhead_in_run(),
                if k == last { "  (session)" } else { "" }
            );
        }
        Ok(())
    }
}
