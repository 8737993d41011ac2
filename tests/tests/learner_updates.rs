//! One update of each learner against numbers worked out by hand, on a two-state chain with
//! hand-picked features:
//!
//! ```text
//! s0 --(reward 1)--> s1 --(reward 2)--> T (terminal)      every action moves right
//! x(s0) = {0}   x(s1) = {1, 2}   x(T) = {3}               4 features, 2 actions
//! ```
//!
//! γ = 0.5, α_θ = 0.4, α_w = 0.3, no entropy, θ = 0 (so π is uniform, ½ each), and
//! w = [1, 0.5, 0.25, 4], so v(s0) = 1, v(s1) = 0.75 and the terminal state's features are
//! worth 4: a learner that bootstraps from a terminal state is off by γ·4 = 2. The two
//! features of s1 make every step size there divide by n = 2. Actions are chosen by a
//! scripted random source (0 draws action 0, `u64::MAX` action 1): A0 = 0 in s0, A1 = 1 in s1.
//!
//! The expected weights below are written out as numbers, each derived in its comment.

use rand_core::RngCore;
use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, Ending,
};
use tinyrl::env::{Environment, Step, StepError};
use tinyrl::features::{Active, Features};
use tinyrl::policy::{ActorWeight, EpisodeStats, Learner, LearnerConfig, Linear, Schedule};
use tinyrl::reinforce::{Reinforce, ReinforceConfig};

const S0: u8 = 0;
const S1: u8 = 1;
const T: u8 = 2;
const GAMMA: f64 = 0.5;
const ALPHA_POLICY: f64 = 0.4;
const ALPHA_VALUE: f64 = 0.3;
/// The plain algorithm with these constants, for all three learners.
const COMMON: LearnerConfig = LearnerConfig::plain(GAMMA, ALPHA_POLICY, ALPHA_VALUE);
const W0: [f32; 4] = [1.0, 0.5, 0.25, 4.0];

/// The chain, cut after `limit` steps.
struct Chain {
    limit: u32,
}

impl Environment for Chain {
    type State = u8;

    fn num_actions(&self) -> usize {
        2
    }

    fn initial_state<R: RngCore + ?Sized>(&self, _: &mut R) -> u8 {
        S0
    }

    fn is_terminal(&self, state: &u8) -> bool {
        *state == T
    }

    fn step<R: RngCore + ?Sized>(
        &self,
        state: &u8,
        _action: usize,
        _: &mut R,
    ) -> Result<Step<u8>, StepError> {
        let (state, reward) = match *state {
            S0 => (S1, 1.0),
            S1 => (T, 2.0),
            _ => return Err(StepError::TerminalState),
        };
        Ok(Step {
            state,
            reward,
            terminated: state == T,
        })
    }

    fn time_limit(&self) -> u32 {
        self.limit
    }
}

/// x(s0) = {0}, x(s1) = {1, 2}, x(T) = {3}.
#[derive(Clone, Copy)]
struct ChainFeatures;

impl Features<u8> for ChainFeatures {
    fn num_features(&self) -> usize {
        4
    }

    fn active(&self, state: &u8) -> Active {
        let indices: &[u32] = match *state {
            S0 => &[0],
            S1 => &[1, 2],
            _ => &[3],
        };
        Active::from_slice(indices).unwrap()
    }
}

/// Hands out the words it was given, in order: 0 makes a categorical draw pick the first
/// action, `u64::MAX` the last.
struct Scripted(Vec<u64>);

impl RngCore for Scripted {
    fn next_u32(&mut self) -> u32 {
        self.next_u64() as u32
    }

    fn next_u64(&mut self) -> u64 {
        assert!(!self.0.is_empty(), "the script ran out");
        self.0.remove(0)
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        for byte in dest {
            *byte = self.next_u64() as u8;
        }
    }
}

/// A0 = 0, A1 = 1.
fn actions() -> Scripted {
    Scripted(vec![0, u64::MAX])
}

/// θ, action-major: `[θ(a0, f0..f3), θ(a1, f0..f3)]`, and w.
type Weights = ([f32; 8], [f32; 4]);

/// The weights after the first step s0 → s1 of every learner here (worked out at
/// [`ACTOR_CRITIC_EPISODE`]'s step 1): δ = 1 + γ·v(s1) − v(s0) = 0.375, so w0 = 1 + 0.3·0.375
/// and θ(·, f0) = ±0.4·0.375·½ = ±0.075.
const FIRST_STEP: Weights = (
    [0.075, 0.0, 0.0, 0.0, -0.075, 0.0, 0.0, 0.0],
    [1.1125, 0.5, 0.25, 4.0],
);

fn assert_weights(what: &str, learner: &impl Linear, expected: Weights) {
    let (policy, value) = (learner.policy(), learner.value());
    let (theta, w) = (policy.weights(), value.weights());
    let close = |got: &[f32], want: &[f32]| {
        got.len() == want.len() && got.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6)
    };
    assert!(
        close(theta, &expected.0) && close(w, &expected.1),
        "{what}: θ {theta:?}, w {w:?}; expected {expected:?}"
    );
}

/// Trains `learner` for one episode of the chain cut after `limit` steps, actions scripted.
fn episode(learner: &mut impl Learner<Chain>, limit: u32) -> EpisodeStats {
    learner
        .train_episode(&Chain { limit }, &mut actions())
        .unwrap()
}

fn reinforce<'w>(theta: &'w mut [f32], w: &'w mut [f32]) -> Reinforce<'w, u8, ChainFeatures, 8> {
    let config = ReinforceConfig {
        common: COMMON,
        normalise: 0.0,
        state_scale: None,
        restore_entropy: false,
        sharpen: None,
        first_visit: false,
    };
    Reinforce::new(config, ChainFeatures, 2, theta, w).unwrap()
}

/// One REINFORCE episode s0 → s1 → T.
///
/// Returns: G1 = 2; G0 = 1 + γ·2 = 2 (T's value 4 is never added).
/// t = 0: δ = G0 − v(s0) = 1; w0 += 0.3/1·1 = 0.3 → 1.3;
///        θ(·, f0) += 0.4/1 · γ⁰ · 1 · (1[b = 0] − ½) = ±0.2.
/// t = 1: δ = G1 − v(s1) = 1.25; w1, w2 += 0.3/2·1.25 = 0.1875 → 0.6875, 0.4375;
///        θ(·, f1), θ(·, f2) += 0.4/2 · γ¹ · 1.25 · (1[b = 1] − ½) = ∓0.0625.
#[test]
fn one_reinforce_episode() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut learner = reinforce(&mut theta, &mut w);
    let stats = episode(&mut learner, 10);
    assert_eq!(
        (stats.length, stats.total_reward, stats.truncated),
        (2, 3.0, false)
    );
    assert_weights(
        "REINFORCE",
        &learner,
        (
            [0.2, -0.0625, -0.0625, 0.0, -0.2, 0.0625, 0.0625, 0.0],
            [1.3, 0.6875, 0.4375, 4.0],
        ),
    );
}

/// REINFORCE cut by the time limit in s1 completes the return with γ·v(s1):
/// G0 = 1 + 0.5·0.75 = 1.375, δ = 0.375, the same update as [`FIRST_STEP`].
#[test]
fn reinforce_bootstraps_on_truncation() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut learner = reinforce(&mut theta, &mut w);
    let stats = episode(&mut learner, 1);
    assert_eq!((stats.length, stats.truncated), (1, true));
    assert_weights("REINFORCE, truncated", &learner, FIRST_STEP);
}

/// With `restore_entropy` the episode after a cut one trains with the undecayed β: three
/// episodes cut after one step, with β 1 halved after every episode, train exactly as with a
/// constant β 1 (the policy is no longer uniform from the second episode, so β matters:
/// halving it without the restore trains differently); episodes that end train as without it.
#[test]
fn reinforce_restores_the_entropy_after_a_cut_episode() {
    let halving = Schedule::StepDecay {
        factor: 0.5,
        every: 1,
    };
    let train = |restore_entropy, entropy_schedule, limit| {
        let (mut theta, mut w) = ([0.0f32; 8], W0);
        let config = ReinforceConfig {
            common: LearnerConfig {
                entropy: 1.0,
                entropy_schedule,
                ..COMMON
            },
            normalise: 0.0,
            state_scale: None,
            restore_entropy,
            sharpen: None,
            first_visit: false,
        };
        let mut learner =
            Reinforce::<_, _, 8>::new(config, ChainFeatures, 2, &mut theta, &mut w).unwrap();
        for _ in 0..3 {
            assert_eq!(episode(&mut learner, limit).truncated, limit == 1);
        }
        drop(learner);
        (theta, w)
    };
    assert_eq!(train(true, halving, 1), train(false, Schedule::Constant, 1));
    assert_ne!(
        train(false, halving, 1),
        train(false, Schedule::Constant, 1)
    );
    assert_eq!(train(true, halving, 10), train(false, halving, 10));
}

/// x(s0) = x(s1) = {0}, x(T) = {3}: both steps of the chain are in one state, as the steps
/// of an episode that loops are.
#[derive(Clone, Copy)]
struct OneState;

impl Features<u8> for OneState {
    fn num_features(&self) -> usize {
        4
    }

    fn active(&self, state: &u8) -> Active {
        let indices: &[u32] = if *state == T { &[3] } else { &[0] };
        Active::from_slice(indices).unwrap()
    }
}

/// With `first_visit` the second visit of a state-action in an episode takes no policy step,
/// the baseline still learns from it (and its loss is counted), and another action in the
/// same state still steps.
///
/// Chain under [`OneState`], v(s0) = v(s1) = w0 = 1; G1 = 2, G0 = 1 + γ·2 = 2.
/// t = 0: δ = 2 − 1 = 1; w0 → 1 + 0.3·1 = 1.3; θ(·, f0) += 0.4 · 1 · (1[b = 0] − ½) = ±0.2.
/// t = 1: δ = 2 − 1.3 = 0.7; w0 → 1.3 + 0.3·0.7 = 1.51; π(0 | f0) = 1/(1 + e^−0.4) = 0.598688.
///        A1 = 0 (seen at t = 0): with first visits no step, θ stays ±0.2; without,
///        θ(0, f0) += 0.4 · γ · 0.7 · (1 − 0.598688) = 0.0561837 → ±0.2561837.
///        A1 = 1 (first seen): θ(1, f0) += 0.14 · (1 − 0.401312) → −0.1161837, θ(0, f0) → 0.1161837
///        either way.
#[test]
fn first_visit_reinforce_steps_the_policy_once_per_state_action() {
    let train = |first_visit, second_action| {
        let (mut theta, mut w) = ([0.0f32; 8], W0);
        let config = ReinforceConfig {
            common: COMMON,
            normalise: 0.0,
            state_scale: None,
            restore_entropy: false,
            sharpen: None,
            first_visit,
        };
        let mut learner =
            Reinforce::<_, _, 8>::new(config, OneState, 2, &mut theta, &mut w).unwrap();
        let stats = learner
            .train_episode(&Chain { limit: 10 }, &mut Scripted(vec![0, second_action]))
            .unwrap();
        let policy = learner.policy();
        let (t0, t1) = (policy.weights()[0], policy.weights()[4]);
        let w0 = learner.value().weights()[0];
        assert!((w0 - 1.51).abs() < 1e-6, "w0 {w0}");
        // The value loss counts both steps, skipped policy step or not: (½·1² + ½·0.7²)/2.
        assert!(
            (stats.value_loss - 0.3725).abs() < 1e-6,
            "{}",
            stats.value_loss
        );
        assert_eq!(t0, -t1);
        t0
    };
    let close = |got: f32, want: f32| (got - want).abs() < 1e-6;
    assert!(close(train(true, 0), 0.2));
    assert!(close(train(false, 0), 0.2561837));
    assert!(close(train(true, u64::MAX), 0.1161837));
    assert!(close(train(false, u64::MAX), 0.1161837));
}

fn actor_critic<'w>(theta: &'w mut [f32], w: &'w mut [f32]) -> ActorCritic<'w, ChainFeatures> {
    let config = ActorCriticConfig { common: COMMON };
    ActorCritic::new::<u8>(config, ChainFeatures, 2, theta, w).unwrap()
}

/// One-step Actor-Critic over the episode s0 → s1 → T.
///
/// Step 1 (I = 1): δ = 1 + γ·v(s1) − v(s0) = 0.375; w0 += 0.3/1·0.375 → 1.1125;
///                 θ(·, f0) += 0.4/1 · 1 · 0.375 · (1[b = 0] − ½) = ±0.075.
/// Step 2 (I = γ = 0.5): δ = 2 − v(s1) = 1.25 (terminal: no γ·v(T) = 2);
///                 w1, w2 += 0.3/2·1.25 = 0.1875; θ(·, f1/f2) += 0.4/2 · 0.5 · 1.25 · (1[b = 1] − ½)
///                 = ∓0.0625.
const ACTOR_CRITIC_EPISODE: Weights = (
    [0.075, -0.0625, -0.0625, 0.0, -0.075, 0.0625, 0.0625, 0.0],
    [1.1125, 0.6875, 0.4375, 4.0],
);

#[test]
fn one_step_actor_critic_by_hand() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut ac = actor_critic(&mut theta, &mut w);
    ac.begin_episode();
    ac.update(&S0, 0, 1.0, &S1, Ending::Continues);
    assert_weights("AC, step 1", &ac, FIRST_STEP);
    ac.update(&S1, 1, 2.0, &T, Ending::Terminated);
    assert_weights("AC, step 2", &ac, ACTOR_CRITIC_EPISODE);
}

/// The episode loop passes the right ending: the same episode by `train_episode` gives the
/// same weights, and cut by the time limit in s1 it bootstraps from v(s1) as in step 1.
#[test]
fn one_step_actor_critic_episodes_by_hand() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut ac = actor_critic(&mut theta, &mut w);
    assert!(!episode(&mut ac, 10).truncated);
    assert_weights("AC, episode", &ac, ACTOR_CRITIC_EPISODE);
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut ac = actor_critic(&mut theta, &mut w);
    assert!(episode(&mut ac, 1).truncated);
    assert_weights("AC, truncated", &ac, FIRST_STEP);
}

fn lambda<'w>(theta: &'w mut [f32], w: &'w mut [f32]) -> ActorCriticLambda<'w, ChainFeatures, 8> {
    let config = ActorCriticLambdaConfig {
        common: COMMON,
        lambda: 0.5,
        trace_threshold: 0.0,
    };
    ActorCriticLambda::new::<u8>(config, ChainFeatures, 2, theta, w).unwrap()
}

/// AC(λ) with λ = 0.5 (so γλ = 0.25) over s0 → s1 → T.
///
/// Step 1 (I = 1): z_w = e0, z_θ(·, f0) = ±½; δ = 0.375: the same as one-step AC,
///                 w0 → 1.1125, θ(·, f0) = ±0.075. Then z ← 0.25·z: z_w(f0) = 0.25,
///                 z_θ(·, f0) = ±0.125.
/// Step 2 (I = 0.5): z_w(f1), z_w(f2) = 1; z_θ(·, f1/f2) = 0.5·(1[b = 1] − ½) = ∓0.25;
///                 δ = 2 − v(s1) = 1.25 (no bootstrap from T); step sizes over n = 2:
///                 w += 0.3/2 · 1.25 · z_w = 0.1875·z_w: w0 → 1.1125 + 0.046875 = 1.159375,
///                 w1, w2 → 0.6875, 0.4375;
///                 θ += 0.4/2 · 1.25 · z_θ = 0.25·z_θ: θ(·, f0) → ±(0.075 + 0.03125) = ±0.10625,
///                 θ(·, f1/f2) → ∓0.0625.
///                 Then z ← 0.25·z: z_w = [0.0625, 0.25, 0.25].
#[test]
fn one_actor_critic_lambda_step_by_hand() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut ac = lambda(&mut theta, &mut w);
    ac.begin_episode();
    ac.update(&S0, 0, 1.0, &S1, Ending::Continues);
    assert_weights("AC(λ), step 1", &ac, FIRST_STEP);
    ac.update(&S1, 1, 2.0, &T, Ending::Terminated);
    assert_weights(
        "AC(λ), step 2",
        &ac,
        (
            [
                0.10625, -0.0625, -0.0625, 0.0, -0.10625, 0.0625, 0.0625, 0.0,
            ],
            [1.159375, 0.6875, 0.4375, 4.0],
        ),
    );
    let traces = ac.traces();
    let mut critic: Vec<(u32, f64)> = traces
        .entries()
        .iter()
        .map(|e| (e.feature, f64::from(e.critic * traces.scale())))
        .collect();
    critic.sort_by_key(|&(f, _)| f);
    assert_eq!(critic, [(0, 0.0625), (1, 0.25), (2, 0.25)]);
}

/// AC(λ)'s episode loop bootstraps on truncation: cut in s1, δ = 0.375 as in step 1.
#[test]
fn actor_critic_lambda_bootstraps_on_truncation() {
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let mut ac = lambda(&mut theta, &mut w);
    assert!(episode(&mut ac, 1).truncated);
    assert_weights("AC(λ), truncated", &ac, FIRST_STEP);
}

/// The chain's learners with [`ActorWeight::Even`]: the actor's step in s1 is weighted 1,
/// not I = γ = 0.5, so it doubles; the critic and the step in s0 (I = 1) are as before.
///
/// REINFORCE t = 1: θ(·, f1/f2) += 0.4/2 · 1 · 1.25 · (1[b = 1] − ½) = ∓0.125.
/// AC step 2: θ(·, f1/f2) += 0.4/2 · 1 · 1.25 · (1[b = 1] − ½) = ∓0.125.
/// AC(λ) step 2: z_θ(·, f1/f2) = 1·(1[b = 1] − ½) = ∓0.5, θ(·, f1/f2) += 0.25·z_θ = ∓0.125;
///               θ(·, f0) gets 0.25 · ±0.125 as before, → ±0.10625.
#[test]
fn even_actor_weight_steps_late_states_in_full() {
    let even = LearnerConfig {
        actor_weight: ActorWeight::Even,
        ..COMMON
    };
    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let config = ReinforceConfig {
        common: even,
        normalise: 0.0,
        state_scale: None,
        restore_entropy: false,
        sharpen: None,
        first_visit: false,
    };
    let mut learner =
        Reinforce::<_, _, 8>::new(config, ChainFeatures, 2, &mut theta, &mut w).unwrap();
    episode(&mut learner, 10);
    assert_weights(
        "REINFORCE, even",
        &learner,
        (
            [0.2, -0.125, -0.125, 0.0, -0.2, 0.125, 0.125, 0.0],
            [1.3, 0.6875, 0.4375, 4.0],
        ),
    );

    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let config = ActorCriticConfig { common: even };
    let mut ac = ActorCritic::new::<u8>(config, ChainFeatures, 2, &mut theta, &mut w).unwrap();
    episode(&mut ac, 10);
    assert_weights(
        "AC, even",
        &ac,
        (
            [0.075, -0.125, -0.125, 0.0, -0.075, 0.125, 0.125, 0.0],
            ACTOR_CRITIC_EPISODE.1,
        ),
    );

    let (mut theta, mut w) = ([0.0f32; 8], W0);
    let config = ActorCriticLambdaConfig {
        common: even,
        lambda: 0.5,
        trace_threshold: 0.0,
    };
    let mut ac =
        ActorCriticLambda::<_, 8>::new::<u8>(config, ChainFeatures, 2, &mut theta, &mut w).unwrap();
    episode(&mut ac, 10);
    assert_weights(
        "AC(λ), even",
        &ac,
        (
            [0.10625, -0.125, -0.125, 0.0, -0.10625, 0.125, 0.125, 0.0],
            [1.159375, 0.6875, 0.4375, 4.0],
        ),
    );
}
