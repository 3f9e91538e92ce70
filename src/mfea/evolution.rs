//! [`Evolution`]: any evolutionary algorithm, the one [`MfeaSettings::algorithm`] names, bound to
//! its settings, its tasks' evaluator and the run seed; the entry point for running one. It sits
//! above the algorithms (`mfea.rs`, `mfea2.rs`, `amfea.rs`, `sequential.rs`), which sit above
//! what they share (`generation`).
//!
//! Pure. Not here: any algorithm's own rule.

use super::amfea::Amfea;
use super::generation::{Core, RunState};
use super::mfea::Mfea;
use super::mfea2::Mfea2;
use super::sequential::SequentialTransfer;
use super::{Algorithm, MfeaSettings};
use crate::Result;
use crate::engine::{FinishedEvent, Learner, Observer, execute};
use crate::eval::Evaluator;

/// Any evolutionary algorithm, chosen by `settings.algorithm`: the entry point for running one.
pub struct Evolution<'e> {
    learner: Box<dyn Learner<State = RunState> + 'e>,
}

impl<'e> Evolution<'e> {
    /// Checks the settings against the evaluator's tasks and layout and builds the algorithm.
    pub fn new(settings: MfeaSettings, evaluator: &'e Evaluator, run_seed: u64) -> Result<Self> {
        settings.validate(evaluator.tasks().len(), evaluator.layout().slots.len())?;
        settings.validate_observations(evaluator.tasks())?;
        let algorithm = settings.algorithm;
        let core = Core::new(settings, evaluator, run_seed);
        let learner: Box<dyn Learner<State = RunState> + 'e> = match algorithm {
            Algorithm::Mfea => Box::new(Mfea::new(core)),
            Algorithm::Mfea2 => Box::new(Mfea2::new(core)),
            Algorithm::Amfea(options) => Box::new(Amfea::new(core, options)),
            Algorithm::SequentialTransfer(options) => Box::new(SequentialTransfer::new(core, options)?),
        };
        Ok(Self { learner })
    }

    /// Runs from scratch to the end of the budget.
    pub fn run(&self, observer: &mut dyn Observer) -> Result<RunState> {
        Ok(execute(self, None, observer)?.0)
    }
}

impl Learner for Evolution<'_> {
    type State = RunState;

    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        self.learner.init(observer)
    }

    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        self.learner.next_iter(state, observer)
    }

    fn terminate(&self, state: &RunState) -> bool {
        self.learner.terminate(state)
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        self.learner.summary(state)
    }
}
