//! Logs written before the gradient learners and the split of the evolutionary algorithms
//! (commit 3f2af16; `tests/golden/old-logs/generate.sh` rewrites them) still read, replay
//! verified, and are what today's code writes for the same pipeline, message for message.

use crate::common;

use std::path::{Path, PathBuf};

use common::{messages, mfea_rl, stderr};
use mfea_rl::log::read_log;

const EXPERIMENTS: [(&str, &str); 4] =
    [("mfea", "mfea"), ("mfea2", "mfea2"), ("amfea", "amfea"), ("sequential", "sequential-transfer")];

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/old-logs")
}

/// A log's messages with the crate version of its `/run` message blanked (a release changes it).
fn content(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    messages(path)
        .into_iter()
        .map(|(topic, time, data)| {
            if topic != "/run" {
                return (topic, time, data);
            }
            let mut run: mfea_rl::log::proto::Run = prost::Message::decode(&data[..]).unwrap();
            run.crate_version.clear();
            (topic, time, prost::Message::encode_to_vec(&run))
        })
        .collect()
}

#[test]
fn logs_of_the_previous_version_read_and_replay_verified() {
    let dir = tempfile::tempdir().unwrap();
    for (experiment, algorithm) in EXPERIMENTS {
        let log = read_log(golden().join(format!("{experiment}.mcap"))).unwrap();
        assert_eq!(log.header.settings.algorithm_name(), algorithm);
        assert!(log.is_complete() && !log.genomes.is_empty() && log.training_episodes.is_empty());
        let run = dir.path().join(experiment);
        std::fs::create_dir(&run).unwrap();
        std::fs::copy(golden().join(format!("{experiment}.mcap")), run.join("evolve.mcap")).unwrap();
    }
    let replayed = mfea_rl(&["replay", dir.path().to_str().unwrap(), "--verify"], "");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    assert_eq!(stderr(&replayed).matches("verified").count(), 4, "{}", stderr(&replayed));
}

#[test]
fn todays_code_writes_the_previous_versions_messages_for_the_same_pipeline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let pipeline = golden().join("pipeline.toml");
    let evolved =
        mfea_rl(&["evolve", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "");
    assert!(evolved.status.success(), "{}", stderr(&evolved));
    for (experiment, _) in EXPERIMENTS {
        let today = content(&out.join(experiment).join("run-0/evolve.mcap"));
        let before = content(&golden().join(format!("{experiment}.mcap")));
        assert_eq!(today.len(), before.len(), "{experiment}");
        assert!(today == before, "{experiment}: the messages differ from the previous version's");
    }
}
