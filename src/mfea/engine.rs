//! The loop: initialisation, then generation after generation, each from its own random stream.

use super::operators::{below, permutation, polynomial_mutation, sbx};
use super::ranking::{assign, select};
use super::{
    Algorithm, Best, ChildOutcome, FinishedEvent, GenerationEvent, GenomeEvent, Individual,
    InitialEvaluation, LayerTransfer, MatingEvent, MfeaSettings, Observer, Operator, RmpMatrices, Schedule,
    TaskSample, TransferCounts, learn_rmp,
};
use crate::Result;
use crate::engine::{Learner, execute};
use crate::eval::{Candidate, Evaluator};
use crate::policy::GeneRange;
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
    /// MFEA-II and A-MFEA: the rmp the next generation's matings use.
    pub rmp: Option<RmpMatrices>,
}

/// The algorithm bound to its settings, tasks and run seed.
pub struct Mfea<'e> {
    settings: MfeaSettings,
    evaluator: &'e Evaluator,
    run_seed: u64,
    tasks: usize,
    /// Sequential transfer's phases.
    schedule: Option<Schedule>,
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
    /// A-MFEA: the shared layers taken from the crossover.
    donor_layers: Vec<u32>,
}

impl<'e> Mfea<'e> {
    pub fn new(settings: MfeaSettings, evaluator: &'e Evaluator, run_seed: u64) -> Result<Self> {
        let tasks = evaluator.tasks().len();
        settings.validate(tasks, evaluator.layout().slots.len())?;
        let schedule = (settings.algorithm == Algorithm::SequentialTransfer)
            .then(|| Schedule::new(&settings, tasks))
            .transpose()?;
        Ok(Self { settings, evaluator, run_seed, tasks, schedule })
    }

    /// The size of generation 0: the population, or under sequential transfer one phase
    /// population per task.
    fn initial_size(&self) -> usize {
        self.schedule.as_ref().map_or(self.settings.population, |s| s.phase_population * self.tasks)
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

    /// Runs from scratch to the end of the budget.
    pub fn run(&self, observer: &mut dyn Observer) -> Result<RunState> {
        Ok(execute(self, None, observer)?.0)
    }

    /// Continues a run from a completed generation to the end of the budget.
    pub fn run_from(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        Ok(execute(self, Some(state), observer)?.0)
    }

    /// Generation 0: `population` genomes of uniform genes (drawn genome by genome, gene by
    /// gene, from generation 0's stream), evaluated as `initial_evaluation` says.
    pub fn initialize(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let (size, dimension) = (self.initial_size(), self.evaluator.layout().dimension);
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
                weights: &[],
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
            rmp: (self.settings.algorithm == Algorithm::Amfea).then(|| {
                RmpMatrices::uniform(self.tasks, self.evaluator.layout().slots.len(), self.settings.rmp)
            }),
        };
        self.finish_generation(state, observer)
    }

    /// One generation: a target's transfer generation under sequential transfer, otherwise
    /// variation of the members in play (every member; under sequential transfer the phase's
    /// task's only). Its stream is drawn in this order: a permutation of those members
    /// (Fisher-Yates, one draw per swap); then for each consecutive pair of it (parents a, b):
    /// the rmp draw; then
    /// - if a and b share a skill factor, or (MFEA, MFEA-II) the draw is below the pair's rmp:
    ///   the SBX draws (one per gene), the mutation draws of child 1 then child 2, and one draw
    ///   per child for the parent it imitates (below 0.5: a);
    /// - A-MFEA across tasks: the SBX draws, then a's child's draws, then b's (see
    ///   `layered_children`);
    /// - MFEA-II otherwise: a's child's draws, then b's (see `intra_task_children`);
    /// - otherwise: the mutation draws of a's child, then b's.
    ///
    /// Children get consecutive ids in that order and are evaluated on their skill factor.
    pub fn step(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let generation = state.generation + 1;
        if let Some(schedule) = &self.schedule
            && schedule.is_transfer(generation)
        {
            let target = schedule.phase_at(generation).expect("a transfer generation is in a phase").task;
            return self.transfer_generation(state, target, observer);
        }
        let active = self.schedule.as_ref().and_then(|s| s.phase_at(generation)).map(|p| p.task);
        let s = &self.settings;
        let parents = &state.population;
        let in_play: Vec<usize> =
            (0..parents.len()).filter(|&i| active.is_none_or(|t| parents[i].skill_factor == t)).collect();
        let dimension = self.evaluator.layout().dimension;
        let slots = &self.evaluator.layout().slots;
        let pm_prob = self.pm_prob();
        let frozen = self.schedule.is_some() && s.sequential.freeze && active != Some(s.sequential.source);
        let mut rng = self.generation_rng(generation);
        let order: Vec<usize> =
            permutation(in_play.len(), &mut rng).into_iter().map(|i| in_play[i]).collect();
        let mut offspring: Vec<Offspring> = Vec::with_capacity(order.len());
        let mut draws = Vec::with_capacity(order.len() / 2);
        for pair in order.chunks_exact(2) {
            let (ia, ib) = (pair[0], pair[1]);
            let (a, b) = (&parents[ia], &parents[ib]);
            let rmp_draw = unit_f64(&mut rng);
            let same_task = a.skill_factor == b.skill_factor;
            let crossover = same_task
                || match s.algorithm {
                    Algorithm::Mfea | Algorithm::SequentialTransfer => rmp_draw < s.rmp,
                    Algorithm::Mfea2 => rmp_draw < self.rmp_of(&state).get(0, b.skill_factor, a.skill_factor),
                    Algorithm::Amfea => false,
                };
            let layered = !same_task && s.algorithm == Algorithm::Amfea;
            if crossover || layered {
                let (mut c1, mut c2) = (vec![0.0; dimension], vec![0.0; dimension]);
                sbx(&a.genes, &b.genes, s.sbx_eta, &mut rng, &mut c1, &mut c2);
                if layered {
                    let children = self.layered_children(&in_play, &state, [ia, ib], [c1, c2], &mut rng);
                    draws.push((ia, ib, rmp_draw, children.iter().any(|c| !c.donor_layers.is_empty())));
                    offspring.extend(children);
                    continue;
                }
                polynomial_mutation(&mut c1, s.pm_eta, pm_prob, &mut rng);
                polynomial_mutation(&mut c2, s.pm_eta, pm_prob, &mut rng);
                for mut genes in [c1, c2] {
                    let (imitated, donor) = if unit_f64(&mut rng) < 0.5 { (ia, ib) } else { (ib, ia) };
                    if frozen {
                        keep_slots(&mut genes, &parents[imitated].genes, slots);
                    }
                    offspring.push(Offspring {
                        genes,
                        skill_factor: parents[imitated].skill_factor,
                        operator: Operator::Crossover,
                        parents: vec![a.id, b.id],
                        imitated,
                        donor: Some(donor),
                        donor_layers: Vec::new(),
                    });
                }
            } else if s.algorithm == Algorithm::Mfea2 {
                offspring.extend(self.intra_task_children(&in_play, parents, [ia, ib], &mut rng));
            } else {
                for parent in [ia, ib] {
                    let mut child = self.own_task_child(parents, parent, None, &mut rng);
                    if frozen {
                        keep_slots(&mut child.genes, &parents[parent].genes, slots);
                    }
                    offspring.push(child);
                }
            }
            draws.push((ia, ib, rmp_draw, crossover));
        }
        let first_id = state.next_id;
        let evaluations = self.evaluate_and_report(generation, first_id, &offspring, observer)?;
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

        let size = match &self.schedule {
            Some(schedule) => schedule.phase_population,
            None => s.population,
        };
        let mut pool = state.population;
        pool.extend(Self::children(offspring, &evaluations, first_id, self.tasks));
        assign(&mut pool, self.tasks);
        let population = match active {
            None => select(pool, size, self.tasks, s.selection),
            Some(task) => {
                let (playing, resting): (Vec<_>, Vec<_>) =
                    pool.into_iter().partition(|p| p.skill_factor == task);
                resting.into_iter().chain(select(playing, size, self.tasks, s.selection)).collect()
            }
        };
        let mut rmp = state.rmp;
        if let Some(rmp) = &mut rmp
            && s.algorithm == Algorithm::Amfea
        {
            s.amfea.update(rmp, &layer_events);
        }
        let next = RunState {
            generation,
            next_id: first_id + evaluations.len() as u64,
            evaluations: state.evaluations + evaluations.len() as u64,
            env_steps: state.env_steps + evaluations.iter().map(|e| e.env_steps).sum::<u64>(),
            transfer,
            population,
            rmp,
        };
        self.finish_generation(next, observer)
    }

    /// A-MFEA across tasks: each parent's child starts as the parent (with `within_task`: as
    /// its crossover with a partner of its own task, see `intra_task_children`), takes shared
    /// layer `l` from its SBX child with the other parent with probability rmp[l][other's
    /// task][its task], then mutates. Draws per child, a's then b's: the partner and its SBX
    /// (with `within_task`), one per shared layer, the mutation's.
    fn layered_children(
        &self,
        in_play: &[usize],
        state: &RunState,
        pair: [usize; 2],
        crossed: [Vec<f64>; 2],
        rng: &mut crate::rng::Rng,
    ) -> [Offspring; 2] {
        let (parents, rmp, s) = (&state.population, self.rmp_of(state), &self.settings);
        let [first, second] = crossed;
        [(pair[0], pair[1], first), (pair[1], pair[0], second)].map(|(home, other, crossed)| {
            let (receiver, donor) = (parents[home].skill_factor, parents[other].skill_factor);
            let partner =
                if s.amfea.within_task { own_task_partner(in_play, parents, home, rng) } else { None };
            let mut genes = self.within_task_genes(parents, home, partner, rng);
            let mut donor_layers = Vec::new();
            for (layer, slot) in self.evaluator.layout().slots.iter().enumerate() {
                if unit_f64(rng) < rmp.get(layer, donor, receiver) {
                    genes[slot.start..slot.end].copy_from_slice(&crossed[slot.start..slot.end]);
                    donor_layers.push(layer as u32);
                }
            }
            polynomial_mutation(&mut genes, s.pm_eta, self.pm_prob(), rng);
            let took = !donor_layers.is_empty();
            let mut ids = vec![parents[home].id];
            ids.extend(took.then_some(parents[other].id));
            ids.extend(partner.map(|p| parents[p].id));
            Offspring {
                genes,
                skill_factor: receiver,
                operator: if took || partner.is_some() { Operator::Crossover } else { Operator::Mutation },
                parents: ids,
                imitated: home,
                donor: if took { Some(other) } else { partner },
                donor_layers,
            }
        })
    }

    /// MFEA-II when a pair across tasks does not cross over: each parent (a, then b) draws a
    /// partner among the other members in play of its own task (one draw), takes the first
    /// SBX child of (parent, partner) and mutates it; a parent alone in its task mutates only.
    fn intra_task_children(
        &self,
        in_play: &[usize],
        parents: &[Individual],
        pair: [usize; 2],
        rng: &mut crate::rng::Rng,
    ) -> Vec<Offspring> {
        pair.into_iter()
            .map(|parent| {
                let partner = own_task_partner(in_play, parents, parent, rng);
                self.own_task_child(parents, parent, partner, rng)
            })
            .collect()
    }

    /// A child of `parent` on its own task: its SBX with `partner` (or a copy without one),
    /// mutated.
    fn own_task_child(
        &self,
        parents: &[Individual],
        parent: usize,
        partner: Option<usize>,
        rng: &mut crate::rng::Rng,
    ) -> Offspring {
        let mut genes = self.within_task_genes(parents, parent, partner, rng);
        polynomial_mutation(&mut genes, self.settings.pm_eta, self.pm_prob(), rng);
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
    fn within_task_genes(
        &self,
        parents: &[Individual],
        parent: usize,
        partner: Option<usize>,
        rng: &mut crate::rng::Rng,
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

    /// Sequential transfer's start of a target: each of its members gets the source's best
    /// shared-slot genes (its own layers unchanged) as a new genome, evaluated; they replace
    /// the target's members. No random draw.
    fn transfer_generation(
        &self,
        state: RunState,
        target: usize,
        observer: &mut dyn Observer,
    ) -> Result<RunState> {
        let generation = state.generation + 1;
        let source = self.settings.sequential.source;
        let slots = &self.evaluator.layout().slots;
        let best = best_per_task(&state.population, self.tasks)[source];
        let source_best =
            state.population.iter().find(|p| p.id == best.genome_id).expect("the best is a member");
        let offspring: Vec<Offspring> = state
            .population
            .iter()
            .enumerate()
            .filter(|(_, p)| p.skill_factor == target)
            .map(|(i, member)| {
                let mut genes = member.genes.clone();
                keep_slots(&mut genes, &source_best.genes, slots);
                Offspring {
                    genes,
                    skill_factor: target,
                    operator: Operator::Transfer,
                    parents: vec![source_best.id, member.id],
                    imitated: i,
                    donor: None,
                    donor_layers: Vec::new(),
                }
            })
            .collect();
        let first_id = state.next_id;
        let evaluations = self.evaluate_and_report(generation, first_id, &offspring, observer)?;
        let mut population: Vec<Individual> =
            state.population.into_iter().filter(|p| p.skill_factor != target).collect();
        population.extend(Self::children(offspring, &evaluations, first_id, self.tasks));
        assign(&mut population, self.tasks);
        let next = RunState {
            generation,
            next_id: first_id + evaluations.len() as u64,
            evaluations: state.evaluations + evaluations.len() as u64,
            env_steps: state.env_steps + evaluations.iter().map(|e| e.env_steps).sum::<u64>(),
            transfer: state.transfer,
            population,
            rmp: state.rmp,
        };
        self.finish_generation(next, observer)
    }

    /// Evaluates children on their skill factors, reporting each genome then each evaluation.
    fn evaluate_and_report(
        &self,
        generation: u32,
        first_id: u64,
        offspring: &[Offspring],
        observer: &mut dyn Observer,
    ) -> Result<Vec<crate::eval::Evaluation>> {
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
                weights: &[],
            })?;
        }
        for e in &evaluations {
            observer.evaluation(generation, e)?;
        }
        Ok(evaluations)
    }

    /// Evaluated children as members (ranks still to assign).
    fn children(
        offspring: Vec<Offspring>,
        evaluations: &[crate::eval::Evaluation],
        first_id: u64,
        tasks: usize,
    ) -> impl Iterator<Item = Individual> {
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

    /// The rmp the next generation uses (MFEA-II learns it from this generation's members),
    /// then the reports: the rmp (if any), the generation.
    fn finish_generation(&self, mut state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        if self.settings.algorithm == Algorithm::Mfea2 {
            state.rmp = Some(self.learn_rmp(&state));
        }
        if let Some(rmp) = &state.rmp {
            observer.rmp(state.generation, rmp)?;
        }
        self.report_generation(&state, observer)?;
        Ok(state)
    }

    /// MFEA-II's rmp from the members, comparing two tasks on the shared-slot genes both read.
    fn learn_rmp(&self, state: &RunState) -> RmpMatrices {
        let layout = self.evaluator.layout();
        let samples: Vec<TaskSample> = (0..self.tasks)
            .map(|task| TaskSample {
                members: state
                    .population
                    .iter()
                    .filter(|p| p.skill_factor == task)
                    .map(|p| p.genes.as_slice())
                    .collect(),
            })
            .collect();
        let read = |task: usize, slot: usize| {
            let layer = &layout.tasks[task].layers[slot];
            layer.bias.end - layer.weights.start
        };
        let common = |i: usize, j: usize| -> Vec<usize> {
            layout
                .slots
                .iter()
                .enumerate()
                .flat_map(|(l, slot)| slot.start..slot.start + read(i, l).min(read(j, l)))
                .collect()
        };
        let mut rng = rng_for(derive_seed(self.run_seed, Purpose::RmpLearning, &[state.generation as u64]));
        learn_rmp(&samples, layout.dimension, common, &mut rng)
    }

    fn rmp_of<'s>(&self, state: &'s RunState) -> &'s RmpMatrices {
        state.rmp.as_ref().expect("MFEA-II and A-MFEA runs carry an rmp")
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

/// MFEA and its variants as a [`Learner`]: an iteration is a generation.
impl Learner for Mfea<'_> {
    type State = RunState;

    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        self.initialize(observer)
    }

    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        self.step(state, observer)
    }

    fn terminate(&self, state: &RunState) -> bool {
        if let Some(schedule) = &self.schedule {
            return state.generation >= schedule.last_generation();
        }
        state.generation >= self.settings.generations
            || self
                .settings
                .max_evaluations
                .is_some_and(|budget| state.evaluations + self.settings.population as u64 > budget)
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        FinishedEvent {
            generations: state.generation,
            evaluations: state.evaluations,
            env_steps: state.env_steps,
            best: best_per_task(&state.population, self.tasks),
        }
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

/// One draw: a random other member in play of `parent`'s task, if it has one.
fn own_task_partner(
    in_play: &[usize],
    parents: &[Individual],
    parent: usize,
    rng: &mut crate::rng::Rng,
) -> Option<usize> {
    let task = parents[parent].skill_factor;
    let mates: Vec<usize> =
        in_play.iter().copied().filter(|&i| i != parent && parents[i].skill_factor == task).collect();
    (!mates.is_empty()).then(|| mates[below(mates.len(), rng)])
}

/// Copies the shared-slot genes of `from` into `genes`.
fn keep_slots(genes: &mut [f64], from: &[f64], slots: &[GeneRange]) {
    for slot in slots {
        genes[slot.start..slot.end].copy_from_slice(&from[slot.start..slot.end]);
    }
}
