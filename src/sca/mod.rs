//! Self-collision (SCA) data: joint grids over each arm's configurations, end-effector
//! filtering, labels from sphere distances (or from the arms' collision geometry:
//! `mesh_label`), and the enumeration of configuration pairs (pruned
//! by a spatial index, or brute force), on the grid or at random off-grid
//! configurations. Files are the dataset stage's business: this stage streams kept
//! pairs to a [`PairSink`].
pub mod grid;
pub mod label;
pub mod mesh_label;
pub mod pairing;
pub mod sample;

pub use grid::{grid_summary, ArmGrid, GridError, GridSummary, JointGrid};
pub use label::{BoundaryLabel, PairLabeler};
pub use mesh_label::{LabelTruth, MeshLabeler, MeshScratch, MeshTruthError, Truth};
pub use pairing::{ArmConfigs, PairingMode};
pub use sample::{
    axis_span, sample_random, GridSampleParams, PairRows, PairSink, PreparedPair, RowSelection,
    SampleError, SampleSummary, Shard, Subsample,
};
// The hashes live in `crate::util::hash` (the dataset files and the learners use them
// too); these paths are kept for callers that knew them here.
pub use crate::util::hash::{feature_bits, pair_hash, splitmix};
