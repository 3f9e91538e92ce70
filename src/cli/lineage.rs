//! `mfea-rl lineage`: where a genome came from.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};
use mfea_rl::analyse::{Ancestry, final_bests};
use mfea_rl::fsutil::{Overwrite, write_whole};
use mfea_rl::log::read_log_in_progress;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
}

/// Print the ancestry of genomes of an evolve log (by default each task's final best): every
/// ancestor with generation, operator, task and fitness, and the matings that crossed tasks.
#[derive(Debug, Args)]
pub struct LineageCommand {
    /// An evolve.mcap (or a run in progress, evolve.mcap.partial: its complete generations).
    log: PathBuf,
    /// Trace this genome (repeat for several) instead of each task's final best.
    #[arg(long)]
    genome: Vec<u64>,
    /// `text` for people, `json` for tools.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// List ancestors only up to this many parent steps (text; json has them all).
    #[arg(long)]
    depth: Option<u32>,
    /// Also draw the ancestry graph into this SVG file (of the first genome traced); an
    /// existing file is kept unless --force.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Replace an existing --svg file.
    #[arg(long)]
    force: bool,
    /// The largest number of ancestors the graph draws (the newest generations first).
    #[arg(long, default_value_t = 600)]
    max_nodes: usize,
}

impl LineageCommand {
    pub fn run(self) -> anyhow::Result<()> {
        // Refused before any work or output: an existing file is not replaced without --force.
        if let (Some(path), false) = (&self.svg, self.force)
            && mfea_rl::fsutil::occupied(path)
        {
            return Err(mfea_rl::Error::WouldOverwrite { path: path.clone() })
                .with_context(|| format!("--svg {}", path.display()));
        }
        let log = read_log_in_progress(&self.log)?;
        if let Some(cut) = &log.cut {
            eprintln!("note: {}: {cut}; reading its complete generations", self.log.display());
        }
        let genomes = if self.genome.is_empty() { final_bests(&log) } else { self.genome.clone() };
        if genomes.is_empty() {
            anyhow::bail!("`{}` has no complete generation yet: no final best to trace", self.log.display());
        }
        let traced = genomes.iter().map(|&id| Ancestry::trace(&log, id)).collect::<Result<Vec<_>, _>>()?;
        match self.format {
            Format::Text => {
                let h = &log.header;
                println!("{} / {} / run {}", h.pipeline, h.experiment, h.run_index);
                for ancestry in &traced {
                    println!();
                    print!("{}", ancestry.text(self.depth));
                }
            }
            Format::Json => {
                let document = serde_json::json!({
                    "format": "mfea-rl/lineage/1",
                    "log": self.log,
                    "pipeline": log.header.pipeline,
                    "experiment": log.header.experiment,
                    "run": log.header.run_index,
                    "complete": log.is_complete(),
                    "genomes": traced,
                });
                println!("{}", serde_json::to_string_pretty(&document)?);
            }
        }
        if let Some(path) = &self.svg {
            let first = &traced[0];
            let title = format!(
                "{} run {}: ancestry of genome {} ({})",
                log.header.experiment,
                log.header.run_index,
                first.genome_id,
                first.root().task
            );
            let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
            write_whole(path, first.svg(&title, self.max_nodes).as_bytes(), overwrite)
                .with_context(|| format!("--svg {}", path.display()))?;
        }
        Ok(())
    }
}
