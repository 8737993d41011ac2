//! `tinyrl sweep`: the study's Figures 2–9 — MCTS over a range of budgets or depths, several
//! runs each, with the estimated V(S0) beside the true value of the policy followed.
//!
//! What is computed per (value, run), run r using streams derived from (seed, value index ·
//! runs + r):
//! - **estimated V(S0)**: the root estimate of one search from the start state, the study's
//!   figure;
//! - **true value**: for the grids, the exact value at the start of the policy that policy
//!   finding (one search per state) produces at that setting, by exact policy evaluation;
//!   for Acrobot, the return of one episode acting by MCTS at every step.

use crate::dispatch::AnyEnv;
use crate::planning::{
    LeafData, Plan, PoolUse, SearchArgs, Workspace, find_policy, play_episode, search_once,
};
use crate::plot::{Band, BandChart, write_band_chart};
use crate::stats::spread;
use crate::{args, output, runs};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use tinyrl::env::EnvId;
use tinyrl::model::TabularModel;

/// The parameter a sweep varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum Vary {
    Budget,
    Depth,
}

/// The swept values (one clap value holding the whole comma-separated list).
#[derive(Clone, Debug)]
pub(crate) struct Values(pub Vec<u32>);

fn values(text: &str) -> Result<Values, String> {
    args::list(text, args::count).map(Values)
}

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Environment (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::env_id)]
    pub(crate) env: EnvId,
    /// The parameter to vary.
    #[arg(long, value_enum)]
    pub(crate) vary: Vary,
    /// Its values, comma-separated whole numbers ≥ 1.
    #[arg(long, value_name = "V1,V2,…", value_parser = values)]
    pub(crate) values: Values,
    /// Runs per value.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = args::count)]
    pub(crate) runs: u32,
    /// Directory for sweep-ENV-VARY.{csv,json,svg}.
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub(crate) out: PathBuf,
    #[command(flatten)]
    pub(crate) search: SearchArgs,
}

#[derive(Serialize, Clone)]
struct Row {
    value: u32,
    run: u32,
    #[serde(flatten)]
    unit: Unit,
}

/// One run of a sweep: the estimated V(S0), the true value of the policy followed, and how
/// the run's searches used their pools.
#[derive(Serialize, Clone, Copy, Debug)]
pub(crate) struct Unit {
    pub(crate) v_root: f64,
    pub(crate) v_policy: f64,
    #[serde(flatten)]
    pub(crate) pool: PoolUse,
}

#[derive(Serialize)]
struct Summary {
    value: u32,
    /// What this value's runs searched with: the swept option, and a default pool that
    /// follows the budget.
    settings: Plan,
    v_root_mean: f64,
    v_root_min: f64,
    v_root_max: f64,
    v_policy_mean: f64,
    v_policy_min: f64,
    v_policy_max: f64,
    #[serde(flatten)]
    pool: PoolUse,
}

#[derive(Serialize)]
struct Report<'a> {
    env: &'static str,
    vary: Vary,
    runs: u32,
    true_value: &'static str,
    summary: &'a [Summary],
    rows: &'a [Row],
}

/// One run of a sweep, unit `index` (value index · runs + run): the estimated V(S0) and the
/// true value of the policy followed, as the module documentation says.
pub(crate) fn sweep_unit(env: EnvId, plan: &Plan, index: u64) -> anyhow::Result<Unit> {
    let mut rng = tinyrl::rng::stream(plan.seed, index);
    match AnyEnv::of(env) {
        AnyEnv::Grid(world) => {
            let start = world.start_cell();
            let leaf = LeafData::new(world, plan)?;
            let mut work = Workspace::new(world, plan, &leaf, start)?;
            let first = search_once(world, plan, &mut work, start, &mut rng)?;
            // Each run's policy finding gets its own base seed.
            let found = find_policy(world, plan, plan.seed ^ ((index + 1) << 32), false)?;
            Ok(Unit {
                v_root: first.root_value,
                v_policy: found.values[world.start_index()],
                pool: PoolUse::of(&first).and(found.pool),
            })
        }
        AnyEnv::Acrobot(acrobot) => {
            let episode = play_episode(&acrobot, plan, &mut rng)?;
            Ok(Unit {
                v_root: episode.v_root_first,
                v_policy: episode.total,
                pool: episode.pool,
            })
        }
    }
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let plans = plans(args)?;
    output::check_dir("--out", &args.out)?;
    let runs_per = args.runs as usize;
    let unit = |i: usize| -> anyhow::Result<Row> {
        Ok(Row {
            value: args.values.0[i / runs_per],
            run: (i % runs_per) as u32,
            unit: sweep_unit(args.env, &plans[i / runs_per], i as u64)?,
        })
    };
    let rows: Vec<Row> = runs::parallel_map(plans.len() * runs_per, "runs", unit)
        .into_iter()
        .collect::<anyhow::Result<_>>()?;
    let summary = summarise(args, &plans, &rows);
    let stem = format!("sweep-{}-{}", args.env, args.vary.name());
    write_files(args, &stem, &plans, &summary, &rows)?;
    print_table(args, &plans, &summary, out)?;
    writeln!(
        out,
        "wrote {}",
        args.out.join(format!("{stem}.{{csv,json,svg}}")).display()
    )?;
    Ok(())
}

impl Vary {
    /// The option it varies, as `--vary` and the file names spell it.
    fn name(self) -> &'static str {
        match self {
            Vary::Budget => "budget",
            Vary::Depth => "depth",
        }
    }
}

/// One plan per swept value: the search options with the swept one set to the value.
fn plans(args: &Args) -> anyhow::Result<Vec<Plan>> {
    // `--values` replaces the swept option, so one given too would be ignored without a word.
    let swept = args.vary.name();
    let given = match args.vary {
        Vary::Budget => args.search.budget,
        Vary::Depth => args.search.depth,
    };
    if let Some(value) = given {
        args::usage!(
            "--{swept} {value} is not allowed with --vary {swept}: --values gives the {swept}s"
        );
    }
    args.values
        .0
        .iter()
        .map(|&v| {
            let mut search = args.search.clone();
            match args.vary {
                Vary::Budget => search.budget = Some(v),
                Vary::Depth => search.depth = Some(v),
            }
            search.resolve(args.env)
        })
        .collect()
}

/// What the true value is on `env`, and its curve's label.
fn true_value(env: EnvId) -> (&'static str, &'static str) {
    match AnyEnv::of(env) {
        AnyEnv::Grid(_) => (
            "exact value at the start of the policy found by MCTS from every state",
            "true value of the MCTS policy (exact)",
        ),
        AnyEnv::Acrobot(_) => (
            "return of an episode acting by MCTS at every step",
            "episode return of the MCTS policy",
        ),
    }
}

/// Each value's mean and range over its runs (`rows`, value by value).
fn summarise(args: &Args, plans: &[Plan], rows: &[Row]) -> Vec<Summary> {
    let runs_per = args.runs as usize;
    plans
        .iter()
        .zip(rows.chunks(runs_per))
        .zip(&args.values.0)
        .map(|((&settings, chunk), &value)| {
            let root = spread(chunk.iter().map(|r| r.unit.v_root));
            let policy = spread(chunk.iter().map(|r| r.unit.v_policy));
            let pool = chunk
                .iter()
                .fold(PoolUse::default(), |p, r| p.and(r.unit.pool));
            Summary {
                value,
                settings,
                v_root_mean: root.mean,
                v_root_min: root.min,
                v_root_max: root.max,
                v_policy_mean: policy.mean,
                v_policy_min: policy.min,
                v_policy_max: policy.max,
                pool,
            }
        })
        .collect()
}

/// `STEM.csv` (every run), `STEM.json` (the summary and every run) and `STEM.svg` (both
/// curves with their ranges) under `--out`.
fn write_files(
    args: &Args,
    stem: &str,
    plans: &[Plan],
    summary: &[Summary],
    rows: &[Row],
) -> anyhow::Result<()> {
    let csv = output::csv_bytes(
        &[
            "value",
            "run",
            "v_root",
            "v_policy",
            "pool_limited",
            "nodes_used",
            "recycled",
        ],
        rows.iter().map(|r| {
            [
                r.value.to_string(),
                r.run.to_string(),
                r.unit.v_root.to_string(),
                r.unit.v_policy.to_string(),
                r.unit.pool.pool_limited.to_string(),
                r.unit.pool.nodes_used.to_string(),
                r.unit.pool.recycled.to_string(),
            ]
        }),
    )?;
    output::write_atomic(&args.out.join(format!("{stem}.csv")), &csv)?;
    let (true_value, policy_label) = true_value(args.env);
    output::write_json(
        &args.out.join(format!("{stem}.json")),
        &Report {
            env: args.env.name(),
            vary: args.vary,
            runs: args.runs,
            true_value,
            summary,
            rows,
        },
    )?;
    let runs_per = args.runs as usize;
    let x: Vec<f64> = args.values.0.iter().map(|&v| f64::from(v)).collect();
    let per_run = |f: fn(&Unit) -> f64| -> Vec<Vec<f64>> {
        (0..runs_per)
            .map(|r| {
                (0..plans.len())
                    .map(|k| f(&rows[k * runs_per + r].unit))
                    .collect()
            })
            .collect()
    };
    // The options every value shares; `--values` has at least one.
    let first = plans[0];
    let vary = args.vary.name();
    let chart = BandChart {
        title: format!(
            "{}: return vs MCTS {vary} ({} runs; c={}, γ={}, {})",
            args.env,
            args.runs,
            first.c,
            first.gamma,
            match args.vary {
                Vary::Budget => format!("depth={}", first.depth),
                Vary::Depth => format!("budget={}", first.budget),
            }
        ),
        x_label: vary.to_string(),
        y_label: "return from S0".into(),
        log_x: args.vary == Vary::Budget,
        series: vec![
            Band::from_runs(
                "estimated V(S0) (root estimate)",
                x.clone(),
                &per_run(|r| r.v_root),
            ),
            Band::from_runs(policy_label, x, &per_run(|r| r.v_policy)),
        ],
    };
    write_band_chart(&args.out.join(format!("{stem}.svg")), &chart)
}

/// The text report: the settings of the first value, then one line per value.
fn print_table(
    args: &Args,
    plans: &[Plan],
    summary: &[Summary],
    out: &mut dyn Write,
) -> anyhow::Result<()> {
    let vary = args.vary.name();
    writeln!(
        out,
        "{}: MCTS {vary} sweep, {} runs each; at {vary} {}: {}",
        args.env,
        args.runs,
        args.values.0[0],
        plans[0].describe()
    )?;
    writeln!(
        out,
        "{vary:>8}  estimated V(S0) mean [min, max]   true value mean [min, max]      pool  pool limited  nodes used  recycled"
    )?;
    for s in summary {
        writeln!(
            out,
            "{:>8}  {:>9.3} [{:>8.3}, {:>8.3}]   {:>9.3} [{:>8.3}, {:>8.3}]   {:>7}  {:>12}  {:>10}  {:>8}",
            s.value,
            s.v_root_mean,
            s.v_root_min,
            s.v_root_max,
            s.v_policy_mean,
            s.v_policy_min,
            s.v_policy_max,
            s.settings.pool,
            if s.pool.pool_limited { "yes" } else { "no" },
            s.pool.nodes_used,
            s.pool.recycled
        )?;
    }
    writeln!(out, "true value: {}", true_value(args.env).0)?;
    Ok(())
}
