//! The decoded network: f32 parameters in one buffer, a scalar forward pass and a batched one
//! over [`LANES`] independent inputs, both in the order documented in the parent module.

#[cfg(target_arch = "x86_64")]
use super::simd::{Avx2, Avx2First8, Avx512, Sse2, Sse2First4};
use super::simd::{LANES, Lanes, Portable, Vec16};
use super::{Activation, NetworkShape};

#[cfg(target_arch = "x86_64")]
mod few_lanes;

#[derive(Debug, Clone, PartialEq)]
struct Layer {
    inputs: usize,
    outputs: usize,
    /// Offset of the `outputs x inputs` row-major weights in `params`.
    weights: usize,
    /// Offset of the `outputs` biases in `params`.
    bias: usize,
    /// Offset of this layer's weights in `packed`.
    packed: usize,
}

/// A feed-forward network with f32 weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    shape: NetworkShape,
    layers: Vec<Layer>,
    params: Vec<f32>,
    /// The weights again, ordered for the batched kernels: for each block of [`UNIT_BLOCK`]
    /// output units, input by input, the block's weights side by side (`[i][k]`); the units
    /// past the last full block keep their rows. Rebuilt by [`Mlp::update_layer`].
    packed: Vec<f32>,
    max_width: usize,
}

/// Scratch space for [`Mlp::forward_lanes`], allocated once and reused across steps.
#[derive(Debug, Clone, Default)]
pub struct LaneBuffers {
    a: Vec<Lanes>,
    b: Vec<Lanes>,
    /// Each lane's activations as a row, for the unit-major pass over few lanes.
    rows: Vec<f32>,
}

/// A vector kernel a batched forward pass can run on; all give identical results. A `Kernel`
/// can only be had from [`Kernel::best`] or [`Kernel::available`], which detect the CPU's
/// features at run time, so holding one proves the CPU can run it: safe code cannot pick an
/// instruction set the machine lacks.
///
/// ```compile_fail
/// // Not from safe code: a kernel is only ever one that run-time detection found.
/// let kernel = mfea_rl::policy::Kernel::Avx512;
/// ```
///
/// ```
/// let kernel = mfea_rl::policy::Kernel::best();
/// assert!(mfea_rl::policy::Kernel::available().contains(&kernel));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kernel(KernelKind);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KernelKind {
    /// Plain arrays; whatever the compiler makes of them.
    Portable,
    #[cfg(target_arch = "x86_64")]
    Sse2,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Kernel {
    /// The fastest kernel this CPU supports (detected once).
    pub fn best() -> Self {
        static BEST: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| *Self::available().last().expect("the portable kernel is always available"))
    }

    /// Every kernel this CPU can run, slowest first.
    pub fn available() -> Vec<Self> {
        let mut kernels = vec![KernelKind::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            kernels.push(KernelKind::Sse2);
            if std::arch::is_x86_feature_detected!("avx2") {
                kernels.push(KernelKind::Avx2);
            }
            // The AVX-512 kernel serves blocks of few episodes with the AVX2 pass.
            if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx2") {
                kernels.push(KernelKind::Avx512);
            }
        }
        kernels.into_iter().map(Kernel).collect()
    }

    /// The kernel's name, as `bench` prints it.
    pub fn name(self) -> &'static str {
        match self.0 {
            KernelKind::Portable => "portable",
            #[cfg(target_arch = "x86_64")]
            KernelKind::Sse2 => "sse2",
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2 => "avx2",
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512 => "avx512",
        }
    }
}

impl Mlp {
    /// A network of the given shape with every parameter zero.
    pub fn zeros(shape: &NetworkShape) -> Self {
        let (mut offset, mut packed) = (0, 0);
        let layers = shape
            .layers()
            .into_iter()
            .map(|(inputs, outputs)| {
                let layer =
                    Layer { inputs, outputs, weights: offset, bias: offset + inputs * outputs, packed };
                offset += inputs * outputs + outputs;
                packed += inputs * outputs;
                layer
            })
            .collect();
        let max_width = shape.layers().iter().map(|&(i, o)| i.max(o)).max().unwrap_or(0);
        Self { shape: shape.clone(), layers, params: vec![0.0; offset], packed: vec![0.0; packed], max_width }
    }

    pub fn shape(&self) -> &NetworkShape {
        &self.shape
    }

    /// Every parameter in order: per layer its weights (`outputs x inputs` row-major), then its
    /// biases. This is how a learned policy's weights are recorded.
    pub fn parameters(&self) -> &[f32] {
        &self.params
    }

    /// The network of `shape` with `parameters` in the order of [`Mlp::parameters`]; `None` if
    /// their number does not fit the shape.
    pub(crate) fn from_parameters(shape: &NetworkShape, parameters: &[f32]) -> Option<Self> {
        let mut mlp = Self::zeros(shape);
        if parameters.len() != mlp.params.len() {
            return None;
        }
        let mut offset = 0;
        for l in 0..mlp.layer_count() {
            mlp.update_layer(l, |weights, bias| {
                let (w, rest) = parameters[offset..].split_at(weights.len());
                weights.copy_from_slice(w);
                bias.copy_from_slice(&rest[..bias.len()]);
                offset += weights.len() + bias.len();
            });
        }
        Some(mlp)
    }

    pub(crate) fn layer_count(&self) -> usize {
        self.layers.len()
    }

    /// Layer `l`'s weights, `outputs x inputs` row-major: row `o` feeds output unit `o`.
    pub fn weights(&self, l: usize) -> &[f32] {
        let layer = &self.layers[l];
        &self.params[layer.weights..layer.bias]
    }

    pub fn bias(&self, l: usize) -> &[f32] {
        let layer = &self.layers[l];
        &self.params[layer.bias..layer.bias + layer.outputs]
    }

    /// The first layer with a weight or bias that is not finite (a diverged learner's).
    pub(crate) fn non_finite_layer(&self) -> Option<usize> {
        (0..self.layer_count()).find(|&l| self.weights(l).iter().chain(self.bias(l)).any(|w| !w.is_finite()))
    }

    /// Changes layer `l`'s weights (`outputs x inputs` row-major) and biases in place.
    pub(crate) fn update_layer(&mut self, l: usize, update: impl FnOnce(&mut [f32], &mut [f32])) {
        let layer = &self.layers[l];
        let (weights, rest) = self.params[layer.weights..].split_at_mut(layer.inputs * layer.outputs);
        update(weights, &mut rest[..layer.outputs]);
        let packed = &mut self.packed[layer.packed..layer.packed + layer.inputs * layer.outputs];
        pack(weights, layer.inputs, layer.outputs, packed);
    }

    /// One input through the network. `scratch` is resized once and reused.
    pub fn forward<'s>(&self, x: &[f32], scratch: &'s mut Vec<f32>) -> &'s [f32] {
        assert_eq!(x.len(), self.shape.inputs, "input width");
        let width = self.max_width;
        scratch.resize(2 * width, 0.0);
        let (a, b) = scratch.split_at_mut(width);
        a[..x.len()].copy_from_slice(x);
        let (mut input, mut output) = (a, b);
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (inputs, outputs) = (layer.inputs, layer.outputs);
            let weights = &self.packed[layer.packed..layer.packed + inputs * outputs];
            let bias = &self.params[layer.bias..layer.bias + outputs];
            let finish = |acc: f32, o: usize| {
                let y = acc + bias[o];
                if l == last { y } else { activate(self.shape.activation, y) }
            };
            // A block of eight units side by side (independent sums, which the compiler puts in
            // vector lanes), each over its inputs in ascending order.
            let blocks = outputs / UNIT_BLOCK;
            for block in 0..blocks {
                let block_weights = &weights[block * inputs * UNIT_BLOCK..(block + 1) * inputs * UNIT_BLOCK];
                let mut acc = [0.0f32; UNIT_BLOCK];
                for (w, &x) in block_weights.chunks_exact(UNIT_BLOCK).zip(input.iter()) {
                    for (acc, &w) in acc.iter_mut().zip(w) {
                        *acc += w * x;
                    }
                }
                for (k, acc) in acc.into_iter().enumerate() {
                    output[block * UNIT_BLOCK + k] = finish(acc, block * UNIT_BLOCK + k);
                }
            }
            // The units past the last block keep their rows.
            for o in blocks * UNIT_BLOCK..outputs {
                let row = &weights[o * inputs..(o + 1) * inputs];
                let mut acc = 0.0f32;
                for (w, x) in row.iter().zip(input.iter()) {
                    acc += w * x;
                }
                output[o] = finish(acc, o);
            }
            std::mem::swap(&mut input, &mut output);
        }
        &input[..self.shape.outputs]
    }

    /// [`LANES`] inputs through the network at once, on the fastest kernel: `x[i][lane]` is
    /// input `i` of lane `lane`; the result is `y[o][lane]`.
    pub fn forward_lanes<'s>(&self, x: &[Lanes], buffers: &'s mut LaneBuffers) -> &'s [Lanes] {
        self.forward_lanes_on(Kernel::best(), x, buffers)
    }

    /// [`Mlp::forward_lanes`] on a chosen kernel (every kernel gives the same bits).
    pub(crate) fn forward_lanes_on<'s>(
        &self,
        kernel: Kernel,
        x: &[Lanes],
        buffers: &'s mut LaneBuffers,
    ) -> &'s [Lanes] {
        self.forward_first_lanes(kernel, x, LANES, buffers)
    }

    /// [`Mlp::forward_lanes_on`] when only lanes `0..used` matter: a narrower pass where that
    /// covers them (on x86_64; the portable kernel always runs all 16): unit-major on AVX2 for
    /// up to 4 lanes, otherwise 4 or 8 lanes a register. The other lanes of the result hold
    /// nothing meaningful.
    pub(crate) fn forward_first_lanes<'s>(
        &self,
        kernel: Kernel,
        x: &[Lanes],
        used: usize,
        buffers: &'s mut LaneBuffers,
    ) -> &'s [Lanes] {
        assert_eq!(x.len(), self.shape.inputs, "input width");
        buffers.a.resize(self.max_width, [0.0; LANES]);
        buffers.b.resize(self.max_width, [0.0; LANES]);
        #[cfg(target_arch = "x86_64")]
        if matches!(kernel.0, KernelKind::Avx2 | KernelKind::Avx512)
            && (1..=few_lanes::FEW_LANES).contains(&used)
        {
            // SAFETY: both kernels exist only where AVX2 was detected (`Kernel::available`).
            unsafe { few_lanes::forward_few(self, x, used, &mut buffers.rows, &mut buffers.a) };
            return &buffers.a[..self.shape.outputs];
        }
        buffers.a[..x.len()].copy_from_slice(x);
        let (a, b) = (&mut buffers.a[..], &mut buffers.b[..]);
        let in_a = match kernel.0 {
            KernelKind::Portable => layers_lanes_portable(self, a, b),
            #[cfg(target_arch = "x86_64")]
            _ if used <= 4 => layers_first_4_sse2(self, a, b),
            #[cfg(target_arch = "x86_64")]
            KernelKind::Sse2 => layers_lanes_sse2(self, a, b),
            // SAFETY: a `Kernel` exists only as made by `Kernel::available`, after detecting the
            // CPU feature it needs (`KernelKind` is private, so no other code can make one).
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2 if used <= 8 => unsafe { layers_first_8_avx2(self, a, b) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2 => unsafe { layers_lanes_avx2(self, a, b) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512 => unsafe { layers_lanes_avx512(self, a, b) },
        };
        let out = if in_a { &buffers.a } else { &buffers.b };
        &out[..self.shape.outputs]
    }
}

#[inline]
fn activate(activation: Activation, y: f32) -> f32 {
    match activation {
        // max(y, 0) with -0.0 and NaN mapped as `if y > 0 { y } else { 0 }`.
        Activation::Relu => {
            if y > 0.0 {
                y
            } else {
                0.0
            }
        }
        Activation::Tanh => tanh_f32(y),
    }
}

/// Output units computed together: independent accumulators hide the add latency. Each unit
/// still sums its inputs in ascending order, so blocking changes no result.
const UNIT_BLOCK: usize = 8;

/// The weight steps of a packed block for [`units`]: the next input is a block row further,
/// the next unit one float.
const PACKED: (usize, usize) = (UNIT_BLOCK, 1);

/// Orders row-major `weights` for [`dense`] (see [`Mlp::packed`]).
fn pack(weights: &[f32], inputs: usize, outputs: usize, packed: &mut [f32]) {
    let blocks = outputs / UNIT_BLOCK;
    for block in 0..blocks {
        for i in 0..inputs {
            for k in 0..UNIT_BLOCK {
                packed[(block * inputs + i) * UNIT_BLOCK + k] =
                    weights[(block * UNIT_BLOCK + k) * inputs + i];
            }
        }
    }
    let done = blocks * UNIT_BLOCK * inputs;
    packed[done..].copy_from_slice(&weights[done..]);
}

/// One dense layer over lanes: `output[o] = act(sum_i w[o][i] * input[i] + b[o])`, with the
/// weights `packed`.
#[inline(always)]
unsafe fn dense<V: Vec16>(
    weights: &[f32],
    bias: &[f32],
    input: &[Lanes],
    output: &mut [Lanes],
    activation: Option<Activation>,
) {
    // SAFETY (for every `V` operation below): the caller runs on a CPU that has V's instructions;
    // weight indices are below `inputs * outputs`, the length checked above.
    unsafe { dense_body::<V>(weights, bias, input, output, activation) }
}

#[inline(always)]
unsafe fn dense_body<V: Vec16>(
    weights: &[f32],
    bias: &[f32],
    input: &[Lanes],
    output: &mut [Lanes],
    activation: Option<Activation>,
) {
    let inputs = input.len();
    let outputs = bias.len();
    assert_eq!(weights.len(), inputs * outputs);
    unsafe {
        let mut o = 0;
        while o + UNIT_BLOCK <= outputs {
            let block = weights.as_ptr().add(o * inputs);
            let (bias, output) = (&bias[o..o + UNIT_BLOCK], &mut output[o..o + UNIT_BLOCK]);
            if V::REGISTERS > 1 {
                // Eight accumulators of several registers each would not fit the register file.
                const HALF: usize = UNIT_BLOCK / 2;
                let (first_output, second_output) = output.split_at_mut(HALF);
                units::<V, HALF>(block, PACKED, input, &bias[..HALF], first_output, activation);
                units::<V, HALF>(block.add(HALF), PACKED, input, &bias[HALF..], second_output, activation);
            } else {
                units::<V, UNIT_BLOCK>(block, PACKED, input, bias, output, activation);
            }
            o += UNIT_BLOCK;
        }
        // The units past the last block, up to four together: one unit's sum is a chain of
        // dependent adds, so several side by side keep the adder busy.
        while o < outputs {
            let (bias, output) = (&bias[o..], &mut output[o..]);
            let (rows, steps) = (weights.as_ptr().add(o * inputs), (1, inputs));
            let together = (outputs - o).min(4);
            match together {
                1 => units::<V, 1>(rows, steps, input, bias, output, activation),
                2 => units::<V, 2>(rows, steps, input, bias, output, activation),
                3 => units::<V, 3>(rows, steps, input, bias, output, activation),
                _ => units::<V, 4>(rows, steps, input, bias, output, activation),
            }
            o += together;
        }
    }
}

/// `U` units, each summing its inputs in ascending order into its own accumulator; unit `k`'s
/// weight of input `i` is at `weights + i * per_input + k * per_unit` (a packed block of
/// [`UNIT_BLOCK`]: 8 and 1; rows: 1 and the input count).
#[inline(always)]
unsafe fn units<V: Vec16, const U: usize>(
    weights: *const f32,
    (per_input, per_unit): (usize, usize),
    input: &[Lanes],
    bias: &[f32],
    output: &mut [Lanes],
    activation: Option<Activation>,
) {
    unsafe {
        let mut acc = [V::splat(0.0); U];
        for (i, x) in input.iter().enumerate() {
            let x = V::load(x);
            let w = weights.add(i * per_input);
            for (k, acc) in acc.iter_mut().enumerate() {
                *acc = acc.add(V::splat(*w.add(k * per_unit)).mul(x));
            }
        }
        for (k, acc) in acc.into_iter().enumerate() {
            finish_unit(acc, bias[k], &mut output[k], activation);
        }
    }
}

/// Adds the bias, applies the activation and stores one unit's lanes.
#[inline(always)]
unsafe fn finish_unit<V: Vec16>(acc: V, bias: f32, out: &mut Lanes, activation: Option<Activation>) {
    unsafe {
        let y = acc.add(V::splat(bias));
        match activation {
            None => y.store(out),
            Some(Activation::Relu) => y.relu().store(out),
            Some(Activation::Tanh) => {
                y.store(out);
                for v in out.iter_mut() {
                    *v = tanh_f32(*v);
                }
            }
        }
    }
}

/// Runs every layer over lanes, ping-ponging between `a` (holding the input) and `b`.
/// Returns whether the result ended in `a`.
#[inline(always)]
unsafe fn layers_lanes<V: Vec16>(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    let (mut input, mut output) = (a, b);
    let mut in_a = true;
    let last = mlp.layers.len() - 1;
    for (l, layer) in mlp.layers.iter().enumerate() {
        let weights = &mlp.packed[layer.packed..layer.packed + layer.inputs * layer.outputs];
        let bias = &mlp.params[layer.bias..layer.bias + layer.outputs];
        let activation = (l != last).then_some(mlp.shape.activation);
        // SAFETY: the caller runs on a CPU that has V's instructions.
        unsafe {
            dense::<V>(weights, bias, &input[..layer.inputs], &mut output[..layer.outputs], activation)
        };
        std::mem::swap(&mut input, &mut output);
        in_a = !in_a;
    }
    in_a
}

fn layers_lanes_portable(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    // SAFETY: the portable implementation uses no special instructions.
    unsafe { layers_lanes::<Portable>(mlp, a, b) }
}

#[cfg(target_arch = "x86_64")]
fn layers_lanes_sse2(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { layers_lanes::<Sse2>(mlp, a, b) }
}

#[cfg(target_arch = "x86_64")]
fn layers_first_4_sse2(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    // SAFETY: SSE2 is part of the x86_64 baseline.
    unsafe { layers_lanes::<Sse2First4>(mlp, a, b) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn layers_first_8_avx2(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    unsafe { layers_lanes::<Avx2First8>(mlp, a, b) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn layers_lanes_avx2(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    unsafe { layers_lanes::<Avx2>(mlp, a, b) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn layers_lanes_avx512(mlp: &Mlp, a: &mut [Lanes], b: &mut [Lanes]) -> bool {
    unsafe { layers_lanes::<Avx512>(mlp, a, b) }
}

/// Independent multiply-then-add chains, counted in vector registers: enough that the vector
/// units, not latency, bound the loop, and few enough to stay in registers (12 of AVX2's and
/// SSE2's 16, 24 of AVX-512's 32; 12 and 16 were still latency-bound on AVX-512 here).
const PEAK_REGISTERS: usize = 12;
const PEAK_REGISTERS_AVX512: usize = 24;

/// The machine's peak for what the networks compute, separate IEEE multiplies and adds (no FMA,
/// which rounds once and would change bits): `iterations` rounds of a multiply and an add on
/// `CHAINS` independent 16-lane values. Returns the flops done (2 per lane per chain per
/// round) and a value that keeps the work from being optimised away.
#[inline(always)]
unsafe fn peak_rounds<V: Vec16, const CHAINS: usize>(iterations: u64) -> (u64, f32) {
    // SAFETY: the caller runs on a CPU with V's instructions.
    unsafe {
        let (m, a) = (V::splat(0.999_999), V::splat(1e-7));
        let mut acc = [V::splat(1.0); CHAINS];
        for _ in 0..iterations {
            for chain in acc.iter_mut() {
                *chain = chain.mul(m).add(a);
            }
        }
        let mut sum = acc[0];
        for chain in &acc[1..] {
            sum = sum.add(*chain);
        }
        let mut out = [0.0; LANES];
        sum.store(&mut out);
        (iterations * (CHAINS * LANES * 2) as u64, out.iter().sum())
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn peak_rounds_avx2(iterations: u64) -> (u64, f32) {
    unsafe { peak_rounds::<Avx2, { PEAK_REGISTERS / 2 }>(iterations) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn peak_rounds_avx512(iterations: u64) -> (u64, f32) {
    unsafe { peak_rounds::<Avx512, PEAK_REGISTERS_AVX512>(iterations) }
}

impl Kernel {
    /// Runs the peak loop of this kernel for `iterations` rounds (see `peak_rounds`).
    pub(crate) fn peak_mul_add(self, iterations: u64) -> (u64, f32) {
        match self.0 {
            // SAFETY: the portable and SSE2 (x86_64 baseline) paths need nothing special.
            KernelKind::Portable => unsafe { peak_rounds::<Portable, { PEAK_REGISTERS / 4 }>(iterations) },
            #[cfg(target_arch = "x86_64")]
            KernelKind::Sse2 => unsafe { peak_rounds::<Sse2, { PEAK_REGISTERS / 4 }>(iterations) },
            // SAFETY: a `Kernel` exists only after its CPU feature was detected.
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx2 => unsafe { peak_rounds_avx2(iterations) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            KernelKind::Avx512 => unsafe { peak_rounds_avx512(iterations) },
        }
    }
}

/// tanh in f32, deterministic on every machine: `(e - 1) / (e + 1)` with `e = exp(2x)` from
/// `detmath` (only +, -, *, /), evaluated in f64 and rounded to f32; `x - x^3/3` below 1e-4,
/// and ±1 beyond |x| = 10. Within one f32 ulp of the true tanh (tested), but not always libm's
/// `tanhf` bit for bit.
pub fn tanh_f32(x: f32) -> f32 {
    let magnitude = (x as f64).abs();
    let t = if magnitude < 1e-4 {
        magnitude - magnitude * magnitude * magnitude / 3.0
    } else if magnitude > 10.0 {
        1.0
    } else {
        let e = crate::detmath::exp(2.0 * magnitude);
        (e - 1.0) / (e + 1.0)
    };
    (t as f32).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EnvKind;

    fn filled(shape: &NetworkShape, seed: u32) -> Mlp {
        let mut mlp = Mlp::zeros(shape);
        let mut state = seed;
        for l in 0..mlp.layer_count() {
            mlp.update_layer(l, |w, b| {
                for v in w.iter_mut().chain(b.iter_mut()) {
                    state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    *v = (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0;
                }
            });
        }
        mlp
    }

    /// The documented order, from the row-major parameters: each unit sums `w * x` over its
    /// inputs in ascending order from 0, adds its bias, then the activation (not on the last layer).
    fn row_by_row(mlp: &Mlp, x: &[f32]) -> Vec<f32> {
        let mut input = x.to_vec();
        for l in 0..mlp.layer_count() {
            let (weights, bias) = (mlp.weights(l), mlp.bias(l));
            input = (0..bias.len())
                .map(|o| {
                    let mut acc = 0.0f32;
                    for (i, x) in input.iter().enumerate() {
                        acc += weights[o * input.len() + i] * x;
                    }
                    let y = acc + bias[o];
                    if l + 1 == mlp.layer_count() { y } else { activate(mlp.shape.activation, y) }
                })
                .collect();
        }
        input
    }

    #[test]
    fn a_hand_computed_network_gives_the_hand_computed_output() {
        // 2 inputs -> 2 relu -> 1 linear.
        let shape = NetworkShape { inputs: 2, hidden: vec![2], outputs: 1, activation: Activation::Relu };
        let mut mlp = Mlp::zeros(&shape);
        mlp.update_layer(0, |w, b| {
            w.copy_from_slice(&[1.0, 2.0, -1.0, 0.5]); // row o feeds unit o
            b.copy_from_slice(&[0.5, -3.0]);
        });
        mlp.update_layer(1, |w, b| {
            w.copy_from_slice(&[2.0, -1.0]);
            b.copy_from_slice(&[0.25]);
        });
        let mut buffers = LaneBuffers::default();
        let x = [[1.0; LANES], [2.0; LANES]];
        assert_eq!(mlp.forward_lanes(&x, &mut buffers)[0], [11.25; LANES]);
        let mut scratch = Vec::new();
        // h = relu([1*1 + 2*2 + 0.5, -1*1 + 0.5*2 - 3]) = [5.5, 0]; y = 2*5.5 - 0 + 0.25
        assert_eq!(mlp.forward(&[1.0, 2.0], &mut scratch), &[11.25]);
    }

    #[test]
    fn every_lane_of_every_kernel_equals_the_scalar_pass_bit_for_bit() {
        // The paper's widths, and widths with units past the last whole block of eight.
        let hidden: [&[usize]; 2] = [&[16, 16, 16], &[20, 8, 5]];
        for (activation, hidden) in
            [Activation::Relu, Activation::Tanh].into_iter().flat_map(|a| hidden.map(|h| (a, h)))
        {
            for &kind in EnvKind::ALL {
                let shape = NetworkShape::for_env(kind, hidden, activation).unwrap();
                let mlp = filled(&shape, kind as u32 + 7);
                let mut x = vec![[0.0f32; LANES]; shape.inputs];
                for (i, row) in x.iter_mut().enumerate() {
                    for (lane, v) in row.iter_mut().enumerate() {
                        *v = ((i * 31 + lane * 17) % 23) as f32 / 7.0 - 1.5;
                    }
                }
                let mut scratch = Vec::new();
                let expected: Vec<Vec<u32>> = (0..LANES)
                    .map(|lane| {
                        let input: Vec<f32> = x.iter().map(|row| row[lane]).collect();
                        let want: Vec<u32> = row_by_row(&mlp, &input).iter().map(|v| v.to_bits()).collect();
                        let got: Vec<u32> =
                            mlp.forward(&input, &mut scratch).iter().map(|v| v.to_bits()).collect();
                        assert_eq!(got, want, "scalar pass, {kind} {activation:?} {hidden:?} lane {lane}");
                        want
                    })
                    .collect();
                for kernel in Kernel::available() {
                    // Every width of pass: all 16 lanes, and the narrow ones for few lanes.
                    for used in [LANES, 8, 5, 4, 3, 2, 1] {
                        let mut buffers = LaneBuffers::default();
                        let y = mlp.forward_first_lanes(kernel, &x, used, &mut buffers);
                        for lane in 0..used {
                            let got: Vec<u32> = y.iter().map(|row| row[lane].to_bits()).collect();
                            assert_eq!(
                                got, expected[lane],
                                "{kernel:?} {kind} {activation:?} {hidden:?} lane {lane} of {used}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn tanh_is_within_one_ulp_and_odd() {
        let mut worst = 0u32;
        for i in -200_000i32..=200_000 {
            let x = i as f32 * 1e-4 * (1.0 + (i.abs() % 7) as f32 * 0.1);
            let got = tanh_f32(x);
            let want = (x as f64).tanh() as f32;
            worst = worst.max((got.to_bits() as i64 - want.to_bits() as i64).unsigned_abs() as u32);
            assert_eq!(tanh_f32(-x).to_bits(), (-got).to_bits());
        }
        assert!(worst <= 1, "worst error {worst} ulp");
        assert_eq!(tanh_f32(50.0), 1.0);
        assert_eq!(tanh_f32(0.0), 0.0);
    }
}
