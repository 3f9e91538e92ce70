//! `mfea-rl lineage`: where a genome came from.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use mfea_rl::analyse::{Ancestry, final_bests};
use mfea_rl::fsutil::{Overwrite, write_whole};
use mfea_rl::log::read_log_in_progress;

use super::args::Quiet;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    Text,
    Json,
}

/// Print the ancestry of genomes of an evolve log (by default each task's final best): every
/// ancestor with generation, operator, task and fitness, and the matings that crossed tasks.
#[derive(Debug, Args)]
pub struct LineageCommand {
    /// An evolve.mcap or its run folder (or a run in progress, evolve.mcap.partial: its complete
    /// generations).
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
    /// Also draw the ancestry graph of every genome traced, each as lineage-genome<id>.svg.
    #[arg(long)]
    svg: bool,
    /// The folder the drawing goes into [default: the log's folder].
    #[arg(long, value_name = "DIR", requires = "svg")]
    out: Option<PathBuf>,
    /// Replace an existing drawing.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
    /// The largest number of ancestors the graph draws (the newest generations first).
    #[arg(long, default_value_t = 600)]
    max_nodes: usize,
}

impl LineageCommand {
    pub fn run(mut self) -> anyhow::Result<()> {
        self.log = mfea_rl::run_folder::log_in(&self.log);
        let log = read_log_in_progress(&self.log)?;
        if let (Some(cut), false) = (&log.cut, self.quiet.quiet) {
            eprintln!("note: {}: {cut}; reading its complete generations", self.log.display());
        }
        let genomes = if self.genome.is_empty() { final_bests(&log) } else { self.genome.clone() };
        let folder = match &self.out {
            Some(dir) => dir.clone(),
            None => super::folder_of(&self.log),
        };
        let drawings: Vec<PathBuf> = match self.svg {
            true => genomes.iter().map(|id| folder.join(format!("lineage-genome{id}.svg"))).collect(),
            false => Vec::new(),
        };
        // Refused before any work or output: an existing file is not replaced without --force.
        if let (Some(path), false) = (drawings.iter().find(|p| mfea_rl::fsutil::occupied(p)), self.force) {
            return Err(mfea_rl::Error::WouldOverwrite { path: path.clone() }.into());
        }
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
        if !drawings.is_empty() {
            mfea_rl::fsutil::create_dir(&folder)?;
        }
        for (ancestry, path) in traced.iter().zip(&drawings) {
            let title = format!(
                "{} run {}: ancestry of genome {} ({})",
                log.header.experiment,
                log.header.run_index,
                ancestry.genome_id,
                ancestry.root().task
            );
            let overwrite = if self.force { Overwrite::Replace } else { Overwrite::Refuse };
            write_whole(path, ancestry.svg(&title, self.max_nodes).as_bytes(), overwrite)?;
            if !self.quiet.quiet {
                eprintln!("drew the ancestry of genome {} into {}", ancestry.genome_id, path.display());
            }
        }
        Ok(())
    }
}
