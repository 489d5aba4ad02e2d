//! Leaf helpers that several stages share and that depend on nothing else in the crate:
//! the seeded hashes and the seeded generator ([`hash`]). They sit below every stage so
//! that the sampler, the dataset files and the learners agree on one definition without
//! one stage reaching into another's internals.
pub mod hash;

pub use hash::{feature_bits, feature_key, fold_key, pair_hash, row_key, splitmix, SplitMix64};
