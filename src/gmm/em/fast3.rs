//! The 3-D passes of EM (workspace models, the default `tandem run`'s largest stage)
//! on f64 vector lanes: all K components of a point at once, [`LANES`] per register.
//!
//! Same bits as the generic per-point loops of the parent module (tested): every
//! accumulator receives the same additions in the same (row) order, the terms are the
//! runtime's [`Packed3`] (the bits of `Gmm::weighted_log_terms`), and each point's
//! log-sum-exp makes the runtime's operations in the runtime's order (maximum, the
//! runtime's [`exp`], the sum in component order, `max + ln(sum)`). Only the loop
//! structure differs:
//!
//! - the E-step takes a sub-block of rows; it computes the responsibilities of
//!   [`LANES`] rows at a time, one row per lane (so the maximum, the exponentials, the
//!   sum over K and the divisions all run on lanes), into a small row-major buffer,
//!   then adds them into the sufficient statistics one block of [`LANES`] components
//!   at a time, so that block's 10 accumulators stay in registers across the rows.
//!   Padding components have responsibility exactly 0, and a zero responsibility adds
//!   exactly nothing (an accumulator starting at +0 never becomes -0), so nothing is
//!   skipped that the generic loop would have added;
//! - the nearest centre (Lloyd) runs [`LANES`] points on lanes, each lane comparing the
//!   K squared distances in order and keeping the first minimum as the generic loop
//!   does; the hard assignment (one pass) computes one point's K distances on lanes.
//!
//! On x86-64 with AVX2 (detected at run time) the passes are compiled for AVX2; elsewhere
//! the same code runs on whatever the target has. Both give the same bits.

// Lane loops index several arrays by the lane: the index form is what vectorises plainly.
#![allow(clippy::needless_range_loop)]

use std::ops::Range;

use ndarray::ArrayView2;
use tandem_runtime::gmm::exp::exp;
use tandem_runtime::gmm::packed::{Packed3, LANES};

use super::SuffStats;

/// Rows per sub-block of the E-step: the responsibility buffer (rows x padded K) stays
/// in the L1 / L2 cache.
const SUB_BLOCK: usize = 128;

/// Runs the body compiled for AVX-512 (8 points per register) or AVX2 (4) when the CPU
/// has it, else as is (4 points per group). The lane count changes no bit.
macro_rules! dispatch {
    ($avx512:ident, $avx2:ident, $plain:ident, ($($arg:expr),*)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU supports AVX-512F (checked just above).
                return unsafe { $avx512($($arg),*) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { $avx2($($arg),*) };
            }
        }
        $plain::<LANES>($($arg),*)
    }};
}

#[inline(always)]
fn row3(data: &ArrayView2<f64>, row: usize) -> [f64; 3] {
    [data[[row, 0]], data[[row, 1]], data[[row, 2]]]
}

/// E-step over `rows` of 3-D `data` into the (zeroed) `stats`: the bits of the generic
/// per-point E-step.
pub(super) fn e_step_rows(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    packed: &Packed3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    dispatch!(
        e_step_rows_avx512,
        e_step_rows_avx2,
        e_step_rows_body,
        (data, rows, packed, centre, stats)
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn e_step_rows_avx512(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    packed: &Packed3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    e_step_rows_body::<8>(data, rows, packed, centre, stats)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn e_step_rows_avx2(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    packed: &Packed3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    e_step_rows_body::<LANES>(data, rows, packed, centre, stats)
}

/// Accumulators of one block of components: mass, sum (3), upper sum of squares (6:
/// 00, 01, 02, 11, 12, 22).
type BlockAcc = [[f64; LANES]; 10];

/// The E-step of `rows`, `N` points per group (lanes of the responsibilities' pass).
#[inline(always)]
fn e_step_rows_body<const N: usize>(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    packed: &Packed3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    let (k, kp) = (packed.n_components(), packed.padded_len());
    let mut acc: Vec<BlockAcc> = vec![[[0.0; LANES]; 10]; kp / LANES];
    // Row-major responsibilities (rows x padded K); the padding columns stay 0.
    let mut resp = vec![0.0; SUB_BLOCK * kp];
    let mut shifted = [[0.0; 3]; SUB_BLOCK];
    // The terms of N points, point-minor.
    let mut terms = vec![[0.0; N]; k];
    let mut start = rows.start;
    while start < rows.end {
        let m = (rows.end - start).min(SUB_BLOCK);
        // Responsibilities of N points at a time, one point per lane: the maximum,
        // the exponentials and the sum over K run on lanes, each lane in component
        // order as the scalar log-sum-exp. A last short group repeats its last row in
        // the spare lanes and ignores them.
        for p0 in (0..m).step_by(N) {
            let valid = (m - p0).min(N);
            let mut x = [[0.0; N]; 3];
            for p in 0..N {
                let xr = row3(data, start + p0 + p.min(valid - 1));
                for i in 0..3 {
                    x[i][p] = xr[i];
                }
            }
            packed.weighted_log_terms_points(&x, &mut terms);
            let mut max = [f64::NEG_INFINITY; N];
            for t in &terms {
                for p in 0..N {
                    max[p] = if t[p] > max[p] { t[p] } else { max[p] };
                }
            }
            let mut sum = [0.0; N];
            for t in terms.iter_mut() {
                for p in 0..N {
                    t[p] = exp(t[p] - max[p]);
                    sum[p] += t[p];
                }
            }
            for t in terms.iter_mut() {
                for p in 0..N {
                    t[p] /= sum[p];
                }
            }
            for p in 0..valid {
                let row = &mut resp[(p0 + p) * kp..(p0 + p) * kp + k];
                if max[p] == f64::NEG_INFINITY {
                    // Every density underflowed: no information about any component.
                    stats.log_likelihood += f64::NEG_INFINITY;
                    row.fill(0.0);
                } else {
                    stats.log_likelihood += max[p] + sum[p].ln();
                    for (r, t) in row.iter_mut().zip(&terms) {
                        *r = t[p];
                    }
                }
                shifted[p0 + p] = [
                    x[0][p] - centre[0],
                    x[1][p] - centre[1],
                    x[2][p] - centre[2],
                ];
            }
        }
        for (b, block_acc) in acc.iter_mut().enumerate() {
            let mut a = *block_acc;
            for (r, s) in resp.chunks_exact(kp).zip(&shifted).take(m) {
                let r: &[f64; LANES] = r[b * LANES..(b + 1) * LANES]
                    .try_into()
                    .expect("LANES wide");
                for l in 0..LANES {
                    let r = r[l];
                    a[0][l] += r;
                    let (rx0, rx1, rx2) = (r * s[0], r * s[1], r * s[2]);
                    a[1][l] += rx0;
                    a[2][l] += rx1;
                    a[3][l] += rx2;
                    a[4][l] += rx0 * s[0];
                    a[5][l] += rx0 * s[1];
                    a[6][l] += rx0 * s[2];
                    a[7][l] += rx1 * s[1];
                    a[8][l] += rx1 * s[2];
                    a[9][l] += rx2 * s[2];
                }
            }
            *block_acc = a;
        }
        start += m;
    }
    for c in 0..packed.n_components() {
        let (a, l) = (&acc[c / LANES], c % LANES);
        stats.mass[c] = a[0][l];
        for i in 0..3 {
            stats.sum[c * 3 + i] = a[1 + i][l];
        }
        for (slot, ij) in [0, 1, 2, 4, 5, 8].into_iter().enumerate() {
            stats.sum_sq[c * 9 + ij] = a[4 + slot][l];
        }
    }
}

/// K centres of dimension 3 in blocks of [`LANES`], padded with centres at infinity
/// (infinitely far: never nearest).
pub(super) struct Centres3 {
    k: usize,
    blocks: Vec<[[f64; LANES]; 3]>,
}

impl Centres3 {
    /// From `k x 3` row-major centres.
    pub(super) fn new(centres: &[f64]) -> Self {
        let k = centres.len() / 3;
        let mut blocks = vec![[[f64::INFINITY; LANES]; 3]; k.div_ceil(LANES)];
        for c in 0..k {
            for i in 0..3 {
                blocks[c / LANES][i][c % LANES] = centres[c * 3 + i];
            }
        }
        Centres3 { k, blocks }
    }

    /// Index of the nearest centre (ties: the lowest index), with the generic
    /// `nearest_centre`'s squared distances; `dist` is scratch of the padded length.
    #[inline(always)]
    fn nearest(&self, x: [f64; 3], dist: &mut [f64]) -> usize {
        for (b, o) in self.blocks.iter().zip(dist.chunks_exact_mut(LANES)) {
            for l in 0..LANES {
                let (d0, d1, d2) = (x[0] - b[0][l], x[1] - b[1][l], x[2] - b[2][l]);
                o[l] = d0 * d0 + d1 * d1 + d2 * d2;
            }
        }
        let mut best = (0, f64::INFINITY);
        for (c, &d) in dist[..self.k].iter().enumerate() {
            if d < best.1 {
                best = (c, d);
            }
        }
        best.0
    }

    /// [`nearest`](Self::nearest) for `N` points at once (`x[i][p]`: coordinate
    /// `i` of point `p`), one point per lane: the same distances and comparisons.
    #[inline(always)]
    fn nearest_points<const N: usize>(&self, x: &[[f64; N]; 3]) -> [usize; N] {
        let mut best = [f64::INFINITY; N];
        let mut index = [0usize; N];
        for c in 0..self.k {
            let (b, l) = (&self.blocks[c / LANES], c % LANES);
            let centre = [b[0][l], b[1][l], b[2][l]];
            for p in 0..N {
                let (d0, d1, d2) = (
                    x[0][p] - centre[0],
                    x[1][p] - centre[1],
                    x[2][p] - centre[2],
                );
                let d = d0 * d0 + d1 * d1 + d2 * d2;
                let closer = d < best[p];
                best[p] = if closer { d } else { best[p] };
                index[p] = if closer { c } else { index[p] };
            }
        }
        index
    }
}

/// One Lloyd pass over `rows` into the (zeroed) `stats`: count and coordinate sums of
/// each nearest centre, the bits of the generic pass.
pub(super) fn lloyd_rows(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    stats: &mut SuffStats,
) {
    dispatch!(
        lloyd_rows_avx512,
        lloyd_rows_avx2,
        lloyd_rows_body,
        (data, rows, centres, stats)
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn lloyd_rows_avx512(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    stats: &mut SuffStats,
) {
    lloyd_rows_body::<8>(data, rows, centres, stats)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lloyd_rows_avx2(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    stats: &mut SuffStats,
) {
    lloyd_rows_body::<LANES>(data, rows, centres, stats)
}

/// A Lloyd pass over `rows`, `N` points per group.
#[inline(always)]
fn lloyd_rows_body<const N: usize>(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    stats: &mut SuffStats,
) {
    for start in rows.clone().step_by(N) {
        let valid = (rows.end - start).min(N);
        let mut x = [[0.0; N]; 3];
        for p in 0..N {
            let xr = row3(data, start + p.min(valid - 1));
            for i in 0..3 {
                x[i][p] = xr[i];
            }
        }
        let nearest = centres.nearest_points::<N>(&x);
        for (p, &c) in nearest.iter().enumerate().take(valid) {
            stats.mass[c] += 1.0;
            for i in 0..3 {
                stats.sum[c * 3 + i] += x[i][p];
            }
        }
    }
}

/// The hard assignment's sufficient statistics over `rows` into the (zeroed) `stats`,
/// the bits of the generic pass.
pub(super) fn hard_assignment_rows(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { hard_rows_avx2(data, rows, centres, centre, stats) };
        }
    }
    hard_rows_body(data, rows, centres, centre, stats)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn hard_rows_avx2(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    hard_rows_body(data, rows, centres, centre, stats)
}

#[inline(always)]
fn hard_rows_body(
    data: &ArrayView2<f64>,
    rows: Range<usize>,
    centres: &Centres3,
    centre: [f64; 3],
    stats: &mut SuffStats,
) {
    let mut dist = vec![0.0; centres.blocks.len() * LANES];
    for row in rows {
        let x = row3(data, row);
        let c = centres.nearest(x, &mut dist);
        let shifted = [x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]];
        stats.accumulate_fixed::<3>(c, 1.0, &shifted);
    }
}

#[cfg(test)]
mod tests {
    use super::super::kmeans::{
        hard_assignment_stats, hard_assignment_stats_generic, lloyd_pass, lloyd_pass_generic,
    };
    use super::super::{e_step_generic, m_step, GaussianMixture};
    use super::*;
    use ndarray::Array2;

    fn bits(s: &SuffStats) -> Vec<u64> {
        s.mass
            .iter()
            .chain(&s.sum)
            .chain(&s.sum_sq)
            .chain([&s.log_likelihood])
            .map(|v| v.to_bits())
            .collect()
    }

    /// 3-D points in a few elongated clumps, over two chunks and a short third one whose
    /// last sub-block ends in a short group of lanes.
    fn points(n: usize) -> Array2<f64> {
        Array2::from_shape_fn((n, 3), |(i, j)| {
            let t = (i * 3 + j) as f64;
            let clump = (i % 5) as f64;
            0.3 * clump + 0.08 * (t * 0.61).sin() + 0.02 * (t * 2.3).cos()
        })
    }

    /// A fitted-looking model with `k` components: the M-step of a hard assignment.
    fn model(data: &ArrayView2<f64>, k: usize, centre: &[f64]) -> GaussianMixture {
        let centres: Vec<f64> = (0..k * 3)
            .map(|i| data[[i * 37 % data.nrows(), i % 3]])
            .collect();
        let hard = hard_assignment_stats_generic(data, &centres, k, centre);
        let fallback = super::super::init_fallback(&hard, &centres, 1e-3);
        m_step(&hard, centre, 1e-3, &fallback).unwrap()
    }

    #[test]
    fn lane_passes_have_the_bits_of_the_generic_loops() {
        let data = points(9001);
        let view = data.view();
        let centre = super::super::column_means(&view);
        // Points so far out that every component's density is exactly 0 (-inf terms).
        let mut far = data.clone();
        for row in [5, 4100, 9000] {
            far[[row, 0]] = 1e200;
        }
        for k in [1, 2, 4, 5, 7, 20] {
            let gmm = model(&view, k, &centre);
            let fast = super::super::e_step(&view, &gmm, &centre);
            let generic = e_step_generic(&view, &gmm, &centre);
            assert_eq!(bits(&fast), bits(&generic), "E-step, K = {k}");
            // The recorded log-likelihood is the model's own.
            let total = gmm.total_log_likelihood_unchecked(&view);
            assert_eq!(fast.log_likelihood.to_bits(), total.to_bits(), "K = {k}");
            let fast = super::super::e_step(&far.view(), &gmm, &centre);
            let generic = e_step_generic(&far.view(), &gmm, &centre);
            assert_eq!(fast.log_likelihood, f64::NEG_INFINITY);
            assert_eq!(
                bits(&fast),
                bits(&generic),
                "E-step with far points, K = {k}"
            );

            let centres: Vec<f64> = gmm.means_flat().to_vec();
            let (fast, generic) = (
                lloyd_pass(&view, &centres, k),
                lloyd_pass_generic(&view, &centres, k),
            );
            assert_eq!(bits(&fast), bits(&generic), "Lloyd, K = {k}");
            let (fast, generic) = (
                hard_assignment_stats(&view, &centres, k, &centre),
                hard_assignment_stats_generic(&view, &centres, k, &centre),
            );
            assert_eq!(bits(&fast), bits(&generic), "hard assignment, K = {k}");
        }
    }

    /// The plain body, the dispatched one (AVX2 / AVX-512 here) and 8 lanes agree.
    #[test]
    fn plain_and_avx2_bodies_agree() {
        let data = points(3000);
        let view = data.view();
        let centre = super::super::column_means(&view);
        let gmm = model(&view, 6, &centre);
        let packed = gmm.as_runtime().packed3().unwrap();
        let c3 = [centre[0], centre[1], centre[2]];
        let rows = 0..2999;
        let mut plain = SuffStats::zeros(6, 3);
        e_step_rows_body::<LANES>(&view, rows.clone(), &packed, c3, &mut plain);
        let mut eight = SuffStats::zeros(6, 3);
        e_step_rows_body::<8>(&view, rows.clone(), &packed, c3, &mut eight);
        let mut dispatched = SuffStats::zeros(6, 3);
        e_step_rows(&view, rows.clone(), &packed, c3, &mut dispatched);
        assert_eq!(bits(&plain), bits(&dispatched));
        assert_eq!(bits(&plain), bits(&eight));
        let centres = Centres3::new(gmm.means_flat());
        let mut lloyd = [SuffStats::zeros(6, 3), SuffStats::zeros(6, 3)];
        lloyd_rows_body::<LANES>(&view, rows.clone(), &centres, &mut lloyd[0]);
        lloyd_rows_body::<8>(&view, rows, &centres, &mut lloyd[1]);
        assert_eq!(bits(&lloyd[0]), bits(&lloyd[1]));
    }
}
