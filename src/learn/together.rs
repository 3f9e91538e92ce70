//! Many gradient learners trained at once, in lockstep: each run's env steps taken in rounds,
//! one step of every run per round, and the rounds' DQN updates computed together
//! ([`update_together`], eight networks to a pack). Each run is its own: its learner, seeds,
//! replay memory, exploration, schedule and observer. Every run's observer sees exactly the
//! events, in the order and with the bits, that it sees when the run goes through
//! [`execute`](crate::engine::execute) alone: a run's arithmetic never reads another's, and the
//! packed kernels keep each lane's order of operations. So the runs of a group may differ in
//! task, network, settings and budget; runs that share a network shape and batch size share
//! packs, the others still step in the same rounds.
//!
//! `multitask-dql` (every task of a run at once, its tasks' updates tied by the shared trunk)
//! takes its iterations whole, alone, between the rounds; DDPG's updates are made one learner at
//! a time.
//!
//! Not here: which runs make a group, and their logs (the caller's: `bench-training --learners`
//! and the tests; the pipeline trains runs one at a time, as grouping measured no faster on this
//! machine, `analysis/performance.md`).

use super::gradient::{Batch, DqnUpdate, update_together};
use super::train::{GradientLearner, Stepped, TrainingState};
use crate::Result;
use crate::engine::{FinishedEvent, Learner, Observer, RunControl};

/// One run of a group: its learner and the observer that sees its events.
pub struct TogetherRun<'a, 'e> {
    pub learner: &'a GradientLearner<'e>,
    pub observer: &'a mut dyn Observer,
}

/// A run of a group as it is driven: its learner, and its observer inside the executor's
/// control (which stops it and reports its end as `execute` does).
struct Member<'a, 'e> {
    learner: &'a GradientLearner<'e>,
    control: RunControl<'a>,
}

/// Where a run of a group stands between rounds.
enum Stand {
    /// In an iteration, training up to this env step.
    Training(u64),
    /// Between iterations.
    Between,
    Finished(FinishedEvent),
}

/// Runs every run of `runs` to the end of its budget from scratch, as
/// [`execute`](crate::engine::execute) runs each alone, their env steps and updates in lockstep
/// (see the module documentation); returns each run's final state and end, in order. The first
/// error of any run (its observer's included, an interrupt say) stops the whole group.
pub fn execute_together<'e>(
    runs: &mut [TogetherRun<'_, 'e>],
) -> Result<Vec<(TrainingState<'e>, FinishedEvent)>> {
    let mut runs: Vec<Member<'_, 'e>> = runs
        .iter_mut()
        .map(|r| Member { learner: r.learner, control: RunControl::new(&mut *r.observer) })
        .collect();
    let runs = &mut runs[..];
    let mut states: Vec<Option<TrainingState<'e>>> = Vec::with_capacity(runs.len());
    for run in runs.iter_mut() {
        states.push(Some(run.learner.init(&mut run.control)?));
    }
    let mut stands: Vec<Stand> = runs.iter().map(|_| Stand::Between).collect();
    loop {
        for k in 0..runs.len() {
            settle(&mut runs[k], &mut states[k], &mut stands[k])?;
        }
        let active: Vec<usize> =
            (0..runs.len()).filter(|&k| matches!(stands[k], Stand::Training(_))).collect();
        if active.is_empty() {
            break;
        }
        round(runs, &mut states, &active)?;
    }
    Ok(states
        .into_iter()
        .zip(stands)
        .map(|(state, stand)| match stand {
            Stand::Finished(finished) => (state.expect("a state per run"), finished),
            _ => unreachable!("every run finished"),
        })
        .collect())
}

/// Moves a run on until it has an env step to take in the next round or has finished: ends the
/// iteration whose training is done, begins the next, reports the run's end.
fn settle<'e>(
    run: &mut Member<'_, 'e>,
    state: &mut Option<TrainingState<'e>>,
    stand: &mut Stand,
) -> Result<()> {
    let learner = run.learner;
    loop {
        let current = state.as_mut().expect("a state per run");
        match *stand {
            Stand::Finished(_) => return Ok(()),
            Stand::Training(until) if learner.trains_on(current, until) => return Ok(()),
            Stand::Training(_) => {
                learner.end_iteration(current, &mut run.control)?;
                *stand = Stand::Between;
            }
            Stand::Between if run.control.stops(learner, current) => {
                *stand = Stand::Finished(run.control.finish(learner, current)?);
            }
            Stand::Between if learner.settings().algorithm.concurrent() => {
                let whole = state.take().expect("a state per run");
                *state = Some(learner.next_iter(whole, &mut run.control)?);
            }
            Stand::Between => {
                if let Some(until) = learner.begin_iteration(current, &mut run.control)? {
                    *stand = Stand::Training(until);
                }
            }
        }
    }
}

/// One env step of every active run, then their updates: the `g`-th gradient step of every run
/// that makes one at this step together, then each run's episode end.
fn round<'e>(
    runs: &mut [Member<'_, 'e>],
    states: &mut [Option<TrainingState<'e>>],
    active: &[usize],
) -> Result<()> {
    let mut stepped: Vec<Stepped> = Vec::with_capacity(active.len());
    for &k in active {
        stepped.push(runs[k].learner.take_step(states[k].as_mut().expect("a state per run"), 0)?);
    }
    // Which active runs still make updates at this step (a divergence stops a run's).
    let mut updating: Vec<bool> = stepped.iter().map(|s| s.updating).collect();
    let rounds = active
        .iter()
        .zip(&updating)
        .filter(|(_, u)| **u)
        .map(|(&k, _)| runs[k].learner.settings().training.gradient_steps)
        .max()
        .unwrap_or(0);
    for g in 0..rounds {
        let members: Vec<usize> = (0..active.len())
            .filter(|&i| updating[i] && g < runs[active[i]].learner.settings().training.gradient_steps)
            .collect();
        let batches: Vec<Batch> = members
            .iter()
            .map(|&i| {
                let k = active[i];
                runs[k].learner.sample(states[k].as_mut().expect("a state per run"), 0)
            })
            .collect();
        // The DQN members' updates together; the others' one by one, below.
        let mut is_member = vec![None; states.len()];
        for (m, &i) in members.iter().enumerate() {
            is_member[active[i]] = Some(m);
        }
        let (mut dqns, mut dqn_batches, mut dqn_members) = (Vec::new(), Vec::new(), Vec::new());
        for (k, state) in states.iter_mut().enumerate() {
            let Some(m) = is_member[k] else { continue };
            if let Some(dqn) = state.as_mut().expect("a state per run").dqn_mut(0) {
                dqns.push(dqn as &mut DqnUpdate);
                dqn_batches.push(&batches[m]);
                dqn_members.push(m);
            }
        }
        let mut summaries = vec![None; members.len()];
        for (m, summary) in dqn_members.into_iter().zip(update_together(&mut dqns, &dqn_batches)) {
            summaries[m] = Some(summary);
        }
        for (m, &i) in members.iter().enumerate() {
            let (k, task) = (active[i], stepped[i].task);
            let current = states[k].as_mut().expect("a state per run");
            let update = match summaries[m] {
                Some(summary) => current.dqn_updated(0, task, summary),
                None => current.update_alone(0, task, &batches[m]),
            };
            if runs[k].learner.record_update(current, update, &mut runs[k].control)? {
                updating[i] = false;
            }
        }
    }
    for (&k, stepped) in active.iter().zip(stepped) {
        let current = states[k].as_mut().expect("a state per run");
        runs[k].learner.finish_step(current, 0, stepped, &mut runs[k].control)?;
    }
    Ok(())
}
