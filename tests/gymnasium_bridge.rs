//! Gymnasium environments through the worker bridge: a pipeline with a Gymnasium task through
//! every stage (evolve, replay --verify, analyse, resume after a worker died), the same bits on
//! any number of workers, clear errors before anything runs, a hung worker stopped by the
//! timeout, and the worker script's own tests. The workers run the outside-tools venv's Python
//! (Gymnasium, Box2D for LunarLander) and `tests/python/mfea_rl_test_envs.py`, environments
//! that misbehave on purpose.

use crate::common;

use std::path::Path;
use std::process::Command;

use common::{bridged, bridged_pipeline, messages, outside_python, run_python, s, stderr, write_pipeline};

const BRIDGE: &str = r#"
name = "bridge"
seed = 8
[defaults]
population = 12
generations = 3
episodes = 4
test_episodes = 3
runs = 1
[[experiment]]
name = "gym-and-ours"
tasks = ["gymnasium:CartPole-v1", "cartpole:A"]
[[experiment]]
name = "lander"
tasks = [{ env = "gymnasium", id = "LunarLander-v3", kwargs = { continuous = true } }, "gymnasium:LunarLander-v3"]
max_steps = 60
"#;

#[test]
fn a_gymnasium_task_runs_through_every_stage_and_replays_verified() {
    let dir = tempfile::tempdir().unwrap();
    let out = bridged_pipeline(dir.path(), "bridge.toml", BRIDGE);
    for experiment in ["gym-and-ours", "lander"] {
        let log = out.join(experiment).join("run-0/evolve.mcap");
        let verified = bridged(&["replay", "--verify", "--force", s(&log)], &[]);
        assert!(verified.status.success(), "{experiment}: {}", stderr(&verified));
        assert!(stderr(&verified).contains("verified"), "{}", stderr(&verified));
    }
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("| gym-and-ours | gymnasium:CartPole-v1 | 2 |"), "{tables}");
    assert!(tables.contains("| lander | gymnasium:LunarLander-v3(continuous=true) | 2 |"), "{tables}");

    // Reading a log never needs Python: inspect works with none.
    let log = out.join("lander/run-0/evolve.mcap");
    let inspected = bridged(&["inspect", s(&log)], &[("MFEA_RL_PYTHON", "/nonexistent/python")]);
    assert!(inspected.status.success(), "{}", stderr(&inspected));

    // LunarLander's 8 observations and the continuous lander's 2 action components are columns.
    let summary: serde_json::Value =
        serde_json::from_str(&run_python("check_replay_tables.py", &[&out.join("lander/run-0")])).unwrap();
    let columns: Vec<&str> =
        summary["trajectory_columns"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    for column in ["obs_7", "action_discrete", "action_continuous", "action_continuous_1"] {
        assert!(columns.contains(&column), "{column} missing: {columns:?}");
    }
    assert!(!columns.contains(&"obs_8"), "{columns:?}");
    assert_eq!(summary["mismatched_episodes"], 0);
    let policies: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("lander/run-0/policies.json")).unwrap())
            .unwrap();
    let first = &policies["policies"][0];
    assert_eq!(
        (first["env"].as_str(), first["gymnasium_id"].as_str()),
        (Some("gymnasium"), Some("LunarLander-v3"))
    );
    assert_eq!(first["params"]["continuous"], true);
}

#[test]
fn a_gymnasium_run_is_the_same_on_one_worker_and_on_three() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "bridge.toml", BRIDGE);
    let logs: Vec<_> = ["1", "3"]
        .iter()
        .map(|workers| {
            let out = dir.path().join(format!("out-{workers}"));
            let args = ["evolve", s(&pipeline), "--out", s(&out), "--quiet", "--experiment", "gym-and-ours"];
            let ran = bridged(&args, &[("MFEA_RL_GYM_WORKERS", workers)]);
            assert!(ran.status.success(), "{}", stderr(&ran));
            let log = out.join("gym-and-ours/run-0/evolve.mcap");
            (messages(&log), std::fs::read(&log).unwrap())
        })
        .collect();
    assert!(logs[0].0 == logs[1].0, "the log's messages depend on the number of workers");
    assert!(logs[0].1 == logs[1].1, "the log's bytes depend on the number of workers");
}

/// CartPole until `trap` counts its resets down to zero; then the reset dies, hangs or raises.
fn trapped(trap: &Path, mode: &str) -> String {
    format!(
        "name = \"trap\"\nseed = 3\n[defaults]\npopulation = 10\ngenerations = 6\nepisodes = 4\n\
         test_episodes = 3\nruns = 1\n[[experiment]]\nname = \"t\"\ntasks = [{{ env = \"gymnasium\", \
         id = \"mfea_rl_test_envs:Trapped-v0\", kwargs = {{ trap = \"{}\", mode = \"{mode}\" }} }}, \"cartpole:A\"]\n",
        trap.display()
    )
}

#[test]
fn a_worker_that_dies_stops_the_run_naming_the_episode_and_resume_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let trap = dir.path().join("trap.count");
    let pipeline = write_pipeline(dir.path(), "trap.toml", &trapped(&trap, "die"));
    let (reference, out) = (dir.path().join("reference"), dir.path().join("out"));
    let evolve = |out: &Path, extra: &[&str]| {
        let mut args = vec!["evolve", s(&pipeline), "--out", s(out), "--quiet"];
        args.extend_from_slice(extra);
        bridged(&args, &[])
    };
    assert!(evolve(&reference, &[]).status.success());
    // 100 resets in, during the second generation, a worker dies.
    std::fs::write(&trap, "100").unwrap();
    let died = evolve(&out, &[]);
    assert_eq!(died.status.code(), Some(1), "{}", stderr(&died));
    let text = stderr(&died);
    assert!(
        text.contains("Gymnasium task `gymnasium:mfea_rl_test_envs:Trapped-v0(mode=\"die\", trap=")
            && text.contains(", episode ")
            && text.contains("the worker exited (exit status: 3)"),
        "{text}"
    );
    // Which run of the pipeline it stopped, and where its files are.
    assert!(text.contains(&format!("(experiment `t` run 0, in `{}`)", s(&out.join("t/run-0")))), "{text}");
    assert!(out.join("t/run-0/evolve.mcap.partial").exists());
    let resumed = evolve(&out, &["--resume"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert!(
        messages(&out.join("t/run-0/evolve.mcap")) == messages(&reference.join("t/run-0/evolve.mcap")),
        "the resumed run differs from the uninterrupted one"
    );
}

#[test]
fn a_worker_that_hangs_is_stopped_after_the_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let trap = dir.path().join("trap.count");
    std::fs::write(&trap, "30").unwrap();
    let pipeline = write_pipeline(dir.path(), "trap.toml", &trapped(&trap, "hang"));
    let out = dir.path().join("out");
    let started = std::time::Instant::now();
    let hung =
        bridged(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], &[("MFEA_RL_GYM_TIMEOUT", "1.5")]);
    assert_eq!(hung.status.code(), Some(1), "{}", stderr(&hung));
    assert!(
        stderr(&hung).contains("the worker did not answer within 1.5 s (MFEA_RL_GYM_TIMEOUT)"),
        "{}",
        stderr(&hung)
    );
    assert!(started.elapsed().as_secs() < 30, "{:?}", started.elapsed());
}

#[test]
fn what_is_missing_is_named_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let task = |task: &str| {
        let text = format!("name = \"e\"\nseed = 1\n[[experiment]]\nname = \"x\"\ntasks = [{task}]\n");
        write_pipeline(dir.path(), "e.toml", &text)
    };
    // A Python without site packages has no Gymnasium.
    let no_gymnasium = dir.path().join("python-without-gymnasium");
    std::fs::write(&no_gymnasium, format!("#!/bin/sh\nexec '{}' -S \"$@\"\n", outside_python().display()))
        .unwrap();
    std::process::Command::new("chmod").arg("+x").arg(&no_gymnasium).status().unwrap();
    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], &'a str);
    let cases: [Case; 6] = [
        (
            "\"gymnasium:CartPole-v1\"",
            &[("MFEA_RL_PYTHON", "/nonexistent/python")],
            "cannot start Python `/nonexistent/python`",
        ),
        (
            "\"gymnasium:CartPole-v1\"",
            &[("MFEA_RL_PYTHON", no_gymnasium.to_str().unwrap())],
            "cannot import gymnasium",
        ),
        (
            "\"gymnasium:NoSuchEnv-v9\"",
            &[],
            "Environment `NoSuchEnv` doesn't exist. (not a registered Gymnasium id",
        ),
        ("\"gymnasium:mfea_rl_test_envs:NeedsExtra-v0\"", &[], "pip install \"gymnasium[box2d]\""),
        (
            "{ env = \"gymnasium\", id = \"FrozenLake-v1\" }",
            &[],
            "observation space Discrete(16) is not a Box",
        ),
        (
            "{ env = \"gymnasium\", id = \"CartPole-v1\", steps = 3 }",
            &[],
            "a Gymnasium task takes `id` and `kwargs`, not `steps`",
        ),
    ];
    for (spec, vars, expected) in cases {
        let pipeline = task(spec);
        let failed = bridged(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], vars);
        assert_eq!(failed.status.code(), Some(1), "{spec}: {}", stderr(&failed));
        let text = stderr(&failed);
        assert!(text.contains("e.toml line 5: task: ") && text.contains(expected), "{spec}: {text}");
        assert!(!out.exists(), "{spec}: something ran");
    }
    let bad = bridged(
        &["evolve", s(&task("\"gymnasium:CartPole-v1\"")), "--out", s(&out)],
        &[("MFEA_RL_GYM_WORKERS", "0")],
    );
    assert!(stderr(&bad).contains("setting `MFEA_RL_GYM_WORKERS` must be"), "{}", stderr(&bad));
    for timeout in ["1e-300", "0", "-1", "1e7", "inf", "soon"] {
        let bad = bridged(
            &["evolve", s(&task("\"gymnasium:CartPole-v1\"")), "--out", s(&out)],
            &[("MFEA_RL_GYM_TIMEOUT", timeout)],
        );
        let said = stderr(&bad);
        assert_eq!(bad.status.code(), Some(1), "{timeout}: {said}");
        assert!(
            said.contains(&format!(
                "setting `MFEA_RL_GYM_TIMEOUT` must be seconds from 0.001 to 1000000, got {timeout}"
            )),
            "{timeout}: {said}"
        );
    }
}

#[test]
fn a_run_that_failed_before_its_first_generation_is_replaced_by_the_corrected_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let trap = dir.path().join("trap.count");
    std::fs::write(&trap, "2").unwrap();
    let pipeline = write_pipeline(dir.path(), "trap.toml", &trapped(&trap, "die"));
    let out = dir.path().join("out");
    let died = bridged(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    assert_eq!(died.status.code(), Some(1), "{}", stderr(&died));
    let partial = out.join("t/run-0/evolve.mcap.partial");
    assert!(partial.exists());
    assert_eq!(common::complete_generations(&partial), 0);
    // The user corrects the pipeline (another setting, so another run): its partial log holds no
    // complete generation, so it is replaced, and the user is told.
    let corrected = write_pipeline(
        dir.path(),
        "trap.toml",
        &trapped(&trap, "die").replace("generations = 6", "generations = 2"),
    );
    std::fs::write(&trap, "1000000").unwrap();
    let ran = bridged(&["pipeline", s(&corrected), "--out", s(&out)], &[]);
    let said = stderr(&ran);
    assert!(ran.status.success(), "{said}");
    assert!(
        said.contains("had no complete generation of another run") && said.contains("it is replaced"),
        "{said}"
    );
    assert!(out.join("t/run-0/evolve.mcap").exists());
}

#[test]
fn the_worker_scripts_own_tests_pass() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let output =
        Command::new(outside_python()).arg(root.join("tests/python/test_gym_worker.py")).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
}

const EVERY_KIND: &str = r#"
name = "kinds"
seed = 4
[defaults]
population = 12
generations = 2
episodes = 2
max_steps = 80
test_episodes = 2
runs = 1
[[experiment]]
name = "builtin"
tasks = ["mountaincar:A", "mountaincar_continuous:B", "acrobot:A", "pendulum:D", "cartpole:C"]
[[experiment]]
name = "bridged"
tasks = ["gymnasium:CartPole-v1", "gymnasium:MountainCarContinuous-v0", { env = "gymnasium", id = "Pendulum-v1", kwargs = { g = 9.81 } }]
[[experiment]]
name = "learned"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 300
eval_every = 150
"#;

#[test]
fn the_gymnasium_script_runs_every_kind_of_policy_a_policies_file_holds() {
    let dir = tempfile::tempdir().unwrap();
    let out = bridged_pipeline(dir.path(), "kinds.toml", EVERY_KIND);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysis/run_policy_gymnasium.py");
    for experiment in ["builtin", "bridged", "learned"] {
        let policies = out.join(experiment).join("run-0/policies.json");
        let document: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&policies).unwrap()).unwrap();
        let tasks: Vec<&str> =
            document["policies"].as_array().unwrap().iter().map(|p| p["task"].as_str().unwrap()).collect();
        let output = Command::new(outside_python()).arg(&script).arg(&policies).arg("3").output().unwrap();
        assert!(output.status.success(), "{experiment}: {}", String::from_utf8_lossy(&output.stderr));
        let lines: Vec<serde_json::Value> = String::from_utf8(output.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let ran: Vec<&str> = lines.iter().map(|l| l["task"].as_str().unwrap()).collect();
        assert_eq!(ran, tasks, "{experiment}: one line per policy, in order");
        for line in &lines {
            assert!(line["gymnasium_mean"].as_f64().is_some_and(f64::is_finite), "{experiment}: {line}");
            assert_eq!(line["episodes"], 3, "{line}");
        }
    }
}

#[test]
fn sequential_transfer_takes_a_gymnasium_task_as_its_source() {
    let dir = tempfile::tempdir().unwrap();
    let text = r#"
name = "source"
seed = 2
[defaults]
population = 10
generations = 4
episodes = 2
max_steps = 60
runs = 1
[[experiment]]
name = "from-gym"
tasks = ["cartpole:A", { env = "gymnasium", id = "CartPole-v1", kwargs = { sutton_barto_reward = true } }]
algorithm = "sequential-transfer"
source = "gymnasium:CartPole-v1(sutton_barto_reward=true)"
"#;
    let pipeline = write_pipeline(dir.path(), "source.toml", text);
    let out = dir.path().join("out");
    let ran = bridged(&["evolve", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    let log = mfea_rl::log::read_log(out.join("from-gym/run-0/evolve.mcap")).unwrap();
    match &log.header.settings.mfea().unwrap().algorithm {
        mfea_rl::mfea::Algorithm::SequentialTransfer(o) => assert_eq!(o.source, 1, "the Gymnasium task"),
        other => panic!("{other:?}"),
    }
    // A Gymnasium source that is not a task of the experiment is named with the tasks it could be.
    let wrong = write_pipeline(dir.path(), "wrong.toml", &text.replace("(sutton_barto_reward=true)\"", "\""));
    let refused = bridged(&["evolve", s(&wrong), "--out", s(&dir.path().join("w")), "--quiet"], &[]);
    assert_eq!(refused.status.code(), Some(1));
    let said = stderr(&refused);
    assert!(said.contains("line 14: `source` `gymnasium:CartPole-v1` is not a task of `from-gym`"), "{said}");
    assert!(!said.contains("give it in a pipeline file"), "{said}");
}

#[test]
fn bench_bridge_accounts_for_a_workers_time_beside_the_plain_loop() {
    let args = [
        "bench-bridge",
        "--genomes",
        "2",
        "--episodes",
        "4",
        "--max-steps",
        "40",
        "--python-steps",
        "400",
        "--repeat",
        "1",
        "--workers",
        "1",
    ];
    let ran = bridged(&args, &[]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    let text = String::from_utf8_lossy(&ran.stdout).into_owned();
    let accounts: Vec<Vec<f64>> = text
        .lines()
        .skip_while(|l| !l.starts_with("where a worker's time goes"))
        .skip(2)
        .map(|l| l.split_whitespace().take(7).map(|v| v.trim_end_matches('%').parse().unwrap()).collect())
        .collect();
    // The evaluation on one worker and the learner's session, each with Gymnasium's own step
    // time measured inside the worker and a finite overhead over it.
    assert_eq!(accounts.len(), 2, "{text}");
    for row in &accounts {
        assert!(row[1] > 0.0 && row[6].is_finite() && row[6] > -100.0, "{text}");
    }
}

/// Every algorithm on a task whose environment gives a NaN reward, a NaN observation or an
/// infinite reward: experiments `{algorithm}-{what}`, each beside a healthy task where it takes two.
fn non_finite_pipeline() -> String {
    let mut text = String::from(
        "name = \"nonfinite\"\nseed = 2\n[defaults]\npopulation = 8\ngenerations = 3\nepisodes = 2\nmax_steps = 30\n\
         test_episodes = 3\nruns = 2\nsteps = 120\neval_every = 60\nwarmup = 20\nhidden = [8]\nshared_layers = 1\n",
    );
    let task = |what: &str, after: u32, pendulum: bool| {
        let id = if pendulum { "NonFinitePendulum-v0" } else { "NonFinite-v0" };
        format!(
            "{{ env = \"gymnasium\", id = \"mfea_rl_test_envs:{id}\", kwargs = {{ what = \"{what}\", after = {after} }} }}"
        )
    };
    // Run 1 of the observation cases meets its NaN only in later episodes of training (it
    // comes at step 12, after many episodes end): every kind of stage sees one.
    for (what, after) in [("reward", 5), ("observation", 12), ("infinity", 4)] {
        for (algorithm, pendulum, two) in [
            ("mfea", false, true),
            ("mfea2", false, true),
            ("amfea", false, true),
            ("sequential-transfer", false, true),
            ("mfea-dql", false, true),
            ("dqn", false, false),
            ("ddpg", true, false),
            ("dql-transfer", false, true),
            ("multitask-dql", false, true),
        ] {
            let tasks = match two {
                true => format!("[{}, \"cartpole:A\"]", task(what, after, pendulum)),
                false => format!("[{}]", task(what, after, pendulum)),
            };
            let source = if algorithm.ends_with("transfer") { "source = \"cartpole:A\"\n" } else { "" };
            text += &format!(
                "[[experiment]]\nname = \"{algorithm}-{what}\"\nalgorithm = \"{algorithm}\"\ntasks = {tasks}\n{source}"
            );
        }
    }
    text
}

#[test]
fn no_table_of_any_algorithm_holds_nan_or_infinity_when_an_environment_gives_them() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "nan.toml", &non_finite_pipeline());
    let out = dir.path().join("out");
    let ran = bridged(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    let said = stderr(&ran);
    assert!(ran.status.success(), "{said}");
    // Every run ended where its environment gave the value, marked as diverged, and says so.
    for what in ["reward", "observation", "infinity"] {
        for algorithm in [
            "mfea",
            "mfea2",
            "amfea",
            "sequential-transfer",
            "mfea-dql",
            "dqn",
            "ddpg",
            "dql-transfer",
            "multitask-dql",
        ] {
            let log =
                mfea_rl::log::read_log(out.join(format!("{algorithm}-{what}/run-0/evolve.mcap"))).unwrap();
            let divergence = log.divergence().unwrap_or_else(|| panic!("{algorithm}-{what} is not marked"));
            let quantity = if what == "observation" {
                "the environment's observation component 0"
            } else {
                "the environment's reward"
            };
            assert!(divergence.quantity.starts_with(quantity), "{algorithm}-{what}: {divergence}");
        }
    }
    assert!(said.contains("the environment's reward at step 5"), "{said}");
    // No table, figure or report anywhere holds a NaN or an infinity, outside the sentences that
    // say which value of the environment set a run apart.
    let mut files = Vec::new();
    let mut stack = vec![out.join("analysis")];
    while let Some(folder) = stack.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() { stack.push(path) } else { files.push(path) }
        }
    }
    assert!(files.len() > 5, "{files:?}");
    for file in &files {
        let whole = String::from_utf8_lossy(&std::fs::read(file).unwrap()).into_owned();
        let text: String =
            whole.lines().filter(|l| !l.contains("counted apart")).collect::<Vec<_>>().join("\n");
        for word in ["NaN", "nan", "inf", "Infinity"] {
            let found = text.match_indices(word).find(|(at, _)| {
                // A word of its own, not a part of one (`infinite`, `nano`, `final`).
                let before = text[..*at].chars().last().is_none_or(|c| !c.is_alphanumeric());
                let after = text[at + word.len()..].chars().next().is_none_or(|c| !c.is_alphabetic());
                before && after
            });
            if let Some((at, _)) = found {
                let around: String = text[at.saturating_sub(300)..].chars().take(400).collect();
                let _ = std::fs::copy(file, "/tmp/nan-report.html");
                panic!("{} holds {word}: {around}", file.display());
            }
        }
    }
    // The tables count every run apart: the machine-readable table says how many, per task.
    let returns = std::fs::read_to_string(out.join("analysis/test-returns.csv")).unwrap();
    assert!(returns.lines().any(|l| l.starts_with("dqn-reward,")), "{returns}");
    // A cut test has no mean in policies.json (null, as its returns are in Parquet), and the
    // log reads back.
    let run = out.join("mfea-reward/run-0");
    let policies: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("policies.json")).unwrap()).unwrap();
    let first = &policies["policies"][0];
    assert!(first["test_mean_return"].is_null() && first["training_fitness"].is_null(), "{first}");
    assert!(policies["policies"][1]["test_mean_return"].is_f64(), "the healthy task keeps its number");
    let inspected = bridged(&["inspect", s(&run.join("evolve.mcap"))], &[]);
    assert!(inspected.status.success(), "{}", stderr(&inspected));
    assert!(String::from_utf8_lossy(&inspected.stdout).contains("the environment's reward at step 5"));
}

#[test]
fn a_non_finite_observation_under_normalisation_ends_the_run_with_a_log_every_stage_reads() {
    // Non-finite observations would leave statistics no reader accepts: the step that gave one
    // ends its episode and is never counted.
    let text = "name = \"nan\"\nseed = 2\n[defaults]\npopulation = 8\ngenerations = 2\nepisodes = 2\nmax_steps = 40\nruns = 1\n\
                test_episodes = 2\n[[experiment]]\nname = \"nanobs\"\nnormalise_observations = true\ntasks = [{ env = \"gymnasium\", \
                id = \"mfea_rl_test_envs:NonFinite-v0\", kwargs = { what = \"observation\", after = 3 } }]\n";
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "nan.toml", text);
    let out = dir.path().join("out");
    let ran = bridged(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet"], &[]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    assert!(stderr(&ran).contains("observation component 0 at step 3"), "{}", stderr(&ran));
    let run = out.join("nanobs/run-0");
    assert!(run.join("evolve.mcap").exists() && !run.join("evolve.mcap.partial").exists());
    for stage in [&["inspect"][..], &["export", "--out"][..]] {
        let mut args: Vec<&str> = stage.to_vec();
        let target = dir.path().join("exported");
        if stage.len() > 1 {
            args.push(s(&target));
        }
        args.push(s(&run));
        let ran = bridged(&args, &[]);
        assert!(ran.status.success(), "{stage:?}: {}", stderr(&ran));
    }
    let table = std::fs::read_to_string(out.join("analysis/test-returns.csv")).unwrap();
    assert!(table.contains("nanobs,") && !table.contains("NaN"), "{table}");
}
