//! Binary features for the linear learners: one-hot states for the grid worlds and tile coding
//! for Acrobot.
//!
//! A feature vector here is always binary and sparse, so it is represented by the list of its
//! active indices, [`Active`] (at most [`MAX_ACTIVE`] of them). A linear function of it is the
//! sum of a few weights, and its gradient is 1 on those indices and 0 elsewhere — which is what
//! keeps a learner step cheap regardless of the table size.

use crate::env::{AcrobotState, Cell, GridWorld};
use crate::env::{MAX_VELOCITY_1, MAX_VELOCITY_2};
use crate::rng;
use core::f64::consts::PI;
use core::fmt;

/// The most features one state may activate (and so the most tilings a [`TileCoder`] has).
pub const MAX_ACTIVE: usize = 32;

/// The most tiles per dimension a [`TileShape`] may have (2¹⁶). With at most [`MAX_ACTIVE`]
/// tilings a dimension is then cut into at most 2²¹ steps, well inside the 2²⁴ that an `f32`
/// coordinate resolves, and coding stays in `u32` arithmetic, which a Cortex-M3 or M4 does in
/// hardware (64-bit division is a software routine there).
pub const MAX_TILES: u32 = 1 << 16;

/// The active feature indices of one state, in a fixed-capacity list. Indices may repeat (two
/// tilings hashed to one entry); the learners then count that entry twice, as the gradient of a
/// linear function with a feature value of 2 would.
pub type Active = heapless::Vec<u32, MAX_ACTIVE>;

/// A map from states to binary feature vectors, given by their active indices.
pub trait Features<S> {
    /// The length of the feature vector: every index in [`Features::active`] is below it.
    fn num_features(&self) -> usize;

    /// The active indices for `state`. Never panics; a state outside the coder's domain gets
    /// some valid (possibly empty) list.
    fn active(&self, state: &S) -> Active;
}

/// One-hot features over a grid world's states: state `i` activates index `i`.
///
/// Cells that are not states (walls, off the grid) activate nothing, so a linear function is 0
/// there and the softmax policy is uniform.
///
/// ```
/// use tinyrl::env::{Cell, GRIDWORLD};
/// use tinyrl::features::{Features, OneHot};
/// let one_hot = OneHot::new(&GRIDWORLD);
/// assert_eq!(one_hot.num_features(), 23);
/// assert_eq!(one_hot.active(&Cell::new(0, 1)).as_slice(), &[1]);
/// assert!(one_hot.active(&Cell::new(2, 2)).is_empty()); // an obstacle
/// ```
#[derive(Clone, Copy, Debug)]
pub struct OneHot<'g> {
    grid: &'g GridWorld,
}

impl<'g> OneHot<'g> {
    /// One-hot features for `grid`.
    pub const fn new(grid: &'g GridWorld) -> Self {
        Self { grid }
    }

    /// The grid the features are for.
    pub const fn grid(&self) -> &'g GridWorld {
        self.grid
    }
}

impl Features<Cell> for OneHot<'_> {
    fn num_features(&self) -> usize {
        crate::model::TabularModel::num_states(self.grid)
    }

    fn active(&self, cell: &Cell) -> Active {
        let mut active = Active::new();
        if let Some(i) = self.grid.index_of(*cell) {
            // Capacity is MAX_ACTIVE ≥ 1.
            let _ = active.push(i as u32);
        }
        active
    }
}

/// The velocity ranges (ω1, ω2) [`TileCoder::new`] spans: Acrobot's clip ranges ±4π and ±9π.
pub const CLIP_VELOCITY_SPAN: [f64; 2] = [MAX_VELOCITY_1, MAX_VELOCITY_2];

/// Narrower velocity ranges, ±2.5π for ω1 and ±5π for ω2 (about 60 % of the clip ranges),
/// which the learners' Acrobot defaults use ([`TileCoder::acrobot`]). Learned swing-ups stay
/// inside them in 99.9 % of their steps (|ω1| < 1.8π and |ω2| < 3π in 99 %); faster
/// velocities fall in the end tiles, so the clip ranges are still covered. Over the clip
/// ranges about half of each velocity dimension's tiles cover speeds that are seldom visited;
/// the narrower tiles gained AC(λ) about 3 points of evaluation return at no cost in speed or
/// memory.
pub const NARROW_VELOCITY_SPAN: [f64; 2] = [2.5 * PI, 5.0 * PI];

/// The shape of a tile coding: how many tilings, how many tiles per dimension, how large the
/// hashed table is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileShape {
    /// Number of offset tilings, 1 to [`MAX_ACTIVE`]: the number of active features per state.
    /// More tilings give finer resolution and smoother generalisation at the same tile width.
    pub tilings: u32,
    /// Tiles per dimension in each tiling (the tile width is the range divided by this), 1 to
    /// [`MAX_TILES`].
    pub tiles: u32,
    /// Entries of the table the tiles are hashed into: the length of the feature vector.
    /// It must be at least `tilings` (so one state's tiles can all be distinct).
    pub table_size: u32,
}

impl TileShape {
    /// The default for Acrobot: 8 tilings of 6 tiles per dimension (Sutton's 1996 Acrobot
    /// used 6 intervals per dimension) hashed into 65536 entries. The tilings cover about
    /// 8·7²·6² ≈ 14 000 tiles; a table of 16384 made many of them share weights, which cost
    /// AC(λ) about 2 points of evaluation return.
    pub const ACROBOT: TileShape = TileShape {
        tilings: 8,
        tiles: 6,
        table_size: 65536,
    };
}

/// Extra one-dimensional tilings of each velocity, on top of a [`TileCoder`]'s tilings of all
/// four dimensions: `tilings` tilings of ω1 alone and as many of ω2 alone, each of `tiles`
/// tiles over the coder's velocity span, hashed into the same table. They tell apart
/// velocities the 4-D tiles lump together, whatever the angles: REINFORCE's greedy policy on
/// Acrobot could settle into a small swing near rest under one constant torque, spanning less
/// than one tile offset of ω1 and ω2, so that all its phases shared features.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VelocityTiles {
    /// Tilings per velocity, at least 1; the coder then activates `2·tilings` more features.
    pub tilings: u32,
    /// Tiles in each of them, 1 to [`MAX_TILES`].
    pub tiles: u32,
}

impl VelocityTiles {
    /// REINFORCE's default on Acrobot ([`TileCoder::acrobot_reinforce`]): 2 tilings × 24
    /// tiles of each velocity, a tile 1/4 as wide as the 4-D tiles'.
    pub const ACROBOT: VelocityTiles = VelocityTiles {
        tilings: 2,
        tiles: 24,
    };
}

/// Why a [`TileShape`] or a velocity span was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TileError {
    /// There must be at least one tiling.
    ZeroTilings,
    /// At most [`MAX_ACTIVE`] tilings.
    TooManyTilings(u32),
    /// There must be at least one tile per dimension.
    ZeroTiles,
    /// At most [`MAX_TILES`] tiles per dimension.
    TooManyTiles(u32),
    /// The table needs at least one entry per tiling.
    TableTooSmall {
        /// Entries asked for.
        table_size: u32,
        /// Tilings asked for.
        tilings: u32,
    },
    /// A velocity span must be positive and finite.
    VelocitySpan(f64),
    /// The 4-D tilings and the two velocities' [`VelocityTiles`] together may activate at most
    /// [`MAX_ACTIVE`] features.
    TooManyActive {
        /// Tilings of the four dimensions.
        tilings: u32,
        /// Tilings of each velocity.
        velocity_tilings: u32,
    },
}

impl fmt::Display for TileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::ZeroTilings => f.write_str("tilings 0 is not allowed: it must be at least 1"),
            Self::TooManyTilings(n) => {
                write!(f, "tilings {n} is not allowed: at most {MAX_ACTIVE}")
            }
            Self::ZeroTiles => f.write_str("tiles 0 is not allowed: it must be at least 1"),
            Self::TooManyTiles(n) => write!(f, "tiles {n} is not allowed: at most {MAX_TILES}"),
            Self::TableTooSmall {
                table_size,
                tilings,
            } => write!(
                f,
                "table size {table_size} is too small for {tilings} tilings: it must be at least {tilings}"
            ),
            Self::VelocitySpan(v) => write!(
                f,
                "velocity span {v} is not allowed: it must be positive and finite"
            ),
            Self::TooManyActive {
                tilings,
                velocity_tilings,
            } => write!(
                f,
                "{tilings} tilings and 2 x {velocity_tilings} velocity tilings are too many: at \
                 most {MAX_ACTIVE} active features"
            ),
        }
    }
}

impl core::error::Error for TileError {}

/// `span` rounded to `f32`.
const fn to_f32(span: [f64; 2]) -> [f32; 2] {
    [span[0] as f32, span[1] as f32]
}

/// A tile coder in the spirit of Sutton's `tiles3`: several tilings of the unit cube, each
/// displaced by its own asymmetric offset (tiling `t` is shifted by `t·(1, 3, 5, 7, …)/tilings`
/// of a tile width), with per-dimension wrap-around, and each active tile hashed
/// deterministically (no random state) into a table of fixed size.
///
/// [`TileCoder::code`] tiles any point given in units of its dimension's range; as
/// [`Features<AcrobotState>`] it tiles (θ1, θ2, ω1, ω2) with the angles wrapping over
/// [−π, π] and the velocities over their clip ranges [−4π, 4π] and [−9π, 9π], or over the
/// narrower ranges of [`TileCoder::with_velocity_span`] (faster velocities in the end tiles).
///
/// ```
/// use tinyrl::env::AcrobotState;
/// use tinyrl::features::{Features, TileCoder, TileShape};
/// let coder = TileCoder::new(TileShape { tilings: 8, tiles: 6, table_size: 4096 })?;
/// let x = coder.active(&AcrobotState { theta1: 0.1, theta2: -0.2, omega1: 0.0, omega2: 1.0 });
/// assert_eq!(x.len(), 8);
/// assert!(x.iter().all(|&i| i < 4096));
/// // Any input stays inside the table.
/// let wild = coder.active(&AcrobotState { theta1: f64::NAN, theta2: 1e300, omega1: f64::INFINITY, omega2: -7.0 });
/// assert!(wild.iter().all(|&i| i < 4096));
/// # Ok::<(), tinyrl::features::TileError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileCoder {
    shape: TileShape,
    /// Half-widths of the ω1 and ω2 ranges the tiles span.
    velocity_span: [f64; 2],
    /// The same, rounded to `f32` once, for [`Features::active`]'s scaling.
    span_f32: [f32; 2],
    /// Extra 1-D tilings of ω1 and of ω2, if any.
    velocity_tiles: Option<VelocityTiles>,
}

impl TileCoder {
    /// A tile coder of the given shape.
    ///
    /// # Errors
    ///
    /// [`TileError`] for zero or more than [`MAX_ACTIVE`] tilings, zero or more than
    /// [`MAX_TILES`] tiles, or a table smaller than the number of tilings.
    pub const fn new(shape: TileShape) -> Result<Self, TileError> {
        if shape.tilings == 0 {
            return Err(TileError::ZeroTilings);
        }
        if shape.tilings as usize > MAX_ACTIVE {
            return Err(TileError::TooManyTilings(shape.tilings));
        }
        if shape.tiles == 0 {
            return Err(TileError::ZeroTiles);
        }
        if shape.tiles > MAX_TILES {
            return Err(TileError::TooManyTiles(shape.tiles));
        }
        if shape.table_size < shape.tilings {
            return Err(TileError::TableTooSmall {
                table_size: shape.table_size,
                tilings: shape.tilings,
            });
        }
        Ok(Self {
            shape,
            velocity_span: CLIP_VELOCITY_SPAN,
            span_f32: to_f32(CLIP_VELOCITY_SPAN),
            velocity_tiles: None,
        })
    }

    /// The learners' default Acrobot features: [`TileShape::ACROBOT`] with the velocities over
    /// [`NARROW_VELOCITY_SPAN`].
    ///
    /// ```
    /// use tinyrl::features::{NARROW_VELOCITY_SPAN, TileCoder, TileShape};
    /// let coder = TileCoder::acrobot();
    /// assert_eq!((coder.shape(), coder.velocity_span()), (TileShape::ACROBOT, NARROW_VELOCITY_SPAN));
    /// ```
    pub const fn acrobot() -> Self {
        Self {
            shape: TileShape::ACROBOT,
            velocity_span: NARROW_VELOCITY_SPAN,
            span_f32: to_f32(NARROW_VELOCITY_SPAN),
            velocity_tiles: None,
        }
    }

    /// REINFORCE's default Acrobot features: [`TileCoder::acrobot`] plus
    /// [`VelocityTiles::ACROBOT`] (12 active features). The Actor-Critics keep
    /// [`TileCoder::acrobot`]: these tilings cost AC(λ) about 2 points of evaluation return
    /// after 1000 episodes.
    ///
    /// ```
    /// use tinyrl::features::{TileCoder, VelocityTiles};
    /// let coder = TileCoder::acrobot_reinforce();
    /// assert_eq!(coder, TileCoder::acrobot().with_velocity_tiles(Some(VelocityTiles::ACROBOT))?);
    /// # Ok::<(), tinyrl::features::TileError>(())
    /// ```
    pub const fn acrobot_reinforce() -> Self {
        Self {
            velocity_tiles: Some(VelocityTiles::ACROBOT),
            ..Self::acrobot()
        }
    }

    /// This coder with Acrobot's velocities tiled over ±`span[0]` (ω1) and ±`span[1]` (ω2)
    /// instead of the clip ranges, e.g. [`NARROW_VELOCITY_SPAN`].
    ///
    /// ```
    /// use tinyrl::features::{NARROW_VELOCITY_SPAN, TileCoder, TileShape};
    /// let coder = TileCoder::new(TileShape::ACROBOT)?.with_velocity_span(NARROW_VELOCITY_SPAN)?;
    /// assert_eq!(coder.velocity_span(), NARROW_VELOCITY_SPAN);
    /// assert!(TileCoder::new(TileShape::ACROBOT)?.with_velocity_span([0.0, 1.0]).is_err());
    /// # Ok::<(), tinyrl::features::TileError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// [`TileError::VelocitySpan`] for a span that is not positive and finite.
    pub fn with_velocity_span(self, span: [f64; 2]) -> Result<Self, TileError> {
        match span.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            Some(&v) => Err(TileError::VelocitySpan(v)),
            None => Ok(Self {
                velocity_span: span,
                span_f32: to_f32(span),
                ..self
            }),
        }
    }

    /// This coder with extra 1-D tilings of each velocity ([`VelocityTiles`]), or without any
    /// (`None`).
    ///
    /// ```
    /// use tinyrl::env::AcrobotState;
    /// use tinyrl::features::{Features, TileCoder, VelocityTiles};
    /// let fine = VelocityTiles { tilings: 2, tiles: 24 };
    /// let coder = TileCoder::acrobot().with_velocity_tiles(Some(fine))?;
    /// let rest = AcrobotState { theta1: 0.0, theta2: 0.0, omega1: 0.0, omega2: 0.0 };
    /// assert_eq!(coder.active(&rest).len(), 8 + 2 * 2);
    /// assert!(coder.with_velocity_tiles(Some(VelocityTiles { tilings: 13, tiles: 24 })).is_err());
    /// # Ok::<(), tinyrl::features::TileError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// [`TileError::ZeroTilings`], [`TileError::ZeroTiles`] or [`TileError::TooManyTiles`]
    /// for such velocity tilings, [`TileError::TooManyActive`] when they and the 4-D tilings
    /// would activate more than [`MAX_ACTIVE`] features.
    pub const fn with_velocity_tiles(
        self,
        tiles: Option<VelocityTiles>,
    ) -> Result<Self, TileError> {
        if let Some(v) = tiles {
            if v.tilings == 0 {
                return Err(TileError::ZeroTilings);
            }
            if v.tiles == 0 {
                return Err(TileError::ZeroTiles);
            }
            if v.tiles > MAX_TILES {
                return Err(TileError::TooManyTiles(v.tiles));
            }
            // tilings ≤ MAX_ACTIVE (`new`), so only a huge v.tilings could overflow.
            if v.tilings > MAX_ACTIVE as u32
                || self.shape.tilings + 2 * v.tilings > MAX_ACTIVE as u32
            {
                return Err(TileError::TooManyActive {
                    tilings: self.shape.tilings,
                    velocity_tilings: v.tilings,
                });
            }
        }
        Ok(Self {
            velocity_tiles: tiles,
            ..self
        })
    }

    /// The extra 1-D velocity tilings, if any.
    pub const fn velocity_tiles(&self) -> Option<VelocityTiles> {
        self.velocity_tiles
    }

    /// The shape this coder was built with.
    pub const fn shape(&self) -> TileShape {
        self.shape
    }

    /// The half-widths of the (ω1, ω2) ranges its Acrobot tiles span.
    pub const fn velocity_span(&self) -> [f64; 2] {
        self.velocity_span
    }

    /// The active tiles of point `unit`, each coordinate in units of its range (0 and 1 are the
    /// ends). A coordinate with `wrap[d]` is taken modulo 1; one without is clamped to [0, 1].
    /// NaN counts as 0 and infinities as the nearest end, so every input gives `tilings`
    /// indices inside the table. The coordinates are `f32`, which resolves a tile of the
    /// finest coding (1/32 of 1/32 of a range) about 16 000 times over.
    pub fn code<const D: usize>(&self, unit: [f32; D], wrap: [bool; D]) -> Active {
        let mut active = Active::new();
        self.code_into(
            unit,
            wrap,
            self.shape.tilings,
            self.shape.tiles,
            0,
            &mut active,
        );
        active
    }

    /// [`TileCoder::code`] with `tilings` tilings of `tiles` tiles, appended to `active`. The
    /// `salt` (0 for the coder's own tilings) starts each tiling's hash, so tilings of other
    /// dimensions hash elsewhere in the table. The caller keeps `active` within
    /// [`MAX_ACTIVE`] and `tilings · tiles` within `new`'s bounds.
    fn code_into<const D: usize>(
        &self,
        unit: [f32; D],
        wrap: [bool; D],
        tilings: u32,
        tiles: u32,
        salt: u64,
        active: &mut Active,
    ) {
        // Quantise once to 1/tilings of a tile: q ∈ [0, tiles·tilings], at most 2²¹ (`new`).
        let steps = tiles * tilings;
        let mut q = [0u32; D];
        for d in 0..D {
            let mut u = unit[d];
            if !u.is_finite() {
                u = if u == f32::INFINITY && !wrap[d] {
                    1.0
                } else {
                    0.0
                };
            }
            u = if wrap[d] {
                u - libm::floorf(u)
            } else {
                u.clamp(0.0, 1.0)
            };
            // u ∈ [0, 1] (a wrapped u can round up to 1.0; the wrap below folds it back).
            // u ≥ 0, so the cast (saturating) loses nothing.
            q[d] = (libm::floorf(u * steps as f32) as u32).min(steps);
        }
        // Tiling t's coordinate in dimension d is c = ⌊(q + t·(2d + 1)) / tilings⌋ (mod tiles
        // when wrapped). It is kept as c and its remainder r and stepped from one tiling to the
        // next by adding 2d + 1 to r, so coding takes no division.
        let mut c = [0u32; D];
        let mut r = [0u32; D];
        for d in 0..D {
            c[d] = q[d] / tilings;
            r[d] = q[d] % tilings;
            if wrap[d] && c[d] >= tiles {
                c[d] -= tiles;
            }
        }
        let size = u64::from(self.shape.table_size);
        // A power-of-two table (the defaults) is indexed by a mask: the same index as `h % size`
        // without a 64-bit division, which a Cortex-M does in software.
        let index = |h: u64| {
            if size.is_power_of_two() {
                h & (size - 1)
            } else {
                h % size
            }
        };
        for t in 0..tilings {
            let mut h = rng::splitmix64(u64::from(t) ^ salt);
            for d in 0..D {
                h = rng::splitmix64(h ^ u64::from(c[d]));
                // Step to tiling t + 1.
                r[d] += 2 * d as u32 + 1;
                while r[d] >= tilings {
                    r[d] -= tilings;
                    c[d] += 1;
                }
                while wrap[d] && c[d] >= tiles {
                    c[d] -= tiles;
                }
            }
            // Within MAX_ACTIVE, checked in `new` and `with_velocity_tiles`.
            let _ = active.push(index(h) as u32);
        }
    }
}

/// The hash salts of the 1-D tilings of ω1 and of ω2 ([`VelocityTiles`]): any constants that
/// differ from each other and from the 4-D tilings' tiling numbers.
const VELOCITY_SALTS: [u64; 2] = [1 << 40, 2 << 40];

impl Features<AcrobotState> for TileCoder {
    fn num_features(&self) -> usize {
        self.shape.table_size as usize
    }

    /// The state is rounded to `f32` first: the dynamics are `f64` (checked against
    /// Gymnasium), the features need not be.
    fn active(&self, s: &AcrobotState) -> Active {
        use core::f32::consts::PI;
        let angle = |x: f64| (x as f32 + PI) / (2.0 * PI);
        let speed = |x: f64, max: f32| (x as f32 + max) / (2.0 * max);
        let omega = [
            speed(s.omega1, self.span_f32[0]),
            speed(s.omega2, self.span_f32[1]),
        ];
        let mut active = self.code(
            [angle(s.theta1), angle(s.theta2), omega[0], omega[1]],
            [true, true, false, false],
        );
        if let Some(v) = self.velocity_tiles {
            for (u, salt) in omega.into_iter().zip(VELOCITY_SALTS) {
                self.code_into([u], [false], v.tilings, v.tiles, salt, &mut active);
            }
        }
        active
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coder(tilings: u32, tiles: u32) -> TileCoder {
        TileCoder::new(TileShape {
            tilings,
            tiles,
            table_size: 1 << 20,
        })
        .unwrap()
    }

    #[test]
    fn nearby_points_share_most_tiles_and_far_points_few() {
        let c = coder(8, 4);
        let shared = |a: [f32; 2], b: [f32; 2]| {
            let (x, y) = (c.code(a, [false; 2]), c.code(b, [false; 2]));
            x.iter().zip(y.iter()).filter(|(p, q)| p == q).count()
        };
        assert_eq!(shared([0.3, 0.3], [0.3, 0.3]), 8);
        assert!(shared([0.3, 0.3], [0.31, 0.3]) >= 6);
        assert_eq!(shared([0.1, 0.1], [0.9, 0.9]), 0);
    }

    #[test]
    fn wrapped_dimensions_join_their_ends() {
        let c = coder(4, 6);
        assert_eq!(c.code([0.0], [true]), c.code([1.0], [true]));
        assert_eq!(
            c.code([0.999_999_9], [true]),
            c.code([-0.000_000_1], [true])
        );
        assert_ne!(c.code([0.0], [false]), c.code([1.0], [false]));
    }

    #[test]
    fn acrobot_angles_wrap_at_pi() {
        let c = coder(8, 6);
        let at = |theta1| {
            c.active(&AcrobotState {
                theta1,
                theta2: 0.0,
                omega1: 0.0,
                omega2: 0.0,
            })
        };
        assert_eq!(at(PI), at(-PI));
    }

    #[test]
    fn velocities_beyond_the_span_fall_in_the_end_tiles() {
        let clip = coder(8, 6);
        assert_eq!(clip.velocity_span(), CLIP_VELOCITY_SPAN);
        let narrow = clip.with_velocity_span(NARROW_VELOCITY_SPAN).unwrap();
        let at = |c: &TileCoder, omega1, omega2| {
            c.active(&AcrobotState {
                theta1: 0.3,
                theta2: -1.0,
                omega1,
                omega2,
            })
        };
        let [w1, w2] = NARROW_VELOCITY_SPAN;
        assert_eq!(
            at(&narrow, w1, -w2),
            at(&narrow, MAX_VELOCITY_1, -MAX_VELOCITY_2)
        );
        assert_ne!(
            at(&clip, w1, -w2),
            at(&clip, MAX_VELOCITY_1, -MAX_VELOCITY_2)
        );
        // The narrow span at a velocity v codes as the clip span does at v scaled up.
        let scaled = at(&clip, 1.0 * MAX_VELOCITY_1 / w1, 2.0 * MAX_VELOCITY_2 / w2);
        assert_eq!(at(&narrow, 1.0, 2.0), scaled);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let refused = clip.with_velocity_span([1.0, bad]);
            assert!(
                matches!(refused, Err(TileError::VelocitySpan(v)) if v.to_bits() == bad.to_bits())
            );
        }
    }

    #[test]
    fn velocity_tilings_follow_the_4d_ones_with_their_own_hashes() {
        let shape = TileShape {
            tilings: 1,
            tiles: 1,
            table_size: 1 << 20,
        };
        let fine = VelocityTiles {
            tilings: 2,
            tiles: 4,
        };
        let plain = TileCoder::new(shape)
            .unwrap()
            .with_velocity_span([1.0, 2.0])
            .unwrap();
        let coder = plain.with_velocity_tiles(Some(fine)).unwrap();
        assert_eq!(coder.velocity_tiles(), Some(fine));
        let state = AcrobotState {
            theta1: 0.5,
            theta2: -2.0,
            omega1: 0.3,
            omega2: -1.2,
        };
        // By hand: one tile of everything, so all four coordinates are 0 (h ^ 0 = h).
        let h = (0..4).fold(rng::splitmix64(0), |h, _| rng::splitmix64(h));
        // ω1 = 0.3 of ±1 is 0.65 of its range: q = ⌊0.65 · 4 · 2⌋ = 5, so tile ⌊5/2⌋ = 2 in
        // tiling 0 and ⌊(5 + 1)/2⌋ = 3 in tiling 1. ω2 = −1.2 of ±2 is 0.2: q = ⌊1.6⌋ = 1,
        // tiles 0 and 1.
        let tile = |salt: u64, t: u64, c: u64| rng::splitmix64(rng::splitmix64(t ^ salt) ^ c);
        let [s1, s2] = VELOCITY_SALTS;
        let expected = [
            h,
            tile(s1, 0, 2),
            tile(s1, 1, 3),
            tile(s2, 0, 0),
            tile(s2, 1, 1),
        ]
        .map(|h| (h & ((1 << 20) - 1)) as u32);
        assert_eq!(coder.active(&state).as_slice(), &expected);
        // The 4-D tilings are the plain coder's.
        assert_eq!(plain.active(&state).as_slice(), &expected[..1]);
    }

    #[test]
    fn velocity_tilings_are_checked() {
        let c = TileCoder::acrobot();
        let with = |tilings, tiles| c.with_velocity_tiles(Some(VelocityTiles { tilings, tiles }));
        assert_eq!(with(0, 24), Err(TileError::ZeroTilings));
        assert_eq!(with(2, 0), Err(TileError::ZeroTiles));
        assert_eq!(
            with(2, MAX_TILES + 1),
            Err(TileError::TooManyTiles(MAX_TILES + 1))
        );
        // 8 + 2·12 = 32 active features fit; 8 + 2·13 do not.
        assert!(with(12, MAX_TILES).is_ok());
        let too_many = |velocity_tilings| TileError::TooManyActive {
            tilings: 8,
            velocity_tilings,
        };
        assert_eq!(with(13, 24), Err(too_many(13)));
        assert_eq!(with(u32::MAX, 24), Err(too_many(u32::MAX)));
        assert_eq!(c.with_velocity_tiles(None), Ok(c));
    }

    #[test]
    fn shapes_are_checked() {
        let ok = TileShape {
            tilings: 8,
            tiles: 6,
            table_size: 64,
        };
        assert!(TileCoder::new(ok).is_ok());
        assert_eq!(
            TileCoder::new(TileShape { tilings: 0, ..ok }),
            Err(TileError::ZeroTilings)
        );
        assert_eq!(
            TileCoder::new(TileShape { tilings: 33, ..ok }),
            Err(TileError::TooManyTilings(33))
        );
        assert_eq!(
            TileCoder::new(TileShape { tiles: 0, ..ok }),
            Err(TileError::ZeroTiles)
        );
        assert!(
            TileCoder::new(TileShape {
                tiles: MAX_TILES,
                tilings: 32,
                ..ok
            })
            .is_ok()
        );
        assert_eq!(
            TileCoder::new(TileShape {
                tiles: MAX_TILES + 1,
                ..ok
            }),
            Err(TileError::TooManyTiles(MAX_TILES + 1))
        );
        assert!(matches!(
            TileCoder::new(TileShape {
                table_size: 7,
                ..ok
            }),
            Err(TileError::TableTooSmall { .. })
        ));
    }
}
