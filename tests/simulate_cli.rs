//! `mfea-rl simulate` through the real binary: Gymnasium's trajectories reproduced end to end,
//! safe output files, and errors that name the line and field.

use crate::common;

use common::{golden_dir, golden_lines, mfea_rl, parse_output_line, stderr};

#[test]
fn simulate_reproduces_the_golden_trajectories_through_the_real_binary() {
    let input = golden_dir().join("classic-control.in.jsonl");
    let output = mfea_rl(&["simulate", input.to_str().unwrap()], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let ours: Vec<_> = String::from_utf8_lossy(&output.stdout).lines().map(parse_output_line).collect();
    let expected: Vec<_> =
        golden_lines("classic-control.expected.jsonl").iter().map(|l| parse_output_line(l)).collect();
    assert_eq!(ours.len(), expected.len());
    for (ours, expected) in ours.iter().zip(&expected) {
        assert_eq!(ours, expected, "trajectory {}", expected.0);
    }
    assert!(stderr(&output).contains(&format!("simulated {} trajectories", expected.len())));
}

#[test]
fn simulate_reads_standard_input_and_stops_at_the_episode_cap() {
    let line = r#"{"traj_id": "capped", "env": "cartpole", "initial_state": [0, 0, 0, 0], "actions": [1, 0, 1, 0, 1], "max_steps": 3}"#;
    let output = mfea_rl(&["simulate"], line);
    assert!(output.status.success(), "{}", stderr(&output));
    let (id, steps) = parse_output_line(String::from_utf8(output.stdout).unwrap().trim());
    assert_eq!(id, "capped");
    assert_eq!(steps.len(), 3);
    assert!(steps[2].truncated && !steps[1].truncated);
    assert_eq!(steps.iter().map(|s| s.t).collect::<Vec<_>>(), [1, 2, 3]);
}

#[test]
fn simulate_writes_its_out_file_and_never_overwrites_it_without_force() {
    let dir = tempfile::tempdir().unwrap();
    // Into a folder (created), named after the input: standard input here.
    let folder = dir.path().join("nested");
    let out = folder.join("simulated.jsonl");
    let line = r#"{"traj_id": "p", "env": "pendulum:D", "params": {}, "initial_state": [3.0, 0.5], "actions": [9.5, -1.25]}"#;
    let first = mfea_rl(&["simulate", "-", "--out", folder.to_str().unwrap()], line);
    assert!(first.status.success(), "{}", stderr(&first));
    let written = std::fs::read_to_string(&out).unwrap();
    assert_eq!(parse_output_line(written.trim()).1.len(), 2);

    let again = mfea_rl(&["simulate", "--out", folder.to_str().unwrap()], line);
    assert_eq!(again.status.code(), Some(1));
    assert!(
        stderr(&again).contains("simulated.jsonl already exists; pass --force to overwrite it"),
        "{}",
        stderr(&again)
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), written);

    let forced = mfea_rl(&["simulate", "--out", folder.to_str().unwrap(), "--force"], line);
    assert!(forced.status.success(), "{}", stderr(&forced));
    // A file's output is named after it.
    let input = dir.path().join("pendulum-check.jsonl");
    std::fs::write(&input, line).unwrap();
    let named =
        mfea_rl(&["simulate", input.to_str().unwrap(), "--out", folder.to_str().unwrap(), "--quiet"], "");
    assert!(named.status.success() && stderr(&named).is_empty(), "{}", stderr(&named));
    assert!(folder.join("pendulum-check.simulated.jsonl").exists());
}

#[test]
fn a_failed_simulation_leaves_no_out_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let good = r#"{"traj_id": "ok", "env": "acrobot", "initial_state": [0, 0, 0, 0], "actions": [0]}"#;
    let output =
        mfea_rl(&["simulate", "--out", dir.path().to_str().unwrap()], &format!("{good}\nnot json\n"));
    assert_eq!(output.status.code(), Some(1));
    assert!(!dir.path().join("simulated.jsonl").exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "a temporary file was left behind");
}

#[test]
fn malformed_lines_are_reported_with_their_line_number_and_field() {
    let ok = r#"{"traj_id": "ok", "env": "cartpole", "initial_state": [0, 0, 0, 0], "actions": [0]}"#;
    let cases = [
        (r#"{"traj_id": "a", "env": "cartpole", "#, "<stdin> line 2: EOF while parsing"),
        (
            r#"{"traj_id": "a", "env": "cartpole", "initial_state": [0,0,0,0], "actions": [], "foo": 1}"#,
            "unknown field `foo`",
        ),
        (r#"{"traj_id": "a", "initial_state": [0,0,0,0], "actions": []}"#, "missing field `env`"),
        (
            r#"{"traj_id": "a", "env": "cartpol", "initial_state": [0,0,0,0], "actions": []}"#,
            "line 2: field `env`: unknown environment `cartpol`; did you mean `cartpole`? (the forms of a task: ENV[:PRESET][(NAME=VALUE, ...)] with ENV one of cartpole, acrobot, pendulum, mountaincar, mountaincar_continuous; cec17:PROBLEM:TASK, a CEC 2017 function; gymnasium:ID in a pipeline file, a Gymnasium task)",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole:E", "initial_state": [0,0,0,0], "actions": []}"#,
            "field `env`: unknown preset `E` for cartpole (known: A, B, C, D)",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "params": {"lenght": 0.5}, "initial_state": [0,0,0,0], "actions": []}"#,
            "field `params`: unknown cartpole parameter `lenght` (known: length, gravity,",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "params": {"length": -0.5}, "initial_state": [0,0,0,0], "actions": []}"#,
            "field `params`: cartpole parameter `length` must be a number in [0.01, 100], got -0.5",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "initial_state": [0,0,0], "actions": []}"#,
            "field `initial_state`: cartpole state has 4 components (x, x_dot, theta, theta_dot), got 3",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "initial_state": [0,0,0,0], "actions": [1, 2]}"#,
            "field `actions[1]`: cartpole actions are the integers 0 and 1, got 2",
        ),
        (
            r#"{"traj_id": "a", "env": "acrobot", "initial_state": [0,0,0,0], "actions": [1.5]}"#,
            "field `actions[0]`: acrobot actions are the integers 0, 1 and 2, got 1.5",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "initial_state": [0,0,0,0], "actions": [-1]}"#,
            "cartpole actions are the integers 0 and 1, got -1",
        ),
        (
            r#"{"traj_id": "a", "env": "pendulum", "initial_state": [0,0], "actions": [1], "max_steps": 0}"#,
            "field `max_steps`: must be at least 1",
        ),
        (
            r#"{"traj_id": "a", "env": "cartpole", "initial_state": [0,0,1e308,1e308], "actions": [1,1,1]}"#,
            "line 2: cartpole: the state became non-finite",
        ),
    ];
    for (bad, expected) in cases {
        let output = mfea_rl(&["simulate"], &format!("{ok}\n{bad}\n"));
        assert_eq!(output.status.code(), Some(1), "for {bad}: {}", stderr(&output));
        let message = stderr(&output);
        assert!(message.contains(expected), "for {bad}\nexpected: {expected}\ngot: {message}");
        assert!(message.contains("line 2"), "{message}");
    }
}

#[test]
fn a_missing_input_file_is_named_in_the_error() {
    let output = mfea_rl(&["simulate", "/nonexistent/trajectories.jsonl"], "");
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr(&output).contains("cannot open input `/nonexistent/trajectories.jsonl`"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn verify_math_finds_the_four_lane_functions_equal_to_libm_or_says_why_they_are_off() {
    let out = mfea_rl(&["verify-math", "--inputs", "200000", "--seed", "3"], "");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        assert!(
            stdout.contains("compared 200000 inputs") && stdout.contains(": 0 differ from libm"),
            "{stdout}"
        );
    } else {
        assert!(stderr.contains("the four-lane math is off on this machine"), "{stderr}");
    }
}
