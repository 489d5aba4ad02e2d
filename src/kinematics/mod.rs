//! Kinematics: robot and multi-arm setup descriptions, forward kinematics of serial
//! chains (DH tables and URDF), collision points and their analytic position Jacobians,
//! and the feature vector of an arm pair.
//!
//! All of it lives in the runtime crate (`tandem_runtime::kinematics`, with its `setup`
//! feature for the description files), so that a controller builds its arm pair with the
//! code and from the files the boundary was trained on; this module re-exports it under
//! the toolchain's paths.
//!
//! Everything here is in SI units (m, rad); description files carry explicit units and
//! are converted on load.
pub use tandem_runtime::kinematics::{arm, chain, error, robot, setup, units, urdf};
pub use tandem_runtime::kinematics::{urdf_robot_source, UrdfRobotSource};

pub use arm::{Arm, ArmPair, ArmState, PointJacobians};
pub use chain::{Anchor, Chain, ChainJoint, ChainState, JointKind, JointLimits, PointPlacement};
pub use error::KinematicsError;
pub use robot::{CollisionPoint, Robot};
pub use setup::{
    BandMeasure, GridAxisSpec, HalfSpace, LabelRule, LabelSpec, MeshLabelSpec, Setup, SetupArm,
};

pub mod collision;
pub mod spheres;

/// A configuration drawn uniformly within every joint's limits: the random poses the
/// sphere-cover check and the geometry tests use.
pub fn uniform_configuration(robot: &Robot, rng: &mut crate::util::SplitMix64) -> Vec<f64> {
    robot
        .chain()
        .joints()
        .iter()
        .map(|j| j.limits.lower + (j.limits.upper - j.limits.lower) * collision::mesh::unit(rng))
        .collect()
}
