//! numpy inputs as rows of f64 and results back as numpy arrays: a `(w,)` input is one
//! point and gives a scalar (or a `(k,)` array), an `(n, w)` input gives `(n,)` (or
//! `(n, k)`).

use numpy::{AllowTypeChange, PyArray1, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat};
use tandem_runtime::ValidationError;

/// The rows of one input, copied: the evaluation runs without the GIL, and a numpy
/// buffer that Python code could write to meanwhile must not be read then.
pub struct Rows {
    pub data: Vec<f64>,
    pub width: usize,
    pub n: usize,
    /// The input was one point (`(w,)`): results are unwrapped to a scalar / a vector.
    pub single: bool,
}

impl Rows {
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.width..(i + 1) * self.width]
    }
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `x` as rows of `width` numbers; anything numpy can turn into a float array is taken
/// (lists, integer arrays, non-contiguous views).
pub fn rows(name: &str, x: &Bound<'_, PyAny>, width: usize) -> PyResult<Rows> {
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = x
        .extract()
        .map_err(|e| PyValueError::new_err(format!("{name}: expected an array of numbers: {e}")))?;
    let shape = array.shape().to_vec();
    let (n, single) = match shape[..] {
        [w] if w == width => (1, true),
        [n, w] if w == width => (n, false),
        _ => {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({width},) or (n, {width}), got {}",
                shape_text(&shape)
            )))
        }
    };
    // Logical (row-major) order whatever the strides.
    let data = array.as_array().iter().copied().collect();
    Ok(Rows {
        data,
        width,
        n,
        single,
    })
}

/// Two inputs evaluated together (one configuration of each arm): the same point count.
pub fn same_rows(a: (&str, &Rows), b: (&str, &Rows)) -> PyResult<()> {
    let (na, ra) = a;
    let (nb, rb) = b;
    if ra.single != rb.single || ra.n != rb.n {
        let count = |r: &Rows| {
            if r.single {
                "one point".to_string()
            } else {
                format!("{} rows", r.n)
            }
        };
        return Err(PyValueError::new_err(format!(
            "{na} has {}, {nb} has {}: pass one point of each or the same number of rows",
            count(ra),
            count(rb)
        )));
    }
    Ok(())
}

/// A failure at row `i` of an input, as the ValueError the caller sees (the row is only
/// named for a batch).
pub struct RowError {
    pub row: usize,
    pub error: ValidationError,
}

impl RowError {
    pub fn into_py(self, single: bool) -> PyErr {
        if single {
            PyValueError::new_err(self.error.to_string())
        } else {
            PyValueError::new_err(format!("row {}: {}", self.row, self.error))
        }
    }
}

/// Tags a row's evaluation error with its row.
pub fn at_row<T>(row: usize, r: Result<T, ValidationError>) -> Result<T, RowError> {
    r.map_err(|error| RowError { row, error })
}

/// One value per row: a float for one point, else an `(n,)` array.
pub fn scalars(py: Python<'_>, values: Vec<f64>, single: bool) -> Py<PyAny> {
    match (single, values.first()) {
        (true, Some(&v)) => PyFloat::new(py, v).into_any().unbind(),
        _ => PyArray1::from_vec(py, values).into_any().unbind(),
    }
}

/// One flag per row: a bool for one point, else an `(n,)` bool array.
pub fn flags(py: Python<'_>, values: Vec<bool>, single: bool) -> Py<PyAny> {
    match (single, values.first()) {
        (true, Some(&v)) => PyBool::new(py, v).to_owned().into_any().unbind(),
        _ => PyArray1::from_vec(py, values).into_any().unbind(),
    }
}

/// `k` values per row: a `(k,)` array for one point, else `(n, k)`.
pub fn vectors(py: Python<'_>, values: Vec<f64>, k: usize, single: bool) -> PyResult<Py<PyAny>> {
    let flat = PyArray1::from_vec(py, values);
    if single {
        return Ok(flat.into_any().unbind());
    }
    let n = flat.len() / k.max(1);
    Ok(flat.reshape([n, k])?.into_any().unbind())
}

/// A copy of `values` shaped `shape` (row-major), for the model's own numbers.
pub fn shaped(py: Python<'_>, values: &[f64], shape: &[usize]) -> PyResult<Py<PyAny>> {
    Ok(PyArray1::from_slice(py, values)
        .reshape(shape.to_vec())?
        .into_any()
        .unbind())
}
