//! LPV-DS evaluation: a saved model against demonstrations. Derivative RMSE, e_dot,
//! DTW and convergence come from the learner's metrics ([`crate::lpvds::metrics`]) on
//! the model converted back ([`crate::model::convert`]); the final distance to the
//! target of every reproduction; and the stability certificate (P, eps and
//! `max_k lambda_max(A_k^T P + P A_k)`, recomputed from the model), with gates.

use std::path::Path;
use std::time::Instant;

use ndarray::Array2;
use serde::Serialize;

use super::section::{Section, Verdict};
use super::{plots, PlotError, ReportError};
use crate::lpvds::metrics::{evaluate, median_interval};
use crate::lpvds::{
    prepare_demonstrations, reproduction_path, Demonstration, LpvDs, LpvDsParams, Reproduction,
    ReproductionOptions, SavitzkyGolay,
};
use crate::model::{lyapunov_certificates, LpvDsModel};

/// How demonstrations are prepared and reproduced; the defaults are `tandem fit
/// lpvds`'s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LpvEvalOptions {
    /// RK4 step (s); `None`: the median sample interval of the demonstrations.
    pub dt: Option<f64>,
    pub time_limit_factor: f64,
    pub convergence_tol: f64,
    pub sg_window: usize,
    pub sg_order: usize,
}

impl Default for LpvEvalOptions {
    fn default() -> Self {
        let p = LpvDsParams::first_order();
        LpvEvalOptions {
            dt: None,
            time_limit_factor: p.time_limit_factor,
            convergence_tol: p.convergence_tol,
            sg_window: p.sg_window,
            sg_order: p.sg_order,
        }
    }
}

/// What the model's Lyapunov function certifies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Certificate {
    /// P, rows.
    pub p: Vec<Vec<f64>>,
    /// The margin the fit imposed (`A_k^T P + P A_k <= -eps I`).
    pub eps: f64,
    /// `max_k lambda_max(A_k^T P + P A_k)`: negative certifies stability.
    pub certificate: f64,
    /// The same per component.
    pub component_certificates: Vec<f64>,
}

/// Metrics of an LPV-DS on demonstrations.
#[derive(Debug, Clone, Serialize)]
pub struct LpvEvaluation {
    pub order: usize,
    pub dim: usize,
    pub n_components: usize,
    pub n_demonstrations: usize,
    pub n_samples: usize,
    pub target: Vec<f64>,
    /// Integration step used (s).
    pub dt: f64,
    /// RMSE of the modelled derivative (velocity for order 1, acceleration for order 2).
    pub rmse: f64,
    pub e_dot: f64,
    pub dtw_mean: f64,
    /// Largest final distance to the target over the reproductions.
    pub final_error_max: f64,
    pub converged: usize,
    pub all_converged: bool,
    pub reproductions: Vec<Reproduction>,
    /// `None` when the model carries no P.
    pub certificate: Option<Certificate>,
    pub seconds: f64,
    /// Every demonstration with its reproduction (for plots).
    #[serde(skip)]
    pub paths: Vec<PathPair>,
}

/// A demonstration and its reproduction, absolute positions.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPair {
    /// The demonstration's time stamps from 0 (s).
    pub demo_time: Vec<f64>,
    /// `n x d`.
    pub demo: Array2<f64>,
    /// `(steps + 1) x d`, one row every `dt`.
    pub reproduction: Array2<f64>,
}

impl LpvEvaluation {
    /// Whether the model carries P with a negative certificate.
    pub fn certified(&self) -> bool {
        self.certificate
            .as_ref()
            .is_some_and(|c| c.certificate < 0.0)
    }
}

fn rows(n: usize, flat: &[f64]) -> Vec<Vec<f64>> {
    flat.chunks(n).map(<[f64]>::to_vec).collect()
}

/// Evaluates `model` on `demos` (any number, the model's dimension). The reproductions
/// start from every demonstration's first sample (and velocity, order 2).
pub fn evaluate_lpvds(
    model: &LpvDsModel,
    demos: &[Demonstration],
    opts: &LpvEvalOptions,
    data: &Path,
) -> Result<LpvEvaluation, ReportError> {
    let start = Instant::now();
    let mismatch = |message: String| ReportError::Mismatch {
        path: data.to_path_buf(),
        message,
    };
    let d = model.dim();
    if let Some(bad) = demos.iter().find(|x| x.dim() != d) {
        return Err(ReportError::Mismatch {
            path: bad.source.clone(),
            message: format!(
                "{} position columns, the model is {d}-dimensional",
                bad.dim()
            ),
        });
    }
    if demos.is_empty() {
        return Err(mismatch("no demonstrations".into()));
    }
    let n = model.state_dim();
    // The learner's metrics need a P; without one (never saved by `fit lpvds`) they
    // run with the identity, and the certificate below stays absent.
    let learner = match model.lyapunov() {
        Some(_) => LpvDs::try_from(model),
        None => {
            let eye: Vec<f64> = (0..n * n)
                .map(|i| if i % (n + 1) == 0 { 1.0 } else { 0.0 })
                .collect();
            model
                .clone()
                .with_lyapunov(eye, 1.0)
                .and_then(|m| LpvDs::try_from(&m))
        }
    }
    .map_err(|e| mismatch(format!("model: {e}")))?;
    let filter = SavitzkyGolay::new(opts.sg_window, opts.sg_order)
        .map_err(|e| ReportError::Usage(e.to_string()))?;
    let lp = |e: crate::lpvds::LpvDsError| mismatch(e.to_string());
    let prepared = prepare_demonstrations(demos, &filter, Some(model.attractor())).map_err(lp)?;
    let dt = opts
        .dt
        .unwrap_or_else(|| median_interval(demos.iter().map(|x| &x.time[..])));
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ReportError::Usage(format!(
            "dt: expected a finite step > 0 (s), got {dt}"
        )));
    }
    let ro = ReproductionOptions {
        dt,
        time_limit_factor: opts.time_limit_factor,
        convergence_tol: opts.convergence_tol,
    };
    let metrics = evaluate(&learner, &prepared, &ro).map_err(lp)?;
    let mut paths = Vec::new();
    for (demo, raw) in prepared.demos.iter().zip(demos) {
        if let Some((mut path, _)) = reproduction_path(&learner, demo, &ro).map_err(lp)? {
            for mut row in path.outer_iter_mut() {
                for (v, t) in row.iter_mut().zip(model.attractor()) {
                    *v += t;
                }
            }
            let t0 = raw.time.first().copied().unwrap_or(0.0);
            paths.push(PathPair {
                demo_time: raw.time.iter().map(|t| t - t0).collect(),
                demo: raw.position.clone(),
                reproduction: path,
            });
        }
    }
    let certificate = model.lyapunov().map(|l| Certificate {
        p: rows(n, &l.p),
        eps: l.eps,
        certificate: l.certificate,
        component_certificates: lyapunov_certificates(n, model.a_flat(), &l.p),
    });
    let final_error_max = metrics
        .reproductions
        .iter()
        .map(|r| r.final_distance)
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(LpvEvaluation {
        order: model.order(),
        dim: d,
        n_components: model.n_components(),
        n_demonstrations: demos.len(),
        n_samples: prepared.n_samples(),
        target: model.attractor().to_vec(),
        dt,
        rmse: metrics.rmse,
        e_dot: metrics.e_dot,
        dtw_mean: metrics.dtw_mean,
        final_error_max,
        converged: metrics.reproductions.iter().filter(|r| r.converged).count(),
        all_converged: metrics.all_converged,
        reproductions: metrics.reproductions,
        certificate,
        seconds: start.elapsed().as_secs_f64(),
        paths,
    })
}

/// Gates of an LPV-DS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LpvGates {
    pub max_rmse: Option<f64>,
    /// On the largest final distance to the target (the demonstrations' units).
    pub max_final_error: Option<f64>,
    /// The model must carry P with a negative certificate.
    pub require_certificate: bool,
    /// Every reproduction must reach the target: a certified model whose reproductions
    /// stall short of it is not a working DS.
    pub require_convergence: bool,
}

impl Default for LpvGates {
    /// No metric gates; the certificate and convergence are required.
    fn default() -> Self {
        LpvGates {
            max_rmse: None,
            max_final_error: None,
            require_certificate: true,
            require_convergence: true,
        }
    }
}

impl LpvGates {
    pub fn check(&self, e: &LpvEvaluation) -> Verdict {
        let mut failures = Vec::new();
        if let Some(max) = self.max_rmse {
            if e.rmse.is_nan() || e.rmse > max {
                failures.push(format!(
                    "RMSE {:.4e} is above the maximum {:.4e} (by {:.4e})",
                    e.rmse,
                    max,
                    e.rmse - max
                ));
            }
        }
        if let Some(max) = self.max_final_error {
            let worst = e
                .reproductions
                .iter()
                .max_by(|a, b| a.final_distance.total_cmp(&b.final_distance));
            let value = worst.map_or(f64::NAN, |r| r.final_distance);
            if value.is_nan() || value > max {
                let from = worst
                    .and_then(|r| r.source.file_name())
                    .map(|n| format!(" (from {})", n.to_string_lossy()))
                    .unwrap_or_default();
                failures.push(format!(
                    "final distance to the target {value:.4e}{from} is above the maximum {max:.4e} (by {:.4e})",
                    value - max
                ));
            }
        }
        if self.require_convergence && e.converged < e.reproductions.len() {
            let stalled: Vec<String> = e
                .reproductions
                .iter()
                .filter(|r| !r.converged)
                .take(3)
                .map(|r| {
                    format!(
                        "{} ends {:.4e} from it",
                        r.source.file_name().map_or_else(
                            || r.source.display().to_string(),
                            |n| n.to_string_lossy().into_owned()
                        ),
                        r.final_distance
                    )
                })
                .collect();
            failures.push(format!(
                "{} of {} reproductions converged to the target ({})",
                e.converged,
                e.reproductions.len(),
                stalled.join(", ")
            ));
        }
        if self.require_certificate {
            match &e.certificate {
                None => failures.push(
                    "the model carries no Lyapunov matrix P: stability is not certified".into(),
                ),
                Some(c) if c.certificate >= 0.0 || c.certificate.is_nan() => {
                    failures.push(format!(
                        "stability certificate {:.4e} is not negative",
                        c.certificate
                    ))
                }
                Some(_) => {}
            }
        }
        Verdict::from_failures(failures)
    }
}

fn matrix_cell(m: &[Vec<f64>]) -> String {
    let rows: Vec<String> = m
        .iter()
        .map(|r| {
            r.iter()
                .map(|v| format!("{v:.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect();
    format!("`[{}]`", rows.join("; "))
}

/// The LPV-DS section: a table of the metrics and the certificate, the verdict, and
/// the plot `lpvds-reproductions.svg` (with the model's streamlines for a 2-D first
/// order model).
pub fn lpvds_section(
    model_path: &Path,
    data: &Path,
    model: &LpvDsModel,
    e: &LpvEvaluation,
    gates: &LpvGates,
) -> Result<Section, PlotError> {
    let max_cell = |g: Option<f64>| {
        g.map(|x| format!("<= {x:.4e}"))
            .unwrap_or_else(|| "-".into())
    };
    let what = if e.order == 2 {
        "acceleration"
    } else {
        "velocity"
    };
    let mut s = String::from("| metric | value | gate |\n|---|---|---|\n");
    s.push_str(&format!(
        "| RMSE ({what}) | {:.4e} | {} |\n",
        e.rmse,
        max_cell(gates.max_rmse)
    ));
    s.push_str(&format!("| e_dot (mean 1 - cos) | {:.4e} | - |\n", e.e_dot));
    s.push_str(&format!(
        "| DTW distance (mean) | {:.4e} | - |\n",
        e.dtw_mean
    ));
    s.push_str(&format!(
        "| final distance to the target (max) | {:.4e} | {} |\n",
        e.final_error_max,
        max_cell(gates.max_final_error)
    ));
    s.push_str(&format!(
        "| reproductions converged | {} of {} | - |\n",
        e.converged,
        e.reproductions.len()
    ));
    let cert_gate = if gates.require_certificate {
        "< 0"
    } else {
        "-"
    };
    match &e.certificate {
        Some(c) => {
            s.push_str(&format!(
                "| stability certificate max_k lambda_max(A_k^T P + P A_k) | {:.4e} (eps {:.1e}) | {cert_gate} |\n",
                c.certificate, c.eps
            ));
            s.push_str(&format!("| P | {} | - |\n", matrix_cell(&c.p)));
        }
        None => s.push_str(&format!(
            "| stability certificate | none (no P) | {cert_gate} |\n"
        )),
    }
    s.push_str(&format!(
        "| model | order {}, d = {}, K = {} | - |\n",
        e.order, e.dim, e.n_components
    ));
    s.push_str(&format!(
        "| demonstrations | {} ({} samples, dt {:.3e} s) | - |\n",
        e.n_demonstrations, e.n_samples, e.dt
    ));
    let name = model_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let plot = plots::lpv_reproductions(e, Some(model), &format!("reproductions: {name}"))?;
    Ok(Section::new(
        format!("LPV-DS `{}` on `{}`", model_path.display(), data.display()),
        gates.check(e),
        s,
    )
    .with_plot("lpvds-reproductions.svg", plot))
}
