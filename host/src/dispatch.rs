//! The one place an [`EnvId`] becomes an environment.
//!
//! Code that treats the grid worlds and Acrobot differently matches on [`AnyEnv`] (or runs
//! generic code on either through [`with_env!`]), never on `id.grid()` with
//! "not a grid" standing for Acrobot: a new environment is then a compile error at every site
//! that must handle it.

use tinyrl::env::{
    Acrobot, CAT_MONSTERS, CAT_MONSTERS_CS687, CLIFF_WALKING, CLIFF_WALKING_TERMINAL, EnvId,
    GRIDWORLD, GridWorld,
};

/// A bundled environment, by kind.
#[derive(Clone, Copy, Debug)]
pub(crate) enum AnyEnv {
    /// A grid world: discrete states and an exact tabular model.
    Grid(&'static GridWorld),
    /// Gymnasium's Acrobot-v1: continuous states, no tabular model.
    Acrobot(Acrobot),
}

impl AnyEnv {
    /// The environment `id` names.
    pub(crate) fn of(id: EnvId) -> Self {
        match id {
            EnvId::Gridworld => Self::Grid(&GRIDWORLD),
            EnvId::CatMonsters => Self::Grid(&CAT_MONSTERS),
            EnvId::CatMonstersCs687 => Self::Grid(&CAT_MONSTERS_CS687),
            EnvId::CliffWalking => Self::Grid(&CLIFF_WALKING),
            EnvId::CliffWalkingTerminal => Self::Grid(&CLIFF_WALKING_TERMINAL),
            EnvId::Acrobot => Self::Acrobot(Acrobot::default()),
        }
    }
}

/// Runs `$body` with `$env` bound to a reference to the environment `$id` names, whatever
/// its type: `with_env!(id, |env| play(env, plan))` for code generic over
/// [`tinyrl::env::Environment`].
macro_rules! with_env {
    ($id:expr, |$env:ident| $body:expr) => {
        match $crate::dispatch::AnyEnv::of($id) {
            $crate::dispatch::AnyEnv::Grid($env) => $body,
            $crate::dispatch::AnyEnv::Acrobot(ref $env) => $body,
        }
    };
}
pub(crate) use with_env;
