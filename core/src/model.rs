//! Exact tabular models, value iteration and exact policy evaluation, in `f64`.
//!
//! These are the ground truth: every policy the planners and learners produce is judged by its
//! exact value under the model, not only by noisy episodes. Value storage is a caller-owned
//! slice with one entry per state.

use crate::env::StepError;
use core::fmt;

/// The most outcomes one (state, action) pair may have in a [`TabularModel`].
pub const MAX_OUTCOMES: usize = 4;

/// One possible result of taking an action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Its probability.
    pub probability: f64,
    /// Index of the state entered.
    pub next: usize,
    /// The reward paid.
    pub reward: f64,
    /// Whether the state entered is terminal (nothing is bootstrapped from it).
    pub terminal: bool,
}

/// The outcomes of one (state, action) pair; their probabilities sum to 1.
pub type Outcomes = heapless::Vec<Transition, MAX_OUTCOMES>;

/// A finite MDP with known transition probabilities.
///
/// States are `0..num_states()`, actions `0..num_actions()` in every state. A terminal state
/// has no outcomes (its value is 0).
pub trait TabularModel {
    /// Number of states.
    fn num_states(&self) -> usize;
    /// Number of actions.
    fn num_actions(&self) -> usize;
    /// Index of the state episodes start in.
    fn start_index(&self) -> usize;
    /// Whether state `state` is terminal.
    fn is_terminal_index(&self, state: usize) -> bool;
    /// Every outcome of taking `action` in `state`; empty for a terminal state.
    ///
    /// # Errors
    ///
    /// [`StepError::InvalidState`] or [`StepError::InvalidAction`] for indices out of range.
    fn transitions(&self, state: usize, action: usize) -> Result<Outcomes, StepError>;
}

/// Why a solver refused to run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SolveError {
    /// γ must be in (0, 1].
    Gamma(f64),
    /// The tolerance must be positive and finite.
    Tolerance(f64),
    /// The value slice must have one entry per state.
    Length {
        /// Entries the model needs.
        expected: usize,
        /// Entries given.
        actual: usize,
    },
    /// The policy's probabilities in this state are negative or do not sum to 1.
    Policy(usize),
    /// The model refused an index it announced.
    Model(StepError),
    /// At γ = 1 a step that does not end the episode pays this positive reward, so returns
    /// have no finite upper bound.
    Unbounded(f64),
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Gamma(g) => write!(f, "gamma {g} is not allowed: it must be in (0, 1]"),
            Self::Tolerance(t) => {
                write!(
                    f,
                    "tolerance {t} is not allowed: it must be positive and finite"
                )
            }
            Self::Length { expected, actual } => {
                write!(
                    f,
                    "the value slice has {actual} entries; the model has {expected} states"
                )
            }
            Self::Policy(s) => {
                write!(
                    f,
                    "the policy's probabilities in state {s} do not form a distribution"
                )
            }
            Self::Model(e) => write!(f, "the model failed: {e}"),
            Self::Unbounded(b) => write!(
                f,
                "returns are unbounded: at gamma 1 a step that does not end the episode pays {b} > 0"
            ),
        }
    }
}

impl core::error::Error for SolveError {}

impl From<StepError> for SolveError {
    fn from(e: StepError) -> Self {
        Self::Model(e)
    }
}

/// When an iterative solver stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Target accuracy: for γ < 1 the solver stops once the values are provably within `tol`
    /// of the fixed point (the last sweep changed nothing by more than `tol·(1−γ)/γ`). For
    /// γ = 1 there is no such bound, and it stops when a sweep changes nothing by more than
    /// `tol`.
    pub tol: f64,
    /// Sweeps after which the solver gives up and reports that it did not converge.
    pub max_iterations: u32,
}

impl Default for Tolerance {
    /// `tol = 1e-12`, at most 100 000 sweeps.
    fn default() -> Self {
        Self {
            tol: 1e-12,
            max_iterations: 100_000,
        }
    }
}

/// How an iterative solve ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Convergence {
    /// Sweeps performed.
    pub iterations: u32,
    /// Whether the stopping rule of [`Tolerance`] was met within the sweep cap.
    pub converged: bool,
    /// The largest change in the last sweep.
    pub residual: f64,
}

/// A policy over a tabular model: the probability of each action in each state.
///
/// Implemented for closures `Fn(state, action) -> f64`, for [`DeterministicPolicy`] and for
/// [`UniformPolicy`].
pub trait TabularPolicy {
    /// π(action | state).
    fn probability(&self, state: usize, action: usize) -> f64;
}

impl<F: Fn(usize, usize) -> f64> TabularPolicy for F {
    fn probability(&self, state: usize, action: usize) -> f64 {
        self(state, action)
    }
}

/// A deterministic policy: `actions[state]` is the action taken in `state` (terminal states'
/// entries are ignored).
#[derive(Clone, Copy, Debug)]
pub struct DeterministicPolicy<'a>(pub &'a [u8]);

impl TabularPolicy for DeterministicPolicy<'_> {
    fn probability(&self, state: usize, action: usize) -> f64 {
        match self.0.get(state) {
            Some(&a) if usize::from(a) == action => 1.0,
            _ => 0.0,
        }
    }
}

/// The uniformly random policy over `n` actions.
#[derive(Clone, Copy, Debug)]
pub struct UniformPolicy(pub usize);

impl TabularPolicy for UniformPolicy {
    fn probability(&self, _state: usize, action: usize) -> f64 {
        if action < self.0 {
            1.0 / self.0 as f64
        } else {
            0.0
        }
    }
}

fn check<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    tolerance: Tolerance,
    values: &[f64],
) -> Result<(), SolveError> {
    check_gamma(gamma)?;
    if !(tolerance.tol > 0.0 && tolerance.tol.is_finite()) {
        return Err(SolveError::Tolerance(tolerance.tol));
    }
    per_state(model, values.len()).map(|_| ())
}

/// γ must be in (0, 1].
fn check_gamma(gamma: f64) -> Result<(), SolveError> {
    if gamma > 0.0 && gamma <= 1.0 {
        Ok(())
    } else {
        Err(SolveError::Gamma(gamma))
    }
}

/// The model's number of states, if a slice of `len` entries has one per state.
fn per_state<M: TabularModel + ?Sized>(model: &M, len: usize) -> Result<usize, SolveError> {
    let n = model.num_states();
    if len == n {
        Ok(n)
    } else {
        Err(SolveError::Length {
            expected: n,
            actual: len,
        })
    }
}

/// Q(s, a) = Σ p · (r + γ·V(s′)), with V(s′) taken as 0 after a terminal transition.
///
/// # Errors
///
/// [`SolveError::Model`] for a state or action out of range.
pub fn q_value<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    values: &[f64],
    state: usize,
    action: usize,
) -> Result<f64, SolveError> {
    let mut q = 0.0;
    for t in model.transitions(state, action)? {
        let future = if t.terminal {
            0.0
        } else {
            values.get(t.next).copied().unwrap_or(0.0)
        };
        q += t.probability * (t.reward + gamma * future);
    }
    Ok(q)
}

/// Runs Gauss–Seidel sweeps of `backup(state, values)` over the non-terminal states until the
/// stopping rule of `tolerance` holds. Terminal states are set to 0.
fn sweep_until<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    tolerance: Tolerance,
    values: &mut [f64],
    mut backup: impl FnMut(usize, &[f64]) -> Result<f64, SolveError>,
) -> Result<Convergence, SolveError> {
    let threshold = if gamma < 1.0 {
        tolerance.tol * (1.0 - gamma) / gamma
    } else {
        tolerance.tol
    };
    for (s, v) in values.iter_mut().enumerate() {
        if model.is_terminal_index(s) {
            *v = 0.0;
        }
    }
    let mut residual = f64::INFINITY;
    for iteration in 1..=tolerance.max_iterations {
        residual = 0.0;
        for s in 0..values.len() {
            if model.is_terminal_index(s) {
                continue;
            }
            let updated = backup(s, values)?;
            let change = libm::fabs(updated - values[s]);
            if change.is_nan() || change > residual {
                residual = change;
            }
            values[s] = updated;
        }
        if residual <= threshold {
            return Ok(Convergence {
                iterations: iteration,
                converged: true,
                residual,
            });
        }
    }
    Ok(Convergence {
        iterations: tolerance.max_iterations,
        converged: false,
        residual,
    })
}

/// Value iteration: writes V* into `values` (one entry per state; its contents are the
/// starting guess).
///
/// Asking for γ = 1 is allowed: on a model where every policy reaches a terminal state it
/// converges; otherwise the result says it did not.
///
/// # Errors
///
/// [`SolveError`] for γ outside (0, 1], a non-positive tolerance or a slice of the wrong length.
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::model::{value_iteration, TabularModel, Tolerance};
/// let mut v = [0.0; 23];
/// let run = value_iteration(&GRIDWORLD, 0.9, Tolerance::default(), &mut v).unwrap();
/// assert!(run.converged);
/// assert!((v[GRIDWORLD.start_index()] - 4.0187).abs() < 1e-4);
/// assert!(value_iteration(&GRIDWORLD, 1.5, Tolerance::default(), &mut v).is_err());
/// ```
pub fn value_iteration<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    tolerance: Tolerance,
    values: &mut [f64],
) -> Result<Convergence, SolveError> {
    check(model, gamma, tolerance, values)?;
    sweep_until(model, gamma, tolerance, values, |s, v| {
        let mut best = f64::NEG_INFINITY;
        for a in 0..model.num_actions() {
            best = best.max(q_value(model, gamma, v, s, a)?);
        }
        Ok(best)
    })
}

/// Exact policy evaluation: writes V^π into `values` by iterating the Bellman expectation
/// equation (the contents of `values` are the starting guess).
///
/// With γ = 1 and a policy that may never terminate, values diverge and the result says it
/// did not converge.
///
/// # Errors
///
/// As [`value_iteration`], and [`SolveError::Policy`] when π(·|s) is not a distribution in a
/// non-terminal state.
///
/// ```
/// use tinyrl::env::CLIFF_WALKING;
/// use tinyrl::model::{evaluate_policy, TabularModel, Tolerance, UniformPolicy};
/// let mut v = [0.0; 38];
/// evaluate_policy(&CLIFF_WALKING, 0.9, &UniformPolicy(4), Tolerance::default(), &mut v)
///     .unwrap();
/// assert!(v[CLIFF_WALKING.start_index()] < -10.0);
/// ```
pub fn evaluate_policy<M: TabularModel + ?Sized, P: TabularPolicy + ?Sized>(
    model: &M,
    gamma: f64,
    policy: &P,
    tolerance: Tolerance,
    values: &mut [f64],
) -> Result<Convergence, SolveError> {
    check(model, gamma, tolerance, values)?;
    for s in (0..model.num_states()).filter(|&s| !model.is_terminal_index(s)) {
        let mut total = 0.0;
        for a in 0..model.num_actions() {
            let p = policy.probability(s, a);
            if p.is_nan() || p < 0.0 {
                return Err(SolveError::Policy(s));
            }
            total += p;
        }
        let error = libm::fabs(total - 1.0);
        if error.is_nan() || error > 1e-9 {
            return Err(SolveError::Policy(s));
        }
    }
    sweep_until(model, gamma, tolerance, values, |s, v| {
        let mut value = 0.0;
        for a in 0..model.num_actions() {
            let p = policy.probability(s, a);
            if p > 0.0 {
                value += p * q_value(model, gamma, v, s, a)?;
            }
        }
        Ok(value)
    })
}

/// Marks in `reach` the states from which `policy` enters a terminal state with positive
/// probability (terminal states themselves included) and returns how many there are.
///
/// In a finite MDP a policy ends with probability 1 from every state exactly when every state is
/// marked, so this tells a policy that finishes from a policy that loops somewhere — which a
/// discounted value alone does not (looping forever at −1 a step is worth only −1/(1−γ)).
///
/// # Errors
///
/// [`SolveError::Length`] if `reach` has not one entry per state, [`SolveError::Policy`] for a
/// negative or NaN probability, [`SolveError::Model`] if the model refuses an index.
///
/// ```
/// use tinyrl::env::{Action, CLIFF_WALKING};
/// use tinyrl::model::{reaches_terminal, DeterministicPolicy, TabularModel};
/// let n = CLIFF_WALKING.num_states();
/// let mut reach = vec![false; n];
/// // Always "up": the top row bumps its wall forever, and only the goal itself ends.
/// let up = vec![Action::Up as u8; n];
/// assert_eq!(reaches_terminal(&CLIFF_WALKING, &DeterministicPolicy(&up), &mut reach)?, 1);
/// // Uniformly random moves end from everywhere.
/// let uniform = tinyrl::model::UniformPolicy(4);
/// assert_eq!(reaches_terminal(&CLIFF_WALKING, &uniform, &mut reach)?, n);
/// # Ok::<(), tinyrl::model::SolveError>(())
/// ```
pub fn reaches_terminal<M: TabularModel + ?Sized, P: TabularPolicy + ?Sized>(
    model: &M,
    policy: &P,
    reach: &mut [bool],
) -> Result<usize, SolveError> {
    let n = per_state(model, reach.len())?;
    for (s, r) in reach.iter_mut().enumerate() {
        *r = model.is_terminal_index(s);
    }
    // Grow the set until no state joins: at most one sweep per state.
    let mut changed = true;
    while changed {
        changed = false;
        for s in 0..n {
            if reach[s] {
                continue;
            }
            for a in 0..model.num_actions() {
                let p = policy.probability(s, a);
                if p.is_nan() || p < 0.0 {
                    return Err(SolveError::Policy(s));
                }
                if p == 0.0 {
                    continue;
                }
                let outcomes = model.transitions(s, a).map_err(SolveError::Model)?;
                if outcomes.iter().any(|t| {
                    t.probability > 0.0 && (t.terminal || reach.get(t.next) == Some(&true))
                }) {
                    reach[s] = true;
                    changed = true;
                    break;
                }
            }
        }
    }
    Ok(reach.iter().filter(|&&r| r).count())
}

/// Writes into `out` an upper bound U(s) on every return from each state s that is tight in
/// the fewest steps d(s) to a terminal state, and returns how many states reach one (terminal
/// states included).
///
/// d(s) counts steps along outcomes of positive probability, so a slip can only shorten it.
/// With b the largest reward of a step that does not end the episode and g the largest of one
/// that does, an episode that ends at step k ≥ d(s) returns at most
/// b·(1 + γ + … + γ^(k−2)) + γ^(k−1)·g = b/(1−γ) + γ^(k−1)·(g − b/(1−γ)), and one that never
/// ends at most b/(1−γ). So for γ < 1
///
/// U(s) = b/(1−γ) + γ^(d(s)−1)·max(0, g − b/(1−γ)),
///
/// and U(s) = b/(1−γ) where no terminal state is reachable. At γ = 1 (which needs b ≤ 0)
/// U(s) = max(g + (d(s)−1)·b, 0 if b = 0); a state that reaches no terminal state gets 0 if
/// b = 0 and [`f32::MIN`] (no finite return) if b < 0. Terminal states get 0. Unlike one constant
/// bound for every state, a search that values its unexpanded states by U prefers those nearer
/// the goal. Values are computed in `f64`, rounded to `f32` and kept within its finite range.
///
/// # Errors
///
/// [`SolveError::Length`] if `out` has not one entry per state, [`SolveError::Gamma`] for γ
/// outside (0, 1], [`SolveError::Unbounded`] for γ = 1 with b > 0, [`SolveError::Model`] if the
/// model refuses an index.
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::model::{goal_distance_bounds, value_iteration, TabularModel, Tolerance};
/// let (gamma, n) = (0.99, GRIDWORLD.num_states());
/// let mut bound = vec![0.0f32; n];
/// assert_eq!(goal_distance_bounds(&GRIDWORLD, gamma, &mut bound)?, n);
/// let mut v = vec![0.0; n];
/// value_iteration(&GRIDWORLD, gamma, Tolerance::default(), &mut v)?;
/// // Rewards 0 a step and 10 for the goal: U = 10·γ^(d−1), at least V*, and 8 steps from the start.
/// let start = GRIDWORLD.start_index();
/// assert!((f64::from(bound[start]) - 10.0 * 0.99f64.powi(7)).abs() < 1e-5);
/// assert!((0..n).all(|s| f64::from(bound[s]) >= v[s] - 1e-5));
/// assert!(goal_distance_bounds(&GRIDWORLD, gamma, &mut bound[1..]).is_err());
/// # Ok::<(), tinyrl::model::SolveError>(())
/// ```
pub fn goal_distance_bounds<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    out: &mut [f32],
) -> Result<usize, SolveError> {
    let n = per_state(model, out.len())?;
    check_gamma(gamma)?;
    // A step ends the episode if it says so or enters a terminal state (worth 0 either way).
    let ends = |t: &Transition| t.terminal || model.is_terminal_index(t.next);
    let (mut b, mut g) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for s in (0..n).filter(|&s| !model.is_terminal_index(s)) {
        for a in 0..model.num_actions() {
            for t in model
                .transitions(s, a)?
                .iter()
                .filter(|t| t.probability > 0.0)
            {
                if ends(t) {
                    g = g.max(t.reward);
                } else {
                    b = b.max(t.reward);
                }
            }
        }
    }
    if gamma == 1.0 && b > 0.0 {
        return Err(SolveError::Unbounded(b));
    }
    // Distances in `out`, by relaxation: each sweep settles at least one more distance.
    for (s, d) in out.iter_mut().enumerate() {
        *d = if model.is_terminal_index(s) {
            0.0
        } else {
            f32::INFINITY
        };
    }
    let mut changed = true;
    while changed {
        changed = false;
        for s in (0..n).filter(|&s| !model.is_terminal_index(s)) {
            let mut best = out[s];
            for a in 0..model.num_actions() {
                for t in model
                    .transitions(s, a)?
                    .iter()
                    .filter(|t| t.probability > 0.0)
                {
                    let after = if ends(t) {
                        0.0
                    } else {
                        // A next state out of range has no known way to end.
                        out.get(t.next).copied().unwrap_or(f32::INFINITY)
                    };
                    best = best.min(after + 1.0);
                }
            }
            if best < out[s] {
                out[s] = best;
                changed = true;
            }
        }
    }
    // Every non-terminal step pays at most b: the bound of an episode that never ends.
    let forever = if gamma < 1.0 {
        b / (1.0 - gamma)
    } else if b == 0.0 {
        0.0
    } else {
        f64::NEG_INFINITY
    };
    let mut reaching = 0;
    for u in out.iter_mut() {
        let d = f64::from(*u);
        if d.is_finite() {
            reaching += 1;
        }
        if d == 0.0 {
            continue;
        }
        let ends = if !d.is_finite() {
            f64::NEG_INFINITY
        } else if d == 1.0 {
            g
        } else if gamma < 1.0 {
            forever + libm::pow(gamma, d - 1.0) * (g - forever)
        } else {
            g + (d - 1.0) * b
        };
        *u = (ends.max(forever) as f32).clamp(f32::MIN, f32::MAX);
    }
    Ok(reaching)
}

/// A set of actions (at most 8), as a bit mask; used for optimal actions with ties.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ActionSet(pub u8);

impl ActionSet {
    /// Whether `action` is in the set.
    pub fn contains(self, action: usize) -> bool {
        action < 8 && self.0 & (1 << action) != 0
    }

    /// The lowest action in the set.
    pub fn first(self) -> Option<usize> {
        (self.0 != 0).then(|| self.0.trailing_zeros() as usize)
    }

    /// The actions in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..8).filter(move |&a| self.contains(a))
    }

    /// Whether the set is empty (as for a terminal state).
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// The actions whose Q-value under `values` is within `tie` of the best in `state` — the
/// optimal actions when `values` is V*. Empty for a terminal state. Models with more than 8
/// actions only report among the first 8.
///
/// # Errors
///
/// [`SolveError::Model`] for a state out of range.
///
/// ```
/// use tinyrl::env::{Cell, CLIFF_WALKING};
/// use tinyrl::model::{greedy_actions, value_iteration, TabularModel, Tolerance};
/// let mut v = [0.0; 38];
/// value_iteration(&CLIFF_WALKING, 0.9, Tolerance::default(), &mut v).unwrap();
/// let start = CLIFF_WALKING.start_index();
/// let best = greedy_actions(&CLIFF_WALKING, 0.9, &v, start, 1e-9).unwrap();
/// assert_eq!(best.iter().collect::<Vec<_>>(), [0]); // up, away from the cliff
/// ```
pub fn greedy_actions<M: TabularModel + ?Sized>(
    model: &M,
    gamma: f64,
    values: &[f64],
    state: usize,
    tie: f64,
) -> Result<ActionSet, SolveError> {
    if model.is_terminal_index(state) {
        return Ok(ActionSet(0));
    }
    let actions = model.num_actions().min(8);
    let mut q = [0.0; 8];
    for (a, slot) in q.iter_mut().enumerate().take(actions) {
        *slot = q_value(model, gamma, values, state, a)?;
    }
    let best = q[..actions]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut set = 0u8;
    for (a, &value) in q[..actions].iter().enumerate() {
        if value >= best - tie {
            set |= 1 << a;
        }
    }
    Ok(ActionSet(set))
}
