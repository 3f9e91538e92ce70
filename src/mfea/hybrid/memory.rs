//! What mfea-dql's learners learn from: a generation's evaluation episodes offered to each
//! task's replay memory (drawn whole, re-run from their seeds), then each learner's updates.
//!
//! Pure: the memory's draws keyed by generation and task.

use std::collections::HashMap;

use rayon::prelude::*;

use super::super::operators::permutation;
use crate::Result;
use crate::engine::Event;
use crate::engine::Observer;
use crate::engine::UpdateEvent;
use crate::eval::Experience;
use crate::learn::gradient::Network;
use crate::policy::Mlp;
use crate::rng::{Purpose, derive_seed, rng_for};

use super::capture::{Capture, Stored};
use super::learner::TaskLearner;
use super::{Hybrid, HybridState};

impl Hybrid<'_> {
    /// Offers the generation's evaluation episodes to their tasks' memories (see the module
    /// docs for which are stored).
    pub(super) fn remember(&self, state: &mut HybridState, generation: u32, seen: &Capture) -> Result<()> {
        let (evaluator, s) = (self.core.evaluator, &self.settings);
        // (genome, task, seed) of every stored episode, task by task, in evaluation order.
        let mut stored: Vec<(u64, usize, u64)> = Vec::new();
        for task in 0..self.core.tasks {
            let episodes: Vec<(u64, u64, u32)> = seen
                .evaluations
                .iter()
                .filter(|e| e.task == task)
                .flat_map(|e| e.episodes.iter().map(move |ep| (e.genome_id, ep.seed, ep.length)))
                .collect();
            let mut picked: Vec<usize> = if s.memory_per_generation == 0 {
                (0..episodes.len()).collect()
            } else {
                let key = [generation as u64, task as u64];
                let mut rng = rng_for(derive_seed(self.core.run_seed, Purpose::HybridMemory, &key));
                let mut total = 0;
                permutation(episodes.len(), &mut rng)
                    .into_iter()
                    .take_while(|&i| {
                        total += episodes[i].2 as u64;
                        total <= s.memory_per_generation
                    })
                    .collect()
            };
            picked.sort_unstable();
            stored.extend(picked.into_iter().map(|i| (episodes[i].0, task, episodes[i].1)));
        }
        let mut networks: HashMap<(u64, usize), Mlp> = HashMap::new();
        for &(genome, task, _) in &stored {
            networks.entry((genome, task)).or_insert_with(|| match &seen.genomes[&genome] {
                Stored::Genes(genes) => evaluator.layout().decode(genes, task),
                Stored::Weights(weights) => {
                    Mlp::from_parameters(self.shape(task), weights).expect("a learned network fits its task")
                }
            });
        }
        let experiences: Vec<Experience> = stored
            .par_iter()
            .map(|&(genome, task, seed)| evaluator.experience(&networks[&(genome, task)], task, seed))
            .collect::<Result<_>>()?;
        for (&(_, task, _), experience) in stored.iter().zip(&experiences) {
            let memory = &mut state.learners[task].memory;
            let (width, actions) = (self.shape(task).inputs, experience.action_width());
            let ends = experience.terminated || (experience.truncated && s.truncation_is_terminal);
            for k in 0..experience.len() {
                let obs = &experience.observations[k * width..(k + 1) * width];
                let next = &experience.observations[(k + 1) * width..(k + 2) * width];
                let terminal = ends && k + 1 == experience.len();
                let action = &experience.actions[k * actions..(k + 1) * actions];
                memory.push(obs, action, experience.rewards[k] as f32, next, terminal);
            }
        }
        Ok(())
    }

    /// Every learner's updates after `generation` (in parallel, each on its own stream),
    /// reported in task order.
    pub(super) fn train(
        &self,
        state: &mut HybridState,
        generation: u32,
        observer: &mut dyn Observer,
    ) -> Result<()> {
        let (s, range) = (&self.settings, self.range());
        let step = state.run.env_steps;
        let reports: Vec<Vec<UpdateEvent>> = match &mut state.trunk {
            None => state
                .learners
                .par_iter_mut()
                .enumerate()
                .map(|(task, l)| l.train(task, (s.updates_per_generation, s.batch, step, s.log_every), range))
                .collect(),
            // One update of each task in turn, its trunk spread to the others after it.
            Some(trunk) => {
                let mut reports = vec![Vec::new(); state.learners.len()];
                for _ in 0..s.updates_per_generation {
                    for (task, report) in reports.iter_mut().enumerate() {
                        if state.learners[task].memory.is_empty() {
                            continue;
                        }
                        report.extend(state.learners[task].train(
                            task,
                            (1, s.batch, step, s.log_every),
                            range,
                        ));
                        let mut networks: Vec<&mut Network> =
                            state.learners.iter_mut().map(TaskLearner::policy_mut).collect();
                        trunk.spread(task, &mut networks);
                    }
                }
                reports
            }
        };
        for update in reports.iter().flatten() {
            observer.observe(Event::Update { iteration: generation, update })?;
            if state.diverged.is_none() {
                state.diverged = update.divergence(generation);
            }
        }
        Ok(())
    }
}
