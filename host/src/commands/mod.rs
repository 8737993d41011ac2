//! One module per subcommand: a clap `Args` struct and `run(args, out)`.

pub(crate) mod envs;
pub(crate) mod mcts;
pub(crate) mod model;
pub(crate) mod play;
pub(crate) mod policy;
pub(crate) mod rollout;
pub(crate) mod selftest;
pub(crate) mod solve;
pub(crate) mod sweep;
pub(crate) mod train;
