//! Fitness evaluation: the lockstep engine against the scalar reference, thread-count
//! independence, and single-episode re-runs from logged seeds.

use mfea_rl::env::TaskSpec;
use mfea_rl::eval::{Candidate, EpisodeSettings, Evaluation, Evaluator, Parameters, episode_seed};
use mfea_rl::policy::{Activation, UnifiedLayout};
use mfea_rl::rng::{Purpose, rng_for, unit_f64};

const TASKS: [&str; 6] = ["cartpole:A", "cartpole:D", "acrobot:B", "acrobot:D", "pendulum:A", "pendulum:D"];

fn evaluator(activation: Activation, episodes: u32, max_steps: u32) -> Evaluator {
    let tasks: Vec<TaskSpec> = TASKS.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
    let layout = UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], activation, 3, (-1.0, 1.0)).unwrap();
    Evaluator::new(tasks, layout, EpisodeSettings::new(episodes, max_steps).unwrap()).unwrap()
}

fn genomes(count: usize, dimension: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = rng_for(seed);
    (0..count).map(|_| (0..dimension).map(|_| unit_f64(&mut rng)).collect()).collect()
}

fn candidates(genomes: &[Vec<f64>]) -> Vec<Candidate<'_>> {
    genomes
        .iter()
        .enumerate()
        .map(|(i, genes)| Candidate { genome_id: 1000 + i as u64, genes, task: i % TASKS.len() })
        .collect()
}

/// An evaluation as raw bits: (genome, task, mean, steps, [(seed, return, length, terminated)]).
type EvaluationBits = (u64, usize, u64, u64, Vec<(u64, u64, u32, bool)>);

fn bits(evaluations: &[Evaluation]) -> Vec<EvaluationBits> {
    evaluations
        .iter()
        .map(|e| {
            let episodes =
                e.episodes.iter().map(|p| (p.seed, p.ret.to_bits(), p.length, p.terminated)).collect();
            (e.genome_id, e.task, e.mean.to_bits(), e.env_steps, episodes)
        })
        .collect()
}

#[test]
fn the_lockstep_engine_equals_the_scalar_episode_bit_for_bit() {
    for activation in [Activation::Relu, Activation::Tanh] {
        let evaluator = evaluator(activation, 37, 300);
        let genomes = genomes(12, evaluator.layout().dimension, 5);
        let candidates = candidates(&genomes);
        let evaluations = evaluator.evaluate(42, Purpose::TrainingEpisode, &candidates).unwrap();
        for (candidate, evaluation) in candidates.iter().zip(&evaluations) {
            for episode in &evaluation.episodes {
                let mlp = evaluator.layout().decode(candidate.genes, candidate.task);
                let alone =
                    evaluator.run_episode(&mlp, None, candidate.task, episode.seed, &mut |_| {}).unwrap();
                assert_eq!(
                    alone.ret.to_bits(),
                    episode.ret.to_bits(),
                    "{activation:?} {} ep {}",
                    TASKS[candidate.task],
                    episode.index
                );
                assert_eq!((alone.length, alone.terminated), (episode.length, episode.terminated));
            }
        }
    }
}

#[test]
fn a_network_evaluated_by_its_weights_equals_its_genome_evaluated_by_its_genes() {
    // 70 episodes: two units of work, the second one short.
    let evaluator = evaluator(Activation::Relu, 70, 300);
    let genomes = genomes(6, evaluator.layout().dimension, 9);
    let candidates = candidates(&genomes);
    let by_genes = evaluator.evaluate(42, Purpose::TrainingEpisode, &candidates).unwrap();
    for (candidate, expected) in candidates.iter().zip(&by_genes) {
        let weights = evaluator.layout().decode(candidate.genes, candidate.task).parameters().to_vec();
        let mlp = evaluator.network(Parameters::Weights(&weights), candidate.task).unwrap();
        let by_weights = evaluator.evaluate_network(
            42,
            Purpose::TrainingEpisode,
            candidate.genome_id,
            candidate.task,
            &mlp,
        );
        assert_eq!(bits(&[by_weights.unwrap()]), bits(std::slice::from_ref(expected)));
    }
    let too_few = vec![0.0f32; 3];
    assert!(
        evaluator.network(Parameters::Weights(&too_few), 0).is_none(),
        "weights that do not fit are refused"
    );
}

#[test]
fn evaluations_are_identical_on_one_two_and_eight_threads() {
    let evaluator = evaluator(Activation::Relu, 70, 300); // 70 episodes: two work units each
    let genomes = genomes(18, evaluator.layout().dimension, 9);
    let candidates = candidates(&genomes);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| bits(&evaluator.evaluate(7, Purpose::TrainingEpisode, &candidates).unwrap()))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(8));
}

#[test]
fn an_evaluation_reports_its_seeds_mean_and_steps() {
    let evaluator = evaluator(Activation::Relu, 50, 300);
    let genomes = genomes(6, evaluator.layout().dimension, 3);
    let candidates = candidates(&genomes);
    for (candidate, e) in
        candidates.iter().zip(evaluator.evaluate(11, Purpose::TrainingEpisode, &candidates).unwrap())
    {
        assert_eq!(e.episodes.len(), 50);
        for (i, episode) in e.episodes.iter().enumerate() {
            assert_eq!(episode.index, i as u32);
            assert_eq!(
                episode.seed,
                episode_seed(11, Purpose::TrainingEpisode, candidate.genome_id, candidate.task, i as u32)
            );
            assert!(episode.length >= 1 && episode.length <= 300);
            assert!(
                episode.terminated
                    || episode.length == 300
                    || (TASKS[candidate.task].starts_with("pendulum") && episode.length == 200)
            );
        }
        assert_eq!(e.env_steps, e.episodes.iter().map(|p| p.length as u64).sum::<u64>());
        let sum = e.episodes.iter().fold(0.0, |acc, p| acc + p.ret);
        assert_eq!(e.mean.to_bits(), (sum / 50.0).to_bits());
        if TASKS[candidate.task].starts_with("cartpole") {
            // Reward 1 per step: the return is the length.
            assert!(e.episodes.iter().all(|p| p.ret == p.length as f64));
        }
    }
}

#[test]
fn the_episode_cap_applies_on_top_of_the_time_limit() {
    let evaluator = evaluator(Activation::Relu, 20, 25);
    let genomes = genomes(6, evaluator.layout().dimension, 4);
    for e in evaluator.evaluate(1, Purpose::TrainingEpisode, &candidates(&genomes)).unwrap() {
        assert!(e.episodes.iter().all(|p| p.length <= 25));
    }
}

#[test]
fn training_and_test_episodes_use_different_seeds() {
    let train = episode_seed(5, Purpose::TrainingEpisode, 3, 1, 0);
    let test = episode_seed(5, Purpose::TestEpisode, 3, 1, 0);
    assert_ne!(train, test);
}

#[test]
fn bench_measures_an_evolved_population_on_each_of_its_tasks_and_refuses_a_learners_log() {
    use crate::common::{TINY, evolve, stderr, write_pipeline};
    let dir = tempfile::tempdir().unwrap();
    let pipeline = write_pipeline(dir.path(), "tiny.toml", TINY);
    let out = dir.path().join("out");
    assert!(evolve(&pipeline, &out, &["--experiment", "mixed"]).status().unwrap().success());
    let log = out.join("mixed/run-0/evolve.mcap");
    let bench = |log: &std::path::Path, extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_mfea-rl"))
            .args(["bench", "--population-from", log.to_str().unwrap(), "--episodes", "2"])
            .args(["--max-steps", "20", "--repeat", "1", "--engines", "scalar", "--networks", "4x4"])
            .args(extra)
            .output()
            .unwrap()
    };
    let ran = bench(&log, &[]);
    assert!(ran.status.success(), "{}", stderr(&ran));
    let text = String::from_utf8_lossy(&ran.stdout).into_owned();
    // One row per task of the run, its members evaluated on their own tasks with its network.
    for task in ["cartpole:C/evolved", "acrobot:A/evolved", "pendulum:A/evolved"] {
        assert!(text.lines().any(|l| l.starts_with(task) && l.contains("scalar")), "{task}: {text}");
    }
    let refused = bench(&log, &["--tasks", "cartpole:A"]);
    assert!(!refused.status.success() && stderr(&refused).contains("--tasks"), "{}", stderr(&refused));

    let learner = "name = \"l\"\nseed = 1\n[[experiment]]\nname = \"dqn\"\nalgorithm = \"dqn\"\n\
                   tasks = [\"cartpole:A\"]\nsteps = 200\neval_every = 100\nepisodes = 1\n";
    let pipeline = write_pipeline(dir.path(), "learner.toml", learner);
    assert!(evolve(&pipeline, &out, &[]).status().unwrap().success());
    let refused = bench(&out.join("dqn/run-0/evolve.mcap"), &[]);
    assert!(!refused.status.success());
    assert!(stderr(&refused).contains("a dqn run has no evolved population"), "{}", stderr(&refused));
}
