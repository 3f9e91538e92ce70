//! Reading a study for analysis: every log below the inputs with its replayed test returns,
//! a few at a time, each run kept as its summary ([`RunData`]), grouped by experiment
//! ([`Loaded`]); what cannot be read is named and skipped.
//!
//! Not here: what is computed from them (see `tables` and the other outputs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rayon::prelude::*;

use crate::log::{RunLog, read_header, read_log_summary};
use crate::replay::find_logs;
use crate::run_folder::EPISODES;
use crate::{Error, Result};

/// What reading one run's files gave: its log's summary and, where replayed, its test returns
/// (an error where its replay outputs were made from another log: never analysed as its own).
struct ReadRun {
    log: Result<RunLog>,
    test_returns: Result<Option<std::result::Result<TestRows, String>>>,
}

/// A run's test episodes: (task, genome, return; `None` where a non-finite value of the
/// environment ended the episode, or an outside writer left NaN or infinity).
type TestRows = Vec<(String, u64, Option<f64>)>;

impl ReadRun {
    fn of(log: &Path) -> Self {
        Self { log: read_log_summary(log), test_returns: test_returns_of(log) }
    }
}

/// The test returns replayed from `log`, if it has an `episodes.parquet` (an inner error: it
/// cannot be read). A complete set of replay outputs made from other bytes than the log's (a log
/// evolved again since) is refused, naming the command that fixes it; a table without its
/// manifest (made by hand, or by a replay that was cut off) is read as it is.
fn test_returns_of(log: &Path) -> Result<Option<std::result::Result<TestRows, String>>> {
    let dir = crate::run_folder::folder_of(log);
    if let crate::replay::OutputsState::Complete(settings) = crate::replay::outputs_state(dir) {
        crate::replay::check_made_from(log, &settings)?;
    }
    let episodes = log.with_file_name(EPISODES);
    Ok(episodes.exists().then(|| read_test_returns(&episodes)))
}

/// One run's log with its test episodes (if replayed): (task, genome, return).
pub struct RunData {
    pub log: RunLog,
    /// Only the finite returns; a run with any other is counted apart (`test_cut`).
    pub test_returns: Option<Vec<(String, u64, f64)>>,
    /// How many of its test episodes have no finite return, if any did: the run is counted
    /// apart, as a diverged one is.
    pub test_cut: Option<usize>,
    /// The input folder's label, where folders of the same pipeline are compared (their runs
    /// overlap); `None` where every input holds other runs (the shards of one study).
    pub label: Option<String>,
}

impl RunData {
    /// Whether the run's learner diverged (it ended early; its results are counted apart).
    pub fn diverged(&self) -> Option<&crate::engine::Divergence> {
        self.log.divergence()
    }

    /// Whether the run is left out of every mean and counted apart: its learner diverged, an
    /// environment's non-finite value ended it, or one ended some of its test episodes.
    pub fn counted_apart(&self) -> bool {
        self.diverged().is_some() || self.test_cut.is_some()
    }
}

/// Runs grouped by experiment, in run order.
pub struct Loaded {
    pub experiments: BTreeMap<String, Vec<RunData>>,
    /// What could not be read or is missing, one sentence each.
    pub problems: Vec<String>,
}

fn read_test_returns(path: &Path) -> std::result::Result<TestRows, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| e.to_string())?
        .build()
        .map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for batch in reader {
        use crate::replay::columns::{column, naturals, numbers, required, texts};
        let batch = batch.map_err(|e| e.to_string())?;
        let task = required("task", texts("task", column(&batch, "task")?)?)?;
        let genome = required("genome_id", naturals("genome_id", column(&batch, "genome_id")?)?)?;
        let ret = numbers("return", column(&batch, "return")?)?;
        let finite = ret.into_iter().map(|r| r.filter(|r| r.is_finite()));
        rows.extend(task.into_iter().zip(genome).zip(finite).map(|((t, g), r)| (t, g, r)));
    }
    Ok(rows)
}

/// Labels for `inputs` where they hold the same runs (two seeds or two versions of a pipeline):
/// each folder's name, made unique; `None` where no run is in two of them (shards of one study
/// merge into one).
fn labels(inputs: &[PathBuf], runs: &[(usize, String, u32)]) -> Option<Vec<String>> {
    let mut seen: BTreeMap<(&str, u32), usize> = BTreeMap::new();
    let overlap = runs.iter().any(|(input, experiment, run)| {
        seen.insert((experiment, *run), *input).is_some_and(|other| other != *input)
    });
    if !overlap {
        return None;
    }
    let mut labels: Vec<String> = Vec::new();
    for (i, input) in inputs.iter().enumerate() {
        let folder = if input.is_file() { input.parent().unwrap_or(input) } else { input };
        let name = folder
            .file_name()
            .map_or_else(|| format!("input{i}"), |n| n.to_string_lossy().replace(['@', '/', ' '], "-"));
        let name = if labels.contains(&name) { format!("{name}-{i}") } else { name };
        labels.push(name);
    }
    Some(labels)
}

/// Reads every log below `inputs`, skipping (and reporting) what cannot be read. Folders whose
/// runs overlap (the same pipeline twice) are told apart: their experiments are named
/// `experiment@folder`.
///
/// Runs stream through in experiment and run order, read a few at a time (one per thread):
/// `visit` sees each whole (every genome and evaluation, without genes or episodes), then an
/// evolutionary run keeps only its summary (generations, test returns, clock, rmp), so memory
/// grows by tens of kB per run, not by its log.
pub fn load(inputs: &[PathBuf], visit: &mut dyn FnMut(&str, &RunData) -> Result<()>) -> Result<Loaded> {
    let mut problems = Vec::new();
    let mut experiments: BTreeMap<String, Vec<RunData>> = BTreeMap::new();
    let mut logs = Vec::new();
    let mut paths_found = std::collections::HashSet::new();
    for (i, input) in inputs.iter().enumerate() {
        match find_logs(input) {
            // The same folder given twice is read once.
            Ok(found) => logs.extend(
                found
                    .into_iter()
                    .filter(|path| {
                        paths_found.insert(std::fs::canonicalize(path).unwrap_or_else(|_| path.clone()))
                    })
                    .map(|path| (i, path)),
            ),
            Err(e) => problems.push(e.to_string()),
        }
    }
    // Which run each log holds, from its /run message alone.
    let mut headers = Vec::new();
    for (input, path) in logs {
        match read_header(&path) {
            Ok(header) => headers.push((input, path, header.experiment, header.run_index)),
            Err(e) => problems.push(format!("skipped: {e}")),
        }
    }
    let keys: Vec<(usize, String, u32)> = headers.iter().map(|(i, _, e, r)| (*i, e.clone(), *r)).collect();
    let labels = labels(inputs, &keys);
    let mut order: Vec<(String, u32, usize, PathBuf)> = headers
        .into_iter()
        .map(|(input, path, experiment, run)| {
            let name = match &labels {
                Some(labels) => format!("{experiment}@{}", labels[input]),
                None => experiment,
            };
            (name, run, input, path)
        })
        .collect();
    order.sort();
    // Logs are read a few at a time in parallel (reading is most of the work), then taken in
    // order one by one, so what is kept and every message are those of a reading in order.
    let window = rayon::current_num_threads().max(1);
    for chunk in order.chunks(window) {
        let read: Vec<ReadRun> = chunk.par_iter().map(|(_, _, _, path)| ReadRun::of(path)).collect();
        for ((name, run_index, input, path), read) in chunk.iter().zip(read) {
            // An experiment gets its entry with its first readable run only: every entry has one.
            let already = experiments
                .get(name)
                .is_some_and(|runs: &Vec<RunData>| runs.iter().any(|r| r.log.header.run_index == *run_index));
            if already {
                problems.push(format!(
                    "skipped `{}`: run {run_index} of {name} was already read from another log in the same folder",
                    path.display(),
                ));
                continue;
            }
            let log = match read.log {
                Ok(log) => log,
                Err(e) => {
                    problems.push(format!("skipped: {e}"));
                    continue;
                }
            };
            if let Some(divergence) = log.divergence() {
                problems.push(format!(
                    "`{}`: the learner of {} {divergence}; the run is counted apart (as diverged) in every table",
                    path.display(),
                    log.header.task_names().get(divergence.task).map_or("?", String::as_str),
                ));
            }
            if !log.is_complete() {
                problems.push(format!(
                    "`{}`: the run did not finish; its generations are analysed, it has no test returns",
                    path.display()
                ));
            }
            let episodes = path.with_file_name(EPISODES);
            let (test_returns, test_cut) = match read.test_returns? {
                Some(Ok(rows)) => {
                    let cut = rows.iter().filter(|(_, _, r)| r.is_none()).count();
                    if cut > 0 {
                        problems.push(format!(
                            "`{}`: {cut} of its test episodes have no finite return (a value of the environment that is not finite ended them); the run is counted apart (as diverged) in every table",
                            episodes.display()
                        ));
                    }
                    let finite = rows.into_iter().filter_map(|(t, g, r)| Some((t, g, r?))).collect();
                    (Some(finite), (cut > 0).then_some(cut))
                }
                Some(Err(e)) => {
                    problems.push(format!("skipped `{}`: {e}", episodes.display()));
                    (None, None)
                }
                // A function task has no episodes: its log is all there is to analyse.
                None if log.header.tasks.iter().any(|t| !t.has_episodes()) => (None, None),
                None => {
                    problems
                        .push(format!("`{}` has no replay outputs (run `mfea-rl replay`)", path.display()));
                    (None, None)
                }
            };
            let label = labels.as_ref().map(|l| l[*input].clone());
            let mut run = RunData { log, test_returns, test_cut, label };
            visit(name, &run)?;
            // A learner's curves are drawn from its evaluations; an evolutionary run's summary
            // is its generations.
            if run.log.header.settings.gradient().is_none() {
                run.log.genomes = Vec::new();
                run.log.evaluations = Vec::new();
                run.log.matings = Vec::new();
            }
            experiments.entry(name.clone()).or_default().push(run);
        }
    }
    if experiments.is_empty() {
        let listed: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        return Err(Error::NothingToDo {
            path: PathBuf::from(listed.join(", ")),
            what: "no readable evolve log (see the messages above)",
        })
        .inspect_err(|_| problems.iter().for_each(|p| eprintln!("warning: {p}")));
    }
    for (name, runs) in experiments.iter_mut() {
        let expected = runs[0].log.header.settings.runs;
        let missing: Vec<String> = (0..expected)
            .filter(|i| !runs.iter().any(|r| r.log.header.run_index == *i))
            .map(|i| i.to_string())
            .collect();
        let what = match missing.len() {
            0 => continue,
            1 => format!("run {} of the {expected} is missing", missing[0]),
            _ => format!("runs {} of the {expected} are missing", missing.join(", ")),
        };
        problems.push(format!("experiment {name}: {what}"));
    }
    Ok(Loaded { experiments, problems })
}
