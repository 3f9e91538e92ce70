//! A shared trunk: the first `shared_layers` layers of several tasks' networks held as one set
//! of parameters, the gradient analogue of the unified search space. A shared layer is one slot
//! of parameters, as wide as the widest task's layer; each task's layer reads the first of them
//! in the unified layout's order (the Keras kernel, `inputs x outputs` row-major, then the
//! biases), so tasks whose layers differ in size share a prefix exactly as their genomes do.
//!
//! Training alternates: after a task's update its trunk is written into the slots and read back
//! into every other task's network ([`SharedTrunk::spread`]), so every task's loss moves the
//! same parameters and each task's next update starts from the others' last one. Each task's
//! optimiser keeps its own moments.
//!
//! Not here: when tasks update (the learners decide).

use super::gradient::Network;
use crate::policy::UnifiedLayout;

/// The shared layers' parameters and where each task's layers read them.
#[derive(Debug, Clone, PartialEq)]
pub struct SharedTrunk {
    layout: UnifiedLayout,
    /// Indexed like a genome of `layout` (only its shared slots are used).
    slots: Vec<f32>,
}

impl SharedTrunk {
    /// The trunk of `layout`'s shared layers, started from `networks` (one per task): each task's
    /// trunk is written in task order (a later task's values win where slots overlap), then
    /// every task reads it back, so all start from one trunk.
    pub fn new(layout: &UnifiedLayout, networks: &mut [&mut Network]) -> Self {
        let mut trunk = Self { layout: layout.clone(), slots: vec![0.0; layout.dimension] };
        for (task, network) in networks.iter().enumerate() {
            trunk.write(task, network);
        }
        for (task, network) in networks.iter_mut().enumerate() {
            trunk.read(task, network);
        }
        trunk
    }

    /// How many layers are shared.
    pub fn layers(&self) -> usize {
        self.layout.slots.len()
    }

    /// Task `task`'s shared layers of `network` into the slots.
    pub fn write(&mut self, task: usize, network: &Network) {
        for (genes, layer) in self.layout.tasks[task].layers.iter().zip(&network.layers).take(self.layers()) {
            for i in 0..genes.inputs {
                for o in 0..genes.outputs {
                    self.slots[genes.weights.start + i * genes.outputs + o] = layer.weights[(o, i)];
                }
            }
            for o in 0..genes.outputs {
                self.slots[genes.bias.start + o] = layer.bias[o];
            }
        }
    }

    /// The slots into task `task`'s shared layers of `network`.
    pub fn read(&self, task: usize, network: &mut Network) {
        let shared = self.layers();
        for (genes, layer) in self.layout.tasks[task].layers.iter().zip(&mut network.layers).take(shared) {
            for i in 0..genes.inputs {
                for o in 0..genes.outputs {
                    layer.weights[(o, i)] = self.slots[genes.weights.start + i * genes.outputs + o];
                }
            }
            for o in 0..genes.outputs {
                layer.bias[o] = self.slots[genes.bias.start + o];
            }
        }
    }

    /// Task `from` has updated `networks[from]`: its trunk becomes every task's.
    pub fn spread(&mut self, from: usize, networks: &mut [&mut Network]) {
        self.write(from, networks[from]);
        for (task, network) in networks.iter_mut().enumerate() {
            if task != from {
                self.read(task, network);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::TaskSpec;
    use crate::policy::Activation;
    use crate::rng::rng_for;

    #[test]
    fn every_task_reads_the_trunk_the_last_update_wrote_as_the_genome_would_share_it() {
        let tasks: Vec<TaskSpec> =
            ["cartpole:A", "acrobot:A"].iter().map(|t| TaskSpec::parse(t).unwrap()).collect();
        let layout = UnifiedLayout::for_tasks(&tasks, &[8, 8], Activation::Relu, 2, (-1.0, 1.0)).unwrap();
        let mut rng = rng_for(1);
        let mut cartpole = Network::glorot_uniform(&[4, 8, 8, 2], &mut rng);
        let mut acrobot = Network::glorot_uniform(&[6, 8, 8, 3], &mut rng);
        let mut trunk = SharedTrunk::new(&layout, &mut [&mut cartpole, &mut acrobot]);
        // Both second layers (8 x 8) are one slot: the same parameters after the start.
        assert_eq!(cartpole.layers[1], acrobot.layers[1]);
        // An update of cartpole's first layer reaches acrobot where the slot overlaps:
        // cartpole's kernel entry (input 1, unit 2) is gene 1 * 8 + 2 of the slot, acrobot's too.
        cartpole.layers[0].weights[(2, 1)] = 0.75;
        cartpole.layers[1].bias[3] = -0.5;
        trunk.spread(0, &mut [&mut cartpole, &mut acrobot]);
        assert_eq!(acrobot.layers[0].weights[(2, 1)], 0.75);
        assert_eq!(acrobot.layers[1].bias[3], -0.5);
        // Cartpole's first-layer biases sit in the slot where acrobot's kernel rows for its
        // inputs 4 and 5 are (genes 32..40): shared as the genome shares them.
        assert_eq!(acrobot.layers[0].weights[(0, 4)], cartpole.layers[0].bias[0]);
        // Output layers are never shared.
        let before = acrobot.layers[2].clone();
        cartpole.layers[2].weights[(0, 0)] = 0.9;
        trunk.spread(0, &mut [&mut cartpole, &mut acrobot]);
        assert_eq!(acrobot.layers[2], before);
    }
}
