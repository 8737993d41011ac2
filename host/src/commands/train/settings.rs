//! What one run depends on: [`Settings`], from the tuned defaults and the options, checked
//! by the core, and the core configuration it becomes.

use super::{Algo, Args, MAX_TABLE};
use crate::args::UsageError;
use crate::dispatch::AnyEnv;
use serde_json::{Map, Value, json};
use std::f64::consts::PI;
use std::fmt::Write as _;
use tinyrl::actor_critic::{ActorCriticConfig, ActorCriticLambdaConfig};
use tinyrl::env::EnvId;
use tinyrl::features::{TileCoder, TileError, TileShape};
use tinyrl::policy::{LearnError, LearnerConfig, Schedule};
use tinyrl::reinforce::ReinforceConfig;

/// Everything one run depends on. [`Settings::defaults`] gives the tuned defaults of the core
/// (`*Config::for_env`); change fields, then [`Settings::check`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Settings {
    pub(crate) env: EnvId,
    pub(crate) algo: Algo,
    pub(crate) episodes: u32,
    pub(crate) seed: u64,
    pub(crate) gamma: f64,
    pub(crate) alpha_policy: f64,
    pub(crate) alpha_value: f64,
    /// λ; `Some` exactly for [`Algo::ActorCriticLambda`].
    pub(crate) lambda: Option<f64>,
    pub(crate) entropy: f64,
    /// REINFORCE's normalise rate; `Some` exactly for [`Algo::Reinforce`].
    pub(crate) normalise: Option<f64>,
    pub(crate) schedule: Schedule,
    /// How β decays over episodes.
    pub(crate) entropy_schedule: Schedule,
    /// The tile coder (shape and velocity span); `Some` exactly for Acrobot.
    pub(crate) tiles: Option<TileCoder>,
    /// Acrobot: evaluation episodes of each policy.
    pub(crate) eval: u32,
}

/// A checked learner configuration.
#[derive(Clone, Copy, Debug)]
pub(super) enum Config {
    Reinforce(ReinforceConfig),
    ActorCritic(ActorCriticConfig),
    Lambda(ActorCriticLambdaConfig),
}

/// The study's training starts: uniform over the non-terminal cells on Cliff Walking (the
/// layout's start elsewhere). Policies are always judged from the layout's start.
pub(crate) fn uniform_starts(env: EnvId) -> bool {
    matches!(env, EnvId::CliffWalking | EnvId::CliffWalkingTerminal)
}

impl Settings {
    /// The tuned defaults for `algo` on `env`, seed 0.
    pub(crate) fn defaults(env: EnvId, algo: Algo) -> Settings {
        // The fields every algorithm's configuration has, with λ where there is one.
        macro_rules! shared {
            ($c:expr, $lambda:expr) => {
                (
                    $c.common.gamma,
                    $c.common.alpha_policy,
                    $c.common.alpha_value,
                    $lambda,
                    $c.common.entropy,
                    $c.common.schedule,
                    $c.common.entropy_schedule,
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
        let (episodes, tiles) = match (AnyEnv::of(env), algo) {
            (AnyEnv::Grid(_), _) => (2000, None),
            (AnyEnv::Acrobot(_), Algo::Reinforce) => (1000, Some(TileCoder::acrobot())),
            (AnyEnv::Acrobot(_), _) => (500, Some(TileCoder::acrobot())),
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
            tiles,
            eval: 100,
        }
    }

    /// The defaults with the options of `args` applied, checked.
    ///
    /// # Errors
    ///
    /// A [`UsageError`] naming the first bad option and what is allowed.
    pub(crate) fn from_args(args: &Args) -> Result<Settings, UsageError> {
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
        if let AnyEnv::Grid(_) = AnyEnv::of(args.env) {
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
    pub(crate) fn check(&self) -> Result<(), UsageError> {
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
        if self.tiles.is_some() == matches!(AnyEnv::of(self.env), AnyEnv::Grid(_)) {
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

    pub(super) fn config(&self) -> Result<Config, UsageError> {
        let common = LearnerConfig {
            gamma: self.gamma,
            alpha_policy: self.alpha_policy,
            alpha_value: self.alpha_value,
            entropy: self.entropy,
            schedule: self.schedule,
            entropy_schedule: self.entropy_schedule,
        };
        let config = match self.algo {
            Algo::Reinforce => Config::Reinforce(ReinforceConfig {
                common,
                normalise: self.normalise.unwrap_or(0.0),
            }),
            Algo::ActorCritic => Config::ActorCritic(ActorCriticConfig { common }),
            Algo::ActorCriticLambda => {
                let defaults = ActorCriticLambdaConfig::for_env(self.env);
                Config::Lambda(ActorCriticLambdaConfig {
                    common,
                    lambda: self.lambda.unwrap_or(defaults.lambda),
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
    pub(crate) fn describe(&self) -> String {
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

    pub(crate) fn json(&self, runs: usize) -> Value {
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
        TileError::ZeroTiles => "--tiles",
        TileError::TableTooSmall { .. } => "--table-size",
        TileError::VelocitySpan(_) => "--velocity-span",
    };
    UsageError(format!("{flag}: {e}"))
}
