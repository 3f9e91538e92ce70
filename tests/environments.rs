//! The registry's environments beyond the paper's three: the mountain cars through every stage
//! (evolve, replay --verify, analyse), their Parquet columns read by pyarrow, and task
//! specifications and errors that come from the registry.

use crate::common;

use common::{mfea_rl, run_python, stderr, write_pipeline};
use mfea_rl::env::{EnvKind, TaskSpec};

const CARS: &str = r#"
name = "cars"
seed = 4
[defaults]
population = 16
generations = 4
episodes = 3
test_episodes = 3
runs = 1
weight_range = [-10.0, 10.0]
[[experiment]]
name = "car-cartpole"
tasks = ["mountaincar:B", "cartpole:A"]
[[experiment]]
name = "continuous"
tasks = ["mountaincar_continuous:C", { env = "mountaincar_continuous", power = 0.002 }]
"#;

#[test]
fn the_mountain_cars_run_through_every_stage_and_replay_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "cars.toml", CARS);
    let out = dir.path().join("out");
    let ran =
        mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    for experiment in ["car-cartpole", "continuous"] {
        let log = out.join(experiment).join("run-0/evolve.mcap");
        let verified = mfea_rl(&["replay", "--verify", "--force", log.to_str().unwrap()], "");
        assert!(verified.status.success(), "{experiment}: {}", stderr(&verified));
        assert!(stderr(&verified).contains("verified"), "{}", stderr(&verified));
    }
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("| car-cartpole | mountaincar:B | 2 |"), "{tables}");
    assert!(tables.contains("| continuous | mountaincar_continuous(power=0.002) | 2 |"), "{tables}");

    // Every step's two observation and two state components are in the table, beside the
    // widest built-in environment's columns.
    let run = out.join("continuous/run-0");
    let summary: serde_json::Value =
        serde_json::from_str(&run_python("check_replay_tables.py", &[&run])).unwrap();
    let columns: Vec<&str> =
        summary["trajectory_columns"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    let widest = EnvKind::ALL.iter().map(|k| k.obs_dim()).max().unwrap();
    for i in 0..widest {
        assert!(columns.contains(&format!("obs_{i}").as_str()), "obs_{i} missing: {columns:?}");
    }
    assert_eq!(summary["mismatched_episodes"], 0);
    assert_eq!(summary["episode_rows"], 6);
}

#[test]
fn task_errors_list_what_the_registry_knows() {
    let unknown = TaskSpec::parse("mountaincar:E").unwrap_err().to_string();
    assert_eq!(unknown, "unknown preset `E` for mountaincar (known: A, B, C, D)");
    let range = TaskSpec::parse("mountaincar_continuous(power=2)").unwrap_err().to_string();
    assert_eq!(range, "mountaincar_continuous parameter `power` must be a number in [0.00001, 0.1], got 2");
    let param = TaskSpec::parse("mountaincar(torque=1)").unwrap_err().to_string();
    assert_eq!(
        param,
        "unknown mountaincar parameter `torque` (known: force, gravity, max_speed, goal_position, goal_velocity)"
    );
    let env = TaskSpec::parse("lunarlander").unwrap_err().to_string();
    let names: Vec<&str> = EnvKind::ALL.iter().map(|k| k.name()).collect();
    assert!(env.contains(&names.join(", ")), "{env}");
}

#[test]
fn simulate_refuses_a_mountain_car_action_it_cannot_take() {
    let line = r#"{"traj_id": "m", "env": "mountaincar", "initial_state": [-0.5, 0], "actions": [1, 3]}"#;
    let output = mfea_rl(&["simulate"], line);
    assert!(!output.status.success());
    assert!(
        stderr(&output)
            .contains("field `actions[1]`: mountaincar actions are the integers 0, 1 and 2, got 3"),
        "{}",
        stderr(&output)
    );
    let line =
        r#"{"traj_id": "c", "env": "mountaincar_continuous", "initial_state": [-0.5, 0], "actions": [2.5]}"#;
    let output = mfea_rl(&["simulate"], line);
    assert!(output.status.success(), "{}", stderr(&output));
    let steps: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    // Clipped to a force of 1 for the dynamics, unclipped in the reward: -(2.5^2) * 0.1.
    assert_eq!(steps["steps"][0]["reward"], -0.625);
}
