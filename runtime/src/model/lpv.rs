//! The LPV dynamical system at run time (docs/CONCEPTS.md): first order
//! `x_dot = sum_k theta_k(x) A_k (x - x*)`, or second order (SESODS) with state
//! `z = [x - x*; x_dot]`, `z_dot = sum_k theta_k A_k z`, `A_k = [[0, I], [A1_k, A2_k]]`;
//! `theta_k` the posteriors of a GMM over the absolute state (`x`, or `[x; x_dot]`),
//! uniform `1/K` far from the data. An optional Lyapunov matrix P with its margin eps
//! carries the stability certificate `max_k lambda_max(A_k^T P + P A_k)`, always
//! recomputed here from A and P, never taken from a file.

use nalgebra::DMatrix;

use crate::gmm::Gmm;

use super::error::{check_finite, ValidationError};

/// An LPV-DS: the scheduling GMM, one `N x N` matrix per component, the attractor.
///
/// ```
/// use tandem_runtime::{Gmm, LpvDsModel};
/// let gmm = Gmm::from_flat(2, vec![1.0], vec![0.0, 0.0], vec![1.0, 0.0, 0.0, 1.0]).unwrap();
/// let ds = LpvDsModel::new(gmm, vec![-1.0, 0.0, 0.0, -2.0], vec![1.0, 1.0]).unwrap();
/// let (mut theta, mut v) = ([0.0; 1], [0.0; 2]);
/// ds.velocity(&[0.0, 0.0], &mut theta, &mut v).unwrap();
/// assert_eq!(v, [1.0, 2.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct LpvDsModel {
    /// 1 or 2.
    order: usize,
    gmm: Gmm,
    /// `K x N x N`, row-major (N = order * attractor length).
    a: Vec<f64>,
    attractor: Vec<f64>,
    lyapunov: Option<Lyapunov>,
}

/// A quadratic Lyapunov function `V(s) = s^T P s` and what it certifies.
#[derive(Debug, Clone, PartialEq)]
pub struct Lyapunov {
    /// `N x N`, row-major, symmetric positive definite.
    pub p: Vec<f64>,
    /// The stability margin the fit imposed (`A_k^T P + P A_k <= -eps I`).
    pub eps: f64,
    /// `max_k lambda_max(A_k^T P + P A_k)`, computed from A and P.
    pub certificate: f64,
}

/// `lambda_max(A_k^T P + P A_k)` for every `A_k` (`a`: K matrices n x n row-major).
pub fn lyapunov_certificates(n: usize, a: &[f64], p: &[f64]) -> Vec<f64> {
    let pm = DMatrix::from_row_slice(n, n, p);
    a.chunks(n * n)
        .map(|m| {
            let ak = DMatrix::from_row_slice(n, n, m);
            let q = ak.transpose() * &pm + &pm * ak;
            let sym = (&q + q.transpose()) * 0.5;
            sym.symmetric_eigenvalues().max()
        })
        .collect()
}

impl LpvDsModel {
    /// `a` holds `K` matrices `N x N` (row-major, `K` = the GMM's components, `N` its
    /// dimension); `attractor` has `N` values.
    pub fn new(
        gmm: impl Into<Gmm>,
        a: Vec<f64>,
        attractor: Vec<f64>,
    ) -> Result<Self, ValidationError> {
        Self::with_order(1, gmm, a, attractor)
    }

    /// A first- (`order` 1) or second-order (`order` 2) model. For order 2 the GMM is over
    /// `[x; x_dot]` (dimension N = 2d), `attractor` has d values and every `A_k` (N x N)
    /// must have `[0, I]` as its top d rows. `gmm` is a [`Gmm`] or anything that converts
    /// into one (the toolchain's `GaussianMixture`).
    pub fn with_order(
        order: usize,
        gmm: impl Into<Gmm>,
        a: Vec<f64>,
        attractor: Vec<f64>,
    ) -> Result<Self, ValidationError> {
        let gmm = gmm.into();
        if order != 1 && order != 2 {
            return Err(ValidationError::new(
                "order",
                format!("expected 1 or 2, got {order}"),
            ));
        }
        let (k, n) = (gmm.n_components(), gmm.dim());
        if n % order != 0 {
            return Err(ValidationError::new(
                "gmm",
                format!("dimension {n} is not a multiple of the order {order}"),
            ));
        }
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
        let d = n / order;
        if attractor.len() != d {
            return Err(ValidationError::new(
                "attractor",
                format!("expected {d} values, got {}", attractor.len()),
            ));
        }
        check_finite("a", &a)?;
        check_finite("attractor", &attractor)?;
        if order == 2 {
            for (kk, ak) in a.chunks(n * n).enumerate() {
                for r in 0..d {
                    for c in 0..n {
                        let expected = if c == r + d { 1.0 } else { 0.0 };
                        if ak[r * n + c] != expected {
                            return Err(ValidationError::new(
                                "a",
                                format!("A_{kk} of a second-order model must have [0, I] as its top rows"),
                            ));
                        }
                    }
                }
            }
        }
        Ok(LpvDsModel {
            order,
            gmm,
            a,
            attractor,
            lyapunov: None,
        })
    }

    /// Attaches the Lyapunov matrix `p` (N x N row-major, symmetric positive definite)
    /// and margin `eps` (finite, > 0) and computes the certificate from A and P.
    pub fn with_lyapunov(mut self, p: Vec<f64>, eps: f64) -> Result<Self, ValidationError> {
        let n = self.state_dim();
        if p.len() != n * n {
            return Err(ValidationError::new(
                "p",
                format!("expected {n} x {n} = {} values, got {}", n * n, p.len()),
            ));
        }
        check_finite("p", &p)?;
        if !(eps.is_finite() && eps > 0.0) {
            return Err(ValidationError::new(
                "eps",
                format!("expected a finite value > 0, got {eps}"),
            ));
        }
        let pm = DMatrix::from_row_slice(n, n, &p);
        if (&pm - pm.transpose()).amax() > 1e-9 * pm.amax().max(1.0) || pm.cholesky().is_none() {
            return Err(ValidationError::new("p", "not symmetric positive definite"));
        }
        // A NaN of any component poisons the maximum (f64::max would skip it).
        let certificate =
            lyapunov_certificates(n, &self.a, &p)
                .into_iter()
                .fold(f64::NEG_INFINITY, |m, c| {
                    if m.is_nan() || c.is_nan() {
                        f64::NAN
                    } else {
                        m.max(c)
                    }
                });
        // Huge A or P overflow A_k^T P + P A_k: such a certificate proves nothing, and a
        // stored one could not be checked against it (found by fuzzing the loader).
        if !certificate.is_finite() {
            return Err(ValidationError::new(
                "lyapunov.certificate",
                format!(
                    "A_k^T P + P A_k overflows (largest eigenvalue {certificate}): A or P too large"
                ),
            ));
        }
        self.lyapunov = Some(Lyapunov {
            p,
            eps,
            certificate,
        });
        Ok(self)
    }

    /// 1 or 2.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The state dimension N (= the GMM's; d or 2d).
    pub fn state_dim(&self) -> usize {
        self.gmm.dim()
    }

    /// P, eps and the certificate, when the model carries them.
    pub fn lyapunov(&self) -> Option<&Lyapunov> {
        self.lyapunov.as_ref()
    }

    /// The certificate, when the model carries P.
    pub fn certificate(&self) -> Option<f64> {
        self.lyapunov.as_ref().map(|l| l.certificate)
    }

    /// Whether P certifies stability (a negative certificate).
    pub fn is_certified(&self) -> bool {
        self.certificate().is_some_and(|c| c < 0.0)
    }

    pub fn gmm(&self) -> &Gmm {
        &self.gmm
    }

    /// The position dimension d (the attractor's length).
    pub fn dim(&self) -> usize {
        self.attractor.len()
    }

    pub fn n_components(&self) -> usize {
        self.gmm.n_components()
    }

    /// `K x N x N`, row-major.
    pub fn a_flat(&self) -> &[f64] {
        &self.a
    }

    pub fn attractor(&self) -> &[f64] {
        &self.attractor
    }

    /// Writes `x_dot(x)` into `out` (length N); `theta` (length K) receives the
    /// scheduling weights. Allocation-free. First order only.
    pub fn velocity(
        &self,
        x: &[f64],
        theta: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), ValidationError> {
        if self.order != 1 {
            return Err(ValidationError::new(
                "order",
                "a second-order model has no velocity field (use acceleration)",
            ));
        }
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

impl LpvDsModel {
    /// Second order: writes `x_ddot(x, x_dot)` into `out` (length d); `theta` (length K)
    /// receives the scheduling weights; `z` (length 2d) is scratch. Allocation-free.
    pub fn acceleration(
        &self,
        x: &[f64],
        xdot: &[f64],
        theta: &mut [f64],
        z: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), ValidationError> {
        let d = self.dim();
        let n = self.state_dim();
        if self.order != 2 {
            return Err(ValidationError::new(
                "order",
                "a first-order model has no acceleration field (use velocity)",
            ));
        }
        if x.len() != d
            || xdot.len() != d
            || out.len() != d
            || z.len() != n
            || theta.len() != self.n_components()
        {
            return Err(ValidationError::new(
                "x",
                format!(
                    "expected x, xdot and out of length {d}, z of length {n} and theta of length {}",
                    self.n_components()
                ),
            ));
        }
        check_finite("x", x)?;
        check_finite("xdot", xdot)?;
        // Scheduling on the absolute state [x; x_dot].
        z[..d].copy_from_slice(x);
        z[d..].copy_from_slice(xdot);
        self.gmm
            .posteriors(z, theta)
            .map_err(|e| ValidationError::new("x", e.to_string()))?;
        for i in 0..d {
            z[i] = x[i] - self.attractor[i];
        }
        out.fill(0.0);
        for (k, &t) in theta.iter().enumerate() {
            let a = &self.a[k * n * n..(k + 1) * n * n];
            for (r, o) in out.iter_mut().enumerate() {
                let row = &a[(d + r) * n..(d + r + 1) * n];
                let dot: f64 = row.iter().zip(z.iter()).map(|(a, s)| a * s).sum();
                *o += t * dot;
            }
        }
        Ok(())
    }
}
