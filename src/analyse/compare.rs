//! Algorithms side by side: experiments that evolve the same tasks (in the same order) under
//! different algorithms, and read the same observations (normalised or not), form a comparison
//! group. For each group and task:
//!
//! - test return (mean ± pooled std, std of run means, runs), wall time per run;
//! - evaluations to reach 90 % and 99 % of the way from the worst generation-0 best of the
//!   group's runs to the best training fitness any of its runs reached (returns may be
//!   negative, so "90 % of the best" is measured from where the search starts), averaged over
//!   the runs that reach it, with how many did;
//! - where the task was also evolved alone (a K = 1 MFEA experiment reading the same
//!   observations), how much of the gap
//!   between MFEA together and alone each algorithm recovers, and its change against MFEA.
//!
//! And for MFEA-II and A-MFEA experiments, the learned rmp over generations (CSV, per-receiver
//! panels, final heat maps per layer). Not here: the per-experiment tables (see the parent).

use std::collections::BTreeMap;

use super::stats::{Cell, Stats, Table};
use super::svg::{self, Series};
use super::{RunData, TestReturns};
use crate::config::ExperimentSettings;
use crate::run_folder::analysis as files;

/// Percentages per (donor, receiver), as the heat maps take them.
pub(crate) type Matrix = Vec<Vec<f64>>;

/// Experiments over the same task list, each with its algorithm's name.
pub(crate) struct Group<'a> {
    pub tasks: Vec<String>,
    /// The observation normalisation's clip (its bits) all of them evaluate with, if any.
    pub observations: Option<u32>,
    pub experiments: Vec<(&'a str, &'static str, &'a [RunData])>,
}

/// How a run's policies read their observations, as a key: normalisation's clip, if any.
fn observations_of(runs: &[RunData]) -> Option<u32> {
    runs[0].log.header.settings.mfea().and_then(|m| m.observations.clip()).map(f32::to_bits)
}

/// Every task list evolved (or trained) by more than one experiment, with at least two
/// algorithms or from at least two labelled folders; MFEA first, then the others in [`ExperimentSettings::algorithm_names`] order.
pub fn groups(experiments: &BTreeMap<String, Vec<RunData>>) -> Vec<Group<'_>> {
    // Normalised and raw observations are different problems for a policy: never one group.
    let mut by_tasks: BTreeMap<(Vec<String>, Option<u32>), Group> = BTreeMap::new();
    for (name, runs) in experiments {
        let header = &runs[0].log.header;
        let (tasks, observations) = (header.task_names(), observations_of(runs));
        by_tasks
            .entry((tasks.clone(), observations))
            .or_insert_with(|| Group { tasks, observations, experiments: Vec::new() })
            .experiments
            .push((name, header.settings.algorithm_name(), runs));
    }
    let mut groups: Vec<Group> = by_tasks
        .into_values()
        .filter(|g| {
            // Algorithms side by side, or the same pipeline's folders (seeds, versions).
            let (algorithm, label) = (g.experiments[0].1, &g.experiments[0].2[0].label);
            g.experiments.iter().any(|e| e.1 != algorithm || e.2[0].label != *label)
        })
        .collect();
    for g in &mut groups {
        g.experiments.sort_by_key(|(name, algorithm, _)| {
            (ExperimentSettings::algorithm_names().position(|a| a == *algorithm), name.to_string())
        });
    }
    groups
}

/// The (evaluations, env steps) at which a run's best on `task` first reaches `level`.
fn budget_to(run: &RunData, task: usize, level: f64) -> Option<(u64, u64)> {
    run.log.generations.iter().find(|g| g.best[task].fitness >= level).map(|g| (g.evaluations, g.env_steps))
}

/// The comparison table of every group.
pub fn table(groups: &[Group]) -> Table {
    let mut table = Table::new(
        "Algorithms compared on the same tasks (test return: mean ± pooled std; evaluations to 90 % / 99 % \
         of the way from the worst initial best to the best seen, and env steps to them: mean ± std over the runs that reach it; \
         every std divides by n; a gradient learner's evaluations are its greedy ones, its env steps its training steps)",
        &[
            ("tasks", "tasks"),
            ("task", "task"),
            ("algorithm", "algorithm"),
            ("experiment", "experiment"),
            ("runs", "runs"),
            ("test return", "test_return"),
            ("std of run means", "test_return_std_of_run_means"),
            ("evaluations to 90 %", "evaluations_to_90_percent"),
            ("evaluations to 99 %", "evaluations_to_99_percent"),
            ("wall seconds per run", "wall_seconds_per_run"),
            ("env steps to 90 %", "env_steps_to_90_percent"),
            ("env steps to 99 %", "env_steps_to_99_percent"),
        ],
    );
    for group in groups {
        let label = group_label(group);
        for (k, task) in group.tasks.iter().enumerate() {
            let all_runs = group.experiments.iter().flat_map(|(_, _, runs)| runs.iter());
            let start = all_runs
                .clone()
                .filter_map(|r| r.log.generations.first().map(|g| g.best[k].fitness))
                .fold(f64::INFINITY, f64::min);
            let best = all_runs
                .flat_map(|r| r.log.generations.iter().map(move |g| g.best[k].fitness))
                .fold(f64::NEG_INFINITY, f64::max);
            for (name, algorithm, runs) in &group.experiments {
                let returns = TestReturns::of(runs, task);
                // Diverged runs are counted apart (in `runs`), not in the budgets.
                let healthy: Vec<&RunData> = runs.iter().filter(|r| !r.counted_apart()).collect();
                // The budget to a level, in evaluations or (`in_steps`) env steps.
                let reach = |share: f64, in_steps: bool| {
                    let level = start + share * (best - start);
                    let reached: Vec<f64> = healthy
                        .iter()
                        .filter_map(|r| budget_to(r, k, level))
                        .map(|(evaluations, steps)| if in_steps { steps } else { evaluations } as f64)
                        .collect();
                    Cell::reach(&reached, healthy.len())
                };
                let wall: Vec<f64> = healthy.iter().filter_map(|r| r.log.wall_seconds).collect();
                table.push(vec![
                    Cell::text(&label),
                    Cell::text(task),
                    Cell::text(*algorithm),
                    Cell::text(*name),
                    returns.runs(),
                    returns.cell(),
                    returns.spread(),
                    reach(0.9, false),
                    reach(0.99, false),
                    Cell::MeanStd(Stats::of(&wall)),
                    reach(0.9, true),
                    reach(0.99, true),
                ]);
            }
        }
    }
    table
}

/// Best fitness per task against evaluations, one panel per task, one line per experiment;
/// against log10 env steps when a gradient learner is among them (its evaluations are greedy
/// ones, not its budget).
/// A group's convergence figures: against evaluations, or where a gradient learner or mfea-dql
/// takes part against env steps (log10) and against wall seconds.
pub(crate) fn convergence_figures(group: &Group) -> Vec<(String, String)> {
    let learner = group.experiments.iter().any(|(_, _, runs)| {
        let s = &runs[0].log.header.settings;
        s.algorithm.learns_by_gradient()
    });
    let label = group_label(group);
    match learner {
        true => vec![
            (files::algorithms_svg(&label), convergence_figure(group, super::Axis::LogEnvSteps)),
            (files::algorithms_seconds_svg(&label), convergence_figure(group, super::Axis::Seconds)),
        ],
        false => {
            vec![(files::algorithms_svg(&label), convergence_figure(group, super::Axis::Evaluations))]
        }
    }
}

fn convergence_figure(group: &Group, axis: super::Axis) -> String {
    let x_label = match axis {
        super::Axis::Evaluations => "evaluations",
        super::Axis::LogEnvSteps => "env steps (log10)",
        super::Axis::Seconds => "wall seconds into the run",
    };
    let lines: Vec<Vec<Series>> = group
        .experiments
        .iter()
        .map(|(name, _, runs)| {
            let (_, mut series) = super::convergence(runs, axis);
            series.iter_mut().for_each(|s| s.label = name.to_string());
            series
        })
        .collect();
    let per_task: Vec<Vec<Series>> =
        (0..group.tasks.len()).map(|k| lines.iter().map(|l| l[k].clone()).collect()).collect();
    let panels: Vec<svg::Panel> = group
        .tasks
        .iter()
        .zip(&per_task)
        .map(|(task, lines)| svg::Panel { label: task.clone(), lines })
        .collect();
    svg::compared_panels(
        &format!("{}: best fitness per task, by algorithm", group_label(group)),
        x_label,
        "best fitness (mean return)",
        &panels,
    )
}

/// mfea-dql: per experiment, task and kind of injection (migration, refinement), summed over
/// runs: how many genomes came in, how many survived selection (a refined genome in its own
/// generation's survivors, a migrant in the next generation's), how many were the task's best
/// in some generation, and the mean fitness before and after (migration: the learner's
/// snapshot and the migrant; refinement: the child and the refined genome).
pub fn injections(experiments: &BTreeMap<String, Vec<RunData>>) -> Table {
    use crate::engine::Operator;
    use std::collections::HashSet;
    let mut table = Table::new(
        "mfea-dql: migrated and refined genomes per task, summed over runs (survived: kept by selection; best: the task's best in some generation)",
        &[
            ("experiment", "experiment"),
            ("task", "task"),
            ("operator", "operator"),
            ("genomes", "genomes"),
            ("survived", "survived"),
            ("best", "best"),
            ("fitness before", "fitness_before_mean"),
            ("fitness after", "fitness_after_mean"),
            ("clipped weights", "clipped_weights"),
        ],
    );
    for (name, runs) in experiments {
        if runs[0].log.header.settings.hybrid().is_none() {
            continue;
        }
        for (task, task_name) in runs[0].log.header.task_names().iter().enumerate() {
            for operator in [Operator::Migration, Operator::Refinement] {
                let (mut count, mut survived, mut best, mut clipped) = (0, 0, 0, 0);
                let (mut before, mut after) = (Vec::new(), Vec::new());
                for run in runs {
                    let log = &run.log;
                    let survivors: Vec<HashSet<u64>> = log
                        .generations
                        .iter()
                        .map(|g| g.survivors.iter().map(|s| s.genome_id).collect())
                        .collect();
                    let bests: HashSet<u64> =
                        log.generations.iter().map(|g| g.best[task].genome_id).collect();
                    for i in log.injections.iter().filter(|i| i.task == task && i.operator == operator) {
                        let checked = match operator {
                            Operator::Migration => i.generation as usize + 1,
                            _ => i.generation as usize,
                        };
                        count += 1;
                        survived +=
                            usize::from(survivors.get(checked).is_some_and(|s| s.contains(&i.genome_id)));
                        best += usize::from(bests.contains(&i.genome_id));
                        clipped += i.clipped;
                        before.push(i.fitness_before);
                        after.push(i.fitness_after);
                    }
                }
                if count == 0 {
                    continue;
                }
                let mean = |v: &[f64]| Cell::maybe_number(Stats::of(v).map(|s| s.mean), 2);
                table.push(vec![
                    Cell::text(name),
                    Cell::text(task_name),
                    Cell::text(operator.name()),
                    Cell::count(count),
                    Cell::count(survived),
                    Cell::count(best),
                    mean(&before),
                    mean(&after),
                    Cell::count(clipped),
                ]);
            }
        }
    }
    table
}

/// A group's name in tables: its MFEA experiment's name, else its first.
fn group_label(group: &Group) -> String {
    group.experiments.iter().find(|e| e.1 == "mfea").unwrap_or(&group.experiments[0]).0.to_string()
}

/// Per task, and averaged over each environment's tasks: each algorithm's change against MFEA
/// together and, where the tasks were also evolved alone, the share of MFEA's gap to "alone"
/// it recovers.
pub(crate) fn gap_table(groups: &[Group], experiments: &BTreeMap<String, Vec<RunData>>) -> Table {
    let mut table = Table::new(
        "The gap to evolving alone: test return alone (K = 1, MFEA), together under MFEA, and under each \
         other algorithm; recovered = (algorithm - MFEA) / (alone - MFEA); change = (algorithm - MFEA) / |MFEA|",
        &[
            ("tasks", "tasks"),
            ("task", "task"),
            ("alone", "alone"),
            ("MFEA together", "mfea_together"),
            ("algorithm", "algorithm"),
            ("experiment", "experiment"),
            ("together", "together"),
            ("recovered", "recovered_percent"),
            ("change against MFEA", "change_against_mfea_percent"),
        ],
    );
    let mean = |runs: &[RunData], task: &str| TestReturns::of(runs, task).pooled.map(|s| s.mean);
    let alone_of = |task: &String, observations: Option<u32>| {
        let alone = experiments.values().find(|runs| {
            let h = &runs[0].log.header;
            h.settings.algorithm_name() == "mfea"
                && h.task_names() == [task.clone()]
                && observations_of(runs) == observations
        });
        alone.and_then(|runs| mean(runs, task))
    };
    for group in groups {
        let Some((_, _, mfea_runs)) = group.experiments.iter().find(|e| e.1 == "mfea") else {
            continue;
        };
        let label = group_label(group);
        let mut envs: Vec<&str> = group.tasks.iter().map(|t| super::env_of(t)).collect();
        envs.dedup();
        for env in envs {
            let tasks: Vec<&String> = group.tasks.iter().filter(|t| super::env_of(t) == env).collect();
            for (name, algorithm, runs) in group.experiments.iter().filter(|e| e.1 != "mfea") {
                // Per task (alone, MFEA, this algorithm), then their means over the environment.
                let mut rows = Vec::new();
                for &task in &tasks {
                    if let (Some(mfea), Some(together)) = (mean(mfea_runs, task), mean(runs, task)) {
                        rows.push((task.clone(), alone_of(task, group.observations), mfea, together));
                    }
                }
                if rows.len() > 1 && rows.len() == tasks.len() {
                    let n = rows.len() as f64;
                    let alone = rows.iter().map(|r| r.1).sum::<Option<f64>>().map(|a| a / n);
                    let mfea = rows.iter().map(|r| r.2).sum::<f64>() / n;
                    let together = rows.iter().map(|r| r.3).sum::<f64>() / n;
                    rows.push((format!("{env} (mean of {n} tasks)"), alone, mfea, together));
                }
                for (task, alone, mfea, together) in rows {
                    let recovered = alone
                        .filter(|a| (a - mfea).abs() > 1e-9)
                        .map(|a| 100.0 * (together - mfea) / (a - mfea));
                    table.push(vec![
                        Cell::text(&label),
                        Cell::text(task),
                        Cell::maybe_number(alone, 2),
                        Cell::number(mfea, 2),
                        Cell::text(*algorithm),
                        Cell::text(*name),
                        Cell::number(together, 2),
                        Cell::percent(recovered, 0, false),
                        Cell::percent(Some(100.0 * (together - mfea) / mfea.abs().max(1e-9)), 1, true),
                    ]);
                }
            }
        }
    }
    table
}

/// The learned rmp of an MFEA-II or A-MFEA experiment: a long table (run, generation, layer,
/// donor, receiver, rmp), per receiver task the mean incoming rmp over generations (over
/// donors, layers and runs), and per layer the final matrix averaged over runs. `None` for
/// algorithms without a learned rmp.
pub fn rmp(runs: &[RunData]) -> Option<(Table, Vec<Series>, Vec<Matrix>)> {
    let first = runs.iter().find(|r| !r.log.rmp.is_empty())?;
    let tasks = first.log.header.task_names();
    let (k, layers) = (tasks.len(), first.log.rmp[0].1.layers);
    let mut table = Table::new(
        "Learned rmp after each generation (row = donor's task, column = receiver's)",
        &[
            ("run", "run"),
            ("generation", "generation"),
            ("layer", "layer"),
            ("donor", "donor"),
            ("receiver", "receiver"),
            ("rmp", "rmp"),
        ],
    );
    for run in runs {
        for (generation, matrices) in &run.log.rmp {
            for layer in 0..matrices.layers {
                for donor in 0..k {
                    for receiver in (0..k).filter(|&r| r != donor) {
                        table.push(vec![
                            Cell::count(run.log.header.run_index),
                            Cell::count(*generation),
                            Cell::count(layer),
                            Cell::text(&tasks[donor]),
                            Cell::text(&tasks[receiver]),
                            Cell::number(matrices.get(layer, donor, receiver), 6),
                        ]);
                    }
                }
            }
        }
    }
    let generations = runs.iter().map(|r| r.log.rmp.len()).min().unwrap_or(0);
    let incoming = |matrices: &crate::engine::RmpMatrices, receiver: usize| {
        let values: Vec<f64> = (0..matrices.layers)
            .flat_map(|l| (0..k).filter(move |&d| d != receiver).map(move |d| matrices.get(l, d, receiver)))
            .collect();
        Stats::of(&values).map_or(f64::NAN, |s| s.mean)
    };
    let series = (0..k)
        .map(|receiver| {
            let mut line = Series {
                label: format!("into {}", tasks[receiver]),
                x: Vec::new(),
                mean: Vec::new(),
                std: Vec::new(),
            };
            for g in 0..generations {
                let values: Vec<f64> = runs.iter().map(|r| incoming(&r.log.rmp[g].1, receiver)).collect();
                let s = Stats::of(&values).expect("at least one run");
                line.x.push(runs[0].log.rmp[g].0 as f64);
                line.mean.push(s.mean);
                line.std.push(s.std);
            }
            line
        })
        .collect();
    let finals = (0..layers)
        .map(|layer| {
            (0..k)
                .map(|donor| {
                    (0..k)
                        .map(|receiver| {
                            if receiver == donor {
                                return f64::NAN;
                            }
                            let values: Vec<f64> = runs
                                .iter()
                                .filter_map(|r| r.log.rmp.last().map(|(_, m)| m.get(layer, donor, receiver)))
                                .collect();
                            Stats::of(&values).map_or(f64::NAN, |s| 100.0 * s.mean)
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    Some((table, series, finals))
}

/// The rmp outputs' SVGs for one experiment.
pub(crate) fn rmp_figures(
    name: &str,
    tasks: &[String],
    series: &[Series],
    finals: &[Matrix],
) -> Vec<(String, String)> {
    let mut figures = vec![(
        files::rmp_svg(name),
        svg::line_panels(
            &format!("{name}: learned rmp into each task (mean over donors and layers)"),
            "generation",
            "rmp",
            series,
        ),
    )];
    for (layer, matrix) in finals.iter().enumerate() {
        let title = if finals.len() == 1 {
            format!("{name}: final learned rmp, % (mean over runs)")
        } else {
            format!("{name}: final learned rmp of shared layer {layer}, % (mean over runs)")
        };
        figures.push((
            files::rmp_final_svg(name, layer),
            svg::heat_map(&title, tasks, matrix, ("donor's task", "receiver's task"), "a task with itself"),
        ));
    }
    figures
}
