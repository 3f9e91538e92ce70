//! `mfea-rl simulate`: open-loop replay of action sequences from JSON Lines.

use std::io::{BufReader, Write};
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use mfea_rl::fsutil::{AtomicFile, Overwrite};
use mfea_rl::simulate::simulate_lines;

use super::args::Quiet;

/// Step environments from given states through given actions (one trajectory per JSON line)
/// and print every step: an audit tool to compare against Gymnasium.
#[derive(Debug, Args)]
pub struct SimulateCommand {
    /// Input JSON Lines file; `-` or nothing reads standard input.
    input: Option<PathBuf>,
    /// Write the output into this folder, as <input name>.simulated.jsonl (simulated.jsonl
    /// for standard input), instead of to standard output; complete or not at all.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
}

impl SimulateCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let (reader, source_name): (Box<dyn std::io::BufRead>, String) = match &self.input {
            None => (Box::new(std::io::stdin().lock()), "<stdin>".to_string()),
            Some(path) if path.as_os_str() == "-" => {
                (Box::new(std::io::stdin().lock()), "<stdin>".to_string())
            }
            Some(path) => {
                let file = std::fs::File::open(path)
                    .with_context(|| format!("cannot open input `{}`", path.display()))?;
                (Box::new(BufReader::new(file)), path.display().to_string())
            }
        };
        let summary = match &self.out {
            Some(dir) => {
                let stem = match &self.input {
                    Some(path) if path.as_os_str() != "-" => {
                        path.file_stem().map_or("simulated".into(), |s| s.to_string_lossy().into_owned())
                    }
                    _ => String::new(),
                };
                let name = if stem.is_empty() {
                    "simulated.jsonl".to_string()
                } else {
                    format!("{stem}.simulated.jsonl")
                };
                mfea_rl::fsutil::create_dir(dir)?;
                let path = &dir.join(name);
                let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
                let mut out = AtomicFile::create(path, overwrite)?;
                let summary = simulate_lines(reader, &source_name, &mut out)?;
                out.commit()?;
                summary
            }
            None => {
                let mut stdout = std::io::stdout().lock();
                let summary = simulate_lines(reader, &source_name, &mut stdout)?;
                stdout.flush().context("cannot write to standard output")?;
                summary
            }
        };
        if !self.quiet.quiet {
            eprintln!(
                "simulated {}, {}",
                super::plural(summary.trajectories as u64, "trajectory", Some("trajectories")),
                super::plural(summary.steps, "step", None)
            );
        }
        Ok(())
    }
}
