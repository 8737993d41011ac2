//! A trained Actor-Critic(λ) actor swinging up the simulated Acrobot: the firmware plays
//! greedy episodes and prints each one's return.
//!
//! The actor is `tinyrl train --env acrobot --algo actor-critic-lambda --export FILE`'s file
//! (format: [`tinyrl::weights`]). `build.rs` reads the file named by `TINYRL_WEIGHTS`, checks
//! its header and length with the core's reader, and turns it into the constants of
//! `actor.rs`: θ stays in flash (4 bytes a weight), nothing is copied to RAM. The firmware
//! checks the shape again when it builds the tile coder and the policy. Episode `i` starts from
//! random stream (`SEED`, `i`), exactly as `tinyrl play --weights FILE --seed SEED` plays it,
//! so the host prints the same lines.
#![cfg_attr(target_os = "none", no_std, no_main)]

use tinyrl::env::Acrobot;
use tinyrl::features::{Features, TileCoder};
use tinyrl::policy::{Mode, SoftmaxPolicy, episode_return};
use tinyrl_firmware::{Line, exit};

mod actor {
    include!(concat!(env!("OUT_DIR"), "/actor.rs"));
}

const EPISODES: u32 = 10;
const SEED: u64 = 0;

#[cfg_attr(target_os = "none", cortex_m_rt::entry)]
fn main() -> ! {
    let coder = TileCoder::new(actor::TILE_SHAPE)
        .and_then(|c| c.with_velocity_span(actor::VELOCITY_SPAN))
        .and_then(|c| c.with_velocity_tiles(actor::VELOCITY_TILES));
    let policy = SoftmaxPolicy::new(&actor::THETA[..], actor::ACTIONS);
    let (Ok(coder), Ok(policy)) = (coder, policy) else {
        Line::new()
            .str("error: the weights do not describe an actor")
            .print();
        exit(1)
    };
    if Features::<tinyrl::env::AcrobotState>::num_features(&coder) != policy.num_features() {
        Line::new()
            .str("error: the weights do not fit the tile coding")
            .print();
        exit(1)
    }
    let env = Acrobot::default();
    for i in 0..EPISODES {
        let mut rng = tinyrl::rng::stream(SEED, u64::from(i));
        match episode_return(&env, &coder, &policy, Mode::Greedy, &mut rng) {
            Ok(total) => Line::new().episode(i, total).print(),
            Err(_) => {
                Line::new().str("error: a step was refused").print();
                exit(1)
            }
        }
    }
    exit(0)
}
