//! Acrobot-v1 (Gymnasium 1.x), `book` dynamics, one RK4 step per action, reproduced operation
//! for operation (including libm `pow` for every `**2`).
//!
//! Not here: the time limit (the episode runner applies it), torque noise (off in Gymnasium's
//! default) and rendering.

use std::f64::consts::PI;

use super::params::physical_params;
use super::pymath::py_square;
use super::{Dynamics, EnvKind, Transition};
use crate::rng::{Rng, uniform};

physical_params! {
    /// Acrobot's constants, named as Gymnasium's class attributes in lower case.
    pub struct AcrobotParams for "acrobot" {
        /// Sets LINK_LENGTH_1 and LINK_LENGTH_2, as the paper's variants do; only the first
        /// enters the dynamics.
        link_length = 1.0,
        link_mass_1 = 1.0,
        link_mass_2 = 1.0,
        /// Position of each link's centre of mass.
        link_com_pos_1 = 0.5,
        link_com_pos_2 = 0.5,
        /// Moment of inertia of both links.
        link_moi = 1.0,
        /// Integration time step in seconds.
        dt = 0.2,
        max_vel_1 = 4.0 * PI,
        max_vel_2 = 9.0 * PI,
    }
}

const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
const GRAVITY: f64 = 9.8;

#[derive(Debug, Clone, PartialEq)]
pub struct Acrobot {
    params: AcrobotParams,
}

impl Acrobot {
    pub fn new(params: AcrobotParams) -> Self {
        Self { params }
    }

    pub fn params(&self) -> &AcrobotParams {
        &self.params
    }

    /// `_dsdt` of the state augmented with the torque as a fifth component.
    fn derivatives(&self, s: &[f64; 5]) -> [f64; 5] {
        let p = &self.params;
        let (m1, m2, l1) = (p.link_mass_1, p.link_mass_2, p.link_length);
        let (lc1, lc2, i1, i2, g) = (p.link_com_pos_1, p.link_com_pos_2, p.link_moi, p.link_moi, GRAVITY);
        let [theta1, theta2, dtheta1, dtheta2, a] = *s;
        let cos_theta2 = theta2.cos();
        let sin_theta2 = theta2.sin();
        let d1 = m1 * py_square(lc1)
            + m2 * (py_square(l1) + py_square(lc2) + 2.0 * l1 * lc2 * cos_theta2)
            + i1
            + i2;
        let d2 = m2 * (py_square(lc2) + l1 * lc2 * cos_theta2) + i2;
        let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
        let phi1 = -m2 * l1 * lc2 * py_square(dtheta2) * sin_theta2
            - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin_theta2
            + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
            + phi2;
        let ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * py_square(dtheta1) * sin_theta2 - phi2)
            / (m2 * py_square(lc2) + i2 - py_square(d2) / d1);
        let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]
    }

    /// Gymnasium's `rk4` over `t = [0, dt]`: a single classical Runge-Kutta step.
    fn rk4(&self, y0: [f64; 5]) -> [f64; 5] {
        let dt = self.params.dt;
        let dt2 = dt / 2.0;
        let along = |k: &[f64; 5], h: f64| std::array::from_fn(|i| y0[i] + h * k[i]);
        let k1 = self.derivatives(&y0);
        let k2 = self.derivatives(&along(&k1, dt2));
        let k3 = self.derivatives(&along(&k2, dt2));
        let k4 = self.derivatives(&along(&k3, dt));
        std::array::from_fn(|i| y0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }
}

/// Gymnasium's `wrap(x, -pi, pi)`: repeated shifts by 2 pi, not a modulo.
fn wrap(mut x: f64) -> f64 {
    let diff = PI - (-PI);
    while x > PI {
        x -= diff;
    }
    while x < -PI {
        x += diff;
    }
    x
}

/// Gymnasium's `bound(x, -max, max)`: Python's `min(max(x, -max), max)`.
fn bound(x: f64, max: f64) -> f64 {
    let x = if -max > x { -max } else { x };
    if max < x { max } else { x }
}

impl Dynamics for Acrobot {
    /// `[theta1, theta2, dtheta1, dtheta2]`.
    type State = [f64; 4];
    /// `[cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2]`.
    type Obs = [f32; 6];
    /// 0, 1, 2: torque -1, 0, +1 on the joint between the links.
    type Action = u32;
    const KIND: EnvKind = EnvKind::Acrobot;

    fn reset(&self, rng: &mut Rng) -> Self::State {
        // Gymnasium stores the reset state as float32.
        std::array::from_fn(|_| uniform(rng, -0.1, 0.1) as f32 as f64)
    }

    fn step(&self, state: &mut Self::State, action: u32) -> Transition {
        let [t1, t2, v1, v2] = *state;
        let ns = self.rk4([t1, t2, v1, v2, AVAIL_TORQUE[action as usize]]);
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

    fn observe(&self, s: &Self::State) -> Self::Obs {
        [s[0].cos(), s[0].sin(), s[1].cos(), s[1].sin(), s[2], s[3]].map(|v| v as f32)
    }
}
