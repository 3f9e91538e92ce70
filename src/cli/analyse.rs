//! `mfea-rl analyse`: tables, transfer matrices, convergence curves and lineage.

use std::path::{Path, PathBuf};

use clap::Args;
use mfea_rl::analyse::{AnalyseOptions, analyse};

use super::args::Quiet;

/// Analyse pipeline outputs (one folder, or several such as the shards of a split run): the
/// paper's tables, transfer matrices, convergence curves and lineage.
#[derive(Debug, Args)]
pub struct AnalyseCommand {
    /// Pipeline output folders (or single logs).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// The analysis folder [default: analysis/ in the first path, or beside it for a log]. It
    /// then holds this analysis alone: an earlier analysis there is replaced.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write into a folder that holds other files than an earlier analysis (they stay).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    quiet: Quiet,
}

/// Where an analysis of `path` goes by default: `analysis/` in a folder, or in a log's folder.
fn default_out(path: &Path) -> PathBuf {
    match path.is_file() {
        true => mfea_rl::run_folder::analysis_dir(&super::folder_of(path)),
        false => mfea_rl::run_folder::analysis_dir(path),
    }
}

impl AnalyseCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let out = self.out.clone().unwrap_or_else(|| default_out(&self.paths[0]));
        let analysis = analyse(&self.paths, &out, &AnalyseOptions { force: self.force })?;
        for problem in &analysis.problems {
            eprintln!("warning: {problem}");
        }
        if !self.quiet.quiet {
            eprintln!(
                "analysed {} into {} ({} files; open report.html, or read tables.md)",
                super::plural(analysis.runs as u64, "run", None),
                out.display(),
                analysis.written.len()
            );
        }
        Ok(())
    }
}
