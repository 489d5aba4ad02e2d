//! Dataset files: SCA datasets as directories of NPY arrays plus `meta.json`, written
//! atomically and streamed with bounded memory; info, stratified splits and subsamples,
//! shard merges, and CSV / SVM-light export.
pub mod npy;
pub mod output;
pub mod sca;

pub use output::{AtomicDir, AtomicFile, OutputError};
pub use sca::{
    export, grid_dataset_is_current, merge, sample_grid_to_dir, sample_random_to_dir, split,
    subsample, DatasetError, ExportFormat, LabelCounts, Sampling, ScaDataset, ScaMeta,
    WrittenDataset,
};
