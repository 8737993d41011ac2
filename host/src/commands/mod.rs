//! One module per subcommand: a clap `Args` struct and `run(args, out)`.

pub mod envs;
pub mod mcts;
pub mod model;
pub mod play;
pub mod policy;
pub mod rollout;
pub mod selftest;
pub mod solve;
pub mod sweep;
pub mod train;
