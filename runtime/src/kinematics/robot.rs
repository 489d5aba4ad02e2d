//! The robot: a kinematic chain with its collision points (spheres), joint-sign
//! convention and frame names. This module owns the data; reading robot description
//! files (TOML, DH or URDF) is `robot_file`'s, behind the `setup` feature.

use std::path::PathBuf;

use serde::Deserialize;

use super::chain::{Chain, ChainJoint, PointPlacement};
use super::error::{KinematicsError, Result};

/// A sphere on the arm used for self-collision labels and features.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionPoint {
    pub name: String,
    pub placement: PointPlacement,
    /// Sphere radius in m.
    pub radius: f64,
}

/// How this file's joint angles relate to the ROS URDF / controller convention.
#[derive(Debug, Clone, PartialEq)]
pub struct SignConvention {
    pub name: String,
    /// `q_here[i] = signs[i] * q_urdf[i]`.
    pub ros_urdf_signs: Vec<f64>,
}

/// Where the chain came from.
#[derive(Debug, Clone, PartialEq)]
pub enum ChainSource {
    Dh {
        convention: DhConvention,
    },
    Urdf {
        file: PathBuf,
        base_link: String,
        tip_link: String,
    },
}

/// A robot arm: a kinematic chain plus its collision points.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub name: String,
    pub description: String,
    pub source: ChainSource,
    pub convention: SignConvention,
    chain: Chain,
    points: Vec<CollisionPoint>,
    frame_names: Vec<String>,
}

impl Robot {
    /// Assembles a robot from parts (used by the DH and URDF loaders and by tests).
    pub fn from_parts(
        name: String,
        description: String,
        source: ChainSource,
        convention: SignConvention,
        chain: Chain,
        points: Vec<CollisionPoint>,
        frame_names: Vec<String>,
    ) -> Self {
        Robot {
            name,
            description,
            source,
            convention,
            chain,
            points,
            frame_names,
        }
    }

    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    pub fn joints(&self) -> &[ChainJoint] {
        self.chain.joints()
    }

    pub fn points(&self) -> &[CollisionPoint] {
        &self.points
    }

    /// Names of frames 0..=dof (DH: "0".."n"; URDF: link names).
    pub fn frame_names(&self) -> &[String] {
        &self.frame_names
    }

    /// Checks a joint vector's length and values.
    pub fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(KinematicsError::JointCount {
                robot: self.name.clone(),
                expected: self.dof(),
                got: q.len(),
            });
        }
        Ok(())
    }
}

/// The DH variant of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DhConvention {
    /// Distal: `Rz(theta) Tz(d) Tx(a) Rx(alpha)`, joint i turns about z of frame i-1.
    Standard,
    /// Proximal (Craig): `Rx(alpha) Tx(a) Rz(theta) Tz(d)`, joint i turns about z of frame i.
    Modified,
}

#[cfg(feature = "setup")]
pub use super::robot_file::MAX_PLAUSIBLE_REACH_M;
