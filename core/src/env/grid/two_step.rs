//! The uniform random rollout of a grid two steps at a time: [`TwoStepRollouts`].

use super::{GridWorld, MAX_CELLS};
use crate::env::{Cell, Environment, StepError};
use crate::mcts::Evaluator;
use rand_core::RngCore;

/// Steps per table draw. Three (128 columns, 64 KiB of tables) measured no faster in the
/// study's decision than two.
const STEPS: usize = 2;

/// Columns of each state's alias table: at least the number of outcomes of [`STEPS`] steps
/// (five arrivals per cell, the four moves and staying, from each of five, and so on).
const COLUMNS: usize = 5usize.pow(STEPS as u32).next_power_of_two();

/// Random bits of a draw (the highest of its 32) that pick the column.
const COLUMN_BITS: u32 = COLUMNS.trailing_zeros();

/// Random bits of a draw (the lowest of its 32) compared with the column's threshold.
const THRESHOLD_BITS: u32 = 32 - COLUMN_BITS;

/// A column's share of the weights, which sum to 2³².
const FULL: u64 = 1 << THRESHOLD_BITS;

/// The bits of an [`Outcome`] that hold its row.
const ROW: u64 = ((MAX_CELLS - 1) << COLUMN_BITS) as u64;

/// The width of an [`Outcome`]: the rewards, the row and the early-end flags.
const WIDTH: u32 = COLUMN_BITS + 6 + STEPS as u32 - 1;

// The rewards fit below the row, and two outcomes and a threshold (up to `FULL`) in a column.
const _: () = assert!(2 * STEPS as u32 <= COLUMN_BITS && 2 * WIDTH + THRESHOLD_BITS < 64);

/// An outcome of [`STEPS`] steps: step j's reward index in bits 2j and 2j+1 (below
/// [`COLUMN_BITS`]), where it ends (after the last step, or after the one that ended the
/// episode) as the index of its table's first column, offset·[`COLUMNS`] (the [`ROW`] bits),
/// and above them a flag per step but the last that ended the episode ([`ended`]). The row
/// is the next lookup's index without a multiplication, and the rewards stay indices so that
/// the rollout applies γ at run time and sums exactly as a one-step walk does. A drawn
/// outcome may have other bits set above [`WIDTH`].
type Outcome = u64;

/// The flag of an outcome whose step `j` (from 0, below `STEPS − 1`) ended the episode.
const fn ended(j: usize) -> Outcome {
    1 << (COLUMN_BITS as usize + 6 + j)
}

/// The uniformly random rollout of a [`GridWorld`], drawn two steps at a time: per state, an
/// alias table over the distinct outcomes of two uniformly random steps (where the agent
/// ends up, the two rewards, whether the first step ended the episode). A pair of steps is
/// one 32-bit draw and one lookup, so the walk's next cell waits for one load per two steps,
/// not one per step. As an [`Evaluator`] it is the study's random rollout on the world it was
/// built from, summed as [`Environment::random_return`] sums it, from other random bits.
///
/// **Exactness.** A state's weights are integers that sum to 2³² (each outcome's probability
/// in `f64`, the sum over its action and slip sequences, times 2³², rounded down, then up for
/// the largest remainders), and the alias construction on them is exact: each outcome is
/// drawn with probability within 2⁻³² of the model's. A rollout with an odd number of steps
/// takes its last step alone, as the world's own `random_return` does (slip within 2⁻³⁰).
///
/// **Size.** 64 cells × 32 columns × 8 B = 16 KiB of tables, plus a copy of the world: it is
/// built once per world by its caller, on a host. The micro:bit keeps the one-step rollout.
///
/// ```
/// use tinyrl::env::{Cell, GRIDWORLD, TwoStepRollouts};
/// use tinyrl::mcts::{Evaluator, Mcts, Settings};
/// let rollouts = TwoStepRollouts::new(&GRIDWORLD);
/// let mut rng = tinyrl::rng::seeded(0);
/// let g = rollouts.evaluate(&GRIDWORLD, &Cell::new(4, 3), 1, 0.9, &mut rng)?;
/// assert!([0.0, 10.0, -10.0].contains(&g)); // one step: stay, goal or water
/// let mcts = Mcts::new(&GRIDWORLD, Settings::default())?.with_evaluator(&rollouts);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct TwoStepRollouts {
    /// The world the tables were built from.
    world: GridWorld,
    /// `columns[offset·COLUMNS + k]`: column `k` of the state at `offset` (zeros where
    /// there is no state to step from): the outcome drawn below its threshold (bits from 0),
    /// the one drawn at or above it (from [`WIDTH`]), and the threshold (from 2·`WIDTH`).
    columns: [u64; MAX_CELLS * COLUMNS],
}

impl TwoStepRollouts {
    /// The tables of `world`'s rollout.
    pub fn new(world: &GridWorld) -> Self {
        let mut columns = [0u64; MAX_CELLS * COLUMNS];
        for (offset, row) in columns.chunks_exact_mut(COLUMNS).enumerate() {
            if world.states >> offset & 1 != 0 && !world.is_terminal_offset(offset) {
                let (outcomes, weights) = outcome_weights(world, offset);
                row.copy_from_slice(&alias_columns(&outcomes, weights));
            }
        }
        Self {
            world: *world,
            columns,
        }
    }

    /// Two uniformly random steps from `state` (a state of the world the tables were built
    /// from) as the rollout draws them from the 32 random bits `x`: the outcome in the
    /// column picked by the highest bits, below or above its threshold by the others.
    ///
    /// # Errors
    ///
    /// As [`Environment::step`] for `state`.
    pub fn two_steps(&self, state: &Cell, x: u32) -> Result<TwoSteps, StepError> {
        let offset = self.world.steppable(*state)?;
        Ok(self.decode(self.draw((offset << COLUMN_BITS) as Outcome, x)))
    }

    /// The steps of `outcome`.
    fn decode(&self, outcome: Outcome) -> TwoSteps {
        let world = &self.world;
        let mut rewards = [None; STEPS];
        for (j, reward) in rewards.iter_mut().enumerate() {
            *reward = Some(world.rewards_f32[(outcome >> (2 * j) & 3) as usize]);
            if j + 1 < STEPS && outcome & ended(j) != 0 {
                break;
            }
        }
        TwoSteps {
            state: world.cells[((outcome & ROW) >> COLUMN_BITS) as usize],
            rewards,
        }
    }

    /// Whether `world` is the world the tables were built from, as far as a rollout can tell:
    /// the same map (the same string, or an equal one), slip, rewards and cliff rule (its
    /// starts and time limit do not matter).
    #[inline(always)]
    fn built_from(&self, world: &GridWorld) -> bool {
        let (a, b) = (&world.layout, &self.world.layout);
        (core::ptr::eq(a.map, b.map) || a.map == b.map)
            && a.slip == b.slip
            && a.rewards == b.rewards
            && a.cliff == b.cliff
    }

    /// One outcome from the state whose row (offset·`COLUMNS`) is the [`ROW`] bits of `row`,
    /// given 32 random bits.
    #[inline(always)]
    fn draw(&self, row: Outcome, x: u32) -> Outcome {
        let k = (x >> THRESHOLD_BITS) as usize % COLUMNS;
        let column = self.columns[k..][(row & ROW) as usize];
        let low = u64::from(x) & (FULL - 1);
        core::hint::select_unpredictable(low < column >> (2 * WIDTH), column, column >> WIDTH)
    }

    /// The random rollout's return from `state`, as [`Environment::random_return`] sums it:
    /// `STEPS` steps from each half of a 64-bit draw (the low half first), and the steps
    /// left over by the world's own walk.
    fn random_return<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        steps: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        let world = &self.world;
        if steps == 0 {
            return Ok(0.0);
        }
        let start = match world.steppable(*state) {
            Ok(offset) => offset % MAX_CELLS,
            Err(StepError::TerminalState) => return Ok(0.0),
            Err(e) => return Err(e),
        };
        let mut outcome = (start << COLUMN_BITS) as Outcome;
        let rewards = &world.rewards_f32;
        let (mut total, mut discount, mut runs) = (0.0f32, 1.0f32, steps / STEPS as u32);
        'walk: while runs > 0 {
            let x = rng.next_u64();
            for half in [x as u32, (x >> 32) as u32] {
                outcome = self.draw(outcome, half);
                for j in 0..STEPS {
                    total += discount * rewards[(outcome >> (2 * j) & 3) as usize];
                    if j + 1 < STEPS {
                        if outcome & ended(j) != 0 {
                            return Ok(total);
                        }
                        discount *= gamma;
                    }
                }
                runs -= 1;
                if world.is_terminal_offset(((outcome & ROW) >> COLUMN_BITS) as usize) {
                    return Ok(total);
                }
                discount *= gamma;
                if runs == 0 {
                    break 'walk;
                }
            }
        }
        // The steps left over, by the world's own walk from where the pairs ended (for one
        // step the same sum: `discount · (0 + 1·r)` is `discount · r`).
        let left = steps % STEPS as u32;
        if left > 0 {
            let cell = world.cells[((outcome & ROW) >> COLUMN_BITS) as usize];
            total += discount * world.random_return(&cell, left, gamma, rng)?;
        }
        Ok(total)
    }
}

impl Evaluator<GridWorld> for TwoStepRollouts {
    /// The two-step rollout on the world the tables were built from (any world with the same
    /// map, slip, rewards and cliff rule); on any other, that world's own
    /// [`Environment::random_return`].
    fn evaluate<R: RngCore + ?Sized>(
        &self,
        env: &GridWorld,
        state: &Cell,
        remaining: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        if self.built_from(env) {
            self.random_return(state, remaining, gamma, rng)
        } else {
            env.random_return(state, remaining, gamma, rng)
        }
    }
}

/// Two uniformly random steps as [`TwoStepRollouts::two_steps`] draws them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoSteps {
    /// Where the agent ends up: after the second step, or after the first if it ended the
    /// episode.
    pub state: Cell,
    /// The rewards of the steps taken, in `f32` as the search sums them: the second is
    /// `None` when the first ended the episode.
    pub rewards: [Option<f32>; STEPS],
}

/// Calls `add(outcome, probability)` for every sequence of uniformly random actions and
/// their slips from step `step` on, from the cell at `offset`, given the outcome bits of the
/// steps before (`prefix`) and their probability `p`.
fn each_outcome(
    world: &GridWorld,
    offset: usize,
    step: usize,
    prefix: Outcome,
    p: f64,
    add: &mut dyn FnMut(Outcome, f64),
) {
    for action in 0..4 {
        for (slip, &q) in world.layout.slip.by_outcome().iter().enumerate() {
            if q > 0.0 {
                let arrival = world.arrival(offset, action, slip);
                let landing = usize::from(arrival) % MAX_CELLS;
                let outcome = prefix | Outcome::from(arrival >> 6) << (2 * step);
                let p = p * (q / 4.0);
                let ends = (landing << COLUMN_BITS) as Outcome;
                if step + 1 == STEPS {
                    add(outcome | ends, p);
                } else if world.is_terminal_offset(landing) {
                    add(outcome | ends | ended(step), p);
                } else {
                    each_outcome(world, landing, step + 1, outcome, p, add);
                }
            }
        }
    }
}

/// The distinct outcomes from the (non-terminal) state at `offset` and their integer
/// weights, which sum to 2³²: each the model's probability times 2³², rounded down, and then
/// up for the largest fractions until the sum is 2³².
fn outcome_weights(world: &GridWorld, offset: usize) -> ([Outcome; COLUMNS], [u64; COLUMNS]) {
    let mut outcomes = [0; COLUMNS];
    let mut probabilities = [0.0f64; COLUMNS];
    let mut count = 0;
    each_outcome(world, offset, 0, 0, 1.0, &mut |outcome, p| {
        let known = outcomes[..count].iter().position(|&o| o == outcome);
        // At most 5^STEPS distinct outcomes, and there are as many columns or more.
        let i = known.unwrap_or(count).min(COLUMNS - 1);
        if known.is_none() {
            outcomes[i] = outcome;
            count += 1;
        }
        probabilities[i] += p;
    });
    let scale = (1u64 << 32) as f64;
    let mut weights = [0u64; COLUMNS];
    let mut fractions = [0.0f64; COLUMNS];
    for i in 0..count {
        let scaled = probabilities[i] * scale;
        weights[i] = scaled as u64;
        fractions[i] = scaled - weights[i] as f64;
    }
    let sum: u64 = weights.iter().sum();
    for _ in sum..1 << 32 {
        let (i, _) = fractions[..count]
            .iter()
            .enumerate()
            .fold(
                (0, -1.0),
                |best, (i, &f)| if f > best.1 { (i, f) } else { best },
            );
        weights[i] += 1;
        fractions[i] = -1.0;
    }
    (outcomes, weights)
}

/// Vose's alias columns over `weights` (which sum to 2³²: [`COLUMNS`] columns of [`FULL`]
/// each), in integers, so that outcome i is drawn with probability exactly
/// `weights[i]`·2⁻³².
fn alias_columns(outcomes: &[Outcome; COLUMNS], mut weights: [u64; COLUMNS]) -> [u64; COLUMNS] {
    let mut columns = [0u64; COLUMNS];
    let column = |threshold: u64, below: usize, above: usize| {
        outcomes[below] | outcomes[above] << WIDTH | threshold << (2 * WIDTH)
    };
    // The outcomes below a column's weight, each paired with one at or above it, which gives
    // the column what it lacks.
    let mut done = [false; COLUMNS];
    for slot in &mut columns {
        let small = (0..COLUMNS).find(|&i| !done[i] && weights[i] < FULL);
        let large = (0..COLUMNS).find(|&i| !done[i] && weights[i] >= FULL);
        match (small, large) {
            (Some(s), Some(l)) => {
                *slot = column(weights[s], s, l);
                done[s] = true;
                weights[l] -= FULL - weights[s];
            }
            // The weights left sum to a whole column per column left: with no small one
            // left, the large ones are full; with a small one, there is a large one.
            (None, Some(l)) => {
                *slot = column(FULL, l, l);
                done[l] = true;
            }
            _ => {}
        }
    }
    columns
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Environment, GRIDWORLD};

    /// A rollout from the tables is the walk of the steps they draw: the same rewards summed
    /// in the same order, to the same bits, for even and odd step counts.
    #[test]
    fn table_rollouts_sum_the_steps_they_draw() {
        let tables = TwoStepRollouts::new(&GRIDWORLD);
        let start = Cell::new(0, 0);
        for steps in [1, 2, 3, 7, 50, 201] {
            for seed in 0..200 {
                let mut rng = crate::rng::seeded(seed);
                let got = tables.evaluate(&GRIDWORLD, &start, steps, 0.9, &mut rng.clone());
                let (mut total, mut discount, mut cell, mut left) = (0.0f32, 1.0f32, start, steps);
                'walk: while left >= 2 {
                    let x = rng.next_u64();
                    for half in [x as u32, (x >> 32) as u32] {
                        let two = tables.two_steps(&cell, half).unwrap();
                        for reward in two.rewards.into_iter().flatten() {
                            total += discount * reward;
                            discount *= 0.9;
                        }
                        cell = two.state;
                        left -= 2;
                        if two.rewards[1].is_none() || GRIDWORLD.is_terminal(&cell) || left < 2 {
                            break 'walk;
                        }
                    }
                }
                if left == 1 && !GRIDWORLD.is_terminal(&cell) {
                    let offset = GRIDWORLD.row_major(cell);
                    let arrival = GRIDWORLD.half_arrival(offset, rng.next_u64() as u32);
                    total += discount * GRIDWORLD.rewards_f32[usize::from(arrival >> 6)];
                }
                assert_eq!(got, Ok(total), "{steps} steps, seed {seed}");
            }
        }
    }
}
