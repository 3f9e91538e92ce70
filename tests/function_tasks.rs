//! Function tasks (the CEC 2017 multitask benchmark) through the real binary: values that match
//! a numpy reference on every task, logs that outside readers rescore alone, the same log on
//! any thread count and after a resume, every stage that applies (and a clear word from the one
//! that does not), and clear errors for names and mixtures that make no sense.

use crate::common;

use std::path::Path;

use common::{CsvTable, messages, mfea_rl, run_python, s, stderr, write_pipeline};
use mfea_rl::env::TaskSpec;

const PIPELINE: &str = r#"
name = "cec17-small"
seed = 5
[defaults]
population = 20
generations = 12
initial_evaluation = "all"
runs = 2
[[experiment]]
name = "pi-ls"
tasks = ["cec17:PI+LS"]
[[experiment]]
name = "pi-ls-amfea"
tasks = ["cec17:PI-LS"]
algorithm = "amfea"
[[experiment]]
name = "ackley-alone"
tasks = ["cec17:PI-LS:1"]
"#;

fn run(args: &[&str], threads: &str) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

fn succeeds(output: std::process::Output) -> String {
    assert!(output.status.success(), "{}", stderr(&output));
    String::from_utf8(output.stdout).unwrap()
}

#[test]
fn every_function_equals_the_numpy_reference_at_random_points_and_at_its_optimum() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/cec17");
    let reference: Vec<serde_json::Value> =
        serde_json::from_str(&run_python("cec17_reference.py", &[Path::new("points"), &data])).unwrap();
    let mut tasks = std::collections::BTreeSet::new();
    let mut scratch = Vec::new();
    for point in &reference {
        let name = point["task"].as_str().unwrap();
        let spec = TaskSpec::parse(name).unwrap();
        let task = spec.function_task().expect("a function task");
        let numbers = |key: &str| {
            point[key].as_array().map(|a| a.iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>())
        };
        let ours = match (numbers("genes"), numbers("x")) {
            (Some(genes), _) => task.objective(&genes, &mut scratch),
            (None, Some(x)) => task.objective_at(&x),
            _ => panic!("a point has genes or x"),
        };
        let expected = point["value"].as_f64().unwrap();
        // Relative to the value, absolute below 1 (the optima are 0, or 6.4e-4 for Schwefel).
        assert!(
            (ours - expected).abs() <= 1e-12 * expected.abs().max(1.0),
            "{name}: {ours} against numpy's {expected}"
        );
        tasks.insert(name.to_string());
    }
    assert_eq!(tasks.len(), 18, "every task of the nine problems: {tasks:?}");
}

#[test]
fn a_cec17_pipeline_is_evolved_and_analysed_and_its_replay_stage_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", PIPELINE);
    let out = dir.path().join("out");
    let said = run(&["pipeline", s(&pipeline), "--out", s(&out)], "2");
    assert!(said.status.success(), "{}", stderr(&said));
    assert!(!stderr(&said).contains("replay"), "nothing is replayed, nothing asks for it: {}", stderr(&said));
    let run0 = out.join("pi-ls/run-0");
    assert!(run0.join("evolve.mcap").exists() && !run0.join("trajectories.parquet").exists());

    let table = CsvTable::read(&out.join("analysis/functions.csv"));
    let rows: Vec<(String, String)> = (0..table.rows.len())
        .map(|r| (table.get(r, "experiment").to_string(), table.get(r, "task").to_string()))
        .collect();
    assert_eq!(
        rows,
        [
            ("ackley-alone", "cec17:PI-LS:1"),
            ("pi-ls", "cec17:PI-LS:1"),
            ("pi-ls", "cec17:PI-LS:2"),
            ("pi-ls-amfea", "cec17:PI-LS:1"),
            ("pi-ls-amfea", "cec17:PI-LS:2")
        ]
        .map(|(e, t)| (e.to_string(), t.to_string()))
    );
    // 20 genomes on both tasks, then 12 generations of 20 children.
    assert_eq!(table.get(1, "evaluations_per_run"), "280");
    assert_eq!(table.get(1, "experiment_alone"), "ackley-alone");
    let p: f64 = table.get(1, "rank_sum_p").parse().unwrap();
    assert!((0.0..=1.0).contains(&p));
    // The objective is the negated fitness the log records.
    let log = mfea_rl::log::read_log(run0.join("evolve.mcap")).unwrap();
    let best = -log.generations.last().unwrap().best[1].fitness;
    assert!(best > 0.0 && table.get(2, "objective_best").parse::<f64>().unwrap() <= best);
    // Run by run, the same numbers.
    let by_run = CsvTable::read(&out.join("analysis/function-runs.csv"));
    assert_eq!(by_run.rows.len(), 10);
    let pi_ls_2: Vec<f64> = (0..by_run.rows.len())
        .filter(|&r| by_run.get(r, "experiment") == "pi-ls" && by_run.get(r, "task") == "cec17:PI-LS:2")
        .map(|r| by_run.get(r, "objective").parse().unwrap())
        .collect();
    let mean: f64 = table.get(2, "objective_mean").parse().unwrap();
    assert_eq!(pi_ls_2.len(), 2);
    assert!((mean - (pi_ls_2[0] + pi_ls_2[1]) / 2.0).abs() <= 1e-12 * mean.abs());
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("Weierstrass 25") && tables.contains("None: every log was read"), "{tables}");

    let inspected = succeeds(run(&["inspect", s(&run0.join("evolve.mcap"))], "1"));
    assert!(inspected.contains("cec17:PI-LS:2"), "{inspected}");
    let lineage = succeeds(run(&["lineage", s(&run0.join("evolve.mcap"))], "1"));
    assert!(lineage.contains("genome"), "{lineage}");

    let refused = run(&["replay", s(&run0.join("evolve.mcap"))], "1");
    assert!(!refused.status.success());
    assert!(
        stderr(&refused)
            .contains("nothing to replay: `cec17:PI-LS:1` is a function task, which has no episodes"),
        "{}",
        stderr(&refused)
    );
    assert!(!run0.join("trajectories.parquet").exists());
    let exported = run(&["export", s(&run0.join("evolve.mcap")), "--out", s(&dir.path().join("onnx"))], "1");
    assert!(!exported.status.success() && stderr(&exported).contains("there is no network to export"));
    assert!(!dir.path().join("onnx").exists());

    // The pipeline again: every run is done, so none is evolved again.
    let again = run(&["pipeline", s(&pipeline), "--out", s(&out)], "2");
    assert!(again.status.success() && !stderr(&again).contains("evolved"), "{}", stderr(&again));
}

#[test]
fn a_function_log_is_the_same_on_one_and_two_threads_and_after_a_resume() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", PIPELINE);
    let log = |out: &Path| out.join("pi-ls-amfea/run-1/evolve.mcap");
    let evolve = |out: &Path, threads: &str, extra: &[&str]| {
        let mut args = vec![
            "evolve",
            s(&pipeline),
            "--out",
            s(out),
            "--quiet",
            "--experiment",
            "pi-ls-amfea",
            "--run",
            "1",
        ];
        args.extend_from_slice(extra);
        run(&args, threads)
    };
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    succeeds(evolve(&one, "1", &[]));
    succeeds(evolve(&two, "2", &[]));
    assert_eq!(messages(&log(&one)), messages(&log(&two)));

    // What a killed writer leaves: the log cut short as a partial log; resumed, it is whole.
    let cut = dir.path().join("cut");
    let bytes = std::fs::read(log(&one)).unwrap();
    std::fs::create_dir_all(log(&cut).parent().unwrap()).unwrap();
    std::fs::write(log(&cut).with_extension("mcap.partial"), &bytes[..bytes.len() * 2 / 3]).unwrap();
    succeeds(evolve(&cut, "1", &["--resume"]));
    assert_eq!(messages(&log(&one)), messages(&log(&cut)));
}

#[test]
fn ddmtolabs_operators_are_recorded_and_breed_other_children_from_the_same_first_population() {
    let dir = tempfile::tempdir().unwrap();
    let experiment = "name = \"c\"\nseed = 2\n[defaults]\npopulation = 20\ngenerations = 5\n\
                      [[experiment]]\nname = \"e\"\ntasks = [\"cec17:CI-HS\"]\n";
    let log = |name: &str, extra: &str, threads: &str| {
        let pipeline = write_pipeline(dir.path(), &format!("{name}.toml"), &format!("{experiment}{extra}"));
        let out = dir.path().join(format!("{name}-{threads}"));
        succeeds(run(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], threads));
        out.join("e/run-0/evolve.mcap")
    };
    let peer = log("peer", "operators = \"ddmtolab\"\n", "1");
    assert_eq!(messages(&peer), messages(&log("peer", "operators = \"ddmtolab\"\n", "2")));
    let header = mfea_rl::log::read_header(&peer).unwrap();
    assert_eq!(header.settings.mfea().map(|m| m.operators), Some(mfea_rl::mfea::Operators::Ddmtolab));
    let genomes = |path: &Path| {
        messages(path).into_iter().filter(|(topic, _, _)| topic == "/genomes").collect::<Vec<_>>()
    };
    let (peer_genomes, kit_genomes) = (genomes(&peer), genomes(&log("kit", "", "1")));
    assert_eq!(peer_genomes[..20], kit_genomes[..20], "the same seed, the same first population");
    assert_ne!(peer_genomes[20..], kit_genomes[20..], "other operators, other children");
}

#[test]
fn the_python_mcap_reader_rescores_every_evaluation_from_the_log_alone() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", PIPELINE);
    let out = dir.path().join("out");
    succeeds(run(
        &["evolve", s(&pipeline), "--out", s(&out), "--quiet", "--experiment", "pi-ls", "--run", "0"],
        "2",
    ));
    let log = out.join("pi-ls/run-0/evolve.mcap");
    let rescored: serde_json::Value =
        serde_json::from_str(&run_python("cec17_reference.py", &[Path::new("log"), &log])).unwrap();
    assert_eq!(rescored["tasks"], 2);
    assert_eq!(rescored["evaluations"], 280);
    let difference = rescored["largest_relative_difference"].as_f64().unwrap();
    assert!(difference <= 1e-12, "{difference}");
}

#[test]
fn names_and_mixtures_that_make_no_sense_are_refused_with_the_name_at_fault() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (r#"["cec17:CI-XS"]"#, "unknown CEC 2017 problem `CI-XS` (known: cec17:CI-HS, cec17:CI-MS"),
        (r#"["cec17:CI-HS:3"]"#, "invalid task `cec17:CI-HS:3`: a CEC 2017 problem has the tasks 1 and 2"),
        (r#"["cec17:CI-HS:1(dim=10)"]"#, "a function task takes no parameters"),
        (r#"["cec17:CI-HS", "cec17:CI-HS:2"]"#, "task `cec17:CI-HS:2` is listed twice"),
        (r#"["cec17:CI-HS:1", "cartpole:A"]"#, "all function tasks or none"),
    ];
    for (tasks, expected) in cases {
        let text = format!("name = \"bad\"\nseed = 1\n[[experiment]]\nname = \"e\"\ntasks = {tasks}\n");
        let pipeline = write_pipeline(dir.path(), "bad.toml", &text);
        let output = mfea_rl(&["evolve", s(&pipeline), "--out", s(&dir.path().join("out")), "--quiet"], "");
        assert!(!output.status.success(), "{tasks}");
        let said = stderr(&output);
        assert!(said.contains(expected) && said.contains("bad.toml"), "{tasks}: {said}");
    }
    let text = "name = \"bad\"\nseed = 1\n[[experiment]]\nname = \"e\"\ntasks = [\"cec17:CI-HS:1\"]\nalgorithm = \"dqn\"\n";
    let pipeline = write_pipeline(dir.path(), "dqn.toml", text);
    let output = mfea_rl(&["evolve", s(&pipeline), "--out", s(&dir.path().join("out")), "--quiet"], "");
    assert!(
        stderr(&output)
            .contains("function task `cec17:CI-HS:1`: gradient learners need an environment's episodes"),
        "{}",
        stderr(&output)
    );
    assert!(!dir.path().join("out").exists(), "nothing was written");
}

#[test]
fn replay_of_a_folder_passes_over_a_function_run_and_replays_the_rest_and_render_says_why() {
    const MIXED: &str = r#"
name = "mixed"
seed = 3
[defaults]
population = 10
generations = 2
episodes = 2
max_steps = 40
test_episodes = 2
runs = 1
[[experiment]]
name = "a-cec"
tasks = ["cec17:PI-LS"]
[[experiment]]
name = "b-cartpole"
tasks = ["cartpole:A"]
"#;
    let dir = tempfile::tempdir().unwrap();
    let pipeline = common::write_pipeline(dir.path(), "mixed.toml", MIXED);
    let out = dir.path().join("out");
    succeeds(run(&["evolve", common::s(&pipeline), "--out", common::s(&out), "--quiet"], "2"));
    // The function run comes first in the folder's order: the rest must still be replayed.
    let replayed = run(&["replay", common::s(&out)], "2");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    assert!(
        stderr(&replayed).contains(
            "skipped, `cec17:PI-LS:1` is a function task: its evaluations in the log are all there is"
        ),
        "{}",
        stderr(&replayed)
    );
    assert!(out.join("b-cartpole/run-0/replay.json").exists());
    let rendered = run(&["render", common::s(&out.join("a-cec/run-0"))], "2");
    assert!(!rendered.status.success());
    assert!(
        stderr(&rendered)
            .contains("is a run of the function task `cec17:PI-LS:1`, which has no episodes to render"),
        "{}",
        stderr(&rendered)
    );
}
