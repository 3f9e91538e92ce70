//! Python's and numpy's float semantics where they differ from the obvious Rust expression.
//!
//! Gymnasium is the reference for our physics, so its arithmetic is reproduced operation for
//! operation. Three places need care:
//! - `x**2` on a Python float or numpy float64 scalar calls libm `pow`, which for a small share of
//!   inputs is one ulp away from `x * x`. LLVM rewrites `pow(x, 2.0)` into `x * x` when it sees
//!   the constant, so the exponent goes through `black_box`.
//! - `%` is a floored modulo (the sign follows the divisor), not C's `fmod`.
//! - `np.clip(x, lo, hi)` is `min(max(x, lo), hi)`.
//!
//! Not here: trigonometry. Rust's `f64::sin`/`cos` call the platform libm, as numpy's float64
//! scalars do on this platform; the golden tests check that they agree bit for bit.

use std::hint::black_box;

/// How close (in units in the last place of `x * x`) the exact square must be to `x * x` for
/// [`py_square`] to answer `x * x` without asking libm. See there for why 0.48 is safe.
pub(crate) const SQUARE_EXACT_ULPS: f64 = 0.48;
/// The biased exponents of `x * x` the shortcut serves: `2^-128 <= x * x < 2^128`.
pub(crate) const SQUARE_MIN_EXPONENT: u64 = 1023 - 128;
pub(crate) const SQUARE_MAX_EXPONENT: u64 = 1023 + 127;

/// `x ** 2` as CPython and numpy compute it: libm `pow(x, 2.0)`, which for a small share of
/// inputs is one ulp away from the correctly rounded `x * x`.
///
/// `pow` is slow, so it is called only when its answer is in doubt. glibc's `pow` (2.28 and
/// later) states its error as at most `0.509 + 1024 ln2 * relerr_log * 2^53` ulp with
/// `relerr_log = 1.5 * 2^-68`: 0.509 ulp from its `exp` (final rounding included) plus the
/// error of `log x` scaled by `|y log x|`, which for `y = 2` and `2^-128 <= x^2 < 2^128` is
/// at most `2 * 44.4 * 1.5 * 2^-68 * 2^53 = 0.0041` ulp. So `pow(x, 2)` is within 0.52 ulp of
/// the true `x^2`. Let `hi = x * x` (correctly rounded) and `lo = x^2 - hi` exactly (Dekker's
/// product, plain operations). A neighbour of `hi` is `1 - |lo|` ulp from the true value, so
/// while `|lo| < 0.48` ulp `pow` cannot return anything but `hi`: we return `hi`. An exact
/// square (`lo = 0`) is `hi` even at a power of two (a clipped torque of 2 squares to 4: both
/// neighbours are a whole unit of the binade below away). Otherwise (about 4 % of inputs), at
/// other powers of two (where the ulp below is smaller) and outside that range, we call `pow`. `mfea-rl verify-math` compares this with `pow` on as many
/// inputs as asked.
#[inline]
pub(crate) fn py_square(x: f64) -> f64 {
    const SPLIT: f64 = 134_217_729.0; // 2^27 + 1
    const MANTISSA: u64 = (1 << 52) - 1;
    let hi = x * x;
    let bits = hi.to_bits();
    let exponent = (bits >> 52) & 0x7ff;
    if (SQUARE_MIN_EXPONENT..=SQUARE_MAX_EXPONENT).contains(&exponent) {
        let c = SPLIT * x;
        let xh = c - (c - x);
        let xl = x - xh;
        let lo = ((xh * xh - hi) + 2.0 * xh * xl) + xl * xl;
        let ulp = f64::from_bits((exponent - 52) << 52);
        if lo == 0.0 || (bits & MANTISSA != 0 && lo.abs() < ulp * SQUARE_EXACT_ULPS) {
            return hi;
        }
    }
    libm_pow_2(x)
}

/// libm `pow(x, 2.0)` itself. The exponent goes through `black_box` because LLVM rewrites a
/// visible `pow(x, 2.0)` into `x * x`.
#[inline(never)]
pub(crate) fn libm_pow_2(x: f64) -> f64 {
    x.powf(black_box(2.0))
}

/// numpy's `x ** 2` of a float32 scalar: libm's `powf(x, 2.0f)`, which is not always the
/// correctly rounded `x * x` (`-0.6819361f32` squares to `0.46503684`, one ulp above). Rare
/// enough, and only on the Gymnasium-compatible float32 path (`vector`), to call every time.
#[inline(never)]
pub(crate) fn libm_powf_2(x: f32) -> f32 {
    x.powf(black_box(2.0))
}

/// `a % b` for Python floats and numpy float64 (`npy_divmod`): the result takes b's sign.
#[inline]
pub(crate) fn py_mod(a: f64, b: f64) -> f64 {
    let m = fmod(a, b);
    if m != 0.0 { if (b < 0.0) != (m < 0.0) { m + b } else { m } } else { 0.0_f64.copysign(b) }
}

/// C's `fmod` (Rust's `%`), without the call where the answer is plain: `a` itself when
/// `|a| < |b|`, `a - b` (exact, by Sterbenz's lemma) when `b < a < 2b` for positive `b`, and
/// for quotients below 2^30 `|a| - q |b|` in one fused multiply-add with `q` the truncated
/// quotient. An fmod is always representable, so with the right `q` the fused operation is
/// exact. The rounded division can only make `q` one too large (rounding is monotonic and the
/// integer part representable, so it never falls below it), and then the remainder comes out
/// negative: `q - 1` is the right one. The sign is `a`'s, as fmod's (a zero remainder included).
#[inline]
fn fmod(a: f64, b: f64) -> f64 {
    let (m, d) = (a.abs(), b.abs());
    if m < d {
        a
    } else if b > 0.0 && a > b && a < 2.0 * b {
        a - b
    } else if d.is_normal() && m < d * FUSED_MAX_QUOTIENT {
        fused_remainder(m, d).copysign(a)
    } else {
        a % b
    }
}

/// `fmod(m, d)` for `0 <= m < d * 2^30` and a positive normal `d`, without branches: the
/// truncated quotient's remainder in one fused multiply-add, once more with `q - 1` where
/// the rounded division made `q` one too large (see [`fmod`]).
#[inline(always)]
fn fused_remainder(m: f64, d: f64) -> f64 {
    let q = (m / d).trunc();
    let r = (-q).mul_add(d, m);
    if r < 0.0 { (1.0 - q).mul_add(d, m) } else { r }
}

/// [`py_mod`] of every lane, for a positive normal `b`: the fused path of [`fmod`] written
/// without branches, so that the compiler computes the lanes side by side; a lane beyond its
/// reach (a quotient from 2^30, NaN, infinities) goes through [`py_mod`] itself.
#[inline(always)]
pub(crate) fn py_mod_lanes<const N: usize>(a: [f64; N], b: f64) -> [f64; N] {
    if !(b > 0.0 && b.is_normal()) {
        return a.map(|a| py_mod(a, b));
    }
    let limit = b * FUSED_MAX_QUOTIENT;
    let mut out = [0.0; N];
    let mut all_reached = true;
    for (out, &a) in out.iter_mut().zip(&a) {
        let m = a.abs();
        // C's fmod takes a's sign; Python's result takes b's: a negative one moves up by b,
        // a zero one is +0.
        let c = fused_remainder(m, b).copysign(a);
        *out = if c < 0.0 { c + b } else { c.abs() };
        all_reached &= m < limit;
    }
    if !all_reached {
        for (out, &a) in out.iter_mut().zip(&a) {
            // NaN compares false, so it goes to `py_mod` too.
            let reached = a.abs() < limit;
            if !reached {
                *out = py_mod(a, b);
            }
        }
    }
    out
}

/// The largest quotient (exclusive) [`fmod`] computes in one fused multiply-add.
const FUSED_MAX_QUOTIENT: f64 = (1u64 << 30) as f64;

/// `np.clip(x, lo, hi)` for non-NaN input.
#[inline]
pub(crate) fn np_clip(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi { hi } else { x }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A small reproducible stream of 64-bit values for sweeping inputs.
    fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }

    #[test]
    fn floored_modulo_takes_the_sign_of_the_divisor() {
        assert_eq!(py_mod(-1.0, 3.0), 2.0);
        assert_eq!(py_mod(1.0, -3.0), -2.0);
        assert_eq!(py_mod(7.5, 2.0), 1.5);
        assert!(py_mod(-6.0, 3.0).to_bits() == 0.0_f64.to_bits());
        assert!(py_mod(6.0, -3.0).to_bits() == (-0.0_f64).to_bits());
    }

    #[test]
    fn the_modulo_shortcuts_give_fmod_itself() {
        let mut next = xorshift(0x9e37_79b9_7f4a_7c15);
        let special = [0.0, -0.0, 1.0, -1.0, 2.0 * PI, PI, 4.0 * PI, -2.0 * PI, f64::INFINITY, f64::NAN];
        for _ in 0..1_000_000 {
            // Dividends up to 30 and up to 3 x 10^9 (quotients past the fused path's 2^30).
            let scale = [60.0, 6e9][(next() % 2) as usize];
            let a = ((next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale;
            let b = [2.0 * PI, -2.0 * PI, 3.0, (next() >> 11) as f64 / (1u64 << 50) as f64]
                [(next() % 4) as usize];
            // And dividends a few ulps from a multiple of the divisor, where the rounded
            // quotient is off by one.
            let near = (next() % 1000 + 1) as f64 * b;
            let near = f64::from_bits(near.to_bits().wrapping_add(next() % 7).wrapping_sub(3));
            for a in [a, near, -near] {
                let want = a % b;
                assert_eq!(fmod(a, b).to_bits(), want.to_bits(), "{a} % {b}");
            }
        }
        for a in special {
            for b in special {
                let (got, want) = (fmod(a, b), a % b);
                assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()), "{a} % {b}");
            }
        }
    }

    #[test]
    fn the_modulo_over_lanes_gives_the_modulo_of_each() {
        let mut next = xorshift(0x2545_f491_4f6c_dd1d);
        for b in [2.0 * PI, 3.0, 0.7, -2.0 * PI, 0.0, f64::NAN] {
            for _ in 0..20_000 {
                let a: [f64; 8] = std::array::from_fn(|_| {
                    let unit = (next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                    match next() % 4 {
                        0 => unit * 40.0,
                        // Past the fused path's reach, and near multiples of b.
                        1 => unit * 1e10,
                        2 => f64::from_bits(
                            ((next() % 2000) as f64 * b).to_bits().wrapping_add(next() % 5).wrapping_sub(2),
                        ),
                        _ => [0.0, -0.0, f64::INFINITY, f64::NAN, PI, -PI][(next() % 6) as usize],
                    }
                });
                let got = py_mod_lanes(a, b);
                for (a, got) in a.iter().zip(got) {
                    let want = py_mod(*a, b);
                    assert!(
                        got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                        "{a} % {b}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn clip_bounds_both_sides() {
        assert_eq!(np_clip(5.0, -2.0, 2.0), 2.0);
        assert_eq!(np_clip(-5.0, -2.0, 2.0), -2.0);
        assert_eq!(np_clip(0.5, -2.0, 2.0), 0.5);
    }

    #[test]
    fn python_square_is_libm_pow_on_millions_of_inputs() {
        // Random magnitudes over the whole range the fast path serves, plus inputs whose square
        // sits near a rounding midpoint, where pow and x * x part ways.
        let mut next = xorshift(0x2545_f491_4f6c_dd1d);
        let mut checked = 0u64;
        let mut differ_from_product = 0u64;
        for _ in 0..2_000_000 {
            let bits = next();
            let x = f64::from_bits((bits & !(0x7ffu64 << 52)) | ((1023 - 40 + (bits >> 52) % 80) << 52));
            for x in [x, x.sqrt(), (x * 3.0).sqrt()] {
                let want = libm_pow_2(x);
                assert_eq!(py_square(x).to_bits(), want.to_bits(), "x = {x:e}");
                checked += 1;
                differ_from_product += (want != x * x) as u64;
            }
        }
        for x in [0.0, -0.0, 1e-300, 1e300, 1.0, 2.0, 0.5, 3.0, 1.2, 12.566370614359172, f64::MIN_POSITIVE] {
            assert_eq!(py_square(x).to_bits(), libm_pow_2(x).to_bits(), "x = {x:e}");
        }
        // The fast path is only worth testing if pow really differs from x * x somewhere.
        assert!(differ_from_product > 0, "pow(x, 2) == x * x on all {checked} inputs");
    }
}
