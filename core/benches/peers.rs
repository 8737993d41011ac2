//! The study's 687-Gridworld decision (budget 10 000, depth 200, c = 2, γ = 0.99, random
//! rollouts) by tinyrl and by the MCTS crates a Rust user would pick instead, in one run:
//!
//! - `treant` 0.4 with closed-loop chance nodes: after an action the state waits for its slip,
//!   and the slip's outcomes, with the model's probabilities, are the chance node's children;
//! - `mcts` 0.3, open-loop: an action samples its slip when it is applied, so a node stands for
//!   an action sequence, not a state (it does less work per iteration and is wrong under
//!   randomness, see `tinyrl::mcts`).
//!
//! Both back up one number per iteration, the state's evaluation, so a state carries the
//! discounted return collected since the root; a leaf adds the discounted return of a random
//! rollout (tinyrl's [`TwoStepRollouts`], the same walk tinyrl's study search takes) and
//! reports it in millionths as the `i64` the crates sum. Their UCT is
//! `Q + C·2·sqrt(ln(N + 1) / n)`, so `C = c·10⁶ / 2` is tinyrl's `c` in those units. Each
//! decision builds its search anew, as tinyrl's does, from a generator seeded by the decision's
//! number; the crates search on one thread.

mod decisions;

use criterion::{Criterion, criterion_group, criterion_main};
use decisions::{Workload, with_decider};
use rand_core::SeedableRng;
use std::cell::RefCell;
use std::hint::black_box;
use tinyrl::env::{Cell, GRIDWORLD, Step, TwoStepRollouts};
use tinyrl::mcts::Evaluator;
use tinyrl::model::TabularModel;
use tinyrl::rng::Xoshiro256PlusPlus;

const BUDGET: u64 = 10_000;
const DEPTH: u32 = 200;
const GAMMA: f64 = 0.99;
/// Returns in millionths: the crates sum `i64` evaluations.
const SCALE: f64 = 1e6;
/// tinyrl's c = 2 in the crates' units.
const EXPLORATION: f64 = 2.0 * SCALE / 2.0;

thread_local! {
    /// The generator of the slips (open loop) and the rollouts: the crates' evaluators and
    /// states take none.
    static RNG: RefCell<Xoshiro256PlusPlus> = RefCell::new(Xoshiro256PlusPlus::seed_from_u64(0));
    /// The rollout's tables, built once.
    static ROLLOUTS: TwoStepRollouts = TwoStepRollouts::new(&GRIDWORLD);
}

/// A gridworld state as the crates see it: the cell, the action waiting for its slip (closed
/// loop), and what the path from the root has collected.
#[derive(Clone, Debug)]
struct Walk {
    cell: Cell,
    pending: Option<usize>,
    terminated: bool,
    depth: u32,
    /// The discounted return since the root, and γ^depth.
    collected: f64,
    discount: f64,
}

/// A move: an action, or (closed loop) the slip outcome of the pending action, by its index in
/// the model's outcome list.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Move {
    Action(usize),
    Outcome(usize),
}

impl Walk {
    fn root() -> Self {
        Self {
            cell: GRIDWORLD.start_cell(),
            pending: None,
            terminated: false,
            depth: 0,
            collected: 0.0,
            discount: 1.0,
        }
    }

    fn actions(&self) -> Vec<Move> {
        if self.pending.is_some() || self.terminated || self.depth >= DEPTH {
            Vec::new()
        } else {
            (0..4).map(Move::Action).collect()
        }
    }

    fn enter(&mut self, step: Step<Cell>) {
        self.collected += self.discount * step.reward;
        self.discount *= GAMMA;
        self.depth += 1;
        (self.cell, self.terminated) = (step.state, step.terminated);
    }

    /// The pending action's outcomes and their probabilities, from the model.
    fn outcomes(&self) -> Option<Vec<(Move, f64)>> {
        let action = self.pending?;
        let state = GRIDWORLD.index_of(self.cell)?;
        let outcomes = GRIDWORLD.transitions(state, action).ok()?;
        Some(
            outcomes
                .iter()
                .enumerate()
                .map(|(k, t)| (Move::Outcome(k), t.probability))
                .collect(),
        )
    }

    /// Applies the `k`th outcome of the pending action.
    fn resolve(&mut self, k: usize) {
        let (Some(action), Some(state)) = (self.pending.take(), GRIDWORLD.index_of(self.cell))
        else {
            return;
        };
        let t = GRIDWORLD.transitions(state, action).unwrap()[k];
        let state = GRIDWORLD.cell_of(t.next).unwrap();
        self.enter(Step {
            state,
            reward: t.reward,
            terminated: t.terminal,
        });
    }

    /// The return since the root plus a random rollout's, in millionths.
    fn evaluate(&self) -> i64 {
        let rest = if self.terminated || self.pending.is_some() {
            0.0
        } else {
            ROLLOUTS
                .with(|rollouts| {
                    RNG.with_borrow_mut(|rng| {
                        let steps = DEPTH - self.depth;
                        rollouts.evaluate(&GRIDWORLD, &self.cell, steps, GAMMA as f32, rng)
                    })
                })
                .unwrap()
        };
        ((self.collected + self.discount * f64::from(rest)) * SCALE) as i64
    }
}

mod closed_loop {
    use super::{Move, Walk};
    use treant::tree_policy::UCTPolicy;
    use treant::{Evaluator, GameState, MCTS, MCTSManager, SearchHandle};

    impl GameState for Walk {
        type Move = Move;
        type Player = ();
        type MoveList = Vec<Move>;

        fn current_player(&self) {}
        fn available_moves(&self) -> Vec<Move> {
            self.actions()
        }
        fn make_move(&mut self, mov: &Move) {
            match *mov {
                Move::Action(a) => self.pending = Some(a),
                Move::Outcome(k) => self.resolve(k),
            }
        }
        fn chance_outcomes(&self) -> Option<Vec<(Move, f64)>> {
            self.outcomes()
        }
    }

    pub(super) struct Rollouts;

    impl Evaluator<Search> for Rollouts {
        type StateEvaluation = i64;
        fn evaluate_new_state(
            &self,
            state: &Walk,
            moves: &Vec<Move>,
            _: Option<SearchHandle<Search>>,
        ) -> (Vec<()>, i64) {
            (vec![(); moves.len()], state.evaluate())
        }
        fn evaluate_existing_state(&self, _: &Walk, value: &i64, _: SearchHandle<Search>) -> i64 {
            *value
        }
        fn interpret_evaluation_for_player(&self, value: &i64, _: &()) -> i64 {
            *value
        }
    }

    #[derive(Default)]
    pub(super) struct Search;

    impl MCTS for Search {
        type State = Walk;
        type Eval = Rollouts;
        type TreePolicy = UCTPolicy;
        type NodeData = ();
        type TranspositionTable = ();
        type ExtraThreadData = ();
        fn closed_loop_chance(&self) -> bool {
            true
        }
        fn max_playout_depth(&self) -> usize {
            2 * super::DEPTH as usize
        }
    }

    pub(super) fn decide() -> Option<Move> {
        let policy = UCTPolicy::new(super::EXPLORATION);
        let mut search = MCTSManager::new(Walk::root(), Search, Rollouts, policy, ());
        search.playout_n(super::BUDGET);
        search.best_move()
    }
}

mod open_loop {
    use super::{Move, RNG, Walk};
    use mcts::tree_policy::UCTPolicy;
    use mcts::{Evaluator, GameState, MCTS, MCTSManager, SearchHandle};
    use tinyrl::env::{Environment, GRIDWORLD};

    /// The open-loop game: an action's slip is drawn when it is applied.
    #[derive(Clone, Debug)]
    pub(super) struct Sampled(Walk);

    impl GameState for Sampled {
        type Move = Move;
        type Player = ();
        type MoveList = Vec<Move>;

        fn current_player(&self) {}
        fn available_moves(&self) -> Vec<Move> {
            self.0.actions()
        }
        /// A path of the tree may go on past where this sample ended: nothing happens there.
        fn make_move(&mut self, mov: &Move) {
            if let (Move::Action(a), false) = (*mov, self.0.terminated) {
                let step = RNG.with_borrow_mut(|rng| GRIDWORLD.step(&self.0.cell, a, rng));
                self.0.enter(step.unwrap());
            }
        }
    }

    pub(super) struct Rollouts;

    impl Evaluator<Search> for Rollouts {
        type StateEvaluation = i64;
        fn evaluate_new_state(
            &self,
            state: &Sampled,
            moves: &Vec<Move>,
            _: Option<SearchHandle<Search>>,
        ) -> (Vec<()>, i64) {
            (vec![(); moves.len()], state.0.evaluate())
        }
        fn evaluate_existing_state(
            &self,
            state: &Sampled,
            _: &i64,
            _: SearchHandle<Search>,
        ) -> i64 {
            // Open loop: the state reached this time is a new sample.
            state.0.evaluate()
        }
        fn interpret_evaluation_for_player(&self, value: &i64, _: &()) -> i64 {
            *value
        }
    }

    #[derive(Default)]
    pub(super) struct Search;

    impl MCTS for Search {
        type State = Sampled;
        type Eval = Rollouts;
        type TreePolicy = UCTPolicy;
        type NodeData = ();
        type TranspositionTable = ();
        type ExtraThreadData = ();
    }

    pub(super) fn decide() -> Option<Move> {
        let policy = UCTPolicy::new(super::EXPLORATION);
        let mut search = MCTSManager::new(Sampled(Walk::root()), Search, Rollouts, policy, ());
        search.playout_n(super::BUDGET);
        search.best_move()
    }
}

fn peers(c: &mut Criterion) {
    let mut group = c.benchmark_group("gridworld decision (study: budget 10000, depth 200)");
    with_decider(Workload::Study, |decide| {
        let mut seed = 0;
        group.bench_function("tinyrl", |b| {
            b.iter(|| {
                seed += 1;
                black_box(decide(seed))
            })
        });
    });
    let seeded = |seed: u64| RNG.set(Xoshiro256PlusPlus::seed_from_u64(seed));
    // What each chose on the first seeds (the start's optimal actions are right and down).
    let chosen = |decide: fn() -> Option<Move>| {
        (1..=5)
            .map(|seed| {
                seeded(seed);
                decide()
            })
            .collect::<Vec<_>>()
    };
    eprintln!("treant chose {:?}", chosen(closed_loop::decide));
    eprintln!("mcts chose {:?}", chosen(open_loop::decide));
    let mut seed = 0;
    group.bench_function("treant (closed loop)", |b| {
        b.iter(|| {
            seed += 1;
            seeded(seed);
            black_box(closed_loop::decide())
        })
    });
    group.bench_function("mcts (open loop)", |b| {
        b.iter(|| {
            seed += 1;
            seeded(seed);
            black_box(open_loop::decide())
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = peers
}
criterion_main!(benches);
