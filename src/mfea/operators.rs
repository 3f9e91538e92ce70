//! The variation operators, as in the MFEA of Gupta et al. (and the paper's code): simulated
//! binary crossover (SBX) and polynomial mutation on genes in [0, 1]; and the variants of
//! DDMTOLab's MFEA (`operators = "ddmtolab"`): SBX with variable swap on half the genes, Deb's
//! bounded polynomial mutation. Every random draw comes from the `rng` passed in, in the order
//! documented on each function; powers use `detmath`, so the same draws give the same genes on
//! every machine.

use crate::detmath::pow_unit;
use crate::rng::{Rng, unit_f64};

/// SBX without variable swap: for each gene (ascending), one draw `u`; spread
/// `beta = (2u)^(1/(eta+1))` if `u <= 0.5`, else `(2(1-u))^(-1/(eta+1))`; then
/// `c1 = ((1+beta) p1 + (1-beta) p2) / 2`, `c2 = ((1-beta) p1 + (1+beta) p2) / 2`, both clipped
/// to [0, 1].
pub fn sbx(p1: &[f64], p2: &[f64], eta: f64, rng: &mut Rng, c1: &mut [f64], c2: &mut [f64]) {
    let exponent = 1.0 / (eta + 1.0);
    for i in 0..p1.len() {
        let beta = spread(unit_f64(rng), exponent);
        (c1[i], c2[i]) = blend(p1[i], p2[i], beta);
    }
}

/// SBX's spread for the draw `u`: `(2u)^(1/(eta+1))` if `u <= 0.5`, else `(2(1-u))^(-1/(eta+1))`.
fn spread(u: f64, exponent: f64) -> f64 {
    if u <= 0.5 {
        // u may be 0: 0^exponent = 0.
        if u == 0.0 { 0.0 } else { pow_unit(2.0 * u, exponent) }
    } else {
        pow_unit(2.0 * (1.0 - u), -exponent)
    }
}

/// SBX's two children of one gene: `((1+beta) p1 + (1-beta) p2) / 2` and
/// `((1-beta) p1 + (1+beta) p2) / 2`, clipped to [0, 1].
fn blend(p1: f64, p2: f64, beta: f64) -> (f64, f64) {
    let c1 = 0.5 * ((1.0 + beta) * p1 + (1.0 - beta) * p2);
    let c2 = 0.5 * ((1.0 - beta) * p1 + (1.0 + beta) * p2);
    (c1.clamp(0.0, 1.0), c2.clamp(0.0, 1.0))
}

/// For each gene (ascending), one draw decides whether it mutates (`< prob`); a mutating gene x
/// takes a second draw `u` and becomes `moved(x, u)` clipped to [0, 1]. Returns how many mutated.
fn mutate_genes(genes: &mut [f64], prob: f64, rng: &mut Rng, moved: impl Fn(f64, f64) -> f64) -> usize {
    let mut mutated = 0;
    for x in genes.iter_mut() {
        if unit_f64(rng) >= prob {
            continue;
        }
        mutated += 1;
        *x = moved(*x, unit_f64(rng)).clamp(0.0, 1.0);
    }
    mutated
}

/// SBX as DDMTOLab's MFEA does it: for each gene (ascending), three draws: `u` for the spread
/// beta (as [`sbx`]), a draw below 0.5 negating beta (the variable swap), and a draw below 0.5
/// setting beta to 1 (the gene is not crossed: each child keeps its own parent's). Then
/// `c1 = ((1+beta) p1 + (1-beta) p2) / 2`, `c2 = ((1-beta) p1 + (1+beta) p2) / 2`, clipped to
/// [0, 1].
pub(crate) fn sbx_swapping(p1: &[f64], p2: &[f64], eta: f64, rng: &mut Rng, c1: &mut [f64], c2: &mut [f64]) {
    let exponent = 1.0 / (eta + 1.0);
    for i in 0..p1.len() {
        let mut beta = spread(unit_f64(rng), exponent);
        if unit_f64(rng) < 0.5 {
            beta = -beta;
        }
        if unit_f64(rng) < 0.5 {
            beta = 1.0;
        }
        (c1[i], c2[i]) = blend(p1[i], p2[i], beta);
    }
}

/// Deb's bounded polynomial mutation in place, for genes in [0, 1] (DDMTOLab's): for each gene
/// (ascending), one draw decides whether it mutates (`< prob`); a mutating gene x takes a second
/// draw `u` and moves by `(2u + (1-2u)(1-x)^(eta+1))^(1/(eta+1)) - 1` if `u <= 0.5`, else by
/// `1 - (2(1-u) + 2(u-0.5) x^(eta+1))^(1/(eta+1))`, then is clipped to [0, 1]. Returns how many
/// genes mutated.
pub(crate) fn bounded_polynomial_mutation(genes: &mut [f64], eta: f64, prob: f64, rng: &mut Rng) -> usize {
    let exponent = 1.0 / (eta + 1.0);
    // t^(eta+1) and t^(1/(eta+1)) for t in [0, 1].
    let power = |t: f64, e: f64| if t <= 0.0 { 0.0 } else { pow_unit(t.min(1.0), e) };
    mutate_genes(genes, prob, rng, |x, u| {
        let delta = if u <= 0.5 {
            power(2.0 * u + (1.0 - 2.0 * u) * power(1.0 - x, eta + 1.0), exponent) - 1.0
        } else {
            1.0 - power(2.0 * (1.0 - u) + 2.0 * (u - 0.5) * power(x, eta + 1.0), exponent)
        };
        x + delta
    })
}

/// Polynomial mutation in place, for genes in [0, 1]: for each gene (ascending), one draw
/// decides whether it mutates (`< prob`); a mutating gene takes a second draw `u` and moves to
/// `x + ((2u)^(1/(eta+1)) - 1) x` if `u <= 0.5`, else `x + (1 - (2(1-u))^(1/(eta+1))) (1 - x)`,
/// which stays in [0, 1]. Returns how many genes mutated.
pub fn polynomial_mutation(genes: &mut [f64], eta: f64, prob: f64, rng: &mut Rng) -> usize {
    let exponent = 1.0 / (eta + 1.0);
    mutate_genes(genes, prob, rng, |x, u| {
        if u <= 0.5 {
            let delta = if u == 0.0 { -1.0 } else { pow_unit(2.0 * u, exponent) - 1.0 };
            x + delta * x
        } else {
            let delta = 1.0 - pow_unit(2.0 * (1.0 - u), exponent);
            x + delta * (1.0 - x)
        }
    })
}

pub use crate::rng::below;

/// A uniformly random permutation of `0..n` (Fisher-Yates from the top, one draw per swap).
pub fn permutation(n: usize, rng: &mut Rng) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = below(i + 1, rng);
        order.swap(i, j);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    #[test]
    fn sbx_children_stay_in_bounds_and_are_symmetric_about_the_parents_mean() {
        let mut rng = rng_for(1);
        let p1: Vec<f64> = (0..1000).map(|_| unit_f64(&mut rng)).collect();
        let p2: Vec<f64> = (0..1000).map(|_| unit_f64(&mut rng)).collect();
        let (mut c1, mut c2) = (vec![0.0; 1000], vec![0.0; 1000]);
        sbx(&p1, &p2, 2.0, &mut rng, &mut c1, &mut c2);
        let mut unclipped = 0;
        for i in 0..1000 {
            assert!((0.0..=1.0).contains(&c1[i]) && (0.0..=1.0).contains(&c2[i]));
            if c1[i] > 0.0 && c1[i] < 1.0 && c2[i] > 0.0 && c2[i] < 1.0 {
                unclipped += 1;
                assert!(((c1[i] + c2[i]) - (p1[i] + p2[i])).abs() < 1e-12, "gene {i}");
            }
        }
        assert!(unclipped > 500);
    }

    #[test]
    fn sbx_spread_follows_its_distribution_index() {
        // With eta = 2, P(beta <= 1) = 0.5 and P(beta <= b) = b^3 / 2 for b <= 1.
        let mut rng = rng_for(2);
        let (p1, p2) = (vec![0.4; 20_000], vec![0.6; 20_000]);
        let (mut c1, mut c2) = (vec![0.0; 20_000], vec![0.0; 20_000]);
        sbx(&p1, &p2, 2.0, &mut rng, &mut c1, &mut c2);
        let beta: Vec<f64> = c1.iter().zip(&c2).map(|(a, b)| (b - a).abs() / 0.2).collect();
        let share = |limit: f64| beta.iter().filter(|&&b| b <= limit).count() as f64 / beta.len() as f64;
        assert!((share(1.0) - 0.5).abs() < 0.02, "{}", share(1.0));
        assert!((share(0.5) - 0.0625).abs() < 0.01, "{}", share(0.5));
    }

    #[test]
    fn polynomial_mutation_touches_about_prob_times_d_genes_and_stays_in_bounds() {
        let mut rng = rng_for(3);
        let mut total = 0;
        for _ in 0..200 {
            let mut genes: Vec<f64> = (0..500).map(|_| unit_f64(&mut rng)).collect();
            let before = genes.clone();
            let mutated = polynomial_mutation(&mut genes, 5.0, 1.0 / 500.0, &mut rng);
            total += mutated;
            let changed = genes.iter().zip(&before).filter(|(a, b)| a != b).count();
            assert!(changed <= mutated);
            assert!(genes.iter().all(|g| (0.0..=1.0).contains(g)));
        }
        // Expected 200 mutations (1 per genome); a binomial with sd ~14.
        assert!((150..=250).contains(&total), "{total}");
    }

    #[test]
    fn swapping_sbx_keeps_about_half_the_genes_and_swaps_about_half_the_rest() {
        let mut rng = rng_for(5);
        let (p1, p2) = (vec![0.3; 20_000], vec![0.7; 20_000]);
        let (mut c1, mut c2) = (vec![0.0; 20_000], vec![0.0; 20_000]);
        sbx_swapping(&p1, &p2, 2.0, &mut rng, &mut c1, &mut c2);
        let kept = c1.iter().zip(&c2).filter(|(a, b)| **a == 0.3 && **b == 0.7).count() as f64 / 20_000.0;
        // Crossed genes: c1 above the midpoint means beta < 0 (swapped; beta = 0 is measure zero).
        let swapped = c1.iter().filter(|&&a| a > 0.5).count() as f64 / 20_000.0;
        assert!((kept - 0.5).abs() < 0.02 && (swapped - 0.25).abs() < 0.02, "{kept} {swapped}");
        for i in 0..20_000 {
            assert!(((c1[i] + c2[i]) - 1.0).abs() < 1e-12 && (0.0..=1.0).contains(&c1[i]));
        }
    }

    #[test]
    fn bounded_polynomial_mutation_stays_in_bounds_and_moves_a_gene_at_an_end_only_inwards() {
        let mut rng = rng_for(6);
        // In the middle every mutation moves the gene; at an end, the half of the draws that
        // would push it outwards leave it there.
        for (start, share) in [(0.5, 1.0), (0.0, 0.5), (1.0, 0.5)] {
            let mut genes = vec![start; 5_000];
            let mutated = bounded_polynomial_mutation(&mut genes, 5.0, 0.5, &mut rng);
            assert!((2_300..2_700).contains(&mutated), "{mutated}");
            assert!(genes.iter().all(|g| (0.0..=1.0).contains(g)));
            let moved = genes.iter().filter(|&&g| g != start).count() as f64 / mutated as f64;
            assert!((moved - share).abs() < 0.05, "{start}: moved {moved} of the mutated");
        }
    }

    #[test]
    fn permutations_cover_every_index_once() {
        let mut rng = rng_for(4);
        let mut order = permutation(101, &mut rng);
        assert_ne!(order, (0..101).collect::<Vec<_>>());
        order.sort();
        assert_eq!(order, (0..101).collect::<Vec<_>>());
    }
}
