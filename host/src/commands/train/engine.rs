//! Training and judging: [`run_one`] trains one run and judges its final policy, [`train`]
//! runs them all in parallel.

use super::settings::Config;
use super::settings::Settings;
use super::{BUFFER, EVAL_GREEDY, EVAL_STOCHASTIC, uniform_starts};
use crate::args::UsageError;
use crate::commands::solve::{self, Solution};
use crate::dispatch::AnyEnv;
use crate::runs;
use tinyrl::actor_critic::{ActorCritic, ActorCriticLambda, TRACE_CAPACITY};
use tinyrl::env::{Environment, GridWorld, StartRule, StepError, ZERO_TORQUE};
use tinyrl::features::{Features, OneHot};
use tinyrl::model::{TabularModel, Tolerance, evaluate_policy, reaches_terminal};
use tinyrl::policy::{EpisodeStats, GridPolicy, Learner, Mode, SoftmaxPolicy, episode_return};
use tinyrl::reinforce::Reinforce;
use tinyrl::rng::Xoshiro256PlusPlus;

/// How a grid run's final policy does, exactly.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GridJudgement {
    /// The greedy action of every state; `None` for terminal states.
    pub(crate) greedy: Vec<Option<usize>>,
    /// Exact value of the greedy policy at the layout's start (`None`: evaluation did not
    /// converge, i.e. at γ = 1 the policy never ends from there).
    pub(crate) v_greedy_start: Option<f64>,
    /// Exact value of the stochastic (softmax) policy at the start.
    pub(crate) v_stochastic_start: Option<f64>,
    /// Non-terminal states whose greedy action is optimal (by value iteration, ties allowed).
    pub(crate) optimal: usize,
    /// Non-terminal states.
    pub(crate) states: usize,
    /// Whether the greedy policy ends (reaches a terminal state) from every state.
    pub(crate) ends_everywhere: bool,
}

/// How an Acrobot run's final policy does over its evaluation episodes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AcrobotJudgement {
    /// Mean undiscounted return of the stochastic policy.
    pub(crate) stochastic: f64,
    /// Mean undiscounted return of the greedy policy.
    pub(crate) greedy: f64,
}

/// The judgement of a run's final policy (recorded as `{"grid": …}` or `{"acrobot": …}`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub(crate) enum Judgement {
    Grid(GridJudgement),
    Acrobot(AcrobotJudgement),
}

/// One run: its learning curve, its final policy weights and how that policy does.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RunOutcome {
    pub(crate) run: u32,
    pub(crate) episodes: Vec<EpisodeStats>,
    /// The policy weights, action-major.
    pub(crate) theta: Vec<f32>,
    /// The value weights (the critic, or REINFORCE's baseline).
    pub(crate) w: Vec<f32>,
    pub(crate) judgement: Judgement,
}

impl RunOutcome {
    /// REINFORCE's episodes cut by the buffer, or AC(λ)'s evicted trace entries.
    pub(crate) fn overflow(&self) -> u64 {
        self.episodes.iter().map(|e| u64::from(e.overflow)).sum()
    }
}

/// Trains run `run` of `settings` and judges its final policy: a pure function of both.
///
/// # Errors
///
/// A [`UsageError`] for settings that do not pass [`Settings::check`]; any error of the core.
pub(crate) fn run_one(settings: &Settings, run: u32) -> anyhow::Result<RunOutcome> {
    let config = settings.config()?;
    let mut rng = tinyrl::rng::stream(settings.seed, u64::from(run));
    let eval_rng = |tag: u64| tinyrl::rng::stream(settings.seed, tag | u64::from(run));
    let (episodes, (theta, w), judgement) = match (AnyEnv::of(settings.env), settings.tiles) {
        (AnyEnv::Grid(world), _) => {
            let training = if uniform_starts(settings.env) {
                world.with_start(StartRule::Uniform)
            } else {
                *world
            };
            let features = OneHot::new(world);
            let theta = vec![0.0f32; features.num_features() * Environment::num_actions(world)];
            let (episodes, weights) = learn(
                config,
                &training,
                features,
                theta,
                settings.episodes,
                &mut rng,
            )?;
            let judgement = judge_grid(settings, world, &weights.0)?;
            (episodes, weights, Judgement::Grid(judgement))
        }
        (AnyEnv::Acrobot(env), tiles) => {
            let coder = tiles.ok_or_else(|| UsageError("acrobot needs a tile coder".into()))?;
            let n = coder.num_features();
            let mut theta = vec![0.0f32; n * env.num_actions()];
            theta[ZERO_TORQUE * n..][..n].fill(settings.idle_preference as f32);
            let (episodes, weights) =
                learn(config, &env, coder, theta, settings.episodes, &mut rng)?;
            let policy = SoftmaxPolicy::new(&weights.0[..], env.num_actions())?;
            let mean = |mode, tag| -> Result<f64, StepError> {
                let mut rng = eval_rng(tag);
                let mut total = 0.0;
                for _ in 0..settings.eval {
                    total += episode_return(&env, &coder, &policy, mode, &mut rng)?;
                }
                Ok(total / f64::from(settings.eval))
            };
            let judgement = AcrobotJudgement {
                stochastic: mean(Mode::Stochastic, EVAL_STOCHASTIC)?,
                greedy: mean(Mode::Greedy, EVAL_GREEDY)?,
            };
            (episodes, weights, Judgement::Acrobot(judgement))
        }
    };
    Ok(RunOutcome {
        run,
        episodes,
        theta,
        w,
        judgement,
    })
}

/// A learner's policy weights θ and value weights w.
type Weights = (Vec<f32>, Vec<f32>);

/// Trains a fresh learner of `config` on `env` from policy weights `theta` (action-major) and
/// a zero critic for `episodes` episodes; returns the per-episode statistics and the policy
/// and value weights.
fn learn<E, F>(
    config: Config,
    env: &E,
    features: F,
    mut theta: Vec<f32>,
    episodes: u32,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<(Vec<EpisodeStats>, Weights)>
where
    E: Environment,
    F: Features<E::State>,
{
    let actions = env.num_actions();
    let mut w = vec![0.0f32; features.num_features()];
    let curve = match config {
        Config::Reinforce(c) => {
            let learner =
                Reinforce::<E::State, F, BUFFER>::new(c, features, actions, &mut theta, &mut w)?;
            drive(&mut { learner }, env, episodes, rng)?
        }
        Config::ActorCritic(c) => {
            let learner = ActorCritic::new::<E::State>(c, features, actions, &mut theta, &mut w)?;
            drive(&mut { learner }, env, episodes, rng)?
        }
        Config::Lambda(c) => {
            let learner = ActorCriticLambda::<F, TRACE_CAPACITY>::new::<E::State>(
                c, features, actions, &mut theta, &mut w,
            )?;
            drive(&mut { learner }, env, episodes, rng)?
        }
    };
    Ok((curve, (theta, w)))
}

fn drive<E: Environment, L: Learner<E>>(
    learner: &mut L,
    env: &E,
    episodes: u32,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Vec<EpisodeStats>, StepError> {
    (0..episodes)
        .map(|_| learner.train_episode(env, rng))
        .collect()
}

/// The greedy actions of `theta` and the exact values of its greedy and stochastic policies.
fn judge_grid(
    settings: &Settings,
    world: &GridWorld,
    theta: &[f32],
) -> anyhow::Result<GridJudgement> {
    let reference = solve::solve(settings.env, settings.common.gamma, Tolerance::default())?;
    let policy = SoftmaxPolicy::new(theta, Environment::num_actions(world))?;
    let features = OneHot::new(world);
    let greedy_policy = GridPolicy::new(features, &policy, Mode::Greedy);
    let greedy: Vec<Option<usize>> = (0..world.num_states())
        .map(|s| {
            world
                .cell_of(s)
                .and_then(|c| greedy_policy.greedy_action(c))
        })
        .collect();
    let value_at_start = |mode| -> anyhow::Result<Option<f64>> {
        let mut v = vec![0.0; world.num_states()];
        let tabular = GridPolicy::new(features, &policy, mode);
        let run = evaluate_policy(
            world,
            settings.common.gamma,
            &tabular,
            Tolerance::default(),
            &mut v,
        )?;
        Ok(run.converged.then_some(v[world.start_index()]))
    };
    let mut reach = vec![false; world.num_states()];
    let ending = reaches_terminal(world, &greedy_policy, &mut reach)?;
    let optimal = greedy
        .iter()
        .zip(&reference.optimal)
        .filter(|(g, best)| g.is_some_and(|a| best.contains(a)))
        .count();
    Ok(GridJudgement {
        states: greedy.iter().flatten().count(),
        optimal,
        v_greedy_start: value_at_start(Mode::Greedy)?,
        v_stochastic_start: value_at_start(Mode::Stochastic)?,
        ends_everywhere: ending == world.num_states(),
        greedy,
    })
}

/// What a setting's runs are judged against, by the kind of environment.
pub(crate) enum Reference {
    /// A grid world and value iteration's solution of it at the training γ.
    Grid(&'static GridWorld, Solution),
    /// Acrobot: no exact solution; its runs are judged by evaluation episodes.
    Acrobot,
}

impl Reference {
    /// The reference of `settings`' environment.
    ///
    /// # Errors
    ///
    /// Value iteration's.
    pub(crate) fn of(settings: &Settings) -> anyhow::Result<Reference> {
        Ok(match AnyEnv::of(settings.env) {
            AnyEnv::Grid(world) => Reference::Grid(
                world,
                solve::solve(settings.env, settings.common.gamma, Tolerance::default())?,
            ),
            AnyEnv::Acrobot(_) => Reference::Acrobot,
        })
    }
}

/// Every run of one setting, with what they are judged against.
pub(crate) struct TrainOutcome {
    pub(crate) settings: Settings,
    pub(crate) runs: Vec<RunOutcome>,
    pub(crate) reference: Reference,
}

/// Runs `runs` runs of `settings` in parallel (results in run order, the same for any number
/// of threads), with a progress bar on a terminal.
///
/// # Errors
///
/// As [`run_one`].
pub(crate) fn train(settings: &Settings, runs: u32) -> anyhow::Result<TrainOutcome> {
    settings.check()?;
    let label = format!("{} runs", settings.algo.name());
    let outcomes = runs::parallel_map(runs as usize, &label, |run| run_one(settings, run as u32));
    Ok(TrainOutcome {
        settings: *settings,
        runs: outcomes.into_iter().collect::<anyhow::Result<_>>()?,
        reference: Reference::of(settings)?,
    })
}

impl TrainOutcome {
    /// The judgements of the grid runs (none on Acrobot), shared by the summary and the text.
    pub(super) fn grid_runs(&self) -> impl Iterator<Item = &GridJudgement> {
        self.runs.iter().filter_map(|r| match &r.judgement {
            Judgement::Grid(g) => Some(g),
            Judgement::Acrobot(_) => None,
        })
    }

    /// The judgements of the Acrobot runs (none on a grid).
    pub(super) fn acrobot_runs(&self) -> impl Iterator<Item = &AcrobotJudgement> {
        self.runs.iter().filter_map(|r| match &r.judgement {
            Judgement::Acrobot(a) => Some(a),
            Judgement::Grid(_) => None,
        })
    }

    /// V*(start) at the training γ (grids).
    pub(crate) fn v_star_start(&self) -> Option<f64> {
        match &self.reference {
            Reference::Grid(world, solution) => Some(solution.values[world.start_index()]),
            Reference::Acrobot => None,
        }
    }
}
