//! The grid worlds' exact tabular models: well-formed distributions, consistent indexing,
//! errors instead of panics, and a sampler (`Environment::step`) that follows the model.

use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use tinyrl::env::{
    Cell, CellKind, CliffRule, EnvId, Environment, GridWorld, Step, StepError, TwoStepRollouts,
    TwoSteps,
};
use tinyrl::model::{TabularModel, Transition};
use tinyrl::rng;
use tinyrl_tests::HalfDraws;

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

/// A grid step written out from the layout's definition, not from the world's tables: the
/// slip outcome is the first with a positive probability whose cumulative probability
/// (intended, veer right, veer left, stay) exceeds u = ⌊x / 2¹¹⌋·2⁻⁵³ for the draw `x`, the
/// move goes a quarter turn clockwise per veer right and three per veer left, a move off the
/// grid or into a wall stays, and the reward and the end come from the cell entered.
fn step_written_out(world: &GridWorld, cell: Cell, action: usize, x: u64) -> Step<Cell> {
    let layout = world.layout();
    let s = layout.slip;
    let p = [s.intended, s.veer_right, s.veer_left, s.stay];
    let last = (0..4).rev().find(|&k| p[k] > 0.0).unwrap();
    let u = (x >> 11) as f64 / (1u64 << 53) as f64;
    let (mut slip, mut cumulative) = (last, 0.0);
    for (k, &pk) in p.iter().enumerate().take(last) {
        cumulative += pk;
        if u < cumulative {
            slip = k;
            break;
        }
    }
    let direction = [
        Some(action),
        Some((action + 1) % 4),
        Some((action + 3) % 4),
        None,
    ][slip];
    let target = direction.map_or(cell, |d| {
        let (row, col) = (i32::from(cell.row), i32::from(cell.col));
        let (row, col) = [
            (row - 1, col),
            (row, col + 1),
            (row + 1, col),
            (row, col - 1),
        ][d];
        let next = Cell::new(row.clamp(0, 255) as u8, col.clamp(0, 255) as u8);
        let inside = row >= 0 && col >= 0 && world.kind(next).is_some();
        if inside && world.kind(next) != Some(CellKind::Wall) {
            next
        } else {
            cell
        }
    });
    let r = layout.rewards;
    let (state, reward, terminated) = match world.kind(target).unwrap() {
        CellKind::Goal => (target, r.goal, true),
        CellKind::Hazard => (target, r.hazard, false),
        CellKind::Cliff => match layout.cliff {
            CliffRule::BackToStart => (world.start_cell(), r.cliff, false),
            CliffRule::EndsEpisode => (target, r.cliff, true),
        },
        _ => (target, r.step, false),
    };
    Step {
        state,
        reward,
        terminated,
    }
}

/// `step` and a rollout's `random_step` (one 64-bit draw: the action in its lowest 2 bits,
/// the slip in its highest 53) agree with [`step_written_out`] on every draw, from every
/// live cell of every grid: the compiled tables are the layout, bit for bit. (The rollout's
/// `random_return`, two steps per draw, is checked against `random_step` on the halves of the
/// draws in the search's tests.)
#[test]
fn steps_are_the_layout_written_out_draw_by_draw() {
    use rand_core::RngCore;
    for (id, world) in grids() {
        let mut rng = rng::seeded(0x5EED);
        let random = world.layout().slip.intended < 1.0;
        for s in (0..world.num_states()).filter(|&s| !world.is_terminal_index(s)) {
            let cell = world.cell_of(s).unwrap();
            for _ in 0..2_000 {
                let x = rng.clone().next_u64();
                let want = step_written_out(world, cell, (x & 3) as usize, x);
                assert_eq!(
                    world.random_step(&cell, &mut rng),
                    Ok(want),
                    "{id} {cell} {x:#x}"
                );
                for action in 0..4 {
                    let x = if random { rng.clone().next_u64() } else { 0 };
                    let want = step_written_out(world, cell, action, x);
                    let got = world.step(&cell, action, &mut rng);
                    assert_eq!(got, Ok(want), "{id} {cell} action {action} {x:#x}");
                }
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

fn find_outcome(world: &GridWorld, outcomes: &[Transition], step: Step<Cell>) -> usize {
    let next = world.index_of(step.state).expect("a step enters a state");
    outcomes
        .iter()
        .position(|t| t.next == next && t.reward == step.reward && t.terminal == step.terminated)
        .unwrap_or_else(|| panic!("sampled {step:?} is not in the model {outcomes:?}"))
}

/// P(χ²_k ≥ x), the chi-square survival function for k ≥ 1 degrees of freedom, in closed
/// form (Abramowitz & Stegun 26.4.4–26.4.5): for even k, e^(−x/2)·Σ_{i<k/2} (x/2)^i/i!; for odd
/// k, erfc(√(x/2)) + √(2x/π)·e^(−x/2)·Σ_{i<(k−1)/2} x^i/(1·3·…·(2i+1)). A grid move has at most
/// four outcomes (3 degrees of freedom), two steps at most 25 (24).
fn chi_square_survival(x: f64, dof: usize) -> f64 {
    assert!(dof >= 1, "{dof} degrees of freedom");
    let (mut sum, mut term) = (0.0, 1.0);
    if dof.is_multiple_of(2) {
        for i in 0..dof / 2 {
            if i > 0 {
                term *= x / 2.0 / i as f64;
            }
            sum += term;
        }
        (-x / 2.0).exp() * sum
    } else {
        for i in 0..(dof - 1) / 2 {
            if i > 0 {
                term *= x / (2 * i + 1) as f64;
            }
            sum += term;
        }
        libm::erfc((x / 2.0).sqrt())
            + (2.0 * x / std::f64::consts::PI).sqrt() * (-x / 2.0).exp() * sum
    }
}

/// The family-wise error rate of the chi-square test below: the probability that a correct
/// sampler fails it at a given seed is at most this, whatever the seed.
const FAMILY_ALPHA: f64 = 0.001;
/// Draws per (state, action) pair. A probability moved by 0.01 from the intended move to a
/// slip (0.8 → 0.79 and 0.05 → 0.06 on the 687-Gridworld) adds about
/// 50 000·(0.01²/0.8 + 0.01²/0.05) ≈ 106 to that pair's statistic, far past the corrected
/// critical value (about 28 for 3 degrees of freedom at 0.001/250).
const DRAWS: u32 = 50_000;

/// Holm's step-down procedure at family-wise level `alpha`: the indices of the hypotheses
/// it rejects (the smallest p-values, while p₍ᵢ₎ ≤ α/(m − i)). It controls the family-wise
/// error rate for any dependence between the tests, and rejects at least what Bonferroni
/// rejects.
fn holm_rejections(p_values: &[f64], alpha: f64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..p_values.len()).collect();
    order.sort_by(|&a, &b| p_values[a].total_cmp(&p_values[b]));
    let m = p_values.len();
    order
        .into_iter()
        .enumerate()
        .take_while(|&(i, k)| p_values[k] <= alpha / (m - i) as f64)
        .map(|(_, k)| k)
        .collect()
}

#[test]
fn chi_square_survival_matches_tables() {
    // Upper 0.1 % points (NIST/SEMATECH e-Handbook, table 1.3.6.7.4) and 5 % points.
    for (x, dof, p) in [
        (10.828, 1, 0.001),
        (13.816, 2, 0.001),
        (16.266, 3, 0.001),
        (3.841, 1, 0.05),
        (7.815, 3, 0.05),
        (20.515, 5, 0.001),
        (29.588, 10, 0.001),
        (51.179, 24, 0.001),
        (11.070, 5, 0.05),
        (36.415, 24, 0.05),
    ] {
        let q = chi_square_survival(x, dof);
        assert!((q - p).abs() < 1e-3 * p, "Q{dof}({x}) = {q}, table {p}");
    }
}

#[test]
fn holm_rejects_step_down() {
    // m = 4 at α = 0.05: thresholds 0.0125, 0.0167, 0.025, 0.05 for the sorted p-values.
    assert_eq!(holm_rejections(&[0.04, 0.001, 0.016, 0.3], 0.05), [1, 2]);
    assert_eq!(
        holm_rejections(&[0.04, 0.02, 0.016, 0.3], 0.05),
        Vec::<usize>::new()
    );
}

/// Every stochastic (state, action) pair of every grid, sampled [`DRAWS`] times on its own
/// stream, against the model by Pearson's chi-square test, with Holm's correction over all
/// pairs at [`FAMILY_ALPHA`]: a correct sampler fails at most 0.1 % of seeds, so a failure
/// is a bug to look into, never a seed to change. Each pair is sampled from whole draws (a
/// step's) and from half draws (a rollout's slip, from 30 bits: see [`HalfDraws`]).
#[test]
fn sampled_steps_follow_the_model_chi_square() {
    let mut pairs: Vec<(String, f64, f64)> = Vec::new();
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
                for halves in [false, true] {
                    // An independent stream per sampled pair, so the counts do not depend on the
                    // order the pairs are visited in.
                    let stream = rng::stream(0x00C4_15C0, pairs.len() as u64);
                    let (mut whole, mut half) = (stream.clone(), HalfDraws::new(stream));
                    let rng: &mut dyn rand_core::RngCore =
                        if halves { &mut half } else { &mut whole };
                    let mut counts = [0u32; 4];
                    for _ in 0..DRAWS {
                        let step = world.step(&cell, a, rng).unwrap();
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
                    let draws = if halves { "half draws" } else { "draws" };
                    pairs.push((
                    format!(
                        "{id} state {s} {cell}, action {a}, {draws}: counts {counts:?}, model {outcomes:?}"
                    ),
                    statistic,
                    chi_square_survival(statistic, dof),
                ));
                }
            }
        }
    }
    assert!(pairs.len() > 200, "only {} stochastic pairs", pairs.len());
    assert_holm_accepts("(state, action) pairs", DRAWS, &pairs);
}

/// Holm's correction at [`FAMILY_ALPHA`] over `tests` (what each is, its χ² statistic, its
/// p-value), each of `draws` draws: fails naming every test it rejects.
fn assert_holm_accepts(what: &str, draws: u32, tests: &[(String, f64, f64)]) {
    let p_values: Vec<f64> = tests.iter().map(|p| p.2).collect();
    let smallest = p_values.iter().copied().fold(1.0, f64::min);
    println!(
        "chi-square: {} {what} x {draws} draws; smallest p-value {smallest:.3e} \
         (Holm's first threshold {:.3e})",
        tests.len(),
        FAMILY_ALPHA / tests.len() as f64
    );
    let rejected = holm_rejections(&p_values, FAMILY_ALPHA);
    let report: Vec<String> = rejected
        .iter()
        .map(|&k| {
            format!(
                "{} (χ² {:.2}, p {:.2e})",
                tests[k].0, tests[k].1, tests[k].2
            )
        })
        .collect();
    assert!(
        rejected.is_empty(),
        "{} of {} {what} rejected at family-wise {FAMILY_ALPHA} (Holm):\n{}",
        rejected.len(),
        tests.len(),
        report.join("\n")
    );
}

/// Two-step draws per state. The smallest two-step probability on the shipped grids is
/// (0.05/4)² ≈ 1.6·10⁻⁴ (two slips on the 687-Gridworld), about 31 expected draws.
const TWO_STEP_DRAWS: u32 = 200_000;

/// The two-step distribution from `state` by the model: each action with probability 1/4,
/// the outcomes by [`TabularModel::transitions`], rewards rounded to `f32` as
/// [`TwoSteps`] holds them.
fn model_two_steps(world: &GridWorld, state: usize) -> Vec<(TwoSteps, f64)> {
    let mut outcomes: Vec<(TwoSteps, f64)> = Vec::new();
    let mut add = |steps: TwoSteps, p: f64| match outcomes.iter_mut().find(|o| o.0 == steps) {
        Some(o) => o.1 += p,
        None => outcomes.push((steps, p)),
    };
    for a in 0..4 {
        for t in world.transitions(state, a).unwrap().iter() {
            let first = Some(t.reward as f32);
            let p = t.probability / 4.0;
            if t.terminal {
                let state = world.cell_of(t.next).unwrap();
                add(
                    TwoSteps {
                        state,
                        rewards: [first, None],
                    },
                    p,
                );
                continue;
            }
            for b in 0..4 {
                for u in world.transitions(t.next, b).unwrap().iter() {
                    let state = world.cell_of(u.next).unwrap();
                    let rewards = [first, Some(u.reward as f32)];
                    add(TwoSteps { state, rewards }, p * u.probability / 4.0);
                }
            }
        }
    }
    outcomes
}

/// Each outcome's exact share of the 2³² draws of [`TwoStepRollouts::two_steps`] from `cell`,
/// and the number of column pieces it was added from. As documented, a draw's highest 5 bits
/// pick one of 32 columns and its other 27 fall below the column's threshold (one outcome)
/// or at or above it (the other), so each column's threshold is found by bisection.
fn drawn_two_steps(tables: &TwoStepRollouts, cell: Cell) -> Vec<(TwoSteps, u64, u32)> {
    const COLUMN: u32 = 1 << 27;
    let mut drawn: Vec<(TwoSteps, u64, u32)> = Vec::new();
    let mut add = |steps: TwoSteps, share: u64| match drawn.iter_mut().find(|d| d.0 == steps) {
        Some(d) => *d = (steps, d.1 + share, d.2 + 1),
        None => drawn.push((steps, share, 1)),
    };
    for column in 0..32u32 {
        let draw = |low: u32| tables.two_steps(&cell, column << 27 | low).unwrap();
        let (below, above) = (draw(0), draw(COLUMN - 1));
        // The first low bits that draw `above`: (lo, hi] holds it.
        let (mut lo, mut hi) = (0, COLUMN - 1);
        if below == above {
            add(below, u64::from(COLUMN));
            continue;
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if draw(mid) == above {
                hi = mid
            } else {
                lo = mid
            }
        }
        add(below, u64::from(hi));
        add(above, u64::from(COLUMN - hi));
    }
    drawn
}

/// Every state's tables draw each two-step outcome with the model's probability within 2⁻³²
/// per column piece it is drawn from: the shares are read off the public draw exactly.
#[test]
fn two_step_tables_draw_the_model_within_2_to_the_minus_32() {
    for (id, world) in grids() {
        let tables = TwoStepRollouts::new(world);
        for s in (0..world.num_states()).filter(|&s| !world.is_terminal_index(s)) {
            let cell = world.cell_of(s).unwrap();
            let drawn = drawn_two_steps(&tables, cell);
            let model = model_two_steps(world, s);
            assert_eq!(
                drawn.len(),
                model.len(),
                "{id} {cell}: {drawn:?} vs {model:?}"
            );
            for (steps, p) in &model {
                let (_, share, pieces) = drawn.iter().find(|d| d.0 == *steps).unwrap();
                let q = *share as f64 / 2f64.powi(32);
                let bound = f64::from(*pieces) * 2f64.powi(-32) + 1e-15;
                assert!(
                    (p - q).abs() <= bound,
                    "{id} {cell} {steps:?}: model {p}, drawn {q}"
                );
            }
        }
    }
}

/// The rollout's two-step tables ([`TwoStepRollouts`]), sampled [`TWO_STEP_DRAWS`] times per
/// non-terminal state of every grid on its own stream, against the model's two-step
/// distribution by Pearson's chi-square test, with Holm's correction over all states at
/// [`FAMILY_ALPHA`], as the single steps above.
#[test]
fn sampled_two_steps_follow_the_model_chi_square() {
    use rand_core::RngCore;
    let mut states: Vec<(String, f64, f64)> = Vec::new();
    for (id, world) in grids() {
        let tables = TwoStepRollouts::new(world);
        for s in (0..world.num_states()).filter(|&s| !world.is_terminal_index(s)) {
            let cell = world.cell_of(s).unwrap();
            let model = model_two_steps(world, s);
            let mut counts = vec![0u32; model.len()];
            let mut rng = rng::stream(0x2_57E9, states.len() as u64);
            for _ in 0..TWO_STEP_DRAWS {
                let steps = tables.two_steps(&cell, rng.next_u32()).unwrap();
                let k = model.iter().position(|o| o.0 == steps);
                let k = k.unwrap_or_else(|| panic!("{id} {cell}: {steps:?} is not in the model"));
                counts[k] += 1;
            }
            if model.len() < 2 {
                continue;
            }
            let statistic: f64 = model
                .iter()
                .zip(&counts)
                .map(|((_, p), &observed)| {
                    let expected = p * f64::from(TWO_STEP_DRAWS);
                    assert!(expected >= 5.0, "{id}: too few expected draws");
                    (f64::from(observed) - expected).powi(2) / expected
                })
                .sum();
            let dof = model.len() - 1;
            states.push((
                format!("{id} state {s} {cell}: counts {counts:?}, model {model:?}"),
                statistic,
                chi_square_survival(statistic, dof),
            ));
        }
    }
    assert!(states.len() > 100, "only {} states", states.len());
    assert_holm_accepts("states", TWO_STEP_DRAWS, &states);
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
