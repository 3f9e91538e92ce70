//! Conversions between our types and the log's protobuf messages, both ways, one file per
//! family of messages: the run's header (`run`), genomes (`genome`), and the events after them
//! (`events`). Each is a `From`/`TryFrom` impl (decoders that can fail give the reason as a
//! `String`, which the reader turns into a `Corrupt` error naming the file); the genome
//! encoder alone is written by hand, for speed.
//!
//! Not here: reading or writing files (see `reader` and `recorder`).

mod events;
mod genome;
mod run;

pub use events::{GenerationRecord, OfTasks, OfWidths, SurvivorRecord, UpdateRecord};
pub use genome::GenomeRecord;
pub(super) use genome::encode_genome;
pub use run::RunHeader;
