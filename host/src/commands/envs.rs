//! `tinyrl envs`: the environments, their default γ and layouts.

use crate::dispatch::with_env;
use crate::{grid_view, output};
use serde::Serialize;
use std::io::Write;
use tinyrl::env::{EnvId, Environment};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Print JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Serialize)]
struct EnvInfo {
    id: &'static str,
    description: &'static str,
    gamma: f64,
    actions: usize,
    time_limit: u32,
    /// The map, one string per row (grids only).
    layout: Option<Vec<String>>,
}

fn info(id: EnvId) -> EnvInfo {
    let (actions, time_limit) = with_env!(id, |env| (env.num_actions(), env.time_limit()));
    EnvInfo {
        id: id.name(),
        description: id.description(),
        gamma: id.default_gamma(),
        actions,
        time_limit,
        layout: id
            .grid()
            .map(|w| grid_view::layout(w).lines().map(String::from).collect()),
    }
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let envs: Vec<EnvInfo> = EnvId::ALL.into_iter().map(info).collect();
    if args.json {
        return output::print_json(out, &envs);
    }
    for env in &envs {
        writeln!(
            out,
            "{}  (γ = {}, {} actions, truncated at {} steps)",
            env.id, env.gamma, env.actions, env.time_limit
        )?;
        writeln!(out, "    {}", env.description)?;
        for row in env.layout.iter().flatten() {
            writeln!(out, "      {row}")?;
        }
        writeln!(out)?;
    }
    writeln!(
        out,
        "Map: S start, . open, # wall, G goal, W water, M monster, C cliff."
    )?;
    Ok(())
}
