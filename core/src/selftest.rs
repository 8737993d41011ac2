//! A deterministic, seeded workload that exercises every part of the crate and folds each
//! part's results into a 64-bit digest, so a host and a microcontroller can prove they compute
//! the same bits.
//!
//! The same [`run`] executes in the Cortex-M firmware (`embedded/`) and in the host's
//! `tinyrl selftest` command. Both print one line per [`Part`] and a [`Summary`] line through
//! their `Display` impls; when a board disagrees with the host, the first differing line names
//! the part that drifted.
//!
//! What goes into a digest: actions, state indices, flags, counters, and the IEEE-754 bits of
//! every `f64`/`f32` a part computes ([`Digest::f64`] folds a NaN as one canonical word, because
//! NaN payloads differ between architectures). The workload's size is a parameter ([`Size`]),
//! so the smallest board can run less; buffers live in caller-owned [`Storage`], so firmware
//! can place them in a `static`.
//!
//! Every part draws from its own generator, derived from the base seed and the part's name
//! ([`Config::stream`]), so adding, removing or reordering parts never changes another part's
//! digest.
//!
//! # Adding a part
//!
//! 1. Write `fn my_part(config: &Config, storage: &mut Storage) -> Result<Digest, Cause>` that
//!    runs the workload, drawing randomness from `config.stream("my-part", env)` and folding
//!    every result into a [`Digest`].
//! 2. If it needs a buffer (an MCTS pool, weights), add a field to [`Storage`] and, if its
//!    size should shrink on small boards, a field to [`Config`] (set in [`Size::config`]).
//! 3. Add one line to [`run`]: `emit("my-part", Some(id), my_part(&config, storage))?;`
//!    A new error type of the part gets a [`Cause`] variant and a `From` impl.
//!
//! # Example
//!
//! ```
//! use tinyrl::selftest::{self, Size, Storage};
//! let mut storage = Storage::new();
//! let mut lines = 0;
//! let summary = selftest::run(Size::Small, &mut storage, |part| {
//!     assert!(part.to_string().starts_with("part "));
//!     lines += 1;
//! })?;
//! assert_eq!(summary.parts, lines);
//! assert!(summary.to_string().starts_with("summary small parts="));
//! # Ok::<(), tinyrl::selftest::Error>(())
//! ```

use crate::env::StepError;
use crate::env::{Acrobot, EnvId, Environment, Episode, EpisodeStep, GridWorld, MAX_CELLS};
use crate::model::{
    SolveError, TabularModel, Tolerance, UniformPolicy, evaluate_policy, greedy_actions,
    value_iteration,
};
use crate::rng::{self, Xoshiro256PlusPlus};
use core::fmt;
use rand_core::RngCore;

/// FNV-1a, 64-bit: small, portable, and good enough to tell runs apart (not cryptographic).
///
/// ```
/// use tinyrl::selftest::Digest;
/// assert_eq!(Digest::new().bytes(b"a").value(), 0xaf63_dc4c_8601_ec8c);
/// assert_eq!(Digest::new().f64(f64::NAN).value(), Digest::new().f64(-f64::NAN).value());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Digest(u64);

impl Digest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    /// The word every NaN is folded as, whatever its sign and payload.
    const NAN: u64 = 0x7ff8_0000_0000_0000;

    /// The empty digest (FNV-1a's offset basis).
    pub const fn new() -> Self {
        Self(Self::OFFSET)
    }

    /// Folds `bytes` in order.
    #[must_use]
    pub const fn bytes(mut self, bytes: &[u8]) -> Self {
        let mut i = 0;
        while i < bytes.len() {
            self.0 = (self.0 ^ bytes[i] as u64).wrapping_mul(Self::PRIME);
            i += 1;
        }
        self
    }

    /// Folds a 64-bit word as its 8 little-endian bytes.
    #[must_use]
    pub const fn word(self, word: u64) -> Self {
        self.bytes(&word.to_le_bytes())
    }

    /// Folds the bits of `x`; every NaN folds as the same canonical word.
    #[must_use]
    pub fn f64(self, x: f64) -> Self {
        self.word(if x.is_nan() { Self::NAN } else { x.to_bits() })
    }

    /// Folds the bits of `x` (widened losslessly to `f64`); every NaN folds as the same word.
    #[must_use]
    pub fn f32(self, x: f32) -> Self {
        self.f64(f64::from(x))
    }

    /// The digest so far.
    pub const fn value(self) -> u64 {
        self.0
    }
}

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}

/// How much work the self-test does: `Small` for boards with little RAM or time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Size {
    /// A few episodes and short runs; fits a Cortex-M0 with 16 KB RAM.
    Small,
    /// The whole workload.
    Full,
}

impl Size {
    /// Both sizes, smallest first.
    pub const ALL: [Size; 2] = [Size::Small, Size::Full];

    /// The name used on command lines and in the summary line.
    pub const fn name(self) -> &'static str {
        match self {
            Size::Small => "small",
            Size::Full => "full",
        }
    }

    /// The size called `name`.
    ///
    /// ```
    /// use tinyrl::selftest::Size;
    /// assert_eq!(Size::from_name("full"), Some(Size::Full));
    /// assert_eq!(Size::from_name("huge"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<Size> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The workload parameters of this size.
    pub const fn config(self) -> Config {
        match self {
            Size::Small => Config {
                seed: Config::SEED,
                tolerance: Config::TOLERANCE,
                episodes: 3,
                acrobot_steps: 100,
                rng_draws: 256,
            },
            Size::Full => Config {
                seed: Config::SEED,
                tolerance: Config::TOLERANCE,
                episodes: 12,
                acrobot_steps: 500,
                rng_draws: 4096,
            },
        }
    }
}

impl fmt::Display for Size {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The parameters of one self-test workload; see [`Size::config`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Base seed every part's generator is derived from.
    pub seed: u64,
    /// Stopping rule of value iteration and policy evaluation.
    pub tolerance: Tolerance,
    /// Random-policy episodes per grid world.
    pub episodes: u32,
    /// Length of the Acrobot episode (it is truncated there unless it terminates first).
    pub acrobot_steps: u32,
    /// Rounds of draws in the `rng` part.
    pub rng_draws: u32,
}

impl Config {
    const SEED: u64 = 0x7469_6e79_726c; // "tinyrl"
    const TOLERANCE: Tolerance = Tolerance {
        tol: 1e-12,
        max_iterations: 100_000,
    };

    /// Generator number `index` of part `name` on `env`: independent of every other part's.
    pub fn stream(&self, name: &str, env: Option<EnvId>, index: u64) -> Xoshiro256PlusPlus {
        let tag = Digest::new()
            .bytes(name.as_bytes())
            .bytes(env.map_or("", EnvId::name).as_bytes());
        rng::stream(self.seed ^ tag.value(), index)
    }
}

/// Caller-owned buffers of the self-test: put it on the stack, in a `static` or in a `Box`.
///
/// All-zero at creation, so a `static` of it lands in `.bss` and costs no flash.
#[derive(Clone, Debug)]
pub struct Storage {
    /// One value per state of a grid world.
    values: [f64; MAX_CELLS],
}

impl Storage {
    /// Zeroed storage; `const` so it can initialise a `static`.
    pub const fn new() -> Self {
        Self {
            values: [0.0; MAX_CELLS],
        }
    }
}

impl Default for Storage {
    fn default() -> Self {
        Self::new()
    }
}

/// The result of one part: rendered by `Display` as `part <name>[/<env>] <16 hex digits>`.
///
/// ```
/// use tinyrl::{env::EnvId, selftest::Part};
/// let part = Part { name: "value-iteration", env: Some(EnvId::Gridworld), digest: 0xabc };
/// assert_eq!(part.to_string(), "part value-iteration/gridworld 0000000000000abc");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Part {
    /// What the part runs, such as `value-iteration`.
    pub name: &'static str,
    /// The environment it runs on, if any.
    pub env: Option<EnvId>,
    /// The digest of everything it computed.
    pub digest: u64,
}

impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "part {}", self.name)?;
        if let Some(env) = self.env {
            write!(f, "/{env}")?;
        }
        write!(f, " {:016x}", self.digest)
    }
}

/// All parts at once: rendered as `summary <size> parts=<n> digest=<16 hex digits>`, where the
/// digest folds every part's digest in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Summary {
    /// The size that ran.
    pub size: Size,
    /// How many parts ran.
    pub parts: u32,
    /// The digest of the parts' digests.
    pub digest: u64,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "summary {} parts={} digest={:016x}",
            self.size, self.parts, self.digest
        )
    }
}

/// What went wrong inside a part. None of the built-in parts fails on a correct build; a
/// failure means the crate itself is broken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cause {
    /// A solver refused its arguments.
    Solve(SolveError),
    /// An environment refused a step.
    Step(StepError),
}

impl From<SolveError> for Cause {
    fn from(e: SolveError) -> Self {
        Self::Solve(e)
    }
}

impl From<StepError> for Cause {
    fn from(e: StepError) -> Self {
        Self::Step(e)
    }
}

/// A part that failed, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Error {
    /// The part's name.
    pub part: &'static str,
    /// Its environment, if any.
    pub env: Option<EnvId>,
    /// What failed.
    pub cause: Cause,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "self-test part {}", self.part)?;
        if let Some(env) = self.env {
            write!(f, "/{env}")?;
        }
        match self.cause {
            Cause::Solve(e) => write!(f, " failed: {e}"),
            Cause::Step(e) => write!(f, " failed: {e}"),
        }
    }
}

impl core::error::Error for Error {}

/// Runs the workload of `size`, calling `report` with each part as it finishes, and returns the
/// summary. Identical on every target for the same `size`.
///
/// # Errors
///
/// The first part that failed (which only a broken build can cause).
pub fn run(
    size: Size,
    storage: &mut Storage,
    mut report: impl FnMut(&Part),
) -> Result<Summary, Error> {
    let config = size.config();
    let mut parts = 0;
    let mut all = Digest::new();
    let mut emit = |name, env, result: Result<Digest, Cause>| {
        let digest = result
            .map_err(|cause| Error {
                part: name,
                env,
                cause,
            })?
            .value();
        let part = Part { name, env, digest };
        parts += 1;
        all = all.word(digest);
        report(&part);
        Ok(())
    };
    let grids = || {
        EnvId::ALL
            .into_iter()
            .filter_map(|id| Some((id, id.grid()?)))
    };
    for (id, grid) in grids() {
        emit(
            "value-iteration",
            Some(id),
            solve(grid, id, &config, storage),
        )?;
    }
    for (id, grid) in grids() {
        emit(
            "policy-evaluation",
            Some(id),
            evaluate(grid, id, &config, storage),
        )?;
    }
    for (id, grid) in grids() {
        emit("random-episodes", Some(id), episodes(grid, id, &config))?;
    }
    emit("episode", Some(EnvId::Acrobot), acrobot(&config))?;
    emit("rng", None, draws(&config))?;
    Ok(Summary {
        size,
        parts,
        digest: all.value(),
    })
}

/// Folds a solver's convergence record and the values it wrote.
fn fold_values(digest: Digest, run: crate::model::Convergence, values: &[f64]) -> Digest {
    let digest = digest
        .word(u64::from(run.iterations))
        .word(u64::from(run.converged))
        .f64(run.residual);
    values.iter().fold(digest, |d, &v| d.f64(v))
}

/// Value iteration from zero: V* and the set of optimal actions in every state.
fn solve(
    grid: &GridWorld,
    id: EnvId,
    config: &Config,
    storage: &mut Storage,
) -> Result<Digest, Cause> {
    let gamma = id.default_gamma();
    let values = &mut storage.values[..grid.num_states()];
    values.fill(0.0);
    let run = value_iteration(grid, gamma, config.tolerance, values)?;
    let mut digest = fold_values(Digest::new(), run, values);
    for s in 0..values.len() {
        let best = greedy_actions(grid, gamma, values, s, 1e-9)?;
        digest = digest.word(u64::from(best.0));
    }
    Ok(digest)
}

/// Exact evaluation of the uniformly random policy from zero.
fn evaluate(
    grid: &GridWorld,
    id: EnvId,
    config: &Config,
    storage: &mut Storage,
) -> Result<Digest, Cause> {
    let values = &mut storage.values[..grid.num_states()];
    values.fill(0.0);
    let policy = UniformPolicy(Environment::num_actions(grid));
    let run = evaluate_policy(grid, id.default_gamma(), &policy, config.tolerance, values)?;
    Ok(fold_values(Digest::new(), run, values))
}

/// Folds one episode step: reward bits and the end flags (the state is folded by the caller).
fn fold_step<S>(digest: Digest, step: &EpisodeStep<S>) -> Digest {
    digest
        .f64(step.reward)
        .word(u64::from(step.terminated) | u64::from(step.truncated) << 1)
}

/// Episodes of the uniformly random policy, to the grid's time limit; each step's action,
/// state index, reward and flags.
fn episodes(grid: &GridWorld, id: EnvId, config: &Config) -> Result<Digest, Cause> {
    let mut digest = Digest::new();
    let actions = Environment::num_actions(grid) as u32;
    for e in 0..config.episodes {
        let mut rng = config.stream("random-episodes", Some(id), u64::from(e));
        let mut episode = Episode::start(grid, &mut rng);
        while !episode.is_over() {
            let action = rng::below(&mut rng, actions);
            let step = episode.step(action as usize, &mut rng)?;
            let index = grid.index_of(step.state).map_or(u64::MAX, |i| i as u64);
            digest = fold_step(digest.word(u64::from(action)).word(index), &step);
        }
        digest = digest.word(u64::from(episode.steps()));
    }
    Ok(digest)
}

/// One Acrobot episode under random torques: every state's bits, then the final observation,
/// energy and tip height (which exercise `libm`'s `sin` and `cos`).
fn acrobot(config: &Config) -> Result<Digest, Cause> {
    let env = Acrobot::default();
    let mut rng = config.stream("episode", Some(EnvId::Acrobot), 0);
    let start = env.initial_state(&mut rng);
    let mut episode = Episode::new(&env, start, config.acrobot_steps);
    let fold_state = |d: Digest, s: &crate::env::AcrobotState| {
        d.f64(s.theta1).f64(s.theta2).f64(s.omega1).f64(s.omega2)
    };
    let mut digest = fold_state(Digest::new(), &start);
    while !episode.is_over() {
        let action = rng::below(&mut rng, env.num_actions() as u32);
        let step = episode.step(action as usize, &mut rng)?;
        digest = fold_step(
            fold_state(digest.word(u64::from(action)), &step.state),
            &step,
        );
    }
    let end = episode.state();
    digest = end.observation().iter().fold(digest, |d, &x| d.f64(x));
    Ok(digest
        .f64(end.energy())
        .f64(end.tip_height())
        .word(u64::from(episode.steps())))
}

/// Every kind of draw `rng` offers, from a seeded and a derived generator.
fn draws(config: &Config) -> Result<Digest, Cause> {
    const WEIGHTS: [f64; 4] = [0.5, 0.0, 0.125, 0.375];
    let mut seeded = rng::seeded(config.seed);
    let mut derived = config.stream("rng", None, 0);
    let mut digest = Digest::new();
    for _ in 0..config.rng_draws {
        digest = digest
            .word(seeded.next_u64())
            .word(u64::from(seeded.next_u32()))
            .f64(rng::uniform_f64(&mut derived))
            .f32(rng::uniform_f32(&mut derived))
            .word(u64::from(rng::below(&mut derived, 7)))
            .word(rng::categorical(&mut derived, &WEIGHTS).map_or(u64::MAX, |i| i as u64));
    }
    Ok(digest)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published FNV-1a 64 test vectors (Fowler, Noll, Vo).
    #[test]
    fn digest_is_fnv1a_64() {
        assert_eq!(Digest::new().value(), 0xcbf2_9ce4_8422_2325);
        assert_eq!(Digest::new().bytes(b"a").value(), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(
            Digest::new().bytes(b"foobar").value(),
            0x8594_4171_f739_67e8
        );
        let word = u64::from_le_bytes(*b"foobar\0\0");
        assert_eq!(
            Digest::new().word(word).value(),
            Digest::new().bytes(b"foobar\0\0").value()
        );
    }

    #[test]
    fn nans_fold_alike_and_signed_zeros_differ() {
        let quiet = Digest::new().f64(f64::NAN).value();
        assert_eq!(
            quiet,
            Digest::new()
                .f64(f64::from_bits(0xfff0_0000_dead_beef))
                .value()
        );
        assert_eq!(
            quiet,
            Digest::new().f32(f32::from_bits(0x7fc0_1234)).value()
        );
        assert_ne!(
            Digest::new().f64(0.0).value(),
            Digest::new().f64(-0.0).value()
        );
        assert_eq!(
            Digest::new().f32(0.5).value(),
            Digest::new().f64(0.5).value()
        );
    }

    fn lines(size: Size) -> (heapless::Vec<Part, 32>, Summary) {
        let mut parts = heapless::Vec::new();
        let summary = run(size, &mut Storage::new(), |p| parts.push(*p).unwrap()).unwrap();
        (parts, summary)
    }

    #[test]
    fn one_part_per_workload_and_grid_and_a_summary_of_them() {
        let (parts, summary) = lines(Size::Small);
        let grids = EnvId::ALL.iter().filter(|id| id.grid().is_some()).count();
        assert_eq!(parts.len(), 3 * grids + 2);
        assert_eq!(summary.parts as usize, parts.len());
        let folded = parts.iter().fold(Digest::new(), |d, p| d.word(p.digest));
        assert_eq!(summary.digest, folded.value());
        for (i, a) in parts.iter().enumerate() {
            for b in &parts[..i] {
                assert_ne!((a.name, a.env), (b.name, b.env), "part names are unique");
            }
        }
    }

    #[test]
    fn runs_are_repeatable_and_storage_contents_do_not_matter() {
        let (first, summary) = lines(Size::Small);
        let mut dirty = Storage::new();
        dirty.values.fill(f64::NAN);
        let again = run(Size::Small, &mut dirty, |_| {}).unwrap();
        assert_eq!(again, summary);
        assert_eq!(lines(Size::Small).0, first);
    }

    #[test]
    fn sizes_share_the_exact_parts_and_differ_in_the_sampled_ones() {
        let (small, _) = lines(Size::Small);
        let (full, _) = lines(Size::Full);
        for (s, f) in small.iter().zip(&full) {
            assert_eq!((s.name, s.env), (f.name, f.env));
            let exact = matches!(s.name, "value-iteration" | "policy-evaluation");
            assert_eq!(s.digest == f.digest, exact, "{s} vs {f}");
        }
    }

    #[test]
    fn a_different_seed_changes_every_sampled_part() {
        let base = Size::Small.config();
        let other = Config {
            seed: base.seed + 1,
            ..base
        };
        for id in EnvId::ALL.into_iter().filter(|id| id.grid().is_some()) {
            let grid = id.grid().unwrap();
            assert_ne!(episodes(grid, id, &base), episodes(grid, id, &other));
        }
        assert_ne!(acrobot(&base), acrobot(&other));
        assert_ne!(draws(&base), draws(&other));
    }

    #[test]
    fn value_iteration_part_leaves_v_star_in_storage() {
        // The part leaves V* in the storage: exactly what a separate solve computes.
        let mut storage = Storage::new();
        let digest = solve(
            &crate::env::GRIDWORLD,
            EnvId::Gridworld,
            &Size::Small.config(),
            &mut storage,
        );
        assert!(digest.is_ok());
        let mut values = [0.0; 23];
        let run =
            value_iteration(&crate::env::GRIDWORLD, 0.99, Config::TOLERANCE, &mut values).unwrap();
        assert!(run.converged);
        assert_eq!(&storage.values[..23], &values[..]);
    }
}
