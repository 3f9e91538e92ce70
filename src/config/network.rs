//! The keys every experiment takes, whatever its algorithm: the networks (`hidden`,
//! `activation`, `shared_layers`, `weight_range`), the fitness protocol (`episodes`,
//! `max_steps`) and the study (`test_episodes`, `runs`).
//!
//! Not here: which of them a learner refuses (see `load`).

use serde::Deserialize;
use toml::Spanned;

use super::Draft;
use super::locator::Locator;
use crate::Result;
use crate::policy::Activation;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NetworkKeys {
    pub episodes: Option<Spanned<i64>>,
    pub max_steps: Option<Spanned<i64>>,
    pub test_episodes: Option<Spanned<i64>>,
    pub runs: Option<Spanned<i64>>,
    pub hidden: Option<Spanned<Vec<i64>>>,
    pub activation: Option<Spanned<String>>,
    pub shared_layers: Option<Spanned<i64>>,
    pub weight_range: Option<Spanned<Vec<f64>>>,
}

impl NetworkKeys {
    /// Applies the keys present to `s`.
    pub fn apply(&self, s: &mut Draft, at: &Locator) -> Result<()> {
        if let Some(v) = &self.episodes {
            s.episodes = at.count(v, "episodes", 1, 100_000)?;
        }
        if let Some(v) = &self.max_steps {
            s.max_steps = at.count(v, "max_steps", 1, 100_000)?;
        }
        if let Some(v) = &self.test_episodes {
            s.test_episodes = at.count(v, "test_episodes", 1, 1_000_000)?;
        }
        if let Some(v) = &self.runs {
            s.runs = at.count(v, "runs", 1, 10_000)?;
        }
        if let Some(v) = &self.hidden {
            s.hidden = at.hidden(v)?;
        }
        if let Some(v) = &self.activation {
            s.activation = at.choice(v, "activation", &["relu", "tanh"], |n| Activation::parse(n).ok())?;
        }
        if let Some(v) = &self.shared_layers {
            s.shared_layers = at.count(v, "shared_layers", 0, 64)?;
        }
        if let Some(v) = &self.weight_range {
            s.weight_range = at.weight_range(v)?;
        }
        Ok(())
    }
}
