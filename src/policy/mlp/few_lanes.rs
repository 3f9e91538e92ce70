//! The batched forward pass for a block of at most [`FEW_LANES`] episodes, on AVX2: unit-major.
//!
//! The lane-major kernels put one episode per vector lane, so a block of two episodes (50
//! episodes are three blocks of 16 and one of 2, every step) pays for a whole register per
//! weight. Here each episode's activations are a row, and eight output units share a register:
//! the work is proportional to the episodes present. Every unit still sums its inputs in
//! ascending order (`acc + w * x`, then `+ bias`), rounding each operation once, so the bits
//! are those of the scalar pass.
//!
//! Not here: blocks of more episodes, which the lane-major kernels serve at full width.

use std::arch::x86_64::*;

use super::{Lanes, Mlp, UNIT_BLOCK, activate, tanh_f32};
use crate::policy::Activation;

/// The most episodes a unit-major pass serves; beyond this the lane-major passes cost less.
pub(in crate::policy) const FEW_LANES: usize = 4;

/// The network over lanes `0..used` of `x` (`x[i][lane]`, `used` at most [`FEW_LANES`]),
/// into `out[o][lane]` for those lanes; `rows` is scratch, resized once and reused.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(in crate::policy) unsafe fn forward_few(
    mlp: &Mlp,
    x: &[Lanes],
    used: usize,
    rows: &mut Vec<f32>,
    out: &mut [Lanes],
) {
    match used {
        1 => forward::<1>(mlp, x, rows, out),
        2 => forward::<2>(mlp, x, rows, out),
        3 => forward::<3>(mlp, x, rows, out),
        4 => forward::<4>(mlp, x, rows, out),
        _ => panic!("a unit-major pass serves 1 to {FEW_LANES} lanes, not {used}"),
    }
}

#[inline]
#[target_feature(enable = "avx2")]
fn forward<const N: usize>(mlp: &Mlp, x: &[Lanes], rows: &mut Vec<f32>, out: &mut [Lanes]) {
    // One row of `width` per lane, for a layer's input and its output.
    let width = mlp.max_width.next_multiple_of(UNIT_BLOCK);
    rows.resize(2 * N * width, 0.0);
    let (mut input, mut output) = rows.split_at_mut(N * width);
    for (i, column) in x.iter().enumerate() {
        for lane in 0..N {
            input[lane * width + i] = column[lane];
        }
    }
    let last = mlp.layers.len() - 1;
    for (l, layer) in mlp.layers.iter().enumerate() {
        let (inputs, outputs) = (layer.inputs, layer.outputs);
        let weights = &mlp.packed[layer.packed..layer.packed + inputs * outputs];
        let bias = &mlp.params[layer.bias..layer.bias + outputs];
        let activation = (l != last).then_some(mlp.shape.activation);
        let blocks = outputs / UNIT_BLOCK;
        for block in 0..blocks {
            // The packed block: input by input, its eight units' weights side by side.
            let block_weights = &weights[block * inputs * UNIT_BLOCK..(block + 1) * inputs * UNIT_BLOCK];
            let mut acc = [_mm256_setzero_ps(); N];
            for (i, w) in block_weights.chunks_exact(UNIT_BLOCK).enumerate() {
                // SAFETY: `w` holds eight floats.
                let w = unsafe { _mm256_loadu_ps(w.as_ptr()) };
                for (lane, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm256_add_ps(*acc, _mm256_mul_ps(w, _mm256_set1_ps(input[lane * width + i])));
                }
            }
            let first = block * UNIT_BLOCK;
            // SAFETY: `bias` has a whole block from `first`.
            let b = unsafe { _mm256_loadu_ps(bias[first..first + UNIT_BLOCK].as_ptr()) };
            for (lane, acc) in acc.into_iter().enumerate() {
                let y = _mm256_add_ps(acc, b);
                let y = match activation {
                    // `max_ps` returns its second operand for NaN and -0.0: +0.0, as the scalar pass.
                    Some(Activation::Relu) => _mm256_max_ps(y, _mm256_setzero_ps()),
                    _ => y,
                };
                let row = &mut output[lane * width + first..lane * width + first + UNIT_BLOCK];
                // SAFETY: `row` holds eight floats.
                unsafe { _mm256_storeu_ps(row.as_mut_ptr(), y) };
                if activation == Some(Activation::Tanh) {
                    for v in row.iter_mut() {
                        *v = tanh_f32(*v);
                    }
                }
            }
        }
        // Units past the last whole block keep their rows in `packed`.
        for o in blocks * UNIT_BLOCK..outputs {
            let row = &weights[o * inputs..(o + 1) * inputs];
            for lane in 0..N {
                let x = &input[lane * width..lane * width + inputs];
                let mut acc = 0.0f32;
                for (w, x) in row.iter().zip(x) {
                    acc += w * x;
                }
                let y = acc + bias[o];
                output[lane * width + o] = match activation {
                    Some(activation) => activate(activation, y),
                    None => y,
                };
            }
        }
        std::mem::swap(&mut input, &mut output);
    }
    for (o, column) in out.iter_mut().enumerate().take(mlp.shape.outputs) {
        for lane in 0..N {
            column[lane] = input[lane * width + o];
        }
    }
}
