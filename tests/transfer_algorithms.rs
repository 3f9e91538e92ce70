//! The algorithms beyond the paper through the engine's observer: sequential transfer copies
//! and freezes exactly the source's layers, A-MFEA crosses tasks only in shared layers and its
//! recorded rmp follows its rule, MFEA-II mates at its learned rmp; all are identical for any
//! thread count.

use crate::common;

use common::EventCollector as Collector;

use mfea_rl::engine::{Operator, RmpMatrices};
use mfea_rl::env::TaskSpec;
use mfea_rl::eval::{EpisodeSettings, Evaluator};
use mfea_rl::mfea::{
    Algorithm, AmfeaOptions, Evolution, LayerTransfer, MfeaSettings, Schedule, SequentialOptions,
};
use mfea_rl::policy::{Activation, UnifiedLayout};

fn evaluator(tasks: &[&str], episodes: u32, max_steps: u32) -> Evaluator {
    let tasks: Vec<TaskSpec> = tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
    let layout = UnifiedLayout::for_tasks(&tasks, &[8, 8], Activation::Relu, 2, (-1.0, 1.0)).unwrap();
    Evaluator::new(tasks, layout, EpisodeSettings::new(episodes, max_steps).unwrap()).unwrap()
}

fn settings(algorithm: Algorithm, population: usize, generations: u32) -> MfeaSettings {
    MfeaSettings { population, generations, algorithm, ..MfeaSettings::default() }
}

fn collect(evaluator: &Evaluator, settings: MfeaSettings, seed: u64) -> Collector {
    let mut collector = Collector::default();
    Evolution::new(settings, evaluator, seed).unwrap().run(&mut collector).unwrap();
    collector
}

fn slot_genes(evaluator: &Evaluator, genes: &[u64]) -> Vec<u64> {
    evaluator.layout().slots.iter().flat_map(|s| genes[s.start..s.end].to_vec()).collect()
}

#[test]
fn sequential_transfer_with_frozen_layers_leaves_them_bit_identical_to_the_sources() {
    let evaluator = evaluator(&["cartpole:A", "cartpole:C", "acrobot:A"], 3, 60);
    let options = SequentialOptions { source: 1, source_share: None, freeze: true };
    let s = settings(Algorithm::SequentialTransfer(options), 24, 6);
    let schedule = Schedule::new(&s, &options, 3).unwrap();
    let c = collect(&evaluator, s, 4);
    let source_end = schedule.phases[0].last;
    let source_best = c.best[source_end as usize][1].1;
    let frozen = slot_genes(&evaluator, &c.genomes[source_best as usize].5);
    let mut checked = 0;
    for g in c.genomes.iter().filter(|g| g.4 != 1 && g.1 > source_end) {
        assert_eq!(slot_genes(&evaluator, &g.5), frozen, "genome {} ({:?})", g.0, g.2);
        checked += 1;
    }
    assert!(checked >= 2 * 8 * 2, "{checked} target genomes checked");
    // A transfer genome names the source's best and the target genome it started from, whose
    // own layers it keeps.
    for g in c.genomes.iter().filter(|g| g.2 == Operator::Transfer) {
        assert_eq!(g.3[0], source_best);
        let start = &c.genomes[g.3[1] as usize];
        assert_eq!((start.4, start.1), (g.4, 0), "starts from the target's own generation-0 genome");
        let own = evaluator.layout().slots.last().unwrap().end;
        assert_eq!(g.5[own..], start.5[own..]);
    }
    // The final best network of each target has the source's shared layers, weight for weight.
    let last = c.best.last().unwrap();
    for target in [0, 2] {
        let best = &c.genomes[last[target].1 as usize];
        assert_eq!(slot_genes(&evaluator, &best.5), frozen);
    }
}

#[test]
fn sequential_transfer_without_freezing_starts_from_the_sources_layers_and_moves_them() {
    let evaluator = evaluator(&["cartpole:A", "cartpole:C"], 3, 60);
    let unfrozen = SequentialOptions { freeze: false, ..SequentialOptions::default() };
    let mut s = settings(Algorithm::SequentialTransfer(unfrozen), 20, 12);
    // Mutate often so that the shared genes surely move.
    s.pm_prob = Some(0.2);
    let c = collect(&evaluator, s, 5);
    let transfers: Vec<_> = c.genomes.iter().filter(|g| g.2 == Operator::Transfer).collect();
    assert_eq!(transfers.len(), 10);
    let source = slot_genes(&evaluator, &c.genomes[transfers[0].3[0] as usize].5);
    assert!(transfers.iter().all(|g| slot_genes(&evaluator, &g.5) == source));
    let later = c.genomes.iter().filter(|g| g.4 == 1 && g.1 > transfers[0].1);
    assert!(later.clone().count() > 0);
    assert!(
        later.into_iter().any(|g| slot_genes(&evaluator, &g.5) != source),
        "the copied layers are searched"
    );
}

#[test]
fn sequential_transfer_evolves_one_task_at_a_time_within_mfeas_budget() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A", "pendulum:A"], 2, 40);
    let s = settings(Algorithm::SequentialTransfer(SequentialOptions::default()), 30, 8);
    let schedule = Schedule::new(&s, &SequentialOptions::default(), 3).unwrap();
    let c = collect(&evaluator, s, 6);
    let (_, members, evaluations, ..) = c.generations.last().unwrap();
    assert_eq!(*evaluations, schedule.evaluations);
    assert!(*evaluations <= 30 * 9, "no more than MFEA's {} evaluations", 30 * 9);
    assert_eq!(members.len(), 3 * schedule.phase_population, "every task keeps its members");
    for phase in &schedule.phases {
        for (generation, e) in &c.evaluations {
            if (phase.first..=phase.last).contains(generation) {
                assert_eq!(e.task, phase.task, "generation {generation} belongs to task {}", phase.task);
            }
        }
    }
    // Nothing crosses tasks.
    assert!(c.matings.iter().all(|m| m.skill_factors[0] == m.skill_factors[1]));
}

#[test]
fn amfea_crosses_tasks_only_in_the_shared_layers_it_records() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 2, 40);
    // Without mutation, and without crossover within the task, a child is its parent exactly
    // outside the layers it took.
    let alone = AmfeaOptions { within_task: false, ..AmfeaOptions::default() };
    let s = MfeaSettings { pm_prob: Some(0.0), rmp: 0.5, ..settings(Algorithm::Amfea(alone), 20, 6) };
    let c = collect(&evaluator, s, 7);
    let slots = evaluator.layout().slots.clone();
    let mut took_some = 0;
    for m in c.matings.iter().filter(|m| m.skill_factors[0] != m.skill_factors[1]) {
        for child in &m.children {
            let genes = &c.genomes[child.genome_id as usize].5;
            let parent = &c.genomes[child.imitated_parent as usize].5;
            assert_eq!(child.skill_factor, c.genomes[child.imitated_parent as usize].4);
            for (i, (g, p)) in genes.iter().zip(parent).enumerate() {
                let layer = slots.iter().position(|s| (s.start..s.end).contains(&i));
                if layer.is_none_or(|l| !child.donor_layers.contains(&(l as u32))) {
                    assert_eq!(g, p, "gene {i} of child {} outside its donor layers", child.genome_id);
                }
            }
            took_some += usize::from(!child.donor_layers.is_empty());
        }
    }
    assert!(took_some > 10, "{took_some} children took layers");
}

#[test]
fn amfea_within_task_crosses_a_childs_own_layers_with_a_member_of_its_task() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 2, 40);
    assert!(AmfeaOptions::default().within_task, "the default");
    let s =
        MfeaSettings { pm_prob: Some(0.0), rmp: 0.5, ..settings(Algorithm::parse("amfea").unwrap(), 20, 6) };
    let c = collect(&evaluator, s, 7);
    let own_start = evaluator.layout().slots.last().unwrap().end;
    let (mut checked, mut crossed) = (0, 0);
    for m in c.matings.iter().filter(|m| m.skill_factors[0] != m.skill_factors[1]) {
        for child in &m.children {
            let genome = &c.genomes[child.genome_id as usize];
            // [parent, other task's parent if a layer came from it, own task's partner].
            let partner = *genome.3.last().unwrap();
            assert_eq!(genome.3.len(), if child.donor_layers.is_empty() { 2 } else { 3 });
            assert_eq!((genome.2, genome.3[0]), (Operator::Crossover, child.imitated_parent));
            assert_eq!(c.genomes[partner as usize].4, child.skill_factor, "the partner shares its task");
            // Its own layers are not its parent's (mutation is off): they were crossed.
            let parent = &c.genomes[genome.3[0] as usize].5;
            crossed += usize::from(genome.5[own_start..] != parent[own_start..]);
            checked += 1;
        }
        // The pair "crossed over" only if a child took a layer from the other task.
        assert_eq!(m.crossover, m.children.iter().any(|child| !child.donor_layers.is_empty()));
    }
    assert!(checked > 20 && crossed * 10 > checked * 9, "{crossed} of {checked} children crossed");
}

#[test]
fn amfea_recorded_rmp_follows_its_update_rule_from_the_recorded_matings() {
    let evaluator = evaluator(&["cartpole:A", "cartpole:B", "acrobot:A"], 2, 40);
    let options = AmfeaOptions::default();
    let c = collect(&evaluator, settings(Algorithm::Amfea(options), 30, 8), 8);
    let mut rmp = RmpMatrices::uniform(3, 2, 0.3);
    assert_eq!(c.rmp[0], (0, rmp.clone()));
    let mut moved = false;
    for (generation, recorded) in &c.rmp[1..] {
        let events: Vec<LayerTransfer> = c
            .matings
            .iter()
            .filter(|m| m.generation == *generation)
            .flat_map(|m| {
                m.children.iter().flat_map(move |child| {
                    let donor = if child.imitated_parent == m.parents[0] {
                        m.skill_factors[1]
                    } else {
                        m.skill_factors[0]
                    };
                    child.donor_layers.iter().map(move |&layer| LayerTransfer {
                        layer: layer as usize,
                        donor,
                        receiver: child.skill_factor,
                        effective: child.effective,
                    })
                })
            })
            .collect();
        options.update(&mut rmp, &events);
        assert_eq!(&rmp, recorded, "generation {generation}");
        moved |= recorded.values.iter().any(|&v| v != 0.3 && v != 1.0);
    }
    assert!(moved, "the rmp adapts");
}

#[test]
fn mfea2_mates_across_tasks_at_its_learned_rmp_and_otherwise_within_each_task() {
    let evaluator = evaluator(&["cartpole:A", "pendulum:A", "acrobot:A"], 2, 40);
    let c = collect(&evaluator, settings(Algorithm::Mfea2, 30, 6), 9);
    assert_eq!(c.rmp.len(), 7);
    let mut intra = 0;
    for m in &c.matings {
        let (a, b) = (m.skill_factors[0], m.skill_factors[1]);
        let rmp = &c.rmp[m.generation as usize - 1].1;
        assert_eq!(rmp.get(0, a, b), rmp.get(0, b, a));
        assert_eq!(
            m.crossover,
            a == b || m.rmp_draw < rmp.get(0, b, a),
            "mating {} of {}",
            m.index,
            m.generation
        );
        if !m.crossover {
            // Each parent gets a child by crossover with a partner of its own task.
            for (child, (parent, task)) in m.children.iter().zip(m.parents.iter().zip(m.skill_factors)) {
                let genome = &c.genomes[child.genome_id as usize];
                assert_eq!((genome.2, genome.3[0], genome.4), (Operator::Crossover, *parent, task));
                let partner = genome.3[1];
                assert!(partner != *parent && child.imitated_parent == *parent);
                let members = &c.generations[m.generation as usize - 1].1;
                assert_eq!(members.iter().find(|p| p.0 == partner).unwrap().1, task, "a partner of its task");
            }
            intra += 1;
        }
    }
    assert!(intra > 20, "{intra} pairs fell back to crossover within their tasks");
}

#[test]
fn every_algorithm_gives_the_same_run_on_one_and_two_threads() {
    let evaluator = evaluator(&["cartpole:A", "pendulum:A"], 3, 50);
    for algorithm in ["mfea2", "amfea", "sequential-transfer"].map(|name| Algorithm::parse(name).unwrap()) {
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| collect(&evaluator, settings(algorithm, 12, 5), 21))
        };
        let one = run(1);
        assert_eq!(one, run(2), "{}", algorithm.name());
        assert_ne!(one, collect(&evaluator, settings(algorithm, 12, 5), 22), "another seed, another run");
    }
}

#[test]
fn algorithm_settings_out_of_range_are_refused_with_their_name() {
    let evaluator = evaluator(&["cartpole:A", "acrobot:A"], 1, 10);
    let refuse = |s: MfeaSettings| Evolution::new(s, &evaluator, 0).err().expect("refused").to_string();
    let s = settings(Algorithm::Amfea(AmfeaOptions { rmp_min: 0.5, ..AmfeaOptions::default() }), 10, 2);
    assert!(refuse(s).contains("setting `rmp` must be within rmp_bounds with algorithm amfea, got 0.3"));
    let s = settings(
        Algorithm::SequentialTransfer(SequentialOptions { source: 2, ..SequentialOptions::default() }),
        10,
        2,
    );
    assert!(refuse(s).contains("setting `source` must be one of the experiment's tasks, got 2"));
    let s = settings(Algorithm::SequentialTransfer(SequentialOptions::default()), 4, 1);
    assert!(refuse(s).contains("sequential-transfer"));
}
