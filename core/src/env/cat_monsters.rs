//! Cat vs Monsters of UMass CS 687, in the study's layout and the course's.

use super::grid::{CliffRule, GridWorld, Layout, Rewards, Slip, StartRule};

const fn cat_monsters(map: &'static str) -> GridWorld {
    match GridWorld::new(Layout {
        map,
        slip: Slip {
            intended: 0.7,
            veer_right: 0.12,
            veer_left: 0.12,
            stay: 0.06,
        },
        rewards: Rewards {
            step: -0.05,
            goal: 10.0,
            hazard: -8.0,
            cliff: 0.0,
        },
        cliff: CliffRule::BackToStart,
        start: StartRule::Fixed,
        time_limit: 1000,
    }) {
        Ok(world) => world,
        Err(_) => panic!("a Cat vs Monsters layout is invalid"),
    }
}

/// **Cat vs Monsters** (UMass CS 687) in the study's layout.
///
/// ```text
/// S..M.
/// .....
/// .###.
/// ..#..
/// ..M.G
/// ```
///
/// - **Action space**: 4 — `Up=0, Right=1, Down=2, Left=3`.
/// - **Observation**: the [`Cell`](super::Cell); 21 states (25 cells less 4 pieces of
///   furniture at (2,1), (2,2), (2,3), (3,2)).
/// - **Dynamics**: intended move 0.7, veer right 0.12, veer left 0.12, no move **0.06**.
///   The study prints 0.08, but its four numbers then sum to 1.02; 0.06 is the course's value
///   and the only one that sums to 1. Moves into furniture or off the grid leave the cat in
///   place.
/// - **Rewards**: +10 for entering the food (4,4); −8 for entering or staying on a monster,
///   (0,3) or (4,2); −0.05 for every other move.
/// - **Starting state**: (0,0).
/// - **Episode end**: terminates on reaching the food; monsters are not terminal. Truncated
///   after 1000 steps.
/// - **Version history**: v0. The course puts the second monster at (4,1): see
///   [`CAT_MONSTERS_CS687`].
pub const CAT_MONSTERS: GridWorld = cat_monsters("S..M.\n.....\n.###.\n..#..\n..M.G");

/// **Cat vs Monsters** in the course's layout: as [`CAT_MONSTERS`] but the second monster
/// stands at (4,1) instead of (4,2).
///
/// ```text
/// S..M.
/// .....
/// .###.
/// ..#..
/// .M..G
/// ```
pub const CAT_MONSTERS_CS687: GridWorld = cat_monsters("S..M.\n.....\n.###.\n..#..\n.M..G");
