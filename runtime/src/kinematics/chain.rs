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

/// An elementary factor of a link transform. DH links are products of axis rotations
/// and translations; applying them one by one costs a third of a general 3x4 product,
/// and quarter turns (alpha = +-90 deg, as on most arms) cost no multiplication at all.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    RotX {
        c: f64,
        s: f64,
    },
    /// `Rx(+-pi/2)`: a signed column swap.
    RotXQuarter {
        s: f64,
    },
    RotZ {
        c: f64,
        s: f64,
    },
    TransX(f64),
    TransZ(f64),
    Rigid(IsometryMatrix3<f64>),
}

/// Up to four steps stored inline (no allocation, no pointer chase on the hot path).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Steps {
    steps: [Step; 4],
    len: usize,
}

impl Steps {
    fn new(list: &[Step]) -> Self {
        let mut steps = [Step::TransX(0.0); 4];
        steps[..list.len()].copy_from_slice(list);
        Steps {
            steps,
            len: list.len(),
        }
    }

    /// Factors of `Rz(theta0) Tz(d) Tx(a) Rx(alpha)`, leaving out the identities.
    fn dh(theta0: f64, d: f64, a: f64, alpha: f64) -> Self {
        let mut list = Vec::with_capacity(4);
        if theta0 != 0.0 {
            let (s, c) = theta0.sin_cos();
            list.push(Step::RotZ { c, s });
        }
        if d != 0.0 {
            list.push(Step::TransZ(d));
        }
        if a != 0.0 {
            list.push(Step::TransX(a));
        }
        if alpha != 0.0 {
            list.push(rot_x(alpha));
        }
        Steps::new(&list)
    }

    #[inline(always)]
    fn apply(&self, frame: &mut IsometryMatrix3<f64>) {
        for step in &self.steps[..self.len] {
            apply_step(frame, step);
        }
    }
}

fn rot_x(alpha: f64) -> Step {
    let (s, c) = alpha.sin_cos();
    // A converted 90 deg leaves cos = 6e-17; the table means an exact quarter turn.
    if c.abs() < 1e-12 {
        Step::RotXQuarter { s: s.signum() }
    } else {
        Step::RotX { c, s }
    }
}

#[inline(always)]
fn apply_step(frame: &mut IsometryMatrix3<f64>, step: &Step) {
    match *step {
        Step::RotZ { c, s } => rotate_columns(frame, 0, 1, c, s),
        Step::RotX { c, s } => rotate_columns(frame, 1, 2, c, s),
        Step::RotXQuarter { s } => {
            let m = frame.rotation.matrix_mut_unchecked();
            let c1 = m.column(1).into_owned();
            let c2 = m.column(2).into_owned();
            m.set_column(1, &(c2 * s));
            m.set_column(2, &(c1 * -s));
        }
        Step::TransX(a) => {
            let col = frame.rotation.matrix().column(0) * a;
            frame.translation.vector += col;
        }
        Step::TransZ(d) => {
            let col = frame.rotation.matrix().column(2) * d;
            frame.translation.vector += col;
        }
        Step::Rigid(t) => *frame *= t,
    }
}

/// `R * Rot(q)` for a rotation about axis k of the frame, which mixes columns `i` and `j`.
#[inline(always)]
fn rotate_columns(frame: &mut IsometryMatrix3<f64>, i: usize, j: usize, c: f64, s: f64) {
    let m = frame.rotation.matrix_mut_unchecked();
    let ci = m.column(i).into_owned();
    let cj = m.column(j).into_owned();
    m.set_column(i, &(ci * c + cj * s));
    m.set_column(j, &(cj * c - ci * s));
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
    // The same transforms as elementary steps, for the hot path.
    pre_steps: Steps,
    post_steps: Steps,
    axis_is_z: bool,
}

impl ChainJoint {
    /// A joint with general transforms (URDF): `pre * M(q) * post`.
    pub fn new(
        name: impl Into<String>,
        kind: JointKind,
        limits: JointLimits,
        pre: IsometryMatrix3<f64>,
        axis: Unit<Vector3<f64>>,
        post: IsometryMatrix3<f64>,
    ) -> Self {
        let rigid = |t: IsometryMatrix3<f64>| {
            if t == IsometryMatrix3::identity() {
                Steps::new(&[])
            } else {
                Steps::new(&[Step::Rigid(t)])
            }
        };
        ChainJoint {
            name: name.into(),
            kind,
            limits,
            pre_steps: rigid(pre),
            post_steps: rigid(post),
            pre,
            axis,
            post,
            axis_is_z: axis.into_inner() == Vector3::z(),
        }
    }

    /// A standard (distal) DH link: `Rz(q + theta0) Tz(d) Tx(a) Rx(alpha)` (revolute) or
    /// `Rz(theta0) Tz(d + q) Tx(a) Rx(alpha)` (prismatic). Rz and Tz commute, so the joint
    /// variable acts first in both cases.
    pub fn dh_standard(
        name: impl Into<String>,
        kind: JointKind,
        limits: JointLimits,
        [a, d, alpha, theta0]: [f64; 4],
    ) -> Self {
        ChainJoint {
            name: name.into(),
            kind,
            limits,
            pre: IsometryMatrix3::identity(),
            axis: Vector3::z_axis(),
            post: dh_standard(a, d, alpha, theta0),
            pre_steps: Steps::new(&[]),
            post_steps: Steps::dh(theta0, d, a, alpha),
            axis_is_z: true,
        }
    }

    /// A modified (proximal, Craig) DH link: `Rx(alpha) Tx(a) Rz(q + theta0) Tz(d)`.
    pub fn dh_modified(
        name: impl Into<String>,
        kind: JointKind,
        limits: JointLimits,
        [a, d, alpha, theta0]: [f64; 4],
    ) -> Self {
        let mut pre = Vec::new();
        if alpha != 0.0 {
            pre.push(rot_x(alpha));
        }
        if a != 0.0 {
            pre.push(Step::TransX(a));
        }
        ChainJoint {
            name: name.into(),
            kind,
            limits,
            pre: dh_modified_pre(a, alpha),
            axis: Vector3::z_axis(),
            post: dh_modified_post(d, theta0),
            pre_steps: Steps::new(&pre),
            post_steps: Steps::dh(theta0, d, 0.0, 0.0),
            axis_is_z: true,
        }
    }

    /// Applies the joint's motion `M(q)` to `frame`, given `(sin q, cos q)` for a
    /// revolute joint (ignored for a prismatic one).
    #[inline(always)]
    fn apply_motion(&self, frame: &mut IsometryMatrix3<f64>, q: f64, (s, c): (f64, f64)) {
        match self.kind {
            JointKind::Revolute if self.axis_is_z => rotate_columns(frame, 0, 1, c, s),
            JointKind::Revolute => frame.rotation *= Rotation3::from_axis_angle(&self.axis, q),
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

    /// An upper bound of the distance from the base to any frame or the end effector
    /// at any q: the lengths of every fixed transform, the prismatic travel and the tool.
    pub fn reach_bound(&self) -> f64 {
        let joints: f64 = self
            .joints
            .iter()
            .map(|j| {
                let travel = match j.kind {
                    JointKind::Prismatic => j.limits.lower.abs().max(j.limits.upper.abs()),
                    JointKind::Revolute => 0.0,
                };
                j.pre.translation.vector.norm() + j.post.translation.vector.norm() + travel
            })
            .sum();
        joints + self.tool.translation.vector.norm()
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
            let trig = match joint.kind {
                JointKind::Revolute => qi.sin_cos(),
                JointKind::Prismatic => (0.0, 1.0),
            };
            Self::advance(joint, &mut frame, qi, trig, i, state);
        }
        state.end_effector = frame * self.tool;
    }

    /// [`Chain::forward`] with `(sin q_i, cos q_i)` given: grids tabulate them once per
    /// value instead of once per configuration.
    #[inline]
    pub fn forward_trig(
        &self,
        base: &IsometryMatrix3<f64>,
        q: &[f64],
        trig: &[(f64, f64)],
        state: &mut ChainState,
    ) {
        self.forward_from(0, base, q, trig, state);
    }

    /// Recomputes frames `first + 1..=dof` from `state.frames[first]` (or from `base` when
    /// `first == 0`), keeping the earlier frames: enumerating a grid with the last joint
    /// fastest touches only the last links for most configurations.
    #[inline]
    pub fn forward_from(
        &self,
        first: usize,
        base: &IsometryMatrix3<f64>,
        q: &[f64],
        trig: &[(f64, f64)],
        state: &mut ChainState,
    ) {
        debug_assert_eq!(q.len(), self.joints.len());
        debug_assert_eq!(trig.len(), self.joints.len());
        let mut frame = if first == 0 {
            state.frames[0] = *base;
            *base
        } else {
            state.frames[first]
        };
        for i in first..self.joints.len() {
            Self::advance(&self.joints[i], &mut frame, q[i], trig[i], i, state);
        }
        state.end_effector = frame * self.tool;
    }

    #[inline(always)]
    fn advance(
        joint: &ChainJoint,
        frame: &mut IsometryMatrix3<f64>,
        q: f64,
        trig: (f64, f64),
        i: usize,
        state: &mut ChainState,
    ) {
        joint.pre_steps.apply(frame);
        state.joint_axes[i] = if joint.axis_is_z {
            frame.rotation.matrix().column(2).into_owned()
        } else {
            frame.rotation * joint.axis.into_inner()
        };
        state.joint_origins[i] = Point3::from(frame.translation.vector);
        joint.apply_motion(frame, q, trig);
        joint.post_steps.apply(frame);
        state.frames[i + 1] = *frame;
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
    IsometryMatrix3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation_rpy(rpy))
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
        assert!(
            (got.to_homogeneous() - expected.to_homogeneous())
                .abs()
                .max()
                < 1e-15
        );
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
        let z = ChainJoint::new(
            "z",
            JointKind::Revolute,
            limits,
            IsometryMatrix3::identity(),
            Vector3::z_axis(),
            post,
        );
        let general = ChainJoint::new(
            "g",
            JointKind::Revolute,
            limits,
            IsometryMatrix3::identity(),
            tilt,
            post,
        );
        assert!(z.axis_is_z && !general.axis_is_z);
        let base = transform_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        let (mut a, mut b) = (base, base);
        z.apply_motion(&mut a, 0.83, 0.83f64.sin_cos());
        general.apply_motion(&mut b, 0.83, 0.83f64.sin_cos());
        assert!((a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-14);
    }

    #[test]
    fn elementary_steps_equal_the_link_transforms() {
        let limits = JointLimits {
            lower: -1.0,
            upper: 1.0,
            velocity: 1.0,
        };
        let base = transform_xyz_rpy([0.1, -0.2, 0.3], [0.4, 0.5, -0.6]);
        for params in [
            [0.0, 0.34, std::f64::consts::FRAC_PI_2, 0.0],
            [0.2, -0.1, 0.7, 0.3],
            [0.1, 0.0, -std::f64::consts::FRAC_PI_2, -0.2],
        ] {
            for (joint, pre, post) in [
                (
                    ChainJoint::dh_standard("s", JointKind::Revolute, limits, params),
                    IsometryMatrix3::identity(),
                    dh_standard(params[0], params[1], params[2], params[3]),
                ),
                (
                    ChainJoint::dh_modified("m", JointKind::Revolute, limits, params),
                    dh_modified_pre(params[0], params[2]),
                    dh_modified_post(params[1], params[3]),
                ),
            ] {
                let mut a = base;
                joint.pre_steps.apply(&mut a);
                joint.apply_motion(&mut a, 0.4, 0.4f64.sin_cos());
                joint.post_steps.apply(&mut a);
                let b = base * pre * rz(0.4) * post;
                assert!(
                    (a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-15,
                    "{params:?}"
                );
            }
        }
    }
}
