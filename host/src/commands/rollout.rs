//! `tinyrl rollout`: step an environment through given actions.

use crate::dispatch::AnyEnv;
use crate::{args, output};
use serde::Serialize;
use std::io::Write;
use tinyrl::env::{AcrobotState, Action, Cell, EnvId, Environment, Episode, GridWorld};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Environment to step (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::env_id)]
    pub(crate) env: EnvId,
    /// Start state: `row,col` for grids, `theta1,theta2,omega1,omega2` for acrobot. Default:
    /// a draw from the start distribution with `--seed`.
    #[arg(long, value_name = "STATE", allow_hyphen_values = true)]
    pub(crate) from: Option<String>,
    /// Seed for the start draw and for random transitions.
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = crate::args::seed)]
    pub(crate) seed: u64,
    /// Actions by index, comma-separated (grids also take up, right, down, left).
    #[arg(long, value_name = "A1,A2,…", required = true)]
    pub(crate) actions: String,
    /// Truncate after this many steps; default: the environment's time limit.
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub(crate) time_limit: Option<u32>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

/// `rollout --json`: the start and every step taken, states as `show` gives them.
#[derive(Serialize)]
struct Rollout<S> {
    env: &'static str,
    start: S,
    steps: Vec<StepRecord<S>>,
}

#[derive(Serialize)]
struct StepRecord<S> {
    action: usize,
    state: S,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn grid_action(text: &str) -> Result<usize, String> {
    Action::ALL
        .iter()
        .position(|a| a.name() == text)
        .or_else(|| text.parse().ok().filter(|&a: &usize| a < 4))
        .ok_or_else(|| format!("action '{text}' is not allowed: use 0-3 or up, right, down, left"))
}

fn acrobot_action(text: &str) -> Result<usize, String> {
    text.parse()
        .ok()
        .filter(|&a: &usize| a < 3)
        .ok_or_else(|| format!("action '{text}' is not allowed: use 0, 1, 2 (torque -1, 0, +1)"))
}

fn parse_cell(world: &GridWorld, text: &str) -> anyhow::Result<Cell> {
    let allowed = format!(
        "give row,col with row in 0..{} and col in 0..{}",
        world.rows(),
        world.cols()
    );
    let numbers = args::list(text, |t| {
        t.parse::<u8>()
            .map_err(|_| format!("'{t}' is not a cell coordinate"))
    });
    let cell = match numbers.as_deref() {
        Ok([row, col]) => Cell::new(*row, *col),
        _ => crate::args::usage!("--from '{text}' is not a cell: {allowed}"),
    };
    if world.kind(cell).is_none() {
        crate::args::usage!("--from {cell} is off the grid: {allowed}");
    }
    if world.index_of(cell).is_none() {
        crate::args::usage!(
            "--from {cell} is a wall or cliff, not a state: pick an open cell (see `tinyrl envs`)"
        );
    }
    Ok(cell)
}

fn parse_acrobot(text: &str) -> anyhow::Result<AcrobotState> {
    let allowed = "give theta1,theta2,omega1,omega2 with angles in [-pi, pi], |omega1| <= 4pi, |omega2| <= 9pi";
    let numbers = args::list(text, |t| {
        t.parse::<f64>()
            .map_err(|_| format!("'{t}' is not a number"))
    });
    match numbers.as_deref() {
        Ok(&[t1, t2, w1, w2]) => match AcrobotState::new(t1, t2, w1, w2) {
            Ok(state) => Ok(state),
            Err(_) => crate::args::usage!("--from '{text}' is out of bounds: {allowed}"),
        },
        _ => crate::args::usage!("--from '{text}' is not an acrobot state: {allowed}"),
    }
}

/// Steps `env` through the actions of `args` (each parsed by `action`) from the start
/// `--from` gives (parsed by `parse`) or one drawn with `--seed`; returns the start and the
/// steps with states as `show` records them, and how many actions were left when the episode
/// ended.
///
/// # Errors
///
/// A usage error for bad actions or a bad start, the same on every environment for a
/// terminal start.
fn roll<E: Environment, S>(
    env: &E,
    args: &Args,
    action: fn(&str) -> Result<usize, String>,
    parse: impl Fn(&str) -> anyhow::Result<E::State>,
    show: impl Fn(&E::State) -> S,
) -> anyhow::Result<(Rollout<S>, usize)> {
    let actions = args::list(&args.actions, action)
        .map_err(|e| args::UsageError(format!("--actions: {e}")))?;
    let start = match &args.from {
        Some(text) => parse(text)?,
        None => env.initial_state(&mut tinyrl::rng::stream(args.seed, 0)),
    };
    if env.is_terminal(&start) {
        crate::args::usage!(
            "--from {} is terminal: no step can follow it; give a non-terminal start",
            args.from.as_deref().unwrap_or("(the drawn start)")
        );
    }
    let limit = args.time_limit.unwrap_or(env.time_limit());
    let mut rng = tinyrl::rng::stream(args.seed, 1);
    let mut episode = Episode::new(env, start, limit);
    let mut steps = Vec::new();
    for &action in &actions {
        if episode.is_over() {
            break;
        }
        let step = episode
            .step(action, &mut rng)
            .map_err(|e| args::UsageError(e.to_string()))?;
        steps.push(StepRecord {
            action,
            state: show(&step.state),
            reward: step.reward,
            terminated: step.terminated,
            truncated: step.truncated,
        });
    }
    let left = actions.len() - steps.len();
    let rollout = Rollout {
        env: args.env.name(),
        start: show(&start),
        steps,
    };
    Ok((rollout, left))
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    match AnyEnv::of(args.env) {
        AnyEnv::Grid(world) => {
            let (rollout, left) = roll(
                world,
                args,
                grid_action,
                |text| parse_cell(world, text),
                |c: &Cell| [c.row, c.col],
            )?;
            print(args, out, &rollout, left)
        }
        AnyEnv::Acrobot(acrobot) => {
            let (rollout, left) = roll(
                &acrobot,
                args,
                acrobot_action,
                parse_acrobot,
                |s: &AcrobotState| [s.theta1, s.theta2, s.omega1, s.omega2],
            )?;
            print(args, out, &rollout, left)
        }
    }
}

/// Prints `rollout` as JSON or as text, states in both as their JSON arrays.
fn print<S: Serialize>(
    args: &Args,
    out: &mut dyn Write,
    rollout: &Rollout<S>,
    left: usize,
) -> anyhow::Result<()> {
    if args.json {
        return output::print_json(out, rollout);
    }
    let state = |s: &S| serde_json::to_string(s);
    writeln!(out, "{} from {}", args.env, state(&rollout.start)?)?;
    for (i, step) in rollout.steps.iter().enumerate() {
        writeln!(
            out,
            "{:>4}  action {}  state {}  reward {}  terminated {}  truncated {}",
            i + 1,
            step.action,
            state(&step.state)?,
            step.reward,
            step.terminated,
            step.truncated
        )?;
    }
    let total: f64 = rollout.steps.iter().map(|s| s.reward).sum();
    writeln!(out, "return {total} over {} steps", rollout.steps.len())?;
    if left > 0 {
        writeln!(
            out,
            "the episode ended; {left} remaining action(s) were not taken"
        )?;
    }
    Ok(())
}
