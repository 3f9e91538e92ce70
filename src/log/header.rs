//! [`RunHeader`]: what a run's log starts with, the run's identity (its pipeline, experiment,
//! index and seeds), its tasks and every setting in force.
//!
//! Pure data. Not here: its `/run` message (see `codec`).

use crate::config::{Experiment, ExperimentSettings};
use crate::env::TaskSpec;

/// Everything a run's log starts with: where it comes from and how to interpret it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunHeader {
    pub pipeline: String,
    pub experiment: String,
    pub run_index: u32,
    pub root_seed: u64,
    pub run_seed: u64,
    pub tasks: Vec<TaskSpec>,
    pub settings: ExperimentSettings,
    pub crate_version: String,
    /// The log writes its genes compactly (see `genes`); a resumed run keeps its log's encoding.
    pub compact_genes: bool,
}

impl RunHeader {
    pub fn new(pipeline: &str, root_seed: u64, experiment: &Experiment, run_index: u32) -> Self {
        Self {
            pipeline: pipeline.to_string(),
            experiment: experiment.name.clone(),
            run_index,
            root_seed,
            run_seed: experiment.run_seed(root_seed, run_index),
            tasks: experiment.tasks.clone(),
            settings: experiment.settings.clone(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            compact_genes: false,
        }
    }

    /// The experiment this run belongs to, rebuilt from the header alone.
    pub fn experiment(&self) -> Experiment {
        Experiment {
            name: self.experiment.clone(),
            tasks: self.tasks.clone(),
            settings: self.settings.clone(),
        }
    }

    pub fn task_names(&self) -> Vec<String> {
        self.tasks.iter().map(TaskSpec::name).collect()
    }
}
