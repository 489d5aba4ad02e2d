//! SCA dataset directories: `features.npy` (n x D f32: points of the first arm then the
//! second, xyz each, world frame), `labels.npy` (n i8: -1 collided, +1 boundary),
//! `pairs.npy` (n x 2 u64 grid indices, grid sampling), `joints.npy` (n x (dof_i + dof_j)
//! f32, optional), `multiplicity.npy` (n u64: the configuration pairs each row stands
//! for, when grid rows are distinct), `equivalents.npy` (distinct rows with joints kept:
//! every accepted configuration as (arm 0 or 1, grid index, its representative's grid
//! index), u64) and `meta.json` (provenance and counts). `np.load` opens each array.
//!
//! One file per seam: [`error`] (the stage's error type), [`meta`] (the `meta.json`
//! schema), [`write`] (streaming rows into a new directory, copying chosen rows),
//! [`read`] (opening, checking and reading a directory), [`split`] (stratified splits
//! and subsamples), [`merge`] (shards into the unsharded dataset), [`export`] (CSV /
//! SVM-light text) and [`sample`] (the sampling drivers that write one dataset per arm
//! pair).

mod error;
mod export;
mod merge;
mod meta;
mod read;
mod sample;
mod split;
mod write;

pub use error::DatasetError;
pub use export::{export, ExportFormat};
pub use merge::merge;
pub use meta::{
    sha256_hex, Derivation, LabelCounts, Sampling, ScaCounts, ScaMeta, SourceFile, SubsampleSpec,
};
pub use read::ScaDataset;
pub use sample::{
    grid_dataset_is_current, pair_dir_name, sample_grid_to_dir, sample_random_to_dir,
    WrittenDataset,
};
pub use split::{split, subsample};
pub use write::ScaWriter;

pub const FORMAT: &str = "tandem-sca-dataset";
pub const FORMAT_VERSION: u32 = 1;

// The files of a dataset directory.
const FEATURES: &str = "features.npy";
const LABELS: &str = "labels.npy";
const PAIRS: &str = "pairs.npy";
const JOINTS: &str = "joints.npy";
const MULTIPLICITY: &str = "multiplicity.npy";
const EQUIVALENTS: &str = "equivalents.npy";
const META: &str = "meta.json";
