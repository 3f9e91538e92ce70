//! The analyse stage: reads a pipeline's logs and replay outputs (one folder or several, e.g.
//! the shards of a split run) and writes, into the analysis folder:
//!
//! - `tables.md` (every table, what is missing, what could not be read), and per table a CSV
//!   (`test-returns.csv`, `table2.csv`, `table3-<experiment>.csv`) and for the paper's tables
//!   LaTeX (`table2.tex`, `table3-<experiment>.tex`);
//! - `transfer-<experiment>.csv` and `.svg`: effective crossovers per ordered task pair (row =
//!   the donor's task, column = the receiver's), per run and over all runs;
//! - `convergence-<experiment>.csv` and `.svg`: best fitness per task against evaluations spent,
//!   mean and std over runs;
//! - where experiments evolve the same tasks under different algorithms: `algorithms.csv`
//!   (test return, evaluations to 90 % / 99 %, wall time), `algorithms-<experiment>.svg`
//!   (convergence, one line per algorithm) and `gap.csv` (the share of the gap
//!   to evolving alone each recovers), see `compare`; for MFEA-II and A-MFEA experiments
//!   `rmp-<experiment>.csv` and `.svg` (learned rmp over generations) and
//!   `rmp-final-<experiment>-layer<l>.svg`;
//! - `lineage.parquet` (every genome with parents, operator, generation, skill factor and
//!   fitness) and `ancestry.csv` (for each best policy, its ancestors counted by task).
//!
//! - `report.html`: all of the above on one page, with each experiment's best policies (their
//!   lineage graphs and an animated test episode), see `report`.
//!
//! Logs stream through a few at a time, one per thread (see [`load`]): memory holds each run's
//! summary, not its log. A file that cannot be read is named in `tables.md` and on standard error, and skipped;
//! runs without replay outputs are analysed without test returns. Not here: running anything.

mod ancestry;
mod compare;
mod folder;
mod learning;
mod lineage;
mod machine;
mod report;
mod stats;
mod svg;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use rayon::prelude::*;

pub use ancestry::{Ancestor, Ancestry, CrossTaskMating, final_bests};
pub use folder::MANIFEST_FORMAT;

/// Refuses an output folder an analysis may not write into (see [`analyse`]): a file, or a
/// folder holding other files than an earlier analysis, unless `force`. Reads only, so that a
/// command can check before it does any work.
pub(crate) fn check_output_folder(dir: &Path, force: bool) -> Result<()> {
    folder::prepare(dir, force).map(drop)
}
pub use stats::{Cell, Kind, MachineColumn, Stats, Table, Value};

use report::Report;

use crate::config::AlgorithmSettings;
use crate::env::TaskSpec;
use crate::fsutil::{ClosedFile, Overwrite};
use crate::log::{RunLog, read_header, read_log_summary};
use crate::mfea::MfeaSettings;
use crate::replay::find_logs;
use crate::run_folder::EPISODES;
use crate::run_folder::analysis as files;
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

/// Test returns of `task` in an experiment: pooled over all runs' episodes, and the spread of
/// the per-run means (what the paper's tables report as std).
#[derive(Debug, Clone, Copy)]
struct TestReturns {
    pooled: Option<Stats>,
    run_means: Option<Stats>,
    /// Runs left out because their learner diverged.
    diverged: usize,
}

impl TestReturns {
    /// Over the runs that did not diverge; the others are counted in `diverged`.
    fn of(runs: &[RunData], task: &str) -> Self {
        let mut pooled = Vec::new();
        let mut means = Vec::new();
        let diverged = runs.iter().filter(|r| r.counted_apart()).count();
        for run in runs.iter().filter(|r| !r.counted_apart()) {
            if let Some(rows) = &run.test_returns {
                let values: Vec<f64> =
                    rows.iter().filter(|(t, _, _)| t == task).map(|(_, _, r)| *r).collect();
                if let Some(s) = Stats::of(&values) {
                    means.push(s.mean);
                }
                pooled.extend(values);
            }
        }
        Self { pooled: Stats::of(&pooled), run_means: Stats::of(&means), diverged }
    }

    /// The runs counted, and apart from them those that diverged.
    fn runs(&self) -> Cell {
        Cell::Runs { counted: self.run_means.map_or(0, |s| s.n), diverged: self.diverged }
    }

    fn episodes(&self) -> Cell {
        Cell::count(self.pooled.map_or(0, |s| s.n))
    }

    /// `mean ± pooled std`.
    fn cell(&self) -> Cell {
        Cell::MeanStd(self.pooled)
    }

    /// The std of the run means.
    fn spread(&self) -> Cell {
        Cell::maybe_number(self.run_means.map(|s| s.std), 2)
    }
}

fn env_of(task: &str) -> &str {
    task.split([':', '(']).next().unwrap_or(task)
}

/// Table of every experiment's test returns, and the paper's Tables II and III.
pub fn tables(loaded: &Loaded) -> (Table, Table, Vec<(String, Table)>) {
    let mut all = Table::new(
        "Test return per experiment and task (mean ± std over all runs' test episodes; std of the per-run means; every std divides by n)",
        &[
            ("experiment", "experiment"),
            ("task", "task"),
            ("K", "k"),
            ("runs", "runs"),
            ("test episodes", "test_episodes"),
            ("test return", "test_return"),
            ("std of run means", "test_return_std_of_run_means"),
            ("final training best", "final_training_best"),
        ],
    );
    for (name, runs) in loaded.experiments.iter().filter(|(_, runs)| has_episodes(runs)) {
        let tasks = runs[0].log.header.task_names();
        for (k, task) in tasks.iter().enumerate() {
            let returns = TestReturns::of(runs, task);
            let training: Vec<f64> = runs
                .iter()
                .filter(|r| !r.counted_apart())
                .filter_map(|r| r.log.generations.last().map(|g| g.best[k].fitness))
                .collect();
            all.push(vec![
                Cell::text(name),
                Cell::text(task),
                Cell::count(tasks.len()),
                returns.runs(),
                returns.episodes(),
                returns.cell(),
                returns.spread(),
                Cell::MeanStd(Stats::of(&training)),
            ]);
        }
    }
    // Table II: a task alone (K = 1) against the same task evolved with the other configurations
    // of its environment (K > 1, one environment).
    let mut table2 = Table::new(
        "Table II: each task alone (K = 1) and with the other configurations of its environment \
         (test return: mean ± pooled std; std of run means; every std divides by n)",
        &[
            ("task", "task"),
            ("experiment alone", "experiment_alone"),
            ("algorithm alone", "algorithm_alone"),
            ("alone (K = 1)", "alone"),
            ("std of run means", "alone_std_of_run_means"),
            ("runs", "alone_runs"),
            ("together", "together"),
            ("std of run means", "together_std_of_run_means"),
            ("runs", "together_runs"),
            ("experiment together", "experiment_together"),
            ("algorithm together", "algorithm_together"),
        ],
    );
    let single_env = |runs: &[RunData]| {
        let tasks = runs[0].log.header.task_names();
        tasks.len() > 1 && tasks.iter().all(|t| env_of(t) == env_of(&tasks[0]))
    };
    let algorithm = |runs: &[RunData]| Cell::text(runs[0].log.header.settings.algorithm_name());
    for (name, runs) in loaded.experiments.iter().filter(|(_, runs)| has_episodes(runs)) {
        let tasks = runs[0].log.header.task_names();
        if tasks.len() != 1 {
            continue;
        }
        let task = &tasks[0];
        let alone = TestReturns::of(runs, task);
        let together = loaded.experiments.iter().find(|(_, r)| {
            single_env(r) && r[0].label == runs[0].label && r[0].log.header.task_names().contains(task)
        });
        let (with_family, family, family_algorithm) = match together {
            Some((n, r)) => (TestReturns::of(r, task), Cell::text(n), algorithm(r)),
            None => (
                TestReturns { pooled: None, run_means: None, diverged: 0 },
                Cell::Text(None),
                Cell::Text(None),
            ),
        };
        table2.push(vec![
            Cell::text(task),
            Cell::text(name),
            algorithm(runs),
            alone.cell(),
            alone.spread(),
            alone.runs(),
            with_family.cell(),
            with_family.spread(),
            with_family.runs(),
            family,
            family_algorithm,
        ]);
    }
    // Table III: experiments spanning several environments.
    let mut table3 = Vec::new();
    for (name, runs) in &loaded.experiments {
        let tasks = runs[0].log.header.task_names();
        let envs: std::collections::BTreeSet<&str> = tasks.iter().map(|t| env_of(t)).collect();
        if envs.len() < 2 || !has_episodes(runs) {
            continue;
        }
        let settings = &runs[0].log.header.settings;
        // Only the evolutionary algorithms evolve; the learners train, mfea-dql does both.
        let how = match &settings.algorithm {
            AlgorithmSettings::Gradient(_) => "trained together",
            AlgorithmSettings::Hybrid { .. } => "evolved and trained together",
            AlgorithmSettings::Evolution(_) => "evolved together",
        };
        let mut table = Table::new(
            format!(
                "Table III: {name}, {} tasks of {} environments {how} by {} (test return: mean ± pooled std; std of run means; every std divides by n)",
                tasks.len(),
                envs.len(),
                settings.algorithm_name()
            ),
            &[
                ("task", "task"),
                ("test return", "test_return"),
                ("std of run means", "test_return_std_of_run_means"),
                ("runs", "runs"),
            ],
        );
        for task in &tasks {
            let returns = TestReturns::of(runs, task);
            table.push(vec![Cell::text(task), returns.cell(), returns.spread(), returns.runs()]);
        }
        table3.push((name.clone(), table));
    }
    (all, table2, table3)
}

/// Whether an experiment's tasks have episodes (environments), not functions.
fn has_episodes(runs: &[RunData]) -> bool {
    runs[0].log.header.tasks.iter().all(TaskSpec::has_episodes)
}

/// The function tasks' results: per experiment and task, the best objective each run ended
/// with (the negated final best fitness), and against the same task evolved alone (an
/// experiment of that one task, same folder label) a two-sided Wilcoxon rank-sum test.
pub(crate) fn function_table(loaded: &Loaded) -> Table {
    let mut table = Table::new(
        "Function tasks: the best objective each run ended with (lower is better; mean and std over runs, \
         the std dividing by n), and against the task alone (two-sided Wilcoxon rank-sum p, normal \
         approximation with ties corrected)",
        &[
            ("experiment", "experiment"),
            ("algorithm", "algorithm"),
            ("task", "task"),
            ("function", "function"),
            ("runs", "runs"),
            ("evaluations per run", "evaluations_per_run"),
            ("mean", "objective_mean"),
            ("std", "objective_std"),
            ("median", "objective_median"),
            ("best", "objective_best"),
            ("worst", "objective_worst"),
            ("alone", "experiment_alone"),
            ("mean alone", "objective_mean_alone"),
            ("p (rank-sum)", "rank_sum_p"),
        ],
    );
    let finals = |runs: &[RunData], k: usize| -> Vec<f64> {
        runs.iter().filter_map(|r| r.log.generations.last().map(|g| -g.best[k].fitness)).collect()
    };
    for (name, runs) in loaded.experiments.iter().filter(|(_, runs)| !has_episodes(runs)) {
        let header = &runs[0].log.header;
        for (k, task) in header.tasks.iter().enumerate() {
            let objectives = finals(runs, k);
            let alone = loaded.experiments.iter().find(|(other, r)| {
                *other != name && r[0].label == runs[0].label && r[0].log.header.task_names() == [task.name()]
            });
            let alone_objectives = alone.map(|(_, r)| finals(r, 0));
            let evaluations: Vec<f64> =
                runs.iter().filter_map(|r| r.log.generations.last()).map(|g| g.evaluations as f64).collect();
            let ordered = stats::sorted(&objectives);
            let summary = Stats::of(&objectives);
            table.push(vec![
                Cell::text(name),
                Cell::text(header.settings.algorithm_name()),
                Cell::text(task.name()),
                Cell::Text(task.function_task().map(|f| format!("{} {}", f.function.name(), f.dim))),
                Cell::count(objectives.len()),
                Cell::maybe_number(Stats::of(&evaluations).map(|s| s.mean), 0),
                Cell::maybe_number(summary.map(|s| s.mean), 4),
                Cell::maybe_number(summary.map(|s| s.std), 4),
                Cell::maybe_number(stats::median(&ordered), 4),
                Cell::maybe_number(ordered.first().copied(), 4),
                Cell::maybe_number(ordered.last().copied(), 4),
                Cell::Text(alone.map(|(other, _)| other.clone())),
                Cell::maybe_number(alone_objectives.as_deref().and_then(Stats::of).map(|s| s.mean), 4),
                Cell::maybe_number(alone_objectives.and_then(|a| stats::rank_sum_p(&objectives, &a)), 4),
            ]);
        }
    }
    table
}

/// The function tasks' results run by run: what [`function_table`] summarises.
pub(crate) fn function_runs(loaded: &Loaded) -> Table {
    let mut table = Table::new(
        "Function tasks, run by run: the best objective each run ended with",
        &[
            ("experiment", "experiment"),
            ("algorithm", "algorithm"),
            ("run", "run"),
            ("task", "task"),
            ("best objective", "objective"),
            ("genome", "genome_id"),
            ("evaluations", "evaluations"),
            ("wall seconds", "wall_seconds"),
        ],
    );
    for (name, runs) in loaded.experiments.iter().filter(|(_, runs)| !has_episodes(runs)) {
        for run in runs {
            let (header, Some(last)) = (&run.log.header, run.log.generations.last()) else { continue };
            for (task, best) in header.tasks.iter().zip(&last.best) {
                table.push(vec![
                    Cell::text(name),
                    Cell::text(header.settings.algorithm_name()),
                    Cell::count(header.run_index),
                    Cell::text(task.name()),
                    Cell::number(-best.fitness, 4),
                    Cell::count(best.genome_id),
                    Cell::count(last.evaluations),
                    Cell::maybe_number(run.log.wall_seconds, 2),
                ]);
            }
        }
    }
    table
}

/// Effective-crossover counts: per run, and summed over runs.
pub fn transfer(runs: &[RunData]) -> (Table, Vec<Vec<f64>>) {
    let tasks = runs[0].log.header.task_names();
    let k = tasks.len();
    let mut table = Table::new(
        "Effective crossovers (row = donor's task, column = receiver's task)",
        &[
            ("scope", "scope"),
            ("donor", "donor"),
            ("receiver", "receiver"),
            ("attempts", "attempts"),
            ("effective", "effective"),
            ("percent", "effective_percent"),
        ],
    );
    let (mut attempts, mut effective) = (vec![0u64; k * k], vec![0u64; k * k]);
    let percent = |e: u64, a: u64| if a == 0 { f64::NAN } else { 100.0 * e as f64 / a as f64 };
    let push = |table: &mut Table, scope: &str, a: &[u64], e: &[u64]| {
        for donor in 0..k {
            for receiver in 0..k {
                let i = donor * k + receiver;
                table.push(vec![
                    Cell::text(scope),
                    Cell::text(&tasks[donor]),
                    Cell::text(&tasks[receiver]),
                    Cell::count(a[i]),
                    Cell::count(e[i]),
                    Cell::percent(Some(percent(e[i], a[i])), 2, false),
                ]);
            }
        }
    };
    for run in runs {
        if let Some(last) = run.log.generations.last() {
            push(
                &mut table,
                &crate::run_folder::run_dir_name(run.log.header.run_index),
                &last.transfer.attempts,
                &last.transfer.effective,
            );
            for i in 0..k * k {
                attempts[i] += last.transfer.attempts[i];
                effective[i] += last.transfer.effective[i];
            }
        }
    }
    push(&mut table, "all", &attempts, &effective);
    let matrix = (0..k)
        .map(|d| (0..k).map(|r| percent(effective[d * k + r], attempts[d * k + r])).collect())
        .collect();
    (table, matrix)
}

/// Best fitness per task at each generation: (evaluations, per task (mean, std)) over runs.
/// The x axis of convergence curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    Evaluations,
    /// log10 of the env steps spent: evolution and gradient learners on one axis (their
    /// budgets differ by orders of magnitude).
    LogEnvSteps,
    /// Wall seconds into the run (the log's clock records).
    Seconds,
}

/// Best fitness per task and generation over the runs (the table), and the curves on `axis`.
pub fn convergence(runs: &[RunData], axis: Axis) -> (Table, Vec<svg::Series>) {
    let tasks = runs[0].log.header.task_names();
    let generations = runs.iter().map(|r| r.log.generations.len()).min().unwrap_or(0);
    let mut table = Table::new(
        "Best fitness per task against evaluations and env steps (mean and std over runs; std divides by n)",
        &[
            ("generation", "generation"),
            ("evaluations", "evaluations"),
            ("task", "task"),
            ("mean", "best_fitness_mean"),
            ("std", "best_fitness_std"),
            ("runs", "runs"),
            ("env steps", "env_steps"),
        ],
    );
    let mut series: Vec<svg::Series> = tasks
        .iter()
        .map(|t| svg::Series { label: t.clone(), x: Vec::new(), mean: Vec::new(), std: Vec::new() })
        .collect();
    for g in 0..generations {
        let mean_over_runs = |of: fn(&crate::engine::GenerationRecord) -> u64| {
            Stats::of(&runs.iter().map(|r| of(&r.log.generations[g]) as f64).collect::<Vec<_>>())
                .map_or(0.0, |s| s.mean)
        };
        let (evaluations, env_steps) = (mean_over_runs(|r| r.evaluations), mean_over_runs(|r| r.env_steps));
        for (k, task) in tasks.iter().enumerate() {
            // A best that is not finite (every genome of a task met a non-finite value of the
            // environment, which ended the run) is no point of the curve.
            let values: Vec<f64> =
                runs.iter().map(|r| r.log.generations[g].best[k].fitness).filter(|f| f.is_finite()).collect();
            let Some(s) = Stats::of(&values) else { continue };
            let x = match axis {
                Axis::Evaluations => evaluations,
                Axis::LogEnvSteps => env_steps.max(1.0).log10(),
                Axis::Seconds => {
                    let seconds: Vec<f64> =
                        runs.iter().filter_map(|r| r.log.clock.get(g).map(|c| c.seconds)).collect();
                    Stats::of(&seconds).map_or(f64::NAN, |s| s.mean)
                }
            };
            table.push(vec![
                Cell::count(g),
                Cell::number(evaluations, 0),
                Cell::text(task),
                Cell::number(s.mean, 4),
                Cell::number(s.std, 4),
                Cell::count(s.n),
                Cell::number(env_steps, 0),
            ]);
            // Without a clock a generation has no place on the seconds axis.
            if x.is_finite() {
                series[k].x.push(x);
                series[k].mean.push(s.mean);
                series[k].std.push(s.std);
            }
        }
    }
    (table, series)
}

/// What the analysis writes, as it writes it: the files, `tables.md` and `report.html`.
struct Outputs<'a> {
    dir: &'a Path,
    written: Vec<PathBuf>,
    /// Every file written so far, each complete under its temporary name: published together
    /// once the whole analysis is done ([`Outputs::publish`]), so a failure or a collision
    /// leaves the folder as it was.
    pending: Vec<ClosedFile>,
    md: String,
    report: Report,
}

impl Outputs<'_> {
    /// Notes `path` as one of this analysis's outputs, refusing a second output of the same name
    /// (names made from two experiments' names can meet: `x`'s final-rmp figure and `final-x-layer0`'s
    /// rmp figure), which would otherwise replace the first without a word.
    fn claim(&mut self, path: PathBuf) -> Result<PathBuf> {
        if self.written.contains(&path) {
            return Err(Error::OutputCollision { path });
        }
        self.written.push(path.clone());
        Ok(path)
    }

    /// Writes `text` for `dir/name` (published with the rest) and notes the file.
    fn file(&mut self, name: &str, text: &str) -> Result<()> {
        let path = self.claim(self.dir.join(name))?;
        self.pending.push(crate::fsutil::write_closed(&path, text.as_bytes(), Overwrite::Replace)?);
        Ok(())
    }

    /// Moves every file written into place, in the order written.
    fn publish(&mut self) -> Result<()> {
        self.pending.drain(..).try_for_each(ClosedFile::commit)
    }

    /// A table's machine columns as `csv` and as Parquet beside it (`.parquet` for `.csv`).
    /// `kind` names the table in the Parquet schema's tag (`schemas/analysis-tables.md`).
    fn data(&mut self, csv: &str, kind: &str, table: &Table) -> Result<()> {
        self.file(csv, &table.csv())?;
        let stem = csv.strip_suffix(".csv").expect("a table's file name ends in .csv");
        let path = self.claim(self.dir.join(format!("{stem}.parquet")))?;
        self.pending.push(machine::write_parquet(&path, table, &machine::tag(kind))?);
        Ok(())
    }

    /// A table into `tables.md` and the report, as data (CSV and Parquet), and LaTeX as `tex`.
    fn table(&mut self, table: &Table, (csv, kind): (&str, &str), tex: Option<&str>) -> Result<()> {
        self.md.push('\n');
        self.md.push_str(&table.markdown());
        self.report.table(table);
        self.data(csv, kind, table)?;
        if let Some(tex) = tex {
            self.file(tex, &table.latex())?;
        }
        Ok(())
    }

    /// A figure as its own file and inline in the report.
    fn figure(&mut self, name: &str, svg: &str) -> Result<()> {
        self.file(name, svg)?;
        self.report.figure(svg, name);
        Ok(())
    }
}

/// What an analysis wrote and what it found wrong.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub written: Vec<PathBuf>,
    pub problems: Vec<String>,
    pub runs: usize,
}

/// The report's largest lineage graph (the newest generations of a larger ancestry).
const REPORT_LINEAGE_NODES: usize = 250;

/// How `analyse` treats its output folder.
#[derive(Debug, Clone, Default)]
pub struct AnalyseOptions {
    /// Write into a folder that holds other files than an earlier analysis (leaving them as
    /// they are) instead of refusing it.
    pub force: bool,
}

/// Analyses every log below `inputs` into `out_dir`. The folder then holds this analysis alone:
/// an earlier analysis's files are replaced, or removed where this one does not write them
/// (`analysis.json` lists them); a folder holding anything else is refused unless forced.
pub fn analyse(inputs: &[PathBuf], out_dir: &Path, options: &AnalyseOptions) -> Result<Analysis> {
    let earlier = folder::prepare(out_dir, options.force)?;
    // Gone again if the analysis fails (the folders it made, while still empty).
    let folders = crate::fsutil::NewFolders::create(out_dir)?;
    // What a killed analyse left: its temporaries (the analysis files themselves are replaced).
    crate::fsutil::remove_stale_temporaries(out_dir)?;
    // What needs every genome is done as each run streams by: its lineage rows, and for the
    // first run of each experiment the ancestry of its best policies, which the report draws.
    let mut lineage = lineage::LineageWriter::create(&out_dir.join(files::LINEAGE))?;
    let mut bests: BTreeMap<String, Vec<Ancestry>> = BTreeMap::new();
    let loaded = load(inputs, &mut |name, run| {
        let traced = lineage.add(name, run)?;
        bests.entry(name.to_string()).or_insert(traced);
        Ok(())
    })?;
    let pipelines: std::collections::BTreeSet<&str> =
        loaded.experiments.values().map(|r| r[0].log.header.pipeline.as_str()).collect();
    let title = format!("mfea-rl analysis: {}", pipelines.into_iter().collect::<Vec<_>>().join(", "));
    let mut out = Outputs {
        dir: out_dir,
        written: Vec::new(),
        pending: Vec::new(),
        md: String::from("# Analysis\n\n"),
        report: Report::new(title),
    };
    let inputs_text = inputs.iter().map(|p| format!("`{}`", p.display())).collect::<Vec<_>>().join(", ");
    out.md.push_str(&format!("Inputs: {inputs_text}.\n"));
    out.report.heading(2, "Study");
    out.report.paragraph(&format!("Inputs: {}.", inputs_text.replace('`', "")));
    out.report.table(&settings_table(&loaded));

    let (all, table2, table3) = tables(&loaded);
    let functions = function_table(&loaded);
    if !functions.rows.is_empty() {
        out.report.heading(2, "Function tasks");
        out.table(&functions, (files::FUNCTIONS, "functions"), None)?;
        out.data(files::FUNCTION_RUNS, "function-runs", &function_runs(&loaded))?;
    }
    // A study of function tasks alone has no test returns to show.
    if !all.rows.is_empty() || functions.rows.is_empty() {
        out.report.heading(2, "Test returns");
        out.table(&all, (files::TEST_RETURNS, "test-returns"), None)?;
    }
    if !table2.rows.is_empty() {
        out.table(&table2, (files::TABLE2.0, "table2"), Some(files::TABLE2.1))?;
    }
    for (name, table) in &table3 {
        let (csv, tex) = files::table3(name);
        out.table(table, (&csv, "table3"), Some(&tex))?;
    }
    let groups = compare::groups(&loaded.experiments);
    if !groups.is_empty() {
        out.report.heading(2, "Algorithms compared");
        let (algorithms, gap) = (compare::table(&groups), compare::gap_table(&groups, &loaded.experiments));
        out.table(&algorithms, (files::ALGORITHMS, "algorithms"), None)?;
        for group in &groups {
            for (file, figure) in compare::convergence_figures(group) {
                out.figure(&file, &figure)?;
            }
        }
        if !gap.rows.is_empty() {
            out.table(&gap, (files::GAP, "gap"), None)?;
        }
    }
    let transfer_learning = learning::comparisons(&loaded.experiments);
    if !transfer_learning.is_empty() {
        out.report.heading(2, "Transfer learning by gradient");
        out.table(&learning::table(&transfer_learning), (files::TL_METRICS, "tl-metrics"), None)?;
        for (task, [by_steps, by_seconds]) in learning::figures(&transfer_learning, &loaded.experiments) {
            let panels = [
                svg::Panel { label: "against env steps (log10)".into(), lines: &by_steps },
                svg::Panel { label: "against wall seconds".into(), lines: &by_seconds },
            ];
            let figure = svg::compared_panels(
                &format!("{task}: evolved, learned from scratch and from copied layers"),
                "env steps (log10) or seconds",
                "mean return",
                &panels,
            );
            out.figure(&files::tl_figure(&task), &figure)?;
        }
    }
    let injections = compare::injections(&loaded.experiments);
    if !injections.rows.is_empty() {
        out.report.heading(2, "Evolution and gradient learning together");
        out.table(&injections, (files::INJECTIONS, "injections"), None)?;
    }
    for (name, runs) in &loaded.experiments {
        let tasks = runs[0].log.header.task_names();
        out.report.heading(2, &format!("Experiment {name}"));
        if let Some((table, series, finals)) = compare::rmp(runs) {
            out.data(&files::rmp_csv(name), "rmp", &table)?;
            for (file, figure) in compare::rmp_figures(name, &tasks, &series, &finals) {
                out.figure(&file, &figure)?;
            }
        }
        // Crossover transfer exists only between evolved genomes.
        if tasks.len() > 1 && runs[0].log.header.settings.gradient().is_none() {
            let (table, matrix) = transfer(runs);
            out.data(&files::transfer_csv(name), "transfer", &table)?;
            let title = format!("{name}: effective crossover % ({} runs)", runs.len());
            let figure =
                svg::heat_map(&title, &tasks, &matrix, ("donor's task", "receiver's task"), "no crossover");
            out.figure(&files::transfer_svg(name), &figure)?;
        }
        let (table, series) = convergence(runs, Axis::Evaluations);
        out.data(&files::convergence_csv(name), "convergence", &table)?;
        let title = format!("{name}: best fitness per task ({} runs)", runs.len());
        out.figure(
            &files::convergence_svg(name),
            &svg::line_panels(&title, "evaluations", "best fitness (mean return)", &series),
        )?;
        best_policies(&mut out.report, &runs[0], &bests[name]);
    }
    let (lineage, ancestry) = lineage.finish()?;
    out.claim(out_dir.join(files::LINEAGE))?;
    out.pending.push(lineage);
    out.data(files::ANCESTRY, "ancestry", &ancestry)?;
    out.md.push_str("\n## Transfer, convergence and lineage\n\nPer experiment: `transfer-<experiment>.csv/.svg` (evolved, K > 1), `convergence-<experiment>.csv/.svg`, `rmp-<experiment>.csv/.svg` (MFEA-II, A-MFEA); per comparison group `algorithms-<group>.svg` (and `algorithms-<group>-seconds.svg` where a gradient learner or mfea-dql takes part); `injections.csv` for mfea-dql; per target task of a dql-transfer experiment `tl-<task>.svg` and the rows of `tl-metrics.csv`; `lineage.parquet` and `ancestry.csv` for all; `report.html`, every table and figure on one page. Every CSV has a Parquet twin with the same columns, one plain number per cell (`schemas/analysis-tables.md`); `analysis.json` lists every file.\n");
    out.md.push_str("\n## Problems\n\n");
    out.report.heading(2, "Problems");
    if loaded.problems.is_empty() {
        out.md.push_str("None: every log was read and every run replayed.\n");
        out.report.paragraph("None: every log was read and every run replayed.");
    }
    for p in &loaded.problems {
        out.md.push_str(&format!("- {p}\n"));
    }
    out.report.list(&loaded.problems);
    let md = std::mem::take(&mut out.md);
    out.file(files::TABLES, &md)?;
    let html = out.report.html();
    out.file(files::REPORT, &html)?;
    let runs = loaded.experiments.values().map(Vec::len).sum();
    out.publish()?;
    folder::finish(out_dir, earlier, inputs, runs, &loaded.problems, &out.written)?;
    out.claim(out_dir.join(files::MANIFEST))?;
    folders.keep();
    Ok(Analysis { written: out.written, problems: loaded.problems, runs })
}

/// Each experiment's settings, one row each.
fn settings_table(loaded: &Loaded) -> Table {
    let mut table = Table::new(
        "Experiments",
        &[
            ("experiment", "experiment"),
            ("algorithm", "algorithm"),
            ("tasks", "tasks"),
            ("runs read", "runs_read"),
            ("budget", "budget"),
            ("evaluation", "evaluation"),
            ("hidden", "hidden"),
            ("seed", "seed"),
        ],
    );
    for (name, runs) in &loaded.experiments {
        let h = &runs[0].log.header;
        let s = &h.settings;
        let evaluation = match h.tasks.iter().all(TaskSpec::has_episodes) {
            true => format!("{} episodes of at most {} steps", s.episodes, s.max_steps),
            false => "the objective".to_string(),
        };
        table.push(vec![
            Cell::text(name),
            Cell::text(s.algorithm_name()),
            Cell::text(h.task_names().join(", ")),
            Cell::text(format!("{} of {}", runs.len(), s.runs)),
            Cell::text(budget(&s.algorithm, h.tasks.len())),
            Cell::text(evaluation),
            Cell::text(format!("{:?}", s.hidden)),
            Cell::count(h.root_seed),
        ]);
    }
    table
}

/// What a run of `algorithm` may spend, in its own family's settings.
fn budget(algorithm: &AlgorithmSettings, tasks: usize) -> String {
    let evolution = |mfea: &MfeaSettings| match mfea.max_evaluations {
        Some(evaluations) => format!("population {}, {evaluations} evaluations", mfea.population),
        None => format!("population {}, {} generations", mfea.population, mfea.generations),
    };
    match algorithm {
        AlgorithmSettings::Evolution(mfea) => evolution(mfea),
        AlgorithmSettings::Hybrid { mfea, hybrid } => format!(
            "{}; learners: {} updates a generation, refine {}, migration every {}",
            evolution(mfea),
            hybrid.updates_per_generation,
            hybrid.refine,
            hybrid.migration_period
        ),
        AlgorithmSettings::Gradient(gradient) => {
            let steps: Vec<String> = gradient.phases(tasks).iter().map(|p| p.steps.to_string()).collect();
            let steps = match gradient.algorithm {
                crate::learn::GradientAlgorithm::Multitask(_) => {
                    format!("{} steps per task at once", steps[0])
                }
                _ if steps.len() == 1 => format!("{} steps", steps[0]),
                _ => format!("{} steps, source first", steps.join(" + ")),
            };
            format!("{steps}, evaluated every {}", gradient.training.eval_every)
        }
    }
}

/// The final best policy of each task of `run` (whose ancestries are `bests`): its lineage graph
/// and its first test episode.
fn best_policies(report: &mut Report, run: &RunData, bests: &[Ancestry]) {
    let log = &run.log;
    if bests.is_empty() {
        return;
    }
    report.heading(3, &format!("Best policies of run {}", log.header.run_index));
    let trajectories = log.path.with_file_name(crate::run_folder::TRAJECTORIES);
    for (task, ancestry) in log.header.tasks.iter().zip(bests) {
        let (name, genome) = (task.name(), ancestry.genome_id);
        let lineage = ancestry.svg(&format!("{name}: ancestry of genome {genome}"), REPORT_LINEAGE_NODES);
        let caption =
            format!("lineage of genome {genome} (mfea-rl lineage {} --genome {genome})", log.path.display());
        let mut figures = vec![(lineage, caption)];
        let episode = match (task.env(), trajectories.exists()) {
            (None, _) if !task.has_episodes() => Err("a function task has no episodes".to_string()),
            (None, _) => Err("a Gymnasium task: not drawn".to_string()),
            (_, false) => Err("not replayed: no trajectories.parquet".to_string()),
            (Some(env), true) => {
                let choice = crate::replay::EpisodeChoice {
                    task: Some(name.clone()),
                    genome: Some(genome),
                    episode: 0,
                };
                crate::replay::read_episode(&trajectories, &choice)
                    .and_then(|e| crate::render::animate(env, &format!("{name}, genome {genome}"), &e.frames))
                    .map_err(|e| e.to_string())
            }
        };
        match episode {
            Ok(svg) => figures.push((svg, format!("test episode 0 of genome {genome} on {name}"))),
            Err(why) => report.paragraph(&format!("{name}: no animation ({why}).")),
        }
        report.row(&figures);
    }
}
