//! `tinyrl solve`: value iteration on a grid world.

use crate::args::{self, GridEnv};
use crate::{grid_view, output};
use serde::Serialize;
use std::io::Write;
use tinyrl::env::EnvId;
use tinyrl::model::{
    ActionSet, Convergence, TabularModel, Tolerance, UniformPolicy, evaluate_policy,
    greedy_actions, value_iteration,
};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Grid world to solve (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::grid_env)]
    pub(crate) env: GridEnv,
    /// Discount factor in (0, 1]; default: the study's (gridworld 0.99, cat-monsters 0.925,
    /// cliff-walking 0.9).
    #[arg(long, value_name = "G", value_parser = args::gamma)]
    pub(crate) gamma: Option<f64>,
    /// Stop when V is within this distance of V* (see `Tolerance` in the core docs).
    #[arg(long, value_name = "T", default_value = "1e-10", value_parser = args::positive)]
    pub(crate) tol: f64,
    /// Give up after this many sweeps (and say so).
    #[arg(long, value_name = "N", default_value = "100000", value_parser = args::count)]
    pub(crate) max_iterations: u32,
    /// Print JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

/// Q-values within this distance of the best count as ties.
pub(crate) const TIE: f64 = 1e-9;

/// A grid world's exact solution: V*, the optimal action sets, and how the solve went.
pub(crate) struct Solution {
    pub(crate) values: Vec<f64>,
    pub(crate) optimal: Vec<ActionSet>,
    pub(crate) run: Convergence,
}

/// Solves `env` at `gamma` with `tolerance`.
pub(crate) fn solve(env: EnvId, gamma: f64, tolerance: Tolerance) -> anyhow::Result<Solution> {
    let Some(world) = env.grid() else {
        crate::args::usage!("'{env}' has no tabular model")
    };
    let mut values = vec![0.0; world.num_states()];
    let run = value_iteration(world, gamma, tolerance, &mut values)?;
    let optimal = (0..world.num_states())
        .map(|s| greedy_actions(world, gamma, &values, s, TIE))
        .collect::<Result<_, _>>()?;
    Ok(Solution {
        values,
        optimal,
        run,
    })
}

#[derive(Serialize)]
struct Report {
    env: &'static str,
    gamma: f64,
    iterations: u32,
    converged: bool,
    v_start: f64,
    v_random_start: f64,
    values: Vec<Vec<Option<f64>>>,
    policy: Vec<Vec<Option<Vec<&'static str>>>>,
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let GridEnv { id: env, world } = args.env;
    let gamma = args.gamma.unwrap_or(env.default_gamma());
    let tolerance = Tolerance {
        tol: args.tol,
        max_iterations: args.max_iterations,
    };
    let solution = solve(env, gamma, tolerance)?;
    let mut random = vec![0.0; world.num_states()];
    let random_run = evaluate_policy(world, gamma, &UniformPolicy(4), tolerance, &mut random)?;
    let start = world.start_index();
    if args.json {
        let policy = |s: usize| {
            (!world.is_terminal_index(s)).then(|| grid_view::action_names(solution.optimal[s]))
        };
        return output::print_json(
            out,
            &Report {
                env: env.name(),
                gamma,
                iterations: solution.run.iterations,
                converged: solution.run.converged,
                v_start: solution.values[start],
                v_random_start: random[start],
                values: grid_view::json_rows(world, |s| Some(solution.values[s])),
                policy: grid_view::json_rows(world, policy),
            },
        );
    }
    let run = solution.run;
    let status = if run.converged {
        "converged"
    } else {
        "did NOT converge"
    };
    writeln!(
        out,
        "{}: value iteration with γ = {gamma}, tolerance {:e}",
        env, args.tol
    )?;
    writeln!(
        out,
        "{status} after {} sweeps (last change {:.3e})",
        run.iterations, run.residual
    )?;
    if !random_run.converged {
        writeln!(
            out,
            "the random policy's evaluation did NOT converge: its value below is not exact"
        )?;
    }
    writeln!(out)?;
    let values = grid_view::value_table(world, &solution.values, 3);
    let policy = grid_view::arrow_grid(world, |s| solution.optimal[s]);
    writeln!(
        out,
        "{}",
        grid_view::side_by_side(&[("V*", &values), ("optimal policy (ties shown)", &policy)])
    )?;
    writeln!(out)?;
    writeln!(out, "V*(start)                = {}", solution.values[start])?;
    writeln!(out, "V_random(start)          = {}", random[start])?;
    Ok(())
}
