//! `mfea-rl tensorboard`: TensorBoard event files from finished logs.

use std::path::PathBuf;

use clap::Args;
use mfea_rl::fsutil::Overwrite;
use mfea_rl::log::{check_mirrors, mirror_log};
use mfea_rl::replay::find_logs;

use super::args::Quiet;

/// Write the TensorBoard event file of every evolve log (or every one below a folder) into
/// DIR/<experiment>/run-<N>/: the same file `--tensorboard` writes live while the run evolves.
#[derive(Debug, Args)]
pub struct TensorboardCommand {
    /// Evolve logs, or folders searched for them.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The folder to write into (then `tensorboard --logdir DIR`).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace existing event files.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
}

impl TensorboardCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
        let mut logs = Vec::new();
        for path in &self.logs {
            logs.extend(find_logs(path)?);
        }
        // One log named twice (`out` and `out/x`) is one mirror.
        let mut seen = std::collections::HashSet::new();
        logs.retain(|log| seen.insert(std::fs::canonicalize(log).unwrap_or_else(|_| log.clone())));
        check_mirrors(&logs, &self.out)?;
        for log in &logs {
            let written = mirror_log(log, &self.out, overwrite)?;
            if !self.quiet.quiet {
                eprintln!("{}: from {}", written.display(), log.display());
            }
        }
        Ok(())
    }
}
