//! Random numbers on top of [`rand_core`]: uniform floats, bounded integers, categorical draws
//! and independent per-run streams.
//!
//! Everything here consumes a fixed number of words from the generator for a given call, and
//! uses only integer arithmetic and exactly rounded float operations, so a seed produces the
//! same draws on every target.

use rand_core::{RngCore, SeedableRng};
pub use rand_xoshiro::Xoshiro256PlusPlus;

/// A uniform `f64` in `[0, 1)` with 53 random bits (one `next_u64`).
///
/// ```
/// let mut rng = tinyrl::rng::seeded(7);
/// let u = tinyrl::rng::uniform_f64(&mut rng);
/// assert!((0.0..1.0).contains(&u));
/// ```
pub fn uniform_f64<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform `f32` in `[0, 1)` with 24 random bits (one `next_u32`).
///
/// ```
/// let mut rng = tinyrl::rng::seeded(7);
/// assert!((0.0..1.0).contains(&tinyrl::rng::uniform_f32(&mut rng)));
/// ```
pub fn uniform_f32<R: RngCore + ?Sized>(rng: &mut R) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// A uniform integer in `0..n`, without modulo bias (Lemire's multiply-and-reject).
///
/// `n == 0` has no valid answer and returns 0 without drawing.
///
/// ```
/// let mut rng = tinyrl::rng::seeded(1);
/// assert!(tinyrl::rng::below(&mut rng, 6) < 6);
/// ```
pub fn below<R: RngCore + ?Sized>(rng: &mut R, n: u32) -> u32 {
    if n == 0 {
        return 0;
    }
    let threshold = n.wrapping_neg() % n;
    loop {
        let product = u64::from(rng.next_u32()) * u64::from(n);
        if (product as u32) >= threshold {
            return (product >> 32) as u32;
        }
    }
}

/// A float type [`categorical`] draws with: `f64`, or `f32` where only single precision is
/// fast (the learners' softmax on a Cortex-M4F).
pub trait Weight:
    Copy + PartialOrd + core::ops::Add<Output = Self> + core::ops::Mul<Output = Self>
{
    /// 0 in this type.
    const ZERO: Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// A uniform draw from `[0, 1)` (one `next_u64`, its top bits).
    fn uniform<R: RngCore + ?Sized>(rng: &mut R) -> Self;
}

impl Weight for f64 {
    const ZERO: Self = 0.0;
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn uniform<R: RngCore + ?Sized>(rng: &mut R) -> Self {
        uniform_f64(rng)
    }
}

impl Weight for f32 {
    const ZERO: Self = 0.0;
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn uniform<R: RngCore + ?Sized>(rng: &mut R) -> Self {
        // The top 24 bits of one word, as `uniform_f64` takes the top 53.
        (rng.next_u64() >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
    }
}

/// Draws an index with probability proportional to `weights[i]` (one `next_u64`), in the
/// weights' own precision.
///
/// Negative and NaN weights count as zero. Returns `None` when no weight is positive.
///
/// ```
/// let mut rng = tinyrl::rng::seeded(3);
/// assert_eq!(tinyrl::rng::categorical(&mut rng, &[0.0, 2.0, 0.0]), Some(1));
/// assert_eq!(tinyrl::rng::categorical(&mut rng, &[0.0f32, -1.0]), None);
/// ```
pub fn categorical<R: RngCore + ?Sized, W: Weight>(rng: &mut R, weights: &[W]) -> Option<usize> {
    let positive = |w: W| if w > W::ZERO { w } else { W::ZERO };
    let total = weights.iter().fold(W::ZERO, |sum, &w| sum + positive(w));
    if !(total > W::ZERO && total.is_finite()) {
        return None;
    }
    let target = W::uniform(rng) * total;
    let mut cumulative = W::ZERO;
    let mut last = None;
    for (i, &w) in weights.iter().enumerate() {
        if positive(w) > W::ZERO {
            cumulative = cumulative + positive(w);
            last = Some(i);
            if target < cumulative {
                return last;
            }
        }
    }
    last
}

/// The generator for base seed `seed`.
///
/// ```
/// use rand_core::RngCore;
/// let (mut a, mut b) = (tinyrl::rng::seeded(9), tinyrl::rng::seeded(9));
/// assert_eq!(a.next_u64(), b.next_u64());
/// ```
pub fn seeded(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// An independent generator for unit of work `index` (a run, a state, an episode) under base
/// seed `seed`.
///
/// Deriving streams from `(seed, index)` instead of handing one generator from unit to unit is
/// what makes results independent of the order and the number of threads that run them.
///
/// ```
/// use rand_core::RngCore;
/// let a = tinyrl::rng::stream(1, 0).next_u64();
/// let b = tinyrl::rng::stream(1, 1).next_u64();
/// assert_ne!(a, b);
/// assert_eq!(a, tinyrl::rng::stream(1, 0).next_u64());
/// ```
pub fn stream(seed: u64, index: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(splitmix64(splitmix64(seed) ^ index))
}

/// One round of SplitMix64, a bijective mixer of 64-bit words (also the tile coder's fixed
/// hash). Always inlined: the tile coder calls it five times per tiling, and inlining saved
/// about 5 % of a tile-coded action's instructions on the Cortex-M boards.
#[inline(always)]
pub(crate) const fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_covers_the_range_evenly() {
        let mut rng = seeded(11);
        let mut counts = [0u32; 5];
        for _ in 0..50_000 {
            counts[below(&mut rng, 5) as usize] += 1;
        }
        for &c in &counts {
            assert!((9_500..10_500).contains(&c), "{counts:?}");
        }
    }

    /// Both precisions draw from the top bits of one word, so on dyadic weights (exact in
    /// both) they pick the same index, and the streams stay in step.
    #[test]
    fn f32_and_f64_draws_agree_on_dyadic_weights() {
        let (mut a, mut b) = (seeded(8), seeded(8));
        for _ in 0..10_000 {
            let i = categorical(&mut a, &[0.25f64, 0.5, 0.125, 0.125]);
            let j = categorical(&mut b, &[0.25f32, 0.5, 0.125, 0.125]);
            assert_eq!(i, j);
        }
        assert_eq!(a.next_u64(), b.next_u64());
    }

    #[test]
    fn categorical_skips_non_positive_weights() {
        let mut rng = seeded(5);
        for _ in 0..1000 {
            let i = categorical(&mut rng, &[f64::NAN, 1.0, -3.0, 1.0]).unwrap();
            assert!(i == 1 || i == 3);
        }
    }
}
