//! The learners' three matrix products, written out so that their order of operations is fixed
//! and stated, and so the same on every x86-64 CPU:
//!
//! - the dense layer `z = W x + b`: each `z[o, c] = (((0 + w[o, 0] x[0, c]) + w[o, 1] x[1, c])
//!   + ...) + b[o]`, the inputs in ascending order, and for a hidden layer the ReLU of that
//!   (`z` where `z > 0`, else `+0`);
//! - the weight gradient `dW = delta a^T`: each `dW[o, i] = ((0 + delta[o, 0] a[i, 0]) + delta[o,
//!   1] a[i, 1]) + ...`, the samples in ascending order;
//! - the input gradient `d a = W^T delta`: each `da[i, c] = ((0 + w[0, i] delta[0, c]) + w[1, i]
//!   delta[1, c]) + ...`, the outputs in ascending order.
//!
//! Every product is rounded, then added: never fused (Rust does not contract `a * b + c`, and
//! nothing here calls `mul_add`). The loops are vectorised along a dimension that is never
//! summed over, so the width of the vector unit changes how many results are computed at once,
//! never how any of them is computed. Each [`Level`] (plain arrays, SSE2, AVX2 in a function
//! built with FMA available) runs the same loops on its own eight-lane type: a test runs each
//! this CPU has and compares the bits. A matrix library would instead pick its kernel (FMA or not, blocked or not) on the CPU
//! at run time, which is why the learners do not call one.
//!
//! The packed kernels compute the same three products for eight networks of one shape at once,
//! each value eight lanes wide (lane `l` network `l`'s): vectorised along the networks, each
//! lane in the order above. So a network's results are the same bits whether it is computed
//! alone or in a pack, whatever the other lanes hold.
//!
//! Matrices are nalgebra's column-major storage: `W` (`outputs x inputs`) at `w[i * outputs +
//! o]`, a batch (`features x batch`) one sample after another.
//!
//! Not here: the networks that call these (`nets`), the ReLU's backward pass and the bias
//! gradient (elementwise and column sums, fixed by construction).

use std::sync::OnceLock;

/// The environment variable that picks the learners' [`Level`].
pub(crate) const KERNELS_VARIABLE: &str = "MFEA_RL_LEARNER_KERNELS";

/// A build of the kernels for a level of the vector instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Plain Rust arrays: whatever the compiler makes of them.
    Portable,
    /// The x86-64 baseline, SSE2: four lanes.
    #[cfg(target_arch = "x86_64")]
    Sse2,
    /// AVX2, eight lanes, on a CPU that also has FMA (which is not used).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Level {
    /// Every level this CPU runs, the portable one first.
    pub fn available() -> Vec<Level> {
        #[allow(unused_mut)]
        let mut levels = vec![Level::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            levels.push(Level::Sse2);
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                levels.push(Level::Avx2);
            }
        }
        levels
    }

    /// The level the learners use: the one `MFEA_RL_LEARNER_KERNELS` names, else the widest
    /// this CPU runs (decided once). Every level gives the same bits, so the variable only
    /// shows that they do (or measures them); [`Level::from_env`] refuses a wrong value.
    pub fn best() -> Level {
        static BEST: OnceLock<Level> = OnceLock::new();
        *BEST.get_or_init(|| {
            let widest = *Self::available().last().expect("the portable level is always available");
            Self::from_env().ok().flatten().unwrap_or(widest)
        })
    }

    /// The level `MFEA_RL_LEARNER_KERNELS` asks for, if set: one of [`Level::available`]'s
    /// names, or an error naming the variable, its value and the choices.
    pub fn from_env() -> crate::Result<Option<Level>> {
        let Some(value) = std::env::var_os(KERNELS_VARIABLE) else { return Ok(None) };
        let value = value.to_string_lossy();
        let available = Self::available();
        available.iter().copied().find(|l| l.name() == value).map(Some).ok_or_else(|| {
            let names: Vec<&str> = available.iter().map(|l| l.name()).collect();
            crate::Error::InvalidSetting {
                name: KERNELS_VARIABLE,
                value: value.into_owned(),
                rule: if names.contains(&"avx2") {
                    "one of portable, sse2, avx2"
                } else {
                    "one of the levels this CPU runs (portable, sse2; avx2 needs AVX2 and FMA)"
                },
            }
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            #[cfg(target_arch = "x86_64")]
            Level::Sse2 => "sse2",
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => "avx2",
        }
    }
}

#[cfg(test)]
thread_local! {
    /// Tests train on each level in turn; each test thread has its own.
    static FORCED: std::cell::Cell<Option<Level>> = const { std::cell::Cell::new(None) };
}

/// The level the networks use: the best, or in tests the one forced on this thread.
pub(super) fn current() -> Level {
    #[cfg(test)]
    if let Some(level) = FORCED.with(|f| f.get()) {
        return level;
    }
    Level::best()
}

/// Runs `f` with the networks of this thread on `level`.
#[cfg(test)]
pub(crate) fn with_level<T>(level: Level, f: impl FnOnce() -> T) -> T {
    FORCED.with(|forced| forced.set(Some(level)));
    let result = f();
    FORCED.with(|forced| forced.set(None));
    result
}

/// The shapes of one product, checked against its slices once, before any arithmetic.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shape {
    pub inputs: usize,
    pub outputs: usize,
    pub batch: usize,
}

/// Generates a function that runs a kernel body on a [`Level`]'s lane type.
macro_rules! dispatch {
    ($(#[$doc:meta])* $name:ident, $body:ident, ($($arg:ident: $ty:ty),*)) => {
        $(#[$doc])*
        pub(super) fn $name(level: Level, $($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) {
                // SAFETY: this function runs only where AVX2 was detected.
                unsafe { $body::<lanes::Avx2>($($arg),*) }
            }
            match level {
                // SAFETY: the portable lanes need nothing of the CPU.
                Level::Portable => unsafe { $body::<lanes::Portable>($($arg),*) },
                // SAFETY: SSE2 is part of the x86-64 baseline.
                #[cfg(target_arch = "x86_64")]
                Level::Sse2 => unsafe { $body::<lanes::Sse2>($($arg),*) },
                // SAFETY: a level is only ever chosen from `Level::available`, after its
                // features were detected on this CPU.
                #[cfg(target_arch = "x86_64")]
                Level::Avx2 => unsafe { avx2($($arg),*) },
            }
        }
    };
}

dispatch!(
    /// `z = W x + b` for a batch `x` (`inputs x batch`) into `z` (`outputs x batch`); with
    /// `relu` (a hidden layer), each entry's [`relu`] of that.
    dense, dense_body, (shape: Shape, w: &[f32], b: &[f32], x: &[f32], relu: bool, z: &mut [f32])
);
dispatch!(
    /// `dW = delta a^T` (`outputs x inputs`) from `delta` (`outputs x batch`) and the layer's
    /// input `a` (`inputs x batch`).
    weight_gradient, weight_gradient_body, (shape: Shape, delta: &[f32], a: &[f32], dw: &mut [f32])
);
dispatch!(
    /// `da = W^T delta` (`inputs x batch`); `wt` is scratch for `W` row-major.
    input_gradient, input_gradient_body,
    (shape: Shape, w: &[f32], delta: &[f32], wt: &mut Vec<f32>, da: &mut [f32])
);

#[inline(always)]
unsafe fn dense_body<V: Lanes8>(shape: Shape, w: &[f32], b: &[f32], x: &[f32], relu: bool, z: &mut [f32]) {
    let Shape { inputs, outputs, batch } = shape;
    let (w, b, x, z) =
        (&w[..inputs * outputs], &b[..outputs], &x[..inputs * batch], &mut z[..outputs * batch]);
    // Sample c's outputs: the rows of W's transpose (one per input) times x[i, c].
    // SAFETY: the caller's (the CPU has V's instructions).
    let t = Terms { rows: w, stride: outputs, step: 1, terms: inputs, bias: Some(b), relu };
    unsafe { sweep::<V>(z, outputs, |c| &x[c * inputs..], t) };
}

#[inline(always)]
unsafe fn weight_gradient_body<V: Lanes8>(shape: Shape, delta: &[f32], a: &[f32], dw: &mut [f32]) {
    let Shape { inputs, outputs, batch } = shape;
    let (delta, a, dw) = (&delta[..outputs * batch], &a[..inputs * batch], &mut dw[..inputs * outputs]);
    // Input i's column of dW: the rows of delta's transpose (one per sample) times a[i, c].
    // SAFETY: the caller's (the CPU has V's instructions).
    let t = Terms { rows: delta, stride: outputs, step: inputs, terms: batch, bias: None, relu: false };
    unsafe { sweep::<V>(dw, outputs, |i| &a[i..], t) };
}

#[inline(always)]
unsafe fn input_gradient_body<V: Lanes8>(
    shape: Shape,
    w: &[f32],
    delta: &[f32],
    wt: &mut Vec<f32>,
    da: &mut [f32],
) {
    let Shape { inputs, outputs, batch } = shape;
    let (w, delta, da) = (&w[..inputs * outputs], &delta[..outputs * batch], &mut da[..inputs * batch]);
    // W row-major (`wt[o * inputs + i]`), so that the sums below run along the inputs.
    // SAFETY: the caller's (the CPU has V's instructions).
    unsafe { transpose_blocks::<V>(w, inputs, outputs, wt) };
    // Sample c's input gradient: W's rows (one per output) times delta[o, c].
    // SAFETY: the caller's (the CPU has V's instructions).
    let t = Terms { rows: wt, stride: inputs, step: 1, terms: outputs, bias: None, relu: false };
    unsafe { sweep::<V>(da, inputs, |c| &delta[c * outputs..], t) };
}

dispatch!(
    /// [`dense`] for a pack of eight networks of one shape: every value is eight lanes (`[f32;
    /// 8]`, lane `l` network `l`'s), laid out as [`dense`]'s scalars are (`w[(i * outputs + o) *
    /// 8 + l]`, `x[(c * inputs + i) * 8 + l]`). Each lane is computed in [`dense`]'s order.
    dense_packed, dense_packed_body, (shape: Shape, w: &[f32], b: &[f32], x: &[f32], relu: bool, z: &mut [f32])
);
dispatch!(
    /// [`weight_gradient`] for a pack of eight networks (see [`dense_packed`]).
    weight_gradient_packed, weight_gradient_packed_body,
    (shape: Shape, delta: &[f32], a: &[f32], dw: &mut [f32])
);
dispatch!(
    /// [`input_gradient`] for a pack of eight networks (see [`dense_packed`]); `wt` is scratch
    /// for `W` row-major.
    input_gradient_packed, input_gradient_packed_body,
    (shape: Shape, w: &[f32], delta: &[f32], wt: &mut Vec<f32>, da: &mut [f32])
);

/// Eight f32 lanes per value: the packed kernels' unit.
pub(super) const PACK: usize = 8;

/// Where one operand of [`chains`] is: chain `q`'s term `k` at offset `first + k * term + q *
/// chain` (in f32, eight lanes from there).
#[derive(Clone, Copy)]
struct Strides {
    term: usize,
    chain: usize,
}

/// `P` sums of `terms` lane-wise products, sum `q` = `(((0 + x(0, q) y(0, q)) + x(1, q) y(1,
/// q)) + ...)`, the operands at `x + k * xs.term + q * xs.chain` and likewise for `y`.
///
/// # Safety
/// The CPU must have `V`'s instructions and every offset must leave eight values in bounds.
#[inline(always)]
unsafe fn chains<V: Lanes8, const P: usize>(
    terms: usize,
    x: *const f32,
    xs: Strides,
    y: *const f32,
    ys: Strides,
) -> [V; P] {
    // SAFETY: the caller's.
    unsafe {
        // One pointer per chain and operand, each stepped on its own: no chain of address
        // arithmetic between the loads.
        let mut xp: [*const f32; P] = std::array::from_fn(|q| x.add(q * xs.chain));
        let mut yp: [*const f32; P] = std::array::from_fn(|q| y.add(q * ys.chain));
        let mut acc = [V::zero(); P];
        for _ in 0..terms {
            for q in 0..P {
                acc[q] = acc[q].add(V::load(xp[q]).mul(V::load(yp[q])));
                xp[q] = xp[q].wrapping_add(xs.term);
                yp[q] = yp[q].wrapping_add(ys.term);
            }
        }
        acc
    }
}

/// For each block of `0..n` (eight results, then four, then one at a time: independent
/// chains that keep the adders busy and share one operand's loads where its chain stride is
/// 0), `store(first, sums)` with the block's [`chains`] of `terms` terms, the operands of
/// result `r` starting at `x + r * xs.chain` and `y + r * ys.chain`.
///
/// # Safety
/// As [`chains`], for every offset of every block.
#[inline(always)]
unsafe fn in_blocks<V: Lanes8>(
    n: usize,
    terms: usize,
    x: *const f32,
    xs: Strides,
    y: *const f32,
    ys: Strides,
    mut store: impl FnMut(usize, &[V]),
) {
    let mut first = 0;
    // SAFETY: the caller's.
    unsafe {
        let at = |first: usize| (x.add(first * xs.chain), y.add(first * ys.chain));
        while first + 8 <= n {
            let (x, y) = at(first);
            store(first, &chains::<V, 8>(terms, x, xs, y, ys));
            first += 8;
        }
        if first + 4 <= n {
            let (x, y) = at(first);
            store(first, &chains::<V, 4>(terms, x, xs, y, ys));
            first += 4;
        }
        while first < n {
            let (x, y) = at(first);
            store(first, &chains::<V, 1>(terms, x, xs, y, ys));
            first += 1;
        }
    }
}

#[inline(always)]
unsafe fn dense_packed_body<V: Lanes8>(
    shape: Shape,
    w: &[f32],
    b: &[f32],
    x: &[f32],
    relu: bool,
    z: &mut [f32],
) {
    let Shape { inputs, outputs, batch } = shape;
    let (w, b, x, z) = (
        &w[..inputs * outputs * PACK],
        &b[..outputs * PACK],
        &x[..inputs * batch * PACK],
        &mut z[..outputs * batch * PACK],
    );
    // SAFETY: the caller's (the CPU has V's instructions); the offsets stay below the lengths
    // the slices were cut to.
    unsafe {
        let mut store = |c: usize, o: usize, sums: &[V]| {
            for (q, sum) in sums.iter().enumerate() {
                let biased = sum.add(V::load(b.as_ptr().add((o + q) * PACK)));
                let value = if relu { biased.relu() } else { biased };
                value.store(z.as_mut_ptr().add((c * outputs + o + q) * PACK));
            }
        };
        if outputs >= 4 {
            // Blocks of adjacent outputs (constant strides between the chains), which share
            // the sample's loads.
            for c in 0..batch {
                in_blocks::<V>(
                    outputs,
                    inputs,
                    x.as_ptr().add(c * inputs * PACK),
                    Strides { term: PACK, chain: 0 },
                    w.as_ptr(),
                    Strides { term: outputs * PACK, chain: PACK },
                    |o, sums| store(c, o, sums),
                );
            }
        } else {
            // A narrow layer: blocks of samples, which share W's loads.
            for o in 0..outputs {
                in_blocks::<V>(
                    batch,
                    inputs,
                    w.as_ptr().add(o * PACK),
                    Strides { term: outputs * PACK, chain: 0 },
                    x.as_ptr(),
                    Strides { term: PACK, chain: inputs * PACK },
                    |c, sums| {
                        for (q, sum) in sums.iter().enumerate() {
                            store(c + q, o, std::slice::from_ref(sum));
                        }
                    },
                );
            }
        }
    }
}

#[inline(always)]
unsafe fn weight_gradient_packed_body<V: Lanes8>(shape: Shape, delta: &[f32], a: &[f32], dw: &mut [f32]) {
    let Shape { inputs, outputs, batch } = shape;
    let (delta, a, dw) =
        (&delta[..outputs * batch * PACK], &a[..inputs * batch * PACK], &mut dw[..inputs * outputs * PACK]);
    // SAFETY: as in `dense_packed_body`.
    unsafe {
        for o in 0..outputs {
            // Blocks of inputs, which share delta's loads.
            in_blocks::<V>(
                inputs,
                batch,
                delta.as_ptr().add(o * PACK),
                Strides { term: outputs * PACK, chain: 0 },
                a.as_ptr(),
                Strides { term: inputs * PACK, chain: PACK },
                |i, sums| {
                    for (q, sum) in sums.iter().enumerate() {
                        sum.store(dw.as_mut_ptr().add(((i + q) * outputs + o) * PACK));
                    }
                },
            );
        }
    }
}

#[inline(always)]
unsafe fn input_gradient_packed_body<V: Lanes8>(
    shape: Shape,
    w: &[f32],
    delta: &[f32],
    wt: &mut Vec<f32>,
    da: &mut [f32],
) {
    let Shape { inputs, outputs, batch } = shape;
    let (w, delta, da) =
        (&w[..inputs * outputs * PACK], &delta[..outputs * batch * PACK], &mut da[..inputs * batch * PACK]);
    // W row-major (`wt[(o * inputs + i) * PACK + l]`), so that adjacent inputs are adjacent.
    transpose_packed(w, inputs, outputs, wt);
    // SAFETY: as in `dense_packed_body`.
    unsafe {
        for c in 0..batch {
            // Blocks of adjacent inputs, which share the sample's loads of delta.
            in_blocks::<V>(
                inputs,
                outputs,
                delta.as_ptr().add(c * outputs * PACK),
                Strides { term: PACK, chain: 0 },
                wt.as_ptr(),
                Strides { term: inputs * PACK, chain: PACK },
                |i, sums| {
                    for (q, sum) in sums.iter().enumerate() {
                        sum.store(da.as_mut_ptr().add((c * inputs + i + q) * PACK));
                    }
                },
            );
        }
    }
}

/// A pack's `W` (`outputs x inputs`, column-major, eight lanes per entry) into `wt` row-major,
/// an entry (one vector) at a time.
#[inline]
fn transpose_packed(w: &[f32], inputs: usize, outputs: usize, wt: &mut Vec<f32>) {
    wt.resize(inputs * outputs * PACK, 0.0);
    for (i, column) in w.chunks_exact(outputs * PACK).enumerate() {
        for (o, values) in column.chunks_exact(PACK).enumerate() {
            let entry: &[f32; PACK] = values.try_into().expect("chunks of PACK");
            wt[(o * inputs + i) * PACK..][..PACK].copy_from_slice(entry);
        }
    }
}

/// What [`combine`] sums: term `k` of output `j` is `rows[k * stride + j]` times the output's
/// scalar `k * step`, over `terms` terms; `bias[j]`, if any, is added to the finished sum, and
/// with `relu` the result is its positive part ([`relu`]).
#[derive(Clone, Copy)]
struct Terms<'a> {
    rows: &'a [f32],
    stride: usize,
    step: usize,
    terms: usize,
    bias: Option<&'a [f32]>,
    relu: bool,
}

/// A hidden unit's output: `z` where `z > 0`, else `+0` (a NaN `z` too). The networks' one
/// definition of the ReLU, lane by lane the same on every level.
#[inline(always)]
pub(super) fn relu(z: f32) -> f32 {
    if z > 0.0 { z } else { 0.0 }
}

/// `W` (`outputs x inputs`, column-major) into `wt` row-major: eight by eight through the
/// vector unit where the matrix has whole blocks of eight (a scalar copy was a third of DDPG's
/// input gradient), value by value along its edges.
///
/// # Safety
/// The CPU must have `V`'s instructions.
#[inline(always)]
unsafe fn transpose_blocks<V: Lanes8>(w: &[f32], inputs: usize, outputs: usize, wt: &mut Vec<f32>) {
    let w = &w[..inputs * outputs];
    wt.resize(inputs * outputs, 0.0);
    let (whole_inputs, whole_outputs) = (inputs / 8 * 8, outputs / 8 * 8);
    for i in (0..whole_inputs).step_by(8) {
        for o in (0..whole_outputs).step_by(8) {
            // SAFETY: the caller's; every block lies inside both matrices.
            unsafe {
                // Block row r: input i + r's outputs o..o + 8.
                let rows: [V; 8] = std::array::from_fn(|r| V::load(w.as_ptr().add((i + r) * outputs + o)));
                for (q, column) in V::transpose8(rows).iter().enumerate() {
                    column.store(wt.as_mut_ptr().add((o + q) * inputs + i));
                }
            }
        }
    }
    for i in 0..inputs {
        let outputs_left = if i < whole_inputs { whole_outputs..outputs } else { 0..outputs };
        for o in outputs_left {
            wt[o * inputs + i] = w[i * outputs + o];
        }
    }
}

/// [`combine`] over each `width`-long piece `n` of `out`, with the scalars `scalars(n)`: in
/// groups that share the rows' loads, of eight pieces narrower than eight (one partial vector
/// each: eight independent chains for the adders), of four up to 16 wide, of two when wider
/// (the accumulators fill the registers).
#[inline(always)]
unsafe fn sweep<'s, V: Lanes8>(
    out: &mut [f32],
    width: usize,
    scalars: impl Fn(usize) -> &'s [f32],
    t: Terms,
) {
    if width == 0 {
        return;
    }
    let mut pieces = out.chunks_exact_mut(width).enumerate();
    // `P` pieces at once, from piece `n`.
    macro_rules! groups_of {
        ($p:literal) => {
            while pieces.len() >= $p {
                let group: [(usize, &mut [f32]); $p] = std::array::from_fn(|_| pieces.next().expect("left"));
                let n = group[0].0;
                // SAFETY: the caller's.
                unsafe {
                    combine::<V, $p>(group.map(|(_, o)| o), std::array::from_fn(|p| scalars(n + p)), t)
                };
            }
        };
    }
    if width < 8 {
        groups_of!(8);
    }
    if width <= 16 {
        groups_of!(4);
    }
    groups_of!(2);
    groups_of!(1);
}

/// The one loop of every product: for each of the `P` outputs `outs[p]`, `outs[p][j] = ((((0 +
/// rows[0][j] s[0]) + rows[1][j] s[1]) + ...) + bias[j])` over `t.terms` terms, with
/// `rows[k][j] = t.rows[k * t.stride + j]` and `s[k] = scalars[p][k * t.step]`. The `P` outputs
/// share the rows' loads and give the adder independent chains; the accumulators are blocks of
/// eight lanes along `j`, the last one partial (its lanes past the end read nothing and are
/// not stored).
///
/// # Safety
/// The CPU must have `V`'s instructions.
#[inline(always)]
unsafe fn combine<V: Lanes8, const P: usize>(mut outs: [&mut [f32]; P], scalars: [&[f32]; P], t: Terms) {
    let width = outs[0].len();
    let Terms { rows, stride, step, terms, bias, .. } = t;
    for p in 0..P {
        assert_eq!(outs[p].len(), width, "outputs of one width");
        assert!(terms == 0 || scalars[p].len() > (terms - 1) * step, "scalars cover every term");
    }
    assert!(terms == 0 || rows.len() >= (terms - 1) * stride + width, "rows cover every term");
    assert!(bias.is_none_or(|b| b.len() >= width), "a bias for every output");
    let mut j = 0;
    // SAFETY: the caller's; the bounds were checked above.
    unsafe {
        while j + 32 <= width {
            block::<V, P, 4>(&mut outs, j, 8, &scalars, t);
            j += 32;
        }
        if j + 16 <= width {
            block::<V, P, 2>(&mut outs, j, 8, &scalars, t);
            j += 16;
        }
        if j + 8 <= width {
            block::<V, P, 1>(&mut outs, j, 8, &scalars, t);
            j += 8;
        }
        if j < width {
            block::<V, P, 1>(&mut outs, j, width - j, &scalars, t);
        }
    }
}

/// `R` vectors of eight lanes from `j` on, for each of the `P` outputs; with `R = 1`, only the
/// first `lanes` of them.
///
/// # Safety
/// The CPU must have `V`'s instructions, and the caller has checked every index in bounds.
#[inline(always)]
unsafe fn block<V: Lanes8, const P: usize, const R: usize>(
    outs: &mut [&mut [f32]; P],
    j: usize,
    lanes: usize,
    scalars: &[&[f32]; P],
    t: Terms,
) {
    let load = |from: *const f32| {
        // SAFETY: the caller's; a partial vector reads only its first `lanes` values.
        unsafe { if lanes == 8 { V::load(from) } else { V::load_first(from, lanes) } }
    };
    // SAFETY: the caller's.
    unsafe {
        let mut acc = [[V::zero(); R]; P];
        for k in 0..t.terms {
            let row = t.rows.as_ptr().add(k * t.stride + j);
            let r: [V; R] = std::array::from_fn(|q| load(row.add(8 * q)));
            for p in 0..P {
                let s = V::splat(*scalars[p].get_unchecked(k * t.step));
                for q in 0..R {
                    acc[p][q] = acc[p][q].add(r[q].mul(s));
                }
            }
        }
        if let Some(bias) = t.bias {
            let b: [V; R] = std::array::from_fn(|q| load(bias.as_ptr().add(j + 8 * q)));
            for lanes in &mut acc {
                for q in 0..R {
                    lanes[q] = lanes[q].add(b[q]);
                }
            }
        }
        if t.relu {
            for lanes in &mut acc {
                for lane in lanes {
                    *lane = lane.relu();
                }
            }
        }
        for (out, sums) in outs.iter_mut().zip(&acc) {
            for (q, sum) in sums.iter().enumerate() {
                let to = out.as_mut_ptr().add(j + 8 * q);
                if lanes == 8 { sum.store(to) } else { sum.store_first(to, lanes) }
            }
        }
    }
}

/// `dst.copy_from_slice(src)` with the lengths 1 to 8 as constants, so that a short copy is a
/// few moves and not a call to `memcpy` (a partial vector's lanes; a replay memory's fields,
/// three such calls per sampled transition were 6 % of a DQN run).
#[inline(always)]
pub(super) fn copy_short(dst: &mut [f32], src: &[f32]) {
    #[inline(always)]
    fn fixed<const N: usize>(dst: &mut [f32], src: &[f32]) {
        let (to, from): (&mut [f32; N], &[f32; N]) =
            (dst.try_into().expect("length N"), src.try_into().expect("length N"));
        *to = *from;
    }
    match src.len() {
        1 => fixed::<1>(dst, src),
        2 => fixed::<2>(dst, src),
        3 => fixed::<3>(dst, src),
        4 => fixed::<4>(dst, src),
        5 => fixed::<5>(dst, src),
        6 => fixed::<6>(dst, src),
        7 => fixed::<7>(dst, src),
        8 => fixed::<8>(dst, src),
        _ => dst.copy_from_slice(src),
    }
}

use lanes::Lanes8;

/// Eight f32 lanes on each level's vector unit; every operation rounds once, lane by lane.
mod lanes {
    #![allow(unsafe_op_in_unsafe_fn)]

    /// Lane-wise IEEE operations on eight f32. `unsafe` to call: the CPU must have the
    /// implementation's instructions, and pointers must cover eight values.
    pub(super) trait Lanes8: Copy {
        unsafe fn zero() -> Self;
        unsafe fn splat(value: f32) -> Self;
        unsafe fn load(from: *const f32) -> Self;
        unsafe fn store(self, to: *mut f32);
        unsafe fn add(self, other: Self) -> Self;
        unsafe fn mul(self, other: Self) -> Self;
        /// [`super::relu`] of each lane.
        unsafe fn relu(self) -> Self;
        /// The eight vectors' transpose: lane `r` of vector `q` is lane `q` of `rows[r]`.
        unsafe fn transpose8(rows: [Self; 8]) -> [Self; 8];

        /// The first `n` (below eight) values from `from`, the other lanes zero; reads only
        /// those `n`.
        #[inline(always)]
        unsafe fn load_first(from: *const f32, n: usize) -> Self {
            let mut values = [0.0f32; 8];
            super::copy_short(&mut values[..n], std::slice::from_raw_parts(from, n));
            Self::load(values.as_ptr())
        }

        /// Stores the first `n` (below eight) lanes at `to`; writes only those `n`. (Through the
        /// stack, not a masked store: AVX's is slow on AMD's cores.)
        #[inline(always)]
        unsafe fn store_first(self, to: *mut f32, n: usize) {
            let mut values = [0.0f32; 8];
            self.store(values.as_mut_ptr());
            super::copy_short(std::slice::from_raw_parts_mut(to, n), &values[..n]);
        }
    }

    #[derive(Clone, Copy)]
    pub(super) struct Portable([f32; 8]);

    impl Lanes8 for Portable {
        #[inline(always)]
        unsafe fn zero() -> Self {
            Portable([0.0; 8])
        }
        #[inline(always)]
        unsafe fn splat(value: f32) -> Self {
            Portable([value; 8])
        }
        #[inline(always)]
        unsafe fn load(from: *const f32) -> Self {
            Portable(std::ptr::read_unaligned(from as *const [f32; 8]))
        }
        #[inline(always)]
        unsafe fn store(self, to: *mut f32) {
            std::ptr::write_unaligned(to as *mut [f32; 8], self.0)
        }
        #[inline(always)]
        unsafe fn add(self, other: Self) -> Self {
            Portable(std::array::from_fn(|l| self.0[l] + other.0[l]))
        }
        #[inline(always)]
        unsafe fn mul(self, other: Self) -> Self {
            Portable(std::array::from_fn(|l| self.0[l] * other.0[l]))
        }
        #[inline(always)]
        unsafe fn relu(self) -> Self {
            Portable(self.0.map(super::relu))
        }
        #[inline(always)]
        unsafe fn transpose8(rows: [Self; 8]) -> [Self; 8] {
            std::array::from_fn(|q| Portable(std::array::from_fn(|r| rows[r].0[q])))
        }
    }

    #[cfg(target_arch = "x86_64")]
    pub(super) use x86::{Avx2, Sse2};

    #[cfg(target_arch = "x86_64")]
    mod x86 {
        #![allow(unsafe_op_in_unsafe_fn)]

        use std::arch::x86_64::*;

        use super::Lanes8;

        #[derive(Clone, Copy)]
        pub struct Sse2([__m128; 2]);

        impl Lanes8 for Sse2 {
            #[inline(always)]
            unsafe fn zero() -> Self {
                Sse2([_mm_setzero_ps(); 2])
            }
            #[inline(always)]
            unsafe fn splat(value: f32) -> Self {
                Sse2([_mm_set1_ps(value); 2])
            }
            #[inline(always)]
            unsafe fn load(from: *const f32) -> Self {
                Sse2([_mm_loadu_ps(from), _mm_loadu_ps(from.add(4))])
            }
            #[inline(always)]
            unsafe fn store(self, to: *mut f32) {
                _mm_storeu_ps(to, self.0[0]);
                _mm_storeu_ps(to.add(4), self.0[1]);
            }
            #[inline(always)]
            unsafe fn add(self, o: Self) -> Self {
                Sse2([_mm_add_ps(self.0[0], o.0[0]), _mm_add_ps(self.0[1], o.0[1])])
            }
            #[inline(always)]
            unsafe fn mul(self, o: Self) -> Self {
                Sse2([_mm_mul_ps(self.0[0], o.0[0]), _mm_mul_ps(self.0[1], o.0[1])])
            }
            #[inline(always)]
            unsafe fn relu(self) -> Self {
                // Each lane where it is above zero (an ordered compare: false for NaN), else +0.
                let positive = |v: __m128| _mm_and_ps(v, _mm_cmpgt_ps(v, _mm_setzero_ps()));
                Sse2([positive(self.0[0]), positive(self.0[1])])
            }
            #[inline(always)]
            unsafe fn transpose8(rows: [Self; 8]) -> [Self; 8] {
                // Four 4x4 transposes: of the rows `4 * rr..` and the half `h` of their lanes.
                let quarter = |rr: usize, h: usize| {
                    let [a, b, c, d] = [0, 1, 2, 3].map(|k| rows[4 * rr + k].0[h]);
                    let (ab_lo, ab_hi) = (_mm_unpacklo_ps(a, b), _mm_unpackhi_ps(a, b));
                    let (cd_lo, cd_hi) = (_mm_unpacklo_ps(c, d), _mm_unpackhi_ps(c, d));
                    [
                        _mm_movelh_ps(ab_lo, cd_lo),
                        _mm_movehl_ps(cd_lo, ab_lo),
                        _mm_movelh_ps(ab_hi, cd_hi),
                        _mm_movehl_ps(cd_hi, ab_hi),
                    ]
                };
                let blocks = [[quarter(0, 0), quarter(1, 0)], [quarter(0, 1), quarter(1, 1)]];
                // Vector q = 4 h + k: lanes 0-3 from rows 0-3, lanes 4-7 from rows 4-7.
                std::array::from_fn(|q| {
                    let (h, k) = (q / 4, q % 4);
                    Sse2([blocks[h][0][k], blocks[h][1][k]])
                })
            }
        }

        #[derive(Clone, Copy)]
        pub struct Avx2(__m256);

        impl Lanes8 for Avx2 {
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn zero() -> Self {
                Avx2(_mm256_setzero_ps())
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn splat(value: f32) -> Self {
                Avx2(_mm256_set1_ps(value))
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn load(from: *const f32) -> Self {
                Avx2(_mm256_loadu_ps(from))
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn store(self, to: *mut f32) {
                _mm256_storeu_ps(to, self.0)
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn add(self, o: Self) -> Self {
                Avx2(_mm256_add_ps(self.0, o.0))
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn mul(self, o: Self) -> Self {
                Avx2(_mm256_mul_ps(self.0, o.0))
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn relu(self) -> Self {
                // As `Sse2::relu`: an ordered, quiet compare.
                Avx2(_mm256_and_ps(self.0, _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, _mm256_setzero_ps())))
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn transpose8(rows: [Self; 8]) -> [Self; 8] {
                let r = rows.map(|v| v.0);
                // Pairs of rows interleaved, then quadruples (each 128-bit half on its own),
                // then the halves exchanged.
                let pairs =
                    |a: usize| [_mm256_unpacklo_ps(r[a], r[a + 1]), _mm256_unpackhi_ps(r[a], r[a + 1])];
                let (p01, p23, p45, p67) = (pairs(0), pairs(2), pairs(4), pairs(6));
                let quads = |x: [__m256; 2], y: [__m256; 2]| {
                    [
                        _mm256_shuffle_ps::<0x44>(x[0], y[0]),
                        _mm256_shuffle_ps::<0xEE>(x[0], y[0]),
                        _mm256_shuffle_ps::<0x44>(x[1], y[1]),
                        _mm256_shuffle_ps::<0xEE>(x[1], y[1]),
                    ]
                };
                let (low, high) = (quads(p01, p23), quads(p45, p67));
                std::array::from_fn(|q| {
                    Avx2(if q < 4 {
                        _mm256_permute2f128_ps::<0x20>(low[q], high[q])
                    } else {
                        _mm256_permute2f128_ps::<0x31>(low[q - 4], high[q - 4])
                    })
                })
            }
            #[inline]
            #[target_feature(enable = "avx2")]
            unsafe fn load_first(from: *const f32, n: usize) -> Self {
                // Masked-off lanes read nothing (and cannot fault); they are zero.
                Avx2(_mm256_maskload_ps(from, first_lanes(n)))
            }
        }

        /// The mask of the first `n` of eight lanes.
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn first_lanes(n: usize) -> __m256i {
            _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{rng_for, uniform};

    /// Each result by the definition in the module's documentation, one scalar at a time.
    fn by_definition(shape: Shape, w: &[f32], b: &[f32], x: &[f32], delta: &[f32]) -> [Vec<f32>; 3] {
        let Shape { inputs, outputs, batch } = shape;
        let mut z = vec![0.0f32; outputs * batch];
        let mut dw = vec![0.0f32; outputs * inputs];
        let mut da = vec![0.0f32; inputs * batch];
        for c in 0..batch {
            for o in 0..outputs {
                let mut s = 0.0f32;
                for i in 0..inputs {
                    s += w[i * outputs + o] * x[c * inputs + i];
                }
                z[c * outputs + o] = s + b[o];
            }
            for i in 0..inputs {
                let mut s = 0.0f32;
                for o in 0..outputs {
                    s += w[i * outputs + o] * delta[c * outputs + o];
                }
                da[c * inputs + i] = s;
            }
        }
        for i in 0..inputs {
            for o in 0..outputs {
                let mut s = 0.0f32;
                for c in 0..batch {
                    s += delta[c * outputs + o] * x[c * inputs + i];
                }
                dw[i * outputs + o] = s;
            }
        }
        [z, dw, da]
    }

    fn bits(values: &[f32]) -> Vec<u32> {
        values.iter().map(|v| v.to_bits()).collect()
    }

    /// Lane `l` of `packed` (eight lanes per value).
    fn lane(packed: &[f32], l: usize) -> Vec<f32> {
        packed.chunks_exact(PACK).map(|lanes| lanes[l]).collect()
    }

    #[test]
    fn every_lane_of_the_packed_kernels_computes_the_stated_order_on_every_level() {
        let mut rng = rng_for(23);
        let mut random =
            |n: usize| -> Vec<f32> { (0..n).map(|_| uniform(&mut rng, -3.0, 3.0) as f32).collect() };
        for (inputs, outputs) in [(4, 16), (16, 16), (16, 2), (6, 3), (32, 1), (7, 5)] {
            for batch in [1, 32, 13] {
                let shape = Shape { inputs, outputs, batch };
                let (w, b, x) =
                    (random(inputs * outputs * PACK), random(outputs * PACK), random(inputs * batch * PACK));
                let mut delta = random(outputs * batch * PACK);
                delta.iter_mut().step_by(5).for_each(|d| *d = 0.0);
                for level in Level::available() {
                    let mut z = vec![f32::NAN; outputs * batch * PACK];
                    let mut dw = vec![f32::NAN; outputs * inputs * PACK];
                    let mut da = vec![f32::NAN; inputs * batch * PACK];
                    dense_packed(level, shape, &w, &b, &x, false, &mut z);
                    let mut hidden = vec![f32::NAN; outputs * batch * PACK];
                    dense_packed(level, shape, &w, &b, &x, true, &mut hidden);
                    weight_gradient_packed(level, shape, &delta, &x, &mut dw);
                    input_gradient_packed(level, shape, &w, &delta, &mut Vec::new(), &mut da);
                    for l in 0..PACK {
                        let expected =
                            by_definition(shape, &lane(&w, l), &lane(&b, l), &lane(&x, l), &lane(&delta, l));
                        let relu_of_z: Vec<f32> = expected[0].iter().map(|&z| relu(z)).collect();
                        for (what, got, want) in [
                            ("z", &z, &expected[0]),
                            ("relu(z)", &hidden, &relu_of_z),
                            ("dW", &dw, &expected[1]),
                            ("da", &da, &expected[2]),
                        ] {
                            assert_eq!(
                                bits(&lane(got, l)),
                                bits(want),
                                "{what}, lane {l} on {} for {inputs} -> {outputs}, batch {batch}",
                                level.name()
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn every_level_of_this_cpu_computes_the_stated_order_bit_for_bit() {
        let mut rng = rng_for(17);
        let mut random =
            |n: usize| -> Vec<f32> { (0..n).map(|_| uniform(&mut rng, -3.0, 3.0) as f32).collect() };
        // The paper's layers (4-16, 16-16, 16-2, DDPG's critic 4-32, 32-32, 32-1), odd shapes,
        // batches of one (acting), the paper's 32 and an odd one.
        let shapes = [(4, 16), (16, 16), (16, 2), (4, 32), (32, 32), (32, 1), (7, 5), (3, 9), (17, 10)];
        let levels = Level::available();
        eprintln!("levels: {:?}", levels.iter().map(|l| l.name()).collect::<Vec<_>>());
        for (inputs, outputs) in shapes {
            for batch in [1, 32, 13] {
                let shape = Shape { inputs, outputs, batch };
                let (w, b, x) = (random(inputs * outputs), random(outputs), random(inputs * batch));
                let mut delta = random(outputs * batch);
                // Some exact zeros, as the ReLU's backward pass leaves.
                delta.iter_mut().step_by(3).for_each(|d| *d = 0.0);
                let expected = by_definition(shape, &w, &b, &x, &delta);
                for &level in &levels {
                    let mut z = vec![f32::NAN; outputs * batch];
                    let mut dw = vec![f32::NAN; outputs * inputs];
                    let mut da = vec![f32::NAN; inputs * batch];
                    dense(level, shape, &w, &b, &x, false, &mut z);
                    let mut hidden = vec![f32::NAN; outputs * batch];
                    dense(level, shape, &w, &b, &x, true, &mut hidden);
                    weight_gradient(level, shape, &delta, &x, &mut dw);
                    input_gradient(level, shape, &w, &delta, &mut Vec::new(), &mut da);
                    let relu_of_z: Vec<f32> = expected[0].iter().map(|&z| relu(z)).collect();
                    for (what, got, want) in [
                        ("z", &z, &expected[0]),
                        ("relu(z)", &hidden, &relu_of_z),
                        ("dW", &dw, &expected[1]),
                        ("da", &da, &expected[2]),
                    ] {
                        assert_eq!(
                            bits(got),
                            bits(want),
                            "{what} on {} for {inputs} -> {outputs}, batch {batch}",
                            level.name()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn short_copies_copy_every_length() {
        for len in 0..12 {
            let src: Vec<f32> = (0..len).map(|v| v as f32 + 0.5).collect();
            let mut dst = vec![0.0; len];
            copy_short(&mut dst, &src);
            assert_eq!(dst, src, "length {len}");
        }
    }
}
