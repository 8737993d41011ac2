//! Acrobot properties: from any valid state, under any action sequence, the state stays
//! inside its bounds and the observation is well formed; invalid input is an error.

use core::f64::consts::PI;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use tinyrl::env::{Acrobot, AcrobotState, Environment, StepError};
use tinyrl::rng;

const MAX_W1: f64 = 4.0 * PI;
const MAX_W2: f64 = 9.0 * PI;

/// A value in `[-bound, bound]`, with the bounds themselves and 0 drawn often.
fn bounded(bound: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -bound..=bound,
        1 => Just(bound),
        1 => Just(-bound),
        1 => Just(0.0),
    ]
}

/// Any valid state: half from the whole box (these carry so much energy that most reach the
/// goal height within a few steps), half from near the bottom, where the tip stays low for
/// many steps — both angles inside ±1.5 rad, ω1 within ±3, ω2 within ±4 — and a few from the
/// velocity bounds with the pendulum hanging, so the clip is hit over and over.
fn valid_state() -> impl Strategy<Value = AcrobotState> {
    prop_oneof![
        (bounded(PI), bounded(PI), bounded(MAX_W1), bounded(MAX_W2)),
        (-1.5..=1.5, -1.5..=1.5, -3.0..=3.0, -4.0..=4.0),
        (-0.2..=0.2, -0.2..=0.2, bounded(MAX_W1), bounded(MAX_W2)),
    ]
    .prop_map(|(theta1, theta2, omega1, omega2)| AcrobotState {
        theta1,
        theta2,
        omega1,
        omega2,
    })
}

fn assert_in_bounds(s: &AcrobotState) -> Result<(), TestCaseError> {
    for x in [s.theta1, s.theta2, s.omega1, s.omega2] {
        prop_assert!(!x.is_nan(), "{s:?}");
    }
    prop_assert!((-PI..=PI).contains(&s.theta1), "{s:?}");
    prop_assert!((-PI..=PI).contains(&s.theta2), "{s:?}");
    prop_assert!((-MAX_W1..=MAX_W1).contains(&s.omega1), "{s:?}");
    prop_assert!((-MAX_W2..=MAX_W2).contains(&s.omega2), "{s:?}");
    prop_assert!(s.is_valid());
    let o = s.observation();
    prop_assert!(o.iter().all(|x| x.is_finite()), "{o:?}");
    prop_assert!((o[0] * o[0] + o[1] * o[1] - 1.0).abs() <= 1e-12, "{o:?}");
    prop_assert!((o[2] * o[2] + o[3] * o[3] - 1.0).abs() <= 1e-12, "{o:?}");
    prop_assert_eq!(o[4], s.omega1);
    prop_assert_eq!(o[5], s.omega2);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        // Four times proptest's default: a case costs microseconds.
        cases: 1024,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// Up to 50 steps from any valid state: bounds hold, rewards and termination agree.
    #[test]
    fn trajectories_stay_in_bounds(
        start in valid_state(),
        actions in proptest::collection::vec(0usize..3, 1..=50),
    ) {
        let acrobot = Acrobot::default();
        let mut rng = rng::seeded(0);
        let mut state = start;
        assert_in_bounds(&state)?;
        for &action in &actions {
            if acrobot.is_terminal(&state) {
                prop_assert_eq!(
                    acrobot.step(&state, action, &mut rng),
                    Err(StepError::TerminalState)
                );
                break;
            }
            let step = acrobot.step(&state, action, &mut rng).unwrap();
            assert_in_bounds(&step.state)?;
            prop_assert_eq!(step.terminated, acrobot.is_terminal(&step.state));
            prop_assert_eq!(step.terminated, step.state.tip_height() > 1.0);
            prop_assert_eq!(step.reward, if step.terminated { 0.0 } else { -1.0 });
            state = step.state;
        }
    }

    /// Any four floats (NaN, infinities, huge values included) and any action: an error
    /// exactly when the input is invalid, a valid state otherwise — never a panic.
    #[test]
    fn arbitrary_input_is_an_error_or_a_valid_step(
        theta1 in any::<f64>(),
        theta2 in any::<f64>(),
        omega1 in any::<f64>(),
        omega2 in any::<f64>(),
        action in prop_oneof![0usize..4, any::<usize>()],
    ) {
        let state = AcrobotState { theta1, theta2, omega1, omega2 };
        let valid = theta1.abs() <= PI
            && theta2.abs() <= PI
            && omega1.abs() <= MAX_W1
            && omega2.abs() <= MAX_W2;
        prop_assert_eq!(state.is_valid(), valid);
        prop_assert_eq!(AcrobotState::new(theta1, theta2, omega1, omega2).is_ok(), valid);
        let acrobot = Acrobot::default();
        match acrobot.step(&state, action, &mut rng::seeded(0)) {
            Err(StepError::InvalidAction { action: a, actions: 3 }) => {
                prop_assert_eq!(a, action);
                prop_assert!(action >= 3);
            }
            Err(StepError::InvalidState) => prop_assert!(!valid && action < 3),
            Err(StepError::TerminalState) => prop_assert!(valid && acrobot.is_terminal(&state)),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
            Ok(step) => {
                prop_assert!(valid && action < 3);
                assert_in_bounds(&step.state)?;
            }
        }
    }
}

#[test]
fn initial_states_are_small_and_valid() {
    let acrobot = Acrobot::default();
    let mut rng = rng::seeded(3);
    for _ in 0..1000 {
        let s = acrobot.initial_state(&mut rng);
        for x in [s.theta1, s.theta2, s.omega1, s.omega2] {
            assert!((-0.1..0.1).contains(&x), "{s:?}");
        }
        assert!(!acrobot.is_terminal(&s));
    }
}

#[test]
fn invalid_states_and_actions_are_errors() {
    let acrobot = Acrobot::default();
    let mut rng = rng::seeded(0);
    let ok = AcrobotState::new(0.1, -0.2, 0.3, -0.4).unwrap();
    let bad_values = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        -f64::MAX,
    ];
    let just_outside = [
        (PI.next_up(), 0),
        (-PI.next_up(), 0),
        (PI.next_up(), 1),
        (-PI.next_up(), 1),
        (MAX_W1.next_up(), 2),
        (-MAX_W1.next_up(), 2),
        (MAX_W2.next_up(), 3),
        (-MAX_W2.next_up(), 3),
    ];
    let mut cases = Vec::new();
    for field in 0..4 {
        for &x in &bad_values {
            cases.push((x, field));
        }
    }
    cases.extend(just_outside);
    for (x, field) in cases {
        let mut s = ok;
        match field {
            0 => s.theta1 = x,
            1 => s.theta2 = x,
            2 => s.omega1 = x,
            _ => s.omega2 = x,
        }
        assert!(!s.is_valid(), "{s:?}");
        for action in 0..3 {
            assert_eq!(
                acrobot.step(&s, action, &mut rng),
                Err(StepError::InvalidState),
                "{s:?}"
            );
        }
        assert_eq!(
            AcrobotState::new(s.theta1, s.theta2, s.omega1, s.omega2),
            Err(StepError::InvalidState)
        );
    }
    // The bounds themselves are valid.
    assert!(AcrobotState::new(PI, -PI, MAX_W1, -MAX_W2).is_ok());
    for action in [3, 4, usize::MAX] {
        assert_eq!(
            acrobot.step(&ok, action, &mut rng),
            Err(StepError::InvalidAction { action, actions: 3 })
        );
    }
    // A terminal state (tip straight up) has no successor.
    let up = AcrobotState::new(PI, 0.0, 0.0, 0.0).unwrap();
    assert!(acrobot.is_terminal(&up));
    assert_eq!(
        acrobot.step(&up, 1, &mut rng),
        Err(StepError::TerminalState)
    );
}
