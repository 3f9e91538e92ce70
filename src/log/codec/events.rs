//! The messages of a run's events after its genomes: evaluations, matings, the learned rmp,
//! generations, the end of the run, and a learner's training episodes, updates and injections.
//! Each is a `From`/`TryFrom` pair between an engine event and its protobuf message; a decoder
//! that must know the run's task count takes its message as [`OfTasks`].

use super::super::proto;
use crate::engine::{
    Best, ChildOutcome, Divergence, FinishedEvent, GenerationEvent, InjectionEvent, MatingEvent, Operator,
    RmpMatrices, TrainingEpisode, TransferCounts, UpdateEvent,
};
use crate::env::EpisodeResult;
use crate::eval::{Evaluation, ObservationStats};

/// A message to decode with the number of tasks of its run, which its sizes must match.
pub struct OfTasks<M>(pub M, pub usize);

/// A survivor of a generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct SurvivorRecord {
    pub genome_id: u64,
    pub skill_factor: usize,
    pub scalar_fitness: f64,
    /// Per task: -fitness, or NaN where not evaluated.
    pub factorial_costs: Vec<f64>,
    /// Per task: 1 = best, 0 where not evaluated.
    pub factorial_ranks: Vec<u32>,
}

/// A completed generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationRecord {
    pub generation: u32,
    pub survivors: Vec<SurvivorRecord>,
    pub best: Vec<Best>,
    pub evaluations: u64,
    pub env_steps: u64,
    pub transfer: TransferCounts,
}

impl From<(u32, &Evaluation)> for proto::Evaluation {
    fn from((generation, e): (u32, &Evaluation)) -> Self {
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
    }
}

impl TryFrom<proto::Evaluation> for (u32, Evaluation) {
    type Error = String;

    fn try_from(e: proto::Evaluation) -> std::result::Result<Self, String> {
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
}

impl From<&MatingEvent> for proto::Mating {
    fn from(m: &MatingEvent) -> Self {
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
    }
}

impl From<proto::Mating> for MatingEvent {
    fn from(m: proto::Mating) -> Self {
        MatingEvent {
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
        }
    }
}

impl From<(u32, &[ObservationStats])> for proto::Observations {
    fn from((generation, stats): (u32, &[ObservationStats])) -> Self {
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
        proto::Observations { generation, tasks }
    }
}

/// A `/observations` message checked against the observation widths of the run's tasks.
pub struct OfWidths<'w, T>(pub T, pub &'w [usize]);

impl TryFrom<OfWidths<'_, proto::Observations>> for (u32, Vec<ObservationStats>) {
    type Error = String;

    fn try_from(OfWidths(o, widths): OfWidths<proto::Observations>) -> std::result::Result<Self, String> {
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
}

impl From<(u32, &RmpMatrices)> for proto::Rmp {
    fn from((generation, rmp): (u32, &RmpMatrices)) -> Self {
        proto::Rmp { generation, layers: rmp.layers as u32, values: rmp.values.clone() }
    }
}

impl TryFrom<OfTasks<proto::Rmp>> for (u32, RmpMatrices) {
    type Error = String;

    fn try_from(OfTasks(r, tasks): OfTasks<proto::Rmp>) -> std::result::Result<Self, String> {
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
}

/// A learner without a population (the gradient learners) is written as the format has always
/// written it: each task's latest policy as a survivor of that task, evaluated on it alone, rank
/// 1 and scalar fitness 1, and no crossover.
impl From<&GenerationEvent<'_>> for proto::Generation {
    fn from(e: &GenerationEvent<'_>) -> Self {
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
    }
}

impl TryFrom<OfTasks<proto::Generation>> for GenerationRecord {
    type Error = String;

    fn try_from(OfTasks(g, tasks): OfTasks<proto::Generation>) -> std::result::Result<Self, String> {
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
        Ok(GenerationRecord {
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
        })
    }
}

/// Per-task best (fitness, genome) pairs from their two parallel lists.
fn bests(fitness: &[f64], genomes: &[u64]) -> Vec<Best> {
    fitness.iter().zip(genomes).map(|(&fitness, &genome_id)| Best { fitness, genome_id }).collect()
}

impl From<&FinishedEvent> for proto::Finished {
    fn from(f: &FinishedEvent) -> Self {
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
    }
}

impl From<proto::Finished> for FinishedEvent {
    fn from(f: proto::Finished) -> Self {
        FinishedEvent {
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
        }
    }
}

impl From<&TrainingEpisode> for proto::TrainingEpisode {
    fn from(e: &TrainingEpisode) -> Self {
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
    }
}

impl From<proto::TrainingEpisode> for TrainingEpisode {
    fn from(e: proto::TrainingEpisode) -> Self {
        TrainingEpisode {
            task: e.task as usize,
            index: e.index,
            seed: e.seed,
            ret: e.episode_return,
            length: e.length,
            steps: e.steps,
            terminated: e.terminated,
            truncated: e.truncated,
        }
    }
}

/// An update as stored: the learner's summary flattened into the shared fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateRecord {
    /// The task whose learner updated.
    pub task: usize,
    pub number: u64,
    pub step: u64,
    pub loss: f32,
    pub mean_q: f32,
    pub gradient_norm: f32,
    pub exploration: f64,
    /// DDPG: the actor's gradient norm if it moved.
    pub actor_gradient_norm: Option<f32>,
}

impl From<&UpdateEvent> for proto::Update {
    fn from(u: &UpdateEvent) -> Self {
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
}

impl From<proto::Update> for UpdateRecord {
    fn from(u: proto::Update) -> Self {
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
}

impl From<&InjectionEvent> for proto::Injection {
    fn from(i: &InjectionEvent) -> Self {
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
    }
}

impl TryFrom<proto::Injection> for InjectionEvent {
    type Error = String;

    fn try_from(i: proto::Injection) -> std::result::Result<Self, String> {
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
}
