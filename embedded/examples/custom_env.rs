//! Start here: your own environment, planned by tinyrl's MCTS, on a microcontroller.
//!
//! A robot on a corridor of five cells must reach the charger at the right end. Each move
//! costs 1; a move succeeds with probability 0.8, otherwise the robot slips and stays; the
//! charger pays 10 and ends the episode. [`Environment`] is all tinyrl needs to know: how many
//! actions there are, where episodes start, which states are terminal, and a `step` that
//! samples the next state with the caller's generator. Then [`Mcts`] plans every move with a
//! pool of nodes that you own (here on the stack; see `grid-agent` for a `static` one).
//!
//! The same file runs on a board (`embedded/run.sh`) and on the host
//! (`cargo run --example custom-env` in `embedded/`); both print the same lines.
#![cfg_attr(target_os = "none", no_std, no_main)]

use tinyrl::env::{Environment, Episode, Step, StepError};
use tinyrl::mcts::{Mcts, MctsError, Node, Settings, Tree};
use tinyrl_firmware::{exit, println};

/// The corridor: the state is the robot's cell, 0 to `CHARGER`.
struct Corridor;

const CHARGER: u8 = 4;
const LEFT: usize = 0;

impl Environment for Corridor {
    type State = u8;

    fn num_actions(&self) -> usize {
        2 // 0 = left, 1 = right
    }

    fn initial_state<R: rand_core::RngCore + ?Sized>(&self, _rng: &mut R) -> u8 {
        0
    }

    fn is_terminal(&self, cell: &u8) -> bool {
        *cell == CHARGER
    }

    fn step<R: rand_core::RngCore + ?Sized>(
        &self,
        &cell: &u8,
        action: usize,
        rng: &mut R,
    ) -> Result<Step<u8>, StepError> {
        // Refuse what the caller got wrong with a typed error, never a panic.
        if action >= 2 {
            return Err(StepError::InvalidAction { action, actions: 2 });
        }
        if cell > CHARGER {
            return Err(StepError::InvalidState);
        }
        if cell == CHARGER {
            return Err(StepError::TerminalState);
        }
        let moved = tinyrl::rng::uniform_f64(rng) < 0.8;
        let next = match (moved, action) {
            (false, _) => cell,
            (true, LEFT) => cell.saturating_sub(1),
            (true, _) => cell + 1,
        };
        let terminated = next == CHARGER;
        let reward = if terminated { 10.0 } else { -1.0 };
        Ok(Step {
            state: next,
            reward,
            terminated,
        })
    }

    fn time_limit(&self) -> u32 {
        50
    }
}

/// Plays one episode, MCTS choosing every move; returns the return and the number of moves.
fn play() -> Result<(f64, u32), MctsError> {
    let settings = Settings {
        budget: 200, // iterations per decision
        depth: 20,   // steps per iteration (tree descent plus random rollout)
        gamma: 0.95,
        normalize: true, // UCT on values rescaled to [0, 1]: `c` fits any reward scale
        ..Settings::default()
    };
    let mcts = Mcts::new(&Corridor, settings)?;
    let mut pool = [Node::zeroed(0u8); 64]; // 76 bytes a node; more nodes never hurt
    let mut rng = tinyrl::rng::seeded(7);
    let mut episode = Episode::start(&Corridor, &mut rng);
    let mut total = 0.0;
    while !episode.is_over() {
        // A fresh tree from where the robot is, in the same pool.
        let mut tree = Tree::new(&mut pool, episode.state())?;
        let action = mcts.search(&mut tree, &mut rng)?.action;
        let from = episode.state();
        let step = episode.step(action, &mut rng)?;
        let (to, reward) = (step.state, step.reward as i32);
        println!("cell {from} action {action} -> cell {to} reward {reward}");
        total += step.reward;
    }
    Ok((total, episode.steps()))
}

#[cfg_attr(target_os = "none", cortex_m_rt::entry)]
fn main() -> ! {
    match play() {
        Ok((total, moves)) => {
            println!("return {} moves {moves}", total as i32);
            exit(0)
        }
        Err(_) => {
            // Printing the error's `Display` would link float formatting (about 20 KB).
            println!("error: the search failed");
            exit(1)
        }
    }
}
