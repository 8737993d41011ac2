//! The linear softmax policy, the linear value function, and what the learners share: step-size
//! schedules, hyperparameter errors and per-episode statistics.
//!
//! Both function approximators are linear over binary features ([`crate::features`]):
//!
//! - policy: π(a | s) ∝ exp(θ_a · x(s)), with θ stored action-major (`θ[a·n + i]` for `n`
//!   features), so the gradient of ln π(a|s) is x(s)·(1[b = a] − π(b|s)) in the block of each
//!   action b;
//! - value: v(s) = w · x(s), whose gradient is x(s).
//!
//! Weights, and everything computed from them (preferences, probabilities, TD errors, step
//! sizes), are `f32`: a table of weights is what a microcontroller has to hold, single
//! precision is far finer than the noise of a stochastic-gradient step, and a Cortex-M4F's FPU
//! computes in `f32` only (`f64` is a software routine there, several times slower). The
//! hyperparameters stay `f64` in the configs and are rounded once when a learner is built or an
//! episode begins. The softmax subtracts the largest preference, so it stays finite even where
//! a sum of extreme weights overflows to ±∞, and updates saturate at ±`f32::MAX` instead of
//! becoming infinite, so finite inputs never produce NaN.
//!
//! Weight storage is anything that is `AsRef<[f32]>` (and `AsMut` to learn): a slice the caller
//! owns, a const-generic array, or a `Vec` on a host.

use crate::env::{Cell, EnvId, Environment, Episode, StepError};
use crate::features::{Features, OneHot};
use crate::model::TabularPolicy;
use core::fmt;
use rand_core::RngCore;

/// The most actions a [`SoftmaxPolicy`] supports (every bundled environment has at most 4).
pub const MAX_ACTIONS: usize = 8;

/// Action probabilities or preferences, one per action; entries past the number of actions are 0.
pub type ActionValues = [f32; MAX_ACTIONS];

/// Why a learner or a function approximator refused its settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LearnError {
    /// A step size must be non-negative and finite as an `f32` (the learners step in `f32`).
    StepSize {
        /// Which step size (`"alpha_policy"` or `"alpha_value"`).
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// γ must be in (0, 1].
    Gamma(f64),
    /// λ must be in [0, 1].
    Lambda(f64),
    /// The decay factor of a step schedule must be in (0, 1].
    DecayFactor(f64),
    /// A step schedule must decay every 1 or more episodes.
    DecayEvery,
    /// The entropy coefficient must be non-negative and finite as an `f32`.
    Entropy(f64),
    /// The trace threshold must be non-negative and finite as an `f32`.
    TraceThreshold(f64),
    /// The rate of REINFORCE's running scale of δ must be in [0, 1].
    NormaliseRate(f64),
    /// The clip of REINFORCE's per-state scale must be positive and finite as an `f32`.
    StateScaleClip(f64),
    /// REINFORCE's per-state scale supports at most
    /// [`STATE_SCALE_STATES`](crate::reinforce::STATE_SCALE_STATES) features.
    StateScaleFeatures(usize),
    /// REINFORCE's first-visit policy steps support at most
    /// [`FIRST_VISIT_PAIRS`](crate::reinforce::FIRST_VISIT_PAIRS) state-actions.
    FirstVisitPairs(usize),
    /// The factor of REINFORCE's late sharpening must be at least 1 and finite as an `f32`.
    SharpenFactor(f64),
    /// The number of actions must be 1 to [`MAX_ACTIONS`].
    Actions(usize),
    /// A weight slice does not fit the features and actions.
    WeightLength {
        /// Entries needed.
        expected: usize,
        /// Entries given.
        actual: usize,
    },
}

impl fmt::Display for LearnError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::StepSize { name, value } => write!(
                f,
                "{name} {} is not allowed: {}",
                crate::Shown(value),
                crate::NON_NEGATIVE_F32
            ),
            Self::Gamma(g) => write!(f, "gamma {g} is not allowed: it must be in (0, 1]"),
            Self::Lambda(l) => write!(f, "lambda {l} is not allowed: it must be in [0, 1]"),
            Self::DecayFactor(x) => {
                write!(f, "decay factor {x} is not allowed: it must be in (0, 1]")
            }
            Self::DecayEvery => f.write_str("decay every 0 episodes is not allowed: at least 1"),
            Self::Entropy(x) => write!(
                f,
                "entropy coefficient {} is not allowed: {}",
                crate::Shown(x),
                crate::NON_NEGATIVE_F32
            ),
            Self::TraceThreshold(x) => write!(
                f,
                "trace threshold {} is not allowed: {}",
                crate::Shown(x),
                crate::NON_NEGATIVE_F32
            ),
            Self::NormaliseRate(r) => write!(
                f,
                "normalise rate {r} is not allowed: it must be in [0, 1] (0 turns it off)"
            ),
            Self::StateScaleClip(x) => write!(
                f,
                "state-scale clip {} is not allowed: it must be positive and finite as an f32",
                crate::Shown(x)
            ),
            Self::StateScaleFeatures(n) => write!(
                f,
                "a per-state scale over {n} features is not allowed: at most {}",
                crate::reinforce::STATE_SCALE_STATES
            ),
            Self::FirstVisitPairs(n) => write!(
                f,
                "first-visit policy steps over {n} state-actions are not allowed: at most {}",
                crate::reinforce::FIRST_VISIT_PAIRS
            ),
            Self::SharpenFactor(x) => write!(
                f,
                "sharpen factor {} is not allowed: it must be at least 1 and finite as an f32",
                crate::Shown(x)
            ),
            Self::Actions(n) => write!(
                f,
                "{n} actions is not allowed: it must be 1 to {MAX_ACTIONS}"
            ),
            Self::WeightLength { expected, actual } => write!(
                f,
                "the weight slice has {actual} entries; the features and actions need {expected}"
            ),
        }
    }
}

impl core::error::Error for LearnError {}

/// How a step size changes over episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// The same step size in every episode.
    Constant,
    /// The study's step decay: multiply by `factor` after every `every` episodes, so episode
    /// `k` (from 0) uses α·factor^⌊k/every⌋.
    StepDecay {
        /// Multiplier, in (0, 1].
        factor: f64,
        /// Episodes between decays, at least 1.
        every: u32,
    },
}

impl Schedule {
    /// The multiplier of the base step size in episode `episode` (from 0).
    ///
    /// ```
    /// use tinyrl::policy::Schedule;
    /// let s = Schedule::StepDecay { factor: 0.5, every: 10 };
    /// assert_eq!(s.multiplier(9), 1.0);
    /// assert_eq!(s.multiplier(25), 0.25);
    /// assert_eq!(Schedule::Constant.multiplier(1000), 1.0);
    /// ```
    pub fn multiplier(self, episode: u32) -> f64 {
        match self {
            Self::Constant => 1.0,
            Self::StepDecay { factor, every } => power(factor, episode / every.max(1)),
        }
    }

    /// Checks the schedule's parameters.
    ///
    /// # Errors
    ///
    /// [`LearnError::DecayFactor`] or [`LearnError::DecayEvery`].
    pub fn check(self) -> Result<(), LearnError> {
        match self {
            Self::Constant => Ok(()),
            Self::StepDecay { factor, .. } if !(factor > 0.0 && factor <= 1.0) => {
                Err(LearnError::DecayFactor(factor))
            }
            Self::StepDecay { every: 0, .. } => Err(LearnError::DecayEvery),
            Self::StepDecay { .. } => Ok(()),
        }
    }
}

/// β × 0.5 every 250 episodes: the entropy decay of the grid defaults (β/256 by episode
/// 2000, when training ends).
pub(crate) const HALVE_EVERY_250: Schedule = Schedule::StepDecay {
    factor: 0.5,
    every: 250,
};

/// × 0.5 every 500 episodes (/8 by episode 2000). For AC(λ)'s step sizes on Cat vs Monsters:
/// full steps while it escapes the trap, smaller ones once it only has to hold close moves;
/// and for the one-step Actor-Critic's β there, which needs longer to find the way past the
/// monsters.
pub(crate) const HALVE_EVERY_500: Schedule = Schedule::StepDecay {
    factor: 0.5,
    every: 500,
};

/// Step sizes × 0.5 every 1000 episodes (/2 for the last 1000 of 2000), for the one-step
/// Actor-Critic on Cat vs Monsters, which leaves the trap later than AC(λ).
pub(crate) const HALVE_EVERY_1000: Schedule = Schedule::StepDecay {
    factor: 0.5,
    every: 1000,
};

/// The discount the study used for learning in each environment: 0.95 on the 687-Gridworld
/// (its planning γ is 0.99), 0.925 on Cat vs Monsters, 0.9 on Cliff Walking, 1 on Acrobot.
///
/// ```
/// use tinyrl::env::EnvId;
/// assert_eq!(tinyrl::policy::learning_gamma(EnvId::Gridworld), 0.95);
/// ```
pub const fn learning_gamma(id: EnvId) -> f64 {
    match id {
        EnvId::Gridworld => 0.95,
        EnvId::CatMonsters
        | EnvId::CatMonstersCs687
        | EnvId::CliffWalking
        | EnvId::CliffWalkingTerminal
        | EnvId::Acrobot => id.default_gamma(),
    }
}

/// The hyperparameters every learner shares: discount, the two step sizes, the entropy bonus
/// and their schedules. Each learner's config holds one as `common`, beside what is its own.
///
/// ```
/// use tinyrl::policy::{LearnerConfig, Schedule};
/// let common = LearnerConfig::plain(0.95, 0.1, 0.1);
/// assert_eq!(common.entropy_schedule, Schedule::Constant);
/// assert!(common.check().is_ok());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnerConfig {
    /// Discount γ in (0, 1].
    pub gamma: f64,
    /// Policy (actor) step size α_θ (divided by the number of active features), ≥ 0.
    pub alpha_policy: f64,
    /// Value (baseline or critic) step size α_w (divided by the number of active features),
    /// ≥ 0.
    pub alpha_value: f64,
    /// Entropy regularisation β ≥ 0 (CleanRL's `ent_coef`): the policy step also climbs
    /// β·∇H(π(·|S)), which keeps the policy from turning deterministic before it has found
    /// the goal. 0 is the plain algorithm.
    pub entropy: f64,
    /// How both step sizes change over episodes.
    pub schedule: Schedule,
    /// How β changes over episodes, on top of `schedule`: a step decay lets the policy
    /// explore early and then settle on its greedy choice (a fixed β keeps it soft where two
    /// actions are close, and a soft policy's values can prefer the wrong one).
    pub entropy_schedule: Schedule,
    /// How the actor's steps within an episode are weighted (I in the learners' updates).
    pub actor_weight: ActorWeight,
}

/// How the actor's step at step t of an episode is weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActorWeight {
    /// By I = γ^t (Sutton & Barto §13.3–13.6): the gradient of the start state's value, so
    /// states reached late in an episode are barely trained.
    Discounted,
    /// Every step alike (I = 1), as most practical actor-critics do (Thomas 2014, "Bias in
    /// natural actor-critic algorithms"): not the gradient of the start's value, but every
    /// visited state's policy is trained, which a greedy policy judged in every cell needs.
    Even,
}

impl LearnerConfig {
    /// The plain algorithm: discount γ, step sizes α_θ and α_w, held constant, no entropy
    /// bonus, the actor's steps weighted by γ^t.
    pub const fn plain(gamma: f64, alpha_policy: f64, alpha_value: f64) -> Self {
        Self {
            gamma,
            alpha_policy,
            alpha_value,
            entropy: 0.0,
            schedule: Schedule::Constant,
            entropy_schedule: Schedule::Constant,
            actor_weight: ActorWeight::Discounted,
        }
    }

    /// The defaults tuned for `id`: its learning γ ([`learning_gamma`]), the step sizes with
    /// their schedule, and the entropy bonus β with its schedule. Each learner's `for_env`
    /// picks the numbers. The actor's steps are weighted evenly on both Cliff Walkings, whose
    /// start is mostly reached late in an episode (see
    /// [`ActorCriticConfig::for_env`](crate::actor_critic::ActorCriticConfig::for_env)), and
    /// by γ^t elsewhere.
    pub(crate) const fn tuned(
        id: EnvId,
        (alpha_policy, alpha_value, schedule): (f64, f64, Schedule),
        entropy: f64,
        entropy_schedule: Schedule,
    ) -> Self {
        Self {
            gamma: learning_gamma(id),
            alpha_policy,
            alpha_value,
            entropy,
            schedule,
            entropy_schedule,
            actor_weight: match id {
                EnvId::CliffWalking | EnvId::CliffWalkingTerminal => ActorWeight::Even,
                _ => ActorWeight::Discounted,
            },
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(LearnError::Gamma(self.gamma));
        }
        if !crate::non_negative_f32(self.entropy) {
            return Err(LearnError::Entropy(self.entropy));
        }
        for (name, value) in [
            ("alpha_policy", self.alpha_policy),
            ("alpha_value", self.alpha_value),
        ] {
            if !crate::non_negative_f32(value) {
                return Err(LearnError::StepSize { name, value });
            }
        }
        self.schedule.check()?;
        self.entropy_schedule.check()
    }

    /// The rates of episode `episode` (from 0), rounded once to `f32`.
    pub(crate) fn rates(&self, episode: u32) -> Rates {
        let multiplier = self.schedule.multiplier(episode);
        Rates {
            gamma: self.gamma as f32,
            actor_gamma: match self.actor_weight {
                ActorWeight::Discounted => self.gamma as f32,
                ActorWeight::Even => 1.0,
            },
            alpha_policy: saturate(self.alpha_policy * multiplier),
            alpha_value: saturate(self.alpha_value * multiplier),
            entropy: saturate(self.entropy * self.entropy_schedule.multiplier(episode)),
        }
    }
}

/// A learner's hyperparameters for one episode, in its `f32`: the configs keep `f64` and
/// their schedules change the step sizes only between episodes, so each is rounded once an
/// episode instead of converted at every step (a software routine on a Cortex-M4F).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rates {
    /// γ.
    pub(crate) gamma: f32,
    /// What the actor's weight I is multiplied by after each step: γ, or 1 for
    /// [`ActorWeight::Even`].
    pub(crate) actor_gamma: f32,
    /// α_θ times the schedule's multiplier for the episode.
    pub(crate) alpha_policy: f32,
    /// α_w times the schedule's multiplier for the episode.
    pub(crate) alpha_value: f32,
    /// β times the entropy schedule's multiplier for the episode.
    pub(crate) entropy: f32,
}

/// `base^exponent` by repeated squaring: a whole power needs no `libm::pow`, which would cost a
/// microcontroller about 3 KB of flash.
fn power(mut base: f64, mut exponent: u32) -> f64 {
    let mut result = 1.0;
    while exponent > 0 {
        if exponent & 1 == 1 {
            result *= base;
        }
        base *= base;
        exponent >>= 1;
    }
    result
}

/// What one training episode did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    /// The undiscounted sum of rewards.
    pub total_reward: f64,
    /// Steps taken.
    pub length: u32,
    /// Mean over the updates of the policy surrogate loss −I·δ·ln π(A|S), whose gradient is
    /// the negative of the policy update direction.
    pub policy_loss: f64,
    /// Mean over the updates of the value loss δ²/2.
    pub value_loss: f64,
    /// The episode ended by its time limit (or a full buffer) rather than in a terminal state.
    pub truncated: bool,
    /// Learner-specific capacity events: REINFORCE's buffer filled up and cut the episode
    /// short (1), or AC(λ) evicted this many trace entries to make room. 0 means none.
    pub overflow: u32,
}

/// Clamps an update's scale into the finite range, so `scale × gradient` (gradient in
/// [−2·MAX_ACTIVE, 2·MAX_ACTIVE]) can never be infinite or NaN.
pub(crate) fn finite_scale(x: f32) -> f32 {
    const LIMIT: f32 = 1e36;
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-LIMIT, LIMIT)
    }
}

/// The policy surrogate loss −scale·ln p of one update (p floored at the smallest positive
/// `f32`, so the loss stays finite).
pub(crate) fn policy_loss(scale: f32, p: f32) -> f32 {
    -scale * libm::logf(p.max(f32::MIN_POSITIVE))
}

/// `x` in the learners' `f32`, saturating at ±`f32::MAX`, so a finite reward or step size stays
/// finite (NaN stays NaN).
pub(crate) fn saturate(x: f64) -> f32 {
    const MAX: f64 = f32::MAX as f64;
    x.clamp(-MAX, MAX) as f32
}

/// `w += delta`, saturating at ±`f32::MAX`.
pub(crate) fn nudge(w: &mut f32, delta: f32) {
    let sum = *w + delta;
    // The common case first; NaN fails every comparison and leaves w alone.
    if sum.is_finite() {
        *w = sum;
    } else if sum > 0.0 {
        *w = f32::MAX;
    } else if sum < 0.0 {
        *w = -f32::MAX;
    }
}

/// A linear softmax policy over binary features: π(a | s) ∝ exp(θ_a · x(s)).
///
/// ```
/// use tinyrl::policy::SoftmaxPolicy;
/// let theta = [0.0f32, 1.0, 0.0, 0.0, 0.0, 0.0]; // 2 actions × 3 features
/// let policy = SoftmaxPolicy::new(&theta[..], 2)?;
/// let p = policy.probabilities(&[1]);
/// assert!((p[0] + p[1] - 1.0).abs() < 1e-6);
/// assert!(p[0] > p[1]);
/// assert_eq!(policy.greedy(&[1]), 0);
/// # Ok::<(), tinyrl::policy::LearnError>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct SoftmaxPolicy<W> {
    theta: W,
    actions: usize,
    features: usize,
}

impl<W: AsRef<[f32]>> SoftmaxPolicy<W> {
    /// A policy over `actions` actions with weights `theta` (`actions × features` entries,
    /// action-major).
    ///
    /// # Errors
    ///
    /// [`LearnError::Actions`] for 0 or more than [`MAX_ACTIONS`] actions,
    /// [`LearnError::WeightLength`] when `theta`'s length is not a multiple of `actions`.
    pub fn new(theta: W, actions: usize) -> Result<Self, LearnError> {
        if actions == 0 || actions > MAX_ACTIONS {
            return Err(LearnError::Actions(actions));
        }
        let len = theta.as_ref().len();
        if len % actions != 0 {
            return Err(LearnError::WeightLength {
                expected: (len / actions + 1) * actions,
                actual: len,
            });
        }
        Ok(Self {
            theta,
            actions,
            features: len / actions,
        })
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.actions
    }

    /// Number of features per action.
    pub fn num_features(&self) -> usize {
        self.features
    }

    /// The weights, action-major.
    pub fn weights(&self) -> &[f32] {
        self.theta.as_ref()
    }

    /// The preferences θ_a · x for every action. Indices out of range contribute nothing.
    pub fn preferences(&self, active: &[u32]) -> ActionValues {
        let theta = self.theta.as_ref();
        let mut h = [0.0; MAX_ACTIONS];
        for (a, slot) in h.iter_mut().enumerate().take(self.actions) {
            let block = &theta[a * self.features..(a + 1) * self.features];
            for &i in active {
                if let Some(&w) = block.get(i as usize) {
                    *slot += w;
                }
            }
        }
        h
    }

    /// π(· | x): finite, non-negative and summing to 1 for any weights (the largest
    /// preference is subtracted before exponentiating).
    pub fn probabilities(&self, active: &[u32]) -> ActionValues {
        softmax(&self.preferences(active), self.actions)
    }

    /// Draws an action from π(· | x) (one `next_u64`).
    pub fn sample<R: RngCore + ?Sized>(&self, active: &[u32], rng: &mut R) -> usize {
        sample(&self.probabilities(active), self.actions, rng)
    }

    /// The most preferred action (the lowest index among ties).
    pub fn greedy(&self, active: &[u32]) -> usize {
        argmax(&self.preferences(active)[..self.actions])
    }
}

impl<W: AsRef<[f32]> + AsMut<[f32]>> SoftmaxPolicy<W> {
    /// θ ← θ + scale · ∇ ln π(action | x), given `probabilities` = π(· | x).
    pub fn step(
        &mut self,
        active: &[u32],
        action: usize,
        probabilities: &ActionValues,
        scale: f32,
    ) {
        let scale = finite_scale(scale);
        let features = self.features;
        let theta = self.theta.as_mut();
        for (b, &p) in probabilities.iter().enumerate().take(self.actions) {
            let indicator = if b == action { 1.0 } else { 0.0 };
            let delta = scale * (indicator - p);
            let block = &mut theta[b * features..(b + 1) * features];
            for &i in active {
                if let Some(w) = block.get_mut(i as usize) {
                    nudge(w, delta);
                }
            }
        }
    }

    /// θ ← θ + scale · ∇H(π(· | x)), the gradient of the policy's entropy, given
    /// `probabilities` = π(· | x): ∂H/∂h_b = −π_b·(ln π_b + H).
    pub fn entropy_step(&mut self, active: &[u32], probabilities: &ActionValues, scale: f32) {
        let scale = finite_scale(scale);
        let features = self.features;
        let actions = self.actions;
        let log = |p: f32| libm::logf(p.max(f32::MIN_POSITIVE));
        let entropy: f32 = -probabilities[..actions]
            .iter()
            .map(|&p| p * log(p))
            .sum::<f32>();
        let theta = self.theta.as_mut();
        for (b, &p) in probabilities.iter().enumerate().take(actions) {
            let delta = scale * (-p * (log(p) + entropy));
            let block = &mut theta[b * features..(b + 1) * features];
            for &i in active {
                if let Some(w) = block.get_mut(i as usize) {
                    nudge(w, delta);
                }
            }
        }
    }

    /// Mutable access to the weights (for trace updates).
    pub(crate) fn weights_mut(&mut self) -> &mut [f32] {
        self.theta.as_mut()
    }
}

impl<W: AsRef<[f32]>> SoftmaxPolicy<W> {
    /// A read-only view of the same policy.
    pub fn view(&self) -> SoftmaxPolicy<&[f32]> {
        SoftmaxPolicy {
            theta: self.theta.as_ref(),
            actions: self.actions,
            features: self.features,
        }
    }
}

/// Softmax of the first `n` preferences with max-subtraction: finite and summing to 1 for any
/// finite or infinite input (NaN preferences count as −∞; if all are, the result is uniform).
pub fn softmax(preferences: &ActionValues, n: usize) -> ActionValues {
    let n = n.clamp(1, MAX_ACTIONS);
    let max = preferences[..n]
        .iter()
        .copied()
        .filter(|h| !h.is_nan())
        .fold(f32::NEG_INFINITY, f32::max);
    let mut p = [0.0; MAX_ACTIONS];
    if max.is_infinite() {
        // All −∞/NaN: uniform. Some +∞: uniform over those.
        let hits = |h: f32| if max == f32::INFINITY { h == max } else { true };
        let count = preferences[..n].iter().filter(|&&h| hits(h)).count().max(1);
        for (slot, &h) in p.iter_mut().zip(&preferences[..n]) {
            *slot = if hits(h) { 1.0 / count as f32 } else { 0.0 };
        }
        return p;
    }
    let mut total = 0.0;
    for (slot, &h) in p.iter_mut().zip(&preferences[..n]) {
        *slot = if h.is_nan() { 0.0 } else { libm::expf(h - max) };
        total += *slot;
    }
    // total ≥ 1: the maximum contributes exp(0).
    for slot in &mut p[..n] {
        *slot /= total;
    }
    p
}

/// Draws an index from the first `n` probabilities (one `next_u64`); falls back to the last
/// index with positive probability on rounding.
fn sample<R: RngCore + ?Sized>(p: &ActionValues, n: usize, rng: &mut R) -> usize {
    crate::rng::categorical(rng, &p[..n.min(MAX_ACTIONS)]).unwrap_or(0)
}

/// The index of the largest value, the lowest among ties; NaN never wins.
fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] || values[best].is_nan() {
            best = i;
        }
    }
    best
}

/// A linear value function over binary features: v(s) = w · x(s).
///
/// ```
/// use tinyrl::policy::LinearValue;
/// let mut w = [0.0f32; 4];
/// let mut v = LinearValue::new(&mut w[..]);
/// v.step(&[1, 3], 0.5);
/// assert_eq!(v.value(&[1, 3]), 1.0);
/// assert_eq!(v.value(&[0]), 0.0);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct LinearValue<W> {
    w: W,
}

impl<W: AsRef<[f32]>> LinearValue<W> {
    /// A value function with weights `w`, one per feature.
    pub fn new(w: W) -> Self {
        Self { w }
    }

    /// Number of features.
    pub fn num_features(&self) -> usize {
        self.w.as_ref().len()
    }

    /// The weights.
    pub fn weights(&self) -> &[f32] {
        self.w.as_ref()
    }

    /// w · x. Indices out of range contribute nothing.
    pub fn value(&self, active: &[u32]) -> f32 {
        let w = self.w.as_ref();
        active.iter().filter_map(|&i| w.get(i as usize)).sum()
    }
}

impl<W: AsRef<[f32]> + AsMut<[f32]>> LinearValue<W> {
    /// w ← w + scale · ∇v(x), i.e. `scale` added to each active weight.
    pub fn step(&mut self, active: &[u32], scale: f32) {
        let scale = finite_scale(scale);
        let w = self.w.as_mut();
        for &i in active {
            if let Some(x) = w.get_mut(i as usize) {
                nudge(x, scale);
            }
        }
    }

    /// Mutable access to the weights (for trace updates).
    pub(crate) fn weights_mut(&mut self) -> &mut [f32] {
        self.w.as_mut()
    }
}

impl<W: AsRef<[f32]>> LinearValue<W> {
    /// A read-only view of the same value function.
    pub fn view(&self) -> LinearValue<&[f32]> {
        LinearValue { w: self.w.as_ref() }
    }
}

/// A learner's policy and value function over borrowed weights.
pub(crate) type LinearPair<'w> = (SoftmaxPolicy<&'w mut [f32]>, LinearValue<&'w mut [f32]>);

/// Builds the policy and value function of a learner over `num_features` features and
/// `actions` actions from caller-owned weights, checking their lengths.
pub(crate) fn linear_pair<'w>(
    num_features: usize,
    actions: usize,
    theta: &'w mut [f32],
    w: &'w mut [f32],
) -> Result<LinearPair<'w>, LearnError> {
    let expected = num_features.saturating_mul(actions);
    if theta.len() != expected {
        return Err(LearnError::WeightLength {
            expected,
            actual: theta.len(),
        });
    }
    if w.len() != num_features {
        return Err(LearnError::WeightLength {
            expected: num_features,
            actual: w.len(),
        });
    }
    Ok((SoftmaxPolicy::new(theta, actions)?, LinearValue::new(w)))
}

/// A policy-gradient learner that trains a [`SoftmaxPolicy`] and a [`LinearValue`] one
/// episode at a time; implemented by [`crate::reinforce::Reinforce`],
/// [`crate::actor_critic::ActorCritic`] and [`crate::actor_critic::ActorCriticLambda`], so a
/// driver can run any of them.
pub trait Learner<E: Environment>: Linear {
    /// Runs one episode from the environment's start distribution, learning as it goes, and
    /// reports what happened.
    ///
    /// # Errors
    ///
    /// Any [`StepError`] of the environment (none for a well-formed setup).
    fn train_episode<R: RngCore + ?Sized>(
        &mut self,
        env: &E,
        rng: &mut R,
    ) -> Result<EpisodeStats, StepError>;
}

/// What a linear learner has learned: its policy and its value function.
pub trait Linear {
    /// The policy learned so far.
    fn policy(&self) -> SoftmaxPolicy<&[f32]>;

    /// The value function learned so far.
    fn value(&self) -> LinearValue<&[f32]>;
}

/// How to act with a learned policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Sample from π.
    Stochastic,
    /// Take the most preferred action.
    Greedy,
}

/// Runs one episode of `policy` on `env` (no learning) and returns its undiscounted return.
///
/// # Errors
///
/// Any [`StepError`] of the environment (none for a well-formed setup).
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::policy::{episode_return, Mode, SoftmaxPolicy};
/// let theta = [0.0f32; 4 * 23];
/// let policy = SoftmaxPolicy::new(&theta[..], 4)?;
/// let mut rng = tinyrl::rng::seeded(1);
/// let g = episode_return(&GRIDWORLD, &OneHot::new(&GRIDWORLD), &policy, Mode::Stochastic, &mut rng)?;
/// assert!(g.is_finite());
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
pub fn episode_return<E, F, W, R>(
    env: &E,
    features: &F,
    policy: &SoftmaxPolicy<W>,
    mode: Mode,
    rng: &mut R,
) -> Result<f64, StepError>
where
    E: Environment,
    F: Features<E::State>,
    W: AsRef<[f32]>,
    R: RngCore + ?Sized,
{
    let mut episode = Episode::start(env, rng);
    let mut total = 0.0;
    while !episode.is_over() {
        let x = features.active(&episode.state());
        let action = match mode {
            Mode::Stochastic => policy.sample(&x, rng),
            Mode::Greedy => policy.greedy(&x),
        };
        total += episode.step(action, rng)?.reward;
    }
    Ok(total)
}

/// A softmax policy over one-hot grid features seen as a [`TabularPolicy`], so
/// [`crate::model::evaluate_policy`] gives its exact value. With [`Mode::Greedy`] it is the
/// deterministic greedy policy.
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::model::{evaluate_policy, TabularModel, Tolerance};
/// use tinyrl::policy::{GridPolicy, Mode, SoftmaxPolicy};
/// let theta = [0.0f32; 4 * 23];
/// let policy = SoftmaxPolicy::new(&theta[..], 4)?;
/// let tabular = GridPolicy::new(OneHot::new(&GRIDWORLD), &policy, Mode::Stochastic);
/// let mut v = [0.0; 23];
/// evaluate_policy(&GRIDWORLD, 0.95, &tabular, Tolerance::default(), &mut v)?;
/// assert!(v[GRIDWORLD.start_index()].is_finite());
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct GridPolicy<'p, 'g, W> {
    features: OneHot<'g>,
    policy: &'p SoftmaxPolicy<W>,
    mode: Mode,
}

impl<'p, 'g, W: AsRef<[f32]>> GridPolicy<'p, 'g, W> {
    /// `policy` over `features`' grid, acting by `mode`.
    pub fn new(features: OneHot<'g>, policy: &'p SoftmaxPolicy<W>, mode: Mode) -> Self {
        Self {
            features,
            policy,
            mode,
        }
    }

    /// The action taken in `cell` by the greedy policy; `None` for a cell that is not a
    /// non-terminal state.
    pub fn greedy_action(&self, cell: Cell) -> Option<usize> {
        let grid = self.features.grid();
        let state = grid.index_of(cell)?;
        if crate::model::TabularModel::is_terminal_index(grid, state) {
            return None;
        }
        Some(self.policy.greedy(&self.features.active(&cell)))
    }

    /// Writes the greedy action of every state into `actions` (one entry per state; terminal
    /// states get 0), as a [`crate::model::DeterministicPolicy`] wants them. Entries past the
    /// number of states are left alone.
    pub fn greedy_table(&self, actions: &mut [u8]) {
        let grid = self.features.grid();
        for (state, slot) in actions.iter_mut().enumerate() {
            if let Some(cell) = grid.cell_of(state) {
                *slot = self.greedy_action(cell).unwrap_or(0) as u8;
            }
        }
    }
}

impl<W: AsRef<[f32]>> TabularPolicy for GridPolicy<'_, '_, W> {
    fn probability(&self, state: usize, action: usize) -> f64 {
        let Some(cell) = self.features.grid().cell_of(state) else {
            return 0.0;
        };
        if action >= self.policy.num_actions() {
            return 0.0;
        }
        let x = self.features.active(&cell);
        match self.mode {
            Mode::Stochastic => {
                // The f32 softmax sums to 1 within about 1e-7; exact policy evaluation wants a
                // distribution to f64 precision, so the probabilities are renormalised here.
                let p = self.policy.probabilities(&x);
                let total: f64 = p[..self.policy.num_actions()]
                    .iter()
                    .map(|&q| f64::from(q))
                    .sum();
                f64::from(p[action]) / total
            }
            Mode::Greedy => {
                if self.policy.greedy(&x) == action {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_powers_match_repeated_multiplication() {
        for (base, k) in [(0.99, 100), (0.5, 3), (1.0, 1000), (0.9, 0), (0.3, 1000)] {
            let slow = (0..k).fold(1.0f64, |p, _| p * base);
            let tolerance = 1e-13 * slow.max(f64::MIN_POSITIVE);
            assert!((power(base, k) - slow).abs() <= tolerance, "{base}^{k}");
        }
    }

    #[test]
    fn softmax_survives_extreme_preferences() {
        let mut h = [0.0; MAX_ACTIONS];
        h[..3].copy_from_slice(&[3e38, -3e38, 3e38]);
        let p = softmax(&h, 3);
        assert_eq!(&p[..3], &[0.5, 0.0, 0.5]);
        h[..3].copy_from_slice(&[f32::INFINITY, 0.0, f32::NAN]);
        let p = softmax(&h, 3);
        assert_eq!(&p[..3], &[1.0, 0.0, 0.0]);
        h[..3].copy_from_slice(&[f32::NAN; 3]);
        let p = softmax(&h, 3);
        assert!((p[..3].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn the_policy_step_follows_the_log_likelihood_gradient() {
        let mut theta = [0.0f32; 6];
        let mut policy = SoftmaxPolicy::new(&mut theta[..], 2).unwrap();
        let before = policy.probabilities(&[2])[1];
        let p = policy.probabilities(&[2]);
        policy.step(&[2], 1, &p, 0.5);
        assert!(policy.probabilities(&[2])[1] > before);
        assert_eq!(policy.weights(), &[0.0, 0.0, -0.25, 0.0, 0.0, 0.25]);
    }

    #[test]
    fn saturating_updates_stay_finite() {
        let mut w = [f32::MAX; 2];
        let mut v = LinearValue::new(&mut w[..]);
        v.step(&[0, 1], f32::MAX);
        assert_eq!(v.weights(), &[f32::MAX; 2]);
        v.step(&[0], f32::NAN);
        assert_eq!(v.weights()[0], f32::MAX);
    }
}
