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

use crate::Result;
use crate::eval::Evaluation;
use crate::learn::{TrainingEpisode, UpdateEvent};
use crate::mfea::{FinishedEvent, GenerationEvent, GenomeEvent, InjectionEvent, MatingEvent, RmpMatrices};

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
    observer.finished(&finished)?;
    Ok((state, finished))
}

/// Watches a run. Every method may fail (a recorder's disk may fill up), which stops the run.
pub trait Observer {
    fn genome(&mut self, _event: &GenomeEvent) -> Result<()> {
        Ok(())
    }
    fn evaluation(&mut self, _generation: u32, _evaluation: &Evaluation) -> Result<()> {
        Ok(())
    }
    fn mating(&mut self, _event: &MatingEvent) -> Result<()> {
        Ok(())
    }
    /// MFEA-II and A-MFEA: the rmp in force after `generation`, used by the next one's matings.
    fn rmp(&mut self, _generation: u32, _rmp: &RmpMatrices) -> Result<()> {
        Ok(())
    }
    /// Gradient learners: a training episode ended during iteration `iteration`.
    fn training_episode(&mut self, _iteration: u32, _episode: &TrainingEpisode) -> Result<()> {
        Ok(())
    }
    /// Gradient learners: an update during iteration `iteration` (every `log_every`-th).
    fn update(&mut self, _iteration: u32, _update: &UpdateEvent) -> Result<()> {
        Ok(())
    }
    /// mfea-dql: a migrated or refined genome, after its evaluation.
    fn injection(&mut self, _event: &InjectionEvent) -> Result<()> {
        Ok(())
    }
    fn generation(&mut self, _event: &GenerationEvent) -> Result<()> {
        Ok(())
    }
    fn finished(&mut self, _event: &FinishedEvent) -> Result<()> {
        Ok(())
    }
}

/// An observer that watches nothing.
pub struct NoObserver;

impl Observer for NoObserver {}

/// Several observers, called in order.
pub struct Observers<'a>(pub Vec<&'a mut dyn Observer>);

impl Observer for Observers<'_> {
    fn genome(&mut self, event: &GenomeEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.genome(event))
    }
    fn evaluation(&mut self, generation: u32, evaluation: &Evaluation) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.evaluation(generation, evaluation))
    }
    fn mating(&mut self, event: &MatingEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.mating(event))
    }
    fn rmp(&mut self, generation: u32, rmp: &RmpMatrices) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.rmp(generation, rmp))
    }
    fn training_episode(&mut self, iteration: u32, episode: &TrainingEpisode) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.training_episode(iteration, episode))
    }
    fn update(&mut self, iteration: u32, update: &UpdateEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.update(iteration, update))
    }
    fn injection(&mut self, event: &InjectionEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.injection(event))
    }
    fn generation(&mut self, event: &GenerationEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.generation(event))
    }
    fn finished(&mut self, event: &FinishedEvent) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.finished(event))
    }
}
