//! Environments as generative models, and the episode layer on top of them.
//!
//! An [`Environment`] is a pure function `step(state, action, rng)`: it never holds the current
//! state, so a planner can branch from any state and a fuzzer can feed it any state. States are
//! `Copy`. Time limits and the difference between *termination* (the task ended) and
//! *truncation* (the clock ran out) live in [`Episode`], as in Gymnasium.
//!
//! The grid worlds are all one engine, [`GridWorld`], configured by a [`Layout`]; they also
//! expose their exact transition model through [`crate::model::TabularModel`].

mod acrobot;
mod cat_monsters;
mod cliff_walking;
mod grid;
mod gridworld;

pub use acrobot::{Acrobot, AcrobotState, MAX_VELOCITY_1, MAX_VELOCITY_2, ZERO_TORQUE};
pub use cat_monsters::{CAT_MONSTERS, CAT_MONSTERS_CS687};
pub use cliff_walking::{CLIFF_WALKING, CLIFF_WALKING_TERMINAL};
pub use grid::{
    Action, Cell, CellKind, CliffRule, GridWorld, Layout, LayoutError, MAX_CELLS, Rewards, Slip,
    StartRule, TwoStepRollouts, TwoSteps,
};
pub use gridworld::GRIDWORLD;

use core::fmt;
use rand_core::RngCore;

/// What one call of [`Environment::step`] produced. The reward is `f64`; the search's steps
/// ([`Environment::step_f32`]) carry it as `f32`, the precision of its statistics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<S, R = f64> {
    /// The state entered.
    pub state: S,
    /// The reward for this transition.
    pub reward: R,
    /// Whether `state` ends the episode (a terminal state: its value is 0).
    pub terminated: bool,
}

impl<S> Step<S> {
    /// The same step with its reward rounded to `f32`.
    ///
    /// ```
    /// use tinyrl::env::Step;
    /// let step = Step { state: 3u8, reward: -0.05, terminated: false };
    /// assert_eq!(step.to_f32().reward, -0.05f32);
    /// ```
    pub fn to_f32(self) -> Step<S, f32> {
        Step {
            state: self.state,
            reward: self.reward as f32,
            terminated: self.terminated,
        }
    }
}

/// Why a step was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepError {
    /// The action index is not below the number of actions.
    InvalidAction {
        /// The action given.
        action: usize,
        /// How many actions the environment has.
        actions: usize,
    },
    /// The state is not one the environment can be in (off the grid, inside a wall, NaN,
    /// outside the velocity bounds …).
    InvalidState,
    /// The state is terminal: nothing follows it.
    TerminalState,
    /// The episode has already terminated or been truncated.
    EpisodeOver,
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::InvalidAction { action, actions } => {
                write!(
                    f,
                    "action {action} is out of range: allowed are 0 to {}",
                    actions.saturating_sub(1)
                )
            }
            Self::InvalidState => f.write_str("the state is not a valid state of the environment"),
            Self::TerminalState => f.write_str("the state is terminal: no step can follow it"),
            Self::EpisodeOver => f.write_str("the episode is over: start a new one"),
        }
    }
}

impl core::error::Error for StepError {}

/// A Markov decision process given as a generative model.
///
/// Implementations are pure: `step` reads `self` and the state, draws any randomness from
/// `rng`, and returns the successor. The same `(state, action)` and generator state always give
/// the same result.
pub trait Environment {
    /// A complete description of the situation; small and `Copy` so searches can store it.
    type State: Copy + PartialEq + fmt::Debug;

    /// The number of actions; actions are `0..num_actions()` in every state.
    fn num_actions(&self) -> usize;

    /// Draws a start state from the environment's start distribution.
    fn initial_state<R: RngCore + ?Sized>(&self, rng: &mut R) -> Self::State;

    /// Whether `state` is terminal (it ends the episode and has value 0).
    fn is_terminal(&self, state: &Self::State) -> bool;

    /// Samples the successor of `state` under `action`.
    ///
    /// # Errors
    ///
    /// [`StepError::InvalidAction`] for an action out of range, [`StepError::InvalidState`]
    /// for a state the environment cannot be in, [`StepError::TerminalState`] for a terminal
    /// state.
    fn step<R: RngCore + ?Sized>(
        &self,
        state: &Self::State,
        action: usize,
        rng: &mut R,
    ) -> Result<Step<Self::State>, StepError>;

    /// The default episode length after which [`Episode`] truncates.
    fn time_limit(&self) -> u32;

    /// Samples the successor of `state` under a uniformly random action, as a random rollout
    /// steps. The default draws the action with [`rng::below`](crate::rng::below) and then
    /// calls [`Environment::step`]; an environment may draw both from fewer random bits if
    /// the joint distribution stays the same.
    ///
    /// # Errors
    ///
    /// As [`Environment::step`].
    fn random_step<R: RngCore + ?Sized>(
        &self,
        state: &Self::State,
        rng: &mut R,
    ) -> Result<Step<Self::State>, StepError> {
        let action = crate::rng::below(rng, self.num_actions() as u32) as usize;
        self.step(state, action, rng)
    }

    /// [`Environment::step`] with the reward in `f32`, as the search's statistics hold it:
    /// the same draws and the same successor. The default rounds the `f64` reward; an
    /// environment that knows its rewards in `f32` can skip the conversion, a software routine
    /// on a Cortex-M4F (single-precision FPU) or an FPU-less core.
    ///
    /// # Errors
    ///
    /// As [`Environment::step`].
    fn step_f32<R: RngCore + ?Sized>(
        &self,
        state: &Self::State,
        action: usize,
        rng: &mut R,
    ) -> Result<Step<Self::State, f32>, StepError> {
        self.step(state, action, rng).map(Step::to_f32)
    }

    /// [`Environment::step_f32`], told whether `state` was `reached`: returned by a step of
    /// this environment and not terminal — as every node below a search tree's root holds.
    /// The same draws and the same successor either way, and an action out of range is
    /// still refused. For a reached state an environment may skip the checks of the state
    /// that it always passes (the default checks them); given a state falsely said to be
    /// reached it may return any successor, but it must not panic.
    ///
    /// # Errors
    ///
    /// As [`Environment::step`] (only [`StepError::InvalidAction`] if it skips the checks).
    fn step_f32_from<R: RngCore + ?Sized>(
        &self,
        state: &Self::State,
        action: usize,
        reached: bool,
        rng: &mut R,
    ) -> Result<Step<Self::State, f32>, StepError> {
        let _ = reached;
        self.step_f32(state, action, rng)
    }

    /// The discounted return, in `f32`, of a uniformly random walk from `state` for at most
    /// `steps` steps or until a terminal state: the study's random rollout. Each step is a
    /// [`Environment::random_step`] with its reward rounded to `f32`; the return is summed as
    /// `total += discount · reward`, `discount *= gamma` after every step but a terminal one.
    /// 0 from a terminal state or for no steps. An environment may walk faster on its own
    /// representation if it makes the same draws and gets the same bits, or take its steps
    /// from fewer random bits if it says how far from exact that leaves their distribution
    /// (a grid takes two steps from each draw: [`GridWorld`]'s `random_return`).
    ///
    /// # Errors
    ///
    /// As [`Environment::step`].
    ///
    /// ```
    /// use tinyrl::env::{Cell, Environment, CLIFF_WALKING};
    /// let mut rng = tinyrl::rng::seeded(0);
    /// let g = CLIFF_WALKING.random_return(&Cell::new(3, 0), 5, 0.5, &mut rng)?;
    /// assert!(g <= -1.0 - 0.5 - 0.25 - 0.125 - 0.0625); // -1 or -100 per step
    /// # Ok::<(), tinyrl::env::StepError>(())
    /// ```
    fn random_return<R: RngCore + ?Sized>(
        &self,
        state: &Self::State,
        steps: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        if steps == 0 || self.is_terminal(state) {
            return Ok(0.0);
        }
        discounted_walk(*state, steps, gamma, |s| self.random_step(s, &mut *rng))
    }
}

/// The discounted `f32` return of at most `steps` steps of `next` from `state`, up to and
/// including a terminal one: the sum every random rollout shares, so that a faster walk of
/// an environment gets the default's bits. The caller rules out a terminal start.
pub(crate) fn discounted_walk<S: Copy>(
    mut state: S,
    steps: u32,
    gamma: f32,
    mut next: impl FnMut(&S) -> Result<Step<S>, StepError>,
) -> Result<f32, StepError> {
    let (mut total, mut discount) = (0.0f32, 1.0f32);
    for _ in 0..steps {
        let step = next(&state)?;
        total += discount * step.reward as f32;
        if step.terminated {
            break;
        }
        discount *= gamma;
        state = step.state;
    }
    Ok(total)
}

/// What one step of an [`Episode`] produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStep<S> {
    /// The state entered.
    pub state: S,
    /// The reward for this step.
    pub reward: f64,
    /// The episode ended in a terminal state.
    pub terminated: bool,
    /// The episode hit its time limit in a non-terminal state. A learner should bootstrap from
    /// `state`'s value here, never after termination.
    pub truncated: bool,
}

/// An episode: a current state, a step counter and a time limit over an [`Environment`].
///
/// ```
/// use tinyrl::env::{Episode, CLIFF_WALKING};
/// let mut rng = tinyrl::rng::seeded(0);
/// let mut episode = Episode::new(&CLIFF_WALKING, CLIFF_WALKING.start_cell(), 2);
/// let first = episode.step(0, &mut rng).unwrap(); // up
/// assert!(!first.truncated);
/// let second = episode.step(0, &mut rng).unwrap();
/// assert!(second.truncated && !second.terminated);
/// assert!(episode.step(0, &mut rng).is_err());
/// ```
#[derive(Clone, Debug)]
pub struct Episode<'e, E: Environment> {
    env: &'e E,
    state: E::State,
    steps: u32,
    limit: u32,
    over: bool,
}

impl<'e, E: Environment> Episode<'e, E> {
    /// An episode starting in `state` that truncates after `limit` steps.
    pub fn new(env: &'e E, state: E::State, limit: u32) -> Self {
        let over = env.is_terminal(&state) || limit == 0;
        Self {
            env,
            state,
            steps: 0,
            limit,
            over,
        }
    }

    /// An episode from a state drawn from the start distribution, with the environment's
    /// default time limit.
    pub fn start<R: RngCore + ?Sized>(env: &'e E, rng: &mut R) -> Self {
        Self::new(env, env.initial_state(rng), env.time_limit())
    }

    /// The current state.
    pub fn state(&self) -> E::State {
        self.state
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Whether the episode has terminated or been truncated.
    pub fn is_over(&self) -> bool {
        self.over
    }

    /// Takes `action` in the current state.
    ///
    /// # Errors
    ///
    /// [`StepError::EpisodeOver`] once the episode is over, and any error of
    /// [`Environment::step`].
    pub fn step<R: RngCore + ?Sized>(
        &mut self,
        action: usize,
        rng: &mut R,
    ) -> Result<EpisodeStep<E::State>, StepError> {
        if self.over {
            return Err(StepError::EpisodeOver);
        }
        let step = self.env.step(&self.state, action, rng)?;
        self.steps += 1;
        self.state = step.state;
        let truncated = !step.terminated && self.steps >= self.limit;
        self.over = step.terminated || truncated;
        Ok(EpisodeStep {
            state: step.state,
            reward: step.reward,
            terminated: step.terminated,
            truncated,
        })
    }
}

/// The environments that ship with tinyrl, by their command-line ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EnvId {
    /// [`GRIDWORLD`]: the 687-Gridworld.
    Gridworld,
    /// [`CAT_MONSTERS`]: Cat vs Monsters as the study laid it out.
    CatMonsters,
    /// [`CAT_MONSTERS_CS687`]: Cat vs Monsters as the course laid it out.
    CatMonstersCs687,
    /// [`CLIFF_WALKING`]: the cliff sends the agent back to the start.
    CliffWalking,
    /// [`CLIFF_WALKING_TERMINAL`]: the cliff ends the episode.
    CliffWalkingTerminal,
    /// [`Acrobot`]: Gymnasium's Acrobot-v1.
    Acrobot,
}

impl EnvId {
    /// Every environment, in the order the CLI lists them.
    pub const ALL: [EnvId; 6] = [
        EnvId::Gridworld,
        EnvId::CatMonsters,
        EnvId::CatMonstersCs687,
        EnvId::CliffWalking,
        EnvId::CliffWalkingTerminal,
        EnvId::Acrobot,
    ];

    /// The id used on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            EnvId::Gridworld => "gridworld",
            EnvId::CatMonsters => "cat-monsters",
            EnvId::CatMonstersCs687 => "cat-monsters-cs687",
            EnvId::CliffWalking => "cliff-walking",
            EnvId::CliffWalkingTerminal => "cliff-walking-terminal",
            EnvId::Acrobot => "acrobot",
        }
    }

    /// The environment with command-line id `name`.
    ///
    /// ```
    /// use tinyrl::env::EnvId;
    /// assert_eq!(EnvId::from_name("acrobot"), Some(EnvId::Acrobot));
    /// assert_eq!(EnvId::from_name("pong"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<EnvId> {
        Self::ALL.into_iter().find(|id| id.name() == name)
    }

    /// One line on what the environment is.
    pub const fn description(self) -> &'static str {
        match self {
            EnvId::Gridworld => "687-Gridworld: 5x5, slippery moves, water -10, goal +10",
            EnvId::CatMonsters => {
                "Cat vs Monsters (study layout): monsters -8, food +10, -0.05 per move"
            }
            EnvId::CatMonstersCs687 => "Cat vs Monsters (CS 687 layout): second monster at (4,1)",
            EnvId::CliffWalking => "Cliff Walking 4x12: -1 per move, cliff -100 and back to start",
            EnvId::CliffWalkingTerminal => {
                "Cliff Walking 4x12 where stepping into the cliff ends the episode"
            }
            EnvId::Acrobot => {
                "Acrobot-v1: swing a two-link pendulum's tip above the bar; -1 per step"
            }
        }
    }

    /// The discount factor the original study used with this environment for planning.
    pub const fn default_gamma(self) -> f64 {
        match self {
            EnvId::Gridworld => 0.99,
            EnvId::CatMonsters | EnvId::CatMonstersCs687 => 0.925,
            EnvId::CliffWalking | EnvId::CliffWalkingTerminal => 0.9,
            EnvId::Acrobot => 1.0,
        }
    }

    /// The grid world behind this id, or `None` for Acrobot.
    pub const fn grid(self) -> Option<&'static GridWorld> {
        match self {
            EnvId::Gridworld => Some(&GRIDWORLD),
            EnvId::CatMonsters => Some(&CAT_MONSTERS),
            EnvId::CatMonstersCs687 => Some(&CAT_MONSTERS_CS687),
            EnvId::CliffWalking => Some(&CLIFF_WALKING),
            EnvId::CliffWalkingTerminal => Some(&CLIFF_WALKING_TERMINAL),
            EnvId::Acrobot => None,
        }
    }
}

impl fmt::Display for EnvId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
