//! mfea-dql's own settings, beside its MFEA's, and their checks.
//!
//! Pure data.

use crate::learn::{DdpgSettings, DqnSettings};
use crate::{Error, Result};

/// mfea-dql's options beside its MFEA's (see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HybridSettings {
    /// Replay memory of each DQN task (transitions).
    pub memory: usize,
    /// Replay memory of each DDPG task.
    pub ddpg_memory: usize,
    pub batch: usize,
    /// Every this many updates of a learner one is reported.
    pub log_every: u64,
    /// A step-cap end is terminal for the TD target (keras-rl's behaviour).
    pub truncation_is_terminal: bool,
    pub updates_per_generation: u64,
    /// 0: every evaluation episode goes into the memory.
    pub memory_per_generation: u64,
    /// 0: no migration.
    pub migration_period: u32,
    /// 0: no refinement.
    pub refine: usize,
    pub refine_steps: u64,
    pub lamarckian: bool,
    /// The learners' first `shared_layers` layers are one trunk (see `learn::SharedTrunk`).
    pub shared_trunk: bool,
    pub dqn: DqnSettings,
    pub ddpg: DdpgSettings,
}

impl Default for HybridSettings {
    fn default() -> Self {
        Self {
            memory: 100_000,
            ddpg_memory: 100_000,
            batch: 32,
            log_every: 100,
            truncation_is_terminal: true,
            updates_per_generation: 1_000,
            memory_per_generation: 25_000,
            migration_period: 5,
            refine: 2,
            refine_steps: 50,
            lamarckian: true,
            shared_trunk: false,
            dqn: DqnSettings::default(),
            ddpg: DdpgSettings::default(),
        }
    }
}

impl HybridSettings {
    /// Refuses settings that cannot run, naming the first such setting.
    pub(crate) fn validate(&self) -> Result<()> {
        let counts = [
            ("memory", self.memory as u64),
            ("memory", self.ddpg_memory as u64),
            ("batch", self.batch as u64),
            ("log_every", self.log_every),
        ];
        if let Some(&(name, _)) = counts.iter().find(|(_, value)| *value == 0) {
            return Err(Error::InvalidSetting { name, value: "0".into(), rule: "at least 1" });
        }
        if self.refine > 0 && self.refine_steps == 0 {
            return Err(Error::InvalidSetting {
                name: "refine_steps",
                value: "0".into(),
                rule: "at least 1 when `refine` is above 0",
            });
        }
        Ok(())
    }
}
