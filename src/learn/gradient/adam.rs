//! Adam as Keras 2.2.4 computes it (the optimiser of the paper's code): at step `t` (from 1),
//! `lr_t = lr * sqrt(1 - beta2^t) / (1 - beta1^t)`, `m = beta1 m + (1 - beta1) g`,
//! `v = beta2 v + (1 - beta2) g^2`, `p -= lr_t m / (sqrt(v) + epsilon)`, with Keras' defaults
//! (beta1 0.9, beta2 0.999, epsilon 1e-7). `clipnorm` scales the whole gradient (every
//! trainable layer together, as Keras' `clipnorm` does) to at most that Euclidean norm before
//! the step. Frozen layers (Keras' `trainable = False`, the first `frozen` of the network) are
//! left out entirely: not moved, not in the norm, no moments.
//!
//! Not here: the losses whose gradients it applies.

use super::nets::{Gradients, Network};

/// Adam's settings; the default is Keras'.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AdamOptions {
    pub learning_rate: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
    /// Clip the gradient's global norm to this (DDPG in the paper's code: 1); `None`: no clip.
    pub clipnorm: Option<f32>,
}

impl Default for AdamOptions {
    fn default() -> Self {
        Self { learning_rate: 1e-3, beta1: 0.9, beta2: 0.999, epsilon: 1e-7, clipnorm: None }
    }
}

/// Adam's state for one network: the step count and both moments.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub options: AdamOptions,
    /// Steps taken so far.
    pub steps: u64,
    /// `beta1^steps` and `beta2^steps`, kept as running products (the same bits on every
    /// machine, where a libm `pow` may differ).
    pub beta_powers: (f32, f32),
    pub m: Gradients,
    pub v: Gradients,
    /// The first this many layers are frozen.
    pub frozen: usize,
}

impl Adam {
    pub fn new(network: &Network, options: AdamOptions) -> Self {
        Self {
            options,
            steps: 0,
            beta_powers: (1.0, 1.0),
            m: network.zero_gradients(),
            v: network.zero_gradients(),
            frozen: 0,
        }
    }

    /// One step on `network` with `gradients`; returns the norm of the trainable layers'
    /// gradient before clipping.
    pub fn step(&mut self, network: &mut Network, gradients: &Gradients) -> f32 {
        let o = self.options;
        let norm = gradients.norm_from(self.frozen);
        // Keras' clip_norm: g * clip / max(norm, clip).
        let scale = o.clipnorm.map_or(1.0, |clip| clip / norm.max(clip));
        self.steps += 1;
        self.beta_powers = (self.beta_powers.0 * o.beta1, self.beta_powers.1 * o.beta2);
        let (beta1_t, beta2_t) = self.beta_powers;
        let step = Step { o, scale, lr_t: o.learning_rate * (1.0 - beta2_t).sqrt() / (1.0 - beta1_t) };
        for (l, layer) in network.layers.iter_mut().enumerate().skip(self.frozen) {
            step.apply(
                layer.weights.as_mut_slice(),
                self.m.weights[l].as_mut_slice(),
                self.v.weights[l].as_mut_slice(),
                gradients.weights[l].as_slice(),
            );
            step.apply(
                layer.bias.as_mut_slice(),
                self.m.bias[l].as_mut_slice(),
                self.v.bias[l].as_mut_slice(),
                gradients.bias[l].as_slice(),
            );
        }
        norm
    }
}

/// One Adam step's constants.
struct Step {
    o: AdamOptions,
    /// The clipping factor of the gradient.
    scale: f32,
    lr_t: f32,
}

impl Step {
    /// Updates the moments with the (scaled) gradient `g` and moves the parameters `p`: on
    /// AVX where the CPU has it, twice the lanes of the baseline's SSE2, the same bits (each
    /// operation is IEEE's, rounded once; nothing is fused).
    fn apply(&self, p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            #[target_feature(enable = "avx")]
            fn wide(step: &Step, p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
                step.apply_lanes(p, m, v, g)
            }
            // SAFETY: AVX was detected on this CPU.
            return unsafe { wide(self, p, m, v, g) };
        }
        self.apply_lanes(p, m, v, g)
    }

    #[inline(always)]
    fn apply_lanes(&self, p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        let (b1, b2, eps, scale, lr_t) = (self.o.beta1, self.o.beta2, self.o.epsilon, self.scale, self.lr_t);
        let n = p.len();
        // Slices of one known length: the loop compiles without bounds checks, vectorised.
        let (m, v, g) = (&mut m[..n], &mut v[..n], &g[..n]);
        for i in 0..n {
            let g = g[i] * scale;
            m[i] = b1 * m[i] + (1.0 - b1) * g;
            v[i] = b2 * v[i] + (1.0 - b2) * g * g;
            p[i] -= lr_t * m[i] / (v[i].sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};

    use super::*;
    use crate::learn::gradient::Dense;

    /// A network of one 1x2 layer, parameters [w0, w1 | b].
    fn tiny(w: [f32; 2], b: f32) -> Network {
        Network {
            layers: vec![Dense {
                weights: DMatrix::from_row_slice(1, 2, &w),
                bias: DVector::from_element(1, b),
            }],
        }
    }

    fn grads(w: [f32; 2], b: f32) -> Gradients {
        Gradients {
            weights: vec![DMatrix::from_row_slice(1, 2, &w)],
            bias: vec![DVector::from_element(1, b)],
        }
    }

    #[test]
    fn two_steps_match_the_hand_computed_keras_update() {
        let mut net = tiny([1.0, -2.0], 0.5);
        let mut adam = Adam::new(&net, AdamOptions::default());
        // Step 1, gradient (0.5, -1, 2): m = 0.1 g, v = 0.001 g^2, lr_t = 1e-3 sqrt(0.001) / 0.1,
        // so each parameter moves by lr_t * 0.1 g / (sqrt(0.001) |g| + 1e-7) ~ 1e-3 sign(g).
        adam.step(&mut net, &grads([0.5, -1.0], 2.0));
        let by_hand = |g: f64| {
            let lr_t = 1e-3 * (1.0 - 0.999f64).sqrt() / (1.0 - 0.9);
            lr_t * (0.1 * g) / ((0.001 * g * g).sqrt() + 1e-7)
        };
        let w = &net.layers[0].weights;
        assert!((w[(0, 0)] as f64 - (1.0 - by_hand(0.5))).abs() < 1e-6, "{}", w[(0, 0)]);
        assert!((w[(0, 1)] as f64 - (-2.0 - by_hand(-1.0))).abs() < 1e-6, "{}", w[(0, 1)]);
        assert!((net.layers[0].bias[0] as f64 - (0.5 - by_hand(2.0))).abs() < 1e-6);
        // Step 2 with gradient 1 on w0 only: m = 0.9 * 0.05 + 0.1, v = 0.999 * 0.00025 + 0.001.
        let before = net.layers[0].weights[(0, 0)] as f64;
        adam.step(&mut net, &grads([1.0, 0.0], 0.0));
        let (m, v) = (0.9 * 0.05 + 0.1, 0.999 * 0.00025 + 0.001);
        let lr_t = 1e-3 * (1.0 - 0.999f64.powi(2)).sqrt() / (1.0 - 0.9f64.powi(2));
        let expected = before - lr_t * m / (f64::sqrt(v) + 1e-7);
        assert!((net.layers[0].weights[(0, 0)] as f64 - expected).abs() < 1e-6);
        assert_eq!(adam.steps, 2);
    }

    #[test]
    fn clipnorm_scales_the_whole_gradient_to_the_limit_and_leaves_small_ones() {
        // Gradient (3, 4 | 0): norm 5, clipped to 1 -> (0.6, 0.8 | 0).
        let options = AdamOptions { clipnorm: Some(1.0), ..AdamOptions::default() };
        let mut clipped = tiny([0.0, 0.0], 0.0);
        let mut adam = Adam::new(&clipped, options);
        assert_eq!(adam.step(&mut clipped, &grads([3.0, 4.0], 0.0)), 5.0);
        let m = &adam.m.weights[0];
        assert!((m[(0, 0)] - 0.06).abs() < 1e-7 && (m[(0, 1)] - 0.08).abs() < 1e-7, "{m}");
        let mut small = tiny([0.0, 0.0], 0.0);
        let mut adam = Adam::new(&small, options);
        adam.step(&mut small, &grads([0.3, 0.4], 0.0));
        assert!((adam.m.weights[0][(0, 0)] - 0.03).abs() < 1e-7, "a norm of 0.5 is not clipped");
    }

    #[test]
    fn frozen_layers_stay_bit_identical_and_out_of_the_clipped_norm() {
        // Two layers: the first frozen. Gradient (3, 4 | 0) on the first, (0.6, 0.8 | 0) on the
        // second: the norm is the second's alone, 1, so clipping at 1 leaves it unscaled.
        let mut net = tiny([1.0, 2.0], 3.0);
        net.layers.push(net.layers[0].clone());
        let before = net.layers[0].clone();
        let options = AdamOptions { clipnorm: Some(1.0), ..AdamOptions::default() };
        let mut adam = Adam::new(&net, options);
        adam.frozen = 1;
        let mut g = grads([3.0, 4.0], 0.0);
        g.weights.push(DMatrix::from_row_slice(1, 2, &[0.6, 0.8]));
        g.bias.push(DVector::from_element(1, 0.0));
        for _ in 0..3 {
            assert!((adam.step(&mut net, &g) - 1.0).abs() < 1e-6);
        }
        assert_eq!(net.layers[0], before, "the frozen layer is untouched");
        assert_eq!(adam.m.weights[0], DMatrix::zeros(1, 2), "and has no moments");
        assert!((adam.m.weights[1][(0, 0)] - 0.6 * (1.0 - 0.9f32.powi(3))).abs() < 1e-6);
        assert_ne!(net.layers[1], before, "the trainable layer moves");
    }
}
