//! Gradient learners trained together in lockstep (`execute_together`) write, run by run, the
//! same log messages, byte for byte, as each trained alone: in groups of 1, 2, 5 and 13 runs of mixed tasks and
//! learners (DQN on cartpole and acrobot, DDPG on pendulum, `dql-transfer`, `multitask-dql`).
//! (The packs' thread-count independence: `dqn::update_together`'s unit test.)

use crate::common;
use crate::common::{MemoryLog, memory_recorder};

use mfea_rl::config::{AlgorithmSettings, Experiment, Pipeline};
use mfea_rl::engine::execute;
use mfea_rl::eval::Evaluator;
use mfea_rl::learn::{GradientLearner, TogetherRun, execute_together};
use mfea_rl::log::{Recorder, RunHeader};

const MIXED: &str = r#"
name = "together"
seed = 31
[defaults]
episodes = 3
max_steps = 120
test_episodes = 2
runs = 3
hidden = [16, 16, 16]
activation = "relu"
eval_every = 250
log_every = 3
[[experiment]]
name = "dqn-cartpole"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 600
[[experiment]]
name = "dqn-acrobot"
tasks = ["acrobot:B"]
algorithm = "dqn"
steps = 500
[[experiment]]
name = "dqn-cartpole-small"
tasks = ["cartpole:C"]
algorithm = "dqn"
hidden = [8]
steps = 400
[[experiment]]
name = "ddpg-pendulum"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 300
[[experiment]]
name = "transfer"
tasks = ["cartpole:A", "cartpole:D"]
algorithm = "dql-transfer"
source = "cartpole:A"
source_steps = 300
target_steps = 300
transfer_layers = 2
freeze = true
[[experiment]]
name = "multitask"
tasks = ["cartpole:A", "cartpole:B"]
algorithm = "multitask-dql"
steps = 200
"#;

/// The runs of the mixed pipeline, interleaved across experiments (run 0 of each, then run 1...).
fn runs(pipeline: &Pipeline) -> Vec<(&Experiment, u32)> {
    (0..3).flat_map(|run| pipeline.experiments.iter().map(move |e| (e, run))).collect()
}

fn learner<'e>(
    pipeline: &Pipeline,
    experiment: &Experiment,
    run: u32,
    evaluator: &'e Evaluator,
) -> GradientLearner<'e> {
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, run);
    let AlgorithmSettings::Gradient(gradient) = &experiment.settings.algorithm else { panic!("a learner") };
    GradientLearner::new(gradient.clone(), evaluator, header.run_seed).unwrap()
}

/// Every message of a log, in file order: channel, times, sequence and bytes. (Only the log's
/// timing metadata, the wall time a run took, may differ between two recordings of a run.)
fn messages(log: &[u8]) -> Vec<(String, u64, u64, u32, Vec<u8>)> {
    mcap::MessageStream::new(log)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.publish_time, m.sequence, m.data.into_owned())
        })
        .collect()
}

#[test]
fn every_run_trained_in_a_group_writes_the_log_it_writes_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("together.toml");
    std::fs::write(&path, MIXED).unwrap();
    let pipeline = Pipeline::load(&path).unwrap();
    let all = runs(&pipeline);
    let evaluators: Vec<Evaluator> = all.iter().map(|(e, _)| e.evaluator().unwrap()).collect();
    let alone: Vec<Vec<u8>> = all
        .iter()
        .zip(&evaluators)
        .map(|(&(e, run), evaluator)| {
            let (mut recorder, out) = memory_recorder(&pipeline, e, run);
            execute(&learner(&pipeline, e, run, evaluator), None, &mut recorder).unwrap();
            recorder.finish().unwrap();
            out.bytes()
        })
        .collect();
    {
        // Groups of 1, 2, 5 and 13 runs, from different places in the list.
        for (first, size) in [(4, 1), (1, 2), (3, 5), (5, 13)] {
            let members: Vec<usize> = (first..first + size).map(|k| k % all.len()).collect();
            let learners: Vec<GradientLearner> =
                members.iter().map(|&k| learner(&pipeline, all[k].0, all[k].1, &evaluators[k])).collect();
            let (mut recorders, outs): (Vec<Recorder>, Vec<MemoryLog>) =
                members.iter().map(|&k| memory_recorder(&pipeline, all[k].0, all[k].1)).unzip();
            let mut group: Vec<TogetherRun> = learners
                .iter()
                .zip(recorders.iter_mut())
                .map(|(learner, recorder)| TogetherRun { learner, observer: recorder })
                .collect();
            execute_together(&mut group).unwrap();
            drop(group);
            for ((recorder, out), &k) in recorders.into_iter().zip(&outs).zip(&members) {
                recorder.finish().unwrap();
                let (e, run) = all[k];
                assert!(
                    messages(&out.bytes()) == messages(&alone[k]),
                    "{} run {run} in a group of {size}: its log's messages differ from alone",
                    e.name
                );
            }
        }
    }
}

#[test]
fn bench_training_measures_groups_of_learners_in_lockstep_beside_one_alone() {
    let output =
        common::mfea_rl(&["bench-training", "--steps", "150", "--repeat", "1", "--learners", "1,3"], "");
    assert!(output.status.success(), "{}", common::stderr(&output));
    let text = String::from_utf8_lossy(&output.stdout);
    let table: Vec<Vec<&str>> = text
        .lines()
        .skip_while(|l| !l.contains("per learner"))
        .skip(1)
        .map(|l| l.split_whitespace().collect())
        .collect();
    let groups: Vec<(&str, &str, &str, &str)> = table.iter().map(|r| (r[0], r[1], r[2], r[3])).collect();
    assert_eq!(
        groups,
        [
            ("dqn", "cartpole:A", "1", "150"),
            ("dqn", "cartpole:A", "3", "450"),
            ("dqn", "acrobot:A", "1", "150"),
            ("dqn", "acrobot:A", "3", "450"),
            ("ddpg", "pendulum:A", "1", "150"),
            ("ddpg", "pendulum:A", "3", "450"),
        ],
        "{text}"
    );
    assert!(table.iter().step_by(2).all(|r| r[7] == "1.00x"), "each group against one learner alone: {text}");
}

#[test]
fn bench_training_refuses_a_group_of_no_learners() {
    let output = common::mfea_rl(&["bench-training", "--learners", "4,0"], "");
    assert!(!output.status.success());
    let message = common::stderr(&output);
    assert!(message.contains("--learners") && message.contains("`0`"), "{message}");
}
