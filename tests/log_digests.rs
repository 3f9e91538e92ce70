//! The logs of today's algorithms, pinned: a digest of every message (topic, log time,
//! sequence, bytes; the `/run` header without the crate version) of the quickstart's runs and
//! of shortened runs of the paper's experiments under every algorithm, the gradient learners and
//! mfea-dql included, must stay what `tests/golden/log-digests.txt` says. The learners' lines
//! are the same on every x86-64 CPU (their kernels fix the order of operations). A change to the
//! engine that is meant to keep behaviour (such as splitting the algorithms into their own
//! types) keeps these digests; one that changes a log must say so by regenerating the file:
//!
//!     MFEA_RL_UPDATE_DIGESTS=1 cargo test --test tests log_digests
//!
//! and explaining the change in its commit.

use std::path::{Path, PathBuf};

use crate::common::memory_recorder;

use mfea_rl::config::{AlgorithmSettings, Pipeline};
use mfea_rl::engine::execute;
use mfea_rl::learn::{GradientAlgorithm, GradientLearner};
use mfea_rl::log::RunHeader;
use mfea_rl::mfea::{Evolution, Hybrid};

/// Which runs are pinned: (pipeline file, experiment, its budget if shortened: generations of an
/// evolution, env steps of a gradient learner's each phase).
const PINNED: &[(&str, &str, Option<u32>)] = &[
    ("quickstart.toml", "cartpole-alone", None),
    ("quickstart.toml", "cartpole-family", None),
    ("quickstart.toml", "three-envs", None),
    ("quickstart.toml", "three-envs-amfea", None),
    ("beyond.toml", "rq1-acrobot-A", Some(3)),
    ("beyond.toml", "rq2-pendulum", Some(4)),
    ("beyond.toml", "rq2-pendulum-mfea2", Some(4)),
    ("beyond.toml", "rq2-pendulum-amfea", Some(4)),
    ("beyond.toml", "rq2-pendulum-amfea-own-layers", Some(4)),
    ("beyond.toml", "rq2-pendulum-sequential", Some(8)),
    ("beyond.toml", "rq2-pendulum-sequential-unfrozen", Some(8)),
    ("beyond.toml", "rq3", Some(2)),
    ("dql.toml", "dqn-cartpole-A", Some(1_500)),
    ("dql.toml", "dqn-acrobot-A", Some(1_000)),
    ("dql.toml", "ddpg-pendulum-A", Some(1_000)),
    ("traditional.toml", "within-cartpole", Some(600)),
    ("traditional.toml", "pair-pendulum-C-to-pendulum-B", Some(600)),
    ("hybrid.toml", "rq2-cartpole-hybrid", Some(2)),
    ("hybrid.toml", "rq2-cartpole-multitask", Some(600)),
];

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/log-digests.txt")
}

/// FNV-1a over every message of an MCAP file, in file order, and the message count.
fn digest(bytes: &[u8]) -> (u64, usize) {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut feed = |data: &[u8]| {
        for &b in data {
            hash = (hash ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    let mut count = 0;
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let m = message.unwrap();
        feed(m.channel.topic.as_bytes());
        feed(&[0]);
        feed(&m.log_time.to_le_bytes());
        feed(&m.sequence.to_le_bytes());
        if m.channel.topic == "/run" {
            // The header but for the crate's version, which a release changes.
            let mut run: mfea_rl::log::proto::Run = prost::Message::decode(&m.data[..]).unwrap();
            run.crate_version.clear();
            feed(&prost::Message::encode_to_vec(&run));
        } else {
            feed(&(m.data.len() as u64).to_le_bytes());
            feed(&m.data);
        }
        count += 1;
    }
    (hash, count)
}

/// Run 0 of an experiment, recorded into memory, as one line of the golden file.
fn pinned_line(file: &str, experiment: &str, generations: Option<u32>) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines").join(file);
    let mut pipeline = Pipeline::load(&path).unwrap();
    let e = pipeline.experiments.iter_mut().find(|e| e.name == experiment).unwrap();
    match (&mut e.settings.algorithm, generations) {
        (AlgorithmSettings::Gradient(gradient), Some(steps)) => {
            let steps = steps as u64;
            gradient.training.steps = steps;
            gradient.training.eval_every = steps / 2;
            if let GradientAlgorithm::Transfer(transfer) = &mut gradient.algorithm {
                (transfer.source_steps, transfer.target_steps) = (steps, steps);
            }
        }
        (algorithm, Some(g)) => algorithm.mfea_mut().unwrap().generations = g,
        (_, None) => {}
    }
    let e = &e.clone();
    let header = RunHeader::new(&pipeline.name, pipeline.seed, e, 0);
    let evaluator = e.evaluator().unwrap();
    let (mut recorder, out) = memory_recorder(&pipeline, e, 0);
    match &e.settings.algorithm {
        AlgorithmSettings::Evolution(mfea) => {
            Evolution::new(mfea.clone(), &evaluator, header.run_seed).unwrap().run(&mut recorder).unwrap();
        }
        AlgorithmSettings::Gradient(gradient) => {
            let learner = GradientLearner::new(gradient.clone(), &evaluator, header.run_seed).unwrap();
            execute(&learner, None, &mut recorder).unwrap();
        }
        AlgorithmSettings::Hybrid { mfea, hybrid } => {
            let learner = Hybrid::new(mfea.clone(), hybrid.clone(), &evaluator, header.run_seed).unwrap();
            execute(&learner, None, &mut recorder).unwrap();
        }
    }
    recorder.finish().unwrap();
    let bytes = out.bytes();
    let (hash, count) = digest(&bytes);
    let unit = if e.settings.algorithm.gradient().is_some() { "steps" } else { "generations" };
    let shortened = generations.map_or("full".to_string(), |g| format!("{unit}={g}"));
    format!("{file} {experiment} run-0 {shortened} {count} {hash:016x}")
}

#[test]
fn every_algorithm_writes_the_pinned_messages_for_the_pinned_runs() {
    let lines: Vec<String> = PINNED.iter().map(|&(f, e, g)| pinned_line(f, e, g)).collect();
    if std::env::var_os("MFEA_RL_UPDATE_DIGESTS").is_some() {
        let text = format!(
            "# Digests of every message of pinned runs (tests/log_digests.rs; regenerate with\n\
             # MFEA_RL_UPDATE_DIGESTS=1 cargo test --test tests log_digests).\n\
             # pipeline experiment run budget messages fnv1a64\n{}\n",
            lines.join("\n")
        );
        std::fs::write(golden(), text).unwrap();
        return;
    }
    let expected: Vec<String> = std::fs::read_to_string(golden())
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(str::to_string)
        .collect();
    assert_eq!(lines, expected, "a pinned log changed (see the module documentation)");
}
