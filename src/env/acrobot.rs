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
use super::{ActionSpace, Builtin, Dynamics, EnvKind, EnvSpec, Physics, Transition, step_each};
use crate::rng::Uniform;
use crate::vecmath::pymath::py_square;
use crate::vecmath::{Real, Wide};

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

    /// `_dsdt` of the state augmented with the torque `a`, given `(cos theta2, sin theta2)`;
    /// over one lane or four, the same operations.
    #[inline(always)]
    fn derivatives<R: Real>(&self, s: &[R; 4], a: R, (cos_theta2, sin_theta2): (R, R)) -> [R; 4] {
        let c = &self.c;
        let k = R::splat;
        let m2 = k(self.params.link_mass_2);
        let (i1, i2) = (k(self.params.link_moi), k(self.params.link_moi));
        let [theta1, theta2, dtheta1, dtheta2] = *s;
        let d1 = k(c.m1_lc1_sq) + m2 * (k(c.l1_sq_plus_lc2_sq) + k(c.two_l1_lc2) * cos_theta2) + i1 + i2;
        let d2 = m2 * (k(c.lc2_sq) + k(c.l1_lc2) * cos_theta2) + i2;
        let phi2 = k(c.m2_lc2_g) * (theta1 + theta2 - k(PI / 2.0)).cos();
        let phi1 = k(c.neg_m2_l1_lc2) * dtheta2.py_square() * sin_theta2
            - k(c.two_m2_l1_lc2) * dtheta2 * dtheta1 * sin_theta2
            + k(c.link1_gravity) * (theta1 - k(PI / 2.0)).cos()
            + phi2;
        let ddtheta2 = (a + d2 / d1 * phi1 - k(c.m2_l1_lc2) * dtheta1.py_square() * sin_theta2 - phi2)
            / (k(c.m2_lc2_sq_plus_i2) - d2.py_square() / d1);
        let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
        [dtheta1, dtheta2, ddtheta1, ddtheta2]
    }

    /// Gymnasium's `rk4` over `t = [0, dt]`: one classical Runge-Kutta step. The torque is
    /// the augmented state's fifth component, whose derivative is zero, so it stays `a`.
    /// `trig2` is `(cos, sin)` of `y0`'s second angle.
    #[inline(always)]
    fn rk4<R: Real>(&self, y0: [R; 4], a: R, trig2: (R, R)) -> [R; 4] {
        let dt = self.params.dt;
        let k1 = self.derivatives(&y0, a, trig2);
        let y = along(&y0, &k1, dt / 2.0);
        let k2 = self.derivatives(&y, a, y[1].cos_sin());
        let y = along(&y0, &k2, dt / 2.0);
        let k3 = self.derivatives(&y, a, y[1].cos_sin());
        let y = along(&y0, &k3, dt);
        let k4 = self.derivatives(&y, a, y[1].cos_sin());
        let two = R::splat(2.0);
        std::array::from_fn(|i| y0[i] + R::splat(dt / 6.0) * (k1[i] + two * k2[i] + two * k3[i] + k4[i]))
    }

    /// The state after `rk4`: angles wrapped, velocities bounded.
    fn settle(&self, ns: [f64; 4]) -> [f64; 4] {
        [wrap(ns[0]), wrap(ns[1]), bound(ns[2], self.params.max_vel_1), bound(ns[3], self.params.max_vel_2)]
    }

    /// Up to [`GROUP`] episodes stepped together (a shorter group repeats its last lane): the
    /// operations of `step_shared` then `shared` on each, lane by lane.
    #[inline(always)]
    fn step_lanes(&self, group: &mut [([f64; 4], AcrobotTrig)], actions: &[u32], out: &mut [Transition]) {
        let last = group.len() - 1;
        let mut y0 = [Wide([0.0; GROUP]); 4];
        let (mut cos2, mut sin2, mut torque) = ([0.0; GROUP], [0.0; GROUP], [0.0; GROUP]);
        for i in 0..GROUP {
            let (state, trig) = &group[i.min(last)];
            for (j, y) in y0.iter_mut().enumerate() {
                y.0[i] = state[j];
            }
            (cos2[i], sin2[i]) = (trig.cos2, trig.sin2);
            torque[i] = AVAIL_TORQUE[actions[i.min(last)] as usize];
        }
        let ns = self.rk4(y0, Wide(torque), (Wide(cos2), Wide(sin2)));
        let next: [[f64; 4]; GROUP] =
            std::array::from_fn(|i| self.settle([ns[0].0[i], ns[1].0[i], ns[2].0[i], ns[3].0[i]]));
        let (cos1, sin1) = Wide(next.map(|s| s[0])).cos_sin();
        let (cos2, sin2) = Wide(next.map(|s| s[1])).cos_sin();
        let cos12 = Wide(next.map(|s| s[1] + s[0])).cos();
        for (i, ((state, trig), transition)) in group.iter_mut().zip(out.iter_mut()).enumerate() {
            *state = next[i];
            *trig = AcrobotTrig { cos1: cos1.0[i], sin1: sin1.0[i], cos2: cos2.0[i], sin2: sin2.0[i] };
            let terminated = -cos1.0[i] - cos12.0[i] > 1.0;
            *transition = Transition { reward: if terminated { 0.0 } else { -1.0 }, terminated };
        }
    }

    /// [`Acrobot::step_lanes`] over a whole group, compiled for AVX2 and FMA so that the lane
    /// arithmetic is four lanes an instruction (Rust fuses no multiply and add on its own, so
    /// the bits are those of any instruction set).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_lanes_avx2(
        &self,
        group: &mut [([f64; 4], AcrobotTrig)],
        actions: &[u32],
        out: &mut [Transition],
    ) {
        let chunks = group.chunks_mut(GROUP).zip(actions.chunks(GROUP)).zip(out.chunks_mut(GROUP));
        for ((group, actions), out) in chunks {
            self.step_lanes(group, actions, out);
        }
    }
}

/// `y0 + h k`, component by component: the state at which RK4 takes its next slope.
#[inline(always)]
fn along<R: Real>(y0: &[R; 4], k: &[R; 4], h: f64) -> [R; 4] {
    std::array::from_fn(|i| y0[i] + R::splat(h) * k[i])
}

/// Episodes stepped together on the lane path: several groups of four, so that their
/// independent chains of operations overlap in the CPU.
const GROUP: usize = 16;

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

    fn reset(&self, rng: &mut impl Uniform) -> Self::State {
        // Gymnasium stores the reset state as float32.
        std::array::from_fn(|_| rng.uniform(-0.1, 0.1) as f32 as f64)
    }

    fn shared(&self, s: &Self::State) -> AcrobotTrig {
        AcrobotTrig { cos1: s[0].cos(), sin1: s[0].sin(), cos2: s[1].cos(), sin2: s[1].sin() }
    }

    fn step_shared(&self, state: &mut Self::State, trig: &AcrobotTrig, action: u32) -> Transition {
        let next = self.settle(self.rk4(*state, AVAIL_TORQUE[action as usize], (trig.cos2, trig.sin2)));
        *state = next;
        let terminated = -next[0].cos() - (next[1] + next[0]).cos() > 1.0;
        Transition { reward: if terminated { 0.0 } else { -1.0 }, terminated }
    }

    fn step_group(
        &self,
        group: &mut [(Self::State, AcrobotTrig)],
        actions: &[u32],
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

    fn observe_shared(&self, s: &Self::State, t: &AcrobotTrig) -> Self::Obs {
        [t.cos1, t.sin1, t.cos2, t.sin2, s[2], s[3]].map(|v| v as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{rng_for, uniform};

    #[test]
    fn lane_steps_give_the_bits_of_one_at_a_time_steps() {
        let Physics::Lanes(lanes) = Physics::best() else {
            eprintln!("no four-lane math on this machine: nothing to compare");
            return;
        };
        let mut rng = rng_for(17);
        for (variant, link_length) in [1.0, 1.6, 0.3].into_iter().enumerate() {
            let acrobot = Acrobot::new(AcrobotParams { link_length, ..AcrobotParams::default() });
            // Groups of every size up to two lane groups and a bit, from resets and from states
            // spread over the whole range (fast spins, angles near +-pi).
            for size in 1..=2 * GROUP + 3 {
                let mut reference: Vec<([f64; 4], AcrobotTrig)> = (0..size)
                    .map(|i| {
                        let state = if i % 2 == 0 {
                            acrobot.reset(&mut rng)
                        } else {
                            [
                                uniform(&mut rng, -PI, PI),
                                uniform(&mut rng, -PI, PI),
                                uniform(&mut rng, -12.0, 12.0),
                                uniform(&mut rng, -28.0, 28.0),
                            ]
                        };
                        (state, acrobot.shared(&state))
                    })
                    .collect();
                let mut group = reference.clone();
                for step in 0..40 {
                    let actions: Vec<u32> = (0..size).map(|i| ((i + step + variant) % 3) as u32).collect();
                    let mut want = vec![Transition { reward: 0.0, terminated: false }; size];
                    let mut got = want.clone();
                    step_each(&acrobot, &mut reference, &actions, &mut want);
                    acrobot.step_group(&mut group, &actions, &mut got, Physics::Lanes(lanes));
                    assert_eq!(want, got, "size {size}, step {step}");
                    for (r, g) in reference.iter().zip(&group) {
                        assert_eq!(r.0.map(f64::to_bits), g.0.map(f64::to_bits), "size {size}, step {step}");
                        let bits = |t: &AcrobotTrig| [t.cos1, t.sin1, t.cos2, t.sin2].map(f64::to_bits);
                        assert_eq!(bits(&r.1), bits(&g.1), "size {size}, step {step}");
                    }
                }
            }
        }
    }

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
