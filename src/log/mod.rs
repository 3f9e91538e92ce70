//! The evolve log: an MCAP file of protobuf messages, self-describing (every file embeds the
//! schemas of `schemas/mfea_rl/v1/log.proto`), one channel per message type:
//! `/run`, `/genomes`, `/evaluations`, `/matings`, `/generations`, `/finished`, `/rmp` (the
//! learned rmp of MFEA-II and A-MFEA runs), for the gradient learners `/training_episodes`
//! and `/updates`, for mfea-dql `/updates` and `/injections` (migrated and refined genomes),
//! and with observation normalisation `/observations` (the statistics each generation reads
//! through).
//!
//! [`Recorder`] is an [`Observer`](crate::engine::Observer) of the engine and the only writer;
//! [`LogReader`] streams a file back as [`LogEvent`]s, the engine's owned records of the events
//! it emitted, and the codec between them lives in one place (`codec`). Which kinds there are
//! is the engine's one list (`engine::with_events!`), from which the topics here, the reader's
//! events and `RunLog`, and the recorder's dispatch are made. A log's bytes are a function of its
//! pipeline and seed: log times are a logical clock (`generation * 1e9 + sequence`), and the
//! wall clock and where each invocation ran go to the provenance file beside the log
//! (`provenance`). Logs written before that file existed kept them as metadata records
//! (`mfea-rl.clock` after every generation, `mfea-rl.timing` at the end, `mfea-rl.placement`
//! per invocation); the reader still takes them from there. A run's scalars can also be
//! mirrored into a TensorBoard event file (`tensorboard`), live by the recorder or from a
//! finished log, byte-identical either way.

mod codec;
mod genes;
mod header;
mod provenance;
mod reader;
mod recorder;
mod tables;
mod tensorboard;

/// The protobuf types generated from `schemas/mfea_rl/v1/log.proto`.
#[allow(clippy::all, missing_docs)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/mfea_rl.v1.rs"));
}

pub use genes::{BadCompactGenes, CompactGenes, HeldGenes, sibling_prediction};
pub use header::RunHeader;
pub use provenance::{
    COMMIT, Invocation, Kept, Provenance, ProvenanceFile, Timing, file_sha256, kept_provenance,
    recorded_seconds,
};
pub use reader::{
    LogEvent, LogReader, RawMessage, RunLog, Stop, read_header, read_log, read_log_in_progress,
    read_log_summary,
};
pub use recorder::{Recorder, RecorderOptions};
pub use tables::{LogTables, TableOptions, TableReader, read_tables};
pub use tensorboard::{EVENT_FILE, EventFile, Scalar, Scalars, check_mirrors, mirror_log, run_dir};

use crate::engine::EventKind;

/// The name of the metadata record every log holds: the run's identity, readable without
/// decoding a message.
pub(crate) const RUN_METADATA: &str = "mfea-rl.run";

/// The name of the metadata record that logs written before the provenance file held after
/// every generation: the wall clock then.
pub(crate) const CLOCK_METADATA: &str = "mfea-rl.clock";

/// The name of the metadata record that logs written before the provenance file held for each
/// invocation of a run: where it ran (shard, scheduler, job, array index, host).
pub(crate) const PLACEMENT_METADATA: &str = "mfea-rl.placement";

/// The name of the metadata record that logs written before the provenance file held at the end.
pub(crate) const TIMING_METADATA: &str = "mfea-rl.timing";

/// Where one invocation of a run ran: `invocation` (0 first) and the fields `shard`,
/// `scheduler`, `job_id`, `array_index`, `host` (empty where unknown); from a provenance file
/// also `started`, `ended`, `version` and `commit`.
pub(crate) type PlacementRecord = std::collections::BTreeMap<String, String>;

/// The wall clock at the end of a generation: seconds since the run first started, summed over
/// every invocation of a resumed run, and which invocation (0 first) completed it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClockRecord {
    pub generation: u32,
    pub seconds: f64,
    pub invocation: u32,
}

/// The FileDescriptorSet of the log's schemas, with every imported file.
pub(crate) const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/log_descriptor_set.bin"));

/// The `format` field of every log's `/run` message.
pub(crate) const FORMAT: &str = "mfea-rl/evolve/1";

/// One channel of a log: the run's header, or one kind of the engine's events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    Run,
    Event(EventKind),
}

impl Topic {
    /// Every channel, in the order a log creates them (which fixes their ids).
    pub const ALL: [Topic; 1 + EventKind::ALL.len()] = {
        let mut all = [Topic::Run; 1 + EventKind::ALL.len()];
        let mut i = 0;
        while i < EventKind::ALL.len() {
            all[i + 1] = Topic::Event(EventKind::ALL[i]);
            i += 1;
        }
        all
    };

    /// The position in [`Topic::ALL`].
    pub fn index(self) -> usize {
        match self {
            Topic::Run => 0,
            Topic::Event(kind) => 1 + kind as usize,
        }
    }
}

/// Makes [`Topic::name`] and [`Topic::message`] from the list of event kinds
/// (`engine::with_events!`).
macro_rules! define_topics {
    ($(
        $(#[$doc:meta])*
        $variant:ident $fields:tt as $pattern:tt => $payload:expr,
            record $record:ty, topic $topic:literal, message $message:ident, $keep:ident $field:ident $(by $by:ident)?;
    )*) => {
        impl Topic {
            /// The channel's topic.
            pub fn name(self) -> &'static str {
                match self {
                    Topic::Run => "/run",
                    $(Topic::Event(EventKind::$variant) => $topic,)*
                }
            }

            /// The protobuf message type of its messages.
            pub fn message(self) -> &'static str {
                match self {
                    Topic::Run => "mfea_rl.v1.Run",
                    $(Topic::Event(EventKind::$variant) => concat!("mfea_rl.v1.", stringify!($message)),)*
                }
            }
        }
    };
}

crate::engine::with_events!(define_topics);
