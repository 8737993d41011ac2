//! Helpers shared by the integration tests in `tests/`: the command line run in-process, V*
//! by value iteration, and a grid rollout's draws as steps.

use rand_core::RngCore;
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

/// A generator that deals out each 64-bit draw of `inner` in two halves, the low one first:
/// the half `h` as the draw `(h >> 2) << 34 | (h & 3)`, from which a grid's `random_step`
/// (the action from the lowest 2 bits, the slip from the highest 53) takes the step the grid's
/// rollout takes from `h`, and a grid's `step` the slip. A rollout that ends on a low half
/// leaves the high one unused, and so does a `HalfDraws` dropped then.
pub struct HalfDraws<R> {
    inner: R,
    high: Option<u32>,
}

impl<R: RngCore> HalfDraws<R> {
    /// The halves of `inner`'s draws.
    pub fn new(inner: R) -> Self {
        Self { inner, high: None }
    }
}

impl<R: RngCore> RngCore for HalfDraws<R> {
    fn next_u64(&mut self) -> u64 {
        let h = self.high.take().unwrap_or_else(|| {
            let x = self.inner.next_u64();
            self.high = Some((x >> 32) as u32);
            x as u32
        });
        u64::from(h >> 2) << 34 | u64::from(h & 3)
    }

    fn next_u32(&mut self) -> u32 {
        self.next_u64() as u32
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand_core::impls::fill_bytes_via_next(self, dst);
    }
}
