//! The episode layer: termination versus truncation, errors after the end, and start
//! distributions.

use std::collections::BTreeSet;
use tinyrl::env::{
    Acrobot, AcrobotState, CLIFF_WALKING, Cell, EnvId, Environment, Episode, StartRule, StepError,
};
use tinyrl::model::TabularModel;
use tinyrl::rng;

const UP: usize = 0;
const RIGHT: usize = 1;
const DOWN: usize = 2;

/// Cliff Walking's shortest path: up, eleven times right, down.
fn cliff_path() -> Vec<usize> {
    let mut path = vec![UP];
    path.extend([RIGHT; 11]);
    path.push(DOWN);
    path
}

#[test]
fn cliff_walking_truncates_at_1000_steps() {
    assert_eq!(CLIFF_WALKING.time_limit(), 1000);
    let mut rng = rng::seeded(0);
    let mut episode = Episode::start(&CLIFF_WALKING, &mut rng);
    assert_eq!(episode.state(), Cell::new(3, 0));
    for k in 1..=1000 {
        // Up into the top wall and stay there: never terminal.
        let step = episode.step(UP, &mut rng).unwrap();
        assert!(!step.terminated, "step {k}");
        assert_eq!(step.truncated, k == 1000, "step {k}");
        assert_eq!(step.reward, -1.0);
        assert_eq!(episode.steps(), k);
    }
    assert!(episode.is_over());
    assert_eq!(episode.step(UP, &mut rng), Err(StepError::EpisodeOver));
    assert_eq!(episode.steps(), 1000);
}

#[test]
fn cliff_walking_terminates_at_the_goal_even_on_the_last_allowed_step() {
    let mut rng = rng::seeded(0);
    let path = cliff_path();
    for limit in [1000, path.len() as u32] {
        let mut episode = Episode::new(&CLIFF_WALKING, CLIFF_WALKING.start_cell(), limit);
        for (k, &action) in path.iter().enumerate() {
            let step = episode.step(action, &mut rng).unwrap();
            let last = k + 1 == path.len();
            assert_eq!(step.terminated, last, "limit {limit} step {k}");
            // Reaching the goal on the final allowed step is termination, not truncation.
            assert!(!step.truncated, "limit {limit} step {k}");
        }
        assert_eq!(episode.state(), Cell::new(3, 11));
        assert_eq!(episode.step(UP, &mut rng), Err(StepError::EpisodeOver));
    }
}

#[test]
fn falling_off_the_cliff_neither_terminates_nor_truncates() {
    let mut rng = rng::seeded(0);
    let mut episode = Episode::start(&CLIFF_WALKING, &mut rng);
    let step = episode.step(RIGHT, &mut rng).unwrap();
    assert_eq!(step.reward, -100.0);
    assert_eq!(step.state, CLIFF_WALKING.start_cell());
    assert!(!step.terminated && !step.truncated && !episode.is_over());
}

#[test]
fn refused_steps_leave_the_episode_unchanged() {
    let mut rng = rng::seeded(0);
    let mut episode = Episode::start(&CLIFF_WALKING, &mut rng);
    assert_eq!(
        episode.step(4, &mut rng),
        Err(StepError::InvalidAction {
            action: 4,
            actions: 4
        })
    );
    assert_eq!(episode.steps(), 0);
    assert!(!episode.is_over());
    assert!(episode.step(UP, &mut rng).is_ok());
    // A zero limit, or a terminal start, is over before it begins.
    let mut empty = Episode::new(&CLIFF_WALKING, CLIFF_WALKING.start_cell(), 0);
    assert_eq!(empty.step(UP, &mut rng), Err(StepError::EpisodeOver));
    let mut at_goal = Episode::new(&CLIFF_WALKING, Cell::new(3, 11), 1000);
    assert!(at_goal.is_over());
    assert_eq!(at_goal.step(UP, &mut rng), Err(StepError::EpisodeOver));
}

#[test]
fn acrobot_truncates_at_500_steps() {
    let acrobot = Acrobot::default();
    assert_eq!(acrobot.time_limit(), 500);
    let mut rng = rng::seeded(5);
    let mut episode = Episode::start(&acrobot, &mut rng);
    for k in 1..=500 {
        // No torque from near rest: the pendulum swings a little and never rises.
        let step = episode.step(1, &mut rng).unwrap();
        assert!(!step.terminated, "step {k}: {:?}", step.state);
        assert_eq!(step.truncated, k == 500, "step {k}");
        assert_eq!(step.reward, -1.0);
    }
    assert!(episode.is_over());
    assert_eq!(episode.step(1, &mut rng), Err(StepError::EpisodeOver));
}

#[test]
fn acrobot_terminates_when_pumped() {
    let acrobot = Acrobot::default();
    let mut rng = rng::seeded(6);
    let mut episode = Episode::start(&acrobot, &mut rng);
    let mut end = None;
    for k in 1..=500 {
        // Torque in the direction the joint turns pumps energy in (bang-bang).
        let action = if episode.state().omega2 > 0.0 { 2 } else { 0 };
        let step = episode.step(action, &mut rng).unwrap();
        if step.terminated {
            assert!(!step.truncated);
            assert_eq!(step.reward, 0.0);
            assert!(step.state.tip_height() > 1.0);
            end = Some(k);
            break;
        }
        assert_eq!(step.reward, -1.0);
    }
    let end = end.expect("bang-bang swings the tip up within 500 steps");
    assert!(end < 500);
    assert!(episode.is_over());
    assert_eq!(episode.step(1, &mut rng), Err(StepError::EpisodeOver));
    let up = AcrobotState::new(core::f64::consts::PI, 0.0, 0.0, 0.0).unwrap();
    assert!(Episode::new(&acrobot, up, 500).is_over());
}

#[test]
fn uniform_starts_are_never_terminal_and_cover_every_other_state() {
    for id in EnvId::ALL {
        let Some(world) = id.grid() else { continue };
        let training = world.with_start(StartRule::Uniform);
        let non_terminal: BTreeSet<Cell> = (0..world.num_states())
            .filter(|&s| !world.is_terminal_index(s))
            .filter_map(|s| world.cell_of(s))
            .collect();
        let mut seen = BTreeSet::new();
        let mut rng = rng::seeded(17);
        for _ in 0..50 * non_terminal.len() {
            let cell = training.initial_state(&mut rng);
            assert!(non_terminal.contains(&cell), "{id}: start {cell}");
            seen.insert(cell);
        }
        assert_eq!(seen, non_terminal, "{id}");
        // The fixed rule always gives the map's S.
        assert_eq!(world.initial_state(&mut rng), world.start_cell(), "{id}");
        let episode = Episode::start(&training, &mut rng);
        assert!(!episode.is_over());
        assert_eq!(episode.steps(), 0);
    }
}
