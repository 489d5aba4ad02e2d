//! The fitted LPV dynamical system: parameters, stability certificate, serde, and
//! allocation-free evaluation through [`LpvDsEvaluator`].

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use super::error::LpvDsError;
use super::params::{ConstraintKind, Order};
use crate::gmm::GaussianMixture;

/// An LPV dynamical system with GMM scheduling.
///
/// State `s` of dimension `n`: `s = x - x*` (order 1, `n = d`) or
/// `s = [x - x*; x_dot]` (order 2, `n = 2d`); `s_dot = sum_k theta_k(s) A_k s` with
/// `theta_k` the posteriors of [`gmm`](Self::gmm), which is therefore over the same
/// relative state (add the attractor to its means for ds-opt's absolute convention).
/// For order 2 every `A_k = [[0, I], [A1_k, A2_k]]` is stored whole (`2d x 2d`).
///
/// [`certificate`](Self::certificate) is `max_k lambda_max(A_k^T P + P A_k)`: negative
/// means `V(s) = s^T P s` decreases along every trajectory, whatever the scheduling.
/// Deserialisation re-validates shapes and recomputes the certificate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LpvDsRepr", into = "LpvDsRepr")]
pub struct LpvDs {
    order: Order,
    dim: usize,
    gmm: GaussianMixture,
    /// `K` matrices `n x n`, row-major, concatenated.
    a: Vec<f64>,
    /// `n x n`, row-major.
    p: Vec<f64>,
    attractor: Vec<f64>,
    eps: f64,
    certificate: f64,
    component_certificates: Vec<f64>,
    constraint: ConstraintKind,
}

/// Serialised form: nested rows so the JSON reads as matrices.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LpvDsRepr {
    order: Order,
    dim: usize,
    n_components: usize,
    gmm: GaussianMixture,
    a: Vec<Vec<Vec<f64>>>,
    p: Vec<Vec<f64>>,
    attractor: Vec<f64>,
    eps: f64,
    certificate: f64,
    component_certificates: Vec<f64>,
    constraint: ConstraintKind,
}

impl From<LpvDs> for LpvDsRepr {
    fn from(m: LpvDs) -> Self {
        let n = m.state_dim();
        let rows = |flat: &[f64]| flat.chunks(n).map(<[f64]>::to_vec).collect::<Vec<_>>();
        LpvDsRepr {
            order: m.order,
            dim: m.dim,
            n_components: m.n_components(),
            a: m.a.chunks(n * n).map(rows).collect(),
            p: rows(&m.p),
            gmm: m.gmm,
            attractor: m.attractor,
            eps: m.eps,
            certificate: m.certificate,
            component_certificates: m.component_certificates,
            constraint: m.constraint,
        }
    }
}

impl TryFrom<LpvDsRepr> for LpvDs {
    type Error = LpvDsError;
    fn try_from(r: LpvDsRepr) -> Result<Self, LpvDsError> {
        let n = r.dim * r.order.as_usize();
        let flatten = |m: &Vec<Vec<f64>>, what: &str| -> Result<Vec<f64>, LpvDsError> {
            if m.len() != n || m.iter().any(|row| row.len() != n) {
                return Err(LpvDsError::InvalidModel(format!(
                    "{what}: expected {n} x {n}"
                )));
            }
            Ok(m.iter().flatten().copied().collect())
        };
        let a =
            r.a.iter()
                .map(|m| flatten(m, "A_k"))
                .collect::<Result<Vec<_>, _>>()?;
        if a.len() != r.n_components {
            return Err(LpvDsError::InvalidModel(format!(
                "expected {} A matrices, got {}",
                r.n_components,
                a.len()
            )));
        }
        let model = LpvDs::new(
            r.order,
            r.gmm,
            a.into_iter().flatten().collect(),
            flatten(&r.p, "P")?,
            r.attractor,
            r.eps,
            r.constraint,
        )?;
        let tol = 1e-6 * model.certificate.abs().max(1.0);
        if (model.certificate - r.certificate).abs() > tol {
            return Err(LpvDsError::InvalidModel(format!(
                "stored certificate {} differs from the recomputed {}",
                r.certificate, model.certificate
            )));
        }
        Ok(model)
    }
}

impl LpvDs {
    /// Builds a model from its parts and computes its certificate. `a` holds the `K`
    /// matrices `n x n` row-major, concatenated; `p` is `n x n` row-major symmetric
    /// positive definite. For order 2 each `A_k` must have the `[0, I]` top block rows.
    /// The certificate is not required to be negative here (the fit enforces that).
    pub fn new(
        order: Order,
        gmm: GaussianMixture,
        a: Vec<f64>,
        p: Vec<f64>,
        attractor: Vec<f64>,
        eps: f64,
        constraint: ConstraintKind,
    ) -> Result<Self, LpvDsError> {
        let dim = attractor.len();
        let n = dim * order.as_usize();
        let k = gmm.n_components();
        let bad = |m: String| Err(LpvDsError::InvalidModel(m));
        if dim == 0 || gmm.dim() != n {
            return bad(format!(
                "GMM dimension {} does not match state dimension {n} (d = {dim}, order {})",
                gmm.dim(),
                order.as_usize()
            ));
        }
        if a.len() != k * n * n || p.len() != n * n {
            return bad(format!(
                "expected {k} A matrices and P of {n} x {n}, got {} and {} numbers",
                a.len(),
                p.len()
            ));
        }
        if a.iter().chain(&p).chain(&attractor).any(|v| !v.is_finite())
            || !(eps.is_finite() && eps > 0.0)
        {
            return bad("non-finite entries or eps not > 0".into());
        }
        let pm = DMatrix::from_row_slice(n, n, &p);
        if (&pm - pm.transpose()).amax() > 1e-9 * pm.amax().max(1.0)
            || pm.clone().cholesky().is_none()
        {
            return bad("P is not symmetric positive definite".into());
        }
        if order == Order::Second {
            for (kk, ak) in a.chunks(n * n).enumerate() {
                for r in 0..dim {
                    for c in 0..n {
                        let expected = if c == r + dim { 1.0 } else { 0.0 };
                        if ak[r * n + c] != expected {
                            return bad(format!(
                                "A_{kk} of a second-order model must have [0, I] as its top rows"
                            ));
                        }
                    }
                }
            }
        }
        let a_mats: Vec<DMatrix<f64>> = a
            .chunks(n * n)
            .map(|m| DMatrix::from_row_slice(n, n, m))
            .collect();
        let component_certificates = lyapunov_certificates(&a_mats, &pm);
        let certificate = component_certificates
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        Ok(LpvDs {
            order,
            dim,
            gmm,
            a,
            p,
            attractor,
            eps,
            certificate,
            component_certificates,
            constraint,
        })
    }

    /// First or second order.
    pub fn order(&self) -> Order {
        self.order
    }

    /// Position dimension d.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// State dimension n (d or 2d).
    pub fn state_dim(&self) -> usize {
        self.dim * self.order.as_usize()
    }

    /// Number of components K.
    pub fn n_components(&self) -> usize {
        self.gmm.n_components()
    }

    /// The scheduling GMM (over the relative state).
    pub fn gmm(&self) -> &GaussianMixture {
        &self.gmm
    }

    /// `A_k` as an `n x n` matrix.
    pub fn a_matrix(&self, k: usize) -> Option<DMatrix<f64>> {
        let n = self.state_dim();
        self.a
            .chunks(n * n)
            .nth(k)
            .map(|m| DMatrix::from_row_slice(n, n, m))
    }

    /// All `A_k`.
    pub fn a_matrices(&self) -> Vec<DMatrix<f64>> {
        (0..self.n_components())
            .filter_map(|k| self.a_matrix(k))
            .collect()
    }

    /// The Lyapunov matrix P.
    pub fn p_matrix(&self) -> DMatrix<f64> {
        let n = self.state_dim();
        DMatrix::from_row_slice(n, n, &self.p)
    }

    /// The attractor x* (files' coordinates).
    pub fn attractor(&self) -> &[f64] {
        &self.attractor
    }

    /// The stability margin the fit imposed.
    pub fn eps(&self) -> f64 {
        self.eps
    }

    /// `max_k lambda_max(A_k^T P + P A_k)`.
    pub fn certificate(&self) -> f64 {
        self.certificate
    }

    /// `lambda_max(A_k^T P + P A_k)` per component.
    pub fn component_certificates(&self) -> &[f64] {
        &self.component_certificates
    }

    /// The constraint the fit used.
    pub fn constraint(&self) -> ConstraintKind {
        self.constraint
    }

    /// An evaluator with its scratch buffers allocated once.
    pub fn evaluator(&self) -> LpvDsEvaluator<'_> {
        LpvDsEvaluator {
            model: self,
            theta: vec![0.0; self.n_components()],
            state: vec![0.0; self.state_dim()],
            derivative: vec![0.0; self.state_dim()],
        }
    }
}

/// `lambda_max(A_k^T P + P A_k)` for every k.
pub fn lyapunov_certificates(a: &[DMatrix<f64>], p: &DMatrix<f64>) -> Vec<f64> {
    a.iter()
        .map(|ak| {
            let m = ak.transpose() * p + p * ak;
            let sym = (&m + m.transpose()) * 0.5;
            sym.symmetric_eigenvalues().max()
        })
        .collect()
}

/// Evaluates an [`LpvDs`] without allocating: holds the posterior and state buffers.
#[derive(Debug, Clone)]
pub struct LpvDsEvaluator<'a> {
    model: &'a LpvDs,
    theta: Vec<f64>,
    state: Vec<f64>,
    derivative: Vec<f64>,
}

impl LpvDsEvaluator<'_> {
    /// The model evaluated.
    pub fn model(&self) -> &LpvDs {
        self.model
    }

    /// First order: the velocity at absolute position `x` into `out` (both length d).
    pub fn velocity(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), LpvDsError> {
        let m = self.model;
        if m.order != Order::First {
            return Err(LpvDsError::WrongOrder {
                order: 2,
                what: "velocity field (use acceleration)",
            });
        }
        check_len("x", x, m.dim)?;
        check_len("out", out, m.dim)?;
        for ((s, xi), ti) in self.state.iter_mut().zip(x).zip(&m.attractor) {
            *s = xi - ti;
        }
        self.apply_state()?;
        out.copy_from_slice(&self.derivative);
        Ok(())
    }

    /// Second order: the acceleration at absolute position `x` and velocity `xdot` into
    /// `out` (all length d).
    pub fn acceleration(
        &mut self,
        x: &[f64],
        xdot: &[f64],
        out: &mut [f64],
    ) -> Result<(), LpvDsError> {
        let m = self.model;
        if m.order != Order::Second {
            return Err(LpvDsError::WrongOrder {
                order: 1,
                what: "acceleration field (use velocity)",
            });
        }
        let d = m.dim;
        check_len("x", x, d)?;
        check_len("xdot", xdot, d)?;
        check_len("out", out, d)?;
        for i in 0..d {
            self.state[i] = x[i] - m.attractor[i];
            self.state[d + i] = xdot[i];
        }
        self.apply_state()?;
        out.copy_from_slice(&self.derivative[d..]);
        Ok(())
    }

    /// `s_dot` for the relative state `s` (length n) into `out` (length n).
    pub fn state_derivative(&mut self, state: &[f64], out: &mut [f64]) -> Result<(), LpvDsError> {
        let n = self.model.state_dim();
        check_len("state", state, n)?;
        check_len("out", out, n)?;
        self.state.copy_from_slice(state);
        self.apply_state()?;
        out.copy_from_slice(&self.derivative);
        Ok(())
    }

    /// `derivative = sum_k theta_k(state) A_k state`.
    fn apply_state(&mut self) -> Result<(), LpvDsError> {
        let m = self.model;
        let n = m.state_dim();
        m.gmm.posteriors(&self.state, &mut self.theta)?;
        self.derivative.fill(0.0);
        for (ak, &th) in m.a.chunks(n * n).zip(&self.theta) {
            if th == 0.0 {
                continue;
            }
            for (r, row) in ak.chunks(n).enumerate() {
                let dot: f64 = row.iter().zip(&self.state).map(|(a, s)| a * s).sum();
                self.derivative[r] += th * dot;
            }
        }
        Ok(())
    }
}

fn check_len(name: &'static str, v: &[f64], expected: usize) -> Result<(), LpvDsError> {
    if v.len() != expected {
        return Err(LpvDsError::InputLength {
            name,
            expected,
            got: v.len(),
        });
    }
    Ok(())
}
