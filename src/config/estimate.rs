//! How much memory a run of an experiment needs at once, estimated from its settings before
//! anything runs (the limit and the refusal are in `footprint`).
//!
//! Not here: the settings themselves (see `mod.rs`).

use super::{AlgorithmSettings, Experiment};
use crate::Result;
use crate::env::TaskSpec;

impl Experiment {
    /// About how many bytes one generation holds at once: the evaluations of its candidates
    /// (every episode's result, in memory and encoded for the log) and the genes of parents,
    /// offspring and their queued log messages.
    pub fn generation_bytes(&self) -> Result<u64> {
        Ok(self.generation_estimate()?.0)
    }

    /// [`Experiment::generation_bytes`], and what lowers its largest part: the settings that
    /// part grows with.
    pub(crate) fn generation_estimate(&self) -> Result<(u64, &'static str)> {
        let parts = self.memory_parts()?;
        let bytes = parts.iter().fold(0u64, |sum, (_, bytes)| sum.saturating_add(*bytes));
        let hint =
            parts.iter().max_by_key(|(_, bytes)| *bytes).map_or("lower `population` or `episodes`", |p| p.0);
        Ok((bytes, hint))
    }

    /// The parts of a generation's memory, each with the advice that lowers it.
    fn memory_parts(&self) -> Result<Vec<(&'static str, u64)>> {
        let s = &self.settings;
        let (mfea, hybrid) = match &s.algorithm {
            AlgorithmSettings::Evolution(mfea) => (mfea, None),
            AlgorithmSettings::Hybrid { mfea, hybrid } => (mfea, Some(hybrid)),
            AlgorithmSettings::Gradient(gradient) => {
                // The replay memory (two observations, an action, a reward and a flag per
                // transition) and one evaluation's episodes.
                let obs = self.tasks.iter().map(|t| t.obs_dim() as u64).max().unwrap_or(0);
                let transitions =
                    gradient.transitions_held(self.tasks.iter().map(|t| t.discrete_actions().is_some()));
                let memory = (transitions as u64).saturating_mul(4 * (2 * obs + 3));
                let episodes = (s.episodes as u64).saturating_mul(crate::footprint::EVALUATION_EPISODE_BYTES);
                return Ok(vec![
                    ("lower `memory` (or `ddpg_memory`), the replay memory's transitions", memory),
                    ("lower `episodes`", episodes),
                ]);
            }
        };
        let dimension = self.layout()?.dimension as u64;
        let population = mfea.population as u64;
        let candidates = mfea.initial_evaluations(self.tasks.len()).max(population);
        let episodes = candidates.saturating_mul(s.episodes as u64);
        // mfea-dql: every task's replay memory, and a generation's stored episodes re-run.
        let learners = hybrid.map_or(0, |h| {
            let per_transition = |t: &TaskSpec| 4 * (2 * t.obs_dim() as u64 + 3);
            let generation = match h.memory_per_generation {
                0 => episodes.saturating_mul(s.max_steps as u64),
                stored => stored,
            };
            self.tasks
                .iter()
                .map(|t| {
                    let ring = if t.discrete_actions().is_some() { h.memory } else { h.ddpg_memory };
                    (ring as u64).saturating_add(generation).saturating_mul(per_transition(t))
                })
                .fold(0u64, u64::saturating_add)
        });
        Ok(vec![
            (
                "lower `population` or `episodes`",
                episodes.saturating_mul(crate::footprint::EVALUATION_EPISODE_BYTES),
            ),
            (
                "lower `hidden` (the genome's length grows with the square of its widths) or `population`",
                (3 * population).saturating_mul(dimension).saturating_mul(8),
            ),
            ("lower `memory`, `ddpg_memory` or `memory_per_generation`", learners),
        ])
    }
}
