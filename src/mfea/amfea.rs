//! A-MFEA-RL style (Martinez et al. 2022): across tasks only the shared layers cross over, each
//! with its own rmp per ordered task pair, which the crossovers' outcomes adapt (see
//! `transfer::AmfeaOptions::update`); a child's other layers come from a crossover within its
//! own task (`within_task`) or are its parent's.

use super::generation::{Children, Core, Offspring, Pair, RunState, own_task_partner};
use super::operators::{polynomial_mutation, sbx};
use super::transfer::AmfeaOptions;
use crate::Result;
use crate::engine::RmpMatrices;
use crate::engine::{FinishedEvent, Operator};
use crate::engine::{Learner, Observer};
use crate::rng::{Rng, unit_f64};

pub(super) struct Amfea<'e> {
    core: Core<'e>,
    options: AmfeaOptions,
}

impl<'e> Amfea<'e> {
    pub fn new(core: Core<'e>, options: AmfeaOptions) -> Self {
        Self { core, options }
    }

    /// A pair across tasks: SBX of a and b (one draw per gene), then each parent's child, a's
    /// then b's: it starts as the parent (with `within_task`: as its crossover with a partner of
    /// its own task, drawn then crossed), takes shared layer `l` from its SBX child with
    /// probability rmp[l][other's task][its task] (one draw per shared layer), then mutates.
    fn layered_children(&self, pair: &Pair, rng: &mut Rng) -> Children {
        let (core, parents) = (&self.core, pair.parents());
        let rmp = pair.state.rmp.as_ref().expect("A-MFEA runs carry an rmp");
        let dimension = parents[pair.a].genes.len();
        let (mut first, mut second) = (vec![0.0; dimension], vec![0.0; dimension]);
        sbx(
            &parents[pair.a].genes,
            &parents[pair.b].genes,
            core.settings.sbx_eta,
            rng,
            &mut first,
            &mut second,
        );
        let offspring: Vec<Offspring> = [(pair.a, pair.b, first), (pair.b, pair.a, second)]
            .into_iter()
            .map(|(home, other, crossed)| {
                let (receiver, donor) = (parents[home].skill_factor, parents[other].skill_factor);
                let partner = if self.options.within_task {
                    own_task_partner(pair.in_play, parents, home, rng)
                } else {
                    None
                };
                let mut genes = core.within_task_genes(parents, home, partner, rng);
                let mut donor_layers = Vec::new();
                for (layer, slot) in core.slots().iter().enumerate() {
                    if unit_f64(rng) < rmp.get(layer, donor, receiver) {
                        genes[slot.start..slot.end].copy_from_slice(&crossed[slot.start..slot.end]);
                        donor_layers.push(layer as u32);
                    }
                }
                polynomial_mutation(&mut genes, core.settings.pm_eta, core.pm_prob(), rng);
                let took = !donor_layers.is_empty();
                let mut ids = vec![parents[home].id];
                ids.extend(took.then_some(parents[other].id));
                ids.extend(partner.map(|p| parents[p].id));
                Offspring {
                    genes,
                    skill_factor: receiver,
                    operator: if took || partner.is_some() {
                        Operator::Crossover
                    } else {
                        Operator::Mutation
                    },
                    parents: ids,
                    imitated: home,
                    donor: if took { Some(other) } else { partner },
                    donor_layers,
                }
            })
            .collect();
        let crossover = offspring.iter().any(|c| !c.donor_layers.is_empty());
        Children { offspring, crossover }
    }
}

impl Learner for Amfea<'_> {
    type State = RunState;

    fn init(&self, observer: &mut dyn Observer) -> Result<RunState> {
        let (core, layers) = (&self.core, self.core.slots().len());
        let rmp = RmpMatrices::uniform(core.tasks, layers, core.settings.rmp);
        let state = core.initialize(core.settings.population, Some(rmp), observer)?;
        core.report(&state, observer)?;
        Ok(state)
    }

    /// A pair of one task crosses over whole (see `Core::crossover_children`); a pair across
    /// tasks gives layered children. After the generation every shared layer a child took moves
    /// its rmp up or down by how the child did.
    fn next_iter(&self, state: RunState, observer: &mut dyn Observer) -> Result<RunState> {
        let core = &self.core;
        let in_play: Vec<usize> = (0..state.population.len()).collect();
        let mut bred = core.breed(&state, &in_play, observer, &mut |pair, rng| {
            if pair.same_task() {
                Children { offspring: core.crossover_children(pair, false, rng), crossover: true }
            } else {
                self.layered_children(pair, rng)
            }
        })?;
        let events = std::mem::take(&mut bred.layer_events);
        let mut state = core.next_state(state, bred, |pool| core.select(pool, core.settings.population));
        if let Some(rmp) = &mut state.rmp {
            self.options.update(rmp, &events);
        }
        core.report(&state, observer)?;
        Ok(state)
    }

    fn terminate(&self, state: &RunState) -> bool {
        self.core.budget_spent(state)
    }

    fn summary(&self, state: &RunState) -> FinishedEvent {
        self.core.summary(state)
    }
}
