//! Running a [`Plan`]: the host's leaves and outcome weights over any [`PlanEnv`], one search,
//! an episode acting by MCTS, and policy finding from every state of a grid world.

use anyhow::Context;
use serde::Serialize;
use tinyrl::env::{
    Acrobot, AcrobotState, Cell, Environment, Episode, GridWorld, StepError, TwoStepRollouts,
};
use tinyrl::mcts::{
    Entry, Evaluator, Key, Mcts, Node, OutcomeFn, OutcomeModel, RandomRollout, SearchResult,
    StateValues, Transpositions, Tree,
};
use tinyrl::model::{
    DeterministicPolicy, SolveError, TabularModel, evaluate_policy, goal_distance_bounds,
};
use tinyrl::rng::Xoshiro256PlusPlus;

use super::{Leaf, POLICY_TOLERANCE, Plan};

/// What the host needs from an environment beyond [`Environment`] and its [`OutcomeModel`]
/// (the exact one of a grid; none listed for Acrobot).
pub(crate) trait PlanEnv:
    Environment + OutcomeModel<<Self as Environment>::State> + Sync
{
    /// The state's slot in a transposition table, if states are shared.
    fn key(&self, state: &Self::State) -> Option<usize>;
    /// Slots a transposition table needs.
    fn keys(&self) -> usize;
    /// The leaf value for a non-rollout leaf, with `remaining` steps left before the depth
    /// limit.
    ///
    /// # Errors
    ///
    /// Any [`StepError`] of a step the leaf takes.
    fn leaf_value<R: rand_core::RngCore + ?Sized>(
        &self,
        leaf: Leaf,
        state: &Self::State,
        remaining: u32,
        gamma: f64,
        rng: &mut R,
    ) -> Result<f64, StepError>;
    /// The bound leaf's values by [`PlanEnv::key`], or `None` where it takes the optimistic
    /// leaf: an environment without a tabular model, or returns without a distance bound.
    ///
    /// # Errors
    ///
    /// The model's error.
    fn distance_bounds(&self, gamma: f64) -> Result<Option<Vec<f32>>, SolveError>;
    /// The rollout leaf's tables, built once per [`LeafData`]: a grid's
    /// [`TwoStepRollouts`], or `None` where the rollout walks the environment step by step.
    fn rollout_tables(&self) -> Option<Box<TwoStepRollouts>> {
        None
    }
    /// The rollout leaf's value: the random rollout, on `tables` (this environment's
    /// [`PlanEnv::rollout_tables`]) if there are any.
    ///
    /// # Errors
    ///
    /// Any [`StepError`] of the rollout.
    fn rollout<R: rand_core::RngCore + ?Sized>(
        &self,
        tables: Option<&TwoStepRollouts>,
        state: &Self::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        let _ = tables;
        RandomRollout.evaluate(self, state, remaining, gamma, rng)
    }
}

impl PlanEnv for GridWorld {
    fn key(&self, state: &Cell) -> Option<usize> {
        self.index_of(*state)
    }
    fn keys(&self) -> usize {
        self.num_states()
    }
    fn leaf_value<R: rand_core::RngCore + ?Sized>(
        &self,
        leaf: Leaf,
        _state: &Cell,
        _remaining: u32,
        gamma: f64,
        _rng: &mut R,
    ) -> Result<f64, StepError> {
        Ok(match leaf {
            // No return exceeds the goal once plus the best non-goal reward forever (also the
            // bound leaf's value where returns have no distance bound).
            Leaf::Optimistic | Leaf::Bound => {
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
        })
    }
    fn distance_bounds(&self, gamma: f64) -> Result<Option<Vec<f32>>, SolveError> {
        let mut bounds = vec![0.0; self.num_states()];
        match goal_distance_bounds(self, gamma, &mut bounds) {
            Ok(_) => Ok(Some(bounds)),
            Err(SolveError::Unbounded(_)) => Ok(None),
            Err(e) => Err(e),
        }
    }
    fn rollout_tables(&self) -> Option<Box<TwoStepRollouts>> {
        Some(Box::new(TwoStepRollouts::new(self)))
    }
    fn rollout<R: rand_core::RngCore + ?Sized>(
        &self,
        tables: Option<&TwoStepRollouts>,
        state: &Cell,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        match tables {
            Some(tables) => tables.evaluate(self, state, remaining, gamma, rng),
            None => RandomRollout.evaluate(self, state, remaining, gamma, rng),
        }
    }
}

/// Acrobot's energy leaf: −(steps still needed), estimated as the energy still missing to
/// [`GOAL_ENERGY`] (the pendulum rests at −19.6 J and stands upright at +19.6 J) divided by
/// the energy pumping gains per step.
pub(crate) const ENERGY_PER_STEP: f64 = 0.5;

/// The energy at which the swing can reach the goal height (tip one link above the pivot).
pub(crate) const GOAL_ENERGY: f64 = 9.8;

/// Steps of return per unit of tip height still missing to the goal line, charged only once
/// the energy has reached [`GOAL_ENERGY`]. Past that point the energy term is flat, so without
/// this term the search has no reason to lift the tip and can swing with enough energy for
/// hundreds of steps without crossing the line. The weight sets how much a larger tree hurts
/// under tree reuse: the more nodes a search keeps, the more leaves it finds in that nearly flat
/// region, and at 0.25 (at most 0.75 steps) the longest episodes with 4096 or 262 144 nodes
/// took twice as long as with 512. At 1 the pools agree: 100 episodes on each of seeds
/// 100–103 (tuned) and 300–303 (not tuned on), best preset, budget 500, gave mean returns of
/// −76.2 and −78.3 with 262 144 nodes (never full) and −77.7 and −78.5 with 512, against −82.3,
/// −81.3, −78.5 and −83.3 at 0.25. On seeds 100–101 or 100–103, 0.5, 0.75 and 1.25 were worse
/// than 1, and 2 and 4 much worse (a state below the energy line then looks better than one
/// just above it with the tip low).
pub(crate) const HEIGHT_STEPS: f64 = 1.0;

/// Steps of the energy pump before the pump leaf takes the energy leaf. Short pumps were much
/// worse than none, long ones no better than 12: 100 episodes a seed (best preset, 512 nodes,
/// c 10) gave mean returns of −129 at 3 steps (seed 100, budget 500) and −92 at 5 (seeds
/// 100–101, budget 400), and on seeds 100–101 at budget 300 −69.3, −66.0, −64.7 and −66.6 at
/// 8, 10, 12 and 15; at budget 200 and c 5, −63.4 at 12 and −67.1 at 15.
pub(crate) const PUMP_STEPS: u32 = 12;

/// −(steps still needed) from the energy still missing to [`GOAL_ENERGY`], then from the tip
/// height still missing to the goal line.
fn energy_leaf(state: &AcrobotState) -> f64 {
    let missing = GOAL_ENERGY - state.energy();
    if missing > 0.0 {
        -missing / ENERGY_PER_STEP
    } else {
        -HEIGHT_STEPS * (1.0 - state.tip_height()).max(0.0)
    }
}

/// The bang-bang energy pump: full torque in the direction the joint turns, since the torque
/// does work τ·ω2 on the pendulum (torque −1 when the joint is still).
fn pump_action(state: &AcrobotState) -> usize {
    if state.omega2 > 0.0 { 2 } else { 0 }
}

impl PlanEnv for Acrobot {
    fn key(&self, _state: &AcrobotState) -> Option<usize> {
        None
    }
    fn keys(&self) -> usize {
        0
    }
    fn leaf_value<R: rand_core::RngCore + ?Sized>(
        &self,
        leaf: Leaf,
        state: &AcrobotState,
        remaining: u32,
        gamma: f64,
        rng: &mut R,
    ) -> Result<f64, StepError> {
        match leaf {
            Leaf::Energy => Ok(energy_leaf(state)),
            Leaf::Pump => {
                let (mut s, mut value, mut discount) = (*state, 0.0, 1.0);
                for _ in 0..PUMP_STEPS.min(remaining) {
                    let step = self.step(&s, pump_action(&s), rng)?;
                    value += discount * step.reward;
                    if step.terminated {
                        return Ok(value);
                    }
                    discount *= gamma;
                    s = step.state;
                }
                Ok(value + discount * energy_leaf(&s))
            }
            _ => Ok(0.0),
        }
    }
    fn distance_bounds(&self, _gamma: f64) -> Result<Option<Vec<f32>>, SolveError> {
        Ok(None)
    }
}

/// The plan's leaf evaluator over a [`PlanEnv`], with the bound leaf's table or the rollout
/// leaf's tables if it has them. Past a full kept pool's frontier the constant optimistic
/// leaf gives way to the goal-distance bound: both are upper bounds on the return, and only
/// the bound tells a walk that ended next to the goal from one that ended far from it.
#[derive(Clone, Copy)]
struct HostLeaf<'b> {
    leaf: Leaf,
    bounds: Option<&'b [f32]>,
    rollouts: Option<&'b TwoStepRollouts>,
}

impl<E: PlanEnv> Evaluator<E> for HostLeaf<'_> {
    fn evaluate<R: rand_core::RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, tinyrl::env::StepError> {
        match (self.leaf, self.bounds) {
            (Leaf::Rollout, _) => env.rollout(self.rollouts, state, remaining, gamma, rng),
            (Leaf::Bound, Some(values)) => StateValues {
                values,
                key: HostKey(env),
            }
            .evaluate(env, state, remaining, gamma, rng),
            (leaf, _) => Ok(env.leaf_value(leaf, state, remaining, f64::from(gamma), rng)? as f32),
        }
    }
    fn past_frontier<R: rand_core::RngCore + ?Sized>(
        &self,
        env: &E,
        state: &E::State,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, tinyrl::env::StepError> {
        let leaf = match (self.leaf, self.bounds) {
            (Leaf::Optimistic, Some(_)) => Leaf::Bound,
            (leaf, _) => leaf,
        };
        HostLeaf { leaf, ..*self }.evaluate(env, state, remaining, gamma, rng)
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
    fn bellman_sums<F: FnMut(&E::State) -> Option<f32>>(
        &self,
        state: &E::State,
        gamma: f32,
        value: F,
        out: &mut [Option<(f32, f32)>],
    ) {
        if self.on {
            self.env.bellman_sums(state, gamma, value, out);
        } else {
            out.fill(None);
        }
    }
}

/// What a plan's leaf reads that depends only on the environment: the bound leaf's values
/// (which the optimistic leaf also reads past a full kept pool's frontier) or the rollout
/// leaf's tables, computed once and lent to every search of it (the states of a policy
/// search share them).
pub(crate) struct LeafData {
    bounds: Option<Vec<f32>>,
    rollouts: Option<Box<TwoStepRollouts>>,
}

impl LeafData {
    /// The bound leaf's values, or the rollout leaf's tables, of `env` for `plan`.
    ///
    /// # Errors
    ///
    /// The model's error from the bounds.
    pub(crate) fn new<E: PlanEnv>(env: &E, plan: &Plan) -> anyhow::Result<Self> {
        Ok(Self {
            bounds: match plan.leaf {
                Leaf::Bound | Leaf::Optimistic => env.distance_bounds(plan.gamma)?,
                _ => None,
            },
            rollouts: match plan.leaf {
                Leaf::Rollout => env.rollout_tables(),
                _ => None,
            },
        })
    }
}

/// Storage for the searches of one worker (one state's policy search, or an episode's
/// decisions): the node pool and the transposition table, and the leaf's data it borrows.
pub(crate) struct Workspace<'l, S> {
    pool: Vec<Node<S>>,
    table: Vec<Entry>,
    leaf: &'l LeafData,
}

impl<'l, S: Copy + PartialEq> Workspace<'l, S> {
    /// A pool of `plan.pool` nodes and the table its transpositions need, over `leaf`.
    ///
    /// # Errors
    ///
    /// A usage error naming `--pool` when the machine cannot give the pool's memory.
    pub(crate) fn new<E: PlanEnv<State = S>>(
        env: &E,
        plan: &Plan,
        leaf: &'l LeafData,
        placeholder: S,
    ) -> anyhow::Result<Self> {
        let nodes = plan.pool as usize;
        let mut pool = Vec::new();
        if pool.try_reserve_exact(nodes).is_err() {
            let bytes = nodes as u128 * std::mem::size_of::<Node<S>>() as u128;
            crate::args::usage!(
                "--pool {nodes} is not allowed: its {bytes} bytes cannot be allocated; use a smaller pool"
            )
        }
        pool.resize(nodes, Node::vacant(placeholder));
        Ok(Self {
            pool,
            table: vec![Entry::VACANT; if plan.transpositions { env.keys() } else { 0 }],
            leaf,
        })
    }
}

/// The plan's transposition key: [`PlanEnv::key`].
struct HostKey<'a, E>(&'a E);

impl<E: PlanEnv> Key<E::State> for HostKey<'_, E> {
    fn key(&self, state: &E::State) -> Option<usize> {
        self.0.key(state)
    }
}

/// A search tree over `E`'s states, with or without a transposition table.
type HostTree<'p, 'e, E> = Tree<'p, <E as Environment>::State, HostKey<'e, E>>;

/// Runs `f` with a fresh tree rooted at `root` and a `decide` function that searches it.
fn with_tree<'e, E: PlanEnv, T>(
    env: &'e E,
    plan: &Plan,
    work: &mut Workspace<'_, E::State>,
    root: E::State,
    f: impl FnOnce(
        &mut HostTree<'_, 'e, E>,
        &dyn Fn(&mut HostTree<'_, 'e, E>, &mut Xoshiro256PlusPlus) -> anyhow::Result<SearchResult>,
    ) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let mcts = Mcts::new(env, plan.settings())?
        .with_evaluator(HostLeaf {
            leaf: plan.leaf,
            bounds: work.leaf.bounds.as_deref(),
            rollouts: work.leaf.rollouts.as_deref(),
        })
        .with_model(HostModel {
            env,
            on: plan.model,
        });
    let decide =
        |tree: &mut HostTree<'_, 'e, E>, rng: &mut Xoshiro256PlusPlus| Ok(mcts.search(tree, rng)?);
    let shared = plan.transpositions.then_some(Transpositions {
        table: &mut work.table,
        key: HostKey(env),
    });
    let mut tree = Tree::with_transpositions(&mut work.pool, shared, root)?;
    f(&mut tree, &decide)
}

/// One search from `state`.
pub(crate) fn search_once<E: PlanEnv>(
    env: &E,
    plan: &Plan,
    work: &mut Workspace<'_, E::State>,
    state: E::State,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<SearchResult> {
    with_tree(env, plan, work, state, |tree, decide| decide(tree, rng))
}

/// How searches used their pools: whether any was full when it wanted a node, the most
/// nodes any held, and how many nodes were recycled in all.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub(crate) struct PoolUse {
    pub(crate) pool_limited: bool,
    pub(crate) nodes_used: usize,
    pub(crate) recycled: u64,
}

impl PoolUse {
    /// The use of one search.
    pub(crate) fn of(result: &SearchResult) -> Self {
        Self {
            pool_limited: result.pool_limited,
            nodes_used: result.nodes_used,
            recycled: u64::from(result.recycled),
        }
    }

    /// The use of both `self` and `other`.
    #[must_use]
    pub(crate) fn and(self, other: Self) -> Self {
        Self {
            pool_limited: self.pool_limited || other.pool_limited,
            nodes_used: self.nodes_used.max(other.nodes_used),
            recycled: self.recycled + other.recycled,
        }
    }

    /// One line for text output, e.g. "pool: 64 nodes used at most, limited, 12 recycled".
    pub(crate) fn describe(&self) -> String {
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
pub(crate) struct EpisodeOutcome {
    /// Undiscounted sum of rewards.
    #[serde(rename = "return")]
    pub(crate) total: f64,
    /// Discounted by the plan's γ.
    pub(crate) discounted_return: f64,
    pub(crate) steps: u32,
    /// The root estimate ("estimated V(S0)") of the first decision.
    pub(crate) v_root_first: f64,
    /// Whether the episode ended in a terminal state (not truncated).
    pub(crate) terminated: bool,
    /// How the episode's searches used the pool.
    #[serde(flatten)]
    pub(crate) pool: PoolUse,
}

/// Plays one episode from a start drawn with `rng`, acting by MCTS at every step.
pub(crate) fn play_episode<E: PlanEnv>(
    env: &E,
    plan: &Plan,
    rng: &mut Xoshiro256PlusPlus,
) -> anyhow::Result<EpisodeOutcome> {
    let start = env.initial_state(rng);
    let leaf = LeafData::new(env, plan)?;
    let mut work = Workspace::new(env, plan, &leaf, start)?;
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
pub(crate) fn episode<E: PlanEnv>(env: &E, plan: &Plan, i: u64) -> anyhow::Result<EpisodeOutcome> {
    play_episode(env, plan, &mut tinyrl::rng::stream(plan.seed, i))
}

/// Algorithm 4 of the study: MCTS from every non-terminal state of `world`.
pub struct PolicyFinding {
    /// The chosen action per state (0 for terminal states).
    pub actions: Vec<u8>,
    /// The root estimate per state (0 for terminal states).
    pub(crate) estimates: Vec<f64>,
    /// The exact value of the deterministic policy `actions`.
    pub values: Vec<f64>,
    /// Whether the exact evaluation converged.
    pub(crate) converged: bool,
    /// How the searches used their pools.
    pub(crate) pool: PoolUse,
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
    let leaf = LeafData::new(world, plan)?;
    let one = |s: usize| -> anyhow::Result<(u8, f64, PoolUse)> {
        if world.is_terminal_index(s) {
            return Ok((0, 0.0, PoolUse::default()));
        }
        let cell = world.cell_of(s).context("state index out of range")?;
        let mut work = Workspace::new(world, plan, &leaf, cell)?;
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
    let run = evaluate_policy(
        world,
        plan.gamma,
        &DeterministicPolicy(&actions),
        POLICY_TOLERANCE,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The leaf of `state` with `remaining` steps left.
    fn pump(state: &AcrobotState, remaining: u32) -> f64 {
        let mut rng = tinyrl::rng::seeded(0);
        Acrobot::default()
            .leaf_value(Leaf::Pump, state, remaining, 1.0, &mut rng)
            .unwrap()
    }

    #[test]
    fn pump_leaf_without_steps_is_the_energy_leaf() {
        // At rest the energy is −19.6 J, 29.4 J short of the goal: 58.8 steps at 0.5 J a step.
        let rest = AcrobotState::new(0.0, 0.0, 0.0, 0.0).unwrap();
        assert!((pump(&rest, 0) - -58.8).abs() < 1e-9);
    }

    #[test]
    fn pump_leaf_is_the_pumped_return_near_the_line() {
        // Pump a whole episode; from the state j steps before the line the pump leaf is the
        // return of those j steps: −1 each but the last, which terminates and gives 0.
        let acrobot = Acrobot::default();
        let mut rng = tinyrl::rng::seeded(6);
        let mut states = vec![acrobot.initial_state(&mut rng)];
        loop {
            let s = *states.last().unwrap();
            let step = acrobot.step(&s, pump_action(&s), &mut rng).unwrap();
            if step.terminated {
                break;
            }
            states.push(step.state);
            assert!(states.len() < 500, "the pump swings the tip up");
        }
        for j in 1..=PUMP_STEPS as usize {
            let s = states[states.len() - j];
            assert_eq!(pump(&s, 100), 1.0 - j as f64, "{j} steps before the line");
        }
        // Further away the leaf charges the pump's steps and then the energy leaf.
        let far = states.len() - 2 * PUMP_STEPS as usize;
        let after = states[far + PUMP_STEPS as usize];
        let expected = -f64::from(PUMP_STEPS) + energy_leaf(&after);
        assert!((pump(&states[far], 100) - expected).abs() < 1e-12);
        // The depth limit stops the pump early.
        assert!((pump(&states[far], 1) - (-1.0 + energy_leaf(&states[far + 1]))).abs() < 1e-12);
    }
}
