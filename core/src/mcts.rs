//! Monte Carlo Tree Search over a caller-owned, bounded node pool.
//!
//! This is the study's MCTS (its Algorithm 1), readable top to bottom in one private
//! function, `Mcts::iterate`:
//!
//! 1. **Selection** from the root by UCT, `Q/n + c·sqrt(ln N / n)`, trying every action once
//!    (lowest index first) before any is chosen by score;
//! 2. **Expansion** of one node per iteration;
//! 3. **Simulation**: a uniformly random rollout to a terminal state or until the iteration's
//!    depth from the root reaches the limit, discounted by γ;
//! 4. **Backpropagation** of the discounted return along the path.
//!
//! The final action is the most-visited root action.
//!
//! ## A closed-loop tree
//!
//! A node is a *state*, reached from its parent by an action and a sampled outcome. Children of
//! one action are keyed by the sampled next state, so a stochastic transition grows one child
//! per outcome seen and the statistics of an action are the visit-weighted mix of its outcomes
//! (its chance node). An open-loop tree that stores one state per action is wrong under
//! randomness; this one is exact for the grid worlds and costs nothing for deterministic
//! Acrobot.
//!
//! ## Memory
//!
//! The tree lives in a [`Tree`] over a `&mut [Node<S>]` the caller owns (a `static` array on
//! a microcontroller, a `Vec` on a host). One iteration adds at most one node. When the pool
//! is full the search keeps running on the tree it has (rollouts still start from the new
//! outcome, it is just not stored) and the [`SearchResult`] says `pool_limited`. Any capacity
//! ≥ 1 works. A node is first-child/next-sibling linked with `u32` indices and `f32`
//! statistics: **24 bytes** for a grid world's 2-byte [`Cell`](crate::env::Cell), **56
//! bytes** for [`AcrobotState`](crate::env::AcrobotState) (four `f64`).
//!
//! ## Beyond the study, each one option
//!
//! - [`Settings::normalize`]: UCT on values rescaled to `[0, 1]` by the smallest and largest
//!   action value seen in the tree, so one `c` works whether returns span 1 or 100;
//! - **tree reuse**: [`Tree::advance`] re-roots on the taken action and the observed next
//!   state, compacting that subtree to the front of the pool;
//! - a pluggable leaf [`Evaluator`]: [`RandomRollout`] (the study) or any [`Heuristic`]
//!   function of the state, such as Acrobot's energy, or a learned value function;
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
//! use tinyrl::mcts::{Mcts, Node, Settings, Tree};
//!
//! let settings = Settings { budget: 2000, depth: 50, ..Settings::default() };
//! let mcts = Mcts::new(&GRIDWORLD, settings)?;
//! let mut pool = [Node::vacant(Cell::new(0, 0)); 2048]; // caller-owned storage
//! let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
//! let mut rng = tinyrl::rng::seeded(1);
//! let result = mcts.search(&mut tree, &mut rng)?;
//! assert!(result.action < GRIDWORLD.num_actions());
//! assert!(result.nodes_used <= 2048);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use crate::env::{Environment, GridWorld, StepError};
use crate::model::TabularModel;
use crate::rng;
use core::fmt;
use rand_core::RngCore;

/// The most actions an environment may have for the search (per-action statistics are
/// gathered in fixed arrays of this size).
pub const MAX_ACTIONS: usize = 8;

/// The deepest path the tree itself grows. Beyond it an iteration stops descending and the
/// leaf evaluator covers the rest of the depth limit, so the path buffer lives on the stack
/// (256 × 8 bytes) instead of in every node as a parent link.
pub const MAX_TREE_DEPTH: usize = 256;

/// No node (an end of a link list).
const NONE: u32 = u32::MAX;
/// The largest usable pool: compaction encodes `index·2 + field` in a `u32`.
const MAX_NODES: usize = (u32::MAX >> 1) as usize;
/// Node flag: the state is terminal.
const TERMINAL: u8 = 1;
/// Node flag: kept by a re-root in progress.
const MARK: u8 = 2;

/// Why a search refused to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MctsError {
    /// The budget must be at least one iteration.
    Budget(u32),
    /// The depth limit must be at least one step.
    Depth(u32),
    /// The exploration constant `c` must be finite and non-negative.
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
                    "c {c} is not allowed: it must be finite and non-negative"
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
    /// MaxUCT / DP-UCT: a node's value is the best tried action's value; an action's value is
    /// the expectation over its outcomes seen so far (the mean of rollouts only at leaves).
    Bellman,
}

/// The search's hyperparameters, in one place (CleanRL style).
///
/// [`Settings::default`] is the study's 687-Gridworld setting: budget 10 000, depth 200,
/// c = 2, γ = 0.99, no normalisation, Monte Carlo backups.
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
        if !(self.c >= 0.0 && self.c.is_finite()) {
            return Err(MctsError::Exploration(self.c));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(MctsError::Gamma(self.gamma));
        }
        Ok(())
    }
}

/// One node of the search tree: a state, the action and outcome that led to it, and its
/// statistics. Build pools with [`Node::vacant`]; the search owns the contents.
///
/// Statistics are `f32` (memory; 24 bits of mantissa are far finer than the sampling noise
/// of any estimate they hold); the arithmetic on them is `f64`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node<S> {
    state: S,
    first_child: u32,
    next_sibling: u32,
    visits: u32,
    value: f32,
    reward: f32,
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
    /// assert_eq!(core::mem::size_of_val(&pool[0]), 24);
    /// ```
    pub const fn vacant(state: S) -> Self {
        Self {
            state,
            first_child: NONE,
            next_sibling: NONE,
            visits: 0,
            value: 0.0,
            reward: 0.0,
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
        Self {
            first_child: 0,
            next_sibling: 0,
            ..Self::vacant(state)
        }
    }

    /// The state this node stands for.
    pub fn state(&self) -> &S {
        &self.state
    }

    /// The action taken in the parent to get here (0 for the root).
    pub fn action(&self) -> usize {
        usize::from(self.action)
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
    fn add_return(&mut self, g: f64) {
        self.visits = self.visits.saturating_add(1);
        let v = f64::from(self.value);
        self.value = (v + (g - v) / f64::from(self.visits)) as f32;
    }
}

/// Shared statistics of one state in a transposition table: every node holding the state
/// reads and writes the same value (see [`Tree::with_transpositions`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Entry {
    visits: u32,
    value: f32,
}

impl Entry {
    /// An unused entry, for filling tables (usable in `const` context).
    pub const VACANT: Entry = Entry {
        visits: 0,
        value: 0.0,
    };

    /// Backups that wrote this state.
    pub fn visits(&self) -> u32 {
        self.visits
    }

    /// The state's shared value.
    pub fn value(&self) -> f64 {
        f64::from(self.value)
    }
}

/// A transposition table: caller-owned entries and the function that gives a state its
/// entry's index (`None`, or an index past the table, for states that are not shared).
pub struct Transpositions<'p, S> {
    /// One entry per shared state.
    pub table: &'p mut [Entry],
    /// The index of a state's entry, e.g. a grid world's `index_of`.
    pub key: &'p (dyn Fn(&S) -> Option<usize> + Sync),
}

impl<S> fmt::Debug for Transpositions<'_, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Transpositions")
            .field("entries", &self.table.len())
            .finish()
    }
}

/// A search tree over a caller-owned pool of nodes.
///
/// Slot 0 is always the root; nodes `0..len()` are the tree and the rest of the pool is free.
/// A `Tree` can be searched again (the search continues), re-rooted with [`Tree::advance`] or
/// cleared with [`Tree::reset`].
#[derive(Debug)]
pub struct Tree<'p, S> {
    pool: &'p mut [Node<S>],
    len: u32,
    /// Smallest and largest action value seen, for [`Settings::normalize`].
    bounds: (f64, f64),
    limited: bool,
    shared: Option<Transpositions<'p, S>>,
}

impl<'p, S: Copy + PartialEq> Tree<'p, S> {
    /// A tree with only the root, `root`, in `pool`.
    ///
    /// # Errors
    ///
    /// [`MctsError::EmptyPool`] when `pool` is empty.
    pub fn new(pool: &'p mut [Node<S>], root: S) -> Result<Self, MctsError> {
        if pool.is_empty() {
            return Err(MctsError::EmptyPool);
        }
        let mut tree = Self {
            pool,
            len: 0,
            bounds: (f64::INFINITY, f64::NEG_INFINITY),
            limited: false,
            shared: None,
        };
        tree.reset(root);
        Ok(tree)
    }

    /// A tree whose nodes share statistics by state through `shared` — for small discrete
    /// state spaces. Every node reads a state's value from its entry, every backup through a
    /// node writes it, and a newly added state already in the table takes its value instead
    /// of a rollout. Under [`Backup::Bellman`] that turns the search into asynchronous value
    /// iteration along the sampled trajectories (much like RTDP), so what one branch learns
    /// about a state every branch uses. The table is cleared with the tree.
    ///
    /// # Errors
    ///
    /// [`MctsError::EmptyPool`] when `pool` is empty.
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Backup, Entry, Mcts, Node, Settings, Transpositions, Tree};
    /// let key = |c: &Cell| GRIDWORLD.index_of(*c);
    /// let mut table = [Entry::VACANT; 23];
    /// let mut pool = vec![Node::vacant(Cell::new(0, 0)); 2000];
    /// let shared = Transpositions { table: &mut table, key: &key };
    /// let mut tree = Tree::with_transpositions(&mut pool, shared, GRIDWORLD.start_cell())?;
    /// let settings = Settings { budget: 2000, backup: Backup::Bellman, ..Settings::default() };
    /// let result = Mcts::new(&GRIDWORLD, settings)?.search(&mut tree, &mut tinyrl::rng::seeded(0))?;
    /// assert!(result.action == 1 || result.action == 2); // right or down, towards the goal
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub fn with_transpositions(
        pool: &'p mut [Node<S>],
        shared: Transpositions<'p, S>,
        root: S,
    ) -> Result<Self, MctsError> {
        let mut tree = Self::new(pool, root)?;
        tree.shared = Some(shared);
        tree.reset(root);
        Ok(tree)
    }

    /// The shared entry of `state`, if the tree has a table and the state a slot in it.
    fn entry(&self, state: &S) -> Option<Entry> {
        let shared = self.shared.as_ref()?;
        shared.table.get((shared.key)(state)?).copied()
    }

    /// The value of a node: its state's shared value when there is one, else its own.
    fn value_of(&self, node: &Node<S>) -> f64 {
        match self.entry(&node.state) {
            Some(e) if e.visits > 0 => e.value(),
            _ => node.value(),
        }
    }

    /// Writes `value` as the shared value of `state` (a running mean of returns, or the
    /// latest Bellman value when `replace`).
    fn share(&mut self, state: &S, value: f64, replace: bool) {
        let Some(shared) = self.shared.as_mut() else {
            return;
        };
        if let Some(e) = (shared.key)(state).and_then(|k| shared.table.get_mut(k)) {
            e.visits = e.visits.saturating_add(1);
            let v = f64::from(e.value);
            e.value = if replace {
                value as f32
            } else {
                (v + (value - v) / f64::from(e.visits)) as f32
            };
        }
    }

    /// Drops the whole tree and starts again from `root`.
    pub fn reset(&mut self, root: S) {
        self.pool[0] = Node::vacant(root);
        self.len = 1;
        if let Some(shared) = self.shared.as_mut() {
            shared.table.fill(Entry::VACANT);
        }
        self.bounds = (f64::INFINITY, f64::NEG_INFINITY);
        self.limited = false;
    }

    /// The root state.
    pub fn root(&self) -> &S {
        &self.pool[0].state
    }

    /// Nodes in use.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether only the root exists (never truly empty).
    pub fn is_empty(&self) -> bool {
        self.len <= 1
    }

    /// How many nodes the pool holds (at most 2³¹ − 1 are used).
    pub fn capacity(&self) -> usize {
        self.pool.len().min(MAX_NODES)
    }

    /// The nodes in use; index 0 is the root.
    pub fn nodes(&self) -> &[Node<S>] {
        &self.pool[..self.len as usize]
    }

    /// The indices of the children of node `index` (empty for an index out of range).
    ///
    /// ```
    /// use tinyrl::env::{Cell, GRIDWORLD};
    /// use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    /// let mcts = Mcts::new(&GRIDWORLD, Settings { budget: 10, ..Settings::default() })?;
    /// let mut pool = [Node::vacant(Cell::new(0, 0)); 16];
    /// let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell())?;
    /// mcts.search(&mut tree, &mut tinyrl::rng::seeded(0))?;
    /// assert!(tree.children(0).count() >= 4); // every action tried once
    /// # Ok::<(), tinyrl::mcts::MctsError>(())
    /// ```
    pub fn children(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let first = self.nodes().get(index).map_or(NONE, |n| n.first_child);
        core::iter::successors((first != NONE).then_some(first), move |&i| {
            let next = self.pool[i as usize].next_sibling;
            (next != NONE).then_some(next)
        })
        .map(|i| i as usize)
    }

    /// Re-roots the tree after `action` was taken at the root and `next` observed: the child
    /// for that outcome becomes the root, its subtree is compacted to the front of the pool
    /// with every statistic unchanged, and everything else is dropped. Returns whether a
    /// subtree was kept; when the outcome was never expanded the tree restarts from `next`.
    ///
    /// Runs in one pass over the pool and needs no memory beyond the nodes (links are
    /// rewritten by pointer threading, as in Jonkers' compacting collector).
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
    /// assert_eq!(tree.nodes()[0].visits(), result.visits[result.action]);
    /// # Ok::<(), Box<dyn core::error::Error>>(())
    /// ```
    pub fn advance(&mut self, action: usize, next: &S) -> bool {
        let found = self
            .children(0)
            .find(|&i| self.pool[i].action() == action && self.pool[i].state == *next);
        let Some(root) = found else {
            self.reset(*next);
            return false;
        };
        self.compact(root as u32);
        if let Some(shared) = self.shared.as_mut() {
            shared.table.fill(Entry::VACANT);
        }
        self.bounds = (f64::INFINITY, f64::NEG_INFINITY);
        self.limited = false;
        true
    }

    /// Moves the subtree under `root` to `0..k`, keeping the nodes' order and statistics.
    ///
    /// Children are always stored after their parent and siblings in the order they were
    /// added, so every link points forward. That makes three forward passes enough:
    /// mark the subtree; thread each link through its target (the target's `first_child`
    /// temporarily names the one node that points at it) and, on reaching a target, point
    /// that link at the target's new index; then slide the kept nodes down.
    fn compact(&mut self, root: u32) {
        let len = self.len as usize;
        let pool = &mut self.pool[..len];
        pool[root as usize].next_sibling = NONE;
        pool[root as usize].flags |= MARK;
        for i in root as usize..len {
            if pool[i].flags & MARK == 0 {
                continue;
            }
            let mut c = pool[i].first_child;
            while c != NONE {
                pool[c as usize].flags |= MARK;
                c = pool[c as usize].next_sibling;
            }
        }
        let mut next = 0u32;
        for i in root as usize..len {
            if pool[i].flags & MARK == 0 {
                continue;
            }
            if i != root as usize {
                let code = pool[i].first_child;
                let referrer = &mut pool[(code >> 1) as usize];
                let link = if code & 1 == 0 {
                    &mut referrer.first_child
                } else {
                    &mut referrer.next_sibling
                };
                let original = core::mem::replace(link, next);
                pool[i].first_child = original;
            }
            let code = (i as u32) << 1;
            let child = pool[i].first_child;
            if child != NONE {
                pool[i].first_child =
                    core::mem::replace(&mut pool[child as usize].first_child, code);
            }
            let sibling = pool[i].next_sibling;
            if sibling != NONE {
                pool[i].next_sibling =
                    core::mem::replace(&mut pool[sibling as usize].first_child, code | 1);
            }
            next += 1;
        }
        let mut k = 0;
        for i in root as usize..len {
            if pool[i].flags & MARK != 0 {
                pool[k] = pool[i];
                pool[k].flags &= !MARK;
                k += 1;
            }
        }
        self.len = next;
    }

    /// Stores a new child of `parent` after `tail` (its last child, or `NONE`). Returns its
    /// index, or `None` when the pool is full.
    fn push(&mut self, parent: u32, tail: u32, node: Node<S>) -> Option<u32> {
        if self.len as usize >= self.capacity() {
            self.limited = true;
            return None;
        }
        let index = self.len;
        self.pool[index as usize] = node;
        self.len += 1;
        if tail == NONE {
            self.pool[parent as usize].first_child = index;
        } else {
            self.pool[tail as usize].next_sibling = index;
        }
        Some(index)
    }
}

/// A leaf evaluator: the value of a state just added to the tree (or where an iteration
/// stops), in units of discounted return.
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
        gamma: f64,
        rng: &mut R,
    ) -> Result<f64, StepError>;
}

/// The study's leaf value: one uniformly random rollout to a terminal state or the depth
/// limit, discounted by γ (0 when no steps remain).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RandomRollout;

impl<E: Environment + ?Sized> Evaluator<E> for RandomRollout {
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f64,
        rng: &mut R,
    ) -> Result<f64, StepError> {
        let actions = env.num_actions() as u32;
        let (mut state, mut total, mut discount) = (*state, 0.0, 1.0);
        if env.is_terminal(&state) {
            return Ok(0.0);
        }
        for _ in 0..remaining {
            let step = env.step(&state, rng::below(rng, actions) as usize, rng)?;
            total += discount * step.reward;
            if step.terminated {
                break;
            }
            discount *= gamma;
            state = step.state;
        }
        Ok(total)
    }
}

/// A leaf value from any function of the state — a heuristic such as Acrobot's energy, or a
/// learned value function. It replaces the rollout; it is not called on terminal states
/// (their value is 0).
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
        _gamma: f64,
        _rng: &mut R,
    ) -> Result<f64, StepError> {
        Ok((self.0)(state))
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

/// Outcome probabilities for [`Backup::Bellman`]: the weight of the outcome `next` of
/// `action` in `state` (its probability), or `None` to weight it by its visit frequency.
pub trait OutcomeModel<S> {
    /// P(next | state, action), if known.
    fn probability(&self, state: &S, action: usize, next: &S) -> Option<f64>;
}

/// No model: outcomes are weighted by how often they were sampled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Empirical;

impl<S> OutcomeModel<S> for Empirical {
    fn probability(&self, _state: &S, _action: usize, _next: &S) -> Option<f64> {
        None
    }
}

/// A grid world's exact transition probabilities.
impl OutcomeModel<crate::env::Cell> for GridWorld {
    fn probability(
        &self,
        state: &crate::env::Cell,
        action: usize,
        next: &crate::env::Cell,
    ) -> Option<f64> {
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
}

/// What a search found at the root.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchResult {
    /// The most-visited root action (ties: the higher value, then the lower index).
    pub action: usize,
    /// Number of actions; entries of `visits` and `values` beyond it are 0.
    pub num_actions: usize,
    /// Iterations through each root action (stored outcomes only).
    pub visits: [u32; MAX_ACTIONS],
    /// Each root action's value: the mean discounted return through it (Monte Carlo) or its
    /// Bellman value; 0 for an action never tried.
    pub values: [f64; MAX_ACTIONS],
    /// The study's "estimated V(S0)": the value of the chosen action.
    pub root_value: f64,
    /// Iterations the root has seen, over every search since the tree was (re)rooted.
    pub iterations: u32,
    /// Nodes in the tree.
    pub nodes_used: usize,
    /// Whether the pool was full when the search wanted to add a node.
    pub pool_limited: bool,
}

/// Per-action statistics of one node, gathered from its children.
struct ActionStats {
    visits: [u32; MAX_ACTIONS],
    values: [f64; MAX_ACTIONS],
    /// The last child, where a new one is linked.
    tail: u32,
}

/// The search: an environment, its [`Settings`], a leaf [`Evaluator`], a [`Prior`] and an
/// [`OutcomeModel`]. It holds no tree, so one `Mcts` can drive many trees (and threads).
#[derive(Clone, Copy, Debug)]
pub struct Mcts<'e, E, V = RandomRollout, P = NoPrior, M = Empirical> {
    env: &'e E,
    settings: Settings,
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
    pub fn search<R: RngCore + ?Sized>(
        &self,
        tree: &mut Tree<'_, E::State>,
        rng: &mut R,
    ) -> Result<SearchResult, MctsError> {
        self.search_until(tree, rng, |_| false)
    }

    /// Like [`Mcts::search`], but asks `stop(iterations done in this call)` before every
    /// iteration and ends early when it says `true` — a firmware's deadline or a host's
    /// clock. The result is valid after any number of iterations, even none.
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
    pub fn search_until<R: RngCore + ?Sized, F: FnMut(u32) -> bool>(
        &self,
        tree: &mut Tree<'_, E::State>,
        rng: &mut R,
        mut stop: F,
    ) -> Result<SearchResult, MctsError> {
        if self.env.is_terminal(tree.root()) {
            return Err(MctsError::TerminalRoot);
        }
        tree.limited = false;
        for done in 0..self.settings.budget {
            if stop(done) {
                break;
            }
            self.iterate(tree, rng)?;
        }
        Ok(self.result(tree))
    }

    /// The root's statistics as they stand, without searching.
    pub fn result(&self, tree: &Tree<'_, E::State>) -> SearchResult {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        let stats = self.action_stats(tree, 0);
        let mut best = 0;
        for a in 1..n {
            let (va, vb) = (stats.visits[a], stats.visits[best]);
            if va > vb || (va == vb && stats.values[a] > stats.values[best]) {
                best = a;
            }
        }
        SearchResult {
            action: best,
            num_actions: n,
            visits: stats.visits,
            values: stats.values,
            root_value: stats.values[best],
            iterations: tree.pool[0].visits,
            nodes_used: tree.len(),
            pool_limited: tree.limited,
        }
    }

    /// Visits and values of each action of node `index`, from its children: an action's
    /// value is `Σ w·(r + γ·V) / Σ w` over its outcomes, with `w` the visit count (which
    /// makes it exactly the mean return under Monte Carlo backups) or, for Bellman backups
    /// with a model, the outcome's probability.
    fn action_stats(&self, tree: &Tree<'_, E::State>, index: u32) -> ActionStats {
        let mut weights = [0.0f64; MAX_ACTIONS];
        let mut stats = ActionStats {
            visits: [0; MAX_ACTIONS],
            values: [0.0; MAX_ACTIONS],
            tail: NONE,
        };
        let bellman = self.settings.backup == Backup::Bellman;
        let parent = &tree.pool[index as usize];
        let mut c = parent.first_child;
        while c != NONE {
            let child = &tree.pool[c as usize];
            let a = child.action as usize % MAX_ACTIONS;
            let w = if bellman {
                self.model
                    .probability(&parent.state, a, &child.state)
                    .unwrap_or(f64::from(child.visits))
            } else {
                f64::from(child.visits)
            };
            stats.visits[a] = stats.visits[a].saturating_add(child.visits);
            weights[a] += w;
            stats.values[a] += w * (child.reward() + self.settings.gamma * tree.value_of(child));
            stats.tail = c;
            c = child.next_sibling;
        }
        for (v, &w) in stats.values.iter_mut().zip(&weights) {
            *v = if w > 0.0 { *v / w } else { 0.0 };
        }
        stats
    }

    /// The action to try at a node: an untried one first (UCT), else the best score.
    fn select(
        &self,
        tree: &mut Tree<'_, E::State>,
        state: &E::State,
        stats: &ActionStats,
        node_value: f64,
    ) -> usize {
        let n = self.env.num_actions().min(MAX_ACTIONS);
        let mut prior = [0.0f64; MAX_ACTIONS];
        let puct = self.prior.prior(state, &mut prior[..n]);
        if let (false, Some(a)) = (puct, (0..n).find(|&a| stats.visits[a] == 0)) {
            return a;
        }
        for a in (0..n).filter(|&a| stats.visits[a] > 0) {
            let q = stats.values[a];
            tree.bounds = (tree.bounds.0.min(q), tree.bounds.1.max(q));
        }
        let (low, high) = tree.bounds;
        let scale = |q: f64| {
            if !self.settings.normalize {
                q
            } else if high > low {
                (q - low) / (high - low)
            } else {
                0.5
            }
        };
        let total: u32 = stats.visits[..n].iter().sum();
        let total = f64::from(total.max(1));
        let log_total = libm::log(total);
        let (mut best, mut best_score) = (0, f64::NEG_INFINITY);
        for (a, &p) in prior.iter().enumerate().take(n) {
            let visits = f64::from(stats.visits[a]);
            let q = if stats.visits[a] > 0 {
                scale(stats.values[a])
            } else {
                scale(node_value)
            };
            let bonus = if puct {
                self.settings.c * p * libm::sqrt(total) / (1.0 + visits)
            } else {
                self.settings.c * libm::sqrt(log_total / visits)
            };
            if q + bonus > best_score {
                (best, best_score) = (a, q + bonus);
            }
        }
        best
    }

    /// One iteration: select, expand one node, evaluate the leaf, back up.
    fn iterate<R: RngCore + ?Sized>(
        &self,
        tree: &mut Tree<'_, E::State>,
        rng: &mut R,
    ) -> Result<(), MctsError> {
        let s = &self.settings;
        // The path from the root: node indices and the reward sampled on entering each.
        let mut path = [(0u32, 0.0f64); MAX_TREE_DEPTH];
        let mut len = 1;
        let mut node = 0u32;
        let mut depth = 0u32;
        // The return from the end of the path, and, when the pool was full, the reward of an
        // outcome that could not be stored (it still counts for the nodes above it).
        let leaf;
        loop {
            let current = tree.pool[node as usize];
            if current.is_terminal() {
                leaf = 0.0;
                break;
            }
            if depth >= s.depth || len == MAX_TREE_DEPTH {
                leaf = self.evaluator.evaluate(
                    self.env,
                    &current.state,
                    s.depth.saturating_sub(depth),
                    s.gamma,
                    rng,
                )?;
                break;
            }
            let stats = self.action_stats(tree, node);
            let action = self.select(tree, &current.state, &stats, current.value());
            let step = self.env.step(&current.state, action, rng)?;
            depth += 1;
            let mut c = current.first_child;
            let mut found = NONE;
            while c != NONE {
                let child = &tree.pool[c as usize];
                if child.action as usize == action && child.state == step.state {
                    found = c;
                    break;
                }
                c = child.next_sibling;
            }
            if found != NONE {
                path[len] = (found, step.reward);
                len += 1;
                node = found;
                continue;
            }
            let rest = if step.terminated {
                0.0
            } else if let Some(e) = tree.entry(&step.state).filter(|e| e.visits > 0) {
                e.value()
            } else {
                let remaining = s.depth - depth;
                self.evaluator
                    .evaluate(self.env, &step.state, remaining, s.gamma, rng)?
            };
            let mut child = Node::vacant(step.state);
            child.action = action as u8;
            child.reward = step.reward as f32;
            if step.terminated {
                child.flags = TERMINAL;
            }
            match tree.push(node, stats.tail, child) {
                Some(index) => {
                    path[len] = (index, step.reward);
                    len += 1;
                    leaf = rest;
                }
                None => leaf = step.reward + s.gamma * rest,
            }
            break;
        }
        self.backup(tree, &path[..len], leaf);
        Ok(())
    }

    /// Backpropagation along `path` of the return `g` from its last node.
    fn backup(&self, tree: &mut Tree<'_, E::State>, path: &[(u32, f64)], mut g: f64) {
        let bellman = self.settings.backup == Backup::Bellman;
        for &(index, reward) in path.iter().rev() {
            let node = &mut tree.pool[index as usize];
            let leafish = node.first_child == NONE || node.is_terminal();
            node.add_return(g);
            let r = f64::from(node.reward);
            node.reward = (r + (reward - r) / f64::from(node.visits)) as f32;
            // A node shares its value only when it is a whole estimate: the Monte Carlo mean,
            // a leaf's evaluation, or a Bellman max over every action (a max over the actions
            // tried so far underestimates the state and would mislead every other node).
            let mut share = true;
            if bellman && !leafish {
                let n = self.env.num_actions().min(MAX_ACTIONS);
                let stats = self.action_stats(tree, index);
                share = stats.visits[..n].iter().all(|&v| v > 0);
                let best = (0..n)
                    .filter(|&a| stats.visits[a] > 0)
                    .map(|a| stats.values[a])
                    .fold(f64::NEG_INFINITY, f64::max);
                if best > f64::NEG_INFINITY {
                    tree.pool[index as usize].value = best as f32;
                    g = best;
                }
            }
            if share {
                let state = tree.pool[index as usize].state;
                tree.share(&state, g, bellman);
            }
            g = reward + self.settings.gamma * g;
        }
    }
}
