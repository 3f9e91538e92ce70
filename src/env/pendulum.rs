//! Pendulum-v1 (Gymnasium 1.x), reproduced operation for operation: the torque is clipped first,
//! the cost uses the pre-step (normalised) angle, the pre-step velocity and the clipped torque,
//! the velocity is clipped to `max_speed`, and the angle itself is never wrapped.
//!
//! Not here: the time limit (the episode runner applies it) and rendering.

use std::f64::consts::PI;

use super::params::physical_params;
use super::{ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Physics, Transition, step_each};
use crate::rng::Uniform;
use crate::vecmath::pymath::{libm_powf_2, np_clip, py_mod, py_square};
use crate::vecmath::{Real, Wide};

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
    /// One step's `(costs, new theta, new theta_dot)` from theta, theta_dot, the torque before
    /// clipping and `sin theta`; over one lane or several, the same operations.
    #[inline(always)]
    fn advance<R: Real>(&self, th: R, thdot: R, torque: R, sin: R) -> (R, R, R) {
        let p = &self.params;
        let k = R::splat;
        let u = torque.each(|v| np_clip(v, -p.max_torque, p.max_torque));
        // Gymnasium's `angle_normalize`: into [-pi, pi) by a floored modulo.
        let normalized = (th + k(PI)).py_mod(2.0 * PI) - k(PI);
        let costs = normalized.py_square() + k(0.1) * thdot.py_square() + k(0.001) * u.py_square();
        let newthdot = thdot + (k(self.gravity_gain) * sin + k(self.torque_gain) * u) * k(p.dt);
        let newthdot = newthdot.each(|v| np_clip(v, -p.max_speed, p.max_speed));
        let newth = th + newthdot * k(p.dt);
        (costs, newth, newthdot)
    }

    /// Up to [`GROUP`] episodes stepped together (a shorter group repeats its last lane), then
    /// the new angles' `cos` and `sin`: the operations of `step_shared` then `shared`.
    #[inline(always)]
    fn step_lanes(&self, group: &mut [([f64; 2], PendulumTrig)], actions: &[f64], out: &mut [Transition]) {
        let last = group.len() - 1;
        let (mut th, mut thdot, mut sin, mut torque) =
            ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
        for i in 0..GROUP {
            let ([t, tdot], trig) = &group[i.min(last)];
            (th[i], thdot[i], sin[i], torque[i]) = (*t, *tdot, trig.sin, actions[i.min(last)]);
        }
        let (costs, newth, newthdot) = self.advance(Wide(th), Wide(thdot), Wide(torque), Wide(sin));
        let (cos, sin) = newth.cos_sin();
        for (i, ((state, trig), transition)) in group.iter_mut().zip(out.iter_mut()).enumerate() {
            *state = [newth.0[i], newthdot.0[i]];
            *trig = PendulumTrig { cos: cos.0[i], sin: sin.0[i] };
            *transition = Transition { reward: -costs.0[i], terminated: false };
        }
    }

    /// [`Pendulum::step_lanes`] over a whole group, compiled for AVX2 and FMA (see
    /// `Acrobot::step_lanes_avx2`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_lanes_avx2(
        &self,
        group: &mut [([f64; 2], PendulumTrig)],
        actions: &[f64],
        out: &mut [Transition],
    ) {
        let chunks = group.chunks_mut(GROUP).zip(actions.chunks(GROUP)).zip(out.chunks_mut(GROUP));
        for ((group, actions), out) in chunks {
            self.step_lanes(group, actions, out);
        }
    }

    /// Gymnasium's step for a float32 torque, the dtype of its action space (what a vector
    /// env's caller sends): numpy keeps the torque's terms in float32, a Python float meeting a
    /// float32 scalar being cast to float32. So the clip, `0.001 * u**2` (numpy squares a
    /// float32 scalar with libm's `powf`) and `3 / (m * l**2) * u` are float32; the rest is
    /// `advance`'s float64, in its order.
    pub(crate) fn step_float32_torque(&self, state: &mut [f64; 2], torque: f32) -> Transition {
        let p = &self.params;
        let [th, thdot] = *state;
        let bound = p.max_torque as f32;
        let u = if torque < -bound {
            -bound
        } else if torque > bound {
            bound
        } else {
            torque
        };
        let normalized = py_mod(th + PI, 2.0 * PI) - PI;
        let costs = py_square(normalized) + 0.1 * py_square(thdot) + f64::from(0.001f32 * libm_powf_2(u));
        let pushed = f64::from(self.torque_gain as f32 * u);
        let newthdot =
            np_clip(thdot + (self.gravity_gain * th.sin() + pushed) * p.dt, -p.max_speed, p.max_speed);
        *state = [th + newthdot * p.dt, newthdot];
        Transition { reward: -costs, terminated: false }
    }

    pub fn new(params: PendulumParams) -> Self {
        let p = params;
        Self { params, gravity_gain: 3.0 * p.g / (2.0 * p.l), torque_gain: 3.0 / (p.m * py_square(p.l)) }
    }

    pub fn params(&self) -> &PendulumParams {
        &self.params
    }
}

/// Episodes stepped together on the lane path.
const GROUP: usize = 16;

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

    fn reset(&self, rng: &mut impl Uniform) -> Self::State {
        [rng.uniform(-PI, PI), rng.uniform(-1.0, 1.0)]
    }

    fn shared(&self, state: &Self::State) -> PendulumTrig {
        PendulumTrig { cos: state[0].cos(), sin: state[0].sin() }
    }

    fn step_shared(&self, state: &mut Self::State, trig: &PendulumTrig, torque: f64) -> Transition {
        let [th, thdot] = *state;
        let (costs, newth, newthdot) = self.advance(th, thdot, torque, trig.sin);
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
            // SAFETY: a `VectorLibm` (which `Physics::Lanes` holds) exists only once AVX2 and
            // FMA were detected.
            #[cfg(target_arch = "x86_64")]
            Physics::Lanes(_) => unsafe { self.step_lanes_avx2(group, actions, out) },
            #[cfg(not(target_arch = "x86_64"))]
            Physics::Lanes(_) => step_each(self, group, actions, out),
            Physics::Libm => step_each(self, group, actions, out),
        }
    }

    fn observe_shared(&self, s: &Self::State, trig: &PendulumTrig) -> Self::Obs {
        [trig.cos, trig.sin, s[1]].map(|v| v as f32)
    }
}
