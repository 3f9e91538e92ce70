//! Learned and adapted transfer between tasks: the rmp matrices of MFEA-II and A-MFEA-RL.
//!
//! - [`learn_rmp`]: MFEA-II's online estimate (Bali et al., IEEE TEVC 2019). Each task's
//!   members (plus a tenth as many uniform random samples, which keeps the models broad) get a
//!   univariate Gaussian per gene; for each pair of tasks the rmp in [0, 1] maximises the
//!   likelihood of both populations under the mixture that crossover at that rmp would produce,
//!   `(1 - w) p_own + w p_other` with `w = 0.5 (K - 1) rmp / K`, then takes a small N(0, 0.01²)
//!   perturbation, as the published code does. Densities are products over hundreds of genes:
//!   everything is in log space (a plain product underflows). Only the genes both tasks read
//!   are compared, the unified-space analogue of the published code's common dimensions.
//! - [`AmfeaOptions::update`]: A-MFEA-RL's per-layer rule: after each crossover child, every
//!   shared layer it took from the other parent raises that (donor, receiver, layer) rmp by
//!   `raise` if the child beat the parent it imitates, lowers it by `lower` otherwise, within
//!   `[rmp_min, rmp_max]`.
//!
//! Pure arithmetic on given populations and events; not here: when the engine calls them.

use crate::detmath::{exp, ln};
use crate::engine::RmpMatrices;
use crate::rng::{Rng, standard_normal, unit_f64};
use crate::{Error, Result};

/// One shared layer a crossover child took from its other parent, and how the child did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerTransfer {
    pub layer: usize,
    pub donor: usize,
    pub receiver: usize,
    /// The child beat the parent whose task it took.
    pub effective: bool,
}

/// A-MFEA's rule and bounds. The defaults: rmp starts at the experiment's `rmp` and moves in
/// [0.05, 0.95], up 0.05 after an effective crossover and down 0.005 after an ineffective one,
/// so a (donor, receiver, layer) keeps its rmp when one crossover in eleven beats its parent:
/// half the success rate of crossover within one task (13-20 % in the paper's runs, see
/// `analysis/reproduction/transfer-rq3.csv`), since a failed transfer costs one evaluation and
/// a successful one can move a task's best. `within_task` (default true) gives a child the
/// layers it does not take from the other task by crossover within its own task, as MFEA-II
/// does when a pair does not cross: without it those children are near-copies of their parent
/// (mutation at 1/|X^U| changes about one gene). Both chosen on a tuning seed (7) on the
/// paper's pendulum experiment (`analysis/beyond.md`); the reported runs use other seeds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AmfeaOptions {
    pub rmp_min: f64,
    pub rmp_max: f64,
    pub raise: f64,
    pub lower: f64,
    /// A child of two tasks gets the layers it does not take from the other task by crossover
    /// with a member of its own task (as MFEA-II's fallback), instead of as its parent's.
    pub within_task: bool,
}

impl Default for AmfeaOptions {
    fn default() -> Self {
        Self { rmp_min: 0.05, rmp_max: 0.95, raise: 0.05, lower: 0.005, within_task: true }
    }
}

impl AmfeaOptions {
    /// Checks the bounds and steps; `initial` is the rmp every pair starts from.
    pub(crate) fn validate(&self, initial: f64) -> Result<()> {
        let invalid = |name, value: String, rule| Err(Error::InvalidSetting { name, value, rule });
        let (lo, hi) = (self.rmp_min, self.rmp_max);
        if !(0.0 <= lo && lo <= hi && hi <= 1.0) {
            return invalid("rmp_bounds", format!("[{lo}, {hi}]"), "[min, max] with 0 <= min <= max <= 1");
        }
        if !(lo..=hi).contains(&initial) {
            return invalid("rmp", initial.to_string(), "within rmp_bounds with algorithm amfea");
        }
        for (name, step) in [("rmp_raise", self.raise), ("rmp_lower", self.lower)] {
            if !(0.0..=1.0).contains(&step) {
                return invalid(name, step.to_string(), "a number in [0, 1]");
            }
        }
        Ok(())
    }

    /// Applies the events in order.
    pub fn update(&self, rmp: &mut RmpMatrices, events: &[LayerTransfer]) {
        for e in events {
            let old = rmp.get(e.layer, e.donor, e.receiver);
            let moved = if e.effective { old + self.raise } else { old - self.lower };
            rmp.set(e.layer, e.donor, e.receiver, moved.clamp(self.rmp_min, self.rmp_max));
        }
    }
}

/// The members of one task for [`learn_rmp`].
pub struct TaskSample<'a> {
    pub members: Vec<&'a [f64]>,
}

/// A univariate Gaussian per gene: means and `ln sigma`, `1 / (2 sigma^2)`.
struct Model {
    mean: Vec<f64>,
    ln_sigma: Vec<f64>,
    half_precision: Vec<f64>,
}

/// The smallest standard deviation a model may have: keeps a gene every member shares from
/// making the density infinite.
const MIN_SIGMA: f64 = 1e-6;

impl Model {
    /// Fits the members plus `max(1, n / 10)` uniform samples drawn from `rng` (sample by
    /// sample, gene by gene), with the unbiased variance.
    fn fit(members: &[&[f64]], dimension: usize, rng: &mut Rng) -> Self {
        let noise: Vec<Vec<f64>> = (0..(members.len() / 10).max(1))
            .map(|_| (0..dimension).map(|_| unit_f64(rng)).collect())
            .collect();
        let rows: Vec<&[f64]> = members.iter().copied().chain(noise.iter().map(Vec::as_slice)).collect();
        let n = rows.len() as f64;
        let mut model = Model {
            mean: vec![0.0; dimension],
            ln_sigma: vec![0.0; dimension],
            half_precision: vec![0.0; dimension],
        };
        for d in 0..dimension {
            let mean = rows.iter().map(|r| r[d]).sum::<f64>() / n;
            let variance = rows.iter().map(|r| (r[d] - mean) * (r[d] - mean)).sum::<f64>() / (n - 1.0);
            let sigma = variance.sqrt().max(MIN_SIGMA);
            model.mean[d] = mean;
            model.ln_sigma[d] = ln(sigma);
            model.half_precision[d] = 0.5 / (sigma * sigma);
        }
        model
    }

    /// ln density of `x` over `genes`, up to a constant shared by every model.
    fn log_density(&self, x: &[f64], genes: &[usize]) -> f64 {
        genes
            .iter()
            .map(|&d| {
                let z = x[d] - self.mean[d];
                -self.ln_sigma[d] - z * z * self.half_precision[d]
            })
            .sum()
    }
}

/// `ln((1 - w) e^own + w e^other)` without overflow or underflow.
fn log_mixture(own: f64, other: f64, w: f64) -> f64 {
    let top = own.max(other);
    let sum = (1.0 - w) * exp((own - top).max(-700.0)) + w * exp((other - top).max(-700.0));
    top + ln(sum.max(f64::MIN_POSITIVE))
}

/// The minimiser of a unimodal function on [0, 1] by golden-section search.
fn golden_section(f: impl Fn(f64) -> f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0, 1.0);
    let (mut x1, mut x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - ratio * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + ratio * (hi - lo);
            f2 = f(x2);
        }
    }
    let candidates = [(0.0, f(0.0)), ((lo + hi) / 2.0, f((lo + hi) / 2.0)), (1.0, f(1.0))];
    candidates.into_iter().min_by(|a, b| a.1.total_cmp(&b.1)).map_or(0.0, |c| c.0)
}

/// The std of MFEA-II's perturbation of each learned rmp.
pub(crate) const RMP_NOISE: f64 = 0.01;

/// MFEA-II's rmp matrix for `tasks` (each task's members), comparing tasks `i` and `j` on
/// `common_genes(i, j)`. Draws from `rng`: every task's noise samples (task order), then one
/// perturbation per pair (i < j, row by row). A pair with no common gene or an empty task
/// gets 0.
pub fn learn_rmp(
    tasks: &[TaskSample],
    dimension: usize,
    common_genes: impl Fn(usize, usize) -> Vec<usize>,
    rng: &mut Rng,
) -> RmpMatrices {
    let k = tasks.len();
    let models: Vec<Model> = tasks.iter().map(|t| Model::fit(&t.members, dimension, rng)).collect();
    let mut rmp = RmpMatrices::uniform(k, 1, 0.0);
    for i in 0..k {
        for j in i + 1..k {
            let perturbation = RMP_NOISE * standard_normal(rng);
            let genes = common_genes(i, j);
            if genes.is_empty() || tasks[i].members.is_empty() || tasks[j].members.is_empty() {
                continue;
            }
            let densities = |own: usize, other: usize| -> Vec<(f64, f64)> {
                tasks[own]
                    .members
                    .iter()
                    .map(|x| (models[own].log_density(x, &genes), models[other].log_density(x, &genes)))
                    .collect()
            };
            let (of_i, of_j) = (densities(i, j), densities(j, i));
            let negative_log_likelihood = |r: f64| {
                let w = 0.5 * (k - 1) as f64 * r / k as f64;
                -of_i.iter().chain(&of_j).map(|&(own, other)| log_mixture(own, other, w)).sum::<f64>()
            };
            let learned = (golden_section(negative_log_likelihood) + perturbation).clamp(0.0, 1.0);
            rmp.set(0, i, j, learned);
            rmp.set(0, j, i, learned);
        }
    }
    rmp
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    /// `n` members around `centre`, each gene `centre + spread * (u - 0.5)`, clamped to [0, 1].
    fn population(centre: &[f64], spread: f64, n: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
        (0..n)
            .map(|_| centre.iter().map(|c| (c + spread * (unit_f64(rng) - 0.5)).clamp(0.0, 1.0)).collect())
            .collect()
    }

    fn learned_between(a: &[Vec<f64>], b: &[Vec<f64>], dimension: usize, seed: u64) -> f64 {
        let samples = [
            TaskSample { members: a.iter().map(Vec::as_slice).collect() },
            TaskSample { members: b.iter().map(Vec::as_slice).collect() },
        ];
        let all: Vec<usize> = (0..dimension).collect();
        let rmp = learn_rmp(&samples, dimension, |_, _| all.clone(), &mut rng_for(seed));
        assert_eq!(rmp.get(0, 0, 1), rmp.get(0, 1, 0), "symmetric");
        assert_eq!((rmp.get(0, 0, 0), rmp.get(0, 1, 1)), (1.0, 1.0), "diagonal");
        rmp.get(0, 0, 1)
    }

    #[test]
    fn mfea2_learns_an_rmp_near_its_upper_bound_for_two_identical_tasks() {
        for (dimension, n, seed) in [(10, 25, 1), (300, 25, 2), (962, 11, 3), (300, 50, 4)] {
            let mut rng = rng_for(seed);
            let centre: Vec<f64> = (0..dimension).map(|_| unit_f64(&mut rng)).collect();
            let members = population(&centre, 0.2, n, &mut rng);
            let rmp = learned_between(&members, &members, dimension, seed);
            assert!(rmp > 0.95, "D = {dimension}, n = {n}: learned {rmp}");
        }
    }

    #[test]
    fn mfea2_learns_an_rmp_near_zero_for_unrelated_random_tasks() {
        for (dimension, n, seed) in [(10, 25, 5), (300, 25, 6), (962, 11, 7)] {
            let mut rng = rng_for(seed);
            let a_centre: Vec<f64> = (0..dimension).map(|_| unit_f64(&mut rng)).collect();
            let b_centre: Vec<f64> = (0..dimension).map(|_| unit_f64(&mut rng)).collect();
            let a = population(&a_centre, 0.2, n, &mut rng);
            let b = population(&b_centre, 0.2, n, &mut rng);
            let rmp = learned_between(&a, &b, dimension, seed);
            assert!(rmp < 0.05, "D = {dimension}, n = {n}: learned {rmp}");
        }
    }

    #[test]
    fn mfea2_learns_how_much_of_one_population_the_other_explains() {
        // A quarter of task 0 looks like task 1, which is all alike. Well separated, the
        // likelihood peaks at mixing weight w = 25 / (100 + 100), i.e. rmp = w K / (0.5 (K - 1))
        // = 0.5.
        let dimension = 20;
        let mut rng = rng_for(8);
        let a_centre: Vec<f64> = (0..dimension).map(|_| unit_f64(&mut rng)).collect();
        let b_centre: Vec<f64> = (0..dimension).map(|_| unit_f64(&mut rng)).collect();
        let b = population(&b_centre, 0.1, 100, &mut rng);
        let mut a = population(&a_centre, 0.1, 75, &mut rng);
        a.extend(population(&b_centre, 0.1, 25, &mut rng));
        let rmp = learned_between(&a, &b, dimension, 8);
        assert!((rmp - 0.5).abs() < 0.1, "learned {rmp}");
    }

    #[test]
    fn mfea2_learning_is_a_function_of_its_seed() {
        let mut rng = rng_for(9);
        let a = population(&[0.5; 30], 0.3, 20, &mut rng);
        let b = population(&[0.4; 30], 0.3, 20, &mut rng);
        assert_eq!(learned_between(&a, &b, 30, 10).to_bits(), learned_between(&a, &b, 30, 10).to_bits());
    }

    #[test]
    fn the_mixture_likelihood_survives_densities_far_below_the_smallest_double() {
        // ln densities of -5000 (e^-5000 underflows to 0): still finite and ordered.
        assert!((log_mixture(-5000.0, -5000.0, 0.25) + 5000.0).abs() < 1e-9);
        assert!(log_mixture(-5000.0, -9000.0, 0.25).is_finite());
    }

    fn event(layer: usize, donor: usize, receiver: usize, effective: bool) -> LayerTransfer {
        LayerTransfer { layer, donor, receiver, effective }
    }

    #[test]
    fn amfea_raises_after_an_effective_crossover_and_lowers_after_an_ineffective_one() {
        let options =
            AmfeaOptions { rmp_min: 0.1, rmp_max: 0.5, raise: 0.1, lower: 0.05, within_task: false };
        let mut rmp = RmpMatrices::uniform(3, 2, 0.3);
        options.update(&mut rmp, &[event(0, 1, 2, true), event(1, 2, 1, false), event(1, 2, 1, false)]);
        assert!((rmp.get(0, 1, 2) - 0.4).abs() < 1e-12);
        assert!((rmp.get(1, 2, 1) - 0.2).abs() < 1e-12);
        // Only the (layer, donor, receiver) of an event moves: not the reverse pair, not the
        // other layer, not the diagonal.
        assert_eq!(rmp.get(0, 2, 1), 0.3);
        assert_eq!(rmp.get(1, 1, 2), 0.3);
        assert_eq!(rmp.get(0, 1, 1), 1.0);
    }

    #[test]
    fn amfea_keeps_every_rmp_within_its_bounds() {
        let options =
            AmfeaOptions { rmp_min: 0.1, rmp_max: 0.5, raise: 0.1, lower: 0.05, within_task: false };
        let mut rmp = RmpMatrices::uniform(2, 1, 0.3);
        options.update(&mut rmp, &vec![event(0, 0, 1, true); 10]);
        options.update(&mut rmp, &vec![event(0, 1, 0, false); 10]);
        assert_eq!((rmp.get(0, 0, 1), rmp.get(0, 1, 0)), (0.5, 0.1));
        // From a bound the rule moves again at once.
        options.update(&mut rmp, &[event(0, 0, 1, false), event(0, 1, 0, true)]);
        assert!((rmp.get(0, 0, 1) - 0.45).abs() < 1e-12 && (rmp.get(0, 1, 0) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn amfea_holds_its_rmp_at_the_success_rate_its_defaults_name() {
        // One success in eleven: +0.05 once, -0.005 ten times.
        let options = AmfeaOptions::default();
        let mut rmp = RmpMatrices::uniform(2, 1, 0.3);
        let cycle = std::array::from_fn::<_, 11, _>(|i| event(0, 0, 1, i == 0));
        for _ in 0..100 {
            options.update(&mut rmp, &cycle);
        }
        assert!((rmp.get(0, 0, 1) - 0.3).abs() < 1e-9, "{}", rmp.get(0, 0, 1));
    }

    #[test]
    fn amfea_rejects_bounds_that_exclude_the_starting_rmp() {
        let options = AmfeaOptions { rmp_min: 0.4, ..AmfeaOptions::default() };
        let error = options.validate(0.3).unwrap_err().to_string();
        assert!(error.contains("rmp") && error.contains("0.3"), "{error}");
        let inverted = AmfeaOptions { rmp_min: 0.6, rmp_max: 0.5, ..AmfeaOptions::default() };
        assert!(inverted.validate(0.55).unwrap_err().to_string().contains("rmp_bounds"));
    }
}
