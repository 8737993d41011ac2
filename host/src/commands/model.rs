//! `tinyrl model`: a grid world's whole tabular model as JSON.

use crate::args::{self, GridEnv};
use crate::output;
use serde::Serialize;
use std::io::Write;
use tinyrl::env::Action;
use tinyrl::model::TabularModel;

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Grid world to export (see `tinyrl envs`).
    #[arg(long, value_name = "ID", value_parser = args::grid_env)]
    pub(crate) env: GridEnv,
    /// Print JSON (the only format; accepted for symmetry with the other commands).
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Serialize)]
struct State {
    index: usize,
    row: u8,
    col: u8,
    terminal: bool,
}

#[derive(Serialize)]
struct Outcome {
    p: f64,
    next: usize,
    reward: f64,
    terminal: bool,
}

#[derive(Serialize)]
struct Model {
    env: &'static str,
    rows: u8,
    cols: u8,
    actions: Vec<&'static str>,
    states: Vec<State>,
    /// `transitions[state][action]`: every outcome; empty for terminal states.
    transitions: Vec<Vec<Vec<Outcome>>>,
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let GridEnv { id: env, world } = args.env;
    let states = (0..world.num_states())
        .filter_map(|index| {
            let cell = world.cell_of(index)?;
            Some(State {
                index,
                row: cell.row,
                col: cell.col,
                terminal: world.is_terminal_index(index),
            })
        })
        .collect();
    let mut transitions = Vec::new();
    for s in 0..world.num_states() {
        let mut by_action = Vec::new();
        for a in 0..world.num_actions() {
            let outcomes = world.transitions(s, a)?;
            by_action.push(
                outcomes
                    .iter()
                    .map(|t| Outcome {
                        p: t.probability,
                        next: t.next,
                        reward: t.reward,
                        terminal: t.terminal,
                    })
                    .collect(),
            );
        }
        transitions.push(by_action);
    }
    let model = Model {
        env: env.name(),
        rows: world.rows(),
        cols: world.cols(),
        actions: Action::ALL.iter().map(|a| a.name()).collect(),
        states,
        transitions,
    };
    output::print_json(out, &model)
}
