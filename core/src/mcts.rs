//! Monte Carlo Tree Search over a caller-owned, bounded node pool.
//!
//! This is the study's MCTS (its Algorithm 1), readable top to bottom in one private
//! function, `Mcts::iterate`:
//!
//! 1. **Selection** from the root by UCT, `Q/n + c·sqrt(ln N / n)`, trying every action once
//!    (lowest index first) before any is chosen by score. Each node keeps the action UCT
//!    selects there, computed by the backup that last changed it: the descent only reads it;
//! 2. **Expansion** of one node per iteration;
//! 3. **Simulation**: a uniformly random rollout to a terminal state or until the iteration's
//!    depth from the root reaches the limit, discounted by γ;
//! 4. **Backpropagation** of the discounted return along the path.
//!
//! The final action is the most-visited root action (the best-valued one after a Bellman search
//! of a full shared tree: see [`SearchResult::action`]).
//!
//! ## A closed-loop tree with explicit edges
//!
//! A node is a *state*. Each of its actions is an [`Edge`] stored inline in the node: the
//! action's visits, its value and the list of outcomes (child nodes) sampled from it, keyed by
//! the next state. A stochastic transition grows one child per outcome seen, so the edge is
//! the action's chance node; an open-loop tree that stores one state per action is wrong
//! under randomness. Selection reads the edges directly and never walks outcome lists.
//!
//! ## Memory
//!
//! The tree lives in a [`Tree`] over a `&mut [Node<S>]` the caller owns (a `static` array on
//! a microcontroller, a `Vec` on a host). One iteration adds at most one node. A full pool is
//! an ordinary regime, chosen by [`Settings::when_full`]:
//!
//! - [`WhenFull::Keep`]: the tree stops growing. An iteration that reaches an outcome with no
//!   room still evaluates it and counts it for the edge that sampled it, so the frontier's
//!   statistics keep accumulating; with a pool of one node the search is exactly UCB1 (or
//!   PUCT) over the root's actions. A Bellman search of a shared tree larger than one node
//!   values a node on the kept region's frontier (an action of it has an outcome with no node)
//!   by its mean return, not by the max over its actions, which would favour staying inside,
//!   and values an outcome with no node by whether [`FRONTIER_WALK`] random steps past it end
//!   the episode (that step's reward) or not (the evaluator's [`Evaluator::past_frontier`]
//!   where they end), so that the ways out of the region are told apart.
//! - [`WhenFull::Recycle`]: memory-bounded MCTS (Powley, Cowling and Whitehouse, AIIDE 2017).
//!   Nodes sit on a least-recently-visited list; a full pool reclaims the least recently
//!   visited leaf that is not on the current path, so the tree keeps growing where the search
//!   goes. A Bellman search of a shared tree solves a node's value for the outcomes that stay
//!   in its state or have no node, so a state grown again does not keep its leaf value, and
//!   answers by its root values averaged since the pool began recycling: the states it holds
//!   come and go, and so do the values at the end.
//!
//! Any capacity ≥ 1 works, and the [`SearchResult`] says `pool_limited` and how many nodes
//! were `recycled`. A node holds its state, [`MAX_ACTIONS`] edges (visits `u32`, value `f32`,
//! first outcome `u32`) and its own links and statistics: **80 bytes** for a grid world's
//! 2-byte [`Cell`], **112 bytes** for [`AcrobotState`] (four `f64`).
//!
//! With a transposition table ([`Tree::with_transpositions`]) there is one node per *state*,
//! not per path: the table maps a state to its node and every path through the state shares
//! its edges. The memory a search needs then follows the states it visits — at most 48 nodes
//! for the grid worlds here.
//!
//! ## Beyond the study, each one option
//!
//! - [`Settings::normalize`]: UCT on values rescaled to `[0, 1]` by the smallest and largest
//!   action value seen in the tree, so one `c` works whether returns span 1 or 100;
//! - **tree reuse**: [`Tree::advance`] re-roots on the taken action and the observed next
//!   state and frees everything else;
//! - a pluggable leaf [`Evaluator`]: [`RandomRollout`] (the study; on a grid the host uses
//!   [`crate::env::TwoStepRollouts`], the same walk drawn two steps at a time) or any
//!   [`Heuristic`] function of the state, such as Acrobot's energy, or a learned value
//!   function;
//! - a pluggable [`Prior`]: with one, selection is PUCT, `Q + c·P(a)·sqrt(N)/(1 + n)`;
//! - [`Backup::Bellman`]: MaxUCT / DP-UCT (Keller and Helmert, 2013): a node's value is the
//!   best action's value, an action's value the expectation over its outcomes — weighted by
//!   the model's probabilities when an [`OutcomeModel`] is given, by visit frequencies
//!   otherwise — instead of the mean of exploratory Monte Carlo returns.
//!
//! ## Example
//!
//! ```
//! use tinyrl::env::{Cell, Environment, GRIDWORLD};
//! use tinyrl::mcts::{Mcts, Node, Settings, Tree, WhenFull};
//!
//! let settings = Settings { budget: 2000, depth: 50, when_full: WhenFull::Recycle, ..Settings::default() };
//! let mcts = Mcts::new(&GRIDWORLD, settings)?;
//! let mut pool = [Node::vacant(Cell::new(0, 0)); 256]; // caller-owned storage
//! let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
//! let mut rng = tinyrl::rng::seeded(1);
//! let result = mcts.search(&mut tree, &mut rng)?;
//! assert!(result.action < GRIDWORLD.num_actions());
//! assert!(result.pool_limited && result.recycled > 0 && result.nodes_used == 256);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::env::{Acrobot, AcrobotState, Cell, Environment, GridWorld, Step, StepError};
use crate::model::TabularModel;
use core::fmt;
use rand_core::RngCore;

/// The most actions an environment may have for the search. Every node stores this many
/// edges inline, so it is kept at what the environments here need (4 for the grids, 3 for
/// Acrobot): each extra action costs 12 bytes in every node.
pub const MAX_ACTIONS: usize = 4;

/// How close, relative to the best, two root actions' mean values in a recycled pool are
/// taken as equal (see [`SearchResult::action`]): an `f32` running mean of 10⁴ values is no
/// more exact, and far from any end every action is worth staying there.
const RECYCLED_TIE: f32 = 1e-4;

/// The uniformly random steps that value an outcome a full kept pool has no node for by the
/// episode's end they reach, or else the leaf value (see `Mcts::frontier_walk`).
pub const FRONTIER_WALK: u32 = 10;

/// The deepest path the tree itself grows. Beyond it an iteration stops descending and the
/// leaf evaluator covers the rest of the depth limit, so the path buffer lives on the stack
/// (256 × 12 bytes).
pub const MAX_TREE_DEPTH: usize = 256;

/// No node (an end of a link list).
const NONE: u32 = u32::MAX;
/// The largest usable pool: every index below [`NONE`].
const MAX_NODES: usize = NONE as usize;
/// Node flag: the state is terminal.
const TERMINAL: u8 = 1;
/// Node flag: the slot is on the free list.
const FREE: u8 = 2;
/// Node flags, bits 2–3: the action UCT selects at the node as its edges stand (see
/// `Tree::choices`).
const CHOICE_SHIFT: u8 = 2;

/// Why a search refused to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MctsError {
    /// The budget must be at least one iteration.
    Budget(u32),
    /// The depth limit must be at least one step.
    Depth(u32),
    /// The exploration constant `c` must be non-negative and finite as an `f32` (the
    /// search's).
    Exploration(f64),
    /// γ must be in (0, 1].
    Gamma(f64),
    /// The node pool has no room for even the root.
    EmptyPool,
    /// The environment has no actions, or more than [`MAX_ACTIONS`].
    Actions(usize),
    /// The root state is terminal: there is nothing to decide.
    TerminalRoot,
    /// The environment refused a step (for example, the root is not a valid state).
    Step(StepError),
}

impl fmt::Display for MctsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Budget(b) => write!(f, "budget {b} is not allowed: it must be at least 1"),
            Self::Depth(d) => write!(f, "depth {d} is not allowed: it must be at least 1"),
            Self::Exploration(c) => {
                write!(
                    f,
                    "c {} is not allowed: {}",
                    crate::Shown(c),
                    crate::NON_NEGATIVE_F32
                )
            }
            Self::Gamma(g) => write!(f, "gamma {g} is not allowed: it must be in (0, 1]"),
            Self::EmptyPool => f.write_str("the node pool is empty: it needs at least 1 node"),
            Self::Actions(n) => write!(
                f,
                "the environment has {n} actions: the search supports 1 to {MAX_ACTIONS}"
            ),
            Self::TerminalRoot => f.write_str("the root state is terminal: nothing to decide"),
            Self::Step(e) => write!(f, "the environment refused a step: {e}"),
        }
    }
}

impl core::error::Error for MctsError {}

impl From<StepError> for MctsError {
    fn from(e: StepError) -> Self {
        Self::Step(e)
    }
}

/// How values flow back up the tree.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backup {
    /// The study's: every node's value is the mean of the discounted returns through it.
    #[default]
    MonteCarlo,
    /// MaxUCT / DP-UCT: a node's value is the best action's value once every action has been
    /// tried (the mean of its returns before); an action's value is the expectation over its
    /// outcomes seen so far (the mean of its returns while it has none stored).
    Bellman,
}

/// What the search does when it wants a new node and the pool is full.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WhenFull {
    /// The tree stops growing; iterations end at its frontier and still count there.
    #[default]
    Keep,
    /// The least recently visited leaf off the current path gives its slot to the new node
    /// (memory-bounded MCTS, Powley, Cowling and Whitehouse, 2017).
    Recycle,
}

/// The search's hyperparameters, in one place (CleanRL style).
///
/// [`Settings::default`] is the study's 687-Gridworld setting: budget 10 000, depth 200,
/// c = 2, γ = 0.99, no normalisation, Monte Carlo backups, a full pool kept as it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Iterations per call of [`Mcts::search`] (a continued search adds this many more).
    pub budget: u32,
    /// Depth limit: an iteration (tree descent plus rollout) takes at most this many steps
    /// from the root.
    pub depth: u32,
    /// The exploration constant `c` of UCT (or PUCT with a [`Prior`]).
    pub c: f64,
    /// Discount factor γ in (0, 1].
    pub gamma: f64,
    /// Rescale action values to `[0, 1]` by the smallest and largest action value in the tree
    /// before adding the exploration term: makes `c` independent of the reward scale.
    pub normalize: bool,
    /// Monte Carlo means (the study) or Bellman backups.
    pub backup: Backup,
    /// Keep a full tree as it is, or recycle its least recently visited leaves.
    pub when_full: WhenFull,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            budget: 10_000,
            depth: 200,
            c: 2.0,
            gamma: 0.99,
            normalize: false,
            backup: Backup::MonteCarlo,
            when_full: WhenFull::Keep,
        }
    }
}

impl Settings {
    /// Checks every hyperparameter.
    ///
    /// # Errors
    ///
    /// The first [`MctsError`] among budget 0, depth 0, `c` negative or not finite, γ outside
    /// (0, 1].
    ///
    /// ```
    /// use tinyrl::mcts::{MctsError, Settings};
    /// assert!(Settings::default().validate().is_ok());
    /// let bad = Settings { c: f64::NAN, ..Settings::default() };
    /// assert!(matches!(bad.validate(), Err(MctsError::Exploration(_))));
    /// ```
    pub fn validate(&self) -> Result<(), MctsError> {
        if self.budget == 0 {
            return Err(MctsError::Budget(self.budget));
        }
        if self.depth == 0 {
            return Err(MctsError::Depth(self.depth));
        }
        if !crate::non_negative_f32(self.c) {
            return Err(MctsError::Exploration(self.c));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(MctsError::Gamma(self.gamma));
        }
        Ok(())
    }
}

/// One action of a node: its statistics and the outcomes sampled from it.
///
/// `f32` statistics, and `f32` arithmetic on them: 24 bits of mantissa are far finer than the
/// sampling noise of any estimate they hold, and a Cortex-M4F's FPU computes in `f32` only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Edge {
    visits: u32,
    value: f32,
    /// The first outcome (child node), or [`NONE`].
    first: u32,
}

impl Edge {
    const UNTRIED: Edge = Edge {
        visits: 0,
        value: 0.0,
        first: NONE,
    };

    /// Iterations that took this action, stored outcome or not.
    pub fn visits(&self) -> u32 {
        self.visits
    }

    /// The action's value: the mean discounted return through it (Monte Carlo), or its
    /// Bellman value.
    pub fn value(&self) -> f64 {
        f64::from(self.value)
    }

    /// Records one more return `g` through the action as a running mean.
    fn add_return(&mut self, g: f32) {
        running_mean(&mut self.visits, &mut self.value, g);
    }
}

/// Counts one more sample `x` into `visits` and its running mean `mean`.
#[inline]
fn running_mean(visits: &mut u32, mean: &mut f32, x: f32) {
    *visits = visits.saturating_add(1);
    *mean += (x - *mean) / *visits as f32;
}

/// `ln n` for a visit count `n` ≥ 1 (0 reads as 1), in plain `f32` arithmetic with no
/// division, within 1 ulp of the logarithm of `n as f32` (see the test), so that UCT's choice,
/// whose every score waits on it, is ready sooner than through `libm::logf`. With
/// `n = 2^k·m`, `m` in `[1, 2)`, and `c = 1 + j/32` the largest such step at or below `m`,
/// `ln n = k·ln 2 + ln c + ln(1 + r)` with `r = (m − c)/c` in `[0, 1/32)`: `m − c` is exact
/// (the mantissa bits below j's), `1/c` and `ln c` come from a table, and `ln(1 + r)` is its
/// Taylor series to `r⁵` (what is left out is below `r⁶/6`, 1.5·10⁻¹⁰).
#[inline]
fn ln_count(n: u32) -> f32 {
    /// `(1/c, ln c)` for `c = 1 + j/32`, `j` = 0 to 31, each rounded to `f32`.
    const STEPS: [(f32, f32); 32] = [
        (1.0, 0.0),
        (0.969_697, 0.030_771_658),
        (0.941_176_5, 0.060_624_62),
        (0.914_285_7, 0.089_612_156),
        (0.888_888_9, 0.117_783_03),
        (0.864_864_9, 0.145_182_01),
        (0.842_105_27, 0.171_850_26),
        (0.820_512_83, 0.197_825_74),
        (0.8, 0.223_143_55),
        (0.780_487_8, 0.247_836_16),
        (0.761_904_8, 0.271_933_7),
        (0.744_186_04, 0.295_464_22),
        (0.727_272_75, 0.318_453_73),
        (0.711_111_1, 0.340_926_6),
        (0.695_652_2, 0.362_905_5),
        (0.680_851_04, 0.384_411_7),
        (0.666_666_7, 0.405_465_1),
        (0.653_061_2, 0.426_084_4),
        (0.64, 0.446_287_1),
        (0.627_451, 0.466_089_73),
        (0.615_384_64, 0.485_507_82),
        (0.603_773_6, 0.504_556),
        (0.592_592_6, 0.523_248_14),
        (0.581_818_16, 0.541_597_3),
        (0.571_428_6, 0.559_615_8),
        (0.561_403_5, 0.577_315_4),
        (0.551_724_14, 0.594_707_13),
        (0.542_372_9, 0.611_801_56),
        (0.533_333_36, 0.628_608_64),
        (0.524_590_13, 0.645_137_97),
        (0.516_129, 0.661_398_5),
        (0.507_936_54, 0.677_398_8),
    ];
    /// `ln 2 = LN2_HI + LN2_LO`; `LN2_HI` has 19 significant bits, so `k·LN2_HI` is exact
    /// for every exponent `k` of a `u32` (at most 31).
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let bits = (n.max(1) as f32).to_bits();
    let k = ((bits >> 23) - 127) as f32;
    let j = (bits >> 18) & 31;
    let (inv_c, ln_c) = STEPS[j as usize];
    // m − c, exactly: the mantissa bits below j's, times 2⁻²³ (an integer below 2¹⁸ is an
    // exact `f32`, and so is its product with a power of two): one conversion instead of
    // building m and c and subtracting them, the same bits for every `u32`.
    let r = (bits & 0x3_ffff) as f32 * (1.0 / 8_388_608.0) * inv_c;
    let r2 = r * r;
    // r − r²/2 + r³/3 − r⁴/4 + r⁵/5, grouped so that its products overlap.
    let series = r + r2 * (r * (1.0 / 3.0) - 0.5) + r2 * r2 * (r * 0.2 - 0.25);
    k * LN2_HI + (series + (ln_c + k * LN2_LO))
}

/// The first action never tried among `edges`.
#[inline]
fn untried(edges: &[Edge]) -> Option<usize> {
    edges.iter().position(|e| e.visits == 0)
}

/// One node of the search tree: a state, its actions' [`Edge`]s, the links that place it in
/// the tree, and its own statistics. Build pools with [`Node::vacant`]; the search owns the
/// contents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node<S> {
    state: S,
    edges: [Edge; MAX_ACTIONS],
    visits: u32,
    value: f32,
    reward: f32,
    /// The parent (tree mode; [`NONE`] for the root and in a shared tree).
    parent: u32,
    /// The next outcome of the parent's edge, or the next free slot.
    next: u32,
    /// Neighbours on the least-recently-visited list: the next more recently visited node
    /// and the next less recently visited one.
    newer: u32,
    older: u32,
    action: u8,
    flags: u8,
}

impl<S: Copy> Node<S> {
    /// An unused node holding `state` as a placeholder, for filling a pool (usable in
    /// `const` context, e.g. `static` pools).
    ///
    /// ```
    /// use tinyrl::env::Cell;
    /// use tinyrl::mcts::Node;
    /// let pool = [Node::vacant(Cell::new(0, 0)); 64];
    /// assert_eq!(core::mem::size_of_val(&pool[0]), 80);
    /// ```
    pub const fn vacant(state: S) -> Self {
        Self {
            state,
            edges: [Edge::UNTRIED; MAX_ACTIONS],
            visits: 0,
            value: 0.0,
            reward: 0.0,
            parent: NONE,
            next: NONE,
            newer: NONE,
            older: NONE,
            action: 0,
            flags: 0,
        }
    }

    /// Like [`Node::vacant`], but with every field zero (links included) when `state` is
    /// all-zero bits, so a `static` pool of them lands in `.bss` and costs no flash (a pool
    /// of [`Node::vacant`] is `.data`: its image is stored in flash). Either fills a pool:
    /// a tree never reads a slot before writing a whole node into it.
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    /// let mut pool = [Node::zeroed(Cell::new(0, 0)); 64];
    /// let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
    /// let mcts = Mcts::new(&GRIDWORLD, Settings { budget: 100, ..Settings::default() })?;
    /// assert!(mcts.search(&mut tree, &mut tinyrl::rng::seeded(0))?.pool_limited);
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub const fn zeroed(state: S) -> Self {
        const ZERO: Edge = Edge {
            visits: 0,
            value: 0.0,
            first: 0,
        };
        Self {
            edges: [ZERO; MAX_ACTIONS],
            parent: 0,
            next: 0,
            newer: 0,
            older: 0,
            ..Self::vacant(state)
        }
    }

    /// The state this node stands for.
    pub fn state(&self) -> &S {
        &self.state
    }

    /// The action taken in the parent to get here (0 for a first root; meaningless in a
    /// shared tree, where a node has no single parent).
    pub fn action(&self) -> usize {
        usize::from(self.action)
    }

    /// The statistics of `action` (`None` past [`MAX_ACTIONS`]).
    pub fn edge(&self, action: usize) -> Option<&Edge> {
        self.edges.get(action)
    }

    /// Iterations that passed through this node.
    pub fn visits(&self) -> u32 {
        self.visits
    }

    /// The estimated value of the state: the mean return from it (Monte Carlo backups) or
    /// its Bellman value.
    pub fn value(&self) -> f64 {
        f64::from(self.value)
    }

    /// The mean reward of the transition from the parent into this node.
    pub fn reward(&self) -> f64 {
        f64::from(self.reward)
    }

    /// Whether the state is terminal.
    pub fn is_terminal(&self) -> bool {
        self.flags & TERMINAL != 0
    }

    /// Records one more return `g` through this node as a running mean.
    fn add_return(&mut self, g: f32) {
        running_mean(&mut self.visits, &mut self.value, g);
    }

    /// The action UCT selects here, as last stored by [`Node::set_choice`].
    fn choice(&self) -> usize {
        usize::from(self.flags >> CHOICE_SHIFT) % MAX_ACTIONS
    }

    /// Stores `action` (below [`MAX_ACTIONS`]) as the action UCT selects here.
    fn set_choice(&mut self, action: usize) {
        self.flags = self.flags & (TERMINAL | FREE) | (action as u8) << CHOICE_SHIFT;
    }

    /// The first stored outcome over all actions, in action order.
    fn first_child(&self) -> u32 {
        self.edges
            .iter()
            .map(|e| e.first)
            .find(|&f| f != NONE)
            .unwrap_or(NONE)
    }
}

/// One slot of a transposition table: the node that holds a state (see
/// [`Tree::with_transpositions`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Entry {
    /// The node's index + 1; 0 for none, so a `static` table of vacant entries is all zero
    /// and lands in `.bss`.
    node: u32,
}

impl Entry {
    /// An unused entry, for filling tables (usable in `const` context).
    pub const VACANT: Entry = Entry { node: 0 };
}

impl Default for Entry {
    fn default() -> Self {
        Self::VACANT
    }
}

/// What gives a state its entry in a transposition table ([`Transpositions`]): its index, or
/// `None` (or an index past the table) for a state that is not shared. Any
/// `Fn(&S) -> Option<usize>` is one. A type, not a `dyn Fn`, so that it inlines into the
/// search: a Bellman backup looks up every outcome's state.
pub trait Key<S> {
    /// Whether any state can have an entry: `false` only for [`NoKey`], so that the code of
    /// shared trees compiles away in the searches without a table (on a microcontroller that
    /// is flash).
    const SHARES: bool = true;

    /// The index of `state`'s entry.
    fn key(&self, state: &S) -> Option<usize>;
}

impl<S, F: Fn(&S) -> Option<usize>> Key<S> for F {
    fn key(&self, state: &S) -> Option<usize> {
        self(state)
    }
}

/// The key of a tree without a table ([`Tree::new`]): no state has an entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoKey;

impl<S> Key<S> for NoKey {
    const SHARES: bool = false;

    fn key(&self, _state: &S) -> Option<usize> {
        None
    }
}

/// A transposition table: caller-owned entries and the [`Key`] that gives a state its entry.
pub struct Transpositions<'p, K> {
    /// One entry per shared state.
    pub table: &'p mut [Entry],
    /// The index of a state's entry, e.g. a grid world's `index_of`.
    pub key: K,
}

impl<K> fmt::Debug for Transpositions<'_, K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Transpositions")
            .field("entries", &self.table.len())
            .finish()
    }
}

/// A search tree over a caller-owned pool of nodes.
///
/// Slots are handed out in order and returned to a free list when a re-root or a recycle
/// drops their nodes. A `Tree` can be searched again (the search continues), re-rooted with
/// [`Tree::advance`] or cleared with [`Tree::reset`]. `K` is the key of its transposition
/// table ([`Tree::with_transpositions`]); a tree from [`Tree::new`] has none and never calls
/// one.
pub struct Tree<'p, S, K = NoKey> {
    pool: &'p mut [Node<S>],
    root: u32,
    /// Nodes in use.
    len: u32,
    /// Slots ever written: `0..high`.
    high: u32,
    /// The first free slot below `high`.
    free: u32,
    /// Ends of the least-recently-visited list.
    newest: u32,
    oldest: u32,
    /// Iterations through the root since it became the root.
    iterations: u32,
    /// Smallest and largest action value seen, for [`Settings::normalize`].
    bounds: (f32, f32),
    limited: bool,
    recycled: u32,
    /// Each root action's Bellman value averaged over the iterations since the pool began
    /// recycling (samples, mean): the answer of a recycled shared tree ([`SearchResult::action`]).
    recycled_means: [(u32, f32); MAX_ACTIONS],
    /// The `c` (its bits) and the number of actions of the UCT choices every node stores
    /// ([`Node::choice`]), or `None` when they are not kept up to date. A search without
    /// normalisation computes a node's choice in the backup that changes its edges, off the
    /// descent's chain of dependent steps, where each hop waited for a logarithm, four
    /// divisions and four square roots.
    choices: Option<(u32, usize)>,
    shared: Option<Transpositions<'p, K>>,
}

/// By hand: a derive would ask for `K: Debug`, and a closure is not.
impl<S: fmt::Debug, K> fmt::Debug for Tree<'_, S, K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tree")
            .field("pool", &self.pool)
            .field("root", &self.root)
            .field("len", &self.len)
            .field("high", &self.high)
            .field("free", &self.free)
            .field("newest", &self.newest)
            .field("oldest", &self.oldest)
            .field("iterations", &self.iterations)
            .field("bounds", &self.bounds)
            .field("limited", &self.limited)
            .field("recycled", &self.recycled)
            .field("recycled_means", &self.recycled_means)
            .field("choices", &self.choices)
            .field("shared", &self.shared)
            .finish()
    }
}

impl<'p, S: Copy + PartialEq> Tree<'p, S> {
    /// A tree with only the root, `root`, in `pool`.
    ///
    /// # Errors
    ///
    /// [`MctsError::EmptyPool`] when `pool` is empty.
    pub fn new(pool: &'p mut [Node<S>], root: S) -> Result<Self, MctsError> {
        Self::with_transpositions(pool, None, root)
    }
}

impl<'p, S: Copy + PartialEq, K: Key<S>> Tree<'p, S, K> {
    /// A tree with one node per state, found through `shared` — for small discrete state
    /// spaces. Every path into a state reaches the same node and shares its edges, so the
    /// pool needs a node per state visited rather than per path, and what one branch learns
    /// about a state every branch uses. Under [`Backup::Bellman`] with an [`OutcomeModel`]
    /// that lists outcomes the search becomes asynchronous value iteration along the sampled
    /// trajectories (much like RTDP). Terminal states and states without a key are never
    /// stored (an iteration ends there). The table is cleared with the tree. With `shared`
    /// `None` the tree is the one [`Tree::new`] makes, for a caller that decides at run time.
    ///
    /// # Errors
    ///
    /// [`MctsError::EmptyPool`] when `pool` is empty.
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Backup, Entry, Mcts, Node, Settings, Transpositions, Tree};
    /// let mut table = [Entry::VACANT; 23];
    /// let mut pool = vec![Node::vacant(Cell::new(0, 0)); 32]; // one node per state is enough
    /// let shared = Some(Transpositions { table: &mut table, key: &GRIDWORLD }); // its index_of
    /// let mut tree = Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell())?;
    /// let settings = Settings { budget: 2000, backup: Backup::Bellman, ..Settings::default() };
    /// let mcts = Mcts::new(&GRIDWORLD, settings)?.with_model(&GRIDWORLD);
    /// let result = mcts.search(&mut tree, &mut tinyrl::rng::seeded(0))?;
    /// assert!(result.action == 1 || result.action == 2); // right or down, towards the goal
    /// assert!(!result.pool_limited && result.nodes_used <= 22);
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub fn with_transpositions(
        pool: &'p mut [Node<S>],
        shared: Option<Transpositions<'p, K>>,
        root: S,
    ) -> Result<Self, MctsError> {
        if pool.is_empty() {
            return Err(MctsError::EmptyPool);
        }
        let mut tree = Self {
            pool,
            root: 0,
            len: 0,
            high: 0,
            free: NONE,
            newest: NONE,
            oldest: NONE,
            iterations: 0,
            bounds: (f32::INFINITY, f32::NEG_INFINITY),
            limited: false,
            recycled: 0,
            recycled_means: [(0, 0.0); MAX_ACTIONS],
            choices: None,
            shared,
        };
        tree.reset(root);
        Ok(tree)
    }

    /// The table slot of `state`, if the tree is shared and the state has one.
    fn slot(&self, state: &S) -> Option<usize> {
        let shared = self.shared.as_ref()?;
        shared.key.key(state).filter(|&k| k < shared.table.len())
    }

    /// The node holding `state` in a shared tree ([`NONE`] when there is none).
    fn lookup(&self, state: &S) -> u32 {
        match (self.slot(state), self.shared.as_ref()) {
            (Some(k), Some(shared)) => shared.table[k].node.wrapping_sub(1),
            _ => NONE,
        }
    }

    /// Points the table slot of `state` at `node` (no-op for an unshared tree).
    fn set_slot(&mut self, state: &S, node: u32) {
        if let (Some(k), Some(shared)) = (self.slot(state), self.shared.as_mut()) {
            shared.table[k].node = node.wrapping_add(1);
        }
    }

    /// Drops the whole tree and starts again from `root`.
    pub fn reset(&mut self, root: S) {
        self.pool[0] = Node::vacant(root);
        (self.root, self.len, self.high, self.free) = (0, 1, 1, NONE);
        (self.newest, self.oldest) = (0, 0);
        if let Some(shared) = self.shared.as_mut() {
            shared.table.fill(Entry::VACANT);
        }
        self.set_slot(&root, 0);
        self.iterations = 0;
        self.bounds = (f32::INFINITY, f32::NEG_INFINITY);
        self.limited = false;
        self.recycled = 0;
        self.recycled_means = [(0, 0.0); MAX_ACTIONS];
    }

    /// The root state.
    pub fn root(&self) -> &S {
        &self.pool[self.root as usize].state
    }

    /// The slot of the root node.
    pub fn root_index(&self) -> usize {
        self.root as usize
    }

    /// Nodes in use.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether only the root exists (never truly empty).
    pub fn is_empty(&self) -> bool {
        self.len <= 1
    }

    /// How many nodes the pool holds (at most 2³² − 1 are used).
    pub fn capacity(&self) -> usize {
        self.pool.len().min(MAX_NODES)
    }

    /// The node in slot `index`, if that slot is in use.
    pub fn node(&self, index: usize) -> Option<&Node<S>> {
        self.pool[..self.high as usize]
            .get(index)
            .filter(|n| n.flags & FREE == 0)
    }

    /// The stored outcomes of node `index`, action by action in the order they were first
    /// sampled (empty for a slot not in use, and in a shared tree, which keeps no links).
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    /// let mcts = Mcts::new(&GRIDWORLD, Settings { budget: 10, ..Settings::default() })?;
    /// let mut pool = [Node::vacant(Cell::new(0, 0)); 16];
    /// let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
    /// mcts.search(&mut tree, &mut tinyrl::rng::seeded(0))?;
    /// assert!(tree.children(tree.root_index()).count() >= 4); // every action tried once
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub fn children(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let node = self.node(index);
        node.into_iter()
            .flat_map(|n| n.edges.iter())
            .flat_map(move |e| {
                core::iter::successors((e.first != NONE).then_some(e.first), move |&i| {
                    let next = self.pool[i as usize].next;
                    (next != NONE).then_some(next)
                })
            })
            .map(|i| i as usize)
    }

    /// The stored outcome `state` of `action` at `node` and the last outcome of that edge
    /// (where a new one is linked); in a shared tree, the state's node and [`NONE`]. Inlined
    /// in the search's descent (LLVM left it a call: 1 % more instructions in a study decision).
    #[inline]
    fn find(&self, node: u32, action: usize, state: &S) -> (u32, u32) {
        if self.shared.is_some() {
            return (self.lookup(state), NONE);
        }
        let mut tail = NONE;
        let mut c = self.pool[node as usize].edges[action].first;
        while c != NONE {
            let child = &self.pool[c as usize];
            if child.state == *state {
                return (c, tail);
            }
            tail = c;
            c = child.next;
        }
        (NONE, tail)
    }

    /// Re-roots the tree after `action` was taken at the root and `next` observed: the node
    /// for that outcome becomes the root with its subtree and every statistic unchanged, and
    /// every other node goes back to the free list (in a shared tree every node stays: its
    /// statistics belong to its state, not to a path). Returns whether a node was kept; when
    /// the outcome was never stored the tree restarts from `next`.
    ///
    /// ```
    /// use tinyrl::env::{Acrobot, Environment};
    /// use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    /// let env = Acrobot::default();
    /// let mut rng = tinyrl::rng::seeded(3);
    /// let start = env.initial_state(&mut rng);
    /// let mcts = Mcts::new(&env, Settings { budget: 200, depth: 20, gamma: 1.0, ..Settings::default() })?;
    /// let mut pool = vec![Node::vacant(start); 256];
    /// let mut tree = Tree::new(&mut pool, start)?;
    /// let result = mcts.search(&mut tree, &mut rng)?;
    /// let next = env.step(&start, result.action, &mut rng)?.state;
    /// assert!(tree.advance(result.action, &next));
    /// assert_eq!(tree.root(), &next);
    /// assert_eq!(tree.node(tree.root_index()).unwrap().visits(), result.visits[result.action]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn advance(&mut self, action: usize, next: &S) -> bool {
        let old = self.root;
        let (found, before) = if action < MAX_ACTIONS {
            self.find(old, action, next)
        } else {
            (NONE, NONE)
        };
        if found == NONE {
            self.reset(*next);
            return false;
        }
        if self.shared.is_none() {
            // Detach the kept node from its outcome list, then free the old root's tree.
            let after = self.pool[found as usize].next;
            if before == NONE {
                self.pool[old as usize].edges[action].first = after;
            } else {
                self.pool[before as usize].next = after;
            }
            self.free_subtree(old);
            let kept = &mut self.pool[found as usize];
            (kept.parent, kept.next) = (NONE, NONE);
        }
        self.root = found;
        self.iterations = self.pool[found as usize].visits;
        self.bounds = (f32::INFINITY, f32::NEG_INFINITY);
        self.limited = false;
        self.recycled = 0;
        self.recycled_means = [(0, 0.0); MAX_ACTIONS];
        true
    }

    /// Frees `top` and every node under it, children before parents, without a stack: the
    /// parent links and the outcome lists give the next node of a post-order walk.
    fn free_subtree(&mut self, top: u32) {
        let mut i = self.leftmost_leaf(top);
        loop {
            let done = i == top;
            let (next, parent) = if done {
                (NONE, NONE)
            } else {
                (self.next_outcome(i), self.pool[i as usize].parent)
            };
            self.release(i);
            if done {
                break;
            }
            i = if next == NONE {
                parent
            } else {
                self.leftmost_leaf(next)
            };
        }
    }

    /// The first node without children on the way down the first outcomes from `i`.
    fn leftmost_leaf(&self, mut i: u32) -> u32 {
        loop {
            let c = self.pool[i as usize].first_child();
            if c == NONE {
                return i;
            }
            i = c;
        }
    }

    /// The outcome after `i` under its parent: the next in its list, else the first of the
    /// parent's next action that has one.
    fn next_outcome(&self, i: u32) -> u32 {
        let node = &self.pool[i as usize];
        if node.next != NONE || node.parent == NONE {
            return node.next;
        }
        let parent = &self.pool[node.parent as usize];
        parent.edges[usize::from(node.action) + 1..]
            .iter()
            .map(|e| e.first)
            .find(|&f| f != NONE)
            .unwrap_or(NONE)
    }

    /// Returns slot `i` to the free list.
    fn release(&mut self, i: u32) {
        self.unlist(i);
        let node = &mut self.pool[i as usize];
        node.flags = FREE;
        node.next = self.free;
        self.free = i;
        self.len -= 1;
    }

    /// Takes `i` off the least-recently-visited list.
    fn unlist(&mut self, i: u32) {
        let (newer, older) = (self.pool[i as usize].newer, self.pool[i as usize].older);
        match newer {
            NONE => self.newest = older,
            n => self.pool[n as usize].older = older,
        }
        match older {
            NONE => self.oldest = newer,
            o => self.pool[o as usize].newer = newer,
        }
    }

    /// Marks `i` as the most recently visited node.
    fn touch(&mut self, i: u32) {
        if self.newest == i {
            return;
        }
        self.unlist(i);
        let newest = self.newest;
        let node = &mut self.pool[i as usize];
        (node.newer, node.older) = (NONE, newest);
        match newest {
            NONE => self.oldest = i,
            n => self.pool[n as usize].newer = i,
        }
        self.newest = i;
    }

    /// A slot for a new node: a free one, a fresh one, or under [`WhenFull::Recycle`] the
    /// least recently visited node, unless it is on `path` or still has children (then, as
    /// under [`WhenFull::Keep`], `None`).
    fn allocate(&mut self, recycle: bool, path: &[Hop]) -> Option<u32> {
        if self.free != NONE {
            let i = self.free;
            self.free = self.pool[i as usize].next;
            self.len += 1;
            return Some(i);
        }
        if (self.high as usize) < self.capacity() {
            self.high += 1;
            self.len += 1;
            return Some(self.high - 1);
        }
        self.limited = true;
        if !recycle {
            return None;
        }
        // The least recently visited leaf off the path: the oldest node, unless it ends the
        // path (then the next oldest few are tried).
        let mut victim = self.oldest;
        for _ in 0..4 {
            let node = &self.pool[victim as usize];
            let usable = victim != self.root
                && node.first_child() == NONE
                && !path.iter().any(|h| h.node == victim);
            if usable || node.newer == NONE {
                break;
            }
            victim = node.newer;
        }
        let node = self.pool[victim as usize];
        if victim == self.root
            || node.first_child() != NONE
            || path.iter().any(|h| h.node == victim)
        {
            return None;
        }
        self.unlist(victim);
        if self.shared.is_some() {
            let state = node.state;
            self.set_slot(&state, NONE);
        } else {
            let (parent, action, after) = (node.parent, usize::from(node.action), node.next);
            let mut c = self.pool[parent as usize].edges[action].first;
            if c == victim {
                self.pool[parent as usize].edges[action].first = after;
            } else {
                while c != NONE && self.pool[c as usize].next != victim {
                    c = self.pool[c as usize].next;
                }
                if c != NONE {
                    self.pool[c as usize].next = after;
                }
            }
        }
        self.recycled = self.recycled.saturating_add(1);
        Some(victim)
    }

    /// Stores the outcome `step` of `action` at `parent` after `tail` (see [`Tree::find`]),
    /// or as its state's node in a shared tree. Returns its slot, or [`NONE`] when there is
    /// no room. The node is written in its slot, field by field: copying a whole node passed
    /// in would link a `memmove` (1.6 KB of flash on a Cortex-M3).
    fn add(
        &mut self,
        parent: u32,
        action: usize,
        tail: u32,
        step: &Step<S, f32>,
        recycle: bool,
        path: &[Hop],
    ) -> u32 {
        let shared = self.shared.is_some();
        if shared && (step.terminated || self.slot(&step.state).is_none()) {
            return NONE;
        }
        let Some(i) = self.allocate(recycle, path) else {
            return NONE;
        };
        if shared {
            self.set_slot(&step.state, i);
        } else {
            // A recycled slot may have been the tail itself.
            let tail = if tail == i {
                self.last_outcome(parent, action)
            } else {
                tail
            };
            match tail {
                NONE => self.pool[parent as usize].edges[action].first = i,
                t => self.pool[t as usize].next = i,
            }
        }
        let slot = &mut self.pool[i as usize];
        *slot = Node::vacant(step.state);
        slot.reward = step.reward;
        if step.terminated {
            slot.flags = TERMINAL;
        }
        if !shared {
            slot.parent = parent;
        }
        slot.action = action as u8;
        // The newest node on the least-recently-visited list.
        slot.older = self.newest;
        match self.newest {
            NONE => self.oldest = i,
            n => self.pool[n as usize].newer = i,
        }
        self.newest = i;
        i
    }

    /// The last stored outcome of `action` at `parent`.
    fn last_outcome(&self, parent: u32, action: usize) -> u32 {
        let mut last = NONE;
        let mut c = self.pool[parent as usize].edges[action].first;
        while c != NONE {
            last = c;
            c = self.pool[c as usize].next;
        }
        last
    }
}

/// One step of an iteration's path: the node, the action taken there and the reward paid.
#[derive(Clone, Copy, Debug)]
struct Hop {
    node: u32,
    action: u32,
    reward: f32,
}

/// A leaf evaluator: the value of a state just added to the tree (or where an iteration
/// stops), in units of discounted return. In `f32`, as the search computes.
pub trait Evaluator<E: Environment + ?Sized> {
    /// The estimated return from `state` with `remaining` steps left before the depth limit.
    ///
    /// # Errors
    ///
    /// Any [`StepError`] of the environment.
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError>;

    /// The estimated return from `state` where a walk past a full kept pool's frontier ended
    /// ([`FRONTIER_WALK`]): [`Evaluator::evaluate`] unless the evaluator has a value that
    /// knows how far the episode's end is (the host values it by the goal-distance bound
    /// behind its constant optimistic leaf). Only full kept pools read it, so a search whose
    /// pool never fills, and a pool of one node, never do.
    ///
    /// # Errors
    ///
    /// Any [`StepError`] of the environment.
    fn past_frontier<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        self.evaluate(env, state, remaining, gamma, rng)
    }
}

/// The study's leaf value: one uniformly random rollout to a terminal state or the depth
/// limit, discounted by γ (0 when no steps remain): [`Environment::random_return`], summed in
/// `f32`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RandomRollout;

impl<E: Environment + ?Sized> Evaluator<E> for RandomRollout {
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        env.random_return(state, remaining, gamma, rng)
    }
}

/// An evaluator by reference: a caller's evaluator that owns large tables (for example a
/// grid's [`crate::env::TwoStepRollouts`]) is lent to the search, not moved into it.
impl<E: Environment + ?Sized, V: Evaluator<E> + ?Sized> Evaluator<E> for &V {
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        (**self).evaluate(env, state, remaining, gamma, rng)
    }
    fn past_frontier<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        (**self).past_frontier(env, state, remaining, gamma, rng)
    }
}

/// A leaf value from any function of the state — a heuristic such as Acrobot's energy, or a
/// learned value function. It replaces the rollout; it is not called on terminal states
/// (their value is 0). Its `f64` is rounded to the search's `f32`.
///
/// ```
/// use tinyrl::env::{Acrobot, AcrobotState};
/// use tinyrl::mcts::{Heuristic, Mcts, Settings};
/// let swing = Heuristic(|s: &AcrobotState| s.energy());
/// let mcts = Mcts::new(&Acrobot::default(), Settings::default())?.with_evaluator(swing);
/// # Ok::<(), tinyrl::mcts::MctsError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Heuristic<F>(pub F);

impl<E: Environment + ?Sized, F: Fn(&E::State) -> f64> Evaluator<E> for Heuristic<F> {
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        _env: &E,
        state: &E::State,
        _remaining: u32,
        _gamma: f32,
        _rng: &mut R,
    ) -> Result<f32, StepError> {
        Ok((self.0)(state) as f32)
    }
}

/// A leaf value looked up in a table by the state's [`Key`]: for example the distance-aware
/// upper bounds of [`crate::model::goal_distance_bounds`], indexed as a grid's states are.
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::mcts::{Mcts, Settings, StateValues};
/// use tinyrl::model::{goal_distance_bounds, TabularModel};
/// let mut bounds = [0.0f32; 23];
/// goal_distance_bounds(&GRIDWORLD, 0.99, &mut bounds)?;
/// let leaf = StateValues { values: &bounds[..], key: &GRIDWORLD };
/// let mcts = Mcts::new(&GRIDWORLD, Settings::default())?.with_evaluator(leaf);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct StateValues<'a, K> {
    /// One value per key.
    pub values: &'a [f32],
    /// The state's index into `values`.
    pub key: K,
}

impl<E: Environment + ?Sized, K: Key<E::State>> Evaluator<E> for StateValues<'_, K> {
    /// # Errors
    ///
    /// [`StepError::InvalidState`] for a state without a key or with one past the table.
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        _env: &E,
        state: &E::State,
        _remaining: u32,
        _gamma: f32,
        _rng: &mut R,
    ) -> Result<f32, StepError> {
        self.key
            .key(state)
            .and_then(|k| self.values.get(k).copied())
            .ok_or(StepError::InvalidState)
    }
}

/// Prior probabilities over actions for PUCT (for example from a learned policy).
pub trait Prior<S> {
    /// Writes π(a | state) into `out` (one entry per action) and returns `true`, or returns
    /// `false` to use plain UCT at this state. Entries need not sum exactly to 1.
    fn prior(&self, state: &S, out: &mut [f64]) -> bool;
}

/// No prior: selection is the study's UCT with unvisited actions first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoPrior;

impl<S> Prior<S> for NoPrior {
    fn prior(&self, _state: &S, _out: &mut [f64]) -> bool {
        false
    }
}

/// A prior from a function `f(state, out)` that fills in the action probabilities.
///
/// ```
/// use tinyrl::env::{Cell, GRIDWORLD};
/// use tinyrl::mcts::{Mcts, PolicyPrior, Settings};
/// // Prefer right and down: where the goal is.
/// let prior = PolicyPrior(|_: &Cell, p: &mut [f64]| p.copy_from_slice(&[0.1, 0.4, 0.4, 0.1]));
/// let mcts = Mcts::new(&GRIDWORLD, Settings::default())?.with_prior(prior);
/// # Ok::<(), tinyrl::mcts::MctsError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct PolicyPrior<F>(pub F);

impl<S, F: Fn(&S, &mut [f64])> Prior<S> for PolicyPrior<F> {
    fn prior(&self, state: &S, out: &mut [f64]) -> bool {
        (self.0)(state, out);
        true
    }
}

/// What [`OutcomeModel::outcomes`] calls once per outcome: `(probability, next, reward,
/// terminal)`.
pub type OutcomeFn<'a, S> = dyn FnMut(f64, &S, f64, bool) + 'a;

/// Outcome probabilities for [`Backup::Bellman`]: the weight of the outcome `next` of
/// `action` in `state` (its probability), or `None` to weight it by its visit frequency.
pub trait OutcomeModel<S> {
    /// P(next | state, action), if known.
    fn probability(&self, state: &S, action: usize, next: &S) -> Option<f64>;

    /// Calls `each(probability, next, reward, terminal)` once per outcome of `action` in
    /// `state` and returns `true`, or returns `false` when the outcomes cannot be listed (the
    /// default). A shared tree ([`Tree::with_transpositions`]) stores no outcome links, so its
    /// Bellman backups need this list to take an expectation.
    fn outcomes(&self, state: &S, action: usize, each: &mut OutcomeFn<'_, S>) -> bool {
        let _ = (state, action, each);
        false
    }

    /// Each action's Bellman sums at `state`, which a shared tree's Bellman backup asks for
    /// once per node: `out[a]` becomes `Some((Σ p·(r + γ·v), Σ p))` over the outcomes of
    /// action `a` whose value `v` is known — 0 for a terminal outcome, else `value(next)`,
    /// skipped when that is `None` — or `None` when its outcomes cannot be listed. Each sum
    /// starts at 0 and adds the outcomes in the order they are listed, in `f32` (`p` and `r`
    /// rounded to it), so that every model gives the same bits. The default adds them up as
    /// [`OutcomeModel::outcomes`] lists them; a model whose actions share next states can look
    /// each of them up once (a grid: at most five).
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::OutcomeModel;
    /// let mut sums = [None; 4];
    /// // Above the goal, every state worth 1 but the goal (terminal: 0), γ = 1.
    /// GRIDWORLD.bellman_sums(&Cell::new(3, 4), 1.0, |_| Some(1.0), &mut sums);
    /// // Down: the goal's +10 with 0.8; left (0.05), bumping right (0.05) or staying (0.1): 0 + 1.
    /// let (total, weight) = sums[2].unwrap();
    /// assert!((total - 8.2).abs() < 1e-5 && (weight - 1.0).abs() < 1e-6);
    /// ```
    fn bellman_sums<F: FnMut(&S) -> Option<f32>>(
        &self,
        state: &S,
        gamma: f32,
        mut value: F,
        out: &mut [Option<(f32, f32)>],
    ) {
        for (action, sums) in out.iter_mut().enumerate() {
            let (mut total, mut weight) = (0.0f32, 0.0f32);
            let mut add = |p: f64, next: &S, reward: f64, terminal: bool| {
                let v = if terminal { Some(0.0) } else { value(next) };
                if let Some(v) = v {
                    let p = p as f32;
                    (total, weight) = (total + p * (reward as f32 + gamma * v), weight + p);
                }
            };
            *sums = self
                .outcomes(state, action, &mut add)
                .then_some((total, weight));
        }
    }
}

/// A borrowed model is the model: `with_model(&GRIDWORLD)` shares a world instead of copying
/// it (about 1 KB) into the search, which counts on a board's stack.
impl<S, M: OutcomeModel<S> + ?Sized> OutcomeModel<S> for &M {
    fn probability(&self, state: &S, action: usize, next: &S) -> Option<f64> {
        (**self).probability(state, action, next)
    }

    fn outcomes(&self, state: &S, action: usize, each: &mut OutcomeFn<'_, S>) -> bool {
        (**self).outcomes(state, action, each)
    }

    fn bellman_sums<F: FnMut(&S) -> Option<f32>>(
        &self,
        state: &S,
        gamma: f32,
        value: F,
        out: &mut [Option<(f32, f32)>],
    ) {
        (**self).bellman_sums(state, gamma, value, out);
    }
}

/// No model: outcomes are weighted by how often they were sampled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Empirical;

impl<S> OutcomeModel<S> for Empirical {
    fn probability(&self, _state: &S, _action: usize, _next: &S) -> Option<f64> {
        None
    }
}

/// A grid world keys its cells by [`GridWorld::index_of`], so a table of
/// [`GridWorld::num_states`] entries holds every state: `key: &world`.
impl Key<Cell> for &GridWorld {
    fn key(&self, cell: &Cell) -> Option<usize> {
        self.index_of(*cell)
    }
}

/// A grid world's exact transition probabilities.
impl OutcomeModel<Cell> for GridWorld {
    fn probability(&self, state: &Cell, action: usize, next: &Cell) -> Option<f64> {
        let (s, n) = (self.index_of(*state)?, self.index_of(*next)?);
        let outcomes = self.transitions(s, action).ok()?;
        Some(
            outcomes
                .iter()
                .filter(|t| t.next == n)
                .map(|t| t.probability)
                .sum(),
        )
    }

    fn outcomes(&self, state: &Cell, action: usize, each: &mut OutcomeFn<'_, Cell>) -> bool {
        self.each_slip(*state, action, |p, step| {
            each(p, &step.state, step.reward, step.terminated)
        })
    }

    /// The five moves' values looked up once for all sixteen slip outcomes.
    fn bellman_sums<F: FnMut(&Cell) -> Option<f32>>(
        &self,
        state: &Cell,
        gamma: f32,
        value: F,
        out: &mut [Option<(f32, f32)>],
    ) {
        self.slip_sums(*state, gamma, value, out);
    }
}

/// Acrobot's steps are deterministic but its states continuous, so no model lists their
/// outcomes: Bellman backups weight what was sampled (one outcome per action), as with
/// [`Empirical`]. Its planners can take the world as their model, like a grid's.
impl OutcomeModel<AcrobotState> for Acrobot {
    fn probability(
        &self,
        _state: &AcrobotState,
        _action: usize,
        _next: &AcrobotState,
    ) -> Option<f64> {
        None
    }
}

/// What a search found at the root.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchResult {
    /// The most-visited root action (ties: the higher value, then the lower index); after a
    /// search of a shared tree ([`Tree::with_transpositions`]) under [`Backup::Bellman`] that
    /// ran out of room (`pool_limited`), the tried action with the highest value (ties: the
    /// lower index). There the visits follow values the full pool has since dropped, and by
    /// them a larger pool found a worse policy than a smaller one far more often.
    ///
    /// If the pool recycled ([`WhenFull::Recycle`]), the values are their means over the
    /// iterations since it began to (means within 10⁻⁴ of the best tie: the lowest index). The
    /// few states it holds come and go, and a search could end in a phase that had lost the way
    /// to the goal, every action then worth staying put (Cat vs Monsters, 4 nodes: worse than
    /// one node's answer). The answer by visits mended that too but lost much of Gridworld's
    /// 4-node value, and the means without the tie let noise pick among actions worth the same.
    pub action: usize,
    /// Number of actions; entries of `visits` and `values` beyond it are 0.
    pub num_actions: usize,
    /// Iterations that took each root action (stored outcome or not).
    pub visits: [u32; MAX_ACTIONS],
    /// Each root action's value: the mean discounted return through it (Monte Carlo) or its
    /// Bellman value (in a full recycled shared tree, its mean over the iterations since the
    /// pool began recycling); 0 for an action never tried.
    pub values: [f64; MAX_ACTIONS],
    /// The study's "estimated V(S0)": the value of the chosen action.
    pub root_value: f64,
    /// Iterations the root has seen, over every search since the tree was (re)rooted.
    pub iterations: u32,
    /// Nodes in the tree.
    pub nodes_used: usize,
    /// Whether the pool was full when the search wanted to add a node.
    pub pool_limited: bool,
    /// Nodes reclaimed for new ones under [`WhenFull::Recycle`] since the tree was (re)rooted.
    pub recycled: u32,
}

/// The search: an environment, its [`Settings`], a leaf [`Evaluator`], a [`Prior`] and an
/// [`OutcomeModel`]. It holds no tree, so one `Mcts` can drive many trees (and threads).
#[derive(Clone, Copy, Debug)]
pub struct Mcts<'e, E, V = RandomRollout, P = NoPrior, M = Empirical> {
    env: &'e E,
    settings: Settings,
    /// `c` and γ in the search's `f32`, rounded once.
    c: f32,
    gamma: f32,
    evaluator: V,
    prior: P,
    model: M,
}

impl<'e, E: Environment> Mcts<'e, E> {
    /// The study's search over `env` (random rollouts, UCT, empirical outcome weights).
    ///
    /// # Errors
    ///
    /// [`Settings::validate`]'s errors, and [`MctsError::Actions`] when `env` has no actions
    /// or more than [`MAX_ACTIONS`].
    pub fn new(env: &'e E, settings: Settings) -> Result<Self, MctsError> {
        settings.validate()?;
        let actions = env.num_actions();
        if actions == 0 || actions > MAX_ACTIONS {
            return Err(MctsError::Actions(actions));
        }
        Ok(Self {
            env,
            settings,
            c: settings.c as f32,
            gamma: settings.gamma as f32,
            evaluator: RandomRollout,
            prior: NoPrior,
            model: Empirical,
        })
    }
}

impl<'e, E: Environment, V: Evaluator<E>, P: Prior<E::State>, M: OutcomeModel<E::State>>
    Mcts<'e, E, V, P, M>
{
    /// The same search with leaf values from `evaluator`.
    pub fn with_evaluator<V2: Evaluator<E>>(self, evaluator: V2) -> Mcts<'e, E, V2, P, M> {
        Mcts {
            env: self.env,
            settings: self.settings,
            c: self.c,
            gamma: self.gamma,
            evaluator,
            prior: self.prior,
            model: self.model,
        }
    }

    /// The same search guided by `prior` (PUCT).
    pub fn with_prior<P2: Prior<E::State>>(self, prior: P2) -> Mcts<'e, E, V, P2, M> {
        Mcts {
            env: self.env,
            settings: self.settings,
            c: self.c,
            gamma: self.gamma,
            evaluator: self.evaluator,
            prior,
            model: self.model,
        }
    }

    /// The same search with outcome probabilities from `model` for [`Backup::Bellman`].
    pub fn with_model<M2: OutcomeModel<E::State>>(self, model: M2) -> Mcts<'e, E, V, P, M2> {
        Mcts {
            env: self.env,
            settings: self.settings,
            c: self.c,
            gamma: self.gamma,
            evaluator: self.evaluator,
            prior: self.prior,
            model,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Runs `budget` more iterations on `tree` and reports the root.
    ///
    /// # Errors
    ///
    /// [`MctsError::TerminalRoot`] for a terminal root, [`MctsError::Step`] when the
    /// environment refuses the root (an invalid state) or a step.
    pub fn search<R: RngCore + ?Sized, K: Key<E::State>>(
        &self,
        tree: &mut Tree<'_, E::State, K>,
        rng: &mut R,
    ) -> Result<SearchResult, MctsError> {
        self.search_until(tree, rng, |_| false)
    }

    /// Like [`Mcts::search`], but asks `stop(iterations done in this call)` before every
    /// iteration and ends early when it says `true` — a firmware's deadline or a host's
    /// clock. The result is valid after any number of iterations, even none.
    ///
    /// # Errors
    ///
    /// As [`Mcts::search`].
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    /// let mcts = Mcts::new(&GRIDWORLD, Settings::default())?;
    /// let mut pool = vec![Node::vacant(Cell::new(0, 0)); 1000];
    /// let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
    /// let mut rng = tinyrl::rng::seeded(0);
    /// let first = mcts.search_until(&mut tree, &mut rng, |done| done == 100)?;
    /// assert_eq!(first.iterations, 100);
    /// let more = mcts.search_until(&mut tree, &mut rng, |done| done == 50)?; // continues
    /// assert_eq!(more.iterations, 150);
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub fn search_until<R: RngCore + ?Sized, F: FnMut(u32) -> bool, K: Key<E::State>>(
        &self,
        tree: &mut Tree<'_, E::State, K>,
        rng: &mut R,
        mut stop: F,
    ) -> Result<SearchResult, MctsError> {
        if self.env.is_terminal(tree.root()) {
            return Err(MctsError::TerminalRoot);
        }
        tree.limited = false;
        self.keep_choices(tree);
        // One path buffer for the whole search: every entry is written before it is read.
        let mut path = [Hop {
            node: NONE,
            action: 0,
            reward: 0.0,
        }; MAX_TREE_DEPTH];
        let averages = self.answers_by_value(tree) && self.settings.when_full == WhenFull::Recycle;
        for done in 0..self.settings.budget {
            if stop(done) {
                break;
            }
            self.iterate(tree, &mut path, rng)?;
            tree.iterations = tree.iterations.saturating_add(1);
            if averages && tree.recycled > 0 {
                let root = &tree.pool[tree.root as usize];
                let n = self.env.num_actions().min(MAX_ACTIONS);
                for (e, (samples, mean)) in root.edges[..n].iter().zip(&mut tree.recycled_means) {
                    if e.visits > 0 {
                        running_mean(samples, mean, e.value);
                    }
                }
            }
        }
        Ok(self.result(tree))
    }

    /// The root's statistics as they stand, without searching.
    pub fn result<K: Key<E::State>>(&self, tree: &Tree<'_, E::State, K>) -> SearchResult {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        let root = &tree.pool[tree.root as usize];
        let mut visits = [0; MAX_ACTIONS];
        let mut values = [0.0; MAX_ACTIONS];
        for (a, e) in root.edges.iter().enumerate().take(n) {
            (visits[a], values[a]) = (e.visits, e.value());
        }
        // A shared tree that ran out of room drops outcomes and forgets states, and a state
        // that comes back starts again from the leaf value: its visits record where values the
        // search no longer holds pointed. The Bellman values are its estimates as they stand,
        // or in a pool that recycled, their means since it began to.
        let by_value = tree.limited && self.answers_by_value(tree);
        let averaged =
            by_value && tree.recycled > 0 && self.settings.when_full == WhenFull::Recycle;
        let means = &tree.recycled_means[..n];
        if averaged {
            for (value, &(samples, mean)) in values[..n].iter_mut().zip(means) {
                if samples > 0 {
                    *value = f64::from(mean);
                }
            }
        }
        let mut best = 0;
        for a in 1..n {
            let (va, vb) = (visits[a], visits[best]);
            let better = if by_value {
                va > 0 && (vb == 0 || values[a] > values[best])
            } else {
                va > vb || (va == vb && values[a] > values[best])
            };
            if better {
                best = a;
            }
        }
        if averaged && means[best].0 > 0 {
            // Means closer than an f32 mean of 10⁴ values resolves are equal: the lowest index.
            // In `f32`, as the means are, which a Cortex-M4F computes in hardware.
            let tied = means[best].1 - RECYCLED_TIE * means[best].1.abs();
            best = (0..n)
                .find(|&a| visits[a] > 0 && means[a].0 > 0 && means[a].1 >= tied)
                .unwrap_or(best);
        }
        SearchResult {
            action: best,
            num_actions: n,
            visits,
            values,
            root_value: values[best],
            iterations: tree.iterations,
            nodes_used: tree.len(),
            pool_limited: tree.limited,
            recycled: tree.recycled,
        }
    }

    /// Whether a full pool's answer is the best-valued root action: in a shared Bellman tree.
    /// `K::SHARES` first, so that a search without a table compiles the answer away.
    fn answers_by_value<K: Key<E::State>>(&self, tree: &Tree<'_, E::State, K>) -> bool {
        K::SHARES && tree.shared.is_some() && self.settings.backup == Backup::Bellman
    }

    /// Makes every node's stored UCT choice this search's (if it does not normalise; else
    /// marks them stale): a tree searched before with another `c` has its choices computed
    /// again, once.
    fn keep_choices<K>(&self, tree: &mut Tree<'_, E::State, K>) {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        let key = (!self.settings.normalize).then_some((self.c.to_bits(), n));
        if key.is_some() && tree.choices != key {
            for node in tree.pool[..tree.high as usize].iter_mut() {
                if node.flags & FREE == 0 {
                    node.set_choice(self.uct_choice(node));
                }
            }
        }
        tree.choices = key;
    }

    /// The action to try at node `index`: an untried one first (UCT), else the best score.
    fn select<K>(&self, tree: &mut Tree<'_, E::State, K>, index: u32) -> usize {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        let node = &tree.pool[index as usize];
        let mut prior = [0.0f64; MAX_ACTIONS];
        let puct = self.prior.prior(&node.state, &mut prior[..n]);
        let normalize = self.settings.normalize;
        if !puct {
            if !normalize {
                return node.choice();
            }
            if let Some(a) = untried(&node.edges[..n]) {
                return a;
            }
        }
        let mut bounds = tree.bounds;
        if normalize {
            for e in node.edges[..n].iter().filter(|e| e.visits > 0) {
                bounds = (bounds.0.min(e.value), bounds.1.max(e.value));
            }
            tree.bounds = bounds;
        }
        let prior = puct.then_some(&prior);
        self.best_score(
            &tree.pool[index as usize],
            n,
            prior,
            normalize.then_some(bounds),
        )
    }

    /// The action UCT selects at `node` without normalisation: an untried one first, else the
    /// best score. One copy for its three callers: inlined into each, it
    /// cost 3 KB of a micro:bit's flash.
    #[inline(never)]
    fn uct_choice(&self, node: &Node<E::State>) -> usize {
        // The environment's count, which is a constant once inlined (a grid's 4).
        let n = self.env.num_actions().min(MAX_ACTIONS);
        untried(&node.edges[..n]).unwrap_or_else(|| self.best_score(node, n, None, None))
    }

    /// The action of the best score at `node` (`n` actions; ties: the lowest index): UCT's,
    /// or PUCT's with `prior`, on values rescaled to the `bounds` when normalising.
    #[inline(always)]
    fn best_score(
        &self,
        node: &Node<E::State>,
        n: usize,
        prior: Option<&[f64; MAX_ACTIONS]>,
        bounds: Option<(f32, f32)>,
    ) -> usize {
        let edges = &node.edges[..n];
        let scale = |q: f32| match bounds {
            None => q,
            Some((low, high)) if high > low => (q - low) / (high - low),
            Some(_) => 0.5,
        };
        // The saturating sum, without a saturation per edge.
        let total: u64 = edges.iter().map(|e| u64::from(e.visits)).sum();
        let total = total.clamp(1, u64::from(u32::MAX)) as u32;
        // Once per node, not per action.
        let (c_root_log, sqrt_total) = if prior.is_some() {
            (0.0, libm::sqrtf(total as f32))
        } else {
            (self.c * libm::sqrtf(ln_count(total)), 0.0)
        };
        let (mut best, mut best_score) = (0, f32::NEG_INFINITY);
        for (a, e) in edges.iter().enumerate() {
            let visits = e.visits as f32;
            let q = scale(if e.visits > 0 { e.value } else { node.value });
            let bonus = match prior {
                Some(p) => self.c * p[a] as f32 * sqrt_total / (1.0 + visits),
                // c·sqrt(ln N)·sqrt(1/n): only the last product waits for the node's root.
                None => c_root_log * libm::sqrtf(1.0 / visits),
            };
            if q + bonus > best_score {
                (best, best_score) = (a, q + bonus);
            }
        }
        best
    }

    /// One iteration: select, expand one node, evaluate the leaf, back up.
    fn iterate<R: RngCore + ?Sized, K: Key<E::State>>(
        &self,
        tree: &mut Tree<'_, E::State, K>,
        path: &mut [Hop; MAX_TREE_DEPTH],
        rng: &mut R,
    ) -> Result<(), MctsError> {
        let s = &self.settings;
        let recycle = s.when_full == WhenFull::Recycle;
        // `len` hops taken, one step each; the tree grows no deeper than the path buffer.
        let mut len = 0;
        let mut node = tree.root;
        let deepest = (s.depth as usize).min(MAX_TREE_DEPTH);
        // The node the iteration ended in (NONE when its last outcome could not be stored)
        // and the return from there.
        let (end, leaf) = loop {
            let current = &tree.pool[node as usize];
            if current.is_terminal() {
                break (node, 0.0);
            }
            let state = current.state;
            if len >= deepest {
                let rest = s.depth - len as u32;
                break (
                    node,
                    self.evaluator
                        .evaluate(self.env, &state, rest, self.gamma, rng)?,
                );
            }
            let action = self.select(tree, node);
            // The root may be any state; every node below it was reached by a step.
            let step = self.env.step_f32_from(&state, action, len > 0, rng)?;
            path[len] = Hop {
                node,
                action: action as u32,
                reward: step.reward,
            };
            len += 1;
            let (found, tail) = tree.find(node, action, &step.state);
            if found != NONE {
                node = found;
                continue;
            }
            let added = tree.add(node, action, tail, &step, recycle, &path[..len]);
            let left = s.depth - len as u32;
            let rest = if step.terminated {
                0.0
            } else if added == NONE && self.walks_past_frontier(tree) {
                self.frontier_walk(&step.state, left, rng)?
            } else {
                self.evaluator
                    .evaluate(self.env, &step.state, left, self.gamma, rng)?
            };
            break (added, rest);
        };
        self.backup(tree, &path[..len], end, leaf);
        // Leaf first, root last: a parent is then always more recently visited than its
        // children, and the least recently visited node is a leaf. Only recycling reads the
        // order (a tree searched with both policies may offer a stale victim: one with
        // children is refused).
        if recycle {
            if end != NONE {
                tree.touch(end);
            }
            for hop in path[..len].iter().rev() {
                tree.touch(hop.node);
            }
        }
        Ok(())
    }

    /// Whether an outcome that got no node is valued by [`Mcts::frontier_walk`]: in a full kept
    /// pool of more than one node of a shared Bellman tree, whose region is then fixed.
    fn walks_past_frontier<K: Key<E::State>>(&self, tree: &Tree<'_, E::State, K>) -> bool {
        K::SHARES && self.settings.backup == Backup::Bellman && self.holds_fixed_region(tree)
    }

    /// Whether `tree` is a full kept shared pool of more than one node: its region of states
    /// is then fixed, and its frontier (the outcomes it has no node for) is valued apart
    /// ([`Mcts::node_value`], [`Mcts::frontier_walk`]).
    fn holds_fixed_region<K>(&self, tree: &Tree<'_, E::State, K>) -> bool {
        tree.limited
            && self.settings.when_full == WhenFull::Keep
            && tree.shared.is_some()
            && tree.pool.len() > 1
    }

    /// The return from `state`, an outcome a full kept pool has no node for, with `left` steps
    /// to the depth limit: the discounted reward of the step that ends the episode if a walk
    /// of [`FRONTIER_WALK`] uniformly random steps ends it, else the discounted value past the
    /// frontier ([`Evaluator::past_frontier`]) where the walk stops.
    ///
    /// With the constant optimistic leaf every way out of a kept region was worth the same, so
    /// a region without the goal chose between them by noise. The walk tells them apart by
    /// how soon the episode ends past each, and the value where it stops (on the host's grids
    /// their goal-distance bound) by how far the end still lies. The walk's other rewards are
    /// left out: counted, the water a random walk meets and a policy avoids made small regions
    /// shun every way out and bump a wall. The counts behind each choice are in the notebook
    /// ("Full pools: which answer, and which values").
    fn frontier_walk<R: RngCore + ?Sized>(
        &self,
        state: &E::State,
        left: u32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        let actions = self.env.num_actions() as u32;
        let (mut state, mut discount) = (*state, 1.0f32);
        for _ in 0..FRONTIER_WALK.min(left) {
            let action = crate::rng::below(rng, actions) as usize;
            let step = self.env.step_f32_from(&state, action, true, rng)?;
            if step.terminated {
                return Ok(discount * step.reward);
            }
            discount *= self.gamma;
            state = step.state;
        }
        let rest = left.saturating_sub(FRONTIER_WALK);
        let leaf = self
            .evaluator
            .past_frontier(self.env, &state, rest, self.gamma, rng)?;
        Ok(discount * leaf)
    }

    /// Backpropagation along `path` of the return `g` from its end node `end` (or from an
    /// outcome that could not be stored, which still counts for the edge that sampled it).
    fn backup<K: Key<E::State>>(
        &self,
        tree: &mut Tree<'_, E::State, K>,
        path: &[Hop],
        end: u32,
        mut g: f32,
    ) {
        let bellman = self.settings.backup == Backup::Bellman;
        let shared = tree.shared.is_some();
        let choices = tree.choices.is_some();
        // The reward of the step into a node is that of the hop before it (none for the root).
        let update = |node: &mut Node<E::State>, g: f32, entered: Option<&Hop>| {
            node.add_return(g);
            if let (Some(hop), false) = (entered, shared) {
                node.reward += (hop.reward - node.reward) / node.visits as f32;
            }
        };
        if end != NONE {
            update(&mut tree.pool[end as usize], g, path.last());
            if bellman {
                g = self.node_value(tree, end);
                if choices {
                    let node = &mut tree.pool[end as usize];
                    node.set_choice(self.uct_choice(node));
                }
            }
        }
        let mut hops = path.iter().rev().peekable();
        while let Some(hop) = hops.next() {
            g = hop.reward + self.gamma * g;
            let node = &mut tree.pool[hop.node as usize];
            node.edges[hop.action as usize % MAX_ACTIONS].add_return(g);
            update(node, g, hops.peek().copied());
            if bellman {
                g = self.node_value(tree, hop.node);
            }
            if choices {
                let node = &mut tree.pool[hop.node as usize];
                node.set_choice(self.uct_choice(node));
            }
        }
    }

    /// A node's Bellman value, a full backup: every action's value is refreshed from its
    /// outcomes (an edge not taken for a while would otherwise keep a value from when its
    /// outcomes were worse known), and the node's value is the best of them once each action
    /// has one (a max over some of them underestimates the state); its mean return before.
    ///
    /// A shared tree whose full pool of more than one node keeps its nodes ([`WhenFull::Keep`])
    /// also keeps the mean return of a frontier node, one with an action some of whose outcomes
    /// have no node: the region the pool holds is then fixed, an action that leaves it is
    /// valued by its known outcomes only, and a max at each frontier node, then at each node
    /// above, made staying inside the region look better than leaving it (policies that loop).
    /// A one-node pool keeps the max: its root is the frontier, and its mean return made Cat
    /// vs Monsters' policies worse. Recycled pools, whose region moves, gained nothing from
    /// the rule, and solve their nodes' values instead ([`Mcts::solved_value`]).
    fn node_value<K: Key<E::State>>(&self, tree: &mut Tree<'_, E::State, K>, index: u32) -> f32 {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        if tree.pool[index as usize].is_terminal() {
            return tree.pool[index as usize].value;
        }
        if tree.limited && self.settings.when_full == WhenFull::Recycle && tree.shared.is_some() {
            return self.solved_value(tree, index, n);
        }
        let mut sums = [None; MAX_ACTIONS];
        self.bellman_sums(tree, index, &mut sums[..n]);
        let mut best = f32::NEG_INFINITY;
        let mut complete = true;
        for (edge, sums) in tree.pool[index as usize].edges.iter_mut().zip(&sums[..n]) {
            match sums.and_then(|(total, weight)| (weight > 0.0).then(|| total / weight)) {
                Some(q) => {
                    if edge.visits > 0 {
                        edge.value = q;
                    }
                    best = best.max(q);
                }
                None if edge.visits > 0 => best = best.max(edge.value),
                None => complete = false,
            }
        }
        // In a full kept pool of more than one node, the max also needs every outcome known.
        let frontier = self.holds_fixed_region(tree) && !self.all_known(tree, index, n);
        let node = &mut tree.pool[index as usize];
        if !complete || frontier {
            return node.value;
        }
        node.value = best;
        best
    }

    /// The Bellman value of node `index` (`n` actions) in a full recycled shared pool
    /// ([`WhenFull::Recycle`]), solved for its own: an outcome without a node counts as staying
    /// in the state (its reward kept), and each action is worth taking it until it reaches
    /// another stored state, `(Σ p·(r + γ·V) over those + Σ p·r over the rest) / (1 − γ·P(rest))`;
    /// the max over actions is then the exact value of the state given the stored ones. Such a
    /// pool forgets states and grows them again, and the max had read the node's own value
    /// through its wall bumps and slips: a state grown again with the optimistic leaf kept most
    /// of it, and on Gridworld (16 nodes) the held region looked up to 0.9 better than it is,
    /// more than the gaps between the true values of the actions, so the best-valued root
    /// action was the one last regrown. With the best preset and pools of 1, 4, 16 and 64
    /// recycled nodes, a larger pool then found a worse policy than a smaller one on 0 of 80
    /// curves instead of 7 (Gridworld 100–139 and 16 000–16 039, tuned on), on 0 of 40 as before
    /// (Cat vs Monsters and Cliff Walking, 0–19) and on 0 of 180 instead of 3 (Gridworld and Cat
    /// vs Monsters 22 000–22 079, Cliff Walking 22 000–22 019, looked at once). Gridworld's
    /// 16-node mean rose from 8.42 to 9.16 (100–139; 8.60 to 9.16 on 22 000–22 079), its 4-node
    /// one moved from 2.11 to 1.39 (1.79 to 1.86).
    fn solved_value<K: Key<E::State>>(
        &self,
        tree: &mut Tree<'_, E::State, K>,
        index: u32,
        n: usize,
    ) -> f32 {
        let own = tree.pool[index as usize].value;
        // The sums with the node's state and the outcomes without a node read as `own`, then as
        // `own + 1`: the difference is the action's weight on its own value, γ·P(rest).
        let (mut sums, mut raised) = ([None; MAX_ACTIONS], [None; MAX_ACTIONS]);
        for (v, out) in [(own, &mut sums), (own + 1.0, &mut raised)] {
            let value = |next: &E::State| match tree.lookup(next) {
                j if j == NONE || j == index => Some(v),
                j => Some(tree.pool[j as usize].value),
            };
            let state = &tree.pool[index as usize].state;
            self.model
                .bellman_sums(state, self.gamma, value, &mut out[..n]);
        }
        let known = |a: usize| match (sums[a], raised[a]) {
            (Some((total, weight)), Some((up, _))) if weight > 0.0 => {
                Some((total, weight, up - total))
            }
            _ => None,
        };
        let mut best = f32::NEG_INFINITY;
        let mut complete = true;
        for a in 0..n {
            match known(a) {
                Some((total, weight, slope)) if weight > slope => {
                    best = best.max((total - slope * own) / (weight - slope));
                }
                Some((total, weight, _)) => best = best.max(total / weight),
                None if tree.pool[index as usize].edges[a].visits > 0 => {
                    best = best.max(tree.pool[index as usize].edges[a].value);
                }
                None => complete = false,
            }
        }
        let node = &mut tree.pool[index as usize];
        if !complete {
            return node.value;
        }
        // The edges read the solved value where their outcomes stay.
        for (a, edge) in node.edges[..n].iter_mut().enumerate() {
            if let (Some((total, weight, slope)), true) = (known(a), edge.visits > 0) {
                edge.value = (total + slope * (best - own)) / weight;
            }
        }
        node.value = best;
        best
    }

    /// Whether the model lists every outcome of each of the `n` actions at node `index` and
    /// each is known to a shared tree's Bellman sums (terminal, or has a node). Asked only in
    /// a full kept pool, so that the sums of other searches cost nothing more.
    fn all_known<K: Key<E::State>>(
        &self,
        tree: &Tree<'_, E::State, K>,
        index: u32,
        n: usize,
    ) -> bool {
        let state = &tree.pool[index as usize].state;
        (0..n).all(|a| {
            let mut all = true;
            let mut each = |_: f64, next: &E::State, _: f64, terminal: bool| {
                all &= terminal || tree.lookup(next) != NONE;
            };
            self.model.outcomes(state, a, &mut each) && all
        })
    }

    /// The sums behind each action's Bellman value at node `index`, `Σ w·(r + γ·V) / Σ w`
    /// over its known outcomes, with `w` the model's probability (or, in an unshared tree
    /// without a model, the outcome's visits); `None`, or a zero weight, while no outcome is
    /// known: the edge's mean return then stands. A shared tree knows an outcome when its
    /// state has a node (or is terminal), and needs a model that lists outcomes
    /// ([`OutcomeModel::bellman_sums`]); without one its edges keep the mean of `r + γ·V` over
    /// the sampled outcomes, a sampled Bellman backup.
    fn bellman_sums<K: Key<E::State>>(
        &self,
        tree: &Tree<'_, E::State, K>,
        index: u32,
        out: &mut [Option<(f32, f32)>],
    ) {
        let gamma = self.gamma;
        let node = &tree.pool[index as usize];
        if tree.shared.is_some() {
            let value = |next: &E::State| match tree.lookup(next) {
                NONE => None,
                j => Some(tree.pool[j as usize].value),
            };
            self.model.bellman_sums(&node.state, gamma, value, out);
            return;
        }
        for (action, (edge, sums)) in node.edges.iter().zip(out).enumerate() {
            let (mut total, mut weight) = (0.0f32, 0.0f32);
            let mut c = edge.first;
            while c != NONE {
                let child = &tree.pool[c as usize];
                let w = self
                    .model
                    .probability(&node.state, action, &child.state)
                    .map_or(child.visits as f32, |p| p as f32);
                total += w * (child.reward + gamma * child.value);
                weight += w;
                c = child.next;
            }
            *sums = Some((total, weight));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::GRIDWORLD;

    /// `ln_count` against `f64`'s `ln`: every count up to 2²⁰, then every 997th, and the
    /// extremes.
    #[test]
    fn ln_count_is_within_1_ulp() {
        let counts = (1..1 << 20).chain((1 << 20..u32::MAX).step_by(997));
        for n in counts.chain([0, u32::MAX]) {
            let x = n.max(1) as f32;
            let exact = libm::log(f64::from(x));
            let got = ln_count(n);
            let ulp = f64::from(libm::nextafterf(exact as f32, f32::INFINITY) - exact as f32);
            assert!(
                (f64::from(got) - exact).abs() <= ulp,
                "ln_count({n}) = {got}, ln = {exact}"
            );
        }
        assert_eq!(ln_count(1), 0.0);
    }

    /// Every node's stored choice is the one UCT computes from its edges, when the tree says
    /// its choices are kept for `mcts`.
    fn check_choices<E: Environment, K, V, P, M>(
        mcts: &Mcts<'_, E, V, P, M>,
        tree: &Tree<'_, E::State, K>,
    ) where
        V: Evaluator<E>,
        P: Prior<E::State>,
        M: OutcomeModel<E::State>,
    {
        let n = mcts.env.num_actions();
        assert_eq!(tree.choices, Some((mcts.c.to_bits(), n)));
        let live = tree.pool[..tree.high as usize]
            .iter()
            .filter(|node| node.flags & FREE == 0);
        for node in live {
            assert_eq!(node.choice(), mcts.uct_choice(node));
        }
    }

    #[test]
    fn stored_choices_follow_each_search_that_continues_a_tree() {
        let settings = Settings {
            budget: 400,
            ..Settings::default()
        };
        let plain = Mcts::new(&GRIDWORLD, settings).unwrap();
        let low_c = Mcts::new(&GRIDWORLD, Settings { c: 0.5, ..settings }).unwrap();
        let normalized = Mcts::new(
            &GRIDWORLD,
            Settings {
                normalize: true,
                ..settings
            },
        )
        .unwrap();
        let mut pool = [Node::vacant(Cell::new(0, 0)); 300];
        let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell()).unwrap();
        let rng = &mut crate::rng::seeded(4);
        plain.search(&mut tree, rng).unwrap();
        check_choices(&plain, &tree);
        low_c.search(&mut tree, rng).unwrap();
        check_choices(&low_c, &tree);
        normalized.search(&mut tree, rng).unwrap();
        assert_eq!(tree.choices, None, "a normalising search keeps no choices");
        let action = plain.search(&mut tree, rng).unwrap().action;
        check_choices(&plain, &tree);
        let next = GRIDWORLD
            .step(&GRIDWORLD.start_cell(), action, rng)
            .unwrap()
            .state;
        tree.advance(action, &next);
        low_c.search(&mut tree, rng).unwrap();
        check_choices(&low_c, &tree);
    }

    #[test]
    fn stored_choices_follow_bellman_backups_of_full_shared_pools() {
        for when_full in [WhenFull::Keep, WhenFull::Recycle] {
            let settings = Settings {
                budget: 600,
                c: 1.0,
                backup: Backup::Bellman,
                when_full,
                ..Settings::default()
            };
            let mcts = Mcts::new(&GRIDWORLD, settings)
                .unwrap()
                .with_model(&GRIDWORLD);
            let mut table = [Entry::VACANT; 23];
            let mut pool = [Node::vacant(Cell::new(0, 0)); 8];
            let shared = Some(Transpositions {
                table: &mut table,
                key: &GRIDWORLD,
            });
            let mut tree =
                Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell()).unwrap();
            let result = mcts.search(&mut tree, &mut crate::rng::seeded(9)).unwrap();
            assert!(result.pool_limited);
            check_choices(&mcts, &tree);
        }
    }
}
