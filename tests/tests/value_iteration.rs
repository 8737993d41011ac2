//! Value iteration and exact policy evaluation against an independent oracle (a dense linear
//! solve of the Bellman expectation equation) and against reference values, each labelled with
//! its source (one published, the others from this solver or a closed form).

use tinyrl::env::{
    CAT_MONSTERS, CLIFF_WALKING, CLIFF_WALKING_TERMINAL, CliffRule, EnvId, GRIDWORLD, GridWorld,
    Layout, Rewards, Slip, StartRule,
};
use tinyrl::model::{
    Convergence, DeterministicPolicy, SolveError, TabularModel, TabularPolicy, Tolerance,
    UniformPolicy, evaluate_policy, goal_distance_bounds, reaches_terminal, value_iteration,
};

/// Solves `a · x = b` for a square, non-singular `a` (row-major, `n × n`) by Gaussian
/// elimination with partial pivoting. Written here, independent of the crate's solvers.
fn solve_dense(mut a: Vec<f64>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    assert_eq!(a.len(), n * n);
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap();
        assert!(a[pivot * n + col].abs() > 1e-12, "singular system");
        if pivot != col {
            for k in 0..n {
                a.swap(col * n + k, pivot * n + k);
            }
            b.swap(col, pivot);
        }
        for row in col + 1..n {
            let factor = a[row * n + col] / a[col * n + col];
            if factor != 0.0 {
                for k in col..n {
                    a[row * n + k] -= factor * a[col * n + k];
                }
                b[row] -= factor * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let tail: f64 = (row + 1..n).map(|k| a[row * n + k] * x[k]).sum();
        x[row] = (b[row] - tail) / a[row * n + row];
    }
    x
}

/// V^π by solving (I − γ P_π) v = r_π, with terminal states fixed at 0 and nothing
/// bootstrapped after a terminal transition.
fn exact_value<M: TabularModel, P: TabularPolicy>(model: &M, gamma: f64, policy: &P) -> Vec<f64> {
    let n = model.num_states();
    let mut a = vec![0.0; n * n];
    let mut b = vec![0.0; n];
    for s in 0..n {
        a[s * n + s] = 1.0;
        if model.is_terminal_index(s) {
            continue;
        }
        for action in 0..model.num_actions() {
            let p = policy.probability(s, action);
            if p == 0.0 {
                continue;
            }
            for t in model.transitions(s, action).unwrap() {
                b[s] += p * t.probability * t.reward;
                if !t.terminal {
                    a[s * n + t.next] -= gamma * p * t.probability;
                }
            }
        }
    }
    solve_dense(a, b)
}

/// Q(s, a) under `values`, computed here from the raw transitions.
fn q(model: &GridWorld, gamma: f64, values: &[f64], s: usize, a: usize) -> f64 {
    model
        .transitions(s, a)
        .unwrap()
        .iter()
        .map(|t| {
            t.probability
                * (t.reward
                    + if t.terminal {
                        0.0
                    } else {
                        gamma * values[t.next]
                    })
        })
        .sum()
}

fn solve(world: &GridWorld, gamma: f64) -> (Vec<f64>, Convergence) {
    let mut v = vec![0.0; world.num_states()];
    let run = value_iteration(world, gamma, Tolerance::default(), &mut v).unwrap();
    assert!(run.converged, "{run:?}");
    (v, run)
}

fn grids() -> impl Iterator<Item = (EnvId, &'static GridWorld)> {
    EnvId::ALL
        .into_iter()
        .filter_map(|id| id.grid().map(|g| (id, g)))
}

/// V* from value iteration equals the exact value of its greedy policy, and that exact value
/// admits no improving action anywhere (so the policy is optimal and V* is its value).
#[test]
fn value_iteration_matches_exact_solve_of_its_greedy_policy() {
    for (id, world) in grids() {
        for gamma in [id.default_gamma(), 0.9] {
            let (v, _) = solve(world, gamma);
            let greedy: Vec<usize> = (0..world.num_states())
                .map(|s| {
                    (0..4)
                        .max_by(|&a, &b| {
                            q(world, gamma, &v, s, a).total_cmp(&q(world, gamma, &v, s, b))
                        })
                        .unwrap()
                })
                .collect();
            let policy = |s: usize, a: usize| if greedy[s] == a { 1.0 } else { 0.0 };
            let exact = exact_value(world, gamma, &policy);
            for s in 0..world.num_states() {
                assert!(
                    (v[s] - exact[s]).abs() <= 1e-9,
                    "{id} γ={gamma} state {s}: VI {} exact {}",
                    v[s],
                    exact[s]
                );
                for a in 0..4 {
                    assert!(
                        q(world, gamma, &exact, s, a) <= exact[s] + 1e-9,
                        "{id} γ={gamma}: action {a} improves state {s}"
                    );
                }
            }
        }
    }
}

#[test]
fn uniform_policy_evaluation_matches_exact_solve() {
    for (id, world) in grids() {
        for gamma in [id.default_gamma(), 0.9] {
            let mut v = vec![0.0; world.num_states()];
            let run = evaluate_policy(
                world,
                gamma,
                &UniformPolicy(4),
                Tolerance::default(),
                &mut v,
            )
            .unwrap();
            assert!(run.converged, "{id} {run:?}");
            let exact = exact_value(world, gamma, &UniformPolicy(4));
            for s in 0..world.num_states() {
                assert!(
                    (v[s] - exact[s]).abs() <= 1e-9,
                    "{id} γ={gamma} state {s}: {} vs {}",
                    v[s],
                    exact[s]
                );
            }
        }
    }
}

/// V*(start) against values from outside the solver under test, each labelled with where it
/// comes from. Only the first is published; the others pin the solution so a change shows.
#[test]
fn reference_start_values() {
    let cases: [(&GridWorld, f64, f64, &str); 4] = [
        (&GRIDWORLD, 0.9, 4.0187, "published by the CS 687 course"),
        (
            &GRIDWORLD,
            0.95,
            6.3930,
            "not published: value iteration here, agreeing with the dense solve above",
        ),
        (
            &CAT_MONSTERS,
            0.925,
            2.6639,
            "not published: value iteration here, agreeing with the dense solve above",
        ),
        (
            &CLIFF_WALKING,
            0.9,
            -7.4581,
            "closed form: −(1 − 0.9¹³)/(1 − 0.9), thirteen steps of −1 along the cliff",
        ),
    ];
    for (world, gamma, reference, source) in cases {
        let (v, _) = solve(world, gamma);
        let start = v[world.start_index()];
        println!("γ={gamma}: V*(start) = {start:.6} (reference {reference}, {source})");
        assert!(
            (start - reference).abs() <= 1e-4,
            "γ={gamma}: V*(start) = {start}, reference {reference} ({source})"
        );
    }
    let (v, _) = solve(&CLIFF_WALKING, 0.9);
    let path = -(1.0 - 0.9f64.powi(13)) / (1.0 - 0.9);
    assert!((v[CLIFF_WALKING.start_index()] - path).abs() <= 1e-9);
}

#[test]
fn gamma_outside_zero_one_is_an_error() {
    let mut v = vec![0.0; GRIDWORLD.num_states()];
    for gamma in [
        0.0,
        -0.0,
        -0.5,
        1.0 + 1e-12,
        2.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ] {
        let vi = value_iteration(&GRIDWORLD, gamma, Tolerance::default(), &mut v);
        assert!(
            matches!(vi, Err(SolveError::Gamma(g)) if g.to_bits() == gamma.to_bits()),
            "{gamma}: {vi:?}"
        );
        let pe = evaluate_policy(
            &GRIDWORLD,
            gamma,
            &UniformPolicy(4),
            Tolerance::default(),
            &mut v,
        );
        assert!(matches!(pe, Err(SolveError::Gamma(_))), "{gamma}: {pe:?}");
    }
    // Other bad arguments are errors as well.
    let bad_tol = Tolerance {
        tol: 0.0,
        ..Tolerance::default()
    };
    assert!(matches!(
        value_iteration(&GRIDWORLD, 0.9, bad_tol, &mut v),
        Err(SolveError::Tolerance(_))
    ));
    let mut short = vec![0.0; 3];
    assert_eq!(
        value_iteration(&GRIDWORLD, 0.9, Tolerance::default(), &mut short),
        Err(SolveError::Length {
            expected: 23,
            actual: 3
        })
    );
    let not_a_distribution = |_: usize, _: usize| 0.5;
    assert!(matches!(
        evaluate_policy(
            &GRIDWORLD,
            0.9,
            &not_a_distribution,
            Tolerance::default(),
            &mut v
        ),
        Err(SolveError::Policy(_))
    ));
}

/// With γ = 1, Cliff Walking still has a solution (proper policies reach the goal, and every
/// improper one pays −1 forever), so value iteration converges — to −13 at the start, the
/// thirteen-step path. A run capped below what it needs says it did not converge.
#[test]
fn undiscounted_cliff_walking_converges_and_a_capped_run_says_it_did_not() {
    for world in [&CLIFF_WALKING, &CLIFF_WALKING_TERMINAL] {
        let mut v = vec![0.0; world.num_states()];
        let run = value_iteration(world, 1.0, Tolerance::default(), &mut v).unwrap();
        assert!(run.converged, "{run:?}");
        assert!(
            (v[world.start_index()] - -13.0).abs() <= 1e-9,
            "{}",
            v[world.start_index()]
        );
        let capped = Tolerance {
            max_iterations: 3,
            ..Tolerance::default()
        };
        let mut w = vec![0.0; world.num_states()];
        let short = value_iteration(world, 1.0, capped, &mut w).unwrap();
        assert!(!short.converged, "{short:?}");
        assert_eq!(short.iterations, 3);
        assert!(short.residual > capped.tol);
    }
}

/// Follows `actions` from state `s` on a deterministic model for as many moves as there are
/// states (a walk that ends must end by then); true if it enters a terminal state.
fn walk_ends(model: &GridWorld, actions: &[u8], mut s: usize) -> bool {
    for _ in 0..model.num_states() {
        if model.is_terminal_index(s) {
            return true;
        }
        let outcomes = model.transitions(s, usize::from(actions[s])).unwrap();
        assert_eq!(outcomes.len(), 1, "Cliff Walking is deterministic");
        s = outcomes[0].next;
    }
    model.is_terminal_index(s)
}

proptest::proptest! {
    /// For any deterministic policy on both Cliff Walkings, `reaches_terminal` marks exactly
    /// the states from which walking the policy ends.
    #[test]
    fn reaches_terminal_matches_walking_the_policy(
        actions in proptest::collection::vec(0u8..4, 48),
        terminal_cliff in proptest::bool::ANY,
    ) {
        let world = if terminal_cliff { &CLIFF_WALKING_TERMINAL } else { &CLIFF_WALKING };
        let n = world.num_states();
        let actions = &actions[..n];
        let mut reach = vec![false; n];
        let count = reaches_terminal(world, &DeterministicPolicy(actions), &mut reach).unwrap();
        for (s, &marked) in reach.iter().enumerate() {
            proptest::prop_assert_eq!(marked, walk_ends(world, actions, s), "state {}", s);
        }
        proptest::prop_assert_eq!(count, reach.iter().filter(|&&r| r).count());
    }
}

#[test]
fn reaches_terminal_refuses_a_wrong_length() {
    let mut reach = vec![false; 3];
    assert_eq!(
        reaches_terminal(&GRIDWORLD, &UniformPolicy(4), &mut reach),
        Err(SolveError::Length {
            expected: GRIDWORLD.num_states(),
            actual: 3
        })
    );
}

/// U from [`goal_distance_bounds`] and V* from value iteration for `world` at `gamma`.
fn bound_and_v_star(world: &GridWorld, gamma: f64) -> (Vec<f32>, Vec<f64>) {
    let mut u = vec![f32::NAN; world.num_states()];
    goal_distance_bounds(world, gamma, &mut u).unwrap();
    let mut v = vec![0.0; world.num_states()];
    assert!(
        value_iteration(world, gamma, Tolerance::default(), &mut v)
            .unwrap()
            .converged
    );
    (u, v)
}

/// Asserts U(s) ≥ V*(s) in every state, up to the rounding of U to `f32`.
fn assert_bounds_v_star(world: &GridWorld, gamma: f64) {
    let (u, v) = bound_and_v_star(world, gamma);
    for (s, (&u, &v)) in u.iter().zip(&v).enumerate() {
        let slack = 1e-6 * (1.0 + v.abs());
        assert!(
            f64::from(u) >= v - slack,
            "γ {gamma}, state {s}: U {u} < V* {v}"
        );
    }
}

/// The distance-aware bound is an upper bound on V* on every built-in grid.
#[test]
fn goal_distance_bounds_are_at_least_v_star_on_every_grid() {
    for (id, world) in grids() {
        for gamma in [id.default_gamma(), 0.9, 0.5] {
            assert_bounds_v_star(world, gamma);
        }
        let mut u = vec![0.0; world.num_states()];
        assert_eq!(
            goal_distance_bounds(world, 0.9, &mut u),
            Ok(world.num_states()),
            "{id}"
        );
    }
}

/// A one-row deterministic corridor `S...G`, whose only choice is how fast to walk.
fn corridor(map: &'static str, step: f64, goal: f64) -> GridWorld {
    GridWorld::new(Layout {
        map,
        slip: Slip::DETERMINISTIC,
        rewards: Rewards {
            step,
            goal,
            hazard: 0.0,
            cliff: 0.0,
        },
        cliff: CliffRule::BackToStart,
        start: StartRule::Fixed,
        time_limit: 100,
    })
    .unwrap()
}

/// Where walking straight to the goal is optimal, the bound is V* itself: with rewards
/// 0 and 10 (V* = 10·γ^(d−1)) and with −1 a step (V* = −(1 − γ^(d−1))/(1 − γ), or −(d − 1) at γ = 1).
#[test]
fn goal_distance_bounds_equal_v_star_on_a_deterministic_corridor() {
    for (step, goal, gammas) in [
        (0.0, 10.0, &[0.99, 0.5, 1.0][..]),
        (-1.0, 0.0, &[0.9, 1.0][..]),
    ] {
        let world = corridor("S.....G", step, goal);
        for &gamma in gammas {
            let (u, v) = bound_and_v_star(&world, gamma);
            for (s, (&u, &v)) in u.iter().zip(&v).enumerate() {
                assert!(
                    (f64::from(u) - v).abs() <= 1e-5 * (1.0 + v.abs()),
                    "γ {gamma}, {s}: {u} vs {v}"
                );
            }
        }
    }
}

/// States walled off from every terminal get the bound of an endless episode, b/(1 − γ).
#[test]
fn goal_distance_bounds_without_a_reachable_terminal_are_the_endless_bound() {
    let world = corridor("S.#G", -1.0, 5.0);
    let mut u = vec![0.0; world.num_states()];
    // Two open cells reach nothing; the goal is terminal (and unreachable).
    assert_eq!(goal_distance_bounds(&world, 0.9, &mut u), Ok(1));
    for s in (0..world.num_states()).filter(|&s| !world.is_terminal_index(s)) {
        assert!((f64::from(u[s]) - -10.0).abs() < 1e-5, "{s}: {}", u[s]);
    }
}

#[test]
fn goal_distance_bounds_refuse_bad_inputs() {
    let mut u = vec![0.0; 3];
    assert_eq!(
        goal_distance_bounds(&GRIDWORLD, 0.9, &mut u),
        Err(SolveError::Length {
            expected: GRIDWORLD.num_states(),
            actual: 3
        })
    );
    let mut u = vec![0.0; GRIDWORLD.num_states()];
    for gamma in [0.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            goal_distance_bounds(&GRIDWORLD, gamma, &mut u),
            Err(SolveError::Gamma(_))
        ));
    }
    // At γ = 1 a positive reward forever has no bound.
    let world = corridor("S..G", 1.0, 0.0);
    let mut u = vec![0.0; world.num_states()];
    assert_eq!(
        goal_distance_bounds(&world, 1.0, &mut u),
        Err(SolveError::Unbounded(1.0))
    );
    assert!(goal_distance_bounds(&world, 0.9, &mut u).is_ok());
}

/// A random layout of up to 5 × 6 cells: one start, the other cells drawn from every glyph.
fn random_layout() -> impl proptest::strategy::Strategy<Value = Layout> {
    use proptest::prelude::*;
    let reward = || -10.0..10.0f64;
    (
        1usize..=5,
        1usize..=6,
        proptest::collection::vec(0usize..7, 30),
        any::<prop::sample::Index>(),
        prop_oneof![
            Just(Slip::DETERMINISTIC),
            Just(GRIDWORLD.layout().slip),
            (0.0..1.0f64).prop_map(|p| Slip {
                intended: 1.0 - p,
                veer_right: p / 2.0,
                veer_left: p / 4.0,
                stay: p / 4.0
            }),
        ],
        (reward(), reward(), reward(), reward()),
        any::<bool>(),
    )
        .prop_map(
            |(rows, cols, glyphs, start, slip, (step, goal, hazard, cliff), ends)| {
                let mut cells: Vec<u8> = glyphs[..rows * cols]
                    .iter()
                    .map(|&g| b".#GWMC."[g])
                    .collect();
                cells[start.index(rows * cols)] = b'S';
                let map: Vec<String> = cells
                    .chunks(cols)
                    .map(|r| String::from_utf8(r.to_vec()).unwrap())
                    .collect();
                Layout {
                    map: Box::leak(map.join("\n").into_boxed_str()),
                    slip,
                    rewards: Rewards {
                        step,
                        goal,
                        hazard,
                        cliff,
                    },
                    cliff: if ends {
                        CliffRule::EndsEpisode
                    } else {
                        CliffRule::BackToStart
                    },
                    start: StartRule::Fixed,
                    time_limit: 100,
                }
            },
        )
}

proptest::proptest! {
    /// On random layouts, slips and rewards, U(s) ≥ V*(s) in every state.
    #[test]
    fn goal_distance_bounds_are_at_least_v_star_on_random_layouts(
        layout in random_layout(),
        gamma in 0.3..0.99f64,
    ) {
        let world = GridWorld::new(layout).unwrap();
        assert_bounds_v_star(&world, gamma);
    }
}
