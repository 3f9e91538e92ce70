//! What the evolutionary algorithms share: the generational machinery of [`Core`] (the initial
//! population, the pairing of a generation's members, the operators, evaluation and the
//! reports, selection) and the state a run passes on ([`RunState`]). Each algorithm is its own type in its own file (`mfea.rs`, `mfea2.rs`, `amfea.rs`,
//! `sequential.rs`) and decides what differs: which members mate, what a pair's children are,
//! how rmp moves, how survivors are selected, when the budget is spent.
//!
//! Generation `g`'s random stream is `rng_for(derive_seed(run_seed, Generation, [g]))`, drawn
//! in this order: a permutation of the members in play (Fisher-Yates, one draw per swap); then
//! for each consecutive pair of it (parents a, b) the rmp draw and the draws of the pair's
//! children (see each algorithm). Children get consecutive ids in that order and are evaluated
//! on their skill factor. Nothing random is kept between generations, so a run resumes from any
//! completed generation's population (and, with observation normalisation, the statistics of
//! the observations read so far, which the log records with every generation).

use super::Observations;
use super::operators::{
    below, bounded_polynomial_mutation, permutation, polynomial_mutation, sbx, sbx_swapping,
};
use super::ranking::{assign, better_first, select};
use super::{InitialEvaluation, LayerTransfer, MfeaSettings, Operators};
use crate::Result;
use crate::engine::Observer;
use crate::engine::{
    Best, ChildOutcome, Event, FinishedEvent, GenerationEvent, GenomeEvent, Individual, MatingEvent,
    Operator, Population, RmpMatrices, TransferCounts,
};
use crate::eval::{Candidate, Evaluation, Evaluator, ObservationStats};
use crate::policy::GeneRange;
use crate::rng::{Purpose, Rng, derive_seed, rng_for, unit_f64};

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
    /// MFEA-II and A-MFEA: the rmp the next generation's matings use.
    pub rmp: Option<RmpMatrices>,
    /// With observation normalisation: per task, the statistics of every observation read so
    /// far, which the next generation normalises with.
    pub observations: Option<Vec<ObservationStats>>,
}

/// A child before evaluation.
pub(super) struct Offspring {
    pub genes: Vec<f64>,
    pub skill_factor: usize,
    pub operator: Operator,
    pub parents: Vec<u64>,
    /// Index in the population of the parent whose skill factor it took.
    pub imitated: usize,
    /// Index of the other parent, for crossover children.
    pub donor: Option<usize>,
    /// A-MFEA: the shared layers taken from the crossover.
    pub donor_layers: Vec<u32>,
}

/// One pair of a generation, as an algorithm sees it when it makes the pair's children.
pub(super) struct Pair<'s> {
    pub state: &'s RunState,
    /// The members in play this generation (indices into the population).
    pub in_play: &'s [usize],
    /// The parents' indices into the population.
    pub a: usize,
    pub b: usize,
    pub rmp_draw: f64,
}

impl Pair<'_> {
    pub fn parents(&self) -> &[Individual] {
        &self.state.population
    }

    pub(crate) fn same_task(&self) -> bool {
        let p = self.parents();
        p[self.a].skill_factor == p[self.b].skill_factor
    }

    /// The parents' skill factors (a's, b's).
    pub fn tasks(&self) -> (usize, usize) {
        let p = self.parents();
        (p[self.a].skill_factor, p[self.b].skill_factor)
    }
}

/// A pair's two children and whether the mating record calls it a crossover.
pub(super) struct Children {
    pub offspring: Vec<Offspring>,
    pub crossover: bool,
}

/// A generation's children, evaluated and reported, with what their matings transferred.
pub(super) struct Bred {
    pub offspring: Vec<Offspring>,
    pub evaluations: Vec<Evaluation>,
    /// The statistics of the observations read so far, this generation's included.
    pub observations: Option<Vec<ObservationStats>>,
    pub first_id: u64,
    pub transfer: TransferCounts,
    pub layer_events: Vec<LayerTransfer>,
}

/// The machinery every evolutionary algorithm is made of, bound to its settings, tasks and run
/// seed.
pub(super) struct Core<'e> {
    pub settings: MfeaSettings,
    pub evaluator: &'e Evaluator,
    pub run_seed: u64,
    pub tasks: usize,
}

impl<'e> Core<'e> {
    pub fn new(settings: MfeaSettings, evaluator: &'e Evaluator, run_seed: u64) -> Self {
        let tasks = evaluator.tasks().len();
        Self { settings, evaluator, run_seed, tasks }
    }

    /// The per-gene mutation probability in force.
    pub fn pm_prob(&self) -> f64 {
        self.settings.pm_prob.unwrap_or(1.0 / self.evaluator.layout().dimension as f64)
    }

    pub fn slots(&self) -> &[GeneRange] {
        &self.evaluator.layout().slots
    }

    pub(crate) fn generation_rng(&self, generation: u32) -> Rng {
        rng_for(derive_seed(self.run_seed, Purpose::Generation, &[generation as u64]))
    }

    /// Whether `generations` or `max_evaluations` forbids another generation of `population`.
    pub(crate) fn budget_spent(&self, state: &RunState) -> bool {
        state.generation >= self.settings.generations
            || self
                .settings
                .max_evaluations
                .is_some_and(|budget| state.evaluations + self.settings.population as u64 > budget)
    }

    pub fn summary(&self, state: &RunState) -> FinishedEvent {
        FinishedEvent {
            generations: state.generation,
            evaluations: state.evaluations,
            env_steps: state.env_steps,
            best: best_per_task(&state.population, self.tasks),
            diverged: None,
        }
    }

    /// Generation 0 before its reports of rmp and generation: `size` genomes of uniform genes
    /// (drawn genome by genome, gene by gene, from generation 0's stream), evaluated as
    /// `initial_evaluation` says, their genomes and evaluations reported, selected to `size`.
    pub(crate) fn initialize(
        &self,
        size: usize,
        rmp: Option<RmpMatrices>,
        observer: &mut dyn Observer,
    ) -> Result<RunState> {
        let dimension = self.evaluator.layout().dimension;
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
        let none_yet = matches!(self.settings.observations, Observations::Normalised { .. })
            .then(|| self.evaluator.tasks().iter().map(|t| ObservationStats::new(t.obs_dim())).collect());
        let (evaluations, observations) = self.evaluate(&candidates, none_yet)?;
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
            observer.observe(Event::Genome(&GenomeEvent {
                id: individual.id,
                generation: 0,
                operator: Operator::Initial,
                parents: Vec::new(),
                skill_factor: individual.skill_factor,
                genes: &individual.genes,
                weights: &[],
            }))?;
        }
        for e in &evaluations {
            observer.observe(Event::Evaluation { generation: 0, evaluation: e })?;
        }
        Ok(RunState {
            generation: 0,
            next_id: size as u64,
            evaluations: evaluations.len() as u64,
            env_steps: evaluations.iter().map(|e| e.env_steps).sum(),
            transfer: TransferCounts::new(self.tasks),
            population: select(population, size, self.tasks, self.settings.selection),
            rmp,
            observations,
        })
    }

    /// One generation's children from the members `in_play`: a permutation of them, then per
    /// consecutive pair the rmp draw and `children`'s; then every child's genome and evaluation
    /// are reported, then every mating with how its children did.
    pub(crate) fn breed(
        &self,
        state: &RunState,
        in_play: &[usize],
        observer: &mut dyn Observer,
        children: &mut dyn FnMut(&Pair, &mut Rng) -> Children,
    ) -> Result<Bred> {
        let generation = state.generation + 1;
        let parents = &state.population;
        let mut rng = self.generation_rng(generation);
        let order: Vec<usize> =
            permutation(in_play.len(), &mut rng).into_iter().map(|i| in_play[i]).collect();
        let mut offspring: Vec<Offspring> = Vec::with_capacity(order.len());
        let mut draws = Vec::with_capacity(order.len() / 2);
        for pair in order.chunks_exact(2) {
            let (a, b) = (pair[0], pair[1]);
            let rmp_draw = unit_f64(&mut rng);
            let made = children(&Pair { state, in_play, a, b, rmp_draw }, &mut rng);
            draws.push((a, b, rmp_draw, made.crossover));
            offspring.extend(made.offspring);
        }
        let first_id = state.next_id;
        let (evaluations, observations) =
            self.evaluate_and_report(generation, first_id, &offspring, state.observations.clone(), observer)?;
        let mut transfer = state.transfer.clone();
        let mut layer_events = Vec::new();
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
                        let donor = parents[donor].skill_factor;
                        transfer.record(donor, child.skill_factor, effective);
                        layer_events.extend(child.donor_layers.iter().map(|&layer| LayerTransfer {
                            layer: layer as usize,
                            donor,
                            receiver: child.skill_factor,
                            effective,
                        }));
                    }
                    ChildOutcome {
                        genome_id: first_id + i as u64,
                        skill_factor: child.skill_factor,
                        imitated_parent: imitated.id,
                        fitness,
                        imitated_parent_fitness,
                        effective,
                        donor_layers: child.donor_layers.clone(),
                    }
                })
                .collect();
            observer.observe(Event::Mating(&MatingEvent {
                generation,
                index: m as u32,
                parents: [parents[ia].id, parents[ib].id],
                skill_factors: [parents[ia].skill_factor, parents[ib].skill_factor],
                rmp_draw,
                crossover,
                children,
            }))?;
        }
        Ok(Bred { offspring, evaluations, observations, first_id, transfer, layer_events })
    }

    /// The state after a bred generation: parents and children ranked, then `survivors` picks
    /// the population from them.
    pub(crate) fn next_state(
        &self,
        state: RunState,
        bred: Bred,
        survivors: impl FnOnce(Vec<Individual>) -> Vec<Individual>,
    ) -> RunState {
        let Bred { offspring, evaluations, observations, first_id, transfer, .. } = bred;
        let mut pool = state.population;
        pool.extend(self.children(offspring, &evaluations, first_id));
        assign(&mut pool, self.tasks);
        RunState {
            generation: state.generation + 1,
            next_id: first_id + evaluations.len() as u64,
            evaluations: state.evaluations + evaluations.len() as u64,
            env_steps: state.env_steps + evaluations.iter().map(|e| e.env_steps).sum::<u64>(),
            transfer,
            population: survivors(pool),
            rmp: state.rmp,
            observations,
        }
    }

    /// The best `size` of `pool` by the configured selection.
    pub fn select(&self, pool: Vec<Individual>, size: usize) -> Vec<Individual> {
        select(pool, size, self.tasks, self.settings.selection)
    }

    /// The paper's MFEA's children of a pair: a pair of one task always crosses over, a pair
    /// across tasks when its rmp draw is below `rmp`; otherwise each parent mutates a copy.
    pub(crate) fn mfea_children(&self, pair: &Pair, rng: &mut Rng) -> Children {
        if pair.same_task() || pair.rmp_draw < self.settings.rmp {
            Children { offspring: self.crossover_children(pair, false, rng), crossover: true }
        } else {
            Children { offspring: self.mutation_children(pair, false, rng), crossover: false }
        }
    }

    /// The pair crossed over: SBX (one draw per gene), the mutation draws of child 1 then child
    /// 2, and one draw per child for the parent it imitates (below 0.5: a). With `frozen`, each
    /// child keeps the shared-slot genes of the parent it imitates. Under DDMTOLab's operators:
    /// its SBX (three draws per gene), no mutation, and one draw for the first child (below 0.5:
    /// it imitates a), the second imitating the other parent.
    pub(crate) fn crossover_children(&self, pair: &Pair, frozen: bool, rng: &mut Rng) -> Vec<Offspring> {
        let (parents, s) = (pair.parents(), &self.settings);
        let (a, b) = (&parents[pair.a], &parents[pair.b]);
        let dimension = a.genes.len();
        let (mut c1, mut c2) = (vec![0.0; dimension], vec![0.0; dimension]);
        // Whether child 1 and child 2 imitate a (their draws follow the variation's).
        let imitates_a = match s.operators {
            Operators::Mfea => {
                sbx(&a.genes, &b.genes, s.sbx_eta, rng, &mut c1, &mut c2);
                polynomial_mutation(&mut c1, s.pm_eta, self.pm_prob(), rng);
                polynomial_mutation(&mut c2, s.pm_eta, self.pm_prob(), rng);
                [unit_f64(rng) < 0.5, unit_f64(rng) < 0.5]
            }
            Operators::Ddmtolab => {
                sbx_swapping(&a.genes, &b.genes, s.sbx_eta, rng, &mut c1, &mut c2);
                let first = unit_f64(rng) < 0.5;
                [first, !first]
            }
        };
        [c1, c2]
            .into_iter()
            .zip(imitates_a)
            .map(|(mut genes, imitates_a)| {
                let (imitated, donor) = if imitates_a { (pair.a, pair.b) } else { (pair.b, pair.a) };
                if frozen {
                    keep_slots(&mut genes, &parents[imitated].genes, self.slots());
                }
                Offspring {
                    genes,
                    skill_factor: parents[imitated].skill_factor,
                    operator: Operator::Crossover,
                    parents: vec![a.id, b.id],
                    imitated,
                    donor: Some(donor),
                    donor_layers: Vec::new(),
                }
            })
            .collect()
    }

    /// The pair did not cross over: each parent (a, then b) mutates a copy of itself; with
    /// `frozen`, the copies keep their parent's shared-slot genes.
    pub(crate) fn mutation_children(&self, pair: &Pair, frozen: bool, rng: &mut Rng) -> Vec<Offspring> {
        let parents = pair.parents();
        [pair.a, pair.b]
            .into_iter()
            .map(|parent| {
                let mut child = self.own_task_child(parents, parent, None, rng);
                if frozen {
                    keep_slots(&mut child.genes, &parents[parent].genes, self.slots());
                }
                child
            })
            .collect()
    }

    /// A child of `parent` on its own task: its SBX with `partner` (or a copy without one),
    /// mutated.
    pub(crate) fn own_task_child(
        &self,
        parents: &[Individual],
        parent: usize,
        partner: Option<usize>,
        rng: &mut Rng,
    ) -> Offspring {
        let mut genes = self.within_task_genes(parents, parent, partner, rng);
        match self.settings.operators {
            Operators::Mfea => polynomial_mutation(&mut genes, self.settings.pm_eta, self.pm_prob(), rng),
            Operators::Ddmtolab => {
                bounded_polynomial_mutation(&mut genes, self.settings.pm_eta, self.pm_prob(), rng)
            }
        };
        Offspring {
            genes,
            skill_factor: parents[parent].skill_factor,
            operator: if partner.is_some() { Operator::Crossover } else { Operator::Mutation },
            parents: std::iter::once(parents[parent].id).chain(partner.map(|p| parents[p].id)).collect(),
            imitated: parent,
            donor: partner,
            donor_layers: Vec::new(),
        }
    }

    /// The first SBX child of (parent, partner), or the parent's genes without a partner.
    pub(crate) fn within_task_genes(
        &self,
        parents: &[Individual],
        parent: usize,
        partner: Option<usize>,
        rng: &mut Rng,
    ) -> Vec<f64> {
        let mut genes = parents[parent].genes.clone();
        if let Some(partner) = partner {
            let mut second = vec![0.0; genes.len()];
            sbx(
                &parents[parent].genes,
                &parents[partner].genes,
                self.settings.sbx_eta,
                rng,
                &mut genes,
                &mut second,
            );
        }
        genes
    }

    /// Evaluates `candidates`; with observation normalisation, through the normalisers of
    /// `observations` (the statistics so far), returned with this evaluation's added.
    fn evaluate(
        &self,
        candidates: &[Candidate],
        observations: Option<Vec<ObservationStats>>,
    ) -> Result<(Vec<Evaluation>, Option<Vec<ObservationStats>>)> {
        let (seed, purpose) = (self.run_seed, Purpose::TrainingEpisode);
        match (self.settings.observations, observations) {
            (Observations::Normalised { clip }, Some(mut so_far)) => {
                let (evaluations, seen) =
                    self.evaluator.evaluate_normalised(seed, purpose, candidates, &so_far, clip)?;
                so_far.iter_mut().zip(&seen).for_each(|(total, new)| total.merge(new));
                Ok((evaluations, Some(so_far)))
            }
            _ => Ok((self.evaluator.evaluate(seed, purpose, candidates)?, None)),
        }
    }

    /// Evaluates children on their skill factors (through the normalisers of `observations`,
    /// if normalising), reporting each genome then each evaluation; the statistics of the
    /// observations so far, this evaluation's added.
    pub(crate) fn evaluate_and_report(
        &self,
        generation: u32,
        first_id: u64,
        offspring: &[Offspring],
        observations: Option<Vec<ObservationStats>>,
        observer: &mut dyn Observer,
    ) -> Result<(Vec<Evaluation>, Option<Vec<ObservationStats>>)> {
        let candidates: Vec<Candidate> = offspring
            .iter()
            .enumerate()
            .map(|(i, child)| Candidate {
                genome_id: first_id + i as u64,
                genes: &child.genes,
                task: child.skill_factor,
            })
            .collect();
        let (evaluations, observations) = self.evaluate(&candidates, observations)?;
        for (i, child) in offspring.iter().enumerate() {
            observer.observe(Event::Genome(&GenomeEvent {
                id: first_id + i as u64,
                generation,
                operator: child.operator,
                parents: child.parents.clone(),
                skill_factor: child.skill_factor,
                genes: &child.genes,
                weights: &[],
            }))?;
        }
        for e in &evaluations {
            observer.observe(Event::Evaluation { generation, evaluation: e })?;
        }
        Ok((evaluations, observations))
    }

    /// Evaluated children as members (ranks still to assign).
    pub fn children(
        &self,
        offspring: Vec<Offspring>,
        evaluations: &[Evaluation],
        first_id: u64,
    ) -> impl Iterator<Item = Individual> {
        let tasks = self.tasks;
        offspring.into_iter().zip(evaluations).enumerate().map(move |(i, (child, e))| {
            let mut fitness = vec![None; tasks];
            fitness[child.skill_factor] = Some(e.mean);
            Individual {
                id: first_id + i as u64,
                genes: child.genes,
                fitness,
                skill_factor: child.skill_factor,
                ranks: Vec::new(),
                scalar_fitness: 0.0,
            }
        })
    }

    /// The reports that end a generation: the rmp in force (if any), the statistics of the
    /// observations (if normalising), then the generation.
    pub fn report(&self, state: &RunState, observer: &mut dyn Observer) -> Result<()> {
        if let Some(rmp) = &state.rmp {
            observer.observe(Event::Rmp { generation: state.generation, rmp })?;
        }
        if let Some(stats) = &state.observations {
            observer.observe(Event::Observations { generation: state.generation, stats })?;
        }
        observer.observe(Event::Generation(&GenerationEvent {
            generation: state.generation,
            best: best_per_task(&state.population, self.tasks),
            evaluations: state.evaluations,
            env_steps: state.env_steps,
            population: Some(Population { members: &state.population, transfer: &state.transfer }),
        }))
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
                .min_by(|a, b| better_first(a.fitness, b.fitness).then(a.genome_id.cmp(&b.genome_id)))
                .expect("every task keeps a member")
        })
        .collect()
}

/// One draw: a random other member in play of `parent`'s task, if it has one.
pub(super) fn own_task_partner(
    in_play: &[usize],
    parents: &[Individual],
    parent: usize,
    rng: &mut Rng,
) -> Option<usize> {
    let task = parents[parent].skill_factor;
    let mates: Vec<usize> =
        in_play.iter().copied().filter(|&i| i != parent && parents[i].skill_factor == task).collect();
    (!mates.is_empty()).then(|| mates[below(mates.len(), rng)])
}

/// Copies the shared-slot genes of `from` into `genes`.
pub(super) fn keep_slots(genes: &mut [f64], from: &[f64], slots: &[GeneRange]) {
    for slot in slots {
        genes[slot.start..slot.end].copy_from_slice(&from[slot.start..slot.end]);
    }
}
