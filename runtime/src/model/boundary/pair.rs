//! The arm-pair evaluator: `Gamma(q_i, q_j)` and its joint-space gradients from joint
//! angles, through the pair's feature map (FK of both arms) and its vector-Jacobian
//! product.

use super::{check_finite, RbfBoundary, ValidationError};
use nalgebra::Vector3;

use crate::kinematics::{ArmPair, ArmState};

/// Options of a [`PairBoundaryEvaluator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairOptions {
    /// Scale each arm's joint gradient to unit length (the reference QP's behaviour;
    /// off by default, which gives the true `dGamma/dq`). A zero gradient stays zero.
    pub normalise_arm_gradients: bool,
}

/// `Gamma` and `dGamma/dq` of an arm pair from joint angles, through the pair's feature
/// map `f(q_i, q_j)` and its vector-Jacobian product. Holds the kinematic states and
/// buffers, so evaluation allocates nothing.
///
/// With the `setup` feature (the pair from the embedded default setup):
///
#[cfg_attr(feature = "setup", doc = "```")]
#[cfg_attr(not(feature = "setup"), doc = "```ignore")]
/// use tandem_runtime::kinematics::Setup;
/// use tandem_runtime::model::{PairBoundaryEvaluator, PairOptions, RbfBoundary};
/// let setup = Setup::embedded_default().unwrap();
/// let pair = setup.arm_pair(0);
/// let d = pair.feature_dim();
/// let boundary = RbfBoundary::new(d, 0.5, 0.1, vec![0.0; d], vec![1.0]).unwrap();
/// let mut eval = PairBoundaryEvaluator::new(pair, boundary, PairOptions::default()).unwrap();
/// let (mut gi, mut gj) = ([0.0; 7], [0.0; 7]);
/// let gamma = eval.gamma_gradient(&[0.0; 7], &[0.0; 7], &mut gi, &mut gj).unwrap();
/// assert!(gamma.is_finite());
/// ```
#[derive(Debug, Clone)]
pub struct PairBoundaryEvaluator {
    pair: ArmPair,
    boundary: RbfBoundary,
    options: PairOptions,
    state_i: ArmState,
    state_j: ArmState,
    features: Vec<f64>,
    feature_gradient: Vec<f64>,
}

/// Checks the joint vectors of a pair evaluation: each arm's joint count, finite values.
/// Every evaluator of `Gamma(q_i, q_j)` calls it first (the learned one here, the
/// verifier's exact stand-in).
pub fn check_pair_joints(pair: &ArmPair, qi: &[f64], qj: &[f64]) -> Result<(), ValidationError> {
    for (name, q, n) in [
        ("q_i", qi, pair.first.dof()),
        ("q_j", qj, pair.second.dof()),
    ] {
        if q.len() != n {
            return Err(ValidationError::new(
                name,
                format!("expected {n} joint values, got {}", q.len()),
            ));
        }
        check_finite(name, q)?;
    }
    Ok(())
}

/// Checks the output buffers of `dGamma/dq_i`, `dGamma/dq_j`: each arm's joint count.
pub fn check_pair_gradients(
    pair: &ArmPair,
    grad_qi: &[f64],
    grad_qj: &[f64],
) -> Result<(), ValidationError> {
    for (name, g, n) in [
        ("grad_q_i", grad_qi, pair.first.dof()),
        ("grad_q_j", grad_qj, pair.second.dof()),
    ] {
        if g.len() != n {
            return Err(ValidationError::new(
                name,
                format!("expected {n} values, got {}", g.len()),
            ));
        }
    }
    Ok(())
}

impl PairBoundaryEvaluator {
    /// Fails when the boundary's dimension is not the pair's feature dimension.
    pub fn new(
        pair: ArmPair,
        boundary: RbfBoundary,
        options: PairOptions,
    ) -> Result<Self, ValidationError> {
        let d = pair.feature_dim();
        if boundary.dim() != d {
            return Err(ValidationError::new(
                "dim",
                format!(
                    "boundary has {} features, the arm pair {}/{} has {d}",
                    boundary.dim(),
                    pair.first.name,
                    pair.second.name
                ),
            ));
        }
        Ok(PairBoundaryEvaluator {
            state_i: pair.first.new_state(),
            state_j: pair.second.new_state(),
            features: vec![0.0; d],
            feature_gradient: vec![0.0; d],
            pair,
            boundary,
            options,
        })
    }

    pub fn boundary(&self) -> &RbfBoundary {
        &self.boundary
    }

    pub fn pair(&self) -> &ArmPair {
        &self.pair
    }

    /// Features of the last evaluation.
    pub fn features(&self) -> &[f64] {
        &self.features
    }

    /// `dGamma/dx` of the last [`gamma_gradient`](Self::gamma_gradient) call.
    pub fn feature_gradient(&self) -> &[f64] {
        &self.feature_gradient
    }

    /// `Gamma(f(q_i, q_j))`.
    pub fn gamma(&mut self, qi: &[f64], qj: &[f64]) -> Result<f64, ValidationError> {
        check_pair_joints(&self.pair, qi, qj)?;
        self.pair.features(
            qi,
            qj,
            &mut self.state_i,
            &mut self.state_j,
            &mut self.features,
        );
        self.boundary.gamma(&self.features)
    }

    /// `Gamma` and `dGamma/dq_i`, `dGamma/dq_j` (optionally each scaled to unit length).
    pub fn gamma_gradient(
        &mut self,
        qi: &[f64],
        qj: &[f64],
        grad_qi: &mut [f64],
        grad_qj: &mut [f64],
    ) -> Result<f64, ValidationError> {
        check_pair_joints(&self.pair, qi, qj)?;
        check_pair_gradients(&self.pair, grad_qi, grad_qj)?;
        self.pair.features(
            qi,
            qj,
            &mut self.state_i,
            &mut self.state_j,
            &mut self.features,
        );
        let gamma = self
            .boundary
            .gamma_gradient(&self.features, &mut self.feature_gradient)?;
        self.pair.pull_back(
            &mut self.state_i,
            &mut self.state_j,
            &self.feature_gradient,
            grad_qi,
            grad_qj,
        );
        if self.options.normalise_arm_gradients {
            for g in [grad_qi, grad_qj] {
                let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm > 0.0 {
                    g.iter_mut().for_each(|v| *v /= norm);
                }
            }
        }
        Ok(gamma)
    }

    /// World positions of every collision point of both arms at the last evaluation.
    pub fn points(&self) -> impl Iterator<Item = Vector3<f64>> + '_ {
        self.state_i
            .points
            .iter()
            .chain(&self.state_j.points)
            .map(|p| p.coords)
    }
}
