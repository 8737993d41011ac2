//! Training steps per second of each learner with its default settings: Acrobot with the
//! default tile coding (`TileCoder::acrobot`, 8 tilings) and the 687-Gridworld with one-hot
//! features.
//!
//! One iteration is one training episode from a fixed learner state (weights after warm-up
//! training), so the throughput reported is episodes/s; steps/s = episodes/s × the mean
//! episode length printed before each group.
//!
//! `cargo bench -p tinyrl --bench learners`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::time::Duration;
use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, TRACE_CAPACITY,
};
use tinyrl::env::{Acrobot, EnvId, Environment, GRIDWORLD};
use tinyrl::features::{Features, OneHot, TileCoder};
use tinyrl::policy::Learner;
use tinyrl::reinforce::{Reinforce, ReinforceConfig};

/// Benchmarks `learner` on `env`: warm up for `warm` episodes, measure the mean episode
/// length over 20 more, then time episodes with that many steps as the throughput.
fn bench_learner<E: Environment, L: Learner<E>>(
    c: &mut Criterion,
    name: &str,
    env: &E,
    learner: &mut L,
    warm: u32,
) {
    let mut rng = tinyrl::rng::seeded(1);
    for _ in 0..warm {
        learner.train_episode(env, &mut rng).unwrap();
    }
    let steps: u32 = (0..20)
        .map(|_| learner.train_episode(env, &mut rng).unwrap().length)
        .sum();
    let mut group = c.benchmark_group("learners");
    group.throughput(Throughput::Elements(u64::from(steps / 20)));
    group.measurement_time(Duration::from_secs(4));
    group.bench_function(name, |b| {
        b.iter(|| learner.train_episode(env, &mut rng).unwrap())
    });
    group.finish();
}

fn acrobot(c: &mut Criterion) {
    let env = Acrobot::default();
    let coder = TileCoder::acrobot();
    let n = coder.num_features();
    let id = EnvId::Acrobot;
    let (mut theta, mut w) = (vec![0.0f32; 3 * n], vec![0.0f32; n]);
    let mut l = Box::new(
        Reinforce::<_, _, 500>::new(ReinforceConfig::for_env(id), coder, 3, &mut theta, &mut w)
            .unwrap(),
    );
    bench_learner(c, "acrobot/reinforce", &env, &mut *l, 200);
    let (mut theta, mut w) = (vec![0.0f32; 3 * n], vec![0.0f32; n]);
    let mut l =
        ActorCritic::new(ActorCriticConfig::for_env(id), coder, 3, &mut theta, &mut w).unwrap();
    bench_learner(c, "acrobot/actor-critic", &env, &mut l, 200);
    let (mut theta, mut w) = (vec![0.0f32; 3 * n], vec![0.0f32; n]);
    let mut l = Box::new(
        ActorCriticLambda::<_, TRACE_CAPACITY>::new(
            ActorCriticLambdaConfig::for_env(id),
            coder,
            3,
            &mut theta,
            &mut w,
        )
        .unwrap(),
    );
    bench_learner(c, "acrobot/actor-critic-lambda", &env, &mut *l, 200);
}

fn gridworld(c: &mut Criterion) {
    let features = OneHot::new(&GRIDWORLD);
    let id = EnvId::Gridworld;
    let (mut theta, mut w) = (vec![0.0f32; 4 * 23], vec![0.0f32; 23]);
    let mut l = ActorCritic::new(
        ActorCriticConfig::for_env(id),
        features,
        4,
        &mut theta,
        &mut w,
    )
    .unwrap();
    bench_learner(c, "gridworld/actor-critic", &GRIDWORLD, &mut l, 500);
}

criterion_group!(benches, acrobot, gridworld);
criterion_main!(benches);
