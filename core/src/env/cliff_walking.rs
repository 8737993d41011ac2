//! Cliff Walking (Sutton & Barto, Example 6.6; Gymnasium `CliffWalking-v1`).

use super::grid::{CliffRule, GridWorld, Layout, Rewards, Slip, StartRule};

const MAP: &str = "............\n............\n............\nSCCCCCCCCCCG";

const fn cliff_walking(cliff: CliffRule) -> GridWorld {
    match GridWorld::new(Layout {
        map: MAP,
        slip: Slip::DETERMINISTIC,
        rewards: Rewards {
            step: -1.0,
            goal: -1.0,
            hazard: 0.0,
            cliff: -100.0,
        },
        cliff,
        start: StartRule::Fixed,
        time_limit: 1000,
    }) {
        Ok(world) => world,
        Err(_) => panic!("the Cliff Walking layout is invalid"),
    }
}

/// **Cliff Walking** (Sutton & Barto; Gymnasium `CliffWalking-v1`).
///
/// ```text
/// ............
/// ............
/// ............
/// SCCCCCCCCCCG
/// ```
///
/// - **Action space**: 4 — `Up=0, Right=1, Down=2, Left=3`, Gymnasium's order.
/// - **Observation**: the [`Cell`](super::Cell); 38 states (48 cells less the 10 cliff
///   cells, where the agent never stands). Gymnasium numbers cells `row * 12 + col`; this
///   model numbers states row-major over the cells that are states, so the two agree on
///   rows 0–2 and on (3,0), and map (3,11) to index 37 instead of 47.
/// - **Dynamics**: deterministic.
/// - **Rewards**: −1 per move, also the move into the goal; −100 for stepping into the cliff
///   (3,1)…(3,10), which puts the agent back on the start (3,0).
/// - **Starting state**: (3,0). The study trained from a start drawn uniformly over the
///   non-terminal cells: `CLIFF_WALKING.with_start(StartRule::Uniform)`.
/// - **Episode end**: terminates on entering the goal (3,11) (the study's "(3,12)" counts from
///   one); the cliff is not terminal. Truncated after 1000 steps.
/// - **Version history**: matches Gymnasium `CliffWalking-v1` (not slippery); its transition
///   table is checked entry by entry against a fixture generated from Gymnasium.
pub const CLIFF_WALKING: GridWorld = cliff_walking(CliffRule::BackToStart);

/// **Cliff Walking** where stepping into the cliff pays −100 and **ends** the episode.
///
/// Everything else as [`CLIFF_WALKING`]; the cliff cells are then terminal states, so the
/// model has 48 states, indexed `row * 12 + col` as in Gymnasium.
pub const CLIFF_WALKING_TERMINAL: GridWorld = cliff_walking(CliffRule::EndsEpisode);
