//! Evaluation and reports of every model kind, with CI gates: a boundary's confusion
//! matrix and FPR/TPR/ACC/F1 on an SCA dataset (docs/CONCEPTS.md, +1 boundary/free as
//! the positive class; here); a workspace GMM on held-out reachable points and
//! unreachable probes ([`workspace`]); an LPV-DS on demonstrations ([`lpv`]). Each
//! kind gives a report [`Section`] (markdown table, verdict, SVG plots from [`plots`]);
//! [`assemble`] joins sections into one document ([`section`]). [`detect_data`] tells
//! which kind of data a path holds, so a caller can refuse a wrong pairing. The reports
//! of a closed-loop verification run are in [`verify`].
//!
//! A pair is predicted free (+1) when Gamma > 0 and collided (-1) otherwise: Gamma = 0
//! is treated as collided, the safe side.

pub mod lpv;
pub mod plots;
pub mod robot_svg;
pub mod section;
pub mod text;
pub mod tuning;
pub mod verify;
pub mod workspace;

pub use lpv::{evaluate_lpvds, lpvds_section, LpvEvalOptions, LpvEvaluation, LpvGates};
pub use plots::PlotError;
pub use section::{assemble, overall, write_report, Section, Verdict};
pub use workspace::{
    evaluate_workspace, evaluate_workspace_dataset, workspace_section, ProbeParams,
    WorkspaceEvaluation, WorkspaceGates,
};

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::dataset::{DatasetError, ScaDataset};
use crate::model::RbfBoundary;
use crate::sca::LabelTruth;
pub use crate::svm::metrics::Confusion;
use crate::svm::tune::TuneTable;

/// Errors of evaluation.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{}: {message}", path.display())]
    Mismatch {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A parameter out of range (the message names it).
    #[error("{0}")]
    Usage(String),
}

/// What a data path holds, by its `meta.json` or its files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DataKind {
    /// An SCA dataset (or a directory of per-pair SCA datasets).
    Sca,
    /// A workspace dataset.
    Workspace,
    /// A directory of demonstration CSV files.
    Demonstrations,
    /// A bare NPY file (workspace points without metadata).
    Npy,
}

impl DataKind {
    pub fn describe(self) -> &'static str {
        match self {
            DataKind::Sca => "an SCA dataset",
            DataKind::Workspace => "a workspace dataset",
            DataKind::Demonstrations => "a directory of demonstrations",
            DataKind::Npy => "a bare NPY file",
        }
    }
}

/// Tells what `path` holds: a dataset directory by the `format` of its `meta.json`, a
/// directory of `*.csv` files, a directory of SCA datasets (per arm pair), an `.npy`
/// file. Anything else is an error naming the path.
pub fn detect_data(path: &Path) -> Result<DataKind, ReportError> {
    let bad = |message: String| ReportError::Mismatch {
        path: path.to_path_buf(),
        message,
    };
    let io = |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    };
    if path.is_file() {
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("npy"))
        {
            return Ok(DataKind::Npy);
        }
        return Err(bad(
            "expected a dataset directory, a directory of demonstrations or an .npy file".into(),
        ));
    }
    let meta = path.join("meta.json");
    if meta.is_file() {
        let text = std::fs::read_to_string(&meta).map_err(|source| ReportError::Io {
            path: meta.clone(),
            source,
        })?;
        let format = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("format")?.as_str().map(str::to_string));
        return match format.as_deref() {
            Some(crate::dataset::sca::FORMAT) => Ok(DataKind::Sca),
            Some(crate::dataset::workspace::FORMAT) => Ok(DataKind::Workspace),
            other => Err(ReportError::Mismatch {
                path: meta,
                message: format!(
                    "format {}: not a tandem dataset",
                    other.map_or("missing".to_string(), |f| format!("`{f}`"))
                ),
            }),
        };
    }
    let mut csv = false;
    let mut sub_sca = false;
    for entry in std::fs::read_dir(path).map_err(io)? {
        let p = entry.map_err(io)?.path();
        if p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
            csv = true;
        }
        // A directory of per-pair SCA datasets (`NAME/<first>-<second>`).
        sub_sca |= p.is_dir()
            && std::fs::read_to_string(p.join("meta.json"))
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .is_some_and(|v| v["format"] == crate::dataset::sca::FORMAT);
    }
    if csv {
        Ok(DataKind::Demonstrations)
    } else if sub_sca {
        Ok(DataKind::Sca)
    } else {
        Err(bad(
            "no meta.json and no *.csv: not a dataset nor a directory of demonstrations".into(),
        ))
    }
}

/// Metrics of one boundary on one dataset.
#[derive(Debug, Clone, Serialize)]
pub struct BoundaryEvaluation {
    pub confusion: Confusion,
    pub fpr: f64,
    pub tpr: f64,
    pub acc: f64,
    pub f1: f64,
    pub n_sv: usize,
    pub rows: u64,
    pub seconds: f64,
    /// Pairs evaluated per second.
    pub throughput: f64,
    /// Which distance labelled the dataset: the truth these rates are measured against.
    pub truth: LabelTruth,
    /// Gamma of every collided and every boundary pair, ascending (for plots and sweeps).
    #[serde(skip)]
    pub gamma: [Vec<f32>; 2],
}

impl BoundaryEvaluation {
    /// FPR and TPR if pairs were called free when Gamma > `threshold`.
    pub fn at_threshold(&self, threshold: f64) -> (f64, f64) {
        let above = |v: &[f32]| v.len() - v.partition_point(|g| (*g as f64) <= threshold);
        let rate = |v: &[f32]| above(v) as f64 / v.len() as f64;
        (rate(&self.gamma[0]), rate(&self.gamma[1]))
    }
}

/// Evaluates `boundary` on every row of `ds`, streaming the features in blocks and
/// evaluating each block in parallel. `progress(done, total)` counts rows.
pub fn evaluate_boundary(
    boundary: &RbfBoundary,
    ds: &ScaDataset,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BoundaryEvaluation, ReportError> {
    let dim = ds.meta.feature_dim();
    if boundary.dim() != dim {
        return Err(ReportError::Mismatch {
            path: ds.dir.clone(),
            message: format!(
                "the boundary takes {} features, the dataset has {dim}",
                boundary.dim()
            ),
        });
    }
    let labels = ds.labels()?;
    let mut reader = ds.features_reader()?;
    let start = Instant::now();
    const BLOCK: usize = 1 << 16;
    let mut x = Vec::with_capacity(BLOCK * dim);
    let mut gamma = [Vec::new(), Vec::new()];
    let mut confusion = Confusion::default();
    let mut done = 0usize;
    while done < labels.len() {
        let n = BLOCK.min(labels.len() - done);
        x.clear();
        reader
            .next_rows_f64(n, &mut x)
            .map_err(DatasetError::from)?;
        let values: Vec<f64> = x
            .par_chunks(dim)
            .map(|row| boundary.gamma(row).unwrap_or(f64::NAN))
            .collect();
        for (k, (&g, &l)) in values.iter().zip(&labels[done..done + n]).enumerate() {
            if g.is_nan() {
                return Err(ReportError::Mismatch {
                    path: ds.features_path(),
                    message: format!("row {}: a feature is not finite", done + k),
                });
            }
            confusion.add(l, g > 0.0);
            gamma[(l > 0) as usize].push(g as f32);
        }
        done += n;
        progress(done as u64, labels.len() as u64);
    }
    let seconds = start.elapsed().as_secs_f64();
    for g in &mut gamma {
        g.sort_unstable_by(f32::total_cmp);
    }
    Ok(BoundaryEvaluation {
        fpr: confusion.fpr(),
        tpr: confusion.tpr(),
        acc: confusion.acc(),
        f1: confusion.f1(),
        confusion,
        n_sv: boundary.basis_count(),
        rows: labels.len() as u64,
        seconds,
        throughput: labels.len() as f64 / seconds.max(1e-9),
        truth: ds.meta.truth,
        gamma,
    })
}

/// CI gates on the dangerous and the costly error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Gates {
    pub max_fpr: Option<f64>,
    pub min_tpr: Option<f64>,
}

/// The verdict of [`Gates::check`] (every kind's gates give a [`Verdict`]).
pub type GateVerdict = Verdict;

impl Gates {
    pub fn check(&self, e: &BoundaryEvaluation) -> GateVerdict {
        // NaN (no collided or no free pairs to judge by) fails a gate too.
        let failures = [
            Verdict::rate_above("FPR", e.fpr, self.max_fpr),
            Verdict::rate_below("TPR", e.tpr, self.min_tpr),
        ];
        Verdict::from_failures(failures.into_iter().flatten().collect())
    }
}

fn boundary_title(model: &Path, data: &Path) -> String {
    format!(
        "Self-collision boundary `{}` on `{}`",
        model.display(),
        data.display()
    )
}

fn boundary_table(e: &BoundaryEvaluation, gates: &Gates) -> String {
    let gate = |g: Option<f64>, cmp: &str| {
        g.map(|x| format!("{cmp} {:.4}%", 100.0 * x))
            .unwrap_or_else(|| "-".into())
    };
    let mut s = String::new();
    s.push_str("| metric | value | gate |\n|---|---|---|\n");
    s.push_str(&format!(
        "| FPR (collided called free) | {:.4}% | {} |\n",
        100.0 * e.fpr,
        gate(gates.max_fpr, "<=")
    ));
    s.push_str(&format!(
        "| TPR (free called free) | {:.4}% | {} |\n",
        100.0 * e.tpr,
        gate(gates.min_tpr, ">=")
    ));
    s.push_str(&format!("| ACC | {:.4}% | - |\n", 100.0 * e.acc));
    s.push_str(&format!("| F1 | {:.4} | - |\n", e.f1));
    s.push_str(&format!("| N_sv | {} | - |\n", e.n_sv));
    let c = &e.confusion;
    s.push_str(&format!(
        "| pairs (TP / FN / FP / TN) | {} ({} / {} / {} / {}) | - |\n",
        e.rows, c.tp, c.fn_, c.fp, c.tn
    ));
    s.push_str(&format!(
        "| throughput | {:.0} pairs/s | - |\n",
        e.throughput
    ));
    s.push_str(&format!("| labels from | {} | - |\n", e.truth.describe()));
    s
}

/// The boundary section: the metrics table, the verdict, and the plots
/// `gamma-histogram.svg` and `threshold-sweep.svg`.
pub fn boundary_section(
    model: &Path,
    data: &Path,
    e: &BoundaryEvaluation,
    gates: &Gates,
) -> Result<Section, PlotError> {
    let name = model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(Section::new(
        boundary_title(model, data),
        gates.check(e),
        boundary_table(e, gates),
    )
    .with_plot(
        "gamma-histogram.svg",
        plots::gamma_histogram(e, &format!("Gamma per class: {name}"))?,
    )
    .with_plot(
        "threshold-sweep.svg",
        plots::threshold_sweep(e, &format!("FPR / TPR vs threshold: {name}"))?,
    ))
}

/// `section` with the C and sigma search that chose the model's hyper-parameters: its
/// table in the body and the heat map of its grid.
pub fn with_tuning(mut section: Section, t: &TuneTable) -> Section {
    let _ = write!(
        section.body_markdown,
        "\n\nC {} and sigma {} (m) were chosen for this data by successive halving:\n\n```text\n{}```\n",
        t.c,
        t.sigma,
        tuning::tune_table(t)
    );
    section.with_plot(
        "tune-heat-map.svg",
        tuning::tune_heat_map(t, "C and sigma search"),
    )
}

/// A markdown report for a CI job summary: a table and a one-line verdict (the
/// boundary section under a `###` heading, without plots).
pub fn markdown(model: &Path, data: &Path, e: &BoundaryEvaluation, gates: &Gates) -> String {
    Section::new(
        boundary_title(model, data),
        gates.check(e),
        boundary_table(e, gates),
    )
    .to_markdown(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval_with(c: Confusion) -> BoundaryEvaluation {
        BoundaryEvaluation {
            fpr: c.fpr(),
            tpr: c.tpr(),
            acc: c.acc(),
            f1: c.f1(),
            confusion: c,
            n_sv: 10,
            rows: c.total(),
            seconds: 1.0,
            throughput: 1.0,
            truth: LabelTruth::Spheres,
            gamma: [vec![-2.0, -1.0, 0.5], vec![-0.5, 1.0, 2.0, 3.0]],
        }
    }

    #[test]
    fn gates_fail_with_their_margin() {
        let e = eval_with(Confusion {
            tp: 97,
            fn_: 3,
            fp: 2,
            tn: 98,
        });
        let pass = Gates {
            max_fpr: Some(0.02),
            min_tpr: Some(0.97),
        };
        assert!(pass.check(&e).passed);
        let fail = Gates {
            max_fpr: Some(0.01),
            min_tpr: Some(0.99),
        };
        let v = fail.check(&e);
        assert!(!v.passed);
        assert_eq!(v.failures.len(), 2);
        assert!(
            v.failures[0].contains("FPR 2.0000% is above the maximum 1.0000% (by 1.0000 points)")
        );
        assert!(v.failures[1].contains("TPR 97.0000% is below the minimum 99.0000%"));
        let md = markdown(Path::new("m.tndm"), Path::new("d"), &e, &fail);
        assert!(md.contains("**FAIL**"));
        assert!(markdown(Path::new("m"), Path::new("d"), &e, &pass).contains("**PASS**"));
    }

    #[test]
    fn threshold_sweep_counts_pairs_above() {
        let e = eval_with(Confusion::default());
        assert_eq!(e.at_threshold(0.0), (1.0 / 3.0, 0.75));
        assert_eq!(e.at_threshold(10.0), (0.0, 0.0));
        assert_eq!(e.at_threshold(-10.0), (1.0, 1.0));
    }
}
