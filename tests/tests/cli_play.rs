//! `tinyrl train --export` and `tinyrl play`, run in-process: the file holds run 0's actor
//! whatever the number of runs, `play` prints the returns of an independent greedy rollout of
//! that actor, and bad files or options are one-line errors with exit code 2.

use std::path::{Path, PathBuf};
use tinyrl::env::{Acrobot, Environment};
use tinyrl::features::Features;
use tinyrl::weights::ActorWeights;
use tinyrl_tests::tinyrl;

/// A test's own directory under the system's temporary one, removed when the test ends.
struct Scratch(PathBuf);

impl Scratch {
    fn new(test: &str) -> Scratch {
        let dir =
            std::env::temp_dir().join(format!("tinyrl-cli-play-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn export(path: &Path, runs: &str) {
    let args = [
        "train",
        "--env",
        "acrobot",
        "--algo",
        "actor-critic-lambda",
        "--episodes",
        "20",
        "--runs",
        runs,
        "--table-size",
        "512",
        "--eval",
        "1",
        "--seed",
        "3",
        "--export",
    ];
    let path = path.to_str().unwrap();
    let (code, _, err) = tinyrl(&[&args[..], &[path]].concat());
    assert_eq!(code, 0, "{err}");
}

/// The greedy return of episode `i`, written from the definitions: θ_a · x summed in f64 over
/// the active tiles, the lowest index among the largest, −1 per step until termination or
/// the time limit.
fn greedy_return(actor: &ActorWeights, seed: u64, i: u64) -> f64 {
    let theta: Vec<f32> = actor.weights().collect();
    let (env, coder) = (Acrobot::default(), actor.coder());
    let n = theta.len() / actor.num_actions();
    let mut rng = tinyrl::rng::stream(seed, i);
    let mut state = env.initial_state(&mut rng);
    let mut total = 0.0;
    for _ in 0..env.time_limit() {
        let x = coder.active(&state);
        let preference = |a: usize| -> f64 {
            x.iter()
                .map(|&j| f64::from(theta[a * n + j as usize]))
                .sum()
        };
        let mut best = 0;
        for a in 1..actor.num_actions() {
            if preference(a) > preference(best) {
                best = a;
            }
        }
        let step = env.step(&state, best, &mut rng).unwrap();
        total += step.reward;
        if step.terminated {
            break;
        }
        state = step.state;
    }
    total
}

#[test]
fn play_prints_the_greedy_returns_of_the_exported_actor() {
    let scratch = Scratch::new("play");
    let path = scratch.file("actor.weights");
    export(&path, "1");
    let bytes = std::fs::read(&path).unwrap();
    let actor = ActorWeights::parse(&bytes).unwrap();
    assert_eq!(actor.num_actions(), 3);
    assert_eq!(actor.coder().shape().table_size, 512);
    assert!(actor.weights().any(|w| w != 0.0), "the actor was trained");

    let (code, out, err) = tinyrl(&[
        "play",
        "--weights",
        path.to_str().unwrap(),
        "--episodes",
        "4",
        "--seed",
        "9",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 4);
    for (i, line) in lines.iter().enumerate() {
        let total = greedy_return(&actor, 9, i as u64);
        let expected = format!(
            "episode {i} return {} bits {:016x}",
            total as i32,
            total.to_bits()
        );
        assert_eq!(*line, expected);
    }

    // Run 0's actor, whatever the number of runs (run in parallel).
    let other = scratch.file("actor-of-3.weights");
    export(&other, "3");
    assert_eq!(std::fs::read(&other).unwrap(), bytes);
}

#[test]
fn bad_files_and_options_are_one_line_errors() {
    let scratch = Scratch::new("bad");
    let missing = scratch.file("missing.weights");
    let (code, _, err) = tinyrl(&["play", "--weights", missing.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("cannot read weights file") && err.lines().count() == 1,
        "{err}"
    );

    let cut = scratch.file("cut.weights");
    std::fs::write(&cut, b"TRLW\x01\x00").unwrap();
    let (code, _, err) = tinyrl(&["play", "--weights", cut.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("is refused: weights file of 6 bytes: its header asks for exactly 40"),
        "{err}"
    );

    let grid = scratch.file("grid.weights");
    let args = [
        "train",
        "--env",
        "gridworld",
        "--algo",
        "actor-critic",
        "--runs",
        "1",
        "--export",
    ];
    let (code, _, err) = tinyrl(&[&args[..], &[grid.to_str().unwrap()]].concat());
    assert_eq!(code, 2);
    assert!(
        err.contains("--export is not allowed with --env gridworld"),
        "{err}"
    );
    assert!(!grid.exists(), "nothing is written");
}
