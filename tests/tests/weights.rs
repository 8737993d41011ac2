//! The weights file format (`tinyrl::weights`): the documented byte layout, round trips of any
//! actor, version 1 files still read, and a typed error for every way a file can be wrong.

use proptest::prelude::*;
use tinyrl::features::{NARROW_VELOCITY_SPAN, TileCoder, TileError, TileShape, VelocityTiles};
use tinyrl::weights::{ActorWeights, HEADER_LEN, HEADER_LEN_V1, WeightsError, encode, encoded_len};

fn coder(tilings: u32, tiles: u32, table_size: u32) -> TileCoder {
    let shape = TileShape {
        tilings,
        tiles,
        table_size,
    };
    TileCoder::new(shape).unwrap()
}

fn file(coder: &TileCoder, actions: usize, theta: &[f32]) -> Vec<u8> {
    let mut bytes = vec![0u8; encoded_len(theta.len())];
    assert_eq!(encode(coder, actions, theta, &mut bytes), Ok(bytes.len()));
    bytes
}

/// The fields of a version 2 header before the velocity tilings, which version 1 ends with.
fn v1_fields(version: u16, span: [f64; 2], length: u32) -> Vec<u8> {
    let mut bytes = b"TRLW".to_vec();
    bytes.extend(version.to_le_bytes());
    bytes.extend(2u16.to_le_bytes());
    for field in [2u32, 3, 4] {
        bytes.extend(field.to_le_bytes());
    }
    for w in span {
        bytes.extend(w.to_le_bytes());
    }
    bytes.extend(length.to_le_bytes());
    bytes
}

/// The layout of the module's table, written out field by field (an independent encoder).
#[test]
fn bytes_follow_the_documented_layout() {
    let fine = VelocityTiles {
        tilings: 1,
        tiles: 5,
    };
    let coder = coder(2, 3, 4)
        .with_velocity_span(NARROW_VELOCITY_SPAN)
        .unwrap()
        .with_velocity_tiles(Some(fine))
        .unwrap();
    let theta: Vec<f32> = (0..8).map(|i| i as f32 * 0.5 - 1.0).collect();
    let mut expected = v1_fields(2, NARROW_VELOCITY_SPAN, 8);
    for field in [1u32, 5] {
        expected.extend(field.to_le_bytes());
    }
    assert_eq!(expected.len(), HEADER_LEN);
    for w in &theta {
        expected.extend(w.to_le_bytes());
    }
    assert_eq!(file(&coder, 2, &theta), expected);
    // No velocity tilings are written as zeros.
    let plain = coder.with_velocity_tiles(None).unwrap();
    expected[40..48].fill(0);
    assert_eq!(file(&plain, 2, &theta), expected);
}

/// A version 1 file (40-byte header, no velocity tilings) reads as the actor it was written
/// for, and is written back as version 2.
#[test]
fn version_1_files_are_still_read() {
    let theta: Vec<f32> = (0..8).map(|i| i as f32 - 3.0).collect();
    let mut old = v1_fields(1, NARROW_VELOCITY_SPAN, 8);
    assert_eq!(old.len(), HEADER_LEN_V1);
    for w in &theta {
        old.extend(w.to_le_bytes());
    }
    let read = ActorWeights::parse(&old).unwrap();
    let expected = coder(2, 3, 4)
        .with_velocity_span(NARROW_VELOCITY_SPAN)
        .unwrap();
    assert_eq!((read.coder(), read.num_actions()), (expected, 2));
    assert!(read.weights().eq(theta.iter().copied()));
    let mut newest = file(&expected, 2, &theta);
    assert_eq!(newest[4..6], 2u16.to_le_bytes());
    newest[4..6].copy_from_slice(&1u16.to_le_bytes());
    newest.drain(HEADER_LEN_V1..HEADER_LEN);
    assert_eq!(newest, old);
    // A version 1 file is as long as its own header says.
    assert_eq!(
        ActorWeights::parse(&old[..old.len() - 1]).unwrap_err(),
        WeightsError::Size {
            expected: old.len(),
            actual: old.len() - 1
        }
    );
}

proptest! {
    /// Any actor comes back bit for bit (NaN payloads and signed zeros included).
    #[test]
    fn any_actor_round_trips(
        tilings in 1u32..=32,
        tiles in 1u32..20,
        extra in 0u32..40,
        actions in 1usize..=8,
        span in (1e-3f64..100.0, 1e-3f64..100.0),
        velocity in proptest::option::of((1u32..=16, 1u32..100)),
        bits in proptest::collection::vec(any::<u32>(), 32 * 8 + 40 * 8),
    ) {
        let table = tilings + extra;
        // Velocity tilings where they fit beside the 4-D ones.
        let velocity = velocity
            .map(|(tilings, tiles)| VelocityTiles { tilings, tiles })
            .filter(|v| tilings + 2 * v.tilings <= 32);
        let coder = coder(tilings, tiles, table)
            .with_velocity_span([span.0, span.1])
            .unwrap()
            .with_velocity_tiles(velocity)
            .unwrap();
        let theta: Vec<f32> = bits[..actions * table as usize].iter().map(|&b| f32::from_bits(b)).collect();
        let bytes = file(&coder, actions, &theta);
        let read = ActorWeights::parse(&bytes).unwrap();
        prop_assert_eq!(read.coder(), coder);
        prop_assert_eq!(read.num_actions(), actions);
        prop_assert_eq!(read.len(), theta.len());
        let back: Vec<u32> = read.weights().map(f32::to_bits).collect();
        prop_assert_eq!(back, bits[..theta.len()].to_vec());
    }

    /// Cutting or extending a file by any number of bytes is refused with its size.
    #[test]
    fn a_file_of_the_wrong_size_is_refused(cut in 1usize..60, extend in 1usize..9) {
        let bytes = file(&coder(2, 3, 5), 3, &[0.25; 15]);
        let full = bytes.len();
        let short = &bytes[..full.saturating_sub(cut)];
        let expected = if short.len() < HEADER_LEN { HEADER_LEN } else { full };
        prop_assert_eq!(
            ActorWeights::parse(short).unwrap_err(),
            WeightsError::Size { expected, actual: short.len() }
        );
        let mut long = bytes.clone();
        long.extend(vec![0u8; extend]);
        prop_assert_eq!(
            ActorWeights::parse(&long).unwrap_err(),
            WeightsError::Size { expected: full, actual: full + extend }
        );
    }
}

/// One field of a valid file changed: the error that names it.
#[test]
fn each_bad_header_field_is_a_typed_error() {
    let fine = Some(VelocityTiles {
        tilings: 1,
        tiles: 5,
    });
    let good = file(
        &coder(2, 3, 4).with_velocity_tiles(fine).unwrap(),
        3,
        &[1.0; 12],
    );
    let with = |at: usize, value: &[u8]| {
        let mut bytes = good.clone();
        bytes[at..at + value.len()].copy_from_slice(value);
        ActorWeights::parse(&bytes).unwrap_err()
    };
    assert_eq!(with(0, b"TRLX"), WeightsError::Magic);
    assert_eq!(with(4, &3u16.to_le_bytes()), WeightsError::Version(3));
    assert_eq!(with(4, &0u16.to_le_bytes()), WeightsError::Version(0));
    assert_eq!(with(6, &0u16.to_le_bytes()), WeightsError::Actions(0));
    assert_eq!(with(6, &9u16.to_le_bytes()), WeightsError::Actions(9));
    let tiles = |e| WeightsError::Tiles(e);
    assert_eq!(with(8, &0u32.to_le_bytes()), tiles(TileError::ZeroTilings));
    assert_eq!(with(12, &0u32.to_le_bytes()), tiles(TileError::ZeroTiles));
    let small = TileError::TableTooSmall {
        table_size: 1,
        tilings: 2,
    };
    assert_eq!(with(16, &1u32.to_le_bytes()), tiles(small));
    let nan = with(20, &f64::NAN.to_le_bytes());
    assert!(matches!(nan, WeightsError::Tiles(TileError::VelocitySpan(v)) if v.is_nan()));
    assert_eq!(
        with(28, &(-1.0f64).to_le_bytes()),
        tiles(TileError::VelocitySpan(-1.0))
    );
    assert_eq!(with(40, &0u32.to_le_bytes()), tiles(TileError::ZeroTilings));
    assert_eq!(with(44, &0u32.to_le_bytes()), tiles(TileError::ZeroTiles));
    let too_many = TileError::TooManyActive {
        tilings: 2,
        velocity_tilings: 16,
    };
    assert_eq!(with(40, &16u32.to_le_bytes()), tiles(too_many));
    // A length that disagrees with actions × table size, even if the bytes would match it.
    assert_eq!(
        with(36, &11u32.to_le_bytes()),
        WeightsError::Length {
            expected: 12,
            actual: 11
        }
    );
    // Fewer actions than the weights were written for: the length no longer fits.
    assert_eq!(
        with(6, &2u16.to_le_bytes()),
        WeightsError::Length {
            expected: 8,
            actual: 12
        }
    );
}

#[test]
fn encode_refuses_what_it_cannot_write() {
    let coder = coder(2, 3, 4);
    let mut out = vec![0u8; encoded_len(12)];
    assert_eq!(
        encode(&coder, 0, &[], &mut out),
        Err(WeightsError::Actions(0))
    );
    assert_eq!(
        encode(&coder, 3, &[0.0; 11], &mut out),
        Err(WeightsError::Length {
            expected: 12,
            actual: 11
        })
    );
    assert_eq!(
        encode(&coder, 3, &[0.0; 12], &mut out[..50]),
        Err(WeightsError::Size {
            expected: 96,
            actual: 50
        })
    );
    // Every error reads as one sentence.
    let text = WeightsError::Size {
        expected: 88,
        actual: 50,
    }
    .to_string();
    assert_eq!(
        text,
        "weights file of 50 bytes: its header asks for exactly 88"
    );
}
