//! The paper's MFEA (Gupta et al.; the paper's Algorithms 1 and 2): a pair of parents of the
//! same task always crosses over; a pair across tasks crosses over when its rmp draw is below
//! the one fixed `rmp`; otherwise each parent mutates a copy of itself. Elitist selection of
//! `population` from parents and children by scalar fitness (or per task). With one task it is
//! a plain generational GA (RQ1).

use super::generation::{Core, RunState};
use crate::Result;
use crate::engine::FinishedEvent;
use crate::engine::{Learner, Observer};

pub(super) struct Mfea<'e> {
    core: Core<'e>,
}

impl<'e> Mfea<'e> {
    pub fn new(core: Core<'e>) -> Self {
        Self { core }
    }
}

impl Learner for Mfea<'_> {
    type State = RunState;

    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let state = self.core.initialize(self.core.settings.population, None, observer)?;
        self.core.report(&state, observer)?;
        Ok(state)
    }

    /// A pair's draws after its rmp draw: if it crosses over, the crossover's (see
    /// `Core::crossover_children`); otherwise the mutation draws of a's child, then b's.
    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let core = &self.core;
        let in_play: Vec<usize> = (0..state.population.len()).collect();
        let bred = core.breed(&state, &in_play, observer, &mut |pair, rng| core.mfea_children(pair, rng))?;
        let state = core.next_state(state, bred, |pool| core.select(pool, core.settings.population));
        core.report(&state, observer)?;
        Ok(state)
    }

    fn terminate(&self, state: &RunState) -> bool {
        self.core.budget_spent(state)
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        self.core.summary(state)
    }
}
