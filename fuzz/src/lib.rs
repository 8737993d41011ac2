//! The logic behind tinyrl's fuzz targets, shared so that each target is a one-line call.
//!
//! A fuzz input is decoded with [`arbitrary::Unstructured`] into a generator seed, states
//! (valid or not: grid cells with any `u8` row and column, Acrobot fields that may be NaN, ±∞
//! or just outside their bounds) and actions (mostly small, sometimes any `usize`), and then
//! into a short run of steps. The decoders lean towards the edges of validity, so plain random
//! bytes already reach the interesting cases and no seed corpus is needed.
//!
//! The property checked on every step: the core returns an error that applies to the input, or
//! a valid step — the next state is valid (a grid state has an index; an Acrobot state is
//! finite and inside its bounds), the reward is finite, `terminated` equals `is_terminal` of
//! the next state, and the same generator state gives the same result. It never panics.
//!
//! The learner targets check the features and one learner update the same way: a tile coder
//! of any shape is refused exactly when the shape is bad, and otherwise gives `tilings`
//! indices inside its table for any point (NaN, ±∞, huge); a learner with any
//! hyperparameters is refused exactly when one is bad, and otherwise an update from any
//! states, action, reward and ending keeps finite weights finite.
//!
//! The weights target reads files as `tinyrl play` and a firmware's build script do: a header
//! made of valid and invalid fields, any length field and a body of any length is refused
//! exactly when the format's documented rules say so, and a file it accepts encodes back to
//! the same bytes.

use arbitrary::{Result, Unstructured};
use core::f64::consts::PI;
use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, Ending,
};
use tinyrl::env::{
    Acrobot, AcrobotState, Cell, CellKind, CliffRule, EnvId, Environment, Episode, GridWorld, Step,
    StepError,
};
use tinyrl::features::{
    Features, MAX_ACTIVE, MAX_TILES, OneHot, TileCoder, TileError, TileShape, VelocityTiles,
};
use tinyrl::policy::{ActorWeight, LearnError, LearnerConfig, Linear, MAX_ACTIONS, Schedule};
use tinyrl::rng::{self, Xoshiro256PlusPlus};
use tinyrl::weights::{self, ActorWeights, HEADER_LEN, HEADER_LEN_V1, MAGIC, VERSION};

/// The most steps one input drives; enough to walk into goals, cliffs and time limits.
const MAX_STEPS: usize = 64;

/// An environment whose states the fuzzer can invent and whose steps it can judge.
pub trait Fuzzable: Environment {
    /// Any state, valid or not, leaning towards the edges of validity.
    fn arbitrary_state(&self, u: &mut Unstructured) -> Result<Self::State>;

    /// Whether `state` is one the environment can be in: the fuzzer's own oracle, written from
    /// the documented rules rather than by calling the core's check.
    fn is_valid_state(&self, state: &Self::State) -> bool;

    /// Checks what can be said about a successor beyond its validity.
    fn check_successor(&self, from: &Self::State, step: &Step<Self::State>);

    /// A state's slot in an MCTS transposition table, for environments that share states.
    fn key(&self, _state: &Self::State) -> Option<usize> {
        None
    }
}

impl Fuzzable for GridWorld {
    fn key(&self, cell: &Cell) -> Option<usize> {
        self.index_of(*cell)
    }

    fn arbitrary_state(&self, u: &mut Unstructured) -> Result<Cell> {
        if u.ratio(1, 8)? {
            return Ok(Cell::new(u.arbitrary()?, u.arbitrary()?));
        }
        // On the grid or one past its edge.
        Ok(Cell::new(
            u.int_in_range(0..=self.rows())?,
            u.int_in_range(0..=self.cols())?,
        ))
    }

    fn is_valid_state(&self, cell: &Cell) -> bool {
        match self.kind(*cell) {
            None | Some(CellKind::Wall) => false,
            Some(CellKind::Cliff) => self.layout().cliff == CliffRule::EndsEpisode,
            Some(_) => true,
        }
    }

    fn check_successor(&self, from: &Cell, step: &Step<Cell>) {
        let to = step.state;
        assert!(self.index_of(to).is_some(), "{to:?} has no state index");
        let distance = from.row.abs_diff(to.row) + from.col.abs_diff(to.col);
        let back_to_start =
            to == self.start_cell() && self.layout().cliff == CliffRule::BackToStart;
        assert!(
            distance <= 1 || back_to_start,
            "{from:?} -> {to:?} is not one move"
        );
    }
}

impl Fuzzable for Acrobot {
    fn arbitrary_state(&self, u: &mut Unstructured) -> Result<AcrobotState> {
        Ok(AcrobotState {
            theta1: edgy_f64(u, PI)?,
            theta2: edgy_f64(u, PI)?,
            omega1: edgy_f64(u, 4.0 * PI)?,
            omega2: edgy_f64(u, 9.0 * PI)?,
        })
    }

    fn is_valid_state(&self, s: &AcrobotState) -> bool {
        // `abs() <= bound` is false for NaN.
        s.theta1.abs() <= PI
            && s.theta2.abs() <= PI
            && s.omega1.abs() <= 4.0 * PI
            && s.omega2.abs() <= 9.0 * PI
    }

    fn check_successor(&self, _from: &AcrobotState, step: &Step<AcrobotState>) {
        let s = step.state;
        assert!(s.is_valid(), "{s:?} is not valid by the core's own check");
        assert!(s.observation().iter().all(|x| x.is_finite()), "{s:?}");
        assert!(s.energy().is_finite(), "{s:?}");
    }
}

/// A float for a field whose valid range is `[-bound, bound]`: usually inside, often exactly
/// on or just past an edge, sometimes a special value or any bit pattern at all.
fn edgy_f64(u: &mut Unstructured, bound: f64) -> Result<f64> {
    let unit = (u.arbitrary::<u64>()? >> 11) as f64 / (1u64 << 53) as f64;
    Ok(match u.int_in_range(0u8..=7)? {
        0..=3 => bound * (2.0 * unit - 1.0),
        4 => *u.choose(&[
            0.0,
            -0.0,
            bound,
            -bound,
            bound.next_up(),
            (-bound).next_down(),
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
        ])?,
        5 | 6 => bound * (1.0 + unit) * if u.arbitrary()? { 1.0 } else { -1.0 },
        _ => f64::from_bits(u.arbitrary()?),
    })
}

/// An action: mostly one of `0..=n` (so one past the last valid one), sometimes any `usize`.
fn arbitrary_action(u: &mut Unstructured, n: usize) -> Result<usize> {
    if u.ratio(1, 8)? {
        u.arbitrary()
    } else {
        u.int_in_range(0..=n)
    }
}

/// Steps `env` once from `state` and checks the outcome; returns the successor on success.
///
/// # Panics
///
/// When the outcome breaks the property in the crate docs: that is the finding.
pub fn check_step<E: Fuzzable>(
    env: &E,
    state: &E::State,
    action: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Option<E::State> {
    let mut replay = rng.clone();
    let result = env.step(state, action, rng);
    let actions = env.num_actions();
    let valid = env.is_valid_state(state);
    let terminal = valid && env.is_terminal(state);
    let input = || format!("{state:?} with action {action}");
    match result {
        Err(StepError::InvalidAction {
            action: a,
            actions: n,
        }) => {
            assert!(
                a == action && n == actions && action >= actions,
                "{}",
                input()
            );
        }
        Err(StepError::InvalidState) => assert!(!valid, "{} refused as invalid", input()),
        Err(StepError::TerminalState) => assert!(terminal, "{} refused as terminal", input()),
        Err(StepError::EpisodeOver) => panic!("a bare step said the episode is over"),
        Ok(step) => {
            assert!(
                action < actions && valid && !terminal,
                "{} was accepted",
                input()
            );
            assert!(env.is_valid_state(&step.state), "{} gave {step:?}", input());
            assert!(step.reward.is_finite(), "{} gave {step:?}", input());
            assert_eq!(step.terminated, env.is_terminal(&step.state), "{}", input());
            env.check_successor(state, &step);
        }
    }
    assert_eq!(
        result,
        env.step(state, action, &mut replay),
        "same generator state, different outcome for {}",
        input()
    );
    result.ok().map(|step| step.state)
}

/// Decodes `data` into a seed, a state and up to [`MAX_STEPS`] steps, each from the previous
/// successor or from a fresh arbitrary state, and checks every step with [`check_step`].
pub fn fuzz_steps<E: Fuzzable>(env: &E, data: &[u8]) {
    // Running out of input just ends the run.
    let _ = drive_steps(env, &mut Unstructured::new(data));
}

fn drive_steps<E: Fuzzable>(env: &E, u: &mut Unstructured) -> Result<()> {
    let mut rng = rng::seeded(u.arbitrary()?);
    let mut state = env.arbitrary_state(u)?;
    for _ in 0..MAX_STEPS {
        if u.is_empty() {
            break;
        }
        if u.ratio(1, 4)? {
            state = env.arbitrary_state(u)?;
        }
        let action = arbitrary_action(u, env.num_actions())?;
        if let Some(next) = check_step(env, &state, action, &mut rng) {
            state = next;
        }
    }
    Ok(())
}

/// Decodes `data` into an environment, a start (drawn or arbitrary), a time limit and
/// actions, drives an [`Episode`] with them and checks its bookkeeping against the
/// environment's own `step`.
pub fn fuzz_episode(data: &[u8]) {
    let u = &mut Unstructured::new(data);
    let _ = u.choose(&EnvId::ALL).and_then(|id| match id.grid() {
        Some(grid) => drive_episode(grid, u),
        None => drive_episode(&Acrobot::default(), u),
    });
}

fn drive_episode<E: Fuzzable>(env: &E, u: &mut Unstructured) -> Result<()> {
    let mut rng = rng::seeded(u.arbitrary()?);
    let start = if u.arbitrary()? {
        env.initial_state(&mut rng)
    } else {
        env.arbitrary_state(u)?
    };
    let limit = if u.ratio(1, 8)? {
        u.arbitrary()?
    } else {
        u.int_in_range(0..=MAX_STEPS as u32)?
    };
    let mut episode = Episode::new(env, start, limit);
    if env.is_valid_state(&start) {
        let over = limit == 0 || env.is_terminal(&start);
        assert_eq!(episode.is_over(), over, "{start:?}, limit {limit}");
    } else if limit == 0 {
        assert!(episode.is_over());
    }
    let mut over = episode.is_over();
    for _ in 0..MAX_STEPS + 2 {
        if u.is_empty() {
            break;
        }
        let action = arbitrary_action(u, env.num_actions())?;
        let (before, steps) = (episode.state(), episode.steps());
        let expected = env.step(&before, action, &mut rng.clone());
        match episode.step(action, &mut rng) {
            Err(StepError::EpisodeOver) => assert!(over, "refused a step of a live episode"),
            Err(e) => {
                assert!(!over, "an ended episode stepped its environment");
                assert_eq!(Err(e), expected);
                // Debug text, so that a NaN state compares equal to itself.
                assert_eq!(format!("{:?}", episode.state()), format!("{before:?}"));
                assert_eq!(episode.steps(), steps, "a refused step was counted");
            }
            Ok(s) => {
                assert!(!over, "an ended episode stepped its environment");
                let step = expected.expect("the episode stepped where the environment refused");
                assert_eq!(
                    (s.state, s.reward, s.terminated),
                    (step.state, step.reward, step.terminated)
                );
                assert_eq!(episode.steps(), steps + 1);
                assert_eq!(episode.state(), s.state);
                assert!(
                    env.is_valid_state(&s.state) && s.reward.is_finite(),
                    "{s:?}"
                );
                assert_eq!(s.terminated, env.is_terminal(&s.state));
                assert_eq!(s.truncated, !s.terminated && episode.steps() >= limit);
                over = s.terminated || s.truncated;
                assert_eq!(episode.is_over(), over);
            }
        }
    }
    Ok(())
}

/// Decodes `data` into an environment, a root (drawn or arbitrary, valid or not), a pool
/// capacity, hyperparameters (including 0, NaN, ±∞ and out-of-range values) and the search's
/// options, runs the search — sometimes continuing it, re-rooting it or stopping it early — and
/// checks that the result is a typed error or a legal action from a tree within its capacity.
pub fn fuzz_search(data: &[u8]) {
    let u = &mut Unstructured::new(data);
    let _ = u.choose(&EnvId::ALL).and_then(|id| match id.grid() {
        Some(grid) => {
            check_bounds(grid, u)?;
            check_two_step_rollouts(grid, u)?;
            drive_search(grid, u)
        }
        None => drive_search(&Acrobot::default(), u),
    });
}

/// The best preset's leaf table, `goal_distance_bounds`, at a fuzzed γ into a slice of fuzzed
/// length: refused exactly when the length is not the number of states or γ is outside
/// (0, 1] (the bundled grids pay no positive reward for a step that goes on, so γ = 1 is
/// bounded), and otherwise no value is NaN.
fn check_bounds(grid: &GridWorld, u: &mut Unstructured) -> Result<()> {
    use tinyrl::model::{TabularModel, goal_distance_bounds};
    let gamma = edgy_parameter(u, 1.0)?;
    let mut out = [0.0f32; 64];
    let len = u.int_in_range(0..=out.len())?;
    let valid = len == grid.num_states() && gamma > 0.0 && gamma <= 1.0;
    let result = goal_distance_bounds(grid, gamma, &mut out[..len]);
    assert_eq!(
        result.is_ok(),
        valid,
        "gamma {gamma}, {len} entries: {result:?}"
    );
    assert!(
        out[..len].iter().all(|v| !v.is_nan()),
        "NaN bound at gamma {gamma}"
    );
    Ok(())
}

/// The host's two-step rollouts from an arbitrary cell: a pair of steps is drawn exactly when
/// the world could step from the cell (valid, not terminal) and lands on a valid cell, and a
/// rollout is refused exactly when the world's own one-step rollout refuses it.
fn check_two_step_rollouts(grid: &GridWorld, u: &mut Unstructured) -> Result<()> {
    use tinyrl::env::TwoStepRollouts;
    use tinyrl::mcts::Evaluator;
    let rollouts = TwoStepRollouts::new(grid);
    let cell = grid.arbitrary_state(u)?;
    let steppable = grid.is_valid_state(&cell) && !grid.is_terminal(&cell);
    match rollouts.two_steps(&cell, u.arbitrary()?) {
        Ok(steps) => {
            assert!(
                steppable,
                "{cell:?}: two steps from a cell the world cannot step from"
            );
            assert!(
                grid.is_valid_state(&steps.state),
                "{cell:?}: landed on {steps:?}"
            );
        }
        Err(e) => assert!(!steppable, "{cell:?} refused: {e}"),
    }
    let (steps, gamma, seed) = (
        u.int_in_range(0..=60)?,
        edgy_parameter(u, 1.0)? as f32,
        u.arbitrary()?,
    );
    let table = rollouts.evaluate(grid, &cell, steps, gamma, &mut rng::seeded(seed));
    let walk = grid.random_return(&cell, steps, gamma, &mut rng::seeded(seed));
    assert_eq!(
        table.is_ok(),
        walk.is_ok(),
        "{cell:?}, {steps} steps: {table:?} vs {walk:?}"
    );
    Ok(())
}

/// A hyperparameter: usually a sensible value, sometimes an edge or any bit pattern.
fn edgy_parameter(u: &mut Unstructured, typical: f64) -> Result<f64> {
    Ok(match u.int_in_range(0u8..=3)? {
        0 | 1 => typical * (u.arbitrary::<u8>()? as f64 / 128.0),
        2 => *u.choose(&[
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            1e300,
        ])?,
        _ => f64::from_bits(u.arbitrary()?),
    })
}

fn drive_search<E: Fuzzable + Sync>(env: &E, u: &mut Unstructured) -> Result<()> {
    use tinyrl::mcts::{
        Backup, Entry, Heuristic, Mcts, MctsError, Node, Settings, Transpositions, Tree, WhenFull,
    };
    let mut rng = rng::seeded(u.arbitrary()?);
    let root = if u.arbitrary()? {
        env.initial_state(&mut rng)
    } else {
        env.arbitrary_state(u)?
    };
    let capacity = u.int_in_range(0..=300usize)?;
    let settings = Settings {
        budget: if u.ratio(1, 16)? {
            0
        } else {
            u.int_in_range(1..=400)?
        },
        depth: if u.ratio(1, 16)? {
            0
        } else {
            u.int_in_range(1..=60)?
        },
        c: edgy_parameter(u, 2.0)?,
        gamma: edgy_parameter(u, 1.0)?,
        normalize: u.arbitrary()?,
        backup: if u.arbitrary()? {
            Backup::Bellman
        } else {
            Backup::MonteCarlo
        },
        when_full: if u.arbitrary()? {
            WhenFull::Recycle
        } else {
            WhenFull::Keep
        },
    };
    let valid = settings.budget > 0
        && settings.depth > 0
        && settings.c >= 0.0
        && settings.c <= f64::from(f32::MAX)
        && settings.gamma > 0.0
        && settings.gamma <= 1.0;
    let mcts = match Mcts::new(env, settings) {
        Ok(mcts) => mcts,
        Err(e) => {
            assert!(!valid, "{settings:?} refused: {e}");
            return Ok(());
        }
    };
    assert!(valid, "{settings:?} accepted");
    let leaf_value = edgy_parameter(u, 10.0)?;
    let mcts = mcts.with_evaluator(Heuristic(move |_: &E::State| leaf_value));
    let rollouts = Mcts::new(env, settings).expect("accepted above");
    let mut pool = vec![Node::vacant(root); capacity];
    // Half the time a shared tree, one node per state, over a table that may be too small
    // for some keys (those states are then never stored).
    let mut table = vec![Entry::VACANT; u.int_in_range(0..=64)?];
    let shared = u.arbitrary::<bool>()?;
    let transpositions = shared.then_some(Transpositions {
        table: &mut table,
        key: |s: &E::State| env.key(s),
    });
    let mut tree = match Tree::with_transpositions(&mut pool, transpositions, root) {
        Ok(tree) => tree,
        Err(e) => {
            assert_eq!(e, MctsError::EmptyPool);
            assert_eq!(capacity, 0);
            return Ok(());
        }
    };
    for _ in 0..3 {
        let stop_after: u32 = u.int_in_range(0..=settings.budget)?;
        let heuristic = u.arbitrary()?;
        let result = if heuristic {
            mcts.search_until(&mut tree, &mut rng, |done| done >= stop_after)
        } else {
            rollouts.search_until(&mut tree, &mut rng, |done| done >= stop_after)
        };
        let result = match result {
            Ok(result) => result,
            Err(MctsError::TerminalRoot) => {
                assert!(env.is_terminal(tree.root()));
                return Ok(());
            }
            Err(MctsError::Step(e)) => {
                assert!(
                    !env.is_valid_state(tree.root()),
                    "{:?} refused: {e}",
                    tree.root()
                );
                return Ok(());
            }
            Err(e) => panic!("unexpected error {e}"),
        };
        assert!(result.action < env.num_actions(), "{result:?}");
        assert!(result.nodes_used <= capacity && tree.len() <= capacity);
        assert!(tree.children(tree.root_index()).count() < tree.len().max(1));
        if u.is_empty() {
            break;
        }
        // Re-root on the chosen action and one of its outcomes (or a made-up state).
        let next = match env.step(tree.root(), result.action, &mut rng) {
            Ok(step) if !step.terminated => step.state,
            _ => break,
        };
        let kept = tree.advance(result.action, &next);
        assert!(tree.root() == &next);
        if !kept {
            assert_eq!(tree.len(), 1);
        }
        if shared {
            // One node per state: no state is stored twice.
            let states: Vec<E::State> = (0..capacity)
                .filter_map(|i| tree.node(i).map(|n| *n.state()))
                .collect();
            assert_eq!(states.len(), tree.len());
            for (i, s) in states.iter().enumerate() {
                assert!(!states[..i].contains(s), "{s:?} stored twice");
            }
        }
    }
    Ok(())
}

/// A tile shape: usually small and valid, often on an edge (0, 1, `MAX_ACTIVE`, one past it,
/// a table one short), sometimes any `u32`s.
fn arbitrary_shape(u: &mut Unstructured) -> Result<TileShape> {
    let edge = |u: &mut Unstructured, small: u32| -> Result<u32> {
        Ok(match u.int_in_range(0u8..=3)? {
            0 | 1 => u.int_in_range(0..=small)?,
            2 => *u.choose(&[0, 1, MAX_ACTIVE as u32, MAX_ACTIVE as u32 + 1, u32::MAX])?,
            _ => u.arbitrary()?,
        })
    };
    let tilings = edge(u, 34)?;
    let tiles = edge(u, 24)?;
    let table_size = match u.int_in_range(0u8..=3)? {
        0 => tilings.saturating_sub(1),
        1 => tilings,
        2 => tilings.saturating_add(u.int_in_range(0..=4096)?),
        _ => u.arbitrary()?,
    };
    Ok(TileShape {
        tilings,
        tiles,
        table_size,
    })
}

/// The fuzzer's own reading of the documented shape rules.
fn shape_error(shape: TileShape) -> Option<TileError> {
    if shape.tilings == 0 {
        Some(TileError::ZeroTilings)
    } else if shape.tilings as usize > MAX_ACTIVE {
        Some(TileError::TooManyTilings(shape.tilings))
    } else if shape.tiles == 0 {
        Some(TileError::ZeroTiles)
    } else if shape.tiles > MAX_TILES {
        Some(TileError::TooManyTiles(shape.tiles))
    } else if shape.table_size < shape.tilings {
        Some(TileError::TableTooSmall {
            table_size: shape.table_size,
            tilings: shape.tilings,
        })
    } else {
        None
    }
}

/// Velocity tilings: mostly small and valid, sometimes zero or huge.
fn arbitrary_velocity_tiles(u: &mut Unstructured) -> Result<VelocityTiles> {
    let pick = |u: &mut Unstructured| -> Result<u32> {
        Ok(match u.int_in_range(0u8..=3)? {
            0..=2 => u.int_in_range(0..=MAX_ACTIVE as u32)?,
            _ => u.arbitrary()?,
        })
    };
    Ok(VelocityTiles {
        tilings: pick(u)?,
        tiles: pick(u)?,
    })
}

/// The fuzzer's own reading of the documented velocity-tiling rules, on top of `shape`.
fn velocity_tiles_error(shape: TileShape, v: VelocityTiles) -> Option<TileError> {
    if v.tilings == 0 {
        Some(TileError::ZeroTilings)
    } else if v.tiles == 0 {
        Some(TileError::ZeroTiles)
    } else if v.tiles > MAX_TILES {
        Some(TileError::TooManyTiles(v.tiles))
    } else if u64::from(shape.tilings) + 2 * u64::from(v.tilings) > MAX_ACTIVE as u64 {
        Some(TileError::TooManyActive {
            tilings: shape.tilings,
            velocity_tilings: v.tilings,
        })
    } else {
        None
    }
}

/// Checks that `active` is a valid tile list of `coder` with `tilings` tilings.
fn check_tiles(coder: &TileCoder, tilings: u32, active: &[u32], input: &dyn core::fmt::Debug) {
    let shape = coder.shape();
    assert_eq!(active.len(), tilings as usize, "{input:?}");
    assert!(
        active.iter().all(|&i| i < shape.table_size),
        "{input:?} gave {active:?} outside {shape:?}"
    );
}

/// Decodes `data` into a tile shape and points of 1, 2 and 4 dimensions (unit coordinates,
/// wrapping or not) and Acrobot states, and checks the coder's answers.
pub fn fuzz_tile_coder(data: &[u8]) {
    let _ = drive_tile_coder(&mut Unstructured::new(data));
}

fn drive_tile_coder(u: &mut Unstructured) -> Result<()> {
    let shape = arbitrary_shape(u)?;
    let coder = match TileCoder::new(shape) {
        Err(e) => {
            assert_eq!(Some(e), shape_error(shape), "{shape:?} refused");
            return Ok(());
        }
        Ok(coder) => {
            assert_eq!(shape_error(shape), None, "{shape:?} accepted");
            coder
        }
    };
    // Sometimes narrower (or wider, or invalid) Acrobot velocity ranges.
    let coder = if u.arbitrary()? {
        let span = [edgy_f64(u, 4.0 * PI)?, edgy_f64(u, 9.0 * PI)?];
        let valid = span.iter().all(|w| w.is_finite() && *w > 0.0);
        match coder.with_velocity_span(span) {
            Ok(narrow) => {
                assert!(valid, "{span:?} accepted");
                assert_eq!(narrow.velocity_span(), span);
                narrow
            }
            Err(e) => {
                assert!(!valid, "{span:?} refused");
                assert!(matches!(e, TileError::VelocitySpan(_)), "{e:?}");
                return Ok(());
            }
        }
    } else {
        coder
    };
    // Sometimes extra velocity tilings (valid or not).
    let coder = if u.arbitrary()? {
        let v = arbitrary_velocity_tiles(u)?;
        match coder.with_velocity_tiles(Some(v)) {
            Ok(fine) => {
                assert_eq!(velocity_tiles_error(shape, v), None, "{v:?} accepted");
                assert_eq!(fine.velocity_tiles(), Some(v));
                fine
            }
            Err(e) => {
                assert_eq!(Some(e), velocity_tiles_error(shape, v), "{v:?} refused");
                return Ok(());
            }
        }
    } else {
        coder
    };
    let acrobot_tilings = shape.tilings + coder.velocity_tiles().map_or(0, |v| 2 * v.tilings);
    for _ in 0..MAX_STEPS {
        if u.is_empty() {
            break;
        }
        match u.int_in_range(0u8..=3)? {
            0 => {
                let point = [edgy_f64(u, 1.0)? as f32];
                let wrap = [u.arbitrary()?];
                check_tiles(
                    &coder,
                    shape.tilings,
                    &coder.code(point, wrap),
                    &(point, wrap),
                );
            }
            1 => {
                let point = [edgy_f64(u, 1.0)? as f32, edgy_f64(u, 1.0)? as f32];
                let wrap = [u.arbitrary()?, u.arbitrary()?];
                check_tiles(
                    &coder,
                    shape.tilings,
                    &coder.code(point, wrap),
                    &(point, wrap),
                );
            }
            2 => {
                let point = [0; 4].map(|_| edgy_f64(u, 1.0).unwrap_or(0.0) as f32);
                let wrap: [bool; 4] = u.arbitrary()?;
                let active = coder.code(point, wrap);
                check_tiles(&coder, shape.tilings, &active, &(point, wrap));
                assert_eq!(active, coder.code(point, wrap), "not deterministic");
            }
            _ => {
                let state = Acrobot::default().arbitrary_state(u)?;
                let active = coder.active(&state);
                check_tiles(&coder, acrobot_tilings, &active, &state);
                assert_eq!(coder.num_features(), shape.table_size as usize);
            }
        }
    }
    Ok(())
}

/// One learner's hyperparameters, shared by both Actor-Critics; λ and the trace threshold
/// only matter to AC(λ).
#[derive(Clone, Copy, Debug)]
struct Hyper {
    gamma: f64,
    alpha_policy: f64,
    alpha_value: f64,
    lambda: f64,
    trace_threshold: f64,
    entropy: f64,
    schedule: Schedule,
    actor_weight: ActorWeight,
}

fn arbitrary_hyper(u: &mut Unstructured) -> Result<Hyper> {
    let half = |u: &mut Unstructured| -> Result<f64> {
        let x = edgy_f64(u, 1.0)?;
        // Mostly in [0, 1], the edge of most of these ranges.
        Ok(if u.ratio(3, 4)? { x.abs() } else { x })
    };
    let schedule = if u.arbitrary()? {
        Schedule::Constant
    } else {
        Schedule::StepDecay {
            factor: half(u)?,
            every: u.int_in_range(0..=3)?,
        }
    };
    Ok(Hyper {
        gamma: half(u)?,
        alpha_policy: half(u)?,
        alpha_value: half(u)?,
        lambda: half(u)?,
        trace_threshold: half(u)? * 0.1,
        entropy: half(u)?,
        schedule,
        actor_weight: if u.arbitrary()? {
            ActorWeight::Even
        } else {
            ActorWeight::Discounted
        },
    })
}

/// Whether the documented rules accept `h` (λ and the threshold only for AC(λ)).
fn hyper_ok(h: &Hyper, traces: bool) -> bool {
    // Finite as the f32 the learners step in.
    let non_negative = |x: f64| x >= 0.0 && x <= f64::from(f32::MAX);
    let schedule = match h.schedule {
        Schedule::Constant => true,
        Schedule::StepDecay { factor, every } => factor > 0.0 && factor <= 1.0 && every >= 1,
    };
    h.gamma > 0.0
        && h.gamma <= 1.0
        && non_negative(h.alpha_policy)
        && non_negative(h.alpha_value)
        && non_negative(h.entropy)
        && schedule
        && (!traces || ((0.0..=1.0).contains(&h.lambda) && non_negative(h.trace_threshold)))
}

/// Weights of length `len`: a seeded draw at an arbitrary magnitude (up to ±`f32::MAX`), with
/// a few entries set to arbitrary bit patterns (NaN, ±∞) unless `finite`.
fn arbitrary_weights(u: &mut Unstructured, len: usize, finite: bool) -> Result<Vec<f32>> {
    let scale = f64::from(f32::MAX) * u.int_in_range(0u8..=8)? as f64 / 8.0;
    let scale = if u.arbitrary()? { scale } else { scale * 1e-36 };
    let mut rng = rng::seeded(u.arbitrary()?);
    let mut w: Vec<f32> = (0..len)
        .map(|_| ((2.0 * rng::uniform_f64(&mut rng) - 1.0) * scale) as f32)
        .collect();
    if !finite && len > 0 {
        for _ in 0..u.int_in_range(0..=3)? {
            let i = u.int_in_range(0..=len - 1)?;
            w[i] = f32::from_bits(u.arbitrary()?);
        }
    }
    Ok(w)
}

/// A reward: usually modest, sometimes a special value or any bit pattern.
fn arbitrary_reward(u: &mut Unstructured) -> Result<f64> {
    edgy_f64(u, 100.0)
}

/// Decodes `data` into an environment's features (one-hot grid or an arbitrary tile coding),
/// a learner (one-step or AC(λ)) with arbitrary hyperparameters, actions and weights, and up
/// to [`MAX_STEPS`] updates from arbitrary transitions; checks what the crate docs promise.
pub fn fuzz_learner_update(data: &[u8]) {
    let u = &mut Unstructured::new(data);
    let _ = u.choose(&EnvId::ALL).and_then(|id| match id.grid() {
        Some(grid) => drive_update(u, OneHot::new(grid), |u| grid.arbitrary_state(u)),
        None => {
            let shape = TileShape {
                tilings: u.int_in_range(1..=MAX_ACTIVE as u32)?,
                tiles: u.int_in_range(1..=12)?,
                table_size: u.int_in_range(MAX_ACTIVE as u32..=2048)?,
            };
            let coder = TileCoder::new(shape).expect("a valid shape");
            drive_update(u, coder, |u| Acrobot::default().arbitrary_state(u))
        }
    });
}

fn drive_update<S, F>(
    u: &mut Unstructured,
    features: F,
    state: impl Fn(&mut Unstructured) -> Result<S>,
) -> Result<()>
where
    S: core::fmt::Debug,
    F: Features<S> + Copy,
{
    let traces: bool = u.arbitrary()?;
    let h = arbitrary_hyper(u)?;
    let actions = u.int_in_range(0..=MAX_ACTIONS + 1)?;
    let n = features.num_features();
    let lengths_ok = !u.ratio(1, 16)?;
    let (theta_len, w_len) = if lengths_ok {
        (actions * n, n)
    } else {
        (actions * n + u.int_in_range(1..=3)?, n.saturating_sub(1))
    };
    let finite: bool = u.ratio(3, 4)?;
    let mut theta = arbitrary_weights(u, theta_len, finite)?;
    let mut w = arbitrary_weights(u, w_len, finite)?;
    let accepted = hyper_ok(&h, traces) && (1..=MAX_ACTIONS).contains(&actions) && lengths_ok;
    let common = LearnerConfig {
        gamma: h.gamma,
        alpha_policy: h.alpha_policy,
        alpha_value: h.alpha_value,
        entropy: h.entropy,
        schedule: h.schedule,
        entropy_schedule: h.schedule,
        actor_weight: h.actor_weight,
    };
    let one_step = ActorCriticConfig { common };
    let lambda = ActorCriticLambdaConfig {
        common,
        lambda: h.lambda,
        trace_threshold: h.trace_threshold,
    };
    // Capacity 8 so that tile-coded traces overflow and evict.
    let mut learner: Box<dyn Update<S>> = match if traces {
        ActorCriticLambda::<F, 8>::new(lambda, features, actions, &mut theta, &mut w)
            .map(|l| Box::new(l) as Box<dyn Update<S>>)
    } else {
        ActorCritic::new(one_step, features, actions, &mut theta, &mut w)
            .map(|l| Box::new(l) as Box<dyn Update<S>>)
    } {
        Err(e) => {
            assert!(!accepted, "{h:?}, {actions} actions refused: {e}");
            if hyper_ok(&h, traces) && (1..=MAX_ACTIONS).contains(&actions) {
                assert!(matches!(e, LearnError::WeightLength { .. }), "{e}");
            }
            return Ok(());
        }
        Ok(learner) => {
            assert!(accepted, "{h:?}, {actions} actions accepted");
            learner
        }
    };
    learner.begin();
    for _ in 0..MAX_STEPS {
        if u.is_empty() {
            break;
        }
        if u.ratio(1, 8)? {
            learner.begin();
        }
        let (from, to) = (state(u)?, state(u)?);
        let action = arbitrary_action(u, actions)?;
        let reward = arbitrary_reward(u)?;
        let ending = *u.choose(&[Ending::Continues, Ending::Terminated, Ending::Truncated])?;
        let (policy_loss, value_loss) = learner.update(&from, action, reward, &to, ending);
        let input = || format!("{from:?} -{action}-> {to:?}, reward {reward}, {ending:?}, {h:?}");
        if finite {
            assert!(learner.all_finite(), "{} made a weight non-finite", input());
            if reward.is_finite() {
                assert!(!policy_loss.is_nan() && !value_loss.is_nan(), "{}", input());
            }
        }
    }
    Ok(())
}

/// The one-step update of either Actor-Critic, so one driver fuzzes both.
trait Update<S> {
    fn begin(&mut self);
    fn update(&mut self, from: &S, action: usize, reward: f64, to: &S, end: Ending) -> (f64, f64);
    fn all_finite(&self) -> bool;
}

impl<S, F: Features<S>> Update<S> for ActorCritic<'_, F> {
    fn begin(&mut self) {
        self.begin_episode();
    }
    fn update(&mut self, from: &S, action: usize, reward: f64, to: &S, end: Ending) -> (f64, f64) {
        ActorCritic::update(self, from, action, reward, to, end)
    }
    fn all_finite(&self) -> bool {
        let (policy, value) = (self.policy(), self.value());
        let mut weights = policy.weights().iter().chain(value.weights());
        weights.all(|x| x.is_finite())
    }
}

impl<S, F: Features<S>, const N: usize> Update<S> for ActorCriticLambda<'_, F, N> {
    fn begin(&mut self) {
        self.begin_episode();
    }
    fn update(&mut self, from: &S, action: usize, reward: f64, to: &S, end: Ending) -> (f64, f64) {
        ActorCriticLambda::update(self, from, action, reward, to, end)
    }
    fn all_finite(&self) -> bool {
        let (policy, value) = (self.policy(), self.value());
        let mut weights = policy.weights().iter().chain(value.weights());
        weights.all(|x| x.is_finite())
    }
}

/// Decodes `data` into a weights file (each header field usually valid, sometimes not; a body
/// usually as long as the length field asks) and checks [`ActorWeights::parse`] against the
/// format's rules and against [`weights::encode`].
pub fn fuzz_weights_file(data: &[u8]) {
    let _ = drive_weights_file(&mut Unstructured::new(data));
}

/// The most weights a decoded body holds: larger shapes get a short body, refused by size.
const MAX_BODY_WEIGHTS: u64 = 1 << 14;

fn drive_weights_file(u: &mut Unstructured) -> Result<()> {
    let good_magic = u.ratio(15, 16)?;
    let version = match u.int_in_range(0u8..=15)? {
        0..=10 => VERSION,
        11..=14 => 1,
        _ => u.arbitrary()?,
    };
    let actions: u16 = match u.int_in_range(0u8..=3)? {
        0..=2 => u.int_in_range(0..=MAX_ACTIONS as u16 + 1)?,
        _ => u.arbitrary()?,
    };
    let shape = arbitrary_shape(u)?;
    let span = if u.arbitrary()? {
        TileCoder::acrobot().velocity_span()
    } else {
        [edgy_f64(u, 4.0 * PI)?, edgy_f64(u, 9.0 * PI)?]
    };
    let expected = u64::from(actions) * u64::from(shape.table_size);
    let length: u32 = match u.int_in_range(0u8..=3)? {
        0 | 1 => u32::try_from(expected).unwrap_or(u32::MAX),
        2 => u32::try_from(expected).unwrap_or(u32::MAX) ^ 1,
        _ => u.arbitrary()?,
    };
    // Version 2's velocity tilings: mostly none, as a version 1 file has.
    let velocity = if u.arbitrary()? {
        VelocityTiles {
            tilings: 0,
            tiles: 0,
        }
    } else {
        arbitrary_velocity_tiles(u)?
    };
    let body = match u.int_in_range(0u8..=3)? {
        0..=2 if u64::from(length) <= MAX_BODY_WEIGHTS => 4 * length as usize,
        _ => u.int_in_range(0..=4 * MAX_BODY_WEIGHTS as usize + 3)?,
    };
    let mut file = Vec::with_capacity(HEADER_LEN + body);
    file.extend_from_slice(if good_magic { &MAGIC } else { b"TRLX" });
    file.extend_from_slice(&version.to_le_bytes());
    file.extend_from_slice(&actions.to_le_bytes());
    for field in [shape.tilings, shape.tiles, shape.table_size] {
        file.extend_from_slice(&field.to_le_bytes());
    }
    file.extend_from_slice(&span[0].to_le_bytes());
    file.extend_from_slice(&span[1].to_le_bytes());
    file.extend_from_slice(&length.to_le_bytes());
    if version != 1 {
        file.extend_from_slice(&velocity.tilings.to_le_bytes());
        file.extend_from_slice(&velocity.tiles.to_le_bytes());
    }
    let header_len = file.len();
    file.extend((0..body).map(|_| u.arbitrary::<u8>().unwrap_or(0)));
    // Sometimes cut the file anywhere, header included.
    if u.ratio(1, 8)? {
        let cut = u.int_in_range(0..=file.len())?;
        file.truncate(cut);
    }
    let input = (
        good_magic,
        version,
        actions,
        shape,
        span,
        length,
        velocity,
        file.len(),
    );
    let no_velocity = velocity.tilings == 0 && velocity.tiles == 0;
    let valid = file.len() >= header_len
        && good_magic
        && (version == VERSION || version == 1)
        && (1..=MAX_ACTIONS).contains(&usize::from(actions))
        && shape_error(shape).is_none()
        && span.iter().all(|w| w.is_finite() && *w > 0.0)
        && (version == 1 || no_velocity || velocity_tiles_error(shape, velocity).is_none())
        && u64::from(length) == expected
        && file.len() == header_len + 4 * length as usize;
    match ActorWeights::parse(&file) {
        Err(e) => assert!(!valid, "{input:?} refused: {e:?}"),
        Ok(read) => {
            assert!(valid, "{input:?} accepted");
            assert_eq!(read.num_actions(), usize::from(actions), "{input:?}");
            assert_eq!(read.coder().shape(), shape, "{input:?}");
            assert_eq!(read.len(), length as usize, "{input:?}");
            let velocity = (version != 1 && !no_velocity).then_some(velocity);
            assert_eq!(read.coder().velocity_tiles(), velocity, "{input:?}");
            let theta: Vec<f32> = read.weights().collect();
            // A version 1 file is written back as version 2 with no velocity tilings.
            let mut newest = file.clone();
            if version == 1 {
                newest[4..6].copy_from_slice(&VERSION.to_le_bytes());
                newest.splice(
                    HEADER_LEN_V1..HEADER_LEN_V1,
                    [0u8; HEADER_LEN - HEADER_LEN_V1],
                );
            }
            let mut again = vec![0u8; newest.len()];
            let written = weights::encode(&read.coder(), read.num_actions(), &theta, &mut again);
            assert_eq!(written, Ok(newest.len()), "{input:?}");
            assert!(
                again == newest,
                "{input:?} does not encode back to its bytes"
            );
        }
    }
    Ok(())
}
