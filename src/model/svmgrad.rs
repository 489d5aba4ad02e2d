//! The SVMGrad text formats (docs/FORMATS.md §3-4): the model file that `svm_grad.cpp` reads
//! with `>>`, and its test-data file. Writers produce the layout in `docs/FORMATS.md`;
//! readers, unlike SVMGrad, check every count and name the line at fault.
//!
//! Model layout written here (each `<...>` one line; numbers as
//! [`write_number`](super::text::write_number), single spaces, LF):
//!
//! ```text
//! <D>
//! <nSV>
//! <b>
//! <sigma>
//! (empty line)
//! <y_1 alpha_1 ... y_nSV alpha_nSV>
//! (empty line)
//! <feature 1 of SV 1 ... feature 1 of SV nSV>
//! ...                                          (D lines)
//! <feature D of SV 1 ... feature D of SV nSV>
//! ```

use std::path::Path;

use ndarray::{Array1, Array2, ArrayView2};

use super::boundary::RbfBoundary;
use super::error::{ModelError, ValidationError};
use super::text::{parse_finite, read_text, write_file_atomic, write_number, Tokens};

fn push_row(out: &mut String, values: impl IntoIterator<Item = f64>) {
    for (i, v) in values.into_iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        write_number(out, v);
    }
    out.push('\n');
}

/// The SVMGrad model text of `b` (a validated boundary has only finite numbers).
///
/// ```
/// use tandem::model::{format_svmgrad, RbfBoundary};
/// let b = RbfBoundary::new(2, 0.5, -1.0, vec![0.0, 1.0, 2.0, 3.0], vec![1.5, -2.0]).unwrap();
/// assert_eq!(format_svmgrad(&b), "2\n2\n-1\n0.5\n\n1.5 -2\n\n0 2\n1 3\n");
/// ```
pub fn format_svmgrad(b: &RbfBoundary) -> String {
    let (d, k) = (b.dim(), b.basis_count());
    let mut out = String::with_capacity(16 * (k * (d + 1) + 4));
    out.push_str(&format!("{d}\n{k}\n"));
    push_row(&mut out, [b.bias()]);
    push_row(&mut out, [b.sigma()]);
    out.push('\n');
    push_row(&mut out, b.weights().iter().copied());
    out.push('\n');
    for j in 0..d {
        push_row(&mut out, (0..k).map(|s| b.basis()[s * d + j]));
    }
    out
}

/// Writes [`format_svmgrad`] atomically (refusing an existing file unless `force`).
pub fn write_svmgrad(path: &Path, b: &RbfBoundary, force: bool) -> Result<(), ModelError> {
    write_file_atomic(path, format_svmgrad(b).as_bytes(), force)
}

/// Reads numbers in order, naming the field and line of whatever goes wrong.
struct Reader<'a> {
    tokens: Tokens<'a>,
    path: &'a Path,
    len: usize,
}

impl<'a> Reader<'a> {
    fn new(text: &'a str, path: &'a Path) -> Self {
        Reader {
            tokens: Tokens::new(text),
            path,
            len: text.len(),
        }
    }

    fn next(&mut self, field: &str) -> Result<(usize, &'a str), ModelError> {
        let line = self.tokens.line;
        self.tokens.next().ok_or_else(|| {
            ModelError::syntax(
                self.path,
                self.tokens.line.max(line),
                format!("too few numbers: the file ends before {field}"),
            )
        })
    }

    fn number(&mut self, field: &str) -> Result<f64, ModelError> {
        let (line, t) = self.next(field)?;
        parse_finite(t).map_err(|m| ModelError::syntax(self.path, line, format!("{field}: {m}")))
    }

    /// A positive count, written as a plain integer (C++ `>> int` would stop at a `.`).
    fn count(&mut self, field: &str) -> Result<usize, ModelError> {
        let (line, t) = self.next(field)?;
        let n: usize = t.parse().map_err(|_| {
            ModelError::syntax(
                self.path,
                line,
                format!("{field}: {t:?} is not a whole number"),
            )
        })?;
        if n == 0 {
            return Err(ModelError::syntax(self.path, line, format!("{field} is 0")));
        }
        Ok(n)
    }

    /// `n` numbers, after a sanity check that the file can hold them at all (each
    /// number takes at least two bytes), so a lying header cannot make us allocate.
    fn numbers(&mut self, n: Option<usize>, field: &str) -> Result<Vec<f64>, ModelError> {
        let line = self.tokens.line;
        let n = match n {
            Some(n) if n <= self.len / 2 + 1 => n,
            _ => {
                return Err(ModelError::syntax(
                    self.path,
                    line,
                    format!("{field}: the header asks for more numbers than the file can hold"),
                ))
            }
        };
        let mut v = Vec::with_capacity(n);
        for i in 0..n {
            v.push(self.number(&format!("{field} {} of {n}", i + 1))?);
        }
        Ok(v)
    }

    fn end(&mut self, after: &str) -> Result<(), ModelError> {
        match self.tokens.next() {
            None => Ok(()),
            Some((line, t)) => Err(ModelError::syntax(
                self.path,
                line,
                format!("extra number {t:?} after {after}"),
            )),
        }
    }
}

/// Parses an SVMGrad model. `expected_dim` (e.g. an arm pair's feature dimension) is
/// checked against the header's D.
pub fn parse_svmgrad(
    text: &str,
    path: &Path,
    expected_dim: Option<usize>,
) -> Result<RbfBoundary, ModelError> {
    let mut r = Reader::new(text, path);
    let d = r.count("D")?;
    let d_line = r.tokens.line;
    if let Some(e) = expected_dim {
        if e != d {
            return Err(ModelError::syntax(
                path,
                d_line,
                format!("D is {d}, expected {e} features"),
            ));
        }
    }
    let k = r.count("nSV")?;
    let bias = r.number("b")?;
    let sigma = r.number("sigma")?;
    let weights = r.numbers(Some(k), "y*alpha")?;
    let sv = r.numbers(k.checked_mul(d), "support-vector value")?;
    r.end(&format!(
        "the {d} x {k} support vectors (header D = {d}, nSV = {k})"
    ))?;
    let mut basis = vec![0.0; k * d];
    for j in 0..d {
        for s in 0..k {
            basis[s * d + j] = sv[j * k + s];
        }
    }
    RbfBoundary::new(d, sigma, bias, basis, weights).map_err(|e| e.in_file(path))
}

/// Reads an SVMGrad model file (`tandem model import svmgrad`).
pub fn read_svmgrad(path: &Path, expected_dim: Option<usize>) -> Result<RbfBoundary, ModelError> {
    parse_svmgrad(&read_text(path)?, path, expected_dim)
}

/// SVMGrad test data: `M` samples of dimension `D` with labels, `Gamma` values and
/// gradients. Arrays are sample-major (`M x D`); the file stores them transposed.
#[derive(Debug, Clone, PartialEq)]
pub struct SvmGradTestData {
    /// `M x D`.
    pub x: Array2<f64>,
    /// `M` labels (+1 boundary, -1 collided).
    pub y: Array1<f64>,
    /// `M` values of Gamma.
    pub gamma: Array1<f64>,
    /// `M x D` gradients dGamma/dx.
    pub gradient: Array2<f64>,
}

impl SvmGradTestData {
    /// Evaluates `b` at the rows of `x` (with labels `y`) to make test data.
    pub fn from_boundary(
        b: &RbfBoundary,
        x: ArrayView2<f64>,
        y: &[f64],
    ) -> Result<Self, ValidationError> {
        let (m, d) = x.dim();
        if y.len() != m {
            return Err(ValidationError::new(
                "y",
                format!("expected {m} labels, got {}", y.len()),
            ));
        }
        let mut gamma = Array1::zeros(m);
        let mut gradient = Array2::zeros((m, d));
        let mut row = vec![0.0; d];
        let mut g = vec![0.0; d];
        for i in 0..m {
            row.iter_mut().zip(x.row(i)).for_each(|(o, v)| *o = *v);
            gamma[i] = b
                .gamma_gradient(&row, &mut g)
                .map_err(|e| ValidationError::new(format!("x row {i}: {}", e.field), e.message))?;
            gradient
                .row_mut(i)
                .iter_mut()
                .zip(&g)
                .for_each(|(o, v)| *o = *v);
        }
        Ok(SvmGradTestData {
            x: x.to_owned(),
            y: Array1::from(y.to_vec()),
            gamma,
            gradient,
        })
    }

    fn validate(&self) -> Result<(), ValidationError> {
        let (m, d) = self.x.dim();
        if m == 0 || d == 0 {
            return Err(ValidationError::new(
                "x",
                "expected at least one sample and one feature",
            ));
        }
        if self.y.len() != m || self.gamma.len() != m || self.gradient.dim() != (m, d) {
            return Err(ValidationError::new(
                "y/gamma/gradient",
                format!("expected {m} labels and values and {m} x {d} gradients"),
            ));
        }
        let all: [(&str, Box<dyn Iterator<Item = &f64>>); 4] = [
            ("x", Box::new(self.x.iter())),
            ("y", Box::new(self.y.iter())),
            ("gamma", Box::new(self.gamma.iter())),
            ("gradient", Box::new(self.gradient.iter())),
        ];
        for (name, mut it) in all {
            if let Some(v) = it.find(|v| !v.is_finite()).copied() {
                return Err(ValidationError::new(name, format!("non-finite value {v}")));
            }
        }
        Ok(())
    }
}

/// The test-data text: `D`, `M`, then x (D lines of M), y (one line), Gamma (one line),
/// gradient (D lines of M), each on its own line.
pub fn format_svmgrad_test_data(t: &SvmGradTestData) -> Result<String, ValidationError> {
    t.validate()?;
    let (m, d) = t.x.dim();
    let mut out = format!("{d}\n{m}\n");
    for j in 0..d {
        push_row(&mut out, t.x.column(j).iter().copied());
    }
    push_row(&mut out, t.y.iter().copied());
    push_row(&mut out, t.gamma.iter().copied());
    for j in 0..d {
        push_row(&mut out, t.gradient.column(j).iter().copied());
    }
    Ok(out)
}

/// Writes [`format_svmgrad_test_data`] atomically.
pub fn write_svmgrad_test_data(
    path: &Path,
    t: &SvmGradTestData,
    force: bool,
) -> Result<(), ModelError> {
    let text = format_svmgrad_test_data(t).map_err(|e| e.in_file(path))?;
    write_file_atomic(path, text.as_bytes(), force)
}

/// Parses SVMGrad test data strictly (counts, numbers, nothing after the gradients).
pub fn parse_svmgrad_test_data(text: &str, path: &Path) -> Result<SvmGradTestData, ModelError> {
    let mut r = Reader::new(text, path);
    let d = r.count("D")?;
    let m = r.count("M")?;
    let dm = d.checked_mul(m);
    let x = r.numbers(dm, "x value")?;
    let y = r.numbers(Some(m), "y")?;
    let gamma = r.numbers(Some(m), "Gamma value")?;
    let g = r.numbers(dm, "gradient value")?;
    r.end(&format!(
        "the {d} x {m} gradients (header D = {d}, M = {m})"
    ))?;
    let transpose = |v: &[f64]| Array2::from_shape_fn((m, d), |(i, j)| v[j * m + i]);
    let t = SvmGradTestData {
        x: transpose(&x),
        y: Array1::from(y),
        gamma: Array1::from(gamma),
        gradient: transpose(&g),
    };
    Ok(t)
}

/// Reads an SVMGrad test-data file.
pub fn read_svmgrad_test_data(path: &Path) -> Result<SvmGradTestData, ModelError> {
    parse_svmgrad_test_data(&read_text(path)?, path)
}

/// Largest differences between a boundary and test data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestDataComparison {
    pub samples: usize,
    /// `max_i |Gamma(x_i) - Gamma_i|` and the sample where it occurs.
    pub max_gamma_diff: f64,
    pub worst_gamma_sample: usize,
    /// `max_{i,j} |dGamma/dx_j(x_i) - gradient_ij|` and the sample where it occurs.
    pub max_gradient_diff: f64,
    pub worst_gradient_sample: usize,
}

/// Evaluates `b` at every sample of `t` and reports the largest differences.
pub fn compare_with_test_data(
    b: &RbfBoundary,
    t: &SvmGradTestData,
) -> Result<TestDataComparison, ValidationError> {
    t.validate()?;
    let (m, d) = t.x.dim();
    if d != b.dim() {
        return Err(ValidationError::new(
            "D",
            format!("test data has {d} features, the boundary {}", b.dim()),
        ));
    }
    let mut row = vec![0.0; d];
    let mut g = vec![0.0; d];
    let mut c = TestDataComparison {
        samples: m,
        max_gamma_diff: 0.0,
        worst_gamma_sample: 0,
        max_gradient_diff: 0.0,
        worst_gradient_sample: 0,
    };
    for i in 0..m {
        row.iter_mut().zip(t.x.row(i)).for_each(|(o, v)| *o = *v);
        let gamma = b.gamma_gradient(&row, &mut g)?;
        let dg = (gamma - t.gamma[i]).abs();
        if dg > c.max_gamma_diff {
            c.max_gamma_diff = dg;
            c.worst_gamma_sample = i;
        }
        for (a, e) in g.iter().zip(t.gradient.row(i)) {
            let dd = (a - e).abs();
            if dd > c.max_gradient_diff {
                c.max_gradient_diff = dd;
                c.worst_gradient_sample = i;
            }
        }
    }
    Ok(c)
}
