//! `mfea-rl replay`: re-runs evolved policies and writes their trajectories to Parquet.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget};
use mfea_rl::fsutil::Overwrite;
use mfea_rl::replay::{ReplayOptions, find_logs, replay_log};

use super::args::{Quiet, Sharding};

/// Re-run the best policies of evolve logs deterministically: verify recorded episodes, test
/// each policy on fresh episodes, and write trajectories.parquet, episodes.parquet,
/// policies.json and replay.json (what was replayed, and how) next to each log. A folder's logs
/// whose replay outputs are complete are skipped.
#[derive(Debug, Args)]
pub struct ReplayCommand {
    /// An evolve.mcap, or a folder searched for them (a pipeline's output).
    path: PathBuf,
    /// Test episodes per policy [default: the run's test_episodes, 250 in the paper].
    #[arg(long)]
    episodes: Option<u32>,
    /// Replay this genome (on its skill factor) instead of the best per task.
    #[arg(long)]
    genome: Option<u64>,
    /// Take the best per task of this generation instead of the final one.
    #[arg(long)]
    generation: Option<u32>,
    /// Verify every recorded episode (by default only the selected policies' own).
    #[arg(long)]
    verify: bool,
    /// Replace existing outputs.
    #[arg(long)]
    force: bool,
    // Of a folder's logs (in path order), only this shard's: the k-th belongs to shard k mod N.
    #[command(flatten)]
    sharding: Sharding,
    #[command(flatten)]
    quiet: Quiet,
}

impl ReplayCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let logs = self.sharding.placement()?.shard.select(find_logs(&self.path)?);
        let options = ReplayOptions {
            episodes: self.episodes,
            genome: self.genome,
            generation: self.generation,
            verify_all: self.verify,
            overwrite: if self.force { Overwrite::Replace } else { Overwrite::Refuse },
            ..ReplayOptions::default()
        };
        let bar = if self.quiet.quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::with_draw_target(Some(logs.len() as u64), ProgressDrawTarget::stderr())
        };
        let folder = self.path.is_dir();
        for log in &logs {
            let summary = match replay_log(log, &options) {
                Ok(summary) => summary,
                // A folder's finished sets are skipped (as `pipeline` skips them), the others
                // replayed.
                Err(mfea_rl::Error::WouldOverwrite { path }) if folder => {
                    bar.inc(1);
                    if !self.quiet.quiet {
                        bar.suspend(|| {
                            eprintln!(
                                "{}: skipped, its replay outputs are complete (`{}`; --force replays it again)",
                                log.display(),
                                path.display()
                            )
                        });
                    }
                    continue;
                }
                // A function task's run has no episodes: in a folder it is passed over, said once.
                Err(mfea_rl::Error::NothingToReplay { task, .. }) if folder => {
                    bar.inc(1);
                    if !self.quiet.quiet {
                        bar.suspend(|| {
                            eprintln!(
                                "{}: skipped, `{task}` is a function task: its evaluations in the log are all there is",
                                log.display()
                            )
                        });
                    }
                    continue;
                }
                Err(error) => return Err(error.into()),
            };
            bar.inc(1);
            if summary.replaced_stale {
                bar.suspend(|| {
                    eprintln!(
                        "note: {}: its replay outputs were made from another log (evolved again since); replayed again",
                        log.display()
                    )
                });
            }
            if let Some(diverged) = &summary.diverged {
                bar.suspend(|| {
                    eprintln!("note: {}: {diverged}; its last finite policies are replayed", log.display())
                });
            }
            for test in &summary.tests {
                if let Some((first, cut)) = test.non_finite() {
                    bar.suspend(|| {
                        eprintln!(
                            "note: {}: {} genome {} has no test return: {cut} of its {} episodes ended at a value of the environment that is not finite (first: {}, in the episode from seed {}); `analyse` counts the run apart",
                            log.display(),
                            summary.task_names[test.policy.task],
                            test.policy.genome_id,
                            test.episodes.len(),
                            first.non_finite.expect("a cut episode"),
                            first.seed,
                        )
                    });
                }
            }
            if !self.quiet.quiet {
                bar.suspend(|| {
                    eprintln!(
                        "{}: verified {} recorded episodes; {} trajectory rows in {:.2} s ({:.2} M rows/s)",
                        log.display(),
                        summary.verified_episodes,
                        summary.trajectory_rows,
                        summary.write_seconds,
                        summary.trajectory_rows as f64 / summary.write_seconds / 1e6
                    );
                    for test in &summary.tests {
                        if test.non_finite().is_some() {
                            continue;
                        }
                        eprintln!(
                            "  {} genome {}: training {:.2}, test {:.2} ± {:.2} over {} episodes",
                            summary.task_names[test.policy.task],
                            test.policy.genome_id,
                            test.policy.training_fitness,
                            test.mean_return(),
                            test.std_return(),
                            test.episodes.len()
                        );
                    }
                });
            }
        }
        bar.finish_and_clear();
        Ok(())
    }
}
