//! TensorBoard event files: written live by `--tensorboard` and from logs by `mfea-rl
//! tensorboard`, byte-identical, and read back by TensorBoard's own reader with every scalar
//! equal to the log's; and the logs themselves open in MCAP viewers (each channel's schema alone
//! decodes its messages).

use crate::common;

use std::path::Path;

use common::{mfea_rl, run_python, s, stderr, write_pipeline};

/// An MFEA, an A-MFEA (its rmp), a DQN, a DDPG and the hybrid.
const LEARNERS: &str = r#"
name = "watched"
seed = 6
[defaults]
population = 12
generations = 4
episodes = 3
max_steps = 120
runs = 1
test_episodes = 2
[[experiment]]
name = "mfea"
tasks = ["cartpole:A", "acrobot:A"]
[[experiment]]
name = "amfea"
tasks = ["cartpole:A", "cartpole:B"]
algorithm = "amfea"
[[experiment]]
name = "dqn"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 400
eval_every = 200
log_every = 5
[[experiment]]
name = "ddpg"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 400
eval_every = 200
log_every = 5
[[experiment]]
name = "hybrid"
tasks = ["cartpole:A", "pendulum:A"]
algorithm = "mfea-dql"
updates_per_generation = 20
memory_per_generation = 300
migration_period = 2
"#;

#[test]
fn live_and_offline_event_files_are_identical_and_tensorboard_reads_the_logs_values_from_them() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "watched.toml", LEARNERS);
    let (out, live, offline) = (dir.path().join("out"), dir.path().join("live"), dir.path().join("offline"));
    let ran =
        mfea_rl(&["pipeline", s(&pipeline), "--out", s(&out), "--quiet", "--tensorboard", s(&live)], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let made = mfea_rl(&["tensorboard", s(&out), "--out", s(&offline), "--quiet"], "");
    assert!(made.status.success(), "{}", stderr(&made));
    for (experiment, tag) in [
        ("mfea", "fitness/mean/acrobot:A"),
        ("amfea", "rmp/layer0/cartpole:A -> cartpole:B"),
        ("dqn", "losses/td_loss"),
        ("ddpg", "losses/actor_gradient_norm"),
        ("hybrid", "losses/critic_loss/pendulum:A"),
    ] {
        let file = Path::new(experiment).join("run-0").join(mfea_rl::log::EVENT_FILE);
        let bytes = std::fs::read(live.join(&file)).unwrap();
        assert_eq!(
            bytes,
            std::fs::read(offline.join(&file)).unwrap(),
            "{experiment}: live and offline differ"
        );
        let log = out.join(experiment).join("run-0/evolve.mcap");
        let checked: serde_json::Value =
            serde_json::from_str(&run_python("check_tensorboard.py", &[&log, &live.join(&file)])).unwrap();
        let tags = &checked["tags"];
        assert!(tags[tag].as_u64().is_some_and(|n| n > 0), "{experiment}: no {tag} in {checked}");
        assert!(tags["charts/SPS"].as_u64().is_some(), "{experiment}: {checked}");
        // What an MCAP viewer needs: each channel's schema alone decodes all its messages.
        let decoded: std::collections::BTreeMap<String, usize> =
            serde_json::from_str(&run_python("check_schemas_alone.py", &[&log])).unwrap();
        let mut written = std::collections::BTreeMap::new();
        for (topic, _, _) in common::messages(&log) {
            *written.entry(topic).or_insert(0) += 1;
        }
        assert_eq!(decoded, written, "{experiment}: messages decoded by their own schema");
    }
    // An event file is replaced only when asked.
    let again = mfea_rl(&["tensorboard", s(&out.join("dqn")), "--out", s(&offline)], "");
    assert!(!again.status.success());
    let existing = offline.join("dqn/run-0").join(mfea_rl::log::EVENT_FILE);
    assert!(
        stderr(&again)
            .contains(&format!("{} already exists; pass --force to overwrite it", existing.display())),
        "{}",
        stderr(&again)
    );
    let forced =
        mfea_rl(&["tensorboard", s(&out.join("dqn")), "--out", s(&offline), "--force", "--quiet"], "");
    assert!(forced.status.success(), "{}", stderr(&forced));
}

#[test]
fn a_resumed_runs_event_file_holds_the_whole_run_not_only_what_followed_the_resume() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "watched.toml", LEARNERS);
    let reference = dir.path().join("reference");
    let ran =
        mfea_rl(&["evolve", s(&pipeline), "--out", s(&reference), "--quiet", "--experiment", "amfea"], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let bytes = std::fs::read(reference.join("amfea/run-0/evolve.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    // Cut after the third chunk (a chunk closes every generation): generations 0..2 survive.
    let chunk = &summary.chunk_indexes[2];
    let out = dir.path().join("out");
    let run = out.join("amfea/run-0");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(
        run.join("evolve.mcap.partial"),
        &bytes[..(chunk.chunk_start_offset + chunk.chunk_length) as usize],
    )
    .unwrap();
    let board = dir.path().join("board");
    let resumed = mfea_rl(
        &[
            "evolve",
            s(&pipeline),
            "--out",
            s(&out),
            "--resume",
            "--experiment",
            "amfea",
            "--tensorboard",
            s(&board),
        ],
        "",
    );
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert!(stderr(&resumed).contains("resumed after generation"), "{}", stderr(&resumed));
    let file = board.join("amfea/run-0").join(mfea_rl::log::EVENT_FILE);
    let checked: serde_json::Value =
        serde_json::from_str(&run_python("check_tensorboard.py", &[&run.join("evolve.mcap"), &file]))
            .unwrap();
    assert_eq!(
        checked["tags"]["charts/iteration"], 5,
        "generations 0 to 4, those before the resume included: {checked}"
    );
}

#[test]
fn two_folders_of_one_pipeline_are_refused_before_either_is_mirrored_over_the_other() {
    let dir = tempfile::tempdir().unwrap();
    let small = "name = \"seeds\"\nseed = 1\n[defaults]\npopulation = 6\ngenerations = 2\nepisodes = 2\nmax_steps = 30\nruns = 1\n[[experiment]]\nname = \"cp\"\ntasks = [\"cartpole:A\"]\n";
    let (seed1, seed2) = (dir.path().join("seed1"), dir.path().join("seed2"));
    for (seed, out) in [("1", &seed1), ("2", &seed2)] {
        let pipeline =
            write_pipeline(dir.path(), "p.toml", &small.replace("seed = 1", &format!("seed = {seed}")));
        let ran = mfea_rl(&["evolve", s(&pipeline), "--out", s(out), "--quiet"], "");
        assert!(ran.status.success(), "{}", stderr(&ran));
    }
    let tb = dir.path().join("tb");
    let mirrored = mfea_rl(&["tensorboard", s(&seed1), s(&seed2), "--out", s(&tb), "--force", "--quiet"], "");
    assert!(!mirrored.status.success());
    assert!(stderr(&mirrored).contains("would both be mirrored into"), "{}", stderr(&mirrored));
    assert!(!tb.exists(), "nothing was written");
    // One folder named twice is one mirror.
    let twice = mfea_rl(&["tensorboard", s(&seed1), s(&seed1.join("cp")), "--out", s(&tb), "--quiet"], "");
    assert!(twice.status.success(), "{}", stderr(&twice));
}
