//! CartPole-v1 (Gymnasium 1.x), explicit Euler, reproduced operation for operation.
//!
//! Not here: the time limit (the episode runner applies it) and rendering.

use super::params::physical_params;
use super::{
    ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Physics, Transition, step_each, step_then_trig,
};
use crate::rng::Uniform;

physical_params! {
    /// CartPole's constants, named as Gymnasium's attributes.
    pub struct CartPoleParams for "cartpole" {
        /// Half the pole's length (the paper's variants change this).
        length in [0.01, 100.0] = 0.5,
        gravity in [0.01, 1000.0] = 9.8,
        masscart in [0.001, 1000.0] = 1.0,
        masspole in [0.001, 1000.0] = 0.1,
        force_mag in [0.001, 10000.0] = 10.0,
        /// Seconds between state updates.
        tau in [1e-5, 1.0] = 0.02,
        x_threshold in [0.01, 1000.0] = 2.4,
        /// Gymnasium writes `12 * 2 * pi / 360`, which differs from `radians(12)` in the last bit.
        theta_threshold_radians in [0.001, std::f64::consts::PI] = 12.0 * 2.0 * std::f64::consts::PI / 360.0,
    }
}

/// The dynamics, with the constants Gymnasium derives once at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct CartPole {
    params: CartPoleParams,
    total_mass: f64,
    polemass_length: f64,
}

impl CartPole {
    pub fn new(params: CartPoleParams) -> Self {
        Self {
            params,
            total_mass: params.masspole + params.masscart,
            polemass_length: params.masspole * params.length,
        }
    }

    pub fn params(&self) -> &CartPoleParams {
        &self.params
    }

    /// `masspole * length`, derived once as Gymnasium does.
    pub fn polemass_length(&self) -> f64 {
        self.polemass_length
    }

    /// `masspole + masscart`.
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
}

impl Builtin for CartPole {
    type Params = CartPoleParams;
    const SPEC: EnvSpec = EnvSpec {
        name: "cartpole",
        gym_id: "CartPole-v1",
        params: CartPoleParams::SPECS,
        // Table I of the paper: the pole's half length.
        presets: &[
            ("A", &[("length", 0.5)]),
            ("B", &[("length", 0.6)]),
            ("C", &[("length", 0.7)]),
            ("D", &[("length", 0.4)]),
        ],
        observation: &["x", "x_dot", "theta", "theta_dot"],
        state: &["x", "x_dot", "theta", "theta_dot"],
        actions: ActionSpace::Discrete(&["push left", "push right"]),
        time_limit: 500,
        render_fps: 50,
    };

    fn from_params(params: CartPoleParams) -> Self {
        Self::new(params)
    }

    fn physical_params(&self) -> &CartPoleParams {
        &self.params
    }
}

/// `cos` and `sin` of the pole's angle.
#[derive(Debug, Clone, Copy)]
pub struct CartPoleTrig {
    cos: f64,
    sin: f64,
}

impl Dynamics for CartPole {
    /// `[x, x_dot, theta, theta_dot]`.
    type State = [f64; 4];
    type Obs = [f32; 4];
    /// 0 pushes left, 1 pushes right.
    type Action = u32;
    /// `cos` and `sin` of the pole's angle, which the step needs.
    type Shared = CartPoleTrig;
    const KIND: EnvKind = EnvKind::CartPole;

    fn reset(&self, rng: &mut impl Uniform) -> Self::State {
        std::array::from_fn(|_| rng.uniform(-0.05, 0.05))
    }

    fn shared(&self, state: &Self::State) -> CartPoleTrig {
        CartPoleTrig { cos: state[2].cos(), sin: state[2].sin() }
    }

    fn step_shared(&self, state: &mut Self::State, trig: &CartPoleTrig, action: u32) -> Transition {
        let p = &self.params;
        let [x, x_dot, theta, theta_dot] = *state;
        let force = if action == 1 { p.force_mag } else { -p.force_mag };
        let CartPoleTrig { cos: costheta, sin: sintheta } = *trig;
        // np.square is an exact multiply, unlike `**2`.
        let temp = (force + self.polemass_length * (theta_dot * theta_dot) * sintheta) / self.total_mass;
        let thetaacc = (p.gravity * sintheta - costheta * temp)
            / (p.length * (4.0 / 3.0 - p.masspole * (costheta * costheta) / self.total_mass));
        let xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass;
        let next = [
            x + p.tau * x_dot,
            x_dot + p.tau * xacc,
            theta + p.tau * theta_dot,
            theta_dot + p.tau * thetaacc,
        ];
        *state = next;
        let terminated = next[0] < -p.x_threshold
            || next[0] > p.x_threshold
            || next[2] < -p.theta_threshold_radians
            || next[2] > p.theta_threshold_radians;
        // Gymnasium pays 1 on every step, the terminating one included.
        Transition { reward: 1.0, terminated }
    }

    fn step_group(
        &self,
        group: &mut [(Self::State, CartPoleTrig)],
        actions: &[u32],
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
                |s| s[2],
                |cos, sin| CartPoleTrig { cos, sin },
            ),
            Physics::Libm => step_each(self, group, actions, out),
        }
    }

    fn observe_shared(&self, state: &Self::State, _trig: &CartPoleTrig) -> Self::Obs {
        state.map(|v| v as f32)
    }
}
