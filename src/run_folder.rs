//! Where every file of a study lives, named once: a pipeline's output folder holds a folder per
//! experiment with a folder per run (`<experiment>/run-<n>/`: the log, the replay outputs, the
//! lock), and the analysis (`analysis/`). The stages, the tests and the documents in `schemas/`
//! use these names; changing one changes the format.
//!
//! Not here: writing the files (see `fsutil` and the stages) or what is in them (see `schemas/`).

use std::path::{Path, PathBuf};

/// The run's log.
pub const LOG: &str = "evolve.mcap";

/// Refuses a name that becomes a file or folder name (a pipeline's, an experiment's), wherever
/// it comes from (a pipeline file, a log): 1 to 100 ASCII letters, digits, `-`, `_` or `.`, not
/// starting with `.`. So no name holds a separator, `..`, a control character or anything a
/// file system reads otherwise, and none leads outside the folder it is joined to.
pub fn check_portable(name: &str) -> Result<(), UnportableName> {
    let portable = !name.is_empty()
        && name.len() <= 100
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
        && !name.starts_with('.');
    match portable {
        true => Ok(()),
        false => Err(UnportableName { name: name.to_string() }),
    }
}

/// A name [`check_portable`] refuses; it says the rule, for the caller to put after the name's
/// key or place.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("must be 1 to 100 letters, digits, `-`, `_` or `.` (not first), got `{}`", .name.escape_debug())]
pub struct UnportableName {
    pub name: String,
}

/// A text (a task's name) as part of a file name: each separator (`/`, `\\`), `:` and control
/// character becomes `-` (so `gymnasium:ALE/Pong-v5` gives `gymnasium-ALE-Pong-v5`); the rest
/// stays, so the names of built-in tasks read as they always have.
pub fn slug(text: &str) -> String {
    text.chars().map(|c| if matches!(c, '/' | '\\' | ':') || c.is_control() { '-' } else { c }).collect()
}

/// The extension of a log while it is written: `evolve.mcap.partial`.
pub(crate) const PARTIAL_EXTENSION: &str = "mcap.partial";
/// Where a resume writes a partial log's salvaged copy before it replaces the partial.
pub(crate) const RESUMING_EXTENSION: &str = "mcap.partial-next";
/// When and where the run's log was written, beside it (see `log::Provenance`).
pub const PROVENANCE: &str = "evolve.provenance.jsonl";
/// Replay's outputs, beside the log.
pub const TRAJECTORIES: &str = "trajectories.parquet";
pub(crate) const EPISODES: &str = "episodes.parquet";
pub const POLICIES: &str = "policies.json";
/// Replay's manifest: what was replayed, and how; written last.
pub(crate) const MANIFEST: &str = "replay.json";
/// The lock of a folder some process writes into.
pub(crate) const LOCK: &str = ".mfea-rl.lock";

/// The lock a shard of a pipeline holds in the pipeline's output folder while it runs (`0/1`
/// for the whole pipeline), so that the same shard started twice stops at once.
pub(crate) fn shard_lock(index: usize, count: usize) -> String {
    format!(".mfea-rl-shard-{index}-of-{count}.lock")
}

/// The folder of run `run` of `experiment` under a pipeline's output folder.
pub fn run_dir(out_dir: &Path, experiment: &str, run: u32) -> PathBuf {
    out_dir.join(experiment).join(run_dir_name(run))
}

/// A run folder's own name.
pub(crate) fn run_dir_name(run: u32) -> String {
    format!("run-{run}")
}

/// The folder a file is in (`.` for a bare file name): where its run's other files are.
pub fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// The log a path names: itself, or for a run folder, its `evolve.mcap` (or while the run is in
/// progress, its partial log), so that every command taking a log takes a run folder too.
pub fn log_in(path: &Path) -> PathBuf {
    if !path.is_dir() {
        return path.to_path_buf();
    }
    let log = path.join(LOG);
    let partial = partial_log(&log);
    if !log.exists() && partial.exists() { partial } else { log }
}

/// The partial log of a run, beside its final name.
pub fn partial_log(log: &Path) -> PathBuf {
    log.with_extension(PARTIAL_EXTENSION)
}

/// The provenance file of the log at `log`, under any of its names (`evolve.mcap`, its
/// `.partial`, a resume's copy): [`PROVENANCE`] beside it; for a log of another name, that
/// name with `.provenance.jsonl` in place of `.mcap` and what follows it.
pub fn provenance_of(log: &Path) -> PathBuf {
    let name = log.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let stem = match name.find(".mcap") {
        Some(at) => &name[..at],
        None => name.as_str(),
    };
    log.with_file_name(format!("{stem}.provenance.jsonl"))
}

/// Where `analyse` writes by default, and `pipeline` always: `analysis/` in the output folder.
pub fn analysis_dir(out_dir: &Path) -> PathBuf {
    out_dir.join("analysis")
}

/// The files of an analysis folder.
pub mod analysis {
    /// The list of the files the folder's analysis wrote.
    pub(crate) const MANIFEST: &str = "analysis.json";
    pub(crate) const TABLES: &str = "tables.md";
    pub const REPORT: &str = "report.html";
    pub(crate) const LINEAGE: &str = "lineage.parquet";
    pub(crate) const ANCESTRY: &str = "ancestry.csv";
    pub(crate) const TEST_RETURNS: &str = "test-returns.csv";
    pub(crate) const FUNCTIONS: &str = "functions.csv";
    pub(crate) const FUNCTION_RUNS: &str = "function-runs.csv";
    pub(crate) const TABLE2: (&str, &str) = ("table2.csv", "table2.tex");
    pub const ALGORITHMS: &str = "algorithms.csv";
    pub(crate) const GAP: &str = "gap.csv";
    pub(crate) const TL_METRICS: &str = "tl-metrics.csv";
    pub(crate) const INJECTIONS: &str = "injections.csv";

    /// Table III of `name` (an experiment, or an algorithm's), as CSV and LaTeX.
    pub fn table3(name: &str) -> (String, String) {
        (format!("table3-{name}.csv"), format!("table3-{name}.tex"))
    }

    /// A task's transfer-learning curves (`:` is not a file-name character everywhere).
    pub(crate) fn tl_figure(task: &str) -> String {
        format!("tl-{}.svg", super::slug(task))
    }

    pub(crate) fn rmp_csv(experiment: &str) -> String {
        format!("rmp-{experiment}.csv")
    }

    pub(crate) fn rmp_svg(experiment: &str) -> String {
        format!("rmp-{experiment}.svg")
    }

    pub(crate) fn rmp_final_svg(experiment: &str, layer: usize) -> String {
        format!("rmp-final-{experiment}-layer{layer}.svg")
    }

    pub(crate) fn transfer_csv(experiment: &str) -> String {
        format!("transfer-{experiment}.csv")
    }

    pub(crate) fn transfer_svg(experiment: &str) -> String {
        format!("transfer-{experiment}.svg")
    }

    pub(crate) fn convergence_csv(experiment: &str) -> String {
        format!("convergence-{experiment}.csv")
    }

    pub(crate) fn convergence_svg(experiment: &str) -> String {
        format!("convergence-{experiment}.svg")
    }

    /// The comparison of algorithms on one group of tasks, against evaluations or env steps.
    pub(crate) fn algorithms_svg(label: &str) -> String {
        format!("algorithms-{label}.svg")
    }

    /// The same, against wall seconds.
    pub(crate) fn algorithms_seconds_svg(label: &str) -> String {
        format!("algorithms-{label}-seconds.svg")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_of_a_log_has_the_provenance_file_beside_it() {
        let dir = Path::new("out/x/run-0");
        let log = dir.join(LOG);
        for name in [log.clone(), partial_log(&log), log.with_extension(RESUMING_EXTENSION)] {
            assert_eq!(provenance_of(&name), dir.join(PROVENANCE), "{}", name.display());
        }
        assert_eq!(provenance_of(Path::new("a/b.mcap")), Path::new("a/b.provenance.jsonl"));
    }

    #[test]
    fn a_name_that_could_leave_its_folder_is_refused_and_a_task_slug_has_no_separator() {
        for bad in ["../x", "a/b", "..", ".hidden", "", "a\nb", "tab\t", &"x".repeat(101)] {
            assert!(check_portable(bad).is_err(), "{bad:?}");
        }
        assert!(check_portable("rq2-pendulum_1.5").is_ok());
        assert_eq!(slug("gymnasium:ALE/Pong-v5"), "gymnasium-ALE-Pong-v5");
        assert_eq!(slug("pendulum:A(max_torque=2.5)"), "pendulum-A(max_torque=2.5)");
        assert_eq!(analysis::tl_figure("a:..\\b"), "tl-a-..-b.svg");
    }
}
