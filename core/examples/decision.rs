//! One MCTS decision, repeated: a fixed workload for a profiler, e.g.
//! `valgrind --tool=callgrind target/release/examples/decision study 20`.
//! Workloads: `study` (687-Gridworld, budget 10 000, depth 200), `best` (Bellman backups over
//! the model, one node per state, optimistic leaves) and `acrobot` (budget 500, depth 100),
//! the same decisions `cargo bench --bench mcts` times.

#[path = "../benches/decisions/mod.rs"]
mod decisions;

use decisions::{Workload, with_decider};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("study", String::as_str);
    let repeats: u64 = args.get(2).and_then(|n| n.parse().ok()).unwrap_or(10);
    let Some(workload) = Workload::from_name(name) else {
        eprintln!("workload '{name}' is not allowed: use study, best or acrobot");
        std::process::exit(2);
    };
    with_decider(workload, |decide| {
        for seed in 0..repeats {
            black_box(decide(seed));
        }
    });
}
