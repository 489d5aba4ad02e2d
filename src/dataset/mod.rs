//! Dataset files: SCA datasets as directories of NPY arrays plus `meta.json`, written
//! atomically and streamed with bounded memory; info, stratified splits and subsamples,
//! shard merges, and CSV / SVM-light export; workspace datasets (end-effector positions
//! of one arm in its base frame, [`workspace`]).
pub mod npy;
pub mod output;
pub mod sca;
pub mod stream;
pub mod workspace;

pub use output::{
    check_destination, create_dataset_dir, write_dir_atomic, write_file_atomic,
    write_file_atomic_as, AtomicDir, AtomicFile, OutputError, Owned, DATASET,
};
pub use sca::{
    export, grid_dataset_is_current, merge, sample_grid_to_dir, sample_random_to_dir, split,
    subsample, DatasetError, ExportFormat, LabelCounts, Sampling, ScaDataset, ScaMeta,
    WrittenDataset,
};
pub use workspace::{
    load_points, sample_workspace, sample_workspace_to_dir, LoadedPoints, WorkspaceGridParams,
    WorkspaceMeta, WorkspacePoints, WrittenWorkspace,
};
