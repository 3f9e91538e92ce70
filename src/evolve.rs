//! The evolve stage: every selected (experiment, run) of a pipeline, each into
//! `<out>/<experiment>/run-<N>/evolve.mcap`. A run writes `evolve.mcap.partial` and renames it
//! when complete, so a file under the final name is always a finished log. A killed run
//! resumes from its partial log: the messages of its complete generations are copied byte for
//! byte into a new log, the population is rebuilt from the last one, and the engine continues
//! (each generation's random stream derives from its number), so the final log holds exactly
//! the messages of an uninterrupted run.
//!
//! A gradient learner's (or mfea-dql's) interrupted run is not continued but run again from its start: the
//! same seed gives the same messages, so the final log is still exactly an uninterrupted
//! run's. A checkpoint would have to hold the replay memory, both networks' optimiser moments,
//! the target networks and the random stream mid-episode; a whole default run (50,000 steps)
//! takes seconds, which is less than such a checkpoint costs to get right.
//!
//! A run folder is locked for as long as a process writes there ([`RunLock`]): a second process
//! on the same run is refused at once. A partial log is never discarded silently (only
//! `--resume` or `--force` touch it), and a Ctrl-C ends the run after its current generation
//! with a note on how to continue.
//!
//! Not here: command-line parsing and progress display (the `evolve` subcommand).

use std::path::{Path, PathBuf};
use std::time::Instant;

use std::collections::{BTreeMap, HashMap};

use crate::config::{AlgorithmSettings, Pipeline};
use crate::engine::{Event, EventKind, FinishedEvent, GenerationRecord, Individual, RmpMatrices};
use crate::engine::{Learner, Observer, Observers, execute};
use crate::eval::ObservationStats;
use crate::fsutil::{Overwrite, RunLock, occupied, remove_if_present, remove_stale_temporaries};
use crate::learn::GradientLearner;
use crate::log::{
    Kept, LogEvent, LogReader, ProvenanceFile, RawMessage, Recorder, RecorderOptions, RunHeader, Stop, Topic,
    kept_provenance, read_log,
};
use crate::mfea::{Evolution, Hybrid, RunState};
use crate::run_folder::{LOG, RESUMING_EXTENSION, partial_log, run_dir};
use crate::shard::{Placement, Shard};
use crate::{Error, Result};

/// What to run and how.
#[derive(Debug, Clone, Default)]
pub struct EvolveOptions {
    pub out_dir: PathBuf,
    /// Experiment names to run; empty for all.
    pub experiments: Vec<String>,
    /// Run indices to run; empty for all.
    pub runs: Vec<u32>,
    pub overwrite: Overwrite,
    /// Continue interrupted runs from their `.partial` log and skip complete ones (after
    /// checking both belong to this pipeline's settings).
    pub resume: bool,
    pub recorder: RecorderOptions,
    /// Mirror every run's scalars live into TensorBoard event files below this folder (one
    /// per run, in `<experiment>/run-<N>/`).
    pub tensorboard: Option<PathBuf>,
    /// Where this process runs, for each run's provenance file [default: the whole study, on
    /// this host].
    pub placement: Option<Placement>,
}

impl EvolveOptions {
    fn placement(&self) -> Placement {
        self.placement.clone().unwrap_or_else(|| Placement::given(Shard::ALL))
    }
}

/// One (experiment, run) to evolve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunJob {
    pub experiment: usize,
    pub run: u32,
    pub log: PathBuf,
}

/// The jobs the options select (of the shard in `options.placement`; all without one), in
/// pipeline order; refuses unknown names and this shard's existing logs (unless overwriting)
/// before anything runs. Other shards' logs are theirs: shards may share one output folder.
pub fn plan(pipeline: &Pipeline, options: &EvolveOptions) -> Result<Vec<RunJob>> {
    for name in &options.experiments {
        if !pipeline.experiments.iter().any(|e| &e.name == name) {
            let known: Vec<&str> = pipeline.experiments.iter().map(|e| e.name.as_str()).collect();
            return Err(Error::UnknownExperiment { name: name.clone(), known: known.join(", ") });
        }
    }
    let mut jobs = Vec::new();
    for (index, experiment) in pipeline.experiments.iter().enumerate() {
        if !options.experiments.is_empty() && !options.experiments.contains(&experiment.name) {
            continue;
        }
        for run in 0..experiment.settings.runs {
            if options.runs.is_empty() || options.runs.contains(&run) {
                jobs.push(RunJob {
                    experiment: index,
                    run,
                    log: run_dir(&options.out_dir, &experiment.name, run).join(LOG),
                });
            }
        }
    }
    if let Some(&missing) = options.runs.iter().find(|&&r| !jobs.iter().any(|j| j.run == r)) {
        return Err(Error::InvalidSetting {
            name: "--run",
            value: missing.to_string(),
            rule: "a run index below the selected experiments' `runs`",
        });
    }
    let jobs = options.placement().shard.select(jobs);
    if options.overwrite == Overwrite::Refuse && !options.resume {
        for job in &jobs {
            refuse_existing(job, false)?;
        }
    }
    let limit = crate::footprint::limit();
    for (index, experiment) in pipeline.experiments.iter().enumerate() {
        if jobs.iter().any(|j| j.experiment == index) {
            let what = format!("a generation of `{}`", experiment.name);
            let (bytes, hint) = experiment.generation_estimate()?;
            crate::footprint::check(&what, bytes, limit, hint)?;
        }
    }
    Ok(jobs)
}

/// Refuses a run whose complete or partial log exists (without `--force` or `--resume`). A
/// partial log is a run in progress if another process holds the folder (`locked`: this process
/// holds it, so that question is settled), else an interrupted one.
fn refuse_existing(job: &RunJob, locked: bool) -> Result<()> {
    if occupied(&job.log) {
        return Err(Error::WouldOverwrite { path: job.log.clone() });
    }
    let partial = partial_log(&job.log);
    crate::fsutil::refuse_dangling_link(&partial)?;
    if occupied(&partial) {
        if !locked {
            drop(RunLock::acquire(job.log.parent().expect("a run log lives in a run folder"))?);
        }
        return Err(Error::InterruptedRunExists { path: partial });
    }
    Ok(())
}

/// What one run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub log: PathBuf,
    /// What the run reached (a complete log's own `/finished` when nothing ran).
    pub finished: FinishedEvent,
    pub seconds: f64,
    /// The generation a resumed run continued from; `None` for a fresh run.
    pub resumed_from: Option<u32>,
    /// The log was complete already (resume): nothing ran.
    pub already_complete: bool,
    /// A gradient learner's interrupted run that ran again from its start (resume).
    pub restarted: bool,
    /// What the user should know of how the run was resumed (a damaged partial log, a replaced
    /// one), each a sentence.
    pub notes: Vec<String>,
}

/// What can be kept of an interrupted run: its state after the last complete generation and
/// every message up to that generation, byte for byte.
pub struct Salvage {
    pub state: RunState,
    pub messages: Vec<RawMessage>,
    /// Where the partial log was damaged (not merely cut off), if it was: what followed the
    /// last complete generation before the damage is written again.
    pub damage: Option<String>,
    /// The partial log's gene encoding, which the resumed log keeps.
    pub compact_genes: bool,
}

/// What resuming can do with a partial log.
pub enum Salvaged {
    /// Continue after its last complete generation.
    Continue(Box<Salvage>),
    /// Nothing in it can be kept: start over (`note` says why, when the user should know).
    StartOver { note: Option<String> },
}

/// Refuses a log whose `/run` message is not this run's (another pipeline, seed or settings).
/// `test_episodes` and `runs` do not change what a run evolves, so a log made under other
/// values of those is still this run's (replay checks its own outputs against `test_episodes`).
pub(crate) fn check_same_run(path: &Path, found: &RunHeader, expected: &RunHeader) -> Result<()> {
    let mut comparable = found.clone();
    comparable.settings.test_episodes = expected.settings.test_episodes;
    comparable.settings.runs = expected.settings.runs;
    let (found_print, expected_print) =
        (comparable.to_proto()?.fingerprint, expected.to_proto()?.fingerprint);
    // The fingerprint covers every other setting and both seeds.
    if found_print != expected_print {
        let changed = differences(&comparable, expected);
        let changed = match changed.is_empty() {
            true => format!("fingerprint {found_print} against {expected_print}"),
            false => changed.join("; "),
        };
        return Err(Error::ForeignLog {
            path: path.to_path_buf(),
            found: format!("{} / {} run {}", found.pipeline, found.experiment, found.run_index),
            expected: format!("{} / {} run {}", expected.pipeline, expected.experiment, expected.run_index),
            changed,
        });
    }
    Ok(())
}

/// The settings in which two run headers differ, as `path: in the log, in the pipeline`, from
/// their typed field-by-field values (at most a few; the rest counted).
fn differences(found: &RunHeader, expected: &RunHeader) -> Vec<String> {
    /// What identifies a run, with names for the listing.
    #[derive(serde::Serialize)]
    struct Identity<'a> {
        pipeline: &'a str,
        experiment: &'a str,
        run: u32,
        seed: u64,
        run_seed: u64,
        tasks: Vec<String>,
        settings: &'a crate::config::ExperimentSettings,
    }
    let listing = |h: &'_ RunHeader| {
        let identity = Identity {
            pipeline: &h.pipeline,
            experiment: &h.experiment,
            run: h.run_index,
            seed: h.root_seed,
            run_seed: h.run_seed,
            tasks: h.tasks.iter().map(|t| t.name()).collect(),
            settings: &h.settings,
        };
        let mut leaves = Vec::new();
        // Plain data throughout: it always serialises (a failure would only list nothing).
        if let Ok(value) = serde_json::to_value(&identity) {
            fields(String::new(), &value, &mut leaves);
        }
        leaves
    };
    let (found, expected): (BTreeMap<String, String>, BTreeMap<String, String>) =
        (listing(found).into_iter().collect(), listing(expected).into_iter().collect());
    let paths: std::collections::BTreeSet<&String> = found.keys().chain(expected.keys()).collect();
    let said = |value: Option<&String>| value.map_or("none".to_string(), String::clone);
    let differ: Vec<&String> =
        paths.into_iter().filter(|path| found.get(*path) != expected.get(*path)).collect();
    // Below a variant that changed, every field differs: the variant says it.
    let under_changed = |path: &str| differ.iter().any(|other| path.starts_with(&format!("{other}.")));
    let mut changed: Vec<String> = differ
        .iter()
        .filter(|path| !under_changed(path))
        .map(|path| {
            format!(
                "{path}: {} in the log, {} in the pipeline",
                said(found.get(*path)),
                said(expected.get(*path))
            )
        })
        .collect();
    const SHOWN: usize = 4;
    if changed.len() > SHOWN {
        let more = changed.len() - SHOWN;
        changed.truncate(SHOWN);
        changed.push(format!("and {more} more"));
    }
    changed
}

/// Each leaf of `value` as (its path: field names and variant names joined by `.`, `[i]` for
/// list items; its value), fields in name order. An enum's variant is a leaf of its own where
/// it carries nothing, else a level named after it.
fn fields(path: String, value: &serde_json::Value, leaves: &mut Vec<(String, String)>) {
    use serde_json::Value;
    let join = |name: &str| if path.is_empty() { name.to_string() } else { format!("{path}.{name}") };
    match value {
        // An enum's variant that carries fields (`{"Amfea": {...}}`: field names are snake case):
        // the variant is a leaf, and its fields are below it.
        Value::Object(members)
            if members.len() == 1 && members.keys().all(|k| k.starts_with(|c: char| c.is_uppercase())) =>
        {
            let (variant, inner) = members.iter().next().expect("one member");
            leaves.push((path.clone(), format!("{variant:?}")));
            fields(join(variant), inner, leaves);
        }
        Value::Object(members) => members.iter().for_each(|(name, v)| fields(join(name), v, leaves)),
        Value::Array(items) => {
            items.iter().enumerate().for_each(|(i, v)| fields(format!("{path}[{i}]"), v, leaves))
        }
        Value::String(text) => leaves.push((path, format!("{text:?}"))),
        leaf => leaves.push((path, leaf.to_string())),
    }
}

/// Refuses a partial log whose `/run` message is another run's, or whose `/run` message cannot
/// be read because the file is damaged there (whose run it is cannot be told: the user
/// decides). One cut before its `/run` message holds nothing to keep, and neither does another
/// run's with no complete generation (a run that failed at its start): `Some(note)` says it is
/// replaced.
fn refuse_foreign_partial(path: &Path, expected: &RunHeader) -> Result<Option<String>> {
    let mut reader = LogReader::open(path)?;
    loop {
        match reader.next_raw() {
            Ok(Some(raw)) if raw.topic == Topic::Run => {
                let found = match reader.decode_raw(&raw) {
                    Ok(LogEvent::Run(found)) => found,
                    Ok(_) => unreachable!("a /run message"),
                    Err(error) => return Err(damaged_header(path, &error)),
                };
                return match check_same_run(path, &found, expected) {
                    Err(foreign) if !has_complete_generation(&mut reader) => {
                        Ok(Some(replaced_note(path, &foreign)))
                    }
                    other => other.map(|()| None),
                };
            }
            Ok(Some(_)) => {}
            Ok(None) => return cut_before_its_header(path, &reader).map(|()| None),
            Err(error) => {
                return match reader.stop() {
                    Some(Stop::Truncated(_) | Stop::NotMcap(_)) => {
                        cut_before_its_header(path, &reader).map(|()| None)
                    }
                    Some(Stop::Damaged(_)) => Err(damaged_header(path, &error)),
                    None => Err(error),
                };
            }
        }
    }
}

/// Whether the rest of a log holds a `/generations` message.
fn has_complete_generation(reader: &mut LogReader) -> bool {
    while let Ok(Some(raw)) = reader.next_raw() {
        if raw.topic == Topic::Event(EventKind::Generation) {
            return true;
        }
    }
    false
}

/// Says that a partial log of other settings with no complete generation is replaced.
fn replaced_note(path: &Path, foreign: &Error) -> String {
    let why = match foreign {
        Error::ForeignLog { found, .. } => format!("it held {found}"),
        other => other.to_string(),
    };
    format!(
        "`{}` had no complete generation of another run ({why}): nothing in it was worth keeping, it is replaced",
        path.display()
    )
}

/// Accepts a partial log with no `/run` message read (all of it read, or up to a cut) as one of
/// ours cut before it, which holds nothing to keep: an empty file, an MCAP file cut short with
/// no other tool's channel in it (what a kill at the start leaves), or a link (removing it loses
/// nothing). Anything else (damaged magic, a whole MCAP file of another tool, another kind of
/// file) is refused: it is not ours to discard.
fn cut_before_its_header(path: &Path, reader: &LogReader) -> Result<()> {
    use crate::fsutil::Sniffed;
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Ok(());
    }
    // A whole file without a /run message is never a run's log: what a kill leaves is cut.
    let cut = matches!(reader.stop(), Some(Stop::Truncated(_)));
    let what = match crate::fsutil::sniff(path) {
        Sniffed::Empty => return Ok(()),
        Sniffed::Mcap if cut && !reader.read_foreign() => return Ok(()),
        Sniffed::Mcap => "it is an MCAP file without an mfea-rl `/run` message (another tool's?)",
        _ => "it does not start as an MCAP file (damaged, or another kind of file)",
    };
    Err(Error::DamagedPartial {
        path: path.to_path_buf(),
        message: format!("{what}: it is not a log of ours cut short"),
    })
}

/// A partial log damaged before its `/run` message could be read.
fn damaged_header(path: &Path, error: &Error) -> Error {
    Error::DamagedPartial {
        path: path.to_path_buf(),
        message: format!("its run cannot be told, it is damaged before its /run message ({error})"),
    }
}

/// Reads a partial log up to its damage or end and rebuilds the run after its last complete
/// generation ([`Salvaged::StartOver`] if none is complete). A generation is complete only if every
/// message of it was read from chunks whose CRC holds (the reader hands on no record of a
/// damaged chunk), so what is kept is exactly what an uninterrupted run wrote. Damage (not a
/// plain cut, which is what a kill leaves) is reported in [`Salvage::damage`]; damage before the
/// `/run` message is refused, since whose run it is cannot be told.
pub fn salvage(path: &Path, expected: &RunHeader) -> Result<Salvaged> {
    let mut reader = LogReader::open(path)?;
    let mut messages = Vec::new();
    let mut genes: HashMap<u64, (u32, Vec<f64>)> = HashMap::new();
    let mut last: Option<GenerationRecord> = None;
    let mut rmp: HashMap<u32, RmpMatrices> = HashMap::new();
    let mut observations: HashMap<u32, Vec<ObservationStats>> = HashMap::new();
    let mut header_seen = false;
    let mut damage = None;
    let mut compact_genes = false;
    loop {
        let raw = match reader.next_raw() {
            Ok(Some(raw)) => raw,
            Ok(None) => break,
            Err(error) => match reader.stop() {
                // An I/O error is not damage: nothing is decided on it.
                None => return Err(error),
                Some(Stop::Damaged(_)) if !header_seen => return Err(damaged_header(path, &error)),
                Some(Stop::Damaged(_)) => {
                    damage = Some(error.to_string());
                    break;
                }
                // A cut (what a kill leaves) or no log at all: nothing whole is lost.
                Some(Stop::Truncated(_) | Stop::NotMcap(_)) => break,
            },
        };
        let event = match reader.decode_raw(&raw) {
            Ok(event) => event,
            // A header we cannot read is not ours to overwrite.
            Err(error) if !header_seen => return Err(damaged_header(path, &error)),
            Err(error) => {
                damage = Some(error.to_string());
                break;
            }
        };
        // The kinds a resumed run rebuilds its state from; every message is copied as it is.
        if let LogEvent::Run(found) = event {
            if let Err(error) = check_same_run(path, &found, expected) {
                if has_complete_generation(&mut reader) {
                    return Err(error);
                }
                return Ok(Salvaged::StartOver { note: Some(replaced_note(path, &error)) });
            }
            header_seen = true;
            compact_genes = found.compact_genes;
            continue;
        } else if let LogEvent::Genome(g) = event {
            genes.insert(g.id, (g.generation, g.genes));
        } else if let LogEvent::Generation(g) = event {
            last = Some(g);
        } else if let LogEvent::Rmp((generation, matrices)) = event {
            rmp.insert(generation, matrices);
        } else if let LogEvent::Observations((generation, stats)) = event {
            observations.insert(generation, stats);
        }
        messages.push(raw);
    }
    if !header_seen {
        cut_before_its_header(path, &reader)?;
    }
    let Some(last) = last.filter(|_| header_seen) else { return Ok(Salvaged::StartOver { note: None }) };
    let complete = last.generation as u64;
    messages.retain(|m| m.generation() <= complete && m.topic != Topic::Event(EventKind::Finished));
    let tasks = expected.tasks.len();
    let population = last
        .survivors
        .iter()
        .map(|s| {
            let (_, genes) = genes.get(&s.genome_id).cloned().ok_or_else(|| Error::Corrupt {
                path: path.to_path_buf(),
                message: format!("survivor {} of generation {complete} has no genome record", s.genome_id),
            })?;
            Ok(Individual {
                id: s.genome_id,
                genes,
                fitness: s.factorial_costs.iter().map(|&c| (!c.is_nan()).then_some(-c)).collect(),
                skill_factor: s.skill_factor,
                ranks: s.factorial_ranks.iter().map(|&r| (r > 0).then_some(r)).collect(),
                scalar_fitness: s.scalar_fitness,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // The engine relies on these: every survivor was evaluated on its own task, every task has one.
    let invalid = |message: String| Error::Corrupt { path: path.to_path_buf(), message };
    if let Some(p) = population.iter().find(|p| p.fitness.get(p.skill_factor).is_none_or(Option::is_none)) {
        return Err(invalid(format!("survivor {} has no fitness on its own task", p.id)));
    }
    if let Some(task) = (0..tasks).find(|&t| !population.iter().any(|p| p.skill_factor == t)) {
        return Err(invalid(format!("no survivor of generation {complete} has task {task}")));
    }
    // Only an evolutionary run's partial log is salvaged (a learner's starts over).
    let uses_rmp = expected.settings.mfea().is_some_and(|mfea| mfea.algorithm.uses_rmp());
    let rmp = match rmp.remove(&last.generation) {
        Some(matrices) if uses_rmp => Some(matrices),
        None if uses_rmp => {
            return Err(invalid(format!("generation {complete} has no /rmp message")));
        }
        _ => None,
    };
    let normalises = expected.settings.mfea().is_some_and(|mfea| mfea.observations.clip().is_some());
    let observations = match observations.remove(&last.generation) {
        Some(stats) if normalises => Some(stats),
        None if normalises => {
            return Err(invalid(format!("generation {complete} has no /observations message")));
        }
        _ => None,
    };
    let next_id =
        genes.iter().filter(|(_, (g, _))| *g as u64 <= complete).map(|(id, _)| id + 1).max().unwrap_or(0);
    let state = RunState {
        generation: last.generation,
        population,
        next_id,
        evaluations: last.evaluations,
        env_steps: last.env_steps,
        transfer: last.transfer,
        rmp,
        observations,
    };
    Ok(Salvaged::Continue(Box::new(Salvage { state, messages, damage, compact_genes })))
}

/// Ends a run with [`Error::Interrupted`] after the first generation completed (and recorded:
/// it watches after the recorder) since Ctrl-C was pressed.
struct StopOnInterrupt {
    partial: PathBuf,
    /// The first generation this invocation runs.
    first: u32,
}

impl Observer for StopOnInterrupt {
    fn observe(&mut self, event: Event<'_>) -> Result<()> {
        let Event::Generation(event) = event else { return Ok(()) };
        if !crate::interrupt::requested() {
            return Ok(());
        }
        Err(Error::Interrupted {
            path: self.partial.clone(),
            kept: format!(
                "generations 0 to {} (this invocation ran {} to {})",
                event.generation, self.first, event.generation
            ),
        })
    }
}

/// Evolves one job into its log, with `extra` watching too (progress display, tests). With
/// `options.resume`, a complete log of the same run is left as it is, and a partial one is
/// continued from its last complete generation.
pub fn evolve_run(
    pipeline: &Pipeline,
    job: &RunJob,
    options: &EvolveOptions,
    extra: &mut dyn Observer,
) -> Result<RunSummary> {
    // A worker's failure says which of the pipeline's runs it stopped, and where its files are.
    evolve_one(pipeline, job, options, extra).map_err(|error| match error {
        Error::Gymnasium { task, message } => Error::Gymnasium {
            task,
            message: format!(
                "{message} (experiment `{}` run {}, in `{}`)",
                pipeline.experiments[job.experiment].name,
                job.run,
                job.log.parent().unwrap_or(Path::new(".")).display()
            ),
        },
        other => other,
    })
}

fn evolve_one(
    pipeline: &Pipeline,
    job: &RunJob,
    options: &EvolveOptions,
    extra: &mut dyn Observer,
) -> Result<RunSummary> {
    let started = Instant::now();
    let experiment = &pipeline.experiments[job.experiment];
    let header = RunHeader::new(&pipeline.name, pipeline.seed, experiment, job.run);
    let partial = partial_log(&job.log);
    let dir = job.log.parent().expect("a run log lives in a run folder");
    // Held until this function returns: no other process writes this run meanwhile.
    let _lock = RunLock::acquire(dir)?;
    remove_stale_temporaries(dir)?;
    // A resumed run is rewritten beside the partial log, which stays until the copy is safe;
    // a leftover of an earlier resume is only ever a copy.
    let next = job.log.with_extension(RESUMING_EXTENSION);
    remove_if_present(&next)?;
    match (options.resume, options.overwrite) {
        // Checked again under the lock: another process may have written since `plan`.
        (false, Overwrite::Refuse) => refuse_existing(job, true)?,
        // Removes a link itself, never what it points to.
        (false, Overwrite::Replace) => remove_if_present(&partial)?,
        (true, _) => {}
    }
    if options.resume && job.log.exists() {
        let log = read_log(&job.log)?;
        check_same_run(&job.log, &log.header, &header)?;
        if let Some(finished) = log.finished.clone().filter(|_| !log.generations.is_empty()) {
            return Ok(RunSummary {
                log: job.log.clone(),
                finished,
                seconds: 0.0,
                resumed_from: None,
                already_complete: true,
                restarted: false,
                notes: Vec::new(),
            });
        }
        if log.is_complete() {
            return Err(Error::Corrupt {
                path: job.log.clone(),
                message: "it is marked finished but has no generation".into(),
            });
        }
    }
    let evaluator = experiment.evaluator()?;
    let learner_run = LearnerRun { pipeline, job, options, header: &header, partial: &partial, started };
    let mfea = match &experiment.settings.algorithm {
        AlgorithmSettings::Evolution(mfea) => mfea,
        AlgorithmSettings::Gradient(gradient) => {
            let learner = GradientLearner::new(gradient.clone(), &evaluator, header.run_seed)?;
            return learner_run.run(&learner, extra);
        }
        AlgorithmSettings::Hybrid { mfea, hybrid } => {
            let learner = Hybrid::new(mfea.clone(), hybrid.clone(), &evaluator, header.run_seed)?;
            return learner_run.run(&learner, extra);
        }
    };
    let mut notes = Vec::new();
    if options.resume {
        crate::fsutil::refuse_dangling_link(&partial)?;
    }
    let salvaged = if !(options.resume && occupied(&partial)) {
        None
    } else {
        match salvage(&partial, &header)? {
            Salvaged::Continue(salvage) => {
                if let Some(damage) = &salvage.damage {
                    notes.push(format!(
                        "`{}` is damaged after generation {} ({damage}); resumed from there, the rest is evolved again",
                        partial.display(),
                        salvage.state.generation
                    ));
                }
                Some(*salvage)
            }
            Salvaged::StartOver { note } => {
                notes.extend(note);
                None
            }
        }
    };
    if salvaged.is_none() {
        // Nothing of it can be kept (no complete generation): start over.
        remove_if_present(&partial)?;
    }
    let evolution = Evolution::new(mfea.clone(), &evaluator, header.run_seed)?;
    let writing = if salvaged.is_some() { &next } else { &partial };
    // A resumed log keeps the encoding it started with, whatever this invocation's flag says.
    let mut recorder_options = run_recorder_options(options, &header);
    if let Some(salvage) = &salvaged {
        if salvage.compact_genes != recorder_options.compact_genes {
            notes.push(format!(
                "`{}` was started {} compact genes; resumed the same way",
                partial.display(),
                if salvage.compact_genes { "with" } else { "without" }
            ));
        }
        recorder_options.compact_genes = salvage.compact_genes;
    }
    let resumed_from = salvaged.as_ref().map(|s| s.state.generation);
    // Read before this invocation's provenance replaces it.
    let kept = kept_provenance(&job.log, &header.to_proto()?.fingerprint, resumed_from);
    let mut recorder = Recorder::create(writing, &header, &pipeline.source, &recorder_options)?;
    recorder.keep_provenance(ProvenanceFile::start(&job.log, &header, &options.placement(), kept)?);
    let mut stop = StopOnInterrupt { partial: partial.clone(), first: resumed_from.map_or(0, |g| g + 1) };
    let (_, finished) = match salvaged {
        None => execute(&evolution, None, &mut Observers(vec![&mut recorder, extra, &mut stop]))?,
        Some(Salvage { state, messages, .. }) => {
            for message in &messages {
                recorder.copy_raw(message)?;
            }
            recorder.hold_population(&state.population);
            recorder.checkpoint()?;
            std::fs::rename(&next, &partial).map_err(|cause| Error::Io {
                what: "cannot move the resumed log to",
                path: partial.clone(),
                cause,
            })?;
            recorder.renamed(&partial);
            execute(&evolution, Some(state), &mut Observers(vec![&mut recorder, extra, &mut stop]))?
        }
    };
    let summary = finish_run(recorder, job, finished, started, resumed_from)?;
    if let (Some(root), Some(_)) = (&options.tensorboard, resumed_from) {
        // The live mirror saw only this invocation's generations: the whole run from its log.
        crate::log::mirror_log(&job.log, root, Overwrite::Replace)?;
    }
    Ok(RunSummary { notes, ..summary })
}

/// The recorder's options for one run: the run's own TensorBoard folder, if mirrored.
fn run_recorder_options(options: &EvolveOptions, header: &RunHeader) -> RecorderOptions {
    RecorderOptions {
        tensorboard: options.tensorboard.as_ref().map(|root| crate::log::run_dir(root, header)),
        ..options.recorder.clone()
    }
}

/// A learner's run (a gradient learner's, mfea-dql's), which is re-run from its start rather
/// than continued (see the module docs).
struct LearnerRun<'a> {
    pipeline: &'a Pipeline,
    job: &'a RunJob,
    options: &'a EvolveOptions,
    header: &'a RunHeader,
    partial: &'a Path,
    started: Instant,
}

impl LearnerRun<'_> {
    fn run<L: Learner>(&self, learner: &L, extra: &mut dyn Observer) -> Result<RunSummary> {
        let (partial, header) = (self.partial, self.header);
        let restarted = self.options.resume && occupied(partial);
        let notes: Vec<String> = if restarted {
            refuse_foreign_partial(partial, header)?.into_iter().collect()
        } else {
            Vec::new()
        };
        remove_if_present(partial)?;
        let options = run_recorder_options(self.options, header);
        let mut recorder = Recorder::create(partial, header, &self.pipeline.source, &options)?;
        let provenance =
            ProvenanceFile::start(&self.job.log, header, &self.options.placement(), Kept::default())?;
        recorder.keep_provenance(provenance);
        let mut stop = StopOnInterrupt { partial: partial.to_path_buf(), first: 0 };
        let finished = execute(learner, None, &mut Observers(vec![&mut recorder, extra, &mut stop]))?.1;
        let summary = finish_run(recorder, self.job, finished, self.started, None)?;
        Ok(RunSummary { restarted, notes, ..summary })
    }
}

/// Closes a run's log and moves it to its final name.
fn finish_run(
    recorder: Recorder,
    job: &RunJob,
    finished: FinishedEvent,
    started: Instant,
    resumed_from: Option<u32>,
) -> Result<RunSummary> {
    recorder.finish_as(&job.log)?;
    Ok(RunSummary {
        log: job.log.clone(),
        finished,
        seconds: started.elapsed().as_secs_f64(),
        resumed_from,
        already_complete: false,
        restarted: false,
        notes: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_listing_names_each_leaf_by_its_path() {
        #[derive(serde::Serialize)]
        struct Inner {
            rmp: f64,
            hidden: Vec<usize>,
        }
        #[derive(serde::Serialize)]
        enum Kind {
            Plain,
            With(Inner),
        }
        #[derive(serde::Serialize)]
        struct Outer {
            episodes: u32,
            mfea: Inner,
            pair: (u8, u8),
            learner: Option<Inner>,
            kind: Kind,
            other: Kind,
        }
        let inner = || Inner { rmp: 0.3, hidden: vec![16, 8] };
        let value = Outer {
            episodes: 3,
            mfea: inner(),
            pair: (1, 2),
            learner: Some(inner()),
            kind: Kind::Plain,
            other: Kind::With(inner()),
        };
        let mut leaves = Vec::new();
        super::fields(String::new(), &serde_json::to_value(&value).unwrap(), &mut leaves);
        let paths: Vec<&str> = leaves.iter().map(|(p, _)| p.as_str()).collect();
        let expected = ["episodes", "kind", "learner.hidden[0]", "learner.hidden[1]", "learner.rmp"];
        assert_eq!(paths[..5], expected);
        assert_eq!(paths[5..8], ["mfea.hidden[0]", "mfea.hidden[1]", "mfea.rmp"]);
        assert_eq!(paths[8..12], ["other", "other.With.hidden[0]", "other.With.hidden[1]", "other.With.rmp"]);
        assert_eq!(paths[12..], ["pair[0]", "pair[1]"]);
        assert_eq!(leaves[8].1, "\"With\"");
        assert_eq!((leaves[1].1.as_str(), leaves[5].1.as_str()), ("\"Plain\"", "16"));
    }
}
