//! One MCTS decision at the study's settings: the 687-Gridworld at budget 10 000, depth 200,
//! and Acrobot at budget 500, depth 100 with random rollouts; plus the best preset's
//! gridworld decision (Bellman backups, transpositions, optimistic leaves).

mod decisions;

use criterion::{Criterion, criterion_group, criterion_main};
use decisions::{Workload, with_decider};
use std::hint::black_box;
use tinyrl::env::{Acrobot, Environment};

fn decisions(c: &mut Criterion) {
    for workload in Workload::ALL {
        with_decider(workload, |decide| {
            let mut seed = 0;
            c.bench_function(workload.label(), |b| {
                b.iter(|| {
                    seed += 1;
                    black_box(decide(seed))
                })
            });
        });
    }
}

fn acrobot_step(c: &mut Criterion) {
    let env = Acrobot::default();
    let start = env.initial_state(&mut tinyrl::rng::seeded(0));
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
    targets = decisions, acrobot_step
}
criterion_main!(benches);
