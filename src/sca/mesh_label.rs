//! Labels of configuration pairs from the arms' real collision geometry ("mesh truth"):
//! the exact distance between the two arms' `<collision>` pieces
//! ([`crate::kinematics::collision::distance`]), collided at or below the setup's
//! safety distance, boundary within its mesh band, dropped otherwise.
//!
//! Pruning stays exact when every collision surface lies inside the arm's spheres (the
//! cover `tandem robot spheres` builds): then no two surfaces are closer than the
//! closest sphere surfaces, so a pair whose spheres are all farther apart than the band
//! cannot be kept. [`MeshLabeler::new`] checks that cover on every mesh vertex at 200
//! seeded configurations per arm and records the worst gap; pruned grid sampling
//! refuses a setup whose spheres do not cover (brute force still works).

use std::path::Path;
use std::sync::Arc;

use nalgebra::Point3;

use super::label::BoundaryLabel;
use crate::kinematics::collision::distance::{
    closest_links_to, ArmShapes, ClosestLinks, PosedPieces, Precision,
};
use crate::kinematics::collision::{CollisionError, CollisionModel, PackagePaths};
use crate::kinematics::robot::ChainSource;
use crate::kinematics::{ArmState, MeshLabelSpec, Setup};
use crate::util::SplitMix64;

/// Which distance labels a dataset: what a sampling job is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Truth {
    /// The spheres, by the setup's `[labels]` rule.
    #[default]
    Spheres,
    /// The arms' collision geometry (meshes and URDF primitives).
    Mesh,
}

impl Truth {
    pub fn is_spheres(&self) -> bool {
        *self == Truth::Spheres
    }
}

/// Which distance decided a dataset's labels, with its thresholds: what `meta.json`
/// records.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelTruth {
    /// The spheres' distances by the dataset's `rule`, `boundary` and `band`.
    #[default]
    Spheres,
    /// The distance between the arms' collision geometry: collided at or below
    /// `safety`, boundary within `band` (m).
    Mesh { safety: f64, band: [f64; 2] },
}

impl LabelTruth {
    pub fn is_spheres(&self) -> bool {
        *self == LabelTruth::Spheres
    }

    /// One line for reports: "spheres" or "mesh (collided <= 0 m, boundary 0.1-0.13 m)".
    pub fn describe(&self) -> String {
        match self {
            LabelTruth::Spheres => "spheres".into(),
            LabelTruth::Mesh { safety, band } => format!(
                "mesh (collision geometry: collided at <= {safety} m, boundary {}-{} m)",
                band[0], band[1]
            ),
        }
    }
}

/// Why mesh truth cannot label a setup's arm pair.
#[derive(Debug, thiserror::Error)]
pub enum MeshTruthError {
    #[error("arm `{arm}` ({robot}): mesh truth needs the collision geometry of a URDF robot; this robot is built from DH parameters")]
    NoGeometry { arm: String, robot: String },
    #[error("{0}")]
    Collision(#[from] CollisionError),
    #[error("arm `{arm}`: {message}")]
    Shapes { arm: String, message: String },
    #[error("{setup}: [labels]: mesh truth needs mesh_band = [b-, b+] (m): the sphere band gives none when sphere radii differ on a centre band")]
    NoBand { setup: String },
}

/// Decides labels for one arm pair from its collision geometry.
#[derive(Clone)]
pub struct MeshLabeler {
    shapes: [Arc<ArmShapes>; 2],
    spec: MeshLabelSpec,
    radii: [Vec<f64>; 2],
    /// Per arm the largest distance of a mesh vertex outside every sphere over the
    /// checked configurations (0 when the spheres cover the geometry).
    cover_gap: [f64; 2],
}

/// Reused buffers of [`MeshLabeler`] (one per thread).
#[derive(Debug, Default, Clone)]
pub struct MeshScratch {
    posed: [PosedPieces; 2],
    pairs: Vec<(f64, u32, u32)>,
}

impl MeshLabeler {
    /// Loads both arms' collision geometry (robot files relative to the setup file;
    /// `package://` names through `packages`) and checks the sphere cover.
    pub fn new(
        setup: &Setup,
        pair: usize,
        packages: &PackagePaths,
    ) -> Result<Self, MeshTruthError> {
        let spec = setup.labels.mesh.ok_or_else(|| MeshTruthError::NoBand {
            setup: setup.path.display().to_string(),
        })?;
        let (i, j) = setup.pairs[pair];
        let dir = setup.path.parent().unwrap_or(Path::new(""));
        let mut shapes = Vec::with_capacity(2);
        let mut cover_gap = [0.0; 2];
        for (k, a) in [&setup.arms[i], &setup.arms[j]].into_iter().enumerate() {
            if !matches!(a.arm.robot.source, ChainSource::Urdf { .. }) {
                return Err(MeshTruthError::NoGeometry {
                    arm: a.arm.name.clone(),
                    robot: a.robot_file.display().to_string(),
                });
            }
            let model = CollisionModel::load(&dir.join(&a.robot_file), packages)?;
            cover_gap[k] = cover_gap_of(&model, a);
            let s = ArmShapes::new(&model).map_err(|e| MeshTruthError::Shapes {
                arm: a.arm.name.clone(),
                message: e.to_string(),
            })?;
            shapes.push(Arc::new(s));
        }
        let radii = [i, j].map(|a| {
            setup.arms[a]
                .arm
                .robot
                .points()
                .iter()
                .map(|p| p.radius)
                .collect()
        });
        let second = shapes.pop().expect("two arms");
        let first = shapes.pop().expect("two arms");
        Ok(MeshLabeler {
            shapes: [first, second],
            spec,
            radii,
            cover_gap,
        })
    }

    pub fn spec(&self) -> MeshLabelSpec {
        self.spec
    }

    pub fn truth(&self) -> LabelTruth {
        LabelTruth::Mesh {
            safety: self.spec.safety,
            band: self.spec.band,
        }
    }

    pub fn shapes(&self) -> [&ArmShapes; 2] {
        [&self.shapes[0], &self.shapes[1]]
    }

    /// Per arm, how far a mesh vertex lay outside every sphere (0: covered).
    pub fn cover_gap(&self) -> [f64; 2] {
        self.cover_gap
    }

    pub fn spheres_cover(&self) -> bool {
        self.cover_gap.iter().all(|g| *g <= 0.0)
    }

    /// The largest sphere-centre distance at which a pair can be kept (when the spheres
    /// cover the geometry): the band's top plus the largest radii sum.
    pub fn reach(&self) -> f64 {
        let max = |r: &[f64]| r.iter().cloned().fold(0.0, f64::max);
        self.spec.band[1] + max(&self.radii[0]) + max(&self.radii[1])
    }

    /// The closest links of two posed arms when they are within the band's top
    /// (`None`: farther apart, not kept), to the precision a label needs
    /// ([`Self::label_distance`]).
    pub fn closest(
        &self,
        a: &ArmState,
        b: &ArmState,
        scratch: &mut MeshScratch,
    ) -> Option<ClosestLinks> {
        self.closest_to(a, b, self.spec.band[1], self.label_precision(), scratch)
    }

    /// The exact closest links of two posed arms when they are within `cutoff` (m).
    pub fn closest_within(
        &self,
        a: &ArmState,
        b: &ArmState,
        cutoff: f64,
        scratch: &mut MeshScratch,
    ) -> Option<ClosestLinks> {
        self.closest_to(a, b, cutoff, Precision::EXACT, scratch)
    }

    /// The distance that decides a label, when within `cutoff`: exact at or above the
    /// band's bottom; below it only known to be below, and at most the safety distance
    /// exactly when the true distance is. [`Self::classify`] gives it the label of the
    /// exact distance, at a fraction of the cost (the search stops refining a distance
    /// that can only be dropped or collided).
    pub fn label_distance(
        &self,
        a: &ArmState,
        b: &ArmState,
        cutoff: f64,
        scratch: &mut MeshScratch,
    ) -> Option<f64> {
        self.closest_to(a, b, cutoff, self.label_precision(), scratch)
            .map(|c| c.distance)
    }

    fn label_precision(&self) -> Precision {
        Precision::label(self.spec.band[0], self.spec.safety)
    }

    fn closest_to(
        &self,
        a: &ArmState,
        b: &ArmState,
        cutoff: f64,
        precision: Precision,
        scratch: &mut MeshScratch,
    ) -> Option<ClosestLinks> {
        if self.spheres_cover() && self.sphere_gap(&a.points, &b.points) > cutoff {
            return None;
        }
        let [pa, pb] = &mut scratch.posed;
        self.shapes[0].pose(&a.chain.frames, pa);
        self.shapes[1].pose(&b.chain.frames, pb);
        closest_links_to(
            &self.shapes[0],
            pa,
            &self.shapes[1],
            pb,
            cutoff,
            precision,
            &mut scratch.pairs,
        )
    }

    /// The label of a mesh distance (`None`: beyond the band's top).
    pub fn classify(&self, distance: Option<f64>) -> Option<BoundaryLabel> {
        let d = distance?;
        if d <= self.spec.safety {
            Some(BoundaryLabel::Collided)
        } else if d >= self.spec.band[0] && d <= self.spec.band[1] {
            Some(BoundaryLabel::Boundary)
        } else {
            None
        }
    }

    pub fn label(
        &self,
        a: &ArmState,
        b: &ArmState,
        scratch: &mut MeshScratch,
    ) -> Option<BoundaryLabel> {
        self.classify(self.closest(a, b, scratch).map(|c| c.distance))
    }

    /// The smallest gap between the two arms' sphere surfaces.
    fn sphere_gap(&self, a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
        let mut best = f64::INFINITY;
        for (p, ra) in a.iter().zip(&self.radii[0]) {
            for (q, rb) in b.iter().zip(&self.radii[1]) {
                best = best.min((p - q).norm() - ra - rb);
            }
        }
        best
    }
}

/// How far any mesh vertex of `model` lies outside every sphere of the arm, over 200
/// seeded configurations within the joint limits (0 when all are inside).
fn cover_gap_of(model: &CollisionModel, arm: &crate::kinematics::SetupArm) -> f64 {
    let vertices: Vec<(usize, Vec<Point3<f64>>)> = model
        .links
        .iter()
        .map(|l| (l.frame, l.vertices()))
        .collect();
    let radii: Vec<f64> = arm.arm.robot.points().iter().map(|p| p.radius).collect();
    let mut rng = SplitMix64::new(0x6d65_7368);
    let mut state = arm.arm.new_state();
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let q = crate::kinematics::uniform_configuration(&arm.arm.robot, &mut rng);
        arm.arm.forward(&q, &mut state);
        for (frame, vs) in &vertices {
            let f = state.chain.frames[*frame];
            for v in vs {
                let w = f * v;
                let gap = state
                    .points
                    .iter()
                    .zip(&radii)
                    .map(|(c, r)| (w - c).norm() - r)
                    .fold(f64::INFINITY, f64::min);
                worst = worst.max(gap);
            }
        }
    }
    worst
}
