//! A log's messages as Arrow record batches, one table per channel: what a dataframe reads.
//!
//! The columns follow the protobuf schema itself, so every message type has its table without
//! code of its own: each field is a column of its name (a repeated field a list column, a
//! message field a struct column, an enum its value's name), after two columns of the MCAP
//! message header, `log_time` and `sequence`. A message decodes here exactly as a protobuf
//! reader decodes it from the same bytes (proto3 defaults for absent fields, the last value of
//! a scalar written twice). The one addition: a genome written with compact genes
//! (`--compact-genes`) has its `genes` column rebuilt, so the column always holds the genes.
//!
//! The file is read through [`LogReader`], so damaged, truncated and foreign files are refused
//! with the messages every command gives, and a log still being written can be read up to its
//! last complete generation ([`TableOptions::partial`]). Only `/run` and `/generations` (and,
//! with compact genes, `/genomes`) are also decoded into typed events: the other rows are the
//! messages as written, without the typed reader's checks of their values (a task index
//! within the run's tasks), as a protobuf reader would give them.
//!
//! Not here: the typed events (`reader`), or any file format but the log.

use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ArrayBuilder, BooleanBuilder, PrimitiveBuilder, StringBuilder};
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::{Array as _, ArrayRef, ListArray, RecordBatch, StructArray};
use arrow_schema::{DataType, Field, Fields, Schema, SchemaRef};
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};

use super::reader::{LogEvent, LogReader, RawMessage, corrupt_at, require_log};
use super::{DESCRIPTOR_SET, Topic};
use crate::engine::EventKind;
use crate::{Error, Result};

/// How to read a log into tables.
#[derive(Debug, Clone, Default)]
pub struct TableOptions {
    /// The channels to read (`/genomes`, `genomes`); `None` reads every one. `/run` is always
    /// read: it is [`LogTables::run`].
    pub topics: Option<Vec<String>>,
    /// Keep what a log still being written (or cut off) holds up to its last complete
    /// generation, instead of refusing it; [`LogTables::cut`] then says what ended the reading.
    pub partial: bool,
    /// Rows per batch of [`TableReader`]; 0 means 65,536.
    pub batch_rows: usize,
}

/// A whole log as tables.
#[derive(Debug, Clone)]
pub struct LogTables {
    /// The `/run` message: one row of its fields, decoded as every other message is.
    pub run: RecordBatch,
    /// Every channel read, in [`Topic::ALL`]'s order, with its rows (possibly none).
    pub tables: Vec<(Topic, RecordBatch)>,
    /// With [`TableOptions::partial`]: why the reading stopped before the log's end.
    pub cut: Option<String>,
}

/// Reads a whole log into one table per channel.
pub fn read_tables(path: impl AsRef<Path>, options: &TableOptions) -> Result<LogTables> {
    let mut reader = TableReader::open(path.as_ref(), options)?;
    reader.batch_rows = usize::MAX;
    // One batch per channel: it is handed out at the end of the file.
    let mut batches = HashMap::new();
    while let Some((topic, batch)) = reader.next_batch()? {
        batches.insert(topic, batch);
    }
    let tables = reader
        .wanted
        .iter()
        .map(|&topic| {
            let batch =
                batches.remove(&topic).unwrap_or_else(|| RecordBatch::new_empty(reader.schema(topic)));
            (topic, batch)
        })
        .collect();
    let run = reader.run.take().ok_or_else(|| no_run(path.as_ref()))?;
    Ok(LogTables { run, tables, cut: reader.cut.take() })
}

fn no_run(path: &Path) -> Error {
    Error::Corrupt {
        path: path.to_path_buf(),
        message: "it has no /run channel or message (is it an mfea-rl evolve log?)".into(),
    }
}

/// Streams a log as record batches of at most [`TableOptions::batch_rows`] rows, each of one
/// channel, in the order the channels' rows fill.
///
/// The file is read and decompressed on a thread of its own (`Feed`) while this one decodes
/// into columns: the two halves take about as long as each other.
pub struct TableReader {
    path: PathBuf,
    feed: Feed,
    wanted: Vec<Topic>,
    /// By [`Topic::index`]: the wanted channels' columns.
    channels: Vec<Option<Channel>>,
    run: Option<RecordBatch>,
    /// The last complete generation read: what an error names, and what a partial read keeps.
    last_complete: Option<u32>,
    partial: bool,
    batch_rows: usize,
    cut: Option<String>,
    pending: VecDeque<(Topic, RecordBatch)>,
    finished: bool,
}

impl TableReader {
    /// Opens a log; nothing is read until the first batch is asked for.
    pub fn open(path: &Path, options: &TableOptions) -> Result<Self> {
        let wanted = match &options.topics {
            None => Topic::ALL.into_iter().filter(|t| *t != Topic::Run).collect(),
            Some(names) => names.iter().map(|name| topic_named(name)).collect::<Result<Vec<_>>>()?,
        };
        let wanted: Vec<Topic> =
            Topic::ALL.into_iter().filter(|t| *t != Topic::Run && wanted.contains(t)).collect();
        require_log(path)?;
        let schema = descriptors();
        let mut channels: Vec<Option<Channel>> = Topic::ALL.iter().map(|_| None).collect();
        for &topic in &wanted {
            let columns = ChannelColumns::new(schema, topic.message());
            channels[topic.index()] = Some(Channel { columns, handed: 0, held: Vec::new(), complete: 0 });
        }
        Ok(Self {
            path: path.to_path_buf(),
            feed: Feed::start(LogReader::open(path)?),
            wanted,
            channels,
            run: None,
            last_complete: None,
            partial: options.partial,
            batch_rows: if options.batch_rows == 0 { 1 << 16 } else { options.batch_rows },
            cut: None,
            pending: VecDeque::new(),
            finished: false,
        })
    }

    /// The channels this reader reads, in [`Topic::ALL`]'s order.
    pub fn topics(&self) -> &[Topic] {
        &self.wanted
    }

    /// The `/run` message, once read (it is the log's first message).
    pub fn run(&mut self) -> Result<&RecordBatch> {
        while self.run.is_none() && !self.finished {
            self.read_one()?;
        }
        self.run.as_ref().ok_or_else(|| no_run(&self.path))
    }

    /// With [`TableOptions::partial`]: why the reading stopped early, once it has.
    pub fn cut(&self) -> Option<&str> {
        self.cut.as_deref()
    }

    /// The Arrow schema of a channel's batches.
    pub fn schema(&self, topic: Topic) -> SchemaRef {
        self.channels[topic.index()].as_ref().expect("a wanted channel").columns.schema()
    }

    /// The next batch, or `None` once the log is read.
    pub fn next_batch(&mut self) -> Result<Option<(Topic, RecordBatch)>> {
        loop {
            if let Some(batch) = self.pending.pop_front() {
                return Ok(Some(batch));
            }
            if self.finished {
                return Ok(None);
            }
            self.read_one()?;
        }
    }

    /// Reads one message; a channel whose rows reach the batch size makes a batch, and at the
    /// end every channel's rest does.
    fn read_one(&mut self) -> Result<()> {
        let (raw, event) = match self.feed.next() {
            None => return self.finish(None),
            Some(Fed::Stop(error)) => return self.stopped(error),
            Some(Fed::Message(raw, event)) => (raw, event),
        };
        if raw.topic == Topic::Run {
            if self.run.is_none() {
                match single_message(Topic::Run.message(), &raw.data) {
                    Ok(row) => self.run = Some(row),
                    Err(why) => return Err(self.damaged(Topic::Run, why)),
                }
            }
            return Ok(());
        }
        if let Some(Channel { columns, .. }) = &mut self.channels[raw.topic.index()] {
            let genes = match &event {
                Some(LogEvent::Genome(genome)) => Some(genome.genes.as_slice()),
                _ => None,
            };
            if let Err(why) = columns.append(raw.log_time, raw.sequence, &raw.data, genes) {
                let error = self.damaged(raw.topic, why);
                return self.stopped(error);
            }
        }
        if let Some(LogEvent::Generation(record)) = &event {
            self.last_complete = Some(record.generation);
            for &topic in &self.wanted {
                let channel = self.channels[topic.index()].as_mut().expect("a wanted channel");
                channel.complete = channel.rows();
                // Every row held back is now of a complete generation.
                let held = std::mem::take(&mut channel.held);
                channel.handed += held.iter().map(RecordBatch::num_rows).sum::<usize>();
                self.pending.extend(held.into_iter().map(|batch| (topic, batch)));
            }
        }
        let full =
            self.channels[raw.topic.index()].as_ref().is_some_and(|c| c.columns.rows() >= self.batch_rows);
        if full {
            let channel = self.channels[raw.topic.index()].as_mut().expect("a wanted channel");
            let batch = channel.columns.finish();
            if self.partial {
                // Held back until its generation is known to be complete.
                channel.held.push(batch);
            } else {
                channel.handed += batch.num_rows();
                self.pending.push_back((raw.topic, batch));
            }
        }
        Ok(())
    }

    fn damaged(&self, topic: Topic, why: String) -> Error {
        corrupt_at(&self.path, self.last_complete, format!("a damaged {} message: {why}", topic.name()))
    }

    /// Reading stopped at `error`: a partial read keeps what was complete before it, if a
    /// generation was; otherwise the error stands.
    fn stopped(&mut self, error: Error) -> Result<()> {
        if self.partial && self.last_complete.is_some() {
            return self.finish(Some(error.to_string()));
        }
        Err(error)
    }

    fn finish(&mut self, cut: Option<String>) -> Result<()> {
        self.finished = true;
        let in_progress = cut.is_some();
        self.cut = cut;
        for &topic in &self.wanted {
            let channel = self.channels[topic.index()].as_mut().expect("a wanted channel");
            let mut batches = std::mem::take(&mut channel.held);
            batches.push(channel.columns.finish());
            // A generation's messages are complete only once its /generations message is.
            let mut keep = if in_progress { channel.complete - channel.handed } else { usize::MAX };
            for batch in batches {
                let rows = batch.num_rows().min(keep);
                keep -= rows;
                if rows > 0 {
                    self.pending.push_back((topic, batch.slice(0, rows)));
                }
            }
        }
        if self.run.is_none() {
            return Err(no_run(&self.path));
        }
        Ok(())
    }
}

/// A wanted channel: its columns, the rows handed out in batches, the batches held back (a
/// partial read hands a batch out only once a later `/generations` message shows its rows
/// complete), and its row count when the last complete generation ended.
struct Channel {
    columns: ChannelColumns,
    handed: usize,
    held: Vec<RecordBatch>,
    complete: usize,
}

impl Channel {
    /// Every row so far: handed out, held back, or in the columns.
    fn rows(&self) -> usize {
        self.handed + self.held.iter().map(RecordBatch::num_rows).sum::<usize>() + self.columns.rows()
    }
}

/// What the reading thread hands on: a message (with its typed event where one was decoded),
/// or why the reading stopped.
enum Fed {
    Message(RawMessage, Option<LogEvent>),
    Stop(Error),
}

/// The log's messages, read from the file on a thread of their own, a few hundred at a time.
/// The typed decoding happens there too, where it is needed: the header; the generations (the
/// reader's errors name the last complete one); and with compact genes the genomes, whose genes
/// the reader rebuilds from the genomes and survivors it holds. Every other message is decoded
/// from the schema alone, into columns.
struct Feed {
    receiver: Option<std::sync::mpsc::Receiver<Vec<Fed>>>,
    thread: Option<std::thread::JoinHandle<()>>,
    batch: std::vec::IntoIter<Fed>,
}

impl Feed {
    fn start(mut reader: LogReader) -> Self {
        let (sender, receiver) = std::sync::mpsc::sync_channel(8);
        let thread = std::thread::spawn(move || {
            let mut compact = false;
            let mut batch = Vec::with_capacity(FEED_BATCH);
            loop {
                let fed = match reader.next_raw() {
                    Ok(None) => break,
                    Err(error) => Fed::Stop(error),
                    Ok(Some(raw)) => {
                        let typed = match raw.topic {
                            Topic::Run | Topic::Event(EventKind::Generation) => true,
                            Topic::Event(EventKind::Genome) => compact,
                            Topic::Event(_) => false,
                        };
                        match typed.then(|| reader.decode_raw(&raw)).transpose() {
                            Err(error) => Fed::Stop(error),
                            Ok(event) => {
                                if let Some(LogEvent::Run(header)) = &event {
                                    compact = header.compact_genes;
                                }
                                Fed::Message(raw, event)
                            }
                        }
                    }
                };
                let stop = matches!(fed, Fed::Stop(_));
                batch.push(fed);
                if (stop || batch.len() == FEED_BATCH)
                    && sender.send(std::mem::replace(&mut batch, Vec::with_capacity(FEED_BATCH))).is_err()
                {
                    return; // The reader was dropped.
                }
                if stop {
                    return;
                }
            }
            let _ = sender.send(batch);
        });
        Self { receiver: Some(receiver), thread: Some(thread), batch: Vec::new().into_iter() }
    }

    fn next(&mut self) -> Option<Fed> {
        loop {
            if let Some(fed) = self.batch.next() {
                return Some(fed);
            }
            self.batch = self.receiver.as_ref()?.recv().ok()?.into_iter();
        }
    }
}

/// Messages the reading thread sends at once.
const FEED_BATCH: usize = 256;

impl Drop for Feed {
    fn drop(&mut self) {
        // Closing the channel stops the thread at its next send.
        self.receiver = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A channel by its topic, with or without the leading `/`.
fn topic_named(name: &str) -> Result<Topic> {
    let wanted = if name.starts_with('/') { name.to_string() } else { format!("/{name}") };
    let names = || Topic::ALL.iter().map(|t| t.name());
    Topic::ALL.into_iter().find(|t| t.name() == wanted).ok_or_else(|| Error::UnknownChannel {
        name: name.to_string(),
        near: crate::names::did_you_mean(&wanted, names()),
        known: names().collect::<Vec<_>>().join(", "),
    })
}

/// Our schema's messages and enums by full name (`mfea_rl.v1.Genome`).
struct Descriptors {
    messages: HashMap<String, prost_types::DescriptorProto>,
    enums: HashMap<String, Arc<HashMap<i32, String>>>,
}

fn descriptors() -> &'static Descriptors {
    static SET: std::sync::OnceLock<Descriptors> = std::sync::OnceLock::new();
    SET.get_or_init(|| {
        let set = prost_types::FileDescriptorSet::decode(DESCRIPTOR_SET)
            .expect("the crate's own descriptor set decodes");
        let mut messages = HashMap::new();
        let mut enums = HashMap::new();
        for file in &set.file {
            let package = file.package();
            for e in &file.enum_type {
                enums.insert(format!("{package}.{}", e.name()), enum_names(e));
            }
            let mut stack: Vec<(String, &prost_types::DescriptorProto)> =
                file.message_type.iter().map(|m| (format!("{package}.{}", m.name()), m)).collect();
            while let Some((name, message)) = stack.pop() {
                for e in &message.enum_type {
                    enums.insert(format!("{name}.{}", e.name()), enum_names(e));
                }
                stack.extend(message.nested_type.iter().map(|m| (format!("{name}.{}", m.name()), m)));
                messages.insert(name, message.clone());
            }
        }
        Descriptors { messages, enums }
    })
}

fn enum_names(e: &prost_types::EnumDescriptorProto) -> Arc<HashMap<i32, String>> {
    Arc::new(e.value.iter().map(|v| (v.number(), v.name().to_string())).collect())
}

/// A field's type name (`.mfea_rl.v1.Child`) without its leading dot.
fn type_name(field: &prost_types::FieldDescriptorProto) -> &str {
    field.type_name().trim_start_matches('.')
}

/// One message as a one-row batch of its fields (the `/run` message, which is no table).
fn single_message(message: &str, data: &[u8]) -> std::result::Result<RecordBatch, String> {
    let mut columns = MessageColumns::new(descriptors(), message);
    columns.append(data, None)?;
    let schema = Arc::new(Schema::new(columns.fields()));
    Ok(RecordBatch::try_new(schema, columns.finish_columns()).expect("columns built to their schema"))
}

/// A channel's columns: the MCAP header's, then its message type's.
struct ChannelColumns {
    log_time: PrimitiveBuilder<UInt64Type>,
    sequence: PrimitiveBuilder<UInt32Type>,
    message: MessageColumns,
}

impl ChannelColumns {
    fn new(schema: &Descriptors, message: &str) -> Self {
        Self {
            log_time: PrimitiveBuilder::new(),
            sequence: PrimitiveBuilder::new(),
            message: MessageColumns::new(schema, message),
        }
    }

    fn rows(&self) -> usize {
        self.message.rows
    }

    fn append(
        &mut self,
        log_time: u64,
        sequence: u32,
        data: &[u8],
        genes: Option<&[f64]>,
    ) -> std::result::Result<(), String> {
        self.message.append(data, genes)?;
        self.log_time.append_value(log_time);
        self.sequence.append_value(sequence);
        Ok(())
    }

    fn schema(&self) -> SchemaRef {
        let mut fields = vec![
            Field::new("log_time", DataType::UInt64, false),
            Field::new("sequence", DataType::UInt32, false),
        ];
        fields.extend(self.message.fields().iter().map(|f| f.as_ref().clone()));
        Arc::new(Schema::new(fields))
    }

    /// The rows so far as a batch (the builders start again empty).
    fn finish(&mut self) -> RecordBatch {
        let mut columns: Vec<ArrayRef> =
            vec![Arc::new(self.log_time.finish()), Arc::new(self.sequence.finish())];
        columns.extend(self.message.finish_columns());
        RecordBatch::try_new(self.schema(), columns).expect("columns built to their schema")
    }
}

/// The columns of one message type, filled row by row.
struct MessageColumns {
    fields: Vec<FieldColumn>,
    /// Field number -> position in `fields` (numbers are small).
    by_number: Vec<Option<usize>>,
    rows: usize,
    /// Per field, whether the current row has set it.
    set: Vec<bool>,
}

struct FieldColumn {
    name: String,
    repeated: bool,
    kind: Kind,
    values: Values,
    /// A repeated field's list offsets (one per row, after the first 0).
    offsets: Vec<i32>,
}

#[derive(Clone)]
enum Kind {
    Double,
    Float,
    Int32,
    SInt32,
    SFixed32,
    Int64,
    SInt64,
    SFixed64,
    UInt32,
    Fixed32,
    UInt64,
    Fixed64,
    Bool,
    Text,
    Bytes,
    Enum(Arc<HashMap<i32, String>>),
    Message,
}

enum Values {
    F64(PrimitiveBuilder<Float64Type>),
    F32(PrimitiveBuilder<Float32Type>),
    I32(PrimitiveBuilder<Int32Type>),
    I64(PrimitiveBuilder<Int64Type>),
    U32(PrimitiveBuilder<UInt32Type>),
    U64(PrimitiveBuilder<UInt64Type>),
    Bool(BooleanBuilder),
    Text(StringBuilder),
    Bytes(arrow_array::builder::BinaryBuilder),
    /// A nested message's columns, and per row whether it was present.
    Message(Box<MessageColumns>, BooleanBuilder),
}

impl MessageColumns {
    fn new(schema: &Descriptors, message: &str) -> Self {
        let descriptor = &schema.messages[message];
        let mut fields = Vec::new();
        let mut by_number = Vec::new();
        for field in &descriptor.field {
            let kind = match field.r#type() {
                Type::Double => Kind::Double,
                Type::Float => Kind::Float,
                Type::Int32 => Kind::Int32,
                Type::Sint32 => Kind::SInt32,
                Type::Sfixed32 => Kind::SFixed32,
                Type::Int64 => Kind::Int64,
                Type::Sint64 => Kind::SInt64,
                Type::Sfixed64 => Kind::SFixed64,
                Type::Uint32 => Kind::UInt32,
                Type::Fixed32 => Kind::Fixed32,
                Type::Uint64 => Kind::UInt64,
                Type::Fixed64 => Kind::Fixed64,
                Type::Bool => Kind::Bool,
                Type::String => Kind::Text,
                Type::Bytes => Kind::Bytes,
                Type::Enum => Kind::Enum(schema.enums[type_name(field)].clone()),
                Type::Message => Kind::Message,
                // Proto2 groups: our schema is proto3, which has none.
                Type::Group => continue,
            };
            let values = match &kind {
                Kind::Double => Values::F64(PrimitiveBuilder::new()),
                Kind::Float => Values::F32(PrimitiveBuilder::new()),
                Kind::Int32 | Kind::SInt32 | Kind::SFixed32 => Values::I32(PrimitiveBuilder::new()),
                Kind::Int64 | Kind::SInt64 | Kind::SFixed64 => Values::I64(PrimitiveBuilder::new()),
                Kind::UInt32 | Kind::Fixed32 => Values::U32(PrimitiveBuilder::new()),
                Kind::UInt64 | Kind::Fixed64 => Values::U64(PrimitiveBuilder::new()),
                Kind::Bool => Values::Bool(BooleanBuilder::new()),
                Kind::Text | Kind::Enum(_) => Values::Text(StringBuilder::new()),
                Kind::Bytes => Values::Bytes(arrow_array::builder::BinaryBuilder::new()),
                Kind::Message => Values::Message(
                    Box::new(MessageColumns::new(schema, type_name(field))),
                    BooleanBuilder::new(),
                ),
            };
            let number = field.number() as usize;
            if by_number.len() <= number {
                by_number.resize(number + 1, None);
            }
            by_number[number] = Some(fields.len());
            fields.push(FieldColumn {
                name: field.name().to_string(),
                repeated: field.label() == Label::Repeated,
                kind,
                values,
                offsets: Vec::new(),
            });
        }
        let set = vec![false; fields.len()];
        Self { fields, by_number, rows: 0, set }
    }

    /// Appends one message as a row. `genes`: a genome's genes as the typed reader rebuilt them,
    /// which replace the (empty) `genes` field of a compact genome.
    fn append(&mut self, data: &[u8], genes: Option<&[f64]>) -> std::result::Result<(), String> {
        self.set.iter_mut().for_each(|s| *s = false);
        let mut wire = Wire { data, at: 0 };
        while !wire.done() {
            let key = wire.varint()?;
            let (number, wire_type) = ((key >> 3) as u32, (key & 7) as u8);
            let Some(&Some(index)) = self.by_number.get(number as usize) else {
                wire.skip(wire_type)?;
                continue;
            };
            let field = &mut self.fields[index];
            if field.name == "genes" && genes.is_some() {
                wire.skip(wire_type)?;
                continue;
            }
            let already = std::mem::replace(&mut self.set[index], true);
            field.read(&mut wire, wire_type, already)?;
        }
        if let Some(genes) = genes
            && let Some(field) = self.fields.iter_mut().find(|f| f.name == "genes")
            && let Values::F64(values) = &mut field.values
        {
            values.append_slice(genes);
        }
        for (field, &set) in self.fields.iter_mut().zip(&self.set) {
            field.end_row(set)?;
        }
        self.rows += 1;
        Ok(())
    }

    /// A row for an absent message field: every column its default, under a null parent.
    fn append_absent(&mut self) {
        for field in &mut self.fields {
            field.end_row(false).expect("an absent field has nothing to check");
        }
        self.rows += 1;
    }

    /// Its columns' fields; only a singular message field is nullable (absent: null).
    fn fields(&self) -> Fields {
        self.fields
            .iter()
            .map(|f| Field::new(&f.name, f.data_type(), matches!(f.kind, Kind::Message) && !f.repeated))
            .collect()
    }

    /// The rows so far as arrays (the builders start again empty).
    fn finish_columns(&mut self) -> Vec<ArrayRef> {
        self.rows = 0;
        self.fields.iter_mut().map(FieldColumn::finish).collect()
    }
}

impl FieldColumn {
    fn item_type(&self) -> DataType {
        match &self.values {
            Values::F64(_) => DataType::Float64,
            Values::F32(_) => DataType::Float32,
            Values::I32(_) => DataType::Int32,
            Values::I64(_) => DataType::Int64,
            Values::U32(_) => DataType::UInt32,
            Values::U64(_) => DataType::UInt64,
            Values::Bool(_) => DataType::Boolean,
            Values::Text(_) => DataType::Utf8,
            Values::Bytes(_) => DataType::Binary,
            Values::Message(columns, _) => DataType::Struct(columns.fields()),
        }
    }

    fn data_type(&self) -> DataType {
        let item = self.item_type();
        if self.repeated { DataType::List(Arc::new(Field::new("item", item, false))) } else { item }
    }

    /// Reads one occurrence of the field (a packed run of values for a packed repeated one).
    fn read(&mut self, wire: &mut Wire, wire_type: u8, already: bool) -> std::result::Result<(), String> {
        let packed =
            self.repeated && wire_type == 2 && !matches!(self.kind, Kind::Text | Kind::Bytes | Kind::Message);
        if packed {
            let bytes = wire.length_delimited()?;
            // The genes and weights are most of a log: fixed-width runs are copied whole.
            let fixed = |width: usize| {
                if bytes.len() % width == 0 {
                    Ok(bytes.chunks_exact(width))
                } else {
                    Err(format!(
                        "field `{}` has a packed run of {} bytes, not a multiple of {width}",
                        self.name,
                        bytes.len()
                    ))
                }
            };
            match (&self.kind, &mut self.values) {
                (Kind::Double, Values::F64(b)) => {
                    for value in fixed(8)? {
                        b.append_value(f64::from_le_bytes(value.try_into().expect("8 bytes")));
                    }
                }
                (Kind::Float, Values::F32(b)) => {
                    for value in fixed(4)? {
                        b.append_value(f32::from_le_bytes(value.try_into().expect("4 bytes")));
                    }
                }
                _ => {
                    let mut inner = Wire { data: bytes, at: 0 };
                    while !inner.done() {
                        self.read_scalar(&mut inner, self.scalar_wire_type())?;
                    }
                }
            }
            return Ok(());
        }
        if !self.repeated && already {
            if let Kind::Message = self.kind {
                return Err(format!("field `{}` appears twice (merged messages are not read)", self.name));
            }
            self.pop_scalar();
        }
        self.read_scalar(wire, wire_type)
    }

    fn scalar_wire_type(&self) -> u8 {
        match self.kind {
            Kind::Double | Kind::Fixed64 | Kind::SFixed64 => 1,
            Kind::Float | Kind::Fixed32 | Kind::SFixed32 => 5,
            _ => 0,
        }
    }

    fn read_scalar(&mut self, wire: &mut Wire, wire_type: u8) -> std::result::Result<(), String> {
        let expected = match self.kind {
            Kind::Text | Kind::Bytes | Kind::Message => 2,
            _ => self.scalar_wire_type(),
        };
        if wire_type != expected {
            return Err(format!(
                "field `{}` has wire type {wire_type}, its schema says {expected}",
                self.name
            ));
        }
        let name = &self.name;
        match (&self.kind, &mut self.values) {
            (Kind::Double, Values::F64(b)) => b.append_value(f64::from_bits(wire.fixed64()?)),
            (Kind::Float, Values::F32(b)) => b.append_value(f32::from_bits(wire.fixed32()?)),
            (Kind::Int32, Values::I32(b)) => b.append_value(wire.varint()? as i32),
            (Kind::SInt32, Values::I32(b)) => b.append_value(zigzag(wire.varint()?) as i32),
            (Kind::SFixed32, Values::I32(b)) => b.append_value(wire.fixed32()? as i32),
            (Kind::Int64, Values::I64(b)) => b.append_value(wire.varint()? as i64),
            (Kind::SInt64, Values::I64(b)) => b.append_value(zigzag(wire.varint()?)),
            (Kind::SFixed64, Values::I64(b)) => b.append_value(wire.fixed64()? as i64),
            (Kind::UInt32, Values::U32(b)) => b.append_value(wire.varint()? as u32),
            (Kind::Fixed32, Values::U32(b)) => b.append_value(wire.fixed32()?),
            (Kind::UInt64, Values::U64(b)) => b.append_value(wire.varint()?),
            (Kind::Fixed64, Values::U64(b)) => b.append_value(wire.fixed64()?),
            (Kind::Bool, Values::Bool(b)) => b.append_value(wire.varint()? != 0),
            (Kind::Enum(names), Values::Text(b)) => {
                let number = wire.varint()? as i32;
                match names.get(&number) {
                    Some(known) => b.append_value(known),
                    None => b.append_value(number.to_string()),
                }
            }
            (Kind::Text, Values::Text(b)) => {
                let bytes = wire.length_delimited()?;
                let text = std::str::from_utf8(bytes).map_err(|_| format!("field `{name}` is not UTF-8"))?;
                b.append_value(text);
            }
            (Kind::Bytes, Values::Bytes(b)) => b.append_value(wire.length_delimited()?),
            (Kind::Message, Values::Message(columns, present)) => {
                let bytes = wire.length_delimited()?;
                columns.append(bytes, None).map_err(|why| format!("in field `{name}`: {why}"))?;
                present.append_value(true);
            }
            _ => unreachable!("values are built for their kind"),
        }
        Ok(())
    }

    /// Drops the current row's value of a singular scalar set twice (the last one counts).
    fn pop_scalar(&mut self) {
        // Rebuilding a builder is rare (our writer never repeats a field): finish, then refill.
        macro_rules! pop {
            ($b:expr) => {{
                let array = $b.finish();
                let keep = array.len() - 1;
                for i in 0..keep {
                    $b.append_value(array.value(i));
                }
            }};
        }
        match &mut self.values {
            Values::F64(b) => pop!(b),
            Values::F32(b) => pop!(b),
            Values::I32(b) => pop!(b),
            Values::I64(b) => pop!(b),
            Values::U32(b) => pop!(b),
            Values::U64(b) => pop!(b),
            Values::Bool(b) => pop!(b),
            Values::Text(b) => pop!(b),
            Values::Bytes(b) => pop!(b),
            Values::Message(..) => {}
        }
    }

    /// Ends a row: a repeated field's list closes, an unset singular field takes its default.
    fn end_row(&mut self, set: bool) -> std::result::Result<(), String> {
        if self.repeated {
            if self.offsets.is_empty() {
                self.offsets.push(0);
            }
            let length = self.value_count();
            self.offsets.push(
                i32::try_from(length).map_err(|_| format!("field `{}` has too many values", self.name))?,
            );
            return Ok(());
        }
        if set {
            return Ok(());
        }
        match &mut self.values {
            Values::F64(b) => b.append_value(0.0),
            Values::F32(b) => b.append_value(0.0),
            Values::I32(b) => b.append_value(0),
            Values::I64(b) => b.append_value(0),
            Values::U32(b) => b.append_value(0),
            Values::U64(b) => b.append_value(0),
            Values::Bool(b) => b.append_value(false),
            Values::Text(b) => match &self.kind {
                Kind::Enum(names) => b.append_value(names.get(&0).map_or("0", String::as_str)),
                _ => b.append_value(""),
            },
            Values::Bytes(b) => b.append_value(b""),
            Values::Message(columns, present) => {
                columns.append_absent();
                present.append_value(false);
            }
        }
        Ok(())
    }

    fn value_count(&self) -> usize {
        match &self.values {
            Values::F64(b) => b.len(),
            Values::F32(b) => b.len(),
            Values::I32(b) => b.len(),
            Values::I64(b) => b.len(),
            Values::U32(b) => b.len(),
            Values::U64(b) => b.len(),
            Values::Bool(b) => b.len(),
            Values::Text(b) => b.len(),
            Values::Bytes(b) => b.len(),
            Values::Message(columns, _) => columns.rows,
        }
    }

    fn finish(&mut self) -> ArrayRef {
        let item: ArrayRef = match &mut self.values {
            Values::F64(b) => Arc::new(b.finish()),
            Values::F32(b) => Arc::new(b.finish()),
            Values::I32(b) => Arc::new(b.finish()),
            Values::I64(b) => Arc::new(b.finish()),
            Values::U32(b) => Arc::new(b.finish()),
            Values::U64(b) => Arc::new(b.finish()),
            Values::Bool(b) => Arc::new(b.finish()),
            Values::Text(b) => Arc::new(b.finish()),
            Values::Bytes(b) => Arc::new(b.finish()),
            Values::Message(columns, present) => {
                let fields = columns.fields();
                let children = columns.finish_columns();
                let present = present.finish();
                let nulls = if self.repeated {
                    None
                } else {
                    Some(arrow_buffer::NullBuffer::from(present.values().clone()))
                };
                Arc::new(StructArray::new(fields, children, nulls))
            }
        };
        if !self.repeated {
            return item;
        }
        let mut offsets = std::mem::take(&mut self.offsets);
        if offsets.is_empty() {
            offsets.push(0);
        }
        let field = Arc::new(Field::new("item", item.data_type().clone(), false));
        let offsets = arrow_buffer::OffsetBuffer::new(arrow_buffer::ScalarBuffer::from(offsets));
        Arc::new(ListArray::new(field, offsets, item, None))
    }
}

fn zigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// The protobuf wire format, read from a byte slice.
struct Wire<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Wire<'a> {
    fn done(&self) -> bool {
        self.at >= self.data.len()
    }

    fn varint(&mut self) -> std::result::Result<u64, String> {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *self.data.get(self.at).ok_or("a varint runs past the message's end")?;
            self.at += 1;
            value |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err("a varint longer than 10 bytes".into())
    }

    fn bytes(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&end| end <= self.data.len())
            .ok_or("a field runs past the message's end")?;
        let bytes = &self.data[self.at..end];
        self.at = end;
        Ok(bytes)
    }

    fn fixed64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.bytes(8)?.try_into().expect("8 bytes")))
    }

    fn fixed32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.bytes(4)?.try_into().expect("4 bytes")))
    }

    fn length_delimited(&mut self) -> std::result::Result<&'a [u8], String> {
        let n = self.varint()?;
        self.bytes(usize::try_from(n).map_err(|_| "a length beyond memory")?)
    }

    fn skip(&mut self, wire_type: u8) -> std::result::Result<(), String> {
        match wire_type {
            0 => self.varint().map(drop),
            1 => self.bytes(8).map(drop),
            2 => self.length_delimited().map(drop),
            5 => self.bytes(4).map(drop),
            other => Err(format!("wire type {other} is not one proto3 writes")),
        }
    }
}
