//! A deterministic, seeded workload that exercises every part of the crate and folds each
//! part's results into a 64-bit digest, so a host and a microcontroller can prove they compute
//! the same bits.
//!
//! The same [`run`] executes in the Cortex-M firmware (`embedded/`) and in the host's
//! `tinyrl selftest` command. The parts: value iteration, policy evaluation, random-policy
//! episodes and MCTS on each grid world (`mcts/<grid>`: the study's UCT, Bellman backups with
//! a transposition table, tree reuse), an Acrobot episode, the generators, MCTS on Acrobot
//! (random rollouts; the energy heuristic with tree reuse) and short training runs of the
//! learners (`learn/gridworld`: one-step Actor-Critic and REINFORCE; `learn/acrobot`: AC(λ)
//! over a small tile coding). Both print one line per [`Part`] and a [`Summary`] line through
//! their `Display` impls; when a board disagrees with the host, the first differing line names
//! the part that drifted.
//!
//! What goes into a digest: actions, state indices, flags, counters, and the IEEE-754 bits of
//! every `f64`/`f32` a part computes ([`Digest::f64`] folds a NaN as one canonical word, because
//! NaN payloads differ between architectures). The workload's size is a parameter ([`Size`]),
//! so the smallest board can run less; buffers (MCTS pools, weights) live in caller-owned
//! [`Storage`], so firmware can place them in a `static`, sized for its size
//! ([`SmallStorage`] on a 16 KB board).
//!
//! Every part draws from its own generator, derived from the base seed and the part's name
//! ([`Config::stream`]), so adding, removing or reordering parts never changes another part's
//! digest.
//!
//! # Adding a part
//!
//! 1. Write `fn my_part(config: &Config, …) -> Result<Digest, Cause>` that runs the workload,
//!    drawing randomness only from `config.stream("my-part", env, index)` and folding every
//!    result (actions, counters, the bits of every `f64`/`f32`) into a [`Digest`]. Its sizes
//!    (budgets, episodes, pool capacity) go in [`Config`], set per size in [`Size::config`];
//!    its hyperparameters are explicit constants, so tuning a default never moves a digest.
//!    Mark it `#[inline(never)]`: each part then has its own stack frame, so the firmware's
//!    peak stack is the largest part's rather than the sum of all of them.
//! 2. If it needs a buffer, take it as a slice argument (`pool: &mut [Node<Cell>]`) and use
//!    `prefix(pool, config.…)?` of it, so a too-small [`Storage`] is an error, never a
//!    different digest. Reuse a buffer of [`Storage`] if one fits; otherwise add a field
//!    there, zero in [`Storage::new`] (so it stays in `.bss`), with a capacity parameter
//!    whose default fits [`Size::Full`] and whose [`SmallStorage`] value fits
//!    [`Size::Small`].
//! 3. Add one line to [`run`]:
//!    `emit("my-part", Some(id), my_part(&config, &mut storage.buffer))?;`
//!    A new error type of the part gets a [`Cause`] variant and a `From` impl.
//! 4. Update the part count in the tests, and run `embedded/run.sh`: every board must still
//!    fit (the micro:bit's RAM is the tight one) and match the host.
//!
//! # Example
//!
//! ```
//! use tinyrl::selftest::{self, Size, SmallStorage};
//! let mut storage = SmallStorage::new(); // enough for `Size::Small` (what a micro:bit runs)
//! let mut lines = 0;
//! let summary = selftest::run(Size::Small, &mut storage, |part| {
//!     assert!(part.to_string().starts_with("part "));
//!     lines += 1;
//! })?;
//! assert_eq!(summary.parts, lines);
//! assert!(summary.to_string().starts_with("summary small parts="));
//! # Ok::<(), tinyrl::selftest::Error>(())
//! ```

use crate::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig,
};
use crate::env::{
    Acrobot, AcrobotState, Cell, EnvId, Environment, Episode, EpisodeStep, GRIDWORLD, GridWorld,
    MAX_CELLS, StepError,
};
use crate::features::{Features, OneHot, TileCoder, TileError, TileShape};
use crate::mcts::{
    Backup, Entry, Evaluator, Heuristic, Key, Mcts, MctsError, Node, OutcomeModel, Prior,
    SearchResult, Settings, Transpositions, Tree,
};
use crate::model::{
    SolveError, TabularModel, Tolerance, UniformPolicy, evaluate_policy, greedy_actions,
    value_iteration,
};
use crate::policy::{EpisodeStats, LearnError, Learner, LearnerConfig};
use crate::reinforce::{Reinforce, ReinforceConfig};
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
                grid_search: SearchSize {
                    nodes: 48,
                    budget: 256,
                    depth: 30,
                    decisions: 2,
                    reuse_steps: 4,
                },
                acrobot_search: SearchSize {
                    nodes: 16,
                    budget: 48,
                    depth: 8,
                    decisions: 2,
                    reuse_steps: 3,
                },
                learn_episodes: 3,
                acrobot_learn_episodes: 2,
                acrobot_learn_steps: 60,
                tiles: TileShape {
                    tilings: 4,
                    tiles: 4,
                    table_size: 64,
                },
            },
            Size::Full => Config {
                seed: Config::SEED,
                tolerance: Config::TOLERANCE,
                episodes: 12,
                acrobot_steps: 500,
                rng_draws: 4096,
                grid_search: SearchSize {
                    nodes: 256,
                    budget: 1000,
                    depth: 30,
                    decisions: 2,
                    reuse_steps: 5,
                },
                acrobot_search: SearchSize {
                    nodes: 128,
                    budget: 200,
                    depth: 15,
                    decisions: 2,
                    reuse_steps: 5,
                },
                learn_episodes: 12,
                acrobot_learn_episodes: 4,
                acrobot_learn_steps: 200,
                tiles: TileShape {
                    tilings: 8,
                    tiles: 6,
                    table_size: 512,
                },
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
    /// MCTS on each grid world (`mcts/<grid>`).
    pub grid_search: SearchSize,
    /// MCTS on Acrobot (`mcts/acrobot`).
    pub acrobot_search: SearchSize,
    /// Training episodes of each learner on the 687-Gridworld (`learn/gridworld`).
    pub learn_episodes: u32,
    /// AC(λ) training episodes on Acrobot (`learn/acrobot`).
    pub acrobot_learn_episodes: u32,
    /// The time limit of each of those episodes.
    pub acrobot_learn_steps: u32,
    /// The tile coding of `learn/acrobot`: small, so its weights fit a micro:bit.
    pub tiles: TileShape,
}

/// The size of one MCTS part: the pool it may use and how much it searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SearchSize {
    /// Nodes of the pool (taken from the front of [`Storage`]'s pool, which must be as large).
    pub nodes: usize,
    /// Iterations per decision.
    pub budget: u32,
    /// Depth limit of an iteration.
    pub depth: u32,
    /// Decisions from the start state, each on a fresh tree.
    pub decisions: u32,
    /// Decisions of the episode played with tree reuse ([`Tree::advance`]).
    pub reuse_steps: u32,
}

impl Config {
    const SEED: u64 = 0x7469_6e79_726c; // "tinyrl"
    const TOLERANCE: Tolerance = Tolerance {
        tol: 1e-12,
        max_iterations: 100_000,
    };

    /// Entries of [`Storage`]'s weight buffer the learner parts need: θ and w of the
    /// 687-Gridworld's one-hot learners (4 actions + 1 value per state) or of Acrobot's
    /// AC(λ) (3 actions + 1 value per tile), whichever is larger.
    pub const fn weights(&self) -> usize {
        let grid = 5 * MAX_CELLS;
        let acrobot = 4 * self.tiles.table_size as usize;
        if grid > acrobot { grid } else { acrobot }
    }

    /// Generator number `index` of part `name` on `env`: independent of every other part's.
    pub fn stream(&self, name: &str, env: Option<EnvId>, index: u64) -> Xoshiro256PlusPlus {
        let tag = Digest::new()
            .bytes(name.as_bytes())
            .bytes(env.map_or("", EnvId::name).as_bytes());
        rng::stream(self.seed ^ tag.value(), index)
    }
}

const SMALL: Config = Size::Small.config();
const FULL: Config = Size::Full.config();

/// Caller-owned buffers of the self-test: put it in a `static`, on the stack or in a `Box`.
///
/// The capacities are parameters so each board holds only what its [`Size`] uses: the
/// defaults fit [`Size::Full`] (and so every size); [`SmallStorage`] fits only
/// [`Size::Small`]. A part whose buffer is too small for the size fails with
/// [`Cause::Storage`]. The contents never matter: every part overwrites what it reads.
///
/// All-zero at creation (pools of [`Node::zeroed`]), so a `static` of it lands in `.bss` and
/// costs no flash.
#[derive(Clone, Debug)]
pub struct Storage<
    const GRID_NODES: usize = { FULL.grid_search.nodes },
    const ACROBOT_NODES: usize = { FULL.acrobot_search.nodes },
    const WEIGHTS: usize = { FULL.weights() },
> {
    /// One value per state of a grid world.
    values: [f64; MAX_CELLS],
    /// The transposition table of the grid-world MCTS with Bellman backups.
    table: [Entry; MAX_CELLS],
    /// The grid-world MCTS pool (80 bytes a node).
    grid_pool: [Node<Cell>; GRID_NODES],
    /// The Acrobot MCTS pool (112 bytes a node).
    acrobot_pool: [Node<AcrobotState>; ACROBOT_NODES],
    /// The learners' θ followed by w.
    weights: [f32; WEIGHTS],
}

/// Storage for [`Size::Small`] only: what a micro:bit (16 KB RAM) holds.
pub type SmallStorage =
    Storage<{ SMALL.grid_search.nodes }, { SMALL.acrobot_search.nodes }, { SMALL.weights() }>;

impl<const GRID_NODES: usize, const ACROBOT_NODES: usize, const WEIGHTS: usize>
    Storage<GRID_NODES, ACROBOT_NODES, WEIGHTS>
{
    /// Zeroed storage; `const` so it can initialise a `static`.
    pub const fn new() -> Self {
        const ORIGIN: AcrobotState = AcrobotState {
            theta1: 0.0,
            theta2: 0.0,
            omega1: 0.0,
            omega2: 0.0,
        };
        Self {
            values: [0.0; MAX_CELLS],
            table: [Entry::VACANT; MAX_CELLS],
            grid_pool: [Node::zeroed(Cell::new(0, 0)); GRID_NODES],
            acrobot_pool: [Node::zeroed(ORIGIN); ACROBOT_NODES],
            weights: [0.0; WEIGHTS],
        }
    }
}

impl<const GRID_NODES: usize, const ACROBOT_NODES: usize, const WEIGHTS: usize> Default
    for Storage<GRID_NODES, ACROBOT_NODES, WEIGHTS>
{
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
    /// A search refused its settings or a step.
    Mcts(MctsError),
    /// A learner refused its settings.
    Learn(LearnError),
    /// A tile coder refused its shape.
    Tiles(TileError),
    /// A [`Storage`] buffer is smaller than the size's workload needs.
    Storage {
        /// Entries the part needs.
        needed: usize,
        /// Entries the buffer has.
        available: usize,
    },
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

impl From<MctsError> for Cause {
    fn from(e: MctsError) -> Self {
        Self::Mcts(e)
    }
}

impl From<LearnError> for Cause {
    fn from(e: LearnError) -> Self {
        Self::Learn(e)
    }
}

impl From<TileError> for Cause {
    fn from(e: TileError) -> Self {
        Self::Tiles(e)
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
            Cause::Mcts(e) => write!(f, " failed: {e}"),
            Cause::Learn(e) => write!(f, " failed: {e}"),
            Cause::Tiles(e) => write!(f, " failed: {e}"),
            Cause::Storage { needed, available } => write!(
                f,
                " needs a buffer of {needed} entries: the storage has {available}"
            ),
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
pub fn run<const GRID_NODES: usize, const ACROBOT_NODES: usize, const WEIGHTS: usize>(
    size: Size,
    storage: &mut Storage<GRID_NODES, ACROBOT_NODES, WEIGHTS>,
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
    let values = &mut storage.values;
    for (id, grid) in grids() {
        emit(
            "value-iteration",
            Some(id),
            solve(grid, id, &config, values),
        )?;
    }
    for (id, grid) in grids() {
        emit(
            "policy-evaluation",
            Some(id),
            evaluate(grid, id, &config, values),
        )?;
    }
    for (id, grid) in grids() {
        emit("random-episodes", Some(id), episodes(grid, id, &config))?;
    }
    emit("episode", Some(EnvId::Acrobot), acrobot(&config))?;
    emit("rng", None, draws(&config))?;
    for (id, grid) in grids() {
        let (pool, table) = (&mut storage.grid_pool[..], &mut storage.table[..]);
        emit(
            "mcts",
            Some(id),
            grid_search(grid, id, &config, pool, table),
        )?;
    }
    let pool = &mut storage.acrobot_pool[..];
    emit("mcts", Some(EnvId::Acrobot), acrobot_search(&config, pool))?;
    let weights = &mut storage.weights[..];
    emit(
        "learn",
        Some(EnvId::Gridworld),
        learn_grid(&config, weights),
    )?;
    emit(
        "learn",
        Some(EnvId::Acrobot),
        learn_acrobot(&config, weights),
    )?;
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
    values: &mut [f64],
) -> Result<Digest, Cause> {
    let gamma = id.default_gamma();
    let values = prefix(values, grid.num_states())?;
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
    values: &mut [f64],
) -> Result<Digest, Cause> {
    let values = prefix(values, grid.num_states())?;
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
    let mut digest = fold_acrobot(Digest::new(), &start);
    while !episode.is_over() {
        let action = rng::below(&mut rng, env.num_actions() as u32);
        let step = episode.step(action as usize, &mut rng)?;
        digest = fold_step(
            fold_acrobot(digest.word(u64::from(action)), &step.state),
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

/// Folds the bits of an Acrobot state.
fn fold_acrobot(digest: Digest, s: &AcrobotState) -> Digest {
    digest
        .f64(s.theta1)
        .f64(s.theta2)
        .f64(s.omega1)
        .f64(s.omega2)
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

/// The first `len` entries of a [`Storage`] buffer, or why there are not enough.
fn prefix<T>(buffer: &mut [T], len: usize) -> Result<&mut [T], Cause> {
    let available = buffer.len();
    buffer.get_mut(..len).ok_or(Cause::Storage {
        needed: len,
        available,
    })
}

/// Folds what a search reports at the root: the action, each action's visits and value, the
/// root estimate, iterations, nodes used and whether the pool limited the search.
fn fold_search(digest: Digest, result: &SearchResult) -> Digest {
    let n = result.num_actions;
    let digest = result
        .visits
        .iter()
        .take(n)
        .fold(digest.word(result.action as u64), |d, &v| {
            d.word(u64::from(v))
        });
    result
        .values
        .iter()
        .take(n)
        .fold(digest, |d, &v| d.f64(v))
        .f64(result.root_value)
        .word(u64::from(result.iterations))
        .word(result.nodes_used as u64)
        .word(u64::from(result.pool_limited))
}

/// Plays up to `steps` decisions from the tree's root, re-rooting the tree on each outcome
/// with [`Tree::advance`]: folds each search, the outcome, and whether a subtree was kept.
fn play<E, V, P, M, K, R>(
    mcts: &Mcts<'_, E, V, P, M>,
    env: &E,
    tree: &mut Tree<'_, E::State, K>,
    steps: u32,
    rng: &mut R,
    fold_state: impl Fn(Digest, &E::State) -> Digest,
    mut digest: Digest,
) -> Result<Digest, Cause>
where
    E: Environment,
    V: Evaluator<E>,
    P: Prior<E::State>,
    M: OutcomeModel<E::State>,
    K: Key<E::State>,
    R: RngCore,
{
    for _ in 0..steps {
        let result = mcts.search(tree, rng)?;
        let state = *tree.root();
        let step = env.step(&state, result.action, rng)?;
        let kept = tree.advance(result.action, &step.state);
        digest = fold_state(fold_search(digest, &result), &step.state)
            .f64(step.reward)
            .word(u64::from(step.terminated) | u64::from(kept) << 1)
            .word(tree.len() as u64);
        if step.terminated {
            break;
        }
    }
    Ok(digest)
}

/// A grid search tree, shared through the grid's own key or not. Every grid search here runs
/// on one, the unshared ones too: each tree type instantiates the search again (2.3 KB of
/// flash).
type GridTree<'p, 'g> = Tree<'p, Cell, &'g GridWorld>;

/// MCTS from the grid's start state: decisions of the study's UCT with random rollouts (a
/// fresh tree each), the same with Bellman backups over the exact model, normalised UCT and
/// a transposition table, then an episode of the study's search with tree reuse.
#[inline(never)]
fn grid_search(
    grid: &GridWorld,
    id: EnvId,
    config: &Config,
    pool: &mut [Node<Cell>],
    table: &mut [Entry],
) -> Result<Digest, Cause> {
    let size = config.grid_search;
    let pool = prefix(pool, size.nodes)?;
    let table = prefix(table, grid.num_states())?;
    let mut rng = config.stream("mcts", Some(id), 0);
    let study = Settings {
        budget: size.budget,
        depth: size.depth,
        gamma: id.default_gamma(),
        ..Settings::default()
    };
    let start = grid.start_cell();
    let index = |d: Digest, c: &Cell| d.word(grid.index_of(*c).map_or(u64::MAX, |i| i as u64));
    let mut digest = Digest::new();

    let uct = Mcts::new(grid, study)?;
    let mut tree = GridTree::with_transpositions(&mut *pool, None, start)?;
    for _ in 0..size.decisions {
        tree.reset(start);
        digest = fold_search(digest, &uct.search(&mut tree, &mut rng)?);
    }

    let bellman = Settings {
        backup: Backup::Bellman,
        normalize: true,
        ..study
    };
    let bellman = Mcts::new(grid, bellman)?;
    let shared = Some(Transpositions { table, key: grid });
    let mut shared_tree = Tree::with_transpositions(&mut *pool, shared, start)?;
    for _ in 0..size.decisions {
        shared_tree.reset(start);
        digest = fold_search(digest, &bellman.search(&mut shared_tree, &mut rng)?);
    }

    let mut tree = GridTree::with_transpositions(pool, None, start)?;
    play(
        &uct,
        grid,
        &mut tree,
        size.reuse_steps,
        &mut rng,
        index,
        digest,
    )
}

/// MCTS on Acrobot from a seeded start: decisions with random rollouts (a fresh tree each),
/// then an episode guided by the energy [`Heuristic`] with tree reuse.
#[inline(never)]
fn acrobot_search(config: &Config, pool: &mut [Node<AcrobotState>]) -> Result<Digest, Cause> {
    let size = config.acrobot_search;
    let pool = prefix(pool, size.nodes)?;
    let env = Acrobot::default();
    let mut rng = config.stream("mcts", Some(EnvId::Acrobot), 0);
    let start = env.initial_state(&mut rng);
    let settings = Settings {
        budget: size.budget,
        depth: size.depth,
        gamma: 1.0,
        ..Settings::default()
    };
    let mut digest = fold_acrobot(Digest::new(), &start);

    let rollouts = Mcts::new(&env, settings)?;
    let mut tree = Tree::new(pool, start)?;
    for _ in 0..size.decisions {
        tree.reset(start);
        digest = fold_search(digest, &rollouts.search(&mut tree, &mut rng)?);
    }

    let normalized = Settings {
        normalize: true,
        ..settings
    };
    let energy = Heuristic(|s: &AcrobotState| s.energy());
    let energy = Mcts::new(&env, normalized)?.with_evaluator(energy);
    tree.reset(start);
    play(
        &energy,
        &env,
        &mut tree,
        size.reuse_steps,
        &mut rng,
        fold_acrobot,
        digest,
    )
}

/// One-step Actor-Critic on the 687-Gridworld (explicit settings, so tuning the defaults
/// never changes a digest).
const GRID_ACTOR_CRITIC: ActorCriticConfig = ActorCriticConfig {
    common: LearnerConfig {
        entropy: 0.01,
        ..LearnerConfig::plain(0.95, 0.3, 0.2)
    },
};

/// REINFORCE with baseline on the 687-Gridworld.
const GRID_REINFORCE: ReinforceConfig = ReinforceConfig {
    common: LearnerConfig {
        entropy: 0.01,
        ..LearnerConfig::plain(0.95, 0.1, 0.3)
    },
    normalise: 0.0,
    state_scale: None,
    restore_entropy: false,
    sharpen: None,
    first_visit: false,
};

/// REINFORCE's episode buffer: 128 steps of 16 bytes on the stack (longer episodes are cut).
const REINFORCE_STEPS: usize = 128;

/// AC(λ) on Acrobot; the high trace threshold keeps the trace list short.
const ACROBOT_ACTOR_CRITIC: ActorCriticLambdaConfig = ActorCriticLambdaConfig {
    common: LearnerConfig::plain(1.0, 0.06, 0.2),
    lambda: 0.8,
    trace_threshold: 0.05,
};

/// AC(λ)'s trace entries: 32 of 40 bytes on the stack (a full list evicts, which is counted).
const TRACES: usize = 32;

/// Folds one training episode's statistics.
fn fold_stats(digest: Digest, stats: &EpisodeStats) -> Digest {
    digest
        .f64(stats.total_reward)
        .word(u64::from(stats.length))
        .f64(stats.policy_loss)
        .f64(stats.value_loss)
        .word(u64::from(stats.truncated))
        .word(u64::from(stats.overflow))
}

/// Trains `learner` for `episodes` episodes, folding each episode's statistics, then every
/// weight of its policy and value function.
fn train<E: Environment, L: Learner<E>, R: RngCore>(
    learner: &mut L,
    env: &E,
    episodes: u32,
    rng: &mut R,
    mut digest: Digest,
) -> Result<Digest, Cause> {
    for _ in 0..episodes {
        digest = fold_stats(digest, &learner.train_episode(env, rng)?);
    }
    let (policy, value) = (learner.policy(), learner.value());
    let weights = policy.weights().iter().chain(value.weights());
    Ok(weights.fold(digest, |d, &w| d.f32(w)))
}

/// One-step Actor-Critic, then REINFORCE, on the 687-Gridworld with one-hot features, each
/// from zero weights.
#[inline(never)]
fn learn_grid(config: &Config, weights: &mut [f32]) -> Result<Digest, Cause> {
    let features = OneHot::new(&GRIDWORLD);
    let n = features.num_features();
    let actions = Environment::num_actions(&GRIDWORLD);
    let weights = prefix(weights, (actions + 1) * n)?;
    let episodes = config.learn_episodes;

    weights.fill(0.0);
    let (theta, w) = weights.split_at_mut(actions * n);
    let mut rng = config.stream("learn", Some(EnvId::Gridworld), 0);
    let mut ac = ActorCritic::new(GRID_ACTOR_CRITIC, features, actions, theta, w)?;
    let digest = train(&mut ac, &GRIDWORLD, episodes, &mut rng, Digest::new())?;

    weights.fill(0.0);
    let (theta, w) = weights.split_at_mut(actions * n);
    let mut rng = config.stream("learn", Some(EnvId::Gridworld), 1);
    let mut reinforce =
        Reinforce::<_, _, REINFORCE_STEPS>::new(GRID_REINFORCE, features, actions, theta, w)?;
    train(&mut reinforce, &GRIDWORLD, episodes, &mut rng, digest)
}

/// AC(λ) on Acrobot over the size's small tile coding, from zero weights.
#[inline(never)]
fn learn_acrobot(config: &Config, weights: &mut [f32]) -> Result<Digest, Cause> {
    let env = Acrobot {
        time_limit: config.acrobot_learn_steps,
    };
    let coder = TileCoder::new(config.tiles)?;
    let n = coder.num_features();
    let actions = env.num_actions();
    let weights = prefix(weights, (actions + 1) * n)?;
    weights.fill(0.0);
    let (theta, w) = weights.split_at_mut(actions * n);
    let mut rng = config.stream("learn", Some(EnvId::Acrobot), 0);
    let mut learner =
        ActorCriticLambda::<_, TRACES>::new(ACROBOT_ACTOR_CRITIC, coder, actions, theta, w)?;
    let episodes = config.acrobot_learn_episodes;
    train(&mut learner, &env, episodes, &mut rng, Digest::new())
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
        let mut storage: Storage = Storage::new();
        let summary = run(size, &mut storage, |p| parts.push(*p).unwrap()).unwrap();
        (parts, summary)
    }

    #[test]
    fn one_part_per_workload_and_grid_and_a_summary_of_them() {
        let (parts, summary) = lines(Size::Small);
        let grids = EnvId::ALL.iter().filter(|id| id.grid().is_some()).count();
        // Per grid: value iteration, policy evaluation, random episodes, MCTS; then the
        // Acrobot episode, rng, MCTS on Acrobot and the two learner runs.
        assert_eq!(parts.len(), 4 * grids + 5);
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
        let mut dirty = SmallStorage::new();
        dirty.values.fill(f64::NAN);
        dirty.weights.fill(f32::NAN);
        dirty.grid_pool.fill(Node::vacant(Cell::new(3, 3)));
        let tumbling = AcrobotState {
            theta1: 1.0,
            theta2: -2.0,
            omega1: 3.0,
            omega2: -4.0,
        };
        dirty.acrobot_pool.fill(Node::vacant(tumbling));
        assert_eq!(run(Size::Small, &mut dirty, |_| {}).unwrap(), summary);
        // Again on what the first run left behind (the transposition table included).
        assert_eq!(run(Size::Small, &mut dirty, |_| {}).unwrap(), summary);
        assert_eq!(lines(Size::Small).0, first);
    }

    #[test]
    fn small_storage_runs_the_small_size_and_refuses_the_full_one() {
        let mut small = SmallStorage::new();
        let (parts, summary) = lines(Size::Small);
        assert_eq!(run(Size::Small, &mut small, |_| {}).unwrap(), summary);
        assert_eq!(summary.parts as usize, parts.len());
        let error = run(Size::Full, &mut small, |_| {}).unwrap_err();
        assert_eq!((error.part, error.env), ("mcts", Some(EnvId::Gridworld)));
        let needed = FULL.grid_search.nodes;
        let available = SMALL.grid_search.nodes;
        assert_eq!(error.cause, Cause::Storage { needed, available });
        let mut text = heapless::String::<128>::new();
        core::fmt::Write::write_fmt(&mut text, format_args!("{error}")).unwrap();
        assert_eq!(
            text,
            "self-test part mcts/gridworld needs a buffer of 256 entries: the storage has 48"
        );
    }

    #[test]
    fn small_storage_leaves_room_for_the_stack_on_a_16_kb_board() {
        // The micro:bit has 16 KB of RAM for the storage, the firmware's other statics
        // (under 100 bytes) and the stack (the MCTS path buffer alone is 4 KB).
        assert!(core::mem::size_of::<SmallStorage>() <= 10 * 1024);
        assert_eq!(core::mem::size_of::<Node<Cell>>(), 80);
        assert_eq!(core::mem::size_of::<Node<AcrobotState>>(), 112);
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
        let mut s = SmallStorage::new();
        for id in EnvId::ALL.into_iter().filter(|id| id.grid().is_some()) {
            let grid = id.grid().unwrap();
            assert_ne!(
                grid_search(grid, id, &base, &mut s.grid_pool, &mut s.table),
                grid_search(grid, id, &other, &mut s.grid_pool, &mut s.table)
            );
        }
        assert_ne!(
            acrobot_search(&base, &mut s.acrobot_pool),
            acrobot_search(&other, &mut s.acrobot_pool)
        );
        assert_ne!(
            learn_grid(&base, &mut s.weights),
            learn_grid(&other, &mut s.weights)
        );
        assert_ne!(
            learn_acrobot(&base, &mut s.weights),
            learn_acrobot(&other, &mut s.weights)
        );
    }

    #[test]
    fn value_iteration_part_leaves_v_star_in_storage() {
        // The part leaves V* in the storage: exactly what a separate solve computes.
        let mut storage = SmallStorage::new();
        let digest = solve(
            &crate::env::GRIDWORLD,
            EnvId::Gridworld,
            &Size::Small.config(),
            &mut storage.values,
        );
        assert!(digest.is_ok());
        let mut values = [0.0; 23];
        let run =
            value_iteration(&crate::env::GRIDWORLD, 0.99, Config::TOLERANCE, &mut values).unwrap();
        assert!(run.converged);
        assert_eq!(&storage.values[..23], &values[..]);
    }
}
