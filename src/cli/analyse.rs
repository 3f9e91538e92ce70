//! `mfea-rl analyse`: tables, transfer matrices, convergence curves and lineage.

use std::path::PathBuf;

use clap::Args;
use mfea_rl::analyse::analyse;

/// Analyse pipeline outputs (one folder, or several such as the shards of a split run): the
/// paper's tables, transfer matrices, convergence curves and lineage.
#[derive(Debug, Args)]
pub struct AnalyseCommand {
    /// Pipeline output folders (or single logs).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Where to write [default: <first path>/analysis]. Earlier analysis files there are replaced.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl AnalyseCommand {
    pub fn run(self) -> anyhow::Result<()> {
        let out = self.out.clone().unwrap_or_else(|| mfea_rl::run_folder::analysis_dir(&self.paths[0]));
        let analysis = analyse(&self.paths, &out)?;
        for problem in &analysis.problems {
            eprintln!("warning: {problem}");
        }
        eprintln!(
            "analysed {} runs into {} ({} files; see tables.md)",
            analysis.runs,
            out.display(),
            analysis.written.len()
        );
        Ok(())
    }
}
