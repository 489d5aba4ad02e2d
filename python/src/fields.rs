//! `tandem.Workspace` (a reachable-workspace GMM: densities and feasibility at points of
//! the arm's base frame) and `tandem.LpvDs` (an LPV dynamical system: velocities, or
//! accelerations of a second-order model).

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tandem_runtime::gmm::Gmm;
use tandem_runtime::{LpvDsModel, ValidationError, WorkspaceModel};

use crate::arrays::{at_row, flags, rows, same_rows, scalars, shaped, vectors, RowError, Rows};
use crate::Origin;

/// `f` at every row of `x`, without the GIL; the first failure names its row.
fn per_row<T: Send>(
    py: Python<'_>,
    x: &Rows,
    f: impl Fn(&[f64]) -> Result<T, ValidationError> + Send + Sync,
) -> PyResult<Vec<T>> {
    py.detach(|| {
        (0..x.n)
            .map(|i| at_row(i, f(x.row(i))))
            .collect::<Result<Vec<T>, RowError>>()
    })
    .map_err(|e: RowError| e.into_py(x.single))
}

fn gmm_weights(py: Python<'_>, g: &Gmm) -> PyResult<Py<PyAny>> {
    shaped(py, g.weights(), &[g.n_components()])
}

fn gmm_means(py: Python<'_>, g: &Gmm) -> PyResult<Py<PyAny>> {
    shaped(py, g.means_flat(), &[g.n_components(), g.dim()])
}

fn gmm_covariances(py: Python<'_>, g: &Gmm) -> PyResult<Py<PyAny>> {
    shaped(
        py,
        g.covariances_flat(),
        &[g.n_components(), g.dim(), g.dim()],
    )
}

/// A reachable-workspace GMM of one arm (`load_model` on a workspace file). Points are
/// in the arm's **base frame**: `(dim,)` for one (a float / bool back), `(n, dim)` for n.
#[pyclass(module = "tandem", frozen)]
pub struct Workspace {
    origin: Origin,
    model: WorkspaceModel,
}

impl Workspace {
    pub(crate) fn new(origin: Origin, model: WorkspaceModel) -> Self {
        Workspace { origin, model }
    }

    fn rows(&self, x: &Bound<'_, PyAny>) -> PyResult<Rows> {
        rows("x", x, self.model.dim())
    }
}

#[pymethods]
impl Workspace {
    /// Log of the mixture density at `x`.
    fn log_density(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = self.rows(x)?;
        let v = per_row(py, &r, |p| self.model.log_pdf(p))?;
        Ok(scalars(py, v, r.single))
    }

    /// The mixture density at `x` (`exp(log_density)`).
    fn density(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = self.rows(x)?;
        let v = per_row(py, &r, |p| self.model.pdf(p))?;
        Ok(scalars(py, v, r.single))
    }

    /// `density(x) - threshold`: positive inside the workspace.
    fn margin(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = self.rows(x)?;
        let v = per_row(py, &r, |p| self.model.margin(p))?;
        Ok(scalars(py, v, r.single))
    }

    /// `density(x) >= threshold`.
    fn feasible(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = self.rows(x)?;
        let v = per_row(py, &r, |p| self.model.is_feasible(p))?;
        Ok(flags(py, v, r.single))
    }

    /// `"workspace"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "workspace"
    }

    #[getter]
    fn path(&self) -> String {
        self.origin.path_str()
    }

    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.origin.meta_dict(py)
    }

    #[getter]
    fn dim(&self) -> usize {
        self.model.dim()
    }

    #[getter]
    fn n_components(&self) -> usize {
        self.model.gmm().n_components()
    }

    /// The density threshold (a linear pdf value).
    #[getter]
    fn threshold(&self) -> f64 {
        self.model.threshold()
    }

    /// The priors, `(K,)`.
    #[getter]
    fn weights(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_weights(py, self.model.gmm())
    }

    /// The means, `(K, dim)`.
    #[getter]
    fn means(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_means(py, self.model.gmm())
    }

    /// The covariances, `(K, dim, dim)`.
    #[getter]
    fn covariances(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_covariances(py, self.model.gmm())
    }

    fn __repr__(&self) -> String {
        format!(
            "<tandem.Workspace {:?}: dim {}, {} components, threshold {}>",
            self.origin.path_str(),
            self.model.dim(),
            self.model.gmm().n_components(),
            self.model.threshold()
        )
    }
}

/// An LPV dynamical system (`load_model` on an LPV-DS file). First order:
/// `velocity(x)`; second order: `acceleration(x, xdot)`. `x` is `(dim,)` or `(n, dim)`.
#[pyclass(module = "tandem", frozen)]
pub struct LpvDs {
    origin: Origin,
    model: LpvDsModel,
}

impl LpvDs {
    pub(crate) fn new(origin: Origin, model: LpvDsModel) -> Self {
        LpvDs { origin, model }
    }
}

#[pymethods]
impl LpvDs {
    /// `x_dot(x)` of a first-order model: `(dim,)` or `(n, dim)`, like `x`.
    fn velocity(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let (d, k) = (self.model.dim(), self.model.n_components());
        let r = rows("x", x, d)?;
        let v = per_row(py, &r, |p| {
            let (mut theta, mut out) = (vec![0.0; k], vec![0.0; d]);
            self.model.velocity(p, &mut theta, &mut out)?;
            Ok(out)
        })?;
        vectors(py, v.concat(), d, r.single)
    }

    /// `x_ddot(x, xdot)` of a second-order model: `(dim,)` or `(n, dim)`, like `x`.
    fn acceleration(
        &self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        xdot: &Bound<'_, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        let (d, k, n) = (
            self.model.dim(),
            self.model.n_components(),
            self.model.state_dim(),
        );
        let (rx, rv) = (rows("x", x, d)?, rows("xdot", xdot, d)?);
        same_rows(("x", &rx), ("xdot", &rv))?;
        let out = py.detach(|| {
            let (mut theta, mut z) = (vec![0.0; k], vec![0.0; n]);
            let mut out = vec![0.0; rx.n * d];
            for i in 0..rx.n {
                let o = &mut out[i * d..(i + 1) * d];
                let r = self
                    .model
                    .acceleration(rx.row(i), rv.row(i), &mut theta, &mut z, o);
                at_row(i, r)?;
            }
            Ok(out)
        });
        let out = out.map_err(|e: RowError| e.into_py(rx.single))?;
        vectors(py, out, d, rx.single)
    }

    /// `"lpvds"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "lpvds"
    }

    #[getter]
    fn path(&self) -> String {
        self.origin.path_str()
    }

    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.origin.meta_dict(py)
    }

    /// The position dimension d.
    #[getter]
    fn dim(&self) -> usize {
        self.model.dim()
    }

    /// 1 (velocity field) or 2 (acceleration field).
    #[getter]
    fn order(&self) -> usize {
        self.model.order()
    }

    #[getter]
    fn n_components(&self) -> usize {
        self.model.n_components()
    }

    /// The attractor, `(dim,)`.
    #[getter]
    fn attractor(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        shaped(py, self.model.attractor(), &[self.model.dim()])
    }

    /// The matrices A_k, `(K, N, N)` with N = order * dim.
    #[getter]
    fn a(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let n = self.model.state_dim();
        shaped(py, self.model.a_flat(), &[self.model.n_components(), n, n])
    }

    /// The scheduling GMM's priors, means and covariances.
    #[getter]
    fn weights(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_weights(py, self.model.gmm())
    }

    #[getter]
    fn means(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_means(py, self.model.gmm())
    }

    #[getter]
    fn covariances(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        gmm_covariances(py, self.model.gmm())
    }

    /// `max_k lambda_max(A_k^T P + P A_k)` (negative: stable), or None without P.
    #[getter]
    fn certificate(&self) -> Option<f64> {
        self.model.certificate()
    }

    fn __repr__(&self) -> String {
        format!(
            "<tandem.LpvDs {:?}: order {}, dim {}, {} components>",
            self.origin.path_str(),
            self.model.order(),
            self.model.dim(),
            self.model.n_components()
        )
    }
}
