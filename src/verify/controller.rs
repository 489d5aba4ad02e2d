//! One controller cycle: forward kinematics and end-effector Jacobians of every arm, the
//! linear DS per arm, Gamma and dGamma/dq per arm pair, and the QP of paper 001 eq. (17)
//! solved by [`DenseQp`]. The variables are every arm's joint velocities (stacked in
//! setup order) and one slack per Gamma row.

use nalgebra::{Point3, Vector3};

use super::boundary::PairBoundary;
use super::params::{GammaMode, VerifyParams};
use super::qp::{DenseQp, QpStats};
use super::VerifyError;
use crate::kinematics::{Anchor, Arm, ArmState, Setup};

/// What a cycle found besides the joint velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInfo {
    pub qp: QpStats,
    /// Largest slack of a Gamma row (> 0: the row could not be met within the joint
    /// velocity bounds, the controller pushed as hard as it could).
    pub max_slack: f64,
}

/// The controller of a setup: every arm, every pair's boundary, and the QP workspace.
#[derive(Debug, Clone)]
pub struct Controller<B> {
    arms: Vec<Arm>,
    anchors: Vec<Anchor>,
    pairs: Vec<(usize, usize)>,
    boundaries: Vec<B>,
    /// First joint of each arm in the stacked vector.
    offsets: Vec<usize>,
    dof: usize,
    mode: GammaMode,
    params: VerifyParams,
    /// Conservative position limits and velocity limits, stacked.
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
    states: Vec<ArmState>,
    jacobian: Vec<Vector3<f64>>,
    gamma: Vec<f64>,
    grad: Vec<f64>,
    h: Vec<f64>,
    c: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    qp: DenseQp,
}

impl<B: PairBoundary> Controller<B> {
    /// `boundaries[k]` is the boundary of `setup.pairs[k]`.
    pub fn new(
        setup: &Setup,
        boundaries: Vec<B>,
        params: &VerifyParams,
    ) -> Result<Self, VerifyError> {
        params.check_values()?;
        if boundaries.len() != setup.pairs.len() {
            return Err(VerifyError::Params(format!(
                "boundaries: the setup has {} arm pairs, got {} boundaries",
                setup.pairs.len(),
                boundaries.len()
            )));
        }
        let arms: Vec<Arm> = setup.arms.iter().map(|a| a.arm.clone()).collect();
        let mut offsets = Vec::with_capacity(arms.len());
        let (mut lower, mut upper, mut velocity) = (Vec::new(), Vec::new(), Vec::new());
        for arm in &arms {
            offsets.push(lower.len());
            for j in arm.robot.joints() {
                let (lo, hi) = (
                    j.limits.lower + params.limit_margin,
                    j.limits.upper - params.limit_margin,
                );
                if lo > hi {
                    return Err(VerifyError::Params(format!(
                        "limit_margin: {} rad leaves no range for joint {} of arm {}",
                        params.limit_margin, j.name, arm.name
                    )));
                }
                lower.push(lo);
                upper.push(hi);
                velocity.push(j.limits.velocity * params.velocity_scale);
            }
        }
        let dof = lower.len();
        let slacks = match params.mode() {
            GammaMode::Constrain => setup.pairs.len(),
            _ => 0,
        };
        let n = dof + slacks;
        let rows = 2 * dof + 2 * slacks;
        let max_dof = arms.iter().map(|a| a.dof()).max().unwrap_or(0);
        Ok(Controller {
            anchors: arms
                .iter()
                .map(|a| a.robot.chain().end_effector_anchor())
                .collect(),
            states: arms.iter().map(|a| a.new_state()).collect(),
            jacobian: vec![Vector3::zeros(); max_dof],
            pairs: setup.pairs.clone(),
            gamma: vec![f64::NAN; setup.pairs.len()],
            grad: vec![0.0; dof],
            h: vec![0.0; n * n],
            c: vec![0.0; n],
            a: vec![0.0; rows * n],
            b: vec![0.0; rows],
            qp: DenseQp::new(n, rows),
            arms,
            boundaries,
            offsets,
            dof,
            mode: params.mode(),
            params: *params,
            lower,
            upper,
            velocity,
        })
    }

    /// The same controller with another Gamma mode (the QP is resized for it).
    pub fn set_mode(&mut self, mode: GammaMode) {
        if mode == self.mode {
            return;
        }
        self.mode = mode;
        let slacks = if mode == GammaMode::Constrain {
            self.pairs.len()
        } else {
            0
        };
        let n = self.dof + slacks;
        let rows = 2 * self.dof + 2 * slacks;
        self.h = vec![0.0; n * n];
        self.c = vec![0.0; n];
        self.a = vec![0.0; rows * n];
        self.b = vec![0.0; rows];
        self.qp = DenseQp::new(n, rows);
    }

    pub fn mode(&self) -> GammaMode {
        self.mode
    }

    /// Stacked joint count of all arms.
    pub fn dof(&self) -> usize {
        self.dof
    }

    pub fn arms(&self) -> &[Arm] {
        &self.arms
    }

    pub fn pairs(&self) -> &[(usize, usize)] {
        &self.pairs
    }

    /// Kinematic states of every arm at the last [`Controller::step`].
    pub fn states(&self) -> &[ArmState] {
        &self.states
    }

    /// Gamma of every pair at the last step (NaN in [`GammaMode::Off`]).
    pub fn gamma(&self) -> &[f64] {
        &self.gamma
    }

    /// Conservative position limits (eq. 18), stacked.
    pub fn limits(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }

    /// The joints of arm `k` in a stacked vector.
    pub fn arm_joints<'v>(&self, k: usize, v: &'v [f64]) -> &'v [f64] {
        &v[self.offsets[k]..self.offsets[k] + self.arms[k].dof()]
    }

    /// End effector of arm `k` at the last step.
    pub fn end_effector(&self, k: usize) -> Point3<f64> {
        self.states[k].end_effector()
    }

    /// The right-hand side of eq. (17d) for a Gamma value, as a lower bound on
    /// `dGamma/dt`: `-lambda log(max(Gamma - barrier, floor))`.
    pub fn gamma_rate_bound(&self, gamma: f64) -> f64 {
        let p = &self.params;
        -p.gamma_gain * (gamma - p.barrier).max(p.gamma_floor).ln()
    }

    /// One cycle at the stacked joint angles `q` towards `targets` (one per arm, world
    /// frame): writes the stacked joint velocities into `qdot`.
    pub fn step(
        &mut self,
        q: &[f64],
        targets: &[[f64; 3]],
        qdot: &mut [f64],
    ) -> Result<CycleInfo, VerifyError> {
        let dof = self.dof;
        if q.len() != dof || qdot.len() != dof || targets.len() != self.arms.len() {
            return Err(VerifyError::Params(format!(
                "step: expected {dof} joint values and {} targets, got {} and {}",
                self.arms.len(),
                q.len(),
                targets.len()
            )));
        }
        let p = self.params;
        let slacks = if self.mode == GammaMode::Constrain {
            self.pairs.len()
        } else {
            0
        };
        let n = dof + slacks;
        self.h.iter_mut().for_each(|v| *v = 0.0);
        // Tracking: H_a = w I + rho J^T J, c_a = -rho J^T xi_dot per arm.
        for (k, arm) in self.arms.iter().enumerate() {
            let off = self.offsets[k];
            let nk = arm.dof();
            let qa = &q[off..off + nk];
            arm.forward(qa, &mut self.states[k]);
            let jac = &mut self.jacobian[..nk];
            jac.iter_mut().for_each(|v| *v = Vector3::zeros());
            arm.robot.chain().accumulate_anchor_jacobian(
                &self.states[k].chain,
                &self.anchors[k],
                1.0,
                jac,
            );
            let x = self.states[k].end_effector();
            let t = Vector3::new(targets[k][0], targets[k][1], targets[k][2]);
            let mut xi = (t - x.coords) * p.ds_gain;
            let speed = xi.norm();
            if speed > p.max_speed {
                xi *= p.max_speed / speed;
            }
            for r in 0..nk {
                for col in 0..nk {
                    self.h[(off + r) * n + off + col] = p.tracking_weight * jac[r].dot(&jac[col]);
                }
                self.h[(off + r) * n + off + r] += p.joint_weight;
                self.c[off + r] = -p.tracking_weight * jac[r].dot(&xi);
            }
        }
        // Joint velocity bounds, eq. (18): rows e_r >= lb and -e_r >= -ub.
        self.a.iter_mut().for_each(|v| *v = 0.0);
        for (r, &qr) in q.iter().enumerate() {
            let ub = (p.limit_gain * (self.upper[r] - qr)).min(self.velocity[r]);
            let lb = (p.limit_gain * (self.lower[r] - qr)).max(-self.velocity[r]);
            // Outside the conservative range only motion back into it is allowed.
            let lb = lb.min(ub);
            self.a[(2 * r) * n + r] = 1.0;
            self.b[2 * r] = lb;
            self.a[(2 * r + 1) * n + r] = -1.0;
            self.b[2 * r + 1] = -ub;
        }
        // Gamma rows, eq. (17d): dGamma/dq . qdot + s >= -lambda log(Gamma - barrier), s >= 0.
        if self.mode != GammaMode::Off {
            for (k, &(i, j)) in self.pairs.iter().enumerate() {
                let (oi, ni) = (self.offsets[i], self.arms[i].dof());
                let (oj, nj) = (self.offsets[j], self.arms[j].dof());
                let (gi, gj) = split_two(&mut self.grad, (oi, ni), (oj, nj));
                let gamma =
                    self.boundaries[k].gamma_gradient(&q[oi..oi + ni], &q[oj..oj + nj], gi, gj)?;
                self.gamma[k] = gamma;
                if self.mode != GammaMode::Constrain {
                    continue;
                }
                let row = 2 * dof + 2 * k;
                let s = dof + k;
                self.a[row * n..row * n + n]
                    .iter_mut()
                    .for_each(|v| *v = 0.0);
                self.a[row * n + oi..row * n + oi + ni].copy_from_slice(&self.grad[oi..oi + ni]);
                self.a[row * n + oj..row * n + oj + nj].copy_from_slice(&self.grad[oj..oj + nj]);
                self.a[row * n + s] = 1.0;
                let bound = self.gamma_rate_bound(gamma);
                self.b[row] = bound;
                self.a[(row + 1) * n + s] = 1.0;
                self.b[row + 1] = 0.0;
                // Exact (linear) penalty: s = 0 whenever the row can be met; the unit
                // quadratic term only keeps H positive definite.
                self.h[s * n + s] = 1.0;
                self.c[s] = p.slack_weight;
            }
        }
        let stats = self.qp.solve(&self.h, &self.c, &self.a, &self.b)?;
        let x = self.qp.x();
        qdot.copy_from_slice(&x[..dof]);
        let max_slack = x[dof..].iter().fold(0.0f64, |m, &s| m.max(s));
        Ok(CycleInfo {
            qp: stats,
            max_slack,
        })
    }
}

/// Two disjoint mutable sub-slices of `v` at `(offset, len)`.
fn split_two(v: &mut [f64], a: (usize, usize), b: (usize, usize)) -> (&mut [f64], &mut [f64]) {
    if a.0 < b.0 {
        let (lo, hi) = v.split_at_mut(b.0);
        (&mut lo[a.0..a.0 + a.1], &mut hi[..b.1])
    } else {
        let (lo, hi) = v.split_at_mut(a.0);
        (&mut hi[..a.1], &mut lo[b.0..b.0 + b.1])
    }
}
