//! The seam every learner plugs into: the [`Learner`] trait (in the style of argmin's `Solver`:
//! `init`, `next_iter`, `terminate`), the executor that owns the loop ([`execute`]), and what a
//! learner says as it runs: the vocabulary of [`Event`]s (`events`: what each carries) and the
//! [`Observer`] that receives them, the MCAP recorder among others.
//!
//! A learner's iteration is what it completes between two reports of progress: a generation of
//! the evolutionary algorithms, a stretch of `eval_every` env steps and the greedy evaluation
//! after it for the gradient learners. Every learner reports what all of them share (policies
//! created as [`GenomeEvent`]s, their evaluations, the end of each iteration as a
//! [`GenerationEvent`], the end of the run) and what is its own (matings, rmp and a population
//! for MFEA and its variants; training episodes and updates for the gradient learners).
//!
//! Pure: no I/O. Not here: any algorithm (see `mfea` and `learn`) or any encoding (see `log`).

mod events;
mod observer;

// The whole vocabulary: a new kind of event needs no line here.
pub use events::*;
pub(crate) use observer::with_events;
pub use observer::{Event, EventKind, NoObserver, Observer, Observers};

use crate::Result;

/// An algorithm that learns policies for a run's tasks, an iteration at a time. The executor
/// calls `init` once (or starts from a state rebuilt elsewhere, to resume), then `next_iter`
/// until `terminate` holds, then reports the `summary`.
///
/// A learner that keeps a single number and halves its distance to a target every iteration
/// (its "fitness" is the negated distance), reporting each iteration as every learner does:
///
/// ```
/// use mfea_rl::engine::{Best, Event, FinishedEvent, GenerationEvent, Learner, Observer, execute};
///
/// struct Halving {
///     target: f64,
///     iterations: u32,
/// }
///
/// /// The state passes through each step: the iteration and the current guess.
/// struct Guess {
///     iteration: u32,
///     value: f64,
/// }
///
/// impl Halving {
///     fn report(&self, state: &Guess, observer: &mut dyn Observer) -> mfea_rl::Result<()> {
///         let best = vec![Best { fitness: -(self.target - state.value).abs(), genome_id: state.iteration as u64 }];
///         let event = GenerationEvent {
///             generation: state.iteration,
///             best,
///             evaluations: state.iteration as u64 + 1,
///             env_steps: 0,
///             population: None,
///         };
///         observer.observe(Event::Generation(&event))
///     }
/// }
///
/// impl Learner for Halving {
///     type State = Guess;
///
///     fn init(&self, observer: &mut dyn Observer) -> mfea_rl::Result<Guess> {
///         let state = Guess { iteration: 0, value: 0.0 };
///         self.report(&state, observer)?;
///         Ok(state)
///     }
///
///     fn next_iter(&self, state: Guess, observer: &mut dyn Observer) -> mfea_rl::Result<Guess> {
///         let next = Guess { iteration: state.iteration + 1, value: (state.value + self.target) / 2.0 };
///         self.report(&next, observer)?;
///         Ok(next)
///     }
///
///     fn terminate(&self, state: &Guess) -> bool {
///         state.iteration >= self.iterations
///     }
///
///     fn summary(&self, state: &Guess) -> FinishedEvent {
///         FinishedEvent {
///             generations: state.iteration,
///             evaluations: state.iteration as u64 + 1,
///             env_steps: 0,
///             best: vec![Best { fitness: -(self.target - state.value).abs(), genome_id: state.iteration as u64 }],
///             diverged: None,
///         }
///     }
/// }
///
/// let (state, finished) = execute(&Halving { target: 8.0, iterations: 3 }, None, &mut mfea_rl::engine::NoObserver)?;
/// assert_eq!(state.value, 7.0); // 4, 6, 7
/// assert_eq!(finished.best[0].fitness, -1.0);
/// # Ok::<(), mfea_rl::Error>(())
/// ```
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
///
/// An evaluation without a finite fitness (an environment gave a value that is not finite, a
/// function's objective overflowed) ends the run with the iteration that made it, marked as
/// diverged the way a learner's divergence marks it: whatever the learner, such a value is an
/// outcome of the run, never a fitness that goes on being ranked.
pub fn execute<L: Learner>(
    learner: &L,
    start: Option<L::State>,
    observer: &mut dyn Observer,
) -> Result<(L::State, FinishedEvent)> {
    let mut control = RunControl::new(observer);
    let mut state = match start {
        Some(state) => state,
        None => learner.init(&mut control)?,
    };
    while !control.stops(learner, &state) {
        state = learner.next_iter(state, &mut control)?;
    }
    let finished = control.finish(learner, &state)?;
    Ok((state, finished))
}

/// A run as the executor drives it, for whoever drives a learner's iterations (`execute`, and
/// `learn::execute_together` for runs in lockstep): the observer every event goes through, which
/// notes the first evaluation without a finite fitness, and the one place where the run stops and
/// its end is made and reported.
pub(crate) struct RunControl<'o> {
    inner: &'o mut dyn Observer,
    found: Option<Divergence>,
}

impl<'o> RunControl<'o> {
    pub fn new(observer: &'o mut dyn Observer) -> Self {
        Self { inner: observer, found: None }
    }

    /// Whether the run takes no further iteration: its budget is spent, or an evaluation had no
    /// finite fitness.
    pub fn stops<L: Learner>(&self, learner: &L, state: &L::State) -> bool {
        self.found.is_some() || learner.terminate(state)
    }

    /// The run's end: the learner's summary, diverged where an evaluation or the learner says
    /// so, reported to the observer.
    pub fn finish<L: Learner>(&mut self, learner: &L, state: &L::State) -> Result<FinishedEvent> {
        let mut finished = learner.summary(state);
        finished.diverged = match (finished.diverged.take(), self.found.take()) {
            // The environment's value names the cause; a learner's own finding of the same
            // iteration (its evaluation's NaN return) is its consequence.
            (Some(own), Some(found)) if own.iteration < found.iteration => Some(own),
            (own, found) => found.or(own),
        };
        self.inner.observe(Event::Finished(&finished))?;
        Ok(finished)
    }
}

/// Passes every event on, noting the first evaluation without a finite fitness.
impl Observer for RunControl<'_> {
    fn observe(&mut self, event: Event) -> Result<()> {
        if self.found.is_none()
            && let Event::Evaluation { generation, evaluation } = event
            && !evaluation.mean.is_finite()
        {
            let (quantity, value) = match evaluation.non_finite() {
                Some((episode, cut)) => (
                    format!(
                        "{} (genome {}, evaluation episode from seed {})",
                        cut.quantity_at(),
                        evaluation.genome_id,
                        episode.seed
                    ),
                    cut.value,
                ),
                None => (format!("evaluation return (genome {})", evaluation.genome_id), evaluation.mean),
            };
            self.found =
                Some(Divergence { iteration: generation, task: evaluation.task, update: 0, quantity, value });
        }
        self.inner.observe(event)
    }
}
