//! Self-collision (SCA) data: joint grids over each arm's configurations, end-effector
//! filtering, and (with the dataset issue) sphere-distance labels and pair enumeration.
pub mod grid;

pub use grid::{grid_summary, ArmGrid, GridError, GridSummary, JointGrid};
