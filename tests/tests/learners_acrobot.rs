//! Acrobot learning thresholds (γ = 1, default hyperparameters and tile coding, median over 5
//! seeds `rng::stream(0, run)`, 100 greedy evaluation episodes from `rng::stream(1000, run)`).
//!
//! These train for millions of steps; the workspace's `[profile.test]` optimises them
//! (`cargo test -p tinyrl-tests --test learners_acrobot`, a few seconds).

use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, TRACE_CAPACITY,
};
use tinyrl::env::{Acrobot, EnvId};
use tinyrl::features::{TileCoder, TileShape};
use tinyrl::policy::{Learner, Mode, episode_return};
use tinyrl::reinforce::{Reinforce, ReinforceConfig};

const SEEDS: u64 = 5;

#[derive(Clone, Copy, Debug)]
enum Algo {
    Reinforce,
    ActorCritic,
    ActorCriticLambda,
}

/// Mean greedy return over 100 evaluation episodes after `episodes` of training.
fn greedy_return<L: Learner<Acrobot>>(learner: &mut L, episodes: u32, run: u64) -> f64 {
    let (env, coder) = (
        Acrobot::default(),
        TileCoder::new(TileShape::ACROBOT).unwrap(),
    );
    let mut rng = tinyrl::rng::stream(0, run);
    for _ in 0..episodes {
        learner.train_episode(&env, &mut rng).unwrap();
    }
    let mut eval = tinyrl::rng::stream(1000, run);
    let policy = learner.policy();
    let total: f64 = (0..100)
        .map(|_| episode_return(&env, &coder, &policy, Mode::Greedy, &mut eval).unwrap())
        .sum();
    total / 100.0
}

fn returns(algo: Algo, episodes: u32) -> Vec<f64> {
    let id = EnvId::Acrobot;
    let handles: Vec<_> = (0..SEEDS)
        .map(|run| {
            std::thread::spawn(move || {
                let coder = TileCoder::new(TileShape::ACROBOT).unwrap();
                let n = TileShape::ACROBOT.table_size as usize;
                let (mut theta, mut w) = (vec![0.0f32; 3 * n], vec![0.0f32; n]);
                match algo {
                    Algo::Reinforce => {
                        let config = ReinforceConfig::for_env(id);
                        let mut l = Box::new(
                            Reinforce::<_, _, 500>::new(config, coder, 3, &mut theta, &mut w)
                                .unwrap(),
                        );
                        greedy_return(&mut *l, episodes, run)
                    }
                    Algo::ActorCritic => {
                        let config = ActorCriticConfig::for_env(id);
                        let mut l = ActorCritic::new(config, coder, 3, &mut theta, &mut w).unwrap();
                        greedy_return(&mut l, episodes, run)
                    }
                    Algo::ActorCriticLambda => {
                        let config = ActorCriticLambdaConfig::for_env(id);
                        let mut l = Box::new(
                            ActorCriticLambda::<_, TRACE_CAPACITY>::new(
                                config, coder, 3, &mut theta, &mut w,
                            )
                            .unwrap(),
                        );
                        greedy_return(&mut *l, episodes, run)
                    }
                }
            })
        })
        .collect();
    let r: Vec<f64> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    println!("{algo:?}, {episodes} episodes: {r:?}");
    r
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

#[test]
fn actor_critic_lambda_500_episodes() {
    let r = returns(Algo::ActorCriticLambda, 500);
    assert!(median(r.clone()) >= -85.0, "{r:?}");
}

#[test]
fn actor_critic_lambda_1000_episodes() {
    let r = returns(Algo::ActorCriticLambda, 1000);
    assert!(median(r.clone()) >= -82.0, "{r:?}");
}

#[test]
fn one_step_actor_critic_500_episodes() {
    let r = returns(Algo::ActorCritic, 500);
    assert!(median(r.clone()) >= -90.0, "{r:?}");
}

#[test]
fn reinforce_1000_episodes_every_seed() {
    let r = returns(Algo::Reinforce, 1000);
    assert!(r.iter().all(|&x| x >= -150.0), "{r:?}");
}
