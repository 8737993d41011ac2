//! `tinyrl train`: REINFORCE with baseline, one-step Actor-Critic or Actor-Critic(λ) on any
//! environment over independent runs, with learning curves, and the learned policy judged
//! exactly against value iteration (grids) or by evaluation episodes (Acrobot).
//!
//! One run is [`run_one`], a pure function of the [`Settings`] and the run index: it trains
//! from `rng::stream(seed, run)` and evaluates from two streams of its own (tagged indices that
//! no training run uses), so `tinyrl reproduce` can call it as a unit of work and results never
//! depend on the number of threads.

use crate::args::UsageError;
use crate::commands::solve::{self, Solution};
use crate::plot::{Band, BandChart, PolicyPanel};
use crate::{args, grid_view, output, plot, runs};
use clap::ValueEnum;
use serde_json::{Map, Value, json};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, TRACE_CAPACITY,
};
use tinyrl::env::{Acrobot, Action, EnvId, Environment, GridWorld, StartRule, StepError};
use tinyrl::features::{Features, NARROW_VELOCITY_SPAN, OneHot, TileCoder, TileError, TileShape};
use tinyrl::model::{ActionSet, TabularModel, Tolerance, evaluate_policy, reaches_terminal};
use tinyrl::policy::{
    EpisodeStats, GridPolicy, LearnError, Learner, Mode, Schedule, SoftmaxPolicy, episode_return,
};
use tinyrl::reinforce::{Reinforce, ReinforceConfig};
use tinyrl::rng::Xoshiro256PlusPlus;

/// REINFORCE's episode buffer: the longest time limit of the bundled environments (grids
/// 1000, Acrobot 500), so only an unusual environment fills it (reported as overflow).
pub const BUFFER: usize = 1000;

/// The largest tile table accepted: 2^24 entries, 256 MiB of weights per run for 3 actions.
pub const MAX_TABLE: u32 = 1 << 24;

/// Stream index tags of the evaluation episodes (run indices are `u32`, so never collide).
const EVAL_STOCHASTIC: u64 = 1 << 62;
const EVAL_GREEDY: u64 = 1 << 63;

/// Curves longer than this many points are averaged over windows of episodes.
const CURVE_POINTS: usize = 250;

/// The learning algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Algo {
    /// REINFORCE with baseline (Sutton & Barto §13.4).
    Reinforce,
    /// One-step Actor-Critic (§13.5).
    ActorCritic,
    /// Actor-Critic with sparse eligibility traces (§13.6).
    ActorCriticLambda,
}

impl Algo {
    /// Every algorithm, in the order of `--help`.
    pub const ALL: [Algo; 3] = [Algo::Reinforce, Algo::ActorCritic, Algo::ActorCriticLambda];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Reinforce => "reinforce",
            Algo::ActorCritic => "actor-critic",
            Algo::ActorCriticLambda => "actor-critic-lambda",
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Learning algorithm.
    #[arg(long, value_enum)]
    pub algo: Algo,
    /// Environment (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::env_id)]
    pub env: EnvId,
    /// Training episodes per run [default: 2000 on the grids; on acrobot 500, REINFORCE 1000].
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub episodes: Option<u32>,
    /// Independent runs, run r training from the random stream (seed, r); run in parallel.
    #[arg(long, value_name = "R", default_value_t = 5, value_parser = args::count)]
    pub runs: u32,
    /// Base seed of every run's streams.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Discount γ in (0, 1] [default: gridworld 0.95, cat-monsters 0.925, cliff-walking 0.9,
    /// acrobot 1].
    #[arg(long, value_name = "G", allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Actor step size α_θ ≥ 0, divided by the number of active features [default: below].
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub alpha_policy: Option<f64>,
    /// Critic (baseline) step size α_w ≥ 0, divided by the number of active features
    /// [default: below].
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub alpha_value: Option<f64>,
    /// Trace decay λ in [0, 1], actor-critic-lambda only [default: below].
    #[arg(long, value_name = "L", allow_negative_numbers = true)]
    pub lambda: Option<f64>,
    /// Entropy regularisation β ≥ 0 [default: below].
    #[arg(long, value_name = "B", allow_negative_numbers = true)]
    pub entropy: Option<f64>,
    /// REINFORCE only: divide δ in the policy step by its running RMS, updated at rate R in
    /// [0, 1]; 0 turns it off [default: below].
    #[arg(long, value_name = "R", allow_negative_numbers = true)]
    pub normalise: Option<f64>,
    /// Step decay: both step sizes times FACTOR in (0, 1] after every EVERY episodes, e.g.
    /// 0.5/500 [default: constant].
    #[arg(long, value_name = "FACTOR/EVERY", value_parser = parse_decay)]
    pub decay: Option<Schedule>,
    /// Entropy decay: β times FACTOR in (0, 1] after every EVERY episodes, on top of --decay
    /// [default: below].
    #[arg(long, value_name = "FACTOR/EVERY", value_parser = parse_decay)]
    pub entropy_decay: Option<Schedule>,
    /// Acrobot: number of offset tilings, 1 to 32 [default: 8].
    #[arg(long, value_name = "T")]
    pub tilings: Option<u32>,
    /// Acrobot: tiles per dimension in each tiling, ≥ 1 [default: 6].
    #[arg(long, value_name = "K")]
    pub tiles: Option<u32>,
    /// Acrobot: entries of the hashed tile table, from the number of tilings to 2^24
    /// [default: 65536].
    #[arg(long, value_name = "M")]
    pub table_size: Option<u32>,
    /// Acrobot: the tiles span ω1 in ±W1·π and ω2 in ±W2·π, faster velocities in the end
    /// tiles; 4,9 is the clip ranges [default: 2.5,5].
    #[arg(long, value_name = "W1,W2", value_parser = parse_span)]
    pub velocity_span: Option<[f64; 2]>,
    /// Acrobot: evaluation episodes per run, each of the stochastic and the greedy policy
    /// [default: 100].
    #[arg(long, value_name = "E", value_parser = args::count)]
    pub eval: Option<u32>,
    /// Write episodes.csv, summary.json and SVG plots into DIR [default: write no files].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
    /// Acrobot: write run 0's actor to FILE in tinyrl's weights format (`tinyrl play`, the
    /// firmware).
    #[arg(long, value_name = "FILE")]
    pub export: Option<PathBuf>,
}

/// `FACTOR/EVERY` as a step-decay schedule, checked by the core.
pub fn parse_decay(text: &str) -> Result<Schedule, String> {
    let allowed =
        "give FACTOR/EVERY with FACTOR in (0, 1] and EVERY a whole number >= 1, e.g. 0.5/500";
    let parsed = text
        .split_once('/')
        .and_then(|(f, e)| Some((f.trim().parse().ok()?, e.trim().parse().ok()?)));
    let Some((factor, every)) = parsed else {
        return Err(format!("'{text}' is not a decay: {allowed}"));
    };
    let schedule = Schedule::StepDecay { factor, every };
    schedule.check().map_err(|e| e.to_string())?;
    Ok(schedule)
}

/// `W1,W2` (multiples of π) as the half-widths of the velocity ranges, checked by the core.
pub fn parse_span(text: &str) -> Result<[f64; 2], String> {
    let parts = args::list(text, args::positive)?;
    match parts[..] {
        [w1, w2] => Ok([w1 * PI, w2 * PI]),
        _ => Err(format!(
            "'{text}' is not a velocity span: give W1,W2, two positive numbers (multiples of pi)"
        )),
    }
}

/// Everything one run depends on. [`Settings::defaults`] gives the tuned defaults of the core
/// (`*Config::for_env`); change fields, then [`Settings::check`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub env: EnvId,
    pub algo: Algo,
    pub episodes: u32,
    pub seed: u64,
    pub gamma: f64,
    pub alpha_policy: f64,
    pub alpha_value: f64,
    /// λ; `Some` exactly for [`Algo::ActorCriticLambda`].
    pub lambda: Option<f64>,
    pub entropy: f64,
    /// REINFORCE's normalise rate; `Some` exactly for [`Algo::Reinforce`].
    pub normalise: Option<f64>,
    pub schedule: Schedule,
    /// How β decays over episodes.
    pub entropy_schedule: Schedule,
    /// The tile coder (shape and velocity span); `Some` exactly for Acrobot.
    pub tiles: Option<TileCoder>,
    /// Acrobot: evaluation episodes of each policy.
    pub eval: u32,
}

/// A checked learner configuration.
#[derive(Clone, Copy, Debug)]
enum Config {
    Reinforce(ReinforceConfig),
    ActorCritic(ActorCriticConfig),
    Lambda(ActorCriticLambdaConfig),
}

/// The study's training starts: uniform over the non-terminal cells on Cliff Walking (the
/// layout's start elsewhere). Policies are always judged from the layout's start.
pub fn uniform_starts(env: EnvId) -> bool {
    matches!(env, EnvId::CliffWalking | EnvId::CliffWalkingTerminal)
}

impl Settings {
    /// The tuned defaults for `algo` on `env`, seed 0.
    pub fn defaults(env: EnvId, algo: Algo) -> Settings {
        // The fields every algorithm's configuration has, with λ where there is one.
        macro_rules! shared {
            ($c:expr, $lambda:expr) => {
                (
                    $c.gamma,
                    $c.alpha_policy,
                    $c.alpha_value,
                    $lambda,
                    $c.entropy,
                    $c.schedule,
                    $c.entropy_schedule,
                )
            };
        }
        let normalise = (algo == Algo::Reinforce).then(|| ReinforceConfig::for_env(env).normalise);
        let (gamma, alpha_policy, alpha_value, lambda, entropy, schedule, entropy_schedule) =
            match algo {
                Algo::Reinforce => {
                    let c = ReinforceConfig::for_env(env);
                    shared!(c, None)
                }
                Algo::ActorCritic => {
                    let c = ActorCriticConfig::for_env(env);
                    shared!(c, None)
                }
                Algo::ActorCriticLambda => {
                    let c = ActorCriticLambdaConfig::for_env(env);
                    shared!(c, Some(c.lambda))
                }
            };
        let episodes = match (env.grid(), algo) {
            (Some(_), _) => 2000,
            (None, Algo::Reinforce) => 1000,
            (None, _) => 500,
        };
        Settings {
            env,
            algo,
            episodes,
            seed: 0,
            gamma,
            alpha_policy,
            alpha_value,
            lambda,
            entropy,
            normalise,
            schedule,
            entropy_schedule,
            tiles: env.grid().is_none().then_some(TileCoder::acrobot()),
            eval: 100,
        }
    }

    /// The defaults with the options of `args` applied, checked.
    ///
    /// # Errors
    ///
    /// A [`UsageError`] naming the first bad option and what is allowed.
    pub fn from_args(args: &Args) -> Result<Settings, UsageError> {
        let mut s = Settings::defaults(args.env, args.algo);
        if args.lambda.is_some() && args.algo != Algo::ActorCriticLambda {
            return Err(UsageError(format!(
                "--lambda is not allowed with --algo {}: only actor-critic-lambda has traces",
                args.algo.name()
            )));
        }
        if args.normalise.is_some() && args.algo != Algo::Reinforce {
            return Err(UsageError(format!(
                "--normalise is not allowed with --algo {}: only reinforce normalises δ",
                args.algo.name()
            )));
        }
        if args.env.grid().is_some() {
            let acrobot_only = [
                ("--tilings", args.tilings.is_some()),
                ("--tiles", args.tiles.is_some()),
                ("--table-size", args.table_size.is_some()),
                ("--velocity-span", args.velocity_span.is_some()),
                ("--eval", args.eval.is_some()),
            ];
            if let Some((flag, _)) = acrobot_only.iter().find(|(_, given)| *given) {
                return Err(UsageError(format!(
                    "{flag} is not allowed with --env {}: it applies to acrobot only (grid \
                     policies use one-hot features and are evaluated exactly)",
                    args.env
                )));
            }
        }
        s.episodes = args.episodes.unwrap_or(s.episodes);
        s.seed = args.seed;
        s.gamma = args.gamma.unwrap_or(s.gamma);
        s.alpha_policy = args.alpha_policy.unwrap_or(s.alpha_policy);
        s.alpha_value = args.alpha_value.unwrap_or(s.alpha_value);
        s.lambda = args.lambda.or(s.lambda);
        s.entropy = args.entropy.unwrap_or(s.entropy);
        s.normalise = args.normalise.or(s.normalise);
        s.schedule = args.decay.unwrap_or(s.schedule);
        s.entropy_schedule = args.entropy_decay.unwrap_or(s.entropy_schedule);
        if let Some(coder) = s.tiles {
            let default = coder.shape();
            let shape = TileShape {
                tilings: args.tilings.unwrap_or(default.tilings),
                tiles: args.tiles.unwrap_or(default.tiles),
                table_size: args.table_size.unwrap_or(default.table_size),
            };
            let span = args.velocity_span.unwrap_or(coder.velocity_span());
            let coder = TileCoder::new(shape)
                .and_then(|c| c.with_velocity_span(span))
                .map_err(tile_usage)?;
            s.tiles = Some(coder);
        }
        s.eval = args.eval.unwrap_or(s.eval);
        s.check()?;
        Ok(s)
    }

    /// Checks every field with the core's own checks.
    ///
    /// # Errors
    ///
    /// A [`UsageError`] naming the option and what is allowed.
    pub fn check(&self) -> Result<(), UsageError> {
        if self.lambda.is_some() != (self.algo == Algo::ActorCriticLambda) {
            return Err(UsageError(format!(
                "--lambda is set for {}: it must be given exactly for actor-critic-lambda",
                self.algo.name()
            )));
        }
        if self.normalise.is_some() != (self.algo == Algo::Reinforce) {
            return Err(UsageError(format!(
                "--normalise is set for {}: it must be given exactly for reinforce",
                self.algo.name()
            )));
        }
        if self.tiles.is_some() == self.env.grid().is_some() {
            return Err(UsageError(format!(
                "a tile shape is set for {}: it must be given exactly for acrobot",
                self.env
            )));
        }
        self.config()?;
        if let Some(coder) = self.tiles
            && coder.shape().table_size > MAX_TABLE
        {
            return Err(UsageError(format!(
                "--table-size {} is too large: at most {MAX_TABLE} (2^24) entries",
                coder.shape().table_size
            )));
        }
        if self.eval == 0 {
            return Err(UsageError(
                "--eval 0 is not allowed: it must be a whole number >= 1".into(),
            ));
        }
        Ok(())
    }

    fn config(&self) -> Result<Config, UsageError> {
        let (gamma, alpha_policy, alpha_value, entropy, schedule, entropy_schedule) = (
            self.gamma,
            self.alpha_policy,
            self.alpha_value,
            self.entropy,
            self.schedule,
            self.entropy_schedule,
        );
        let config = match self.algo {
            Algo::Reinforce => Config::Reinforce(ReinforceConfig {
                gamma,
                alpha_policy,
                alpha_value,
                entropy,
                schedule,
                entropy_schedule,
                normalise: self.normalise.unwrap_or(0.0),
            }),
            Algo::ActorCritic => Config::ActorCritic(ActorCriticConfig {
                gamma,
                alpha_policy,
                alpha_value,
                entropy,
                schedule,
                entropy_schedule,
            }),
            Algo::ActorCriticLambda => {
                let defaults = ActorCriticLambdaConfig::for_env(self.env);
                Config::Lambda(ActorCriticLambdaConfig {
                    gamma,
                    alpha_policy,
                    alpha_value,
                    lambda: self.lambda.unwrap_or(defaults.lambda),
                    entropy,
                    schedule,
                    entropy_schedule,
                    ..defaults
                })
            }
        };
        match config {
            Config::Reinforce(c) => c.check(),
            Config::ActorCritic(c) => c.check(),
            Config::Lambda(c) => c.check(),
        }
        .map_err(learn_usage)?;
        Ok(config)
    }

    /// The hyperparameters in one line, for captions and text output.
    pub fn describe(&self) -> String {
        let mut text = format!(
            "γ {}, α_θ {}, α_w {}",
            self.gamma, self.alpha_policy, self.alpha_value
        );
        if let Some(lambda) = self.lambda {
            let _ = write!(text, ", λ {lambda}");
        }
        let _ = write!(text, ", β {}", self.entropy);
        if let Schedule::StepDecay { factor, every } = self.entropy_schedule {
            let _ = write!(text, " × {factor} every {every} episodes");
        }
        if let Some(rate) = self.normalise.filter(|&r| r > 0.0) {
            let _ = write!(text, ", δ normalised at rate {rate}");
        }
        let _ = write!(text, ", {}", describe_schedule(self.schedule));
        if let Some(coder) = self.tiles {
            let (shape, span) = (coder.shape(), coder.velocity_span());
            let _ = write!(
                text,
                ", {} tilings × {} tiles into {} entries, velocities over ±{}π, ±{}π",
                shape.tilings,
                shape.tiles,
                shape.table_size,
                span[0] / PI,
                span[1] / PI
            );
        }
        if uniform_starts(self.env) {
            text.push_str(", uniform training starts");
        }
        text
    }

    pub fn json(&self, runs: usize) -> Value {
        let mut s = Map::new();
        s.insert("episodes".into(), json!(self.episodes));
        s.insert("runs".into(), json!(runs));
        s.insert("seed".into(), json!(self.seed));
        s.insert("gamma".into(), json!(self.gamma));
        s.insert("alpha_policy".into(), json!(self.alpha_policy));
        s.insert("alpha_value".into(), json!(self.alpha_value));
        if let Some(lambda) = self.lambda {
            s.insert("lambda".into(), json!(lambda));
        }
        s.insert("entropy".into(), json!(self.entropy));
        if let Some(rate) = self.normalise {
            s.insert("normalise".into(), json!(rate));
        }
        let decay = |schedule| match schedule {
            Schedule::Constant => Value::Null,
            Schedule::StepDecay { factor, every } => json!({ "factor": factor, "every": every }),
        };
        s.insert("decay".into(), decay(self.schedule));
        s.insert("entropy_decay".into(), decay(self.entropy_schedule));
        if let Some(coder) = self.tiles {
            let shape = coder.shape();
            s.insert("tilings".into(), json!(shape.tilings));
            s.insert("tiles".into(), json!(shape.tiles));
            s.insert("table_size".into(), json!(shape.table_size));
            let span = coder.velocity_span().map(|w| w / PI);
            s.insert("velocity_span_pi".into(), json!(span));
            s.insert("eval".into(), json!(self.eval));
        } else {
            let starts = if uniform_starts(self.env) {
                "uniform"
            } else {
                "layout"
            };
            s.insert("training_starts".into(), json!(starts));
        }
        Value::Object(s)
    }
}

fn describe_schedule(schedule: Schedule) -> String {
    match schedule {
        Schedule::Constant => "constant step sizes".into(),
        Schedule::StepDecay { factor, every } => {
            format!("step sizes × {factor} every {every} episodes")
        }
    }
}

/// The core's hyperparameter error as a usage error naming the option.
fn learn_usage(e: LearnError) -> UsageError {
    let flag = match e {
        LearnError::StepSize {
            name: "alpha_policy",
            ..
        } => "--alpha-policy: ",
        LearnError::StepSize { .. } => "--alpha-value: ",
        LearnError::Gamma(_) => "--gamma: ",
        LearnError::Lambda(_) => "--lambda: ",
        LearnError::DecayFactor(_) | LearnError::DecayEvery => "--decay: ",
        LearnError::Entropy(_) => "--entropy: ",
        LearnError::NormaliseRate(_) => "--normalise: ",
        _ => "",
    };
    UsageError(format!("{flag}{e}"))
}

/// The core's tile-shape error as a usage error naming the option.
fn tile_usage(e: TileError) -> UsageError {
    let flag = match e {
        TileError::ZeroTilings | TileError::TooManyTilings(_) => "--tilings",
        TileError::ZeroTiles | TileError::TooManyTiles(_) => "--tiles",
        TileError::TableTooSmall { .. } => "--table-size",
        TileError::VelocitySpan(_) => "--velocity-span",
    };
    UsageError(format!("{flag}: {e}"))
}

/// How a grid run's final policy does, exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct GridJudgement {
    /// The greedy action of every state; `None` for terminal states.
    pub greedy: Vec<Option<usize>>,
    /// Exact value of the greedy policy at the layout's start (`None`: evaluation did not
    /// converge, i.e. at γ = 1 the policy never ends from there).
    pub v_greedy_start: Option<f64>,
    /// Exact value of the stochastic (softmax) policy at the start.
    pub v_stochastic_start: Option<f64>,
    /// Non-terminal states whose greedy action is optimal (by value iteration, ties allowed).
    pub optimal: usize,
    /// Non-terminal states.
    pub states: usize,
    /// Whether the greedy policy ends (reaches a terminal state) from every state.
    pub ends_everywhere: bool,
}

/// How an Acrobot run's final policy does over its evaluation episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcrobotJudgement {
    /// Mean undiscounted return of the stochastic policy.
    pub stochastic: f64,
    /// Mean undiscounted return of the greedy policy.
    pub greedy: f64,
}

/// The judgement of a run's final policy.
#[derive(Clone, Debug, PartialEq)]
pub enum Judgement {
    Grid(GridJudgement),
    Acrobot(AcrobotJudgement),
}

/// One run: its learning curve, its final policy weights and how that policy does.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    pub run: u32,
    pub episodes: Vec<EpisodeStats>,
    /// The policy weights, action-major.
    pub theta: Vec<f32>,
    /// The value weights (the critic, or REINFORCE's baseline).
    pub w: Vec<f32>,
    pub judgement: Judgement,
}

impl RunOutcome {
    /// REINFORCE's episodes cut by the buffer, or AC(λ)'s evicted trace entries.
    pub fn overflow(&self) -> u64 {
        self.episodes.iter().map(|e| u64::from(e.overflow)).sum()
    }
}

/// Trains run `run` of `settings` and judges its final policy: a pure function of both.
///
/// # Errors
///
/// A [`UsageError`] for settings that do not pass [`Settings::check`]; any error of the core.
pub fn run_one(settings: &Settings, run: u32) -> anyhow::Result<RunOutcome> {
    let config = settings.config()?;
    let mut rng = tinyrl::rng::stream(settings.seed, u64::from(run));
    let eval_rng = |tag: u64| tinyrl::rng::stream(settings.seed, tag | u64::from(run));
    let (episodes, (theta, w), judgement) = match (settings.env.grid(), settings.tiles) {
        (Some(world), _) => {
            let training = if uniform_starts(settings.env) {
                world.with_start(StartRule::Uniform)
            } else {
                *world
            };
            let features = OneHot::new(world);
            let (episodes, weights) =
                learn(config, &training, features, settings.episodes, &mut rng)?;
            let judgement = judge_grid(settings, world, &weights.0)?;
            (episodes, weights, Judgement::Grid(judgement))
        }
        (None, tiles) => {
            let coder = tiles.ok_or_else(|| UsageError("acrobot needs a tile coder".into()))?;
            let env = Acrobot::default();
            let (episodes, weights) = learn(config, &env, coder, settings.episodes, &mut rng)?;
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

/// Trains a fresh learner of `config` on `env` for `episodes` episodes; returns the per-episode
/// statistics and the policy and value weights.
fn learn<E, F>(
    config: Config,
    env: &E,
    features: F,
    episodes: u32,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<(Vec<EpisodeStats>, Weights)>
where
    E: Environment,
    F: Features<E::State>,
{
    let (n, actions) = (features.num_features(), env.num_actions());
    let (mut theta, mut w) = (vec![0.0f32; n * actions], vec![0.0f32; n]);
    let curve = match config {
        Config::Reinforce(c) => {
            let learner =
                Reinforce::<E::State, F, BUFFER>::new(c, features, actions, &mut theta, &mut w)?;
            drive(&mut *Box::new(learner), env, episodes, rng)?
        }
        Config::ActorCritic(c) => {
            let learner = ActorCritic::new::<E::State>(c, features, actions, &mut theta, &mut w)?;
            drive(&mut { learner }, env, episodes, rng)?
        }
        Config::Lambda(c) => {
            let learner = ActorCriticLambda::<F, TRACE_CAPACITY>::new::<E::State>(
                c, features, actions, &mut theta, &mut w,
            )?;
            drive(&mut *Box::new(learner), env, episodes, rng)?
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
    let reference = solve::solve(settings.env, settings.gamma, Tolerance::default())?;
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
            settings.gamma,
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

/// Every run of one setting, with value iteration's solution on the grids.
pub struct TrainOutcome {
    pub settings: Settings,
    pub runs: Vec<RunOutcome>,
    pub reference: Option<Solution>,
}

/// Runs `runs` runs of `settings` in parallel (results in run order, the same for any number
/// of threads), with a progress bar on a terminal.
///
/// # Errors
///
/// As [`run_one`].
pub fn train(settings: &Settings, runs: u32) -> anyhow::Result<TrainOutcome> {
    settings.check()?;
    let label = format!("{} runs", settings.algo.name());
    let outcomes = runs::parallel_map(runs as usize, &label, |run| run_one(settings, run as u32));
    let reference = settings
        .env
        .grid()
        .map(|_| solve::solve(settings.env, settings.gamma, Tolerance::default()))
        .transpose()?;
    Ok(TrainOutcome {
        settings: *settings,
        runs: outcomes.into_iter().collect::<anyhow::Result<_>>()?,
        reference,
    })
}

/// The median, counting `None` (a value that did not converge) as the lowest; the mean of the
/// two middle values for an even count.
pub fn median(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let mut xs: Vec<Option<f64>> = values.into_iter().collect();
    xs.sort_by(|a, b| {
        let key = |x: &Option<f64>| x.unwrap_or(f64::NEG_INFINITY);
        key(a).total_cmp(&key(b))
    });
    let n = xs.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => xs[n / 2],
        _ => Some((xs[n / 2 - 1]? + xs[n / 2]?) / 2.0),
    }
}

impl TrainOutcome {
    fn grid_runs(&self) -> impl Iterator<Item = &GridJudgement> {
        self.runs.iter().filter_map(|r| match &r.judgement {
            Judgement::Grid(g) => Some(g),
            Judgement::Acrobot(_) => None,
        })
    }

    fn acrobot_runs(&self) -> impl Iterator<Item = &AcrobotJudgement> {
        self.runs.iter().filter_map(|r| match &r.judgement {
            Judgement::Acrobot(a) => Some(a),
            Judgement::Grid(_) => None,
        })
    }

    /// V*(start) at the training γ (grids).
    pub fn v_star_start(&self) -> Option<f64> {
        let world = self.settings.env.grid()?;
        Some(self.reference.as_ref()?.values[world.start_index()])
    }

    /// The run whose greedy start value is the median (the upper one for an even count).
    fn median_run(&self) -> Option<(usize, &GridJudgement)> {
        let mut runs: Vec<(usize, &GridJudgement)> = self.grid_runs().enumerate().collect();
        runs.sort_by(|a, b| {
            let key = |g: &GridJudgement| g.v_greedy_start.unwrap_or(f64::NEG_INFINITY);
            key(a.1).total_cmp(&key(b.1))
        });
        runs.get(runs.len() / 2).copied()
    }

    /// The JSON summary: env, algo, settings, V*(start) (grids), one entry per run, and the
    /// medians of the per-run figures.
    pub fn summary(&self) -> Value {
        let s = &self.settings;
        let mut top = Map::new();
        top.insert("env".into(), json!(s.env.name()));
        top.insert("algo".into(), json!(s.algo.name()));
        top.insert("settings".into(), s.json(self.runs.len()));
        let runs: Vec<Value> = self
            .runs
            .iter()
            .map(|r| {
                let mut entry = Map::new();
                entry.insert("run".into(), json!(r.run));
                entry.insert("seed".into(), json!(s.seed));
                match (&r.judgement, s.env.grid()) {
                    (Judgement::Grid(g), Some(world)) => {
                        let name = |i: usize| Action::from_index(i).map(Action::name);
                        let policy = grid_view::json_rows(world, |i| g.greedy[i].and_then(name));
                        entry.insert("policy".into(), json!(policy));
                        entry.insert("v_greedy_start".into(), json!(g.v_greedy_start));
                        entry.insert("v_stochastic_start".into(), json!(g.v_stochastic_start));
                        entry.insert("optimal_actions".into(), json!(g.optimal));
                        entry.insert("states".into(), json!(g.states));
                        entry.insert("greedy_ends_everywhere".into(), json!(g.ends_everywhere));
                    }
                    (Judgement::Acrobot(a), _) => {
                        entry.insert("eval_mean_return_stochastic".into(), json!(a.stochastic));
                        entry.insert("eval_mean_return_greedy".into(), json!(a.greedy));
                    }
                    (Judgement::Grid(_), None) => {}
                }
                entry.insert("overflow".into(), json!(r.overflow()));
                Value::Object(entry)
            })
            .collect();
        let mut medians = Map::new();
        if s.env.grid().is_some() {
            top.insert("v_star_start".into(), json!(self.v_star_start()));
            let ending = self.grid_runs().filter(|g| g.ends_everywhere).count();
            top.insert("runs_greedy_ends_everywhere".into(), json!(ending));
            let grid = || self.grid_runs();
            medians.insert(
                "v_greedy_start".into(),
                json!(median(grid().map(|g| g.v_greedy_start))),
            );
            medians.insert(
                "v_stochastic_start".into(),
                json!(median(grid().map(|g| g.v_stochastic_start))),
            );
            medians.insert(
                "optimal_actions".into(),
                json!(median(grid().map(|g| Some(g.optimal as f64)))),
            );
        } else {
            let acro = || self.acrobot_runs();
            medians.insert(
                "eval_mean_return_stochastic".into(),
                json!(median(acro().map(|a| Some(a.stochastic)))),
            );
            medians.insert(
                "eval_mean_return_greedy".into(),
                json!(median(acro().map(|a| Some(a.greedy)))),
            );
        }
        top.insert("runs".into(), Value::Array(runs));
        top.insert("medians".into(), Value::Object(medians));
        Value::Object(top)
    }
}

/// Formats an exact value, or says it did not converge.
fn value_text(v: Option<f64>) -> String {
    v.map_or_else(|| "diverges".into(), |v| format!("{v:.4}"))
}

impl TrainOutcome {
    /// The report for people: settings, per-run figures and medians; for the grids the
    /// median run's greedy policy beside value iteration's.
    pub fn write_text(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let s = &self.settings;
        writeln!(
            out,
            "{}: {}, {} runs × {} episodes, seed {}",
            s.env,
            s.algo.name(),
            self.runs.len(),
            s.episodes,
            s.seed
        )?;
        writeln!(out, "{}", s.describe())?;
        writeln!(out)?;
        match (s.env.grid(), &self.reference) {
            (Some(world), Some(reference)) => self.write_grid(world, reference, out)?,
            _ => self.write_acrobot(out)?,
        }
        let overflow: u64 = self.runs.iter().map(RunOutcome::overflow).sum();
        if overflow > 0 {
            let what = match s.algo {
                Algo::Reinforce => {
                    format!("the {BUFFER}-step episode buffer cut {overflow} episode(s) short")
                }
                _ => format!("{overflow} trace entries were evicted (capacity {TRACE_CAPACITY})"),
            };
            writeln!(out, "note: {what}")?;
        }
        Ok(())
    }

    fn write_grid(
        &self,
        world: &GridWorld,
        reference: &Solution,
        out: &mut dyn Write,
    ) -> anyhow::Result<()> {
        if let Some((index, median)) = self.median_run() {
            let learned = grid_view::arrow_grid(world, |i| action_set(median.greedy[i]));
            let optimal = grid_view::arrow_grid(world, |i| reference.optimal[i]);
            let title = format!("greedy policy, run {} (median)", self.runs[index].run);
            writeln!(
                out,
                "{}",
                grid_view::side_by_side(&[
                    ("value iteration (ties shown)", &optimal),
                    (&title, &learned)
                ])
            )?;
            writeln!(out)?;
        }
        writeln!(
            out,
            "run   V_greedy(start)   V_stochastic(start)   optimal actions   greedy ends from"
        )?;
        for (r, g) in self.runs.iter().zip(self.grid_runs()) {
            writeln!(
                out,
                "{:>3}   {:>15}   {:>19}   {:>15}   {:>16}",
                r.run,
                value_text(g.v_greedy_start),
                value_text(g.v_stochastic_start),
                format!("{}/{}", g.optimal, g.states),
                if g.ends_everywhere {
                    "every state"
                } else {
                    "not everywhere"
                }
            )?;
        }
        let greedy = median(self.grid_runs().map(|g| g.v_greedy_start));
        let stochastic = median(self.grid_runs().map(|g| g.v_stochastic_start));
        let optimal = median(self.grid_runs().map(|g| Some(g.optimal as f64)));
        let ending = self.grid_runs().filter(|g| g.ends_everywhere).count();
        writeln!(
            out,
            "med   {:>15}   {:>19}   {:>15}   {:>16}",
            value_text(greedy),
            value_text(stochastic),
            optimal.map_or_else(String::new, |o| o.to_string()),
            format!("{ending} of {} runs", self.runs.len())
        )?;
        if let Some(v_star) = self.v_star_start() {
            writeln!(out)?;
            writeln!(
                out,
                "V*(start) = {v_star:.4} (value iteration, γ {})",
                self.settings.gamma
            )?;
            for (name, v) in [("greedy", greedy), ("stochastic", stochastic)] {
                if let Some(v) = v {
                    // A ratio reads backwards for negative values: say how far below V* instead.
                    let gap = if v_star > 0.0 {
                        format!("{:.1}% of V*", 100.0 * v / v_star)
                    } else {
                        format!("V* {:+.4}", v - v_star)
                    };
                    writeln!(out, "median V_{name}(start) = {v:.4} ({gap})")?;
                }
            }
        }
        Ok(())
    }

    fn write_acrobot(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        writeln!(
            out,
            "mean return over {} evaluation episodes per run and policy",
            self.settings.eval
        )?;
        writeln!(out, "run   stochastic     greedy")?;
        for (r, a) in self.runs.iter().zip(self.acrobot_runs()) {
            writeln!(
                out,
                "{:>3}   {:>10.2} {:>10.2}",
                r.run, a.stochastic, a.greedy
            )?;
        }
        let stochastic = median(self.acrobot_runs().map(|a| Some(a.stochastic)));
        let greedy = median(self.acrobot_runs().map(|a| Some(a.greedy)));
        writeln!(
            out,
            "med   {:>10.2} {:>10.2}",
            stochastic.unwrap_or(f64::NAN),
            greedy.unwrap_or(f64::NAN)
        )?;
        Ok(())
    }

    /// `episodes.csv`: one row per run and episode (from 1).
    pub fn csv(&self) -> anyhow::Result<Vec<u8>> {
        let rows = self.runs.iter().flat_map(|r| {
            r.episodes.iter().enumerate().map(move |(i, e)| {
                [
                    r.run.to_string(),
                    (i + 1).to_string(),
                    e.total_reward.to_string(),
                    e.length.to_string(),
                    e.policy_loss.to_string(),
                    e.value_loss.to_string(),
                ]
            })
        });
        output::csv_bytes(
            &[
                "run",
                "episode",
                "return",
                "length",
                "policy_loss",
                "value_loss",
            ],
            rows,
        )
    }

    /// A learning curve over episodes: mean over runs with the min–max range shaded, each
    /// point the mean of a window of episodes when there are more than [`CURVE_POINTS`].
    pub fn curve(&self, what: &str, value: impl Fn(&EpisodeStats) -> f64) -> BandChart {
        let s = &self.settings;
        let episodes = s.episodes as usize;
        let window = episodes.div_ceil(CURVE_POINTS).max(1);
        let x = (0..episodes)
            .step_by(window)
            .map(|start| (start + 1 + (start + window).min(episodes)) as f64 / 2.0)
            .collect();
        let runs: Vec<Vec<f64>> = self
            .runs
            .iter()
            .map(|r| {
                r.episodes
                    .chunks(window)
                    .map(|c| c.iter().map(&value).sum::<f64>() / c.len() as f64)
                    .collect()
            })
            .collect();
        let x_label = if window > 1 {
            format!("episode (each point: the mean of {window} episodes)")
        } else {
            "episode".into()
        };
        BandChart {
            title: format!("{} · {} — {what}", s.env, s.algo.name()),
            x_label,
            y_label: what.into(),
            log_x: false,
            series: vec![Band::from_runs(
                format!("mean of {} runs, min–max shaded", self.runs.len()),
                x,
                &runs,
            )],
        }
    }

    /// Writes episodes.csv, summary.json, return.svg, policy_loss.svg, value_loss.svg and
    /// (grids) policy.svg into `dir`; returns the paths written.
    pub fn write_files(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        let mut put = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
            let path = dir.join(name);
            output::write_atomic(&path, bytes)?;
            written.push(path);
            Ok(())
        };
        put("episodes.csv", &self.csv()?)?;
        let mut summary = serde_json::to_vec_pretty(&self.summary())?;
        summary.push(b'\n');
        put("summary.json", &summary)?;
        let charts = [
            ("return.svg", self.curve("return", |e| e.total_reward)),
            (
                "policy_loss.svg",
                self.curve("mean policy loss", |e| e.policy_loss),
            ),
            (
                "value_loss.svg",
                self.curve("mean value loss", |e| e.value_loss),
            ),
        ];
        for (name, chart) in &charts {
            put(name, plot::band_chart_svg(chart)?.as_bytes())?;
        }
        if let (Some(world), Some(reference), Some((index, median))) =
            (self.settings.env.grid(), &self.reference, self.median_run())
        {
            let panels = [
                PolicyPanel {
                    title: "value iteration (ties shown)".into(),
                    world,
                    actions: reference.optimal.clone(),
                    flagged: vec![false; median.greedy.len()],
                },
                PolicyPanel::judged(
                    format!("greedy, run {} (median)", self.runs[index].run),
                    world,
                    |s| median.greedy[s],
                    &reference.optimal,
                ),
            ];
            let caption = format!(
                "{} · {}: learned greedy policy vs value iteration (γ {}); non-optimal states shaded",
                self.settings.env,
                self.settings.algo.name(),
                self.settings.gamma
            );
            put("policy.svg", plot::policy_svg(&caption, &panels).as_bytes())?;
        }
        Ok(written)
    }
}

fn action_set(action: Option<usize>) -> ActionSet {
    ActionSet(action.map_or(0, |a| 1 << a))
}

/// The defaults of every environment and algorithm, from [`Settings::defaults`], for `--help`.
pub fn defaults_help() -> String {
    let mut text = String::from(
        "Defaults (the core's tuned `*Config::for_env`; λ only for actor-critic-lambda, the \
         normalise rate only for reinforce):\n",
    );
    let _ = writeln!(
        text,
        "  {:<23}{:<20}{:>6}{:>6}{:>6}{:>5}{:>5}{:>9}{:>5}{:>9}",
        "env", "algo", "gamma", "a_pol", "a_val", "lam", "beta", "beta_dec", "norm", "episodes"
    );
    for env in EnvId::ALL {
        for algo in Algo::ALL {
            let s = Settings::defaults(env, algo);
            let lambda = s.lambda.map_or_else(|| "-".into(), |l| l.to_string());
            let normalise = s.normalise.map_or_else(|| "-".into(), |r| r.to_string());
            let entropy_decay = match s.entropy_schedule {
                Schedule::Constant => "-".into(),
                Schedule::StepDecay { factor, every } => format!("{factor}/{every}"),
            };
            let _ = writeln!(
                text,
                "  {:<23}{:<20}{:>6}{:>6}{:>6}{:>5}{:>5}{:>9}{:>5}{:>9}",
                env.name(),
                algo.name(),
                s.gamma,
                s.alpha_policy,
                s.alpha_value,
                lambda,
                s.entropy,
                entropy_decay,
                normalise,
                s.episodes
            );
        }
    }
    let tiles = TileShape::ACROBOT;
    let _ = write!(
        text,
        "Step sizes are constant by default; beta_dec 0.5/250 halves β every 250 episodes \
         (--entropy-decay). Acrobot is tile-coded with {} tilings × {} tiles per \
         dimension hashed into {} entries (angles over [-pi, pi], wrapping; velocities over \
         ±{}pi and ±{}pi, faster ones in the end tiles; `--velocity-span 4,9` tiles the clip ranges) \
         and evaluated over 100 episodes per policy. Grid \
         policies are evaluated exactly from the layout's start; cliff-walking and \
         cliff-walking-terminal train from uniform starts, as the study did. Runs of one \
         setting are identical for any number of threads.",
        tiles.tilings,
        tiles.tiles,
        tiles.table_size,
        NARROW_VELOCITY_SPAN[0] / PI,
        NARROW_VELOCITY_SPAN[1] / PI
    );
    text
}

pub fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let settings = Settings::from_args(args)?;
    if args.export.is_some() {
        crate::commands::play::check_export(&settings)?;
    }
    let outcome = train(&settings, args.runs)?;
    if let Some(path) = &args.export {
        crate::commands::play::export(&settings, &outcome.runs[0].theta, path)?;
    }
    let written = match &args.out {
        Some(dir) => outcome.write_files(dir)?,
        None => Vec::new(),
    };
    if args.json {
        return output::print_json(out, &outcome.summary());
    }
    outcome.write_text(out)?;
    if !written.is_empty() {
        writeln!(out)?;
        for path in written {
            writeln!(out, "wrote {}", path.display())?;
        }
    }
    Ok(())
}
