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

/// `x ** 2` as CPython and numpy compute it: libm `pow(x, 2.0)`.
#[inline]
pub fn py_square(x: f64) -> f64 {
    x.powf(black_box(2.0))
}

/// `a % b` for Python floats and numpy float64 (`npy_divmod`): the result takes b's sign.
#[inline]
pub fn py_mod(a: f64, b: f64) -> f64 {
    let m = a % b;
    if m != 0.0 { if (b < 0.0) != (m < 0.0) { m + b } else { m } } else { 0.0_f64.copysign(b) }
}

/// `np.clip(x, lo, hi)` for non-NaN input.
#[inline]
pub fn np_clip(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi { hi } else { x }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floored_modulo_takes_the_sign_of_the_divisor() {
        assert_eq!(py_mod(-1.0, 3.0), 2.0);
        assert_eq!(py_mod(1.0, -3.0), -2.0);
        assert_eq!(py_mod(7.5, 2.0), 1.5);
        assert!(py_mod(-6.0, 3.0).to_bits() == 0.0_f64.to_bits());
        assert!(py_mod(6.0, -3.0).to_bits() == (-0.0_f64).to_bits());
    }

    #[test]
    fn clip_bounds_both_sides() {
        assert_eq!(np_clip(5.0, -2.0, 2.0), 2.0);
        assert_eq!(np_clip(-5.0, -2.0, 2.0), -2.0);
        assert_eq!(np_clip(0.5, -2.0, 2.0), 0.5);
    }

    #[test]
    fn python_square_is_libm_pow() {
        for x in [0.1, 1.2, -3.7, 1e-300, 12.566370614359172] {
            assert_eq!(py_square(x).to_bits(), x.powf(std::hint::black_box(2.0)).to_bits());
        }
    }
}
