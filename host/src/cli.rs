//! The command tree.

use crate::commands;
use clap::{Parser, Subcommand};
use std::io::Write;

/// Reinforcement learning that fits on a microcontroller: environments with exact models,
/// value iteration, MCTS and linear learners, and the experiments of the study they reproduce.
#[derive(Debug, Parser)]
#[command(
    name = "tinyrl",
    version,
    propagate_version = true,
    max_term_width = 100
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// List every environment with its description, default γ and layout.
    Envs(commands::envs::Args),
    /// Solve a grid world exactly by value iteration: V*, the optimal policy, V*(start).
    Solve(commands::solve::Args),
    /// Print a grid world's whole tabular model as JSON, for use in other tools.
    Model(commands::model::Args),
    /// Step an environment through a list of actions and print every transition.
    Rollout(commands::rollout::Args),
    /// Play episodes acting by MCTS at every step: returns and root estimates.
    Mcts(commands::mcts::Args),
    /// The study's Figures 2-9: MCTS over a range of budgets or depths, CSV, JSON and SVG.
    Sweep(commands::sweep::Args),
    /// The study's Algorithm 4: MCTS from every state of a grid world against value iteration.
    Policy(commands::policy::Args),
    /// Train REINFORCE, Actor-Critic or Actor-Critic(λ) over independent runs: learning
    /// curves, and the learned policy against value iteration (grids) or by evaluation
    /// episodes (acrobot).
    // Boxed: its options are far larger than any other command's.
    #[command(after_help = commands::train::defaults_help())]
    Train(Box<commands::train::Args>),
    /// A trained acrobot actor from `tinyrl train --export` acting greedily: each episode's
    /// return, exactly as the acrobot-controller firmware prints it.
    Play(commands::play::Args),
    /// Run the self-test workload and print one digest per part, exactly as the firmware does.
    Selftest(commands::selftest::Args),
    /// Rebuild every figure and table of the study, and more, into an offline HTML report.
    Reproduce(crate::reproduce::Args),
}

impl Command {
    pub(crate) fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        match self {
            Command::Envs(args) => commands::envs::run(args, out),
            Command::Solve(args) => commands::solve::run(args, out),
            Command::Model(args) => commands::model::run(args, out),
            Command::Rollout(args) => commands::rollout::run(args, out),
            Command::Mcts(args) => commands::mcts::run(args, out),
            Command::Sweep(args) => commands::sweep::run(args, out),
            Command::Policy(args) => commands::policy::run(args, out),
            Command::Train(args) => commands::train::run(args, out),
            Command::Play(args) => commands::play::run(args, out),
            Command::Selftest(args) => commands::selftest::run(args, out),
            Command::Reproduce(args) => crate::reproduce::run(args, out),
        }
    }
}
