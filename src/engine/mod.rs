//! The seam every learner plugs into: the [`Learner`] trait (in the style of argmin's `Solver`:
//! `init`, `next_iter`, `terminate`), the executor that owns the loop ([`execute`]), and the
//! [`Observer`] that watches any learner, the MCAP recorder among others.
//!
//! A learner's iteration is what it completes between two reports of progress: a generation of
//! the evolutionary algorithms, a stretch of `eval_every` env steps and the greedy evaluation
//! after it for the gradient learners. Every learner reports what all of them share (policies
//! created as [`GenomeEvent`]s, their [`Evaluation`]s, the end of each iteration as a
//! [`GenerationEvent`], the end of the run) and what is its own (matings and rmp for MFEA and
//! its variants; training episodes and updates for the gradient learners).
//!
//! Pure: no I/O. Not here: any algorithm (see `mfea` and `learn`).

mod events;
mod observer;

pub use events::{
    Best, ChildOutcome, DdpgSummary, Divergence, FinishedEvent, GenerationEvent, GenomeEvent, Individual,
    InjectionEvent, MatingEvent, Operator, Population, RmpMatrices, TrainingEpisode, TransferCounts,
    UpdateEvent, UpdateSummary,
};
pub use observer::{Event, EventKind, NoObserver, Observer, Observers};

use crate::Result;

/// An algorithm that learns policies for a run's tasks, an iteration at a time. The executor
/// calls `init` once (or starts from a state rebuilt elsewhere, to resume), then `next_iter`
/// until `terminate` holds, then reports the `summary`.
pub trait Learner {
    /// Everything the next iteration needs, passed through each step explicitly.
    type State;

    /// Iteration 0: the initial policies, evaluated and reported.
    fn init(&self, observer: &mut dyn Observer) -> Result<Self::State>;

    /// One more iteration from `state`, reported to `observer`.
    fn next_iter(&self, state: Self::State, observer: &mut dyn Observer) -> Result<Self::State>;

    /// Whether the budget forbids another iteration.
    fn terminate(&self, state: &Self::State) -> bool;

    /// What the run reached: its iterations, budget spent and best policy per task.
    fn summary(&self, state: &Self::State) -> FinishedEvent;
}

/// Runs `learner` to the end of its budget, from `start` (a state after a completed iteration)
/// or from scratch, and reports the end of the run.
pub fn execute<L: Learner>(
    learner: &L,
    start: Option<L::State>,
    observer: &mut dyn Observer,
) -> Result<(L::State, FinishedEvent)> {
    let mut state = match start {
        Some(state) => state,
        None => learner.init(observer)?,
    };
    while !learner.terminate(&state) {
        state = learner.next_iter(state, observer)?;
    }
    let finished = learner.summary(&state);
    observer.observe(Event::Finished(&finished))?;
    Ok((state, finished))
}
