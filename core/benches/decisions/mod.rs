//! The MCTS decisions that `benches/mcts.rs` times and `examples/decision.rs` repeats for a
//! profiler, set up in one place so both measure the same workload. Each of the two uses a
//! part of it (the bench the labels, the example the names), hence `dead_code`.
#![allow(dead_code)]

use tinyrl::env::{Acrobot, Cell, Environment, GRIDWORLD, TwoStepRollouts};
use tinyrl::mcts::{
    Backup, Entry, Heuristic, Mcts, Node, SearchResult, Settings, Transpositions, Tree,
};
use tinyrl::model::TabularModel;

/// One decision's workload.
#[derive(Clone, Copy, Debug)]
pub enum Workload {
    /// The study's 687-Gridworld search: budget 10 000, depth 200, c = 2, γ = 0.99.
    Study,
    /// The best preset on the gridworld: Bellman backups over the model, one node per state,
    /// optimistic leaves, c = 1.
    Best,
    /// The study's Acrobot search: budget 500, depth 100, random rollouts, γ = 1.
    Acrobot,
}

impl Workload {
    /// Every workload, in the order the bench runs them.
    pub const ALL: [Workload; 3] = [Workload::Study, Workload::Best, Workload::Acrobot];

    /// The name the example takes on its command line.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|w| w.name() == name)
    }

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Workload::Study => "study",
            Workload::Best => "best",
            Workload::Acrobot => "acrobot",
        }
    }

    /// The bench's label.
    pub fn label(self) -> &'static str {
        match self {
            Workload::Study => "gridworld decision (study: budget 10000, depth 200)",
            Workload::Best => "gridworld decision (best: bellman, transpositions, budget 10000)",
            Workload::Acrobot => "acrobot decision (study: budget 500, depth 100, rollouts)",
        }
    }
}

/// Sets up `workload` (its search, pool and table, allocated once) and hands `run` a function
/// that makes one decision from the root with the generator seeded by its argument.
pub fn with_decider<T>(
    workload: Workload,
    run: impl FnOnce(&mut dyn FnMut(u64) -> SearchResult) -> T,
) -> T {
    let study = Settings::default();
    match workload {
        Workload::Study => {
            let rollouts = TwoStepRollouts::new(&GRIDWORLD);
            let mcts = Mcts::new(&GRIDWORLD, study)
                .unwrap()
                .with_evaluator(&rollouts);
            let mut pool = vec![Node::vacant(Cell::new(0, 0)); 10_001];
            run(&mut |seed| {
                let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell()).unwrap();
                mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                    .unwrap()
            })
        }
        Workload::Best => {
            let best = Settings {
                c: 1.0,
                backup: Backup::Bellman,
                ..study
            };
            let mcts = Mcts::new(&GRIDWORLD, best)
                .unwrap()
                .with_evaluator(Heuristic(|_: &Cell| 10.0))
                .with_model(GRIDWORLD);
            let key = |s: &Cell| GRIDWORLD.index_of(*s);
            let mut table = vec![Entry::VACANT; GRIDWORLD.num_states()];
            let mut pool = vec![Node::vacant(Cell::new(0, 0)); GRIDWORLD.num_states()];
            run(&mut |seed| {
                let shared = Some(Transpositions {
                    table: &mut table,
                    key,
                });
                let mut tree =
                    Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell()).unwrap();
                mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                    .unwrap()
            })
        }
        Workload::Acrobot => {
            let env = Acrobot::default();
            let settings = Settings {
                budget: 500,
                depth: 100,
                gamma: 1.0,
                ..study
            };
            let mcts = Mcts::new(&env, settings).unwrap();
            let start = env.initial_state(&mut tinyrl::rng::seeded(0));
            let mut pool = vec![Node::vacant(start); 501];
            run(&mut |seed| {
                let mut tree = Tree::new(&mut pool, start).unwrap();
                mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                    .unwrap()
            })
        }
    }
}
