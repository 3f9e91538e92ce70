//! Dense networks trained by gradient, batched on nalgebra: ReLU hidden layers and a linear
//! output, the DQL models of the paper's own code (a task's 16-16-16 network; the DDPG critic's
//! 32-32-32 over the action and observation). A batch is a matrix with one column per sample
//! (`features x batch`), so every layer is one product `W (outputs x inputs) * X (inputs x
//! batch)`. The forward pass can keep what the backward pass needs ([`Tape`]); the backward
//! pass turns the gradient of a loss with respect to the outputs into every parameter's
//! gradient and the gradient with respect to the inputs (which DDPG's actor update takes from
//! its critic).
//!
//! Deterministic on every CPU: the products are `kernels`', in an order of operations fixed and
//! stated there; nalgebra only holds the numbers. Not here: losses and optimisers (see `dqn`
//! and `adam`).

use nalgebra::{DMatrix, DVector};

use super::kernels::{self, Shape};
use crate::rng::{Rng, uniform};

/// One dense layer: `y = W x + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// `outputs x inputs`: row `o` feeds unit `o`, as in the crate's `Mlp` and `policies.json`.
    pub weights: DMatrix<f32>,
    /// `outputs`.
    pub bias: DVector<f32>,
}

/// Hidden layers with ReLU, then a linear output layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    pub layers: Vec<Dense>,
}

/// What a forward pass keeps for the backward pass: each layer's input (`inputs x batch`). A
/// hidden layer's ReLU passes gradient where its output, the next layer's input, is positive.
#[derive(Debug, Clone)]
pub struct Tape {
    inputs: Vec<DMatrix<f32>>,
}

/// A gradient (or any per-parameter quantity: Adam's moments) shaped like a network.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients {
    pub weights: Vec<DMatrix<f32>>,
    pub bias: Vec<DVector<f32>>,
}

/// The sum of `values`' squares in eight interleaved partial sums (value `k` into sum `k mod
/// 8`, each in ascending order), then the eight added in order: a fixed order that the vector
/// unit computes eight at a time rather than one long chain.
fn sum_of_squares(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let mut chunks = values.chunks_exact(8);
    for chunk in &mut chunks {
        for (lane, &x) in lanes.iter_mut().zip(chunk) {
            *lane += x * x;
        }
    }
    for (lane, &x) in lanes.iter_mut().zip(chunks.remainder()) {
        *lane += x * x;
    }
    lanes.iter().sum()
}

impl Gradients {
    /// The Euclidean norm over every parameter: each array's `sum_of_squares`, added layer by layer.
    pub fn norm(&self) -> f32 {
        self.norm_from(0)
    }

    /// The Euclidean norm over the parameters of layers `first` onwards.
    pub(crate) fn norm_from(&self, first: usize) -> f32 {
        let squares: f32 = self
            .weights
            .iter()
            .zip(&self.bias)
            .skip(first)
            .map(|(w, b)| sum_of_squares(w.as_slice()) + sum_of_squares(b.as_slice()))
            .sum();
        squares.sqrt()
    }

    /// Every entry times `factor`.
    pub fn scale(&mut self, factor: f32) {
        self.weights.iter_mut().for_each(|w| *w *= factor);
        self.bias.iter_mut().for_each(|b| *b *= factor);
    }
}

impl Network {
    /// A network of layer widths `widths` (inputs first, outputs last), initialised as Keras
    /// does by default: weights Glorot-uniform, `U(-l, l)` with `l = sqrt(6 / (inputs +
    /// outputs))`, drawn row by row; biases zero.
    pub(crate) fn glorot_uniform(widths: &[usize], rng: &mut Rng) -> Self {
        assert!(widths.len() >= 2, "a network needs inputs and outputs");
        let layers = widths
            .windows(2)
            .map(|w| {
                let (inputs, outputs) = (w[0], w[1]);
                let limit = (6.0 / (inputs + outputs) as f64).sqrt();
                let weights = DMatrix::from_row_iterator(
                    outputs,
                    inputs,
                    (0..inputs * outputs).map(|_| uniform(rng, -limit, limit) as f32),
                );
                Dense { weights, bias: DVector::zeros(outputs) }
            })
            .collect();
        Self { layers }
    }

    pub fn inputs(&self) -> usize {
        self.layers[0].weights.ncols()
    }

    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].weights.nrows()
    }

    /// Zeros shaped like this network's parameters.
    pub(crate) fn zero_gradients(&self) -> Gradients {
        Gradients {
            weights: self
                .layers
                .iter()
                .map(|l| DMatrix::zeros(l.weights.nrows(), l.weights.ncols()))
                .collect(),
            bias: self.layers.iter().map(|l| DVector::zeros(l.bias.len())).collect(),
        }
    }

    /// The outputs for a batch `x` (`inputs x batch`): `outputs x batch`.
    pub fn forward(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        self.pass(x, None)
    }

    /// [`Network::forward`], keeping what [`Network::backward`] needs.
    pub(crate) fn forward_tape(&self, x: &DMatrix<f32>) -> (DMatrix<f32>, Tape) {
        let mut tape = Tape { inputs: Vec::with_capacity(self.layers.len()) };
        let y = self.pass(x, Some(&mut tape));
        (y, tape)
    }

    fn pass(&self, x: &DMatrix<f32>, mut tape: Option<&mut Tape>) -> DMatrix<f32> {
        assert_eq!(x.nrows(), self.inputs(), "input width");
        let (level, batch) = (kernels::current(), x.ncols());
        let last = self.layers.len() - 1;
        // The layer's input: `None` for the first, which reads `x` (copied only onto a tape).
        let mut a: Option<DMatrix<f32>> = None;
        for (l, layer) in self.layers.iter().enumerate() {
            let (outputs, inputs) = layer.weights.shape();
            // z (outputs x batch) = W (outputs x inputs) * a (inputs x batch) + b per column.
            let mut z = DMatrix::zeros(outputs, batch);
            let shape = Shape { inputs, outputs, batch };
            let (w, b) = (layer.weights.as_slice(), layer.bias.as_slice());
            let input = a.as_ref().unwrap_or(x);
            kernels::dense(level, shape, w, b, input.as_slice(), l != last, z.as_mut_slice());
            if let Some(tape) = tape.as_deref_mut() {
                tape.inputs.push(a.take().unwrap_or_else(|| x.clone()));
            }
            a = Some(z);
        }
        a.expect("a network has a layer")
    }

    /// Back-propagates `d_output` (`outputs x batch`: the loss's gradient with respect to each
    /// output of each sample) through the pass recorded in `tape`; returns every parameter's
    /// gradient and the gradient with respect to the inputs (`inputs x batch`).
    #[cfg(test)]
    pub(crate) fn backward(&self, tape: &Tape, d_output: &DMatrix<f32>) -> (Gradients, DMatrix<f32>) {
        let (gradients, d_input) = self.propagate(tape, d_output, true, true);
        (gradients.expect("asked for"), d_input.expect("asked for"))
    }

    /// Only the parameters' gradients of [`Network::backward`] (what a learner's own update
    /// needs): the gradient with respect to the inputs is not computed.
    pub(crate) fn gradients(&self, tape: &Tape, d_output: &DMatrix<f32>) -> Gradients {
        self.propagate(tape, d_output, true, false).0.expect("asked for")
    }

    /// Only the gradient with respect to the inputs (DDPG's actor takes it from the critic,
    /// whose own parameters it does not move): the parameters' gradients are not computed.
    pub(crate) fn input_gradient(&self, tape: &Tape, d_output: &DMatrix<f32>) -> DMatrix<f32> {
        self.propagate(tape, d_output, false, true).1.expect("asked for")
    }

    fn propagate(
        &self,
        tape: &Tape,
        d_output: &DMatrix<f32>,
        parameters: bool,
        input_gradient: bool,
    ) -> (Option<Gradients>, Option<DMatrix<f32>>) {
        let (level, batch) = (kernels::current(), d_output.ncols());
        let depth = self.layers.len();
        let mut weights = vec![DMatrix::zeros(0, 0); depth];
        let mut bias = vec![DVector::zeros(0); depth];
        let mut delta = d_output.clone();
        let mut scratch = Vec::new();
        for l in (0..depth).rev() {
            let (outputs, inputs) = self.layers[l].weights.shape();
            let shape = Shape { inputs, outputs, batch };
            if l != depth - 1 {
                // Through the ReLU: no gradient where the unit was off, its output max(z, 0) not
                // positive (z <= 0: TensorFlow's choice at 0; and a NaN z, whose output is 0).
                for (d, &a) in delta.as_mut_slice().iter_mut().zip(tape.inputs[l + 1].as_slice()) {
                    *d = if a > 0.0 { *d } else { 0.0 };
                }
            }
            if parameters {
                // dW (outputs x inputs) = delta (outputs x batch) * a^T (batch x inputs).
                let mut dw = DMatrix::zeros(outputs, inputs);
                kernels::weight_gradient(
                    level,
                    shape,
                    delta.as_slice(),
                    tape.inputs[l].as_slice(),
                    dw.as_mut_slice(),
                );
                weights[l] = dw;
                // db (outputs) = the sum of delta's columns, added column by column (contiguous).
                let mut sums = DVector::zeros(outputs);
                for column in delta.as_slice().chunks_exact(outputs) {
                    for (sum, &d) in sums.as_mut_slice().iter_mut().zip(column) {
                        *sum += d;
                    }
                }
                bias[l] = sums;
            }
            if l == 0 && !input_gradient {
                return (parameters.then_some(Gradients { weights, bias }), None);
            }
            // d a (inputs x batch) = W^T (inputs x outputs) * delta (outputs x batch).
            let mut da = DMatrix::zeros(inputs, batch);
            kernels::input_gradient(
                level,
                shape,
                self.layers[l].weights.as_slice(),
                delta.as_slice(),
                &mut scratch,
                da.as_mut_slice(),
            );
            delta = da;
        }
        (parameters.then_some(Gradients { weights, bias }), Some(delta))
    }

    /// Moves every parameter towards `online`'s: `self = (1 - tau) self + tau online` (a soft
    /// target-network update; `tau = 1` copies).
    pub(crate) fn blend_towards(&mut self, online: &Network, tau: f32) {
        for (target, source) in self.layers.iter_mut().zip(&online.layers) {
            target.weights.zip_apply(&source.weights, |t, s| *t = (1.0 - tau) * *t + tau * s);
            target.bias.zip_apply(&source.bias, |t, s| *t = (1.0 - tau) * *t + tau * s);
        }
    }

    /// The network with the parameters of the crate's inference network `mlp` (an evolved
    /// genome decoded, say), to train from; [`Network::to_mlp`] gives `mlp` back.
    pub(crate) fn from_mlp(mlp: &crate::policy::Mlp) -> Self {
        let layers = mlp
            .shape()
            .layers()
            .into_iter()
            .enumerate()
            .map(|(l, (inputs, outputs))| Dense {
                weights: DMatrix::from_row_slice(outputs, inputs, mlp.weights(l)),
                bias: DVector::from_column_slice(mlp.bias(l)),
            })
            .collect();
        Self { layers }
    }

    /// The crate's inference network of `shape` with these parameters (raw f32, as learned),
    /// the same kind of policy an evolved genome decodes to.
    pub fn to_mlp(&self, shape: &crate::policy::NetworkShape) -> crate::policy::Mlp {
        let mut mlp = crate::policy::Mlp::zeros(shape);
        assert_eq!(mlp.layer_count(), self.layers.len(), "network depth");
        for (l, layer) in self.layers.iter().enumerate() {
            mlp.update_layer(l, |weights, bias| {
                assert_eq!(
                    (weights.len(), bias.len()),
                    (layer.weights.len(), layer.bias.len()),
                    "layer {l} shape"
                );
                // Both are outputs x inputs, row-major on our side.
                for o in 0..layer.weights.nrows() {
                    for i in 0..layer.weights.ncols() {
                        weights[o * layer.weights.ncols() + i] = layer.weights[(o, i)];
                    }
                }
                bias.copy_from_slice(layer.bias.as_slice());
            });
        }
        mlp
    }
}

/// Test support: checks `analytic`, a gradient of `f` at `net`, against central differences
/// over every weight and bias, each within `tolerance` (relative, the scale floored at 1e-2).
#[cfg(test)]
pub(super) fn assert_matches_finite_differences(
    net: &Network,
    analytic: &Gradients,
    f: impl Fn(&Network) -> f64,
    tolerance: f64,
) {
    let h = 1e-3f32;
    for l in 0..net.layers.len() {
        let parameters = [
            ("weight", net.layers[l].weights.len(), analytic.weights[l].as_slice()),
            ("bias", net.layers[l].bias.len(), analytic.bias[l].as_slice()),
        ];
        for (kind, count, expected) in parameters {
            for i in 0..count {
                let nudged = |by: f32| {
                    let mut moved = net.clone();
                    let layer = &mut moved.layers[l];
                    let slice = if kind == "weight" {
                        layer.weights.as_mut_slice()
                    } else {
                        layer.bias.as_mut_slice()
                    };
                    slice[i] += by;
                    f(&moved)
                };
                let numeric = (nudged(h) - nudged(-h)) / (2.0 * h as f64);
                let analytic = expected[i] as f64;
                let scale = numeric.abs().max(analytic.abs()).max(1e-2);
                assert!(
                    (analytic - numeric).abs() / scale < tolerance,
                    "layer {l} {kind} {i}: {analytic} against {numeric}"
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::rng_for;

    /// A loss with a known gradient: half the sum of squares of the outputs, weighted.
    fn loss(net: &Network, x: &DMatrix<f32>, weights: &DMatrix<f32>) -> f64 {
        let y = net.forward(x);
        y.iter().zip(weights.iter()).map(|(&y, &w)| 0.5 * w as f64 * (y as f64).powi(2)).sum()
    }

    fn batch(rows: usize, columns: usize, rng: &mut Rng) -> DMatrix<f32> {
        DMatrix::from_fn(rows, columns, |_, _| uniform(rng, -2.0, 2.0) as f32)
    }

    #[test]
    fn backward_matches_finite_differences_for_every_parameter_and_input() {
        let mut rng = rng_for(3);
        let mut net = Network::glorot_uniform(&[5, 7, 6, 3], &mut rng);
        // Non-zero biases, so that every term of the gradient is exercised.
        for layer in &mut net.layers {
            layer.bias = DVector::from_fn(layer.bias.len(), |_, _| uniform(&mut rng, -0.3, 0.3) as f32);
        }
        let x = batch(5, 4, &mut rng);
        let w = batch(3, 4, &mut rng);
        let (y, tape) = net.forward_tape(&x);
        let d_output = y.component_mul(&w);
        let (grads, d_input) = net.backward(&tape, &d_output);
        assert_matches_finite_differences(&net, &grads, |net| loss(net, &x, &w), 2e-2);
        let h = 1e-3f32;
        for i in 0..x.len() {
            let (mut plus, mut minus) = (x.clone(), x.clone());
            plus[i] += h;
            minus[i] -= h;
            let numeric = (loss(&net, &plus, &w) - loss(&net, &minus, &w)) / (2.0 * h as f64);
            let scale = numeric.abs().max(d_input[i].abs() as f64).max(1e-2);
            assert!(
                (d_input[i] as f64 - numeric).abs() / scale < 2e-2,
                "input {i}: {} against {numeric}",
                d_input[i]
            );
        }
    }

    #[test]
    fn glorot_weights_lie_within_their_limit_and_biases_start_at_zero() {
        let net = Network::glorot_uniform(&[4, 16, 16, 16, 2], &mut rng_for(1));
        for layer in &net.layers {
            let limit = (6.0 / (layer.weights.ncols() + layer.weights.nrows()) as f32).sqrt();
            assert!(layer.weights.iter().all(|w| w.abs() <= limit));
            assert!(layer.weights.iter().any(|w| w.abs() > limit / 2.0));
            assert!(layer.bias.iter().all(|&b| b == 0.0));
        }
        assert_eq!((net.inputs(), net.outputs()), (4, 2));
        assert_eq!(net, Network::glorot_uniform(&[4, 16, 16, 16, 2], &mut rng_for(1)), "seeded");
    }

    #[test]
    fn a_soft_update_blends_and_tau_one_copies() {
        let mut rng = rng_for(9);
        let online = Network::glorot_uniform(&[3, 4, 2], &mut rng);
        let mut target = Network::glorot_uniform(&[3, 4, 2], &mut rng);
        let before = target.clone();
        target.blend_towards(&online, 0.01);
        let (t, o, b) =
            (target.layers[0].weights[5], online.layers[0].weights[5], before.layers[0].weights[5]);
        assert!((t - (0.99 * b + 0.01 * o)).abs() < 1e-7);
        target.blend_towards(&online, 1.0);
        assert_eq!(target, online);
    }
}
