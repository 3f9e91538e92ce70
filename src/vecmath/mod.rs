//! Four-lane twins of the libm calls the physics makes (`sin`, `cos`, `pow(x, 2)`), giving the
//! platform libm's results bit for bit, and [`Real`], the number type the environments' lane
//! steps are written over (one `f64` through libm, or four through these).
//!
//! `sin` and `cos` follow glibc's own method (the IBM Accurate Mathematical Library as glibc
//! 2.28 and later ship it) operation by operation, with glibc's table, in the variant glibc picks
//! on CPUs with AVX2 and FMA: the fused multiply-adds are where that build's compiler fused them,
//! read off its machine code. Their few slow cases (|x| beyond 105414350, NaN, infinities) go to
//! libm itself. `pow(x, 2)` is the square when a proven bound says libm's `pow` cannot answer
//! anything else (see `pymath::py_square`), libm otherwise.
//!
//! They are used only through a [`VectorLibm`], which exists only once the CPU has AVX2 and FMA
//! and a self-check against this process's libm has passed (another libm, another glibc, or a
//! CPU on which glibc picks its non-FMA variant all fail it, and the physics keeps calling libm
//! one value at a time). `mfea-rl verify-math` compares them with libm over as many random
//! inputs as asked.
//!
//! `pymath` holds the scalar side: Python's and numpy's float semantics (`x**2`, `%`,
//! `np.clip`) where they differ from the obvious Rust expression.
//!
//! Not here: the environments' equations (in `env`), which call these through [`Real`].

#[cfg(target_arch = "x86_64")]
mod avx2;
pub(crate) mod pymath;
#[cfg(target_arch = "x86_64")]
mod sincos_table;

use std::ops::{Add, Div, Mul, Neg, Sub};

use pymath::{py_mod, py_mod_lanes, py_square};

/// The number type of a lane step: `f64` (one lane, libm) or four lanes at once.
/// Operations are IEEE binary64 lane by lane, never fused, so the same expression gives the same
/// bits on every implementation.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    fn splat(value: f64) -> Self;
    /// libm's `cos`.
    fn cos(self) -> Self;
    /// libm's `(cos(x), sin(x))`.
    fn cos_sin(self) -> (Self, Self);
    /// libm's `pow(x, 2.0)`, as Python's `x**2`.
    fn py_square(self) -> Self;
    /// Python's `x % b` (a floored modulo).
    fn py_mod(self, b: f64) -> Self;
    /// `f` of every lane (for what is cheaper one lane at a time: comparisons).
    fn each(self, f: impl Fn(f64) -> f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(value: f64) -> f64 {
        value
    }
    #[inline(always)]
    fn cos(self) -> f64 {
        f64::cos(self)
    }
    #[inline(always)]
    fn cos_sin(self) -> (f64, f64) {
        (f64::cos(self), f64::sin(self))
    }
    #[inline(always)]
    fn py_square(self) -> f64 {
        py_square(self)
    }
    #[inline(always)]
    fn py_mod(self, b: f64) -> f64 {
        py_mod(self, b)
    }
    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> f64 {
        f(self)
    }
}

/// Proof that the four-lane functions agree with this process's libm: made only by
/// [`VectorLibm::detect`], after detecting AVX2 and FMA and a self-check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VectorLibm(());

impl VectorLibm {
    /// The four-lane functions, if this CPU and libm allow them (decided once per process).
    pub fn detect() -> Option<VectorLibm> {
        static DETECTED: std::sync::OnceLock<Option<VectorLibm>> = std::sync::OnceLock::new();
        *DETECTED.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            if avx2::cpu_has_features() && self_check() {
                return Some(VectorLibm(()));
            }
            None
        })
    }

    /// `(cos x, sin x)` of `N` values (a multiple of four).
    #[inline(always)]
    pub fn cos_sin<const N: usize>(self, x: [f64; N]) -> ([f64; N], [f64; N]) {
        let (mut cos, mut sin) = ([0.0; N], [0.0; N]);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `VectorLibm` exists only once AVX2 and FMA were detected.
        unsafe {
            avx2::cos_sin_slices(&x, &mut cos, &mut sin)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no VectorLibm is made on this architecture");
        (cos, sin)
    }

    /// `cos x` of `N` values (a multiple of four): cheaper than [`VectorLibm::cos_sin`] when
    /// the sine is not needed.
    #[inline(always)]
    pub fn cos<const N: usize>(self, x: [f64; N]) -> [f64; N] {
        let mut out = [0.0; N];
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `cos_sin`.
        unsafe {
            avx2::cos_slice(&x, &mut out)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no VectorLibm is made on this architecture");
        out
    }

    /// `pow(x, 2)` of `N` values (a multiple of four).
    #[inline(always)]
    pub(crate) fn py_square<const N: usize>(self, x: [f64; N]) -> [f64; N] {
        let mut out = [0.0; N];
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `cos_sin`.
        unsafe {
            avx2::py_square_slice(&x, &mut out)
        };
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("no VectorLibm is made on this architecture");
        out
    }
}

/// `N` `f64` lanes (a multiple of four): arithmetic lane by lane (never fused), transcendental
/// functions through the four-lane twins when [`VectorLibm::detect`] allows them, libm lane by
/// lane otherwise. Wider than four so that independent groups of four overlap in the CPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Wide<const N: usize>(pub [f64; N]);

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Wide<N> {
            type Output = Wide<N>;
            #[inline(always)]
            fn $method(self, other: Wide<N>) -> Wide<N> {
                Wide(std::array::from_fn(|i| self.0[i] $op other.0[i]))
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const N: usize> Neg for Wide<N> {
    type Output = Wide<N>;
    #[inline(always)]
    fn neg(self) -> Wide<N> {
        Wide(self.0.map(|v| -v))
    }
}

impl<const N: usize> Real for Wide<N> {
    #[inline(always)]
    fn splat(value: f64) -> Wide<N> {
        Wide([value; N])
    }
    #[inline(always)]
    fn cos(self) -> Wide<N> {
        match VectorLibm::detect() {
            Some(lanes) => Wide(lanes.cos(self.0)),
            None => Wide(self.0.map(f64::cos)),
        }
    }
    #[inline(always)]
    fn cos_sin(self) -> (Wide<N>, Wide<N>) {
        match VectorLibm::detect() {
            Some(lanes) => {
                let (cos, sin) = lanes.cos_sin(self.0);
                (Wide(cos), Wide(sin))
            }
            None => (Wide(self.0.map(f64::cos)), Wide(self.0.map(f64::sin))),
        }
    }
    #[inline(always)]
    fn py_square(self) -> Wide<N> {
        match VectorLibm::detect() {
            Some(lanes) => Wide(lanes.py_square(self.0)),
            None => Wide(self.0.map(py_square)),
        }
    }
    #[inline(always)]
    fn py_mod(self, b: f64) -> Wide<N> {
        Wide(py_mod_lanes(self.0, b))
    }
    #[inline(always)]
    fn each(mut self, f: impl Fn(f64) -> f64) -> Wide<N> {
        for v in &mut self.0 {
            *v = f(*v);
        }
        self
    }
}

/// Where four-lane results and libm's first differ, over a sample of inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    pub function: &'static str,
    pub input: f64,
    pub libm: f64,
    pub lanes: f64,
}

/// Counts of inputs compared, per function, and the first mismatches.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Comparison {
    pub inputs: u64,
    pub mismatches: Vec<Mismatch>,
    pub mismatch_count: u64,
}

/// `value` with `decimals` digits for people to read, never "-0.00": a negative that rounds to
/// zero reads as plain zero.
pub fn fixed(value: f64, decimals: usize) -> String {
    let text = format!("{value:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => text,
    }
}

/// The inputs of a comparison, by groups of four (one vector): in even groups each lane takes
/// one of four kinds, in odd groups all four lanes take the same kind, one of eight. The kinds:
/// physics-sized angles (|x| < 8); values spread over every exponent the fast paths take
/// (2^-30 to 2^27) with random mantissas; values near multiples of pi/2 and near the method's
/// range boundaries; raw random bit patterns (NaN, infinities, subnormals and huge values
/// included); and, so that vectors whose lanes all take one path are common, values inside one
/// path's range: |x| < 0.126, 0.126 to 0.855469, 0.855469 to 2.426265, and pi/2 +- 0.126.
pub fn sample_input(draw: u64, random: u64, second: u64) -> f64 {
    const ONE_PATH: [(f64, f64); 4] = [
        (0.0, 0.126),
        (0.126, 0.855_469),
        (0.855_469, 2.426_265),
        (std::f64::consts::FRAC_PI_2 - 0.126, std::f64::consts::FRAC_PI_2 + 0.126),
    ];
    let unit = (random >> 11) as f64 / (1u64 << 53) as f64;
    let sign = if second & 1 == 0 { 1.0 } else { -1.0 };
    let group = draw / 4;
    let kind = if group.is_multiple_of(2) { draw % 4 } else { (group / 2) % 8 };
    match kind {
        0 => (unit * 2.0 - 1.0) * 8.0,
        1 => {
            let exponent = (second >> 1) % 58;
            sign * f64::from_bits(((1023 - 30 + exponent) << 52) | (random >> 12))
        }
        2 => {
            const EDGES: [f64; 5] = [0.126, 0.855_469, 2.426_265, 105_414_350.0, 1.0];
            let base = if second & 2 == 0 {
                ((second >> 2) % 64) as f64 * std::f64::consts::FRAC_PI_2
            } else {
                EDGES[((second >> 2) % 5) as usize]
            };
            let nudge = f64::from_bits(((1023 - 60 + (random % 62)) << 52) | (random >> 12));
            sign * (base + if second & 4 == 0 { nudge } else { -nudge })
        }
        3 => f64::from_bits(random),
        _ => {
            let (low, high) = ONE_PATH[(kind - 4) as usize];
            sign * (low + unit * (high - low))
        }
    }
}

/// Compares the four-lane `cos`, `sin` and `pow(x, 2)` with libm's on `count` inputs of
/// [`sample_input`] drawn from `seed` (`first` onwards), keeping up to `keep` mismatches.
pub fn compare(proof: VectorLibm, seed: u64, first: u64, count: u64, keep: usize) -> Comparison {
    use rand::Rng as _;
    let mut rng =
        crate::rng::rng_for(crate::rng::derive_seed(seed, crate::rng::Purpose::MathCheck, &[first]));
    let mut out = Comparison::default();
    let note = |out: &mut Comparison, function, input, libm: f64, lanes: f64| {
        if libm.to_bits() != lanes.to_bits() && !(libm.is_nan() && lanes.is_nan()) {
            out.mismatch_count += 1;
            if out.mismatches.len() < keep {
                out.mismatches.push(Mismatch { function, input, libm, lanes });
            }
        }
    };
    let mut done = 0;
    while done < count {
        let n = (count - done).min(4);
        let mut x = [0.0; 4];
        for (i, v) in x.iter_mut().enumerate() {
            *v = sample_input(first + done + i as u64, rng.next_u64(), rng.next_u64());
        }
        let (cos, sin) = proof.cos_sin(x);
        let cos_alone = proof.cos(x);
        let square = proof.py_square(x);
        for i in 0..n as usize {
            note(&mut out, "cos", x[i], x[i].cos(), cos[i]);
            note(&mut out, "cos alone", x[i], x[i].cos(), cos_alone[i]);
            note(&mut out, "sin", x[i], x[i].sin(), sin[i]);
            note(&mut out, "pow(x, 2)", x[i], crate::vecmath::pymath::libm_pow_2(x[i]), square[i]);
        }
        done += n;
    }
    out.inputs = count;
    out
}

/// The check made before four-lane numbers are trusted: a few thousand inputs over every path.
#[cfg(target_arch = "x86_64")]
fn self_check() -> bool {
    // Made here, before the check, only because `detect` found AVX2 and FMA.
    let proof = VectorLibm(());
    compare(proof, 0x5e1f_c4ec, 0, 4096, 0).mismatch_count == 0
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_negative_that_rounds_to_zero_reads_as_zero() {
        assert_eq!(
            (super::fixed(-0.001, 2), super::fixed(-0.0, 1), super::fixed(-0.5, 0)),
            ("0.00".into(), "0.0".into(), "0".into())
        );
        assert_eq!(super::fixed(-1.25, 1), "-1.2");
    }

    use super::*;

    #[test]
    fn four_lanes_give_libm_on_every_path() {
        let Some(lanes) = VectorLibm::detect() else { return };
        // One input per path: sin x = x, direct, from pi/2, reduced, slow (libm), NaN.
        let inputs = [1e-9, 0.1, 0.5, -1.9, 3.0, -7.5, 1e12, f64::NAN, f64::INFINITY, -0.0, 2.426, 0.126];
        for x in inputs.chunks(4) {
            let x: [f64; 4] = x.try_into().unwrap();
            let (cos, sin) = lanes.cos_sin(x);
            let square = lanes.py_square(x);
            for i in 0..4 {
                assert_eq!(cos[i].to_bits(), x[i].cos().to_bits(), "cos {}", x[i]);
                assert_eq!(sin[i].to_bits(), x[i].sin().to_bits(), "sin {}", x[i]);
                assert_eq!(square[i].to_bits(), crate::vecmath::pymath::libm_pow_2(x[i]).to_bits());
            }
        }
        let sample = compare(lanes, 7, 0, 200_000, 3);
        assert_eq!(sample.mismatch_count, 0, "{:?}", sample.mismatches);
    }
}
