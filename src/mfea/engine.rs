//! The loop: initialisation, then generation after generation, each from its own random stream.

use super::operators::{permutation, polynomial_mutation, sbx};
use super::ranking::{assign, select};
use super::{
    Best, ChildOutcome, FinishedEvent, GenerationEvent, GenomeEvent, Individual, InitialEvaluation,
    MatingEvent, MfeaSettings, Observer, Operator, TransferCounts,
};
use crate::Result;
use crate::eval::{Candidate, Evaluator};
use crate::rng::{Purpose, derive_seed, rng_for, unit_f64};

/// Everything a run needs to continue: the population after the last completed generation and
/// the counters. Nothing random is kept: the next generation's stream derives from its number.
#[derive(Debug, Clone, PartialEq)]
pub struct RunState {
    pub generation: u32,
    pub population: Vec<Individual>,
    pub next_id: u64,
    pub evaluations: u64,
    pub env_steps: u64,
    pub transfer: TransferCounts,
}

/// The algorithm bound to its settings, tasks and run seed.
pub struct Mfea<'e> {
    settings: MfeaSettings,
    evaluator: &'e Evaluator,
    run_seed: u64,
    tasks: usize,
}

/// A child before evaluation.
struct Offspring {
    genes: Vec<f64>,
    skill_factor: usize,
    operator: Operator,
    parents: Vec<u64>,
    /// Index in the population of the parent whose skill factor it took.
    imitated: usize,
    /// Index of the other parent, for crossover children.
    donor: Option<usize>,
}

impl<'e> Mfea<'e> {
    pub fn new(settings: MfeaSettings, evaluator: &'e Evaluator, run_seed: u64) -> Result<Self> {
        let tasks = evaluator.tasks().len();
        settings.validate(tasks)?;
        Ok(Self { settings, evaluator, run_seed, tasks })
    }

    pub fn settings(&self) -> &MfeaSettings {
        &self.settings
    }

    /// The per-gene mutation probability in force.
    pub fn pm_prob(&self) -> f64 {
        self.settings.pm_prob.unwrap_or(1.0 / self.evaluator.layout().dimension as f64)
    }

    fn generation_rng(&self, generation: u32) -> crate::rng::Rng {
        rng_for(derive_seed(self.run_seed, Purpose::Generation, &[generation as u64]))
    }

    /// Whether the budget forbids another generation.
    pub fn is_done(&self, state: &RunState) -> bool {
        state.generation >= self.settings.generations
            || self
                .settings
                .max_evaluations
                .is_some_and(|budget| state.evaluations + self.settings.population as u64 > budget)
    }

    /// Runs from scratch to the end of the budget.
    pub fn run(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let state = self.initialize(observer)?;
        self.run_from(state, observer)
    }

    /// Continues a run from a completed generation to the end of the budget.
    pub fn run_from(&self, mut state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        while !self.is_done(&state) {
            state = self.step(state, observer)?;
        }
        observer.finished(&FinishedEvent {
            generations: state.generation,
            evaluations: state.evaluations,
            env_steps: state.env_steps,
            best: best_per_task(&state.population, self.tasks),
        })?;
        Ok(state)
    }

    /// Generation 0: `population` genomes of uniform genes (drawn genome by genome, gene by
    /// gene, from generation 0's stream), evaluated as `initial_evaluation` says.
    pub fn initialize(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let (size, dimension) = (self.settings.population, self.evaluator.layout().dimension);
        let mut rng = self.generation_rng(0);
        let genomes: Vec<Vec<f64>> =
            (0..size).map(|_| (0..dimension).map(|_| unit_f64(&mut rng)).collect()).collect();
        let candidates: Vec<Candidate> = match self.settings.initial_evaluation {
            InitialEvaluation::Paper => genomes
                .iter()
                .enumerate()
                .map(|(i, genes)| Candidate { genome_id: i as u64, genes, task: i % self.tasks })
                .collect(),
            InitialEvaluation::All => genomes
                .iter()
                .enumerate()
                .flat_map(|(i, genes)| {
                    (0..self.tasks).map(move |task| Candidate { genome_id: i as u64, genes, task })
                })
                .collect(),
        };
        let evaluations = self.evaluator.evaluate(self.run_seed, Purpose::TrainingEpisode, &candidates);
        let mut population: Vec<Individual> = genomes
            .into_iter()
            .enumerate()
            .map(|(i, genes)| Individual {
                id: i as u64,
                genes,
                fitness: vec![None; self.tasks],
                skill_factor: i % self.tasks,
                ranks: Vec::new(),
                scalar_fitness: 0.0,
            })
            .collect();
        for e in &evaluations {
            population[e.genome_id as usize].fitness[e.task] = Some(e.mean);
        }
        assign(&mut population, self.tasks);
        for individual in &population {
            observer.genome(&GenomeEvent {
                id: individual.id,
                generation: 0,
                operator: Operator::Initial,
                parents: Vec::new(),
                skill_factor: individual.skill_factor,
                genes: &individual.genes,
            })?;
        }
        for e in &evaluations {
            observer.evaluation(0, e)?;
        }
        let state = RunState {
            generation: 0,
            next_id: size as u64,
            evaluations: evaluations.len() as u64,
            env_steps: evaluations.iter().map(|e| e.env_steps).sum(),
            transfer: TransferCounts::new(self.tasks),
            population: select(population, size, self.tasks, self.settings.selection),
        };
        self.report_generation(&state, observer)?;
        Ok(state)
    }

    /// One generation. Its stream is drawn in this order: a permutation of the population
    /// (Fisher-Yates, one draw per swap); then for each consecutive pair of it (parents a, b):
    /// the rmp draw; if a and b share a skill factor or the draw is below rmp, the SBX draws
    /// (one per gene), the mutation draws of child 1 then child 2, and one draw per child for
    /// the parent it imitates (below 0.5: a); otherwise the mutation draws of a's child then
    /// b's. Children get consecutive ids in that order and are evaluated on their skill factor.
    pub fn step(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let generation = state.generation + 1;
        let s = &self.settings;
        let parents = &state.population;
        let dimension = self.evaluator.layout().dimension;
        let pm_prob = self.pm_prob();
        let mut rng = self.generation_rng(generation);
        let order = permutation(parents.len(), &mut rng);
        let mut offspring: Vec<Offspring> = Vec::with_capacity(parents.len());
        let mut draws = Vec::with_capacity(parents.len() / 2);
        for pair in order.chunks_exact(2) {
            let (ia, ib) = (pair[0], pair[1]);
            let (a, b) = (&parents[ia], &parents[ib]);
            let rmp_draw = unit_f64(&mut rng);
            let crossover = a.skill_factor == b.skill_factor || rmp_draw < s.rmp;
            draws.push((ia, ib, rmp_draw, crossover));
            if crossover {
                let (mut c1, mut c2) = (vec![0.0; dimension], vec![0.0; dimension]);
                sbx(&a.genes, &b.genes, s.sbx_eta, &mut rng, &mut c1, &mut c2);
                polynomial_mutation(&mut c1, s.pm_eta, pm_prob, &mut rng);
                polynomial_mutation(&mut c2, s.pm_eta, pm_prob, &mut rng);
                for genes in [c1, c2] {
                    let (imitated, donor) = if unit_f64(&mut rng) < 0.5 { (ia, ib) } else { (ib, ia) };
                    offspring.push(Offspring {
                        genes,
                        skill_factor: parents[imitated].skill_factor,
                        operator: Operator::Crossover,
                        parents: vec![a.id, b.id],
                        imitated,
                        donor: Some(donor),
                    });
                }
            } else {
                for parent in [ia, ib] {
                    let mut genes = parents[parent].genes.clone();
                    polynomial_mutation(&mut genes, s.pm_eta, pm_prob, &mut rng);
                    offspring.push(Offspring {
                        genes,
                        skill_factor: parents[parent].skill_factor,
                        operator: Operator::Mutation,
                        parents: vec![parents[parent].id],
                        imitated: parent,
                        donor: None,
                    });
                }
            }
        }
        let first_id = state.next_id;
        let candidates: Vec<Candidate> = offspring
            .iter()
            .enumerate()
            .map(|(i, child)| Candidate {
                genome_id: first_id + i as u64,
                genes: &child.genes,
                task: child.skill_factor,
            })
            .collect();
        let evaluations = self.evaluator.evaluate(self.run_seed, Purpose::TrainingEpisode, &candidates);

        for (i, child) in offspring.iter().enumerate() {
            observer.genome(&GenomeEvent {
                id: first_id + i as u64,
                generation,
                operator: child.operator,
                parents: child.parents.clone(),
                skill_factor: child.skill_factor,
                genes: &child.genes,
            })?;
        }
        for e in &evaluations {
            observer.evaluation(generation, e)?;
        }
        let mut transfer = state.transfer.clone();
        for (m, &(ia, ib, rmp_draw, crossover)) in draws.iter().enumerate() {
            let children = (2 * m..2 * m + 2)
                .map(|i| {
                    let child = &offspring[i];
                    let fitness = evaluations[i].mean;
                    let imitated = &parents[child.imitated];
                    let imitated_parent_fitness = imitated.fitness[child.skill_factor]
                        .expect("a parent is evaluated on its skill factor");
                    let effective =
                        child.operator == Operator::Crossover && fitness > imitated_parent_fitness;
                    if let Some(donor) = child.donor {
                        transfer.record(parents[donor].skill_factor, child.skill_factor, effective);
                    }
                    ChildOutcome {
                        genome_id: first_id + i as u64,
                        skill_factor: child.skill_factor,
                        imitated_parent: imitated.id,
                        fitness,
                        imitated_parent_fitness,
                        effective,
                    }
                })
                .collect();
            observer.mating(&MatingEvent {
                generation,
                index: m as u32,
                parents: [parents[ia].id, parents[ib].id],
                skill_factors: [parents[ia].skill_factor, parents[ib].skill_factor],
                rmp_draw,
                crossover,
                children,
            })?;
        }

        let mut pool = state.population;
        pool.extend(offspring.into_iter().zip(&evaluations).enumerate().map(|(i, (child, e))| {
            let mut fitness = vec![None; self.tasks];
            fitness[child.skill_factor] = Some(e.mean);
            Individual {
                id: first_id + i as u64,
                genes: child.genes,
                fitness,
                skill_factor: child.skill_factor,
                ranks: Vec::new(),
                scalar_fitness: 0.0,
            }
        }));
        assign(&mut pool, self.tasks);
        let next = RunState {
            generation,
            next_id: first_id + evaluations.len() as u64,
            evaluations: state.evaluations + evaluations.len() as u64,
            env_steps: state.env_steps + evaluations.iter().map(|e| e.env_steps).sum::<u64>(),
            transfer,
            population: select(pool, s.population, self.tasks, s.selection),
        };
        self.report_generation(&next, observer)?;
        Ok(next)
    }

    fn report_generation(&self, state: &RunState, observer: &mut dyn Observer) -> Result<()> {
        observer.generation(&GenerationEvent {
            generation: state.generation,
            population: &state.population,
            best: best_per_task(&state.population, self.tasks),
            evaluations: state.evaluations,
            env_steps: state.env_steps,
            transfer: &state.transfer,
        })
    }
}

/// Per task, the population's best fitness and its genome (ties to the lower id). Every task
/// has one: rank-1 genomes have scalar fitness 1 and survive any selection while P >= K.
pub fn best_per_task(population: &[Individual], tasks: usize) -> Vec<Best> {
    (0..tasks)
        .map(|task| {
            population
                .iter()
                .filter_map(|p| p.fitness[task].map(|f| Best { fitness: f, genome_id: p.id }))
                .min_by(|a, b| b.fitness.total_cmp(&a.fitness).then(a.genome_id.cmp(&b.genome_id)))
                .expect("every task keeps a member")
        })
        .collect()
}
