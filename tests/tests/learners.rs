//! The linear learners: properties of features, policy and updates, and learning thresholds on
//! the grid worlds judged by exact policy evaluation against value iteration (default
//! hyperparameters; each threshold holds for every base seed in [`BASES`], each base being 5
//! runs `rng::stream(base, run)` as `tinyrl train --seed BASE` trains them; the bases run in
//! parallel).
//!
//! Acrobot thresholds are in `learners_acrobot.rs`; single updates against hand-worked numbers
//! in `learner_updates.rs`.

use proptest::prelude::*;
use rayon::prelude::*;
use tinyrl::actor_critic::{
    ActorCritic, ActorCriticConfig, ActorCriticLambda, ActorCriticLambdaConfig, Ending,
    TRACE_CAPACITY,
};
use tinyrl::env::{
    AcrobotState, Action, CAT_MONSTERS, CLIFF_WALKING, Cell, EnvId, Environment, GRIDWORLD,
    GridWorld, StartRule,
};
use tinyrl::features::{Features, OneHot, TileCoder, TileShape};
use tinyrl::model::{TabularModel, Tolerance, evaluate_policy};
use tinyrl::policy::{
    GridPolicy, Learner, LearnerConfig, Linear, MAX_ACTIONS, Mode, SoftmaxPolicy, learning_gamma,
    softmax,
};
use tinyrl::reinforce::{Reinforce, ReinforceConfig};
use tinyrl_tests::v_star;

const SEEDS: u64 = 5;
/// Base seeds of the thresholds: ten that the defaults were not tuned on (they were tuned on
/// base seeds 100–139, and the README's figures confirmed on 5000–5019).
const BASES: std::ops::Range<u64> = 0..10;
const EPISODES: u32 = 2000;
/// REINFORCE's episodes on Cat vs Monsters, as `tinyrl train` trains it (it leaves the trap
/// late and then needs the episodes to learn the cells off its path).
const CAT_REINFORCE_EPISODES: u32 = 3000;

/// Runs `check` on every base seed of [`BASES`] in parallel; fails naming each base seed
/// whose check failed, with what it found.
fn on_every_base(what: &str, check: impl Fn(u64) -> Result<(), String> + Sync) {
    let failures: Vec<String> = BASES
        .into_par_iter()
        .filter_map(|base| check(base).err().map(|e| format!("base seed {base}: {e}")))
        .collect();
    assert!(
        failures.is_empty(),
        "{what}: {} of {} base seeds fail\n{}",
        failures.len(),
        BASES.count(),
        failures.join("\n")
    );
}

/// `Ok` if `holds`, else what was found.
fn check(holds: bool, found: impl FnOnce() -> String) -> Result<(), String> {
    if holds { Ok(()) } else { Err(found()) }
}

#[derive(Clone, Copy, Debug)]
enum Algo {
    Reinforce,
    ActorCritic,
    ActorCriticLambda,
}

/// Trains `learner` for `episodes` from the stream (`base`, `run`); its policy weights.
fn train<L: Learner<GridWorld>>(
    learner: &mut L,
    env: &GridWorld,
    (base, run): (u64, u64),
    episodes: u32,
) -> Vec<f32> {
    let mut rng = tinyrl::rng::stream(base, run);
    for _ in 0..episodes {
        learner.train_episode(env, &mut rng).unwrap();
    }
    learner.policy().weights().to_vec()
}

/// Trains run `run` of base seed `base` of `algo` for [`EPISODES`] with the defaults for `id`
/// on `env` (the training starts) and returns the policy weights.
fn train_grid(id: EnvId, env: &GridWorld, algo: Algo, base: u64, run: u64) -> Vec<f32> {
    train_grid_for(id, env, algo, (base, run), EPISODES)
}

/// [`train_grid`] for `episodes` episodes.
fn train_grid_for(
    id: EnvId,
    env: &GridWorld,
    algo: Algo,
    seed: (u64, u64),
    episodes: u32,
) -> Vec<f32> {
    let features = OneHot::new(id.grid().unwrap());
    let n = features.num_features();
    let (mut theta, mut w) = (vec![0.0f32; 4 * n], vec![0.0f32; n]);
    match algo {
        Algo::Reinforce => {
            let config = ReinforceConfig::for_env(id);
            let mut l = Box::new(
                Reinforce::<_, _, 1000>::new(config, features, 4, &mut theta, &mut w).unwrap(),
            );
            train(&mut *l, env, seed, episodes)
        }
        Algo::ActorCritic => {
            let config = ActorCriticConfig::for_env(id);
            let mut l = ActorCritic::new(config, features, 4, &mut theta, &mut w).unwrap();
            train(&mut l, env, seed, episodes)
        }
        Algo::ActorCriticLambda => {
            let config = ActorCriticLambdaConfig::for_env(id);
            let mut l = Box::new(
                ActorCriticLambda::<_, TRACE_CAPACITY>::new(
                    config, features, 4, &mut theta, &mut w,
                )
                .unwrap(),
            );
            train(&mut *l, env, seed, episodes)
        }
    }
}

/// The exact value of the greedy policy of `theta` in every state (−∞ where it does not
/// converge, i.e. never terminates from there at γ = 1 — not the case for γ < 1).
fn greedy_values(grid: &GridWorld, gamma: f64, theta: &[f32]) -> Vec<f64> {
    let policy = SoftmaxPolicy::new(theta, 4).unwrap();
    let greedy = GridPolicy::new(OneHot::new(grid), &policy, Mode::Greedy);
    let mut v = vec![0.0; grid.num_states()];
    evaluate_policy(grid, gamma, &greedy, Tolerance::default(), &mut v).unwrap();
    v
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Greedy exact values at the start, one per run of base seed `base`, after the episodes
/// `tinyrl train` trains by default.
fn start_values(id: EnvId, env: &GridWorld, algo: Algo, base: u64) -> Vec<f64> {
    let grid = id.grid().unwrap();
    let gamma = learning_gamma(id);
    let episodes = match (id, algo) {
        (EnvId::CatMonsters, Algo::Reinforce) => CAT_REINFORCE_EPISODES,
        _ => EPISODES,
    };
    (0..SEEDS)
        .map(|run| {
            let theta = train_grid_for(id, env, algo, (base, run), episodes);
            greedy_values(grid, gamma, &theta)[grid.start_index()]
        })
        .collect()
}

fn gridworld_reaches_98_percent(algo: Algo) {
    let target = 0.98 * v_star(&GRIDWORLD, 0.95)[GRIDWORLD.start_index()];
    on_every_base(&format!("gridworld {algo:?}, median ≥ {target}"), |base| {
        let values = start_values(EnvId::Gridworld, &GRIDWORLD, algo, base);
        check(median(values.clone()) >= target, || format!("{values:?}"))
    });
}

#[test]
fn gridworld_reinforce_median_reaches_98_percent_of_v_star() {
    gridworld_reaches_98_percent(Algo::Reinforce);
}

#[test]
fn gridworld_actor_critic_median_reaches_98_percent_of_v_star() {
    gridworld_reaches_98_percent(Algo::ActorCritic);
}

#[test]
fn gridworld_actor_critic_lambda_median_reaches_98_percent_of_v_star() {
    gridworld_reaches_98_percent(Algo::ActorCriticLambda);
}

/// Cat vs Monsters: every seed ≥ 0.95·V*(start); the wall-bumping trap is worth −0.667.
fn cat_monsters_every_run_reaches_95_percent(algo: Algo) {
    let target = 0.95 * v_star(&CAT_MONSTERS, 0.925)[CAT_MONSTERS.start_index()];
    on_every_base(
        &format!("cat-monsters {algo:?}, every run ≥ {target}"),
        |base| {
            let values = start_values(EnvId::CatMonsters, &CAT_MONSTERS, algo, base);
            check(values.iter().all(|&v| v >= target), || {
                format!("{values:?}")
            })
        },
    );
}

/// REINFORCE on Cat vs Monsters: the median run reaches ≥ 0.95·V*, and no run of the 50 is
/// left in the wall-bumping trap (worth −0.667; every policy that reaches the food from the
/// start is worth more than 0).
#[test]
fn cat_monsters_reinforce_median_escapes_the_trap() {
    let target = 0.95 * v_star(&CAT_MONSTERS, 0.925)[CAT_MONSTERS.start_index()];
    on_every_base(
        &format!("cat-monsters REINFORCE, median ≥ {target}, no run trapped"),
        |base| {
            let values = start_values(EnvId::CatMonsters, &CAT_MONSTERS, Algo::Reinforce, base);
            check(
                median(values.clone()) >= target && values.iter().all(|&v| v > 0.0),
                || format!("{values:?}"),
            )
        },
    );
}

#[test]
fn cat_monsters_actor_critic_every_run_reaches_95_percent_of_v_star() {
    cat_monsters_every_run_reaches_95_percent(Algo::ActorCritic);
}

#[test]
fn cat_monsters_actor_critic_lambda_every_run_reaches_95_percent_of_v_star() {
    cat_monsters_every_run_reaches_95_percent(Algo::ActorCriticLambda);
}

/// Follows the deterministic greedy policy from `cell` on Cliff Walking; true if it reaches
/// the goal within 100 moves.
fn reaches_goal(theta: &[f32], mut cell: Cell) -> bool {
    let policy = SoftmaxPolicy::new(theta, 4).unwrap();
    let greedy = GridPolicy::new(OneHot::new(&CLIFF_WALKING), &policy, Mode::Greedy);
    let mut rng = tinyrl::rng::seeded(0);
    for _ in 0..100 {
        let Some(action) = greedy.greedy_action(cell) else {
            return CLIFF_WALKING.is_terminal(&cell);
        };
        cell = CLIFF_WALKING.step(&cell, action, &mut rng).unwrap().state;
    }
    CLIFF_WALKING.is_terminal(&cell)
}

/// Cliff Walking at γ 0.9, trained from uniform starts: the greedy policy of every one of
/// the 5 runs reaches the goal from every cell, and the median is worth ≥ −8.4 from the start
/// (V* = −7.4581).
fn cliff_walking_reaches_the_goal(algo: Algo) {
    let v = v_star(&CLIFF_WALKING, 0.9);
    assert!((v[CLIFF_WALKING.start_index()] - -7.4581).abs() < 1e-4);
    let train = CLIFF_WALKING.with_start(StartRule::Uniform);
    on_every_base(&format!("cliff-walking {algo:?}"), |base| {
        let mut outcomes: Vec<(f64, bool)> = (0..SEEDS)
            .map(|run| {
                let theta = train_grid(EnvId::CliffWalking, &train, algo, base, run);
                let start = greedy_values(&CLIFF_WALKING, 0.9, &theta)[CLIFF_WALKING.start_index()];
                let everywhere = (0..CLIFF_WALKING.num_states())
                    .filter_map(|s| CLIFF_WALKING.cell_of(s))
                    .all(|cell| reaches_goal(&theta, cell));
                (start, everywhere)
            })
            .collect();
        outcomes.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (value, _) = outcomes[outcomes.len() / 2];
        let ends = outcomes.iter().all(|&(_, everywhere)| everywhere);
        check(value >= -8.4 && ends, || {
            format!("(V_greedy(start), ends everywhere) {outcomes:?}")
        })
    });
}

/// With the gridworld's baseline step (α_w 0.05, before Cliff Walking got its own 0.1) about
/// one run in 125 left a greedy policy that loops somewhere, 2 of the 50 here.
#[test]
fn cliff_walking_reinforce_median_above_minus_8_4_and_ends_from_every_cell() {
    cliff_walking_reaches_the_goal(Algo::Reinforce);
}

#[test]
fn cliff_walking_actor_critic_median_above_minus_8_4_and_ends_from_every_cell() {
    cliff_walking_reaches_the_goal(Algo::ActorCritic);
}

#[test]
fn cliff_walking_actor_critic_lambda_median_above_minus_8_4_and_ends_from_every_cell() {
    cliff_walking_reaches_the_goal(Algo::ActorCriticLambda);
}

#[test]
fn a_learned_greedy_policy_names_real_actions() {
    let theta = train_grid(EnvId::Gridworld, &GRIDWORLD, Algo::ActorCritic, 0, 0);
    let policy = SoftmaxPolicy::new(&theta[..], 4).unwrap();
    let greedy = GridPolicy::new(OneHot::new(&GRIDWORLD), &policy, Mode::Greedy);
    // Next to the goal, the greedy policy steps into it.
    assert_eq!(
        greedy.greedy_action(Cell::new(3, 4)),
        Some(Action::Down as usize)
    );
    assert_eq!(greedy.greedy_action(Cell::new(4, 4)), None);
}

fn tile_coder() -> impl Strategy<Value = TileCoder> {
    (1u32..=32, 1u32..=20, 0u32..100_000).prop_map(|(tilings, tiles, extra)| {
        TileCoder::new(TileShape {
            tilings,
            tiles,
            table_size: tilings + extra,
        })
        .unwrap()
    })
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        -20.0..20.0f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY)
    ]
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<f32>(),
        -20.0..20.0f32,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY)
    ]
}

proptest! {
    #[test]
    fn softmax_is_a_distribution_for_any_weights(
        theta in prop::collection::vec(any::<f32>().prop_filter("finite", |x| x.is_finite()), 3 * 16),
        active in prop::collection::vec(0u32..20, 0..32),
    ) {
        let policy = SoftmaxPolicy::new(&theta[..], 3).unwrap();
        let p = policy.probabilities(&active);
        prop_assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0));
        prop_assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        prop_assert!(policy.greedy(&active) < 3);
    }

    #[test]
    fn softmax_of_any_preferences_is_a_distribution(h in prop::array::uniform8(any_f32()), n in 1usize..=MAX_ACTIONS) {
        let p = softmax(&h, n);
        prop_assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0));
        prop_assert!((p[..n].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn tile_indices_stay_in_the_table(
        coder in tile_coder(),
        s in (any_f64(), any_f64(), any_f64(), any_f64()),
    ) {
        let state = AcrobotState { theta1: s.0, theta2: s.1, omega1: s.2, omega2: s.3 };
        let active = coder.active(&state);
        prop_assert_eq!(active.len(), coder.shape().tilings as usize);
        prop_assert!(active.iter().all(|&i| i < coder.shape().table_size));
    }

    #[test]
    fn an_update_from_finite_inputs_never_makes_nan(
        theta in prop::collection::vec(-1e30f32..1e30, 4 * 23),
        w in prop::collection::vec(-1e30f32..1e30, 23),
        reward in -1e300f64..1e300,
        alpha in 0.0f64..=f64::from(f32::MAX),
        lambda in 0.0f64..=1.0,
        action in 0usize..4,
        (s, t) in (0usize..23, 0usize..23),
        ending in prop_oneof![Just(Ending::Continues), Just(Ending::Terminated), Just(Ending::Truncated)],
    ) {
        let (mut theta, mut w) = (theta, w);
        let config = ActorCriticLambdaConfig {
            common: LearnerConfig { entropy: 0.5, ..LearnerConfig::plain(0.9, alpha, alpha) },
            lambda, trace_threshold: 0.0,
        };
        let features = OneHot::new(&GRIDWORLD);
        let mut learner = ActorCriticLambda::<_, 8>::new(config, features, 4, &mut theta, &mut w).unwrap();
        let (s, t) = (GRIDWORLD.cell_of(s).unwrap(), GRIDWORLD.cell_of(t).unwrap());
        learner.begin_episode();
        for _ in 0..3 {
            let (pl, vl) = learner.update(&s, action, reward, &t, ending);
            prop_assert!(!pl.is_nan() && !vl.is_nan());
        }
        prop_assert!(learner.policy().weights().iter().all(|x| !x.is_nan()));
        prop_assert!(learner.value().weights().iter().all(|x| !x.is_nan()));
    }
}

/// Same seed, same weights, bit for bit — for each algorithm.
#[test]
fn the_same_seed_gives_the_same_weights_bit_for_bit() {
    for algo in [Algo::Reinforce, Algo::ActorCritic, Algo::ActorCriticLambda] {
        let bits = |theta: Vec<f32>| theta.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let short = |run| train_grid_for(EnvId::CatMonsters, &CAT_MONSTERS, algo, (7, run), 50);
        assert_eq!(bits(short(1)), bits(short(1)), "{algo:?}");
        assert_ne!(bits(short(1)), bits(short(2)), "{algo:?}");
    }
}

/// An environment whose rewards are `scale` times those of `inner`.
struct ScaledRewards<'e, E> {
    inner: &'e E,
    scale: f64,
}

impl<E: Environment> Environment for ScaledRewards<'_, E> {
    type State = E::State;

    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    fn initial_state<R: rand_core::RngCore + ?Sized>(&self, rng: &mut R) -> E::State {
        self.inner.initial_state(rng)
    }

    fn is_terminal(&self, state: &E::State) -> bool {
        self.inner.is_terminal(state)
    }

    fn step<R: rand_core::RngCore + ?Sized>(
        &self,
        state: &E::State,
        action: usize,
        rng: &mut R,
    ) -> Result<tinyrl::env::Step<E::State>, tinyrl::env::StepError> {
        let mut step = self.inner.step(state, action, rng)?;
        step.reward *= self.scale;
        Ok(step)
    }

    fn time_limit(&self) -> u32 {
        self.inner.time_limit()
    }
}

/// REINFORCE's policy weights after 30 episodes of Cliff Walking (uniform starts) with rewards
/// times `scale`, at normalise rate `rate`.
fn reinforce_policy_bits(scale: f64, rate: f64, seed: u64) -> Vec<u32> {
    let train = CLIFF_WALKING.with_start(StartRule::Uniform);
    let env = ScaledRewards {
        inner: &train,
        scale,
    };
    let features = OneHot::new(&CLIFF_WALKING);
    let n = features.num_features();
    let (mut theta, mut w) = (vec![0.0f32; 4 * n], vec![0.0f32; n]);
    let config = ReinforceConfig {
        normalise: rate,
        ..ReinforceConfig::for_env(EnvId::CliffWalking)
    };
    let mut learner =
        Box::new(Reinforce::<_, _, 1000>::new(config, features, 4, &mut theta, &mut w).unwrap());
    let mut rng = tinyrl::rng::seeded(seed);
    for _ in 0..30 {
        learner.train_episode(&env, &mut rng).unwrap();
    }
    learner
        .policy()
        .weights()
        .iter()
        .map(|x| x.to_bits())
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Normalising δ makes REINFORCE's policy independent of the reward scale: scaling every
    /// reward by a power of two (exact in binary floating point) leaves the weights the same
    /// bit for bit. Without normalisation the scale changes them.
    #[test]
    fn normalised_reinforce_ignores_the_reward_scale(
        exponent in -12i32..12,
        rate in 0.001f64..=1.0,
        seed in any::<u64>(),
    ) {
        prop_assume!(exponent != 0);
        let scale = 2f64.powi(exponent);
        prop_assert_eq!(reinforce_policy_bits(1.0, rate, seed), reinforce_policy_bits(scale, rate, seed));
        prop_assert_ne!(reinforce_policy_bits(1.0, 0.0, seed), reinforce_policy_bits(scale, 0.0, seed));
    }

    /// REINFORCE's update never makes NaN, with or without normalisation, for any finite
    /// reward scale.
    #[test]
    fn reinforce_never_makes_nan(
        scale in prop_oneof![-1e300f64..1e300, -10.0f64..10.0],
        rate in prop_oneof![Just(0.0), 0.0f64..=1.0],
        seed in any::<u64>(),
    ) {
        let weights = reinforce_policy_bits(scale, rate, seed);
        prop_assert!(weights.iter().all(|&b| !f32::from_bits(b).is_nan()));
    }
}
