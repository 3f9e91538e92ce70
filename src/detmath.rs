//! Deterministic elementary functions from +, -, *, / only, so that every machine computes the
//! same bits (libm's may differ between CPUs: glibc picks FMA variants at run time). Used where
//! we are free to choose the function (evolutionary operators, the tanh activation); never for
//! the physics, which must match Gymnasium's libm.
//!
//! Accuracy is a few ulps at worst, far more than the operators need; determinism is the point.

/// ln 2 split into a head with 32 significant bits (so `k * LN2_HI` is exact) and the rest.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// e^y for |y| <= 700: y = k ln2 + r with |r| <= ln2/2, then 2^k * (Taylor polynomial of degree 13).
pub fn exp(y: f64) -> f64 {
    debug_assert!(y.abs() <= 700.0, "exp argument {y}");
    let k = (y * std::f64::consts::LOG2_E + 0.5).floor();
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0;
    for n in (1..=13).rev() {
        p = p * r / n as f64 + 1.0;
    }
    p * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

/// Natural logarithm of a positive, normal x: x = m 2^e with m in [sqrt(1/2), sqrt(2)), then
/// ln m = 2 atanh(s), s = (m - 1) / (m + 1), summed to s^21.
pub fn ln(x: f64) -> f64 {
    debug_assert!(x > 0.0 && x.is_normal(), "ln argument {x}");
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52));
    if m > std::f64::consts::SQRT_2 {
        m /= 2.0;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut series = 1.0 / 21.0;
    for n in (0..10).rev() {
        series = series * s2 + 1.0 / (2 * n + 1) as f64;
    }
    (e as f64 * LN2_HI + 2.0 * s * series) + e as f64 * LN2_LO
}

/// x^y for x in (0, 1] (the operators' only use): exp(y ln x), with x^y = 0 where that underflows.
pub(crate) fn pow_unit(x: f64, y: f64) -> f64 {
    debug_assert!(x > 0.0 && x <= 1.0, "pow_unit base {x}");
    if x == 1.0 {
        return 1.0;
    }
    let t = y * ln(x);
    if t < -700.0 { 0.0 } else { exp(t) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn exp_ln_and_pow_are_within_a_few_ulps_of_libm() {
        for i in 1..20_000 {
            let x = i as f64 / 20_000.0;
            assert!(ulps(ln(x), x.ln()) <= 4, "ln {x}");
            assert!(ulps(exp(-30.0 * x), (-30.0 * x).exp()) <= 4, "exp {x}");
            assert!(ulps(pow_unit(x, 1.0 / 3.0), x.powf(1.0 / 3.0)) <= 8, "pow {x}");
            assert!(ulps(pow_unit(x, -1.0 / 6.0), x.powf(-1.0 / 6.0)) <= 8, "pow {x}");
        }
        assert_eq!(pow_unit(1.0, 0.5), 1.0);
        assert_eq!(exp(0.0), 1.0);
    }
}
