//! The k-means start of EM: k-means++ seeding, Lloyd iterations and the hard
//! assignment whose statistics give the first M-step. Each pass over the data runs over
//! the fixed chunks of the parent module and sums them in chunk order; 3-D data runs the
//! lane kernels of `fast3` (the same bits).

use ndarray::ArrayView2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::super::model::copy_row;
use super::super::CHUNK_SIZE;
use super::{chunked_stats, fast3, SuffStats};

#[inline]
fn squared_distance(a: &[f64], b: impl IntoIterator<Item = f64>) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// k-means++ seeding (Arthur & Vassilvitskii): the first centre uniformly, each next one
/// with probability proportional to the squared distance to the nearest centre so far.
/// When every remaining distance is 0 (fewer distinct points than K) the next centre is
/// drawn uniformly. Returns K x d centres, row-major.
pub(super) fn kmeans_plus_plus(data: &ArrayView2<f64>, k: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = data.nrows();
    let d = data.ncols();
    let mut centres = Vec::with_capacity(k * d);
    let first = rng.random_range(0..n);
    centres.extend(data.row(first).iter().copied());
    let mut nearest_sq = vec![f64::INFINITY; n];
    for c in 1..=k {
        let latest = centres[(c - 1) * d..c * d].to_vec();
        nearest_sq
            .par_chunks_mut(CHUNK_SIZE)
            .enumerate()
            .for_each(|(chunk, out)| {
                let rows = chunk * CHUNK_SIZE..chunk * CHUNK_SIZE + out.len();
                if let Ok(l) = <[f64; 3]>::try_from(latest.as_slice()) {
                    // 3-D without a row view per point; the same operations as
                    // `squared_distance`.
                    for (o, row) in out.iter_mut().zip(rows) {
                        let (d0, d1, d2) = (
                            l[0] - data[[row, 0]],
                            l[1] - data[[row, 1]],
                            l[2] - data[[row, 2]],
                        );
                        let dist = d0 * d0 + d1 * d1 + d2 * d2;
                        if dist < *o {
                            *o = dist;
                        }
                    }
                    return;
                }
                for (o, row) in out.iter_mut().zip(rows) {
                    let dist = squared_distance(&latest, data.row(row).iter().copied());
                    if dist < *o {
                        *o = dist;
                    }
                }
            });
        if c == k {
            break;
        }
        let total: f64 = nearest_sq.iter().sum();
        let next = if total > 0.0 && total.is_finite() {
            let target = rng.random::<f64>() * total;
            let mut cumulative = 0.0;
            // If rounding keeps the running sum from passing `target`, take the last
            // point with positive weight (never an existing centre).
            let mut chosen = None;
            let mut last_positive = 0;
            for (i, w) in nearest_sq.iter().enumerate() {
                if *w > 0.0 {
                    last_positive = i;
                    cumulative += w;
                    if cumulative > target {
                        chosen = Some(i);
                        break;
                    }
                }
            }
            chosen.unwrap_or(last_positive)
        } else {
            rng.random_range(0..n)
        };
        centres.extend(data.row(next).iter().copied());
    }
    centres
}

/// Index of the nearest centre (ties: the lowest index).
#[inline]
fn nearest_centre(x: &[f64], centres: &[f64], d: usize) -> usize {
    let mut best = (0, f64::INFINITY);
    for (c, centre) in centres.chunks_exact(d).enumerate() {
        let dist = squared_distance(x, centre.iter().copied());
        if dist < best.1 {
            best = (c, dist);
        }
    }
    best.0
}

/// Up to `iters` Lloyd iterations; stops early once no centre moves. An empty cluster
/// keeps its centre.
pub(super) fn lloyd(
    data: &ArrayView2<f64>,
    mut centres: Vec<f64>,
    k: usize,
    iters: usize,
) -> Vec<f64> {
    let d = data.ncols();
    for _ in 0..iters {
        let stats = lloyd_pass(data, &centres, k);
        let mut moved = false;
        for c in 0..k {
            if stats.mass[c] > 0.0 {
                for i in 0..d {
                    let new = stats.sum[c * d + i] / stats.mass[c];
                    if new != centres[c * d + i] {
                        moved = true;
                        centres[c * d + i] = new;
                    }
                }
            }
        }
        if !moved {
            break;
        }
    }
    centres
}

/// One Lloyd pass: the count (`mass`) and coordinate sum (`sum`, not shifted) of the
/// points nearest each centre.
pub(super) fn lloyd_pass(data: &ArrayView2<f64>, centres: &[f64], k: usize) -> SuffStats {
    if data.ncols() == 3 {
        let packed = fast3::Centres3::new(centres);
        return chunked_stats(data, k, |rows, stats| {
            fast3::lloyd_rows(data, rows, &packed, stats)
        });
    }
    lloyd_pass_generic(data, centres, k)
}

/// [`lloyd_pass`] in any dimension.
pub(super) fn lloyd_pass_generic(data: &ArrayView2<f64>, centres: &[f64], k: usize) -> SuffStats {
    let d = data.ncols();
    chunked_stats(data, k, |rows, stats| {
        let mut x = vec![0.0; d];
        for row in rows {
            copy_row(data, row, &mut x);
            let c = nearest_centre(&x, centres, d);
            stats.mass[c] += 1.0;
            for (s, v) in stats.sum[c * d..(c + 1) * d].iter_mut().zip(&x) {
                *s += v;
            }
        }
    })
}

/// Sufficient statistics of the hard assignment of every point to its nearest centre:
/// the k-means initialisation of EM.
pub(super) fn hard_assignment_stats(
    data: &ArrayView2<f64>,
    centres: &[f64],
    k: usize,
    centre: &[f64],
) -> SuffStats {
    if let Ok(centre3) = centre.try_into() {
        let packed = fast3::Centres3::new(centres);
        return chunked_stats(data, k, |rows, stats| {
            fast3::hard_assignment_rows(data, rows, &packed, centre3, stats)
        });
    }
    hard_assignment_stats_generic(data, centres, k, centre)
}

/// [`hard_assignment_stats`] in any dimension.
pub(super) fn hard_assignment_stats_generic(
    data: &ArrayView2<f64>,
    centres: &[f64],
    k: usize,
    centre: &[f64],
) -> SuffStats {
    let d = data.ncols();
    chunked_stats(data, k, |rows, stats| {
        let mut x = vec![0.0; d];
        let mut shifted = vec![0.0; d];
        for row in rows {
            copy_row(data, row, &mut x);
            let c = nearest_centre(&x, centres, d);
            for ((s, xi), ci) in shifted.iter_mut().zip(&x).zip(centre) {
                *s = xi - ci;
            }
            stats.accumulate(c, 1.0, &shifted);
        }
    })
}
