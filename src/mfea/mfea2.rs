//! MFEA-II (Bali et al. 2019): the rmp of each pair of tasks is learned after every generation
//! from the population (see `transfer::learn_rmp`), and a pair across tasks that does not cross
//! over crosses each parent within its own task instead of mutating it alone.

use super::generation::{Children, Core, Pair, RunState, own_task_partner};
use super::transfer::{TaskSample, learn_rmp};
use crate::Result;
use crate::engine::FinishedEvent;
use crate::engine::RmpMatrices;
use crate::engine::{Learner, Observer};
use crate::rng::{Purpose, Rng, derive_seed, rng_for};

pub(super) struct Mfea2<'e> {
    core: Core<'e>,
}

impl<'e> Mfea2<'e> {
    pub fn new(core: Core<'e>) -> Self {
        Self { core }
    }

    /// The rmp the next generation uses, learned from this one's members, comparing two tasks
    /// on the shared-slot genes both read; its noise from `derive_seed(run_seed, RmpLearning,
    /// [generation])`.
    fn learn(&self, state: &RunState) -> RmpMatrices {
        let layout = self.core.evaluator.layout();
        let samples: Vec<TaskSample> = (0..self.core.tasks)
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
        let seed = derive_seed(self.core.run_seed, Purpose::RmpLearning, &[state.generation as u64]);
        learn_rmp(&samples, layout.dimension, common, &mut rng_for(seed))
    }

    /// A pair across tasks that does not cross over: each parent (a, then b) draws a partner
    /// among the other members in play of its own task (one draw), takes the first SBX child of
    /// (parent, partner) and mutates it; a parent alone in its task mutates only.
    fn intra_task_children(&self, pair: &Pair, rng: &mut Rng) -> Children {
        let offspring = [pair.a, pair.b]
            .into_iter()
            .map(|parent| {
                let partner = own_task_partner(pair.in_play, pair.parents(), parent, rng);
                self.core.own_task_child(pair.parents(), parent, partner, rng)
            })
            .collect();
        Children { offspring, crossover: false }
    }

    fn finish(&self, mut state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        state.rmp = Some(self.learn(&state));
        self.core.report(&state, observer)?;
        Ok(state)
    }
}

impl Learner for Mfea2<'_> {
    type State = RunState;

    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let state = self.core.initialize(self.core.settings.population, None, observer)?;
        self.finish(state, observer)
    }

    /// A pair crosses over (see `Core::crossover_children`) if it shares a task or its draw is
    /// below the learned rmp of (b's task, a's task); otherwise see `intra_task_children`.
    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let core = &self.core;
        let in_play: Vec<usize> = (0..state.population.len()).collect();
        let bred = core.breed(&state, &in_play, observer, &mut |pair, rng| {
            let (a_task, b_task) = pair.tasks();
            let rmp = pair.state.rmp.as_ref().expect("MFEA-II runs carry an rmp");
            if pair.same_task() || pair.rmp_draw < rmp.get(0, b_task, a_task) {
                Children { offspring: core.crossover_children(pair, false, rng), crossover: true }
            } else {
                self.intra_task_children(pair, rng)
            }
        })?;
        let state = core.next_state(state, bred, |pool| core.select(pool, core.settings.population));
        self.finish(state, observer)
    }

    fn terminate(&self, state: &RunState) -> bool {
        self.core.budget_spent(state)
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        self.core.summary(state)
    }
}
