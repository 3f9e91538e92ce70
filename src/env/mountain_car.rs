//! MountainCar-v0 and MountainCarContinuous-v0 (Gymnasium 1.x), reproduced operation for
//! operation.
//!
//! The discrete version computes in float64 throughout and clips with `np.clip`. The continuous
//! one is subtler, and every subtlety changes bits:
//! - its state is stored as a float32 array after every step, while the reset state is float64;
//! - under NumPy 2's promotion rules (NEP 50) a float32 scalar combined with a Python float stays
//!   float32 (the Python float is rounded to float32 first, comparisons included), while float32
//!   with float64 becomes float64. So the first step computes mostly in float64 and later steps
//!   mostly in float32, except where a clip has replaced a value by a Python float;
//! - the action is the float32 of the action space, clipped to `[-1, 1]` with Python's `min` and
//!   `max` for the force, while the reward's `math.pow(action, 2)` uses the unclipped action.
//!
//! [`Num`] carries each intermediate value with its NumPy type so that the code reads as
//! Gymnasium's does. Not here: the time limit (the episode runner applies it) and rendering.

use super::params::physical_params;
use super::{ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Transition};
use crate::rng::Uniform;
use crate::vecmath::pymath::{np_clip, py_square};

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;

physical_params! {
    /// MountainCar-v0's constants, named as Gymnasium's attributes.
    pub struct MountainCarParams for "mountaincar" {
        /// Velocity change of a push (action 0 pushes left, 2 right, 1 not at all).
        force in [1e-5, 0.1] = 0.001,
        /// Strength of the hill's pull.
        gravity in [1e-5, 0.1] = 0.0025,
        /// The velocity is clipped to `[-max_speed, max_speed]`.
        max_speed in [0.001, 1.0] = 0.07,
        /// The episode ends once the position reaches this...
        goal_position in [-1.2, 0.6] = 0.5,
        /// ...with at least this velocity.
        goal_velocity in [-1.0, 1.0] = 0.0,
    }
}

physical_params! {
    /// MountainCarContinuous-v0's constants, named as Gymnasium's attributes.
    pub struct MountainCarContinuousParams for "mountaincar_continuous" {
        /// Velocity change of a full push (the action, clipped to `[-1, 1]`, scales it).
        power in [1e-5, 0.1] = 0.0015,
        max_speed in [0.001, 1.0] = 0.07,
        goal_position in [-1.2, 0.6] = 0.45,
        goal_velocity in [-1.0, 1.0] = 0.0,
    }
}

/// The hill's reset: position uniform in `[-0.6, -0.4)`, at rest.
fn reset_values(rng: &mut impl Uniform) -> [f64; 2] {
    [rng.uniform(-0.6, -0.4), 0.0]
}

#[derive(Debug, Clone, PartialEq)]
pub struct MountainCar {
    params: MountainCarParams,
}

impl MountainCar {
    pub fn new(params: MountainCarParams) -> Self {
        Self { params }
    }

    pub fn params(&self) -> &MountainCarParams {
        &self.params
    }
}

impl Builtin for MountainCar {
    type Params = MountainCarParams;
    const SPEC: EnvSpec = EnvSpec {
        name: "mountaincar",
        gym_id: "MountainCar-v0",
        params: MountainCarParams::SPECS,
        // Ours, in the spirit of the paper's Table I: one constant changed per preset, every one
        // solvable within the time limit by pushing along the velocity.
        presets: &[
            ("A", &[("force", 0.001)]),
            ("B", &[("force", 0.0012)]),
            ("C", &[("gravity", 0.0022)]),
            ("D", &[("max_speed", 0.06)]),
        ],
        observation: &["position", "velocity"],
        state: &["position", "velocity"],
        actions: ActionSpace::Discrete(&["push left", "no push", "push right"]),
        time_limit: 200,
        render_fps: 30,
    };

    fn from_params(params: MountainCarParams) -> Self {
        Self::new(params)
    }

    fn physical_params(&self) -> &MountainCarParams {
        &self.params
    }
}

impl Dynamics for MountainCar {
    /// `[position, velocity]`, float64 as Gymnasium keeps them.
    type State = [f64; 2];
    type Obs = [f32; 2];
    type Action = u32;
    type Shared = ();
    const KIND: EnvKind = EnvKind::MountainCar;

    fn reset(&self, rng: &mut impl Uniform) -> Self::State {
        reset_values(rng)
    }

    fn shared(&self, _state: &Self::State) {}

    fn step_shared(&self, state: &mut Self::State, _shared: &(), action: u32) -> Transition {
        let p = &self.params;
        let [position, velocity] = *state;
        // `(action - 1) * force + math.cos(3 * position) * (-gravity)`, added to the velocity.
        let push = (action as f64 - 1.0) * p.force;
        let velocity = velocity + (push + (3.0 * position).cos() * (-p.gravity));
        let mut velocity = np_clip(velocity, -p.max_speed, p.max_speed);
        let position = np_clip(position + velocity, MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        *state = [position, velocity];
        let terminated = position >= p.goal_position && velocity >= p.goal_velocity;
        Transition { reward: -1.0, terminated }
    }

    fn observe_shared(&self, state: &Self::State, _shared: &()) -> Self::Obs {
        state.map(|v| v as f32)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct MountainCarContinuous {
    params: MountainCarContinuousParams,
}

impl MountainCarContinuous {
    pub fn new(params: MountainCarContinuousParams) -> Self {
        Self { params }
    }

    pub fn params(&self) -> &MountainCarContinuousParams {
        &self.params
    }
}

/// The continuous car's state, with the NumPy type Gymnasium holds it in: float64 after a
/// reset (or when set from outside), float32 after every step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarState {
    /// `[position, velocity]`.
    values: [f64; 2],
    float32: bool,
}

impl AsRef<[f64]> for CarState {
    fn as_ref(&self) -> &[f64] {
        &self.values
    }
}

impl AsMut<[f64]> for CarState {
    /// Writing the values from outside gives a float64 state, as assigning a float64 array does.
    fn as_mut(&mut self) -> &mut [f64] {
        self.float32 = false;
        &mut self.values
    }
}

/// A number as NumPy 2 types it: a float32 scalar, a float64 scalar, or a Python float, which is
/// weak and takes the type of a NumPy scalar it meets.
#[derive(Debug, Clone, Copy)]
enum Num {
    F32(f32),
    F64(f64),
    Py(f64),
}

impl Num {
    fn value(self) -> f64 {
        match self {
            Num::F32(x) => x as f64,
            Num::F64(x) | Num::Py(x) => x,
        }
    }

    /// `self op other` under NEP 50: float32 with a Python float rounds the Python float to
    /// float32 and computes in float32; float32 with float64 computes in float64.
    fn binary(self, other: Num, op64: fn(f64, f64) -> f64, op32: fn(f32, f32) -> f32) -> Num {
        match (self, other) {
            (Num::F32(a), Num::F32(b)) => Num::F32(op32(a, b)),
            (Num::F32(a), Num::Py(b)) => Num::F32(op32(a, b as f32)),
            (Num::Py(a), Num::F32(b)) => Num::F32(op32(a as f32, b)),
            (Num::Py(a), Num::Py(b)) => Num::Py(op64(a, b)),
            (a, b) => Num::F64(op64(a.value(), b.value())),
        }
    }

    fn add(self, other: Num) -> Num {
        self.binary(other, |a, b| a + b, |a, b| a + b)
    }

    fn sub(self, other: Num) -> Num {
        self.binary(other, |a, b| a - b, |a, b| a - b)
    }

    fn mul(self, other: Num) -> Num {
        self.binary(other, |a, b| a * b, |a, b| a * b)
    }

    /// The two values a comparison compares: in float32 for float32 against a Python float.
    fn compared(self, other: Num) -> (f64, f64) {
        match (self, other) {
            (Num::F32(a), Num::Py(b)) => (a as f64, b as f32 as f64),
            (Num::Py(a), Num::F32(b)) => (a as f32 as f64, b as f64),
            (a, b) => (a.value(), b.value()),
        }
    }

    fn gt(self, other: Num) -> bool {
        let (a, b) = self.compared(other);
        a > b
    }

    fn lt(self, other: Num) -> bool {
        let (a, b) = self.compared(other);
        a < b
    }

    fn ge(self, other: Num) -> bool {
        let (a, b) = self.compared(other);
        a >= b
    }

    fn eq(self, other: Num) -> bool {
        let (a, b) = self.compared(other);
        a == b
    }
}

impl Builtin for MountainCarContinuous {
    type Params = MountainCarContinuousParams;
    const SPEC: EnvSpec = EnvSpec {
        name: "mountaincar_continuous",
        gym_id: "MountainCarContinuous-v0",
        params: MountainCarContinuousParams::SPECS,
        // Ours, as for the discrete car.
        presets: &[
            ("A", &[("power", 0.0015)]),
            ("B", &[("power", 0.0018)]),
            ("C", &[("power", 0.0012)]),
            ("D", &[("max_speed", 0.06)]),
        ],
        observation: &["position", "velocity"],
        state: &["position", "velocity"],
        actions: ActionSpace::Continuous("force, taken as float32 and clipped to [-1, 1]"),
        time_limit: 999,
        render_fps: 30,
    };

    fn from_params(params: MountainCarContinuousParams) -> Self {
        Self::new(params)
    }

    fn physical_params(&self) -> &MountainCarContinuousParams {
        &self.params
    }
}

impl Dynamics for MountainCarContinuous {
    type State = CarState;
    type Obs = [f32; 2];
    /// The force as the policy gives it; the environment takes its float32 and clips that.
    type Action = f64;
    type Shared = ();
    const KIND: EnvKind = EnvKind::MountainCarContinuous;

    fn reset(&self, rng: &mut impl Uniform) -> Self::State {
        CarState { values: reset_values(rng), float32: false }
    }

    fn shared(&self, _state: &Self::State) {}

    fn step_shared(&self, state: &mut Self::State, _shared: &(), action: f64) -> Transition {
        use Num::{F32, F64, Py};
        let p = &self.params;
        let stored = |x: f64| if state.float32 { F32(x as f32) } else { F64(x) };
        let (mut position, mut velocity) = (stored(state.values[0]), stored(state.values[1]));
        let action = F32(action as f32);
        // `min(max(action[0], -1.0), 1.0)`: Python's max and min keep their first argument
        // unless the other compares greater (smaller), and then take the Python float.
        let force = if Py(-1.0).gt(action) { Py(-1.0) } else { action };
        let force = if Py(1.0).lt(force) { Py(1.0) } else { force };

        // `velocity += force * power - 0.0025 * math.cos(3 * position)`
        let angle = Num::mul(Py(3.0), position).value();
        let pull = Py(0.0025 * angle.cos());
        velocity = velocity.add(force.mul(Py(p.power)).sub(pull));
        if velocity.gt(Py(p.max_speed)) {
            velocity = Py(p.max_speed);
        }
        if velocity.lt(Py(-p.max_speed)) {
            velocity = Py(-p.max_speed);
        }
        position = position.add(velocity);
        if position.gt(Py(MAX_POSITION)) {
            position = Py(MAX_POSITION);
        }
        if position.lt(Py(MIN_POSITION)) {
            position = Py(MIN_POSITION);
        }
        if position.eq(Py(MIN_POSITION)) && velocity.lt(Py(0.0)) {
            velocity = Py(0.0);
        }
        let terminated = position.ge(Py(p.goal_position)) && velocity.ge(Py(p.goal_velocity));
        // `math.pow(action[0], 2) * 0.1` of the unclipped float32 action.
        let effort = py_square(action.value()) * 0.1;
        let reward = if terminated { 100.0 } else { 0.0 } - effort;
        // `np.array([position, velocity], dtype=np.float32)`
        *state = CarState {
            values: [position.value() as f32 as f64, velocity.value() as f32 as f64],
            float32: true,
        };
        Transition { reward, terminated }
    }

    fn observe_shared(&self, state: &Self::State, _shared: &()) -> Self::Obs {
        state.values.map(|v| v as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_continuous_state_turns_float32_after_its_first_step() {
        let env = MountainCarContinuous::new(MountainCarContinuousParams::default());
        let mut state = CarState { values: [-0.5234567890123, 0.0], float32: false };
        env.step(&mut state, 0.3);
        assert!(state.float32);
        assert!(state.values.iter().all(|&v| v == v as f32 as f64), "{state:?}");
        state.as_mut()[0] = -0.5;
        assert!(!state.float32, "a state written from outside is float64");
    }

    #[test]
    fn the_left_wall_stops_the_car() {
        let env = MountainCar::new(MountainCarParams::default());
        let mut state = [-1.19, -0.05];
        env.step(&mut state, 0);
        assert_eq!(state, [MIN_POSITION, 0.0]);
    }
}
