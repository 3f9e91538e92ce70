//! The tables computed from a loaded study: every experiment's test returns and the paper's
//! Tables II and III, the function tasks' results, convergence (and its curves), and each
//! experiment's settings.
//!
//! Pure: from loaded runs to typed tables. Not here: reading (see `load`) or writing them.

use super::stats::{Cell, Stats, Table};
use super::svg;
use crate::config::AlgorithmSettings;
use crate::env::TaskSpec;
use crate::mfea::MfeaSettings;

use super::load::{Loaded, RunData};

/// Test returns of `task` in an experiment: pooled over all runs' episodes, and the spread of
/// the per-run means (what the paper's tables report as std).
#[derive(Debug, Clone, Copy)]
pub(super) struct TestReturns {
    pub(super) pooled: Option<Stats>,
    run_means: Option<Stats>,
    /// Runs left out because their learner diverged.
    diverged: usize,
}

impl TestReturns {
    /// Over the runs that did not diverge; the others are counted in `diverged`.
    pub(super) fn of(runs: &[RunData], task: &str) -> Self {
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
    pub(super) fn runs(&self) -> Cell {
        Cell::Runs { counted: self.run_means.map_or(0, |s| s.n), diverged: self.diverged }
    }

    pub(super) fn episodes(&self) -> Cell {
        Cell::count(self.pooled.map_or(0, |s| s.n))
    }

    /// `mean ± pooled std`.
    pub(super) fn cell(&self) -> Cell {
        Cell::MeanStd(self.pooled)
    }

    /// The std of the run means.
    pub(super) fn spread(&self) -> Cell {
        Cell::maybe_number(self.run_means.map(|s| s.std), 2)
    }
}

pub(super) fn env_of(task: &str) -> &str {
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
            let ordered = super::stats::sorted(&objectives);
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
                Cell::maybe_number(super::stats::median(&ordered), 4),
                Cell::maybe_number(ordered.first().copied(), 4),
                Cell::maybe_number(ordered.last().copied(), 4),
                Cell::Text(alone.map(|(other, _)| other.clone())),
                Cell::maybe_number(alone_objectives.as_deref().and_then(Stats::of).map(|s| s.mean), 4),
                Cell::maybe_number(
                    alone_objectives.and_then(|a| super::stats::rank_sum_p(&objectives, &a)),
                    4,
                ),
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

/// Each experiment's settings, one row each.
pub(super) fn settings_table(loaded: &Loaded) -> Table {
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
