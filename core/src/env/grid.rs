//! The grid engine shared by every grid world: a [`Layout`] (an ASCII map, slip
//! probabilities, rewards) compiled into a [`GridWorld`].

use super::{Environment, Step, StepError};
use crate::model::{Outcomes, TabularModel, Transition};
use crate::{fits_f32, rng};
use core::fmt;
use rand_core::RngCore;

mod two_step;
pub use two_step::{TwoStepRollouts, TwoSteps};

/// The largest number of cells a layout may have (rows × columns).
pub const MAX_CELLS: usize = 64;

/// Marks a cell that is not a state in the index tables.
const NO_STATE: u8 = u8::MAX;

/// A grid cell, `(row, col)` with row 0 at the top. It is the state of every grid world.
#[derive(Clone, Copy, Debug, Eq, PartialOrd, Ord)]
pub struct Cell {
    /// Row, 0 at the top.
    pub row: u8,
    /// Column, 0 at the left.
    pub col: u8,
}

impl Cell {
    /// The cell at `(row, col)`.
    pub const fn new(row: u8, col: u8) -> Self {
        Self { row, col }
    }
}

/// Both coordinates compared at once, as one 16-bit number: a search's lookup of the stored
/// outcome a step reached compares cells, and which one it reached is random, so a branch per
/// coordinate (what a derive compiles to) mispredicts twice as often.
impl PartialEq for Cell {
    #[inline]
    fn eq(&self, other: &Cell) -> bool {
        u16::from_ne_bytes([self.row, self.col]) == u16::from_ne_bytes([other.row, other.col])
    }
}

/// By hand because [`PartialEq`] is: row, then column, as a derive would hash them.
impl core::hash::Hash for Cell {
    fn hash<H: core::hash::Hasher>(&self, state: &mut H) {
        self.row.hash(state);
        self.col.hash(state);
    }
}

impl fmt::Display for Cell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.row, self.col)
    }
}

/// The four grid actions, in clockwise order (Gymnasium's CliffWalking order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Action {
    /// Row − 1.
    Up = 0,
    /// Column + 1.
    Right = 1,
    /// Row + 1.
    Down = 2,
    /// Column − 1.
    Left = 3,
}

impl Action {
    /// All four, by index.
    pub const ALL: [Action; 4] = [Action::Up, Action::Right, Action::Down, Action::Left];

    /// The action with index `index`, if it is one.
    pub const fn from_index(index: usize) -> Option<Action> {
        if index < 4 {
            Some(Self::ALL[index])
        } else {
            None
        }
    }

    /// Lower-case name: `"up"`, `"right"`, `"down"`, `"left"`.
    pub const fn name(self) -> &'static str {
        match self {
            Action::Up => "up",
            Action::Right => "right",
            Action::Down => "down",
            Action::Left => "left",
        }
    }

    /// An arrow for drawing policies: ↑ → ↓ ←.
    pub const fn arrow(self) -> char {
        match self {
            Action::Up => '↑',
            Action::Right => '→',
            Action::Down => '↓',
            Action::Left => '←',
        }
    }

    /// Turning 90° clockwise from the intended direction.
    pub const fn veer_right(self) -> Action {
        Self::ALL[(self as usize + 1) % 4]
    }

    /// Turning 90° counter-clockwise from the intended direction.
    pub const fn veer_left(self) -> Action {
        Self::ALL[(self as usize + 3) % 4]
    }
}

/// What a map cell is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CellKind {
    /// An ordinary cell (`.`, or `S` for the start). Entering it pays [`Rewards::step`].
    Open,
    /// An obstacle or wall (`#`): moves into it leave the agent in place.
    Wall,
    /// The goal (`G`): entering it pays [`Rewards::goal`] and ends the episode.
    Goal,
    /// Water or a monster (`W`, `M`): entering it pays [`Rewards::hazard`]; not terminal.
    Hazard,
    /// A cliff (`C`): entering it pays [`Rewards::cliff`], then [`CliffRule`] applies.
    Cliff,
}

impl CellKind {
    const fn from_glyph(glyph: u8) -> Option<CellKind> {
        match glyph {
            b'.' | b'S' => Some(CellKind::Open),
            b'#' => Some(CellKind::Wall),
            b'G' => Some(CellKind::Goal),
            b'W' | b'M' => Some(CellKind::Hazard),
            b'C' => Some(CellKind::Cliff),
            _ => None,
        }
    }
}

/// How a chosen move comes out. The four probabilities must be non-negative and sum to 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slip {
    /// The agent moves as intended.
    pub intended: f64,
    /// The agent moves 90° clockwise of the intended direction.
    pub veer_right: f64,
    /// The agent moves 90° counter-clockwise of the intended direction.
    pub veer_left: f64,
    /// The agent does not move (and is paid for the cell it stays in).
    pub stay: f64,
}

impl Slip {
    /// Moves always go as intended.
    pub const DETERMINISTIC: Slip = Slip {
        intended: 1.0,
        veer_right: 0.0,
        veer_left: 0.0,
        stay: 0.0,
    };

    /// The probabilities by slip outcome: 0 intended, 1 veer right, 2 veer left, 3 stay (the
    /// order of [`MOVES`] and of a step's thresholds).
    const fn by_outcome(&self) -> [f64; 4] {
        [self.intended, self.veer_right, self.veer_left, self.stay]
    }
}

/// The reward for entering each kind of cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rewards {
    /// Entering an open cell (including staying in one).
    pub step: f64,
    /// Entering the goal.
    pub goal: f64,
    /// Entering (or staying in) a hazard cell.
    pub hazard: f64,
    /// Entering a cliff cell.
    pub cliff: f64,
}

/// What happens after entering a cliff cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CliffRule {
    /// The agent is put back on the start cell; the episode goes on (Sutton & Barto, Gymnasium).
    BackToStart,
    /// The cliff cell is terminal.
    EndsEpisode,
}

/// Where episodes start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartRule {
    /// Always on the layout's `S` cell.
    Fixed,
    /// Uniformly over every non-terminal state (the study's training starts for Cliff Walking).
    Uniform,
}

/// A grid world's definition, compiled by [`GridWorld::new`].
///
/// `map` is one line per row, one glyph per cell: `.` open, `S` start (open), `#` wall,
/// `G` goal, `W` water and `M` monster (hazards), `C` cliff.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The ASCII map, rows separated by `\n`.
    pub map: &'static str,
    /// How moves come out.
    pub slip: Slip,
    /// Rewards by the kind of cell entered.
    pub rewards: Rewards,
    /// What the cliff does.
    pub cliff: CliffRule,
    /// Where episodes start.
    pub start: StartRule,
    /// Episode length after which [`crate::env::Episode`] truncates.
    pub time_limit: u32,
}

/// Why a [`Layout`] was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// The map has no cells.
    Empty,
    /// The row with this index has a different length from the first.
    RaggedRow(usize),
    /// More than [`MAX_CELLS`] cells.
    TooLarge,
    /// A glyph that is not one of `. S # G W M C`.
    UnknownGlyph(u8),
    /// The map has no `S`, or more than one.
    StartCount(usize),
    /// The slip probabilities are negative, not finite, or do not sum to 1 (within 1e-12).
    Slip,
    /// A reward is not finite, or too large for `f32` (the search's statistics hold rewards
    /// in `f32`: [`Environment::step_f32`](crate::env::Environment::step_f32)).
    Reward,
}

impl fmt::Display for LayoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Empty => f.write_str("the map has no cells"),
            Self::RaggedRow(row) => write!(f, "map row {row} differs in length from row 0"),
            Self::TooLarge => write!(f, "the map has more than {MAX_CELLS} cells"),
            Self::UnknownGlyph(g) => {
                write!(
                    f,
                    "unknown map glyph {:?}: allowed are . S # G W M C",
                    g as char
                )
            }
            Self::StartCount(n) => {
                write!(f, "the map has {n} start cells 'S': it needs exactly one")
            }
            Self::Slip => f.write_str("slip probabilities must be non-negative and sum to 1"),
            Self::Reward => f.write_str("rewards must be finite, within f32's range"),
        }
    }
}

impl core::error::Error for LayoutError {}

/// A grid world compiled from a [`Layout`]: the generative model and the exact tabular model.
///
/// States are the cells that are not walls — and not cliffs, unless the cliff ends the episode.
/// They are indexed row-major from 0 in [`TabularModel`].
///
/// ```
/// use tinyrl::env::{Cell, Environment, GRIDWORLD};
/// use tinyrl::model::TabularModel;
/// assert_eq!(GRIDWORLD.num_states(), 23);
/// let mut rng = tinyrl::rng::seeded(0);
/// let step = GRIDWORLD.step(&Cell::new(0, 0), 1, &mut rng).unwrap();
/// assert!(step.state.row <= 1 && step.state.col <= 1);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridWorld {
    layout: Layout,
    rows: u8,
    cols: u8,
    kinds: [CellKind; MAX_CELLS],
    glyphs: [u8; MAX_CELLS],
    state_of_cell: [u8; MAX_CELLS],
    cell_of_state: [u8; MAX_CELLS],
    num_states: u8,
    num_starts: u8,
    start: Cell,
    /// `arrivals[offset][m]`: the [`Arrival`] of move `m` from the cell at `offset` — up,
    /// right, down, left (after bumps into walls and edges) for `m` 0–3, staying put for 4
    /// and for the padding 5–7, which lets an index masked to 3 bits go unchecked. A step is
    /// then one lookup, and a rollout's next offset depends on one load.
    arrivals: [[Arrival; 8]; MAX_CELLS],
    /// Bit `offset` is set when the cell there is a state.
    states: u64,
    /// Bit `offset` is set when the cell there is a terminal state: arriving there ends the
    /// episode (a cliff that sends the agent back lands on the start, which is not terminal).
    terminals: u64,
    /// The cell at each offset (saves a division per step).
    cells: [Cell; MAX_CELLS],
    /// Cumulative slip probabilities in the order intended, veer right, veer left, as
    /// thresholds on the 53 random bits of a uniform draw: u = x·2⁻⁵³ ≥ c exactly when
    /// x ≥ ⌈c·2⁵³⌉, so comparing integers picks the same outcome without the float. From the
    /// last outcome with a positive probability on they are `u64::MAX`, which no draw
    /// reaches: rounding never picks past that outcome, and the count of thresholds at or
    /// below a draw is the slip outcome.
    thresholds: [u64; 3],
    /// The same thresholds on 30 random bits, ⌈c·2³⁰⌉ (`u32::MAX` where `thresholds` is
    /// `u64::MAX`), for the rollout, which takes two steps from one 64-bit draw: x ≥ ⌈c·2³⁰⌉
    /// exactly when x·2²³ ≥ ⌈c·2⁵³⌉, so each outcome's probability is off by less than 2⁻³⁰.
    half_thresholds: [u32; 3],
    /// The rewards (step, goal, hazard, cliff) rounded to `f32`, for the search's steps.
    rewards_f32: [f32; 4],
    /// Whether a move draws its slip (the intended move has probability below 1), decided
    /// once: a comparison of `f64` in every step is a software routine on a Cortex-M4F.
    slips: bool,
}

/// What a move arrives at, in one byte: the offset where the agent ends up (the low 6 bits;
/// the start after a cliff that sends it back) and which reward it is paid (the high 2 bits:
/// step, goal, hazard, cliff). Whether the episode ends is a property of the landing cell
/// ([`GridWorld::terminals`]).
type Arrival = u8;

/// The move (an index into a row of [`GridWorld::arrivals`]) of slip outcome `slip`
/// (0 intended, 1 veer right, 2 veer left, 3 stay) of action `a`, at index `a·4 + slip`:
/// a quarter turn clockwise per veer right, three per veer left, 4 for staying.
const MOVES: [u8; 16] = {
    let mut moves = [4u8; 16];
    let mut a = 0;
    while a < 4 {
        moves[a * 4] = a as u8;
        moves[a * 4 + 1] = ((a + 1) % 4) as u8;
        moves[a * 4 + 2] = ((a + 3) % 4) as u8;
        a += 1;
    }
    moves
};

/// ⌈c·2⁵³⌉ for 0 ≤ c (saturating): the least 53-bit integer x with x·2⁻⁵³ ≥ c, the
/// threshold [`rng::uniform_f64`]'s draw is compared against. Multiplying by 2⁵³ is exact.
const fn ceil_53(c: f64) -> u64 {
    let scaled = c * (1u64 << 53) as f64;
    let whole = scaled as u64;
    if (whole as f64) < scaled {
        whole + 1
    } else {
        whole
    }
}

impl GridWorld {
    /// Compiles `layout`. Usable in `const` context, so a built-in world costs nothing at run time.
    ///
    /// # Errors
    ///
    /// A [`LayoutError`] naming what is wrong with the layout.
    ///
    /// ```
    /// use tinyrl::env::{CliffRule, GridWorld, Layout, LayoutError, Rewards, Slip, StartRule};
    /// let corridor = Layout {
    ///     map: "S..G",
    ///     slip: Slip::DETERMINISTIC,
    ///     rewards: Rewards { step: -1.0, goal: 0.0, hazard: 0.0, cliff: 0.0 },
    ///     cliff: CliffRule::BackToStart,
    ///     start: StartRule::Fixed,
    ///     time_limit: 100,
    /// };
    /// let world = GridWorld::new(corridor).unwrap();
    /// assert_eq!((world.rows(), world.cols()), (1, 4));
    /// assert!(GridWorld::new(Layout { map: "..G", ..corridor }).is_err()); // no start
    /// let huge = Rewards { goal: 1e39, ..corridor.rewards }; // infinite as an `f32`
    /// assert_eq!(GridWorld::new(Layout { rewards: huge, ..corridor }), Err(LayoutError::Reward));
    /// ```
    pub const fn new(layout: Layout) -> Result<GridWorld, LayoutError> {
        let bytes = layout.map.as_bytes();
        let mut kinds = [CellKind::Wall; MAX_CELLS];
        let mut glyphs = [b'#'; MAX_CELLS];
        let (mut rows, mut cols, mut col, mut cells) = (0usize, 0usize, 0usize, 0usize);
        let (mut starts, mut start) = (0usize, 0usize);
        let mut i = 0;
        while i <= bytes.len() {
            let end_of_row = i == bytes.len() || bytes[i] == b'\n';
            if end_of_row {
                if col > 0 {
                    if rows == 0 {
                        cols = col;
                    } else if col != cols {
                        return Err(LayoutError::RaggedRow(rows));
                    }
                    rows += 1;
                }
                col = 0;
            } else if bytes[i] != b' ' && bytes[i] != b'\r' && bytes[i] != b'\t' {
                let glyph = bytes[i];
                let Some(kind) = CellKind::from_glyph(glyph) else {
                    return Err(LayoutError::UnknownGlyph(glyph));
                };
                if cells == MAX_CELLS {
                    return Err(LayoutError::TooLarge);
                }
                if glyph == b'S' {
                    starts += 1;
                    start = cells;
                }
                kinds[cells] = kind;
                glyphs[cells] = glyph;
                cells += 1;
                col += 1;
            }
            i += 1;
        }
        if cells == 0 {
            return Err(LayoutError::Empty);
        }
        if starts != 1 {
            return Err(LayoutError::StartCount(starts));
        }
        let probabilities = layout.slip.by_outcome();
        let mut sum = 0.0;
        let mut k = 0;
        while k < 4 {
            if !(probabilities[k] >= 0.0 && probabilities[k] <= 1.0) {
                return Err(LayoutError::Slip);
            }
            sum += probabilities[k];
            k += 1;
        }
        if !(sum - 1.0 <= 1e-12 && 1.0 - sum <= 1e-12) {
            return Err(LayoutError::Slip);
        }
        let r = layout.rewards;
        if !(fits_f32(r.step) && fits_f32(r.goal) && fits_f32(r.hazard) && fits_f32(r.cliff)) {
            return Err(LayoutError::Reward);
        }
        // Index the states: non-terminal ones first would change the row-major order users
        // expect, so keep row-major and count the non-terminal ones for uniform starts.
        let mut state_of_cell = [NO_STATE; MAX_CELLS];
        let mut cell_of_state = [0u8; MAX_CELLS];
        let (mut num_states, mut num_starts) = (0usize, 0usize);
        let mut c = 0;
        while c < cells {
            let is_state = match kinds[c] {
                CellKind::Wall => false,
                CellKind::Cliff => matches!(layout.cliff, CliffRule::EndsEpisode),
                _ => true,
            };
            if is_state {
                state_of_cell[c] = num_states as u8;
                cell_of_state[num_states] = c as u8;
                num_states += 1;
                if !matches!(kinds[c], CellKind::Goal | CellKind::Cliff) {
                    num_starts += 1;
                }
            }
            c += 1;
        }
        // What entering each cell does: (landing offset, reward index), as in `Arrival`.
        let mut entering = [0u8; MAX_CELLS];
        let (mut states, mut terminals) = (0u64, 0u64);
        let mut c = 0;
        while c < cells {
            let (landing, reward) = match kinds[c] {
                CellKind::Goal => (c, 1),
                CellKind::Hazard => (c, 2),
                CellKind::Cliff => match layout.cliff {
                    CliffRule::BackToStart => (start, 3),
                    CliffRule::EndsEpisode => (c, 3),
                },
                _ => (c, 0),
            };
            entering[c] = landing as u8 | reward << 6;
            if state_of_cell[c] != NO_STATE {
                states |= 1 << c;
                if matches!(kinds[c], CellKind::Goal | CellKind::Cliff) {
                    terminals |= 1 << c;
                }
            }
            c += 1;
        }
        let mut cells_at = [Cell::new(0, 0); MAX_CELLS];
        let mut arrivals = [[0u8; 8]; MAX_CELLS];
        let mut c = 0;
        while c < cells {
            let (row, col) = (c / cols, c % cols);
            cells_at[c] = Cell::new(row as u8, col as u8);
            arrivals[c] = [entering[c]; 8];
            // Up, right, down, left; off the grid or into a wall stays in place.
            let targets = [
                if row > 0 { c - cols } else { c },
                if col + 1 < cols { c + 1 } else { c },
                if row + 1 < rows { c + cols } else { c },
                if col > 0 { c - 1 } else { c },
            ];
            let mut d = 0;
            while d < 4 {
                let t = targets[d];
                if !matches!(kinds[t], CellKind::Wall) {
                    arrivals[c][d] = entering[t];
                }
                d += 1;
            }
            c += 1;
        }
        let mut last_slip = 0;
        let mut k = 0;
        while k < 4 {
            if probabilities[k] > 0.0 {
                last_slip = k;
            }
            k += 1;
        }
        let (mut thresholds, mut half_thresholds) = ([u64::MAX; 3], [u32::MAX; 3]);
        let mut total = 0.0;
        let mut k = 0;
        while k < last_slip {
            total += probabilities[k];
            thresholds[k] = ceil_53(total);
            // ⌈⌈c·2⁵³⌉ / 2²³⌉ = ⌈c·2³⁰⌉, at most 2³⁰.
            half_thresholds[k] = thresholds[k].div_ceil(1 << 23) as u32;
            k += 1;
        }
        Ok(GridWorld {
            layout,
            rows: rows as u8,
            cols: cols as u8,
            kinds,
            glyphs,
            state_of_cell,
            cell_of_state,
            num_states: num_states as u8,
            num_starts: num_starts as u8,
            start: Cell::new((start / cols) as u8, (start % cols) as u8),
            arrivals,
            states,
            terminals,
            cells: cells_at,
            thresholds,
            half_thresholds,
            rewards_f32: [
                r.step as f32,
                r.goal as f32,
                r.hazard as f32,
                r.cliff as f32,
            ],
            slips: layout.slip.intended < 1.0,
        })
    }

    /// The layout this world was compiled from.
    pub const fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Number of rows.
    pub const fn rows(&self) -> u8 {
        self.rows
    }

    /// Number of columns.
    pub const fn cols(&self) -> u8 {
        self.cols
    }

    /// The `S` cell.
    pub const fn start_cell(&self) -> Cell {
        self.start
    }

    /// The same world with episodes starting by `rule`.
    ///
    /// ```
    /// use tinyrl::env::{Environment, StartRule, CLIFF_WALKING};
    /// let training = CLIFF_WALKING.with_start(StartRule::Uniform);
    /// let mut rng = tinyrl::rng::seeded(2);
    /// let cell = training.initial_state(&mut rng);
    /// assert!(!training.is_terminal(&cell));
    /// ```
    pub const fn with_start(mut self, rule: StartRule) -> GridWorld {
        self.layout.start = rule;
        self
    }

    /// What the cell is, or `None` off the grid.
    pub const fn kind(&self, cell: Cell) -> Option<CellKind> {
        match self.cell_offset(cell) {
            Some(i) => Some(self.kinds[i]),
            None => None,
        }
    }

    /// The map glyph of the cell (`S`, `.`, `#`, `G`, `W`, `M`, `C`), or `None` off the grid.
    pub const fn glyph(&self, cell: Cell) -> Option<char> {
        match self.cell_offset(cell) {
            Some(i) => Some(self.glyphs[i] as char),
            None => None,
        }
    }

    /// The state index of `cell`, or `None` if it is off the grid or not a state.
    pub const fn index_of(&self, cell: Cell) -> Option<usize> {
        match self.cell_offset(cell) {
            Some(i) if self.state_of_cell[i] != NO_STATE => Some(self.state_of_cell[i] as usize),
            _ => None,
        }
    }

    /// The cell of state `index`, or `None` if there is no such state.
    pub const fn cell_of(&self, index: usize) -> Option<Cell> {
        if index >= self.num_states as usize {
            return None;
        }
        let offset = self.cell_of_state[index] as usize;
        Some(Cell::new(
            (offset / self.cols as usize) as u8,
            (offset % self.cols as usize) as u8,
        ))
    }

    #[inline(always)]
    const fn cell_offset(&self, cell: Cell) -> Option<usize> {
        if cell.row < self.rows && cell.col < self.cols {
            Some(self.row_major(cell))
        } else {
            None
        }
    }

    /// `cell`'s row-major position, unchecked: an offset only for a cell on the grid (the
    /// tables mask every offset they are given, so any other cell still indexes in bounds).
    #[inline(always)]
    const fn row_major(&self, cell: Cell) -> usize {
        cell.row as usize * self.cols as usize + cell.col as usize
    }

    /// The offset of `cell` if it is a state from which a step may be taken.
    #[inline(always)]
    fn steppable(&self, cell: Cell) -> Result<usize, StepError> {
        let offset = self.cell_offset(cell).ok_or(StepError::InvalidState)?;
        if self.states >> offset & 1 == 0 {
            return Err(StepError::InvalidState);
        }
        if self.is_terminal_offset(offset) {
            return Err(StepError::TerminalState);
        }
        Ok(offset)
    }

    /// Whether the cell at `offset` (below [`MAX_CELLS`]) is a terminal state.
    #[inline(always)]
    fn is_terminal_offset(&self, offset: usize) -> bool {
        self.terminals >> (offset % MAX_CELLS) & 1 != 0
    }

    /// Where slip outcome `slip` (0 intended, 1 veer right, 2 veer left, 3 stay) of `action`
    /// arrives from the cell at `offset`. Written without a branch on `slip`, which is random.
    /// The masks change no index in range (offsets are below [`MAX_CELLS`], a power of two,
    /// and moves below 8); they let the lookups go without a bounds check.
    #[inline(always)]
    fn arrival(&self, offset: usize, action: usize, slip: usize) -> Arrival {
        let step = usize::from(MOVES[(action * 4 + slip) % 16]);
        self.arrivals[offset % MAX_CELLS][step % 8]
    }

    /// The step of `arrival`: where the agent ends up, the reward from `rewards` (step, goal,
    /// hazard, cliff: the layout's in `f64`, or their `f32` roundings for the search), and
    /// whether that ends the episode.
    #[inline(always)]
    fn arrive<T: Copy>(&self, arrival: Arrival, rewards: &[T; 4]) -> Step<Cell, T> {
        let landing = usize::from(arrival) % MAX_CELLS;
        Step {
            state: self.cells[landing],
            reward: rewards[usize::from(arrival >> 6)],
            terminated: self.is_terminal_offset(landing),
        }
    }

    /// The layout's rewards in the order [`GridWorld::arrive`] takes them.
    const fn rewards(&self) -> [f64; 4] {
        let r = &self.layout.rewards;
        [r.step, r.goal, r.hazard, r.cliff]
    }

    /// Where `action` in `state` arrives, drawing the slip (one `u64`) when the layout is
    /// random.
    #[inline(always)]
    fn move_from<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        action: usize,
        rng: &mut R,
    ) -> Result<Arrival, StepError> {
        if action >= 4 {
            return Err(StepError::InvalidAction { action, actions: 4 });
        }
        Ok(self.move_at(self.steppable(*state)?, action, rng))
    }

    /// Where `action` (below 4) arrives from the cell at `offset`, drawing the slip as
    /// [`GridWorld::move_from`] does.
    #[inline(always)]
    fn move_at<R: RngCore + ?Sized>(&self, offset: usize, action: usize, rng: &mut R) -> Arrival {
        let slip = if self.slips {
            self.slip(rng.next_u64() >> 11)
        } else {
            0
        };
        self.arrival(offset, action, slip)
    }

    /// Where a uniformly random action arrives from the cell at `offset`, given one 64-bit
    /// draw `x` for both the action and the slip. Its lowest 2 bits are the action (uniform
    /// over the 4, exactly) and its highest 53 the slip's uniform draw, as in
    /// [`Environment::step`]. The two bit ranges are disjoint, so action and slip are
    /// independent and each has exactly the distribution it has when drawn alone. A
    /// deterministic layout's thresholds are all `u64::MAX`: its slip is always 0.
    #[inline(always)]
    fn random_arrival(&self, offset: usize, x: u64) -> Arrival {
        self.arrival(offset, (x & 3) as usize, self.slip(x >> 11))
    }

    /// Where a uniformly random action arrives from the cell at `offset`, given 32 random bits
    /// `x`: the action in the lowest 2, as in [`GridWorld::random_arrival`], and the slip from
    /// the other 30, on [`GridWorld::half_thresholds`] — the step `random_arrival` takes from
    /// the draw `(x >> 2) << 34 | (x & 3)`.
    #[inline(always)]
    fn half_arrival(&self, offset: usize, x: u32) -> Arrival {
        let slip = self
            .half_thresholds
            .iter()
            .filter(|&&t| x >> 2 >= t)
            .count();
        self.arrival(offset, (x & 3) as usize, slip)
    }

    /// Which slip outcome the 53 random bits `x` of a uniform draw pick: the first whose
    /// cumulative probability exceeds u = x·2⁻⁵³. Counting the thresholds at or below `x`,
    /// rather than looping until one exceeds it, leaves no branch on `x` for a random walk to
    /// mispredict.
    #[inline(always)]
    fn slip(&self, x: u64) -> usize {
        self.thresholds.iter().filter(|&&t| x >= t).count()
    }

    /// Calls `each(probability, step)` for every slip outcome of `action` in `cell` with a
    /// positive probability (two slips may reach the same step: each is reported). Whether
    /// the outcomes could be listed, as [`crate::mcts::OutcomeModel`] answers: a terminal
    /// cell has none (`true`), an invalid cell or action cannot be listed (`false`). It is
    /// the grid's [`crate::mcts::OutcomeModel::outcomes`], which a Bellman backup may call in
    /// its inner loop, so it builds no [`Outcomes`] list.
    pub(crate) fn each_slip(
        &self,
        cell: Cell,
        action: usize,
        mut each: impl FnMut(f64, Step<Cell>),
    ) -> bool {
        if action >= 4 {
            return false;
        }
        let offset = match self.steppable(cell) {
            Ok(offset) => offset,
            Err(e) => return e == StepError::TerminalState,
        };
        let rewards = self.rewards();
        for (slip, p) in self.layout.slip.by_outcome().into_iter().enumerate() {
            if p > 0.0 {
                each(p, self.arrive(self.arrival(offset, action, slip), &rewards));
            }
        }
        true
    }

    /// Each action's Bellman sums over its slip outcomes, as
    /// [`crate::mcts::OutcomeModel::bellman_sums`] describes them: the same terms added in the
    /// order [`GridWorld::each_slip`] lists them, but with each of the five moves' `r + γ·v`
    /// computed once (the sixteen outcomes reach at most five cells), so that a backup looks
    /// up five values, not sixteen.
    pub(crate) fn slip_sums(
        &self,
        cell: Cell,
        gamma: f32,
        mut value: impl FnMut(&Cell) -> Option<f32>,
        out: &mut [Option<(f32, f32)>],
    ) {
        let offset = match self.steppable(cell) {
            Ok(offset) => offset,
            Err(e) => {
                // A terminal cell has no outcomes to add; an invalid one cannot list them.
                let none = (e == StepError::TerminalState).then_some((0.0, 0.0));
                for (action, sums) in out.iter_mut().enumerate() {
                    *sums = none.filter(|_| action < 4);
                }
                return;
            }
        };
        // Each move's `r + γ·v` and weight 1 if its value is known, else 0 and 0 (the padding
        // 5–7 too, so that a masked index needs no bounds check); staying is looked up only
        // when it can happen.
        let mut moves = [(0.0f32, 0.0f32); 8];
        let stays = self.layout.slip.stay > 0.0;
        for (m, term) in moves.iter_mut().enumerate().take(if stays { 5 } else { 4 }) {
            let step = self.arrive(self.arrivals[offset % MAX_CELLS][m], &self.rewards_f32);
            let v = if step.terminated {
                Some(0.0)
            } else {
                value(&step.state)
            };
            if let Some(v) = v {
                *term = (step.reward + gamma * v, 1.0);
            }
        }
        // Slip by slip, each action's sums: a known outcome adds `p·(r + γ·v)` and `p`, as in
        // the default; an unknown one adds 0·0 and p·0, +0.0, which leaves a sum that started
        // at +0.0 (and so is never −0.0) as it was: no branch on what is known.
        let mut sums = [(0.0f32, 0.0f32); 4];
        for (slip, p) in self.layout.slip.by_outcome().into_iter().enumerate() {
            if p > 0.0 {
                let p = p as f32;
                for (action, sums) in sums.iter_mut().enumerate() {
                    let (term, known) = moves[usize::from(MOVES[(action * 4 + slip) % 16]) % 8];
                    let w = p * known;
                    *sums = (sums.0 + w * term, sums.1 + w);
                }
            }
        }
        for (action, out) in out.iter_mut().enumerate() {
            *out = sums.get(action).copied();
        }
    }

    fn state_is_terminal(&self, cell: Cell) -> bool {
        matches!(self.kind(cell), Some(CellKind::Goal | CellKind::Cliff))
    }
}

impl Environment for GridWorld {
    type State = Cell;

    fn num_actions(&self) -> usize {
        4
    }

    fn initial_state<R: RngCore + ?Sized>(&self, rng: &mut R) -> Cell {
        match self.layout.start {
            StartRule::Fixed => self.start,
            StartRule::Uniform => {
                let k = rng::below(rng, u32::from(self.num_starts)) as usize;
                (0..self.num_states as usize)
                    .filter_map(|i| self.cell_of(i))
                    .filter(|&cell| !self.state_is_terminal(cell))
                    .nth(k)
                    .unwrap_or(self.start)
            }
        }
    }

    fn is_terminal(&self, state: &Cell) -> bool {
        self.index_of(*state).is_some() && self.state_is_terminal(*state)
    }

    /// Draws one `u64` when the move is random; none when the layout is deterministic.
    fn step<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        action: usize,
        rng: &mut R,
    ) -> Result<Step<Cell>, StepError> {
        Ok(self.arrive(self.move_from(state, action, rng)?, &self.rewards()))
    }

    fn time_limit(&self) -> u32 {
        self.layout.time_limit
    }

    /// One 64-bit draw for both the action and the slip, with exactly the joint distribution
    /// of drawing them one after the other.
    fn random_step<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        rng: &mut R,
    ) -> Result<Step<Cell>, StepError> {
        let offset = self.steppable(*state)?;
        Ok(self.arrive(self.random_arrival(offset, rng.next_u64()), &self.rewards()))
    }

    /// The rewards rounded to `f32` once, when the world was compiled.
    #[inline]
    fn step_f32<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        action: usize,
        rng: &mut R,
    ) -> Result<Step<Cell, f32>, StepError> {
        self.step_f32_from(state, action, false, rng)
    }

    /// A reached cell is a state on the grid and not terminal: its offset needs no check.
    #[inline]
    fn step_f32_from<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        action: usize,
        reached: bool,
        rng: &mut R,
    ) -> Result<Step<Cell, f32>, StepError> {
        if action >= 4 {
            return Err(StepError::InvalidAction { action, actions: 4 });
        }
        let offset = if reached {
            self.row_major(*state)
        } else {
            self.steppable(*state)?
        };
        Ok(self.arrive(self.move_at(offset, action, rng), &self.rewards_f32))
    }

    /// The default walk, on cell offsets and the precomputed tables, with two steps from each
    /// 64-bit draw (its low half first; the other half of the last one is left unused): each
    /// step is the one `random_step` takes from the draw `(h >> 2) << 34 | (h & 3)` for its
    /// half `h` (see `half_arrival`), three comparisons, two lookups and two
    /// `f32` operations, and half a draw. The action is exactly uniform; a slip outcome's
    /// probability is off by less than 2⁻³⁰.
    fn random_return<R: RngCore + ?Sized>(
        &self,
        state: &Cell,
        steps: u32,
        gamma: f32,
        rng: &mut R,
    ) -> Result<f32, StepError> {
        if steps == 0 || self.is_terminal(state) {
            return Ok(0.0);
        }
        // Masked where it starts too, so that the masks in the loop are known to be no-ops.
        let mut offset = self.steppable(*state)? % MAX_CELLS;
        let (mut total, mut discount, mut left) = (0.0, 1.0, steps);
        loop {
            let x = rng.next_u64();
            for half in [x as u32, (x >> 32) as u32] {
                let arrival = self.half_arrival(offset, half);
                total += discount * self.rewards_f32[usize::from(arrival >> 6)];
                offset = usize::from(arrival % MAX_CELLS as u8);
                left -= 1;
                if left == 0 || self.is_terminal_offset(offset) {
                    return Ok(total);
                }
                discount *= gamma;
            }
        }
    }
}

impl TabularModel for GridWorld {
    fn num_states(&self) -> usize {
        self.num_states as usize
    }

    fn num_actions(&self) -> usize {
        4
    }

    fn start_index(&self) -> usize {
        self.index_of(self.start).unwrap_or(0)
    }

    fn is_terminal_index(&self, state: usize) -> bool {
        self.cell_of(state)
            .is_some_and(|cell| self.state_is_terminal(cell))
    }

    /// Outcomes that lead to the same (next state, reward, termination) are merged, in the
    /// order intended, veer right, veer left, stay. A terminal state has none.
    fn transitions(&self, state: usize, action: usize) -> Result<Outcomes, StepError> {
        let cell = self.cell_of(state).ok_or(StepError::InvalidState)?;
        if action >= 4 {
            return Err(StepError::InvalidAction { action, actions: 4 });
        }
        let mut outcomes = Outcomes::new();
        let offset = match self.steppable(cell) {
            Ok(offset) => offset,
            Err(StepError::TerminalState) => return Ok(outcomes),
            Err(e) => return Err(e),
        };
        for (slip, p) in self.layout.slip.by_outcome().into_iter().enumerate() {
            if p <= 0.0 {
                continue;
            }
            let arrival = self.arrive(self.arrival(offset, action, slip), &self.rewards());
            let next = self.index_of(arrival.state).unwrap_or(state);
            let same = |t: &&mut Transition| {
                t.next == next && t.reward == arrival.reward && t.terminal == arrival.terminated
            };
            match outcomes.iter_mut().find(same) {
                Some(t) => t.probability += p,
                None => {
                    // At most four slips, and the buffer holds four.
                    let _ = outcomes.push(Transition {
                        probability: p,
                        next,
                        reward: arrival.reward,
                        terminal: arrival.terminated,
                    });
                }
            }
        }
        Ok(outcomes)
    }
}

impl fmt::Display for GridWorld {
    /// The map, one row per line.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for row in 0..self.rows {
            for col in 0..self.cols {
                let glyph = self.glyph(Cell::new(row, col)).unwrap_or('?');
                write!(f, "{glyph}")?;
            }
            if row + 1 < self.rows {
                writeln!(f)?;
            }
        }
        Ok(())
    }
}
