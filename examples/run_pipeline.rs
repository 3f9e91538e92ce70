//! Runs a small pipeline from code, as `mfea-rl pipeline` runs it: every run evolved into its
//! log, each log replayed into Parquet, then the whole study analysed, with a reporter that
//! prints each stage as it is done.
//!
//!     cargo run --release --example run_pipeline [OUT_DIR]
//!
//! `OUT_DIR` (default `out/example-pipeline`): running again finds every stage done and only
//! analyses, as the command does.

use std::path::{Path, PathBuf};

use mfea_rl::config::Pipeline;
use mfea_rl::pipeline::{Reporter, RunOptions, run};

/// Two experiments, one run each, a few seconds in all.
const PIPELINE: &str = r#"
name = "example"
seed = 7
[defaults]
population = 20
generations = 5
episodes = 5
test_episodes = 10
runs = 1
[[experiment]]
name = "cartpole"
tasks = ["cartpole:A"]
[[experiment]]
name = "two-poles"
tasks = ["cartpole:A", "cartpole:C"]
"#;

/// Prints what the pipeline says; its runs go side by side, so lines come from two threads.
struct Print;

impl Reporter for Print {
    fn done(&self, line: &str) {
        println!("{line}");
    }

    fn warning(&self, text: &str) {
        eprintln!("warning: {text}");
    }
}

fn main() -> mfea_rl::Result<()> {
    let out: PathBuf = std::env::args().nth(1).unwrap_or_else(|| "out/example-pipeline".into()).into();
    let pipeline = Pipeline::parse(Path::new("example.toml"), PIPELINE.to_string())?;
    let summary = run(&pipeline, &RunOptions::new(&out), &Print)?;
    if let Some((analysis, dir, _)) = &summary.analysis {
        println!("analysed {} runs into {}", analysis.runs, dir.display());
    }
    Ok(())
}
