//! The streaming reader: an MCAP log back into typed events, with clear errors on a truncated
//! or corrupt file (and how much of it was complete).

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use prost::Message as _;

use super::codec::{Decode, RunShape};
use super::provenance::{Provenance, Timing};
use super::{
    CLOCK_METADATA, ClockRecord, DESCRIPTOR_SET, PLACEMENT_METADATA, PlacementRecord, RunHeader,
    TIMING_METADATA, Topic, proto,
};
// The records of every kind of the list, which the reading made from it names.
use crate::engine::*;
use crate::eval::{Evaluation, ObservationStats};
use crate::policy::InputNormaliser;
use crate::{Error, Result};

/// A message record's header: channel id (u16), sequence (u32), log time and publish time
/// (u64 each), little-endian; the message's data follows.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// No record of ours comes near this; a larger one is corruption, not a reason to allocate.
const RECORD_LIMIT: usize = 256 << 20;

/// Makes from the list of event kinds (`engine::with_events!`) what reading handles for every
/// kind: [`LogEvent`], its decoding, and [`RunLog`]'s fields with their collection.
macro_rules! define_reading {
    ($(
        $(#[$doc:meta])*
        $variant:ident $fields:tt as $pattern:tt => $payload:expr,
            record $record:ty, topic $topic:literal, message $message:ident, $keep:ident $field:ident $(by $by:ident)?;
    )*) => {
        /// One message of a log, decoded.
        #[derive(Debug, Clone, PartialEq)]
        pub enum LogEvent {
            Run(Box<RunHeader>),
            $($(#[$doc])* $variant($record),)*
        }

        /// Decodes a message of an event's channel, checked against its run.
        fn decode_event(kind: EventKind, data: &[u8], run: &mut RunShape) -> std::result::Result<LogEvent, String> {
            Ok(match kind {
                $(EventKind::$variant => {
                    let message = proto::$message::decode(data)
                        .map_err(|e| format!("a damaged {} message: {e}", $topic))?;
                    LogEvent::$variant(<$record as Decode<proto::$message>>::from_message(message, run)?)
                })*
            })
        }

        /// A whole log in memory, grouped by kind.
        #[derive(Debug, Clone, PartialEq)]
        pub struct RunLog {
            pub path: PathBuf,
            pub header: RunHeader,
            $($(#[$doc])* pub $field: kept!($keep $record),)*
            /// The wall clock at the end of each generation (from the provenance file, or an
            /// older log's metadata; not messages).
            pub clock: Vec<ClockRecord>,
            /// Where each invocation of the run ran: shard, scheduler, job, host.
            pub placements: Vec<PlacementRecord>,
            /// How long the run took (wall clock, summed over the invocations of a resumed run),
            /// if it finished.
            pub wall_seconds: Option<f64>,
            /// The generations each invocation completed and its seconds (see
            /// [`LogReader::invocations`]).
            pub invocations: Option<String>,
            /// Why the timing above is empty, where the run's provenance file is missing, damaged
            /// or another log's (see [`LogReader::timing_missing`]).
            pub timing_missing: Option<String>,
            /// Read by [`read_log_in_progress`]: why reading stopped before a finished log's end
            /// (a run still being written, or cut off). What followed the last complete
            /// generation is left out.
            pub cut: Option<String>,
        }

        /// A log's messages after `/run` as they are read, by kind.
        #[derive(Default)]
        struct Collected {
            $($field: kept!($keep $record),)*
        }

        impl Collected {
            /// Keeps one event, or gives back the run's header.
            fn keep(&mut self, event: LogEvent, summary: Option<&RunShape>) -> Option<RunHeader> {
                match event {
                    LogEvent::Run(header) => return Some(*header),
                    $(LogEvent::$variant(mut record) => {
                        if let Some(run) = summary {
                            <$record as Decode<proto::$message>>::summarise(&mut record, run);
                        }
                        keep!($keep self.$field, record);
                    })*
                }
                None
            }

            /// Drops what belongs to generations after `last`.
            fn cut_after(&mut self, last: u32) {
                $(cut!($keep self.$field, proto::$message, last $(, by $by)?);)*
            }

            /// The log of `reader`'s file, with its timing as read (and cut) and why reading
            /// stopped early.
            fn into_log(self, reader: &LogReader, header: RunHeader, timing: Timing, cut: Option<String>) -> RunLog {
                RunLog {
                    path: reader.path().to_path_buf(),
                    header,
                    $($field: self.$field,)*
                    clock: timing.clock,
                    placements: timing.placements,
                    wall_seconds: timing.wall_seconds,
                    invocations: timing.invocations,
                    timing_missing: reader.timing_missing().map(str::to_string),
                    cut,
                }
            }
        }
    };
}

macro_rules! kept {
    (all $record:ty) => { Vec<$record> };
    (last $record:ty) => { Option<$record> };
}

macro_rules! keep {
    (all $to:expr, $record:expr) => {
        $to.push($record)
    };
    (last $to:expr, $record:expr) => {
        $to = Some($record)
    };
}

macro_rules! cut {
    (all $records:expr, $message:ty, $last:expr) => {
        $records.retain(|r| Decode::<$message>::generation(r).is_none_or(|g| g <= $last))
    };
    // A plain kind: its message's field holds the generation.
    (all $records:expr, $message:ty, $last:expr, by $by:ident) => {
        $records.retain(|r| r.$by <= $last)
    };
    (last $record:expr, $message:ty, $last:expr $(, by $by:ident)?) => {};
}

crate::engine::with_events!(define_reading);

/// A message as stored: its channel, header fields and encoded bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub topic: Topic,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
}

impl RawMessage {
    /// The generation of the logical clock (`log_time / 1e9`).
    pub fn generation(&self) -> u64 {
        self.log_time / 1_000_000_000
    }
}

/// Message types by full name, each with its fields as (number, name, type).
type MessageFields = HashMap<String, Vec<(i32, String, i32)>>;

/// Our message types' fields, decoded once from [`DESCRIPTOR_SET`].
fn our_fields() -> &'static MessageFields {
    static FIELDS: std::sync::OnceLock<MessageFields> = std::sync::OnceLock::new();
    FIELDS.get_or_init(|| message_fields(DESCRIPTOR_SET).expect("the crate's own descriptor set decodes"))
}

/// Every message of a FileDescriptorSet by full name, with its fields.
fn message_fields(data: &[u8]) -> Option<MessageFields> {
    let set = prost_types::FileDescriptorSet::decode(data).ok()?;
    let mut messages = HashMap::new();
    for file in &set.file {
        for message in &file.message_type {
            let name = format!("{}.{}", file.package(), message.name());
            let fields =
                message.field.iter().map(|f| (f.number(), f.name().to_string(), f.r#type() as i32)).collect();
            messages.insert(name, fields);
        }
    }
    Some(messages)
}

/// Whether a channel's schema describes `message` as we do: it names it, and each of its fields
/// that we also have (same number) has our name and type. Fields only one side has are fine
/// (a log of an older or newer version).
fn schema_fits(schema: &mcap::records::SchemaHeader, data: &[u8], message: &str) -> Result<(), String> {
    if schema.name != message || schema.encoding != "protobuf" {
        return Err(format!(
            "its schema is `{}` ({}), expected `{message}` (protobuf)",
            schema.name, schema.encoding
        ));
    }
    let theirs = message_fields(data).ok_or("its schema is not a protobuf FileDescriptorSet")?;
    let theirs = theirs.get(message).ok_or_else(|| format!("its schema does not define `{message}`"))?;
    for (number, name, kind) in theirs {
        if let Some((_, ours, our_kind)) = our_fields()[message].iter().find(|(n, ..)| n == number)
            && (ours != name || our_kind != kind)
        {
            return Err(format!("its schema's field {number} of `{message}` is `{name}`, expected `{ours}`"));
        }
    }
    Ok(())
}

/// Streams the events of one log file, in file order.
pub struct LogReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    topics: HashMap<u16, Topic>,
    /// Schema records seen, by id: whether each fits the message type it names.
    schemas: HashMap<u16, (mcap::records::SchemaHeader, Vec<u8>)>,
    /// What the run's messages are checked against, once its /run message is read.
    run: Option<RunShape>,
    generations_seen: Option<u32>,
    /// The timing a log written before the provenance file holds in its own metadata.
    in_log: Timing,
    /// The timing of the provenance file beside the log, once the `/run` message is read, or
    /// why there is none.
    beside: Option<std::result::Result<Timing, String>>,
    done: bool,
    /// Why reading stopped early, if it did (see [`Stop`]).
    stop: Option<Stop>,
    /// Whether a channel of a topic that is not ours was read: a file of another tool.
    foreign: bool,
}

/// A log found damaged at some point: what, and which generations before it are complete
/// (`last_complete`, the last one's number), which is what a reader can still use.
pub(crate) fn corrupt_at(path: &Path, last_complete: Option<u32>, what: impl std::fmt::Display) -> Error {
    let complete = match last_complete {
        None => "no generation is complete before that point".to_string(),
        Some(g) => format!("generations 0 to {g} before that point are complete"),
    };
    Error::Corrupt { path: path.to_path_buf(), message: format!("{what} ({complete})") }
}

/// Why a log's reading stopped before its end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stop {
    /// The file ends inside a record: a run killed while writing, or a copy cut short.
    Truncated(String),
    /// The file does not start as an MCAP file: nothing in it is a log of ours.
    NotMcap(String),
    /// A chunk whose CRC fails, a record that does not parse, a message that does not decode.
    Damaged(String),
}

impl LogReader {
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|source| Error::Io {
            what: "cannot open the log",
            path: path.clone(),
            cause: source,
        })?;
        // A chunk's records are handed on only once its CRC holds: a generation counts as
        // complete only if every message of it came from undamaged chunks.
        let options = LinearReaderOptions::default()
            .with_record_length_limit(RECORD_LIMIT)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true);
        Ok(Self {
            path,
            file,
            reader: LinearReader::new_with_options(options),
            topics: HashMap::new(),
            schemas: HashMap::new(),
            run: None,
            generations_seen: None,
            in_log: Timing::default(),
            beside: None,
            done: false,
            stop: None,
            foreign: false,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run's timing: from the log's own metadata for a log written before the provenance
    /// file (as far as read), else from its provenance file (empty if that is missing or not
    /// this log's; see [`LogReader::timing_missing`]).
    pub fn timing(&self) -> &Timing {
        match &self.beside {
            Some(Ok(beside)) if self.in_log.is_empty() => beside,
            _ => &self.in_log,
        }
    }

    /// Why a log that keeps its timing in a provenance file has none: the file is missing,
    /// damaged or another log's.
    pub fn timing_missing(&self) -> Option<&str> {
        match &self.beside {
            Some(Err(why)) if self.in_log.is_empty() => Some(why),
            _ => None,
        }
    }

    /// How long the run took (known once it finished).
    pub fn wall_seconds(&self) -> Option<f64> {
        self.timing().wall_seconds
    }

    /// Which generations each invocation of the run completed and the seconds it spent
    /// (`first-last seconds`, comma-separated; known once it finished).
    pub fn invocations(&self) -> Option<&str> {
        self.timing().invocations.as_deref()
    }

    /// The wall clock at the end of each generation.
    pub fn clock(&self) -> &[ClockRecord] {
        &self.timing().clock
    }

    /// Where each invocation of the run ran.
    pub fn placements(&self) -> &[PlacementRecord] {
        &self.timing().placements
    }

    /// The last complete generation read so far.
    pub(crate) fn last_generation(&self) -> Option<u32> {
        self.generations_seen
    }

    /// Why reading stopped before the end of the file, once it has (an error was returned).
    pub fn stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }

    /// Whether a channel of a topic that is not ours was read so far: a file of another tool.
    pub(crate) fn read_foreign(&self) -> bool {
        self.foreign
    }

    fn corrupt(&self, what: impl std::fmt::Display) -> Error {
        corrupt_at(&self.path, self.generations_seen, what)
    }

    /// The next event, or `None` at the end of the file.
    pub(crate) fn next_event(&mut self) -> Result<Option<LogEvent>> {
        match self.next_raw()? {
            None => Ok(None),
            Some(raw) => self.decode_raw(&raw).map(Some),
        }
    }

    /// Decodes a message read by [`LogReader::next_raw`].
    pub(crate) fn decode_raw(&mut self, raw: &RawMessage) -> Result<LogEvent> {
        self.decode(raw.topic, &raw.data).map_err(|message| {
            self.done = true;
            self.stop = Some(Stop::Damaged(message.clone()));
            self.corrupt(message)
        })
    }

    /// The next message of one of our channels, undecoded, or `None` at the end of the file.
    pub fn next_raw(&mut self) -> Result<Option<RawMessage>> {
        if self.done {
            return Ok(None);
        }
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.done = true;
                    return Ok(None);
                }
                Some(Err(e)) => {
                    self.done = true;
                    let message = format!("truncated or damaged MCAP data: {e}");
                    self.stop = Some(match e {
                        // What a killed writer leaves: the file ends inside a record, or inside a
                        // chunk whose header is still the writer's placeholder (lengths !0).
                        mcap::McapError::UnexpectedEof
                        | mcap::McapError::UnexpectedEoc
                        | mcap::McapError::ChunkTooLarge(_)
                        | mcap::McapError::RecordTooLarge { .. } => Stop::Truncated(message.clone()),
                        mcap::McapError::BadMagic => Stop::NotMcap(message.clone()),
                        _ => Stop::Damaged(message.clone()),
                    });
                    return Err(self.corrupt(message));
                }
                Some(Ok(event)) => event,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    let buffer = self.reader.insert(need);
                    let read = match self.file.read(buffer) {
                        Ok(n) => n,
                        Err(e) => {
                            self.done = true;
                            return Err(Error::Io {
                                what: "cannot read the log",
                                path: self.path.clone(),
                                cause: e,
                            });
                        }
                    };
                    self.reader.notify_read(read);
                    continue;
                }
                // Most records are messages: read in place, their data copied once.
                LinearReadEvent::Record { opcode: mcap::records::op::MESSAGE, data }
                    if data.len() >= MESSAGE_HEADER =>
                {
                    let channel_id = u16::from_le_bytes([data[0], data[1]]);
                    let Some(&topic) = self.topics.get(&channel_id) else { continue };
                    let raw = RawMessage {
                        topic,
                        sequence: u32::from_le_bytes(data[2..6].try_into().expect("4 bytes")),
                        log_time: u64::from_le_bytes(data[6..14].try_into().expect("8 bytes")),
                        data: data[MESSAGE_HEADER..].to_vec(),
                    };
                    if topic == Topic::Run && self.beside.is_none() {
                        self.read_beside(&raw.data);
                    }
                    return Ok(Some(raw));
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data.to_vec()),
            };
            let record = match mcap::parse_record(opcode, &data) {
                Ok(record) => record,
                Err(e) => {
                    self.done = true;
                    let message = format!("a damaged record: {e}");
                    self.stop = Some(Stop::Damaged(message.clone()));
                    return Err(self.corrupt(message));
                }
            };
            match record {
                mcap::records::Record::Channel(channel) => {
                    let Some(topic) = Topic::ALL.into_iter().find(|t| t.name() == channel.topic) else {
                        self.foreign = true;
                        continue;
                    };
                    if channel.message_encoding != "protobuf" {
                        self.done = true;
                        let message = format!("channel {} is not protobuf", channel.topic);
                        self.stop = Some(Stop::Damaged(message.clone()));
                        return Err(self.corrupt(message));
                    }
                    let message = topic.message();
                    let fits = match self.schemas.get(&channel.schema_id) {
                        None => Err(format!("it has no schema record ({})", channel.schema_id)),
                        Some((header, data)) => schema_fits(header, data, message),
                    };
                    if let Err(why) = fits {
                        self.done = true;
                        let message = format!("channel {}: {why}", channel.topic);
                        self.stop = Some(Stop::Damaged(message.clone()));
                        return Err(self.corrupt(message));
                    }
                    self.topics.insert(channel.id, topic);
                }
                mcap::records::Record::Metadata(m) if m.name == TIMING_METADATA => {
                    self.in_log.wall_seconds = m.metadata.get("wall_seconds").and_then(|s| s.parse().ok());
                    self.in_log.invocations = m.metadata.get("invocations").cloned();
                }
                mcap::records::Record::Metadata(m) if m.name == PLACEMENT_METADATA => {
                    self.in_log.placements.push(m.metadata);
                }
                mcap::records::Record::Metadata(m) if m.name == CLOCK_METADATA => {
                    let field = |name: &str| m.metadata.get(name).and_then(|v| v.parse::<f64>().ok());
                    // Timing is informative: a record we cannot read is left out, not an error.
                    if let (Some(generation), Some(seconds), Some(invocation)) =
                        (field("generation"), field("seconds"), field("invocation"))
                    {
                        self.in_log.clock.push(ClockRecord {
                            generation: generation as u32,
                            seconds,
                            invocation: invocation as u32,
                        });
                    }
                }
                mcap::records::Record::Schema { header, data } => {
                    self.schemas.insert(header.id, (header, data.into_owned()));
                }
                // Messages were read in place above (a shorter one does not parse).
                _ => {}
            }
        }
    }

    /// Reads the provenance file of the run whose `/run` message is `run` (undecoded: a reader
    /// of raw messages gets the timing too).
    fn read_beside(&mut self, run: &[u8]) {
        let Ok(run) = proto::Run::decode(run) else { return };
        let log_bytes = self.file.metadata().map_or(0, |m| m.len());
        self.beside = Some(Provenance::of_log(&self.path, &run.fingerprint, log_bytes).map(|p| p.timing()));
    }

    fn decode(&mut self, topic: Topic, data: &[u8]) -> std::result::Result<LogEvent, String> {
        match topic {
            Topic::Run => {
                if self.run.is_some() {
                    return Err("a second /run message".into());
                }
                let run = proto::Run::decode(data).map_err(|e| format!("a damaged /run message: {e}"))?;
                let header = RunHeader::from_proto(&run).map_err(|e| format!("its /run message: {e}"))?;
                self.run = Some(RunShape::of(&header)?);
                Ok(LogEvent::Run(Box::new(header)))
            }
            Topic::Event(kind) => {
                let run = self.run.as_mut().ok_or("a message before the /run message")?;
                let event = decode_event(kind, data, run)?;
                if let LogEvent::Generation(record) = &event {
                    self.generations_seen = Some(record.generation);
                }
                Ok(event)
            }
        }
    }
}

impl Iterator for LogReader {
    type Item = Result<LogEvent>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_event().transpose()
    }
}

impl RunLog {
    pub fn is_complete(&self) -> bool {
        self.finished.is_some()
    }

    /// Where and how the run's learner diverged, if it did (its `/finished` says).
    pub fn divergence(&self) -> Option<&crate::engine::Divergence> {
        self.finished.as_ref().and_then(|f| f.diverged.as_ref())
    }

    /// What a policy evaluated in `generation` on `task` read its observations through: the
    /// normaliser of the statistics up to the generation before (see `/observations`), or
    /// nothing (the run does not normalise, or `generation` is 0). An error if the log lacks the
    /// statistics it needs.
    pub fn normaliser(&self, generation: u32, task: usize) -> Result<Option<InputNormaliser>> {
        let Some(clip) = self.header.settings.mfea().and_then(|m| m.observations.clip()) else {
            return Ok(None);
        };
        if generation == 0 {
            return Ok(None);
        }
        match self.observations.iter().find(|(g, _)| *g == generation - 1) {
            Some((_, stats)) => Ok(stats.get(task).and_then(|s| s.normaliser(clip))),
            None => Err(Error::Corrupt {
                path: self.path.clone(),
                message: format!(
                    "it normalises observations but has no /observations message of generation {}, which generation {generation}'s policies read through",
                    generation - 1
                ),
            }),
        }
    }

    pub fn genome(&self, id: u64) -> Option<&GenomeRecord> {
        self.genomes
            .get(id as usize)
            .filter(|g| g.id == id)
            .or_else(|| self.genomes.iter().find(|g| g.id == id))
    }
}

/// Reads only a log's `/run` message: what run it belongs to, without reading the rest.
pub fn read_header(path: impl AsRef<Path>) -> Result<RunHeader> {
    require_log(path.as_ref())?;
    let mut reader = LogReader::open(&path)?;
    while let Some(raw) = reader.next_raw()? {
        if raw.topic == Topic::Run
            && let LogEvent::Run(header) = reader.decode_raw(&raw)?
        {
            return Ok(*header);
        }
    }
    Err(Error::Corrupt {
        path: reader.path().to_path_buf(),
        message: "it has no /run channel or message (is it an mfea-rl evolve log?)".into(),
    })
}

/// Reads a whole log. A log without its `/run` message is refused; a truncated log is an error
/// that says which generations were complete.
pub fn read_log(path: impl AsRef<Path>) -> Result<RunLog> {
    read(path.as_ref(), false, false)
}

/// Reads a whole log as [`read_log`] does, keeping only what a summary of the run needs: genomes
/// without their genes or weights, evaluations without their episodes, generations without
/// their survivors (except for mfea-dql, whose injections are checked against them). A run's
/// log then takes a few MB in memory instead of tens (analyse holds every run of a study).
pub fn read_log_summary(path: impl AsRef<Path>) -> Result<RunLog> {
    read(path.as_ref(), false, true)
}

/// Reads a log that may still be written (`evolve.mcap.partial`) or was cut off: its complete
/// generations, and in [`RunLog::cut`] what ended the reading. A log that is not ours, or
/// damaged before its first complete generation, is still an error.
pub fn read_log_in_progress(path: impl AsRef<Path>) -> Result<RunLog> {
    read(path.as_ref(), true, false)
}

/// Refuses what is not an MCAP file before reading it as a log, naming what it is instead (a
/// file cut inside the MCAP magic, or empty, is left for the reader to call truncated).
pub(super) fn require_log(path: &Path) -> Result<()> {
    match crate::fsutil::sniff(path) {
        crate::fsutil::Sniffed::Mcap | crate::fsutil::Sniffed::Empty | crate::fsutil::Sniffed::Missing => {
            Ok(())
        }
        found => Err(Error::NotALog { path: path.to_path_buf(), found: found.describe() }),
    }
}

fn read(path: &Path, in_progress: bool, summary: bool) -> Result<RunLog> {
    require_log(path)?;
    let mut reader = LogReader::open(path)?;
    let mut header = None;
    let mut log = Collected::default();
    let mut cut = None;
    loop {
        let event = match reader.next_event() {
            Ok(Some(event)) => event,
            Ok(None) => break,
            Err(error) if in_progress && reader.last_generation().is_some() => {
                cut = Some(error.to_string());
                break;
            }
            Err(error) => return Err(error),
        };
        let run = reader.run.as_ref().filter(|_| summary);
        if let Some(found) = log.keep(event, run) {
            header = Some(found);
        }
    }
    let header = header.ok_or_else(|| Error::Corrupt {
        path: reader.path().to_path_buf(),
        message: "it has no /run channel or message (is it an mfea-rl evolve log?)".into(),
    })?;
    let mut timing = reader.timing().clone();
    if in_progress && log.finished.is_none() {
        // A generation's messages are complete only once its /generations message is written.
        let last = log.generations.last().map_or(0, |g: &GenerationRecord| g.generation);
        log.cut_after(last);
        timing.clock.retain(|c| c.generation <= last);
    }
    Ok(log.into_log(&reader, header, timing, cut))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The list of kinds drives every dispatch; this checks what the compiler cannot: that each
    /// kind's channel is its own, names a message of our schema, and decodes through that
    /// message (a damaged one is reported under the kind's topic).
    #[test]
    fn every_kind_of_event_has_its_own_topic_a_message_of_the_schema_and_a_decoder() {
        let mut names = std::collections::HashSet::new();
        for kind in EventKind::ALL {
            let topic = Topic::Event(kind);
            assert_eq!(Topic::ALL[topic.index()], topic, "{kind:?}");
            assert!(names.insert(topic.name()), "{kind:?}: topic {} twice", topic.name());
            assert!(
                our_fields().contains_key(topic.message()),
                "{kind:?}: {} is not in the schema",
                topic.message()
            );
            let mut run = RunShape::default();
            // Field 1 as a varint whose bytes never end: no message of ours decodes from it.
            let error = decode_event(kind, &[0x08, 0xff], &mut run).unwrap_err();
            assert!(error.starts_with(&format!("a damaged {} message", topic.name())), "{kind:?}: {error}");
        }
        assert_eq!(names.len() + 1, Topic::ALL.len());
    }
}
