//! The `/genomes` messages: every policy created, with its genes (or compact genes) or learned
//! weights, written by hand from the borrowed genes (genomes are most of a log).

use super::super::genes::CompactGenes;
use super::super::proto;
use crate::engine::{GenomeEvent, Operator};

/// A genome as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenomeRecord {
    pub id: u64,
    pub generation: u32,
    pub operator: Operator,
    pub parents: Vec<u64>,
    pub skill_factor: usize,
    /// An evolved genome's genes; empty for a learned network.
    pub genes: Vec<f64>,
    /// A learned network's weights; empty for an evolved genome.
    pub weights: Vec<f32>,
}

impl GenomeRecord {
    /// What the policy is made of.
    pub fn parameters(&self) -> crate::eval::Parameters<'_> {
        if self.weights.is_empty() {
            crate::eval::Parameters::Genes(&self.genes)
        } else {
            crate::eval::Parameters::Weights(&self.weights)
        }
    }
}

impl From<Operator> for proto::Operator {
    fn from(op: Operator) -> Self {
        match op {
            Operator::Initial => proto::Operator::Initial,
            Operator::Crossover => proto::Operator::Crossover,
            Operator::Mutation => proto::Operator::Mutation,
            Operator::Transfer => proto::Operator::Transfer,
            Operator::Gradient => proto::Operator::Gradient,
            Operator::Migration => proto::Operator::Migration,
            Operator::Refinement => proto::Operator::Refinement,
        }
    }
}

#[cfg(test)]
fn genome_to_proto(e: &GenomeEvent, compact: Option<&CompactGenes>) -> proto::Genome {
    proto::Genome {
        id: e.id,
        generation: e.generation,
        operator: proto::Operator::from(e.operator) as i32,
        parents: e.parents.clone(),
        skill_factor: e.skill_factor as u32,
        genes: if compact.is_some() { Vec::new() } else { e.genes.to_vec() },
        weights: e.weights.to_vec(),
        compact: compact.map(proto::CompactGenes::from),
    }
}

impl From<&CompactGenes> for proto::CompactGenes {
    fn from(c: &CompactGenes) -> Self {
        proto::CompactGenes {
            base: c.base,
            sibling: c.sibling,
            positions: c.positions.clone(),
            values: c.values.clone(),
            residual: c.residual.clone(),
        }
    }
}

/// The bytes of `genome_to_proto(e, compact).encode_to_vec()`, written straight from the
/// borrowed genes (one copy instead of two: genomes are most of a log). Follows prost's proto3
/// rules: fields at their default are skipped, repeated numbers are packed. With `compact`, the
/// genes are left out for it.
pub(in crate::log) fn encode_genome(e: &GenomeEvent, compact: Option<&CompactGenes>, buf: &mut Vec<u8>) {
    use prost::encoding::{double, float, int32, uint32, uint64};
    let operator = proto::Operator::from(e.operator) as i32;
    let skill_factor = e.skill_factor as u32;
    buf.reserve(32 + 10 * e.parents.len() + 8 * e.genes.len() + 4 * e.weights.len());
    if e.id != 0 {
        uint64::encode(1, &e.id, buf);
    }
    if e.generation != 0 {
        uint32::encode(2, &e.generation, buf);
    }
    if operator != 0 {
        int32::encode(3, &operator, buf);
    }
    uint64::encode_packed(4, &e.parents, buf);
    if skill_factor != 0 {
        uint32::encode(5, &skill_factor, buf);
    }
    if compact.is_none() {
        double::encode_packed(6, e.genes, buf);
    }
    float::encode_packed(7, e.weights, buf);
    if let Some(compact) = compact {
        prost::encoding::message::encode(8, &proto::CompactGenes::from(compact), buf);
    }
}

/// A genome as stored, and its compact genes if it has them instead of `genes`.
impl TryFrom<proto::Genome> for (GenomeRecord, Option<CompactGenes>) {
    type Error = String;

    fn try_from(g: proto::Genome) -> std::result::Result<Self, String> {
        let operator = match proto::Operator::try_from(g.operator) {
            Ok(proto::Operator::Initial) => Operator::Initial,
            Ok(proto::Operator::Crossover) => Operator::Crossover,
            Ok(proto::Operator::Mutation) => Operator::Mutation,
            Ok(proto::Operator::Transfer) => Operator::Transfer,
            Ok(proto::Operator::Gradient) => Operator::Gradient,
            Ok(proto::Operator::Migration) => Operator::Migration,
            Ok(proto::Operator::Refinement) => Operator::Refinement,
            _ => return Err(format!("genome {} has an unknown operator {}", g.id, g.operator)),
        };
        if g.compact.is_some() && !g.genes.is_empty() {
            return Err(format!("genome {} has both genes and compact genes", g.id));
        }
        let compact = g.compact.map(|c| CompactGenes {
            base: c.base,
            sibling: c.sibling,
            positions: c.positions,
            values: c.values,
            residual: c.residual,
        });
        let record = GenomeRecord {
            id: g.id,
            generation: g.generation,
            operator,
            parents: g.parents,
            skill_factor: g.skill_factor as usize,
            genes: g.genes,
            weights: g.weights,
        };
        Ok((record, compact))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    #[test]
    fn the_hand_encoded_genome_is_exactly_prosts_encoding() {
        let genes = [0.25, 1.0, 0.0, 0.123456789];
        for (id, generation, operator, parents, skill_factor, genes) in [
            (0, 0, Operator::Initial, vec![], 0, &genes[..]),
            (17, 3, Operator::Crossover, vec![4, 9], 2, &genes[..]),
            (300, 60, Operator::Mutation, vec![0], 1, &genes[..0]),
        ] {
            let event = GenomeEvent { id, generation, operator, parents, skill_factor, genes, weights: &[] };
            let mut ours = Vec::new();
            encode_genome(&event, None, &mut ours);
            assert_eq!(ours, genome_to_proto(&event, None).encode_to_vec());
            let compact = CompactGenes {
                base: 3,
                sibling: true,
                positions: vec![1, 700],
                values: vec![0.5, 1.0],
                residual: vec![0, 1 << 40, 3],
            };
            let mut ours = Vec::new();
            encode_genome(&event, Some(&compact), &mut ours);
            assert_eq!(ours, genome_to_proto(&event, Some(&compact)).encode_to_vec());
        }
        let weights = [0.5f32, -1.25, 3e-8];
        let learned = GenomeEvent {
            id: 4,
            generation: 4,
            operator: Operator::Gradient,
            parents: vec![3],
            skill_factor: 0,
            genes: &[],
            weights: &weights,
        };
        let mut ours = Vec::new();
        encode_genome(&learned, None, &mut ours);
        assert_eq!(ours, genome_to_proto(&learned, None).encode_to_vec());
    }
}
