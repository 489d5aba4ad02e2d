//! `tandem.Boundary`: Gamma and dGamma/dx at feature vectors, and, bound to an arm pair
//! of a setup, Gamma, dGamma/dq and the features at joint values.

use std::path::Path;
use std::sync::{Mutex, PoisonError};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sha2::{Digest, Sha256};
use tandem_runtime::kinematics::Setup;
use tandem_runtime::model::{PairBoundaryEvaluator, PairOptions, RbfBoundary};

use crate::arrays::{at_row, rows, same_rows, scalars, shaped, vectors, RowError, Rows};
use crate::{kinematics_error, Origin};

/// The arm pair a boundary evaluates at joint values.
struct Pair {
    /// Holds the kinematic states and buffers it evaluates with, hence the lock.
    eval: Mutex<PairBoundaryEvaluator>,
    setup: String,
    index: usize,
    arms: (String, String),
    dof: (usize, usize),
}

/// A self-collision boundary Gamma (`load_model` on a boundary file).
///
/// `gamma(x)`, `gradient(x)`, `gamma_gradient(x)` take feature vectors: shape `(dim,)`
/// for one (a float / a `(dim,)` array back) or `(n, dim)` for n. Loaded with a setup,
/// `gamma_at_q(q1, q2)`, `gradient_q(q1, q2)`, `gamma_gradient_q(q1, q2)` and
/// `features(q1, q2)` take joint values of the pair's first and second arm (rad, m for
/// prismatic joints): `(dof,)` each, or `(n, dof)` each.
#[pyclass(module = "tandem", frozen)]
pub struct Boundary {
    origin: Origin,
    model: RbfBoundary,
    pair: Option<Pair>,
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Boundary {
    pub(crate) fn new(origin: Origin, model: RbfBoundary) -> Self {
        Boundary {
            origin,
            model,
            pair: None,
        }
    }

    /// Bound to arm pair `index` of the setup file `setup`, with the checks of
    /// `tandem query boundary` (pair index, the setup's sha256 against the one the
    /// model records, the feature dimension).
    pub(crate) fn with_setup(
        origin: Origin,
        model: RbfBoundary,
        setup: &Path,
        index: usize,
        allow_other_setup: bool,
    ) -> PyResult<Self> {
        let s = Setup::from_file(setup).map_err(kinematics_error)?;
        if index >= s.pairs.len() {
            return Err(PyValueError::new_err(format!(
                "pair={index}: {} has {} arm pair(s) (0-based)",
                setup.display(),
                s.pairs.len()
            )));
        }
        let sha = sha256_hex(s.text.as_bytes());
        if let Some(trained) = origin.meta.param("setup_sha256") {
            if trained != sha && !allow_other_setup {
                let short = |h: &str| h[..h.len().min(12)].to_string();
                return Err(PyValueError::new_err(format!(
                    "{}: trained on a setup with sha256 {}, but {} has sha256 {}; pass allow_other_setup=True to use it there anyway",
                    origin.path.display(),
                    short(trained),
                    setup.display(),
                    short(&sha)
                )));
            }
        }
        let arm_pair = s.arm_pair(index);
        let arms = (arm_pair.first.name.clone(), arm_pair.second.name.clone());
        let dof = (arm_pair.first.dof(), arm_pair.second.dof());
        let eval = PairBoundaryEvaluator::new(arm_pair, model.clone(), PairOptions::default())
            .map_err(|e| PyValueError::new_err(format!("{}: {e}", origin.path.display())))?;
        Ok(Boundary {
            origin,
            model,
            pair: Some(Pair {
                eval: Mutex::new(eval),
                setup: setup.display().to_string(),
                index,
                arms,
                dof,
            }),
        })
    }

    fn pair(&self) -> PyResult<&Pair> {
        self.pair.as_ref().ok_or_else(|| {
            PyValueError::new_err(format!(
                "{}: loaded without a setup: joint values need the arm pair, load_model(path, setup=SETUP[, pair=K])",
                self.origin.path.display()
            ))
        })
    }

    /// Gamma and, with `grad`, dGamma/dx of every row (`grad`: n x dim).
    fn eval_features(
        &self,
        py: Python<'_>,
        x: &Rows,
        with_grad: bool,
    ) -> PyResult<(Vec<f64>, Vec<f64>)> {
        let d = self.model.dim();
        let model = &self.model;
        py.detach(|| {
            let mut gammas = Vec::with_capacity(x.n);
            let mut grads = vec![0.0; if with_grad { x.n * d } else { 0 }];
            for i in 0..x.n {
                let g = if with_grad {
                    model.gamma_gradient(x.row(i), &mut grads[i * d..(i + 1) * d])
                } else {
                    model.gamma(x.row(i))
                };
                gammas.push(at_row(i, g)?);
            }
            Ok((gammas, grads))
        })
        .map_err(|e: RowError| e.into_py(x.single))
    }

    /// Gamma, dGamma/dq of both arms (when `with_grad`) and the features at every row
    /// pair of `q1`, `q2`.
    fn eval_joints(
        &self,
        py: Python<'_>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
        with_grad: bool,
    ) -> PyResult<JointResults> {
        let pair = self.pair()?;
        let (r1, r2) = (rows("q1", q1, pair.dof.0)?, rows("q2", q2, pair.dof.1)?);
        same_rows(("q1", &r1), ("q2", &r2))?;
        let (d1, d2, dim) = (pair.dof.0, pair.dof.1, self.model.dim());
        let out = py.detach(|| {
            // The state is scratch, rewritten by every call: a panic elsewhere that
            // poisoned the lock leaves nothing to distrust.
            let mut eval = pair.eval.lock().unwrap_or_else(PoisonError::into_inner);
            let mut res = JointResults {
                gamma: Vec::with_capacity(r1.n),
                grad1: vec![0.0; r1.n * d1],
                grad2: vec![0.0; r1.n * d2],
                features: Vec::with_capacity(r1.n * dim),
                single: r1.single,
            };
            for i in 0..r1.n {
                let g = if with_grad {
                    eval.gamma_gradient(
                        r1.row(i),
                        r2.row(i),
                        &mut res.grad1[i * d1..(i + 1) * d1],
                        &mut res.grad2[i * d2..(i + 1) * d2],
                    )
                } else {
                    eval.gamma(r1.row(i), r2.row(i))
                };
                res.gamma.push(at_row(i, g)?);
                res.features.extend_from_slice(eval.features());
            }
            Ok(res)
        });
        out.map_err(|e: RowError| e.into_py(r1.single))
    }
}

struct JointResults {
    gamma: Vec<f64>,
    grad1: Vec<f64>,
    grad2: Vec<f64>,
    features: Vec<f64>,
    single: bool,
}

#[pymethods]
impl Boundary {
    /// Gamma at feature vectors `x`: `(dim,)` gives a float, `(n, dim)` an `(n,)` array.
    fn gamma(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = rows("x", x, self.model.dim())?;
        let (g, _) = self.eval_features(py, &r, false)?;
        Ok(scalars(py, g, r.single))
    }

    /// dGamma/dx at `x`: `(dim,)` or `(n, dim)`, like `x`.
    fn gradient(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
        let r = rows("x", x, self.model.dim())?;
        let (_, grad) = self.eval_features(py, &r, true)?;
        vectors(py, grad, self.model.dim(), r.single)
    }

    /// `(gamma(x), gradient(x))` in one evaluation.
    fn gamma_gradient(
        &self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
    ) -> PyResult<(Py<PyAny>, Py<PyAny>)> {
        let r = rows("x", x, self.model.dim())?;
        let (g, grad) = self.eval_features(py, &r, true)?;
        Ok((
            scalars(py, g, r.single),
            vectors(py, grad, self.model.dim(), r.single)?,
        ))
    }

    /// Gamma at joint values `q1` (first arm) and `q2` (second arm). Needs a setup.
    fn gamma_at_q(
        &self,
        py: Python<'_>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        let r = self.eval_joints(py, q1, q2, false)?;
        Ok(scalars(py, r.gamma, r.single))
    }

    /// `(dGamma/dq1, dGamma/dq2)` at joint values: `(dof1,)`, `(dof2,)` or `(n, dof1)`,
    /// `(n, dof2)`. Needs a setup.
    fn gradient_q(
        &self,
        py: Python<'_>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
    ) -> PyResult<(Py<PyAny>, Py<PyAny>)> {
        let pair = self.pair()?;
        let r = self.eval_joints(py, q1, q2, true)?;
        Ok((
            vectors(py, r.grad1, pair.dof.0, r.single)?,
            vectors(py, r.grad2, pair.dof.1, r.single)?,
        ))
    }

    /// `(gamma, dGamma/dq1, dGamma/dq2)` in one evaluation. Needs a setup.
    fn gamma_gradient_q(
        &self,
        py: Python<'_>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
    ) -> PyResult<(Py<PyAny>, Py<PyAny>, Py<PyAny>)> {
        let pair = self.pair()?;
        let r = self.eval_joints(py, q1, q2, true)?;
        Ok((
            scalars(py, r.gamma, r.single),
            vectors(py, r.grad1, pair.dof.0, r.single)?,
            vectors(py, r.grad2, pair.dof.1, r.single)?,
        ))
    }

    /// The feature vectors at joint values (the sphere centres of both arms, world
    /// frame): `(dim,)` or `(n, dim)`. Needs a setup.
    fn features(
        &self,
        py: Python<'_>,
        q1: &Bound<'_, PyAny>,
        q2: &Bound<'_, PyAny>,
    ) -> PyResult<Py<PyAny>> {
        let r = self.eval_joints(py, q1, q2, false)?;
        vectors(py, r.features, self.model.dim(), r.single)
    }

    /// `"boundary"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "boundary"
    }

    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.origin.path_str()
    }

    /// The file's metadata (a new dict each time).
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.origin.meta_dict(py)
    }

    /// Number of features.
    #[getter]
    fn dim(&self) -> usize {
        self.model.dim()
    }

    /// Number of basis vectors.
    #[getter]
    fn n_basis(&self) -> usize {
        self.model.basis_count()
    }

    #[getter]
    fn sigma(&self) -> f64 {
        self.model.sigma()
    }

    /// The bias, with the safety offset the model was saved with already subtracted.
    #[getter]
    fn bias(&self) -> f64 {
        self.model.bias()
    }

    /// The weights y_s alpha_s, `(n_basis,)` (a copy).
    #[getter]
    fn weights(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        shaped(py, self.model.weights(), &[self.model.basis_count()])
    }

    /// The basis vectors, `(n_basis, dim)` (a copy).
    #[getter]
    fn basis(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        shaped(
            py,
            self.model.basis(),
            &[self.model.basis_count(), self.model.dim()],
        )
    }

    /// The setup file it was loaded with, or None.
    #[getter]
    fn setup(&self) -> Option<String> {
        self.pair.as_ref().map(|p| p.setup.clone())
    }

    /// The arm pair's index in the setup, or None.
    #[getter]
    fn pair_index(&self) -> Option<usize> {
        self.pair.as_ref().map(|p| p.index)
    }

    /// The pair's arm names (first, second), or None.
    #[getter]
    fn arms(&self) -> Option<(String, String)> {
        self.pair.as_ref().map(|p| p.arms.clone())
    }

    /// The joint counts of the pair's arms (first, second), or None.
    #[getter]
    fn dof(&self) -> Option<(usize, usize)> {
        self.pair.as_ref().map(|p| p.dof)
    }

    fn __repr__(&self) -> String {
        let pair = match &self.pair {
            Some(p) => format!(
                ", setup={:?}, pair={} ({}/{})",
                p.setup, p.index, p.arms.0, p.arms.1
            ),
            None => String::new(),
        };
        format!(
            "<tandem.Boundary {:?}: dim {}, {} basis vectors, sigma {}{pair}>",
            self.origin.path_str(),
            self.model.dim(),
            self.model.basis_count(),
            self.model.sigma()
        )
    }
}
