//! Nanoseconds per `Environment::step` for every built-in environment, from realistic states.
//!
//! Each benchmark cycles through 1024 (state, action) pairs recorded beforehand: a random walk
//! for the grids (uniform starts, so every part of the map shows up; restarted at terminal
//! states) and random-action episodes for Acrobot. One iteration is one step.
//!
//! `cargo bench -p tinyrl --bench env_step`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use tinyrl::env::{Acrobot, EnvId, Environment, StartRule};
use tinyrl::rng;

/// How many recorded (state, action) pairs a benchmark cycles through (a power of two).
const PAIRS: usize = 1024;

/// `PAIRS` (state, action) pairs from random-action episodes of `env`, each restarted from
/// the start distribution when it ends.
fn record<E: Environment>(env: &E) -> Vec<(E::State, usize)> {
    let mut rng = rng::seeded(2024);
    let mut state = env.initial_state(&mut rng);
    let mut pairs = Vec::with_capacity(PAIRS);
    let mut steps = 0;
    while pairs.len() < PAIRS {
        let action = rng::below(&mut rng, env.num_actions() as u32) as usize;
        pairs.push((state, action));
        let step = env
            .step(&state, action, &mut rng)
            .expect("a recorded state is valid");
        steps += 1;
        state = if step.terminated || steps == env.time_limit() {
            steps = 0;
            env.initial_state(&mut rng)
        } else {
            step.state
        };
    }
    pairs
}

fn bench_steps<E: Environment>(c: &mut Criterion, name: &str, env: &E) {
    let pairs = record(env);
    let mut rng = rng::seeded(7);
    let mut i = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (state, action) = &pairs[i];
            i = (i + 1) % PAIRS;
            black_box(env.step(black_box(state), black_box(*action), &mut rng))
        })
    });
}

fn env_step(c: &mut Criterion) {
    for id in EnvId::ALL {
        match id.grid() {
            Some(grid) => bench_steps(c, id.name(), &grid.with_start(StartRule::Uniform)),
            None => bench_steps(c, id.name(), &Acrobot::default()),
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = env_step
}
criterion_main!(benches);
