//! What watches a run: the [`Event`] a learner reports, one variant per kind of report, and the
//! [`Observer`] that receives them. Every consumer (the MCAP recorder, the progress bar, the
//! hybrid's capture of its own generation, the tests) is one `observe` with a `match`, so a new
//! kind of event is a new variant here and the compiler finds the matches that must handle it;
//! not [`EventKind::ALL`] or the log's side (see `docs/architecture.md`, "An event").
//!
//! Pure: no I/O. Not here: how an event is encoded (see `log`).

use super::events::{
    FinishedEvent, GenerationEvent, GenomeEvent, InjectionEvent, MatingEvent, RmpMatrices, TrainingEpisode,
    UpdateEvent,
};
use crate::Result;
use crate::eval::{Evaluation, ObservationStats};

/// One report of a learner, borrowed from it for the length of the call.
#[derive(Debug, Clone, Copy)]
pub enum Event<'a> {
    /// A policy was created (an individual of the population, a learner's snapshot).
    Genome(&'a GenomeEvent<'a>),
    /// A policy was evaluated on a task during iteration `generation`.
    Evaluation { generation: u32, evaluation: &'a Evaluation },
    /// The evolutionary family: two parents mated.
    Mating(&'a MatingEvent),
    /// MFEA-II and A-MFEA: the rmp in force after `generation`, used by the next one's matings.
    Rmp { generation: u32, rmp: &'a RmpMatrices },
    /// With observation normalisation: per task, the statistics of every observation read up
    /// to and including `generation`, which the next generation normalises with.
    Observations { generation: u32, stats: &'a [ObservationStats] },
    /// Gradient learners: a training episode ended during iteration `iteration`.
    TrainingEpisode { iteration: u32, episode: &'a TrainingEpisode },
    /// Gradient learners: an update during iteration `iteration` (every `log_every`-th).
    Update { iteration: u32, update: &'a UpdateEvent },
    /// mfea-dql: a migrated or refined genome, after its evaluation.
    Injection(&'a InjectionEvent),
    /// An iteration is complete.
    Generation(&'a GenerationEvent<'a>),
    /// The run reached the end of its budget (or diverged).
    Finished(&'a FinishedEvent),
}

/// The kinds of [`Event`], in a fixed order (the order of the log's channels after `/run`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventKind {
    Genome,
    Evaluation,
    Mating,
    Generation,
    Finished,
    Rmp,
    TrainingEpisode,
    Update,
    Injection,
    Observations,
}

impl EventKind {
    /// Every kind, in order.
    pub const ALL: [EventKind; 10] = [
        EventKind::Genome,
        EventKind::Evaluation,
        EventKind::Mating,
        EventKind::Generation,
        EventKind::Finished,
        EventKind::Rmp,
        EventKind::TrainingEpisode,
        EventKind::Update,
        EventKind::Injection,
        EventKind::Observations,
    ];
}

impl Event<'_> {
    pub fn kind(&self) -> EventKind {
        match self {
            Event::Genome(_) => EventKind::Genome,
            Event::Evaluation { .. } => EventKind::Evaluation,
            Event::Mating(_) => EventKind::Mating,
            Event::Rmp { .. } => EventKind::Rmp,
            Event::Observations { .. } => EventKind::Observations,
            Event::TrainingEpisode { .. } => EventKind::TrainingEpisode,
            Event::Update { .. } => EventKind::Update,
            Event::Injection(_) => EventKind::Injection,
            Event::Generation(_) => EventKind::Generation,
            Event::Finished(_) => EventKind::Finished,
        }
    }
}

/// Watches a run: receives every [`Event`] in the order the learner reports them. It may fail
/// (a recorder's disk may fill up), which stops the run.
///
/// ```
/// use mfea_rl::engine::{Event, Observer};
///
/// /// Counts the iterations of a run and remembers the last best fitness of task 0.
/// #[derive(Default)]
/// struct Progress {
///     iterations: u32,
///     best: Option<f64>,
/// }
///
/// impl Observer for Progress {
///     fn observe(&mut self, event: Event<'_>) -> mfea_rl::Result<()> {
///         if let Event::Generation(g) = event {
///             self.iterations += 1;
///             self.best = g.best.first().map(|b| b.fitness);
///         }
///         Ok(())
///     }
/// }
/// # let _ = Progress::default();
/// ```
pub trait Observer {
    fn observe(&mut self, event: Event<'_>) -> Result<()>;
}

/// An observer that watches nothing.
pub struct NoObserver;

impl Observer for NoObserver {
    fn observe(&mut self, _: Event<'_>) -> Result<()> {
        Ok(())
    }
}

/// Several observers, called in order; the first failure stops the others.
pub struct Observers<'a>(pub Vec<&'a mut dyn Observer>);

impl Observer for Observers<'_> {
    fn observe(&mut self, event: Event<'_>) -> Result<()> {
        self.0.iter_mut().try_for_each(|o| o.observe(event))
    }
}
