//! One MCTS decision, repeated: a fixed workload for a profiler, e.g.
//! `valgrind --tool=callgrind target/release/examples/decision study 20`.
//! Workloads: `study` (687-Gridworld, budget 10 000, depth 200), `best` (Bellman backups over
//! the model, one node per state, optimistic leaves) and `acrobot` (budget 500, depth 100).

use std::hint::black_box;
use tinyrl::env::{Acrobot, Cell, Environment, GRIDWORLD};
use tinyrl::mcts::{Backup, Entry, Heuristic, Mcts, Node, Settings, Transpositions, Tree};
use tinyrl::model::TabularModel;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let workload = args.get(1).map_or("study", String::as_str);
    let repeats: u64 = args.get(2).and_then(|n| n.parse().ok()).unwrap_or(10);
    let study = Settings::default();
    match workload {
        "study" => {
            let mcts = Mcts::new(&GRIDWORLD, study).unwrap();
            let mut pool = vec![Node::vacant(Cell::new(0, 0)); 10_001];
            for seed in 0..repeats {
                let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell()).unwrap();
                black_box(
                    mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                        .unwrap(),
                );
            }
        }
        "best" => {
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
            for seed in 0..repeats {
                let shared = Transpositions {
                    table: &mut table,
                    key: &key,
                };
                let mut tree =
                    Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell()).unwrap();
                black_box(
                    mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                        .unwrap(),
                );
            }
        }
        "acrobot" => {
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
            for seed in 0..repeats {
                let mut tree = Tree::new(&mut pool, start).unwrap();
                black_box(
                    mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                        .unwrap(),
                );
            }
        }
        other => {
            eprintln!("workload '{other}' is not allowed: use study, best or acrobot");
            std::process::exit(2);
        }
    }
}
