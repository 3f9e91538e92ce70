//! The unified search space of the paper (Expression (U)): one genome serves every task.
//!
//! Each of the first `shared_layers` layers gets one slot, as wide as that layer's largest
//! parameter count over the tasks; each task then has its own segment for its remaining layers.
//! A task reads the first `inputs * outputs + outputs` genes of each shared slot (truncation),
//! then its segment. Within a layer the genes are the Keras kernel (`inputs x outputs`,
//! row-major: gene `i * outputs + o` is the weight from input `i` to unit `o`), then the biases,
//! so a layer's genes are laid out as the paper's Keras models store their weights.
//! A gene g in [0, 1] becomes the weight `(lo + (hi - lo) * g)` computed in f64 and rounded to f32.
//!
//! Not here: how genomes are made or varied (see `mfea`).

use super::{Mlp, NetworkShape};
use crate::{Error, Result};

/// A half-open range of gene indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GeneRange {
    pub start: usize,
    pub end: usize,
}

impl GeneRange {
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    pub fn is_empty(&self) -> bool {
        self.start == self.end
    }
}

impl std::fmt::Display for GeneRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {})", self.start, self.end)
    }
}

/// Where one layer of one task reads its genes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LayerGenes {
    pub inputs: usize,
    pub outputs: usize,
    /// The kernel, `inputs * outputs` genes.
    pub weights: GeneRange,
    /// The biases, `outputs` genes.
    pub bias: GeneRange,
    /// Whether the layer lives in a shared slot.
    pub shared: bool,
}

/// One task's view of the unified genome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskLayout {
    pub shape: NetworkShape,
    pub layers: Vec<LayerGenes>,
}

/// The unified search space over a list of tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct UnifiedLayout {
    /// Each shared slot's range in the genome.
    pub slots: Vec<GeneRange>,
    pub tasks: Vec<TaskLayout>,
    pub dimension: usize,
    /// Weights are `lo + (hi - lo) * gene`.
    pub weight_range: (f64, f64),
}

impl UnifiedLayout {
    /// The layout for tasks with these networks, sharing the first `shared_layers` layers.
    /// Weights are f32: `weight_range` must lie within f32's finite range, or decoded weights
    /// would be infinite.
    pub fn new(shapes: &[NetworkShape], shared_layers: usize, weight_range: (f64, f64)) -> Result<Self> {
        let depth = shapes.first().map_or(0, |s| s.layers().len());
        if shapes.is_empty() {
            return Err(Error::InvalidSetting {
                name: "tasks",
                value: "[]".into(),
                rule: "at least one task",
            });
        }
        if let Some(other) = shapes.iter().find(|s| s.layers().len() != depth) {
            return Err(Error::InvalidSetting {
                name: "hidden",
                value: format!("{} and {} layers", depth, other.layers().len()),
                rule: "the same number of layers for every task",
            });
        }
        if shared_layers > depth {
            return Err(Error::InvalidSetting {
                name: "shared_layers",
                value: shared_layers.to_string(),
                rule: "at most the number of layers (hidden layers + 1)",
            });
        }
        let (lo, hi) = weight_range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi && fits_f32(lo) && fits_f32(hi)) {
            return Err(Error::InvalidSetting {
                name: "weight_range",
                value: format!("[{lo}, {hi}]"),
                rule: WEIGHT_RANGE_RULE,
            });
        }
        let mut offset = 0;
        let slots: Vec<GeneRange> = (0..shared_layers)
            .map(|l| {
                let width = shapes.iter().map(|s| s.layer_params()[l]).max().unwrap_or(0);
                let slot = GeneRange { start: offset, end: offset + width };
                offset += width;
                slot
            })
            .collect();
        let genes = |start: usize, inputs: usize, outputs: usize, shared: bool| LayerGenes {
            inputs,
            outputs,
            weights: GeneRange { start, end: start + inputs * outputs },
            bias: GeneRange { start: start + inputs * outputs, end: start + inputs * outputs + outputs },
            shared,
        };
        let tasks = shapes
            .iter()
            .map(|shape| {
                let layers = shape
                    .layers()
                    .into_iter()
                    .enumerate()
                    .map(|(l, (inputs, outputs))| {
                        if l < shared_layers {
                            genes(slots[l].start, inputs, outputs, true)
                        } else {
                            let layer = genes(offset, inputs, outputs, false);
                            offset = layer.bias.end;
                            layer
                        }
                    })
                    .collect();
                TaskLayout { shape: shape.clone(), layers }
            })
            .collect();
        Ok(Self { slots, tasks, dimension: offset, weight_range })
    }

    /// The layout for tasks with the same hidden layers, each shaped for its environment. A
    /// task listed twice is refused, as pipelines refuse it: its two segments would be two
    /// tasks that cannot be told apart.
    pub fn for_tasks(
        tasks: &[crate::env::TaskSpec],
        hidden: &[usize],
        activation: super::Activation,
        shared_layers: usize,
        weight_range: (f64, f64),
    ) -> Result<Self> {
        if let Some((i, task)) =
            tasks.iter().enumerate().find(|(i, t)| tasks[..*i].iter().any(|o| o.name() == t.name()))
        {
            return Err(Error::InvalidSetting {
                name: "tasks",
                value: format!(
                    "`{task}` (listed at positions {} and {})",
                    tasks.iter().position(|t| t.name() == task.name()).unwrap_or(0) + 1,
                    i + 1
                ),
                rule: "a list of distinct tasks",
            });
        }
        let shapes = tasks
            .iter()
            .map(|t| NetworkShape::for_task(t, hidden, activation))
            .collect::<Result<Vec<_>>>()?;
        match tasks.iter().filter(|t| t.function_task().is_some()).count() {
            0 => Self::new(&shapes, shared_layers, weight_range),
            // Every task reads the first `dim` genes of one slot: the benchmark's unified space.
            n if n == tasks.len() => Self::new(&shapes, 1, weight_range),
            _ => Err(Error::InvalidSetting {
                name: "tasks",
                value: tasks.iter().map(|t| t.name()).collect::<Vec<_>>().join(", "),
                rule: "all function tasks or none (a function has no network to share layers with)",
            }),
        }
    }

    /// Decodes task `task`'s network from a genome into `mlp` (of that task's shape), without
    /// allocating.
    pub(crate) fn decode_into(&self, genome: &[f64], task: usize, mlp: &mut Mlp) {
        assert_eq!(genome.len(), self.dimension, "genome length");
        let (lo, hi) = self.weight_range;
        let weight = |gene: f64| (lo + (hi - lo) * gene) as f32;
        for (l, layer) in self.tasks[task].layers.iter().enumerate() {
            mlp.update_layer(l, |weights, bias| {
                let kernel = &genome[layer.weights.start..layer.weights.end];
                // Kernel gene i * outputs + o feeds unit o from input i; our rows are per unit.
                for (i, row) in kernel.chunks_exact(layer.outputs).enumerate() {
                    for (o, &gene) in row.iter().enumerate() {
                        weights[o * layer.inputs + i] = weight(gene);
                    }
                }
                for (b, &gene) in bias.iter_mut().zip(&genome[layer.bias.start..layer.bias.end]) {
                    *b = weight(gene);
                }
            });
        }
    }

    /// Writes task `task`'s network `mlp` into `genome`'s genes of that task (the inverse of
    /// [`UnifiedLayout::decode_into`]; the genome's other genes are left as they are): a weight
    /// w becomes the gene `(w - lo) / (hi - lo)` in f64, which decodes back to w exactly. A
    /// weight outside the range is clipped to its nearer end; returns how many were.
    pub(crate) fn encode_into(&self, mlp: &Mlp, task: usize, genome: &mut [f64]) -> usize {
        assert_eq!(genome.len(), self.dimension, "genome length");
        let (lo, hi) = self.weight_range;
        let mut clipped = 0;
        let mut gene = |w: f32| {
            let g = (w as f64 - lo) / (hi - lo);
            if !(0.0..=1.0).contains(&g) {
                clipped += 1;
            }
            // NaN clips to the low end: a gene is always in [0, 1].
            if g >= 0.0 { g.min(1.0) } else { 0.0 }
        };
        for (l, layer) in self.tasks[task].layers.iter().enumerate() {
            let (weights, bias) = (mlp.weights(l), mlp.bias(l));
            for i in 0..layer.inputs {
                for o in 0..layer.outputs {
                    genome[layer.weights.start + i * layer.outputs + o] = gene(weights[o * layer.inputs + i]);
                }
            }
            for (b, &w) in bias.iter().enumerate() {
                genome[layer.bias.start + b] = gene(w);
            }
        }
        clipped
    }

    /// A fresh network of task `task`'s shape, decoded from `genome`.
    pub fn decode(&self, genome: &[f64], task: usize) -> Mlp {
        let mut mlp = Mlp::zeros(&self.tasks[task].shape);
        self.decode_into(genome, task, &mut mlp);
        mlp
    }

    /// A human-readable report: per task, which gene ranges feed which layer.
    pub fn report(&self, task_names: &[String]) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let _ = writeln!(out, "unified dimension |X^U| = {}", self.dimension);
        for (l, slot) in self.slots.iter().enumerate() {
            let _ = writeln!(out, "shared slot {l}: genes {slot} ({} genes)", slot.len());
        }
        for (task, name) in self.tasks.iter().zip(task_names) {
            let _ = writeln!(out, "{name}:");
            for (l, layer) in task.layers.iter().enumerate() {
                let _ = writeln!(
                    out,
                    "  layer {l} {:>3} -> {:<3} weights {} bias {} ({})",
                    layer.inputs,
                    layer.outputs,
                    layer.weights,
                    layer.bias,
                    if layer.shared { "shared" } else { "own" }
                );
            }
        }
        out
    }
}

/// What `weight_range` must be.
pub(crate) const WEIGHT_RANGE_RULE: &str =
    "two finite numbers, the first below the second, each within f32's range (|x| <= 3.4028235e38)";

/// Whether `x` decodes to a finite f32 weight.
fn fits_f32(x: f64) -> bool {
    x.abs() <= f32::MAX as f64
}
