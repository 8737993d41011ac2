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
use crate::features::{Active, Features};
use crate::policy::{
    ActionValues, EpisodeStats, LearnError, Learner, Linear, LinearValue, MAX_ACTIONS, Schedule,
    SoftmaxPolicy, check_common, finite_scale, learning_gamma, linear_pair, nudge, policy_loss,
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
    /// Discount γ in (0, 1].
    pub gamma: f64,
    /// Actor step size α_θ (divided by the number of active features), ≥ 0.
    pub alpha_policy: f64,
    /// Critic step size α_w (divided by the number of active features), ≥ 0.
    pub alpha_value: f64,
    /// Entropy regularisation β ≥ 0 (CleanRL's `ent_coef`): the policy step also climbs
    /// β·∇H(π(·|S)), which keeps the policy from turning deterministic before it has found
    /// the goal. 0 is the plain algorithm.
    pub entropy: f64,
    /// How both step sizes change over episodes.
    pub schedule: Schedule,
}

impl ActorCriticConfig {
    /// Tuned defaults for each bundled environment (γ from [`learning_gamma`]; features as
    /// for [`crate::reinforce::ReinforceConfig::for_env`]).
    ///
    /// | environment | α_θ | α_w | β (entropy) |
    /// |---|---|---|---|
    /// | gridworld | 0.3 | 0.2 | 0 |
    /// | cat-monsters | 0.1 | 0.1 | 0.3 |
    /// | cliff-walking | 0.1 | 0.3 | 0.5 |
    /// | acrobot | 0.03 | 0.3 | 0 |
    pub const fn for_env(id: EnvId) -> Self {
        let (alpha_policy, alpha_value, entropy) = match id {
            EnvId::Gridworld => (0.3, 0.2, 0.0),
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => (0.1, 0.1, 0.3),
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => (0.1, 0.3, 0.5),
            EnvId::Acrobot => (0.03, 0.3, 0.0),
        };
        Self {
            gamma: learning_gamma(id),
            alpha_policy,
            alpha_value,
            entropy,
            schedule: Schedule::Constant,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        check_common(
            self.gamma,
            self.alpha_policy,
            self.alpha_value,
            self.entropy,
            self.schedule,
        )
    }
}

/// Hyperparameters of [`ActorCriticLambda`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorCriticLambdaConfig {
    /// Discount γ in (0, 1].
    pub gamma: f64,
    /// Actor step size α_θ (divided by the number of active features), ≥ 0.
    pub alpha_policy: f64,
    /// Critic step size α_w (divided by the number of active features), ≥ 0.
    pub alpha_value: f64,
    /// Trace decay λ in [0, 1], for actor and critic alike.
    pub lambda: f64,
    /// A trace entry whose largest magnitude falls below this is dropped (≥ 0). It bounds the
    /// list at about `tilings · ln(threshold)/ln(γλ)` entries.
    pub trace_threshold: f64,
    /// Entropy regularisation β ≥ 0 (CleanRL's `ent_coef`): the policy step also climbs
    /// β·∇H(π(·|S)), which keeps the policy from turning deterministic before it has found
    /// the goal. 0 is the plain algorithm.
    pub entropy: f64,
    /// How both step sizes change over episodes.
    pub schedule: Schedule,
}

impl ActorCriticLambdaConfig {
    /// Tuned defaults for each bundled environment (γ from [`learning_gamma`]; features as
    /// for [`crate::reinforce::ReinforceConfig::for_env`]; trace threshold 0.01, use with
    /// [`TRACE_CAPACITY`] entries).
    ///
    /// | environment | α_θ | α_w | λ | β (entropy) |
    /// |---|---|---|---|---|
    /// | gridworld | 0.5 | 0.2 | 0.8 | 0 |
    /// | cat-monsters | 0.1 | 0.1 | 0.8 | 0.3 |
    /// | cliff-walking | 0.05 | 0.3 | 0.8 | 1 |
    /// | acrobot | 0.06 | 0.2 | 0.8 | 0 |
    pub const fn for_env(id: EnvId) -> Self {
        let (alpha_policy, alpha_value, lambda, entropy) = match id {
            EnvId::Gridworld => (0.5, 0.2, 0.8, 0.0),
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => (0.1, 0.1, 0.8, 0.3),
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => (0.05, 0.3, 0.8, 1.0),
            EnvId::Acrobot => (0.06, 0.2, 0.8, 0.0),
        };
        Self {
            gamma: learning_gamma(id),
            alpha_policy,
            alpha_value,
            lambda,
            trace_threshold: 0.01,
            entropy,
            schedule: Schedule::Constant,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    ///
    /// [`LearnError`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        check_common(
            self.gamma,
            self.alpha_policy,
            self.alpha_value,
            self.entropy,
            self.schedule,
        )?;
        if !(0.0..=1.0).contains(&self.lambda) {
            return Err(LearnError::Lambda(self.lambda));
        }
        if !(self.trace_threshold >= 0.0 && self.trace_threshold.is_finite()) {
            return Err(LearnError::TraceThreshold(self.trace_threshold));
        }
        Ok(())
    }
}

/// What the online learners share with the episode loop.
trait Online<S> {
    type F: Features<S>;
    fn features(&self) -> &Self::F;
    fn probabilities(&self, x: &[u32]) -> ActionValues;
    fn num_actions(&self) -> usize;
    fn begin_episode(&mut self);
    /// One learning step; returns (policy loss, value loss) and the evictions it caused.
    fn learn(
        &mut self,
        x: &Active,
        p: &ActionValues,
        action: usize,
        reward: f64,
        x_next: &Active,
        ending: Ending,
    ) -> (f64, f64, u32);
    fn end_episode(&mut self);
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
        let p = learner.probabilities(&x);
        let action = crate::rng::categorical(rng, &p[..learner.num_actions()]).unwrap_or(0);
        let step = episode.step(action, rng)?;
        let x_next = learner.features().active(&step.state);
        let ending = if step.terminated {
            Ending::Terminated
        } else if step.truncated {
            Ending::Truncated
        } else {
            Ending::Continues
        };
        let (policy_loss, value_loss, evicted) =
            learner.learn(&x, &p, action, step.reward, &x_next, ending);
        stats.total_reward += step.reward;
        stats.length += 1;
        stats.policy_loss += policy_loss;
        stats.value_loss += value_loss;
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
/// use tinyrl::policy::{Learner, Linear, Schedule};
/// let config = ActorCriticConfig { gamma: 0.95, alpha_policy: 0.5, alpha_value: 0.5, entropy: 0.0, schedule: Schedule::Constant };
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
    /// γ^t within the episode.
    discount: f64,
    /// The schedule's multiplier for the current episode.
    multiplier: f64,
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
            multiplier: config.schedule.multiplier(0),
        })
    }

    /// Starts an episode: I ← 1, and the step sizes of the schedule for this episode.
    pub fn begin_episode(&mut self) {
        self.discount = 1.0;
        self.multiplier = self.config.schedule.multiplier(self.episodes);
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
            Online::<S>::learn(self, &x, &p, action, reward, &x_next, ending);
        (policy_loss, value_loss)
    }
}

impl<S, F: Features<S>> Online<S> for ActorCritic<'_, F> {
    type F = F;

    fn features(&self) -> &F {
        &self.features
    }

    fn probabilities(&self, x: &[u32]) -> ActionValues {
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
        reward: f64,
        x_next: &Active,
        ending: Ending,
    ) -> (f64, f64, u32) {
        let gamma = self.config.gamma;
        let future = match ending {
            Ending::Terminated => 0.0,
            Ending::Continues | Ending::Truncated => self.value.value(x_next),
        };
        let delta = reward + gamma * future - self.value.value(x);
        if !x.is_empty() {
            let n = x.len() as f64;
            let alpha_w = self.config.alpha_value * self.multiplier / n;
            let alpha_theta = self.config.alpha_policy * self.multiplier / n;
            self.value.step(x, alpha_w * delta);
            self.policy
                .step(x, action, p, alpha_theta * self.discount * delta);
            if self.config.entropy > 0.0 {
                let scale = alpha_theta * self.discount * self.config.entropy;
                self.policy.entropy_step(x, p, scale);
            }
        }
        let losses = (
            policy_loss(self.discount * delta, p[action.min(MAX_ACTIONS - 1)]),
            0.5 * delta * delta,
            0,
        );
        self.discount *= gamma;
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

/// A trace capacity that the default settings never fill on the bundled environments.
pub const TRACE_CAPACITY: usize = 256;

/// One feature's eligibility: its critic trace and one actor trace per action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceEntry {
    /// The feature index.
    pub feature: u32,
    /// z_w of this feature.
    pub critic: f32,
    /// z_θ of this feature, one per action.
    pub actor: [f32; MAX_ACTIONS],
}

impl TraceEntry {
    fn magnitude(&self) -> f32 {
        self.actor
            .iter()
            .fold(libm::fabsf(self.critic), |m, &z| m.max(libm::fabsf(z)))
    }
}

/// Sparse eligibility traces: at most `N` [`TraceEntry`]s, the features whose trace is not
/// negligible. Every other feature's trace is 0.
#[derive(Clone, Debug, Default)]
pub struct Traces<const N: usize> {
    entries: heapless::Vec<TraceEntry, N>,
}

impl<const N: usize> Traces<N> {
    /// No traces.
    pub const fn new() -> Self {
        Self {
            entries: heapless::Vec::new(),
        }
    }

    /// The live entries.
    pub fn entries(&self) -> &[TraceEntry] {
        &self.entries
    }

    fn clear(&mut self) {
        self.entries.clear();
    }

    /// The entry of `feature`, created if need be; when the list is full the smallest entry
    /// makes room (the `bool` says an entry was evicted). `None` only when `N` is 0.
    fn entry(&mut self, feature: u32) -> Option<(&mut TraceEntry, bool)> {
        if let Some(i) = self.entries.iter().position(|e| e.feature == feature) {
            return Some((&mut self.entries[i], false));
        }
        let fresh = TraceEntry {
            feature,
            critic: 0.0,
            actor: [0.0; MAX_ACTIONS],
        };
        if self.entries.push(fresh).is_ok() {
            let last = self.entries.len() - 1;
            return Some((&mut self.entries[last], false));
        }
        let (smallest, _) = self
            .entries
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.magnitude().total_cmp(&b.1.magnitude()))?;
        self.entries[smallest] = fresh;
        Some((&mut self.entries[smallest], true))
    }
}

/// Actor-Critic with sparse eligibility traces of capacity `N` entries.
///
/// ```
/// use tinyrl::actor_critic::{ActorCriticLambda, ActorCriticLambdaConfig};
/// use tinyrl::env::GRIDWORLD;
/// use tinyrl::features::OneHot;
/// use tinyrl::policy::{Learner, Linear, Schedule};
/// let config = ActorCriticLambdaConfig {
///     gamma: 0.95, alpha_policy: 0.5, alpha_value: 0.5, lambda: 0.8,
///     trace_threshold: 1e-3, entropy: 0.0, schedule: Schedule::Constant,
/// };
/// let (mut theta, mut w) = ([0.0f32; 4 * 23], [0.0f32; 23]);
/// let mut learner = ActorCriticLambda::<_, 64>::new(config, OneHot::new(&GRIDWORLD), 4, &mut theta, &mut w)?;
/// let mut rng = tinyrl::rng::seeded(0);
/// let stats = learner.train_episode(&GRIDWORLD, &mut rng)?;
/// assert_eq!(stats.overflow, 0); // 23 states never fill 64 entries
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct ActorCriticLambda<'w, F, const N: usize> {
    config: ActorCriticLambdaConfig,
    features: F,
    policy: SoftmaxPolicy<&'w mut [f32]>,
    value: LinearValue<&'w mut [f32]>,
    traces: Traces<N>,
    episodes: u32,
    /// γ^t within the episode.
    discount: f64,
    /// The schedule's multiplier for the current episode.
    multiplier: f64,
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
            episodes: 0,
            discount: 1.0,
            multiplier: config.schedule.multiplier(0),
        })
    }

    /// Starts an episode: I ← 1, traces ← 0, and the step sizes of the schedule for this
    /// episode.
    pub fn begin_episode(&mut self) {
        self.discount = 1.0;
        self.traces.clear();
        self.multiplier = self.config.schedule.multiplier(self.episodes);
    }

    /// The current traces.
    pub fn traces(&self) -> &Traces<N> {
        &self.traces
    }

    /// One update from the transition `state`, `action`, `reward`, `next`; returns its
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
            Online::<S>::learn(self, &x, &p, action, reward, &x_next, ending);
        (policy_loss, value_loss)
    }
}

impl<S, F: Features<S>, const N: usize> Online<S> for ActorCriticLambda<'_, F, N> {
    type F = F;

    fn features(&self) -> &F {
        &self.features
    }

    fn probabilities(&self, x: &[u32]) -> ActionValues {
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
        reward: f64,
        x_next: &Active,
        ending: Ending,
    ) -> (f64, f64, u32) {
        let gamma = self.config.gamma;
        let actions = self.policy.num_actions();
        let future = match ending {
            Ending::Terminated => 0.0,
            Ending::Continues | Ending::Truncated => self.value.value(x_next),
        };
        let delta = reward + gamma * future - self.value.value(x);

        // z ← z + gradients (the decay by γλ was applied at the end of the previous step).
        let mut evicted = 0u32;
        for &i in x {
            if let Some((entry, was_full)) = self.traces.entry(i) {
                evicted += u32::from(was_full);
                entry.critic += 1.0;
                for (b, z) in entry.actor.iter_mut().enumerate().take(actions) {
                    let indicator = if b == action { 1.0 } else { 0.0 };
                    *z += (self.discount * (indicator - p[b])) as f32;
                }
            }
        }

        // w ← w + α_w·δ·z_w, θ ← θ + α_θ·δ·z_θ; then z ← γλ·z, dropping negligible entries.
        let n = x.len().max(1) as f64;
        let critic_scale = finite_scale(self.config.alpha_value * self.multiplier / n * delta);
        let actor_scale = finite_scale(self.config.alpha_policy * self.multiplier / n * delta);
        let decay = (gamma * self.config.lambda) as f32;
        let threshold = self.config.trace_threshold as f32;
        let features = self.policy.num_features();
        if self.config.entropy > 0.0 {
            let scale = self.config.alpha_policy * self.multiplier / n
                * self.discount
                * self.config.entropy;
            self.policy.entropy_step(x, p, scale);
        }
        let (w, theta) = (self.value.weights_mut(), self.policy.weights_mut());
        let entries = &mut self.traces.entries;
        let mut k = 0;
        while k < entries.len() {
            let e = &mut entries[k];
            let f = e.feature as usize;
            if let Some(weight) = w.get_mut(f) {
                nudge(weight, critic_scale * f64::from(e.critic));
            }
            for (b, z) in e.actor.iter_mut().enumerate().take(actions) {
                if let Some(weight) = theta.get_mut(b * features + f) {
                    nudge(weight, actor_scale * f64::from(*z));
                }
                *z *= decay;
            }
            e.critic *= decay;
            if e.magnitude() < threshold || e.magnitude() == 0.0 {
                entries.swap_remove(k);
            } else {
                k += 1;
            }
        }

        let losses = (
            policy_loss(self.discount * delta, p[action.min(MAX_ACTIONS - 1)]),
            0.5 * delta * delta,
            evicted,
        );
        self.discount *= gamma;
        losses
    }

    fn end_episode(&mut self) {
        self.episodes = self.episodes.saturating_add(1);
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
            gamma: 0.9,
            alpha_policy: 0.3,
            alpha_value: 0.3,
            lambda,
            trace_threshold: 0.0,
            entropy: 0.0,
            schedule: Schedule::Constant,
        }
    }

    #[test]
    fn lambda_zero_is_one_step_actor_critic() {
        let (mut t1, mut w1) = ([0.0f32; 92], [0.0f32; 23]);
        let (mut t2, mut w2) = ([0.0f32; 92], [0.0f32; 23]);
        let one = lambda_config(0.0);
        let config = ActorCriticConfig {
            gamma: one.gamma,
            alpha_policy: one.alpha_policy,
            alpha_value: one.alpha_value,
            entropy: 0.0,
            schedule: one.schedule,
        };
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

    #[test]
    fn termination_does_not_bootstrap_but_truncation_does() {
        let (mut theta, mut w) = ([0.0f32; 92], [0.0f32; 23]);
        let config = ActorCriticConfig {
            gamma: 0.5,
            alpha_policy: 0.0,
            alpha_value: 1.0,
            entropy: 0.0,
            schedule: Schedule::Constant,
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
