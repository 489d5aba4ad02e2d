//! What the controller needs from a self-collision boundary: `Gamma` and `dGamma/dq` of
//! one arm pair from both arms' joint angles ([`PairBoundary`]). The learned boundary
//! ([`PairBoundaryEvaluator`]) implements it; so does [`DistanceBoundary`], an exact
//! stand-in computed from the sphere centres, which tests use to check the loop without
//! training a model.

use crate::kinematics::{ArmPair, ArmState};
use crate::model::{
    check_pair_gradients, check_pair_joints, PairBoundaryEvaluator, ValidationError,
};

/// `Gamma` and its joint-space gradient for one arm pair, in tandem's convention: the SVM
/// decision value, > 0 on the free side, < 0 on the collided side, about +1 on the
/// boundary-labelled configurations (the +1 class margin).
pub trait PairBoundary {
    /// `Gamma(q_i, q_j)`, with `dGamma/dq_i` and `dGamma/dq_j` written into the slices.
    fn gamma_gradient(
        &mut self,
        qi: &[f64],
        qj: &[f64],
        grad_qi: &mut [f64],
        grad_qj: &mut [f64],
    ) -> Result<f64, ValidationError>;
}

impl PairBoundary for PairBoundaryEvaluator {
    fn gamma_gradient(
        &mut self,
        qi: &[f64],
        qj: &[f64],
        grad_qi: &mut [f64],
        grad_qj: &mut [f64],
    ) -> Result<f64, ValidationError> {
        PairBoundaryEvaluator::gamma_gradient(self, qi, qj, grad_qi, grad_qj)
    }
}

/// An exact boundary from sphere geometry: `Gamma = (d - d0) / w` on a smooth minimum
/// `d = -tau log sum exp(-d_ab / tau)` of the centre distances of every inter-arm point
/// pair. With the default `d0 = 0.25 m`, `w = 0.05 m` it is -1 at 0.2 m (contact of two
/// 0.1 m spheres) and +1 at 0.3 m (the lower edge of the boundary label band), like a
/// well-trained SVM; the smooth minimum is at most `tau ln(pairs)` below the true one,
/// so it errs on the safe side.
#[derive(Debug, Clone)]
pub struct DistanceBoundary {
    pair: ArmPair,
    d0: f64,
    width: f64,
    tau: f64,
    si: ArmState,
    sj: ArmState,
    grad: Vec<f64>,
    weights: Vec<f64>,
}

impl DistanceBoundary {
    /// `Gamma = (softmin_d - d0) / width` with smoothing length `tau` (all in m, > 0).
    pub fn new(pair: ArmPair, d0: f64, width: f64, tau: f64) -> Result<Self, ValidationError> {
        for (name, v) in [("d0", d0), ("width", width), ("tau", tau)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ValidationError::new(
                    name,
                    format!("expected a finite length > 0, got {v}"),
                ));
            }
        }
        let (ni, nj) = (pair.first.point_count(), pair.second.point_count());
        Ok(DistanceBoundary {
            si: pair.first.new_state(),
            sj: pair.second.new_state(),
            grad: vec![0.0; 3 * (ni + nj)],
            weights: vec![0.0; ni * nj],
            pair,
            d0,
            width,
            tau,
        })
    }

    /// -1 at 0.2 m, +1 at 0.3 m, smoothing 5 mm.
    pub fn with_defaults(pair: ArmPair) -> Self {
        DistanceBoundary::new(pair, 0.25, 0.05, 0.005).expect("valid defaults")
    }
}

impl PairBoundary for DistanceBoundary {
    fn gamma_gradient(
        &mut self,
        qi: &[f64],
        qj: &[f64],
        grad_qi: &mut [f64],
        grad_qj: &mut [f64],
    ) -> Result<f64, ValidationError> {
        check_pair_joints(&self.pair, qi, qj)?;
        check_pair_gradients(&self.pair, grad_qi, grad_qj)?;
        self.pair.first.forward(qi, &mut self.si);
        self.pair.second.forward(qj, &mut self.sj);
        let (pi, pj) = (&self.si.points, &self.sj.points);
        let nj = pj.len();
        // Log-sum-exp shifted by the true minimum.
        let mut dmin = f64::INFINITY;
        for (a, ca) in pi.iter().enumerate() {
            for (b, cb) in pj.iter().enumerate() {
                let d = (ca - cb).norm();
                self.weights[a * nj + b] = d;
                dmin = dmin.min(d);
            }
        }
        let mut sum = 0.0;
        for w in &mut self.weights {
            *w = (-(*w - dmin) / self.tau).exp();
            sum += *w;
        }
        let soft = dmin - self.tau * sum.ln();
        self.grad.iter_mut().for_each(|g| *g = 0.0);
        let split = 3 * pi.len();
        for (a, ca) in pi.iter().enumerate() {
            for (b, cb) in pj.iter().enumerate() {
                let diff = ca - cb;
                let d = diff.norm();
                if d == 0.0 {
                    continue;
                }
                // d soft / d d_ab = softmax weight; d d_ab / d c_a = (c_a - c_b) / d_ab.
                let w = self.weights[a * nj + b] / sum / (d * self.width);
                for k in 0..3 {
                    self.grad[3 * a + k] += w * diff[k];
                    self.grad[split + 3 * b + k] -= w * diff[k];
                }
            }
        }
        self.pair
            .pull_back(&mut self.si, &mut self.sj, &self.grad, grad_qi, grad_qj);
        Ok((soft - self.d0) / self.width)
    }
}
