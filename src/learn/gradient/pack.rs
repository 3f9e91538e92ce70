//! Up to eight networks of one shape computed as one, a "pack": lane `l` of every value is
//! network `l`'s, so one pass of the packed kernels runs the forward or backward pass of all
//! eight. Each network's results are the same bits as its own [`Network`]'s: the packed kernels
//! keep the order of operations of the plain ones lane by lane, and the ReLU, its mask and the
//! bias gradient here are [`Network`]'s, applied lane-wise. A pack is built for one update and
//! dropped after it; the networks themselves stay [`Network`]s.
//!
//! Not here: which networks share a pack and what their updates do with the results (see
//! `dqn::update_together`).

use nalgebra::{DMatrix, DVector};

use super::kernels::{self, PACK, Shape};
use super::nets::{Gradients, Network};

/// One layer of a pack.
struct PackedLayer {
    inputs: usize,
    outputs: usize,
    /// `W`'s entries in nalgebra's column-major order, eight lanes each.
    weights: Vec<f32>,
    bias: Vec<f32>,
}

/// Up to eight networks of one shape, interleaved.
pub(super) struct Pack {
    lanes: usize,
    layers: Vec<PackedLayer>,
}

/// What a packed forward pass keeps for the backward pass: each layer's packed input.
pub(super) struct PackedTape {
    inputs: Vec<Vec<f32>>,
}

/// The entries of up to eight equally long slices, interleaved: entry `k` of slice `l` at `k *
/// PACK + l`; lanes without a slice hold zeros.
pub(super) fn interleave<'s>(slices: impl IntoIterator<Item = &'s [f32]>, len: usize) -> Vec<f32> {
    let mut packed = vec![0.0; len * PACK];
    for (l, slice) in slices.into_iter().enumerate() {
        assert!(l < PACK, "at most {PACK} lanes");
        assert_eq!(slice.len(), len, "slices of one length");
        for (k, &value) in slice.iter().enumerate() {
            packed[k * PACK + l] = value;
        }
    }
    packed
}

/// Lane `l` of packed values as a `rows x columns` matrix (column-major, as packed).
pub(super) fn lane_matrix(packed: &[f32], rows: usize, columns: usize, l: usize) -> DMatrix<f32> {
    DMatrix::from_iterator(rows, columns, packed.chunks_exact(PACK).map(|lanes| lanes[l]))
}

/// A network's layer shapes, `(outputs, inputs)`: what networks sharing a pack have in common.
pub(super) fn shape_of(network: &Network) -> Vec<(usize, usize)> {
    network.layers.iter().map(|l| l.weights.shape()).collect()
}

impl Pack {
    /// The pack of `networks` (one to eight, of one shape).
    pub(super) fn new(networks: &[&Network]) -> Self {
        assert!((1..=PACK).contains(&networks.len()), "one to {PACK} networks in a pack");
        let shape = shape_of(networks[0]);
        assert!(networks.iter().all(|n| shape_of(n) == shape), "networks of one shape");
        let layers = (0..shape.len())
            .map(|l| {
                let (outputs, inputs) = shape[l];
                PackedLayer {
                    inputs,
                    outputs,
                    weights: interleave(
                        networks.iter().map(|n| n.layers[l].weights.as_slice()),
                        inputs * outputs,
                    ),
                    bias: interleave(networks.iter().map(|n| n.layers[l].bias.as_slice()), outputs),
                }
            })
            .collect();
        Self { lanes: networks.len(), layers }
    }

    pub(super) fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].outputs
    }

    /// The packed outputs for the packed batch `x` (`inputs x batch`, eight lanes per value).
    pub(super) fn forward(&self, x: Vec<f32>, batch: usize) -> Vec<f32> {
        self.pass(x, batch, None)
    }

    /// [`Pack::forward`], keeping what [`Pack::gradients`] needs.
    pub(super) fn forward_tape(&self, x: Vec<f32>, batch: usize) -> (Vec<f32>, PackedTape) {
        let mut tape = PackedTape { inputs: Vec::new() };
        let y = self.pass(x, batch, Some(&mut tape));
        (y, tape)
    }

    /// [`Network::forward`]'s pass, lane-wise.
    fn pass(&self, x: Vec<f32>, batch: usize, mut tape: Option<&mut PackedTape>) -> Vec<f32> {
        let level = kernels::current();
        let last = self.layers.len() - 1;
        let mut a = x;
        assert_eq!(a.len(), self.layers[0].inputs * batch * PACK, "packed input size");
        for (l, layer) in self.layers.iter().enumerate() {
            let shape = Shape { inputs: layer.inputs, outputs: layer.outputs, batch };
            let mut z = vec![0.0; layer.outputs * batch * PACK];
            kernels::dense_packed(level, shape, &layer.weights, &layer.bias, &a, l != last, &mut z);
            let input = std::mem::replace(&mut a, z);
            if let Some(tape) = tape.as_deref_mut() {
                tape.inputs.push(input);
            }
        }
        a
    }

    /// Every network's parameter gradients for the packed `d_output` (`outputs x batch`)
    /// through the pass in `tape`: [`Network::gradients`], lane-wise, one [`Gradients`] per
    /// network of the pack.
    pub(super) fn gradients(&self, tape: &PackedTape, d_output: Vec<f32>, batch: usize) -> Vec<Gradients> {
        let level = kernels::current();
        let depth = self.layers.len();
        let mut weights = vec![Vec::new(); depth];
        let mut bias = vec![Vec::new(); depth];
        let mut delta = d_output;
        let mut scratch = Vec::new();
        for l in (0..depth).rev() {
            let layer = &self.layers[l];
            let (inputs, outputs) = (layer.inputs, layer.outputs);
            let shape = Shape { inputs, outputs, batch };
            if l != depth - 1 {
                for (d, &a) in delta.iter_mut().zip(&tape.inputs[l + 1]) {
                    *d = if a > 0.0 { *d } else { 0.0 };
                }
            }
            let mut dw = vec![0.0; inputs * outputs * PACK];
            kernels::weight_gradient_packed(level, shape, &delta, &tape.inputs[l], &mut dw);
            weights[l] = dw;
            let mut sums = vec![0.0f32; outputs * PACK];
            for column in delta.chunks_exact(outputs * PACK) {
                for (sum, &d) in sums.iter_mut().zip(column) {
                    *sum += d;
                }
            }
            bias[l] = sums;
            if l == 0 {
                break;
            }
            let mut da = vec![0.0; inputs * batch * PACK];
            kernels::input_gradient_packed(level, shape, &layer.weights, &delta, &mut scratch, &mut da);
            delta = da;
        }
        (0..self.lanes)
            .map(|n| Gradients {
                weights: (0..depth)
                    .map(|l| lane_matrix(&weights[l], self.layers[l].outputs, self.layers[l].inputs, n))
                    .collect(),
                bias: (0..depth)
                    .map(|l| {
                        DVector::from_iterator(
                            self.layers[l].outputs,
                            bias[l].chunks_exact(PACK).map(|v| v[n]),
                        )
                    })
                    .collect(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::gradient::kernels::{Level, with_level};
    use crate::rng::{rng_for, uniform};

    fn bits(m: &DMatrix<f32>) -> Vec<u32> {
        m.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn a_network_in_a_pack_gives_the_bits_it_gives_alone() {
        let mut rng = rng_for(5);
        for lanes in [1, 3, 8] {
            let networks: Vec<Network> =
                (0..lanes).map(|_| Network::glorot_uniform(&[6, 16, 16, 3], &mut rng)).collect();
            let batch = 13;
            let inputs: Vec<DMatrix<f32>> = (0..lanes)
                .map(|_| DMatrix::from_fn(6, batch, |_, _| uniform(&mut rng, -2.0, 2.0) as f32))
                .collect();
            let d_out: Vec<DMatrix<f32>> = (0..lanes)
                .map(|_| DMatrix::from_fn(3, batch, |_, _| uniform(&mut rng, -1.0, 1.0) as f32))
                .collect();
            for level in Level::available() {
                with_level(level, || {
                    let pack = Pack::new(&networks.iter().collect::<Vec<_>>());
                    let x = interleave(inputs.iter().map(|m| m.as_slice()), 6 * batch);
                    let (y, tape) = pack.forward_tape(x, batch);
                    let g = pack.gradients(
                        &tape,
                        interleave(d_out.iter().map(|m| m.as_slice()), 3 * batch),
                        batch,
                    );
                    for n in 0..lanes {
                        let (alone_y, alone_tape) = networks[n].forward_tape(&inputs[n]);
                        assert_eq!(bits(&lane_matrix(&y, 3, batch, n)), bits(&alone_y), "outputs, lane {n}");
                        let alone = networks[n].gradients(&alone_tape, &d_out[n]);
                        for l in 0..alone.weights.len() {
                            assert_eq!(bits(&g[n].weights[l]), bits(&alone.weights[l]), "dW {l}, lane {n}");
                            let (b, a) = (&g[n].bias[l], &alone.bias[l]);
                            assert!(
                                b.iter().zip(a.iter()).all(|(x, y)| x.to_bits() == y.to_bits()),
                                "db {l}"
                            );
                        }
                    }
                })
            }
        }
    }
}
