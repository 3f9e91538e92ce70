//! The keys of mfea-dql (`updates_per_generation`, `memory_per_generation`,
//! `migration_period`, `refine`, `refine_steps`, `refinement`), `shared_trunk` (which
//! multitask-dql shares), and mfea-dql's settings: its learners take the gradient keys that
//! shape an update, never those of acting.
//!
//! Not here: the algorithm (see `mfea::Hybrid`).

use serde::Deserialize;
use toml::Spanned;

use super::MAX_GENERATIONS;
use super::gradient::both_learners;
use super::load::SettingsTable;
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

/// mfea-dql's settings from `[defaults]` then the experiment's table: the keys of DQN and of
/// DDPG go to the learner they fit (both take the shared ones), then its own keys. (The keys of
/// the learners' own acting and schedule, which they never use, are refused by `learners`.)
pub(super) fn hybrid_settings(
    at: &Locator,
    defaults: Option<&SettingsTable>,
    e: &SettingsTable,
) -> Result<HybridSettings> {
    let (dqn, ddpg, dqn_settings, ddpg_settings) = both_learners(at, defaults, e)?;
    let mut h = HybridSettings { dqn: dqn_settings, ddpg: ddpg_settings, ..HybridSettings::default() };
    // The learners' defaults differ from the hybrid's: take only what a table sets.
    let set = |key: fn(&SettingsTable) -> bool| key(e) || defaults.is_some_and(key);
    if set(|t| t.gradient.memory.is_some()) {
        (h.memory, h.ddpg_memory) = (dqn.training.memory, ddpg.training.memory);
    }
    if set(|t| t.gradient.log_every.is_some()) {
        h.log_every = dqn.training.log_every;
    }
    (h.batch, h.truncation_is_terminal) = (dqn.training.batch, dqn.training.truncation_is_terminal);
    if let Some(d) = defaults {
        d.hybrid.apply(&mut h, at)?;
    }
    e.hybrid.apply(&mut h, at)?;
    Ok(h)
}
