//! Acrobot, Gymnasium's `Acrobot-v1` with its "book" dynamics, ported in the same operation
//! order (but for its trigonometry: see `derivatives`) so that it agrees with Gymnasium to
//! about 1e-14 per step.

use super::{Environment, Step, StepError, discounted_walk};
use crate::rng;
use core::f64::consts::PI;
use core::fmt;
use libm::{cos, sin};
use rand_core::RngCore;

/// Largest |ω1| (rad/s).
pub const MAX_VELOCITY_1: f64 = 4.0 * PI;
/// Largest |ω2| (rad/s).
pub const MAX_VELOCITY_2: f64 = 9.0 * PI;
/// Integration step (s); one RK4 step per environment step.
const DT: f64 = 0.2;
/// Torque of actions 0, 1, 2.
const TORQUES: [f64; 3] = [-1.0, 0.0, 1.0];
/// The action that applies no torque.
pub const ZERO_TORQUE: usize = 1;
const _: () = assert!(TORQUES[ZERO_TORQUE] == 0.0);

const MASS_1: f64 = 1.0;
const MASS_2: f64 = 1.0;
const LENGTH_1: f64 = 1.0;
const COM_1: f64 = 0.5;
const COM_2: f64 = 0.5;
const INERTIA_1: f64 = 1.0;
const INERTIA_2: f64 = 1.0;
const GRAVITY: f64 = 9.8;

/// The state of the [`Acrobot`]: two angles and two angular velocities.
///
/// A *valid* state has finite fields, both angles in [−π, π], |ω1| ≤ 4π and |ω2| ≤ 9π. The
/// fields are public so tests can put the pendulum anywhere; [`Acrobot::step`] refuses invalid
/// states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcrobotState {
    /// Angle of the first link from hanging straight down (rad).
    pub theta1: f64,
    /// Angle of the second link relative to the first (rad).
    pub theta2: f64,
    /// Angular velocity of the first link (rad/s).
    pub omega1: f64,
    /// Angular velocity of the second link (rad/s).
    pub omega2: f64,
}

impl AcrobotState {
    /// A state from its four numbers, if they form a valid state.
    ///
    /// # Errors
    ///
    /// [`StepError::InvalidState`] when a value is not finite or out of its bounds.
    ///
    /// ```
    /// use tinyrl::env::AcrobotState;
    /// assert!(AcrobotState::new(0.0, 0.0, 1.0, -1.0).is_ok());
    /// assert!(AcrobotState::new(4.0, 0.0, 0.0, 0.0).is_err());
    /// assert!(AcrobotState::new(f64::NAN, 0.0, 0.0, 0.0).is_err());
    /// ```
    pub fn new(theta1: f64, theta2: f64, omega1: f64, omega2: f64) -> Result<Self, StepError> {
        let state = Self {
            theta1,
            theta2,
            omega1,
            omega2,
        };
        if state.is_valid() {
            Ok(state)
        } else {
            Err(StepError::InvalidState)
        }
    }

    /// Whether every value is finite and inside its bounds.
    pub fn is_valid(&self) -> bool {
        // Written as range checks, so NaN fails them.
        (-PI..=PI).contains(&self.theta1)
            && (-PI..=PI).contains(&self.theta2)
            && (-MAX_VELOCITY_1..=MAX_VELOCITY_1).contains(&self.omega1)
            && (-MAX_VELOCITY_2..=MAX_VELOCITY_2).contains(&self.omega2)
    }

    /// Gymnasium's observation `[cos θ1, sin θ1, cos θ2, sin θ2, ω1, ω2]` (in `f64`;
    /// Gymnasium rounds it to `f32`).
    ///
    /// ```
    /// use tinyrl::env::AcrobotState;
    /// let obs = AcrobotState::new(0.0, 0.0, 0.5, 0.25).unwrap().observation();
    /// assert_eq!(obs, [1.0, 0.0, 1.0, 0.0, 0.5, 0.25]);
    /// ```
    pub fn observation(&self) -> [f64; 6] {
        [
            cos(self.theta1),
            sin(self.theta1),
            cos(self.theta2),
            sin(self.theta2),
            self.omega1,
            self.omega2,
        ]
    }

    /// Height of the tip above the pivot, in link lengths: `−cos θ1 − cos(θ1 + θ2)`, with
    /// `cos(θ1 + θ2)` expanded over the two angles' sines and cosines, which the next step's
    /// dynamics reuse. The episode terminates when it exceeds 1.
    pub fn tip_height(&self) -> f64 {
        Trig::of(self).tip_height()
    }

    /// The pendulum's mechanical energy (kinetic plus potential, potential 0 at the pivot),
    /// from the same masses, lengths and inertias as the dynamics. It rises as the swing
    /// grows, which makes it a useful leaf heuristic for planning.
    pub fn energy(&self) -> f64 {
        let (t1, t2, w1, w2) = (self.theta1, self.theta2, self.omega1, self.omega2);
        let d1 = MASS_1 * COM_1 * COM_1
            + MASS_2 * (LENGTH_1 * LENGTH_1 + COM_2 * COM_2 + 2.0 * LENGTH_1 * COM_2 * cos(t2))
            + INERTIA_1
            + INERTIA_2;
        let d2 = MASS_2 * (COM_2 * COM_2 + LENGTH_1 * COM_2 * cos(t2)) + INERTIA_2;
        let d3 = MASS_2 * COM_2 * COM_2 + INERTIA_2;
        let kinetic = 0.5 * (d1 * w1 * w1 + 2.0 * d2 * w1 * w2 + d3 * w2 * w2);
        let potential = -(MASS_1 * COM_1 + MASS_2 * LENGTH_1) * GRAVITY * cos(t1)
            - MASS_2 * COM_2 * GRAVITY * cos(t1 + t2);
        kinetic + potential
    }
}

impl fmt::Display for AcrobotState {
    /// The four numbers, comma-separated, each printed so that it parses back to the same
    /// `f64`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:?},{:?},{:?},{:?}",
            self.theta1, self.theta2, self.omega1, self.omega2
        )
    }
}

/// **Acrobot** (Gymnasium `Acrobot-v1`, "book" dynamics; Sutton & Barto §11.3).
///
/// Two links hang from a fixed pivot; the agent applies torque at the joint between them and
/// must swing the tip of the second link above the height of one link over the pivot.
///
/// - **Action space**: 3 — torque −1, 0, +1 (N·m) on the joint between the links.
/// - **Observation**: [`AcrobotState::observation`], `[cos θ1, sin θ1, cos θ2, sin θ2, ω1, ω2]`;
///   the state itself is [`AcrobotState`].
/// - **Dynamics**: links of length 1, mass 1, centre of mass 0.5, moment of inertia 1;
///   g = 9.8. One classic RK4 step of 0.2 s with the torque held, then θ1, θ2 wrapped into
///   [−π, π] and ω1 clipped to ±4π, ω2 to ±9π. Deterministic: `step` draws nothing from the
///   generator.
/// - **Rewards**: −1 per step, 0 on the step that terminates.
/// - **Starting state**: each of θ1, θ2, ω1, ω2 uniform in [−0.1, 0.1).
/// - **Episode end**: terminates when [`AcrobotState::tip_height`] > 1 on the new state;
///   truncated after 500 steps.
/// - **Version history**: v1 as in Gymnasium 1.x. Checked step by step against trajectories
///   generated from Gymnasium, including states at the velocity bounds and near ±π.
///
/// ```
/// use tinyrl::env::{Acrobot, AcrobotState, Environment};
/// let acrobot = Acrobot::default();
/// let mut rng = tinyrl::rng::seeded(0);
/// let start = acrobot.initial_state(&mut rng);
/// let step = acrobot.step(&start, 2, &mut rng).unwrap();
/// assert_eq!(step.reward, -1.0);
/// assert!(step.state.is_valid());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Acrobot {
    /// Episode length after which [`crate::env::Episode`] truncates (500 in Gymnasium).
    pub time_limit: u32,
}

impl Default for Acrobot {
    fn default() -> Self {
        Self { time_limit: 500 }
    }
}

/// `(θ1, θ2, ω1, ω2, torque)`: the state augmented with the held torque, as RK4 integrates it.
type Augmented = [f64; 5];

/// The sines and cosines of a state's two angles, from one `sincos` each (the same values
/// as `sin` and `cos`: see the test `sincos_is_sin_and_cos`).
#[derive(Clone, Copy, Debug)]
struct Trig {
    sin1: f64,
    cos1: f64,
    sin2: f64,
    cos2: f64,
}

impl Trig {
    /// The trigonometry of `(θ1, θ2)`.
    fn angles(theta1: f64, theta2: f64) -> Self {
        let ((sin1, cos1), (sin2, cos2)) = (libm::sincos(theta1), libm::sincos(theta2));
        Self {
            sin1,
            cos1,
            sin2,
            cos2,
        }
    }

    fn of(s: &AcrobotState) -> Self {
        Self::angles(s.theta1, s.theta2)
    }

    /// `sin(θ1 + θ2)`, by the angle sum.
    fn sin12(&self) -> f64 {
        self.sin1 * self.cos2 + self.cos1 * self.sin2
    }

    /// [`AcrobotState::tip_height`]: `−cos θ1 − cos(θ1 + θ2)`, the second by the angle sum.
    fn tip_height(&self) -> f64 {
        -self.cos1 - (self.cos1 * self.cos2 - self.sin1 * self.sin2)
    }
}

/// Time derivative of the augmented state `s`, whose angles' trigonometry is `t`, under the
/// book dynamics in Gymnasium's operation order. Gymnasium's `cos(θ1 − π/2)` and
/// `cos(θ1 + θ2 − π/2)` are `sin θ1` and `sin(θ1 + θ2)` here, so that two `sincos` per stage
/// are all its trigonometry (it calls `cos` and `sin` seven times); they differ from
/// Gymnasium's by rounding only (the fixture test checks every step to 1e-12).
fn derivatives(s: &Augmented, t: &Trig) -> Augmented {
    let (dtheta1, dtheta2, torque) = (s[2], s[3], s[4]);
    let (m1, m2, l1, lc1, lc2, i1, i2, g) = (
        MASS_1, MASS_2, LENGTH_1, COM_1, COM_2, INERTIA_1, INERTIA_2, GRAVITY,
    );
    let (sin2, cos2) = (t.sin2, t.cos2);
    let d1 = m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * cos2) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * cos2) + i2;
    let phi2 = m2 * lc2 * g * t.sin12();
    let phi1 = -m2 * l1 * lc2 * (dtheta2 * dtheta2) * sin2
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin2
        + (m1 * lc1 + m2 * l1) * g * t.sin1
        + phi2;
    let ddtheta2 = (torque + d2 / d1 * phi1 - m2 * l1 * lc2 * (dtheta1 * dtheta1) * sin2 - phi2)
        / (m2 * (lc2 * lc2) + i2 - (d2 * d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]
}

/// [`derivatives`] at `y`, with its own trigonometry.
fn derivatives_at(y: &Augmented) -> Augmented {
    derivatives(y, &Trig::angles(y[0], y[1]))
}

/// `y + h·k`, element-wise.
fn offset(y: &Augmented, h: f64, k: &Augmented) -> Augmented {
    core::array::from_fn(|i| y[i] + h * k[i])
}

/// One classic Runge–Kutta step of length [`DT`] from `y`, whose angles' trigonometry is `t`.
fn rk4(y: &Augmented, t: &Trig) -> Augmented {
    let half = DT / 2.0;
    let k1 = derivatives(y, t);
    let k2 = derivatives_at(&offset(y, half, &k1));
    let k3 = derivatives_at(&offset(y, half, &k2));
    let k4 = derivatives_at(&offset(y, DT, &k3));
    core::array::from_fn(|i| y[i] + DT / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Wraps an angle into [−π, π] by whole turns, as Gymnasium does (repeated subtraction, not a
/// remainder, so ±π stay as they are). From a valid state an RK4 step moves an angle by less
/// than a few turns; the loop bound only guards against non-finite input.
fn wrap(mut x: f64) -> f64 {
    let turn = 2.0 * PI;
    for _ in 0..64 {
        if x > PI {
            x -= turn;
        } else if x < -PI {
            x += turn;
        } else {
            break;
        }
    }
    x
}

impl Environment for Acrobot {
    type State = AcrobotState;

    fn num_actions(&self) -> usize {
        3
    }

    /// Draws four `f64`, in the order θ1, θ2, ω1, ω2.
    fn initial_state<R: RngCore + ?Sized>(&self, rng: &mut R) -> AcrobotState {
        let mut draw = || -0.1 + 0.2 * rng::uniform_f64(rng);
        let (theta1, theta2, omega1, omega2) = (draw(), draw(), draw(), draw());
        AcrobotState {
            theta1,
            theta2,
            omega1,
            omega2,
        }
    }

    fn is_terminal(&self, state: &AcrobotState) -> bool {
        state.tip_height() > 1.0
    }

    fn step<R: RngCore + ?Sized>(
        &self,
        state: &AcrobotState,
        action: usize,
        _rng: &mut R,
    ) -> Result<Step<AcrobotState>, StepError> {
        let torque = torque(action)?;
        if !state.is_valid() {
            return Err(StepError::InvalidState);
        }
        let trig = Trig::of(state);
        if trig.tip_height() > 1.0 {
            return Err(StepError::TerminalState);
        }
        Ok(advance(state, torque, &trig).0)
    }

    fn time_limit(&self) -> u32 {
        self.time_limit
    }

    /// Skips the validity and terminal checks of a reached state.
    fn step_f32_from<R: RngCore + ?Sized>(
        &self,
        state: &AcrobotState,
        action: usize,
        reached: bool,
        rng: &mut R,
    ) -> Result<Step<AcrobotState, f32>, StepError> {
        if !reached {
            return self.step_f32(state, action, rng);
        }
        let torque = torque(action)?;
        Ok(advance(state, torque, &Trig::of(state)).0.to_f32())
    }

    /// The default walk, without asking whether each state it reaches is terminal: the step
    /// into it has said so already from the state's trigonometry, which the walk then carries
    /// into the step from it (two of a step's ten `sincos`). Only the start is checked for
    /// validity: `advance` from a valid state reaches a valid one (angles wrapped, velocities
    /// clipped, finite dynamics). The draws and the bits are the default's.
    fn random_return<R: RngCore + ?Sized>(
        &self,
        state: &AcrobotState,
        steps: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        if steps == 0 {
            return Ok(0.0);
        }
        let trig = Trig::of(state);
        if trig.tip_height() > 1.0 {
            return Ok(0.0);
        }
        if !state.is_valid() {
            // The default's walk draws the action before its step refuses the state.
            rng::below(rng, 3);
            return Err(StepError::InvalidState);
        }
        discounted_walk((*state, trig), steps, gamma, |(s, trig)| {
            let torque = TORQUES[rng::below(&mut *rng, 3) as usize % 3];
            let (step, next) = advance(s, torque, trig);
            Ok(Step {
                state: (step.state, next),
                reward: step.reward,
                terminated: step.terminated,
            })
        })
    }
}

/// The torque of `action`, or the error that names the actions there are.
fn torque(action: usize) -> Result<f64, StepError> {
    TORQUES
        .get(action)
        .copied()
        .ok_or(StepError::InvalidAction { action, actions: 3 })
}

/// One step from a valid, non-terminal state `s` (its angles' trigonometry `t`) under
/// `torque`: RK4, then the angles wrapped and the velocities clipped; terminated when the new
/// state is. Also returns the new state's trigonometry, for a step from it.
fn advance(s: &AcrobotState, torque: f64, t: &Trig) -> (Step<AcrobotState>, Trig) {
    let next = rk4(&[s.theta1, s.theta2, s.omega1, s.omega2, torque], t);
    let next = AcrobotState {
        theta1: wrap(next[0]),
        theta2: wrap(next[1]),
        omega1: next[2].clamp(-MAX_VELOCITY_1, MAX_VELOCITY_1),
        omega2: next[3].clamp(-MAX_VELOCITY_2, MAX_VELOCITY_2),
    };
    let trig = Trig::of(&next);
    let terminated = trig.tip_height() > 1.0;
    let step = Step {
        state: next,
        reward: if terminated { 0.0 } else { -1.0 },
        terminated,
    };
    (step, trig)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_pi_and_folds_beyond_it() {
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), -PI);
        assert!((wrap(PI + 0.5) - (0.5 - PI)).abs() < 1e-15);
        assert!((wrap(-PI - 0.5) - (PI - 0.5)).abs() < 1e-15);
    }

    #[test]
    fn sincos_is_sin_and_cos() {
        // RK4's intermediate angles can leave [−π, π] by a few turns.
        for i in -100_000..=100_000 {
            let x = f64::from(i) * (4.0 * PI / 100_000.0);
            let (s, c) = libm::sincos(x);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (sin(x).to_bits(), cos(x).to_bits()),
                "{x}"
            );
        }
    }

    #[test]
    fn hanging_still_is_an_equilibrium() {
        let rest = AcrobotState::new(0.0, 0.0, 0.0, 0.0).unwrap();
        let step = Acrobot::default()
            .step(&rest, 1, &mut crate::rng::seeded(0))
            .unwrap();
        // cos(−π/2) is 6e-17, not 0, in floating point (in Gymnasium too): nearly still.
        let s = step.state;
        for x in [s.theta1, s.theta2, s.omega1, s.omega2] {
            assert!(x.abs() < 1e-15, "{s:?}");
        }
    }

    #[test]
    fn energy_is_lowest_hanging_down() {
        let rest = AcrobotState::new(0.0, 0.0, 0.0, 0.0).unwrap();
        assert!((rest.energy() - -(1.5 + 0.5) * 9.8).abs() < 1e-12);
        let up = AcrobotState::new(PI, 0.0, 0.0, 0.0).unwrap();
        assert!(up.energy() > rest.energy());
    }
}
