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
//! A phase is a single-task GA on the unified genome, with the engine's operators. Pure: no
//! I/O; not here: the loop (see `engine`).

use super::MfeaSettings;
use crate::{Error, Result};

/// The options of sequential transfer.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    pub fn new(settings: &MfeaSettings, tasks: usize) -> Result<Self> {
        let options = &settings.sequential;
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

    pub fn last_generation(&self) -> u32 {
        self.phases.last().map_or(0, |p| p.last)
    }

    /// The phase generation `generation` belongs to (none for generation 0 and past the end).
    pub fn phase_at(&self, generation: u32) -> Option<&Phase> {
        self.phases.iter().find(|p| (p.first..=p.last).contains(&generation))
    }

    /// Whether `generation` is a target's transfer generation.
    pub fn is_transfer(&self, generation: u32) -> bool {
        self.phases[1..].iter().any(|p| p.first == generation)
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
            algorithm: Algorithm::SequentialTransfer,
            ..MfeaSettings::default()
        }
    }

    #[test]
    fn the_schedule_spends_at_most_what_mfea_gets_and_all_but_a_few_evaluations() {
        for (population, generations, tasks) in [(100, 60, 4), (100, 60, 9), (60, 15, 3), (10, 30, 2)] {
            let s = Schedule::new(&settings(population, generations), tasks).unwrap();
            let mfea = population as u64 * (generations as u64 + 1);
            assert!(s.evaluations <= mfea, "{s:?}");
            // Whole generations: at most one generation per phase is left unspent.
            assert!(mfea - s.evaluations < (tasks as u64 + 1) * s.phase_population as u64, "{s:?}");
            assert_eq!(s.phases.len(), tasks);
        }
    }

    #[test]
    fn phases_follow_each_other_source_first() {
        let mut settings = settings(100, 60);
        settings.sequential.source = 2;
        let s = Schedule::new(&settings, 4).unwrap();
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
        let error = Schedule::new(&settings(8, 1), 4).unwrap_err().to_string();
        assert!(error.contains("generations") && error.contains("sequential-transfer"), "{error}");
        let error = Schedule::new(&settings(100, 60), 1).unwrap_err().to_string();
        assert!(error.contains("at least 2"), "{error}");
    }
}
