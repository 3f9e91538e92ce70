//! mfea-dql (MFEA with a gradient learner per task) through every stage: `evolve`, `replay
//! --verify`, `analyse`, `pipeline` and `--resume`, read by outside tools, the same on any
//! thread count; and its pipeline keys refused where they do not apply.

use crate::common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{complete_generations, evolve, messages, mfea_rl, run_python, stderr, write_pipeline};
use mfea_rl::engine::Operator;
use mfea_rl::log::read_log;

/// Three environments together, with migration every 2 generations and one refined child per
/// task and generation.
const HYBRID: &str = r#"
name = "hybrid"
seed = 5
[defaults]
population = 12
generations = 6
episodes = 3
max_steps = 120
test_episodes = 4
runs = 1
[[experiment]]
name = "three"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A"]
algorithm = "mfea-dql"
updates_per_generation = 50
memory_per_generation = 600
migration_period = 2
refine = 1
refine_steps = 5
log_every = 10
[[experiment]]
name = "three-mfea"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A"]
"#;

#[test]
fn a_hybrid_log_records_its_learners_and_injections_and_replays_verified() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "hybrid.toml", HYBRID);
    let out = dir.path().join("out");
    let evolved = evolve(&pipeline, &out, &[]).output().unwrap();
    assert!(evolved.status.success(), "{}", stderr(&evolved));
    let log = read_log(out.join("three/run-0/evolve.mcap")).unwrap();
    assert_eq!(log.header.settings.algorithm_name(), "mfea-dql");
    // Three tasks migrate at generations 2, 4 and 6; each snapshot is a learned network.
    let migrations: Vec<_> = log.injections.iter().filter(|i| i.operator == Operator::Migration).collect();
    assert_eq!(migrations.len(), 9);
    assert_eq!(migrations.iter().map(|i| i.generation).collect::<Vec<_>>(), [2, 2, 2, 4, 4, 4, 6, 6, 6]);
    for m in &migrations {
        let snapshot = log.genome(m.source_id).unwrap();
        let migrant = log.genome(m.genome_id).unwrap();
        assert_eq!((snapshot.operator, migrant.operator), (Operator::Gradient, Operator::Migration));
        assert!(snapshot.genes.is_empty() && !snapshot.weights.is_empty());
        assert!(!migrant.genes.is_empty() && migrant.weights.is_empty());
        assert_eq!(migrant.parents, [m.source_id, m.replaced_id.unwrap()]);
    }
    // One refined child per task and generation, each after its own child.
    let refined: Vec<_> = log.injections.iter().filter(|i| i.operator == Operator::Refinement).collect();
    assert_eq!(refined.len(), 3 * 6);
    assert!(refined.iter().all(|r| r.steps == 5 && r.genome_id > r.source_id));
    // Updates: 50 per task and generation (generation 0 included), every 10th recorded, by task.
    assert_eq!(log.updates.len(), 3 * 7 * 5);
    assert_eq!(
        (0..3).map(|t| log.updates.iter().filter(|u| u.task == t).count()).collect::<Vec<_>>(),
        [35; 3]
    );
    let verified =
        mfea_rl(&["replay", "--verify", out.join("three/run-0/evolve.mcap").to_str().unwrap()], "");
    assert!(verified.status.success(), "{}", stderr(&verified));
    assert!(stderr(&verified).contains("verified"), "{}", stderr(&verified));
    let replayed = mfea_rl(&["replay", out.join("three-mfea/run-0/evolve.mcap").to_str().unwrap()], "");
    assert!(replayed.status.success(), "{}", stderr(&replayed));
    let analysed = mfea_rl(&["analyse", out.to_str().unwrap()], "");
    assert!(analysed.status.success(), "{}", stderr(&analysed));
    let injections = std::fs::read_to_string(out.join("analysis/injections.csv")).unwrap();
    assert!(injections.contains("three,pendulum:A,migration,3,"), "{injections}");
    assert!(injections.contains("three,cartpole:A,refinement,6,"), "{injections}");
    let tables = std::fs::read_to_string(out.join("analysis/tables.md")).unwrap();
    assert!(tables.contains("| three-mfea | cartpole:A | mfea-dql | three | 1 |"), "{tables}");
    assert!(out.join("analysis/algorithms-three-mfea-seconds.svg").exists());
    crate::common::assert_analysis_tables_documented(&out.join("analysis"));
}

#[test]
fn the_python_mcap_reader_decodes_a_hybrids_injections() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "hybrid.toml", HYBRID);
    let out = dir.path().join("out");
    assert!(evolve(&pipeline, &out, &["--experiment", "three"]).status().unwrap().success());
    let path = out.join("three/run-0/evolve.mcap");
    let summary: serde_json::Value =
        serde_json::from_str(&run_python("check_evolve_log.py", &[&path])).unwrap();
    let log = read_log(&path).unwrap();
    assert_eq!(summary["algorithm"], "mfea-dql");
    assert_eq!(summary["learner_options"], "hybrid");
    let injections = summary["injections"].as_array().unwrap();
    assert_eq!(injections.len(), log.injections.len());
    for (theirs, ours) in injections.iter().zip(&log.injections) {
        assert_eq!(theirs["genome_id"], ours.genome_id);
        assert_eq!(theirs["source_id"], ours.source_id);
        assert_eq!(theirs["task"], ours.task);
        assert_eq!(theirs["fitness_after"].as_f64().unwrap(), ours.fitness_after);
    }
    // Genomes of both kinds: genes (evolved, migrated, refined), weights (the snapshots).
    assert_eq!(
        summary["genes_per_genome"],
        serde_json::json!([0, log.header.experiment().layout().unwrap().dimension])
    );
}

#[test]
fn a_hybrid_log_is_the_same_on_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "hybrid.toml", HYBRID);
    let logs: Vec<_> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.path().join(format!("threads-{threads}"));
            let status = evolve(&pipeline, &out, &["--experiment", "three"])
                .env("RAYON_NUM_THREADS", threads)
                .status()
                .unwrap();
            assert!(status.success());
            messages(&out.join("three/run-0/evolve.mcap"))
        })
        .collect();
    assert_eq!(logs[0], logs[1]);
}

#[test]
fn a_killed_hybrid_run_resumes_to_the_uninterrupted_runs_messages() {
    let dir = tempfile::tempdir().unwrap();
    let slow = HYBRID.replace("generations = 6", "generations = 40");
    let pipeline = write_pipeline(dir.path(), "slow.toml", &slow);
    let only = ["--experiment", "three"];
    let reference_out = dir.path().join("reference");
    assert!(evolve(&pipeline, &reference_out, &only).status().unwrap().success());
    let reference = messages(&reference_out.join("three/run-0/evolve.mcap"));
    let out = dir.path().join("killed");
    let partial = out.join("three/run-0/evolve.mcap.partial");
    let mut child =
        evolve(&pipeline, &out, &only).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if (partial.exists() && complete_generations(&partial) >= 3) || Instant::now() > deadline {
            child.kill().unwrap();
            break;
        }
        if child.try_wait().unwrap().is_some() {
            panic!("the run finished before it could be killed; make it slower");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.wait().unwrap();
    assert!(partial.exists());
    let resumed = evolve(&pipeline, &out, &[&only[..], &["--resume"]].concat()).output().unwrap();
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(messages(&out.join("three/run-0/evolve.mcap")), reference);
    assert!(!partial.exists());
}

#[test]
fn the_pipeline_command_runs_a_hybrid_through_every_stage_and_then_has_nothing_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "hybrid.toml", HYBRID);
    let out = dir.path().join("out");
    let first = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    assert!(first.status.success(), "{}", stderr(&first));
    assert!(out.join("three/run-0/episodes.parquet").exists());
    assert!(out.join("analysis/injections.csv").exists());
    let log = out.join("three/run-0/evolve.mcap");
    let before = std::fs::read(&log).unwrap();
    let again = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(std::fs::read(&log).unwrap(), before);
}

/// Three tasks trained at once by gradient on one trunk.
const MULTITASK: &str = r#"
name = "multitask"
seed = 6
[defaults]
episodes = 3
max_steps = 200
test_episodes = 4
runs = 1
[[experiment]]
name = "together"
tasks = ["cartpole:A", "acrobot:A", "pendulum:A"]
algorithm = "multitask-dql"
steps = 3000
eval_every = 1000
log_every = 50
"#;

#[test]
fn multitask_dql_trains_every_task_at_once_through_every_stage_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "multitask.toml", MULTITASK);
    let out = dir.path().join("out");
    let first = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    assert!(first.status.success(), "{}", stderr(&first));
    let path = out.join("together/run-0/evolve.mcap");
    let log = read_log(&path).unwrap();
    assert_eq!(log.header.settings.algorithm_name(), "multitask-dql");
    assert_eq!(log.header.settings.shared_layers, 3, "the trunk is the shared layers in force");
    // Every task's network at each of the 4 evaluations, each with its own training episodes.
    assert_eq!(log.genomes.len(), 12);
    assert!(log.genomes.iter().all(|g| g.genes.is_empty() && !g.weights.is_empty()));
    for task in 0..3 {
        let steps: u32 = log.training_episodes.iter().filter(|e| e.task == task).map(|e| e.length).sum();
        assert_eq!(steps, 3000, "task {task}");
    }
    let verified = mfea_rl(&["replay", "--verify", "--force", path.to_str().unwrap()], "");
    assert!(verified.status.success(), "{}", stderr(&verified));
    assert!(out.join("together/run-0/episodes.parquet").exists());
    // An interrupted run is run again from its start, to the same messages.
    let reference = messages(&path);
    let partial = out.join("together/run-0/evolve.mcap.partial");
    std::fs::copy(&path, &partial).unwrap();
    let bytes = std::fs::read(&partial).unwrap();
    std::fs::write(&partial, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::remove_file(&path).unwrap();
    let resumed = evolve(&pipeline, &out, &["--resume"]).output().unwrap();
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(messages(&path), reference);
}

#[test]
fn hybrid_keys_are_refused_where_they_do_not_apply() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("algorithm = \"mfea-dql\"\nsteps = 1000", "`steps` does not apply to algorithm mfea-dql"),
        (
            "algorithm = \"mfea-dql\"\nexploration = \"boltzmann\"",
            "`exploration` does not apply to algorithm mfea-dql",
        ),
        (
            "algorithm = \"mfea-dql\"\ntransfer_layers = 2",
            "`transfer_layers` does not apply to algorithm mfea-dql (experiment `x`): it is a key of algorithm dql-transfer",
        ),
        (
            "algorithm = \"mfea-dql\"\nrefinement = \"darwinian\"",
            "`refinement` must be one of lamarckian, baldwinian, got `darwinian`",
        ),
        ("algorithm = \"mfea-dql\"\nrefine = 1\nrefine_steps = 0", "refine_steps"),
        (
            "algorithm = \"mfea-dql\"\nactivation = \"tanh\"",
            "relu (the gradient learners' networks are ReLU networks)",
        ),
        (
            "algorithm = \"mfea-dql\"\nrmp_raise = 0.1",
            "`rmp_raise` applies to algorithm amfea only; experiment `x` runs mfea-dql",
        ),
        ("refine = 2", "`refine` applies to algorithm mfea-dql only; experiment `x` runs mfea"),
        (
            "algorithm = \"dqn\"\nmigration_period = 3",
            "`migration_period` applies to algorithm mfea-dql only",
        ),
        (
            "algorithm = \"dqn\"\nshared_trunk = true",
            "`shared_trunk` applies to algorithms mfea-dql and multitask-dql only",
        ),
        (
            "algorithm = \"multitask-dql\"\nrefine = 1",
            "`refine` applies to algorithm mfea-dql only; experiment `x` runs multitask-dql",
        ),
        (
            "algorithm = \"dql-transfer\"\nrefine = 1",
            "`refine` applies to algorithm mfea-dql only; experiment `x` runs dql-transfer",
        ),
    ];
    for (keys, expected) in cases {
        let tasks =
            if keys.contains("\"dqn\"") { "[\"cartpole:A\"]" } else { "[\"cartpole:A\", \"pendulum:A\"]" };
        let text = format!("name = \"p\"\nseed = 1\n[[experiment]]\nname = \"x\"\ntasks = {tasks}\n{keys}\n");
        let pipeline = write_pipeline(dir.path(), "bad.toml", &text);
        let refused = mfea_rl(
            &["evolve", pipeline.to_str().unwrap(), "--out", dir.path().join("o").to_str().unwrap()],
            "",
        );
        assert!(!refused.status.success(), "{keys}");
        assert!(stderr(&refused).contains(expected), "{keys}: {}", stderr(&refused));
        assert!(stderr(&refused).contains("bad.toml"), "{keys}: {}", stderr(&refused));
    }
}

#[test]
fn a_hybrid_whose_learner_diverges_ends_with_that_generation_before_anything_migrates() {
    let dir = tempfile::tempdir().unwrap();
    // Learners that diverge (`common::DIVERGING_DQN`): acrobot's overflows in its first updates.
    let text = r#"
name = "diverging"
seed = 4
[defaults]
population = 10
generations = 4
episodes = 2
test_episodes = 3
runs = 1
[[experiment]]
name = "hyb"
tasks = ["acrobot:A", "cartpole:A"]
algorithm = "mfea-dql"
{DIVERGING_DQN}updates_per_generation = 600
migration_period = 1
"#;
    let text = text.replace("{DIVERGING_DQN}", common::DIVERGING_DQN);
    let pipeline = write_pipeline(dir.path(), "diverging.toml", &text);
    let out = dir.path().join("out");
    let ran = mfea_rl(&["pipeline", pipeline.to_str().unwrap(), "--out", out.to_str().unwrap()], "");
    let said = stderr(&ran);
    assert!(ran.status.success(), "{said}");
    assert!(said.contains("warning: hyb run 0: the learner of acrobot:A diverged in iteration 0"), "{said}");
    let log = read_log(out.join("hyb/run-0/evolve.mcap")).unwrap();
    let finished = log.finished.as_ref().unwrap();
    let divergence = finished.diverged.as_ref().expect("recorded as diverged");
    assert_eq!((divergence.iteration, divergence.task), (0, 0), "{divergence:?}");
    assert_eq!(finished.generations, 0, "the run ended with the generation it diverged in");
    // Nothing of the diverged learner entered the population.
    assert!(log.genomes.iter().all(|g| g.operator != Operator::Migration));
    assert!(log.genomes.iter().all(|g| g.genes.iter().all(|x| x.is_finite())));
    assert!(finished.best.iter().all(|b| b.fitness.is_finite()));
    let returns = std::fs::read_to_string(out.join("analysis/test-returns.csv")).unwrap();
    // experiment, task, K, runs counted, runs diverged, test episodes.
    assert!(returns.contains("hyb,acrobot:A,2,0,1,0,"), "{returns}");
}
