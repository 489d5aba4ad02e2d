//! Kinematics: serial chains (DH tables and URDF reduced to one form), forward
//! kinematics, collision points and their analytic position Jacobians, arms placed in
//! the world, and the feature vector of an arm pair that the boundary is trained on.
//!
//! Everything here is in SI units (m, rad). With the `setup` feature this module also
//! reads the robot and setup description files (TOML with explicit units, URDF), so that
//! a controller builds its [`ArmPair`] from the files the boundary was trained on
//! ([`Setup::from_file`] then [`Setup::arm_pair`]); without it, chains are built in code
//! ([`ChainJoint::dh_standard`], [`Chain::new`], [`Robot::from_parts`], [`Arm::new`]).
pub mod arm;
pub mod chain;
pub mod error;
pub mod robot;
#[cfg(feature = "setup")]
mod robot_file;
#[cfg(feature = "setup")]
pub mod setup;
#[cfg(feature = "setup")]
pub mod units;
#[cfg(feature = "setup")]
pub mod urdf;
#[cfg(feature = "setup")]
pub use robot_file::{urdf_robot_source, UrdfRobotSource};

pub use arm::{Arm, ArmPair, ArmState, PointJacobians};
pub use chain::{Anchor, Chain, ChainJoint, JointKind, JointLimits, PointPlacement};
pub use error::KinematicsError;
pub use robot::{CollisionPoint, Robot};
#[cfg(feature = "setup")]
pub use setup::{
    BandMeasure, BoundaryHyperParameters, GridAxisSpec, HalfSpace, LabelRule, LabelSpec,
    MeshLabelSpec, Setup, SetupArm,
};
