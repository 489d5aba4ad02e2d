//! Values typed on the command line that jobs and queries take: comma-separated number
//! lists and joint vectors (revolute joints optionally in degrees).

use crate::kinematics::{JointKind, Robot};

/// A value typed on the command line that does not parse; names the flag.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ArgError(String);

impl ArgError {
    /// A message that names the flag.
    pub fn new(message: impl Into<String>) -> Self {
        ArgError(message.into())
    }
}

/// Parses a comma-separated list of finite numbers (`--q 0.1,-0.2,...`).
pub fn parse_list(flag: &str, text: &str) -> Result<Vec<f64>, ArgError> {
    text.split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ArgError(format!("{flag}: `{s}` is not a finite number")))
        })
        .collect()
}

/// Joint values from `--q` text (revolute joints in degrees with `deg`), in SI units.
pub fn parse_joints(
    flag: &str,
    text: &str,
    robot: &Robot,
    deg: bool,
) -> Result<Vec<f64>, ArgError> {
    let mut q = parse_list(flag, text)?;
    for (v, j) in q.iter_mut().zip(robot.joints()) {
        if deg && j.kind == JointKind::Revolute {
            *v = v.to_radians();
        }
    }
    Ok(q)
}

impl std::str::FromStr for super::BoundaryMethod {
    type Err = String;

    /// `cpsp` or `exact` (`--method`).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpsp" => Ok(super::BoundaryMethod::Cpsp),
            "exact" => Ok(super::BoundaryMethod::Exact),
            _ => Err("expected cpsp or exact".into()),
        }
    }
}

impl std::str::FromStr for crate::gmm::Criterion {
    type Err = String;

    /// `bic` or `aic` (`--select`), as [`super::train::criterion_name`] spells them.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bic" => Ok(crate::gmm::Criterion::Bic),
            "aic" => Ok(crate::gmm::Criterion::Aic),
            _ => Err("expected bic or aic".into()),
        }
    }
}
