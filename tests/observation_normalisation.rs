//! Observation normalisation (`normalise_observations`): evolution on Gymnasium tasks whose
//! policies read their observations through the running statistics of the run's observations.
//! The statistics are in the log; replay, `policies.json`, real Gymnasium and an exported ONNX
//! model all apply the normaliser a policy was evaluated with, to the same returns; the log is
//! the same on one and two threads and after a resume; built-in tasks and mfea-dql refuse it.

use crate::common;

use mfea_rl::log::read_log;

use common::{
    bridged, bridged_pipeline, complete_generations, gymnasium_script, messages, mfea_rl, run_python, s,
    stderr, write_pipeline,
};

const NORMALISED: &str = r#"
name = "normalised"
seed = 5
[defaults]
episodes = 3
max_steps = 100
test_episodes = 3
runs = 1
hidden = [8]
shared_layers = 1
population = 8
generations = 4
normalise_observations = true
[[experiment]]
name = "mfea"
tasks = ["gymnasium:CartPole-v1", "gymnasium:Pendulum-v1"]
[[experiment]]
name = "amfea"
tasks = ["gymnasium:Acrobot-v1", "gymnasium:Pendulum-v1"]
algorithm = "amfea"
observation_clip = 3.0
"#;

#[test]
fn normalised_policies_replay_and_run_in_gymnasium_and_onnx_runtime_to_the_same_returns() {
    let dir = tempfile::tempdir().unwrap();
    let out = bridged_pipeline(dir.path(), "normalised.toml", NORMALISED);
    for (experiment, clip) in [("mfea", 5.0), ("amfea", 3.0)] {
        let run = out.join(experiment).join("run-0");
        let verified = bridged(&["replay", "--verify", "--force", s(&run.join("evolve.mcap"))], &[]);
        assert!(verified.status.success(), "{experiment}: {}", stderr(&verified));

        let inspected = bridged(&["inspect", s(&run.join("evolve.mcap"))], &[]);
        let said = String::from_utf8_lossy(&inspected.stdout).into_owned();
        assert!(said.contains(&format!("observations normalised (clip {clip})")), "{experiment}: {said}");

        // The Python mcap reader alone reads the statistics as we do, and the normaliser from them.
        let log = read_log(run.join("evolve.mcap")).unwrap();
        let outside: serde_json::Value =
            serde_json::from_str(&run_python("check_evolve_log.py", &[&run.join("evolve.mcap")])).unwrap();
        let (generation, stats) = log.observations.last().unwrap();
        let last = &outside["last_observations"];
        assert_eq!(last["generation"], *generation, "{experiment}");
        for (task, stats) in stats.iter().enumerate() {
            assert_eq!(last["count"][task], stats.count, "{experiment}");
            let normaliser = stats.normaliser(clip as f32).unwrap();
            let mean: Vec<f32> = serde_json::from_value(last["mean"][task].clone()).unwrap();
            let std: Vec<f32> = serde_json::from_value(last["std"][task].clone()).unwrap();
            assert_eq!((mean, std), (normaliser.mean, normaliser.std), "{experiment} task {task}");
        }

        let policies: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("policies.json")).unwrap()).unwrap();
        // A reader of format 1 would feed raw observations to these networks: it must refuse.
        assert_eq!(policies["format"], "mfea-rl/policies/2", "{experiment}");
        let normalisers: Vec<&serde_json::Value> = policies["policies"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|p| p.get("observation_normaliser"))
            .collect();
        assert!(!normalisers.is_empty(), "{experiment}: no best policy came after generation 0");
        for n in &normalisers {
            assert_eq!(n["clip"], clip, "{experiment}");
            assert!(n["std"].as_array().unwrap().iter().all(|s| s.as_f64().unwrap() >= 0.1), "{n}");
        }

        // Real Gymnasium, from the JSON weights and from sequential ONNX models, reproduces every
        // one of replay's test episodes.
        let models = dir.path().join(format!("onnx-{experiment}"));
        let exported = mfea_rl(&["export", s(&run), "--out", s(&models), "--arithmetic", "sequential"], "");
        assert!(exported.status.success(), "{}", stderr(&exported));
        for extra in [vec![], vec!["--onnx", s(&models)]] {
            for policy in gymnasium_script(&run.join("policies.json"), &extra) {
                assert_eq!(policy["reproduced"], 3, "{experiment} {extra:?}: {policy}");
            }
        }
    }
}

#[test]
fn a_normalised_runs_log_is_the_same_on_one_and_two_threads_and_after_a_resume() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "normalised.toml", NORMALISED);
    let evolve = |out: &std::path::Path, threads: &str, extra: &[&str]| {
        let mut args = vec!["evolve", s(&pipeline), "--out", s(out), "--quiet", "--experiment", "mfea"];
        args.extend_from_slice(extra);
        bridged(&args, &[("RAYON_NUM_THREADS", threads), ("MFEA_RL_GYM_WORKERS", threads)])
    };
    let logs: Vec<_> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.path().join(format!("threads-{threads}"));
            let ran = evolve(&out, threads, &[]);
            assert!(ran.status.success(), "{}", stderr(&ran));
            messages(&out.join("mfea/run-0/evolve.mcap"))
        })
        .collect();
    assert!(logs[0] == logs[1], "the log depends on the thread count");
    let statistics = logs[0].iter().filter(|m| m.0 == "/observations").count();
    assert_eq!(statistics, 5, "one /observations message per generation, 0 to 4");

    // Cut after each chunk (a chunk closes every generation), the run resumes from the
    // statistics of its last complete generation to the uninterrupted log.
    let log = dir.path().join("threads-1/mfea/run-0/evolve.mcap");
    let bytes = std::fs::read(&log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let mut resumed_mid_run = 0;
    for chunk in &summary.chunk_indexes {
        let cut = (chunk.chunk_start_offset + chunk.chunk_length) as usize;
        let out = dir.path().join(format!("cut-{cut}"));
        let run = out.join("mfea/run-0");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("evolve.mcap.partial"), &bytes[..cut]).unwrap();
        resumed_mid_run += usize::from(complete_generations(&run.join("evolve.mcap.partial")) > 0);
        let resumed = evolve(&out, "2", &["--resume"]);
        assert!(resumed.status.success(), "cut at {cut}: {}", stderr(&resumed));
        assert!(messages(&run.join("evolve.mcap")) == logs[0], "cut at {cut}: not the uninterrupted log");
    }
    assert!(resumed_mid_run >= 3, "{resumed_mid_run} cuts resumed mid-run");
}

#[test]
fn normalisation_is_refused_on_built_in_tasks_and_under_mfea_dql() {
    let dir = tempfile::tempdir().unwrap();
    let builtin = "name = \"n\"\nseed = 1\n[defaults]\nnormalise_observations = true\n\
                   [[experiment]]\nname = \"e\"\ntasks = [\"gymnasium:CartPole-v1\", \"cartpole:A\"]\n";
    let pipeline = write_pipeline(dir.path(), "builtin.toml", builtin);
    let refused = bridged(&["plan", s(&pipeline), "--shards", "1"], &[]);
    assert!(!refused.status.success());
    let said = stderr(&refused);
    assert!(said.contains("normalise_observations") && said.contains("cartpole:A"), "{said}");
    assert!(said.contains("Gymnasium tasks only"), "{said}");

    let hybrid = "name = \"n\"\nseed = 1\n[[experiment]]\nname = \"e\"\nalgorithm = \"mfea-dql\"\n\
                  normalise_observations = true\ntasks = [\"gymnasium:CartPole-v1\"]\n";
    let pipeline = write_pipeline(dir.path(), "hybrid.toml", hybrid);
    let refused = bridged(&["plan", s(&pipeline), "--shards", "1"], &[]);
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("normalise_observations"), "{}", stderr(&refused));

    let clip = "name = \"n\"\nseed = 1\n[[experiment]]\nname = \"e\"\nnormalise_observations = true\n\
                observation_clip = -1.0\ntasks = [\"gymnasium:CartPole-v1\"]\n";
    let pipeline = write_pipeline(dir.path(), "clip.toml", clip);
    let refused = bridged(&["plan", s(&pipeline), "--shards", "1"], &[]);
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("observation_clip") && stderr(&refused).contains("-1"),
        "{}",
        stderr(&refused)
    );
}
