//! `tandem._native`: the runtime crate's models behind PyO3, evaluated on numpy arrays.
//! The pure-Python part of the package (`tandem/`) re-exports these and reads datasets.
//!
//! Every evaluation is the runtime's own code (`RbfBoundary::gamma`,
//! `PairBoundaryEvaluator::gamma_gradient`, `WorkspaceModel::log_pdf`,
//! `LpvDsModel::velocity`), so a value here is bit for bit what the CLI and a Rust
//! controller compute. Errors become `ValueError` / `OSError` with the runtime's one-line
//! message; nothing here panics on input (a panic would surface as PyO3's
//! `PanicException`).

mod arrays;
mod boundary;
mod fields;

use std::path::{Path, PathBuf};

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tandem_runtime::kinematics::KinematicsError;
use tandem_runtime::model::{Model, ModelError, ModelFile, ModelMeta};

pub use boundary::Boundary;
pub use fields::{LpvDs, Workspace};

/// An I/O error as the `OSError` subclass Python would raise for it, with `message`.
fn os_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    match kind {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

pub(crate) fn model_error(e: ModelError) -> PyErr {
    match &e {
        ModelError::Io { error, .. } => os_error(error.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

pub(crate) fn kinematics_error(e: KinematicsError) -> PyErr {
    match &e {
        KinematicsError::Io { source, .. } => os_error(source.kind(), e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// What a model carries besides its numbers, shared by the three model classes.
#[derive(Debug, Clone)]
pub(crate) struct Origin {
    pub path: PathBuf,
    pub meta: ModelMeta,
}

impl Origin {
    /// The metadata as a new dict: `tool_version`, `created_unix_seconds`,
    /// `training_seconds`, `dataset_hash` and `params` (a dict in file order; the first
    /// value of a repeated key, as `ModelMeta::param` reads it).
    pub fn meta_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = &self.meta;
        let d = PyDict::new(py);
        d.set_item("tool_version", &m.tool_version)?;
        d.set_item("created_unix_seconds", m.created_unix_seconds)?;
        d.set_item("training_seconds", m.training_seconds)?;
        d.set_item("dataset_hash", &m.dataset_hash)?;
        let params = PyDict::new(py);
        for (k, v) in &m.params {
            if !params.contains(k)? {
                params.set_item(k, v)?;
            }
        }
        d.set_item("params", params)?;
        Ok(d)
    }

    pub fn path_str(&self) -> String {
        self.path.display().to_string()
    }
}

/// Loads a `.tndm` model file: a `Boundary`, `Workspace` or `LpvDs` by the kind it holds.
///
/// With `setup` (a setup file, for boundaries only) the boundary is bound to arm pair
/// `pair` of that setup and also evaluates at joint values (`gamma_at_q`,
/// `gradient_q`, `features`); a boundary trained on another setup is refused unless
/// `allow_other_setup`, as `tandem query boundary` does.
#[pyfunction]
#[pyo3(signature = (path, *, setup=None, pair=0, allow_other_setup=false))]
fn load_model(
    py: Python<'_>,
    path: PathBuf,
    setup: Option<PathBuf>,
    pair: usize,
    allow_other_setup: bool,
) -> PyResult<Py<PyAny>> {
    let file = ModelFile::load(&path).map_err(model_error)?;
    let origin = Origin {
        path: path.clone(),
        meta: file.meta,
    };
    let kind = file.model.kind();
    match (file.model, setup) {
        (Model::Boundary(b), setup) => {
            let boundary = match setup {
                Some(s) => Boundary::with_setup(origin, b, &s, pair, allow_other_setup)?,
                None => Boundary::new(origin, b),
            };
            Ok(Py::new(py, boundary)?.into_any())
        }
        (_, Some(_)) => Err(setup_not_for(&path, kind)),
        (Model::WorkspaceGmm(w), None) => Ok(Py::new(py, Workspace::new(origin, w))?.into_any()),
        (Model::LpvDs(m), None) => Ok(Py::new(py, LpvDs::new(origin, m))?.into_any()),
    }
}

fn setup_not_for(path: &Path, kind: tandem_runtime::ModelKind) -> PyErr {
    PyValueError::new_err(format!(
        "{}: setup= applies to boundary models only; this is a {kind} model",
        path.display()
    ))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_model, m)?)?;
    m.add_class::<Boundary>()?;
    m.add_class::<Workspace>()?;
    m.add_class::<LpvDs>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
