//! How a learner's knowledge enters mfea-dql's population: a learned network encoded into
//! genes, refinement (the best children's gradient steps) and migration (a task's learner
//! network replacing the worst member of its task), each evaluated and reported.
//!
//! Pure: every draw from a stream keyed by generation and genome.

use rayon::prelude::*;

use super::super::ranking::{assign, better_first};
use crate::Result;
use crate::engine::Observer;
use crate::engine::{Event, GenomeEvent, Individual, InjectionEvent, Operator};
use crate::eval::Evaluation;
use crate::learn::gradient::{Adam, DqnUpdate, Network, actor_objective};
use crate::rng::{Purpose, derive_seed, rng_for};

use super::learner::{Model, fit_to_range, project};
use super::{Hybrid, HybridState, Made, Refinement};

impl Hybrid<'_> {
    /// `network` of task `task` written into a copy of `base`'s genes; returns the genes and how
    /// many weights were clipped.
    pub(super) fn encode(&self, network: &Network, task: usize, base: &[f64]) -> (Vec<f64>, usize) {
        let fitted = fit_to_range(network, self.bound(), self.discrete(task));
        let mut genes = base.to_vec();
        let clipped =
            self.core.evaluator.layout().encode_into(&fitted.to_mlp(self.shape(task)), task, &mut genes);
        (genes, clipped)
    }

    /// Reports each made genome, evaluates them all (in parallel, each on its task with the
    /// evaluation seeds of its id) and reports the evaluations.
    pub(super) fn evaluate_made(
        &self,
        generation: u32,
        made: &[&Made],
        observer: &mut dyn Observer,
    ) -> Result<Vec<Evaluation>> {
        for m in made {
            observer.observe(Event::Genome(&GenomeEvent {
                id: m.id,
                generation,
                operator: m.operator,
                parents: m.parents.clone(),
                skill_factor: m.task,
                genes: &m.genes,
                weights: &m.weights,
            }))?;
        }
        let (evaluator, seed) = (self.core.evaluator, self.core.run_seed);
        let evaluations: Vec<Evaluation> = made
            .par_iter()
            .map(|m| evaluator.evaluate_network(seed, Purpose::TrainingEpisode, m.id, m.task, &m.network))
            .collect::<Result<_>>()?;
        for e in &evaluations {
            observer.observe(Event::Evaluation { generation, evaluation: e })?;
        }
        Ok(evaluations)
    }

    /// The best `refine` children of each task (by fitness, ties to the lower id), refined, in
    /// offspring order; ids from `next_id` on.
    pub(super) fn refine(
        &self,
        state: &HybridState,
        generation: u32,
        children: &[(usize, &Individual)],
        next_id: u64,
    ) -> Vec<Refinement> {
        let s = &self.settings;
        let mut chosen: Vec<usize> = (0..self.core.tasks)
            .flat_map(|task| {
                let mut own: Vec<usize> =
                    (0..children.len()).filter(|&i| children[i].1.skill_factor == task).collect();
                own.sort_by(|&a, &b| {
                    let fitness = |i: usize| children[i].1.fitness[task].unwrap_or(f64::NEG_INFINITY);
                    better_first(fitness(a), fitness(b)).then(children[a].1.id.cmp(&children[b].1.id))
                });
                own.truncate(s.refine);
                own
            })
            .filter(|&i| !state.learners[children[i].1.skill_factor].memory.is_empty())
            .collect();
        chosen.sort_unstable();
        chosen
            .par_iter()
            .enumerate()
            .map(|(k, &i)| {
                let (index, child) = children[i];
                let task = child.skill_factor;
                let shape = self.shape(task);
                let learner = &state.learners[task];
                let mut rng = rng_for(derive_seed(
                    self.core.run_seed,
                    Purpose::Refinement,
                    &[generation as u64, child.id],
                ));
                let start = Network::from_mlp(&self.core.evaluator.layout().decode(&child.genes, task));
                let mut losses = Vec::with_capacity(s.refine_steps as usize);
                let refined = match &learner.model {
                    Model::Dqn(_) => {
                        let mut update = DqnUpdate::new(start, s.dqn.update);
                        for _ in 0..s.refine_steps {
                            losses.push(update.update(&learner.memory.sample(s.batch, &mut rng)).loss);
                        }
                        update.online
                    }
                    Model::Ddpg(learned) => {
                        let mut actor = start;
                        let mut adam = Adam::new(&actor, s.ddpg.update.actor_adam);
                        for _ in 0..s.refine_steps {
                            let batch = learner.memory.sample(s.batch, &mut rng);
                            let (mean_q, mut ascent) = actor_objective(
                                &actor,
                                &learned.critic,
                                &batch.observations,
                                learned.bounds.as_ref(),
                            );
                            ascent.scale(-1.0);
                            adam.step(&mut actor, &ascent);
                            project(&mut actor, self.range());
                            losses.push(-mean_q);
                        }
                        actor
                    }
                };
                let network = refined.to_mlp(shape);
                let (genes, weights, clipped) = if s.lamarckian {
                    let (genes, clipped) = self.encode(&refined, task, &child.genes);
                    (genes, Vec::new(), clipped)
                } else {
                    (child.genes.clone(), network.parameters().to_vec(), 0)
                };
                // Lamarckian: the genes are the policy, so evaluate what they decode to.
                let network =
                    if s.lamarckian { self.core.evaluator.layout().decode(&genes, task) } else { network };
                Refinement {
                    index,
                    made: Made {
                        id: next_id + k as u64,
                        task,
                        operator: Operator::Refinement,
                        parents: vec![child.id],
                        genes,
                        weights,
                        network,
                    },
                    loss_before: losses.first().copied().unwrap_or(f32::NAN),
                    loss_after: losses.last().copied().unwrap_or(f32::NAN),
                    clipped,
                }
            })
            .collect()
    }

    /// Every `migration_period` generations: each task's learner network, reported as a snapshot
    /// (weights, operator gradient) and evaluated, then encoded over the genes of the worst
    /// member of its task, which it replaces.
    pub(super) fn migrate(
        &self,
        state: &mut HybridState,
        generation: u32,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let period = self.settings.migration_period;
        if period == 0 || !generation.is_multiple_of(period) {
            return Ok(());
        }
        let tasks = self.core.tasks;
        let first = state.run.next_id;
        let snapshots: Vec<Made> = (0..tasks)
            .map(|task| {
                let network = state.learners[task].policy().to_mlp(self.shape(task));
                Made {
                    id: first + task as u64,
                    task,
                    operator: Operator::Gradient,
                    parents: state.learners[task].snapshot.into_iter().collect(),
                    genes: Vec::new(),
                    weights: network.parameters().to_vec(),
                    network,
                }
            })
            .collect();
        let snapshot_fitness =
            self.evaluate_made(generation, &snapshots.iter().collect::<Vec<_>>(), observer)?;
        let population = &state.run.population;
        let worst: Vec<usize> = (0..tasks)
            .map(|task| {
                (0..population.len())
                    .filter(|&i| population[i].skill_factor == task)
                    .min_by(|&a, &b| {
                        let fitness = |i: usize| population[i].fitness[task].unwrap_or(f64::NEG_INFINITY);
                        better_first(fitness(b), fitness(a)).then(population[b].id.cmp(&population[a].id))
                    })
                    .expect("every task keeps a member")
            })
            .collect();
        let mut clipped = Vec::with_capacity(tasks);
        let migrants: Vec<Made> = (0..tasks)
            .map(|task| {
                let replaced = &population[worst[task]];
                let (genes, count) = self.encode(state.learners[task].policy(), task, &replaced.genes);
                clipped.push(count);
                Made {
                    id: first + (tasks + task) as u64,
                    task,
                    operator: Operator::Migration,
                    parents: vec![snapshots[task].id, replaced.id],
                    network: self.core.evaluator.layout().decode(&genes, task),
                    genes,
                    weights: Vec::new(),
                }
            })
            .collect();
        let migrant_fitness =
            self.evaluate_made(generation, &migrants.iter().collect::<Vec<_>>(), observer)?;
        for (task, migrant) in migrants.into_iter().enumerate() {
            let replaced = state.run.population[worst[task]].id;
            observer.observe(Event::Injection(&InjectionEvent {
                generation,
                operator: Operator::Migration,
                genome_id: migrant.id,
                source_id: snapshots[task].id,
                replaced_id: Some(replaced),
                task,
                steps: 0,
                loss_before: f32::NAN,
                loss_after: f32::NAN,
                fitness_before: snapshot_fitness[task].mean,
                fitness_after: migrant_fitness[task].mean,
                clipped: clipped[task],
            }))?;
            let mut fitness = vec![None; tasks];
            fitness[task] = Some(migrant_fitness[task].mean);
            state.run.population[worst[task]] = Individual {
                id: migrant.id,
                genes: migrant.genes,
                fitness,
                skill_factor: task,
                ranks: Vec::new(),
                scalar_fitness: 0.0,
            };
            state.learners[task].snapshot = Some(snapshots[task].id);
        }
        assign(&mut state.run.population, tasks);
        let made = snapshot_fitness.iter().chain(&migrant_fitness);
        state.run.next_id = first + 2 * tasks as u64;
        state.run.evaluations += 2 * tasks as u64;
        state.run.env_steps += made.map(|e| e.env_steps).sum::<u64>();
        Ok(())
    }
}
