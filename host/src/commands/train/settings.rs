//! What one run depends on: [`Settings`], from the tuned defaults and the options, checked
//! by the core, and the core configuration it becomes.

use super::{Algo, Args, MAX_TABLE, actor_weight_name};
use crate::args::UsageError;
use crate::dispatch::{AnyEnv, with_env};
use serde::Serialize;
use std::f64::consts::PI;
use std::fmt::Write as _;
use tinyrl::actor_critic::{ActorCriticConfig, ActorCriticLambdaConfig};
use tinyrl::env::{EnvId, Environment};
use tinyrl::features::{Features, OneHot, TileCoder, TileError, TileShape};
use tinyrl::policy::{ActorWeight, LearnError, LearnerConfig, Schedule};
use tinyrl::reinforce::{
    FIRST_VISIT_PAIRS, ReinforceConfig, STATE_SCALE_STATES, Sharpen, StateScale,
};

/// Everything one run depends on. [`Settings::defaults`] gives the tuned defaults of the core
/// (`*Config::for_env`); change fields, then [`Settings::check`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Settings {
    pub(crate) env: EnvId,
    pub(crate) algo: Algo,
    pub(crate) episodes: u32,
    pub(crate) seed: u64,
    /// γ, step sizes, entropy and schedules: the core's settings every learner shares.
    pub(crate) common: LearnerConfig,
    /// λ; `Some` exactly for [`Algo::ActorCriticLambda`].
    pub(crate) lambda: Option<f64>,
    /// REINFORCE's normalise rate; `Some` exactly for [`Algo::Reinforce`].
    pub(crate) normalise: Option<f64>,
    /// REINFORCE's late per-state scale of δ; `None` for the other algorithms.
    pub(crate) state_scale: Option<StateScale>,
    /// Whether REINFORCE restores the undecayed β after a cut episode; `false` for the other
    /// algorithms.
    pub(crate) restore_entropy: bool,
    /// Whether REINFORCE steps its policy only at first visits; `false` for the other
    /// algorithms.
    pub(crate) first_visit: bool,
    /// REINFORCE's late sharpening of θ; `None` for the other algorithms.
    pub(crate) sharpen: Option<Sharpen>,
    /// The tile coder (shape and velocity span); `Some` exactly for Acrobot.
    pub(crate) tiles: Option<TileCoder>,
    /// Acrobot: the starting value of every actor weight of the zero-torque action (the
    /// others start at 0); 0 on the grids.
    pub(crate) idle_preference: f64,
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

/// AC(λ)'s starting weight of the zero-torque action on Acrobot: with 8 active features its
/// preference starts 4 below the torques' in every state, so π(0 N·m) starts at 0.9 %
/// instead of ⅓. Zero torque is rarely the best action there, and from uniform preferences
/// the actor spends its early episodes learning that in every state before it can refine
/// when to push which way. Every start from −0.3 to −2 helped; −0.5 is from the
/// middle of that range (the counts: `docs/notebook.md`, "Acrobot").
pub(crate) const ACROBOT_LAMBDA_IDLE_PREFERENCE: f64 = -0.5;

/// The study's training starts: uniform over the non-terminal cells on Cliff Walking (the
/// layout's start elsewhere). Policies are always judged from the layout's start.
pub(crate) fn uniform_starts(env: EnvId) -> bool {
    matches!(env, EnvId::CliffWalking | EnvId::CliffWalkingTerminal)
}

/// REINFORCE trains 3000 episodes on Cat vs Monsters, the other grid learners 2000. It leaves
/// the wall-bumping trap late (episode 750–1250 in most runs), and what undoes its greedy
/// value is then off-path cells it has had too few episodes to learn, such as (0,2) beside
/// the monster going down instead of left (Q* 2.535 against 2.812); a thousand more episodes
/// learn them (the counts: `docs/notebook.md`, "Cat vs Monsters").
const CAT_MONSTERS_REINFORCE_EPISODES: u32 = 3000;

impl Settings {
    /// The tuned defaults for `algo` on `env`, seed 0.
    pub(crate) fn defaults(env: EnvId, algo: Algo) -> Settings {
        let reinforce = (algo == Algo::Reinforce).then(|| ReinforceConfig::for_env(env));
        let normalise = reinforce.map(|c| c.normalise);
        let state_scale = reinforce.and_then(|c| c.state_scale);
        let restore_entropy = reinforce.is_some_and(|c| c.restore_entropy);
        let first_visit = reinforce.is_some_and(|c| c.first_visit);
        let sharpen = reinforce.and_then(|c| c.sharpen);
        let (common, lambda) = match algo {
            Algo::Reinforce => (ReinforceConfig::for_env(env).common, None),
            Algo::ActorCritic => (ActorCriticConfig::for_env(env).common, None),
            Algo::ActorCriticLambda => {
                let c = ActorCriticLambdaConfig::for_env(env);
                (c.common, Some(c.lambda))
            }
        };
        let (episodes, tiles) = match (AnyEnv::of(env), algo) {
            (AnyEnv::Grid(_), Algo::Reinforce) if env == EnvId::CatMonsters => {
                (CAT_MONSTERS_REINFORCE_EPISODES, None)
            }
            (AnyEnv::Grid(_), _) => (2000, None),
            (AnyEnv::Acrobot(_), Algo::Reinforce) => (1000, Some(TileCoder::acrobot_reinforce())),
            (AnyEnv::Acrobot(_), _) => (500, Some(TileCoder::acrobot())),
        };
        let idle_preference = match (AnyEnv::of(env), algo) {
            (AnyEnv::Acrobot(_), Algo::ActorCriticLambda) => ACROBOT_LAMBDA_IDLE_PREFERENCE,
            _ => 0.0,
        };
        Settings {
            env,
            algo,
            episodes,
            seed: 0,
            common,
            lambda,
            normalise,
            state_scale,
            restore_entropy,
            first_visit,
            sharpen,
            tiles,
            idle_preference,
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
        // The options as given: `--restore-entropy off` with another algorithm is caught only
        // here, since off is also what every other algorithm's settings hold.
        let reinforce_only = [
            ("--normalise", args.normalise.is_some()),
            ("--state-scale", args.state_scale.is_some()),
            ("--restore-entropy", args.restore_entropy.is_some()),
            ("--first-visit", args.first_visit.is_some()),
            ("--sharpen", args.sharpen.is_some()),
        ];
        if let Some((flag, _)) = reinforce_only.iter().find(|(_, given)| *given)
            && args.algo != Algo::Reinforce
        {
            return Err(UsageError(format!(
                "{flag} is not allowed with --algo {}: it applies to reinforce only",
                args.algo.name()
            )));
        }
        if let AnyEnv::Grid(_) = AnyEnv::of(args.env) {
            let acrobot_only = [
                ("--tilings", args.tilings.is_some()),
                ("--tiles", args.tiles.is_some()),
                ("--table-size", args.table_size.is_some()),
                ("--velocity-span", args.velocity_span.is_some()),
                ("--velocity-tiles", args.velocity_tiles.is_some()),
                ("--idle-preference", args.idle_preference.is_some()),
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
        let c = &mut s.common;
        c.gamma = args.gamma.unwrap_or(c.gamma);
        c.alpha_policy = args.alpha_policy.unwrap_or(c.alpha_policy);
        c.alpha_value = args.alpha_value.unwrap_or(c.alpha_value);
        c.entropy = args.entropy.unwrap_or(c.entropy);
        c.schedule = args.decay.unwrap_or(c.schedule);
        c.entropy_schedule = args.entropy_decay.unwrap_or(c.entropy_schedule);
        c.actor_weight = args.actor_weight.unwrap_or(c.actor_weight);
        s.lambda = args.lambda.or(s.lambda);
        s.normalise = args.normalise.or(s.normalise);
        s.state_scale = args.state_scale.unwrap_or(s.state_scale);
        s.restore_entropy = args.restore_entropy.unwrap_or(s.restore_entropy);
        s.first_visit = args.first_visit.unwrap_or(s.first_visit);
        s.sharpen = args.sharpen.unwrap_or(s.sharpen);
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
                .map_err(tile_usage)?
                .with_velocity_tiles(args.velocity_tiles.unwrap_or(coder.velocity_tiles()))
                .map_err(|e| UsageError(format!("--velocity-tiles: {e}")))?;
            s.tiles = Some(coder);
        }
        s.idle_preference = args.idle_preference.unwrap_or(s.idle_preference);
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
        // The settings as resolved, from options or built by code (the report's): what
        // `from_args` checks for the options given, this checks for the values they set.
        let reinforce_only = [
            ("--state-scale", self.state_scale.is_some()),
            ("--restore-entropy", self.restore_entropy),
            ("--first-visit", self.first_visit),
            ("--sharpen", self.sharpen.is_some()),
        ];
        if let Some((flag, _)) = reinforce_only.iter().find(|(_, set)| *set)
            && self.algo != Algo::Reinforce
        {
            return Err(UsageError(format!(
                "{flag} is set for {}: it applies to reinforce only",
                self.algo.name()
            )));
        }
        // At rate 0 the core scales no δ, per state or not: a per-state scale would be
        // recorded and have no effect.
        if self.state_scale.is_some() && self.normalise == Some(0.0) {
            return Err(UsageError(
                "--state-scale needs --normalise above 0: at rate 0 no δ is scaled".into(),
            ));
        }
        // The core checks this when the learner is built; here it is a usage error.
        let features = match (AnyEnv::of(self.env), self.tiles) {
            (AnyEnv::Grid(world), _) => OneHot::new(world).num_features(),
            (AnyEnv::Acrobot(_), coder) => coder.map_or(0, |c| c.num_features()),
        };
        if self.state_scale.is_some() && features > STATE_SCALE_STATES {
            return Err(learn_usage(LearnError::StateScaleFeatures(features)));
        }
        let pairs = features.saturating_mul(with_env!(self.env, |env| env.num_actions()));
        if self.first_visit && pairs > FIRST_VISIT_PAIRS {
            return Err(learn_usage(LearnError::FirstVisitPairs(pairs)));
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
        if !self.idle_preference.is_finite() {
            return Err(UsageError(format!(
                "--idle-preference {} is not allowed: it must be finite",
                self.idle_preference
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
        let common = self.common;
        let config = match self.algo {
            Algo::Reinforce => Config::Reinforce(ReinforceConfig {
                common,
                normalise: self.normalise.unwrap_or(0.0),
                state_scale: self.state_scale,
                restore_entropy: self.restore_entropy,
                sharpen: self.sharpen,
                first_visit: self.first_visit,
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
            self.common.gamma, self.common.alpha_policy, self.common.alpha_value
        );
        if let Some(lambda) = self.lambda {
            let _ = write!(text, ", λ {lambda}");
        }
        let _ = write!(text, ", β {}", self.common.entropy);
        if let Schedule::StepDecay { factor, every } = self.common.entropy_schedule {
            let _ = write!(text, " × {factor} every {every} episodes");
        }
        if let Some(rate) = self.normalise.filter(|&r| r > 0.0) {
            let _ = write!(text, ", δ normalised at rate {rate}");
            if let Some(StateScale { from, clip }) = self.state_scale {
                let _ = write!(text, ", per state from episode {from} (clip {clip})");
            }
        }
        if self.restore_entropy {
            text.push_str(", undecayed β after an episode cut short");
        }
        if self.first_visit {
            text.push_str(", policy steps at first visits only");
        }
        if let Some(Sharpen {
            from,
            until,
            factor,
        }) = self.sharpen
        {
            let _ = write!(
                text,
                ", θ × {factor} before every episode from {from} to {}",
                until.saturating_sub(1)
            );
        }
        if self.common.actor_weight == ActorWeight::Even {
            text.push_str(", actor steps weighted evenly");
        }
        let _ = write!(text, ", {}", describe_schedule(self.common.schedule));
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
            if let Some(v) = coder.velocity_tiles() {
                let _ = write!(
                    text,
                    ", plus {} tilings × {} tiles of each velocity",
                    v.tilings, v.tiles
                );
            }
            if self.idle_preference != 0.0 {
                let _ = write!(
                    text,
                    ", zero torque's weights starting at {}",
                    self.idle_preference
                );
            }
        }
        if uniform_starts(self.env) {
            text.push_str(", uniform training starts");
        }
        text
    }

    /// The settings as the JSON summary records them, for `runs` runs.
    pub(crate) fn record(&self, runs: usize) -> SettingsRecord {
        let decay = |schedule| match schedule {
            Schedule::Constant => None,
            Schedule::StepDecay { factor, every } => Some(Decay { factor, every }),
        };
        let c = &self.common;
        SettingsRecord {
            episodes: self.episodes,
            runs,
            seed: self.seed,
            gamma: c.gamma,
            alpha_policy: c.alpha_policy,
            alpha_value: c.alpha_value,
            lambda: self.lambda,
            entropy: c.entropy,
            normalise: self.normalise,
            state_scale: self
                .state_scale
                .map(|StateScale { from, clip }| StateScaleRecord { from, clip }),
            restore_entropy: self.restore_entropy,
            first_visit: self.first_visit,
            sharpen: self.sharpen.map(|s| SharpenRecord {
                from: s.from,
                until: s.until,
                factor: s.factor,
            }),
            actor_weight: (c.actor_weight != ActorWeight::Discounted)
                .then(|| actor_weight_name(c.actor_weight)),
            decay: decay(c.schedule),
            entropy_decay: decay(c.entropy_schedule),
            idle_preference: (self.idle_preference != 0.0).then_some(self.idle_preference),
            features: match self.tiles {
                Some(coder) => {
                    let shape = coder.shape();
                    FeaturesRecord::Tiles {
                        tilings: shape.tilings,
                        tiles: shape.tiles,
                        table_size: shape.table_size,
                        velocity_span_pi: coder.velocity_span().map(|w| w / PI),
                        velocity_tiles: coder.velocity_tiles().map(|v| VelocityTilesRecord {
                            tilings: v.tilings,
                            tiles: v.tiles,
                        }),
                        eval: self.eval,
                    }
                }
                None => FeaturesRecord::Grid {
                    training_starts: if uniform_starts(self.env) {
                        "uniform"
                    } else {
                        "layout"
                    },
                },
            },
        }
    }
}

/// [`Settings`] as the JSON summary records them; λ and the normalise rate only where the
/// algorithm has them, the actor weighting only where it is even.
#[derive(Debug, Serialize)]
pub(crate) struct SettingsRecord {
    episodes: u32,
    runs: usize,
    seed: u64,
    gamma: f64,
    alpha_policy: f64,
    alpha_value: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    lambda: Option<f64>,
    entropy: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    normalise: Option<f64>,
    /// REINFORCE's per-state scale of δ; absent when it has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    state_scale: Option<StateScaleRecord>,
    /// `true` when REINFORCE restores the undecayed β after a cut episode; absent when it
    /// does not.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    restore_entropy: bool,
    /// `true` when REINFORCE steps its policy only at first visits; absent when it does not.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    first_visit: bool,
    /// REINFORCE's late sharpening of θ; absent when it has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    sharpen: Option<SharpenRecord>,
    /// `"even"` when the actor's steps are weighted evenly; absent for γ^t, the textbook
    /// form.
    #[serde(skip_serializing_if = "Option::is_none")]
    actor_weight: Option<&'static str>,
    /// `null` for constant step sizes.
    decay: Option<Decay>,
    entropy_decay: Option<Decay>,
    /// Acrobot's starting weight of the zero-torque action; absent when it starts at 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    idle_preference: Option<f64>,
    #[serde(flatten)]
    features: FeaturesRecord,
}

/// A per-state scale of δ: from episode `from`, clipped to ±`clip`.
#[derive(Debug, Serialize)]
struct StateScaleRecord {
    from: u32,
    clip: f64,
}

/// A late sharpening: θ × `factor` before every episode from `from` to `until` − 1.
#[derive(Debug, Serialize)]
struct SharpenRecord {
    from: u32,
    until: u32,
    factor: f64,
}

/// Extra 1-D tilings: `tilings` of ω1 and as many of ω2, of `tiles` tiles each.
#[derive(Debug, Serialize)]
struct VelocityTilesRecord {
    tilings: u32,
    tiles: u32,
}

/// A step decay: × `factor` every `every` episodes.
#[derive(Debug, Serialize)]
struct Decay {
    factor: f64,
    every: u32,
}

/// The features: Acrobot's tile coder (and its evaluation episodes), or the grids' starts.
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum FeaturesRecord {
    Tiles {
        tilings: u32,
        tiles: u32,
        table_size: u32,
        velocity_span_pi: [f64; 2],
        /// The extra 1-D tilings of each velocity; absent when there are none.
        #[serde(skip_serializing_if = "Option::is_none")]
        velocity_tiles: Option<VelocityTilesRecord>,
        eval: u32,
    },
    Grid {
        training_starts: &'static str,
    },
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
        LearnError::StateScaleClip(_) | LearnError::StateScaleFeatures(_) => "--state-scale: ",
        LearnError::SharpenFactor(_) => "--sharpen: ",
        LearnError::FirstVisitPairs(_) => "--first-visit: ",
        // No option sets these: the trace threshold is fixed, and the actions and weight
        // lengths follow from the environment. Listed so a new error must be placed here.
        LearnError::TraceThreshold(_)
        | LearnError::Actions(_)
        | LearnError::WeightLength { .. } => "",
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
        TileError::TooManyActive { .. } => "--tilings",
    };
    UsageError(format!("{flag}: {e}"))
}
