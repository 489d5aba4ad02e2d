//! The workspace model at run time: a GMM over an arm's end-effector positions in its
//! base frame with the density threshold delta (docs/CONCEPTS.md), and the joint
//! feasibility of several arms (product of densities against product of thresholds).
//! Fitting one is the toolchain's (`tandem::gmm::fit_workspace_model`).

use nalgebra::{IsometryMatrix3, Point3};

use crate::gmm::Gmm;

use super::error::{check_finite, ValidationError};

/// A reachable-workspace density and its feasibility threshold (a linear pdf value).
///
/// ```
/// use tandem_runtime::{Gmm, WorkspaceModel};
/// let cov = vec![0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01];
/// let gmm = Gmm::from_flat(3, vec![1.0], vec![0.0, 0.0, 0.5], cov).unwrap();
/// let ws = WorkspaceModel::new(gmm, 1e-2).unwrap();
/// assert!(ws.is_feasible(&[0.0, 0.0, 0.5]).unwrap());
/// assert!(!ws.is_feasible(&[1.0, 0.0, 0.5]).unwrap());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceModel {
    gmm: Gmm,
    threshold: f64,
}

impl WorkspaceModel {
    /// `threshold` must be finite and > 0. `gmm` is a [`Gmm`] or anything that converts
    /// into one (the toolchain's fitted `GaussianMixture`).
    pub fn new(gmm: impl Into<Gmm>, threshold: f64) -> Result<Self, ValidationError> {
        let gmm = gmm.into();
        if !(threshold.is_finite() && threshold > 0.0) {
            return Err(ValidationError::new(
                "threshold",
                format!("expected a finite density > 0, got {threshold}"),
            ));
        }
        Ok(WorkspaceModel { gmm, threshold })
    }

    pub fn gmm(&self) -> &Gmm {
        &self.gmm
    }

    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    pub fn dim(&self) -> usize {
        self.gmm.dim()
    }

    fn check(&self, x: &[f64]) -> Result<(), ValidationError> {
        if x.len() != self.dim() {
            return Err(ValidationError::new(
                "x",
                format!("expected {} coordinates, got {}", self.dim(), x.len()),
            ));
        }
        check_finite("x", x)
    }

    /// Mixture density at `x` (in the robot's base frame).
    pub fn pdf(&self, x: &[f64]) -> Result<f64, ValidationError> {
        Ok(self.log_pdf(x)?.exp())
    }

    /// Log of the mixture density at `x` (base frame).
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64, ValidationError> {
        self.check(x)?;
        self.gmm
            .log_pdf(x)
            .map_err(|e| ValidationError::new("x", e.to_string()))
    }

    /// `pdf(x) - threshold`, the consumer's feasibility margin.
    pub fn margin(&self, x: &[f64]) -> Result<f64, ValidationError> {
        Ok(self.pdf(x)? - self.threshold)
    }

    /// `pdf(x) >= threshold`.
    pub fn is_feasible(&self, x: &[f64]) -> Result<bool, ValidationError> {
        Ok(self.pdf(x)? >= self.threshold)
    }

    /// A world-frame point expressed in the frame of the robot base at `base` (in the
    /// published setups the base is a pure translation, and this is `p - t`).
    pub fn to_base_frame(p_world: &Point3<f64>, base: &IsometryMatrix3<f64>) -> [f64; 3] {
        let p = base.inverse_transform_point(p_world);
        [p.x, p.y, p.z]
    }

    /// [`pdf`](Self::pdf) of a world-frame position of an arm whose base is at `base`
    /// (a 3-D model).
    pub fn pdf_world(
        &self,
        p_world: &Point3<f64>,
        base: &IsometryMatrix3<f64>,
    ) -> Result<f64, ValidationError> {
        self.pdf(&Self::to_base_frame(p_world, base))
    }

    /// [`is_feasible`](Self::is_feasible) of a world-frame position.
    pub fn is_feasible_world(
        &self,
        p_world: &Point3<f64>,
        base: &IsometryMatrix3<f64>,
    ) -> Result<bool, ValidationError> {
        Ok(self.pdf_world(p_world, base)? >= self.threshold)
    }
}

/// The joint feasibility of several arms (paper 000, eq. 2), in the log domain because
/// a product of small densities underflows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFeasibility {
    /// `sum_i ln pdf_i(x_i)`.
    pub log_pdf_product: f64,
    /// `sum_i ln delta_i`.
    pub log_threshold_product: f64,
    /// `prod_i pdf_i >= prod_i delta_i`.
    pub feasible: bool,
}

/// Joint feasibility of arms given as `(model, position in that arm's base frame)`.
///
/// ```
/// # use tandem_runtime::Gmm;
/// use tandem_runtime::model::{joint_feasibility, WorkspaceModel};
/// # let cov = vec![0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01];
/// # let gmm = Gmm::from_flat(3, vec![1.0], vec![0.0, 0.0, 0.5], cov).unwrap();
/// let ws = WorkspaceModel::new(gmm, 1e-2).unwrap();
/// let j = joint_feasibility(&[(&ws, &[0.0, 0.0, 0.5]), (&ws, &[0.0, 0.1, 0.5])]).unwrap();
/// assert!(j.feasible);
/// ```
pub fn joint_feasibility(
    arms: &[(&WorkspaceModel, &[f64])],
) -> Result<JointFeasibility, ValidationError> {
    let mut log_pdf_product = 0.0;
    let mut log_threshold_product = 0.0;
    for (i, (model, x)) in arms.iter().enumerate() {
        log_pdf_product += model
            .log_pdf(x)
            .map_err(|e| ValidationError::new(format!("arm {i}: {}", e.field), e.message))?;
        log_threshold_product += model.threshold.ln();
    }
    Ok(JointFeasibility {
        log_pdf_product,
        log_threshold_product,
        feasible: log_pdf_product >= log_threshold_product,
    })
}
