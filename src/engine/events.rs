//! The vocabulary of a run: every event a learner can report to an [`Observer`](super::Observer),
//! and the values they carry. It sits below every learner and every observer, so that the
//! evolutionary algorithms, the gradient learners, the recorder and the progress bar all speak
//! it without knowing each other.
//!
//! Pure data: no I/O, no algorithm (the rmp arithmetic is in `mfea`, the updates in `learn`).

/// A member of the population.
#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    pub id: u64,
    pub genes: Vec<f64>,
    /// Mean return per task; `None` where not evaluated.
    pub fitness: Vec<Option<f64>>,
    pub skill_factor: usize,
    /// Factorial rank per task (1 = best); `None` where not evaluated.
    pub ranks: Vec<Option<u32>>,
    pub scalar_fitness: f64,
}

/// How a genome came to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Operator {
    Initial,
    Crossover,
    Mutation,
    /// Sequential transfer: a target's initial genome with the source's best shared layers.
    Transfer,
    /// A gradient learner's network after training from its previous snapshot.
    Gradient,
    /// mfea-dql: a task's learner network encoded into genes, replacing the worst of its task.
    Migration,
    /// mfea-dql: a child after gradient steps.
    Refinement,
}

impl Operator {
    /// The name in tables (`lineage.parquet`).
    pub fn name(self) -> &'static str {
        match self {
            Operator::Initial => "initial",
            Operator::Crossover => "crossover",
            Operator::Mutation => "mutation",
            Operator::Transfer => "transfer",
            Operator::Gradient => "gradient",
            Operator::Migration => "migration",
            Operator::Refinement => "refinement",
        }
    }
}

/// A genome was created.
#[derive(Debug, Clone, PartialEq)]
pub struct GenomeEvent<'a> {
    pub id: u64,
    pub generation: u32,
    pub operator: Operator,
    pub parents: Vec<u64>,
    pub skill_factor: usize,
    /// An evolved genome's genes; empty for a learned network.
    pub genes: &'a [f64],
    /// A learned network's weights (see [`crate::eval::Parameters`]); empty for an evolved genome.
    pub weights: &'a [f32],
}

/// A child of a mating, once evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildOutcome {
    pub genome_id: u64,
    pub skill_factor: usize,
    /// The parent whose skill factor it took (its only parent after mutation alone).
    pub imitated_parent: u64,
    pub fitness: f64,
    pub imitated_parent_fitness: f64,
    /// Crossover children only: `fitness > imitated_parent_fitness`.
    pub effective: bool,
    /// A-MFEA only: the shared layers this child took from the crossover with the other
    /// parent (ascending); empty for every other algorithm.
    pub donor_layers: Vec<u32>,
}

/// Two parents mated.
#[derive(Debug, Clone, PartialEq)]
pub struct MatingEvent {
    pub generation: u32,
    pub index: u32,
    pub parents: [u64; 2],
    pub skill_factors: [usize; 2],
    pub rmp_draw: f64,
    pub crossover: bool,
    pub children: Vec<ChildOutcome>,
}

/// mfea-dql: a learner's knowledge entered the population (see `hybrid`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectionEvent {
    pub generation: u32,
    /// [`Operator::Migration`] or [`Operator::Refinement`].
    pub operator: Operator,
    pub genome_id: u64,
    /// Migration: the learner's snapshot; refinement: the child refined.
    pub source_id: u64,
    /// Migration: the member of its task it replaced.
    pub replaced_id: Option<u64>,
    pub task: usize,
    /// Refinement: its gradient steps and the loss of the first and the last.
    pub steps: u64,
    pub loss_before: f32,
    pub loss_after: f32,
    /// Migration: the snapshot's fitness, then the migrant's; refinement: the child's, then the
    /// refined genome's.
    pub fitness_before: f64,
    pub fitness_after: f64,
    /// Weights clipped to the weight range when encoded into genes.
    pub clipped: usize,
}

/// Effective-crossover accounting: K x K, row = the donor's (other parent's) skill factor,
/// column = the skill factor the child inherited (the receiver). Only crossover children count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransferCounts {
    pub tasks: usize,
    pub attempts: Vec<u64>,
    pub effective: Vec<u64>,
}

impl TransferCounts {
    pub fn new(tasks: usize) -> Self {
        Self { tasks, attempts: vec![0; tasks * tasks], effective: vec![0; tasks * tasks] }
    }

    pub fn record(&mut self, donor: usize, receiver: usize, effective: bool) {
        self.attempts[donor * self.tasks + receiver] += 1;
        self.effective[donor * self.tasks + receiver] += u64::from(effective);
    }

    pub fn attempts(&self, donor: usize, receiver: usize) -> u64 {
        self.attempts[donor * self.tasks + receiver]
    }

    pub fn effective(&self, donor: usize, receiver: usize) -> u64 {
        self.effective[donor * self.tasks + receiver]
    }
}

/// The best of the population on one task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Best {
    pub fitness: f64,
    pub genome_id: u64,
}

/// An iteration is complete (a generation of the evolutionary algorithms, a stretch of training
/// and its evaluation for the gradient learners; 0 is the initial one): every learner's summary,
/// and the population only where there is one.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationEvent<'a> {
    pub generation: u32,
    /// Per task, the best policy so far (a gradient learner's: its latest).
    pub best: Vec<Best>,
    /// Evaluations and env steps spent so far, the initial ones included.
    pub evaluations: u64,
    pub env_steps: u64,
    /// The evolutionary family: the population after selection and the crossover counts.
    pub population: Option<Population<'a>>,
}

/// A population after selection, with the crossover accounting of the run so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Population<'a> {
    pub members: &'a [Individual],
    pub transfer: &'a TransferCounts,
}

/// The run reached its generation or evaluation budget.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedEvent {
    pub generations: u32,
    pub evaluations: u64,
    pub env_steps: u64,
    pub best: Vec<Best>,
    /// A learner's run that diverged ended there: what became non-finite, and where.
    pub diverged: Option<Divergence>,
}

/// A quantity of a learner's training that became non-finite, which ends its run: divergence
/// is a normal outcome of gradient learning, recorded and counted apart, never a NaN result.
#[derive(Debug, Clone, PartialEq)]
pub struct Divergence {
    pub iteration: u32,
    pub task: usize,
    /// The learner's update that gave it (from 1); 0 outside an update.
    pub update: u64,
    /// What became non-finite: `td loss`, `critic loss`, `policy weights`, ...
    pub quantity: String,
    pub value: f64,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "diverged in iteration {}: {} = {}", self.iteration, self.quantity, self.value)?;
        if self.update > 0 {
            write!(f, " at update {}", self.update)?;
        }
        Ok(())
    }
}

/// rmp values per shared layer and ordered task pair: `layers x K x K`, row = the donor's task,
/// column = the receiver's. MFEA-II has one layer (the whole genome) and a symmetric matrix;
/// the diagonal is 1 (a task always crosses with itself).
#[derive(Debug, Clone, PartialEq)]
pub struct RmpMatrices {
    pub tasks: usize,
    pub layers: usize,
    pub values: Vec<f64>,
}

impl RmpMatrices {
    /// Every off-diagonal entry `rmp`, the diagonal 1.
    pub fn uniform(tasks: usize, layers: usize, rmp: f64) -> Self {
        let mut values = vec![rmp; layers * tasks * tasks];
        for layer in 0..layers {
            for task in 0..tasks {
                values[(layer * tasks + task) * tasks + task] = 1.0;
            }
        }
        Self { tasks, layers, values }
    }

    fn index(&self, layer: usize, donor: usize, receiver: usize) -> usize {
        (layer * self.tasks + donor) * self.tasks + receiver
    }

    pub fn get(&self, layer: usize, donor: usize, receiver: usize) -> f64 {
        self.values[self.index(layer, donor, receiver)]
    }

    pub fn set(&mut self, layer: usize, donor: usize, receiver: usize, value: f64) {
        let i = self.index(layer, donor, receiver);
        self.values[i] = value;
    }
}

/// One finished training episode (or the last one, cut by the budget: neither flag set).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingEpisode {
    pub task: usize,
    /// The task's episode number, from 0.
    pub index: u64,
    pub seed: u64,
    pub ret: f64,
    pub length: u32,
    /// Env steps of training taken so far in the run (every task's), this episode's included.
    pub steps: u64,
    pub terminated: bool,
    pub truncated: bool,
}

/// One update of a learner; `task` is the task it learns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateEvent {
    Dqn {
        task: usize,
        number: u64,
        step: u64,
        summary: UpdateSummary,
        exploration: f64,
    },
    /// `exploration`: the noise's sigma.
    Ddpg {
        task: usize,
        number: u64,
        step: u64,
        summary: DdpgSummary,
        exploration: f64,
    },
}

impl UpdateEvent {
    /// The first quantity of the update that is not finite, with its value: a learner whose
    /// loss, Q-values or gradient is NaN or infinite has diverged (its next weights would be).
    pub fn non_finite(&self) -> Option<(&'static str, f64)> {
        // Checked after every update: no allocation.
        let quantities: [(&'static str, Option<f32>); 4] = match self {
            UpdateEvent::Dqn { summary, .. } => [
                ("td loss", Some(summary.loss)),
                ("mean q", Some(summary.mean_q)),
                ("gradient norm", Some(summary.gradient_norm)),
                ("", None),
            ],
            UpdateEvent::Ddpg { summary, .. } => [
                ("critic loss", Some(summary.critic_loss)),
                ("mean q", Some(summary.mean_q)),
                ("critic gradient norm", Some(summary.critic_gradient_norm)),
                ("actor gradient norm", summary.actor_gradient_norm),
            ],
        };
        quantities.into_iter().find_map(|(name, v)| v.filter(|v| !v.is_finite()).map(|v| (name, v as f64)))
    }

    /// The learner's update number (from 1).
    pub fn number(&self) -> u64 {
        match self {
            UpdateEvent::Dqn { number, .. } | UpdateEvent::Ddpg { number, .. } => *number,
        }
    }

    /// The divergence this update shows, if one of its quantities is not finite.
    pub fn divergence(&self, iteration: u32) -> Option<Divergence> {
        let (quantity, value) = self.non_finite()?;
        let task = match self {
            UpdateEvent::Dqn { task, .. } | UpdateEvent::Ddpg { task, .. } => *task,
        };
        Some(Divergence { iteration, task, update: self.number(), quantity: quantity.into(), value })
    }
}

/// What one DQN update did: keras-rl's metrics and the gradient's norm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateSummary {
    /// The batch's mean loss before the step.
    pub loss: f32,
    /// The mean over the batch of the largest Q-value (keras-rl's `mean_q`), before the step.
    pub mean_q: f32,
    /// The gradient's norm before any clipping.
    pub gradient_norm: f32,
}

/// What one DDPG update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdpgSummary {
    /// The critic's mean loss before its step.
    pub critic_loss: f32,
    /// `mean Q(mu(s), s)` under the updated critic, before the actor's step (if it moved).
    pub mean_q: f32,
    pub critic_gradient_norm: f32,
    /// `None` when the actor did not move (still warming up).
    pub actor_gradient_norm: Option<f32>,
}

// What a log keeps of the events above: owned records, read back by `log`.

/// A genome as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenomeRecord {
    pub id: u64,
    pub generation: u32,
    pub operator: Operator,
    pub parents: Vec<u64>,
    pub skill_factor: usize,
    /// An evolved genome's genes; empty for a learned network.
    pub genes: Vec<f64>,
    /// A learned network's weights; empty for an evolved genome.
    pub weights: Vec<f32>,
}

impl GenomeRecord {
    /// What the policy is made of.
    pub fn parameters(&self) -> crate::eval::Parameters<'_> {
        if self.weights.is_empty() {
            crate::eval::Parameters::Genes(&self.genes)
        } else {
            crate::eval::Parameters::Weights(&self.weights)
        }
    }
}

/// A survivor of a generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct SurvivorRecord {
    pub genome_id: u64,
    pub skill_factor: usize,
    pub scalar_fitness: f64,
    /// Per task: -fitness, or NaN where not evaluated.
    pub factorial_costs: Vec<f64>,
    /// Per task: 1 = best, 0 where not evaluated.
    pub factorial_ranks: Vec<u32>,
}

/// A completed generation as stored in the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerationRecord {
    pub generation: u32,
    pub survivors: Vec<SurvivorRecord>,
    pub best: Vec<Best>,
    pub evaluations: u64,
    pub env_steps: u64,
    pub transfer: TransferCounts,
}

/// An update as stored: the learner's summary flattened into the shared fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateRecord {
    /// The task whose learner updated.
    pub task: usize,
    pub number: u64,
    pub step: u64,
    pub loss: f32,
    pub mean_q: f32,
    pub gradient_norm: f32,
    pub exploration: f64,
    /// DDPG: the actor's gradient norm if it moved.
    pub actor_gradient_norm: Option<f32>,
}
