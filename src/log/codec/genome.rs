//! The `/genomes` messages: every policy created, with its genes (or compact genes) or learned
//! weights, written by hand from the borrowed genes (genomes are most of a log).

use super::super::genes::{CompactGenes, HeldGenes};
use super::super::proto;
use super::{Decode, Encode, RunShape};
use crate::engine::{GenomeEvent, GenomeRecord, Operator};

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
fn encode_genome(e: &GenomeEvent, compact: Option<&CompactGenes>, buf: &mut Vec<u8>) {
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
impl Encode for GenomeEvent<'_> {
    /// With `held`, the genes go as a change to genes written before where that is smaller.
    fn encode(&self, held: Option<&mut HeldGenes>) -> Vec<u8> {
        let mut data = Vec::new();
        match held {
            Some(held) => {
                let compact = held.encode(&self.parents, self.genes);
                encode_genome(self, compact.as_ref(), &mut data);
                held.record(self.id, &self.parents, self.genes);
            }
            None => encode_genome(self, None, &mut data),
        }
        data
    }

    fn clock(&self) -> Option<u32> {
        Some(self.generation)
    }
}

/// Checked against the run: its gene count (or its task network's weights, for a learner's
/// genome), its tasks, and genes in [0, 1]; compact genes are rebuilt from those held.
impl Decode<proto::Genome> for GenomeRecord {
    fn from_message(g: proto::Genome, run: &mut RunShape) -> Result<Self, String> {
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
        let mut genome = GenomeRecord {
            id: g.id,
            generation: g.generation,
            operator,
            parents: g.parents,
            skill_factor: g.skill_factor as usize,
            genes: g.genes,
            weights: g.weights,
        };
        if let Some(c) = g.compact {
            let compact = CompactGenes {
                base: c.base,
                sibling: c.sibling,
                positions: c.positions,
                values: c.values,
                residual: c.residual,
            };
            genome.genes =
                run.held.decode(genome.id, &genome.parents, &compact).map_err(|e| e.to_string())?;
        }
        let genes_fit = genome.genes.len() == run.dimension
            || (run.mixed && genome.genes.is_empty() && !genome.weights.is_empty());
        if !genes_fit || genome.skill_factor >= run.tasks {
            return Err(format!(
                "genome {} has {} genes and skill factor {} (the run has {} genes and {} tasks)",
                genome.id,
                genome.genes.len(),
                genome.skill_factor,
                run.dimension,
                run.tasks
            ));
        }
        let expected = run.weights.get(genome.skill_factor).copied().unwrap_or(0);
        let weights_fit = genome.weights.len() == expected || (run.mixed && genome.weights.is_empty());
        if !weights_fit {
            return Err(format!(
                "genome {} has {} learned weights (the network of its task has {expected})",
                genome.id,
                genome.weights.len(),
            ));
        }
        // Genes live in [0, 1]; anything else would decode to weights no run made.
        if let Some((i, gene)) = genome.genes.iter().enumerate().find(|(_, g)| !(0.0..=1.0).contains(*g)) {
            return Err(format!("genome {} has gene {i} = {gene}, outside [0, 1]", genome.id));
        }
        run.held.record(genome.id, &genome.parents, &genome.genes);
        Ok(genome)
    }

    fn generation(&self) -> Option<u32> {
        Some(self.generation)
    }

    fn summarise(&mut self, _: &RunShape) {
        (self.genes, self.weights) = (Vec::new(), Vec::new());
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
