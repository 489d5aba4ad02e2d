//! The lpvDS YAML file that ds-opt's `save_lpvDS_to_Yaml` writes (MATLAB struct dumped
//! by yamlmatlab through SnakeYAML) and the lpvDS C++ runtime reads.
//!
//! Reproduced byte for byte as that tool chain prints it:
//! - keys in the order `name, K, M, Priors, Mu, Sigma, A, attractor, x0_all, dt`, one
//!   `key: value` per line, no document marker, LF line ends, one final newline;
//! - arrays flattened column-major (MATLAB `X(1:end)`), written as flow sequences
//!   `[a, b, c]`; a one-element array is a plain scalar (MATLAB has no 1-vector);
//! - SnakeYAML's line folding at width 80: after each `,`, when the line is already
//!   longer than 80 columns, the next item starts a new line indented by two spaces;
//! - numbers as Java's `Double.toString` with shortest round-trip digits: plain
//!   decimals with at least one fractional digit for `1e-3 <= |x| < 1e7` (`2.0`,
//!   `0.5`, `-0.001`), `d.dddE[-]n` otherwise (`3.1E-4`, `1.0E7`); `K` and `M` too
//!   (`K: 2.0`).

use std::path::Path;

use ndarray::{ArrayView2, ArrayView3};

use super::error::{ModelError, ValidationError};
use super::lpv::LpvDsModel;
use super::text::write_file_atomic;

/// SnakeYAML's default best width.
const WIDTH: usize = 80;

/// Inputs of the YAML writer, in MATLAB's shapes.
#[derive(Debug, Clone)]
pub struct LpvDsYaml<'a> {
    /// Model name: ASCII letters, digits, `_`, `-`, `.`, starting with a letter (so it
    /// is a plain YAML scalar).
    pub name: &'a str,
    /// `K` priors.
    pub priors: &'a [f64],
    /// `M x K` means, one column per component.
    pub mu: ArrayView2<'a, f64>,
    /// `K x M x M` covariances.
    pub sigma: ArrayView3<'a, f64>,
    /// `K x M x M` system matrices.
    pub a: ArrayView3<'a, f64>,
    /// `M` attractor coordinates.
    pub attractor: &'a [f64],
    /// `M x n` initial points (one column per demonstration).
    pub x0_all: ArrayView2<'a, f64>,
    pub dt: f64,
}

/// Java's `Double.toString` of a finite `x`, with shortest round-trip digits.
///
/// ```
/// use tandem::model::java_double;
/// assert_eq!(java_double(2.0), "2.0");
/// assert_eq!(java_double(3.1e-4), "3.1E-4");
/// assert_eq!(java_double(-0.004076), "-0.004076");
/// assert_eq!(java_double(1.0e7), "1.0E7");
/// assert_eq!(java_double(123456.5), "123456.5");
/// ```
pub fn java_double(x: f64) -> String {
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    let sign = if x < 0.0 { "-" } else { "" };
    let a = x.abs();
    // `{:e}` gives the shortest digits: "d.ddde-n" or "de5".
    let sci = format!("{a:e}");
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    if (1e-3..1e7).contains(&a) {
        if exp >= 0 {
            let int_len = exp as usize + 1;
            let (int, frac) = if digits.len() > int_len {
                (digits[..int_len].to_string(), digits[int_len..].to_string())
            } else {
                (format!("{digits:0<int_len$}"), "0".to_string())
            };
            format!("{sign}{int}.{frac}")
        } else {
            let zeros = "0".repeat((-exp - 1) as usize);
            format!("{sign}0.{zeros}{digits}")
        }
    } else {
        let (first, rest) = digits.split_at(1);
        let rest = if rest.is_empty() { "0" } else { rest };
        format!("{sign}{first}.{rest}E{exp}")
    }
}

fn check_name(name: &str) -> Result<(), ValidationError> {
    let plain = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    let reserved = ["y", "n", "yes", "no", "true", "false", "on", "off", "null"]
        .contains(&name.to_ascii_lowercase().as_str());
    if !plain || reserved {
        return Err(ValidationError::new(
            "name",
            format!("{name:?} is not a plain YAML word (letters, digits, _ - ., starting with a letter; not a YAML boolean or null)"),
        ));
    }
    Ok(())
}

/// Appends `key: value` for a flattened array.
fn push_array(
    out: &mut String,
    key: &str,
    field: &str,
    values: &[f64],
) -> Result<(), ValidationError> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(ValidationError::new(
            format!("{field}[{i}]"),
            format!("expected a finite number, got {}", values[i]),
        ));
    }
    let mut line = format!("{key}:");
    match values {
        [v] => {
            line.push(' ');
            line.push_str(&java_double(*v));
        }
        _ => {
            line.push_str(" [");
            for (i, v) in values.iter().enumerate() {
                if i > 0 {
                    line.push(',');
                }
                if line.len() > WIDTH {
                    out.push_str(&line);
                    out.push('\n');
                    line = "  ".into();
                } else if i > 0 {
                    line.push(' ');
                }
                line.push_str(&java_double(*v));
            }
            line.push(']');
        }
    }
    out.push_str(&line);
    out.push('\n');
    Ok(())
}

/// Column-major flattening of the `K` matrices of a `K x M x M` array (MATLAB's
/// `X(1:end)` of an `M x M x K` array).
fn flatten_stack(a: &ArrayView3<f64>) -> Vec<f64> {
    let (k, r, c) = a.dim();
    let mut v = Vec::with_capacity(k * r * c);
    for m in 0..k {
        for j in 0..c {
            for i in 0..r {
                v.push(a[[m, i, j]]);
            }
        }
    }
    v
}

fn flatten_columns(a: &ArrayView2<f64>) -> Vec<f64> {
    a.t().iter().copied().collect()
}

/// The YAML text.
///
/// ```
/// use ndarray::{arr2, arr3};
/// use tandem::model::{format_lpvds_yaml, LpvDsYaml};
/// let (mu, sigma, a, x0) = (arr2(&[[1.0], [2.0]]), arr3(&[[[1.0, 0.0], [0.0, 1.0]]]),
///     arr3(&[[[-1.0, 0.0], [0.0, -1.0]]]), arr2(&[[0.5], [0.25]]));
/// let y = format_lpvds_yaml(&LpvDsYaml { name: "demo", priors: &[1.0], mu: mu.view(),
///     sigma: sigma.view(), a: a.view(), attractor: &[0.0, 0.0], x0_all: x0.view(), dt: 0.005 }).unwrap();
/// assert_eq!(y, "name: demo\nK: 1.0\nM: 2.0\nPriors: 1.0\nMu: [1.0, 2.0]\n\
///     Sigma: [1.0, 0.0, 0.0, 1.0]\nA: [-1.0, 0.0, 0.0, -1.0]\nattractor: [0.0, 0.0]\n\
///     x0_all: [0.5, 0.25]\ndt: 0.005\n");
/// ```
pub fn format_lpvds_yaml(m: &LpvDsYaml) -> Result<String, ValidationError> {
    check_name(m.name)?;
    let k = m.priors.len();
    let dim = m.attractor.len();
    if k == 0 || dim == 0 {
        return Err(ValidationError::new(
            "priors",
            "expected at least one component and one dimension",
        ));
    }
    if m.mu.dim() != (dim, k) {
        return Err(ValidationError::new(
            "mu",
            format!("expected {dim} x {k}, got {:?}", m.mu.dim()),
        ));
    }
    for (field, a) in [("sigma", &m.sigma), ("A", &m.a)] {
        if a.dim() != (k, dim, dim) {
            return Err(ValidationError::new(
                field,
                format!("expected {k} x {dim} x {dim}, got {:?}", a.dim()),
            ));
        }
    }
    if m.x0_all.nrows() != dim {
        return Err(ValidationError::new(
            "x0_all",
            format!("expected {dim} rows, got {}", m.x0_all.nrows()),
        ));
    }
    if !m.dt.is_finite() {
        return Err(ValidationError::new(
            "dt",
            format!("expected a finite number, got {}", m.dt),
        ));
    }
    let mut out = format!("name: {}\n", m.name);
    out.push_str(&format!("K: {}\n", java_double(k as f64)));
    out.push_str(&format!("M: {}\n", java_double(dim as f64)));
    push_array(&mut out, "Priors", "priors", m.priors)?;
    push_array(&mut out, "Mu", "mu", &flatten_columns(&m.mu))?;
    push_array(&mut out, "Sigma", "sigma", &flatten_stack(&m.sigma))?;
    push_array(&mut out, "A", "A", &flatten_stack(&m.a))?;
    push_array(&mut out, "attractor", "attractor", m.attractor)?;
    if m.x0_all.ncols() == 0 {
        out.push_str("x0_all: []\n");
    } else {
        push_array(&mut out, "x0_all", "x0_all", &flatten_columns(&m.x0_all))?;
    }
    out.push_str(&format!("dt: {}\n", java_double(m.dt)));
    Ok(out)
}

/// The YAML text of an [`LpvDsModel`] with initial points `x0_all` (`N x n`) and `dt`.
pub fn lpvds_model_yaml(
    name: &str,
    model: &LpvDsModel,
    x0_all: ArrayView2<f64>,
    dt: f64,
) -> Result<String, ValidationError> {
    if model.order() != 1 {
        return Err(ValidationError::new(
            "order",
            "lpvDS YAML describes first-order models; a second-order model has no such export",
        ));
    }
    let mu = crate::gmm::means_view(model.gmm()).t().to_owned();
    let (sigma, a) = (
        crate::gmm::covariances_view(model.gmm()),
        super::convert::lpvds_a_view(model),
    );
    format_lpvds_yaml(&LpvDsYaml {
        name,
        priors: model.gmm().weights(),
        mu: mu.view(),
        sigma: sigma.view(),
        a: a.view(),
        attractor: model.attractor(),
        x0_all: x0_all.view(),
        dt,
    })
}

/// Writes [`format_lpvds_yaml`] atomically (refusing an existing file unless `force`).
pub fn write_lpvds_yaml(path: &Path, m: &LpvDsYaml, force: bool) -> Result<(), ModelError> {
    let text = format_lpvds_yaml(m).map_err(|e| ModelError::Export {
        path: path.into(),
        message: e.to_string(),
    })?;
    write_file_atomic(path, text.as_bytes(), force)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn java_format() {
        for (x, s) in [
            (0.006508, "0.006508"),
            (-3.91e-4, "-3.91E-4"),
            (1.0, "1.0"),
            (0.001, "0.001"),
            (9999999.0, "9999999.0"),
            (1e-300, "1.0E-300"),
            (12.5, "12.5"),
            (100.0, "100.0"),
            (-0.0, "-0.0"),
            (1.2345e10, "1.2345E10"),
        ] {
            assert_eq!(java_double(x), s, "{x}");
        }
    }

    #[test]
    fn folding_matches_snakeyaml() {
        // SnakeYAML folds after the comma that ends past column 80 (checked against
        // ds-opt's shipped .yml files); lines 1 and 2 are 85 and 86 columns long.
        let v: Vec<f64> = (1..=36).map(|i| -0.25 * i as f64).collect();
        let mut out = String::new();
        push_array(&mut out, "Sigma", "sigma", &v).unwrap();
        let expected = "\
Sigma: [-0.25, -0.5, -0.75, -1.0, -1.25, -1.5, -1.75, -2.0, -2.25, -2.5, -2.75, -3.0,
  -3.25, -3.5, -3.75, -4.0, -4.25, -4.5, -4.75, -5.0, -5.25, -5.5, -5.75, -6.0, -6.25,
  -6.5, -6.75, -7.0, -7.25, -7.5, -7.75, -8.0, -8.25, -8.5, -8.75, -9.0]
";
        assert_eq!(out, expected);
    }
}
