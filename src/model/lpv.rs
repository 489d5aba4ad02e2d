//! The first-order LPV dynamical system at run time (REFERENCE.md §6):
//! `x_dot = sum_k theta_k(x) A_k (x - x*)`, with `theta_k` the posteriors of a GMM
//! (uniform `1/K` far from the data).

use ndarray::ArrayView3;

use crate::gmm::GaussianMixture;

use super::error::ValidationError;
use super::text::check_finite;

/// An LPV-DS: the scheduling GMM, one `N x N` matrix per component, the attractor.
///
/// ```
/// use ndarray::{arr1, arr2, arr3};
/// use tandem::gmm::GaussianMixture;
/// use tandem::model::LpvDsModel;
/// let gmm = GaussianMixture::new(arr1(&[1.0]).view(), arr2(&[[0.0, 0.0]]).view(),
///     arr3(&[[[1.0, 0.0], [0.0, 1.0]]]).view()).unwrap();
/// let ds = LpvDsModel::new(gmm, vec![-1.0, 0.0, 0.0, -2.0], vec![1.0, 1.0]).unwrap();
/// let (mut theta, mut v) = ([0.0; 1], [0.0; 2]);
/// ds.velocity(&[0.0, 0.0], &mut theta, &mut v).unwrap();
/// assert_eq!(v, [1.0, 2.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LpvDsModel {
    gmm: GaussianMixture,
    /// `K x N x N`, row-major.
    a: Vec<f64>,
    attractor: Vec<f64>,
}

impl LpvDsModel {
    /// `a` holds `K` matrices `N x N` (row-major, `K` = the GMM's components, `N` its
    /// dimension); `attractor` has `N` values.
    pub fn new(
        gmm: GaussianMixture,
        a: Vec<f64>,
        attractor: Vec<f64>,
    ) -> Result<Self, ValidationError> {
        let (k, n) = (gmm.n_components(), gmm.dim());
        if a.len() != k * n * n {
            return Err(ValidationError::new(
                "a",
                format!(
                    "expected {k} matrices {n} x {n} = {} values, got {}",
                    k * n * n,
                    a.len()
                ),
            ));
        }
        if attractor.len() != n {
            return Err(ValidationError::new(
                "attractor",
                format!("expected {n} values, got {}", attractor.len()),
            ));
        }
        check_finite("a", &a)?;
        check_finite("attractor", &attractor)?;
        Ok(LpvDsModel { gmm, a, attractor })
    }

    pub fn gmm(&self) -> &GaussianMixture {
        &self.gmm
    }

    pub fn dim(&self) -> usize {
        self.gmm.dim()
    }

    pub fn n_components(&self) -> usize {
        self.gmm.n_components()
    }

    /// The matrices, `K x N x N`.
    pub fn a(&self) -> ArrayView3<'_, f64> {
        let n = self.dim();
        ArrayView3::from_shape((self.n_components(), n, n), &self.a)
            .expect("shape validated on construction")
    }

    /// `K x N x N`, row-major.
    pub fn a_flat(&self) -> &[f64] {
        &self.a
    }

    pub fn attractor(&self) -> &[f64] {
        &self.attractor
    }

    /// Writes `x_dot(x)` into `out` (length N); `theta` (length K) receives the
    /// scheduling weights. Allocation-free.
    pub fn velocity(
        &self,
        x: &[f64],
        theta: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), ValidationError> {
        let n = self.dim();
        if x.len() != n || out.len() != n || theta.len() != self.n_components() {
            return Err(ValidationError::new(
                "x",
                format!(
                    "expected x and out of length {n} and theta of length {}, got {}, {} and {}",
                    self.n_components(),
                    x.len(),
                    out.len(),
                    theta.len()
                ),
            ));
        }
        check_finite("x", x)?;
        self.gmm
            .posteriors(x, theta)
            .map_err(|e| ValidationError::new("x", e.to_string()))?;
        out.fill(0.0);
        for (k, &t) in theta.iter().enumerate() {
            let a = &self.a[k * n * n..(k + 1) * n * n];
            for (r, o) in out.iter_mut().enumerate() {
                let row = &a[r * n..(r + 1) * n];
                let dot: f64 = row
                    .iter()
                    .zip(x.iter().zip(&self.attractor))
                    .map(|(a, (x, s))| a * (x - s))
                    .sum();
                *o += t * dot;
            }
        }
        Ok(())
    }
}
