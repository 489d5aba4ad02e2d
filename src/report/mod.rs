//! Evaluation and reports: confusion matrices and FPR/TPR/ACC/F1 of a boundary on a
//! dataset (REFERENCE.md §3, +1 boundary/free as the positive class), CI gates, a
//! markdown summary, and SVG plots; the reports of a closed-loop verification run
//! ([`verify`]).
//!
//! A pair is predicted free (+1) when Gamma > 0 and collided (-1) otherwise: Gamma = 0
//! is treated as collided, the safe side.

pub mod plots;
pub mod verify;

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::dataset::npy::{decode_f64, NpyReader};
use crate::dataset::{DatasetError, ScaDataset};
use crate::model::RbfBoundary;
pub use crate::svm::metrics::Confusion;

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
    let mut reader = NpyReader::open(&ds.features_path()).map_err(DatasetError::from)?;
    let start = Instant::now();
    const BLOCK: usize = 1 << 16;
    let mut raw = vec![0u8; reader.row_len()];
    let mut x = Vec::with_capacity(BLOCK * dim);
    let mut gamma = [Vec::new(), Vec::new()];
    let mut confusion = Confusion::default();
    let mut done = 0usize;
    while done < labels.len() {
        let n = BLOCK.min(labels.len() - done);
        x.clear();
        for _ in 0..n {
            reader.next_raw(&mut raw).map_err(DatasetError::from)?;
            decode_f64(reader.dtype, &raw, &mut x);
        }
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
        gamma,
    })
}

/// CI gates on the dangerous and the costly error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Gates {
    pub max_fpr: Option<f64>,
    pub min_tpr: Option<f64>,
}

/// The verdict of [`Gates::check`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GateVerdict {
    pub passed: bool,
    /// One sentence per failed gate, with the margin.
    pub failures: Vec<String>,
}

impl Gates {
    pub fn check(&self, e: &BoundaryEvaluation) -> GateVerdict {
        let mut failures = Vec::new();
        if let Some(max) = self.max_fpr {
            // NaN (no collided pairs to judge by) fails the gate too.
            if e.fpr.is_nan() || e.fpr > max {
                failures.push(format!(
                    "FPR {:.4}% is above the maximum {:.4}% (by {:.4} points)",
                    100.0 * e.fpr,
                    100.0 * max,
                    100.0 * (e.fpr - max)
                ));
            }
        }
        if let Some(min) = self.min_tpr {
            if e.tpr.is_nan() || e.tpr < min {
                failures.push(format!(
                    "TPR {:.4}% is below the minimum {:.4}% (by {:.4} points)",
                    100.0 * e.tpr,
                    100.0 * min,
                    100.0 * (min - e.tpr)
                ));
            }
        }
        GateVerdict {
            passed: failures.is_empty(),
            failures,
        }
    }
}

/// A markdown report for a CI job summary: a table and a one-line verdict.
pub fn markdown(model: &Path, data: &Path, e: &BoundaryEvaluation, gates: &Gates) -> String {
    let v = gates.check(e);
    let gate = |g: Option<f64>, cmp: &str| {
        g.map(|x| format!("{cmp} {:.4}%", 100.0 * x))
            .unwrap_or_else(|| "-".into())
    };
    let mut s = String::new();
    s.push_str(&format!(
        "### Self-collision boundary `{}` on `{}`\n\n",
        model.display(),
        data.display()
    ));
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
        "| throughput | {:.0} pairs/s | - |\n\n",
        e.throughput
    ));
    if v.passed {
        s.push_str("**PASS**: every gate holds.\n");
    } else {
        s.push_str(&format!("**FAIL**: {}.\n", v.failures.join("; ")));
    }
    s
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
