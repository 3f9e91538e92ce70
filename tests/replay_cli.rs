//! `mfea-rl replay` through the real binary: outputs that round-trip, match the engine's own
//! test episodes, are identical on any thread count, open in pyarrow and DuckDB, and mean the
//! same in real Gymnasium; bad logs give clear errors and no outputs.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use common::{run_python, s, stderr, write_pipeline};
use mfea_rl::log::read_log;
use mfea_rl::replay::{ReplayOptions, select_policies, test_policies, verify};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

const PIPELINE: &str = r#"
name = "replayed"
seed = 3
[defaults]
population = 10
generations = 3
episodes = 4
max_steps = 120
test_episodes = 12
runs = 1
[[experiment]]
name = "mixed"
tasks = ["cartpole:B", "acrobot:A", { env = "pendulum", max_torque = 2.5 }]
"#;

fn binary(args: &[&str], threads: &str) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

/// Evolves the pipeline into `dir/out` and returns the run folder.
fn evolved(dir: &Path) -> PathBuf {
    let pipeline = write_pipeline(dir, "p.toml", PIPELINE);
    let out = dir.join("out");
    let output =
        binary(&["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "2");
    assert!(output.status.success(), "{}", stderr(&output));
    out.join("mixed/run-0")
}

fn replay(path: &Path, extra: &[&str], threads: &str) -> std::process::Output {
    let mut args = vec!["replay", path.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    binary(&args, threads)
}

fn read_parquet(path: &Path) -> Vec<arrow_array::RecordBatch> {
    let file = std::fs::File::open(path).unwrap();
    ParquetRecordBatchReaderBuilder::try_new(file).unwrap().build().unwrap().map(|b| b.unwrap()).collect()
}

#[test]
fn replay_writes_tables_that_round_trip_and_equal_the_engines_test_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let output = replay(&run.join("evolve.mcap"), &[], "2");
    assert!(output.status.success(), "{}", stderr(&output));

    // In-process: the same policies, tested the same way.
    let log = read_log(run.join("evolve.mcap")).unwrap();
    let evaluator = log.header.experiment().evaluator().unwrap();
    let policies = select_policies(&log, &evaluator, &ReplayOptions::default()).unwrap();
    assert_eq!(policies.len(), 3);
    let mut first_episode_steps = Vec::new();
    let tests = test_policies(&log, &evaluator, &policies, 12, &mut |policy, episode, steps| {
        if policy.genome_id == policies[0].genome_id && episode.index == 0 {
            first_episode_steps = steps;
        }
        Ok(())
    })
    .unwrap();

    let episodes = read_parquet(&run.join("episodes.parquet"));
    let episode_schema = episodes[0].schema();
    let names: Vec<&str> = episode_schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(
        names,
        [
            "experiment",
            "run",
            "task",
            "env",
            "genome_id",
            "episode",
            "episode_seed",
            "return",
            "length",
            "terminated",
            "initial_obs_0",
            "initial_obs_1",
            "initial_obs_2",
            "initial_obs_3",
            "initial_obs_4",
            "initial_obs_5",
            "initial_state_0",
            "initial_state_1",
            "initial_state_2",
            "initial_state_3"
        ]
    );
    let batch = &episodes[0];
    // Each episode's start: cartpole:B's observation is its state in float32, drawn from
    // Gymnasium's reset range; the columns past cartpole's four are null.
    let column = |name: &str| batch.column_by_name(name).unwrap().clone();
    for row in 0..12 {
        for i in 0..4 {
            let state = column(&format!("initial_state_{i}")).as_primitive::<Float64Type>().value(row);
            let obs = column(&format!("initial_obs_{i}"))
                .as_primitive::<arrow_array::types::Float32Type>()
                .value(row);
            assert!(
                state.abs() <= 0.05 && obs == state as f32,
                "episode {row}: state {state}, observation {obs}"
            );
        }
        assert!(column("initial_obs_4").is_null(row) && column("initial_obs_5").is_null(row));
    }
    assert_eq!(batch.num_rows(), 3 * 12);
    let returns = batch.column_by_name("return").unwrap().as_primitive::<Float64Type>();
    let lengths = batch.column_by_name("length").unwrap().as_primitive::<UInt32Type>();
    let seeds = batch.column_by_name("episode_seed").unwrap().as_primitive::<UInt64Type>();
    let expected: Vec<_> = tests.iter().flat_map(|t| t.episodes.iter()).collect();
    for (row, e) in expected.iter().enumerate() {
        assert_eq!(returns.value(row).to_bits(), e.ret.to_bits());
        assert_eq!((lengths.value(row), seeds.value(row)), (e.length, e.seed));
    }

    let trajectories = read_parquet(&run.join("trajectories.parquet"));
    let rows: usize = trajectories.iter().map(|b| b.num_rows()).sum();
    assert_eq!(rows as u64, expected.iter().map(|e| e.length as u64).sum::<u64>());
    let schema = trajectories[0].schema();
    let columns: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    for name in [
        "step",
        "obs_0",
        "obs_5",
        "state_0",
        "state_3",
        "action_discrete",
        "action_continuous",
        "reward",
        "terminated",
        "truncated",
    ] {
        assert!(columns.contains(&name), "{name} missing from {columns:?}");
    }
    // The first episode's rewards, step by step, are the engine's.
    let rewards = trajectories[0].column_by_name("reward").unwrap().as_primitive::<Float64Type>();
    assert!(!first_episode_steps.is_empty());
    for (i, step) in first_episode_steps.iter().enumerate() {
        assert_eq!(rewards.value(i).to_bits(), step.reward.to_bits());
    }

    let policies_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policies.json")).unwrap()).unwrap();
    assert_eq!(policies_json["format"], "mfea-rl/policies/1");
    let first = &policies_json["policies"][0];
    assert_eq!(first["task"], "cartpole:B");
    assert_eq!(first["params"]["length"], 0.6);
    assert_eq!(first["action"], "argmax");
    assert_eq!(first["layers"][0]["weights"].as_array().unwrap().len(), 16, "16 rows of 4 inputs");
    assert_eq!(first["layers"][0]["weights"][0].as_array().unwrap().len(), 4);
    assert_eq!(policies_json["policies"][2]["action"], "identity");
    // Weights are the decoded network's f32 values exactly.
    let genes = &log.genome(policies[0].genome_id).unwrap().genes;
    let mlp = log.header.experiment().layout().unwrap().decode(genes, 0);
    assert_eq!(first["layers"][3]["bias"][1].as_f64().unwrap() as f32, mlp.bias(3)[1]);
}

#[test]
fn replay_outputs_are_identical_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let log = run.join("evolve.mcap");
    assert!(replay(&log, &[], "1").status.success());
    let one: Vec<Vec<u8>> = ["trajectories.parquet", "episodes.parquet", "policies.json"]
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    assert!(replay(&log, &["--force"], "2").status.success());
    let two: Vec<Vec<u8>> = ["trajectories.parquet", "episodes.parquet", "policies.json"]
        .iter()
        .map(|f| std::fs::read(run.join(f)).unwrap())
        .collect();
    assert_eq!(one, two);
}

#[test]
fn replay_never_overwrites_outputs_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    assert!(replay(&run, &[], "2").status.success(), "a folder is searched for logs");
    let before = std::fs::read(run.join("episodes.parquet")).unwrap();
    let again = replay(&run.join("evolve.mcap"), &["--episodes", "3"], "2");
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("already exists; pass --force to overwrite it"), "{}", stderr(&again));
    assert_eq!(std::fs::read(run.join("episodes.parquet")).unwrap(), before);
    // A folder's finished sets are skipped, not overwritten (see the folder test below).
    let folder = binary(&["replay", run.to_str().unwrap(), "--episodes", "3"], "2");
    assert!(stderr(&folder).contains("skipped, its replay outputs are complete"), "{}", stderr(&folder));
    assert_eq!(std::fs::read(run.join("episodes.parquet")).unwrap(), before);
}

#[test]
fn verification_names_the_genome_task_episode_and_both_values_on_a_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let mut log = read_log(run.join("evolve.mcap")).unwrap();
    let evaluator = log.header.experiment().evaluator().unwrap();
    let all: Vec<_> = log.evaluations.clone();
    assert_eq!(
        verify(&log, &evaluator, &all.iter().map(|(g, e)| (*g, e)).collect::<Vec<_>>()).unwrap(),
        40 * 4
    );
    log.evaluations[5].1.episodes[2].ret += 1.0;
    let (generation, tampered) = log.evaluations[5].clone();
    let error = verify(&log, &evaluator, &[(generation, &tampered)]).unwrap_err().to_string();
    let task = log.header.tasks[tampered.task].name();
    assert!(
        error.contains(&format!("genome {} on {task}, episode 2: the log says return", tampered.genome_id)),
        "{error}"
    );
    assert!(error.contains("the replay gives return"), "{error}");
}

#[test]
fn selection_by_genome_and_by_generation() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let log = read_log(run.join("evolve.mcap")).unwrap();
    let evaluator = log.header.experiment().evaluator().unwrap();
    let by_genome =
        select_policies(&log, &evaluator, &ReplayOptions { genome: Some(17), ..Default::default() }).unwrap();
    assert_eq!(
        (by_genome.len(), by_genome[0].genome_id, by_genome[0].task),
        (1, 17, log.genomes[17].skill_factor)
    );
    let first =
        select_policies(&log, &evaluator, &ReplayOptions { generation: Some(0), ..Default::default() })
            .unwrap();
    assert!(first.iter().all(|p| p.generation == 0));
    let missing =
        select_policies(&log, &evaluator, &ReplayOptions { generation: Some(99), ..Default::default() })
            .unwrap_err();
    assert!(
        missing
            .to_string()
            .contains("setting `--generation` must be a generation recorded in the log, got 99")
    );
    let output = replay(&run.join("evolve.mcap"), &["--genome", "999999"], "2");
    assert!(
        stderr(&output).contains("`--genome` must be a genome id recorded in the log, got 999999"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn bad_logs_give_clear_errors_and_no_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let bytes = std::fs::read(run.join("evolve.mcap")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "truncated",
            bytes[..bytes.len() / 2].to_vec(),
            "is not a readable mfea-rl log: truncated or damaged MCAP data",
        ),
        ("empty", Vec::new(), "is not a readable mfea-rl log"),
        ("text", b"name = \"not an mcap\"\n".to_vec(), "evolve.mcap` is a text file, not an evolve log"),
    ];
    for (name, content, expected) in cases {
        let folder = dir.path().join(name);
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(folder.join("evolve.mcap"), content).unwrap();
        let output = replay(&folder.join("evolve.mcap"), &[], "2");
        assert_eq!(output.status.code(), Some(1), "{name}: {}", stderr(&output));
        assert!(stderr(&output).contains(expected), "{name}: {}", stderr(&output));
        let left: Vec<_> = std::fs::read_dir(&folder).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["evolve.mcap"], "{name}: outputs were left behind");
    }
    let missing = replay(&dir.path().join("nowhere/evolve.mcap"), &[], "2");
    assert!(stderr(&missing).contains("cannot read `"), "{}", stderr(&missing));
    let empty_dir = dir.path().join("empty-dir");
    std::fs::create_dir_all(&empty_dir).unwrap();
    assert!(stderr(&replay(&empty_dir, &[], "2")).contains("no evolve.mcap below it"));
}

#[test]
fn pyarrow_and_duckdb_read_the_tables_with_the_documented_columns() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    assert!(replay(&run, &[], "2").status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&run_python("check_replay_tables.py", &[&run])).unwrap();
    let documented =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/trajectories.md"))
            .unwrap();
    for column in summary["trajectory_columns"].as_array().unwrap() {
        assert!(
            documented.contains(&format!("`{}`", column.as_str().unwrap())),
            "{column} is not documented"
        );
    }
    assert_eq!(summary["table"], "trajectories/1");
    assert_eq!(summary["episode_rows"], 36);
    assert_eq!(summary["mismatched_episodes"], 0);
    assert!(summary["descriptions"]["obs_0"].as_str().unwrap().contains("observation"));
    let log = read_log(run.join("evolve.mcap")).unwrap();
    let evaluator = log.header.experiment().evaluator().unwrap();
    let tests = test_policies(
        &log,
        &evaluator,
        &select_policies(&log, &evaluator, &ReplayOptions::default()).unwrap(),
        12,
        &mut |_, _, _| Ok(()),
    )
    .unwrap();
    let ours: BTreeMap<String, f64> =
        tests.iter().map(|t| (log.header.tasks[t.policy.task].name(), t.mean_return())).collect();
    for row in summary["per_task"].as_array().unwrap() {
        let (task, count, mean) =
            (row[0].as_str().unwrap(), row[1].as_u64().unwrap(), row[2].as_f64().unwrap());
        assert_eq!(count, 12);
        assert!(
            (mean - ours[task]).abs() <= 1e-9 * ours[task].abs().max(1.0),
            "{task}: DuckDB {mean}, ours {}",
            ours[task]
        );
    }
}

#[test]
fn policies_json_runs_in_real_gymnasium_with_the_same_mean_return() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    assert!(replay(&run, &["--episodes", "60"], "2").status.success());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis/run_policy_gymnasium.py");
    let output = std::process::Command::new(common::outside_python())
        .arg(script)
        .arg(run.join("policies.json"))
        .arg("100")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let episodes = read_parquet(&run.join("episodes.parquet"));
    let returns = episodes[0].column_by_name("return").unwrap().as_primitive::<Float64Type>();
    for (p, line) in String::from_utf8(output.stdout).unwrap().lines().enumerate() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let ours: Vec<f64> = (0..60).map(|e| returns.value(p * 60 + e)).collect();
        let mean = ours.iter().sum::<f64>() / 60.0;
        let sd = (ours.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 59.0).sqrt();
        let theirs = r["gymnasium_mean"].as_f64().unwrap();
        let stderr = (sd * sd / 60.0 + r["gymnasium_stderr"].as_f64().unwrap().powi(2)).sqrt();
        // Different resets, so a statistical check: within 4 standard errors (plus rounding slack).
        assert!(
            (mean - theirs).abs() <= 4.0 * stderr + 1.0,
            "{}: replay {mean:.2}, Gymnasium {theirs:.2} (se {stderr:.2})",
            r["task"]
        );
    }
}

#[test]
fn replaying_a_folder_skips_the_finished_sets_says_so_and_replays_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "p.toml", &PIPELINE.replace("runs = 1", "runs = 3"));
    let out = dir.path().join("out");
    let evolved =
        binary(&["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "2");
    assert!(evolved.status.success(), "{}", stderr(&evolved));
    // Run 1 is replayed already; runs 0 and 2 are not.
    let first = out.join("mixed/run-1/evolve.mcap");
    assert!(replay(&first, &[], "2").status.success());
    let before = std::fs::read(out.join("mixed/run-1/episodes.parquet")).unwrap();
    let all = binary(&["replay", out.to_str().unwrap()], "2");
    let said = stderr(&all);
    assert!(all.status.success(), "{said}");
    assert!(
        said.contains(&format!("{}: skipped, its replay outputs are complete", first.display())),
        "{said}"
    );
    for run in [0, 2] {
        assert!(out.join(format!("mixed/run-{run}/policies.json")).exists(), "run {run}: {said}");
    }
    assert_eq!(std::fs::read(out.join("mixed/run-1/episodes.parquet")).unwrap(), before, "left as it was");
    // A single log with outputs is still refused without --force.
    let again = replay(&first, &[], "2");
    assert_eq!(again.status.code(), Some(1), "{}", stderr(&again));
}

#[test]
fn replay_outputs_of_a_log_evolved_again_are_stale_made_again_by_replay_and_refused_by_readers() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    let out = run.parent().unwrap().parent().unwrap().to_path_buf();
    assert!(replay(&out, &[], "2").status.success());
    // The same run evolved again under other settings, over the replayed one.
    let other = write_pipeline(dir.path(), "other.toml", &PIPELINE.replace("episodes = 4", "episodes = 5"));
    let again = binary(&["evolve", s(&other), "--out", s(&out), "--quiet", "--force"], "2");
    assert!(again.status.success(), "{}", stderr(&again));

    let stale = "were made from another log than its `evolve.mcap` (evolved again since?); replay it again: mfea-rl replay";
    let analysed = binary(&["analyse", s(&out), "--out", s(&dir.path().join("analysis")), "--quiet"], "2");
    assert!(!analysed.status.success() && stderr(&analysed).contains(stale), "{}", stderr(&analysed));
    let exported = binary(&["export", s(&run), "--out", s(&dir.path().join("export"))], "2");
    assert!(!exported.status.success() && stderr(&exported).contains(stale), "{}", stderr(&exported));
    let rendered = binary(&["render", s(&run), "--task", "acrobot:A", "--quiet"], "2");
    assert!(!rendered.status.success() && stderr(&rendered).contains(stale), "{}", stderr(&rendered));

    // `replay` on the folder makes them again (without --force: they are not the user's), and
    // they are then exactly those of the new log replayed in a folder of its own.
    let replayed = binary(&["replay", s(&out)], "2");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    assert!(
        stderr(&replayed).contains("its replay outputs were made from another log"),
        "{}",
        stderr(&replayed)
    );
    let fresh = dir.path().join("fresh");
    assert!(binary(&["evolve", s(&other), "--out", s(&fresh), "--quiet"], "2").status.success());
    assert!(replay(&fresh, &[], "2").status.success());
    for file in ["trajectories.parquet", "episodes.parquet", "policies.json", "replay.json"] {
        let read = |root: &Path| std::fs::read(root.join("mixed/run-0").join(file)).unwrap();
        assert!(read(&out) == read(&fresh), "{file}");
    }
    let analysed = binary(&["analyse", s(&out), "--out", s(&dir.path().join("analysis")), "--quiet"], "2");
    assert!(analysed.status.success(), "{}", stderr(&analysed));
}

#[test]
fn a_policies_file_whose_tasks_were_swapped_is_refused_by_render_and_export_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    assert!(replay(&run.join("evolve.mcap"), &[], "2").status.success());
    let mut file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policies.json")).unwrap()).unwrap();
    let policies = file["policies"].as_array_mut().unwrap();
    let (first, second) = (policies[0]["task"].clone(), policies[1]["task"].clone());
    (policies[0]["task"], policies[1]["task"]) = (second, first);
    let swapped = dir.path().join("swapped.json");
    std::fs::write(&swapped, serde_json::to_string(&file).unwrap()).unwrap();
    let said = "policy 0 (acrobot:A): its network takes 4 inputs and gives 2 outputs, but task `acrobot:A` has 6 observations and takes 3 outputs";
    let rendered = binary(&["render", s(&swapped), "--seed", "1", "--task", "cartpole:B", "--quiet"], "2");
    assert_eq!(rendered.status.code(), Some(1), "{}", stderr(&rendered));
    assert!(stderr(&rendered).contains(said), "{}", stderr(&rendered));
    let exported = binary(&["export", s(&swapped), "--out", s(&dir.path().join("export"))], "2");
    assert_eq!(exported.status.code(), Some(1), "{}", stderr(&exported));
    assert!(stderr(&exported).contains(said), "{}", stderr(&exported));
}

#[test]
fn tables_rewritten_by_pandas_or_pyarrow_read_to_the_same_analysis_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let run = evolved(dir.path());
    assert!(replay(&run.join("evolve.mcap"), &[], "2").status.success());
    let out = dir.path().join("out");
    let read = |root: &Path, what: &str| -> (Vec<u8>, Vec<u8>) {
        let analysis = dir.path().join(format!("analysis-{what}"));
        let analysed = binary(&["analyse", s(root), "--out", s(&analysis), "--quiet"], "2");
        assert!(analysed.status.success(), "{what}: {}", stderr(&analysed));
        let run = root.join("mixed/run-0");
        let rendered = binary(&["render", s(&run), "--task", "acrobot:A", "--quiet"], "2");
        assert!(rendered.status.success(), "{what}: {}", stderr(&rendered));
        let svg = std::fs::read_dir(&run)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|e| e == "svg"))
            .unwrap();
        let picture = std::fs::read(&svg).unwrap();
        std::fs::remove_file(svg).unwrap();
        (std::fs::read(analysis.join("test-returns.csv")).unwrap(), picture)
    };
    let original = read(&out, "original");
    for mode in ["pandas", "large", "lz4"] {
        let copy = dir.path().join(mode);
        common::copy_tree(&out, &copy);
        run_python("rewrite_tables.py", &[&copy.join("mixed/run-0"), Path::new(mode)]);
        assert!(read(&copy, mode) == original, "{mode}: other test returns or another picture");
    }
}
