//! # tinyrl
//!
//! Reinforcement learning that fits on a microcontroller and runs the same on a laptop.
//!
//! ## Architecture
//!
//! The crate is `no_std`, allocates nothing and contains no `unsafe`. It is layered:
//!
//! - [`env`](mod@env) — environments as *generative models*: a pure
//!   [`step(state, action, rng)`](env::Environment::step) over `Copy` states, so a planner can
//!   branch from any state and a fuzzer can feed it anything. Time limits and the difference
//!   between termination and truncation sit on top, in [`env::Episode`]. The grid worlds are
//!   one engine, [`env::GridWorld`], configured by an ASCII [`env::Layout`].
//! - [`model`] — the grid worlds' exact transition distributions, with value iteration and exact
//!   policy evaluation in `f64`: the ground truth every planner and learner is judged against.
//! - [`features`] — binary features as lists of active indices: one-hot grid states and a
//!   tiles3-style tile coder for Acrobot.
//! - [`policy`] — the linear softmax policy and linear value function over those features,
//!   with what the learners share (schedules, errors, statistics, the [`policy::Learner`]
//!   trait, exact evaluation of a learned grid policy).
//! - [`reinforce`] and [`actor_critic`] — REINFORCE with baseline, one-step Actor-Critic and
//!   Actor-Critic with sparse eligibility traces, each readable top to bottom with its
//!   hyperparameters in one struct.
//! - [`mcts`] — Monte Carlo Tree Search over a caller-owned node pool: the study's UCT search,
//!   and, as options, value normalisation, tree reuse, leaf evaluators, priors (PUCT) and
//!   Bellman backups.
//! - [`rng`] — uniform floats, bounded integers and per-run streams on top of `rand_core`.
//! - [`selftest`] — a seeded workload over all of the above with one digest per part, run by
//!   the Cortex-M firmware and by the host to prove both compute the same bits.
//! - [`weights`] — the little-endian file a trained tile-coded actor travels in, from
//!   `tinyrl train --export` on a host to a firmware's flash.
//!
//! Three rules hold throughout:
//!
//! - **The caller owns memory.** Value tables, search pools and weights are slices or
//!   const-generic arrays the caller provides, so firmware can put them in a `static` and a
//!   host in a `Vec`. Running out of room is an ordinary outcome, not a panic.
//! - **Deterministic everywhere.** All randomness comes from a generator the caller passes in,
//!   and all transcendental math goes through [`libm`] (or, for UCT's logarithm, plain `f32`
//!   arithmetic), so a seed gives the same bits on x86-64 and on a Cortex-M0.
//! - **No panics on caller input.** Invalid arguments are small `Copy` error types that
//!   implement [`core::error::Error`].
//!
//! The crate has no cargo features: it is always `no_std` and needs neither `alloc` nor an
//! allocator, on any target (CI builds it for the Cortex-M0, M4F and M33 targets
//! `thumbv6m-none-eabi`, `thumbv7em-none-eabihf` and `thumbv8m.main-none-eabihf`, and for the
//! RISC-V `riscv32imc-unknown-none-elf`). The firmware examples to start from are in the
//! repository's `embedded/examples/`.
//!
//! ## Example
//!
//! Solve the 687-Gridworld exactly, then walk its optimal policy for a few steps:
//!
//! ```
//! use tinyrl::env::{Environment, Episode, GRIDWORLD};
//! use tinyrl::model::{greedy_actions, value_iteration, TabularModel, Tolerance};
//!
//! let gamma = 0.9;
//! let mut values = [0.0; 23]; // one entry per state: caller-owned storage
//! let run = value_iteration(&GRIDWORLD, gamma, Tolerance::default(), &mut values)?;
//! assert!(run.converged);
//! assert!((values[GRIDWORLD.start_index()] - 4.0187).abs() < 1e-4);
//!
//! let mut rng = tinyrl::rng::seeded(42);
//! let mut episode = Episode::start(&GRIDWORLD, &mut rng);
//! let mut total = 0.0;
//! while !episode.is_over() {
//!     let state = GRIDWORLD.index_of(episode.state()).unwrap();
//!     let best = greedy_actions(&GRIDWORLD, gamma, &values, state, 1e-9)?;
//!     total += episode.step(best.first().unwrap(), &mut rng)?.reward;
//! }
//! assert!(total > 0.0);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod actor_critic;
pub mod env;
pub mod features;
pub mod mcts;
pub mod model;
pub mod policy;
pub mod reinforce;
pub mod rng;
pub mod selftest;
pub mod weights;

/// Whether `x` is finite and stays finite as an `f32`: the learners and the search keep
/// their numbers in `f32`, so a larger step size or reward would be infinite there.
pub(crate) const fn fits_f32(x: f64) -> bool {
    x.is_finite() && x.abs() <= f32::MAX as f64
}

/// Whether `x` is what a step size, an entropy coefficient, a trace threshold or `c` must be
/// ([`NON_NEGATIVE_F32`] says it).
pub(crate) const fn non_negative_f32(x: f64) -> bool {
    x >= 0.0 && fits_f32(x)
}

/// What a step size, an entropy coefficient, a trace threshold or `c` must be.
pub(crate) const NON_NEGATIVE_F32: &str =
    "it must be non-negative and finite as an f32 (at most 3.4e38)";

/// A number in an error message as a user would write it: `1e40`, not forty-one digits.
pub(crate) struct Shown(pub(crate) f64);

impl core::fmt::Display for Shown {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0.abs() >= 1e16 && self.0.is_finite() {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}
