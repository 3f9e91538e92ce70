//! What mfea-dql keeps of a generation's reports for its learners: every genome's parameters
//! and every evaluation, passed on to the run's observer.
//!
//! Pure.

use std::collections::HashMap;

use crate::Result;
use crate::engine::Event;
use crate::engine::Observer;
use crate::eval::Evaluation;

/// What an observer saw of one generation that the learners need: every genome's parameters
/// and every evaluation, in report order. It passes every report on.
pub(super) struct Capture<'o> {
    pub(super) inner: &'o mut dyn Observer,
    pub(super) genomes: HashMap<u64, Stored>,
    pub(super) evaluations: Vec<Evaluation>,
}

/// A genome as the memories re-run it.
pub(super) enum Stored {
    Genes(Vec<f64>),
    Weights(Vec<f32>),
}

impl<'o> Capture<'o> {
    pub(super) fn new(inner: &'o mut dyn Observer) -> Self {
        Self { inner, genomes: HashMap::new(), evaluations: Vec::new() }
    }
}

impl Observer for Capture<'_> {
    fn observe(&mut self, event: Event<'_>) -> Result<()> {
        // The kinds the learners need; every report goes on as it is.
        if let Event::Genome(genome) = event {
            let stored = match genome.weights.is_empty() {
                true => Stored::Genes(genome.genes.to_vec()),
                false => Stored::Weights(genome.weights.to_vec()),
            };
            self.genomes.insert(genome.id, stored);
        } else if let Event::Evaluation { evaluation, .. } = event {
            self.evaluations.push(evaluation.clone());
        }
        self.inner.observe(event)
    }
}
