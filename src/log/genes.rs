//! The compact gene encoding: a genome's genes written as a change to genes the reader already
//! holds, either a parent's (a mutation child differs from its parent in about one gene) or the
//! SBX prediction from its sibling (the second child of a crossover follows from the first and
//! the parents up to rounding in the last bits, and for mutated or clipped genes: each gene is
//! stored as the XOR of its bits with the prediction's, a small number). Lossless: the rebuilt
//! genes equal the originals bit for bit. `schemas/mfea_rl/v1/log.proto` (`CompactGenes`) states the rule an
//! outside reader follows; `analysis/rebuild_genes.py` is that reader in Python.
//!
//! Not here: bytes (the codec writes and reads the message) or deciding when to use it (the
//! recorder's option).

use std::collections::HashMap;

/// A genome's genes as a change to `base`'s (positions set to values), or to the sibling
/// prediction from `base` (every gene's bits XOR its residual).
#[derive(Debug, Clone, PartialEq)]
pub struct CompactGenes {
    pub base: u64,
    pub sibling: bool,
    pub positions: Vec<u32>,
    pub values: Vec<f64>,
    pub residual: Vec<u64>,
}

/// Bytes of `v` as a protobuf varint.
fn varint_len(v: u64) -> usize {
    (64 - v.leading_zeros() as usize).max(1).div_ceil(7)
}

/// The genes a reader (or the recorder, which mirrors it) holds: the survivors of the last
/// generation and every genome since.
#[derive(Debug, Clone, Default)]
pub struct HeldGenes {
    genes: HashMap<u64, Vec<f64>>,
    /// The genome recorded last, with its parents: the sibling candidate.
    last: Option<(u64, Vec<u64>)>,
}

impl HeldGenes {
    /// Holds a genome just recorded (a learned network without genes is not held).
    pub fn record(&mut self, id: u64, parents: &[u64], genes: &[f64]) {
        if !genes.is_empty() {
            self.genes.insert(id, genes.to_vec());
        }
        self.last = Some((id, parents.to_vec()));
    }

    /// A generation ended: keep only its survivors.
    pub(crate) fn keep_survivors(&mut self, survivors: impl IntoIterator<Item = u64>) {
        let keep: std::collections::HashSet<u64> = survivors.into_iter().collect();
        self.genes.retain(|id, _| keep.contains(id));
        self.last = None;
    }

    /// Starts from a population's genes (a resumed run's survivors).
    pub fn hold_population<'a>(&mut self, members: impl IntoIterator<Item = (u64, &'a [f64])>) {
        self.genes = members.into_iter().map(|(id, genes)| (id, genes.to_vec())).collect();
        self.last = None;
    }

    /// The cheapest compact form of `genes` (of a genome with `parents`), if it is smaller than
    /// the genes themselves (8 bytes each).
    pub fn encode(&self, parents: &[u64], genes: &[f64]) -> Option<CompactGenes> {
        let mut best: Option<(usize, CompactGenes)> = None;
        let mut consider = |bytes: usize, compact: CompactGenes| {
            if best.as_ref().is_none_or(|(b, _)| bytes < *b) {
                best = Some((bytes, compact));
            }
        };
        if let (Some((last, last_parents)), [a, b]) = (&self.last, parents)
            && last_parents.as_slice() == parents
            && let (Some(c), Some(a), Some(b)) = (self.genes.get(last), self.genes.get(a), self.genes.get(b))
            && a.len() == genes.len()
            && b.len() == genes.len()
            && c.len() == genes.len()
        {
            let residual: Vec<u64> = sibling_prediction(a, b, c)
                .iter()
                .zip(genes)
                .map(|(p, g)| p.to_bits() ^ g.to_bits())
                .collect();
            let bytes = residual.iter().map(|&r| varint_len(r)).sum();
            consider(
                bytes,
                CompactGenes { base: *last, sibling: true, positions: vec![], values: vec![], residual },
            );
        }
        for parent in parents {
            if let Some(start) = self.genes.get(parent).filter(|s| s.len() == genes.len()) {
                let positions: Vec<u32> = (0..genes.len())
                    .filter(|&i| start[i].to_bits() != genes[i].to_bits())
                    .map(|i| i as u32)
                    .collect();
                let bytes = positions.iter().map(|&p| varint_len(p as u64) + 8).sum();
                let values = positions.iter().map(|&i| genes[i as usize]).collect();
                consider(
                    bytes,
                    CompactGenes { base: *parent, sibling: false, positions, values, residual: vec![] },
                );
            }
        }
        best.filter(|(bytes, _)| bytes + 16 < 8 * genes.len()).map(|(_, compact)| compact)
    }

    /// The genes `compact` stands for, in genome `id` with `parents`; why not, for a reference to
    /// genes not held or a position out of range.
    pub fn decode(
        &self,
        id: u64,
        parents: &[u64],
        compact: &CompactGenes,
    ) -> Result<Vec<f64>, BadCompactGenes> {
        let held = |other: u64| self.genes.get(&other).ok_or(BadCompactGenes::NotHeld { genome: id, other });
        let base = held(compact.base)?;
        let mut genes = if compact.sibling {
            let [a, b] = parents else {
                return Err(BadCompactGenes::SiblingParents { genome: id, parents: parents.len() });
            };
            let (a, b) = (held(*a)?, held(*b)?);
            if a.len() != base.len() || b.len() != base.len() {
                return Err(BadCompactGenes::SiblingLengths { genome: id });
            }
            if compact.residual.len() != base.len() {
                return Err(BadCompactGenes::ResidualLength {
                    genome: id,
                    residual: compact.residual.len(),
                    genes: base.len(),
                });
            }
            let predicted = sibling_prediction(a, b, base);
            predicted.iter().zip(&compact.residual).map(|(p, r)| f64::from_bits(p.to_bits() ^ r)).collect()
        } else if !compact.residual.is_empty() {
            return Err(BadCompactGenes::ResidualWithoutSibling { genome: id });
        } else {
            base.clone()
        };
        if compact.positions.len() != compact.values.len() {
            return Err(BadCompactGenes::PositionsAndValues {
                genome: id,
                positions: compact.positions.len(),
                values: compact.values.len(),
            });
        }
        let count = genes.len();
        for (&position, &value) in compact.positions.iter().zip(&compact.values) {
            let slot = genes.get_mut(position as usize).ok_or(BadCompactGenes::PositionOutOfRange {
                genome: id,
                position,
                genes: count,
            })?;
            *slot = value;
        }
        Ok(genes)
    }
}

/// Why a genome's compact genes cannot be rebuilt from the genes held: its log is damaged.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BadCompactGenes {
    #[error(
        "genome {genome}'s compact genes refer to genome {other}, whose genes are not held at that point"
    )]
    NotHeld { genome: u64, other: u64 },
    #[error("genome {genome}'s genes are a sibling prediction, but it has {parents} parents")]
    SiblingParents { genome: u64, parents: usize },
    #[error("genome {genome}'s parents and sibling have genes of different lengths")]
    SiblingLengths { genome: u64 },
    #[error("genome {genome}'s sibling residual has {residual} values for {genes} genes")]
    ResidualLength { genome: u64, residual: usize, genes: usize },
    #[error("genome {genome}'s compact genes have a residual but no sibling")]
    ResidualWithoutSibling { genome: u64 },
    #[error("genome {genome}'s compact genes have {positions} positions and {values} values")]
    PositionsAndValues { genome: u64, positions: usize, values: usize },
    #[error("genome {genome}'s compact genes set gene {position} of {genes}")]
    PositionOutOfRange { genome: u64, position: u32, genes: usize },
}

/// The second SBX child of parents `a` and `b` whose first child is `c`, gene by gene in binary64
/// exactly as `CompactGenes` documents (no fused operations: Rust does not contract them).
pub fn sibling_prediction(a: &[f64], b: &[f64], c: &[f64]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .zip(c)
        .map(|((&a, &b), &c)| {
            if a == b {
                return c;
            }
            let beta = (2.0 * c - a - b) / (a - b);
            let p = 0.5 * ((1.0 - beta) * a + (1.0 + beta) * b);
            // For a finite p, clamp is exactly "0 where p < 0, 1 where p > 1".
            if p.is_finite() { p.clamp(0.0, 1.0) } else { c }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mfea::operators::{polynomial_mutation, sbx};
    use crate::rng::{Rng, rng_for, unit_f64};

    fn random_genes(n: usize, rng: &mut Rng) -> Vec<f64> {
        (0..n).map(|_| unit_f64(rng)).collect()
    }

    #[test]
    fn crossover_and_mutation_children_rebuild_bit_for_bit_from_few_positions() {
        let mut rng = rng_for(7);
        for trial in 0..200 {
            let (a, b) = (random_genes(300, &mut rng), random_genes(300, &mut rng));
            let mut held = HeldGenes::default();
            held.hold_population([(1, a.as_slice()), (2, b.as_slice())]);
            let (mut c1, mut c2) = (vec![0.0; 300], vec![0.0; 300]);
            sbx(&a, &b, 2.0, &mut rng, &mut c1, &mut c2);
            polynomial_mutation(&mut c1, 5.0, 1.0 / 300.0, &mut rng);
            polynomial_mutation(&mut c2, 5.0, 1.0 / 300.0, &mut rng);
            // The first child has no cheaper form; the second follows from it.
            assert!(held.encode(&[1, 2], &c1).is_none(), "trial {trial}");
            held.record(10, &[1, 2], &c1);
            let compact = held.encode(&[1, 2], &c2).expect("a sibling prediction");
            let bytes: usize = compact.residual.iter().map(|&r| varint_len(r)).sum();
            assert!(compact.sibling && bytes < 300 * 4, "trial {trial}: {bytes} bytes");
            let rebuilt = held.decode(11, &[1, 2], &compact).unwrap();
            assert_eq!(
                rebuilt.iter().map(|g| g.to_bits()).collect::<Vec<_>>(),
                c2.iter().map(|g| g.to_bits()).collect::<Vec<_>>()
            );
            held.record(11, &[1, 2], &c2);
            // A mutation child: its parent and the genes that moved.
            let mut m = a.clone();
            polynomial_mutation(&mut m, 5.0, 1.0 / 300.0, &mut rng);
            let compact = held.encode(&[1], &m).expect("the parent and its moved genes");
            assert!(!compact.sibling && compact.base == 1 && compact.positions.len() <= 12);
            assert_eq!(held.decode(12, &[1], &compact).unwrap(), m);
        }
    }

    #[test]
    fn a_reference_to_genes_not_held_is_refused() {
        let mut held = HeldGenes::default();
        held.hold_population([(1, [0.5, 0.5].as_slice())]);
        held.record(5, &[1], &[0.5, 0.25]);
        held.keep_survivors([1]);
        let compact =
            CompactGenes { base: 5, sibling: false, positions: vec![], values: vec![], residual: vec![] };
        let error = held.decode(6, &[5], &compact).unwrap_err();
        assert_eq!(error, BadCompactGenes::NotHeld { genome: 6, other: 5 });
        assert!(error.to_string().contains("refer to genome 5"), "{error}");
        let out_of_range =
            CompactGenes { base: 1, sibling: false, positions: vec![2], values: vec![0.1], residual: vec![] };
        let error = held.decode(6, &[1], &out_of_range).unwrap_err();
        assert_eq!(error, BadCompactGenes::PositionOutOfRange { genome: 6, position: 2, genes: 2 });
        assert!(error.to_string().contains("set gene 2 of 2"), "{error}");
        let no_parents =
            CompactGenes { base: 1, sibling: true, positions: vec![], values: vec![], residual: vec![0; 2] };
        let error = held.decode(6, &[1], &no_parents).unwrap_err();
        assert_eq!(error, BadCompactGenes::SiblingParents { genome: 6, parents: 1 });
        assert!(error.to_string().contains("has 1 parents"), "{error}");
        let short =
            CompactGenes { base: 1, sibling: true, positions: vec![], values: vec![], residual: vec![0] };
        let error = held.decode(6, &[1, 1], &short).unwrap_err();
        assert_eq!(error, BadCompactGenes::ResidualLength { genome: 6, residual: 1, genes: 2 });
        assert!(error.to_string().contains("residual has 1 values for 2 genes"), "{error}");
    }
}
