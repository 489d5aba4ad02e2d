//! Self-collision (SCA) data: joint grids over each arm's configurations, end-effector
//! filtering, sphere-distance labels, and the enumeration of configuration pairs (pruned
//! by a spatial index, or brute force), on the grid or at random off-grid
//! configurations. Files are the dataset stage's business: this stage streams kept
//! pairs to a [`PairSink`].
pub mod grid;
pub mod label;
pub mod pairing;
pub mod sample;

pub use grid::{grid_summary, ArmGrid, GridError, GridSummary, JointGrid};
pub use label::{BoundaryLabel, PairLabeler};
pub use pairing::{feature_bits, ArmConfigs, PairingMode};
pub use sample::{
    axis_span, pair_hash, sample_random, splitmix, GridSampleParams, PairRows, PairSink,
    PreparedPair, RowSelection, SampleError, SampleSummary, Shard, Subsample,
};
