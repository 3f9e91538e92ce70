//! Acrobot-v1 (Gymnasium 1.x), `book` dynamics, one RK4 step per action, reproduced operation
//! for operation (including libm `pow` for every `**2`).
//!
//! Products of constants that Python evaluates left to right before reaching a variable (such
//! as `m2 * l1 * lc2` in `m2 * l1 * lc2 * dtheta1**2`) are computed once at construction; the
//! same operations in the same order give the same bits.
//!
//! Not here: the time limit (the episode runner applies it), torque noise (off in Gymnasium's
//! default) and rendering.

use std::f64::consts::PI;

use super::params::physical_params;
use super::pymath::py_square;
use super::{ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Transition};
use crate::rng::{Rng, uniform};

physical_params! {
    /// Acrobot's constants, named as Gymnasium's class attributes in lower case.
    pub struct AcrobotParams for "acrobot" {
        /// Sets LINK_LENGTH_1 and LINK_LENGTH_2, as the paper's variants do; only the first
        /// enters the dynamics.
        link_length in [0.1, 10.0] = 1.0,
        link_mass_1 in [0.01, 100.0] = 1.0,
        link_mass_2 in [0.01, 100.0] = 1.0,
        /// Position of each link's centre of mass.
        link_com_pos_1 in [0.01, 10.0] = 0.5,
        link_com_pos_2 in [0.01, 10.0] = 0.5,
        /// Moment of inertia of both links.
        link_moi in [0.01, 100.0] = 1.0,
        /// Integration time step in seconds.
        dt in [0.001, 1.0] = 0.2,
        max_vel_1 in [0.1, 100.0] = 4.0 * PI,
        max_vel_2 in [0.1, 100.0] = 9.0 * PI,
    }
}

const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
const GRAVITY: f64 = 9.8;

/// Constant sub-expressions of `_dsdt`, each evaluated as Python evaluates it.
#[derive(Debug, Clone, PartialEq)]
struct Constants {
    /// `m1 * lc1**2`
    m1_lc1_sq: f64,
    /// `l1**2 + lc2**2`
    l1_sq_plus_lc2_sq: f64,
    /// `2 * l1 * lc2`
    two_l1_lc2: f64,
    /// `lc2**2`
    lc2_sq: f64,
    /// `l1 * lc2`
    l1_lc2: f64,
    /// `m2 * lc2 * g`
    m2_lc2_g: f64,
    /// `-m2 * l1 * lc2`
    neg_m2_l1_lc2: f64,
    /// `2 * m2 * l1 * lc2`
    two_m2_l1_lc2: f64,
    /// `(m1 * lc1 + m2 * l1) * g`
    link1_gravity: f64,
    /// `m2 * l1 * lc2`
    m2_l1_lc2: f64,
    /// `m2 * lc2**2 + I2`
    m2_lc2_sq_plus_i2: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Acrobot {
    params: AcrobotParams,
    c: Constants,
}

/// `cos` and `sin` of both angles of a state.
#[derive(Debug, Clone, Copy)]
pub struct AcrobotTrig {
    cos1: f64,
    sin1: f64,
    cos2: f64,
    sin2: f64,
}

impl Acrobot {
    pub fn new(params: AcrobotParams) -> Self {
        let p = params;
        let (m1, m2, l1, lc1, lc2, i2, g) = (
            p.link_mass_1,
            p.link_mass_2,
            p.link_length,
            p.link_com_pos_1,
            p.link_com_pos_2,
            p.link_moi,
            GRAVITY,
        );
        let c = Constants {
            m1_lc1_sq: m1 * py_square(lc1),
            l1_sq_plus_lc2_sq: py_square(l1) + py_square(lc2),
            two_l1_lc2: 2.0 * l1 * lc2,
            lc2_sq: py_square(lc2),
            l1_lc2: l1 * lc2,
            m2_lc2_g: m2 * lc2 * g,
            neg_m2_l1_lc2: -m2 * l1 * lc2,
            two_m2_l1_lc2: 2.0 * m2 * l1 * lc2,
            link1_gravity: (m1 * lc1 + m2 * l1) * g,
            m2_l1_lc2: m2 * l1 * lc2,
            m2_lc2_sq_plus_i2: m2 * py_square(lc2) + i2,
        };
        Self { params, c }
    }

    pub fn params(&self) -> &AcrobotParams {
        &self.params
    }

    /// `_dsdt` of the state augmented with the torque `a`, given `(cos theta2, sin theta2)`.
    fn derivatives(&self, s: &[f64; 4], a: f64, (cos_theta2, sin_theta2): (f64, f64)) -> [f64; 4] {
        let c = &self.c;
        let m2 = self.params.link_mass_2;
        let (i1, i2) = (self.params.link_moi, self.params.link_moi);
        let [theta1, theta2, dtheta1, dtheta2] = *s;
        let d1 = c.m1_lc1_sq + m2 * (c.l1_sq_plus_lc2_sq + c.two_l1_lc2 * cos_theta2) + i1 + i2;
        let d2 = m2 * (c.lc2_sq + c.l1_lc2 * cos_theta2) + i2;
        let phi2 = c.m2_lc2_g * (theta1 + theta2 - PI / 2.0).cos();
        let phi1 = c.neg_m2_l1_lc2 * py_square(dtheta2) * sin_theta2
            - c.two_m2_l1_lc2 * dtheta2 * dtheta1 * sin_theta2
            + c.link1_gravity * (theta1 - PI / 2.0).cos()
            + phi2;
        let ddtheta2 = (a + d2 / d1 * phi1 - c.m2_l1_lc2 * py_square(dtheta1) * sin_theta2 - phi2)
            / (c.m2_lc2_sq_plus_i2 - py_square(d2) / d1);
        let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2]
    }

    /// Gymnasium's `rk4` over `t = [0, dt]`: one classical Runge-Kutta step. The torque is
    /// the augmented state's fifth component, whose derivative is zero, so it stays `a`.
    fn rk4(&self, y0: [f64; 4], a: f64, trig: &AcrobotTrig) -> [f64; 4] {
        let dt = self.params.dt;
        let dt2 = dt / 2.0;
        let along = |k: &[f64; 4], h: f64| -> [f64; 4] { std::array::from_fn(|i| y0[i] + h * k[i]) };
        let derivatives = |y: &[f64; 4]| self.derivatives(y, a, (y[1].cos(), y[1].sin()));
        let k1 = self.derivatives(&y0, a, (trig.cos2, trig.sin2));
        let k2 = derivatives(&along(&k1, dt2));
        let k3 = derivatives(&along(&k2, dt2));
        let k4 = derivatives(&along(&k3, dt));
        std::array::from_fn(|i| y0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

/// The most shifts [`wrap`] makes. An angle needing more has left any physical meaning (one
/// RK4 step moved it by over 6,000 radians); Gymnasium would spin on it for ever (a huge `x`
/// minus 2 pi is `x` again), we give NaN, which the episode reports as a non-finite state.
const MAX_WRAPS: u32 = 1000;

/// Gymnasium's `wrap(x, -pi, pi)`: repeated shifts by 2 pi, not a modulo (whose rounding
/// differs), bounded by [`MAX_WRAPS`].
fn wrap(mut x: f64) -> f64 {
    let diff = PI - (-PI);
    let mut shifts = 0;
    while x > PI {
        x -= diff;
        shifts += 1;
        if shifts > MAX_WRAPS {
            return f64::NAN;
        }
    }
    while x < -PI {
        x += diff;
        shifts += 1;
        if shifts > MAX_WRAPS {
            return f64::NAN;
        }
    }
    x
}

/// Gymnasium's `bound(x, -max, max)`: Python's `min(max(x, -max), max)`.
fn bound(x: f64, max: f64) -> f64 {
    let x = if -max > x { -max } else { x };
    if max < x { max } else { x }
}

impl Builtin for Acrobot {
    type Params = AcrobotParams;
    const SPEC: EnvSpec = EnvSpec {
        name: "acrobot",
        gym_id: "Acrobot-v1",
        params: AcrobotParams::SPECS,
        // Table I of the paper: both links' length.
        presets: &[
            ("A", &[("link_length", 1.0)]),
            ("B", &[("link_length", 1.2)]),
            ("C", &[("link_length", 1.4)]),
            ("D", &[("link_length", 1.6)]),
        ],
        observation: &["cos_theta1", "sin_theta1", "cos_theta2", "sin_theta2", "dtheta1", "dtheta2"],
        state: &["theta1", "theta2", "dtheta1", "dtheta2"],
        actions: ActionSpace::Discrete(&["torque -1", "torque 0", "torque +1"]),
        time_limit: 500,
        render_fps: 15,
    };

    fn from_params(params: AcrobotParams) -> Self {
        Self::new(params)
    }

    fn physical_params(&self) -> &AcrobotParams {
        &self.params
    }
}

impl Dynamics for Acrobot {
    /// `[theta1, theta2, dtheta1, dtheta2]`.
    type State = [f64; 4];
    /// `[cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2]`.
    type Obs = [f32; 6];
    /// 0, 1, 2: torque -1, 0, +1 on the joint between the links.
    type Action = u32;
    type Shared = AcrobotTrig;
    const KIND: EnvKind = EnvKind::Acrobot;

    fn reset(&self, rng: &mut Rng) -> Self::State {
        // Gymnasium stores the reset state as float32.
        std::array::from_fn(|_| uniform(rng, -0.1, 0.1) as f32 as f64)
    }

    fn shared(&self, s: &Self::State) -> AcrobotTrig {
        AcrobotTrig { cos1: s[0].cos(), sin1: s[0].sin(), cos2: s[1].cos(), sin2: s[1].sin() }
    }

    fn step_shared(&self, state: &mut Self::State, trig: &AcrobotTrig, action: u32) -> Transition {
        let ns = self.rk4(*state, AVAIL_TORQUE[action as usize], trig);
        let next = [
            wrap(ns[0]),
            wrap(ns[1]),
            bound(ns[2], self.params.max_vel_1),
            bound(ns[3], self.params.max_vel_2),
        ];
        *state = next;
        let terminated = -next[0].cos() - (next[1] + next[0]).cos() > 1.0;
        Transition { reward: if terminated { 0.0 } else { -1.0 }, terminated }
    }

    fn observe_shared(&self, s: &Self::State, t: &AcrobotTrig) -> Self::Obs {
        [t.cos1, t.sin1, t.cos2, t.sin2, s[2], s[3]].map(|v| v as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_shifts_by_two_pi_as_gymnasium_and_gives_up_on_angles_beyond_meaning() {
        let diff = PI - (-PI);
        assert_eq!(wrap(7.0).to_bits(), (7.0 - diff).to_bits());
        assert_eq!(wrap(-20.0).to_bits(), (-20.0 + diff + diff + diff).to_bits());
        assert_eq!(wrap(PI), PI);
        // Gymnasium's loop never ends on these (x - 2 pi == x); ours stops at once.
        assert!(wrap(1e300).is_nan() && wrap(-1e20).is_nan());
        assert!(wrap(diff * (MAX_WRAPS as f64 - 1.0)).is_finite());
    }
}
