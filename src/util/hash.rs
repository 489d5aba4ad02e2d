//! Seeded, order-free hashes and the seeded generator, all on one SplitMix64 mixer.
//!
//! Every choice that must not depend on threads, shards or row order is made by a hash
//! of the seed and of what identifies the item: a grid pair's fate in subsampling
//! ([`pair_hash`] of its two grid indices), a row's side in a split or subsample
//! ([`feature_key`] of its feature vector, so equal features land on one side), a row's
//! order when a dataset has no grid indices ([`row_key`]) and a point's fold in
//! cross-validation ([`fold_key`]). The first argument of [`pair_hash`] keeps these
//! apart: grid indices never reach `u64::MAX - 1`, which [`row_key`] and [`fold_key`]
//! use.
//!
//! The mixer and [`SplitMix64`] are written here rather than taken from a crate so that
//! a dataset sampled or a model trained with a given seed does not change when a
//! dependency changes its algorithms.

/// The golden-ratio increment of SplitMix64.
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// One SplitMix64 step: the state advanced by the golden-ratio increment, then mixed.
#[inline]
pub fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The hash that decides subsampling: a SplitMix64 cascade over the seed and the two
/// grid indices, so a pair's fate does not depend on threads, shards or order.
#[inline]
pub fn pair_hash(seed: u64, first: u64, second: u64) -> u64 {
    splitmix(splitmix(splitmix(seed) ^ first) ^ second)
}

/// The key of row `row` of a dataset without grid indices (off-grid pairs): its place in
/// a bounded merge's order. The first index `u64::MAX` is one no grid index reaches.
#[inline]
pub fn row_key(seed: u64, row: u64) -> u64 {
    pair_hash(seed, u64::MAX, row)
}

/// The key that orders point `index` within its class when cross-validation deals
/// points to folds (first index `u64::MAX - 1`, apart from grid pairs and [`row_key`]).
#[inline]
pub fn fold_key(seed: u64, index: u64) -> u64 {
    pair_hash(seed, u64::MAX - 1, index)
}

/// The bits that identify a feature value: -0.0 and +0.0 are one value (as for numpy).
#[inline]
pub fn feature_bits(v: f32) -> u32 {
    (v + 0.0).to_bits()
}

/// A hash of one feature vector under `seed`: equal vectors (by [`feature_bits`], so
/// -0.0 and +0.0 alike) have equal keys. What keeps a split or subsample from putting
/// one feature vector on both sides.
#[inline]
pub fn feature_key(seed: u64, values: impl IntoIterator<Item = f32>) -> u64 {
    values
        .into_iter()
        .fold(splitmix(seed), |h, v| splitmix(h ^ feature_bits(v) as u64))
}

/// A tiny seeded generator: SplitMix64's sequence (each output is [`splitmix`] of the
/// state before it is advanced).
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        let z = splitmix(self.state);
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        z
    }

    /// Uniform index in `0..bound` (bound > 0); the modulo bias is negligible for our sizes.
    pub fn below(&mut self, bound: usize) -> usize {
        (self.next_u64() % bound as u64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generator_is_splitmix64() {
        // The reference sequence of SplitMix64 from seed 0 (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn feature_key_ignores_the_sign_of_zero() {
        assert_eq!(feature_key(3, [0.0, 1.5]), feature_key(3, [-0.0, 1.5]));
        assert_ne!(feature_key(3, [0.0, 1.5]), feature_key(4, [0.0, 1.5]));
    }
}
