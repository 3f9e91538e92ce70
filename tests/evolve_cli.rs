//! `mfea-rl evolve` through the real binary: the log it writes reads back into exactly the
//! events the engine emits, identically for any thread count, and outside tools read it too.

use crate::common;

use std::path::Path;

use common::{EventCollector, run_python, stderr, write_pipeline};
use mfea_rl::config::Pipeline;
use mfea_rl::engine::Operator;
use mfea_rl::log::read_log;
use mfea_rl::mfea::{Algorithm, Evolution};

const TINY: &str = r#"
name = "tiny"
seed = 7
[defaults]
population = 8
generations = 3
episodes = 3
max_steps = 40
runs = 2
[[experiment]]
name = "alone"
tasks = ["cartpole:A"]
[[experiment]]
name = "mixed"
tasks = ["cartpole:B", "acrobot:A", { env = "pendulum", max_torque = 2.5 }]
rmp = 0.5
"#;

fn evolve(dir: &Path, pipeline: &Path, extra: &[&str], threads: &str) -> std::process::Output {
    let out = dir.join("out");
    let mut args = vec!["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"));
    command.args(&args).env("RAYON_NUM_THREADS", threads);
    command.output().unwrap()
}

#[test]
fn evolve_writes_logs_that_read_back_into_the_engines_events() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline_path = write_pipeline(dir.path(), "tiny.toml", TINY);
    let output = evolve(dir.path(), &pipeline_path, &["--quiet"], "2");
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(stderr(&output).is_empty(), "--quiet prints nothing: {}", stderr(&output));

    let pipeline = Pipeline::load(&pipeline_path).unwrap();
    for (experiment, run) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let e = &pipeline.experiments[experiment];
        let path = dir.path().join(format!("out/{}/run-{run}/evolve.mcap", e.name));
        let log = read_log(&path).unwrap();
        assert!(log.is_complete());
        assert_eq!(log.header.experiment, e.name);
        assert_eq!(log.header.run_seed, e.run_seed(7, run));
        assert_eq!(log.header.task_names(), e.tasks.iter().map(|t| t.name()).collect::<Vec<_>>());

        let evaluator = e.evaluator().unwrap();
        let mut expected = EventCollector::default();
        Evolution::new(e.settings.mfea().unwrap().clone(), &evaluator, e.run_seed(7, run))
            .unwrap()
            .run(&mut expected)
            .unwrap();
        let genomes: Vec<_> = log
            .genomes
            .iter()
            .map(|g| (g.id, g.parents.clone(), g.genes.iter().map(|x| x.to_bits()).collect()))
            .collect();
        let expected_genomes: Vec<_> =
            expected.genomes.iter().map(|g| (g.0, g.3.clone(), g.5.clone())).collect();
        assert_eq!(genomes, expected_genomes);
        assert_eq!(log.evaluations, expected.evaluations);
        assert_eq!(log.matings, expected.matings);
        let best: Vec<Vec<(u64, u64)>> = log
            .generations
            .iter()
            .map(|g| g.best.iter().map(|b| (b.fitness.to_bits(), b.genome_id)).collect())
            .collect();
        assert_eq!(best, expected.best);
        assert_eq!(log.generations.len(), 4, "generation 0 and three more");
        assert!(!path.with_extension("mcap.partial").exists());
    }
}

/// Every message of a log as (topic, log time, bytes).
fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}

#[test]
fn the_same_seed_gives_identical_messages_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "tiny.toml", TINY);
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    std::fs::create_dir_all(&one).unwrap();
    std::fs::create_dir_all(&two).unwrap();
    assert!(
        evolve(&one, &pipeline, &["--quiet", "--experiment", "mixed", "--run", "1"], "1").status.success()
    );
    assert!(
        evolve(&two, &pipeline, &["--quiet", "--experiment", "mixed", "--run", "1"], "2").status.success()
    );
    let a = messages(&one.join("out/mixed/run-1/evolve.mcap"));
    let b = messages(&two.join("out/mixed/run-1/evolve.mcap"));
    assert_eq!(
        a.len(),
        1 + 32 + 32 + 12 + 4 + 1,
        "run, genomes, evaluations, matings, generations, finished"
    );
    assert_eq!(a, b);
    assert!(!one.join("out/mixed/run-0").exists(), "--run 1 runs only run 1");
    assert!(!one.join("out/alone").exists(), "--experiment mixed runs only that experiment");
}

#[test]
fn evolve_never_overwrites_a_log_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "tiny.toml", TINY);
    let first = evolve(dir.path(), &pipeline, &["--quiet", "--experiment", "alone"], "2");
    assert!(first.status.success(), "{}", stderr(&first));
    let log = dir.path().join("out/alone/run-0/evolve.mcap");
    let before = std::fs::read(&log).unwrap();
    let again = evolve(dir.path(), &pipeline, &["--quiet", "--experiment", "alone"], "2");
    assert_eq!(again.status.code(), Some(1));
    assert!(
        stderr(&again).contains("alone/run-0/evolve.mcap already exists; pass --force to overwrite it"),
        "{}",
        stderr(&again)
    );
    assert_eq!(std::fs::read(&log).unwrap(), before);
    assert!(
        evolve(dir.path(), &pipeline, &["--quiet", "--experiment", "alone", "--force"], "2").status.success()
    );
}

#[test]
fn evolve_refuses_unknown_experiments_and_runs_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "tiny.toml", TINY);
    let unknown = evolve(dir.path(), &pipeline, &["--experiment", "nope"], "1");
    assert!(
        stderr(&unknown).contains("no experiment `nope` in the pipeline (known: alone, mixed)"),
        "{}",
        stderr(&unknown)
    );
    let run = evolve(dir.path(), &pipeline, &["--run", "5"], "1");
    assert!(stderr(&run).contains("setting `--run` must be a run index below"), "{}", stderr(&run));
    assert!(!dir.path().join("out").exists(), "nothing ran");
}

#[test]
fn the_python_mcap_reader_decodes_the_log_without_our_code() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "tiny.toml", TINY);
    assert!(
        evolve(dir.path(), &pipeline, &["--quiet", "--experiment", "mixed", "--run", "0"], "2")
            .status
            .success()
    );
    let path = dir.path().join("out/mixed/run-0/evolve.mcap");
    let summary: serde_json::Value =
        serde_json::from_str(&run_python("check_evolve_log.py", &[&path])).unwrap();
    let log = read_log(&path).unwrap();
    let counts = &summary["counts"];
    assert_eq!(counts["/run"], 1);
    assert_eq!(counts["/genomes"], log.genomes.len());
    assert_eq!(counts["/evaluations"], log.evaluations.len());
    assert_eq!(counts["/matings"], log.matings.len());
    assert_eq!(counts["/generations"], log.generations.len());
    assert_eq!(counts["/finished"], 1);
    assert_eq!(summary["tasks"], serde_json::json!(log.header.task_names()));
    assert_eq!(summary["genes_per_genome"], serde_json::json!([log.genomes[0].genes.len()]));
    let best: Vec<f64> = log.finished.as_ref().unwrap().best.iter().map(|b| b.fitness).collect();
    assert_eq!(summary["best_fitness"], serde_json::json!(best));
    // Only what the settings determine: the run's own record (when and where it ran is in the
    // provenance file beside the log).
    assert_eq!(summary["metadata"], serde_json::json!(["mfea-rl.run"]));
    assert_eq!(summary["attachments"], serde_json::json!(["pipeline.toml"]));
}

const ALGORITHMS: &str = r#"
name = "algorithms"
seed = 3
[defaults]
population = 12
generations = 4
episodes = 2
max_steps = 40
runs = 1
[[experiment]]
name = "adaptive"
tasks = ["cartpole:A", "acrobot:A"]
algorithm = "amfea"
rmp_bounds = [0.1, 0.9]
[[experiment]]
name = "learned"
tasks = ["cartpole:A", "acrobot:A"]
algorithm = "mfea2"
[[experiment]]
name = "sequential"
tasks = ["cartpole:A", "acrobot:A"]
algorithm = "sequential-transfer"
source = "acrobot:A"
"#;

#[test]
fn the_python_mcap_reader_decodes_every_algorithms_new_records() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "algorithms.toml", ALGORITHMS);
    assert!(evolve(dir.path(), &pipeline, &["--quiet"], "2").status.success());
    for (experiment, algorithm) in
        [("adaptive", "amfea"), ("learned", "mfea2"), ("sequential", "sequential-transfer")]
    {
        let path = dir.path().join(format!("out/{experiment}/run-0/evolve.mcap"));
        let summary: serde_json::Value =
            serde_json::from_str(&run_python("check_evolve_log.py", &[&path])).unwrap();
        let log = read_log(&path).unwrap();
        assert_eq!(summary["algorithm"], algorithm);
        assert_eq!(log.header.settings.mfea().unwrap().algorithm.name(), algorithm);
        assert_eq!(summary["counts"]["/genomes"], log.genomes.len());
        match log.rmp.last() {
            Some((generation, rmp)) => {
                assert_eq!(summary["counts"]["/rmp"], log.rmp.len(), "{experiment}");
                assert_eq!(summary["last_rmp"]["generation"], *generation);
                assert_eq!(summary["last_rmp"]["layers"], rmp.layers);
                assert_eq!(summary["last_rmp"]["values"], serde_json::json!(rmp.values));
            }
            None => assert_eq!(algorithm, "sequential-transfer"),
        }
        let donor_layers: usize =
            log.matings.iter().flat_map(|m| &m.children).map(|c| c.donor_layers.len()).sum();
        assert_eq!(summary["donor_layers"], donor_layers);
        assert_eq!(donor_layers > 0, algorithm == "amfea", "{experiment}: {donor_layers} donor layers");
        let transfers = log.genomes.iter().filter(|g| g.operator == Operator::Transfer).count();
        // Protobuf enums reach Python as numbers: OPERATOR_TRANSFER = 4.
        assert_eq!(summary["operators"].get("4").map_or(0, |n| n.as_u64().unwrap() as usize), transfers);
        assert_eq!(transfers > 0, algorithm == "sequential-transfer");
    }
    let sequential = read_log(dir.path().join("out/sequential/run-0/evolve.mcap")).unwrap();
    let Algorithm::SequentialTransfer(options) = sequential.header.settings.mfea().unwrap().algorithm else {
        panic!()
    };
    assert_eq!(options.source, 1);
    let adaptive = read_log(dir.path().join("out/adaptive/run-0/evolve.mcap")).unwrap();
    let Algorithm::Amfea(options) = adaptive.header.settings.mfea().unwrap().algorithm else {
        panic!("amfea")
    };
    assert_eq!((options.rmp_min, options.rmp_max), (0.1, 0.9));
}
