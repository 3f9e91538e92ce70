//! The transfer-learning literature's measures (Taylor and Stone, JMLR 2009) for every target
//! task of a `dql-transfer` experiment, against the same task learned from scratch: a `dqn` or
//! `ddpg` experiment of that task alone among the analysed runs, with the target's budget
//! (`steps` = `target_steps`) if one has it, else the first by name. A curve is a task's greedy
//! evaluations over its own training (env steps from the start of its phase; for a target, the
//! first point is its network as its phase starts, with the copied layers):
//!
//! - jumpstart: the first point's return, transfer minus scratch (each the mean over its runs);
//! - asymptotic performance: the last point's, both, and their difference;
//! - total reward: the area under the curve (trapezoids over env steps) divided by the env steps
//!   it spans, i.e. the mean return over training; the transfer ratio is
//!   `(transfer - scratch) / |scratch|` of it;
//! - time to threshold: the env steps at which a run's curve first reaches 90 % of the way
//!   from the worst first point (of either) to the best point seen (of either), averaged over
//!   the runs that reach it.
//!
//! Not here: drawing (see `svg`).

use std::collections::BTreeMap;

use super::RunData;
use super::stats::{Cell, Stats, Table};
use super::svg::Series;
use crate::engine::Operator;
use crate::learn::GradientAlgorithm;
use crate::log::RunLog;

/// Greedy evaluations of one task over its training: (env steps into it, mean return), and the
/// wall seconds into it at each point (NaN where the log has no clock record).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Curve {
    pub points: Vec<(f64, f64)>,
    pub seconds: Vec<f64>,
}

impl Curve {
    fn first(&self) -> f64 {
        self.points[0].1
    }

    fn last(&self) -> f64 {
        self.points[self.points.len() - 1].1
    }

    /// The mean return over the span: trapezoids over env steps, divided by the span (the one
    /// point's return if the curve has no span).
    pub fn mean_return(&self) -> f64 {
        let span = self.points[self.points.len() - 1].0 - self.points[0].0;
        if span <= 0.0 {
            return self.first();
        }
        let area: f64 = self.points.windows(2).map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0).sum();
        area / span
    }

    /// The env steps at which the curve first reaches `level`.
    pub(crate) fn steps_to(&self, level: f64) -> Option<f64> {
        self.points.iter().find(|p| p.1 >= level).map(|p| p.0)
    }
}

/// The wall clock of a log at the end of `generation`, NaN if not recorded.
fn seconds_at(log: &RunLog, generation: u32) -> f64 {
    log.clock.iter().find(|c| c.generation == generation).map_or(f64::NAN, |c| c.seconds)
}

/// Task `task`'s curve in a learner's log: every evaluation of its networks from its phase's
/// start (a target's transfer network, else its initial one), env steps and seconds counted
/// from there.
pub(crate) fn task_curve(log: &RunLog, task: usize) -> Option<Curve> {
    let start = log
        .genomes
        .iter()
        .filter(|g| g.skill_factor == task)
        .find(|g| g.operator == Operator::Transfer)
        .or_else(|| log.genomes.iter().find(|g| g.skill_factor == task && g.operator == Operator::Initial))?;
    let steps_at = |generation: u32| {
        log.generations.iter().find(|g| g.generation == generation).map(|g| g.env_steps as f64)
    };
    let (origin, clock_origin) = (steps_at(start.generation)?, seconds_at(log, start.generation));
    let mut curve = Curve { points: Vec::new(), seconds: Vec::new() };
    for (generation, e) in &log.evaluations {
        // A non-finite return (a diverging learner's) is never drawn.
        let ours = e.task == task
            && e.mean.is_finite()
            && *generation >= start.generation
            && log.genome(e.genome_id).is_some_and(|g| g.operator != Operator::Initial || g.id == start.id);
        if let (true, Some(steps)) = (ours, steps_at(*generation)) {
            curve.points.push((steps - origin, e.mean));
            curve.seconds.push(seconds_at(log, *generation) - clock_origin);
        }
    }
    (!curve.points.is_empty()).then_some(curve)
}

/// Task `task`'s curve in an evolutionary log: its best fitness after each generation against
/// the run's env steps (every task's) and wall seconds.
fn evolved_curve(log: &RunLog, task: usize) -> Curve {
    Curve {
        points: log.generations.iter().map(|g| (g.env_steps as f64, g.best[task].fitness)).collect(),
        seconds: log.generations.iter().map(|g| seconds_at(log, g.generation)).collect(),
    }
}

/// One target of a transfer experiment, its curves beside the scratch ones.
pub struct Comparison<'a> {
    pub task: String,
    pub experiment: &'a str,
    pub source: String,
    pub freeze: bool,
    pub transfer: Vec<Curve>,
    /// The scratch experiment's name and curves, if one was analysed.
    pub scratch: Option<(&'a str, Vec<Curve>)>,
}

/// Every target task of every `dql-transfer` experiment, with its scratch counterpart.
pub fn comparisons(experiments: &BTreeMap<String, Vec<RunData>>) -> Vec<Comparison<'_>> {
    // The scratch runs of a task: one learner alone on it, with the target's budget if one has it.
    let scratch_of = |task: &str, steps: u64| {
        let alone: Vec<(&String, &Vec<RunData>)> = experiments
            .iter()
            .filter(|(_, runs)| {
                let h = &runs[0].log.header;
                let single = h.settings.gradient().is_some_and(|g| g.algorithm.learns_one_task_alone());
                single && h.task_names() == [task]
            })
            .collect();
        let budget = |runs: &Vec<RunData>| runs[0].log.header.settings.gradient().map(|g| g.training.steps);
        alone.iter().find(|(_, runs)| budget(runs) == Some(steps)).or(alone.first()).copied()
    };
    let mut out = Vec::new();
    for (name, runs) in experiments {
        let header = &runs[0].log.header;
        let Some(GradientAlgorithm::Transfer(t)) = header.settings.gradient().map(|g| &g.algorithm) else {
            continue;
        };
        let names = header.task_names();
        for (task, task_name) in names.iter().enumerate().filter(|&(k, _)| k != t.source) {
            let transfer: Vec<Curve> = runs.iter().filter_map(|r| task_curve(&r.log, task)).collect();
            let scratch = scratch_of(task_name, t.target_steps).map(|(scratch_name, scratch_runs)| {
                (scratch_name.as_str(), scratch_runs.iter().filter_map(|r| task_curve(&r.log, 0)).collect())
            });
            out.push(Comparison {
                task: task_name.clone(),
                experiment: name,
                source: names[t.source].clone(),
                freeze: t.freeze,
                transfer,
                scratch,
            });
        }
    }
    out
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    Stats::of(&values.collect::<Vec<_>>()).map(|s| s.mean)
}

fn cell(value: Option<f64>) -> Cell {
    Cell::maybe_number(value, 2)
}

fn reach_cell(curves: &[Curve], level: f64) -> Cell {
    let reached: Vec<f64> = curves.iter().filter_map(|c| c.steps_to(level)).collect();
    Cell::reach(&reached, curves.len())
}

/// The measures of every comparison, one row per target task and experiment.
pub fn table(comparisons: &[Comparison]) -> Table {
    let mut table = Table::new(
        "Transfer learning against learning from scratch (Taylor and Stone 2009; means over runs; \
         env steps counted from the start of each task's training; 90 % of the way from the worst first point to the best point seen)",
        &[
            ("task", "task"),
            ("experiment", "experiment"),
            ("source", "source"),
            ("frozen", "frozen"),
            ("runs", "runs"),
            ("scratch experiment", "scratch_experiment"),
            ("start: transfer", "start_transfer"),
            ("start: scratch", "start_scratch"),
            ("jumpstart", "jumpstart"),
            ("final: transfer", "final_transfer"),
            ("final: scratch", "final_scratch"),
            ("asymptotic gain", "asymptotic_gain"),
            ("mean return over training: transfer", "mean_return_transfer"),
            ("mean return over training: scratch", "mean_return_scratch"),
            ("transfer ratio", "transfer_ratio_percent"),
            ("env steps to 90 %: transfer", "env_steps_to_90_percent_transfer"),
            ("env steps to 90 %: scratch", "env_steps_to_90_percent_scratch"),
            ("env steps trained: transfer", "env_steps_trained_transfer"),
            ("env steps trained: scratch", "env_steps_trained_scratch"),
        ],
    );
    for c in comparisons {
        let scratch: &[Curve] = c.scratch.as_ref().map_or(&[], |(_, curves)| curves);
        let both = c.transfer.iter().chain(scratch);
        let worst = both.clone().map(Curve::first).fold(f64::INFINITY, f64::min);
        let best = both.flat_map(|c| c.points.iter().map(|p| p.1)).fold(f64::NEG_INFINITY, f64::max);
        let level = worst + 0.9 * (best - worst);
        let (start_t, start_s) =
            (mean(c.transfer.iter().map(Curve::first)), mean(scratch.iter().map(Curve::first)));
        let (final_t, final_s) =
            (mean(c.transfer.iter().map(Curve::last)), mean(scratch.iter().map(Curve::last)));
        let (area_t, area_s) =
            (mean(c.transfer.iter().map(Curve::mean_return)), mean(scratch.iter().map(Curve::mean_return)));
        let difference = |a: Option<f64>, b: Option<f64>| a.zip(b).map(|(a, b)| a - b);
        let ratio = area_t.zip(area_s).filter(|(_, s)| s.abs() > 1e-12).map(|(t, s)| (t - s) / s.abs());
        table.push(vec![
            Cell::text(&c.task),
            Cell::text(c.experiment),
            Cell::text(&c.source),
            Cell::text(c.freeze.to_string()),
            Cell::count(c.transfer.len()),
            Cell::Text(c.scratch.as_ref().map(|(name, _)| name.to_string())),
            cell(start_t),
            cell(start_s),
            cell(difference(start_t, start_s)),
            cell(final_t),
            cell(final_s),
            cell(difference(final_t, final_s)),
            cell(area_t),
            cell(area_s),
            Cell::percent(ratio.map(|r| 100.0 * r), 1, true),
            reach_cell(&c.transfer, level),
            // No baseline: nothing to reach, not "not reached".
            if scratch.is_empty() {
                Cell::Reach { reached: None, runs: 0 }
            } else {
                reach_cell(scratch, level)
            },
            budget(&c.transfer),
            budget(scratch),
        ]);
    }
    table
}

/// The env steps the curves' runs trained for (their last points): one number where they
/// agree, else their range. A scratch baseline with another budget than its target's shows it.
fn budget(curves: &[Curve]) -> Cell {
    let steps: Vec<u64> = curves.iter().filter_map(|c| c.points.last().map(|p| p.0 as u64)).collect();
    Cell::Span(steps.iter().min().zip(steps.iter().max()).map(|(low, high)| (*low, *high)))
}

/// Per target task, every analysed experiment that learned it (evolved, from scratch, from
/// copied layers), its curve as the mean over runs at each point (± std): against log10 env
/// steps and against wall seconds.
pub fn figures(
    comparisons: &[Comparison],
    experiments: &BTreeMap<String, Vec<RunData>>,
) -> BTreeMap<String, [Vec<Series>; 2]> {
    let mut by_task = BTreeMap::new();
    for task in comparisons.iter().map(|c| c.task.clone()) {
        if by_task.contains_key(&task) {
            continue;
        }
        let (mut by_steps, mut by_seconds) = (Vec::new(), Vec::new());
        for (name, runs) in experiments {
            let header = &runs[0].log.header;
            let Some(k) = header.task_names().iter().position(|t| *t == task) else { continue };
            let curves: Vec<Curve> = match header.settings.gradient() {
                None => runs.iter().map(|r| evolved_curve(&r.log, k)).collect(),
                Some(_) => runs.iter().filter_map(|r| task_curve(&r.log, k)).collect(),
            };
            if curves.is_empty() {
                continue;
            }
            by_steps.push(series(name, &curves, |c, i| c.points[i].0.max(1.0).log10()));
            by_seconds.push(series(name, &curves, |c, i| c.seconds[i]));
        }
        by_task.insert(task, [by_steps, by_seconds]);
    }
    by_task
}

/// The mean (± std) over `curves` at each point they all have, at the mean of `x`.
fn series(label: &str, curves: &[Curve], x: impl Fn(&Curve, usize) -> f64) -> Series {
    let points = curves.iter().map(|c| c.points.len()).min().unwrap_or(0);
    let mut s = Series { label: label.to_string(), x: Vec::new(), mean: Vec::new(), std: Vec::new() };
    for i in 0..points {
        let at = Stats::of(&curves.iter().map(|c| c.points[i].1).collect::<Vec<_>>()).expect("curves");
        s.x.push(mean(curves.iter().map(|c| x(c, i))).unwrap_or(f64::NAN));
        s.mean.push(at.mean);
        s.std.push(at.std);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(points: &[(f64, f64)]) -> Curve {
        Curve { points: points.to_vec(), seconds: vec![0.0; points.len()] }
    }

    #[test]
    fn the_measures_of_hand_made_curves_are_the_hand_computed_ones() {
        let transfer = curve(&[(0.0, 10.0), (100.0, 30.0), (200.0, 50.0)]);
        let scratch = curve(&[(0.0, 0.0), (100.0, 10.0), (200.0, 30.0)]);
        // Trapezoids: (100 * 20 + 100 * 40) / 200 = 30, and (100 * 5 + 100 * 20) / 200 = 12.5.
        assert_eq!((transfer.mean_return(), scratch.mean_return()), (30.0, 12.5));
        let c = Comparison {
            task: "cartpole:B".into(),
            experiment: "tl",
            source: "cartpole:A".into(),
            freeze: true,
            transfer: vec![transfer],
            scratch: Some(("scratch", vec![scratch])),
        };
        let row = &table(&[c]).display_row(0);
        // Jumpstart 10 - 0; final 50 against 30; ratio (30 - 12.5) / 12.5 = +140 %; 90 % of the
        // way from 0 to 50 is 45: the transfer reaches it at 200 steps, scratch never.
        assert_eq!(row[6..9], ["10.00", "0.00", "10.00"]);
        assert_eq!(row[9..12], ["50.00", "30.00", "20.00"]);
        assert_eq!(row[12..15], ["30.00", "12.50", "+140.0 %"]);
        assert_eq!(row[15..17], ["200 ± 0 (1/1)", "not reached (0/1)"]);
        // Both sides trained 200 env steps; runs of other budgets show as a range.
        assert_eq!(row[17..], ["200", "200"]);
        let short = curve(&[(0.0, 0.0), (100.0, 10.0)]);
        assert_eq!(budget(&[short, curve(&[(0.0, 0.0), (200.0, 1.0)])]).display(), "100 to 200");
        assert_eq!(budget(&[]).display(), "–");
    }
}
