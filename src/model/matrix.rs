//! The Multiarm_ds / LPV `readMatrix` text format and the directory exports built on it
//! (workspace GMM and LPV-DS). Writing and reading are strict because the consumer is
//! not: it takes the column count from the first line, and a size mismatch hangs it.
//!
//! Format: one matrix row per line, numbers separated by exactly one space (number
//! format of [`write_number`]), no leading or trailing spaces, LF line ends (no CR),
//! exactly one newline at the end, at most [`MAX_MATRIX_NUMBERS`] numbers.

use std::path::Path;

use ndarray::{Array2, ArrayView2};

use super::error::{ModelError, ValidationError};
use super::lpv::LpvDsModel;
use super::text::{read_text, write_dir_atomic, write_file_atomic, write_number};
use super::workspace::WorkspaceModel;

/// The consumer's limit on the numbers in one file.
pub const MAX_MATRIX_NUMBERS: usize = 100_000;

/// File names of [`export_workspace_gmm`].
pub const WORKSPACE_FILES: [&str; 4] = ["prior.txt", "mu.txt", "Sigma.txt", "threshold.txt"];
/// File names of [`export_lpvds_matrices`].
pub const LPVDS_FILES: [&str; 5] = ["A.txt", "prior.txt", "mu.txt", "sigma.txt", "attractor.txt"];

/// The text of a matrix. Fails on an empty matrix, more than [`MAX_MATRIX_NUMBERS`]
/// numbers, or a non-finite value (naming `field`).
///
/// ```
/// use ndarray::arr2;
/// let t = tandem::model::format_matrix("m", arr2(&[[1.0, -0.5], [2e-7, 3.0]]).view()).unwrap();
/// assert_eq!(t, "1 -0.5\n2e-7 3\n");
/// ```
pub fn format_matrix(field: &str, m: ArrayView2<f64>) -> Result<String, ValidationError> {
    let (r, c) = m.dim();
    if r == 0 || c == 0 {
        return Err(ValidationError::new(
            field,
            format!("a {r} x {c} matrix cannot be written (readMatrix needs one number)"),
        ));
    }
    if r * c > MAX_MATRIX_NUMBERS {
        return Err(ValidationError::new(
            field,
            format!(
                "{r} x {c} = {} numbers exceeds the readMatrix limit of {MAX_MATRIX_NUMBERS} per file",
                r * c
            ),
        ));
    }
    let mut out = String::with_capacity(r * c * 12);
    for (i, row) in m.rows().into_iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(ValidationError::new(
                    format!("{field}[{i}][{j}]"),
                    format!("expected a finite number, got {v}"),
                ));
            }
            if j > 0 {
                out.push(' ');
            }
            write_number(&mut out, v);
        }
        out.push('\n');
    }
    Ok(out)
}

/// Parses the strict format; `path` names the source in errors.
pub fn parse_matrix(text: &str, path: &Path) -> Result<Array2<f64>, ModelError> {
    let err = |line: usize, message: String| ModelError::syntax(path, line, message);
    if text.is_empty() {
        return Err(err(1, "empty file (expected at least one number)".into()));
    }
    if let Some(pos) = text.find('\r') {
        let line = text[..pos].matches('\n').count() + 1;
        return Err(err(
            line,
            "carriage return (CR): lines must end with LF only".into(),
        ));
    }
    let Some(body) = text.strip_suffix('\n') else {
        let line = text.matches('\n').count() + 1;
        return Err(err(line, "missing newline at the end of the file".into()));
    };
    let mut data = Vec::new();
    let mut cols = 0;
    let mut rows = 0;
    for (i, line) in body.split('\n').enumerate() {
        let n = i + 1;
        if line.is_empty() {
            return Err(err(
                n,
                "empty line (only one newline may end the file)".into(),
            ));
        }
        if line.starts_with(' ') || line.ends_with(' ') {
            return Err(err(n, "leading or trailing space".into()));
        }
        let before = data.len();
        for (j, token) in line.split(' ').enumerate() {
            if token.is_empty() {
                return Err(err(
                    n,
                    "numbers must be separated by exactly one space".into(),
                ));
            }
            let v = super::text::parse_finite(token)
                .map_err(|m| err(n, format!("column {}: {m}", j + 1)))?;
            if data.len() == MAX_MATRIX_NUMBERS {
                return Err(err(
                    n,
                    format!("more than {MAX_MATRIX_NUMBERS} numbers (the readMatrix limit)"),
                ));
            }
            data.push(v);
        }
        let count = data.len() - before;
        if rows == 0 {
            cols = count;
        } else if count != cols {
            return Err(err(
                n,
                format!("{count} numbers, but the first line has {cols}"),
            ));
        }
        rows += 1;
    }
    Array2::from_shape_vec((rows, cols), data)
        .map_err(|e| err(1, format!("internal shape error: {e}")))
}

/// Reads a `readMatrix` file strictly.
pub fn read_matrix(path: &Path) -> Result<Array2<f64>, ModelError> {
    parse_matrix(&read_text(path)?, path)
}

/// Writes one `readMatrix` file atomically (refusing an existing file unless `force`).
pub fn write_matrix(path: &Path, m: ArrayView2<f64>, force: bool) -> Result<(), ModelError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = format_matrix(&name, m).map_err(|e| ModelError::Export {
        path: path.into(),
        message: e.to_string(),
    })?;
    write_file_atomic(path, text.as_bytes(), force)
}

fn export_err(dir: &Path) -> impl Fn(ValidationError) -> ModelError + '_ {
    move |e| ModelError::Export {
        path: dir.into(),
        message: e.to_string(),
    }
}

/// `(K*D) x D`: the `K` matrices of a `K x D x D` row-major array stacked vertically.
fn stacked(k: usize, d: usize, flat: &[f64]) -> Array2<f64> {
    Array2::from_shape_fn((k * d, d), |(r, c)| flat[r * d + c])
}

/// The files of a workspace GMM export, in the order of [`WORKSPACE_FILES`]:
/// `prior.txt` (1 x K), `mu.txt` (D x K, one column per component), `Sigma.txt`
/// ((K*D) x D, the covariances stacked), `threshold.txt` (1 x 1, linear pdf).
pub fn workspace_gmm_files(
    model: &WorkspaceModel,
) -> Result<Vec<(&'static str, String)>, ValidationError> {
    let g = model.gmm();
    let (k, d) = (g.n_components(), g.dim());
    let prior = Array2::from_shape_fn((1, k), |(_, c)| g.weights()[c]);
    let mu = crate::gmm::means_view(g).t().to_owned();
    let cov: Vec<f64> = g.covariances_flat().to_vec();
    let sigma = stacked(k, d, &cov);
    let threshold = Array2::from_elem((1, 1), model.threshold());
    Ok(vec![
        (
            WORKSPACE_FILES[0],
            format_matrix(WORKSPACE_FILES[0], prior.view())?,
        ),
        (
            WORKSPACE_FILES[1],
            format_matrix(WORKSPACE_FILES[1], mu.view())?,
        ),
        (
            WORKSPACE_FILES[2],
            format_matrix(WORKSPACE_FILES[2], sigma.view())?,
        ),
        (
            WORKSPACE_FILES[3],
            format_matrix(WORKSPACE_FILES[3], threshold.view())?,
        ),
    ])
}

/// Writes [`workspace_gmm_files`] into directory `dir` atomically (a temporary
/// directory renamed at the end); refuses an existing `dir` unless `force`.
pub fn export_workspace_gmm(
    dir: &Path,
    model: &WorkspaceModel,
    force: bool,
) -> Result<(), ModelError> {
    let files = workspace_gmm_files(model).map_err(export_err(dir))?;
    write_dir_atomic(dir, &files, &WORKSPACE_FILES, force)
}

/// The files of an LPV-DS export, in the order of [`LPVDS_FILES`]: `A.txt` ((K*N) x N,
/// the `A_k` stacked), `prior.txt` (1 x K), `mu.txt` (N x K), `sigma.txt` ((K*N) x N),
/// `attractor.txt` (1 x N).
pub fn lpvds_matrix_files(
    model: &LpvDsModel,
) -> Result<Vec<(&'static str, String)>, ValidationError> {
    if model.order() != 1 {
        return Err(ValidationError::new(
            "order",
            "the readMatrix LPV runtime is first order; a second-order model has no such export",
        ));
    }
    let g = model.gmm();
    let (k, n) = (g.n_components(), g.dim());
    let a = stacked(k, n, model.a_flat());
    let prior = Array2::from_shape_fn((1, k), |(_, c)| g.weights()[c]);
    let mu = crate::gmm::means_view(g).t().to_owned();
    let cov: Vec<f64> = g.covariances_flat().to_vec();
    let sigma = stacked(k, n, &cov);
    let att = Array2::from_shape_fn((1, n), |(_, c)| model.attractor()[c]);
    Ok(vec![
        (LPVDS_FILES[0], format_matrix(LPVDS_FILES[0], a.view())?),
        (LPVDS_FILES[1], format_matrix(LPVDS_FILES[1], prior.view())?),
        (LPVDS_FILES[2], format_matrix(LPVDS_FILES[2], mu.view())?),
        (LPVDS_FILES[3], format_matrix(LPVDS_FILES[3], sigma.view())?),
        (LPVDS_FILES[4], format_matrix(LPVDS_FILES[4], att.view())?),
    ])
}

/// Writes [`lpvds_matrix_files`] into directory `dir` atomically.
pub fn export_lpvds_matrices(
    dir: &Path,
    model: &LpvDsModel,
    force: bool,
) -> Result<(), ModelError> {
    let files = lpvds_matrix_files(model).map_err(export_err(dir))?;
    write_dir_atomic(dir, &files, &LPVDS_FILES, force)
}
