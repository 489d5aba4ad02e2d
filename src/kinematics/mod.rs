//! Kinematics: robot and multi-arm setup descriptions, forward kinematics of serial
//! chains (DH tables and URDF), collision points and their analytic position Jacobians,
//! and the feature vector of an arm pair.
//!
//! Everything here is in SI units (m, rad); description files carry explicit units and
//! are converted on load.
pub mod arm;
pub mod chain;
pub mod error;
pub mod robot;
pub mod setup;
pub mod units;
pub mod urdf;

pub use arm::{Arm, ArmPair, ArmState, PointJacobians};
pub use chain::{Anchor, Chain, ChainJoint, JointKind, JointLimits, PointPlacement};
pub use error::KinematicsError;
pub use robot::{CollisionPoint, Robot};
pub use setup::{GridAxisSpec, HalfSpace, LabelRule, LabelSpec, Setup, SetupArm};
