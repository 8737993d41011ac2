//! Actor-Critic over linear features: one-step (Sutton & Barto §13.5; the study's
//! Algorithm 3) and with eligibility traces (§13.6).
//!
//! **One-step**, per step S, A, R, S′:
//!
//! ```text
//! δ ← R + γ·v(S′) − v(S)          (v(S′) = 0 if S′ is terminal; kept on truncation)
//! w ← w + (α_w / n) · δ · ∇v(S)
//! θ ← θ + (α_θ / n) · I · (δ · ∇ln π(A | S) + β · ∇H(π(· | S)))
//! I ← γ·I                         (I = 1 at the start of every episode)
//! ```
//!
//! With [`ActorWeight::Even`](crate::policy::ActorWeight::Even), I stays 1.
//!
//! **With traces**, the gradients are accumulated first:
//!
//! ```text
//! z_w ← γλ·z_w + ∇v(S)
//! z_θ ← γλ·z_θ + I·∇ln π(A | S)
//! w ← w + (α_w / n) · δ · z_w
//! θ ← θ + (α_θ / n) · (δ · z_θ + I · β · ∇H(π(· | S)))
//! ```
//!
//! The traces are **sparse**: a bounded list ([`Traces`]) of the features whose trace is still
//! above a threshold, each with its critic entry and one actor entry per action. A step costs
//! the length of that list, not a sweep of the table, so AC(λ) runs at about the speed of
//! one-step AC. Entries that decay below the threshold are dropped; when the list is full the
//! smallest entry is evicted and the episode's statistics count it.
//!
//! n is the number of active features of S, so the step sizes mean the same for one-hot and
//! tile-coded features.

use crate::env::{EnvId, Environment, Episode, StepError};
use crate::features::{Active, Features, MAX_ACTIVE};
use crate::policy::{
    ActionValues, EpisodeStats, HALVE_EVERY_250, HALVE_EVERY_500, HALVE_EVERY_1000, LearnError,
    Learner, LearnerConfig, Linear, LinearValue, MAX_ACTIONS, Rates, Schedule, SoftmaxPolicy,
    finite_scale, linear_pair, nudge, policy_loss, saturate,
};
use rand_core::RngCore;

/// How a transition ended the episode, which decides whether to bootstrap from v(S′).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// S′ is an ordinary state; the episode goes on.
    Continues,
    /// S′ is terminal: its value is 0, nothing is bootstrapped.
    Terminated,
    /// The time limit cut the episode in S′: it still has a future, so v(S′) is bootstrapped.
    Truncated,
}

/// Hyperparameters of the one-step [`ActorCritic`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorCriticConfig {
    /// What every learner has: γ, step sizes (α_w for the critic), entropy, schedules.
    pub common: LearnerConfig,
}

impl ActorCriticConfig {
    /// Tuned defaults for each bundled environment (γ from [`learning_gamma`](crate::policy::learning_gamma); features as
    /// for [`crate::reinforce::ReinforceConfig::for_env`]).
    ///
    /// | environment | α_θ | α_w | β (entropy) | β decay | step sizes | actor steps |
    /// |---|---|---|---|---|---|---|
    /// | gridworld | 0.3 | 0.2 | 0.3 | × 0.5 every 250 episodes | constant | × γ^t |
    /// | cat-monsters | 0.07 | 0.1 | 1 | × 0.5 every 500 episodes | × 0.5 every 1000 episodes | × γ^t |
    /// | cliff-walking | 0.1 | 0.3 | 2 | × 0.5 every 250 episodes | constant | even |
    /// | acrobot | 0.03 | 0.3 | 0 | – | constant | × γ^t |
    ///
    /// Why they depart from the textbook (how each was tuned, with its counts:
    /// `docs/notebook.md`, "Learners"):
    ///
    /// - **A large β that decays** (as for [`crate::reinforce::ReinforceConfig::for_env`])
    ///   keeps the policy exploring until it has found the way past the monsters or along the
    ///   cliff, then lets it commit: with a constant β the softmax policy stays soft where two
    ///   moves are close, and under a soft policy the safe move (bumping a wall next to a
    ///   monster, say) can be worth more than the optimal one, so the greedy policy picks it.
    ///   On the gridworld, without entropy, a run could commit early to the worse of two close
    ///   moves next to the start.
    /// - **Cat vs Monsters**: a smaller actor step (0.07) keeps an early run of monster hits
    ///   from pushing a state's policy into a wall-bumping trap. Both step sizes halve after
    ///   1000 episodes, because the runs that ended low had lost a close pair late, by noise:
    ///   at (1,3) beside the monster, moving right (Q* 4.850) slips into the monster 12 % of
    ///   the time, with δ about −10 against about +2 for a safe step, so one hit moves that
    ///   pair's preferences by about 0.3, a hundred times a visit's expected drift; half the
    ///   step averages over twice the episodes. β halves every 500 episodes (not 400), because
    ///   with the halved steps alone a run that left the trap late could settle on waiting at
    ///   (1,3), the better move while the values past the monster are still low.
    /// - **Cliff Walking**: the actor's steps are weighted evenly ([`ActorWeight::Even`]), not
    ///   by I = γ^t. Bumping a wall is worth −1 + γ·v(start), more than v(start) while v(start)
    ///   is below −1/(1 − γ) = −10, as it is under the first episodes' random walk, so the early
    ///   steps raise a bump's preference at the start; and the start, mostly reached
    ///   mid-episode after a fall (which sends the agent back without ending the episode),
    ///   where I is tiny, got too little training to undo it. The greedy policy is judged in
    ///   every cell, so every visit's step should count alike. β 2 keeps the start's
    ///   preferences close through the early episodes.
    ///
    /// [`ActorWeight::Even`]: crate::policy::ActorWeight::Even
    pub const fn for_env(id: EnvId) -> Self {
        const CONSTANT: Schedule = Schedule::Constant;
        let (alpha_policy, alpha_value, entropy, entropy_schedule, schedule) = match id {
            EnvId::Gridworld => (0.3, 0.2, 0.3, HALVE_EVERY_250, CONSTANT),
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => {
                (0.07, 0.1, 1.0, HALVE_EVERY_500, HALVE_EVERY_1000)
            }
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => {
                (0.1, 0.3, 2.0, HALVE_EVERY_250, CONSTANT)
            }
            EnvId::Acrobot => (0.03, 0.3, 0.0, CONSTANT, CONSTANT),
        };
        Self {
            common: LearnerConfig::tuned(
                id,
                (alpha_policy, alpha_value, schedule),
                entropy,
                entropy_schedule,
            ),
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        self.common.check()
    }
}

/// Hyperparameters of [`ActorCriticLambda`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorCriticLambdaConfig {
    /// What every learner has: γ, step sizes (α_w for the critic), entropy, schedules.
    pub common: LearnerConfig,
    /// Trace decay λ in [0, 1], for actor and critic alike.
    pub lambda: f64,
    /// A trace entry whose largest magnitude falls below this is dropped (≥ 0). It bounds the
    /// list at about `tilings · ln(threshold)/ln(γλ)` entries.
    pub trace_threshold: f64,
}

impl ActorCriticLambdaConfig {
    /// Tuned defaults for each bundled environment (γ from [`learning_gamma`](crate::policy::learning_gamma); features as
    /// for [`crate::reinforce::ReinforceConfig::for_env`]; trace threshold 0.01, use with
    /// [`TRACE_CAPACITY`] entries).
    ///
    /// | environment | α_θ | α_w | λ | β (entropy) | β decay | step sizes | actor steps |
    /// |---|---|---|---|---|---|---|---|
    /// | gridworld | 0.3 | 0.2 | 0.5 | 0.3 | × 0.5 every 250 episodes | constant | × γ^t |
    /// | cat-monsters | 0.1 | 0.1 | 0.2 | 1.5 | × 0.5 every 250 episodes | × 0.5 every 500 episodes | × γ^t |
    /// | cliff-walking | 0.05 | 0.3 | 0.3 | 3 | × 0.5 every 250 episodes | constant | even |
    /// | acrobot | 0.1 | 0.4 | 0.8 | 0 | – | constant | × γ^t |
    ///
    /// Why they depart from the textbook (how each was tuned, with its counts:
    /// `docs/notebook.md`, "Learners"):
    ///
    /// - **β decays** for the reason given at [`ActorCriticConfig::for_env`].
    /// - **Cliff Walking**: the actor's steps are weighted evenly (see there), and β starts at
    ///   3. The runs whose greedy policy still looped had not settled the start: their softmax
    ///   policy was still soft there and only slowly leaving the −10 plateau of the early
    ///   episodes, where every cell is worth about as much as bumping forever, so the greedy
    ///   choice could flip to the bump late. A larger β early keeps the policy trying moves
    ///   until it has found the path, and the path it then finds is more often the one beside
    ///   the cliff.
    /// - **Cat vs Monsters**: β halves every 250 episodes, since with 400 a run could drift
    ///   late in cells off the path, and both step sizes halve every 500 episodes. The runs that
    ///   still ended below 0.95·V* had learned the way and then lost a close pair late, by
    ///   noise: at (1,3), beside the monster, moving right (Q* 4.850) against waiting at the
    ///   furniture below (Q* 4.608), or off the path at (0,2)/(0,3). With full steps an unlucky
    ///   stretch of monster hits tips such a pair; smaller late steps let it settle.
    /// - **Acrobot**: the step sizes were tuned with [`crate::features::TileCoder::acrobot`]
    ///   (λ and step decay were flat around them). It learns too slowly for a median ≥ −82
    ///   after 500 episodes on every base seed, and neither a normalised δ, a true online
    ///   TD(λ) critic nor a separate actor λ fixed that. What helps is where the actor starts:
    ///   `tinyrl train` starts every weight of the zero-torque action
    ///   ([`crate::env::ZERO_TORQUE`]) at −0.5, so that action starts at π 0.9 % instead of ⅓
    ///   (see its `--idle-preference`).
    pub const fn for_env(id: EnvId) -> Self {
        const CONSTANT: Schedule = Schedule::Constant;
        let (alpha_policy, alpha_value, lambda, entropy, entropy_schedule, schedule) = match id {
            EnvId::Gridworld => (0.3, 0.2, 0.5, 0.3, HALVE_EVERY_250, CONSTANT),
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => {
                (0.1, 0.1, 0.2, 1.5, HALVE_EVERY_250, HALVE_EVERY_500)
            }
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => {
                (0.05, 0.3, 0.3, 3.0, HALVE_EVERY_250, CONSTANT)
            }
            EnvId::Acrobot => (0.1, 0.4, 0.8, 0.0, CONSTANT, CONSTANT),
        };
        Self {
            common: LearnerConfig::tuned(
                id,
                (alpha_policy, alpha_value, schedule),
                entropy,
                entropy_schedule,
            ),
            lambda,
            trace_threshold: 0.01,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        self.common.check()?;
        if !(0.0..=1.0).contains(&self.lambda) {
            return Err(LearnError::Lambda(self.lambda));
        }
        if !crate::non_negative_f32(self.trace_threshold) {
            return Err(LearnError::TraceThreshold(self.trace_threshold));
        }
        Ok(())
    }
}

/// What the online learners share with the episode loop.
trait Online<S> {
    type F: Features<S>;
    fn features(&self) -> &Self::F;
    /// π(· | x) for the state about to act, after any bookkeeping `x` needs.
    fn prepare(&mut self, x: &Active) -> ActionValues;
    fn num_actions(&self) -> usize;
    fn begin_episode(&mut self);
    /// One learning step; returns (policy loss, value loss) and the evictions it caused.
    fn learn(
        &mut self,
        x: &Active,
        p: &ActionValues,
        action: usize,
        reward: f32,
        x_next: &Active,
        ending: Ending,
    ) -> (f32, f32, u32);
    fn end_episode(&mut self);
    /// Makes the weights exact (an episode stopped by an error).
    fn flush(&mut self) {}
}

/// The episode loop of both online learners.
fn run_online<E, L, R>(learner: &mut L, env: &E, rng: &mut R) -> Result<EpisodeStats, StepError>
where
    E: Environment,
    L: Online<E::State>,
    R: RngCore + ?Sized,
{
    learner.begin_episode();
    let mut stats = EpisodeStats::default();
    let mut episode = Episode::start(env, rng);
    let mut x = learner.features().active(&episode.state());
    while !episode.is_over() {
        let p = learner.prepare(&x);
        let action = crate::rng::categorical(rng, &p[..learner.num_actions()]).unwrap_or(0);
        let step = match episode.step(action, rng) {
            Ok(step) => step,
            Err(e) => {
                learner.flush();
                return Err(e);
            }
        };
        let x_next = learner.features().active(&step.state);
        let ending = if step.terminated {
            Ending::Terminated
        } else if step.truncated {
            Ending::Truncated
        } else {
            Ending::Continues
        };
        let (policy_loss, value_loss, evicted) =
            learner.learn(&x, &p, action, saturate(step.reward), &x_next, ending);
        stats.total_reward += step.reward;
        stats.length += 1;
        stats.policy_loss += f64::from(policy_loss);
        stats.value_loss += f64::from(value_loss);
        stats.overflow = stats.overflow.saturating_add(evicted);
        stats.truncated = step.truncated;
        x = x_next;
    }
    if stats.length > 0 {
        stats.policy_loss /= f64::from(stats.length);
        stats.value_loss /= f64::from(stats.length);
    }
    learner.end_episode();
    Ok(stats)
}

/// One-step Actor-Critic.
///
/// ```
/// use tinyrl::actor_critic::{ActorCritic, ActorCriticConfig};
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::policy::{Learner, LearnerConfig, Linear};
/// let config = ActorCriticConfig { common: LearnerConfig::plain(0.95, 0.5, 0.5) };
/// let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
/// let mut learner = ActorCritic::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)?;
/// let mut rng = tinyrl::rng::seeded(0);
/// for _ in 0..10 {
///     learner.train_episode(&GRIDWORLD, &mut rng)?;
/// }
/// assert!(learner.value().weights().iter().any(|&w| w != 0.0));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ActorCritic<'w, F> {
    config: ActorCriticConfig,
    features: F,
    policy: SoftmaxPolicy<&'w mut [f32]>,
    value: LinearValue<&'w mut [f32]>,
    episodes: u32,
    /// I = γ^t within the episode.
    discount: f32,
    /// The step sizes and β of the current episode.
    rates: Rates,
}

impl<'w, F> ActorCritic<'w, F> {
    /// A learner for `actions` actions over `features`, training the caller's weights `theta`
    /// (`actions × features.num_features()`, action-major) and `w` (`features.num_features()`).
    ///
    /// # Errors
    ///
    /// [`LearnError`] for a bad hyperparameter or weight slices of the wrong length.
    pub fn new<S>(
        config: ActorCriticConfig,
        features: F,
        actions: usize,
        theta: &'w mut [f32],
        w: &'w mut [f32],
    ) -> Result<Self, LearnError>
    where
        F: Features<S>,
    {
        config.check()?;
        let (policy, value) = linear_pair(features.num_features(), actions, theta, w)?;
        Ok(Self {
            config,
            features,
            policy,
            value,
            episodes: 0,
            discount: 1.0,
            rates: config.common.rates(0),
        })
    }

    /// Starts an episode: I ← 1, and the step sizes of the schedule for this episode.
    pub fn begin_episode(&mut self) {
        self.discount = 1.0;
        self.rates = self.config.common.rates(self.episodes);
    }

    /// One update from the transition `state`, `action`, `reward`, `next`, and returns its
    /// (policy loss, value loss). Call [`Self::begin_episode`] before an episode's first.
    pub fn update<S>(
        &mut self,
        state: &S,
        action: usize,
        reward: f64,
        next: &S,
        ending: Ending,
    ) -> (f64, f64)
    where
        F: Features<S>,
    {
        let x = self.features.active(state);
        let p = self.policy.probabilities(&x);
        let x_next = self.features.active(next);
        let (policy_loss, value_loss, _) =
            Online::<S>::learn(self, &x, &p, action, saturate(reward), &x_next, ending);
        (f64::from(policy_loss), f64::from(value_loss))
    }
}

impl<S, F: Features<S>> Online<S> for ActorCritic<'_, F> {
    type F = F;

    fn features(&self) -> &F {
        &self.features
    }

    fn prepare(&mut self, x: &Active) -> ActionValues {
        self.policy.probabilities(x)
    }

    fn num_actions(&self) -> usize {
        self.policy.num_actions()
    }

    fn begin_episode(&mut self) {
        ActorCritic::begin_episode(self);
    }

    fn learn(
        &mut self,
        x: &Active,
        p: &ActionValues,
        action: usize,
        reward: f32,
        x_next: &Active,
        ending: Ending,
    ) -> (f32, f32, u32) {
        let Rates { gamma, .. } = self.rates;
        let future = match ending {
            Ending::Terminated => 0.0,
            Ending::Continues | Ending::Truncated => self.value.value(x_next),
        };
        // Finite even where f32 overflows (v(S′) of saturated weights), so no ∞·0 follows.
        let delta = finite_scale(reward + gamma * future - self.value.value(x));
        if !x.is_empty() {
            let n = x.len() as f32;
            let alpha_w = self.rates.alpha_value / n;
            let alpha_theta = self.rates.alpha_policy / n;
            self.value.step(x, alpha_w * delta);
            self.policy
                .step(x, action, p, alpha_theta * self.discount * delta);
            if self.rates.entropy > 0.0 {
                let scale = alpha_theta * self.discount * self.rates.entropy;
                self.policy.entropy_step(x, p, scale);
            }
        }
        let losses = (
            policy_loss(self.discount * delta, p[action.min(MAX_ACTIONS - 1)]),
            0.5 * delta * delta,
            0,
        );
        self.discount *= self.rates.actor_gamma;
        losses
    }

    fn end_episode(&mut self) {
        self.episodes = self.episodes.saturating_add(1);
    }
}

impl<F> Linear for ActorCritic<'_, F> {
    fn policy(&self) -> SoftmaxPolicy<&[f32]> {
        self.policy.view()
    }

    fn value(&self) -> LinearValue<&[f32]> {
        self.value.view()
    }
}

impl<E: Environment, F: Features<E::State>> Learner<E> for ActorCritic<'_, F> {
    fn train_episode<R: RngCore + ?Sized>(
        &mut self,
        env: &E,
        rng: &mut R,
    ) -> Result<EpisodeStats, StepError> {
        run_online(self, env, rng)
    }
}

/// A trace capacity that the default settings never fill on the bundled environments
/// (Acrobot with [`crate::features::TileCoder::acrobot`] and the default AC(λ) settings trains
/// without an eviction). Storage: 52 bytes an entry (a [`TraceEntry`], its mark and its index slot).
pub const TRACE_CAPACITY: usize = 1024;

/// One feature's eligibility: its critic trace and one actor trace per action, in units of
/// [`Traces::scale`] (the trace itself is the stored value times the scale).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceEntry {
    /// The feature index.
    pub feature: u32,
    /// z_w of this feature, divided by the scale.
    pub critic: f32,
    /// z_θ of this feature, one per action, divided by the scale.
    pub actor: [f32; MAX_ACTIONS],
}

impl TraceEntry {
    fn magnitude(&self) -> f32 {
        self.actor
            .iter()
            .fold(libm::fabsf(self.critic), |m, &z| m.max(libm::fabsf(z)))
    }
}

/// The scale below which [`Traces`] folds its global decay back into the entries (2⁻⁶: every
/// ⌈6·ln 2 / −ln γλ⌉ steps, 19 at γλ = 0.8). It is small for the sake of `f32`: an entry owes
/// α·ẑ·(A − A₀) with ẑ up to 1/s, and A − A₀ is a difference of sums of up to that many terms,
/// so its rounding error is about 1/s times `f32`'s epsilon relative to the update. At 2⁻⁶
/// that is a few 10⁻⁶; at 2⁻²⁰ (fine in `f64`) it was a tenth and missed the dense traces by
/// 1.6 %.
const MIN_SCALE: f32 = 1.0 / 64.0;

/// No entry in a slot of [`Traces`]' index.
const EMPTY: u32 = u32::MAX;

/// Sparse eligibility traces: at most `N` [`TraceEntry`]s, the features whose trace is not
/// negligible. Every other feature's trace is 0.
///
/// A step must not cost a pass over the list, so the list stores three things lazily:
///
/// - **decay**: the traces are z = s·ẑ with one global scale s; z ← γλ·z is s ← γλ·s, and a
///   gradient g is added as ẑ ← ẑ + g/s. When s falls below 2⁻⁶ it is folded into the
///   entries (s ← 1), and entries below the threshold are dropped then (so they may linger a
///   few steps past the threshold, until the next fold, which only makes the traces more exact);
/// - **weight updates**: w ← w + α·δ·z for every entry is a running sum A ← A + δ·s/n;
///   an entry's weights owe α·ẑ·(A − A₀) since its mark A₀, and are paid when its feature is
///   active (before ẑ changes), at the fold, and at the end of the episode;
/// - **lookup**: an open-addressing index of `N` slots (linear probing) finds a feature's entry in
///   O(1); the list is kept at most ¾ full so probes stay short.
///
/// These change only the rounding: the pending update is added once instead of step by step.
#[derive(Clone, Debug)]
pub struct Traces<const N: usize> {
    entries: heapless::Vec<TraceEntry, N>,
    /// A at each entry's last payment.
    marks: [f32; N],
    /// Slot → position in `entries`, or [`EMPTY`].
    index: [u32; N],
    /// The global decay s.
    scale: f32,
    /// The running sum A of δ·s/n.
    total: f32,
}

impl<const N: usize> Default for Traces<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Traces<N> {
    /// No traces.
    pub const fn new() -> Self {
        Self {
            entries: heapless::Vec::new(),
            marks: [0.0; N],
            index: [EMPTY; N],
            scale: 1.0,
            total: 0.0,
        }
    }

    /// The live entries, in units of [`Self::scale`].
    pub fn entries(&self) -> &[TraceEntry] {
        &self.entries
    }

    /// The global scale s: an entry's trace is s times its stored value.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// The most entries kept (¾ of `N`, rounded up), so the index always has free slots.
    const LIMIT: usize = N - N / 4;

    fn clear(&mut self) {
        self.entries.clear();
        self.index = [EMPTY; N];
        self.scale = 1.0;
        self.total = 0.0;
    }

    /// The first slot to probe for `feature`.
    fn home(feature: u32) -> usize {
        // Fibonacci hashing, then a multiply-shift onto 0..N.
        let h = u64::from(feature.wrapping_mul(0x9E37_79B9));
        ((h * N as u64) >> 32) as usize
    }

    /// The slot holding `feature`, or the empty slot where it would go (`None` if neither
    /// exists, only when `N` is 0).
    fn probe(&self, feature: u32) -> Option<(usize, bool)> {
        let mut slot = Self::home(feature);
        for _ in 0..N {
            let at = self.index[slot];
            if at == EMPTY {
                return Some((slot, false));
            }
            if self.entries.get(at as usize).map(|e| e.feature) == Some(feature) {
                return Some((slot, true));
            }
            slot = if slot + 1 == N { 0 } else { slot + 1 };
        }
        None
    }

    /// The position of `feature`'s entry, if it has one.
    fn find(&self, feature: u32) -> Option<usize> {
        match self.probe(feature)? {
            (slot, true) => Some(self.index[slot] as usize),
            _ => None,
        }
    }

    /// The position of `feature`'s entry, created (at zero, marked now) if need be; `None`
    /// when the list is at its limit.
    fn find_or_insert(&mut self, feature: u32) -> Option<usize> {
        let (slot, found) = self.probe(feature)?;
        if found {
            return Some(self.index[slot] as usize);
        }
        if self.entries.len() >= Self::LIMIT {
            return None;
        }
        let at = self.entries.len();
        self.entries
            .push(TraceEntry {
                feature,
                critic: 0.0,
                actor: [0.0; MAX_ACTIONS],
            })
            .ok()?;
        self.marks[at] = self.total;
        self.index[slot] = at as u32;
        Some(at)
    }

    fn rebuild_index(&mut self) {
        self.index = [EMPTY; N];
        for at in 0..self.entries.len() {
            if let Some((slot, false)) = self.probe(self.entries[at].feature) {
                self.index[slot] = at as u32;
            }
        }
    }

    /// Pays entry `at` what it owes: w_f += α_w·ẑ_w·(A − A₀), θ_bf += α_θ·ẑ_b·(A − A₀).
    fn pay(&mut self, at: usize, weights: Weights<'_>) {
        let (Some(e), Some(mark)) = (self.entries.get(at), self.marks.get_mut(at)) else {
            return;
        };
        let owed = self.total - *mark;
        *mark = self.total;
        if owed == 0.0 {
            return;
        }
        let f = e.feature as usize;
        if let Some(w) = weights.w.get_mut(f) {
            nudge(w, weights.alpha_w * owed * e.critic);
        }
        for (b, &z) in e.actor.iter().enumerate().take(weights.actions) {
            if let Some(theta) = weights.theta.get_mut(b * weights.features + f) {
                nudge(theta, weights.alpha_theta * owed * z);
            }
        }
    }

    /// Pays every entry (after this the weights are exact).
    fn pay_all(&mut self, mut weights: Weights<'_>) {
        for at in 0..self.entries.len() {
            self.pay(at, weights.reborrow());
        }
    }

    /// Folds the scale into the entries (s ← 1, A ← 0), keeping what each owes
    /// (ẑ·(A − A₀) is unchanged with ẑ ← s·ẑ, A₀ ← (A₀ − A)/s), and pays and drops the entries
    /// below `threshold`.
    fn fold(&mut self, mut weights: Weights<'_>, threshold: f32) {
        let scale = self.scale;
        let mut at = 0;
        while at < self.entries.len() {
            let m = self.entries[at].magnitude() * scale;
            if m >= threshold && m > 0.0 {
                // s > 0 here, or m would be 0.
                let e = &mut self.entries[at];
                e.critic *= scale;
                for z in &mut e.actor {
                    *z *= scale;
                }
                self.marks[at] = (self.marks[at] - self.total) / self.scale;
                at += 1;
            } else {
                self.pay(at, weights.reborrow());
                self.entries.swap_remove(at);
                let last = self.entries.len();
                self.marks[at] = self.marks.get(last).copied().unwrap_or(0.0);
            }
        }
        self.scale = 1.0;
        self.total = 0.0;
        self.rebuild_index();
    }

    /// Makes room for `room` new entries: folds, then evicts the smallest entries (paid
    /// first); returns how many were evicted.
    fn make_room(&mut self, mut weights: Weights<'_>, threshold: f32, room: usize) -> u32 {
        if self.entries.len() + room <= Self::LIMIT {
            return 0;
        }
        self.fold(weights.reborrow(), threshold);
        if self.entries.len() + room <= Self::LIMIT {
            return 0;
        }
        // Still too full: the capacity is short for these settings. Evict an eighth more
        // than needed, so the next steps do not fold and evict again at once.
        let target = Self::LIMIT.saturating_sub(room + Self::LIMIT / 8);
        let mut evicted = 0;
        while self.entries.len() > target && !self.entries.is_empty() {
            let smallest = (0..self.entries.len())
                .min_by(|&a, &b| {
                    let (x, y) = (self.entries[a].magnitude(), self.entries[b].magnitude());
                    x.total_cmp(&y)
                })
                .unwrap_or(0);
            self.pay(smallest, weights.reborrow());
            self.entries.swap_remove(smallest);
            let last = self.entries.len();
            self.marks[smallest] = self.marks.get(last).copied().unwrap_or(0.0);
            evicted += 1;
        }
        if evicted > 0 {
            self.rebuild_index();
        }
        evicted
    }
}

/// The weights a trace payment touches, with the step sizes that turn A into updates.
struct Weights<'a> {
    w: &'a mut [f32],
    theta: &'a mut [f32],
    features: usize,
    actions: usize,
    alpha_w: f32,
    alpha_theta: f32,
}

impl Weights<'_> {
    fn reborrow(&mut self) -> Weights<'_> {
        Weights {
            w: self.w,
            theta: self.theta,
            features: self.features,
            actions: self.actions,
            alpha_w: self.alpha_w,
            alpha_theta: self.alpha_theta,
        }
    }
}

/// Actor-Critic with sparse eligibility traces of capacity `N` entries (of which ¾ are used,
/// see [`Traces`]).
///
/// ```
/// use tinyrl::actor_critic::{ActorCriticLambda, ActorCriticLambdaConfig};
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::policy::{Learner, LearnerConfig, Linear};
/// let config = ActorCriticLambdaConfig {
///     common: LearnerConfig::plain(0.95, 0.5, 0.5), lambda: 0.8, trace_threshold: 1e-3,
/// };
/// let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
/// let mut learner = ActorCriticLambda::<_, 64>::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)?;
/// let mut rng = tinyrl::rng::seeded(0);
/// let stats = learner.train_episode(&GRIDWORLD, &mut rng)?;
/// assert_eq!(stats.overflow, 0); // 23 states never fill 48 entries
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ActorCriticLambda<'w, F, const N: usize> {
    config: ActorCriticLambdaConfig,
    features: F,
    policy: SoftmaxPolicy<&'w mut [f32]>,
    value: LinearValue<&'w mut [f32]>,
    traces: Traces<N>,
    /// The entries of the current state's features (from [`Online::prepare`]).
    slots: [Option<u32>; MAX_ACTIVE],
    episodes: u32,
    /// I = γ^t within the episode.
    discount: f32,
    /// The step sizes and β of the current episode.
    rates: Rates,
    /// γλ, the traces' decay per step.
    decay: f32,
    /// The trace threshold.
    threshold: f32,
}

impl<'w, F, const N: usize> ActorCriticLambda<'w, F, N> {
    /// A learner for `actions` actions over `features`, training the caller's weights `theta`
    /// (`actions × features.num_features()`, action-major) and `w` (`features.num_features()`).
    ///
    /// # Errors
    ///
    /// [`LearnError`] for a bad hyperparameter or weight slices of the wrong length.
    pub fn new<S>(
        config: ActorCriticLambdaConfig,
        features: F,
        actions: usize,
        theta: &'w mut [f32],
        w: &'w mut [f32],
    ) -> Result<Self, LearnError>
    where
        F: Features<S>,
    {
        config.check()?;
        let (policy, value) = linear_pair(features.num_features(), actions, theta, w)?;
        Ok(Self {
            config,
            features,
            policy,
            value,
            traces: Traces::new(),
            slots: [None; MAX_ACTIVE],
            episodes: 0,
            discount: 1.0,
            rates: config.common.rates(0),
            decay: (config.common.gamma * config.lambda) as f32,
            threshold: config.trace_threshold as f32,
        })
    }

    /// Starts an episode: I ← 1, traces ← 0, and the step sizes of the schedule for this
    /// episode.
    pub fn begin_episode(&mut self) {
        self.flush();
        self.discount = 1.0;
        self.traces.clear();
        self.rates = self.config.common.rates(self.episodes);
    }

    /// The current traces.
    pub fn traces(&self) -> &Traces<N> {
        &self.traces
    }

    /// One update from the transition `state`, `action`, `reward`, `next`; returns its
    /// (policy loss, value loss). Call [`Self::begin_episode`] before an episode's first.
    /// The weights are exact afterwards (every pending trace update is paid, a pass over the
    /// traces that [`Learner::train_episode`] makes only once per episode).
    pub fn update<S>(
        &mut self,
        state: &S,
        action: usize,
        reward: f64,
        next: &S,
        ending: Ending,
    ) -> (f64, f64)
    where
        F: Features<S>,
    {
        let x = self.features.active(state);
        let p = Online::<S>::prepare(self, &x);
        let x_next = self.features.active(next);
        let (policy_loss, value_loss, _) =
            Online::<S>::learn(self, &x, &p, action, saturate(reward), &x_next, ending);
        self.flush();
        (f64::from(policy_loss), f64::from(value_loss))
    }

    /// The weights and step sizes the traces pay into.
    fn weights(&mut self) -> (&mut Traces<N>, Weights<'_>) {
        let features = self.policy.num_features();
        let actions = self.policy.num_actions();
        let weights = Weights {
            w: self.value.weights_mut(),
            theta: self.policy.weights_mut(),
            features,
            actions,
            alpha_w: self.rates.alpha_value,
            alpha_theta: self.rates.alpha_policy,
        };
        (&mut self.traces, weights)
    }

    /// Pays every pending trace update into the weights.
    fn flush(&mut self) {
        let (traces, weights) = self.weights();
        traces.pay_all(weights);
    }

    /// v(x) including the updates the traces still owe.
    fn pending_value(&self, x: &[u32]) -> f32 {
        let alpha = self.rates.alpha_value;
        let t = &self.traces;
        self.value.value(x)
            + x.iter()
                .filter_map(|&i| t.find(i))
                .map(|at| alpha * (t.total - t.marks[at]) * t.entries[at].critic)
                .sum::<f32>()
    }
}

impl<S, F: Features<S>, const N: usize> Online<S> for ActorCriticLambda<'_, F, N> {
    type F = F;

    fn features(&self) -> &F {
        &self.features
    }

    /// Finds (or makes) the entries of `x`'s features and pays them, so `x`'s weights are
    /// exact for this step's probabilities and value.
    fn prepare(&mut self, x: &Active) -> ActionValues {
        let mut slots = [None; MAX_ACTIVE];
        let (traces, mut weights) = self.weights();
        for (slot, &i) in slots.iter_mut().zip(x) {
            *slot = traces.find_or_insert(i).map(|at| at as u32);
            if let Some(at) = *slot {
                traces.pay(at as usize, weights.reborrow());
            }
        }
        self.slots = slots;
        self.policy.probabilities(x)
    }

    fn num_actions(&self) -> usize {
        self.policy.num_actions()
    }

    fn begin_episode(&mut self) {
        ActorCriticLambda::begin_episode(self);
    }

    fn learn(
        &mut self,
        x: &Active,
        p: &ActionValues,
        action: usize,
        reward: f32,
        x_next: &Active,
        ending: Ending,
    ) -> (f32, f32, u32) {
        let Rates { gamma, .. } = self.rates;
        let actions = self.policy.num_actions();
        let future = match ending {
            Ending::Terminated => 0.0,
            Ending::Continues | Ending::Truncated => self.pending_value(x_next),
        };
        // x's entries were paid in `prepare`: its weights are exact.
        // Finite even where f32 overflows (v(S′) of saturated weights), so no ∞·0 follows.
        let delta = finite_scale(reward + gamma * future - self.value.value(x));
        let n = x.len().max(1) as f32;
        if self.rates.entropy > 0.0 {
            let scale = self.rates.alpha_policy / n * self.discount * self.rates.entropy;
            self.policy.entropy_step(x, p, scale);
        }

        // z ← z + gradients, in units of s; a feature without room loses its gradient.
        let traces = &mut self.traces;
        let inverse = 1.0 / traces.scale;
        let mut evicted = 0u32;
        let mut actor = [0.0f32; MAX_ACTIONS];
        for (b, z) in actor.iter_mut().enumerate().take(actions) {
            let indicator = if b == action { 1.0 } else { 0.0 };
            *z = self.discount * (indicator - p[b]) * inverse;
        }
        for slot in &self.slots[..x.len()] {
            match slot.and_then(|at| traces.entries.get_mut(at as usize)) {
                Some(e) => {
                    e.critic += inverse;
                    for (z, g) in e.actor.iter_mut().zip(&actor).take(actions) {
                        *z += g;
                    }
                }
                None => evicted += 1,
            }
        }

        // w ← w + α_w·δ·z_w, θ ← θ + α_θ·δ·z_θ (owed through A); then z ← γλ·z.
        traces.total += finite_scale(delta / n * traces.scale);
        traces.scale *= self.decay;
        let threshold = self.threshold;
        if self.traces.scale < MIN_SCALE {
            let (traces, weights) = self.weights();
            traces.fold(weights, threshold);
        }
        let (traces, weights) = self.weights();
        evicted += traces.make_room(weights, threshold, x_next.len());

        let losses = (
            policy_loss(self.discount * delta, p[action.min(MAX_ACTIONS - 1)]),
            0.5 * delta * delta,
            evicted,
        );
        self.discount *= self.rates.actor_gamma;
        losses
    }

    fn end_episode(&mut self) {
        self.flush();
        self.episodes = self.episodes.saturating_add(1);
    }

    fn flush(&mut self) {
        ActorCriticLambda::flush(self);
    }
}

impl<F, const N: usize> Linear for ActorCriticLambda<'_, F, N> {
    fn policy(&self) -> SoftmaxPolicy<&[f32]> {
        self.policy.view()
    }

    fn value(&self) -> LinearValue<&[f32]> {
        self.value.view()
    }
}

impl<E: Environment, F: Features<E::State>, const N: usize> Learner<E>
    for ActorCriticLambda<'_, F, N>
{
    fn train_episode<R: RngCore + ?Sized>(
        &mut self,
        env: &E,
        rng: &mut R,
    ) -> Result<EpisodeStats, StepError> {
        run_online(self, env, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Cell, GRIDWORLD};
    use crate::features::OneHot;

    fn lambda_config(lambda: f64) -> ActorCriticLambdaConfig {
        ActorCriticLambdaConfig {
            common: LearnerConfig::plain(0.9, 0.3, 0.3),
            lambda,
            trace_threshold: 0.0,
        }
    }

    #[test]
    fn lambda_zero_is_one_step_actor_critic() {
        let (mut t1, mut w1) = ([0.0f32; 92], [0.0f32; 23]);
        let (mut t2, mut w2) = ([0.0f32; 92], [0.0f32; 23]);
        let one = lambda_config(0.0);
        let config = ActorCriticConfig { common: one.common };
        let features = OneHot::new(&GRIDWORLD);
        let mut a = ActorCritic::new(config, features, 4, &mut t1, &mut w1).unwrap();
        let mut b = ActorCriticLambda::<_, 8>::new(one, features, 4, &mut t2, &mut w2).unwrap();
        let mut r1 = crate::rng::seeded(4);
        let mut r2 = crate::rng::seeded(4);
        for _ in 0..20 {
            a.train_episode(&GRIDWORLD, &mut r1).unwrap();
            b.train_episode(&GRIDWORLD, &mut r2).unwrap();
        }
        for (x, y) in t1.iter().zip(&t2).chain(w1.iter().zip(&w2)) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }

    /// The lazy traces against dense traces over the whole table, straight from §13.6.
    #[test]
    fn sparse_lazy_traces_match_dense_traces() {
        let config = lambda_config(0.9);
        let (mut theta, mut w) = ([0.0f32; 92], [0.0f32; 23]);
        let features = OneHot::new(&GRIDWORLD);
        let mut lazy =
            ActorCriticLambda::<_, 32>::new(config, features, 4, &mut theta, &mut w).unwrap();
        let (mut dense_theta, mut dense_w) = ([0.0f64; 92], [0.0f64; 23]);
        let (mut r1, mut r2) = (crate::rng::seeded(7), crate::rng::seeded(7));
        for _ in 0..30 {
            let stats = lazy.train_episode(&GRIDWORLD, &mut r1).unwrap();
            assert_eq!(stats.overflow, 0);
            let (mut zw, mut zt, mut discount) = ([0.0f64; 23], [0.0f64; 92], 1.0);
            let mut episode = Episode::start(&GRIDWORLD, &mut r2);
            while !episode.is_over() {
                let s = GRIDWORLD.index_of(episode.state()).unwrap();
                let mut h = [0.0; MAX_ACTIONS];
                for (b, slot) in h.iter_mut().enumerate().take(4) {
                    *slot = dense_theta[b * 23 + s] as f32;
                }
                // The learner's f32 softmax, so both draw the same actions.
                let p32 = crate::policy::softmax(&h, 4);
                let a = crate::rng::categorical(&mut r2, &p32[..4]).unwrap();
                let p = p32.map(f64::from);
                let step = episode.step(a, &mut r2).unwrap();
                let next = GRIDWORLD.index_of(step.state).unwrap();
                let future = if step.terminated { 0.0 } else { dense_w[next] };
                let delta = step.reward + config.common.gamma * future - dense_w[s];
                zw[s] += 1.0;
                for b in 0..4 {
                    zt[b * 23 + s] += discount * (f64::from(u8::from(b == a)) - p[b]);
                }
                for (x, z) in dense_w.iter_mut().zip(&mut zw) {
                    *x += config.common.alpha_value * delta * *z;
                    *z *= config.common.gamma * config.lambda;
                }
                for (x, z) in dense_theta.iter_mut().zip(&mut zt) {
                    *x += config.common.alpha_policy * delta * *z;
                    *z *= config.common.gamma * config.lambda;
                }
                discount *= config.common.gamma;
            }
        }
        let (policy, value) = (lazy.policy(), lazy.value());
        let (theta, w) = (policy.weights(), value.weights());
        for (x, y) in theta.iter().zip(&dense_theta).chain(w.iter().zip(&dense_w)) {
            assert!((f64::from(*x) - y).abs() < 1e-4, "{x} vs {y}");
        }
        assert!(w.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn termination_does_not_bootstrap_but_truncation_does() {
        let (mut theta, mut w) = ([0.0f32; 92], [0.0f32; 23]);
        let config = ActorCriticConfig {
            common: LearnerConfig::plain(0.5, 0.0, 1.0),
        };
        let mut ac =
            ActorCritic::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w).unwrap();
        let (s, next) = (Cell::new(0, 0), Cell::new(0, 1));
        ac.begin_episode();
        ac.update(&next, 0, 4.0, &s, Ending::Terminated); // v(next) = 4
        ac.begin_episode();
        ac.update(&s, 1, 0.0, &next, Ending::Terminated); // δ = 0 − 0
        assert_eq!(ac.value().weights()[0], 0.0);
        ac.begin_episode();
        ac.update(&s, 1, 0.0, &next, Ending::Truncated); // δ = 0.5·4 − 0
        assert_eq!(ac.value().weights()[0], 2.0);
    }

    #[test]
    fn a_full_trace_list_evicts_and_counts() {
        let (mut theta, mut w) = ([0.0f32; 92], [0.0f32; 23]);
        let config = ActorCriticLambdaConfig {
            lambda: 1.0,
            ..lambda_config(1.0)
        };
        let mut ac =
            ActorCriticLambda::<_, 2>::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)
                .unwrap();
        let stats = ac
            .train_episode(&GRIDWORLD, &mut crate::rng::seeded(1))
            .unwrap();
        assert!(stats.overflow > 0);
        assert!(ac.traces().entries().len() <= 2);
    }

    /// Episode k of a learner whose β decays by half every episode is episode k of a learner
    /// with the constant β·½ᵏ, from the same weights and random stream.
    #[test]
    fn the_entropy_schedule_scales_beta_per_episode() {
        let config = |entropy, entropy_schedule| ActorCriticConfig {
            common: LearnerConfig {
                entropy,
                entropy_schedule,
                ..LearnerConfig::plain(0.9, 0.3, 0.3)
            },
        };
        let features = OneHot::new(&GRIDWORLD);
        let halving = Schedule::StepDecay {
            factor: 0.5,
            every: 1,
        };
        let (mut t1, mut w1) = ([0.0f32; 92], [0.0f32; 23]);
        let mut rng = crate::rng::seeded(9);
        let mut decaying =
            ActorCritic::new(config(0.8, halving), features, 4, &mut t1, &mut w1).unwrap();
        for _ in 0..3 {
            decaying.train_episode(&GRIDWORLD, &mut rng).unwrap();
        }
        let (mut t2, mut w2) = ([0.0f32; 92], [0.0f32; 23]);
        let mut rng = crate::rng::seeded(9);
        for beta in [0.8, 0.4, 0.2] {
            let constant = config(beta, Schedule::Constant);
            let mut step = ActorCritic::new(constant, features, 4, &mut t2, &mut w2).unwrap();
            step.train_episode(&GRIDWORLD, &mut rng).unwrap();
        }
        assert_eq!(t1, t2);
        assert_eq!(w1, w2);
        assert!(t1.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn lambda_out_of_range_is_refused() {
        for lambda in [-0.1, 1.5, f64::NAN] {
            assert!(matches!(
                lambda_config(lambda).check(),
                Err(LearnError::Lambda(_))
            ));
        }
    }
}
