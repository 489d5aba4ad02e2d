//! tandem-runtime: what a robot controller needs of tandem's learned models, and nothing
//! of the learning. It loads the native model files (`.tndm`) that the `tandem` toolchain
//! writes and evaluates them without allocating in the control loop:
//!
//! - [`model`]: the file format ([`model::ModelFile`]: header, postcard payload, CRC-32)
//!   and the model types: [`model::RbfBoundary`] (Gamma and dGamma/dx on an f64 or AVX2
//!   f32 path), [`model::PairBoundaryEvaluator`] (Gamma and dGamma/dq of an arm pair),
//!   [`model::WorkspaceModel`] with [`model::joint_feasibility`], [`model::LpvDsModel`]
//!   (velocities, accelerations, the Lyapunov certificate check);
//! - [`kinematics`]: serial chains, arms, arm pairs and the feature vector the boundary is
//!   trained on; with the `setup` feature also the robot, setup and URDF description
//!   files the toolchain reads, so a controller builds its arm pair from the same files;
//! - [`gmm`]: the Gaussian mixture density (evaluation only; the toolchain fits it);
//! - [`output`]: atomic file outputs that never replace what tandem did not write (used
//!   by [`model::ModelFile::save`]).
//!
//! Dependencies: serde, postcard, crc32fast, nalgebra (no default features), thiserror,
//! libc; with `setup`, toml, urdf-rs and roxmltree. No solver, BLAS, plotting or thread
//! pool: see `runtime/README.md`.
pub mod gmm;
pub mod kinematics;
pub mod model;
pub mod output;

pub use gmm::{Gmm, GmmError};
pub use kinematics::{Arm, ArmPair, ArmState, Chain, KinematicsError};
pub use model::{
    joint_feasibility, LpvDsModel, Model, ModelError, ModelFile, ModelKind, ModelMeta,
    PairBoundaryEvaluator, RbfBoundary, ValidationError, WorkspaceModel,
};

// The README's controller loop, compiled as a doctest so that it cannot rot.
#[cfg(all(doctest, feature = "setup"))]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
