//! `tinyrl policy`: the study's Algorithm 4 — MCTS from every state, against value iteration.

use crate::args::{self, GridEnv};
use crate::commands::solve::solve;
use crate::planning::{POLICY_TOLERANCE, Plan, PoolUse, SearchArgs, find_policy};
use crate::plot::{PolicyPanel, policy_svg};
use crate::{grid_view, output};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use tinyrl::env::Action;
use tinyrl::model::{ActionSet, TabularModel};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Grid world (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::grid_env)]
    pub(crate) env: GridEnv,
    #[command(flatten)]
    pub(crate) search: SearchArgs,
    /// Also draw both policies side by side into this SVG file.
    #[arg(long, value_name = "FILE")]
    pub(crate) svg: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Serialize)]
struct Report {
    env: &'static str,
    settings: Plan,
    policy: Vec<Vec<Option<&'static str>>>,
    estimates: Vec<Vec<Option<f64>>>,
    agree: usize,
    states: usize,
    v_policy_start: f64,
    v_star_start: f64,
    evaluation_converged: bool,
    /// Over the searches from every state.
    #[serde(flatten)]
    pool: PoolUse,
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let GridEnv { id: env, world } = args.env;
    let plan = args.search.resolve(env)?;
    if let Some(path) = &args.svg {
        output::check_file("--svg", path)?;
    }
    let solution = solve(env, plan.gamma, POLICY_TOLERANCE)?;
    let found = find_policy(world, &plan, plan.seed, true)?;
    let n = world.num_states();
    let live: Vec<usize> = (0..n).filter(|&s| !world.is_terminal_index(s)).collect();
    let chosen = |s: usize| ActionSet(1 << found.actions[s]);
    let agree = live
        .iter()
        .filter(|&&s| solution.optimal[s].contains(usize::from(found.actions[s])))
        .count();
    let start = world.start_index();
    let (v_policy, v_star) = (found.values[start], solution.values[start]);
    if let Some(path) = &args.svg {
        let panels = [
            PolicyPanel {
                title: "value iteration".into(),
                world,
                actions: solution.optimal.clone(),
                flagged: vec![false; n],
            },
            PolicyPanel::judged(
                "MCTS".into(),
                world,
                |s| Some(usize::from(found.actions[s])),
                &solution.optimal,
            ),
        ];
        let caption = format!(
            "{}: {agree}/{} states optimal, V_mcts(start) {v_policy:.4}, V*(start) {v_star:.4}",
            env,
            live.len()
        );
        output::write_atomic(path, policy_svg(&caption, &panels).as_bytes())?;
    }
    if args.json {
        let name = |s: usize| {
            let action = (!world.is_terminal_index(s)).then_some(usize::from(found.actions[s]));
            action.and_then(Action::from_index).map(Action::name)
        };
        return output::print_json(
            out,
            &Report {
                env: env.name(),
                settings: plan,
                policy: grid_view::json_rows(world, name),
                estimates: grid_view::json_rows(world, |s| {
                    (!world.is_terminal_index(s)).then_some(found.estimates[s])
                }),
                agree,
                states: live.len(),
                v_policy_start: v_policy,
                v_star_start: v_star,
                evaluation_converged: found.converged,
                pool: found.pool,
            },
        );
    }
    writeln!(out, "{}: MCTS from every state, {}", env, plan.describe())?;
    let vi = grid_view::arrow_grid(world, |s| solution.optimal[s]);
    let mcts = grid_view::arrow_grid(world, |s| {
        if world.is_terminal_index(s) {
            ActionSet(0)
        } else {
            chosen(s)
        }
    });
    let estimates = grid_view::value_table(world, &found.estimates, 2);
    writeln!(
        out,
        "{}",
        grid_view::side_by_side(&[
            ("value iteration", &vi),
            ("MCTS", &mcts),
            ("MCTS root estimates", &estimates)
        ])
    )?;
    writeln!(out)?;
    writeln!(
        out,
        "optimal action chosen in {agree} of {} states",
        live.len()
    )?;
    let note = if found.converged {
        ""
    } else {
        " (evaluation did NOT converge)"
    };
    writeln!(
        out,
        "V_mcts(start) = {v_policy:.6} (exact value of the MCTS policy){note}"
    )?;
    writeln!(
        out,
        "V*(start)     = {v_star:.6} (ratio {:.4})",
        v_policy / v_star
    )?;
    writeln!(out, "{}", found.pool.describe())?;
    Ok(())
}
