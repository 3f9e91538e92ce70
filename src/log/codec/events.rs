//! The messages of a run's events after its genomes: evaluations, matings, the learned rmp,
//! generations, the end of the run, and a learner's training episodes, updates and injections.
//! Each kind is an [`Encode`] of the payload the engine reports and a [`Decode`] of the record
//! the reader gives back, the decoder checking the message against its run ([`RunShape`]).

use prost::Message as _;

use super::super::genes::HeldGenes;
use super::super::proto;
use super::{Decode, Encode, RunShape};
use crate::engine::*;
use crate::env::EpisodeResult;
use crate::eval::{Evaluation, ObservationStats};

impl Encode for (u32, &Evaluation) {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let &(generation, e) = self;
        proto::Evaluation {
            genome_id: e.genome_id,
            generation,
            task: e.task as u32,
            mean_return: e.mean,
            env_steps: e.env_steps,
            episode_seeds: e.episodes.iter().map(|p| p.seed).collect(),
            episode_returns: e.episodes.iter().map(|p| p.ret).collect(),
            episode_lengths: e.episodes.iter().map(|p| p.length).collect(),
            episode_terminated: e.episodes.iter().map(|p| p.terminated).collect(),
        }
        .encode_to_vec()
    }
}

impl Decode<proto::Evaluation> for (u32, Evaluation) {
    fn from_message(e: proto::Evaluation, run: &mut RunShape) -> Result<Self, String> {
        let n = e.episode_seeds.len();
        if e.episode_returns.len() != n || e.episode_lengths.len() != n || e.episode_terminated.len() != n {
            return Err(format!(
                "evaluation of genome {} has episode lists of different lengths",
                e.genome_id
            ));
        }
        let episodes = (0..n)
            .map(|i| EpisodeResult {
                index: i as u32,
                seed: e.episode_seeds[i],
                ret: e.episode_returns[i],
                length: e.episode_lengths[i],
                terminated: e.episode_terminated[i],
                non_finite: None,
            })
            .collect();
        if e.task as usize >= run.tasks {
            return Err(format!(
                "evaluation of genome {} names task {} of {}",
                e.genome_id, e.task, run.tasks
            ));
        }
        Ok((
            e.generation,
            Evaluation {
                genome_id: e.genome_id,
                task: e.task as usize,
                episodes,
                mean: e.mean_return,
                env_steps: e.env_steps,
            },
        ))
    }

    fn generation(&self) -> Option<u32> {
        Some(self.0)
    }

    fn summarise(&mut self, _: &RunShape) {
        self.1.episodes = Vec::new();
    }
}

impl Encode for MatingEvent {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let m = self;
        proto::Mating {
            generation: m.generation,
            index: m.index,
            parent_a: m.parents[0],
            parent_b: m.parents[1],
            skill_factor_a: m.skill_factors[0] as u32,
            skill_factor_b: m.skill_factors[1] as u32,
            rmp_draw: m.rmp_draw,
            crossover: m.crossover,
            children: m
                .children
                .iter()
                .map(|c| proto::Child {
                    genome_id: c.genome_id,
                    skill_factor: c.skill_factor as u32,
                    imitated_parent: c.imitated_parent,
                    fitness: c.fitness,
                    imitated_parent_fitness: c.imitated_parent_fitness,
                    effective: c.effective,
                    donor_layers: c.donor_layers.clone(),
                })
                .collect(),
        }
        .encode_to_vec()
    }
}

impl Decode<proto::Mating> for MatingEvent {
    fn from_message(m: proto::Mating, _: &mut RunShape) -> Result<Self, String> {
        Ok(MatingEvent {
            generation: m.generation,
            index: m.index,
            parents: [m.parent_a, m.parent_b],
            skill_factors: [m.skill_factor_a as usize, m.skill_factor_b as usize],
            rmp_draw: m.rmp_draw,
            crossover: m.crossover,
            children: m
                .children
                .into_iter()
                .map(|c| ChildOutcome {
                    genome_id: c.genome_id,
                    skill_factor: c.skill_factor as usize,
                    imitated_parent: c.imitated_parent,
                    fitness: c.fitness,
                    imitated_parent_fitness: c.imitated_parent_fitness,
                    effective: c.effective,
                    donor_layers: c.donor_layers,
                })
                .collect(),
        })
    }

    fn generation(&self) -> Option<u32> {
        Some(self.generation)
    }
}

impl Encode for (u32, &[ObservationStats]) {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let &(generation, stats) = self;
        let tasks = stats
            .iter()
            .map(|s| {
                let (mean, std) = s.mean_std().unwrap_or_default();
                proto::TaskObservations {
                    count: s.count,
                    sum: s.sum.clone(),
                    sum_squares: s.sum_squares.clone(),
                    mean,
                    std,
                }
            })
            .collect();
        proto::Observations { generation, tasks }.encode_to_vec()
    }
}

/// Checked against the observation widths of the run's tasks.
impl Decode<proto::Observations> for (u32, Vec<ObservationStats>) {
    fn from_message(o: proto::Observations, run: &mut RunShape) -> Result<Self, String> {
        let widths = &run.obs_widths;
        if o.tasks.len() != widths.len() {
            return Err(format!(
                "observations of generation {} have {} tasks, the run {}",
                o.generation,
                o.tasks.len(),
                widths.len()
            ));
        }
        let stats = o
            .tasks
            .into_iter()
            .zip(widths)
            .enumerate()
            .map(|(task, (t, &width))| {
                let stats = ObservationStats { count: t.count, sum: t.sum, sum_squares: t.sum_squares };
                match stats.fault(width) {
                    Some(fault) => {
                        Err(format!("observations of generation {}, task {task}: {fault}", o.generation))
                    }
                    None => Ok(stats),
                }
            })
            .collect::<std::result::Result<_, _>>()?;
        Ok((o.generation, stats))
    }

    fn generation(&self) -> Option<u32> {
        Some(self.0)
    }
}

impl Encode for (u32, &RmpMatrices) {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let &(generation, rmp) = self;
        proto::Rmp { generation, layers: rmp.layers as u32, values: rmp.values.clone() }.encode_to_vec()
    }
}

impl Decode<proto::Rmp> for (u32, RmpMatrices) {
    fn from_message(r: proto::Rmp, run: &mut RunShape) -> Result<Self, String> {
        let tasks = run.tasks;
        let layers = r.layers as usize;
        if layers == 0
            || r.values.len() != layers * tasks * tasks
            || r.values.iter().any(|v| !(0.0..=1.0).contains(v))
        {
            return Err(format!(
                "the rmp of generation {} is not {} layer(s) of {tasks} x {tasks} values in [0, 1]",
                r.generation, r.layers
            ));
        }
        Ok((r.generation, RmpMatrices { tasks, layers, values: r.values }))
    }

    fn generation(&self) -> Option<u32> {
        Some(self.0)
    }
}

/// A learner without a population (the gradient learners) is written as the format has always
/// written it: each task's latest policy as a survivor of that task, evaluated on it alone, rank
/// 1 and scalar fitness 1, and no crossover.
impl Encode for GenerationEvent<'_> {
    fn encode(&self, held: Option<&mut HeldGenes>) -> Vec<u8> {
        let e = self;
        if let Some(held) = held {
            // A learner's survivors, as written, are its tasks' latest policies.
            match &e.population {
                Some(population) => held.keep_survivors(population.members.iter().map(|p| p.id)),
                None => held.keep_survivors(e.best.iter().map(|b| b.genome_id)),
            }
        }
        let tasks = e.best.len();
        let (survivors, crossover_attempts, crossover_effective) = match &e.population {
            Some(population) => (
                population
                    .members
                    .iter()
                    .map(|p| proto::Survivor {
                        genome_id: p.id,
                        skill_factor: p.skill_factor as u32,
                        scalar_fitness: p.scalar_fitness,
                        factorial_costs: p.fitness.iter().map(|f| f.map_or(f64::NAN, |f| -f)).collect(),
                        factorial_ranks: p.ranks.iter().map(|r| r.unwrap_or(0)).collect(),
                    })
                    .collect(),
                population.transfer.attempts.clone(),
                population.transfer.effective.clone(),
            ),
            None => (
                e.best
                    .iter()
                    .enumerate()
                    .map(|(task, best)| proto::Survivor {
                        genome_id: best.genome_id,
                        skill_factor: task as u32,
                        scalar_fitness: 1.0,
                        factorial_costs: (0..tasks)
                            .map(|t| if t == task { -best.fitness } else { f64::NAN })
                            .collect(),
                        factorial_ranks: (0..tasks).map(|t| u32::from(t == task)).collect(),
                    })
                    .collect(),
                vec![0; tasks * tasks],
                vec![0; tasks * tasks],
            ),
        };
        proto::Generation {
            generation: e.generation,
            survivors,
            best_fitness: e.best.iter().map(|b| b.fitness).collect(),
            best_genome: e.best.iter().map(|b| b.genome_id).collect(),
            evaluations: e.evaluations,
            env_steps: e.env_steps,
            crossover_attempts,
            crossover_effective,
        }
        .encode_to_vec()
    }
}

impl Decode<proto::Generation> for GenerationRecord {
    fn from_message(g: proto::Generation, run: &mut RunShape) -> Result<Self, String> {
        let tasks = run.tasks;
        if g.best_fitness.len() != tasks
            || g.best_genome.len() != tasks
            || g.crossover_attempts.len() != tasks * tasks
            || g.crossover_effective.len() != tasks * tasks
        {
            return Err(format!("generation {} does not describe {tasks} tasks", g.generation));
        }
        if let Some(s) = g.survivors.iter().find(|s| {
            s.skill_factor as usize >= tasks
                || s.factorial_costs.len() != tasks
                || s.factorial_ranks.len() != tasks
        }) {
            return Err(format!(
                "generation {}: survivor {} does not describe {tasks} tasks",
                g.generation, s.genome_id
            ));
        }
        let record = GenerationRecord {
            generation: g.generation,
            survivors: g
                .survivors
                .into_iter()
                .map(|s| SurvivorRecord {
                    genome_id: s.genome_id,
                    skill_factor: s.skill_factor as usize,
                    scalar_fitness: s.scalar_fitness,
                    factorial_costs: s.factorial_costs,
                    factorial_ranks: s.factorial_ranks,
                })
                .collect(),
            best: bests(&g.best_fitness, &g.best_genome),
            evaluations: g.evaluations,
            env_steps: g.env_steps,
            transfer: TransferCounts {
                tasks,
                attempts: g.crossover_attempts,
                effective: g.crossover_effective,
            },
        };
        run.held.keep_survivors(record.survivors.iter().map(|s| s.genome_id));
        Ok(record)
    }

    fn generation(&self) -> Option<u32> {
        Some(self.generation)
    }

    /// mfea-dql keeps its survivors: its injections are checked against them.
    fn summarise(&mut self, run: &RunShape) {
        if !run.mixed {
            self.survivors = Vec::new();
        }
    }
}

/// Per-task best (fitness, genome) pairs from their two parallel lists.
fn bests(fitness: &[f64], genomes: &[u64]) -> Vec<Best> {
    fitness.iter().zip(genomes).map(|(&fitness, &genome_id)| Best { fitness, genome_id }).collect()
}

impl Encode for FinishedEvent {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let f = self;
        proto::Finished {
            generations: f.generations,
            evaluations: f.evaluations,
            env_steps: f.env_steps,
            best_genome: f.best.iter().map(|b| b.genome_id).collect(),
            best_fitness: f.best.iter().map(|b| b.fitness).collect(),
            diverged: f.diverged.as_ref().map(|d| proto::Divergence {
                iteration: d.iteration,
                task: d.task as u32,
                update: d.update,
                quantity: d.quantity.to_string(),
                value: d.value,
            }),
        }
        .encode_to_vec()
    }
}

impl Decode<proto::Finished> for FinishedEvent {
    fn from_message(f: proto::Finished, _: &mut RunShape) -> Result<Self, String> {
        Ok(FinishedEvent {
            generations: f.generations,
            evaluations: f.evaluations,
            env_steps: f.env_steps,
            best: bests(&f.best_fitness, &f.best_genome),
            diverged: f.diverged.map(|d| Divergence {
                iteration: d.iteration,
                task: d.task as usize,
                update: d.update,
                quantity: d.quantity,
                value: d.value,
            }),
        })
    }

    fn generation(&self) -> Option<u32> {
        None
    }
}

impl Encode for (u32, &TrainingEpisode) {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let e = self.1;
        proto::TrainingEpisode {
            task: e.task as u32,
            index: e.index,
            seed: e.seed,
            episode_return: e.ret,
            length: e.length,
            steps: e.steps,
            terminated: e.terminated,
            truncated: e.truncated,
        }
        .encode_to_vec()
    }

    fn clock(&self) -> Option<u32> {
        Some(self.0)
    }
}

impl Decode<proto::TrainingEpisode> for TrainingEpisode {
    fn from_message(e: proto::TrainingEpisode, _: &mut RunShape) -> Result<Self, String> {
        Ok(TrainingEpisode {
            task: e.task as usize,
            index: e.index,
            seed: e.seed,
            ret: e.episode_return,
            length: e.length,
            steps: e.steps,
            terminated: e.terminated,
            truncated: e.truncated,
        })
    }

    /// Kept whole in a log read in progress: a training episode names no iteration.
    fn generation(&self) -> Option<u32> {
        None
    }
}

impl Encode for (u32, &UpdateEvent) {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        update_message(self.1).encode_to_vec()
    }

    fn clock(&self) -> Option<u32> {
        Some(self.0)
    }
}

fn update_message(u: &UpdateEvent) -> proto::Update {
    match *u {
        UpdateEvent::Dqn { task, number, step, summary, exploration } => proto::Update {
            task: task as u32,
            number,
            step,
            loss: summary.loss,
            mean_q: summary.mean_q,
            gradient_norm: summary.gradient_norm,
            exploration,
            actor_updated: false,
            actor_gradient_norm: 0.0,
        },
        UpdateEvent::Ddpg { task, number, step, summary, exploration } => proto::Update {
            task: task as u32,
            number,
            step,
            loss: summary.critic_loss,
            mean_q: summary.mean_q,
            gradient_norm: summary.critic_gradient_norm,
            exploration,
            actor_updated: summary.actor_gradient_norm.is_some(),
            actor_gradient_norm: summary.actor_gradient_norm.unwrap_or(0.0),
        },
    }
}

/// An update as a log gives it back (the TensorBoard mirror writes both the same way).
pub(in crate::log) fn update_record(u: &UpdateEvent) -> UpdateRecord {
    update_from(update_message(u))
}

impl Decode<proto::Update> for UpdateRecord {
    fn from_message(u: proto::Update, _: &mut RunShape) -> Result<Self, String> {
        Ok(update_from(u))
    }

    /// Kept whole in a log read in progress, as training episodes are.
    fn generation(&self) -> Option<u32> {
        None
    }
}

fn update_from(u: proto::Update) -> UpdateRecord {
    UpdateRecord {
        task: u.task as usize,
        number: u.number,
        step: u.step,
        loss: u.loss,
        mean_q: u.mean_q,
        gradient_norm: u.gradient_norm,
        exploration: u.exploration,
        actor_gradient_norm: u.actor_updated.then_some(u.actor_gradient_norm),
    }
}

impl Encode for InjectionEvent {
    fn encode(&self, _: Option<&mut HeldGenes>) -> Vec<u8> {
        let i = self;
        proto::Injection {
            generation: i.generation,
            operator: proto::Operator::from(i.operator) as i32,
            genome_id: i.genome_id,
            source_id: i.source_id,
            replaced_id: i.replaced_id.unwrap_or(0),
            task: i.task as u32,
            steps: i.steps,
            loss_before: i.loss_before,
            loss_after: i.loss_after,
            fitness_before: i.fitness_before,
            fitness_after: i.fitness_after,
            clipped: i.clipped as u32,
        }
        .encode_to_vec()
    }
}

impl Decode<proto::Injection> for InjectionEvent {
    fn from_message(i: proto::Injection, run: &mut RunShape) -> Result<Self, String> {
        let operator = match proto::Operator::try_from(i.operator) {
            Ok(proto::Operator::Migration) => Operator::Migration,
            Ok(proto::Operator::Refinement) => Operator::Refinement,
            _ => {
                return Err(format!(
                    "injection of genome {} has operator {}, not migration or refinement",
                    i.genome_id, i.operator
                ));
            }
        };
        if i.task as usize >= run.tasks {
            return Err(format!(
                "injection of genome {} names task {} of {}",
                i.genome_id, i.task, run.tasks
            ));
        }
        Ok(InjectionEvent {
            generation: i.generation,
            operator,
            genome_id: i.genome_id,
            source_id: i.source_id,
            replaced_id: (operator == Operator::Migration).then_some(i.replaced_id),
            task: i.task as usize,
            steps: i.steps,
            loss_before: i.loss_before,
            loss_after: i.loss_after,
            fitness_before: i.fitness_before,
            fitness_after: i.fitness_after,
            clipped: i.clipped as usize,
        })
    }

    fn generation(&self) -> Option<u32> {
        Some(self.generation)
    }
}
