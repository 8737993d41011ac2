//! One MCTS decision at the study's settings: the 687-Gridworld at budget 10 000, depth 200,
//! and Acrobot at budget 500, depth 100 with random rollouts; plus the best preset's
//! gridworld decision (Bellman backups, transpositions, optimistic leaves).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tinyrl::env::{Acrobot, Cell, Environment, GRIDWORLD};
use tinyrl::mcts::{Backup, Entry, Heuristic, Mcts, Node, Settings, Transpositions, Tree};
use tinyrl::model::TabularModel;

fn gridworld(c: &mut Criterion) {
    let settings = Settings {
        budget: 10_000,
        depth: 200,
        c: 2.0,
        gamma: 0.99,
        ..Settings::default()
    };
    let mcts = Mcts::new(&GRIDWORLD, settings).unwrap();
    let mut pool = vec![Node::vacant(Cell::new(0, 0)); 10_001];
    let mut seed = 0;
    c.bench_function("gridworld decision (study: budget 10000, depth 200)", |b| {
        b.iter(|| {
            seed += 1;
            let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell()).unwrap();
            black_box(
                mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                    .unwrap(),
            )
        })
    });
    let best = Settings {
        c: 1.0,
        backup: Backup::Bellman,
        ..settings
    };
    let mcts = Mcts::new(&GRIDWORLD, best)
        .unwrap()
        .with_evaluator(Heuristic(|_: &Cell| 10.0))
        .with_model(GRIDWORLD);
    let key = |s: &Cell| GRIDWORLD.index_of(*s);
    let mut table = vec![Entry::VACANT; GRIDWORLD.num_states()];
    c.bench_function(
        "gridworld decision (best: bellman, transpositions, budget 10000)",
        |b| {
            b.iter(|| {
                seed += 1;
                let shared = Transpositions {
                    table: &mut table,
                    key: &key,
                };
                let mut tree =
                    Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell()).unwrap();
                black_box(
                    mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                        .unwrap(),
                )
            })
        },
    );
}

fn acrobot(c: &mut Criterion) {
    let env = Acrobot::default();
    let settings = Settings {
        budget: 500,
        depth: 100,
        c: 2.0,
        gamma: 1.0,
        ..Settings::default()
    };
    let mcts = Mcts::new(&env, settings).unwrap();
    let start = env.initial_state(&mut tinyrl::rng::seeded(0));
    let mut pool = vec![Node::vacant(start); 501];
    let mut seed = 0;
    c.bench_function(
        "acrobot decision (study: budget 500, depth 100, rollouts)",
        |b| {
            b.iter(|| {
                seed += 1;
                let mut tree = Tree::new(&mut pool, start).unwrap();
                black_box(
                    mcts.search(&mut tree, &mut tinyrl::rng::seeded(seed))
                        .unwrap(),
                )
            })
        },
    );
    let mut state = start;
    c.bench_function("acrobot step", |b| {
        b.iter(|| {
            let step = env
                .step(black_box(&state), 2, &mut tinyrl::rng::seeded(0))
                .unwrap();
            state = if step.terminated { start } else { step.state };
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = gridworld, acrobot
}
criterion_main!(benches);
