//! The keys of mfea-dql (`updates_per_generation`, `memory_per_generation`,
//! `migration_period`, `refine`, `refine_steps`, `refinement`), `shared_trunk` (which
//! multitask-dql shares), and mfea-dql's settings: its learners take the gradient keys that
//! shape an update, never those of acting.
//!
//! Not here: the algorithm (see `mfea::Hybrid`).

use serde::Deserialize;
use toml::Spanned;

use super::MAX_GENERATIONS;
use super::locator::Locator;
use crate::Result;
use crate::mfea::{HybridSettings, MAX_POPULATION};

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct HybridKeys {
    pub updates_per_generation: Option<Spanned<i64>>,
    pub memory_per_generation: Option<Spanned<i64>>,
    pub migration_period: Option<Spanned<i64>>,
    pub refine: Option<Spanned<i64>>,
    pub refine_steps: Option<Spanned<i64>>,
    pub refinement: Option<Spanned<String>>,
    pub shared_trunk: Option<Spanned<bool>>,
}

impl HybridKeys {
    /// Applies mfea-dql's own keys present to `h`.
    pub fn apply(&self, h: &mut HybridSettings, at: &Locator) -> Result<()> {
        if let Some(v) = &self.updates_per_generation {
            h.updates_per_generation = at.count(v, "updates_per_generation", 0, 1_000_000_000)?;
        }
        if let Some(v) = &self.memory_per_generation {
            h.memory_per_generation = at.count(v, "memory_per_generation", 0, 1_000_000_000)?;
        }
        if let Some(v) = &self.migration_period {
            h.migration_period = at.count(v, "migration_period", 0, MAX_GENERATIONS as i64)?;
        }
        if let Some(v) = &self.refine {
            h.refine = at.count(v, "refine", 0, MAX_POPULATION as i64)?;
        }
        if let Some(v) = &self.refine_steps {
            h.refine_steps = at.count(v, "refine_steps", 1, 1_000_000_000)?;
        }
        if let Some(v) = &self.shared_trunk {
            h.shared_trunk = *v.get_ref();
        }
        if let Some(v) = &self.refinement {
            h.lamarckian =
                at.choice(v, "refinement", &["lamarckian", "baldwinian"], |n| Some(n == "lamarckian"))?;
        }
        Ok(())
    }
}
