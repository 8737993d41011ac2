//! One module per subcommand: a clap `Args` struct and `run(args, out)`.

pub mod envs;
pub mod model;
pub mod rollout;
pub mod selftest;
pub mod solve;
pub mod train;
