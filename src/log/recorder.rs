//! The recorder: an observer of the engine that writes every event to an MCAP file. The file
//! holds only what the run's settings determine (the messages, the run's metadata, the pipeline
//! file), so the same pipeline and seed give the same bytes; the wall clock and where the run
//! ran go to its provenance file instead (see `provenance`), which the recorder keeps in step.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Instant;

use mcap::records::MessageHeader;

use super::codec::Encode;
use super::genes::HeldGenes;
use super::provenance::{ProvenanceFile, recorded_seconds};
use super::tensorboard::EventFile;
use super::{ClockRecord, DESCRIPTOR_SET, RawMessage, RunHeader, Topic};
use crate::engine::{Event, EventKind, Observer};
use crate::{Error, Result};

/// How logs are written.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// zstd level for chunks (1 fast .. 19 small).
    pub compression_level: u32,
    /// A chunk is closed when it reaches this many uncompressed bytes, and always at the end of
    /// every generation, so a killed run leaves every completed generation readable.
    pub chunk_size: u64,
    /// Write each genome's genes as a change to genes written before where that is smaller (a
    /// parent's, or the SBX prediction from its sibling; see `genes`). Off by default: a
    /// reader of the default encoding finds every genome's genes in its own message.
    pub compact_genes: bool,
    /// Also mirror the run's scalars live into a TensorBoard event file in this folder (see
    /// `tensorboard`); an event file already there is replaced.
    pub tensorboard: Option<PathBuf>,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self { compression_level: 1, chunk_size: 4 << 20, compact_genes: false, tensorboard: None }
    }
}

/// Work for the writer thread, in log order.
enum Job {
    /// Messages in order, sent together: one hand-over to the writer thread per batch rather
    /// than per message (a learner reports tens of thousands of updates a run).
    Messages(Vec<(MessageHeader, Vec<u8>)>),
    /// Close the current chunk (end of a generation).
    Flush,
    /// Close the current chunk, push it to the file and answer.
    Checkpoint(SyncSender<()>),
    /// Write the summary; the last job.
    Finish,
}

/// How many batches may wait for the writer thread.
const QUEUE: usize = 64;
/// Messages per batch: a batch also goes at every flush, checkpoint, finish and drop.
const BATCH: usize = 256;

/// Writes one run's log. The engine's thread encodes each event and queues it; a writer thread
/// compresses and writes, so recording overlaps the engine's single-threaded phases. Content
/// and order are exactly the engine's. Call [`Recorder::finish`] at the end; a recorder dropped
/// without it still closes a readable file (without `/finished`) but cannot report errors.
pub struct Recorder {
    path: PathBuf,
    /// Channel ids, indexed by [`Topic::index`].
    channels: [u16; Topic::ALL.len()],
    queue: Option<SyncSender<Job>>,
    /// Encoded messages not yet handed to the writer thread, in order.
    pending: Vec<(MessageHeader, Vec<u8>)>,
    writer: Option<JoinHandle<Result<()>>>,
    /// Logical clock: the current generation and the message's number within it.
    generation: u32,
    sequence: u32,
    started: Instant,
    /// Wall time of the earlier invocations of a resumed run, in seconds.
    prior_seconds: f64,
    /// Which invocation of the run this is (0 for a fresh run).
    invocation: u32,
    /// The wall clock at the end of the latest generation.
    last_clock: Option<ClockRecord>,
    /// Where the clock goes, and where the run ran (see `provenance`).
    provenance: Option<ProvenanceFile>,
    /// With compact genes: the genes a reader holds at this point of the log.
    held: Option<HeldGenes>,
    tensorboard: Option<EventFile>,
}

impl Recorder {
    /// Creates `path` and writes the run's header, metadata and the pipeline file.
    pub fn create(
        path: impl AsRef<Path>,
        header: &RunHeader,
        pipeline_source: &str,
        options: &RecorderOptions,
    ) -> Result<Self> {
        let path = path.as_ref();
        let file = crate::fsutil::create_new(path)?;
        Self::new(BufWriter::new(file), path, header, pipeline_source, options)
    }

    /// Records into `out` (`path` names it in errors).
    pub fn new<W: Write + Seek + Send + 'static>(
        out: W,
        path: &Path,
        header: &RunHeader,
        pipeline_source: &str,
        options: &RecorderOptions,
    ) -> Result<Self> {
        let fail =
            |e: mcap::McapError| Error::LogWrite { path: path.into(), message: crate::error::chain(&e) };
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            // zstd would otherwise start one thread per CPU beside rayon's workers.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size))
            .profile("")
            .create(out)
            .map_err(fail)?;
        let mut ids = Vec::new();
        for topic in Topic::ALL {
            let schema = writer.add_schema(topic.message(), "protobuf", DESCRIPTOR_SET).map_err(fail)?;
            ids.push(writer.add_channel(schema, topic.name(), "protobuf", &BTreeMap::new()).map_err(fail)?);
        }
        let channels: [u16; Topic::ALL.len()] = ids.try_into().expect("one channel per topic");
        // The header says how this log encodes genes, so that a resumed run keeps it.
        let run = RunHeader { compact_genes: options.compact_genes, ..header.clone() }.to_proto()?;
        let metadata: BTreeMap<String, String> = [
            ("pipeline", run.pipeline.clone()),
            ("experiment", run.experiment.clone()),
            ("run_index", run.run_index.to_string()),
            ("root_seed", run.root_seed.to_string()),
            ("run_seed", run.run_seed.to_string()),
            ("tasks", header.task_names().join(" ")),
            ("dimension", run.layout.as_ref().map_or(0, |l| l.dimension).to_string()),
            ("crate_version", run.crate_version.clone()),
            ("fingerprint", run.fingerprint.clone()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        writer
            .write_metadata(&mcap::records::Metadata { name: super::RUN_METADATA.into(), metadata })
            .map_err(fail)?;
        writer
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: "pipeline.toml".into(),
                media_type: "application/toml".into(),
                data: std::borrow::Cow::Borrowed(pipeline_source.as_bytes()),
            })
            .map_err(fail)?;
        let (queue, jobs) = sync_channel(QUEUE);
        let thread_path = path.to_path_buf();
        let handle = std::thread::Builder::new()
            .name("mfea-rl-recorder".into())
            .spawn(move || write_jobs(writer, jobs, &thread_path))
            .map_err(|source| Error::Io {
                what: "cannot start the recorder thread for",
                path: path.into(),
                cause: source,
            })?;
        let mut recorder = Self {
            path: path.into(),
            channels,
            queue: Some(queue),
            pending: Vec::with_capacity(BATCH),
            writer: Some(handle),
            generation: 0,
            sequence: 0,
            started: Instant::now(),
            prior_seconds: 0.0,
            invocation: 0,
            last_clock: None,
            provenance: None,
            held: options.compact_genes.then(HeldGenes::default),
            tensorboard: match &options.tensorboard {
                Some(dir) => Some(EventFile::create(dir, header, crate::fsutil::Overwrite::Replace)?),
                None => None,
            },
        };
        recorder.write(recorder.channels[Topic::Run.index()], &run)?;
        Ok(recorder)
    }

    /// Hands `job` to the writer thread, after the messages still pending.
    fn send(&mut self, job: Job) -> Result<()> {
        self.send_pending()?;
        self.hand_over(job)
    }

    fn send_pending(&mut self) -> Result<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
        self.hand_over(Job::Messages(batch))
    }

    fn hand_over(&mut self, job: Job) -> Result<()> {
        let queue = self.queue.as_ref().expect("the queue is open until finish");
        if queue.send(job).is_err() {
            // The writer stopped: it has an error to tell.
            return Err(self.join().err().unwrap_or_else(|| Error::LogWrite {
                path: self.path.clone(),
                message: "the recorder thread stopped".into(),
            }));
        }
        Ok(())
    }

    fn join(&mut self) -> Result<()> {
        self.queue = None;
        match self.writer.take().map(JoinHandle::join) {
            None | Some(Ok(Ok(()))) => Ok(()),
            Some(Ok(Err(e))) => Err(e),
            Some(Err(_)) => Err(Error::LogWrite {
                path: self.path.clone(),
                message: "the recorder thread panicked".into(),
            }),
        }
    }

    fn write(&mut self, channel: u16, message: &impl prost::Message) -> Result<()> {
        self.write_bytes(channel, message.encode_to_vec())
    }

    fn write_bytes(&mut self, channel: u16, data: Vec<u8>) -> Result<()> {
        let log_time = self.generation as u64 * 1_000_000_000 + self.sequence as u64;
        let header =
            MessageHeader { channel_id: channel, sequence: self.sequence, log_time, publish_time: log_time };
        self.sequence += 1;
        self.queue_message(header, data)
    }

    fn queue_message(&mut self, header: MessageHeader, data: Vec<u8>) -> Result<()> {
        self.pending.push((header, data));
        if self.pending.len() >= BATCH { self.send_pending() } else { Ok(()) }
    }

    /// Copies a message of an earlier log of the same run as it was (resume), and moves the
    /// logical clock to it, so the engine's next events continue the sequence.
    /// A generation's chunk is closed after its `/generations` message, as the run that wrote it
    /// closed it, so that the copy is byte for byte the same file.
    pub(crate) fn copy_raw(&mut self, raw: &RawMessage) -> Result<()> {
        let channel = self.channels[raw.topic.index()];
        self.generation = raw.generation() as u32;
        self.sequence = raw.sequence + 1;
        let header = MessageHeader {
            channel_id: channel,
            sequence: raw.sequence,
            log_time: raw.log_time,
            publish_time: raw.log_time,
        };
        self.queue_message(header, raw.data.clone())?;
        if raw.topic == Topic::Event(EventKind::Generation) { self.send(Job::Flush) } else { Ok(()) }
    }

    /// Closes the current chunk and waits until it is in the file.
    pub(crate) fn checkpoint(&mut self) -> Result<()> {
        let (done, wait) = sync_channel(1);
        self.send(Job::Checkpoint(done))?;
        wait.recv().map_err(|_| {
            self.join().err().unwrap_or_else(|| Error::LogWrite {
                path: self.path.clone(),
                message: "the recorder thread stopped".into(),
            })
        })
    }

    /// Continues an earlier invocation's log (resume) whose last complete generation left
    /// `population`: with compact genes, these are the genes a reader holds at this point.
    pub fn hold_population(&mut self, population: &[crate::engine::Individual]) {
        if let Some(held) = &mut self.held {
            held.hold_population(population.iter().map(|p| (p.id, p.genes.as_slice())));
        }
    }

    /// Keeps `provenance` in step with the log: the wall clock after every generation, and the
    /// log's digest at the end. Its earlier invocations' clock is where this one's continues.
    pub(crate) fn keep_provenance(&mut self, provenance: ProvenanceFile) {
        self.prior_seconds = provenance.prior_seconds();
        self.invocation = provenance.invocation();
        if let (Some(mirror), Some(started)) = (&mut self.tensorboard, provenance.started()) {
            mirror.start_at(started);
        }
        self.provenance = Some(provenance);
    }

    /// The file was renamed: name the new path in errors.
    pub fn renamed(&mut self, path: &Path) {
        self.path = path.to_path_buf();
    }

    /// Writes the summary section and waits for the file to be written; then completes the
    /// provenance file with the log's digest.
    pub fn finish(self) -> Result<()> {
        let path = self.path.clone();
        self.finish_as(&path)
    }

    /// As [`Recorder::finish`], moving the finished file to `target` (its final name: publishing
    /// it) before the provenance file is completed, so publishing never waits for its digest. A
    /// log its own reader refuses is not published: it stays where it was written.
    pub fn finish_as(mut self, target: &Path) -> Result<()> {
        if let Some(mirror) = self.tensorboard.take() {
            mirror.finish()?;
        }
        let seconds = self.seconds();
        self.send(Job::Finish)?;
        self.join()?;
        if target != self.path {
            // A log is published only if its own reader takes it (a task that gave non-finite
            // observations, say, can leave statistics no reader accepts): else it stays partial.
            if let Err(refused) = super::read_log_summary(&self.path) {
                return Err(Error::Unpublishable { path: self.path.clone(), message: refused.to_string() });
            }
            std::fs::rename(&self.path, target).map_err(|cause| Error::Io {
                what: "cannot move the finished log to",
                path: target.to_path_buf(),
                cause,
            })?;
        }
        match self.provenance.take() {
            Some(provenance) => provenance.finish(target, seconds),
            None => Ok(()),
        }
    }
}

impl Recorder {
    /// Seconds since the run first started, over every invocation.
    fn seconds(&self) -> f64 {
        self.prior_seconds + self.started.elapsed().as_secs_f64()
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Closing the queue ends the writer thread, whose mcap writer then closes the file; what
        // was still pending goes first, as it would have without batches.
        if self.queue.is_some() {
            let _ = self.send_pending();
        }
        let _ = self.join();
    }
}

/// The writer thread: every job in order, stopping at the first error.
fn write_jobs<W: Write + Seek>(mut writer: mcap::Writer<W>, jobs: Receiver<Job>, path: &Path) -> Result<()> {
    let fail = |e: mcap::McapError| Error::LogWrite { path: path.into(), message: crate::error::chain(&e) };
    for job in jobs {
        match job {
            Job::Messages(batch) => {
                for (header, data) in batch {
                    writer.write_to_known_channel(&header, &data).map_err(fail)?;
                }
            }
            Job::Flush => writer.flush().map_err(fail)?,
            Job::Checkpoint(done) => {
                writer.flush().map_err(fail)?;
                let _ = done.send(());
            }
            Job::Finish => {
                writer.finish().map_err(fail)?;
                return Ok(());
            }
        }
    }
    Ok(())
}

impl Recorder {
    /// Moves the logical clock to `generation` (sequence 0) when an event of a new one comes.
    fn at_generation(&mut self, generation: u32) {
        if generation != self.generation {
            self.generation = generation;
            self.sequence = 0;
        }
    }
}

impl Observer for Recorder {
    fn observe(&mut self, event: Event<'_>) -> Result<()> {
        self.record(event)?;
        if let Some(mirror) = &mut self.tensorboard {
            let seconds = if let Event::Generation(_) = event {
                self.last_clock.map_or(0.0, |c| recorded_seconds(c.seconds))
            } else {
                0.0
            };
            mirror.event(&event, seconds)?;
            if matches!(event, Event::Generation(_) | Event::Finished(_)) {
                mirror.flush()?;
            }
        }
        Ok(())
    }
}

/// Makes the recorder's dispatch from the list of event kinds (`engine::with_events!`): each
/// kind's payload, encoded by its codec.
macro_rules! define_recording {
    ($(
        $(#[$doc:meta])*
        $variant:ident $fields:tt as $pattern:tt => $payload:expr,
            record $record:ty, topic $topic:literal, message $message:ident, $keep:ident $field:ident $(by $by:ident)?;
    )*) => {
        /// An event's message, and the iteration it moves the log's clock to (if it does).
        fn encode_event(event: Event<'_>, held: Option<&mut HeldGenes>) -> (Option<u32>, Vec<u8>) {
            // What a plain kind's payload is written with, in the list.
            #[allow(unused_imports)]
            use super::{codec::Plain, proto};
            match event {
                $(Event::$variant $pattern => {
                    let payload = $payload;
                    (payload.clock(), payload.encode(held))
                })*
            }
        }
    };
}

crate::engine::with_events!(define_recording);

impl Recorder {
    /// Writes one event into the log.
    fn record(&mut self, event: Event<'_>) -> Result<()> {
        let channel = self.channels[Topic::Event(event.kind()).index()];
        let (clock, data) = encode_event(event, self.held.as_mut());
        if let Some(generation) = clock {
            self.at_generation(generation);
        }
        self.write_bytes(channel, data)?;
        // The end of an iteration: its clock, and a chunk closed so that it reads back whole.
        if let Event::Generation(generation) = event {
            let clock = ClockRecord {
                generation: generation.generation,
                seconds: self.seconds(),
                invocation: self.invocation,
            };
            self.last_clock = Some(clock);
            if let Some(provenance) = &mut self.provenance {
                provenance.generation(clock)?;
            }
        }
        if matches!(event, Event::Generation(_) | Event::Finished(_)) {
            self.send(Job::Flush)?;
        }
        Ok(())
    }
}
