//! The 687-Gridworld played for whole episodes: MCTS chooses every action from a node pool in
//! a `static`, and the firmware prints each episode's return and number of decisions.
//!
//! It prints with [`Line`], not `println!`: `core::fmt` would cost 1.5 KB of its 13 KB of flash.
//! The pool is the firmware's only large buffer (`NODES` × 80 bytes in `.bss`, no flash). A
//! full pool is not an error: the search goes on with the tree it has. Episode `i` draws from
//! random stream (`SEED`, `i`), so the host (`cargo run --example grid-agent` in `embedded/`)
//! prints the same lines.
#![cfg_attr(target_os = "none", no_std, no_main)]

use core::cell::RefCell;
use critical_section::Mutex;
use tinyrl::env::{Cell, Episode, GRIDWORLD};
use tinyrl::mcts::{Mcts, MctsError, Node, Settings, Tree};
use tinyrl_firmware::{Line, exit};

const EPISODES: u32 = 5;
const SEED: u64 = 687;
/// 5 KB of RAM (80 bytes a node). A search of `BUDGET` iterations would add a node each; once
/// the pool is full the tree stops growing and its frontier keeps counting.
const NODES: usize = 64;
const BUDGET: u32 = 200;

static POOL: Mutex<RefCell<[Node<Cell>; NODES]>> =
    Mutex::new(RefCell::new([Node::zeroed(Cell::new(0, 0)); NODES]));

/// Plays episode `index`: returns its return and the number of decisions.
fn play(pool: &mut [Node<Cell>], index: u32) -> Result<(f64, u32), MctsError> {
    // The study's settings (c = 2, γ = 0.99) with a smaller budget and depth.
    let settings = Settings {
        budget: BUDGET,
        depth: 50,
        ..Settings::default()
    };
    let mcts = Mcts::new(&GRIDWORLD, settings)?;
    let mut rng = tinyrl::rng::stream(SEED, u64::from(index));
    let mut episode = Episode::start(&GRIDWORLD, &mut rng);
    let mut total = 0.0;
    while !episode.is_over() {
        let mut tree = Tree::new(&mut *pool, episode.state())?;
        let action = mcts.search(&mut tree, &mut rng)?.action;
        total += episode.step(action, &mut rng)?.reward;
    }
    Ok((total, episode.steps()))
}

#[cfg_attr(target_os = "none", cortex_m_rt::entry)]
fn main() -> ! {
    let code = critical_section::with(|cs| {
        // `try_`: no panic path (and its formatting code) for a borrow that cannot fail.
        let Ok(mut pool) = POOL.borrow(cs).try_borrow_mut() else {
            return 1;
        };
        for i in 0..EPISODES {
            match play(&mut *pool, i) {
                Ok((total, decisions)) => Line::new()
                    .episode(i, total)
                    .str(" decisions ")
                    .int(decisions as i32)
                    .print(),
                Err(_) => {
                    Line::new().str("error: the search failed").print();
                    return 1;
                }
            }
        }
        0
    });
    exit(code)
}
