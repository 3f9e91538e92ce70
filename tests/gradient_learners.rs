//! DQN and DDPG as learners of pipelines: through `evolve`, `replay --verify`, `analyse`,
//! `pipeline` and `--resume` like the evolutionary algorithms, recorded so that outside tools
//! read them, and the same on any thread count.

use crate::common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{CsvTable, complete_generations, evolve, messages, mfea_rl, run_python, stderr, write_pipeline};
use mfea_rl::engine::Operator;
use mfea_rl::log::read_log;

/// A short DQN run and a short DDPG run.
const LEARNERS: &str = r#"
name = "learners"
seed = 9
[defaults]
episodes = 4
max_steps = 200
test_episodes = 6
runs = 1
[[experiment]]
name = "dqn-cartpole"
tasks = ["cartpole:B"]
algorithm = "dqn"
steps = 1200
eval_every = 400
[[experiment]]
name = "ddpg-pendulum"
tasks = ["pendulum:A"]
algorithm = "ddpg"
steps = 900
eval_every = 300
log_every = 10
"#;

#[test]
fn a_learners_log_records_its_training_and_replays_verified_like_an_evolved_one() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "learners.toml", LEARNERS);
    let out = dir.path().join("out");
    let evolved = evolve(&pipeline, &out, &[]).output().unwrap();
    assert!(evolved.status.success(), "{}", stderr(&evolved));

    let log = read_log(out.join("dqn-cartpole/run-0/evolve.mcap")).unwrap();
    let gradient = log.header.settings.gradient().expect("the header names the learner");
    assert_eq!((gradient.algorithm.name(), gradient.training.steps), ("dqn", 1200));
    // The initial network and one per 400 steps, each with 4-16-16-16-2 = 658 raw weights.
    let ids: Vec<(u64, Operator, Vec<u64>)> =
        log.genomes.iter().map(|g| (g.id, g.operator, g.parents.clone())).collect();
    assert_eq!(
        ids,
        [
            (0, Operator::Initial, vec![]),
            (1, Operator::Gradient, vec![0]),
            (2, Operator::Gradient, vec![1]),
            (3, Operator::Gradient, vec![2])
        ]
    );
    assert!(log.genomes.iter().all(|g| g.genes.is_empty() && g.weights.len() == 658));
    // Keras' initialisation of the first layer: Glorot uniform within sqrt(6 / (4 + 16)), zero
    // biases; then trained.
    let first_layer = &log.genomes[0].weights[..80];
    assert!(
        first_layer[..64].iter().all(|w| w.abs() <= (6.0f32 / 20.0).sqrt()) && first_layer[64..] == [0.0; 16]
    );
    assert_ne!(log.genomes[3].weights, log.genomes[0].weights);
    let steps: Vec<u64> = log.generations.iter().map(|g| g.env_steps).collect();
    assert_eq!(steps, [0, 400, 800, 1200]);
    assert_eq!(log.training_episodes.iter().map(|e| e.length as u64).sum::<u64>(), 1200);
    assert_eq!(log.training_episodes.last().unwrap().steps, 1200);
    assert_eq!(log.updates.len(), 1100, "every update after the 100 warm-up steps");
    assert!(log.updates.iter().all(|u| u.loss.is_finite() && u.exploration == 1.0));
    let finished = log.finished.as_ref().unwrap();
    assert_eq!((finished.generations, finished.evaluations, finished.env_steps), (3, 4, 1200));
    assert_eq!(finished.best[0].genome_id, 3);
    let ddpg = read_log(out.join("ddpg-pendulum/run-0/evolve.mcap")).unwrap();
    assert_eq!(ddpg.updates.len(), 80, "every 10th of 800 updates");
    assert!(ddpg.updates.iter().all(|u| u.actor_gradient_norm.is_some() && u.exploration == 0.3));

    // Replay verifies every recorded evaluation episode against the learned weights.
    let replayed = mfea_rl(&["replay", out.to_str().unwrap(), "--verify"], "");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    assert!(stderr(&replayed).contains("verified 16 recorded episodes"), "{}", stderr(&replayed));
    let policies: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dqn-cartpole/run-0/policies.json")).unwrap())
            .unwrap();
    let policy = &policies["policies"][0];
    assert_eq!(policy["genome_id"], 3);
    let bias = &policy["layers"][3]["bias"];
    assert_eq!(
        bias[1].as_f64().unwrap() as f32,
        log.genomes[3].weights[657],
        "the recorded weights, unchanged"
    );

    let analysed = mfea_rl(&["analyse", out.to_str().unwrap()], "");
    assert!(analysed.status.success(), "{}", stderr(&analysed));
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("| dqn-cartpole | cartpole:B | 1 | 1 | 6 |"), "{tables}");
    let convergence = std::fs::read_to_string(out.join("analysis/convergence-ddpg-pendulum.csv")).unwrap();
    assert_eq!(convergence.lines().count(), 1 + 4, "{convergence}");
}

#[test]
fn the_python_mcap_reader_decodes_a_learners_records() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "learners.toml", LEARNERS);
    let out = dir.path().join("out");
    assert!(evolve(&pipeline, &out, &[]).status().unwrap().success());
    for (experiment, options, weights) in [("dqn-cartpole", "dqn", 658), ("ddpg-pendulum", "ddpg", 625)] {
        let path = out.join(format!("{experiment}/run-0/evolve.mcap"));
        let summary: serde_json::Value =
            serde_json::from_str(&run_python("check_evolve_log.py", &[&path])).unwrap();
        let log = read_log(&path).unwrap();
        assert_eq!(summary["algorithm"], options);
        assert_eq!(summary["learner_options"], options);
        assert_eq!(summary["weights_per_genome"], serde_json::json!([weights]));
        assert_eq!(summary["genes_per_genome"], serde_json::json!([0]));
        assert_eq!(summary["counts"]["/training_episodes"], log.training_episodes.len());
        assert_eq!(summary["training_steps"], log.finished.as_ref().unwrap().env_steps);
        assert_eq!(summary["counts"]["/updates"], log.updates.len());
        assert_eq!(summary["last_update"]["number"], log.updates.last().unwrap().number);
    }
}

#[test]
fn a_learners_log_is_the_same_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "learners.toml", LEARNERS);
    let logs: Vec<_> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.path().join(format!("threads-{threads}"));
            let status = evolve(&pipeline, &out, &[]).env("RAYON_NUM_THREADS", threads).status().unwrap();
            assert!(status.success());
            ["dqn-cartpole", "ddpg-pendulum"].map(|e| messages(&out.join(e).join("run-0/evolve.mcap")))
        })
        .collect();
    assert_eq!(logs[0], logs[1]);
}

#[test]
fn a_learners_log_is_the_same_on_every_kernel_level_of_this_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "learners.toml", LEARNERS);
    let levels: Vec<&str> =
        mfea_rl::learn::gradient::KernelLevel::available().iter().map(|level| level.name()).collect();
    assert!(levels.len() >= 2, "the portable level and at least SSE2 on x86-64: {levels:?}");
    let logs: Vec<_> = levels
        .iter()
        .map(|level| {
            let out = dir.path().join(level);
            let run = evolve(&pipeline, &out, &[]).env("MFEA_RL_LEARNER_KERNELS", level).output().unwrap();
            assert!(run.status.success(), "{level}: {}", stderr(&run));
            ["dqn-cartpole", "ddpg-pendulum"].map(|e| messages(&out.join(e).join("run-0/evolve.mcap")))
        })
        .collect();
    for (level, log) in levels.iter().zip(&logs).skip(1) {
        assert!(log == &logs[0], "the logs on {level} differ from the portable level's");
    }
    let refused = evolve(&pipeline, &dir.path().join("refused"), &[])
        .env("MFEA_RL_LEARNER_KERNELS", "avx9")
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("`MFEA_RL_LEARNER_KERNELS` must be one of"), "{}", stderr(&refused));
}

#[test]
fn a_learner_killed_at_any_point_resumes_to_the_uninterrupted_runs_messages() {
    let dir = tempfile::tempdir().unwrap();
    let slow = LEARNERS.replace("steps = 1200\neval_every = 400", "steps = 40000\neval_every = 1000");
    let pipeline = write_pipeline(dir.path(), "slow.toml", &slow);
    let only = ["--experiment", "dqn-cartpole"];
    let reference_out = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference_out, &only).status().unwrap().success());
    let reference = messages(&reference_out.join("dqn-cartpole/run-0/evolve.mcap"));
    for (case, kill_after) in [(0, 0usize), (1, 5)] {
        let out = dir.path().join(format!("killed-{case}"));
        let partial = out.join("dqn-cartpole/run-0/evolve.mcap.partial");
        let mut child =
            evolve(&pipeline, &out, &only).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if (partial.exists() && complete_generations(&partial) >= kill_after) || Instant::now() > deadline
            {
                child.kill().unwrap();
                break;
            }
            if child.try_wait().unwrap().is_some() {
                panic!("case {case}: the run finished before it could be killed; make it slower");
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        child.wait().unwrap();
        assert!(partial.exists(), "case {case}");
        let plain = evolve(&pipeline, &out, &only).output().unwrap();
        assert!(stderr(&plain).contains("--resume"), "an interrupted run is not discarded silently");
        let resumed = evolve(&pipeline, &out, &[&only[..], &["--resume"]].concat()).output().unwrap();
        assert!(resumed.status.success(), "case {case}: {}", stderr(&resumed));
        assert_eq!(messages(&out.join("dqn-cartpole/run-0/evolve.mcap")), reference, "case {case}");
        assert!(!partial.exists());
    }
    // A partial log of other settings is refused, not rerun over.
    let out = dir.path().join("killed-0");
    std::fs::rename(
        out.join("dqn-cartpole/run-0/evolve.mcap"),
        out.join("dqn-cartpole/run-0/evolve.mcap.partial"),
    )
    .unwrap();
    let other = write_pipeline(dir.path(), "other.toml", &slow.replace("steps = 40000", "steps = 30000"));
    let refused = evolve(&other, &out, &[&only[..], &["--resume"]].concat()).output().unwrap();
    assert!(stderr(&refused).contains("belongs to another run"), "{}", stderr(&refused));
    assert!(out.join("dqn-cartpole/run-0/evolve.mcap.partial").exists());
}

#[test]
fn the_pipeline_command_trains_replays_and_analyses_a_learner_and_then_has_nothing_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "learners.toml", LEARNERS);
    let out = dir.path().join("out");
    let first = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    assert!(first.status.success(), "{}", stderr(&first));
    for experiment in ["dqn-cartpole", "ddpg-pendulum"] {
        assert!(out.join(experiment).join("run-0/episodes.parquet").exists());
    }
    let log = out.join("dqn-cartpole/run-0/evolve.mcap");
    let before = std::fs::read(&log).unwrap();
    let again = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(!stderr(&again).contains("evolved"), "{}", stderr(&again));
    assert_eq!(std::fs::read(&log).unwrap(), before);
}

#[test]
fn analyse_sets_a_learner_beside_evolution_on_the_same_task_by_its_own_name() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{LEARNERS}[[experiment]]\nname = \"mfea-cartpole\"\ntasks = [\"cartpole:B\"]\npopulation = 8\ngenerations = 2\n"
    );
    let pipeline = write_pipeline(dir.path(), "both.toml", &text);
    let out = dir.path().join("out");
    let ran =
        mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let table = CsvTable::read(&out.join("analysis/algorithms.csv"));
    let algorithms: Vec<(&str, &str)> =
        (0..table.rows.len()).map(|r| (table.get(r, "algorithm"), table.get(r, "experiment"))).collect();
    assert_eq!(algorithms, [("mfea", "mfea-cartpole"), ("dqn", "dqn-cartpole")]);
    // The learner's budget to 90 % in env steps is its training steps at an evaluation.
    let (dqn_steps, reached) =
        (table.get(1, "env_steps_to_90_percent_mean"), table.get(1, "env_steps_to_90_percent_reached"));
    assert!(
        (reached == "0" && dqn_steps.is_empty())
            || (reached == "1" && ["0", "400", "800", "1200"].contains(&dqn_steps)),
        "{dqn_steps} ({reached})"
    );
}

/// Traditional transfer learning: cartpole:A to cartpole:B (same shapes) and to acrobot:A
/// (a larger first and output layer), frozen and not.
const TRANSFER: &str = r#"
name = "transfer"
seed = 12
[defaults]
episodes = 3
max_steps = 200
test_episodes = 4
runs = 1
algorithm = "dql-transfer"
source_steps = 900
target_steps = 600
eval_every = 300
[[experiment]]
name = "frozen"
tasks = ["cartpole:A", "cartpole:B", "acrobot:A"]
[[experiment]]
name = "free"
tasks = ["cartpole:A", "cartpole:B", "acrobot:A"]
freeze = false
"#;

/// A learned genome's weights per layer (the task network's order), for a 16-16-16 network.
fn layers_of(weights: &[f32], inputs: usize, outputs: usize) -> Vec<Vec<f32>> {
    let widths = [inputs, 16, 16, 16, outputs];
    let mut at = 0;
    widths
        .windows(2)
        .map(|w| {
            let n = w[0] * w[1] + w[1];
            at += n;
            weights[at - n..at].to_vec()
        })
        .collect()
}

#[test]
fn dql_transfer_trains_the_source_then_each_target_from_its_copied_layers_frozen_or_not() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "transfer.toml", TRANSFER);
    let out = dir.path().join("out");
    let ran =
        mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let frozen = read_log(out.join("frozen/run-0/evolve.mcap")).unwrap();
    // Iteration 0: the three initial networks; the source's 3 stretches; per target a transfer
    // and 2 stretches.
    let operators: Vec<(u64, usize, Operator)> =
        frozen.genomes.iter().map(|g| (g.id, g.skill_factor, g.operator)).collect();
    use Operator::{Gradient, Initial, Transfer};
    assert_eq!(
        operators,
        [
            (0, 0, Initial),
            (1, 1, Initial),
            (2, 2, Initial),
            (3, 0, Gradient),
            (4, 0, Gradient),
            (5, 0, Gradient),
            (6, 1, Transfer),
            (7, 1, Gradient),
            (8, 1, Gradient),
            (9, 2, Transfer),
            (10, 2, Gradient),
            (11, 2, Gradient)
        ]
    );
    assert_eq!(frozen.genomes[6].parents, [5, 1], "the source's final network and the target's initial one");
    assert_eq!(frozen.generations.len(), 1 + 3 + 3 + 3);
    let steps: Vec<u64> = frozen.generations.iter().map(|g| g.env_steps).collect();
    assert_eq!(steps, [0, 300, 600, 900, 900, 1200, 1500, 1500, 1800, 2100]);
    let per_task = |task| {
        frozen.training_episodes.iter().filter(|e| e.task == task).map(|e| e.length as u64).sum::<u64>()
    };
    assert_eq!((per_task(0), per_task(1), per_task(2)), (900, 600, 600));
    let best: Vec<u64> = frozen.finished.as_ref().unwrap().best.iter().map(|b| b.genome_id).collect();
    assert_eq!(best, [5, 8, 11], "each task's final network is its policy");

    // Frozen: the target's first three layers are the source's final ones, bit for bit, to the end.
    let source = layers_of(&frozen.genomes[5].weights, 4, 2);
    let cartpole_b = layers_of(&frozen.genomes[8].weights, 4, 2);
    assert_eq!(cartpole_b[..3], source[..3]);
    assert_ne!(cartpole_b[3], layers_of(&frozen.genomes[6].weights, 4, 2)[3], "the output layer trains");
    // Across shapes: acrobot's first layer (6 inputs: 112 values) takes the source's 80 in
    // order and keeps its own initial values after them; its hidden layers are the source's.
    let (acrobot_start, acrobot_initial) =
        (layers_of(&frozen.genomes[9].weights, 6, 3), layers_of(&frozen.genomes[2].weights, 6, 3));
    assert_eq!(acrobot_start[0][..80], source[0][..]);
    assert_eq!(acrobot_start[0][80..], acrobot_initial[0][80..]);
    assert_eq!(acrobot_start[1..3], source[1..3]);
    assert_eq!(acrobot_start[3], acrobot_initial[3], "the output layer is not copied");
    assert_eq!(layers_of(&frozen.genomes[11].weights, 6, 3)[..3], acrobot_start[..3], "and stays frozen");

    // Not frozen: it starts from the copy, then the copied layers train too.
    let free = read_log(out.join("free/run-0/evolve.mcap")).unwrap();
    let free_source = layers_of(&free.genomes[5].weights, 4, 2);
    assert_eq!(layers_of(&free.genomes[6].weights, 4, 2)[..3], free_source[..3]);
    assert_ne!(layers_of(&free.genomes[8].weights, 4, 2)[0], free_source[0]);
    // Replayed and verified like every learner's log.
    let replayed = mfea_rl(&["replay", out.to_str().unwrap(), "--verify", "--force"], "");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
}

#[test]
fn a_killed_dql_transfer_run_resumes_to_the_uninterrupted_runs_messages_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let slow = TRANSFER
        .replace("source_steps = 900\ntarget_steps = 600", "source_steps = 15000\ntarget_steps = 10000");
    let pipeline = write_pipeline(dir.path(), "slow.toml", &slow);
    let only = ["--experiment", "frozen"];
    let reference_out = dir.path().join("reference");
    assert!(
        evolve(&pipeline, &reference_out, &only).env("RAYON_NUM_THREADS", "1").status().unwrap().success()
    );
    let reference = messages(&reference_out.join("frozen/run-0/evolve.mcap"));
    let out = dir.path().join("killed");
    let partial = out.join("frozen/run-0/evolve.mcap.partial");
    let mut child =
        evolve(&pipeline, &out, &only).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    // Killed in the first target's phase.
    while !(partial.exists() && complete_generations(&partial) >= 60) && Instant::now() < deadline {
        assert!(child.try_wait().unwrap().is_none(), "the run finished before it could be killed");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let resumed = evolve(&pipeline, &out, &[&only[..], &["--resume"]].concat()).output().unwrap();
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(messages(&out.join("frozen/run-0/evolve.mcap")), reference);
}

#[test]
fn analyse_measures_each_transfer_against_the_same_task_learned_from_scratch() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{TRANSFER}[[experiment]]\nname = \"scratch-cartpole-B\"\ntasks = [\"cartpole:B\"]\nalgorithm = \"dqn\"\nsteps = 600\n\
         [[experiment]]\nname = \"scratch-300-cartpole-B\"\ntasks = [\"cartpole:B\"]\nalgorithm = \"dqn\"\nsteps = 300\n"
    );
    let pipeline = write_pipeline(dir.path(), "tl.toml", &text);
    let out = dir.path().join("out");
    let ran =
        mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], "");
    assert!(ran.status.success(), "{}", stderr(&ran));
    let table = CsvTable::read(&out.join("analysis/tl-metrics.csv"));
    let row = table.find(&[("task", "cartpole:B"), ("experiment", "frozen")]);
    // The scratch baseline is the one with the target's budget (600 steps), not the first by name.
    assert_eq!(table.rows[row][2..6], ["cartpole:A", "true", "1", "scratch-cartpole-B"]);
    // From the logs: the transfer's first point is its network as the target phase starts, the
    // scratch's is its initial network; the last, each one's final network.
    let frozen = read_log(out.join("frozen/run-0/evolve.mcap")).unwrap();
    let scratch = read_log(out.join("scratch-cartpole-B/run-0/evolve.mcap")).unwrap();
    let mean_of = |log: &mfea_rl::log::RunLog, id: u64| {
        log.evaluations.iter().find(|(_, e)| e.genome_id == id).unwrap().1.mean
    };
    let (start, scratch_start) = (mean_of(&frozen, 6), mean_of(&scratch, 0));
    let (last, scratch_last) = (mean_of(&frozen, 8), mean_of(&scratch, 2));
    let names = [
        "start_transfer",
        "start_scratch",
        "jumpstart",
        "final_transfer",
        "final_scratch",
        "asymptotic_gain",
    ];
    let expected = [start, scratch_start, start - scratch_start, last, scratch_last, last - scratch_last];
    for (name, expected) in names.iter().zip(expected) {
        assert!(
            (table.number(row, name) - expected).abs() < 1e-9,
            "{name}: {} against {expected}",
            table.get(row, name)
        );
    }
    // Three points 300 steps apart: the mean return over training is their trapezoid mean.
    let trapezoid = |a: f64, b: f64, c: f64| (a + 2.0 * b + c) / 4.0;
    let area = trapezoid(start, mean_of(&frozen, 7), last);
    assert!((table.number(row, "mean_return_transfer") - area).abs() < 1e-9);
    let acrobot = table.find(&[("task", "acrobot:A")]);
    assert_eq!(table.get(acrobot, "scratch_experiment"), "", "no scratch run of acrobot:A");
    // Each side's budget is in the table: here the target's 600 steps, and its scratch's.
    let budget = [
        "env_steps_trained_transfer_min",
        "env_steps_trained_transfer_max",
        "env_steps_trained_scratch_min",
        "env_steps_trained_scratch_max",
    ];
    assert_eq!(budget.map(|n| table.get(row, n)), ["600", "600", "600", "600"]);
    assert_eq!(table.get(acrobot, "env_steps_trained_scratch_max"), "");
    assert!(out.join("analysis/tl-cartpole-B.svg").exists());
    common::assert_analysis_tables_documented(&out.join("analysis"));
}

/// A DQN that diverges in its first iteration (`common::DIVERGING_DQN`), beside a healthy learner.
const DIVERGING: &str = r#"
name = "diverging"
seed = 4
[defaults]
episodes = 2
test_episodes = 5
runs = 1
[[experiment]]
name = "wild"
tasks = ["acrobot:A"]
algorithm = "dqn"
{DIVERGING_DQN}steps = 4000
eval_every = 500
log_every = 100
[[experiment]]
name = "calm"
tasks = ["cartpole:A"]
algorithm = "dqn"
steps = 600
eval_every = 300
"#;

#[test]
fn a_diverging_learner_ends_as_diverged_is_counted_apart_and_the_pipeline_finishes_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let text = DIVERGING.replace("{DIVERGING_DQN}", common::DIVERGING_DQN);
    let pipeline = write_pipeline(dir.path(), "diverging.toml", &text);
    let out = dir.path().join("out");
    let run_pipeline =
        || mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    let first = run_pipeline();
    let said = stderr(&first);
    assert!(first.status.success(), "{said}");
    assert!(said.contains("warning: wild run 0: the learner of acrobot:A diverged in iteration"), "{said}");

    // The log says where and what; nothing non-finite was recorded as a policy or a result.
    let log = read_log(out.join("wild/run-0/evolve.mcap")).unwrap();
    let finished = log.finished.as_ref().expect("a diverged run still finishes its log");
    let divergence = finished.diverged.as_ref().expect("recorded as diverged");
    assert!(divergence.update > 0 && !divergence.value.is_finite(), "{divergence:?}");
    assert!(["td loss", "mean q", "gradient norm"].contains(&divergence.quantity.as_str()), "{divergence:?}");
    assert!(finished.env_steps < 4000, "the run ended at the divergence: {}", finished.env_steps);
    assert!(log.genomes.iter().all(|g| g.weights.iter().all(|w| w.is_finite())));
    assert!(log.evaluations.iter().all(|(_, e)| e.mean.is_finite()));
    assert!(finished.best.iter().all(|b| b.fitness.is_finite()));
    // The update that diverged is on the log whatever `log_every` says.
    assert!(log.updates.iter().any(|u| u.number == divergence.update), "{:?}", log.updates.last());

    // Replay tests its last finite policies and says it diverged; inspect says so too.
    let replayed =
        mfea_rl(&["replay", out.join("wild/run-0/evolve.mcap").to_str().unwrap(), "--force", "--verify"], "");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    assert!(stderr(&replayed).contains("diverged in iteration"), "{}", stderr(&replayed));
    let inspected = mfea_rl(&["inspect", out.join("wild/run-0/evolve.mcap").to_str().unwrap()], "");
    assert!(
        String::from_utf8_lossy(&inspected.stdout).contains("complete, diverged: the learner of acrobot:A")
    );

    // Counted apart in every table, drawn nowhere as NaN; the healthy experiment is analysed.
    let analysis = out.join("analysis");
    let returns = std::fs::read_to_string(analysis.join("test-returns.csv")).unwrap();
    // experiment, task, K, runs counted, runs diverged, test episodes.
    assert!(returns.contains("wild,acrobot:A,1,0,1,0,"), "{returns}");
    assert!(returns.lines().any(|l| l.starts_with("calm,cartpole:A,1,1,0,5,")), "{returns}");
    let tables = std::fs::read_to_string(analysis.join("tables.md")).unwrap();
    assert!(tables.contains("| wild | acrobot:A | 1 | 0 (+1 diverged) | 0 |"), "{tables}");
    for entry in std::fs::read_dir(&analysis).unwrap() {
        let path = entry.unwrap().path();
        if let Ok(text) = std::fs::read_to_string(&path) {
            assert!(!text.contains("NaN"), "{} holds NaN", path.display());
        }
    }
    let tables = std::fs::read_to_string(analysis.join("tables.md")).unwrap();
    assert!(tables.contains("0 (+1 diverged)"), "{tables}");

    // Running the pipeline again has nothing to do and does not stop at the diverged run.
    let again = run_pipeline();
    assert!(again.status.success(), "{}", stderr(&again));
}
