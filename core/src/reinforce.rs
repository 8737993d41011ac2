//! REINFORCE with baseline (Sutton & Barto §13.4; the study's Algorithm 2) over linear
//! features.
//!
//! Per episode: roll out S₀, A₀, R₁, …, S_T with the current policy, storing the steps in a
//! bounded buffer; then for t = 0 … T−1, with G_t = Σ γ^{k−t−1} R_k,
//!
//! ```text
//! δ ← G_t − v(S_t)
//! w ← w + (α_w / n) · δ · ∇v(S_t)
//! θ ← θ + (α_θ / n) · γ^t · (δ · ∇ln π(A_t | S_t) + β · ∇H(π(· | S_t)))
//! ```
//!
//! where n is the number of active features of S_t (γ^t is 1 with
//! [`ActorWeight::Even`](crate::policy::ActorWeight::Even)).
//!
//! With a normalise rate r > 0 the policy
//! step uses δ/σ instead of δ, where σ² ← σ² + r·(δ² − σ²) is a running mean square of δ over
//! all steps so far (it starts at the first δ²). That makes α_θ independent of the scale of
//! the rewards: on Cliff Walking a fall returns −100 while the choices that matter later
//! differ by tenths, and without it the first few episodes' huge steps lock the start cell
//! into bumping a wall. Since σ² ≥ r·δ², one step never exceeds α_θ/√r.
//!
//! That σ is biased against rare outcomes: the current δ² is folded in before dividing, and
//! within an episode the steps before a rare big loss already carry it, so the loss is
//! shrunk more than the frequent mild outcomes. A [`StateScale`] removes the bias once the
//! early episodes are over: from then on δ is divided by σ_s, a running RMS of δ kept per
//! state (by its first active feature, at the same rate r) and taken before the current δ, so
//! independent of it; |δ/σ_s| is clipped, since a state's σ_s can be small when a rare δ
//! comes.
//!
//! An episode cut by the time limit is a sign that the policy no longer finds the goal. On
//! Cat vs Monsters a run can learn, while its first episodes meet the monsters often, to turn
//! away from the corridor beside a monster that is the only way to the food; its episodes
//! then grow towards the limit, and as the actor's steps are weighted by γ^t, the cells
//! reached only late in such an episode hardly learn any more, so the wrong preference stays.
//! With [`ReinforceConfig::restore_entropy`] the episode after a cut one uses the undecayed
//! entropy bonus β, which keeps the policy trying moves while it fails to finish.
//!
//! With [`ReinforceConfig::first_visit`] the policy steps (δ's, β's, and the running σ they
//! fold into) come only from the first visit of each state-action in an episode, the state
//! named by its first active feature; the baseline still learns from every step. Without it,
//! an episode that loops at one cell pushes that cell's preferences once per visit: on Cliff
//! Walking early falls leave v(start) far below the −10 a wall bump is worth, so a run of
//! bumps gives hundreds of positive δ at the start, each near the normalised maximum
//! α_θ/√r (σ has shrunk over the loop's δ ≈ 0), and locks the start into bumping for good.
//!
//! A [`Sharpen`] multiplies θ by a factor before every episode of a window late in training:
//! an inverse temperature that grows, folded into θ, so that the softmax policy that trains
//! comes close to the greedy one that is judged (reasons at [`ReinforceConfig::for_env`]).
//! The window bounds the growth, so a longer run does not freeze its policy.
//!
//! On truncation the return is completed
//! with γ^{T−t}·v(S_T) (the clock ran out; the state still has a future); on termination it
//! is not. A buffer of `N` steps that fills up cuts the episode there, treated as a
//! truncation, and the episode's statistics say so.

use crate::env::{EnvId, Environment, Episode, StepError};
use crate::features::Features;
use crate::policy::{
    EpisodeStats, HALVE_EVERY_250, LearnError, Learner, LearnerConfig, Linear, LinearValue, Rates,
    Schedule, SoftmaxPolicy, finite_scale, linear_pair, policy_loss, saturate,
};
use rand_core::RngCore;

/// Hyperparameters of [`Reinforce`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReinforceConfig {
    /// What every learner has: γ, step sizes (α_w for the baseline), entropy, schedules.
    pub common: LearnerConfig,
    /// Rate r in [0, 1] of the running mean square of δ by whose root the policy step divides
    /// δ (module docs); 0 is the plain algorithm.
    pub normalise: f64,
    /// Late per-state scale of δ (module docs); `None` keeps the one running σ throughout.
    /// Only with a normalise rate above 0.
    pub state_scale: Option<StateScale>,
    /// Whether an episode that follows one cut short (by the time limit or a full buffer)
    /// uses the undecayed β, `common.entropy`, instead of the entropy schedule's (module
    /// docs). Episodes that follow one that ended train as without it.
    pub restore_entropy: bool,
    /// Late sharpening of the policy (module docs); `None` leaves θ to the updates alone.
    pub sharpen: Option<Sharpen>,
    /// Whether the policy steps (δ's and β's) come only from each state-action's first visit
    /// in an episode, the state named by its first active feature (module docs); the
    /// baseline still learns from every step. At most [`FIRST_VISIT_PAIRS`] state-actions.
    pub first_visit: bool,
}

/// The most state-actions (features × actions) that [`ReinforceConfig::first_visit`] tracks.
pub const FIRST_VISIT_PAIRS: usize = 256;

/// REINFORCE's late sharpening: before every episode e with `from` ≤ e < `until` (counted
/// from 0), θ ← `factor`·θ. The greedy actions stay the same; the softmax policy's
/// preferences grow by `factor` an episode, as if its inverse temperature did, so training
/// sees more of what the greedy policy does. The growth is `factor`^(`until` − `from`) at
/// most: without a bound, a run of 3000 episodes would multiply θ by 1.004^2200 ≈ 6600 and
/// leave a policy so sharp that its gradient, and so its learning, vanishes. A window with
/// `until` ≤ `from` sharpens nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sharpen {
    /// The first episode (from 0) that starts by sharpening θ.
    pub from: u32,
    /// The first episode after the window, which trains unsharpened again.
    pub until: u32,
    /// What θ is multiplied by before each of those episodes: at least 1 and finite as an
    /// `f32`.
    pub factor: f64,
}

/// Acrobot: θ × 1.004 before every episode from 800 to 999, × 2.2 by episode 1000, the
/// defaults' last ([`ReinforceConfig::for_env`]).
const ACROBOT_SHARPEN: Sharpen = Sharpen {
    from: 800,
    until: 1000,
    factor: 1.004,
};

/// REINFORCE's per-state scale of δ: from episode `from` on, the policy step divides δ by the
/// state's own running RMS σ_s, taken before the current δ (module docs), and clips the
/// result to ±`clip`. Until then it uses the one running σ, which damps the large δ of the
/// first episodes.
///
/// The per-state mean squares live in the learner, one for each of the first
/// [`STATE_SCALE_STATES`] features: the features may have at most that many.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateScale {
    /// The first episode (from 0) whose policy steps use σ_s.
    pub from: u32,
    /// Bound on |δ/σ_s|: positive and finite as an `f32`.
    pub clip: f64,
}

/// The most features a [`StateScale`] supports: every bundled grid world but Cliff Walking.
pub const STATE_SCALE_STATES: usize = 32;

/// Cat vs Monsters: σ_s from episode 1500 with |δ/σ_s| ≤ 3 ([`ReinforceConfig::for_env`]).
const CAT_STATE_SCALE: StateScale = StateScale {
    from: 1500,
    clip: 3.0,
};

impl ReinforceConfig {
    /// Tuned defaults for each bundled environment (γ is the study's for learning: 0.95 on
    /// the 687-Gridworld, 0.925 on Cat vs Monsters, 0.9 on Cliff Walking, 1 on Acrobot). The
    /// grid worlds use [`crate::features::OneHot`], Acrobot [`TileCoder::acrobot_reinforce`].
    ///
    /// | environment | α_θ | α_w | β (entropy) | β decay | normalise rate | schedule | actor steps |
    /// |---|---|---|---|---|---|---|---|
    /// | gridworld | 0.03 | 0.05 | 0.3 | × 0.5 every 250 episodes | 0.03 | constant | × γ^t |
    /// | cliff-walking | 0.2 | 0.1 | 0.3 | × 0.5 every 250 episodes | 0.03 | constant | even, first visits only |
    /// | cat-monsters | 0.2 | 0.05 | 1 | × 0.5 every 250 episodes | 0.1, per state from episode 1500 | constant | × γ^t |
    /// | cat-monsters-cs687 | 0.2 | 0.05 | 1 | × 0.5 every 250 episodes | 0.1 | constant | × γ^t |
    /// | acrobot ([`TileCoder::acrobot_reinforce`]) | 0.05 | 0.05 | 0.01 | – | 0.03, θ sharpened from episode 800 | constant | × γ^t |
    ///
    /// Why they depart from the textbook (how each was tuned, with its counts:
    /// `docs/notebook.md`, "Learners"):
    ///
    /// - **δ is normalised** by a running RMS, which takes the reward scale out of α_θ, so
    ///   Cliff Walking and Cat vs Monsters share one α_θ.
    /// - **β starts high and halves every 250 episodes**: early on the policy must keep trying
    ///   moves (on Cat vs Monsters a random walk meets the monsters so often that bumping a
    ///   wall forever, worth −0.667, looks better than moving); later a small β lets the
    ///   policy commit where two moves are close.
    /// - **Cat vs Monsters**: a faster running scale (rate 0.1) follows δ down as the monster
    ///   hits become rare. From episode 1500, δ is divided by its RMS per state
    ///   ([`StateScale`], clip 3): the one running RMS shrinks the rare monster hits beside
    ///   the monster, so the policy at (0,2) drifted to down (Q* 2.535) instead of left
    ///   (2.812), against the run's own Q^π. Until then the one RMS damps the big early δ that
    ///   would lock the start into bumping a wall. The episode after one cut by the time limit
    ///   trains with the undecayed β ([`ReinforceConfig::restore_entropy`]): a run that turned
    ///   away from the corridor beside the monster early had episodes that ran to the limit,
    ///   and (1,3), reached only late in them where γ^t is tiny, kept the wrong preference.
    /// - **Cliff Walking**: the baseline learns twice as fast as on the gridworld (α_w 0.1;
    ///   with 0.05 a run's greedy policy was now and then left looping), the actor's steps are
    ///   weighted evenly for the reason given at
    ///   [`ActorCriticConfig::for_env`](crate::actor_critic::ActorCriticConfig::for_env), and
    ///   the policy steps only at each state-action's first visit in an episode
    ///   ([`ReinforceConfig::first_visit`]): the runs left looping had locked the start within
    ///   about 100 episodes, by hundreds of near-maximal steps at the start cell in a few
    ///   looping episodes.
    /// - **Gridworld**: the actor steps at α_θ 0.03. The normalised δ keeps a step's noise
    ///   from shrinking as the returns settle, and with 0.2 a run now and then ended on the
    ///   worse of two close moves next to the start ((0,0) down instead of right).
    /// - **Acrobot**: near rest the soft policy can prefer one torque in every state, so the
    ///   greedy policy pushes that way forever (−500) while the stochastic one escapes, and
    ///   training barely sees it. θ sharpens late ([`Sharpen`]: × 1.004 before every episode
    ///   from 800 to 999), so the trained policy comes close to the judged greedy one and such
    ///   a torque costs the sampled episodes too; the window bounds the growth. The swing near
    ///   rest spans less than one offset of the 4-D tiles, so all its phases shared their
    ///   tiles; 1-D tilings of ω1 and of ω2 ([`VelocityTiles::ACROBOT`]) tell them apart. An
    ///   entropy bonus β 0.01 keeps the first episodes' policies soft, which those tilings
    ///   alone let lock into one torque.
    ///
    /// [`TileCoder::acrobot_reinforce`]: crate::features::TileCoder::acrobot_reinforce
    /// [`VelocityTiles::ACROBOT`]: crate::features::VelocityTiles::ACROBOT
    pub const fn for_env(id: EnvId) -> Self {
        let (alpha_policy, alpha_value, entropy, entropy_schedule, normalise) = match id {
            EnvId::Acrobot => (0.05, 0.05, 0.01, Schedule::Constant, 0.03),
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => (0.2, 0.05, 1.0, HALVE_EVERY_250, 0.1),
            EnvId::Gridworld => (0.03, 0.05, 0.3, HALVE_EVERY_250, 0.03),
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => {
                (0.2, 0.1, 0.3, HALVE_EVERY_250, 0.03)
            }
        };
        Self {
            common: LearnerConfig::tuned(
                id,
                (alpha_policy, alpha_value, Schedule::Constant),
                entropy,
                entropy_schedule,
            ),
            normalise,
            state_scale: match id {
                EnvId::CatMonsters => Some(CAT_STATE_SCALE),
                _ => None,
            },
            restore_entropy: matches!(id, EnvId::CatMonsters),
            sharpen: match id {
                EnvId::Acrobot => Some(ACROBOT_SHARPEN),
                _ => None,
            },
            first_visit: matches!(id, EnvId::CliffWalking | EnvId::CliffWalkingTerminal),
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        self.common.check()?;
        if !(0.0..=1.0).contains(&self.normalise) {
            return Err(LearnError::NormaliseRate(self.normalise));
        }
        if let Some(scale) = self.state_scale
            && !(scale.clip > 0.0 && crate::fits_f32(scale.clip))
        {
            return Err(LearnError::StateScaleClip(scale.clip));
        }
        if let Some(sharpen) = self.sharpen
            && !(sharpen.factor >= 1.0 && crate::fits_f32(sharpen.factor))
        {
            return Err(LearnError::SharpenFactor(sharpen.factor));
        }
        Ok(())
    }
}

/// One stored step of an episode: the state, the action, and the reward (replaced by the
/// return G_t once the episode is over), in the learner's `f32`.
#[derive(Clone, Copy, Debug)]
struct Stored<S> {
    state: S,
    action: u8,
    reward: f32,
}

/// REINFORCE with baseline, with an episode buffer of `N` steps.
///
/// ```
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::policy::{Learner, LearnerConfig};
/// use tinyrl::reinforce::{Reinforce, ReinforceConfig};
/// let config = ReinforceConfig {
///     common: LearnerConfig::plain(0.95, 0.1, 0.1),
///     normalise: 0.0,
///     state_scale: None,
///     restore_entropy: false,
///     sharpen: None,
///     first_visit: false,
/// };
/// let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
/// let mut learner = Reinforce::<_, _, 1000>::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)?;
/// let mut rng = tinyrl::rng::seeded(0);
/// let stats = learner.train_episode(&GRIDWORLD, &mut rng)?;
/// assert!(stats.length > 0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Reinforce<'w, S, F, const N: usize> {
    config: ReinforceConfig,
    features: F,
    policy: SoftmaxPolicy<&'w mut [f32]>,
    value: LinearValue<&'w mut [f32]>,
    buffer: heapless::Vec<Stored<S>, N>,
    episodes: u32,
    /// Whether the last episode was cut short (for [`ReinforceConfig::restore_entropy`]).
    cut: bool,
    scale: DeltaScale,
}

impl<'w, S: Copy, F: Features<S>, const N: usize> Reinforce<'w, S, F, N> {
    /// A learner for `actions` actions over `features`, training the caller's weights `theta`
    /// (`actions × features.num_features()`, action-major) and `w` (`features.num_features()`).
    ///
    /// # Errors
    ///
    /// [`LearnError`] for a bad hyperparameter, weight slices of the wrong length, or a
    /// [`StateScale`] over more than [`STATE_SCALE_STATES`] features.
    pub fn new(
        config: ReinforceConfig,
        features: F,
        actions: usize,
        theta: &'w mut [f32],
        w: &'w mut [f32],
    ) -> Result<Self, LearnError> {
        config.check()?;
        let n = features.num_features();
        if config.state_scale.is_some() && n > STATE_SCALE_STATES {
            return Err(LearnError::StateScaleFeatures(n));
        }
        if config.first_visit && n.saturating_mul(actions) > FIRST_VISIT_PAIRS {
            return Err(LearnError::FirstVisitPairs(n.saturating_mul(actions)));
        }
        let (policy, value) = linear_pair(n, actions, theta, w)?;
        Ok(Self {
            config,
            features,
            policy,
            value,
            buffer: heapless::Vec::new(),
            episodes: 0,
            cut: false,
            scale: DeltaScale {
                square: 0.0,
                states: [0.0; STATE_SCALE_STATES],
            },
        })
    }

    /// Episodes trained so far (the schedule's clock).
    pub fn episodes(&self) -> u32 {
        self.episodes
    }

    /// The step sizes and β of the next episode: the schedules', with the undecayed β after
    /// an episode cut short if [`ReinforceConfig::restore_entropy`] is set.
    fn rates(&self) -> Rates {
        let common = &self.config.common;
        let mut rates = common.rates(self.episodes);
        if self.config.restore_entropy && self.cut {
            rates.entropy = saturate(common.entropy);
        }
        rates
    }
}

/// The running scales of δ (module docs).
#[derive(Clone, Copy, Debug)]
struct DeltaScale {
    /// σ², 0 until the first nonzero δ.
    square: f32,
    /// σ_s² by the state's first active feature, 0 until its first nonzero δ; kept only
    /// with a [`StateScale`].
    states: [f32; STATE_SCALE_STATES],
}

/// `mean` moved toward `square` at `rate`, or set to it while `mean` is 0.
fn fold(mean: f32, square: f32, rate: f32) -> f32 {
    if mean == 0.0 {
        square
    } else {
        (mean + rate * (square - mean)).min(f32::MAX)
    }
}

impl DeltaScale {
    /// δ as the policy step uses it, or δ itself at rate 0: δ/σ after updating σ² at `rate`,
    /// or with `state` = (the state's first active feature, the clip of a [`StateScale`] once
    /// it is on) δ/σ_s from before this δ, clipped, where σ_s² is already nonzero. `state` is
    /// given whenever a [`StateScale`] is set, so σ_s² is learnt from the first episode.
    fn apply(&mut self, delta: f32, rate: f32, state: Option<(u32, Option<f32>)>) -> f32 {
        if rate == 0.0 {
            return delta;
        }
        // Clamped so a huge δ saturates σ² instead of making ∞ − ∞ = NaN later.
        let square = (delta * delta).min(f32::MAX);
        self.square = fold(self.square, square, rate);
        // `new` checked that every feature has a slot.
        if let Some((feature, clip)) = state
            && let Some(mean) = self.states.get_mut(feature as usize)
        {
            let before = *mean;
            *mean = fold(before, square, rate);
            if let Some(clip) = clip
                && before > 0.0
            {
                return (delta / libm::sqrtf(before)).clamp(-clip, clip);
            }
        }
        if self.square > 0.0 {
            delta / libm::sqrtf(self.square)
        } else {
            0.0
        }
    }
}

impl<S, F, const N: usize> Linear for Reinforce<'_, S, F, N> {
    fn policy(&self) -> SoftmaxPolicy<&[f32]> {
        self.policy.view()
    }

    fn value(&self) -> LinearValue<&[f32]> {
        self.value.view()
    }
}

impl<E, F, const N: usize> Learner<E> for Reinforce<'_, E::State, F, N>
where
    E: Environment,
    F: Features<E::State>,
{
    fn train_episode<R: RngCore + ?Sized>(
        &mut self,
        env: &E,
        rng: &mut R,
    ) -> Result<EpisodeStats, StepError> {
        let rates = self.rates();
        let c = &self.config;
        let (gamma, rate) = (rates.gamma, c.normalise as f32);
        // Some(clip) once the per-state scale is on.
        let state_clip = c
            .state_scale
            .map(|s| (self.episodes >= s.from).then_some(s.clip as f32));
        let mut stats = EpisodeStats::default();
        if let Some(sharpen) = c.sharpen
            && (sharpen.from..sharpen.until).contains(&self.episodes)
        {
            let factor = sharpen.factor as f32;
            for t in self.policy.weights_mut() {
                // Saturating like every other update (NaN stays NaN).
                *t = (*t * factor).clamp(-f32::MAX, f32::MAX);
            }
        }

        // 1. Roll out one episode into the buffer.
        self.buffer.clear();
        let mut episode = Episode::start(env, rng);
        let mut tail = 0.0; // v(S_T) after truncation, 0 after termination
        while !episode.is_over() {
            let state = episode.state();
            if self.buffer.is_full() {
                stats.overflow = 1;
                stats.truncated = true;
                tail = self.value.value(&self.features.active(&state));
                break;
            }
            let action = self.policy.sample(&self.features.active(&state), rng);
            let step = episode.step(action, rng)?;
            stats.total_reward += step.reward;
            // Not full (checked above), so the push succeeds.
            let _ = self.buffer.push(Stored {
                state,
                action: action as u8,
                reward: saturate(step.reward),
            });
            if step.truncated {
                stats.truncated = true;
                tail = self.value.value(&self.features.active(&step.state));
            }
        }
        stats.length = self.buffer.len() as u32;

        // 2. Returns, backwards: G_t = R_{t+1} + γ·G_{t+1}, G_T = tail.
        let mut g = tail;
        for stored in self.buffer.iter_mut().rev() {
            g = stored.reward + gamma * g;
            stored.reward = g;
        }

        // 3. Updates, forwards, with γ^t on the policy step.
        let (alpha_theta, alpha_w, entropy) =
            (rates.alpha_policy, rates.alpha_value, rates.entropy);
        let mut discount = 1.0f32;
        // Bit `feature · actions + action` is set once that pair's policy step is taken.
        let mut visited = [0u64; FIRST_VISIT_PAIRS / 64];
        let actions = self.policy.num_actions();
        for stored in &self.buffer {
            let x = self.features.active(&stored.state);
            if !x.is_empty() {
                let n = x.len() as f32;
                // Finite even where f32 overflows, so no ∞·0 follows.
                let delta = finite_scale(stored.reward - self.value.value(&x));
                self.value.step(&x, alpha_w / n * delta);
                let action = usize::from(stored.action);
                // `new` checked that every pair of the features' range has a bit; an index out
                // of that range, which the weights ignore too, has none.
                let repeat = c.first_visit && {
                    let pair = (x[0] as usize)
                        .saturating_mul(actions)
                        .saturating_add(action);
                    let bit = 1u64 << (pair % 64);
                    visited
                        .get_mut(pair / 64)
                        .is_some_and(|word| core::mem::replace(word, *word | bit) & bit != 0)
                };
                if !repeat {
                    let p = self.policy.probabilities(&x);
                    let state = state_clip.map(|clip| (x[0], clip));
                    let policy_delta = self.scale.apply(delta, rate, state);
                    self.policy
                        .step(&x, action, &p, alpha_theta / n * discount * policy_delta);
                    if entropy > 0.0 {
                        let scale = alpha_theta / n * discount * entropy;
                        self.policy.entropy_step(&x, &p, scale);
                    }
                    stats.policy_loss += f64::from(policy_loss(discount * policy_delta, p[action]));
                }
                stats.value_loss += f64::from(0.5 * delta * delta);
            }
            discount *= rates.actor_gamma;
        }
        if stats.length > 0 {
            stats.value_loss /= f64::from(stats.length);
            stats.policy_loss /= f64::from(stats.length);
        }
        self.episodes = self.episodes.saturating_add(1);
        self.cut = stats.truncated;
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{CLIFF_WALKING, GRIDWORLD};
    use crate::features::OneHot;

    fn config() -> ReinforceConfig {
        ReinforceConfig {
            common: LearnerConfig::plain(0.9, 0.1, 0.1),
            normalise: 0.0,
            state_scale: None,
            restore_entropy: false,
            sharpen: None,
            first_visit: false,
        }
    }

    #[test]
    fn a_full_buffer_cuts_the_episode_and_says_so() {
        let (mut theta, mut w) = ([0.0f32; 4 * 38], [0.0f32; 38]);
        let mut learner =
            Reinforce::<_, _, 5>::new(config(), OneHot::new(&CLIFF_WALKING), 4, &mut theta, &mut w)
                .unwrap();
        let stats = learner
            .train_episode(&CLIFF_WALKING, &mut crate::rng::seeded(3))
            .unwrap();
        assert_eq!((stats.length, stats.overflow), (5, 1));
        assert!(stats.truncated);
    }

    #[test]
    fn bad_settings_are_refused() {
        let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
        let mut bad = config();
        bad.common.alpha_value = -1.0;
        let err = Reinforce::<_, _, 5>::new(bad, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w);
        assert!(matches!(err, Err(LearnError::StepSize { .. })));
        let err = Reinforce::<_, _, 5>::new(
            config(),
            OneHot::new(&GRIDWORLD),
            4,
            &mut theta[1..],
            &mut w,
        );
        assert!(matches!(err, Err(LearnError::WeightLength { .. })));
        for clip in [0.0, -1.0, f64::NAN, 1e39] {
            let mut bad = config();
            bad.state_scale = Some(StateScale { from: 0, clip });
            assert!(matches!(bad.check(), Err(LearnError::StateScaleClip(_))));
        }
        let mut wide = config();
        wide.state_scale = Some(StateScale { from: 0, clip: 3.0 });
        let (mut theta, mut w) = ([0.0f32; 4 * 38], [0.0f32; 38]);
        let err =
            Reinforce::<_, _, 5>::new(wide, OneHot::new(&CLIFF_WALKING), 4, &mut theta, &mut w);
        assert!(matches!(err, Err(LearnError::StateScaleFeatures(38))));
        let mut first = config();
        first.first_visit = true;
        let (mut theta, mut w) = ([0.0f32; 7 * 38], [0.0f32; 38]);
        let err =
            Reinforce::<_, _, 5>::new(first, OneHot::new(&CLIFF_WALKING), 7, &mut theta, &mut w);
        assert!(matches!(err, Err(LearnError::FirstVisitPairs(266))));
        for factor in [0.5, f64::NAN, f64::INFINITY, 1e39] {
            let mut bad = config();
            bad.sharpen = Some(Sharpen {
                from: 0,
                until: 9,
                factor,
            });
            assert!(matches!(bad.check(), Err(LearnError::SharpenFactor(_))));
        }
    }

    /// With no steps (α 0), θ changes only by the sharpening of episodes 1 and 2: untouched in
    /// episode 0, ×2 before episode 1 and again before episode 2, saturating at ±`f32::MAX`,
    /// and untouched again in episode 3, the first after the window.
    #[test]
    fn sharpening_multiplies_theta_before_each_episode_from_its_first() {
        let mut c = config();
        (c.common.alpha_policy, c.common.alpha_value) = (0.0, 0.0);
        c.sharpen = Some(Sharpen {
            from: 1,
            until: 3,
            factor: 2.0,
        });
        let mut theta = [0.0f32; 4 * 23];
        theta[..3].copy_from_slice(&[0.5, -0.25, f32::MAX]);
        let mut w = [0.0f32; 23];
        let mut learner =
            Reinforce::<_, _, 5>::new(c, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w).unwrap();
        let mut rng = crate::rng::seeded(1);
        let mut first = || {
            learner.train_episode(&GRIDWORLD, &mut rng).unwrap();
            let policy = learner.policy();
            let t = policy.weights();
            [t[0], t[1], t[2], t[3]]
        };
        assert_eq!(first(), [0.5, -0.25, f32::MAX, 0.0]);
        assert_eq!(first(), [1.0, -0.5, f32::MAX, 0.0]);
        assert_eq!(first(), [2.0, -1.0, f32::MAX, 0.0]);
        assert_eq!(first(), [2.0, -1.0, f32::MAX, 0.0]);
    }

    /// β of the next episode, by hand: 1 halved every 250 episodes is 1·0.5^⌊600/250⌋ = 0.25 in
    /// episode 600, and back to 1 after a cut episode only with `restore_entropy`.
    #[test]
    fn a_cut_episode_restores_the_undecayed_entropy() {
        let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
        let mut restoring = config();
        restoring.common.entropy = 1.0;
        restoring.common.entropy_schedule = HALVE_EVERY_250;
        restoring.restore_entropy = true;
        let mut learner =
            Reinforce::<_, _, 5>::new(restoring, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)
                .unwrap();
        learner.episodes = 600;
        assert_eq!(learner.rates().entropy, 0.25);
        learner.cut = true;
        assert_eq!(learner.rates().entropy, 1.0);
        learner.config.restore_entropy = false;
        assert_eq!(learner.rates().entropy, 0.25);
        // The step sizes keep their own schedule.
        assert_eq!(learner.rates().alpha_policy, 0.1);
    }

    /// The per-state scale by hand, at rate 0.5 with clip 2.5: σ² and σ_0² both start at the
    /// first δ², and while σ_s² is 0 (or before `from`) the one running σ divides δ.
    #[test]
    fn the_state_scale_divides_by_the_states_rms_from_before_this_delta() {
        let mut scale = DeltaScale {
            square: 0.0,
            states: [0.0; STATE_SCALE_STATES],
        };
        let on = |feature| Some((feature, Some(2.5)));
        // σ² = σ_0² = 4; σ_0² was 0, so 2/√4.
        assert_eq!(scale.apply(2.0, 0.5, on(0)), 1.0);
        // σ_0² was 4: −6/2 = −3, clipped (the one σ, now √20, would give −1.34).
        assert_eq!(scale.apply(-6.0, 0.5, on(0)), -2.5);
        assert_eq!((scale.square, scale.states[0]), (20.0, 20.0));
        // State 1 has no σ_1² yet: σ² = 20 + 0.5·(16 − 20) = 18, so 4/√18.
        let x = scale.apply(4.0, 0.5, on(1));
        assert!((x - 4.0 / libm::sqrtf(18.0)).abs() < 1e-6, "{x}");
        // Before `from` σ_0² is still learnt (20 → 18), but the one σ (18 → 17) divides.
        let x = scale.apply(4.0, 0.5, Some((0, None)));
        assert!((x - 4.0 / libm::sqrtf(17.0)).abs() < 1e-6, "{x}");
        assert_eq!(scale.states[..2], [18.0, 16.0]);
        // Unclipped, from σ_0² = 18 before this δ: 3/√18.
        let x = scale.apply(3.0, 0.5, Some((0, Some(10.0))));
        assert!((x - 3.0 / libm::sqrtf(18.0)).abs() < 1e-6, "{x}");
    }
}
