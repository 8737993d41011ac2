//! Helpers shared by the integration tests in `tests/`: the command line run in-process, and
//! V* by value iteration.

use serde_json::Value;
use tinyrl::env::GridWorld;
use tinyrl::model::{TabularModel, Tolerance, value_iteration};

/// Runs `tinyrl ARGS…` in-process; returns (exit code, stdout, stderr).
pub fn tinyrl(args: &[&str]) -> (u8, String, String) {
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = tinyrl_host::run(
        std::iter::once("tinyrl").chain(args.iter().copied()),
        &mut out,
        &mut err,
    );
    (
        code,
        String::from_utf8(out).unwrap(),
        String::from_utf8(err).unwrap(),
    )
}

/// V* of `grid` at γ, by value iteration (which must converge): the oracle the learners'
/// policies are judged against.
pub fn v_star(grid: &GridWorld, gamma: f64) -> Vec<f64> {
    let mut v = vec![0.0; grid.num_states()];
    assert!(
        value_iteration(grid, gamma, Tolerance::default(), &mut v)
            .unwrap()
            .converged
    );
    v
}

/// Runs `tinyrl ARGS…`, which must succeed, and parses its standard output as JSON.
pub fn json(args: &[&str]) -> Value {
    let (code, out, err) = tinyrl(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}
