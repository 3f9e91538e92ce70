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
mod load;
mod machine;
mod report;
mod stats;
mod svg;
mod tables;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use ancestry::{Ancestor, Ancestry, CrossTaskMating, final_bests};
pub use folder::MANIFEST_FORMAT;
pub use load::{Loaded, RunData, load};
pub use tables::{Axis, convergence, tables, transfer};
use tables::{TestReturns, env_of, function_runs, function_table, settings_table};

/// Refuses an output folder an analysis may not write into (see [`analyse`]): a file, or a
/// folder holding other files than an earlier analysis, unless `force`. Reads only, so that a
/// command can check before it does any work.
pub(crate) fn check_output_folder(dir: &Path, force: bool) -> Result<()> {
    folder::prepare(dir, force).map(drop)
}
pub use stats::{Cell, Kind, MachineColumn, Stats, Table, Value};

use report::Report;

use crate::fsutil::{ClosedFile, Overwrite};
use crate::run_folder::analysis as files;
use crate::{Error, Result};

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
