//! Instructions per operation of the core on this board, under `qemu -icount shift=0` (see
//! [`tinyrl_firmware::icount`]): one line `instructions OPERATION N` per operation, N the mean
//! over a fixed, seeded workload, the same on every board.
//!
//! - `grid-step`: one 687-Gridworld step (mean of 1000, a random walk).
//! - `acrobot-step`: one Acrobot step (mean of 200, random torques).
//! - `mcts-iteration-grid-study`: one iteration of the study's 687-Gridworld search (c = 2,
//!   γ = 0.99, depth 200, random rollouts), mean of a 100-iteration search from the start.
//! - `mcts-iteration-acrobot`: one iteration of the study's Acrobot search (c = 2, γ = 1,
//!   depth 100), mean of a 20-iteration search from a seeded start.
//! - `ac-lambda-update`: one [`ActorCriticLambda::update`] with Acrobot's default
//!   hyperparameters and tilings over a 256-entry table (the cost does not depend on the table
//!   size), 32 trace entries, mean of 100 along a random trajectory.
//! - `actor-action-acrobot`: one greedy action of the tile-coded actor (coding the state and
//!   the argmax of the preferences), mean of 100 states of that trajectory.
//!
//! Buffers live on the stack of each measurement in turn, so the micro:bit's 16 KB suffice.
//!
//! It counts on a board only; built for the host it says so and exits with status 2.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    tinyrl_firmware::println!("instructions are counted on a board: run embedded/run.sh");
    tinyrl_firmware::exit(2)
}

#[cfg(target_os = "none")]
mod board {
    use tinyrl::actor_critic::{ActorCriticLambda, ActorCriticLambdaConfig, Ending};
    use tinyrl::env::{Acrobot, AcrobotState, Cell, EnvId, Environment, GRIDWORLD};
    use tinyrl::features::{Features, NARROW_VELOCITY_SPAN, TileCoder, TileShape};
    use tinyrl::mcts::{Mcts, Node, Settings, Tree};
    use tinyrl::rng::{self, Xoshiro256PlusPlus};
    use tinyrl_firmware::icount::Counter;
    use tinyrl_firmware::{Line, exit};

    const SEED: u64 = 13;
    const TABLE: u32 = 256;
    const TRAJECTORY: usize = 100;
    const HANGING: AcrobotState = AcrobotState {
        theta1: 0.0,
        theta2: 0.0,
        omega1: 0.0,
        omega2: 0.0,
    };

    fn report(operation: &str, instructions: u64) {
        Line::new()
            .str("instructions ")
            .str(operation)
            .str(" ")
            .int(instructions as i32)
            .print();
    }

    #[inline(never)]
    fn grid_step(counter: &mut Counter, rng: &mut Xoshiro256PlusPlus) -> u64 {
        let mut cell = GRIDWORLD.start_cell();
        counter.measure(1000, || {
            for i in 0..1000 {
                cell = match GRIDWORLD.step(&cell, i % 4, rng) {
                    Ok(step) if !step.terminated => step.state,
                    _ => GRIDWORLD.start_cell(),
                };
            }
        })
    }

    #[inline(never)]
    fn acrobot_step(counter: &mut Counter, rng: &mut Xoshiro256PlusPlus) -> u64 {
        let env = Acrobot::default();
        let mut state = env.initial_state(rng);
        counter.measure(200, || {
            for i in 0..200 {
                state = match env.step(&state, i % 3, rng) {
                    Ok(step) if !step.terminated => step.state,
                    _ => env.initial_state(rng),
                };
            }
        })
    }

    #[inline(never)]
    fn mcts_grid(counter: &mut Counter, rng: &mut Xoshiro256PlusPlus) -> Option<u64> {
        let settings = Settings {
            budget: 100,
            ..Settings::default()
        };
        let mcts = Mcts::new(&GRIDWORLD, settings).ok()?;
        let mut pool = [Node::zeroed(Cell::new(0, 0)); 128];
        let mut tree = Tree::new(&mut pool, GRIDWORLD.start_cell()).ok()?;
        let mut ok = false;
        let n = counter.measure(100, || ok = mcts.search(&mut tree, rng).is_ok());
        ok.then_some(n)
    }

    #[inline(never)]
    fn mcts_acrobot(counter: &mut Counter, rng: &mut Xoshiro256PlusPlus) -> Option<u64> {
        let env = Acrobot::default();
        let settings = Settings {
            budget: 20,
            depth: 100,
            gamma: 1.0,
            ..Settings::default()
        };
        let mcts = Mcts::new(&env, settings).ok()?;
        let start = env.initial_state(rng);
        let mut pool = [Node::zeroed(HANGING); 32];
        let mut tree = Tree::new(&mut pool, start).ok()?;
        let mut ok = false;
        let n = counter.measure(20, || ok = mcts.search(&mut tree, rng).is_ok());
        ok.then_some(n)
    }

    /// `ac-lambda-update`, then `actor-action-acrobot` on the weights it trained.
    #[inline(never)]
    fn learner(counter: &mut Counter, rng: &mut Xoshiro256PlusPlus) -> Option<(u64, u64)> {
        let env = Acrobot::default();
        let shape = TileShape {
            table_size: TABLE,
            ..TileShape::ACROBOT
        };
        let coder = TileCoder::new(shape)
            .ok()?
            .with_velocity_span(NARROW_VELOCITY_SPAN)
            .ok()?;
        let mut states = [HANGING; TRAJECTORY + 1];
        let mut actions = [0usize; TRAJECTORY];
        states[0] = env.initial_state(rng);
        for i in 0..TRAJECTORY {
            actions[i] = rng::below(rng, 3) as usize;
            states[i + 1] = env.step(&states[i], actions[i], rng).ok()?.state;
        }
        let mut theta = [0.0f32; 3 * TABLE as usize];
        let mut w = [0.0f32; TABLE as usize];
        let config = ActorCriticLambdaConfig::for_env(EnvId::Acrobot);
        let mut learner =
            ActorCriticLambda::<_, 32>::new(config, coder, 3, &mut theta, &mut w).ok()?;
        learner.begin_episode();
        let update = counter.measure(TRAJECTORY as u32, || {
            for i in 0..TRAJECTORY {
                learner.update(
                    &states[i],
                    actions[i],
                    -1.0,
                    &states[i + 1],
                    Ending::Continues,
                );
            }
        });
        let policy = tinyrl::policy::Linear::policy(&learner);
        let mut sum = 0;
        let action = counter.measure(TRAJECTORY as u32, || {
            for state in &states[..TRAJECTORY] {
                sum += policy.greedy(&coder.active(state));
            }
        });
        // Uses the actions, so the measured work cannot be optimised away.
        (sum < 3 * TRAJECTORY).then_some((update, action))
    }

    #[cortex_m_rt::entry]
    fn main() -> ! {
        let Some(peripherals) = cortex_m::Peripherals::take() else {
            exit(1)
        };
        let mut counter = Counter::new(peripherals.SYST);
        Line::new()
            .str("check spin 200000 ")
            .int(counter.check() as i32)
            .print();
        let mut rng = rng::seeded(SEED);
        report("grid-step", grid_step(&mut counter, &mut rng));
        report("acrobot-step", acrobot_step(&mut counter, &mut rng));
        let grid = mcts_grid(&mut counter, &mut rng);
        let acrobot = mcts_acrobot(&mut counter, &mut rng);
        let learned = learner(&mut counter, &mut rng);
        let (Some(grid), Some(acrobot), Some((update, action))) = (grid, acrobot, learned) else {
            Line::new().str("error: an operation failed").print();
            exit(1)
        };
        report("mcts-iteration-grid-study", grid);
        report("mcts-iteration-acrobot", acrobot);
        report("ac-lambda-update", update);
        report("actor-action-acrobot", action);
        exit(0)
    }
}
