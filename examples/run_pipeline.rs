//! Runs a small pipeline from code, the three stages as `mfea-rl pipeline` runs them: every run
//! evolved into its log, each log replayed into Parquet, then the whole study analysed.
//!
//!     cargo run --release --example run_pipeline [OUT_DIR]
//!
//! `OUT_DIR` (default `out/example-pipeline`) must not hold the logs of an earlier run: like the
//! binary, the library never overwrites a log unless told to.

use std::path::{Path, PathBuf};

use mfea_rl::analyse::{AnalyseOptions, analyse};
use mfea_rl::config::Pipeline;
use mfea_rl::engine::NoObserver;
use mfea_rl::evolve::{EvolveOptions, evolve_run, plan};
use mfea_rl::replay::{ReplayOptions, replay_log};
use mfea_rl::run_folder::analysis_dir;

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

fn main() -> mfea_rl::Result<()> {
    let out: PathBuf = std::env::args().nth(1).unwrap_or_else(|| "out/example-pipeline".into()).into();
    let pipeline = Pipeline::parse(Path::new("example.toml"), PIPELINE.to_string())?;
    let options = EvolveOptions { out_dir: out.clone(), ..EvolveOptions::default() };
    for job in plan(&pipeline, &options)? {
        let run = evolve_run(&pipeline, &job, &options, &mut NoObserver)?;
        let best: Vec<String> = run.finished.best.iter().map(|b| format!("{:.1}", b.fitness)).collect();
        println!(
            "evolved {} in {:.1} s: best fitness per task {}",
            run.log.display(),
            run.seconds,
            best.join(", ")
        );
        let replayed = replay_log(&run.log, &ReplayOptions::default())?;
        for test in &replayed.tests {
            let task = &replayed.task_names[test.policy.task];
            println!("  genome {} on {task}: test return {:.1}", test.policy.genome_id, test.mean_return());
        }
    }
    let analysis = analyse(std::slice::from_ref(&out), &analysis_dir(&out), &AnalyseOptions::default())?;
    println!("analysed {} runs into {}", analysis.runs, analysis_dir(&out).display());
    Ok(())
}
