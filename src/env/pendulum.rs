//! Pendulum-v1 (Gymnasium 1.x), reproduced operation for operation: the torque is clipped first,
//! the cost uses the pre-step (normalised) angle, the pre-step velocity and the clipped torque,
//! the velocity is clipped to `max_speed`, and the angle itself is never wrapped.
//!
//! Not here: the time limit (the episode runner applies it) and rendering.

use std::f64::consts::PI;

use super::params::physical_params;
use super::pymath::{np_clip, py_mod, py_square};
use super::{
    ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Physics, Transition, step_each, step_then_trig,
};
use crate::rng::{Rng, uniform};

physical_params! {
    /// Pendulum's constants, named as Gymnasium's attributes.
    pub struct PendulumParams for "pendulum" {
        max_speed in [0.01, 1000.0] = 8.0,
        max_torque in [0.01, 1000.0] = 2.0,
        /// Gravity (Gymnasium's constructor argument `g`).
        g in [0.01, 1000.0] = 10.0,
        m in [0.01, 1000.0] = 1.0,
        l in [0.01, 100.0] = 1.0,
        dt in [1e-4, 1.0] = 0.05,
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Pendulum {
    params: PendulumParams,
    /// `3 * g / (2 * l)`, evaluated as Python does, once.
    gravity_gain: f64,
    /// `3.0 / (m * l**2)`.
    torque_gain: f64,
}

impl Pendulum {
    pub fn new(params: PendulumParams) -> Self {
        let p = params;
        Self { params, gravity_gain: 3.0 * p.g / (2.0 * p.l), torque_gain: 3.0 / (p.m * py_square(p.l)) }
    }

    pub fn params(&self) -> &PendulumParams {
        &self.params
    }
}

/// Gymnasium's `angle_normalize`: into `[-pi, pi)` by a floored modulo.
fn angle_normalize(x: f64) -> f64 {
    py_mod(x + PI, 2.0 * PI) - PI
}

/// `(cos theta, sin theta)` of the state.
#[derive(Debug, Clone, Copy)]
pub struct PendulumTrig {
    cos: f64,
    sin: f64,
}

impl Builtin for Pendulum {
    type Params = PendulumParams;
    const SPEC: EnvSpec = EnvSpec {
        name: "pendulum",
        gym_id: "Pendulum-v1",
        params: PendulumParams::SPECS,
        // Table I of the paper: the speed limit and the largest torque.
        presets: &[
            ("A", &[("max_speed", 8.0), ("max_torque", 2.0)]),
            ("B", &[("max_speed", 6.0), ("max_torque", 2.0)]),
            ("C", &[("max_speed", 10.0), ("max_torque", 2.0)]),
            ("D", &[("max_speed", 8.0), ("max_torque", 2.5)]),
        ],
        observation: &["cos_theta", "sin_theta", "theta_dot"],
        state: &["theta", "theta_dot"],
        actions: ActionSpace::Continuous("torque, clipped to [-max_torque, max_torque]"),
        time_limit: 200,
        render_fps: 30,
    };

    fn from_params(params: PendulumParams) -> Self {
        Self::new(params)
    }

    fn physical_params(&self) -> &PendulumParams {
        &self.params
    }
}

impl Dynamics for Pendulum {
    /// `[theta, theta_dot]`; theta is not wrapped.
    type State = [f64; 2];
    /// `[cos theta, sin theta, theta_dot]`.
    type Obs = [f32; 3];
    /// The torque; clipped to `[-max_torque, max_torque]` by the environment.
    type Action = f64;
    type Shared = PendulumTrig;
    const KIND: EnvKind = EnvKind::Pendulum;

    fn reset(&self, rng: &mut Rng) -> Self::State {
        [uniform(rng, -PI, PI), uniform(rng, -1.0, 1.0)]
    }

    fn shared(&self, state: &Self::State) -> PendulumTrig {
        PendulumTrig { cos: state[0].cos(), sin: state[0].sin() }
    }

    fn step_shared(&self, state: &mut Self::State, trig: &PendulumTrig, torque: f64) -> Transition {
        let p = &self.params;
        let [th, thdot] = *state;
        let u = np_clip(torque, -p.max_torque, p.max_torque);
        let costs = py_square(angle_normalize(th)) + 0.1 * py_square(thdot) + 0.001 * py_square(u);
        let newthdot = thdot + (self.gravity_gain * trig.sin + self.torque_gain * u) * p.dt;
        let newthdot = np_clip(newthdot, -p.max_speed, p.max_speed);
        let newth = th + newthdot * p.dt;
        *state = [newth, newthdot];
        Transition { reward: -costs, terminated: false }
    }

    fn step_group(
        &self,
        group: &mut [(Self::State, PendulumTrig)],
        actions: &[f64],
        out: &mut [Transition],
        physics: Physics,
    ) {
        match physics {
            Physics::Lanes(lanes) => step_then_trig(
                self,
                group,
                actions,
                out,
                lanes,
                |s| s[0],
                |cos, sin| PendulumTrig { cos, sin },
            ),
            Physics::Libm => step_each(self, group, actions, out),
        }
    }

    fn observe_shared(&self, s: &Self::State, trig: &PendulumTrig) -> Self::Obs {
        [trig.cos, trig.sin, s[1]].map(|v| v as f32)
    }
}
