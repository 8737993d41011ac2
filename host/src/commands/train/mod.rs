//! `tinyrl train`: REINFORCE with baseline, one-step Actor-Critic or Actor-Critic(λ) on any
//! environment over independent runs, with learning curves, and the learned policy judged
//! exactly against value iteration (grids) or by evaluation episodes (Acrobot).
//!
//! One run is [`run_one`], a pure function of the [`Settings`] and the run index: it trains
//! from `rng::stream(seed, run)` and evaluates from two streams of its own (tagged indices that
//! no training run uses), so `tinyrl reproduce` can call it as a unit of work and results never
//! depend on the number of threads.

mod engine;
mod report;
mod settings;
mod summary;

pub(crate) use engine::{
    GridJudgement, Judgement, Reference, RunOutcome, TrainOutcome, run_one, train,
};
pub(crate) use settings::{Settings, uniform_starts};
pub(crate) use summary::Medians;

use crate::{args, output};
use clap::ValueEnum;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;
use tinyrl::env::EnvId;
use tinyrl::features::{NARROW_VELOCITY_SPAN, TileShape, VelocityTiles};
use tinyrl::policy::{ActorWeight, Schedule};
use tinyrl::reinforce::{Sharpen, StateScale};

/// REINFORCE's episode buffer: the longest time limit of the bundled environments (grids
/// 1000, Acrobot 500), so only an unusual environment fills it (reported as overflow).
pub(crate) const BUFFER: usize = 1000;

/// The largest tile table accepted: 2^24 entries, 256 MiB of weights per run for 3 actions.
pub(crate) const MAX_TABLE: u32 = 1 << 24;

/// Stream index tags of the evaluation episodes (run indices are `u32`, so never collide).
const EVAL_STOCHASTIC: u64 = 1 << 62;
const EVAL_GREEDY: u64 = 1 << 63;

/// Curves longer than this many points are averaged over windows of episodes.
const CURVE_POINTS: usize = 250;

/// The learning algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Algo {
    /// REINFORCE with baseline (Sutton & Barto §13.4).
    Reinforce,
    /// One-step Actor-Critic (§13.5).
    ActorCritic,
    /// Actor-Critic with sparse eligibility traces (§13.6).
    ActorCriticLambda,
}

impl Algo {
    /// Every algorithm, in the order of `--help`.
    pub(crate) const ALL: [Algo; 3] = [Algo::Reinforce, Algo::ActorCritic, Algo::ActorCriticLambda];

    /// The command-line name.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Algo::Reinforce => "reinforce",
            Algo::ActorCritic => "actor-critic",
            Algo::ActorCriticLambda => "actor-critic-lambda",
        }
    }
}

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Learning algorithm.
    #[arg(long, value_enum)]
    pub(crate) algo: Algo,
    /// Environment (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::env_id)]
    pub(crate) env: EnvId,
    /// Training episodes per run [default: 2000 on the grids, cat-monsters REINFORCE 3000; on
    /// acrobot 500, REINFORCE 1000].
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub(crate) episodes: Option<u32>,
    /// Independent runs, run r training from the random stream (seed, r); run in parallel.
    #[arg(long, value_name = "R", default_value_t = 5, value_parser = args::count)]
    pub(crate) runs: u32,
    /// Base seed of every run's streams.
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = crate::args::seed)]
    pub(crate) seed: u64,
    /// Discount γ in (0, 1] [default: gridworld 0.95, cat-monsters 0.925, cliff-walking 0.9,
    /// acrobot 1].
    #[arg(
        long,
        value_name = "G",
        allow_negative_numbers = true,
        value_parser = args::number("it must be in (0, 1]")
    )]
    pub(crate) gamma: Option<f64>,
    /// Actor step size α_θ ≥ 0, divided by the number of active features [default: below].
    #[arg(
        long,
        value_name = "A",
        allow_negative_numbers = true,
        value_parser = args::number("it must be a number >= 0")
    )]
    pub(crate) alpha_policy: Option<f64>,
    /// Critic (baseline) step size α_w ≥ 0, divided by the number of active features
    /// [default: below].
    #[arg(
        long,
        value_name = "A",
        allow_negative_numbers = true,
        value_parser = args::number("it must be a number >= 0")
    )]
    pub(crate) alpha_value: Option<f64>,
    /// Trace decay λ in [0, 1], actor-critic-lambda only [default: below].
    #[arg(
        long,
        value_name = "L",
        allow_negative_numbers = true,
        value_parser = args::number("it must be in [0, 1]")
    )]
    pub(crate) lambda: Option<f64>,
    /// Entropy regularisation β ≥ 0 [default: below].
    #[arg(
        long,
        value_name = "B",
        allow_negative_numbers = true,
        value_parser = args::number("it must be a number >= 0")
    )]
    pub(crate) entropy: Option<f64>,
    /// REINFORCE only: divide δ in the policy step by its running RMS, updated at rate R in
    /// [0, 1]; 0 turns it off [default: below].
    #[arg(
        long,
        value_name = "R",
        allow_negative_numbers = true,
        value_parser = args::number("it must be in [0, 1]")
    )]
    pub(crate) normalise: Option<f64>,
    /// REINFORCE only: from episode FROM on, divide δ by its running RMS in its own state
    /// (taken before this δ, so not biased against rare outcomes) and clip that to ±CLIP > 0;
    /// off keeps the one running RMS throughout. Needs --normalise above 0, and at most 32
    /// features [default: below].
    #[arg(long, value_name = "FROM/CLIP|off", value_parser = parse_state_scale)]
    pub(crate) state_scale: Option<MaybeStateScale>,
    /// REINFORCE only: after an episode cut short by the time limit, train the next one with
    /// the undecayed β (--entropy), so a policy that has stopped finding the goal keeps
    /// exploring; off keeps the entropy schedule's β throughout [default: below].
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub(crate) restore_entropy: Option<bool>,
    /// REINFORCE only: take the policy steps only at each state-action's first visit in an
    /// episode (the baseline still learns from every step), so one looping episode cannot push
    /// one state's preferences many times; off steps at every visit. At most 256
    /// state-actions [default: below].
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub(crate) first_visit: Option<bool>,
    /// REINFORCE only: before every episode from FROM to UNTIL − 1 (counted from 0), multiply
    /// the policy's weights θ by FACTOR ≥ 1, so the softmax policy sharpens toward the greedy
    /// one (the greedy actions stay the same) by FACTOR^(UNTIL − FROM) at most; off leaves θ
    /// to the updates [default: below].
    #[arg(long, value_name = "FROM/UNTIL/FACTOR|off", value_parser = parse_sharpen)]
    pub(crate) sharpen: Option<MaybeSharpen>,
    /// Step decay: both step sizes times FACTOR in (0, 1] after every EVERY episodes, e.g.
    /// 0.5/500; 1/1 keeps them constant [default: below].
    #[arg(long, value_name = "FACTOR/EVERY", value_parser = parse_decay)]
    pub(crate) decay: Option<Schedule>,
    /// Entropy decay: β times FACTOR in (0, 1] after every EVERY episodes, on top of --decay
    /// [default: below].
    #[arg(long, value_name = "FACTOR/EVERY", value_parser = parse_decay)]
    pub(crate) entropy_decay: Option<Schedule>,
    /// How the actor's step at step t of an episode is weighted: discounted (by γ^t, the
    /// textbook form) or even (every step alike) [default: below].
    #[arg(long, value_name = "W", value_parser = parse_actor_weight)]
    pub(crate) actor_weight: Option<ActorWeight>,
    /// Acrobot: number of offset tilings, 1 to 32 [default: 8].
    #[arg(long, value_name = "T", value_parser = args::whole)]
    pub(crate) tilings: Option<u32>,
    /// Acrobot: tiles per dimension in each tiling, ≥ 1 [default: 6].
    #[arg(long, value_name = "K", value_parser = args::whole)]
    pub(crate) tiles: Option<u32>,
    /// Acrobot: entries of the hashed tile table, from the number of tilings to 2^24
    /// [default: 65536].
    #[arg(long, value_name = "M", value_parser = args::whole)]
    pub(crate) table_size: Option<u32>,
    /// Acrobot: the tiles span ω1 in ±W1·π and ω2 in ±W2·π, faster velocities in the end
    /// tiles; 4,9 is the clip ranges [default: 2.5,5].
    #[arg(long, value_name = "W1,W2", value_parser = parse_span)]
    pub(crate) velocity_span: Option<[f64; 2]>,
    /// Acrobot: T extra 1-D tilings of ω1 and T of ω2, each of K tiles over the velocity span
    /// and hashed into the same table, so the policy can tell apart velocities the 4-D tiles
    /// lump together; off codes the 4-D tilings only. At most 32 active features in all
    /// [default: below].
    #[arg(long, value_name = "T/K|off", value_parser = parse_velocity_tiles)]
    pub(crate) velocity_tiles: Option<MaybeVelocityTiles>,
    /// Acrobot: every actor weight of the zero-torque action starts at P (the torques' at 0),
    /// so with T active features π(0 N·m) starts at e^(T·P)/(2 + e^(T·P)) in every state
    /// [default: actor-critic-lambda -0.5, the others 0].
    #[arg(
        long,
        value_name = "P",
        allow_negative_numbers = true,
        value_parser = args::number("it must be a finite number")
    )]
    pub(crate) idle_preference: Option<f64>,
    /// Acrobot: evaluation episodes per run, each of the stochastic and the greedy policy
    /// [default: 100].
    #[arg(long, value_name = "E", value_parser = args::count)]
    pub(crate) eval: Option<u32>,
    /// Write episodes.csv, summary.json and SVG plots into DIR [default: write no files].
    #[arg(long, value_name = "DIR")]
    pub(crate) out: Option<PathBuf>,
    /// Print the JSON summary instead of text.
    #[arg(long)]
    pub(crate) json: bool,
    /// Acrobot: write run 0's actor to FILE in tinyrl's weights format (`tinyrl play`, the
    /// firmware).
    #[arg(long, value_name = "FILE")]
    pub(crate) export: Option<PathBuf>,
}

/// `FACTOR/EVERY` as a step-decay schedule, checked by the core.
pub(crate) fn parse_decay(text: &str) -> Result<Schedule, String> {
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

/// A per-state scale or none (`off`). An alias, so clap reads `Option<MaybeStateScale>` as an
/// option that takes a value, not as one whose value is optional.
pub(crate) type MaybeStateScale = Option<StateScale>;

/// `off` as `None` and `A/B` as `Some((a, b))`; anything else is `Err`, for the caller to name.
fn parse_pair_or_off<A: std::str::FromStr, B: std::str::FromStr>(
    text: &str,
) -> Result<Option<(A, B)>, ()> {
    if text == "off" {
        return Ok(None);
    }
    text.split_once('/')
        .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)))
        .map(Some)
        .ok_or(())
}

/// `FROM/CLIP` as a per-state scale, or `off` for none; the clip is checked by the core.
pub(crate) fn parse_state_scale(text: &str) -> Result<Option<StateScale>, String> {
    let pair = parse_pair_or_off(text).map_err(|()| {
        format!(
            "'{text}' is not a state scale: give FROM/CLIP with FROM a whole number of \
             episodes and CLIP > 0, e.g. 1500/3, or off"
        )
    })?;
    Ok(pair.map(|(from, clip)| StateScale { from, clip }))
}

/// `on` or `off` as a switch.
pub(crate) fn parse_on_off(text: &str) -> Result<bool, String> {
    match text {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("'{text}' is not a switch: give on or off")),
    }
}

/// A late sharpening or none (`off`); an alias for the reason [`MaybeStateScale`] is one.
pub(crate) type MaybeSharpen = Option<Sharpen>;

/// `FROM/UNTIL/FACTOR` as a late sharpening, or `off` for none; the factor is checked by the
/// core.
pub(crate) fn parse_sharpen(text: &str) -> Result<Option<Sharpen>, String> {
    if text == "off" {
        return Ok(None);
    }
    let mut parts = text.split('/').map(str::trim);
    let parsed = (|| {
        let from = parts.next()?.parse().ok()?;
        let until = parts.next()?.parse().ok()?;
        let factor = parts.next()?.parse().ok()?;
        (parts.next().is_none() && until > from).then_some(Sharpen {
            from,
            until,
            factor,
        })
    })();
    parsed.map(Some).ok_or_else(|| {
        format!(
            "'{text}' is not a sharpening: give FROM/UNTIL/FACTOR with whole numbers of \
             episodes FROM < UNTIL and FACTOR >= 1, e.g. 800/1000/1.004, or off"
        )
    })
}

/// Velocity tilings or none (`off`); an alias for the same reason as [`MaybeSharpen`].
pub(crate) type MaybeVelocityTiles = Option<VelocityTiles>;

/// `T/K` as extra velocity tilings, or `off` for none; the counts are checked by the core.
pub(crate) fn parse_velocity_tiles(text: &str) -> Result<Option<VelocityTiles>, String> {
    let pair = parse_pair_or_off(text).map_err(|()| {
        format!(
            "'{text}' is not a velocity tiling: give T/K with whole numbers T >= 1 of tilings \
             and K >= 1 of tiles, e.g. 2/24, or off"
        )
    })?;
    Ok(pair.map(|(tilings, tiles)| VelocityTiles { tilings, tiles }))
}

/// `discounted` or `even` as an [`ActorWeight`].
pub(crate) fn parse_actor_weight(text: &str) -> Result<ActorWeight, String> {
    [ActorWeight::Discounted, ActorWeight::Even]
        .into_iter()
        .find(|&w| actor_weight_name(w) == text)
        .ok_or_else(|| {
            format!("'{text}' is not an actor weighting: give discounted (by γ^t) or even")
        })
}

/// The command-line name of an [`ActorWeight`].
pub(crate) fn actor_weight_name(weight: ActorWeight) -> &'static str {
    match weight {
        ActorWeight::Discounted => "discounted",
        ActorWeight::Even => "even",
    }
}

/// `W1,W2` (multiples of π) as the half-widths of the velocity ranges, checked by the core.
pub(crate) fn parse_span(text: &str) -> Result<[f64; 2], String> {
    let parts = args::list(text, args::positive)?;
    match parts[..] {
        [w1, w2] => Ok([w1 * PI, w2 * PI]),
        _ => Err(format!(
            "'{text}' is not a velocity span: give W1,W2, two positive numbers (multiples of pi)"
        )),
    }
}

/// The defaults of every environment and algorithm, from [`Settings::defaults`], for `--help`.
pub(crate) fn defaults_help() -> String {
    let mut text = String::from(
        "Defaults (the core's tuned `*Config::for_env`; λ only for actor-critic-lambda, the \
         normalise rate only for reinforce):\n",
    );
    let _ = writeln!(
        text,
        "  {:<23}{:<20}{:>6}{:>6}{:>6}{:>5}{:>5}{:>9}{:>5}{:>9}",
        "env", "algo", "gamma", "a_pol", "a_val", "lam", "beta", "beta_dec", "norm", "episodes"
    );
    let mut even = Vec::new();
    let mut decaying = Vec::new();
    let mut per_state = Vec::new();
    let mut restoring = Vec::new();
    let mut first_visit = Vec::new();
    let mut sharpening = Vec::new();
    for env in EnvId::ALL {
        for algo in Algo::ALL {
            let s = Settings::defaults(env, algo);
            let lambda = s.lambda.map_or_else(|| "-".into(), |l| l.to_string());
            let normalise = s.normalise.map_or_else(|| "-".into(), |r| r.to_string());
            let entropy_decay = match s.common.entropy_schedule {
                Schedule::Constant => "-".into(),
                Schedule::StepDecay { factor, every } => format!("{factor}/{every}"),
            };
            let _ = writeln!(
                text,
                "  {:<23}{:<20}{:>6}{:>6}{:>6}{:>5}{:>5}{:>9}{:>5}{:>9}",
                env.name(),
                algo.name(),
                s.common.gamma,
                s.common.alpha_policy,
                s.common.alpha_value,
                lambda,
                s.common.entropy,
                entropy_decay,
                normalise,
                s.episodes
            );
            if s.common.actor_weight == ActorWeight::Even {
                even.push(format!("{} {}", env.name(), algo.name()));
            }
            if let Schedule::StepDecay { factor, every } = s.common.schedule {
                decaying.push(format!("{} {} ({factor}/{every})", env.name(), algo.name()));
            }
            if let Some(StateScale { from, clip }) = s.state_scale {
                per_state.push(format!("{} {} ({from}/{clip})", env.name(), algo.name()));
            }
            if s.restore_entropy {
                restoring.push(format!("{} {}", env.name(), algo.name()));
            }
            if s.first_visit {
                first_visit.push(format!("{} {}", env.name(), algo.name()));
            }
            if let Some(Sharpen {
                from,
                until,
                factor,
            }) = s.sharpen
            {
                let (env, algo) = (env.name(), algo.name());
                sharpening.push(format!("{env} {algo} ({from}/{until}/{factor})"));
            }
        }
    }
    let tiles = TileShape::ACROBOT;
    let _ = write!(
        text,
        "Step sizes are constant by default, but decay (--decay) for {}; beta_dec 0.5/250 \
         halves β every 250 episodes (--entropy-decay). The actor's step at step t of an \
         episode is weighted by γ^t (--actor-weight discounted), but evenly (--actor-weight \
         even) for {}. REINFORCE scales δ per state late in training (--state-scale) for \
         {}, trains the episode after one cut by the time limit with the undecayed β \
         (--restore-entropy) for {}, steps its policy only at each state-action's first visit \
         in an episode (--first-visit) for {}, and sharpens its policy late in training (--sharpen) \
         for {}. Acrobot is \
         tile-coded with {} tilings × {} tiles per dimension hashed into {} entries (angles \
         over [-pi, pi], wrapping; velocities over \
         ±{}pi and ±{}pi, faster ones in the end tiles; `--velocity-span 4,9` tiles the clip ranges) \
         and evaluated over 100 episodes per policy; for reinforce it adds {} tilings × {} tiles \
         of ω1 alone and as many of ω2 alone (--velocity-tiles); for actor-critic-lambda every \
         weight of the zero-torque action starts at {} (--idle-preference). Grid \
         policies are evaluated exactly from the layout's start; cliff-walking and \
         cliff-walking-terminal train from uniform starts, as the study did. Runs of one \
         setting are identical for any number of threads.",
        decaying.join(", "),
        even.join(", "),
        per_state.join(", "),
        restoring.join(", "),
        first_visit.join(", "),
        sharpening.join(", "),
        tiles.tilings,
        tiles.tiles,
        tiles.table_size,
        NARROW_VELOCITY_SPAN[0] / PI,
        NARROW_VELOCITY_SPAN[1] / PI,
        VelocityTiles::ACROBOT.tilings,
        VelocityTiles::ACROBOT.tiles,
        settings::ACROBOT_LAMBDA_IDLE_PREFERENCE
    );
    text
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let settings = Settings::from_args(args)?;
    if let Some(path) = &args.export {
        crate::commands::play::check_export(&settings)?;
        output::check_file("--export", path)?;
    }
    if let Some(dir) = &args.out {
        output::check_dir("--out", dir)?;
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
