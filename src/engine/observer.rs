//! What watches a run: the [`Event`] a learner reports, one variant per kind of report, made
//! with [`EventKind`] from the one list of kinds (`with_events!`), and the [`Observer`] that
//! receives them. What must handle every kind (the recorder, the reader) is generated from the
//! same list; an observer that reacts to some kinds (the progress bar, the TensorBoard mirror,
//! the hybrid's capture of its own generation) names only those (see `docs/architecture.md`,
//! "An event").
//!
//! Pure: no I/O. Not here: how an event is encoded (see `log`).

// The list names its payloads from here.
use super::events::*;
use crate::Result;
use crate::eval::{Evaluation, ObservationStats};

/// The one list of the kinds of event, in channel order (which fixes a log's channel ids, so a
/// new kind goes last). Each entry is a kind's variant of [`Event`] with its fields, the pattern
/// that takes them apart and the payload they make for the log's codec, then what a log keeps
/// of it: its owned record, its channel and protobuf message, and the `RunLog` field that
/// collects it (`all` of them, or the `last`).
///
/// Everything that must handle every kind is generated from this list by a macro given to it:
/// the [`Event`] enum, [`EventKind`] and its `ALL` here; the log's topics, its reader's events,
/// their decoding and `RunLog`'s collection and truncation, and the recorder's dispatch.
/// Observers that react to some kinds only name those.
///
/// A *plain* kind is three edits: its entry here, its message in `log.proto` and its row in
/// `schemas/evolve-log.md`. Its fields are values, its payload is its message built from them
/// (`Plain` and `proto` are in scope where payloads are built), and its record is that message
/// as decoded, which a log in progress cuts by the field `by` names:
///
/// ```text
/// /// A checkpoint was written after `generation`.
/// Checkpoint { generation: u32, bytes: u64 } as { generation, bytes }
///     => Plain(proto::Checkpoint { generation, bytes }),
///     record proto::Checkpoint, topic "/checkpoints", message Checkpoint, all checkpoints by generation;
/// ```
///
/// A kind whose record is checked against its run (task indices, gene counts) or carries a type
/// of its own also has that type (in `events.rs`) and its codec (`log/codec`; the compiler asks
/// for it).
macro_rules! with_events {
    ($then:ident) => {
        $then! {
            /// A policy was created (an individual of the population, a learner's snapshot).
            Genome(&'a GenomeEvent<'a>) as (genome) => genome,
                record GenomeRecord, topic "/genomes", message Genome, all genomes;
            /// A policy was evaluated on a task during iteration `generation`.
            Evaluation { generation: u32, evaluation: &'a Evaluation } as { generation, evaluation }
                => (generation, evaluation),
                record (u32, Evaluation), topic "/evaluations", message Evaluation, all evaluations;
            /// The evolutionary family: two parents mated.
            Mating(&'a MatingEvent) as (mating) => mating,
                record MatingEvent, topic "/matings", message Mating, all matings;
            /// An iteration is complete.
            Generation(&'a GenerationEvent<'a>) as (generation) => generation,
                record GenerationRecord, topic "/generations", message Generation, all generations;
            /// The run reached the end of its budget (or diverged).
            Finished(&'a FinishedEvent) as (finished) => finished,
                record FinishedEvent, topic "/finished", message Finished, last finished;
            /// MFEA-II and A-MFEA: the rmp in force after `generation`, used by the next one's
            /// matings.
            Rmp { generation: u32, rmp: &'a RmpMatrices } as { generation, rmp } => (generation, rmp),
                record (u32, RmpMatrices), topic "/rmp", message Rmp, all rmp;
            /// Gradient learners: a training episode ended during iteration `iteration`.
            TrainingEpisode { iteration: u32, episode: &'a TrainingEpisode } as { iteration, episode }
                => (iteration, episode),
                record TrainingEpisode, topic "/training_episodes", message TrainingEpisode,
                all training_episodes;
            /// Gradient learners: an update during iteration `iteration` (every `log_every`-th).
            Update { iteration: u32, update: &'a UpdateEvent } as { iteration, update } => (iteration, update),
                record UpdateRecord, topic "/updates", message Update, all updates;
            /// mfea-dql: a migrated or refined genome, after its evaluation.
            Injection(&'a InjectionEvent) as (injection) => injection,
                record InjectionEvent, topic "/injections", message Injection, all injections;
            /// With observation normalisation: per task, the statistics of every observation read
            /// up to and including `generation`, which the next generation normalises with.
            Observations { generation: u32, stats: &'a [ObservationStats] } as { generation, stats }
                => (generation, stats),
                record (u32, Vec<ObservationStats>), topic "/observations", message Observations,
                all observations;
        }
    };
}
pub(crate) use with_events;

/// Makes [`Event`] and [`EventKind`] from the list.
macro_rules! define_events {
    ($(
        $(#[$doc:meta])*
        $variant:ident $fields:tt as $pattern:tt => $payload:expr,
            record $record:ty, topic $topic:literal, message $message:ident, $keep:ident $field:ident $(by $by:ident)?;
    )*) => {
        /// One report of a learner, borrowed from it for the length of the call.
        #[derive(Debug, Clone, Copy)]
        pub enum Event<'a> {
            $($(#[$doc])* $variant $fields,)*
        }

        /// The kinds of [`Event`], in a fixed order (the order of the log's channels after
        /// `/run`).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum EventKind {
            $($variant,)*
        }

        impl EventKind {
            /// Every kind, in order.
            pub const ALL: [EventKind; [$(stringify!($variant)),*].len()] = [$(EventKind::$variant),*];
        }

        impl Event<'_> {
            pub fn kind(&self) -> EventKind {
                match self {
                    $(Event::$variant { .. } => EventKind::$variant,)*
                }
            }
        }
    };
}

with_events!(define_events);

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
