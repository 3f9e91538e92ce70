//! mfea-dql: the paper's MFEA and Deep Q-Learning together, online. The evolution is the
//! paper's MFEA unchanged (rmp, SBX, polynomial mutation, vertical cultural transmission,
//! selection); beside it each task has a gradient learner (DQN for discrete actions, DDPG for
//! continuous ones) that never acts itself: it learns off-policy from the transitions of the
//! population's evaluation episodes, and its knowledge goes back into the population two ways,
//! each optional:
//!
//! - migration (ERL, Khadka and Tumer 2018): every `migration_period` generations each task's
//!   learner network is encoded into genes and replaces the worst member of its task;
//! - refinement (CEM-RL, Pourchot and Sigaud 2019): each generation the best `refine` children
//!   of each task get `refine_steps` gradient steps (a discrete task's child on the DQN loss of
//!   its own Q outputs, a continuous task's child as an actor under the learner's critic) and
//!   enter selection beside their children: Lamarckian (the refined weights become the genes)
//!   or Baldwinian (the genes stay, the refined network is what was evaluated). A refinement
//!   that makes a child worse therefore costs its evaluation, not the child.
//!
//! A generation: the MFEA's children, bred and evaluated; refinement; selection; migration;
//! then every evaluation episode of the generation is offered to its task's replay memory and
//! each learner makes `updates_per_generation` updates. Generation 0 is the initial population,
//! its experience and the first updates.
//!
//! Replay memory, per task: a ring of the newest `memory` transitions (DDPG tasks:
//! `ddpg_memory`). A generation evaluates far more than a ring holds (the paper's 100 children
//! x 50 episodes x up to 300 steps is 1.5 million transitions), so from each generation whole
//! episodes are drawn uniformly without replacement (a permutation from `derive_seed(run_seed,
//! HybridMemory, [generation, task])`) while they fit in `memory_per_generation` transitions,
//! and stored in evaluation order; the ring then holds the last `memory /
//! memory_per_generation` generations evenly. `memory_per_generation = 0` stores every episode.
//! Stored episodes are re-run from their seeds on the scalar path, which gives exactly the
//! evaluation's transitions (the engines agree bit for bit); that re-run is computation, not
//! new interaction, and is not counted as env steps. Batches are drawn uniformly from the ring.
//!
//! Genes and weights. A gene g decodes to `lo + (hi - lo) g` (see `UnifiedLayout`). A learned
//! network is encoded back by the inverse, exact for weights inside the range. A continuous
//! task's actor (its output is the action itself) is kept inside the range: the learner's and
//! every refinement's weights are clamped into it after each step (projected gradient), so it
//! always encodes exactly. A Q-network's weights grow with the returns and are left free;
//! before encoding it is rescaled, which changes none of its greedy actions (up to f32
//! rounding): dividing a hidden layer's weights and biases by c > 0 divides its ReLU outputs by
//! c, which the next layer's weights absorb (times c), and the output layer is divided by its
//! own c (argmax does not see a positive scale). Anything still outside the range is clipped
//! to its ends, counted as `clipped` in the injection record.
//!
//! With `shared_trunk` the learners' first `shared_layers` layers are one trunk (the gradient
//! analogue of the unified search space, see `learn::SharedTrunk`): they then update one at a
//! time, each task in turn, the trunk spread to every task after each update.
//!
//! Determinism: each learner's initialisation and replay sampling draw from
//! `derive_seed(run_seed, LearnerStream, [task])`, each refinement's batches from
//! `derive_seed(run_seed, Refinement, [generation, genome id])`, the memory's draws as above;
//! learners train in parallel but each on its own stream, so every thread count gives the same
//! bits. Resume re-runs a run from its start (the learners' state is not in the log).
//!
//! Pure: no I/O.

mod capture;
mod inject;
mod learner;
mod memory;
mod settings;

pub use learner::fit_to_range;
pub use settings::HybridSettings;

use capture::Capture;
use learner::{Model, TaskLearner, project};

use super::generation::{Core, RunState};
use super::ranking::assign;
use super::{Algorithm, MfeaSettings};
use crate::engine::{Divergence, Event, FinishedEvent, Individual, InjectionEvent, Operator};
use crate::engine::{Learner, Observer};
use crate::eval::Evaluator;
use crate::learn::gradient::{DdpgUpdate, DqnUpdate, Network, ReplayMemory};
use crate::learn::{SharedTrunk, initial_networks};
use crate::policy::{Activation, Mlp, NetworkShape};
use crate::rng::{Purpose, derive_seed, rng_for};
use crate::{Error, Result};

/// The algorithm's name in pipelines and logs.
pub const HYBRID_NAME: &str = "mfea-dql";

/// Everything a run carries from one generation to the next: the population and the learners.
pub struct HybridState {
    pub run: RunState,
    learners: Vec<TaskLearner>,
    /// `shared_trunk`: the learners' shared layers.
    trunk: Option<SharedTrunk>,
    /// Set when a learner's update diverged: the run ends with that generation, before any of
    /// its non-finite weights could migrate or refine.
    diverged: Option<Divergence>,
}

impl HybridState {
    /// Task `task`'s learner network (DQN's online network, DDPG's actor) as it is now.
    #[cfg(test)]
    pub(crate) fn learner_network(&self, task: usize) -> &Network {
        self.learners[task].policy()
    }

    /// Transitions in task `task`'s replay memory.
    #[cfg(test)]
    pub(crate) fn memory_len(&self, task: usize) -> usize {
        self.learners[task].memory.len()
    }
}

/// A genome made outside breeding (refined, a snapshot, a migrant), before its evaluation.
struct Made {
    id: u64,
    task: usize,
    operator: Operator,
    parents: Vec<u64>,
    genes: Vec<f64>,
    /// Non-empty: the policy is these weights, not the genes.
    weights: Vec<f32>,
    /// The policy evaluated.
    network: Mlp,
}

/// A refined child, with what its refinement did.
struct Refinement {
    /// The child's index among the generation's offspring.
    index: usize,
    made: Made,
    loss_before: f32,
    loss_after: f32,
    clipped: usize,
}

/// MFEA with a gradient learner per task, bound to its settings, tasks and run seed.
pub struct Hybrid<'e> {
    core: Core<'e>,
    settings: HybridSettings,
}

impl<'e> Hybrid<'e> {
    /// Checks the settings against the evaluator's tasks and builds the algorithm. Its MFEA must
    /// be the paper's (`Algorithm::Mfea`) and its networks ReLU networks.
    pub fn new(
        mfea: MfeaSettings,
        settings: HybridSettings,
        evaluator: &'e Evaluator,
        run_seed: u64,
    ) -> Result<Self> {
        if let Some(function) = evaluator.tasks().iter().find(|t| !t.has_episodes()) {
            return Err(crate::eval::needs_episodes(function, "mfea-dql's learners"));
        }
        mfea.validate(evaluator.tasks().len(), evaluator.layout().slots.len())?;
        settings.validate()?;
        if mfea.observations != super::Observations::Raw {
            return Err(Error::InvalidSetting {
                name: "normalise_observations",
                value: "true".into(),
                rule: "false under mfea-dql (its learners train on the environment's observations)",
            });
        }
        if mfea.algorithm != Algorithm::Mfea {
            return Err(Error::InvalidSetting {
                name: "algorithm",
                value: mfea.algorithm.name().into(),
                rule: "mfea under mfea-dql",
            });
        }
        if let Some(layout) = evaluator.layout().tasks.iter().find(|l| l.shape.activation != Activation::Relu)
        {
            return Err(Error::InvalidSetting {
                name: "activation",
                value: format!("{} with algorithm {HYBRID_NAME}", layout.shape.activation.name()),
                rule: "relu (the gradient learners' networks are ReLU networks)",
            });
        }
        Ok(Self { core: Core::new(mfea, evaluator, run_seed), settings })
    }

    pub fn settings(&self) -> &HybridSettings {
        &self.settings
    }

    fn shape(&self, task: usize) -> &NetworkShape {
        &self.core.evaluator.layout().tasks[task].shape
    }

    fn discrete(&self, task: usize) -> bool {
        self.core.evaluator.tasks()[task].discrete_actions().is_some()
    }

    /// Task `task`'s learner as it starts: Glorot-uniform networks (the policy, then DDPG's
    /// critic) from its stream, an empty memory.
    fn fresh(&self, task: usize) -> TaskLearner {
        let mut rng = rng_for(derive_seed(self.core.run_seed, Purpose::LearnerStream, &[task as u64]));
        let (shape, ddpg) = (self.shape(task), &self.settings.ddpg);
        let critic_hidden = (!self.discrete(task)).then_some(&ddpg.critic_hidden[..]);
        let (mut policy, critic) = initial_networks(shape, critic_hidden, &mut rng);
        let (model, capacity) = match critic {
            None => (Model::Dqn(DqnUpdate::new(policy, self.settings.dqn.update)), self.settings.memory),
            Some(critic) => {
                project(&mut policy, self.range());
                let mut update = DdpgUpdate::new(policy, critic, ddpg.update);
                update.bounds = crate::learn::action_bounds(&self.core.evaluator.tasks()[task]);
                (Model::Ddpg(update), self.settings.ddpg_memory)
            }
        };
        TaskLearner {
            model,
            memory: ReplayMemory::new(
                capacity,
                shape.inputs,
                if critic_hidden.is_some() { shape.outputs } else { 1 },
            ),
            rng,
            updates: 0,
            snapshot: None,
            diverged: false,
        }
    }

    /// The weight range as f32.
    fn range(&self) -> (f32, f32) {
        let (lo, hi) = self.core.evaluator.layout().weight_range;
        (lo as f32, hi as f32)
    }

    /// The largest |weight| the layout decodes on both sides of zero; infinite (no rescaling,
    /// clipping only) for a range that does not straddle zero.
    fn bound(&self) -> f32 {
        let (lo, hi) = self.core.evaluator.layout().weight_range;
        if lo < 0.0 && hi > 0.0 { (-lo).min(hi) as f32 } else { f32::INFINITY }
    }
}

impl Learner for Hybrid<'_> {
    type State = HybridState;

    /// The initial population as MFEA's, its experience, the first updates.
    fn init(&self, observer: &mut dyn Observer) -> Result<HybridState> {
        let mut seen = Capture::new(observer);
        let run = self.core.initialize(self.core.settings.population, None, &mut seen)?;
        let mut learners: Vec<TaskLearner> = (0..self.core.tasks).map(|t| self.fresh(t)).collect();
        let layout = self.core.evaluator.layout();
        let trunk = (self.settings.shared_trunk && !layout.slots.is_empty()).then(|| {
            let mut networks: Vec<&mut Network> = learners.iter_mut().map(TaskLearner::policy_mut).collect();
            SharedTrunk::new(layout, &mut networks)
        });
        let mut state = HybridState { run, learners, trunk, diverged: None };
        self.remember(&mut state, 0, &seen)?;
        self.train(&mut state, 0, &mut seen)?;
        self.core.report(&state.run, &mut seen)?;
        Ok(state)
    }

    /// MFEA's generation (its pairing and operators, see `mfea.rs`), then refinement,
    /// selection, migration, memory and updates.
    fn next_iter(&self, state: HybridState, observer: &mut dyn Observer) -> Result<HybridState> {
        let (core, tasks) = (&self.core, self.core.tasks);
        let generation = state.run.generation + 1;
        let mut seen = Capture::new(observer);
        let in_play: Vec<usize> = (0..state.run.population.len()).collect();
        let bred =
            core.breed(&state.run, &in_play, &mut seen, &mut |pair, rng| core.mfea_children(pair, rng))?;
        let first_id = bred.first_id;
        let transfer = bred.transfer.clone();
        let children: Vec<Individual> = core.children(bred.offspring, &bred.evaluations, first_id).collect();
        let mut next_id = first_id + children.len() as u64;
        let mut evaluations = state.run.evaluations + bred.evaluations.len() as u64;
        let mut env_steps = state.run.env_steps + bred.evaluations.iter().map(|e| e.env_steps).sum::<u64>();
        let mut refined_members = Vec::new();
        if self.settings.refine > 0 {
            let indexed: Vec<(usize, &Individual)> = children.iter().enumerate().collect();
            let refined = self.refine(&state, generation, &indexed, next_id);
            let made: Vec<&Made> = refined.iter().map(|r| &r.made).collect();
            let results = self.evaluate_made(generation, &made, &mut seen)?;
            for (r, e) in refined.into_iter().zip(&results) {
                let child = &children[r.index];
                seen.observe(Event::Injection(&InjectionEvent {
                    generation,
                    operator: Operator::Refinement,
                    genome_id: r.made.id,
                    source_id: child.id,
                    replaced_id: None,
                    task: r.made.task,
                    steps: self.settings.refine_steps,
                    loss_before: r.loss_before,
                    loss_after: r.loss_after,
                    fitness_before: child.fitness[r.made.task].expect("a child is evaluated on its task"),
                    fitness_after: e.mean,
                    clipped: r.clipped,
                }))?;
                let mut fitness = vec![None; tasks];
                fitness[r.made.task] = Some(e.mean);
                refined_members.push(Individual {
                    id: r.made.id,
                    genes: r.made.genes,
                    fitness,
                    skill_factor: r.made.task,
                    ranks: Vec::new(),
                    scalar_fitness: 0.0,
                });
            }
            next_id += results.len() as u64;
            evaluations += results.len() as u64;
            env_steps += results.iter().map(|e| e.env_steps).sum::<u64>();
        }
        let HybridState { run, learners, trunk, diverged } = state;
        let mut pool = run.population;
        pool.extend(children);
        pool.extend(refined_members);
        assign(&mut pool, tasks);
        let run = RunState {
            generation,
            population: core.select(pool, core.settings.population),
            next_id,
            evaluations,
            env_steps,
            transfer,
            rmp: None,
            observations: None,
        };
        let mut state = HybridState { run, learners, trunk, diverged };
        self.migrate(&mut state, generation, &mut seen)?;
        self.remember(&mut state, generation, &seen)?;
        self.train(&mut state, generation, &mut seen)?;
        core.report(&state.run, &mut seen)?;
        Ok(state)
    }

    /// MFEA's budget, counting the refinements and migrations the next generation may add.
    fn terminate(&self, state: &HybridState) -> bool {
        let (s, tasks) = (&self.settings, self.core.tasks as u64);
        let next = state.run.generation + 1;
        let migrating = s.migration_period > 0 && next.is_multiple_of(s.migration_period);
        let extra = s.refine as u64 * tasks + if migrating { 2 * tasks } else { 0 };
        state.diverged.is_some()
            || self.core.budget_spent(&state.run)
            || self.core.settings.max_evaluations.is_some_and(|budget| {
                state.run.evaluations + self.core.settings.population as u64 + extra > budget
            })
    }

    fn summary(&self, state: &HybridState) -> FinishedEvent {
        FinishedEvent { diverged: state.diverged.clone(), ..self.core.summary(&state.run) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::TaskSpec;
    use crate::eval::EpisodeSettings;
    use crate::eval::Evaluation;
    use crate::policy::{Activation, UnifiedLayout};
    use crate::rng::uniform;
    use std::collections::HashMap;

    /// A reported genome: (operator, parents, skill factor, genes, weights).
    type Reported = (Operator, Vec<u64>, usize, Vec<f64>, Vec<f32>);

    /// What a run reports, kept.
    #[derive(Default)]
    struct Collect {
        genomes: HashMap<u64, Reported>,
        /// (genome, task) -> mean.
        fitness: HashMap<(u64, usize), f64>,
        evaluations: Vec<Evaluation>,
        injections: Vec<InjectionEvent>,
        /// Per generation, the population's (id, skill factor).
        populations: Vec<Vec<(u64, usize)>>,
    }

    impl Observer for Collect {
        fn observe(&mut self, event: Event<'_>) -> Result<()> {
            if let Event::Genome(g) = event {
                let record =
                    (g.operator, g.parents.clone(), g.skill_factor, g.genes.to_vec(), g.weights.to_vec());
                self.genomes.insert(g.id, record);
            } else if let Event::Evaluation { evaluation: e, .. } = event {
                self.fitness.insert((e.genome_id, e.task), e.mean);
                self.evaluations.push(e.clone());
            } else if let Event::Injection(i) = event {
                self.injections.push(*i);
            } else if let Event::Generation(e) = event {
                let members = e.population.map_or(&[][..], |p| p.members);
                self.populations.push(members.iter().map(|p| (p.id, p.skill_factor)).collect());
            }
            Ok(())
        }
    }

    /// The paper's network (16-16-16 relu, every hidden layer shared, weights in [-1, 1]) and
    /// 3 episodes of at most 100 steps.
    fn evaluator(tasks: &[&str]) -> Evaluator {
        let tasks: Vec<TaskSpec> = tasks.iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
        let layout =
            UnifiedLayout::for_tasks(&tasks, &[16, 16, 16], Activation::Relu, 3, (-1.0, 1.0)).unwrap();
        Evaluator::new(tasks, layout, EpisodeSettings::new(3, 100).unwrap()).unwrap()
    }

    fn mfea() -> MfeaSettings {
        MfeaSettings { population: 8, generations: 3, ..MfeaSettings::default() }
    }

    fn quiet() -> HybridSettings {
        HybridSettings {
            updates_per_generation: 0,
            memory_per_generation: 0,
            migration_period: 0,
            refine: 0,
            ..HybridSettings::default()
        }
    }

    #[test]
    fn every_evaluation_episode_goes_into_its_own_tasks_memory_and_no_other() {
        let evaluator = evaluator(&["cartpole:A", "pendulum:A"]);
        let hybrid = Hybrid::new(mfea(), quiet(), &evaluator, 7).unwrap();
        let mut seen = Collect::default();
        let state = hybrid.init(&mut seen).unwrap();
        let steps = |task: usize| -> usize {
            seen.evaluations.iter().filter(|e| e.task == task).map(|e| e.env_steps as usize).sum()
        };
        // Cartpole episodes end early, pendulum's last 100 steps: the counts tell them apart.
        assert_ne!(steps(0), steps(1));
        assert_eq!((state.memory_len(0), state.memory_len(1)), (steps(0), steps(1)));
        // A generation's share: whole episodes drawn until they would pass the limit.
        let thinned = HybridSettings { memory_per_generation: 250, ..quiet() };
        let hybrid = Hybrid::new(mfea(), thinned, &evaluator, 7).unwrap();
        let state = hybrid.init(&mut crate::engine::NoObserver).unwrap();
        assert_eq!(state.memory_len(1), 200, "two of pendulum's 100-step episodes fit in 250");
        assert!(state.memory_len(0) <= 250 && state.memory_len(0) > 0);
    }

    #[test]
    fn migration_replaces_the_worst_member_of_its_task_with_the_learners_network() {
        let evaluator = evaluator(&["cartpole:A", "pendulum:A"]);
        let settings = HybridSettings { migration_period: 1, updates_per_generation: 20, ..quiet() };
        let hybrid = Hybrid::new(mfea(), settings, &evaluator, 11).unwrap();
        let mut seen = Collect::default();
        let state = hybrid.init(&mut seen).unwrap();
        let state = hybrid.next_iter(state, &mut seen).unwrap();
        assert_eq!(seen.injections.len(), 2);
        let population = &seen.populations[1];
        for i in &seen.injections {
            let replaced = i.replaced_id.unwrap();
            let worst = seen.fitness[&(replaced, i.task)];
            assert!(population.contains(&(i.genome_id, i.task)), "the migrant is a member of its task");
            assert!(!population.iter().any(|&(id, _)| id == replaced), "the replaced member is gone");
            for &(id, _) in population.iter().filter(|&&(id, t)| t == i.task && id != i.genome_id) {
                assert!(seen.fitness[&(id, i.task)] >= worst, "member {id} is worse than the one replaced");
            }
            // The migrant's genes decode to the learner's network as it was (a ReLU Q-network
            // rescaled, the actor exactly).
            let (operator, parents, _, genes, _) = &seen.genomes[&i.genome_id];
            assert_eq!((*operator, parents.clone()), (Operator::Migration, vec![i.source_id, replaced]));
            let snapshot = &seen.genomes[&i.source_id].4;
            let decoded = evaluator.layout().decode(genes, i.task);
            if i.task == 1 {
                assert_eq!(decoded.parameters(), &snapshot[..], "the actor migrates exactly");
            }
            assert_eq!(i.clipped, 0);
        }
        assert!(state.learner_network(0).layers.iter().all(|l| l.weights.iter().all(|w| w.is_finite())));
    }

    #[test]
    fn an_evaluation_budget_holds_with_the_refinements_and_migrations() {
        let evaluator = evaluator(&["cartpole:A", "pendulum:A"]);
        let settings =
            HybridSettings { refine: 2, migration_period: 2, updates_per_generation: 5, ..quiet() };
        for budget in [30, 37, 50, 61] {
            let mfea = MfeaSettings { max_evaluations: Some(budget), generations: 1_000, ..mfea() };
            let hybrid = Hybrid::new(mfea, settings.clone(), &evaluator, 2).unwrap();
            let (state, _) = crate::engine::execute(&hybrid, None, &mut crate::engine::NoObserver).unwrap();
            assert!(state.run.evaluations <= budget, "{} > {budget}", state.run.evaluations);
            // Another generation would have passed it: 8 children, 4 refined, 4 migrating.
            assert!(state.run.evaluations + 8 + 4 + 4 > budget, "budget {budget} left unused");
        }
    }

    #[test]
    fn a_shared_trunk_keeps_the_learners_shared_layers_one() {
        let evaluator = evaluator(&["cartpole:A", "cartpole:B"]);
        for shared_trunk in [true, false] {
            let settings = HybridSettings { updates_per_generation: 30, shared_trunk, ..quiet() };
            let hybrid = Hybrid::new(mfea(), settings, &evaluator, 9).unwrap();
            let state = hybrid.init(&mut crate::engine::NoObserver).unwrap();
            let state = hybrid.next_iter(state, &mut crate::engine::NoObserver).unwrap();
            let (a, b) = (state.learner_network(0), state.learner_network(1));
            // The paper's layout shares every layer but the output.
            assert_eq!(a.layers[..3] == b.layers[..3], shared_trunk);
            assert_ne!(a.layers[3], b.layers[3]);
        }
    }

    /// The genes of `task`'s own (unshared) layers.
    fn own_genes(evaluator: &Evaluator, task: usize) -> Vec<usize> {
        evaluator.layout().tasks[task]
            .layers
            .iter()
            .filter(|l| !l.shared)
            .flat_map(|l| l.weights.start..l.bias.end)
            .collect()
    }

    #[test]
    fn baldwinian_refinement_keeps_the_childs_genes_and_lamarckian_refinement_writes_them() {
        let evaluator = evaluator(&["cartpole:A", "pendulum:A"]);
        for lamarckian in [false, true] {
            let settings = HybridSettings {
                refine: 1,
                refine_steps: 10,
                updates_per_generation: 20,
                lamarckian,
                ..quiet()
            };
            let hybrid = Hybrid::new(mfea(), settings, &evaluator, 3).unwrap();
            let mut seen = Collect::default();
            let state = hybrid.init(&mut seen).unwrap();
            hybrid.next_iter(state, &mut seen).unwrap();
            assert_eq!(seen.injections.len(), 2, "one child per task");
            for i in &seen.injections {
                let child = &seen.genomes[&i.source_id];
                let (operator, parents, task, genes, weights) = &seen.genomes[&i.genome_id];
                assert_eq!(
                    (*operator, parents.clone(), *task),
                    (Operator::Refinement, vec![i.source_id], i.task)
                );
                let before = evaluator.layout().decode(&child.3, i.task);
                let other = own_genes(&evaluator, 1 - i.task);
                if lamarckian {
                    assert!(weights.is_empty(), "the genes are the policy");
                    assert_ne!(genes, &child.3, "the refined weights are written into the genes");
                    assert!(other.iter().all(|&g| genes[g] == child.3[g]), "the other task's genes stay");
                    assert_ne!(evaluator.layout().decode(genes, i.task).parameters(), before.parameters());
                } else {
                    assert_eq!(genes, &child.3, "Baldwinian: the genes are the child's, untouched");
                    assert_eq!(weights.len(), before.parameters().len());
                    assert_ne!(&weights[..], before.parameters(), "the evaluated network is the refined one");
                    let refined =
                        Mlp::from_parameters(&evaluator.layout().tasks[i.task].shape, weights).unwrap();
                    let again = evaluator
                        .evaluate_network(3, Purpose::TrainingEpisode, i.genome_id, i.task, &refined)
                        .unwrap();
                    assert_eq!(
                        again.mean.to_bits(),
                        i.fitness_after.to_bits(),
                        "its fitness is the weights'"
                    );
                }
                assert_eq!(i.fitness_before, seen.fitness[&(i.source_id, i.task)]);
            }
        }
    }

    #[test]
    fn rescaling_a_relu_network_into_range_keeps_its_greedy_actions_and_its_continuous_output() {
        let mut rng = rng_for(3);
        let mut network = Network::glorot_uniform(&[4, 16, 16, 3], &mut rng);
        for layer in &mut network.layers {
            layer.weights.iter_mut().for_each(|w| *w *= 6.0);
            layer.bias.iter_mut().for_each(|b| *b = uniform(&mut rng, -5.0, 5.0) as f32);
        }
        let fitted = fit_to_range(&network, 1.0, true);
        let largest = |n: &Network| {
            n.layers
                .iter()
                .flat_map(|l| l.weights.iter().chain(l.bias.iter()))
                .fold(0.0f32, |m, w| m.max(w.abs()))
        };
        assert!(largest(&network) > 4.0);
        assert!(largest(&fitted) <= 1.0 + 1e-6, "{}", largest(&fitted));
        let x = nalgebra::DMatrix::from_fn(4, 200, |_, _| uniform(&mut rng, -3.0, 3.0) as f32);
        let (before, after) = (network.forward(&x), fitted.forward(&x));
        let argmax =
            |m: &nalgebra::DMatrix<f32>, c: usize| crate::learn::gradient::argmax(m.column(c).as_slice());
        assert!((0..200).all(|c| argmax(&before, c) == argmax(&after, c)), "greedy actions kept");
        // Without scaling the output layer, the outputs themselves are kept and every hidden
        // layer is brought into range: only the output layer may be left outside (and clipped).
        let kept = fit_to_range(&network, 1.0, false);
        let (out, expected) = (kept.forward(&x), network.forward(&x));
        assert!((&out - &expected).abs().max() <= 1e-3 * expected.abs().max());
        let hidden = &kept.layers[..kept.layers.len() - 1];
        assert!(hidden.iter().all(|l| l.weights.iter().chain(l.bias.iter()).all(|w| w.abs() <= 1.0 + 1e-6)));
        // A network inside the range is left exactly as it is.
        let small = Network::glorot_uniform(&[4, 16, 3], &mut rng);
        assert_eq!(fit_to_range(&small, 1.0, false), small);
    }
}
