//! C and sigma chosen for a setup's own data: k-fold cross-validation by successive
//! halving over a C x sigma grid whose sigma range is scaled by the data.
//!
//! Why: the published C = 223 and sigma = 0.733 were chosen for the paper's cell by 10-fold
//! CV over C in [0.1, 1e4] and sigma in [0.2, 2]. On another robot the features have
//! another scale (a Panda pair's 72 sphere coordinates lie about twice as far apart as an
//! iiwa pair's 36), so a fixed sigma is a guess. The sigma grid here spans the paper's
//! range in units of the data's median pairwise feature distance (about 0.95 on the
//! paper's cell, so the published 0.733 lies inside the grid), and the plain full grid is
//! too slow to be a default (25 settings x 5 folds of the full set): successive halving
//! scores every setting on a small nested subsample with a proportionally small basis
//! budget, keeps the best third, and repeats on a subsample `eta` times larger, so most
//! of the work goes to the few settings that can win.
//!
//! The score is the one the run's gates apply to the exported Gamma: decisions are taken
//! with the safety offset subtracted, and the choice is the lowest FPR among the settings
//! whose TPR meets the floor (else the highest TPR). Each row also records the FPR where
//! the setting's TPR reaches the floor at its best threshold, which is free of the margin
//! scale an offset meets. Measured on the dual Panda's quick set (BENCHMARKS.md): a
//! subsample's models have smaller margins than the full fit's, so at a fixed offset the
//! halving favours wide kernels and large C, while the threshold-free FPR favours small C
//! whose margins the offset then cuts: neither found the setting that passes that
//! set's gates at full size.

use ndarray::{ArrayView1, ArrayView2, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cv::stratified_folds;
use super::metrics::Confusion;
use super::{validate_training_set, Labelled, RbfSvmParams, SvmError};
use crate::learn::{Progress, Silent};
use crate::util::hash::fold_key;

/// Pairwise distances are taken over at most this many points (2 M pairs).
const SCALE_SAMPLE: usize = 2000;

/// What successive halving searches and how it scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneParams {
    pub c_grid: Vec<f64>,
    /// sigma values in units of the median pairwise feature distance.
    pub sigma_factors: Vec<f64>,
    pub folds: usize,
    /// The TPR every candidate must reach (with the offset applied).
    pub tpr_floor: f64,
    /// Subtracted from every fold model's Gamma before scoring, as the export does.
    pub gamma_offset: f64,
    /// Rounds of halving; the last scores the survivors on `max_points` points.
    pub rounds: usize,
    /// Each round keeps `1 / eta` of the settings on a subsample `eta` times larger.
    pub eta: usize,
    /// Points of the last round's subsample (fewer when the set is smaller).
    pub max_points: usize,
    /// The basis budget of every fold model (see [`TuneParams::round_size`]).
    pub k_max: usize,
    pub seed: u64,
}

impl TuneParams {
    /// The paper's C range ([1, 1e4]: C below 1 never won on SCA data) and sigma range
    /// in data units, five values each, 5 folds, halving by 3 over 3 rounds.
    pub fn new(tpr_floor: f64, gamma_offset: f64, max_points: usize, k_max: usize) -> Self {
        TuneParams {
            c_grid: log_grid(1.0, 1e4, 5),
            sigma_factors: log_grid(0.2, 2.0, 5),
            folds: 5,
            tpr_floor,
            gamma_offset,
            rounds: 3,
            eta: 3,
            max_points,
            k_max,
            seed: 0,
        }
    }

    pub fn check(&self) -> Result<(), SvmError> {
        let bad = |name: &'static str, expected: &str, got: String| SvmError::InvalidParameter {
            name,
            expected: expected.to_string(),
            got,
        };
        for (name, g) in [
            ("c_grid", &self.c_grid),
            ("sigma_factors", &self.sigma_factors),
        ] {
            if g.is_empty() || g.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(bad(
                    name,
                    "a non-empty list of positive numbers",
                    format!("{g:?}"),
                ));
            }
        }
        if self.folds < 2 {
            return Err(bad("folds", "at least 2", self.folds.to_string()));
        }
        if !(0.0..=1.0).contains(&self.tpr_floor) {
            return Err(bad(
                "tpr_floor",
                "a fraction in [0, 1]",
                self.tpr_floor.to_string(),
            ));
        }
        if !self.gamma_offset.is_finite() {
            return Err(bad(
                "gamma_offset",
                "a finite number",
                self.gamma_offset.to_string(),
            ));
        }
        if self.rounds == 0 || self.eta < 2 {
            return Err(bad(
                "rounds, eta",
                "rounds >= 1 and eta >= 2",
                format!("{}, {}", self.rounds, self.eta),
            ));
        }
        if self.k_max == 0 {
            return Err(bad("k_max", "at least 1", "0".into()));
        }
        Ok(())
    }

    /// Points and basis budget of round `r` for a set of `n` points: the last round has
    /// `min(n, max_points)`, each earlier one `eta` times fewer (at least 50 per fold).
    /// The budget stays `k_max` (at most half a fold's training points): a smaller budget
    /// favours wide kernels, which the final fit at `k_max` does not.
    pub fn round_size(&self, r: usize, n: usize) -> (usize, usize) {
        let last = n.min(self.max_points);
        let shrink = self.eta.pow((self.rounds - 1 - r) as u32);
        let points = (last / shrink).max(50 * self.folds).min(n);
        let train = points - points / self.folds;
        (points, self.k_max.min(train / 2).max(1))
    }
}

/// One round of halving: the settings it scored and on how much data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneRound {
    pub points: usize,
    pub k_max: usize,
    pub rows: Vec<TuneRow>,
}

/// The search and its choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneTable {
    /// The median pairwise feature distance the sigma factors multiply.
    pub distance_scale: f64,
    pub folds: usize,
    pub tpr_floor: f64,
    pub gamma_offset: f64,
    pub rounds: Vec<TuneRound>,
    pub c: f64,
    pub sigma: f64,
    /// Whether the chosen setting's CV TPR with the offset meets the floor.
    pub floor_met: bool,
}

impl TuneTable {
    /// The first round: every setting of the grid, on the smallest subsample.
    pub fn grid(&self) -> &TuneRound {
        &self.rounds[0]
    }
}

/// Median distance between distinct points of a seeded sample of at most
/// [`SCALE_SAMPLE`] rows (exact, not an estimate from pairs: the sample is small).
pub fn median_distance(x: ArrayView2<f64>, seed: u64) -> f64 {
    let sample = seeded_order(x.nrows(), seed);
    let rows: Vec<usize> = sample.into_iter().take(SCALE_SAMPLE).collect();
    let a = x.select(Axis(0), &rows);
    let m = a.nrows();
    let a = &a;
    let mut d: Vec<f64> = (0..m)
        .into_par_iter()
        .flat_map_iter(|i| {
            (i + 1..m).map(move |j| {
                a.row(i)
                    .iter()
                    .zip(a.row(j))
                    .map(|(p, q)| (p - q) * (p - q))
                    .sum::<f64>()
                    .sqrt()
            })
        })
        .collect();
    if d.is_empty() {
        return 1.0;
    }
    let mid = d.len() / 2;
    let (_, median, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    *median
}

/// Runs successive halving with `learner` (its C, sigma and budget are replaced per
/// setting) and returns every round's table and the choice.
pub fn tune<P: RbfSvmParams>(
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    learner: &P,
    params: &TuneParams,
    progress: &mut dyn Progress,
) -> Result<TuneTable, SvmError> {
    validate_training_set(x, y)?;
    params.check()?;
    let n = x.nrows();
    let scale = median_distance(x, params.seed);
    let order = seeded_order(n, params.seed ^ 0x7475_6e65);
    let mut settings: Vec<(f64, f64)> = params
        .c_grid
        .iter()
        .flat_map(|&c| params.sigma_factors.iter().map(move |&f| (c, f * scale)))
        .collect();
    let mut rounds = Vec::with_capacity(params.rounds);
    for r in 0..params.rounds {
        let (points, k) = params.round_size(r, n);
        progress.message(&format!(
            "round {}/{}: {} settings x {} folds on {} points, {} basis vectors",
            r + 1,
            params.rounds,
            settings.len(),
            params.folds,
            points,
            k
        ));
        // Nested subsamples: each round's points are the first of one seeded order.
        let mut rows_idx: Vec<usize> = order[..points].to_vec();
        rows_idx.sort_unstable();
        let xs = x.select(Axis(0), &rows_idx);
        let ys = y.select(Axis(0), &rows_idx);
        let fold_of = stratified_folds(ys.view(), params.folds, params.seed);
        let tasks = settings.len() * params.folds;
        let results = (0..tasks)
            .into_par_iter()
            .map(|t| {
                let (c, sigma) = settings[t / params.folds];
                let fold_learner = learner.with_c_sigma(c, sigma).with_budget(k);
                score_fold(
                    xs.view(),
                    ys.view(),
                    &fold_learner,
                    &fold_of,
                    t % params.folds,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let rows: Vec<TuneRow> = settings
            .iter()
            .zip(results.chunks(params.folds))
            .map(|(&(c, sigma), folds)| TuneRow::pooled(c, sigma, folds, params))
            .collect();
        let keep = rows.len().div_ceil(params.eta).max(1);
        let mut ranked: Vec<usize> = (0..rows.len()).collect();
        ranked.sort_by(|&a, &b| rows[a].rank_order(&rows[b], params.tpr_floor));
        settings = ranked[..keep]
            .iter()
            .map(|&i| (rows[i].c, rows[i].sigma))
            .collect();
        rounds.push(TuneRound {
            points,
            k_max: k,
            rows,
        });
    }
    let last = rounds.last().expect("at least one round");
    let best = (0..last.rows.len())
        .min_by(|&a, &b| last.rows[a].rank_order(&last.rows[b], params.tpr_floor))
        .expect("at least one setting");
    let chosen = &last.rows[best];
    progress.finish();
    Ok(TuneTable {
        distance_scale: scale,
        folds: params.folds,
        tpr_floor: params.tpr_floor,
        gamma_offset: params.gamma_offset,
        c: chosen.c,
        sigma: chosen.sigma,
        floor_met: chosen.tpr >= params.tpr_floor,
        rounds,
    })
}

/// One setting's CV result, its folds pooled: where it operates at the floor (whatever
/// the offset) and what it does at the job's offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuneRow {
    pub c: f64,
    pub sigma: f64,
    /// FPR at the Gamma threshold where the pooled TPR reaches the floor: how well the
    /// setting separates the classes, free of the margin scale an offset meets (which
    /// differs between a subsample's models and the final one).
    pub fpr_at_floor: f64,
    /// That threshold (Gamma, before the offset).
    pub threshold_at_floor: f64,
    /// FPR and TPR with the offset subtracted, as the exported model decides.
    pub fpr: f64,
    pub tpr: f64,
    pub confusion: Confusion,
    pub mean_basis: f64,
}

impl TuneRow {
    fn pooled(c: f64, sigma: f64, folds: &[FoldScores], params: &TuneParams) -> Self {
        let mut free: Vec<f64> = folds.iter().flat_map(|f| f.free.iter().copied()).collect();
        let collided: Vec<f64> = folds
            .iter()
            .flat_map(|f| f.collided.iter().copied())
            .collect();
        free.sort_by(|a, b| b.total_cmp(a));
        // The highest threshold that still calls `floor` of the free pairs free.
        let need = ((params.tpr_floor * free.len() as f64).ceil() as usize).clamp(1, free.len());
        let threshold = free[need - 1];
        let called_free = collided.iter().filter(|&&g| g >= threshold).count();
        let offset = params.gamma_offset;
        let mut confusion = Confusion::default();
        for &g in &free {
            confusion.add(1, g - offset > 0.0);
        }
        for &g in &collided {
            confusion.add(-1, g - offset > 0.0);
        }
        TuneRow {
            c,
            sigma,
            fpr_at_floor: called_free as f64 / collided.len().max(1) as f64,
            threshold_at_floor: threshold,
            fpr: confusion.fpr(),
            tpr: confusion.tpr(),
            confusion,
            mean_basis: folds.iter().map(|f| f.n_basis as f64).sum::<f64>()
                / folds.len().max(1) as f64,
        }
    }

    /// The safety objective at the exported model's offset: settings whose TPR meets the
    /// floor by lowest FPR, then the rest by highest TPR; ties by fewer basis vectors,
    /// then lower C and sigma (a deterministic order).
    fn rank_order(&self, other: &Self, floor: f64) -> std::cmp::Ordering {
        let key = |r: &Self| {
            if r.tpr >= floor {
                (0u8, r.fpr)
            } else {
                (1u8, -r.tpr)
            }
        };
        let (ka, kb) = (key(self), key(other));
        ka.0.cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(self.mean_basis.total_cmp(&other.mean_basis))
            .then(self.c.total_cmp(&other.c))
            .then(self.sigma.total_cmp(&other.sigma))
    }
}

/// A fold model's Gamma (without offset) on its held-out pairs, by label.
struct FoldScores {
    free: Vec<f64>,
    collided: Vec<f64>,
    n_basis: usize,
}

/// Trains on every fold but `fold` and evaluates Gamma on the held-out fold.
fn score_fold<P: RbfSvmParams>(
    x: ArrayView2<f64>,
    y: ArrayView1<f64>,
    learner: &P,
    fold_of: &[usize],
    fold: usize,
) -> Result<FoldScores, SvmError> {
    let (train, test): (Vec<usize>, Vec<usize>) = (0..x.nrows()).partition(|&i| fold_of[i] != fold);
    let xt = x.select(Axis(0), &train);
    let yt = y.select(Axis(0), &train);
    let model = learner.fit_model(&Labelled::new(xt.view(), yt.view()), &mut Silent)?;
    let g = model.decision_batch(x.select(Axis(0), &test).view())?;
    let (mut free, mut collided) = (Vec::new(), Vec::new());
    for (&gi, &i) in g.iter().zip(&test) {
        if y[i] > 0.0 {
            free.push(gi);
        } else {
            collided.push(gi);
        }
    }
    Ok(FoldScores {
        free,
        collided,
        n_basis: model.n_basis(),
    })
}

/// 0..n ordered by a seeded hash.
fn seeded_order(n: usize, seed: u64) -> Vec<usize> {
    let mut keyed: Vec<(u64, usize)> = (0..n).map(|i| (fold_key(seed, i as u64), i)).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// `count` values log-spaced from `a` to `b`.
pub fn log_grid(a: f64, b: f64, count: usize) -> Vec<f64> {
    (0..count)
        .map(|i| {
            let t = if count == 1 {
                0.0
            } else {
                i as f64 / (count - 1) as f64
            };
            (a.ln() + t * (b.ln() - a.ln())).exp()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svm::CpspParams;
    use ndarray::{Array1, Array2};

    /// Two noisy classes in 3-D: +1 outside a sphere of radius 1, -1 inside.
    fn shell(n: usize, seed: u64) -> (Array2<f64>, Array1<f64>) {
        let mut rng = crate::util::hash::SplitMix64::new(seed);
        let mut x = Array2::zeros((n, 3));
        let mut y = Array1::zeros(n);
        for i in 0..n {
            let p: Vec<f64> = (0..3)
                .map(|_| 4.0 * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 2.0)
                .collect();
            let r = p.iter().map(|v| v * v).sum::<f64>().sqrt();
            for (j, v) in p.iter().enumerate() {
                x[[i, j]] = *v;
            }
            y[i] = if r > 1.0 { 1.0 } else { -1.0 };
        }
        (x, y)
    }

    fn small_params() -> TuneParams {
        TuneParams {
            c_grid: vec![1.0, 100.0],
            sigma_factors: vec![0.05, 0.3, 2.0],
            folds: 3,
            rounds: 2,
            ..TuneParams::new(0.9, 0.0, 600, 60)
        }
    }

    #[test]
    fn rounds_grow_by_eta_and_keep_the_budget() {
        let p = TuneParams::new(0.95, 1.0, 30_000, 3000);
        assert_eq!(p.round_size(0, 190_000), (3333, 1333));
        assert_eq!(p.round_size(1, 190_000), (10_000, 3000));
        assert_eq!(p.round_size(2, 190_000), (30_000, 3000));
        // A set smaller than max_points: the last round takes it whole.
        assert_eq!(p.round_size(2, 9000), (9000, 3000));
        assert_eq!(p.round_size(0, 900), (250, 100));
    }

    #[test]
    fn the_median_distance_is_exact_on_a_line() {
        // Points 0, 1, 2, 3 on a line: distances 1,1,1,2,2,3 -> the element at index 3
        // of the sorted six is 2.
        let x = Array2::from_shape_vec((4, 1), vec![0.0, 1.0, 2.0, 3.0]).unwrap();
        assert_eq!(median_distance(x.view(), 7), 2.0);
    }

    #[test]
    fn halving_keeps_a_third_and_picks_a_setting_that_separates_the_classes() {
        let (x, y) = shell(900, 3);
        let learner = CpspParams::new(60, 1.0, 1.0);
        let p = small_params();
        let t = tune(x.view(), y.view(), &learner, &p, &mut Silent).unwrap();
        assert_eq!(t.rounds.len(), 2);
        assert_eq!(t.rounds[0].rows.len(), 6);
        assert_eq!(t.rounds[1].rows.len(), 2);
        assert_eq!(t.rounds[1].points, 600);
        // The chosen setting is a row of the last round and no other row beats it.
        let last = &t.rounds[1].rows;
        let chosen = last
            .iter()
            .find(|r| r.c == t.c && r.sigma == t.sigma)
            .unwrap();
        assert!(last
            .iter()
            .all(|r| chosen.rank_order(r, p.tpr_floor).is_le()));
        // The sphere is learnable: the chosen setting calls few inside points outside.
        assert!(chosen.tpr > 0.9 && chosen.fpr < 0.2, "{chosen:?}");
        // The tiny kernel (sigma 0.05 of the median distance) cannot be the choice.
        assert!(t.sigma > 0.05 * t.distance_scale * 1.5);
    }

    #[test]
    fn the_table_is_the_same_at_any_thread_count() {
        let (x, y) = shell(600, 5);
        let learner = CpspParams::new(40, 1.0, 1.0);
        let p = TuneParams {
            max_points: 450,
            ..small_params()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| tune(x.view(), y.view(), &learner, &p, &mut Silent).unwrap())
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn the_offset_lowers_tpr_but_not_the_threshold_free_fpr() {
        let (x, y) = shell(600, 9);
        let learner = CpspParams::new(40, 10.0, 1.0);
        let p = TuneParams {
            rounds: 1,
            ..small_params()
        };
        let plain = tune(x.view(), y.view(), &learner, &p, &mut Silent).unwrap();
        let offset = TuneParams {
            gamma_offset: 0.5,
            ..p.clone()
        };
        let shifted = tune(x.view(), y.view(), &learner, &offset, &mut Silent).unwrap();
        for (a, b) in plain.rounds[0].rows.iter().zip(&shifted.rounds[0].rows) {
            assert_eq!(a.fpr_at_floor, b.fpr_at_floor);
            assert!(b.tpr <= a.tpr && b.fpr <= a.fpr);
        }
    }
}
