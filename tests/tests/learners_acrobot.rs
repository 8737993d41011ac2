//! Acrobot learning thresholds of issue 4 (γ = 1, default hyperparameters and tile coding),
//! checked on exactly what `tinyrl train --env acrobot --json` prints: the command runs
//! in-process, with its own training and evaluation streams (5 runs, 100 evaluation episodes of
//! each policy), on base seeds 0 and 1.
//!
//! These train for millions of steps; the workspace's `[profile.test]` optimises them
//! (`cargo test -p tinyrl-tests --test learners_acrobot`).

use serde_json::Value;
use tinyrl_tests::json;

const SEEDS: [u64; 2] = [0, 1];

/// `tinyrl train --algo ALGO --env acrobot --episodes N --seed S --json`.
fn train(algo: &str, episodes: u32, seed: u64) -> Value {
    let (episodes, seed) = (episodes.to_string(), seed.to_string());
    let args = [
        "train",
        "--algo",
        algo,
        "--env",
        "acrobot",
        "--episodes",
        &episodes,
        "--seed",
        &seed,
        "--json",
    ];
    let report = json(&args);
    println!(
        "{algo}, {episodes} episodes, seed {seed}: medians {} greedy {:?}",
        report["medians"],
        greedy_runs(&report)
    );
    report
}

/// The median over runs of the greedy policy's mean evaluation return.
fn greedy_median(report: &Value) -> f64 {
    report["medians"]["eval_mean_return_greedy"]
        .as_f64()
        .unwrap()
}

/// Every run's greedy mean evaluation return.
fn greedy_runs(report: &Value) -> Vec<f64> {
    let runs = report["runs"].as_array().unwrap();
    runs.iter()
        .map(|r| r["eval_mean_return_greedy"].as_f64().unwrap())
        .collect()
}

/// Checks the greedy median of `algo` after `episodes` against `threshold` on every base seed.
fn median_at_least(algo: &str, episodes: u32, threshold: f64) {
    for seed in SEEDS {
        let report = train(algo, episodes, seed);
        assert_eq!(report["runs"].as_array().unwrap().len(), 5);
        let median = greedy_median(&report);
        assert!(median >= threshold, "seed {seed}: {median} < {threshold}");
    }
}

#[test]
fn actor_critic_lambda_500_episodes() {
    median_at_least("actor-critic-lambda", 500, -85.0);
}

#[test]
fn actor_critic_lambda_1000_episodes() {
    median_at_least("actor-critic-lambda", 1000, -82.0);
}

#[test]
fn one_step_actor_critic_500_episodes() {
    median_at_least("actor-critic", 500, -90.0);
}

#[test]
fn reinforce_1000_episodes_every_seed() {
    for seed in SEEDS {
        let report = train("reinforce", 1000, seed);
        let runs = greedy_runs(&report);
        assert!(runs.iter().all(|&r| r >= -150.0), "seed {seed}: {runs:?}");
    }
}
