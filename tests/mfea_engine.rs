//! The MFEA engine through its observer: what it reports must be internally consistent, follow
//! the paper's rules (assortative mating, vertical cultural transmission, effective-crossover
//! accounting) and be identical for any thread count.

use crate::common;

use common::EventCollector as Collector;

use mfea_rl::engine::{MatingEvent, Operator, TransferCounts};
use mfea_rl::env::TaskSpec;
use mfea_rl::eval::{EpisodeSettings, Evaluator};
use mfea_rl::mfea::{Evolution, InitialEvaluation, MfeaSettings, Selection};
use mfea_rl::policy::{Activation, UnifiedLayout};

fn evaluator(tasks: &[&str], episodes: u32, max_steps: u32) -> Evaluator {
    let tasks: Vec<TaskSpec> = tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
    let layout = UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, 3, (-1.0, 1.0)).unwrap();
    Evaluator::new(tasks, layout, EpisodeSettings::new(episodes, max_steps).unwrap()).unwrap()
}

fn settings(population: usize, generations: u32, rmp: f64) -> MfeaSettings {
    MfeaSettings { population, generations, rmp, ..MfeaSettings::default() }
}

fn collect(evaluator: &Evaluator, settings: MfeaSettings, seed: u64) -> Collector {
    let mut collector = Collector::default();
    Evolution::new(settings, evaluator, seed).unwrap().run(&mut collector).unwrap();
    collector
}

#[test]
fn every_event_is_consistent_with_the_papers_rules() {
    let evaluator = evaluator(&["cartpole:A", "cartpole:B", "acrobot:A"], 4, 60);
    let c = collect(&evaluator, settings(12, 5, 0.3), 3);
    // Genome ids are consecutive; 12 initial, then 12 per generation.
    assert_eq!(c.genomes.len(), 12 * 6);
    assert!(c.genomes.iter().enumerate().all(|(i, g)| g.0 == i as u64));
    // Paper initialisation: individual i on task i mod K only.
    for g in &c.genomes[..12] {
        assert_eq!((g.2, g.4), (Operator::Initial, g.0 as usize % 3));
    }
    assert_eq!(c.evaluations.len(), 12 * 6, "one evaluation per genome (vertical cultural transmission)");
    let skill_of = |id: u64| c.genomes[id as usize].4;
    for (generation, e) in &c.evaluations {
        assert_eq!(e.task, skill_of(e.genome_id), "evaluated on its own skill factor");
        assert_eq!(*generation, c.genomes[e.genome_id as usize].1);
    }
    let fitness_of = |id: u64| c.evaluations.iter().find(|(_, e)| e.genome_id == id).unwrap().1.mean;
    assert_eq!(c.matings.len(), 6 * 5);
    let mut tally = TransferCounts::new(3);
    for m in &c.matings {
        let same = m.skill_factors[0] == m.skill_factors[1];
        assert_eq!(m.crossover, same || m.rmp_draw < 0.3, "assortative mating rule");
        assert_eq!(m.skill_factors, [skill_of(m.parents[0]), skill_of(m.parents[1])]);
        for child in &m.children {
            let genome = &c.genomes[child.genome_id as usize];
            assert_eq!(child.skill_factor, genome.4);
            assert_eq!(child.fitness, fitness_of(child.genome_id));
            assert_eq!(child.imitated_parent_fitness, fitness_of(child.imitated_parent));
            assert_eq!(
                child.skill_factor,
                skill_of(child.imitated_parent),
                "inherits the imitated parent's task"
            );
            if m.crossover {
                assert_eq!((genome.2, &genome.3), (Operator::Crossover, &m.parents.to_vec()));
                assert_eq!(child.effective, child.fitness > child.imitated_parent_fitness);
                let donor = if child.imitated_parent == m.parents[0] {
                    m.skill_factors[1]
                } else {
                    m.skill_factors[0]
                };
                tally.record(donor, child.skill_factor, child.effective);
            } else {
                assert_eq!(genome.2, Operator::Mutation);
                assert_eq!(genome.3, vec![child.imitated_parent]);
                assert!(!child.effective);
            }
        }
    }
    assert_eq!(c.generations.last().unwrap().4, tally, "transfer counts are the tally of the matings");
    // Every generation keeps 12 and counts evaluations exactly.
    for (g, members, evaluations, _, _) in &c.generations {
        assert_eq!(members.len(), 12);
        assert_eq!(*evaluations, 12 * (*g as u64 + 1));
    }
    let steps: u64 = c.evaluations.iter().map(|(_, e)| e.env_steps).sum();
    assert_eq!(c.generations.last().unwrap().3, steps);
}

#[test]
fn assortative_mating_crosses_tasks_at_rate_rmp() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 1, 5);
    for rmp in [0.0, 0.3, 1.0] {
        let c = collect(&evaluator, settings(40, 60, rmp), 11);
        let across: Vec<&MatingEvent> =
            c.matings.iter().filter(|m| m.skill_factors[0] != m.skill_factors[1]).collect();
        let crossed = across.iter().filter(|m| m.crossover).count() as f64 / across.len() as f64;
        assert!(across.len() > 300, "{} cross-task pairs", across.len());
        // Binomial sd for 0.3 over ~600 pairs is ~0.02.
        assert!((crossed - rmp).abs() < 0.07, "rmp {rmp}: crossover rate {crossed}");
        assert!(c.matings.iter().filter(|m| m.skill_factors[0] == m.skill_factors[1]).all(|m| m.crossover));
    }
}

#[test]
fn the_same_seed_gives_the_same_run_on_one_and_two_threads() {
    let evaluator = evaluator(&["cartpole:A", "pendulum:A"], 3, 50);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| collect(&evaluator, settings(10, 4, 0.3), 21))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_ne!(one, collect(&evaluator, settings(10, 4, 0.3), 22), "another seed gives another run");
}

#[test]
fn initial_evaluation_all_evaluates_every_individual_on_every_task() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 2, 30);
    let s = MfeaSettings { initial_evaluation: InitialEvaluation::All, ..settings(8, 1, 0.3) };
    let c = collect(&evaluator, s, 5);
    assert_eq!(c.evaluations.iter().filter(|(g, _)| *g == 0).count(), 16);
    assert_eq!(c.evaluations.iter().filter(|(g, _)| *g == 1).count(), 8);
}

#[test]
fn an_evaluation_budget_stops_before_it_would_be_exceeded() {
    let evaluator = evaluator(&["cartpole:A"], 2, 20);
    let s = MfeaSettings { max_evaluations: Some(35), generations: 100, ..settings(10, 0, 0.3) };
    let c = collect(&evaluator, s, 1);
    assert_eq!(c.generations.last().unwrap().2, 30, "10 initial + 2 generations of 10");
}

#[test]
fn per_task_selection_runs_and_keeps_every_task() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A", "pendulum:A"], 2, 30);
    let s = MfeaSettings { selection: Selection::PerTask, ..settings(12, 3, 0.3) };
    let c = collect(&evaluator, s, 9);
    let (_, members, ..) = c.generations.last().unwrap();
    for task in 0..3 {
        assert_eq!(members.iter().filter(|m| m.1 == task).count(), 4);
    }
}

#[test]
fn bad_settings_are_refused_with_their_name() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 1, 10);
    let refuse = |s: MfeaSettings| Evolution::new(s, &evaluator, 0).err().expect("refused").to_string();
    assert!(
        refuse(settings(7, 1, 0.3))
            .contains("setting `population` must be an even number from 2 to 100000, got 7")
    );
    assert!(refuse(settings(10, 1, 1.5)).contains("setting `rmp` must be a number in [0, 1], got 1.5"));
    assert!(refuse(settings(10, 1, f64::NAN)).contains("setting `rmp` must be a number in [0, 1], got NaN"));
    assert!(refuse(MfeaSettings { sbx_eta: -1.0, ..settings(10, 1, 0.3) }).contains("`sbx_eta`"));
}
