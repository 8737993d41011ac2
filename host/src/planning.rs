//! MCTS in the host: the search options every MCTS command shares, the `study` and `best`
//! presets, and the three things the commands do with a search — decide once, play an
//! episode, find a policy for every state of a grid world.

use crate::args;
use anyhow::Context;
use serde::Serialize;
use tinyrl::env::{Acrobot, AcrobotState, Cell, EnvId, Environment, Episode, GridWorld};
use tinyrl::mcts::{
    Backup, Entry, Evaluator, Mcts, Node, OutcomeFn, OutcomeModel, RandomRollout, SearchResult,
    Settings, Transpositions, Tree, WhenFull,
};
use tinyrl::model::{DeterministicPolicy, TabularModel, Tolerance, evaluate_policy};
use tinyrl::rng::Xoshiro256PlusPlus;

/// Which settings the options start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The study's parameters, from its figure captions.
    Study,
    /// The best settings found here (see the README's table).
    Best,
}

impl Preset {
    /// The preset's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Study => "study",
            Preset::Best => "best",
        }
    }

    /// The preset named `name` (anything but "best" is the study's).
    pub fn from_name(name: &str) -> Preset {
        if name == "best" {
            Preset::Best
        } else {
            Preset::Study
        }
    }
}

/// The leaf value of a newly added state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Leaf {
    /// A uniformly random rollout to the depth limit (the study).
    Rollout,
    /// Acrobot only: the pendulum's mechanical energy, scaled to steps of return.
    Energy,
    /// An upper bound on the return (optimism drives the search to unexplored states).
    Optimistic,
    /// Zero.
    Zero,
}

/// How values are backed up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackupArg {
    /// Mean of Monte Carlo returns (the study).
    MonteCarlo,
    /// MaxUCT / DP-UCT Bellman backups.
    Bellman,
}

/// What a full node pool does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WhenFullArg {
    /// The tree stops growing; its frontier keeps counting.
    Keep,
    /// The least recently visited leaf gives its slot to the new node.
    Recycle,
}

/// The default pool never holds more nodes than this (80 bytes each for a grid, 112 for
/// Acrobot: at most 117 MB), so a huge `--budget` runs with a bounded pool instead of asking
/// for memory the machine does not have; `--pool` sets any size explicitly.
pub const DEFAULT_POOL_CAP: u32 = 1 << 20;

/// The best preset's pool on Acrobot. With tree reuse a larger pool keeps more of the old
/// tree, and the search decides worse: at budget 500, 100 episodes each on seeds 100 and 101,
/// 512 nodes gave a mean return of −76.1 ± 1.7 (95 %), 4096 and 262 144 nodes (never full)
/// −84.4 ± 4.2 with 5 % of episodes below −150; on seeds 0 and 1 (not tuned on) 512 nodes
/// gave −74.4 ± 1.5 against −79.0 ± 3.7 for the pool of 1001 nodes this replaced.
pub const ACROBOT_BEST_POOL: u32 = 512;

/// The search options shared by `tinyrl mcts`, `sweep` and `policy`. Every option left out
/// comes from the preset.
#[derive(Debug, Clone, clap::Args)]
pub struct SearchArgs {
    /// Start from the study's settings or from the best ones found here.
    #[arg(long, value_enum, default_value = "study")]
    pub preset: Preset,
    /// Iterations per decision (≥ 1).
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub budget: Option<u32>,
    /// Depth limit from the root, tree plus rollout (≥ 1).
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub depth: Option<u32>,
    /// UCT exploration constant c (finite, ≥ 0).
    #[arg(long, value_name = "C", value_parser = args::non_negative)]
    pub c: Option<f64>,
    /// Discount factor in (0, 1].
    #[arg(long, value_name = "G", value_parser = args::gamma)]
    pub gamma: Option<f64>,
    /// Node pool capacity (≥ 1); default: enough never to fill (one node per iteration, or
    /// per state with transpositions), at most 1048576; 512 for Acrobot's best preset.
    #[arg(long, value_name = "N", value_parser = args::count)]
    pub pool: Option<u32>,
    /// What a full pool does: keep the tree as it is, or recycle its least recently visited
    /// leaves.
    #[arg(long, value_enum, value_name = "POLICY")]
    pub when_full: Option<WhenFullArg>,
    /// Leaf value of new states.
    #[arg(long, value_enum)]
    pub leaf: Option<Leaf>,
    /// Value backups.
    #[arg(long, value_enum)]
    pub backup: Option<BackupArg>,
    /// Normalise action values to [0, 1] before adding the exploration term.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub normalize: Option<bool>,
    /// Keep the subtree of the taken action for the next decision.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub reuse: Option<bool>,
    /// Grids only: share statistics between nodes of the same state.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub transpositions: Option<bool>,
    /// Grids only: weight outcomes by the model's probabilities in Bellman backups.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub model: Option<bool>,
    /// Base seed; unit of work i (episode, run, state) uses stream (seed, i).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
}

/// Fully resolved search settings, as printed in JSON.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Plan {
    pub preset: Preset,
    pub budget: u32,
    pub depth: u32,
    pub c: f64,
    pub gamma: f64,
    pub pool: u32,
    pub when_full: WhenFullArg,
    pub leaf: Leaf,
    pub backup: BackupArg,
    pub normalize: bool,
    pub reuse: bool,
    pub transpositions: bool,
    pub model: bool,
    pub seed: u64,
}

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
    pub fn preset(preset: Preset, seed: u64) -> SearchArgs {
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
        let grid = env.grid().is_some();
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
                plan.leaf = Leaf::Energy;
                plan.reuse = true;
                plan.c = 10.0;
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
        if plan.leaf == Leaf::Energy && grid {
            crate::usage!("--leaf energy is for acrobot only: use rollout, optimistic or zero")
        }
        if !grid && plan.transpositions {
            crate::usage!("--transpositions is for the grid worlds only")
        }
        if !grid && plan.model {
            crate::usage!("--model is for the grid worlds only: acrobot has no tabular model")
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
                let per_state = match env.grid() {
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
    pub fn settings(&self) -> Settings {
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

    /// One line describing the settings, for text output.
    pub fn describe(&self) -> String {
        format!(
            "preset {:?}: budget {}, depth {}, c {}, γ {}, leaf {:?}, {:?} backups{}{}{}{}, pool {} ({:?} when full)",
            self.preset,
            self.budget,
            self.depth,
            self.c,
            self.gamma,
            self.leaf,
            self.backup,
            if self.normalize { ", normalised" } else { "" },
            if self.reuse { ", tree reuse" } else { "" },
            if self.transpositions { ", transpositions" } else { "" },
            if self.model { ", model weights" } else { "" },
            self.pool,
            self.when_full
        )
        .to_lowercase()
    }
}

/// What the host needs from an environment beyond [`Environment`].
pub trait PlanEnv: Environment + Sync {
    /// The state's slot in a transposition table, if states are shared.
    fn key(&self, state: &Self::State) -> Option<usize>;
    /// Slots a transposition table needs.
    fn keys(&self) -> usize;
    /// The leaf value for a non-rollout leaf.
    fn leaf_value(&self, leaf: Leaf, state: &Self::State, gamma: f64) -> f64;
    /// P(next | state, action) from an exact model, if there is one.
    fn probability(&self, state: &Self::State, action: usize, next: &Self::State) -> Option<f64>;
    /// Lists the outcomes of `action` in `state` from an exact model (see
    /// [`OutcomeModel::outcomes`]).
    fn outcomes(
        &self,
        state: &Self::State,
        action: usize,
        each: &mut OutcomeFn<'_, Self::State>,
    ) -> bool;
}

impl PlanEnv for GridWorld {
    fn key(&self, state: &Cell) -> Option<usize> {
        self.index_of(*state)
    }
    fn keys(&self) -> usize {
        self.num_states()
    }
    fn leaf_value(&self, leaf: Leaf, _state: &Cell, gamma: f64) -> f64 {
        match leaf {
            // No return exceeds the goal once plus the best non-goal reward forever.
            Leaf::Optimistic => {
                let r = self.layout().rewards;
                let best = r.step.max(r.hazard).max(r.cliff).max(0.0);
                r.goal.max(0.0)
                    + if gamma < 1.0 {
                        best / (1.0 - gamma)
                    } else {
                        best * 1e3
                    }
            }
            _ => 0.0,
        }
    }
    fn probability(&self, state: &Cell, action: usize, next: &Cell) -> Option<f64> {
        OutcomeModel::probability(self, state, action, next)
    }
    fn outcomes(&self, state: &Cell, action: usize, each: &mut OutcomeFn<'_, Cell>) -> bool {
        OutcomeModel::outcomes(self, state, action, each)
    }
}

/// Acrobot's energy leaf: −(steps still needed), estimated as the energy still missing to
/// [`GOAL_ENERGY`] (the pendulum rests at −19.6 J and stands upright at +19.6 J) divided by
/// the energy pumping gains per step.
pub const ENERGY_PER_STEP: f64 = 0.5;

/// The energy at which the swing can reach the goal height (tip one link above the pivot).
pub const GOAL_ENERGY: f64 = 9.8;

/// Steps of return per unit of tip height still missing to the goal line, charged only once
/// the energy has reached [`GOAL_ENERGY`]. Past that point the energy term is flat, so without
/// this tie-breaker the search has no reason to lift the tip and can swing with enough energy
/// for hundreds of steps without crossing the line (an occasional episode truncated at −500).
/// Kept small so that it only orders states the energy term cannot tell apart: 0.25 had no
/// truncated episode in 180 (seeds 0–5 × 30 at budget 500) and a mean of −73.6 against −78.6
/// (two truncated) without it; weights 1 and 2 gave means of −75.2 and −83.5.
pub const HEIGHT_STEPS: f64 = 0.25;

impl PlanEnv for Acrobot {
    fn key(&self, _state: &AcrobotState) -> Option<usize> {
        None
    }
    fn keys(&self) -> usize {
        0
    }
    fn leaf_value(&self, leaf: Leaf, state: &AcrobotState, _gamma: f64) -> f64 {
        match leaf {
            Leaf::Energy => {
                let missing = GOAL_ENERGY - state.energy();
                if missing > 0.0 {
                    -missing / ENERGY_PER_STEP
                } else {
                    -HEIGHT_STEPS * (1.0 - state.tip_height()).max(0.0)
                }
            }
            _ => 0.0,
        }
    }
    fn probability(&self, _: &AcrobotState, _: usize, _: &AcrobotState) -> Option<f64> {
        None
    }
    fn outcomes(&self, _: &AcrobotState, _: usize, _: &mut OutcomeFn<'_, AcrobotState>) -> bool {
        false
    }
}

/// The plan's leaf evaluator over a [`PlanEnv`].
struct HostLeaf(Leaf);

impl<E: PlanEnv> Evaluator<E> for HostLeaf {
    fn evaluate<R: rand_core::RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, tinyrl::env::StepError> {
        match self.0 {
            Leaf::Rollout => RandomRollout.evaluate(env, state, remaining, gamma, rng),
            leaf => Ok(env.leaf_value(leaf, state, f64::from(gamma)) as f32),
        }
    }
}

/// The plan's outcome weights: the model's probabilities with `--model`, else frequencies.
struct HostModel<'a, E: PlanEnv> {
    env: &'a E,
    on: bool,
}

impl<E: PlanEnv> OutcomeModel<E::State> for HostModel<'_, E> {
    fn probability(&self, state: &E::State, action: usize, next: &E::State) -> Option<f64> {
        if self.on {
            self.env.probability(state, action, next)
        } else {
            None
        }
    }
    fn outcomes(
        &self,
        state: &E::State,
        action: usize,
        each: &mut OutcomeFn<'_, E::State>,
    ) -> bool {
        self.on && self.env.outcomes(state, action, each)
    }
}

/// Storage for one search: the node pool and the transposition table.
pub struct Workspace<S> {
    pool: Vec<Node<S>>,
    table: Vec<Entry>,
}

impl<S: Copy + PartialEq> Workspace<S> {
    /// A pool of `plan.pool` nodes and the table its transpositions need.
    ///
    /// # Errors
    ///
    /// A usage error naming `--pool` when the machine cannot give the pool's memory.
    pub fn new<E: PlanEnv<State = S>>(
        env: &E,
        plan: &Plan,
        placeholder: S,
    ) -> anyhow::Result<Self> {
        let nodes = plan.pool as usize;
        let mut pool = Vec::new();
        if pool.try_reserve_exact(nodes).is_err() {
            let bytes = nodes as u128 * std::mem::size_of::<Node<S>>() as u128;
            crate::usage!(
                "--pool {nodes} is not allowed: its {bytes} bytes cannot be allocated; use a smaller pool"
            )
        }
        pool.resize(nodes, Node::vacant(placeholder));
        Ok(Self {
            pool,
            table: vec![Entry::VACANT; if plan.transpositions { env.keys() } else { 0 }],
        })
    }
}

/// Runs `f` with a fresh tree rooted at `root` and a `decide` function that searches it.
fn with_tree<E: PlanEnv, T>(
    env: &E,
    plan: &Plan,
    work: &mut Workspace<E::State>,
    root: E::State,
    f: impl FnOnce(
        &mut Tree<'_, E::State>,
        &dyn Fn(&mut Tree<'_, E::State>, &mut Xoshiro256PlusPlus) -> anyhow::Result<SearchResult>,
    ) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let mcts = Mcts::new(env, plan.settings())?
        .with_evaluator(HostLeaf(plan.leaf))
        .with_model(HostModel {
            env,
            on: plan.model,
        });
    let decide =
        |tree: &mut Tree<'_, E::State>, rng: &mut Xoshiro256PlusPlus| Ok(mcts.search(tree, rng)?);
    let key = |s: &E::State| env.key(s);
    let mut tree = if plan.transpositions {
        let shared = Transpositions {
            table: &mut work.table,
            key: &key,
        };
        Tree::with_transpositions(&mut work.pool, shared, root)?
    } else {
        Tree::new(&mut work.pool, root)?
    };
    f(&mut tree, &decide)
}

/// One search from `state`.
pub fn search_once<E: PlanEnv>(
    env: &E,
    plan: &Plan,
    work: &mut Workspace<E::State>,
    state: E::State,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<SearchResult> {
    with_tree(env, plan, work, state, |tree, decide| decide(tree, rng))
}

/// How searches used their pools: whether any was full when it wanted a node, the most
/// nodes any held, and how many nodes were recycled in all.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct PoolUse {
    pub pool_limited: bool,
    pub nodes_used: usize,
    pub recycled: u64,
}

impl PoolUse {
    /// The use of one search.
    pub fn of(result: &SearchResult) -> Self {
        Self {
            pool_limited: result.pool_limited,
            nodes_used: result.nodes_used,
            recycled: u64::from(result.recycled),
        }
    }

    /// The use of both `self` and `other`.
    #[must_use]
    pub fn and(self, other: Self) -> Self {
        Self {
            pool_limited: self.pool_limited || other.pool_limited,
            nodes_used: self.nodes_used.max(other.nodes_used),
            recycled: self.recycled + other.recycled,
        }
    }

    /// One line for text output, e.g. "pool: 64 nodes used at most, limited, 12 recycled".
    pub fn describe(&self) -> String {
        format!(
            "pool: {} nodes used at most, {}, {} recycled",
            self.nodes_used,
            if self.pool_limited {
                "limited (it was full)"
            } else {
                "never full"
            },
            self.recycled
        )
    }
}

/// An episode played by MCTS.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeOutcome {
    /// Undiscounted sum of rewards.
    #[serde(rename = "return")]
    pub total: f64,
    /// Discounted by the plan's γ.
    pub discounted_return: f64,
    pub steps: u32,
    /// The root estimate ("estimated V(S0)") of the first decision.
    pub v_root_first: f64,
    /// Whether the episode ended in a terminal state (not truncated).
    pub terminated: bool,
    /// How the episode's searches used the pool.
    #[serde(flatten)]
    pub pool: PoolUse,
}

/// Plays one episode from a start drawn with `rng`, acting by MCTS at every step.
pub fn play_episode<E: PlanEnv>(
    env: &E,
    plan: &Plan,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<EpisodeOutcome> {
    let start = env.initial_state(rng);
    let mut work = Workspace::new(env, plan, start)?;
    with_tree(env, plan, &mut work, start, |tree, decide| {
        let mut episode = Episode::new(env, start, env.time_limit());
        let mut outcome = EpisodeOutcome {
            total: 0.0,
            discounted_return: 0.0,
            steps: 0,
            v_root_first: f64::NAN,
            terminated: false,
            pool: PoolUse::default(),
        };
        let mut discount = 1.0;
        while !episode.is_over() {
            let result = decide(tree, rng)?;
            outcome.pool = outcome.pool.and(PoolUse::of(&result));
            if outcome.steps == 0 {
                outcome.v_root_first = result.root_value;
            }
            let step = episode.step(result.action, rng)?;
            outcome.total += step.reward;
            outcome.discounted_return += discount * step.reward;
            discount *= plan.gamma;
            outcome.steps += 1;
            outcome.terminated = step.terminated;
            if step.terminated || step.truncated {
                break;
            }
            if !(plan.reuse && tree.advance(result.action, &step.state)) {
                tree.reset(step.state);
            }
        }
        Ok(outcome)
    })
}

/// Episode `i` of `tinyrl mcts` with `plan`: played on stream (seed, i).
pub fn episode<E: PlanEnv>(env: &E, plan: &Plan, i: u64) -> anyhow::Result<EpisodeOutcome> {
    play_episode(env, plan, &mut tinyrl::rng::stream(plan.seed, i))
}

/// Algorithm 4 of the study: MCTS from every non-terminal state of `world`.
pub struct PolicyFinding {
    /// The chosen action per state (0 for terminal states).
    pub actions: Vec<u8>,
    /// The root estimate per state (0 for terminal states).
    pub estimates: Vec<f64>,
    /// The exact value of the deterministic policy `actions`.
    pub values: Vec<f64>,
    /// Whether the exact evaluation converged.
    pub converged: bool,
    /// How the searches used their pools.
    pub pool: PoolUse,
}

/// Searches from every non-terminal state, state `s` with stream `(seed, s)`, each in a
/// fresh tree; `parallel` spreads the states over threads (identical results either way).
pub fn find_policy(
    world: &GridWorld,
    plan: &Plan,
    seed: u64,
    parallel: bool,
) -> anyhow::Result<PolicyFinding> {
    let n = world.num_states();
    let one = |s: usize| -> anyhow::Result<(u8, f64, PoolUse)> {
        if world.is_terminal_index(s) {
            return Ok((0, 0.0, PoolUse::default()));
        }
        let cell = world.cell_of(s).context("state index out of range")?;
        let mut work = Workspace::new(world, plan, cell)?;
        let mut rng = tinyrl::rng::stream(seed, s as u64);
        let result = search_once(world, plan, &mut work, cell, &mut rng)?;
        Ok((result.action as u8, result.root_value, PoolUse::of(&result)))
    };
    let results: Vec<anyhow::Result<(u8, f64, PoolUse)>> = if parallel {
        crate::runs::parallel_map(n, "states", one)
    } else {
        (0..n).map(one).collect()
    };
    let mut actions = Vec::with_capacity(n);
    let mut estimates = Vec::with_capacity(n);
    let mut pool = PoolUse::default();
    for r in results {
        let (a, v, used) = r?;
        actions.push(a);
        estimates.push(v);
        pool = pool.and(used);
    }
    let mut values = vec![0.0; n];
    let tolerance = Tolerance {
        tol: 1e-10,
        max_iterations: 1_000_000,
    };
    let run = evaluate_policy(
        world,
        plan.gamma,
        &DeterministicPolicy(&actions),
        tolerance,
        &mut values,
    )?;
    Ok(PolicyFinding {
        actions,
        estimates,
        values,
        converged: run.converged,
        pool,
    })
}
