//! The grid worlds' exact tabular models: well-formed distributions, consistent indexing,
//! errors instead of panics, and a sampler (`Environment::step`) that follows the model.

use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use tinyrl::env::{Cell, CellKind, CliffRule, EnvId, Environment, GridWorld, StepError};
use tinyrl::model::{TabularModel, Transition};
use tinyrl::rng;

/// Every grid world that ships, with its id for messages.
fn grids() -> impl Iterator<Item = (EnvId, &'static GridWorld)> {
    EnvId::ALL
        .into_iter()
        .filter_map(|id| id.grid().map(|g| (id, g)))
}

/// Whether a cell is a state of `world`: not a wall, and not a cliff unless the cliff ends the
/// episode (the agent never stands on a cliff that sends it back).
fn is_state_cell(world: &GridWorld, cell: Cell) -> bool {
    match world.kind(cell) {
        None | Some(CellKind::Wall) => false,
        Some(CellKind::Cliff) => world.layout().cliff == CliffRule::EndsEpisode,
        Some(_) => true,
    }
}

#[test]
fn every_distribution_is_well_formed() {
    for (id, world) in grids() {
        let n = world.num_states();
        assert_eq!(TabularModel::num_actions(world), 4, "{id}");
        assert!(!world.is_terminal_index(world.start_index()), "{id}");
        for s in 0..n {
            for a in 0..4 {
                let outcomes = world.transitions(s, a).unwrap();
                if world.is_terminal_index(s) {
                    assert!(outcomes.is_empty(), "{id}: terminal {s} has outcomes");
                    continue;
                }
                assert!(!outcomes.is_empty(), "{id}: ({s}, {a}) has no outcomes");
                let mut sum = 0.0;
                for (k, t) in outcomes.iter().enumerate() {
                    assert!(t.probability >= 0.0, "{id}: ({s}, {a}): {t:?}");
                    assert!(t.next < n, "{id}: ({s}, {a}): {t:?}");
                    assert!(t.reward.is_finite(), "{id}: ({s}, {a}): {t:?}");
                    assert_eq!(
                        t.terminal,
                        world.is_terminal_index(t.next),
                        "{id}: ({s}, {a}): {t:?}"
                    );
                    // Outcomes are merged: no two share (next, reward, terminal).
                    for u in &outcomes[..k] {
                        assert!(
                            (u.next, u.reward, u.terminal) != (t.next, t.reward, t.terminal),
                            "{id}: ({s}, {a}) lists {t:?} twice"
                        );
                    }
                    sum += t.probability;
                }
                assert!((sum - 1.0).abs() <= 1e-12, "{id}: ({s}, {a}) sums to {sum}");
            }
        }
    }
}

#[test]
fn index_and_cell_round_trip() {
    for (id, world) in grids() {
        let n = world.num_states();
        for s in 0..n {
            let cell = world
                .cell_of(s)
                .unwrap_or_else(|| panic!("{id}: no cell for {s}"));
            assert_eq!(world.index_of(cell), Some(s), "{id}: {cell}");
            assert!(is_state_cell(world, cell), "{id}: {cell}");
            assert_eq!(world.is_terminal(&cell), world.is_terminal_index(s), "{id}");
        }
        assert_eq!(world.cell_of(n), None, "{id}");
        assert_eq!(world.cell_of(usize::MAX), None, "{id}");
        // Every cell of the grid, a margin around it, and the far corner of the u8 range.
        let mut states = 0;
        for row in (0..=world.rows() + 1).chain([u8::MAX]) {
            for col in (0..=world.cols() + 1).chain([u8::MAX]) {
                let cell = Cell::new(row, col);
                match world.index_of(cell) {
                    Some(s) => {
                        assert!(is_state_cell(world, cell), "{id}: {cell} -> {s}");
                        assert_eq!(world.cell_of(s), Some(cell), "{id}");
                        states += 1;
                    }
                    None => assert!(!is_state_cell(world, cell), "{id}: {cell} has no index"),
                }
            }
        }
        assert_eq!(states, n, "{id}");
        assert_eq!(world.cell_of(world.start_index()), Some(world.start_cell()));
    }
}

#[test]
fn invalid_indices_are_errors() {
    for (id, world) in grids() {
        let n = world.num_states();
        for s in [n, n + 1, usize::MAX] {
            assert_eq!(
                world.transitions(s, 0),
                Err(StepError::InvalidState),
                "{id}: {s}"
            );
            assert!(!world.is_terminal_index(s), "{id}: {s}");
        }
        for s in 0..n {
            for a in [4, 5, usize::MAX] {
                assert_eq!(
                    world.transitions(s, a),
                    Err(StepError::InvalidAction {
                        action: a,
                        actions: 4
                    }),
                    "{id}: ({s}, {a})"
                );
            }
        }
    }
}

#[test]
fn step_refuses_walls_off_grid_and_terminal_states() {
    let mut rng = rng::seeded(1);
    for (id, world) in grids() {
        for row in (0..=world.rows()).chain([u8::MAX]) {
            for col in (0..=world.cols()).chain([u8::MAX]) {
                let cell = Cell::new(row, col);
                let expected = if !is_state_cell(world, cell) {
                    Some(StepError::InvalidState)
                } else if world.is_terminal(&cell) {
                    Some(StepError::TerminalState)
                } else {
                    None
                };
                for a in 0..4 {
                    let result = world.step(&cell, a, &mut rng);
                    assert_eq!(result.err(), expected, "{id}: {cell}, action {a}");
                }
                let bad = world.step(&cell, 4, &mut rng);
                assert_eq!(
                    bad,
                    Err(StepError::InvalidAction {
                        action: 4,
                        actions: 4
                    }),
                    "{id}: {cell}"
                );
            }
        }
    }
}

/// The model outcome a sampled step corresponds to, by (next state, reward, termination).
fn outcome_of(world: &GridWorld, outcomes: &[Transition], cell: Cell, action: usize) -> usize {
    let mut rng = rng::seeded(0);
    let step = world.step(&cell, action, &mut rng).unwrap();
    find_outcome(world, outcomes, step)
}

fn find_outcome(
    world: &GridWorld,
    outcomes: &[Transition],
    step: tinyrl::env::Step<Cell>,
) -> usize {
    let next = world.index_of(step.state).expect("a step enters a state");
    outcomes
        .iter()
        .position(|t| t.next == next && t.reward == step.reward && t.terminal == step.terminated)
        .unwrap_or_else(|| panic!("sampled {step:?} is not in the model {outcomes:?}"))
}

/// Upper 0.1 % points of the chi-square distribution for 1, 2 and 3 degrees of freedom
/// (standard tables; e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.4): a correct sampler
/// exceeds them with probability 0.001 per (state, action). A grid move has at most four
/// outcomes, so at most 3 degrees of freedom.
///
/// Why p = 0.001 and a fixed seed: the test is deterministic (one seed, so it cannot flake),
/// and with 20 000 draws it is still very sensitive — a probability off by 0.01 (say the
/// report's 0.08 stay probability instead of 0.06, an excess of 400 draws over 1 200
/// expected) adds about 130 to the statistic, ten times the threshold. There are about 250
/// (state, action) pairs with more than one outcome; at p = 0.001 a correct sampler passes
/// all of them at a given seed with probability about 0.78, so a failure here would be
/// looked into, never fixed by changing the seed.
const CHI_SQUARE_CRITICAL_P001: [f64; 3] = [10.828, 13.816, 16.266];
const DRAWS: u32 = 20_000;

#[test]
fn sampled_steps_follow_the_model_chi_square() {
    let mut pairs = 0u64;
    let mut worst: (f64, String) = (0.0, String::new());
    for (id, world) in grids() {
        for s in 0..world.num_states() {
            let cell = world.cell_of(s).unwrap();
            for a in 0..4 {
                let outcomes = world.transitions(s, a).unwrap();
                if outcomes.len() < 2 {
                    // One outcome: every sample must be it (the step is deterministic).
                    if !outcomes.is_empty() {
                        assert_eq!(outcome_of(world, &outcomes, cell, a), 0, "{id}");
                    }
                    continue;
                }
                // An independent stream per (state, action) pair, so the counts do not
                // depend on the order the pairs are visited in.
                let mut rng = rng::stream(0x00C4_15C0, pairs);
                pairs += 1;
                let mut counts = [0u32; 4];
                for _ in 0..DRAWS {
                    let step = world.step(&cell, a, &mut rng).unwrap();
                    counts[find_outcome(world, &outcomes, step)] += 1;
                }
                let statistic: f64 = outcomes
                    .iter()
                    .zip(counts)
                    .map(|(t, observed)| {
                        let expected = t.probability * f64::from(DRAWS);
                        assert!(expected >= 5.0, "{id}: too few expected draws");
                        (f64::from(observed) - expected).powi(2) / expected
                    })
                    .sum();
                let dof = outcomes.len() - 1;
                let critical = CHI_SQUARE_CRITICAL_P001[dof - 1];
                assert!(
                    statistic <= critical,
                    "{id}: state {s} {cell}, action {a}: chi-square {statistic:.3} > \
                     {critical} ({dof} dof); counts {counts:?}, model {outcomes:?}"
                );
                if statistic / critical > worst.0 {
                    worst = (
                        statistic / critical,
                        format!("{id} {cell} a={a}: {statistic:.3} ({dof} dof)"),
                    );
                }
            }
        }
    }
    println!(
        "chi-square: {pairs} (state, action) pairs x {DRAWS} draws; largest statistic \
         relative to its critical value: {:.3} at {}",
        worst.0, worst.1
    );
    assert!(pairs > 200, "only {pairs} stochastic pairs");
}

fn grid_strategy() -> impl Strategy<Value = &'static GridWorld> {
    let worlds: Vec<&'static GridWorld> = grids().map(|(_, g)| g).collect();
    proptest::sample::select(worlds)
}

proptest! {
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::default()
    })]

    /// Any index pair: an error exactly when an index is out of range, never a panic.
    #[test]
    fn transitions_never_panic(
        world in grid_strategy(),
        state in prop_oneof![0usize..70, any::<usize>()],
        action in prop_oneof![0usize..6, any::<usize>()],
    ) {
        let result = world.transitions(state, action);
        if state >= world.num_states() {
            prop_assert_eq!(result, Err(StepError::InvalidState));
        } else if action >= 4 {
            prop_assert_eq!(result, Err(StepError::InvalidAction { action, actions: 4 }));
        } else {
            prop_assert!(result.is_ok());
        }
    }

    /// Any cell and action: `step` errors or lands on one of the model's outcomes.
    #[test]
    fn step_is_an_error_or_a_model_outcome(
        world in grid_strategy(),
        row in prop_oneof![0u8..7, any::<u8>()],
        col in prop_oneof![0u8..14, any::<u8>()],
        action in prop_oneof![0usize..6, any::<usize>()],
        seed in any::<u64>(),
    ) {
        let cell = Cell::new(row, col);
        let mut rng = rng::seeded(seed);
        match world.step(&cell, action, &mut rng) {
            Err(StepError::InvalidAction { .. }) => prop_assert!(action >= 4),
            Err(StepError::InvalidState) => prop_assert!(!is_state_cell(world, cell)),
            Err(StepError::TerminalState) => prop_assert!(world.is_terminal(&cell)),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
            Ok(step) => {
                prop_assert!(action < 4 && is_state_cell(world, cell));
                prop_assert!(!world.is_terminal(&cell));
                let s = world.index_of(cell).unwrap();
                let outcomes = world.transitions(s, action).unwrap();
                find_outcome(world, &outcomes, step);
                prop_assert_eq!(step.terminated, world.is_terminal(&step.state));
            }
        }
    }
}
