//! MCTS in the host: the search options every MCTS command shares, the `study` and `best`
//! presets, and the three things the commands do with a search — decide once, play an
//! episode, find a policy for every state of a grid world.

mod search;

pub(crate) use search::{
    EpisodeOutcome, LeafData, PUMP_STEPS, PlanEnv, PoolUse, Workspace, episode, play_episode,
    search_once,
};
pub use search::{PolicyFinding, find_policy};

use crate::args;
use crate::dispatch::AnyEnv;
use serde::Serialize;
use tinyrl::env::EnvId;
use tinyrl::mcts::{Backup, Settings, WhenFull};
use tinyrl::model::{TabularModel, Tolerance};

/// Which settings the options start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum Preset {
    /// The study's parameters, from its figure captions.
    Study,
    /// The best settings found here (see the README's table).
    Best,
}

impl Preset {
    /// The preset's name on the command line.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Preset::Study => "study",
            Preset::Best => "best",
        }
    }

    /// The preset named `name`.
    ///
    /// # Errors
    ///
    /// An unknown name, named with the names allowed.
    pub(crate) fn from_name(name: &str) -> anyhow::Result<Preset> {
        [Preset::Study, Preset::Best]
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| anyhow::anyhow!("unknown preset '{name}': allowed are study, best"))
    }
}

/// The leaf value of a newly added state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum Leaf {
    /// A uniformly random rollout to the depth limit (the study).
    Rollout,
    /// Acrobot only: the pendulum's mechanical energy, scaled to steps of return.
    Energy,
    /// Acrobot only: 12 steps of the bang-bang energy pump (full torque in the direction the
    /// joint turns), then the energy leaf.
    Pump,
    /// An upper bound on the return (optimism drives the search to unexplored states).
    Optimistic,
    /// Grids only: an upper bound on the return that is higher the fewer steps a terminal
    /// state is away (tinyrl::model::goal_distance_bounds).
    Bound,
    /// Zero.
    Zero,
}

/// How values are backed up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum BackupArg {
    /// Mean of Monte Carlo returns (the study).
    MonteCarlo,
    /// MaxUCT / DP-UCT Bellman backups.
    Bellman,
}

/// What a full node pool does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum WhenFullArg {
    /// The tree stops growing; its frontier keeps counting.
    Keep,
    /// The least recently visited leaf gives its slot to the new node.
    Recycle,
}

/// The default pool never holds more nodes than this (80 bytes each for a grid, 112 for
/// Acrobot: at most 117 MB), so a huge `--budget` runs with a bounded pool instead of asking
/// for memory the machine does not have; `--pool` sets any size explicitly.
pub(crate) const DEFAULT_POOL_CAP: u32 = 1 << 20;

/// The best preset's pool on Acrobot (57 KB). A larger pool decides no better: with the pump
/// leaf, budget 200 and c 5, 100 episodes on each of seeds 100–103 and 200–203 gave −63.6
/// [−63.8, −63.3] (95 %) with 512 nodes and −65.0 [−65.2, −64.7] with 4096 and 262 144 (the
/// reused tree never passes about 1600 nodes, so the two play the same), no episode below
/// −150, so the preset keeps the pool that needs an eighth of the memory.
pub(crate) const ACROBOT_BEST_POOL: u32 = 512;

/// The best preset's iterations per decision on Acrobot. The pump leaf's 12 steps make an
/// iteration dearer, and 200 iterations (c 5) cost about what 500 did with the energy leaf
/// alone (c 10) while deciding better: 100 episodes on each of seeds 100–101 gave mean
/// returns of −63.4 at budget 200, −63.4 at 250 and −63.6 at 300 (c 5, 512 nodes).
pub(crate) const ACROBOT_BEST_BUDGET: u32 = 200;

/// The search options shared by `tinyrl mcts`, `sweep` and `policy`. Every option left out
/// comes from the preset.
#[derive(Debug, Clone, clap::Args)]
pub struct SearchArgs {
    /// Start from the study's settings or from the best ones found here.
    #[arg(long, value_enum, default_value = "study")]
    pub(crate) preset: Preset,
    /// Iterations per decision (≥ 1).
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub(crate) budget: Option<u32>,
    /// Depth limit from the root, tree plus rollout (≥ 1).
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub(crate) depth: Option<u32>,
    /// UCT exploration constant c (finite, ≥ 0).
    #[arg(long, value_name = "C", value_parser = args::non_negative)]
    pub(crate) c: Option<f64>,
    /// Discount factor in (0, 1].
    #[arg(long, value_name = "G", value_parser = args::gamma)]
    pub(crate) gamma: Option<f64>,
    /// Node pool capacity (≥ 1); default: enough never to fill (budget + 1 nodes, twice the
    /// budget with tree reuse, or one per state with transpositions), at most 1048576; 512 for
    /// Acrobot's best preset.
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub(crate) pool: Option<u32>,
    /// What a full pool does: keep the tree as it is, or recycle its least recently visited
    /// leaves.
    #[arg(long, value_enum, value_name = "POLICY")]
    pub(crate) when_full: Option<WhenFullArg>,
    /// Leaf value of new states.
    #[arg(long, value_enum)]
    pub(crate) leaf: Option<Leaf>,
    /// Value backups.
    #[arg(long, value_enum)]
    pub(crate) backup: Option<BackupArg>,
    /// Normalise action values to [0, 1] before adding the exploration term.
    #[arg(
        long,
        alias = "normalise",
        value_name = "BOOL",
        num_args = 0..=1,
        default_missing_value = "true"
    )]
    pub(crate) normalize: Option<bool>,
    /// Keep the subtree of the taken action for the next decision.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub(crate) reuse: Option<bool>,
    /// Grids only: share statistics between nodes of the same state.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub(crate) transpositions: Option<bool>,
    /// Grids only: weight outcomes by the model's probabilities in Bellman backups.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub(crate) model: Option<bool>,
    /// Base seed; unit of work i (episode, run, state) uses stream (seed, i).
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = crate::args::seed)]
    pub(crate) seed: u64,
}

/// Fully resolved search settings, as printed in JSON.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Plan {
    pub(crate) preset: Preset,
    /// MCTS iterations per decision.
    pub budget: u32,
    pub(crate) depth: u32,
    pub(crate) c: f64,
    /// The search's discount γ.
    pub gamma: f64,
    pub(crate) pool: u32,
    pub(crate) when_full: WhenFullArg,
    pub(crate) leaf: Leaf,
    pub(crate) backup: BackupArg,
    pub(crate) normalize: bool,
    pub(crate) reuse: bool,
    pub(crate) transpositions: bool,
    pub(crate) model: bool,
    pub(crate) seed: u64,
}

/// How closely a searched policy is evaluated: MCTS policies can be slow to converge at
/// γ = 0.99, so more iterations than [`Tolerance::default`] allows.
pub(crate) const POLICY_TOLERANCE: Tolerance = Tolerance {
    tol: 1e-10,
    max_iterations: 1_000_000,
};

/// The study's (c, γ, depth, budget) for each environment, from its figure captions.
fn study(env: EnvId) -> (f64, f64, u32, u32) {
    match env {
        EnvId::Gridworld => (2.0, 0.99, 200, 10_000),
        EnvId::CliffWalking | EnvId::CliffWalkingTerminal => (5.0, 0.9, 50, 10_000),
        EnvId::CatMonsters | EnvId::CatMonstersCs687 => (4.0, 0.925, 200, 10_000),
        EnvId::Acrobot => (2.0, 1.0, 100, 500),
    }
}

impl SearchArgs {
    /// Options that leave everything to `preset`, with base seed `seed`.
    pub(crate) fn preset(preset: Preset, seed: u64) -> SearchArgs {
        SearchArgs {
            preset,
            budget: None,
            depth: None,
            c: None,
            gamma: None,
            pool: None,
            when_full: None,
            leaf: None,
            backup: None,
            normalize: None,
            reuse: None,
            transpositions: None,
            model: None,
            seed,
        }
    }

    /// The preset for `env` with every given option applied.
    ///
    /// # Errors
    ///
    /// A usage error for an option the environment cannot take.
    pub fn resolve(&self, env: EnvId) -> anyhow::Result<Plan> {
        let (c, gamma, depth, budget) = study(env);
        let world = match AnyEnv::of(env) {
            AnyEnv::Grid(world) => Some(world),
            AnyEnv::Acrobot(_) => None,
        };
        let grid = world.is_some();
        let mut plan = Plan {
            preset: self.preset,
            budget,
            depth,
            c,
            gamma,
            pool: 0,
            when_full: WhenFullArg::Keep,
            leaf: Leaf::Rollout,
            backup: BackupArg::MonteCarlo,
            normalize: false,
            reuse: false,
            transpositions: false,
            model: false,
            seed: self.seed,
        };
        if self.preset == Preset::Best {
            if grid {
                plan.backup = BackupArg::Bellman;
                plan.leaf = Leaf::Optimistic;
                plan.transpositions = true;
                plan.model = true;
                plan.c = 1.0;
            } else {
                plan.leaf = Leaf::Pump;
                plan.reuse = true;
                plan.c = 5.0;
                plan.budget = ACROBOT_BEST_BUDGET;
            }
        }
        plan.budget = self.budget.unwrap_or(plan.budget);
        plan.depth = self.depth.unwrap_or(plan.depth);
        plan.c = self.c.unwrap_or(plan.c);
        plan.gamma = self.gamma.unwrap_or(plan.gamma);
        plan.when_full = self.when_full.unwrap_or(plan.when_full);
        plan.leaf = self.leaf.unwrap_or(plan.leaf);
        plan.backup = self.backup.unwrap_or(plan.backup);
        plan.normalize = self.normalize.unwrap_or(plan.normalize);
        plan.reuse = self.reuse.unwrap_or(plan.reuse);
        plan.transpositions = self.transpositions.unwrap_or(plan.transpositions);
        plan.model = self.model.unwrap_or(plan.model);
        if matches!(plan.leaf, Leaf::Energy | Leaf::Pump) && grid {
            crate::args::usage!(
                "--leaf energy and pump are for acrobot only: use rollout, optimistic, bound or zero"
            )
        }
        if plan.leaf == Leaf::Bound && !grid {
            crate::args::usage!("--leaf bound is for the grid worlds only")
        }
        if !grid && plan.transpositions {
            crate::args::usage!("--transpositions is for the grid worlds only")
        }
        if !grid && plan.model {
            crate::args::usage!("--model is for the grid worlds only: acrobot has no tabular model")
        }
        plan.pool = match self.pool {
            Some(p) => p,
            // One node per iteration, and room for the kept subtree under reuse; with
            // transpositions one node per state is enough.
            None if self.preset == Preset::Best && !grid => ACROBOT_BEST_POOL,
            None => {
                let per_iteration = plan
                    .budget
                    .saturating_mul(if plan.reuse { 2 } else { 1 })
                    .saturating_add(1);
                let per_state = match world {
                    Some(world) if plan.transpositions => world.num_states() as u32,
                    _ => u32::MAX,
                };
                per_iteration.min(per_state).min(DEFAULT_POOL_CAP)
            }
        };
        plan.settings()
            .validate()
            .map_err(|e| args::UsageError(e.to_string()))?;
        Ok(plan)
    }
}

impl Plan {
    /// The core's settings.
    pub(crate) fn settings(&self) -> Settings {
        Settings {
            budget: self.budget,
            depth: self.depth,
            c: self.c,
            gamma: self.gamma,
            normalize: self.normalize,
            backup: match self.backup {
                BackupArg::MonteCarlo => Backup::MonteCarlo,
                BackupArg::Bellman => Backup::Bellman,
            },
            when_full: match self.when_full {
                WhenFullArg::Keep => WhenFull::Keep,
                WhenFullArg::Recycle => WhenFull::Recycle,
            },
        }
    }

    /// One line describing the settings, for text output; choices are spelt as their options
    /// take them (`monte-carlo`, not `MonteCarlo`).
    pub(crate) fn describe(&self) -> String {
        fn option(choice: impl clap::ValueEnum) -> String {
            choice
                .to_possible_value()
                .map_or_else(String::new, |v| v.get_name().to_string())
        }
        format!(
            "preset {}: budget {}, depth {}, c {}, γ {}, leaf {}, {} backups{}{}{}{}, pool {} ({} when full)",
            option(self.preset),
            self.budget,
            self.depth,
            self.c,
            self.gamma,
            option(self.leaf),
            option(self.backup),
            if self.normalize { ", normalised" } else { "" },
            if self.reuse { ", tree reuse" } else { "" },
            if self.transpositions {
                ", transpositions"
            } else {
                ""
            },
            if self.model { ", model weights" } else { "" },
            self.pool,
            option(self.when_full)
        )
    }
}
