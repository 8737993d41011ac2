//! A file format for a trained tile-coded actor, so a policy learned on a host can act on a
//! microcontroller: `tinyrl train --export FILE` writes it, `tinyrl play --weights FILE` and
//! the `acrobot-controller` firmware read it.
//!
//! Everything is little-endian; the file is a 48-byte header followed by the weights:
//!
//! | offset | size | field |
//! |-------:|-----:|-------|
//! | 0 | 4 | magic `TRLW` |
//! | 4 | 2 | format version, `u16`, 2 |
//! | 6 | 2 | number of actions `A`, `u16`, 1 to [`MAX_ACTIONS`] |
//! | 8 | 4 | tilings, `u32` ([`TileShape::tilings`]) |
//! | 12 | 4 | tiles per dimension, `u32` |
//! | 16 | 4 | table size `M`, `u32` |
//! | 20 | 8 | velocity span of ω1, `f64` ([`TileCoder::with_velocity_span`]) |
//! | 28 | 8 | velocity span of ω2, `f64` |
//! | 36 | 4 | length `L` = `A·M`: the number of weights that follow, `u32` |
//! | 40 | 4 | velocity tilings, `u32` ([`VelocityTiles::tilings`]), 0 for none |
//! | 44 | 4 | velocity tiles, `u32` ([`VelocityTiles::tiles`]), 0 for none |
//! | 48 | 4·L | θ, `f32`, action-major as in [`SoftmaxPolicy`](crate::policy::SoftmaxPolicy) |
//!
//! A reader checks all of it: magic, version, a tile coding [`TileCoder::new`] and
//! [`TileCoder::with_velocity_tiles`] accept, a length that matches the shape and the
//! actions, and a file exactly as long as the length says, so a truncated or mismatched file
//! is a typed error, never a wrong policy.
//!
//! Version 1 files, written before the velocity tilings existed, are still read: they are the
//! first 40 bytes of this header (no velocity tilings) followed by θ, and describe their actor
//! exactly, so refusing them would only break files already exported. They are never written.
//!
//! ```
//! use tinyrl::features::{TileCoder, TileShape, VelocityTiles};
//! use tinyrl::weights::{ActorWeights, encode, encoded_len};
//! let coder = TileCoder::new(TileShape { tilings: 2, tiles: 3, table_size: 4 })?
//!     .with_velocity_tiles(Some(VelocityTiles { tilings: 1, tiles: 5 }))?;
//! let theta = [0.5f32, -1.0, 2.0, 0.0, 1.5, 0.25, -3.0, 8.0];
//! let mut file = [0u8; encoded_len(8)];
//! encode(&coder, 2, &theta, &mut file)?;
//! let read = ActorWeights::parse(&file)?;
//! assert_eq!((read.coder(), read.num_actions()), (coder, 2));
//! assert!(read.weights().eq(theta));
//! assert!(ActorWeights::parse(&file[..79]).is_err()); // truncated
//! # Ok::<(), tinyrl::weights::WeightsError>(())
//! ```

use crate::features::{TileCoder, TileError, TileShape, VelocityTiles};
use crate::policy::MAX_ACTIONS;
use core::fmt;

/// The first four bytes of every weights file.
pub const MAGIC: [u8; 4] = *b"TRLW";
/// The format version this module writes (it reads version 1 too).
pub const VERSION: u16 = 2;
/// Bytes before the first weight.
pub const HEADER_LEN: usize = 48;
/// Bytes before the first weight in a version 1 file.
pub const HEADER_LEN_V1: usize = 40;

/// The size of a file holding `weights` weights.
pub const fn encoded_len(weights: usize) -> usize {
    HEADER_LEN + 4 * weights
}

/// Why a weights file was refused (or could not be written).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WeightsError {
    /// The file does not start with [`MAGIC`]: it is not a tinyrl weights file.
    Magic,
    /// A format version other than 1 and [`VERSION`].
    Version(u16),
    /// The number of actions must be 1 to [`MAX_ACTIONS`].
    Actions(usize),
    /// The tile shape or velocity span is not one [`TileCoder`] accepts.
    Tiles(TileError),
    /// The length field (or the weights given) does not match actions × table size.
    Length {
        /// Actions × table size.
        expected: u64,
        /// The length field, or the number of weights given.
        actual: u64,
    },
    /// The file (or the output buffer) has the wrong number of bytes.
    Size {
        /// Bytes the header and its length ask for.
        expected: usize,
        /// Bytes there are.
        actual: usize,
    },
}

impl fmt::Display for WeightsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Magic => f.write_str("not a tinyrl weights file: it must start with 'TRLW'"),
            Self::Version(v) => write!(
                f,
                "weights format version {v}: only 1 and {VERSION} are known"
            ),
            Self::Actions(n) => write!(
                f,
                "{n} actions is not allowed: it must be 1 to {MAX_ACTIONS}"
            ),
            Self::Tiles(e) => write!(f, "bad tile coding in the weights header: {e}"),
            Self::Length { expected, actual } => write!(
                f,
                "{actual} weights do not fit the header: actions x table size is {expected}"
            ),
            Self::Size { expected, actual } => write!(
                f,
                "weights file of {actual} bytes: its header asks for exactly {expected}"
            ),
        }
    }
}

impl core::error::Error for WeightsError {}

impl From<TileError> for WeightsError {
    fn from(e: TileError) -> Self {
        Self::Tiles(e)
    }
}

/// A checked weights file, borrowed: the tile coder, the number of actions, and θ read on
/// demand from the bytes (no copy, no alignment needed).
#[derive(Clone, Copy, Debug)]
pub struct ActorWeights<'b> {
    coder: TileCoder,
    actions: usize,
    theta: &'b [u8],
}

impl<'b> ActorWeights<'b> {
    /// Reads and checks the file `bytes`.
    ///
    /// # Errors
    ///
    /// The first [`WeightsError`] found, in the order of the fields.
    pub fn parse(bytes: &'b [u8]) -> Result<Self, WeightsError> {
        let size = |expected| WeightsError::Size {
            expected,
            actual: bytes.len(),
        };
        let magic = bytes.get(..6).ok_or(size(HEADER_LEN))?;
        if magic[..4] != MAGIC {
            return Err(WeightsError::Magic);
        }
        let version = u16::from_le_bytes([magic[4], magic[5]]);
        let header_len = match version {
            1 => HEADER_LEN_V1,
            VERSION => HEADER_LEN,
            _ => return Err(WeightsError::Version(version)),
        };
        let header = bytes.get(..header_len).ok_or(size(header_len))?;
        let field = |at: usize, n: usize| {
            let mut word = [0u8; 8];
            word[..n].copy_from_slice(&header[at..at + n]);
            u64::from_le_bytes(word)
        };
        let actions = field(6, 2) as usize;
        if actions == 0 || actions > MAX_ACTIONS {
            return Err(WeightsError::Actions(actions));
        }
        let shape = TileShape {
            tilings: field(8, 4) as u32,
            tiles: field(12, 4) as u32,
            table_size: field(16, 4) as u32,
        };
        let span = [f64::from_bits(field(20, 8)), f64::from_bits(field(28, 8))];
        let velocity_tiles = match header.get(40..48).map(|_| (field(40, 4), field(44, 4))) {
            None | Some((0, 0)) => None,
            Some((tilings, tiles)) => Some(VelocityTiles {
                tilings: tilings as u32,
                tiles: tiles as u32,
            }),
        };
        let coder = TileCoder::new(shape)?
            .with_velocity_span(span)?
            .with_velocity_tiles(velocity_tiles)?;
        let expected = actions as u64 * u64::from(shape.table_size);
        let length = field(36, 4);
        if length != expected {
            return Err(WeightsError::Length {
                expected,
                actual: length,
            });
        }
        // Saturates where no such file could be in memory (a 32-bit target), refusing it.
        let total = usize::try_from(length)
            .ok()
            .and_then(|l| l.checked_mul(4)?.checked_add(header_len))
            .unwrap_or(usize::MAX);
        if bytes.len() != total {
            return Err(size(total));
        }
        Ok(Self {
            coder,
            actions,
            theta: &bytes[header_len..],
        })
    }

    /// The tile coder the actor was trained with.
    pub fn coder(&self) -> TileCoder {
        self.coder
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.actions
    }

    /// The number of weights (actions × table size).
    pub fn len(&self) -> usize {
        self.theta.len() / 4
    }

    /// Whether there are no weights (never, for a parsed file: the table is not empty).
    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// θ in file order (action-major), for copying into a
    /// [`SoftmaxPolicy`](crate::policy::SoftmaxPolicy)'s storage.
    pub fn weights(&self) -> impl ExactSizeIterator<Item = f32> + 'b {
        self.theta
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
}

/// Writes the file of an actor with `actions` actions over `coder` and weights `theta` into
/// the front of `out`; returns the number of bytes written, [`encoded_len`]`(theta.len())`.
///
/// # Errors
///
/// [`WeightsError::Actions`] for 0 or more than [`MAX_ACTIONS`] actions,
/// [`WeightsError::Length`] when `theta` is not actions × table size long,
/// [`WeightsError::Size`] when `out` is too short.
pub fn encode(
    coder: &TileCoder,
    actions: usize,
    theta: &[f32],
    out: &mut [u8],
) -> Result<usize, WeightsError> {
    if actions == 0 || actions > MAX_ACTIONS {
        return Err(WeightsError::Actions(actions));
    }
    let shape = coder.shape();
    let expected = actions as u64 * u64::from(shape.table_size);
    if theta.len() as u64 != expected {
        return Err(WeightsError::Length {
            expected,
            actual: theta.len() as u64,
        });
    }
    let length = u32::try_from(expected).map_err(|_| WeightsError::Length {
        expected: u64::from(u32::MAX),
        actual: expected,
    })?;
    let total = encoded_len(theta.len());
    let available = out.len();
    let out = out.get_mut(..total).ok_or(WeightsError::Size {
        expected: total,
        actual: available,
    })?;
    let span = coder.velocity_span();
    let (header, body) = out.split_at_mut(HEADER_LEN);
    header[..4].copy_from_slice(&MAGIC);
    header[4..6].copy_from_slice(&VERSION.to_le_bytes());
    header[6..8].copy_from_slice(&(actions as u16).to_le_bytes());
    header[8..12].copy_from_slice(&shape.tilings.to_le_bytes());
    header[12..16].copy_from_slice(&shape.tiles.to_le_bytes());
    header[16..20].copy_from_slice(&shape.table_size.to_le_bytes());
    header[20..28].copy_from_slice(&span[0].to_le_bytes());
    header[28..36].copy_from_slice(&span[1].to_le_bytes());
    header[36..40].copy_from_slice(&length.to_le_bytes());
    let velocity = coder
        .velocity_tiles()
        .map_or((0, 0), |v| (v.tilings, v.tiles));
    header[40..44].copy_from_slice(&velocity.0.to_le_bytes());
    header[44..48].copy_from_slice(&velocity.1.to_le_bytes());
    for (bytes, w) in body.chunks_exact_mut(4).zip(theta) {
        bytes.copy_from_slice(&w.to_le_bytes());
    }
    Ok(total)
}
