//! The traditional transfer-learning baseline: evolve the source task alone, copy its best
//! network's shared layers into each other task's networks, then evolve each target alone,
//! with those layers frozen or free. Its [`Schedule`] splits exactly the evaluations MFEA gets
//! for the same tasks (`population * (generations + 1)`, or `max_evaluations` if lower):
//!
//! - generation 0: `phase_population` random genomes per task (`population / K`, rounded down
//!   to an even number, at least 2; the per-task share MFEA has), each evaluated on its task;
//! - the source's phase: generations 1 to `G_s`, its members only;
//! - each target in task order: one transfer generation (its members' genomes with the source's
//!   best shared-slot genes, re-evaluated), then `G_t` generations of its members only.
//!
//! `source_share` of the evaluations left after generation 0 goes to the source (default
//! 1 / K: every task the same), the rest equally to the targets; every phase gets whole
//! generations, so a few evaluations of the budget may stay unspent.
//!
//! A phase is a single-task GA on the unified genome, with MFEA's operators. Pure: no I/O.

use super::MfeaSettings;
use super::generation::{Children, Core, Offspring, RunState, best_per_task, keep_slots};
use super::ranking::assign;
use crate::engine::{FinishedEvent, Operator};
use crate::engine::{Learner, Observer};
use crate::{Error, Result};

/// The options of sequential transfer.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SequentialOptions {
    /// The source task's index.
    pub source: usize,
    /// The source's share of the evaluations after generation 0; `None` is 1 / K.
    pub source_share: Option<f64>,
    /// Targets search only their own layers (the copied shared layers stay as they are).
    pub freeze: bool,
}

impl Default for SequentialOptions {
    fn default() -> Self {
        Self { source: 0, source_share: None, freeze: true }
    }
}

/// One task's turn: generations `first..=last`. A target's first generation is its transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Phase {
    pub task: usize,
    pub first: u32,
    pub last: u32,
}

/// The generations of a sequential-transfer run.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub phase_population: usize,
    /// The source's phase, then the targets' in task order.
    pub phases: Vec<Phase>,
    /// The evaluations the whole run spends.
    pub evaluations: u64,
}

impl Schedule {
    pub fn new(settings: &MfeaSettings, options: &SequentialOptions, tasks: usize) -> Result<Self> {
        let invalid = |name, value: String, rule| Err(Error::InvalidSetting { name, value, rule });
        if tasks < 2 {
            return invalid("tasks", tasks.to_string(), "at least 2 with algorithm sequential-transfer");
        }
        if options.source >= tasks {
            return invalid("source", options.source.to_string(), "one of the experiment's tasks");
        }
        let share = options.source_share.unwrap_or(1.0 / tasks as f64);
        if !(share > 0.0 && share < 1.0) {
            return invalid("source_share", share.to_string(), "a number strictly between 0 and 1");
        }
        let population = ((settings.population / tasks) / 2 * 2).max(2);
        let per_generation = population as u64;
        let mfea_budget = settings.population as u64 * (settings.generations as u64 + 1);
        let budget = settings.max_evaluations.map_or(mfea_budget, |m| m.min(mfea_budget));
        let initial = tasks as u64 * per_generation;
        let after_initial = budget.saturating_sub(initial);
        let source_generations = (share * after_initial as f64 / per_generation as f64).floor() as u64;
        let per_target = (after_initial - source_generations * per_generation) / (tasks as u64 - 1);
        // One generation of each target is its transfer.
        let target_generations = (per_target / per_generation).saturating_sub(1);
        if source_generations == 0 || target_generations == 0 {
            return invalid(
                "generations",
                format!("a budget of {budget} evaluations for {tasks} tasks of {population} genomes"),
                "enough for the source and every target to get at least one generation (sequential-transfer)",
            );
        }
        let mut phases = vec![Phase { task: options.source, first: 1, last: source_generations as u32 }];
        for task in (0..tasks).filter(|&t| t != options.source) {
            let first = phases.last().expect("the source's phase").last + 1;
            phases.push(Phase { task, first, last: first + target_generations as u32 });
        }
        let evaluations =
            initial + per_generation * (source_generations + (tasks as u64 - 1) * (target_generations + 1));
        Ok(Self { phase_population: population, phases, evaluations })
    }

    pub(crate) fn last_generation(&self) -> u32 {
        self.phases.last().map_or(0, |p| p.last)
    }

    /// The phase generation `generation` belongs to (none for generation 0 and past the end).
    pub(crate) fn phase_at(&self, generation: u32) -> Option<&Phase> {
        self.phases.iter().find(|p| (p.first..=p.last).contains(&generation))
    }

    /// Whether `generation` is a target's transfer generation.
    pub(crate) fn is_transfer(&self, generation: u32) -> bool {
        self.phases[1..].iter().any(|p| p.first == generation)
    }
}

/// Sequential transfer as a learner: the schedule's phases, one after the other.
pub(super) struct SequentialTransfer<'e> {
    core: Core<'e>,
    options: SequentialOptions,
    schedule: Schedule,
}

impl<'e> SequentialTransfer<'e> {
    pub fn new(core: Core<'e>, options: SequentialOptions) -> Result<Self> {
        let schedule = Schedule::new(&core.settings, &options, core.tasks)?;
        Ok(Self { core, options, schedule })
    }

    /// A target's start: each of its members gets the source's best shared-slot genes (its own
    /// layers unchanged) as a new genome, evaluated; they replace the target's members. No
    /// random draw.
    fn transfer_generation(
        &self,
        state: RunState,
        target: usize,
        observer: &mut dyn Observer,
    ) -> Result<RunState> {
        let core = &self.core;
        let generation = state.generation + 1;
        let best = best_per_task(&state.population, core.tasks)[self.options.source];
        let source_best =
            state.population.iter().find(|p| p.id == best.genome_id).expect("the best is a member");
        let offspring: Vec<Offspring> = state
            .population
            .iter()
            .enumerate()
            .filter(|(_, p)| p.skill_factor == target)
            .map(|(i, member)| {
                let mut genes = member.genes.clone();
                keep_slots(&mut genes, &source_best.genes, core.slots());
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
        let (evaluations, observations) =
            core.evaluate_and_report(generation, first_id, &offspring, state.observations.clone(), observer)?;
        let mut population: Vec<_> =
            state.population.into_iter().filter(|p| p.skill_factor != target).collect();
        population.extend(core.children(offspring, &evaluations, first_id));
        assign(&mut population, core.tasks);
        let next = RunState {
            generation,
            next_id: first_id + evaluations.len() as u64,
            evaluations: state.evaluations + evaluations.len() as u64,
            env_steps: state.env_steps + evaluations.iter().map(|e| e.env_steps).sum::<u64>(),
            transfer: state.transfer,
            population,
            rmp: state.rmp,
            observations,
        };
        core.report(&next, observer)?;
        Ok(next)
    }
}

impl Learner for SequentialTransfer<'_> {
    type State = RunState;

    /// Generation 0: `phase_population` genomes per task.
    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let size = self.schedule.phase_population * self.core.tasks;
        let state = self.core.initialize(size, None, observer)?;
        self.core.report(&state, observer)?;
        Ok(state)
    }

    /// A target's transfer generation, or a generation of the phase's task's members alone, as
    /// MFEA's (see `Core::crossover_children`), with the copied layers kept as they are
    /// (`freeze`) in every phase after the source's. Selection keeps `phase_population` of the
    /// phase's task and every other task's members as they are.
    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let core = &self.core;
        let generation = state.generation + 1;
        let phase = self.schedule.phase_at(generation).expect("every generation after 0 is in a phase");
        if self.schedule.is_transfer(generation) {
            return self.transfer_generation(state, phase.task, observer);
        }
        let task = phase.task;
        let in_play: Vec<usize> =
            (0..state.population.len()).filter(|&i| state.population[i].skill_factor == task).collect();
        let frozen = self.options.freeze && task != self.options.source;
        let bred = core.breed(&state, &in_play, observer, &mut |pair, rng| {
            if pair.same_task() || pair.rmp_draw < core.settings.rmp {
                Children { offspring: core.crossover_children(pair, frozen, rng), crossover: true }
            } else {
                Children { offspring: core.mutation_children(pair, frozen, rng), crossover: false }
            }
        })?;
        let size = self.schedule.phase_population;
        let state = core.next_state(state, bred, |pool| {
            let (playing, resting): (Vec<_>, Vec<_>) = pool.into_iter().partition(|p| p.skill_factor == task);
            resting.into_iter().chain(core.select(playing, size)).collect()
        });
        core.report(&state, observer)?;
        Ok(state)
    }

    fn terminate(&self, state: &RunState) -> bool {
        state.generation >= self.schedule.last_generation()
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        self.core.summary(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mfea::Algorithm;

    fn settings(population: usize, generations: u32) -> MfeaSettings {
        MfeaSettings {
            population,
            generations,
            algorithm: Algorithm::SequentialTransfer(SequentialOptions::default()),
            ..MfeaSettings::default()
        }
    }

    fn schedule(settings: &MfeaSettings, tasks: usize) -> Result<Schedule> {
        Schedule::new(settings, &SequentialOptions::default(), tasks)
    }

    #[test]
    fn the_schedule_spends_at_most_what_mfea_gets_and_all_but_a_few_evaluations() {
        for (population, generations, tasks) in [(100, 60, 4), (100, 60, 9), (60, 15, 3), (10, 30, 2)] {
            let s = schedule(&settings(population, generations), tasks).unwrap();
            let mfea = population as u64 * (generations as u64 + 1);
            assert!(s.evaluations <= mfea, "{s:?}");
            // Whole generations: at most one generation per phase is left unspent.
            assert!(mfea - s.evaluations < (tasks as u64 + 1) * s.phase_population as u64, "{s:?}");
            assert_eq!(s.phases.len(), tasks);
        }
    }

    #[test]
    fn phases_follow_each_other_source_first() {
        let options = SequentialOptions { source: 2, ..SequentialOptions::default() };
        let s = Schedule::new(&settings(100, 60), &options, 4).unwrap();
        assert_eq!(s.phase_population, 24);
        assert_eq!(s.phases.iter().map(|p| p.task).collect::<Vec<_>>(), [2, 0, 1, 3]);
        assert_eq!(s.phases[0].first, 1);
        for pair in s.phases.windows(2) {
            assert_eq!(pair[1].first, pair[0].last + 1);
            assert!(s.is_transfer(pair[1].first) && !s.is_transfer(pair[1].first + 1));
        }
        assert_eq!(s.phase_at(0), None);
        assert_eq!(s.phase_at(s.last_generation()).map(|p| p.task), Some(3));
    }

    #[test]
    fn a_budget_too_small_for_every_phase_is_refused_by_name() {
        let error = schedule(&settings(8, 1), 4).unwrap_err().to_string();
        assert!(error.contains("generations") && error.contains("sequential-transfer"), "{error}");
        let error = schedule(&settings(100, 60), 1).unwrap_err().to_string();
        assert!(error.contains("at least 2"), "{error}");
    }
}
