//! glibc's `sin`/`cos` (its `__sin_fma`/`__cos_fma`, the variant it runs on CPUs with AVX2 and
//! FMA) and the `pow(x, 2)` shortcut, over four lanes of AVX2.
//!
//! The method, per lane (`k` is the high 32 bits of `|x|`'s encoding):
//! - `k < 0x3e400000` (cos) / `0x3e500000` (sin): `cos x = 1`, `sin x = x`;
//! - `k < 0x3feb6000` (|x| < 0.855469): `sin` and `cos` of `x` directly;
//! - `k < 0x400368fd` (|x| < 2.426265): from `pi/2 - |x|`, held as two doubles;
//! - `k < 0x419921fb` (|x| < 105414350): reduced by multiples of `pi/2` (four-part constant)
//!   into `a + da` and a quadrant;
//! - beyond, NaN and infinities: libm itself, lane by lane.
//!
//! `sin(a + da)` is a Taylor polynomial when `|a| < 0.126`, otherwise (like `cos(a + da)`)
//! `sin`/`cos` of the nearest multiple of 1/128 from glibc's table corrected by short
//! polynomials. Every `mul_add` below is a fused multiply-add where glibc's build has one; every
//! other operation rounds on its own. A vector whose four lanes take one path computes that
//! path alone; a mixed one computes every path some lane takes and each lane keeps its own.

use std::arch::x86_64::*;

use super::sincos_table::SINCOS_TABLE;
use crate::vecmath::pymath::{SQUARE_EXACT_ULPS, SQUARE_MAX_EXPONENT, SQUARE_MIN_EXPONENT, libm_pow_2};

pub(super) fn cpu_has_features() -> bool {
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
}

/// The table padded to 128 entries, so that any lane's index (masked to 7 bits) stays inside
/// it, even a lane whose value the kernel will not keep; aligned so an entry is one load.
#[repr(align(32))]
struct Table([f64; 512]);

static TABLE: Table = {
    let mut table = [0.0; 512];
    let mut i = 0;
    while i < SINCOS_TABLE.len() {
        table[i] = f64::from_bits(SINCOS_TABLE[i]);
        i += 1;
    }
    Table(table)
};

// glibc's constants (usncs.h), as binary64 bits.
const BIG: u64 = 0x42c8000000000000; // 1.5 * 2^45: adding it rounds to a multiple of 1/128
const SN3: u64 = 0xbfc5555555555515;
const SN5: u64 = 0x3f811110e829872f;
const CS2: u64 = 0x3fe0000000000000;
const CS4: u64 = 0xbfa5555555555535;
const CS6: u64 = 0x3f56c16bedd9e239;
const S1: u64 = 0xbfc5555555555555;
const S2: u64 = 0x3f81111111110ece;
const S3: u64 = 0xbf2a01a019db08b8;
const S4: u64 = 0x3ec71de27b9a7ed9;
const S5: u64 = 0xbe5addffc2fcdf59;
const HP0: u64 = 0x3ff921fb54442d18; // pi/2, high part
const HP1: u64 = 0x3c91a62633145c07; // pi/2, low part
const HPINV: u64 = 0x3fe45f306dc9c883; // 2/pi
const TOINT: u64 = 0x4338000000000000; // 1.5 * 2^52: adding it rounds to an integer
const MP1: u64 = 0x3ff921fb58000000;
const MP2: u64 = 0xbe4dde973c000000;
const PP3: u64 = 0xbc8cb3b398000000;
const PP4: u64 = 0xbacd747f23e32ed7;
const TAYLOR_LIMIT: u64 = 0x3fc020c49ba5e354; // 0.126

// Bounds on the high word of |x|, as bounds on its whole encoding.
const COS_ONE_BELOW: i64 = 0x3e40_0000 << 32;
const SIN_SELF_BELOW: i64 = 0x3e50_0000 << 32;
const DIRECT_BELOW: i64 = 0x3feb_6000 << 32;
const FROM_HALF_PI_BELOW: i64 = 0x4003_68fd << 32;
const REDUCED_BELOW: i64 = 0x4199_21fb << 32;

/// `movemask` of a vector whose four lanes are all set.
const ALL_LANES: i32 = 0xf;

#[inline]
#[target_feature(enable = "avx2,fma")]
fn c(bits: u64) -> __m256d {
    _mm256_set1_pd(f64::from_bits(bits))
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn abs(x: __m256d) -> __m256d {
    _mm256_andnot_pd(_mm256_set1_pd(-0.0), x)
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn negate(x: __m256d) -> __m256d {
    _mm256_xor_pd(_mm256_set1_pd(-0.0), x)
}

/// `magnitude` with the sign of `sign`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn copysign(magnitude: __m256d, sign: __m256d) -> __m256d {
    let mask = _mm256_set1_pd(-0.0);
    _mm256_or_pd(_mm256_andnot_pd(mask, magnitude), _mm256_and_pd(mask, sign))
}

/// All-ones lanes where the encoding of `x` (non-negative) is below `bound`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn below(x_bits: __m256i, bound: i64) -> __m256d {
    _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(bound), x_bits))
}

/// `sn, ssn, cs, ccs` of the table entry `u = |a| + BIG` rounded to: each lane's entry in one
/// load, then transposed (cheaper than four gathers on the CPUs we measured).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn table_entry(u: __m256d) -> [__m256d; 4] {
    let index = _mm256_and_si256(_mm256_castpd_si256(u), _mm256_set1_epi64x(127));
    let row = |i: i64| {
        // SAFETY: `i` is below 128, and entry 127 ends at the table's end.
        unsafe { _mm256_load_pd(TABLE.0.as_ptr().add(4 * i as usize)) }
    };
    let r0 = row(_mm256_extract_epi64::<0>(index));
    let r1 = row(_mm256_extract_epi64::<1>(index));
    let r2 = row(_mm256_extract_epi64::<2>(index));
    let r3 = row(_mm256_extract_epi64::<3>(index));
    let (t0, t1) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
    let (t2, t3) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

/// glibc's `do_cos(a, da)`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn cos_kernel(a: __m256d, da: __m256d) -> __m256d {
    let big = c(BIG);
    let negative = _mm256_cmp_pd::<_CMP_LT_OQ>(a, _mm256_setzero_pd());
    let da = _mm256_blendv_pd(da, negate(da), negative);
    let ax = abs(a);
    let u = _mm256_add_pd(ax, big);
    let x = _mm256_add_pd(_mm256_sub_pd(ax, _mm256_sub_pd(u, big)), da);
    let xx = _mm256_mul_pd(x, x);
    let p = _mm256_fmadd_pd(xx, c(SN5), c(SN3));
    let s = _mm256_fmadd_pd(_mm256_mul_pd(x, xx), p, x);
    let q = _mm256_fmadd_pd(xx, _mm256_fmadd_pd(xx, c(CS6), c(CS4)), c(CS2));
    let cc = _mm256_mul_pd(xx, q);
    let [sn, ssn, cs, ccs] = table_entry(u);
    let r = _mm256_fnmadd_pd(s, ssn, ccs);
    let r = _mm256_fnmadd_pd(cc, cs, r);
    let cor = _mm256_fnmadd_pd(s, sn, r);
    _mm256_add_pd(cs, cor)
}

/// `do_sin`'s Taylor polynomial of `a + da`, which it takes for |a| below 0.126.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn taylor_sin(a: __m256d, da: __m256d) -> __m256d {
    let aa = _mm256_mul_pd(a, a);
    let poly = _mm256_fmadd_pd(
        aa,
        _mm256_fmadd_pd(aa, _mm256_fmadd_pd(aa, _mm256_fmadd_pd(aa, c(S5), c(S4)), c(S3)), c(S2)),
        c(S1),
    );
    let t = _mm256_fmsub_pd(poly, a, _mm256_mul_pd(da, c(CS2)));
    _mm256_add_pd(a, _mm256_fmadd_pd(aa, t, da))
}

/// `do_sin`'s table method for `a + da`, which it takes for |a| from 0.126.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sin_table(a: __m256d, da: __m256d) -> __m256d {
    let big = c(BIG);
    let non_positive = _mm256_cmp_pd::<_CMP_LE_OQ>(a, _mm256_setzero_pd());
    let dx = _mm256_blendv_pd(da, negate(da), non_positive);
    let ax = abs(a);
    let u = _mm256_add_pd(ax, big);
    let x = _mm256_sub_pd(ax, _mm256_sub_pd(u, big));
    let xx = _mm256_mul_pd(x, x);
    let p = _mm256_fmadd_pd(xx, c(SN5), c(SN3));
    let s = _mm256_add_pd(x, _mm256_fmadd_pd(_mm256_mul_pd(x, xx), p, dx));
    let q = _mm256_fmadd_pd(xx, _mm256_fmadd_pd(xx, c(CS6), c(CS4)), c(CS2));
    let cc = _mm256_fmadd_pd(x, dx, _mm256_mul_pd(xx, q));
    let [sn, ssn, cs, ccs] = table_entry(u);
    let r = _mm256_fmadd_pd(s, ccs, ssn);
    let r = _mm256_fnmadd_pd(cc, sn, r);
    let cor = _mm256_fmadd_pd(s, cs, r);
    copysign(_mm256_add_pd(sn, cor), a)
}

/// glibc's `do_sin(a, da)`: the Taylor polynomial below 0.126, the table above; only the
/// method some lane takes is computed.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sin_kernel(a: __m256d, da: __m256d) -> __m256d {
    let small = _mm256_cmp_pd::<_CMP_LT_OQ>(abs(a), c(TAYLOR_LIMIT));
    match _mm256_movemask_pd(small) {
        0 => sin_table(a, da),
        ALL_LANES => taylor_sin(a, da),
        _ => _mm256_blendv_pd(sin_table(a, da), taylor_sin(a, da), small),
    }
}

/// glibc's `do_sin(a, da)` where `is_cos` is clear and `do_cos(a, da)` where it is set, in one
/// evaluation: the two table methods differ only in which operands meet (and in sign
/// conventions, exact), so each lane takes its own, and a lane that needs only one of the two
/// costs one.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn sin_or_cos_kernel(a: __m256d, da: __m256d, is_cos: __m256d) -> __m256d {
    let zero = _mm256_setzero_pd();

    let big = c(BIG);
    // do_sin negates da for a <= 0, do_cos for a < 0.
    let flip =
        _mm256_blendv_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(a, zero), _mm256_cmp_pd::<_CMP_LT_OQ>(a, zero), is_cos);
    let dx = _mm256_blendv_pd(da, negate(da), flip);
    let ax = abs(a);
    let u = _mm256_add_pd(ax, big);
    let x0 = _mm256_sub_pd(ax, _mm256_sub_pd(u, big));
    let x = _mm256_blendv_pd(x0, _mm256_add_pd(x0, dx), is_cos);
    let xx = _mm256_mul_pd(x, x);
    let p = _mm256_fmadd_pd(xx, c(SN5), c(SN3));
    let x3 = _mm256_mul_pd(x, xx);
    let s = _mm256_blendv_pd(_mm256_add_pd(x, _mm256_fmadd_pd(x3, p, dx)), _mm256_fmadd_pd(x3, p, x), is_cos);
    let q = _mm256_fmadd_pd(xx, _mm256_fmadd_pd(xx, c(CS6), c(CS4)), c(CS2));
    let xxq = _mm256_mul_pd(xx, q);
    let cc = _mm256_blendv_pd(_mm256_fmadd_pd(x, dx, xxq), xxq, is_cos);
    let [sn, ssn, cs, ccs] = table_entry(u);
    // sin: sn + ((ssn + s ccs - sn c) + cs s); cos: cs + ((ccs - s ssn - cs c) - sn s).
    let lead = _mm256_blendv_pd(sn, cs, is_cos);
    let lead_low = _mm256_blendv_pd(ssn, ccs, is_cos);
    let other = _mm256_blendv_pd(cs, negate(sn), is_cos);
    let other_low = _mm256_blendv_pd(ccs, negate(ssn), is_cos);
    let r = _mm256_fmadd_pd(s, other_low, lead_low);
    let r = _mm256_fnmadd_pd(cc, lead, r);
    let cor = _mm256_fmadd_pd(s, other, r);
    let sum = _mm256_add_pd(lead, cor);
    let table = _mm256_blendv_pd(copysign(sum, a), sum, is_cos);

    let small_sin = _mm256_andnot_pd(is_cos, _mm256_cmp_pd::<_CMP_LT_OQ>(ax, c(TAYLOR_LIMIT)));
    if _mm256_movemask_pd(small_sin) == 0 {
        table
    } else {
        _mm256_blendv_pd(table, taylor_sin(a, da), small_sin)
    }
}

/// glibc's `reduce_sincos`: `x = n * pi/2 + a + da`, with `n` modulo 4.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn reduce(x: __m256d) -> (__m256d, __m256d, __m256i) {
    let toint = c(TOINT);
    let t = _mm256_fmadd_pd(x, c(HPINV), toint);
    let xn = _mm256_sub_pd(t, toint);
    let n = _mm256_and_si256(_mm256_castpd_si256(t), _mm256_set1_epi64x(3));
    let y = _mm256_fnmadd_pd(xn, c(MP2), _mm256_fnmadd_pd(xn, c(MP1), x));
    let t2 = _mm256_fnmadd_pd(xn, c(PP3), y);
    let db = _mm256_fnmadd_pd(xn, c(PP3), _mm256_sub_pd(y, t2));
    let b = _mm256_fnmadd_pd(xn, c(PP4), t2);
    let db = _mm256_add_pd(db, _mm256_fnmadd_pd(xn, c(PP4), _mm256_sub_pd(t2, b)));
    (b, db, n)
}

/// All-ones lanes where `n & bit` is set.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn has_bit(n: __m256i, bit: i64) -> __m256d {
    let b = _mm256_set1_epi64x(bit);
    _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(n, b), b))
}

/// `(cos x, sin x)` per lane, as glibc's `cos` and `sin` give them.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn cos_sin(x: __m256d) -> (__m256d, __m256d) {
    let zero = _mm256_setzero_pd();
    let ax = abs(x);
    let bits = _mm256_castpd_si256(ax);
    let direct = below(bits, DIRECT_BELOW);
    let from_half_pi = below(bits, FROM_HALF_PI_BELOW);
    // |x| < 2.426265: pi/2 - |x| as `y` (and as `y2 + dy2` for the sine kernel).
    let y = _mm256_sub_pd(c(HP0), ax);
    let y2 = _mm256_add_pd(y, c(HP1));
    let dy2 = _mm256_add_pd(_mm256_sub_pd(y, y2), c(HP1));
    // Four lanes on one path (most vectors of a physics step): that path alone.
    let (direct_lanes, near_lanes) = (_mm256_movemask_pd(direct), _mm256_movemask_pd(from_half_pi));
    if direct_lanes == ALL_LANES {
        let sin = _mm256_blendv_pd(sin_kernel(x, zero), x, below(bits, SIN_SELF_BELOW));
        let cos = _mm256_blendv_pd(cos_kernel(x, zero), _mm256_set1_pd(1.0), below(bits, COS_ONE_BELOW));
        return (cos, sin);
    }
    if direct_lanes == 0 && near_lanes == ALL_LANES {
        return (sin_kernel(y2, dy2), copysign(cos_kernel(y, c(HP1)), x));
    }
    let (a, da, n) = reduce(x);

    // The sine kernel's argument: x, pi/2 - |x|, or the reduced value.
    let sin_a = _mm256_blendv_pd(_mm256_blendv_pd(a, y2, from_half_pi), x, direct);
    let sin_da = _mm256_blendv_pd(_mm256_blendv_pd(da, dy2, from_half_pi), zero, direct);
    // The cosine kernel's: x, pi/2 - |x| (low part pi/2's), or the reduced value.
    let cos_a = _mm256_blendv_pd(_mm256_blendv_pd(a, y, from_half_pi), x, direct);
    let cos_da = _mm256_blendv_pd(_mm256_blendv_pd(da, c(HP1), from_half_pi), zero, direct);
    let sin_k = sin_kernel(sin_a, sin_da);
    let cos_k = cos_kernel(cos_a, cos_da);

    // Reduced lanes: quadrant n gives sin x = +-(n odd ? cos : sin)(a + da), cos x from n + 1.
    let odd = has_bit(n, 1);
    let n1 = _mm256_add_epi64(n, _mm256_set1_epi64x(1));
    let reduced_sin = _mm256_blendv_pd(sin_k, cos_k, odd);
    let reduced_sin = _mm256_xor_pd(reduced_sin, _mm256_and_pd(has_bit(n, 2), _mm256_set1_pd(-0.0)));
    let reduced_cos = _mm256_blendv_pd(cos_k, sin_k, odd);
    let reduced_cos = _mm256_xor_pd(reduced_cos, _mm256_and_pd(has_bit(n1, 2), _mm256_set1_pd(-0.0)));

    let sin = _mm256_blendv_pd(reduced_sin, copysign(cos_k, x), from_half_pi);
    let sin = _mm256_blendv_pd(sin, sin_k, direct);
    let sin = _mm256_blendv_pd(sin, x, below(bits, SIN_SELF_BELOW));
    let cos = _mm256_blendv_pd(reduced_cos, sin_k, from_half_pi);
    let cos = _mm256_blendv_pd(cos, cos_k, direct);
    let cos = _mm256_blendv_pd(cos, _mm256_set1_pd(1.0), below(bits, COS_ONE_BELOW));
    (cos, sin)
}

/// `cos x` per lane, as glibc's `cos` gives it: one kernel per lane.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn cos(x: __m256d) -> __m256d {
    let ax = abs(x);
    let bits = _mm256_castpd_si256(ax);
    let direct = below(bits, DIRECT_BELOW);
    let from_half_pi = below(bits, FROM_HALF_PI_BELOW);
    let y = _mm256_sub_pd(c(HP0), ax);
    let y2 = _mm256_add_pd(y, c(HP1));
    let dy2 = _mm256_add_pd(_mm256_sub_pd(y, y2), c(HP1));
    // Four lanes on one path: that path alone, as in `cos_sin`.
    let (direct_lanes, near_lanes) = (_mm256_movemask_pd(direct), _mm256_movemask_pd(from_half_pi));
    if direct_lanes == ALL_LANES {
        let one = below(bits, COS_ONE_BELOW);
        return _mm256_blendv_pd(cos_kernel(x, _mm256_setzero_pd()), _mm256_set1_pd(1.0), one);
    }
    if direct_lanes == 0 && near_lanes == ALL_LANES {
        return sin_kernel(y2, dy2);
    }
    let (a, da, n) = reduce(x);
    // Reduced lanes: cos x = +-(n + 1 odd ? cos : sin)(a + da), the sign from (n + 1) & 2.
    let n1 = _mm256_add_epi64(n, _mm256_set1_epi64x(1));
    let arg = _mm256_blendv_pd(_mm256_blendv_pd(a, y2, from_half_pi), x, direct);
    let arg_low = _mm256_blendv_pd(_mm256_blendv_pd(da, dy2, from_half_pi), _mm256_setzero_pd(), direct);
    let is_cos = _mm256_or_pd(direct, _mm256_andnot_pd(from_half_pi, has_bit(n1, 1)));
    let value = sin_or_cos_kernel(arg, arg_low, is_cos);
    let negative = _mm256_andnot_pd(from_half_pi, has_bit(n1, 2));
    let value = _mm256_xor_pd(value, _mm256_and_pd(negative, _mm256_set1_pd(-0.0)));
    _mm256_blendv_pd(value, _mm256_set1_pd(1.0), below(bits, COS_ONE_BELOW))
}

/// [`cos`] over slices (of a length that is a multiple of four), with libm for the lanes
/// beyond the reduced range (and NaN, infinities).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn cos_slice(x: &[f64], out: &mut [f64]) {
    assert!(x.len().is_multiple_of(4) && out.len() == x.len());
    // One vector an iteration: with two, LLVM stopped inlining the kernels (their one-path
    // branches made them too large), which cost more than the overlap of two chains gained.
    for (x, out) in x.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
        // SAFETY: the loads and stores are of four-element chunks.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), cos(_mm256_loadu_pd(x.as_ptr()))) };
    }
    for (x, out) in x.iter().zip(out.iter_mut()) {
        if x.abs().to_bits() >= REDUCED_BELOW as u64 {
            *out = x.cos();
        }
    }
}

/// [`cos_sin`] over slices (of a length that is a multiple of four), with libm for the lanes
/// beyond the reduced range (and NaN, infinities).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn cos_sin_slices(x: &[f64], cos_out: &mut [f64], sin_out: &mut [f64]) {
    assert!(x.len().is_multiple_of(4) && cos_out.len() == x.len() && sin_out.len() == x.len());
    // One vector an iteration, as in `cos_slice`.
    let outs = cos_out.chunks_exact_mut(4).zip(sin_out.chunks_exact_mut(4));
    for (x, (cos_out, sin_out)) in x.chunks_exact(4).zip(outs) {
        // SAFETY: the loads and stores are of four-element chunks.
        unsafe {
            let (c, s) = cos_sin(_mm256_loadu_pd(x.as_ptr()));
            _mm256_storeu_pd(cos_out.as_mut_ptr(), c);
            _mm256_storeu_pd(sin_out.as_mut_ptr(), s);
        }
    }
    for (i, x) in x.iter().enumerate() {
        if x.abs().to_bits() >= REDUCED_BELOW as u64 {
            cos_out[i] = x.cos();
            sin_out[i] = x.sin();
        }
    }
}

/// `pow(x, 2)` per lane: the square where [`crate::vecmath::pymath::py_square`]'s bound proves
/// libm gives it, libm's `pow` for the other lanes.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn py_square_slice(x: &[f64], out: &mut [f64]) {
    assert!(x.len().is_multiple_of(4) && out.len() == x.len());
    for (x, out) in x.chunks_exact(4).zip(out.chunks_exact_mut(4)) {
        py_square_four(x, out);
    }
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn py_square_four(x: &[f64], out: &mut [f64]) {
    // SAFETY: the loads and stores are of four-element chunks.
    let v = unsafe { _mm256_loadu_pd(x.as_ptr()) };
    let hi = _mm256_mul_pd(v, v);
    // Exact: the rounding error of the product.
    let lo = _mm256_fmsub_pd(v, v, hi);
    let bits = _mm256_castpd_si256(hi);
    let exponent = _mm256_srli_epi64::<52>(bits);
    let ulp =
        _mm256_castsi256_pd(_mm256_slli_epi64::<52>(_mm256_sub_epi64(exponent, _mm256_set1_epi64x(52))));
    let in_range = _mm256_and_si256(
        _mm256_cmpgt_epi64(exponent, _mm256_set1_epi64x(SQUARE_MIN_EXPONENT as i64 - 1)),
        _mm256_cmpgt_epi64(_mm256_set1_epi64x(SQUARE_MAX_EXPONENT as i64 + 1), exponent),
    );
    let mantissa = _mm256_and_si256(bits, _mm256_set1_epi64x((1 << 52) - 1));
    let not_power_of_two =
        _mm256_xor_si256(_mm256_cmpeq_epi64(mantissa, _mm256_setzero_si256()), _mm256_set1_epi64x(-1));
    let close = _mm256_cmp_pd::<_CMP_LT_OQ>(abs(lo), _mm256_mul_pd(ulp, _mm256_set1_pd(SQUARE_EXACT_ULPS)));
    let exact = _mm256_cmp_pd::<_CMP_EQ_OQ>(lo, _mm256_setzero_pd());
    let sure = _mm256_and_pd(
        _mm256_castsi256_pd(in_range),
        _mm256_or_pd(_mm256_and_pd(_mm256_castsi256_pd(not_power_of_two), close), exact),
    );
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), hi) };
    let unsure = !_mm256_movemask_pd(sure) & 0xf;
    if unsure != 0 {
        for lane in 0..4 {
            if unsure & (1 << lane) != 0 {
                out[lane] = libm_pow_2(x[lane]);
            }
        }
    }
}
