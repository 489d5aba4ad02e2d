//! An arm is a robot placed in the world by a base pose. This module evaluates its
//! collision points, their Jacobians, and the feature vector of a pair of arms
//! (`f(q_i, q_j)`: the points of arm i then arm j, xyz each, in the world frame).

use std::sync::Arc;

use nalgebra::{DMatrix, IsometryMatrix3, Point3, Vector3};

use super::chain::{Anchor, ChainState, JointKind, PointPlacement};
use super::error::Result;
use super::robot::Robot;

/// A robot at a fixed base pose in the world.
#[derive(Debug, Clone)]
pub struct Arm {
    pub name: String,
    pub robot: Arc<Robot>,
    pub base: IsometryMatrix3<f64>,
}

/// Reusable buffers for one arm's kinematics: nothing is allocated per evaluation.
#[derive(Debug, Clone)]
pub struct ArmState {
    pub chain: ChainState,
    /// World positions of the collision points, in the robot file's order.
    pub points: Vec<Point3<f64>>,
    // Per-frame sums used by the vector-Jacobian product.
    moment: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
}

impl ArmState {
    pub fn end_effector(&self) -> Point3<f64> {
        Point3::from(self.chain.end_effector.translation.vector)
    }
}

/// Position Jacobians of every collision point: `3 x dof` each, column-wise.
#[derive(Debug, Clone)]
pub struct PointJacobians {
    dof: usize,
    columns: Vec<Vector3<f64>>,
}

impl PointJacobians {
    /// The columns (one per joint) of point `p`'s Jacobian.
    pub fn point(&self, p: usize) -> &[Vector3<f64>] {
        &self.columns[p * self.dof..(p + 1) * self.dof]
    }

    pub fn point_count(&self) -> usize {
        self.columns.len() / self.dof.max(1)
    }

    /// The stacked `(3 m) x dof` matrix.
    pub fn to_matrix(&self) -> DMatrix<f64> {
        let m = self.point_count();
        DMatrix::from_fn(3 * m, self.dof, |r, c| {
            self.columns[(r / 3) * self.dof + c][r % 3]
        })
    }
}

impl Arm {
    pub fn new(name: impl Into<String>, robot: Arc<Robot>, base: IsometryMatrix3<f64>) -> Self {
        Arm {
            name: name.into(),
            robot,
            base,
        }
    }

    pub fn dof(&self) -> usize {
        self.robot.dof()
    }

    pub fn point_count(&self) -> usize {
        self.robot.points().len()
    }

    pub fn new_state(&self) -> ArmState {
        let n = self.dof();
        ArmState {
            chain: ChainState::new(n),
            points: vec![Point3::origin(); self.point_count()],
            moment: vec![Vector3::zeros(); n + 1],
            force: vec![Vector3::zeros(); n + 1],
        }
    }

    pub fn new_jacobians(&self) -> PointJacobians {
        PointJacobians {
            dof: self.dof(),
            columns: vec![Vector3::zeros(); self.dof() * self.point_count()],
        }
    }

    /// Forward kinematics of every frame and collision point. `q` must have `dof` values;
    /// use [`Arm::forward_checked`] for untrusted input.
    #[inline]
    pub fn forward(&self, q: &[f64], state: &mut ArmState) {
        self.robot.chain().forward(&self.base, q, &mut state.chain);
        self.update_points(state);
    }

    /// Recomputes the collision points from the frames in `state` (after the chain's
    /// `forward*` methods).
    #[inline]
    pub fn update_points(&self, state: &mut ArmState) {
        for (out, p) in state.points.iter_mut().zip(self.robot.points()) {
            *out = state.chain.point_position(&p.placement);
        }
    }

    /// [`Arm::forward`] after checking the length of `q`.
    pub fn forward_checked(&self, q: &[f64], state: &mut ArmState) -> Result<()> {
        self.robot.check_q(q)?;
        self.forward(q, state);
        Ok(())
    }

    /// Jacobians of all points at the state of the last [`Arm::forward`].
    pub fn point_jacobians(&self, state: &ArmState, out: &mut PointJacobians) {
        let n = self.dof();
        for (i, p) in self.robot.points().iter().enumerate() {
            self.robot.chain().point_jacobian(
                &state.chain,
                &p.placement,
                &mut out.columns[i * n..(i + 1) * n],
            );
        }
    }

    /// The vector-Jacobian product `sum_p J_p^T g_p` for gradients `g_p` with respect to
    /// each point's position (`grad` holds 3 values per point). This is how the runtime
    /// turns dGamma/dx into dGamma/dq in O(points + joints) without forming Jacobians.
    pub fn pull_back(&self, state: &mut ArmState, grad: &[f64], out: &mut [f64]) {
        let n = self.dof();
        debug_assert_eq!(grad.len(), 3 * self.point_count());
        debug_assert_eq!(out.len(), n);
        state.moment.iter_mut().for_each(|v| *v = Vector3::zeros());
        state.force.iter_mut().for_each(|v| *v = Vector3::zeros());
        let chain = &state.chain;
        let mut add = |a: &Anchor, w: f64, g: Vector3<f64>| {
            let p = chain.anchor_position(a);
            state.moment[a.frame] += p.coords.cross(&g) * w;
            state.force[a.frame] += g * w;
        };
        for (i, p) in self.robot.points().iter().enumerate() {
            let g = Vector3::new(grad[3 * i], grad[3 * i + 1], grad[3 * i + 2]);
            match &p.placement {
                PointPlacement::At(a) => add(a, 1.0, g),
                PointPlacement::Midpoint(a, b) => {
                    add(a, 0.5, g);
                    add(b, 0.5, g);
                }
            }
        }
        // Joint j (0-based) moves frames j+1..=n: sweep suffix sums from the tip.
        let mut moment = Vector3::zeros();
        let mut force = Vector3::zeros();
        for j in (0..n).rev() {
            moment += state.moment[j + 1];
            force += state.force[j + 1];
            let axis = chain.joint_axes[j];
            out[j] = match self.robot.joints()[j].kind {
                // g . (a x (p - c)) = a . ((p - c) x g) = a . (p x g - c x g)
                JointKind::Revolute => {
                    axis.dot(&(moment - chain.joint_origins[j].coords.cross(&force)))
                }
                JointKind::Prismatic => axis.dot(&force),
            };
        }
    }
}

/// Two arms whose self-collision boundary is learned together.
#[derive(Debug, Clone)]
pub struct ArmPair {
    pub first: Arm,
    pub second: Arm,
}

impl ArmPair {
    pub fn new(first: Arm, second: Arm) -> Self {
        ArmPair { first, second }
    }

    /// Length of `f(q_i, q_j)`: 3 values per point of both arms.
    pub fn feature_dim(&self) -> usize {
        3 * (self.first.point_count() + self.second.point_count())
    }

    pub fn dof(&self) -> usize {
        self.first.dof() + self.second.dof()
    }

    /// Writes `f(q_i, q_j)` into `out` after running FK on both arms.
    pub fn features(
        &self,
        qi: &[f64],
        qj: &[f64],
        si: &mut ArmState,
        sj: &mut ArmState,
        out: &mut [f64],
    ) {
        self.first.forward(qi, si);
        self.second.forward(qj, sj);
        write_features(&si.points, &sj.points, out);
    }

    /// The `feature_dim x (dof_i + dof_j)` Jacobian of `f`, block diagonal, at the states of
    /// the last [`ArmPair::features`] call.
    pub fn feature_jacobian(
        &self,
        si: &ArmState,
        sj: &ArmState,
        ji: &mut PointJacobians,
        jj: &mut PointJacobians,
    ) -> DMatrix<f64> {
        self.first.point_jacobians(si, ji);
        self.second.point_jacobians(sj, jj);
        let mut m = DMatrix::zeros(self.feature_dim(), self.dof());
        let (ri, ci) = (3 * self.first.point_count(), self.first.dof());
        m.view_mut((0, 0), (ri, ci)).copy_from(&ji.to_matrix());
        m.view_mut((ri, ci), (self.feature_dim() - ri, self.second.dof()))
            .copy_from(&jj.to_matrix());
        m
    }

    /// `J_f^T grad` split into the two arms' joint gradients.
    pub fn pull_back(
        &self,
        si: &mut ArmState,
        sj: &mut ArmState,
        grad: &[f64],
        out_i: &mut [f64],
        out_j: &mut [f64],
    ) {
        let split = 3 * self.first.point_count();
        self.first.pull_back(si, &grad[..split], out_i);
        self.second.pull_back(sj, &grad[split..], out_j);
    }
}

/// Lays out points of arm i then arm j as xyz triples.
#[inline]
pub fn write_features(pi: &[Point3<f64>], pj: &[Point3<f64>], out: &mut [f64]) {
    debug_assert_eq!(out.len(), 3 * (pi.len() + pj.len()));
    for (chunk, p) in out.chunks_exact_mut(3).zip(pi.iter().chain(pj)) {
        chunk.copy_from_slice(p.coords.as_slice());
    }
}
