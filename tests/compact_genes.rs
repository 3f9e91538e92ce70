//! `--compact-genes`: logs whose genes are written as changes to genes written before read back
//! to exactly the genomes of the default encoding (in Rust and in the Python reference, under
//! every evolutionary algorithm), replay and verify as they do, resume to the same bytes, and
//! are smaller.

use crate::common;

use std::path::{Path, PathBuf};

use common::{evolve, messages, stderr, write_pipeline};
use mfea_rl::log::read_log;

const PIPELINE: &str = r#"
name = "compact"
seed = 9
[defaults]
population = 24
generations = 8
episodes = 3
max_steps = 120
runs = 1
test_episodes = 2
[[experiment]]
name = "alone"
tasks = ["cartpole:B"]
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A"]
[[experiment]]
name = "amfea"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A"]
algorithm = "amfea"
[[experiment]]
name = "mfea2"
tasks = ["cartpole:A", "cartpole:C"]
algorithm = "mfea2"
[[experiment]]
name = "sequential"
tasks = ["cartpole:A", "cartpole:D"]
algorithm = "sequential-transfer"
"#;

const EXPERIMENTS: [&str; 5] = ["alone", "mfea", "amfea", "mfea2", "sequential"];

/// The pipeline evolved into `dir/name`, with `extra` flags.
fn evolved(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let pipeline = write_pipeline(dir, "p.toml", PIPELINE);
    let out = dir.join(name);
    let output = evolve(&pipeline, &out, extra).output().unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    out
}

fn log(out: &Path, experiment: &str) -> PathBuf {
    out.join(experiment).join("run-0/evolve.mcap")
}

#[test]
fn compact_logs_read_back_to_the_genomes_of_the_default_encoding_and_are_smaller() {
    let dir = tempfile::tempdir().unwrap();
    let full = evolved(dir.path(), "full", &[]);
    let compact = evolved(dir.path(), "compact", &["--compact-genes"]);
    for experiment in EXPERIMENTS {
        let (f, c) =
            (read_log(log(&full, experiment)).unwrap(), read_log(log(&compact, experiment)).unwrap());
        assert_eq!(c.genomes.len(), f.genomes.len(), "{experiment}");
        for (c, f) in c.genomes.iter().zip(&f.genomes) {
            let bits = |g: &[f64]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!((c.id, &c.parents, c.operator), (f.id, &f.parents, f.operator), "{experiment}");
            assert_eq!(bits(&c.genes), bits(&f.genes), "{experiment}: genome {}", c.id);
        }
        assert_eq!(c.evaluations, f.evaluations, "{experiment}");
        // Survivors hold NaN costs (not evaluated), which `==` never equals: compare as printed.
        assert_eq!(format!("{:?}", c.generations), format!("{:?}", f.generations), "{experiment}");
        assert_eq!(c.finished, f.finished, "{experiment}");
        let sizes = [&full, &compact].map(|out| std::fs::metadata(log(out, experiment)).unwrap().len());
        assert!(sizes[1] < sizes[0], "{experiment}: {sizes:?}");

        // An outside reader rebuilds the same genes from the compact log alone.
        let said = run_python_reference(&log(&compact, experiment), &log(&full, experiment));
        assert!(said.ends_with(" 0 differ"), "{experiment}: {said}");

        let replay = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
            .args(["replay", log(&compact, experiment).to_str().unwrap(), "--verify", "--quiet"])
            .output()
            .unwrap();
        assert!(replay.status.success(), "{experiment}: {}", stderr(&replay));
    }
}

fn run_python_reference(compact: &Path, full: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let output = std::process::Command::new(common::outside_python())
        .arg(root.join("analysis/rebuild_genes.py"))
        .args([compact, full])
        .output()
        .unwrap();
    String::from_utf8_lossy(&output.stdout).trim().to_string()
}

#[test]
fn a_compact_run_cut_off_resumes_to_the_uninterrupted_runs_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let compact = evolved(dir.path(), "compact", &["--compact-genes"]);
    for experiment in ["mfea", "amfea"] {
        let whole = std::fs::read(log(&compact, experiment)).unwrap();
        let out = dir.path().join(format!("cut-{experiment}"));
        let partial = out.join(experiment).join("run-0/evolve.mcap.partial");
        std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
        std::fs::write(&partial, &whole[..whole.len() / 2]).unwrap();
        let pipeline = dir.path().join("p.toml");
        let resumed = evolve(&pipeline, &out, &["--resume", "--compact-genes", "--experiment", experiment])
            .output()
            .unwrap();
        assert!(resumed.status.success(), "{}", stderr(&resumed));
        assert_eq!(messages(&log(&out, experiment)), messages(&log(&compact, experiment)), "{experiment}");
        let resumed = std::fs::read(log(&out, experiment)).unwrap();
        assert!(resumed == whole, "{experiment}: the same messages, other bytes");
    }
}

#[test]
fn a_run_resumed_without_or_with_the_flag_keeps_the_encoding_its_log_started_with() {
    let dir = tempfile::tempdir().unwrap();
    let compact = evolved(dir.path(), "compact", &["--compact-genes"]);
    let full = evolved(dir.path(), "full", &[]);
    let pipeline = dir.path().join("p.toml");
    for (reference, flags, started) in
        [(&compact, &["--resume"][..], "with"), (&full, &["--resume", "--compact-genes"][..], "without")]
    {
        let whole = std::fs::read(log(reference, "mfea")).unwrap();
        let out = dir.path().join(format!("cut-{started}"));
        let partial = out.join("mfea/run-0/evolve.mcap.partial");
        std::fs::create_dir_all(partial.parent().unwrap()).unwrap();
        std::fs::write(&partial, &whole[..whole.len() / 2]).unwrap();
        let resumed = evolve(&pipeline, &out, &[flags, &["--experiment", "mfea"]].concat()).output().unwrap();
        let said = stderr(&resumed);
        assert!(resumed.status.success(), "{said}");
        assert!(
            said.contains(&format!("was started {started} compact genes; resumed the same way")),
            "{said}"
        );
        assert_eq!(messages(&log(&out, "mfea")), messages(&log(reference, "mfea")), "started {started}");
    }
}

#[test]
fn a_compact_genome_that_refers_to_genes_not_held_is_a_clear_error() {
    use mfea_rl::log::{BadCompactGenes, CompactGenes, HeldGenes};
    let mut held = HeldGenes::default();
    held.hold_population([(3, [0.5, 0.5, 0.5].as_slice())]);
    let dangling =
        CompactGenes { base: 2, sibling: false, positions: vec![], values: vec![], residual: vec![] };
    let error = held.decode(7, &[2], &dangling).unwrap_err();
    assert_eq!(error, BadCompactGenes::NotHeld { genome: 7, other: 2 });
    assert!(error.to_string().contains("refer to genome 2, whose genes are not held"), "{error}");
}
