//! A run's TensorBoard mirror: scalar summaries of the log's events in TensorBoard's event file
//! format (TFRecord framing with masked CRC-32C, `tensorboard.Event` protobufs), one file per run.
//!
//! The same [`Scalars`] turn the events into summaries whether they come live (the recorder
//! hands over each event as it records it, with the clock it records) or from a finished log
//! (read back in log order with its recorded clock), so the two files are byte-identical. The
//! x-axis (TensorBoard's step) is env steps, so an MFEA and a gradient learner share it; wall
//! time is the date the run first started (from its provenance file) plus its recorded seconds,
//! so TensorBoard's "wall" axis shows dates and its "relative" axis the run's seconds (a log
//! without dates counts from the epoch).
//!
//! Not here: the log itself (see `recorder` and `reader`).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use prost::Message;

use super::codec::update_record;
use super::{LogEvent, LogReader, RunHeader};
use crate::engine::{Event, GenerationEvent, GenerationRecord, RmpMatrices, TrainingEpisode, UpdateRecord};
use crate::fsutil::Overwrite;
use crate::{Error, Result};

#[allow(clippy::all, missing_docs)]
mod proto {
    include!(concat!(env!("OUT_DIR"), "/tensorboard.rs"));
}

/// The file name of every run's event file: fixed, so that a run's live and offline files have
/// the same name (TensorBoard reads any name that contains `tfevents`).
pub const EVENT_FILE: &str = "events.out.tfevents.0.mfea-rl";

/// The folder of one run's event file below a TensorBoard root: `<experiment>/run-<N>`.
pub fn run_dir(root: &Path, header: &RunHeader) -> PathBuf {
    crate::run_folder::run_dir(root, &header.experiment, header.run_index)
}

/// Refuses to mirror `logs` below `root` where two of them would write one event file (two
/// folders of the same pipeline hold the same experiments and runs), before anything is written.
pub fn check_mirrors(logs: &[PathBuf], root: &Path) -> Result<()> {
    let mut targets: std::collections::HashMap<PathBuf, &PathBuf> = std::collections::HashMap::new();
    for log in logs {
        let target = run_dir(root, &super::read_header(log)?);
        if let Some(first) = targets.insert(target.clone(), log) {
            return Err(Error::MirrorCollision { first: first.clone(), second: log.clone(), target });
        }
    }
    Ok(())
}

/// One scalar: TensorBoard's tag, step (env steps) and wall time.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    pub tag: String,
    pub step: i64,
    pub wall_time: f64,
    pub value: f32,
}

/// The summaries of a run's events, in event order.
#[derive(Debug, Clone)]
pub struct Scalars {
    tasks: Vec<String>,
    discrete: Vec<bool>,
    /// The learner has a population (a gradient learner's survivors are its latest policies).
    population: bool,
    /// The last completed iteration's env steps and seconds: the axis of what follows it.
    env_steps: u64,
    seconds: f64,
}

impl Scalars {
    pub fn new(header: &RunHeader) -> Self {
        Self {
            tasks: header.task_names(),
            discrete: header.tasks.iter().map(|t| t.discrete_actions().is_some()).collect(),
            population: header.settings.gradient().is_none(),
            env_steps: 0,
            seconds: 0.0,
        }
    }

    /// `base`, or `base/<task>` when the run has several tasks.
    fn tag(&self, base: &str, task: usize) -> String {
        match self.tasks.len() {
            1 => base.to_string(),
            _ => format!("{base}/{}", self.tasks[task]),
        }
    }

    fn point(&self, tag: String, step: u64, value: f64) -> Scalar {
        Scalar { tag, step: step as i64, wall_time: self.seconds, value: value as f32 }
    }

    /// A completed iteration, at `seconds` since the run started.
    fn generation(&mut self, generation: &Generation, seconds: f64) -> Vec<Scalar> {
        let elapsed = seconds - self.seconds;
        let stepped = generation.env_steps.saturating_sub(self.env_steps);
        (self.env_steps, self.seconds) = (generation.env_steps, seconds);
        let at = generation.env_steps;
        let mut out = Vec::new();
        for (task, best) in generation.best.iter().enumerate() {
            out.push(self.point(self.tag("fitness/best", task), at, *best));
        }
        for (task, mean) in generation.mean.iter().enumerate().filter(|_| self.population) {
            if let Some(mean) = mean {
                out.push(self.point(self.tag("fitness/mean", task), at, *mean));
            }
        }
        out.push(self.point("charts/iteration".into(), at, generation.generation as f64));
        out.push(self.point("charts/evaluations".into(), at, generation.evaluations as f64));
        out.push(self.point("charts/env_steps".into(), at, generation.env_steps as f64));
        if elapsed > 0.0 && generation.generation > 0 {
            out.push(self.point("charts/SPS".into(), at, stepped as f64 / elapsed));
        }
        out
    }

    fn episode(&self, episode: &TrainingEpisode) -> Vec<Scalar> {
        vec![
            self.point(self.tag("charts/episodic_return", episode.task), episode.steps, episode.ret),
            self.point(
                self.tag("charts/episodic_length", episode.task),
                episode.steps,
                episode.length as f64,
            ),
        ]
    }

    fn update(&self, u: &UpdateRecord) -> Vec<Scalar> {
        let loss = if self.discrete[u.task] { "losses/td_loss" } else { "losses/critic_loss" };
        let mut out = vec![
            self.point(self.tag(loss, u.task), u.step, u.loss as f64),
            self.point(self.tag("losses/q_values", u.task), u.step, u.mean_q as f64),
            self.point(self.tag("losses/gradient_norm", u.task), u.step, u.gradient_norm as f64),
            self.point(self.tag("charts/exploration", u.task), u.step, u.exploration),
        ];
        if let Some(actor) = u.actor_gradient_norm {
            out.push(self.point(self.tag("losses/actor_gradient_norm", u.task), u.step, actor as f64));
        }
        out
    }

    fn rmp(&self, rmp: &RmpMatrices) -> Vec<Scalar> {
        let mut out = Vec::new();
        for layer in 0..rmp.layers {
            for donor in 0..rmp.tasks {
                for receiver in (0..rmp.tasks).filter(|&r| r != donor) {
                    let pair = format!("{} -> {}", self.tasks[donor], self.tasks[receiver]);
                    let tag = match rmp.layers {
                        1 => format!("rmp/{pair}"),
                        _ => format!("rmp/layer{layer}/{pair}"),
                    };
                    out.push(self.point(tag, self.env_steps, rmp.get(layer, donor, receiver)));
                }
            }
        }
        out
    }
}

/// What the summaries take of a completed iteration.
struct Generation {
    generation: u32,
    best: Vec<f64>,
    /// Per task, the mean fitness of the population members evaluated on it.
    mean: Vec<Option<f64>>,
    evaluations: u64,
    env_steps: u64,
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, count) = values.fold((0.0, 0u32), |(s, n), v| (s + v, n + 1));
    (count > 0).then(|| sum / count as f64)
}

impl From<&GenerationEvent<'_>> for Generation {
    fn from(g: &GenerationEvent<'_>) -> Self {
        let tasks = g.best.len();
        Self {
            generation: g.generation,
            best: g.best.iter().map(|b| b.fitness).collect(),
            mean: match &g.population {
                Some(p) => (0..tasks).map(|t| mean(p.members.iter().filter_map(|m| m.fitness[t]))).collect(),
                None => vec![None; tasks],
            },
            evaluations: g.evaluations,
            env_steps: g.env_steps,
        }
    }
}

impl From<&GenerationRecord> for Generation {
    fn from(g: &GenerationRecord) -> Self {
        let tasks = g.best.len();
        // The log stores -fitness as the factorial cost (NaN where not evaluated).
        let fitness = |t: usize| {
            g.survivors
                .iter()
                .filter_map(move |s| s.factorial_costs.get(t).filter(|c| !c.is_nan()).map(|c| -c))
        };
        Self {
            generation: g.generation,
            best: g.best.iter().map(|b| b.fitness).collect(),
            mean: (0..tasks).map(|t| if g.survivors.is_empty() { None } else { mean(fitness(t)) }).collect(),
            evaluations: g.evaluations,
            env_steps: g.env_steps,
        }
    }
}

/// An event file being written. It is written in place (TensorBoard watches it grow), a
/// completed iteration at a time.
pub struct EventFile {
    path: PathBuf,
    file: BufWriter<std::fs::File>,
    out: Vec<u8>,
    scalars: Scalars,
    /// Added to every scalar's wall time: when the run first started, since the Unix epoch.
    origin: f64,
}

impl EventFile {
    /// Starts the event file of the run `header` in `dir`; an existing one is replaced only if
    /// `overwrite` says so.
    pub fn create(dir: &Path, header: &RunHeader, overwrite: Overwrite) -> Result<Self> {
        crate::fsutil::create_dir(dir)?;
        let path = dir.join(EVENT_FILE);
        match overwrite {
            Overwrite::Replace => crate::fsutil::remove_if_present(&path)?,
            Overwrite::Refuse if crate::fsutil::occupied(&path) => {
                return Err(Error::WouldOverwrite { path });
            }
            Overwrite::Refuse => {}
        }
        let file = BufWriter::new(crate::fsutil::create_new(&path)?);
        let mut this = Self { path, file, out: Vec::new(), scalars: Scalars::new(header), origin: 0.0 };
        let version = proto::Event {
            wall_time: 0.0,
            step: 0,
            what: Some(proto::event::What::FileVersion("brain.Event:2".into())),
        };
        this.record(&version.encode_to_vec());
        Ok(this)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run first started `seconds` after the Unix epoch: the scalars' wall times count from
    /// there. Set before the first scalar.
    pub(crate) fn start_at(&mut self, seconds: f64) {
        self.origin = seconds;
    }

    /// Mirrors one event of the run; `seconds`: for a completed iteration, the clock the log
    /// records for it.
    pub fn event(&mut self, event: &Event<'_>, seconds: f64) -> Result<()> {
        // The kinds with scalars, as in `log_event`; the mirror leaves every other kind out.
        let points = if let Event::Generation(g) = event {
            self.scalars.generation(&Generation::from(*g), seconds)
        } else if let Event::TrainingEpisode { episode, .. } = event {
            self.scalars.episode(episode)
        } else if let Event::Update { update, .. } = event {
            self.scalars.update(&update_record(update))
        } else if let Event::Rmp { rmp, .. } = event {
            self.scalars.rmp(rmp)
        } else {
            return Ok(());
        };
        self.write(&points)
    }

    /// Mirrors one event read back from a log; `seconds` as for [`EventFile::event`].
    fn log_event(&mut self, event: &LogEvent, seconds: f64) -> Result<()> {
        let points = if let LogEvent::Generation(g) = event {
            self.scalars.generation(&Generation::from(g), seconds)
        } else if let LogEvent::TrainingEpisode(episode) = event {
            self.scalars.episode(episode)
        } else if let LogEvent::Update(update) = event {
            self.scalars.update(update)
        } else if let LogEvent::Rmp((_, rmp)) = event {
            self.scalars.rmp(rmp)
        } else {
            return Ok(());
        };
        self.write(&points)
    }

    fn write(&mut self, points: &[Scalar]) -> Result<()> {
        for point in points {
            let event = proto::Event {
                wall_time: self.origin + point.wall_time,
                step: point.step,
                what: Some(proto::event::What::Summary(proto::Summary {
                    value: vec![proto::summary::Value {
                        tag: point.tag.clone(),
                        metadata: None,
                        value: Some(proto::summary::value::Value::SimpleValue(point.value)),
                    }],
                })),
            };
            self.record(&event.encode_to_vec());
        }
        Ok(())
    }

    /// One TFRecord: length, its masked CRC-32C, the data, its masked CRC-32C.
    fn record(&mut self, data: &[u8]) {
        let length = (data.len() as u64).to_le_bytes();
        let framed = [&length[..], &masked_crc(&length).to_le_bytes(), data, &masked_crc(data).to_le_bytes()];
        for part in framed {
            self.out.extend_from_slice(part);
        }
    }

    /// Writes what is buffered to the file, so a reader sees the run so far.
    pub fn flush(&mut self) -> Result<()> {
        let bytes = std::mem::take(&mut self.out);
        self.file.write_all(&bytes).and_then(|()| self.file.flush()).map_err(|cause| Error::Io {
            what: "cannot write",
            path: self.path.clone(),
            cause,
        })
    }

    /// Writes the rest; returns the file's path.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.flush()?;
        Ok(self.path)
    }
}

/// TensorBoard's (TFRecord's) CRC: CRC-32C, rotated right by 15 and offset.
fn masked_crc(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    (crc.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// Writes the event file of the finished log at `log` into its run folder below `root`: the same
/// bytes as the live mirror of that run. The clock of each iteration is the one the log records
/// (the live mirror rounds its own the same way, see [`recorded_seconds`](super::recorded_seconds)). The log is read once;
/// the events the mirror shows are kept until its clock, recorded after them, is known.
pub fn mirror_log(log: &Path, root: &Path, overwrite: Overwrite) -> Result<PathBuf> {
    super::reader::require_log(log)?;
    let mut reader = LogReader::open(log)?;
    let (mut header, mut mirrored) = (None, Vec::new());
    while let Some(event) = reader.next_event()? {
        if let LogEvent::Run(found) = event {
            header = Some(found);
        } else if matches!(
            event,
            LogEvent::Generation(_) | LogEvent::TrainingEpisode(_) | LogEvent::Update(_) | LogEvent::Rmp(_)
        ) {
            mirrored.push(event);
        }
    }
    let header = header.ok_or_else(|| Error::Corrupt {
        path: log.to_path_buf(),
        message: "it has no /run message".into(),
    })?;
    let clock: std::collections::HashMap<u32, f64> =
        reader.clock().iter().map(|c| (c.generation, c.seconds)).collect();
    let mut file = EventFile::create(&run_dir(root, &header), &header, overwrite)?;
    if let Some(started) = reader.timing().started() {
        file.start_at(started);
    }
    for event in &mirrored {
        let seconds = if let LogEvent::Generation(g) = event {
            clock.get(&g.generation).copied().unwrap_or(0.0)
        } else {
            0.0
        };
        file.log_event(event, seconds)?;
    }
    file.finish()
}
