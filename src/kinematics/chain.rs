//! Serial kinematic chains: joints as fixed transforms around a one-parameter motion,
//! forward kinematics of every frame, and position Jacobians of points attached to frames.
//!
//! Both DH tables and URDF chains are reduced to the same form,
//! `H_i = H_{i-1} * pre_i * M_i(q_i) * post_i`, where `M_i` rotates about (or slides
//! along) a unit axis through the origin of `pre_i`. Standard DH puts everything in
//! `post` (`pre = I`, axis z); modified DH splits it; URDF puts the joint origin in `pre`.

use nalgebra::{IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Unit, Vector3};

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// Position and velocity limits of one joint, in rad (rad/s) or m (m/s).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    pub velocity: f64,
}

/// One joint of a chain in the `pre * M(q) * post` form.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    pub name: String,
    pub kind: JointKind,
    pub limits: JointLimits,
    pub pre: IsometryMatrix3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub post: IsometryMatrix3<f64>,
    // Precomputed so the hot path can skip identity products and use the cheap
    // z-rotation form that every DH joint has.
    pre_is_identity: bool,
    axis_is_z: bool,
}

impl ChainJoint {
    pub fn new(
        name: impl Into<String>,
        kind: JointKind,
        limits: JointLimits,
        pre: IsometryMatrix3<f64>,
        axis: Unit<Vector3<f64>>,
        post: IsometryMatrix3<f64>,
    ) -> Self {
        let pre_is_identity = pre == IsometryMatrix3::identity();
        let axis_is_z = axis.into_inner() == Vector3::z();
        ChainJoint {
            name: name.into(),
            kind,
            limits,
            pre,
            axis,
            post,
            pre_is_identity,
            axis_is_z,
        }
    }

    /// The joint's motion `M(q)` given `sin q` and `cos q` (revolute) or `q` (prismatic).
    #[inline(always)]
    fn apply_motion(&self, frame: &mut IsometryMatrix3<f64>, q: f64) {
        match self.kind {
            JointKind::Revolute => {
                let (s, c) = q.sin_cos();
                if self.axis_is_z {
                    // R * Rz(q): only the first two columns change.
                    let m = frame.rotation.matrix_mut_unchecked();
                    let c0 = m.column(0).into_owned();
                    let c1 = m.column(1).into_owned();
                    m.set_column(0, &(c0 * c + c1 * s));
                    m.set_column(1, &(c1 * c - c0 * s));
                } else {
                    let r = Rotation3::from_axis_angle(&self.axis, q);
                    frame.rotation *= r;
                }
            }
            JointKind::Prismatic => {
                let t = frame.rotation * (self.axis.into_inner() * q);
                frame.translation.vector += t;
            }
        }
    }
}

/// A serial chain of joints with a tool transform after the last frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    joints: Vec<ChainJoint>,
    tool: IsometryMatrix3<f64>,
}

/// Where a collision point sits: the origin of `frame` shifted by `offset` (in that frame).
/// Frame 0 is the chain's base, frame `i` follows joint `i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    pub frame: usize,
    pub offset: Vector3<f64>,
}

impl Anchor {
    pub fn origin(frame: usize) -> Self {
        Anchor {
            frame,
            offset: Vector3::zeros(),
        }
    }
}

/// A point whose position is a function of the joint angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointPlacement {
    At(Anchor),
    Midpoint(Anchor, Anchor),
}

/// The results of forward kinematics for one configuration, reused across calls so the
/// hot path never allocates. Frames are in the arm's world frame (base pose applied).
#[derive(Debug, Clone)]
pub struct ChainState {
    /// `frames[0]` is the base, `frames[i]` the frame after joint `i`.
    pub frames: Vec<IsometryMatrix3<f64>>,
    /// The world axis of joint `i` (index `i - 1`).
    pub joint_axes: Vec<Vector3<f64>>,
    /// A point on the world axis of joint `i` (index `i - 1`).
    pub joint_origins: Vec<Point3<f64>>,
    /// The end-effector frame (last frame times the tool).
    pub end_effector: IsometryMatrix3<f64>,
}

impl ChainState {
    pub fn new(dof: usize) -> Self {
        ChainState {
            frames: vec![IsometryMatrix3::identity(); dof + 1],
            joint_axes: vec![Vector3::zeros(); dof],
            joint_origins: vec![Point3::origin(); dof],
            end_effector: IsometryMatrix3::identity(),
        }
    }

    /// World position of an anchor.
    #[inline]
    pub fn anchor_position(&self, a: &Anchor) -> Point3<f64> {
        let f = &self.frames[a.frame];
        Point3::from(f.translation.vector + f.rotation * a.offset)
    }

    /// World position of a placed point.
    #[inline]
    pub fn point_position(&self, p: &PointPlacement) -> Point3<f64> {
        match p {
            PointPlacement::At(a) => self.anchor_position(a),
            PointPlacement::Midpoint(a, b) => {
                nalgebra::center(&self.anchor_position(a), &self.anchor_position(b))
            }
        }
    }
}

impl Chain {
    pub fn new(joints: Vec<ChainJoint>, tool: IsometryMatrix3<f64>) -> Self {
        Chain { joints, tool }
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    pub fn tool(&self) -> &IsometryMatrix3<f64> {
        &self.tool
    }

    /// The anchor of the end effector (tool origin) expressed on the last frame.
    pub fn end_effector_anchor(&self) -> Anchor {
        Anchor {
            frame: self.dof(),
            offset: self.tool.translation.vector,
        }
    }

    /// Forward kinematics of every frame, starting from `base`. `q.len()` must equal
    /// [`Chain::dof`] (checked by the callers that take user input).
    #[inline]
    pub fn forward(&self, base: &IsometryMatrix3<f64>, q: &[f64], state: &mut ChainState) {
        debug_assert_eq!(q.len(), self.joints.len());
        let mut frame = *base;
        state.frames[0] = frame;
        for (i, (joint, &qi)) in self.joints.iter().zip(q).enumerate() {
            if !joint.pre_is_identity {
                frame *= joint.pre;
            }
            state.joint_axes[i] = frame.rotation * joint.axis.into_inner();
            state.joint_origins[i] = Point3::from(frame.translation.vector);
            joint.apply_motion(&mut frame, qi);
            frame *= joint.post;
            state.frames[i + 1] = frame;
        }
        state.end_effector = frame * self.tool;
    }

    /// Adds the position Jacobian (3 x dof, column `j` in `out[j]`) of an anchor, scaled by
    /// `weight`, to `out`. Requires a state from [`Chain::forward`].
    #[inline]
    pub fn accumulate_anchor_jacobian(
        &self,
        state: &ChainState,
        anchor: &Anchor,
        weight: f64,
        out: &mut [Vector3<f64>],
    ) {
        let p = state.anchor_position(anchor);
        // Joints after the anchor's frame do not move it.
        for (j, joint) in self.joints.iter().enumerate().take(anchor.frame) {
            let axis = state.joint_axes[j];
            let col = match joint.kind {
                JointKind::Revolute => axis.cross(&(p - state.joint_origins[j])),
                JointKind::Prismatic => axis,
            };
            out[j] += col * weight;
        }
    }

    /// Position Jacobian of a placed point into `out` (length dof), overwriting it.
    /// A midpoint's Jacobian is the mean of its two anchors' Jacobians.
    #[inline]
    pub fn point_jacobian(
        &self,
        state: &ChainState,
        point: &PointPlacement,
        out: &mut [Vector3<f64>],
    ) {
        out.iter_mut().for_each(|c| *c = Vector3::zeros());
        match point {
            PointPlacement::At(a) => self.accumulate_anchor_jacobian(state, a, 1.0, out),
            PointPlacement::Midpoint(a, b) => {
                self.accumulate_anchor_jacobian(state, a, 0.5, out);
                self.accumulate_anchor_jacobian(state, b, 0.5, out);
            }
        }
    }
}

/// A rotation from fixed-axis roll, pitch, yaw (URDF `rpy`): `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rotation_rpy(rpy: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

/// A rigid transform from a translation and fixed-axis roll, pitch, yaw.
pub fn transform_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        rotation_rpy(rpy),
    )
}

/// `Rz(theta) * Tz(d) * Tx(a) * Rx(alpha)`: one link of a standard (distal) DH table
/// without its joint variable.
pub fn dh_standard(a: f64, d: f64, alpha: f64, theta0: f64) -> IsometryMatrix3<f64> {
    let (st, ct) = theta0.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let r = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
    IsometryMatrix3::from_parts(
        Translation3::new(a * ct, a * st, d),
        Rotation3::from_matrix_unchecked(r),
    )
}

/// `Rx(alpha) * Tx(a)`: the part of a modified (proximal, Craig) DH link before the joint.
pub fn dh_modified_pre(a: f64, alpha: f64) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(a, 0.0, 0.0),
        Rotation3::from_axis_angle(&Vector3::x_axis(), alpha),
    )
}

/// `Rz(theta0) * Tz(d)`: the part of a modified DH link after the joint variable.
pub fn dh_modified_post(d: f64, theta0: f64) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(0.0, 0.0, d),
        Rotation3::from_axis_angle(&Vector3::z_axis(), theta0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rz(q: f64) -> IsometryMatrix3<f64> {
        IsometryMatrix3::from_parts(
            Translation3::identity(),
            Rotation3::from_axis_angle(&Vector3::z_axis(), q),
        )
    }

    #[test]
    fn standard_dh_link_matches_its_definition() {
        let (a, d, alpha, theta) = (0.3, 0.2, 0.7, -0.4);
        let expected = rz(theta)
            * Translation3::new(0.0, 0.0, d)
            * Translation3::new(a, 0.0, 0.0)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), alpha);
        let got = dh_standard(a, d, alpha, theta);
        assert!((got.to_homogeneous() - expected.to_homogeneous()).abs().max() < 1e-15);
    }

    #[test]
    fn z_shortcut_equals_general_rotation() {
        let limits = JointLimits {
            lower: -1.0,
            upper: 1.0,
            velocity: 1.0,
        };
        let tilt = Unit::new_normalize(Vector3::new(1e-300, 0.0, 1.0));
        let post = dh_standard(0.1, 0.2, 0.3, 0.4);
        let z = ChainJoint::new("z", JointKind::Revolute, limits, IsometryMatrix3::identity(), Vector3::z_axis(), post);
        let general = ChainJoint::new("g", JointKind::Revolute, limits, IsometryMatrix3::identity(), tilt, post);
        assert!(z.axis_is_z && !general.axis_is_z);
        let base = transform_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        let (mut a, mut b) = (base, base);
        z.apply_motion(&mut a, 0.83);
        general.apply_motion(&mut b, 0.83);
        assert!((a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-14);
    }
}
