//! `tinyrl mcts`: play episodes acting by MCTS at every step.

use crate::dispatch::with_env;
use crate::planning::{EpisodeOutcome, Plan, PlanEnv, PoolUse, SearchArgs, episode};
use crate::stats::{Spread, spread};
use crate::{args, output, runs};
use serde::Serialize;
use std::io::Write;
use tinyrl::env::EnvId;

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Environment (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::env_id)]
    pub(crate) env: EnvId,
    /// Episodes to play (episode i uses random stream (seed, i)).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = args::count)]
    pub(crate) episodes: u32,
    #[command(flatten)]
    pub(crate) search: SearchArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Serialize)]
struct EpisodeRecord {
    seed: u64,
    episode: u32,
    #[serde(flatten)]
    outcome: EpisodeOutcome,
}

#[derive(Serialize)]
struct Report {
    env: &'static str,
    settings: Plan,
    episodes: Vec<EpisodeRecord>,
    mean_return: f64,
    min_return: f64,
    max_return: f64,
    /// Over every search of every episode.
    #[serde(flatten)]
    pool: PoolUse,
}

/// Plays `episodes` episodes of `plan` in parallel, episode i with stream (seed, i).
pub(crate) fn play<E: PlanEnv>(
    env: &E,
    plan: &Plan,
    episodes: u32,
) -> anyhow::Result<Vec<EpisodeOutcome>> {
    runs::parallel_map(episodes as usize, "episodes", |i| {
        episode(env, plan, i as u64)
    })
    .into_iter()
    .collect()
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let plan = args.search.resolve(args.env)?;
    let outcomes = with_env!(args.env, |env| play(env, &plan, args.episodes))?;
    let returns: Vec<f64> = outcomes.iter().map(|o| o.total).collect();
    let Spread { mean, min, max } = spread(returns.iter().copied());
    let pool = outcomes
        .iter()
        .fold(PoolUse::default(), |p, o| p.and(o.pool));
    if args.json {
        let episodes = outcomes
            .into_iter()
            .enumerate()
            .map(|(i, outcome)| EpisodeRecord {
                seed: plan.seed,
                episode: i as u32,
                outcome,
            })
            .collect();
        return output::print_json(
            out,
            &Report {
                env: args.env.name(),
                settings: plan,
                episodes,
                mean_return: mean,
                min_return: min,
                max_return: max,
                pool,
            },
        );
    }
    writeln!(out, "{}: MCTS at every step, {}", args.env, plan.describe())?;
    writeln!(
        out,
        "episode  return   discounted  steps  end         V(S0) estimate"
    )?;
    for (i, o) in outcomes.iter().enumerate() {
        let end = if o.terminated {
            "terminated"
        } else {
            "truncated"
        };
        writeln!(
            out,
            "{i:>7}  {:>7.2}  {:>10.4}  {:>5}  {end:<10}  {:>10.4}",
            o.total, o.discounted_return, o.steps, o.v_root_first
        )?;
    }
    writeln!(
        out,
        "mean return {mean:.3} (min {min:.3}, max {max:.3}) over {} episodes",
        returns.len()
    )?;
    writeln!(out, "{}", pool.describe())?;
    Ok(())
}
