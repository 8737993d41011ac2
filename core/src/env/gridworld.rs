//! The 687-Gridworld of UMass CS 687.

use super::grid::{CliffRule, GridWorld, Layout, Rewards, Slip, StartRule};

/// **687-Gridworld** (UMass CS 687), as the study used it.
///
/// ```text
/// S....
/// .....
/// ..#..
/// ..#..
/// ..W.G
/// ```
///
/// - **Action space**: 4 — `Up=0, Right=1, Down=2, Left=3`.
/// - **Observation**: the [`Cell`](super::Cell) `(row, col)`; 23 states (25 cells less the two
///   obstacles at (2,2) and (3,2)).
/// - **Dynamics**: the intended move with probability 0.8, 90° right of it 0.05, 90° left
///   0.05, no move 0.1. Moves into an obstacle or off the grid leave the agent in place.
/// - **Rewards**: +10 for entering the goal (4,4), −10 for entering — or staying in — the water
///   (4,2), 0 otherwise.
/// - **Starting state**: (0,0).
/// - **Episode end**: terminates on entering the goal; the water is not terminal. Truncated
///   after 1000 steps.
/// - **Known value**: with γ = 0.9, V*(start) ≈ 4.0187.
/// - **Version history**: v0, as in the course and the study (γ 0.99 for MCTS, 0.95 for
///   learning there).
///
/// ```
/// use tinyrl::{env::GRIDWORLD, model::{value_iteration, Tolerance, TabularModel}};
/// let mut v = [0.0; 23];
/// value_iteration(&GRIDWORLD, 0.9, Tolerance::default(), &mut v).unwrap();
/// assert!((v[GRIDWORLD.start_index()] - 4.0187).abs() < 1e-4);
/// ```
pub const GRIDWORLD: GridWorld = match GridWorld::new(Layout {
    map: "S....\n.....\n..#..\n..#..\n..W.G",
    slip: Slip {
        intended: 0.8,
        veer_right: 0.05,
        veer_left: 0.05,
        stay: 0.1,
    },
    rewards: Rewards {
        step: 0.0,
        goal: 10.0,
        hazard: -10.0,
        cliff: 0.0,
    },
    cliff: CliffRule::BackToStart,
    start: StartRule::Fixed,
    time_limit: 1000,
}) {
    Ok(world) => world,
    Err(_) => panic!("the 687-Gridworld layout is invalid"),
};
