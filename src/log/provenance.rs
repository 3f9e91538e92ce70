//! The provenance file: when and where a run's log was written (`evolve.provenance.jsonl`,
//! beside the log), so that the log itself holds only what the pipeline and seed determine and
//! two runs of the same settings give byte-identical logs. JSON Lines, one record a line: the
//! run it belongs to, each invocation (its start as a date, host, shard, scheduler, job,
//! mfea-rl version and commit), the wall clock at the end of every generation, each
//! invocation's end, and once the run is finished, the log's size and SHA-256.
//!
//! A line is appended as each generation completes, so a killed run keeps the clock of every
//! generation it completed and loses at most a line cut in two (which readers pass over); the
//! whole file is written anew (temporary file, rename) only when an invocation starts. The file
//! is informative: a missing, damaged or stale one (another run's fingerprint, or a log of
//! another size) loses the timing, never the run. Readers take timing from here for logs written
//! since the file exists, and from the log's own metadata records for older logs.
//!
//! Not here: the log (see the recorder) or how its seconds are counted (the recorder keeps the
//! clock and hands each generation's record over).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{ClockRecord, PlacementRecord};
use crate::fsutil::{Overwrite, write_whole};
use crate::shard::{Placement, Scheduler};
use crate::{Error, Result};

/// The `format` field of every provenance file's first record.
pub(crate) const FORMAT: &str = "mfea-rl/provenance/1";

/// The commit this binary was built from, where the build knew it (empty otherwise).
pub const COMMIT: &str = env!("MFEA_RL_COMMIT");

/// One line of a provenance file (see `schemas/provenance-jsonl.md`), tagged by `record`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "record", rename_all = "snake_case")]
enum Line {
    /// The first line: the run the file belongs to.
    Run { format: String, experiment: String, run_index: u32, fingerprint: String },
    /// An invocation started.
    Invocation(Invocation),
    /// A generation completed.
    Generation(ClockRecord),
    /// An invocation stopped (finished, interrupted, failed; a killed one has none).
    Ended { invocation: u32, ended: String },
    /// The run finished: its log's size and digest, and its wall seconds.
    Finished { wall_seconds: f64, log_bytes: u64, log_sha256: String },
}

/// What a provenance file says, gathered from its lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// The run it belongs to: the `/run` message's experiment, run index and fingerprint.
    pub experiment: String,
    pub run_index: u32,
    pub fingerprint: String,
    /// Set once the run finished: the finished log's size in bytes and its SHA-256 (hex).
    pub log_bytes: Option<u64>,
    pub log_sha256: Option<String>,
    /// Set once the run finished: seconds from its start to its end, summed over invocations.
    pub wall_seconds: Option<f64>,
    /// Every invocation the log's generations came from, in order, the latest last.
    pub invocations: Vec<Invocation>,
    /// The wall clock at the end of each generation, as far as written.
    pub clock: Vec<ClockRecord>,
}

/// One invocation of `evolve` (or `pipeline`) on the run: where and when it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Invocation {
    /// 0 for the first, counting up with each resume.
    pub invocation: u32,
    /// RFC 3339 dates (UTC) of its start and, once it stopped, its end (in its own record).
    pub started: String,
    #[serde(skip)]
    pub ended: Option<String>,
    /// `I/N` (`0/1` unsharded).
    pub shard: String,
    /// `slurm`, `kubernetes`, `aws-batch`, or empty when the shard was given by hand.
    pub scheduler: String,
    pub job_id: String,
    pub array_index: String,
    pub host: String,
    /// The mfea-rl version and the commit it was built from (empty where unknown).
    pub version: String,
    pub commit: String,
}

impl Invocation {
    fn new(placement: &Placement, invocation: u32) -> Self {
        Self {
            invocation,
            started: now(),
            ended: None,
            shard: placement.shard.to_string(),
            scheduler: placement.scheduler.map_or("", Scheduler::name).to_string(),
            job_id: placement.job_id.clone().unwrap_or_default(),
            array_index: placement.array_index.clone().unwrap_or_default(),
            host: placement.host.clone(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            commit: COMMIT.to_string(),
        }
    }

    /// As a placement record: the fields older logs held as metadata, and the dates.
    pub(crate) fn placement_record(&self) -> PlacementRecord {
        let fields = [
            ("invocation", self.invocation.to_string()),
            ("shard", self.shard.clone()),
            ("scheduler", self.scheduler.clone()),
            ("job_id", self.job_id.clone()),
            ("array_index", self.array_index.clone()),
            ("host", self.host.clone()),
            ("started", self.started.clone()),
            ("ended", self.ended.clone().unwrap_or_default()),
            ("version", self.version.clone()),
            ("commit", self.commit.clone()),
        ];
        fields.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
    }
}

/// A run's timing, from wherever its log keeps it: the clock, where each invocation ran, the
/// run's wall seconds and each invocation's generations and seconds (`first-last seconds`,
/// comma-separated), the last two once the run finished.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timing {
    pub clock: Vec<ClockRecord>,
    pub placements: Vec<PlacementRecord>,
    pub wall_seconds: Option<f64>,
    pub invocations: Option<String>,
}

impl Timing {
    /// Whether nothing is known.
    pub fn is_empty(&self) -> bool {
        self.clock.is_empty() && self.placements.is_empty() && self.wall_seconds.is_none()
    }

    /// When the run first started, in seconds since the Unix epoch (to the millisecond), where
    /// that is known (logs written before the provenance file have no dates).
    pub fn started(&self) -> Option<f64> {
        self.placements.first().and_then(|p| p.get("started")).and_then(|date| epoch_seconds(date))
    }
}

/// An RFC 3339 date as seconds since the Unix epoch, to the millisecond: one function, so that
/// every reader of a date gets the same bits.
fn epoch_seconds(date: &str) -> Option<f64> {
    let date = chrono::DateTime::parse_from_rfc3339(date).ok()?;
    Some(date.timestamp_millis() as f64 / 1000.0)
}

impl Provenance {
    /// Reads a provenance file; `Err` says why it cannot be used. A last line cut in two (a run
    /// killed while appending it) is passed over.
    pub(super) fn read(path: &Path) -> std::result::Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        let mut lines = text.split_inclusive('\n').enumerate().peekable();
        let mut found: Option<Self> = None;
        while let Some((number, line)) = lines.next() {
            let parsed = match serde_json::from_str::<Line>(line) {
                Ok(parsed) => parsed,
                Err(_) if lines.peek().is_none() && !line.ends_with('\n') => break,
                Err(e) => return Err(format!("line {}: {e}", number + 1)),
            };
            match (&mut found, parsed) {
                (None, Line::Run { format, experiment, run_index, fingerprint }) => {
                    if format != FORMAT {
                        return Err(format!("format `{format}`, expected `{FORMAT}`"));
                    }
                    found = Some(Self {
                        experiment,
                        run_index,
                        fingerprint,
                        log_bytes: None,
                        log_sha256: None,
                        wall_seconds: None,
                        invocations: Vec::new(),
                        clock: Vec::new(),
                    });
                }
                (None, _) => return Err("its first line is not its `run` record".into()),
                (Some(_), Line::Run { .. }) => {
                    return Err(format!("line {}: a second `run` record", number + 1));
                }
                (Some(p), Line::Invocation(invocation)) => p.invocations.push(invocation),
                (Some(p), Line::Generation(clock)) => p.clock.push(clock),
                (Some(p), Line::Ended { invocation, ended }) => {
                    if let Some(i) = p.invocations.iter_mut().find(|i| i.invocation == invocation) {
                        i.ended = Some(ended);
                    }
                }
                (Some(p), Line::Finished { wall_seconds, log_bytes, log_sha256 }) => {
                    (p.wall_seconds, p.log_bytes, p.log_sha256) =
                        (Some(wall_seconds), Some(log_bytes), Some(log_sha256));
                }
            }
        }
        found.ok_or_else(|| "it has no `run` record".to_string())
    }

    /// The provenance of the log at `log` (fingerprint `fingerprint`, `log_bytes` long), if its
    /// file is there and is that log's: `Err` says why not (missing, damaged, stale).
    pub(crate) fn of_log(log: &Path, fingerprint: &str, log_bytes: u64) -> std::result::Result<Self, String> {
        let path = crate::run_folder::provenance_of(log);
        let found = Self::read(&path).map_err(|why| format!("`{}`: {why}", path.display()))?;
        if found.fingerprint != fingerprint {
            return Err(format!(
                "`{}` is another run's (fingerprint {}, the log's {fingerprint})",
                path.display(),
                found.fingerprint
            ));
        }
        if let Some(bytes) = found.log_bytes.filter(|&b| b != log_bytes) {
            return Err(format!(
                "`{}` describes a log of {bytes} bytes, this one has {log_bytes}",
                path.display()
            ));
        }
        Ok(found)
    }

    /// Its lines, in the order a file holds them: what a resumed run writes anew.
    fn lines(&self) -> Vec<Line> {
        let mut lines = vec![Line::Run {
            format: FORMAT.to_string(),
            experiment: self.experiment.clone(),
            run_index: self.run_index,
            fingerprint: self.fingerprint.clone(),
        }];
        for invocation in &self.invocations {
            lines.push(Line::Invocation(invocation.clone()));
            let clock = self.clock.iter().filter(|c| c.invocation == invocation.invocation);
            lines.extend(clock.map(|c| Line::Generation(*c)));
            if let Some(ended) = &invocation.ended {
                lines.push(Line::Ended { invocation: invocation.invocation, ended: ended.clone() });
            }
        }
        lines
    }

    /// The timing it records.
    pub fn timing(&self) -> Timing {
        Timing {
            clock: self.clock.clone(),
            placements: self.invocations.iter().map(Invocation::placement_record).collect(),
            wall_seconds: self.wall_seconds,
            invocations: self.wall_seconds.map(|wall| invocation_spans(&self.clock, wall)),
        }
    }
}

/// `first-last seconds` per invocation, comma-separated: the generations each invocation
/// completed and the wall time it spent on them (the last one up to `wall_seconds`).
fn invocation_spans(clock: &[ClockRecord], wall_seconds: f64) -> String {
    // (invocation, first generation, last generation, clock at the last) per invocation.
    let mut spans: Vec<(u32, u32, u32, f64)> = Vec::new();
    for c in clock {
        match spans.last_mut() {
            Some(span) if span.0 == c.invocation => (span.2, span.3) = (c.generation, c.seconds),
            _ => spans.push((c.invocation, c.generation, c.generation, c.seconds)),
        }
    }
    if let Some(last) = spans.last_mut() {
        last.3 = wall_seconds;
    }
    let mut started = 0.0;
    let mut text = Vec::new();
    for (_, first, last, ended) in spans {
        text.push(format!("{first}-{last} {:.3}", ended - started));
        started = ended;
    }
    text.join(",")
}

/// Now, as an RFC 3339 date in UTC to the millisecond.
fn now() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Millis, true)
}

/// The SHA-256 of a file, in hex, and its size.
pub fn file_sha256(path: &Path) -> Result<(String, u64)> {
    use sha2::Digest;
    let io = |cause| Error::Io { what: "cannot read", path: path.to_path_buf(), cause };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = sha2::Sha256::new();
    let bytes = std::io::copy(&mut file, &mut hasher).map_err(io)?;
    let hex = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok((hex, bytes))
}

/// The provenance file of a run being written: written anew as the run's invocation starts,
/// with a line appended as each generation completes and at the end ([`ProvenanceFile::finish`]).
/// Dropped unfinished (an error, Ctrl-C), it records this invocation's end.
pub struct ProvenanceFile {
    path: PathBuf,
    file: std::fs::File,
    invocation: u32,
    prior_seconds: f64,
    /// When the run first started (see [`Timing::started`]).
    started: Option<f64>,
    finished: bool,
}

impl ProvenanceFile {
    /// Starts the provenance of the run with `header`, beside `log`, for an invocation placed
    /// at `placement`: `earlier` holds what the earlier invocations recorded that the kept
    /// generations came from (see [`kept_provenance`]).
    pub fn start(
        log: &Path,
        header: &super::RunHeader,
        placement: &Placement,
        earlier: Kept,
    ) -> Result<Self> {
        let run = header.to_proto()?;
        let invocation = earlier.next_invocation;
        let prior_seconds = earlier.clock.last().map_or(0.0, |c| c.seconds);
        let mut invocations = earlier.invocations;
        invocations.push(Invocation::new(placement, invocation));
        let started = epoch_seconds(&invocations[0].started);
        let record = Provenance {
            experiment: run.experiment,
            run_index: run.run_index,
            fingerprint: run.fingerprint,
            log_bytes: None,
            log_sha256: None,
            wall_seconds: None,
            invocations,
            clock: earlier.clock,
        };
        let path = crate::run_folder::provenance_of(log);
        let mut text = String::new();
        for line in record.lines() {
            text.push_str(&line_text(&line));
        }
        write_whole(&path, text.as_bytes(), Overwrite::Replace)?;
        let file = std::fs::OpenOptions::new().append(true).open(&path).map_err(|cause| Error::Io {
            what: "cannot open",
            path: path.clone(),
            cause,
        })?;
        Ok(Self { path, file, invocation, prior_seconds, started, finished: false })
    }

    /// This invocation's number.
    pub fn invocation(&self) -> u32 {
        self.invocation
    }

    /// Seconds the earlier invocations spent, as recorded: where this one's clock starts.
    pub(crate) fn prior_seconds(&self) -> f64 {
        self.prior_seconds
    }

    /// When the run first started, in seconds since the Unix epoch (see [`Timing::started`]).
    pub fn started(&self) -> Option<f64> {
        self.started
    }

    /// Appends one line, in one write.
    fn append(&mut self, line: &Line) -> Result<()> {
        self.file.write_all(line_text(line).as_bytes()).map_err(|cause| Error::Io {
            what: "cannot write",
            path: self.path.clone(),
            cause,
        })
    }

    /// A generation completed at `clock` (its seconds as the recorder counts them).
    pub fn generation(&mut self, clock: ClockRecord) -> Result<()> {
        let seconds = recorded_seconds(clock.seconds);
        self.append(&Line::Generation(ClockRecord { seconds, ..clock }))
    }

    /// The run finished into `log` (complete, not yet under its final name) after
    /// `wall_seconds`: records this invocation's end and the log's size and digest.
    pub fn finish(mut self, log: &Path, wall_seconds: f64) -> Result<()> {
        let (log_sha256, log_bytes) = file_sha256(log)?;
        self.finished = true;
        self.append(&Line::Ended { invocation: self.invocation, ended: now() })?;
        let wall_seconds = recorded_seconds(wall_seconds);
        self.append(&Line::Finished { wall_seconds, log_bytes, log_sha256 })?;
        self.file.sync_all().map_err(|cause| Error::Io {
            what: "cannot write",
            path: self.path.clone(),
            cause,
        })
    }
}

impl Drop for ProvenanceFile {
    fn drop(&mut self) {
        if !self.finished {
            // Timing is informative: a failure here must not hide the error that ended the run.
            let _ = self.append(&Line::Ended { invocation: self.invocation, ended: now() });
        }
    }
}

/// A line of the file, with its line break.
fn line_text(line: &Line) -> String {
    let mut text = serde_json::to_string(line).expect("a provenance record serialises");
    text.push('\n');
    text
}

/// What a resumed run keeps of the earlier invocations' provenance.
#[derive(Debug, Clone, Default)]
pub struct Kept {
    pub invocations: Vec<Invocation>,
    pub clock: Vec<ClockRecord>,
    /// This invocation's number.
    pub next_invocation: u32,
}

/// What a run resumed after generation `complete` (`None`: a fresh run) keeps of the provenance
/// beside `log` with `fingerprint`: the clock of the kept generations, and the invocations they
/// came from. A provenance file that is missing or not this run's keeps nothing; this
/// invocation then still counts as a resume.
pub fn kept_provenance(log: &Path, fingerprint: &str, complete: Option<u32>) -> Kept {
    let Some(complete) = complete else { return Kept::default() };
    let found = match Provenance::read(&crate::run_folder::provenance_of(log)) {
        Ok(found) if found.fingerprint == fingerprint => found,
        _ => return Kept { next_invocation: 1, ..Kept::default() },
    };
    let clock: Vec<ClockRecord> = found.clock.into_iter().filter(|c| c.generation <= complete).collect();
    let next_invocation = clock.last().map_or(1, |c| c.invocation + 1);
    let invocations = found.invocations.into_iter().filter(|i| i.invocation < next_invocation).collect();
    Kept { invocations, clock, next_invocation }
}

/// Seconds as the log records them (three decimals), so that a live mirror and one made from
/// the log carry the same values.
pub fn recorded_seconds(seconds: f64) -> f64 {
    format!("{seconds:.3}").parse().expect("a formatted float parses")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(generation: u32, seconds: f64, invocation: u32) -> ClockRecord {
        ClockRecord { generation, seconds, invocation }
    }

    #[test]
    fn invocation_spans_count_each_invocations_generations_and_seconds() {
        let clock = [clock(0, 1.0, 0), clock(1, 2.0, 0), clock(2, 2.5, 1), clock(3, 4.0, 1)];
        assert_eq!(invocation_spans(&clock, 4.5), "0-1 2.000,2-3 2.500");
        assert_eq!(invocation_spans(&[], 1.0), "");
    }
}
