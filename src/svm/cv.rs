//! Hyper-parameter selection: stratified k-fold cross-validation of CPSP or the exact
//! SVM over grids of C and sigma, one (setting, fold) task at a time ([`run_task`], so a
//! job array can run them apart) or all in parallel, and the safety-first choice among
//! the settings.
//!
//! The default choice is the lowest FPR among the settings whose TPR meets a floor: the
//! dangerous error is a collided pair called free. Ties go to fewer basis vectors.

use ndarray::{ArrayView1, ArrayView2, Axis};
use rayon::prelude::*;
use serde::Serialize;

use super::metrics::Confusion;
use super::{Labelled, RbfSvmParams, SvmError};
use crate::learn::Silent;
use crate::util::hash::fold_key;

/// How the winning setting is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// Lowest FPR among settings with TPR >= the floor (fewer basis vectors on ties).
    FprAtTpr(f64),
    Accuracy,
    F1,
}

impl std::str::FromStr for Selection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "accuracy" => Ok(Selection::Accuracy),
            "f1" => Ok(Selection::F1),
            _ => match s.strip_prefix("fpr-at-tpr:").map(str::parse::<f64>) {
                Some(Ok(t)) if (0.0..=1.0).contains(&t) => Ok(Selection::FprAtTpr(t)),
                _ => Err(format!(
                    "expected fpr-at-tpr:T (T a fraction), accuracy or f1, got `{s}`"
                )),
            },
        }
    }
}

/// Cross-validation settings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvParams {
    pub folds: usize,
    pub c_grid: Vec<f64>,
    pub sigma_grid: Vec<f64>,
    pub selection: Selection,
    pub seed: u64,
    /// Subtracted from every fold model's Gamma before scoring, as the export does.
    pub gamma_offset: f64,
}

impl CvParams {
    pub fn check(&self, n: usize) -> Result<(), SvmError> {
        let bad = |name: &'static str, expected: &str, got: String| SvmError::InvalidParameter {
            name,
            expected: expected.to_string(),
            got,
        };
        if self.folds < 2 || self.folds > n {
            return Err(bad(
                "folds",
                "2 <= folds <= training points",
                self.folds.to_string(),
            ));
        }
        for (name, g) in [("c_grid", &self.c_grid), ("sigma_grid", &self.sigma_grid)] {
            if g.is_empty() || g.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(bad(
                    name,
                    "a non-empty list of positive numbers",
                    format!("{g:?}"),
                ));
            }
        }
        Ok(())
    }
}

/// One setting's pooled result over all folds.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CvRow {
    pub c: f64,
    pub sigma: f64,
    pub confusion: Confusion,
    pub fpr: f64,
    pub tpr: f64,
    pub acc: f64,
    pub f1: f64,
    /// Mean basis size of the fold models.
    pub mean_basis: f64,
}

/// The CV table and the chosen row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvTable {
    pub folds: usize,
    pub selection: Selection,
    pub rows: Vec<CvRow>,
    pub best: usize,
    /// False when no setting met the TPR floor (the highest TPR was chosen instead).
    pub floor_met: bool,
}

/// Fold of every point: within each label, points ordered by a seeded hash and dealt
/// round-robin, so every fold has the same class balance.
pub fn stratified_folds(y: ArrayView1<f64>, folds: usize, seed: u64) -> Vec<usize> {
    let mut out = vec![0; y.len()];
    for class in [-1.0, 1.0] {
        let mut idx: Vec<(u64, usize)> = y
            .iter()
            .enumerate()
            .filter(|(_, v)| **v == class)
            .map(|(i, _)| (fold_key(seed, i as u64), i))
            .collect();
        idx.sort_unstable();
        for (rank, (_, i)) in idx.into_iter().enumerate() {
            out[i] = rank % folds;
        }
    }
    out
}

/// One (setting, fold) task's result: the pooled confusion of the held-out fold and
/// the fold model's basis size. Task `k` (0-based) is setting `k / folds`, fold
/// `k % folds`; settings run over the C grid, then the sigma grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct FoldResult {
    pub confusion: Confusion,
    pub n_basis: usize,
}

impl CvParams {
    /// Every (C, sigma) setting, C-major.
    pub fn settings(&self) -> Vec<(f64, f64)> {
        self.c_grid
            .iter()
            .flat_map(|&c| self.sigma_grid.iter().map(move |&s| (c, s)))
            .collect()
    }

    /// How many (setting, fold) tasks the grid has.
    pub fn task_count(&self) -> usize {
        self.c_grid.len() * self.sigma_grid.len() * self.folds
    }
}

/// Trains the fold model of task `task` (0-based, see [`FoldResult`]) and scores it on
/// its held-out fold; `fold_of` is [`stratified_folds`] of `y`.
pub fn run_task<P: RbfSvmParams>(
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    learner: &P,
    cv: &CvParams,
    fold_of: &[usize],
    task: usize,
) -> Result<FoldResult, SvmError> {
    let (s, f) = (task / cv.folds, task % cv.folds);
    let (c, sigma) = cv.settings()[s];
    let (train, test): (Vec<usize>, Vec<usize>) = (0..x.nrows()).partition(|&i| fold_of[i] != f);
    let xt = x.select(Axis(0), &train);
    let yt = y.select(Axis(0), &train);
    let fold = Labelled::new(xt.view(), yt.view());
    let model = learner
        .with_c_sigma(c, sigma)
        .fit_model(&fold, &mut Silent)?;
    let xv = x.select(Axis(0), &test);
    let g = model.decision_batch(xv.view())?;
    let mut confusion = Confusion::default();
    for (gi, &i) in g.iter().zip(&test) {
        confusion.add(y[i] as i8, gi - cv.gamma_offset > 0.0);
    }
    Ok(FoldResult {
        confusion,
        n_basis: model.n_basis(),
    })
}

/// Checks the data and the grid, and returns every point's fold.
pub fn prepare(
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    cv: &CvParams,
) -> Result<Vec<usize>, SvmError> {
    super::validate_training_set(x, y)?;
    cv.check(x.nrows())?;
    Ok(stratified_folds(y, cv.folds, cv.seed))
}

/// Runs k-fold CV of every (C, sigma) pair of `learner` (CPSP or the exact SVM), in
/// parallel over settings and folds.
pub fn cross_validate<P: RbfSvmParams>(
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    learner: &P,
    cv: &CvParams,
) -> Result<CvTable, SvmError> {
    let fold_of = prepare(x, y, cv)?;
    let results = (0..cv.task_count())
        .into_par_iter()
        .map(|k| run_task(x, y, learner, cv, &fold_of, k))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(assemble(cv, &results))
}

/// The CV table of every task's result, in task order (`results.len()` must be
/// [`CvParams::task_count`]): each setting's confusions pooled over its folds, and the
/// chosen row.
pub fn assemble(cv: &CvParams, results: &[FoldResult]) -> CvTable {
    assert_eq!(results.len(), cv.task_count(), "one result per CV task");
    let rows = cv
        .settings()
        .iter()
        .zip(results.chunks(cv.folds))
        .map(|(&(c, sigma), folds)| pooled_row(c, sigma, folds))
        .collect::<Vec<_>>();
    let (best, floor_met) = choose(&rows, cv.selection);
    CvTable {
        folds: cv.folds,
        selection: cv.selection,
        rows,
        best,
        floor_met,
    }
}

/// One setting's row: its folds' confusions pooled, their mean basis size.
pub fn pooled_row(c: f64, sigma: f64, folds: &[FoldResult]) -> CvRow {
    let mut conf = Confusion::default();
    let mut basis = 0usize;
    for r in folds {
        conf.tp += r.confusion.tp;
        conf.fp += r.confusion.fp;
        conf.tn += r.confusion.tn;
        conf.fn_ += r.confusion.fn_;
        basis += r.n_basis;
    }
    CvRow {
        c,
        sigma,
        fpr: conf.fpr(),
        tpr: conf.tpr(),
        acc: conf.acc(),
        f1: conf.f1(),
        confusion: conf,
        mean_basis: basis as f64 / folds.len().max(1) as f64,
    }
}

/// The index of the chosen row, and whether a TPR floor (if any) was met.
pub fn choose(rows: &[CvRow], selection: Selection) -> (usize, bool) {
    let key = |r: &CvRow| -> (f64, f64) {
        match selection {
            // Lower is better for both entries.
            Selection::FprAtTpr(_) => (r.fpr, r.mean_basis),
            Selection::Accuracy => (-r.acc, r.mean_basis),
            Selection::F1 => (-r.f1, r.mean_basis),
        }
    };
    let better =
        |a: &CvRow, b: &CvRow| key(a).partial_cmp(&key(b)) == Some(std::cmp::Ordering::Less);
    let candidates: Vec<usize> = match selection {
        Selection::FprAtTpr(t) => (0..rows.len()).filter(|&i| rows[i].tpr >= t).collect(),
        _ => (0..rows.len()).collect(),
    };
    if candidates.is_empty() {
        // Nothing meets the floor: take the highest TPR (then the lowest FPR).
        let mut best = 0;
        for i in 1..rows.len() {
            let (a, b) = (&rows[i], &rows[best]);
            if a.tpr > b.tpr || (a.tpr == b.tpr && a.fpr < b.fpr) {
                best = i;
            }
        }
        return (best, false);
    }
    let mut best = candidates[0];
    for &i in &candidates[1..] {
        if better(&rows[i], &rows[best]) {
            best = i;
        }
    }
    (best, true)
}

/// `A:B:N` (N log-spaced values from A to B) or a comma-separated list.
pub fn parse_grid(text: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() == 3 {
        let (a, b, n) = (
            parts[0].trim().parse::<f64>(),
            parts[1].trim().parse::<f64>(),
            parts[2].trim().parse::<usize>(),
        );
        return match (a, b, n) {
            (Ok(a), Ok(b), Ok(n)) if a > 0.0 && b > 0.0 && n >= 1 => {
                Ok(super::tune::log_grid(a, b, n))
            }
            _ => Err(format!(
                "expected A:B:N with A, B > 0 and N >= 1, got `{text}`"
            )),
        };
    }
    text.split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("`{s}` is not a positive number"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(fpr: f64, tpr: f64, basis: f64) -> CvRow {
        CvRow {
            c: 1.0,
            sigma: 1.0,
            confusion: Confusion::default(),
            fpr,
            tpr,
            acc: 1.0 - fpr,
            f1: tpr,
            mean_basis: basis,
        }
    }

    #[test]
    fn safety_first_choice() {
        let rows = vec![
            row(0.001, 0.96, 100.0), // lowest FPR but below the floor
            row(0.010, 0.98, 300.0),
            row(0.005, 0.975, 400.0),
            row(0.005, 0.99, 200.0), // ties on FPR with row 2, fewer basis vectors
        ];
        assert_eq!(choose(&rows, Selection::FprAtTpr(0.97)), (3, true));
        assert_eq!(choose(&rows, Selection::FprAtTpr(0.999)), (3, false));
        assert_eq!(choose(&rows, Selection::Accuracy).0, 0);
    }

    #[test]
    fn grids_and_selection_parse() {
        let g = parse_grid("0.1:1000:5").unwrap();
        assert_eq!(g.len(), 5);
        assert!(
            (g[0] - 0.1).abs() < 1e-12
                && (g[4] - 1000.0).abs() < 1e-9
                && (g[2] - 10.0).abs() < 1e-9
        );
        assert_eq!(parse_grid("1, 2,3").unwrap(), vec![1.0, 2.0, 3.0]);
        assert!(parse_grid("1,-2").is_err());
        assert_eq!(
            "fpr-at-tpr:0.97".parse::<Selection>(),
            Ok(Selection::FprAtTpr(0.97))
        );
        assert!("fpr-at-tpr:2".parse::<Selection>().is_err());
    }

    #[test]
    fn folds_are_stratified() {
        let y = ndarray::Array1::from_iter((0..103).map(|i| if i % 3 == 0 { -1.0 } else { 1.0 }));
        let f = stratified_folds(y.view(), 5, 1);
        for k in 0..5 {
            let neg = (0..103).filter(|&i| f[i] == k && y[i] < 0.0).count();
            let pos = (0..103).filter(|&i| f[i] == k && y[i] > 0.0).count();
            assert!(
                (6..=7).contains(&neg) && (13..=14).contains(&pos),
                "{k}: {neg} {pos}"
            );
        }
    }
}
