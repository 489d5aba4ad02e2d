//! Kernel blocks K(B, X) for CPSP: GEMMs on centred f32 data, a row cache bounded by a memory
//! budget, and the incremental Cholesky factor of K_BB.
//!
//! Determinism: every parallel loop runs over fixed column chunks of `CHUNK_COLS` points (never
//! over "one chunk per thread"), each chunk's result is computed sequentially, and sums across
//! chunks are added in chunk order. The model bits therefore do not depend on the thread count.

use ndarray::{s, Array2, ArrayView1, ArrayView2, CowArray, Ix2};
use rayon::prelude::*;

/// Points per parallel task; also the width of one recomputation block of K(B, X).
pub(crate) const CHUNK_COLS: usize = 2048;
/// Columns per tile of the fused pass: 3000 basis rows x 64 f32 = 768 KiB stay in L2 between
/// the f and the plane-product sweeps.
const PASS_TILE: usize = 64;
/// A new basis vector must add at least this much squared RKHS norm outside the current span
/// (its Schur complement in K_BB); otherwise K_BB would become numerically singular.
pub(crate) const MIN_NEW_DIRECTION: f64 = 1e-6;
/// Diagonal jitter of the K_BB Cholesky factor.
pub(crate) const CHOL_JITTER: f64 = 1e-10;

/// Training data prepared for kernel products.
pub(crate) struct Problem<'a> {
    /// Features in standard (row-major) layout; borrowed when the caller's view already is.
    pub x: CowArray<'a, f64, Ix2>,
    pub y: Vec<f64>,
    pub n: usize,
    pub d: usize,
    pub gamma: f64,
    /// Feature mean; the RBF kernel is translation invariant, and centring keeps the
    /// ||x||^2 + ||b||^2 - 2 x.b expansion accurate in f32.
    pub mean: Vec<f64>,
    pub centered: Array2<f32>,
    pub norms: Vec<f32>,
    pub chunks: Vec<(usize, usize)>,
}

impl<'a> Problem<'a> {
    pub(crate) fn new(x: ArrayView2<'a, f64>, y: ArrayView1<f64>, gamma: f64) -> Self {
        let (n, d) = x.dim();
        let mut mean = vec![0.0; d];
        for row in x.outer_iter() {
            for (m, v) in mean.iter_mut().zip(row.iter()) {
                *m += v;
            }
        }
        for m in &mut mean {
            *m /= n as f64;
        }
        let mut centered = Array2::<f32>::zeros((n, d));
        let mut norms = vec![0.0f32; n];
        for (i, (row, mut out)) in x.outer_iter().zip(centered.outer_iter_mut()).enumerate() {
            let mut norm = 0.0f32;
            for ((o, v), m) in out.iter_mut().zip(row.iter()).zip(&mean) {
                *o = (v - m) as f32;
                norm += *o * *o;
            }
            norms[i] = norm;
        }
        let chunks = (0..n)
            .step_by(CHUNK_COLS)
            .map(|s| (s, (s + CHUNK_COLS).min(n)))
            .collect();
        Self {
            x: if x.is_standard_layout() {
                CowArray::from(x)
            } else {
                CowArray::from(x.as_standard_layout().into_owned())
            },
            y: y.to_vec(),
            n,
            d,
            gamma,
            mean,
            centered,
            norms,
            chunks,
        }
    }

    /// Row i as a slice (the layout is standard by construction).
    pub(crate) fn row(&self, i: usize) -> &[f64] {
        let flat = self.x.as_slice().unwrap_or(&[]);
        &flat[i * self.d..(i + 1) * self.d]
    }

    pub(crate) fn exact_kernel(&self, a: &[f64], b: &[f64]) -> f64 {
        (-self.gamma * squared_distance(a, b)).exp()
    }
}

/// The basis B, its Cholesky factor and the cached rows of K(B, X).
pub(crate) struct Basis {
    /// k x d, original coordinates, row-major.
    pub points: Vec<f64>,
    centered: Vec<f32>,
    norms: Vec<f32>,
    /// Lower-triangular L with L L^T = K_BB + jitter I; row i has i + 1 entries.
    pub chol: Vec<Vec<f64>>,
    /// Per column chunk: the first `cached_rows` rows of K(B, X_chunk), row-major.
    cache: Vec<Vec<f32>>,
    pub cached_rows: usize,
    cache_capacity_rows: usize,
}

impl Basis {
    pub(crate) fn new(problem: &Problem, cache_capacity_rows: usize) -> Self {
        Self {
            points: Vec::new(),
            centered: Vec::new(),
            norms: Vec::new(),
            chol: Vec::new(),
            // Reserved up front (pages are only touched when written), so growing the cache
            // never reallocates and transiently doubles a multi-GB buffer.
            cache: problem
                .chunks
                .iter()
                .map(|&(s, e)| Vec::with_capacity(cache_capacity_rows * (e - s)))
                .collect(),
            cached_rows: 0,
            cache_capacity_rows,
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.norms.len()
    }

    pub(crate) fn point(&self, j: usize, d: usize) -> &[f64] {
        &self.points[j * d..(j + 1) * d]
    }

    /// K(B[r0..r1], X[s..e]) as a row-major (r1 - r0) x (e - s) block, via one GEMM.
    fn kernel_block(
        &self,
        problem: &Problem,
        rows: (usize, usize),
        cols: (usize, usize),
    ) -> Vec<f32> {
        let (r0, r1) = rows;
        let (s, e) = cols;
        let d = problem.d;
        let b = ArrayView2::from_shape((r1 - r0, d), &self.centered[r0 * d..r1 * d])
            .expect("basis rows are stored contiguously as k x d");
        let xs = problem.centered.slice(s![s..e, ..]);
        let dots = b.dot(&xs.t());
        let gamma = problem.gamma as f32;
        let mut out = Vec::with_capacity((r1 - r0) * (e - s));
        for (jr, row) in dots.outer_iter().enumerate() {
            let nb = self.norms[r0 + jr];
            for (&dot, &nx) in row.iter().zip(&problem.norms[s..e]) {
                let d2 = (nb + nx - 2.0 * dot).max(0.0);
                out.push((-gamma * d2).exp());
            }
        }
        out
    }

    /// One fused pass over K(B, X) for the current expansion: f_i = sum_j w_j K(b_j, x_i) + bias,
    /// the most violated plane c_i = [y_i f_i < 1] and its products with the basis,
    /// r_j = (1/n) sum_i c_i y_i K(b_j, x_i).
    ///
    /// c depends only on f of the same point, so both products are computed tile by tile while
    /// the tile's rows of K are still in L2: one read of the (GB-sized) cache per iteration
    /// instead of two.
    pub(crate) fn pass(&self, problem: &Problem, weights: &[f64], bias: f64) -> Pass {
        self.sweep(problem, Some((weights, bias)), PlaneRule::OwnViolators)
    }

    /// f_i = sum_j w_j K(b_j, x_i) + bias alone (one read of K(B, X)).
    pub(crate) fn values(&self, problem: &Problem, weights: &[f64], bias: f64) -> Vec<f64> {
        self.sweep(problem, Some((weights, bias)), PlaneRule::None)
            .f
    }

    /// Products of a given plane (bits c) with every basis row, (1/n) sum_i c_i y_i K(b_j, x_i).
    pub(crate) fn plane_products(&self, problem: &Problem, bits: &[u64]) -> Vec<f64> {
        self.sweep(problem, None, PlaneRule::Given(bits)).products
    }

    /// The tiled sweep behind [`Self::pass`], [`Self::values`] and [`Self::plane_products`].
    fn sweep(&self, problem: &Problem, expansion: Option<(&[f64], f64)>, plane: PlaneRule) -> Pass {
        let k = self.len();
        let parts: Vec<(Vec<f64>, Vec<f64>)> = (0..problem.chunks.len())
            .into_par_iter()
            .map(|chunk| {
                let (s, e) = problem.chunks[chunk];
                let m = e - s;
                let block = (self.cached_rows < k)
                    .then(|| self.kernel_block(problem, (self.cached_rows, k), (s, e)));
                let cached = &self.cache[chunk];
                let row = |j: usize| -> &[f32] {
                    if j < self.cached_rows {
                        &cached[j * m..(j + 1) * m]
                    } else {
                        let r = j - self.cached_rows;
                        &block.as_deref().unwrap_or(&[])[r * m..(r + 1) * m]
                    }
                };
                let ys = &problem.y[s..e];
                let mut f = if expansion.is_some() {
                    vec![expansion.map_or(0.0, |(_, b)| b); m]
                } else {
                    Vec::new()
                };
                let mut products = if matches!(plane, PlaneRule::None) {
                    Vec::new()
                } else {
                    vec![0.0; k]
                };
                let mut cy = [0.0f32; PASS_TILE];
                for t0 in (0..m).step_by(PASS_TILE) {
                    let t1 = (t0 + PASS_TILE).min(m);
                    if let Some((weights, _)) = expansion {
                        let ft = &mut f[t0..t1];
                        // Four rows per sweep: a quarter of the accumulator loads and stores.
                        let mut j = 0;
                        while j + 4 <= k {
                            let (w0, w1, w2, w3) =
                                (weights[j], weights[j + 1], weights[j + 2], weights[j + 3]);
                            let (r0, r1, r2, r3) = (
                                &row(j)[t0..t1],
                                &row(j + 1)[t0..t1],
                                &row(j + 2)[t0..t1],
                                &row(j + 3)[t0..t1],
                            );
                            for (i, a) in ft.iter_mut().enumerate() {
                                *a += w0 * r0[i] as f64
                                    + w1 * r1[i] as f64
                                    + w2 * r2[i] as f64
                                    + w3 * r3[i] as f64;
                            }
                            j += 4;
                        }
                        for (jj, &w) in weights.iter().enumerate().take(k).skip(j) {
                            for (a, &kv) in ft.iter_mut().zip(&row(jj)[t0..t1]) {
                                *a += w * kv as f64;
                            }
                        }
                    }
                    let any = match plane {
                        PlaneRule::None => false,
                        PlaneRule::OwnViolators => {
                            let mut any = false;
                            let ft = &f[t0..t1];
                            for ((c, &fi), &yi) in cy.iter_mut().zip(ft).zip(&ys[t0..t1]) {
                                let violated = yi * fi < 1.0;
                                *c = if violated { yi as f32 } else { 0.0 };
                                any |= violated;
                            }
                            any
                        }
                        PlaneRule::Given(bits) => {
                            cy.iter_mut().for_each(|c| *c = 0.0);
                            let mut any = false;
                            for i in set_bits(bits, s + t0, s + t1) {
                                cy[i - s - t0] = problem.y[i] as f32;
                                any = true;
                            }
                            any
                        }
                    };
                    if any {
                        let cyt = &cy[..t1 - t0];
                        for (j, p) in products.iter_mut().enumerate() {
                            *p += dot_f32(cyt, &row(j)[t0..t1]) as f64;
                        }
                    }
                }
                (f, products)
            })
            .collect();
        let mut f = Vec::with_capacity(if expansion.is_some() { problem.n } else { 0 });
        let mut products = vec![
            0.0;
            if matches!(plane, PlaneRule::None) {
                0
            } else {
                k
            }
        ];
        for (part_f, part_p) in parts {
            f.extend_from_slice(&part_f);
            for (t, p) in products.iter_mut().zip(part_p) {
                *t += p;
            }
        }
        let inv_n = 1.0 / problem.n as f64;
        products.iter_mut().for_each(|t| *t *= inv_n);
        Pass { f, products }
    }

    /// Tries to append `z`; returns `None` if z adds (almost) nothing outside span(B). On success
    /// returns the new row l of L and, for every plane in `planes`, its product with phi(z).
    pub(crate) fn push(
        &mut self,
        problem: &Problem,
        z: &[f64],
        planes: &[&[u64]],
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let d = problem.d;
        let k = self.len();
        let k_bz: Vec<f64> = (0..k)
            .map(|j| problem.exact_kernel(self.point(j, d), z))
            .collect();
        let mut l = forward_solve(&self.chol, &k_bz);
        let schur = 1.0 + CHOL_JITTER - dot(&l, &l);
        if schur.is_nan() || schur <= MIN_NEW_DIRECTION {
            return None;
        }
        l.push(schur.sqrt());
        self.points.extend_from_slice(z);
        let mut norm = 0.0f32;
        for (v, m) in z.iter().zip(&problem.mean) {
            let c = (v - m) as f32;
            self.centered.push(c);
            norm += c * c;
        }
        self.norms.push(norm);
        self.chol.push(l.clone());

        let cache_row = self.cached_rows == k && k < self.cache_capacity_rows;
        let parts: Vec<(Vec<f32>, Vec<f64>)> = (0..problem.chunks.len())
            .into_par_iter()
            .map(|chunk| {
                let (s, e) = problem.chunks[chunk];
                let row = self.kernel_block(problem, (k, k + 1), (s, e));
                let sums = planes
                    .iter()
                    .map(|bits| {
                        set_bits(bits, s, e)
                            .map(|i| problem.y[i] * row[i - s] as f64)
                            .sum()
                    })
                    .collect();
                (if cache_row { row } else { Vec::new() }, sums)
            })
            .collect();
        let mut products = vec![0.0; planes.len()];
        for (chunk, (row, sums)) in parts.into_iter().enumerate() {
            if cache_row {
                self.cache[chunk].extend_from_slice(&row);
            }
            for (p, s) in products.iter_mut().zip(sums) {
                *p += s;
            }
        }
        if cache_row {
            self.cached_rows += 1;
        }
        let inv_n = 1.0 / problem.n as f64;
        products.iter_mut().for_each(|p| *p *= inv_n);
        Some((l, products))
    }

    /// Basis points as a k x d matrix.
    pub(crate) fn points_matrix(&self, d: usize) -> Array2<f64> {
        Array2::from_shape_vec((self.len(), d), self.points.clone())
            .expect("basis points are stored as k x d")
    }
}

/// Which plane's products a sweep computes.
#[derive(Clone, Copy)]
enum PlaneRule<'b> {
    None,
    /// The margin violators of the f computed in the same sweep.
    OwnViolators,
    Given(&'b [u64]),
}

/// Result of [`Basis::pass`].
pub(crate) struct Pass {
    pub f: Vec<f64>,
    /// Products of the plane of margin violators of `f` with every basis row.
    pub products: Vec<f64>,
}

/// Indices i in [s, e) whose bit is set, word by word (planes are often sparse).
pub(crate) fn set_bits(bits: &[u64], s: usize, e: usize) -> impl Iterator<Item = usize> + '_ {
    let words = if s < e { s / 64..e.div_ceil(64) } else { 0..0 };
    words.flat_map(move |w| {
        let mut word = bits[w];
        let base = w * 64;
        if base < s {
            word &= !0u64 << (s - base);
        }
        if base + 64 > e {
            word &= !0u64 >> (base + 64 - e);
        }
        std::iter::from_fn(move || {
            (word != 0).then(|| {
                let bit = word.trailing_zeros() as usize;
                word &= word - 1;
                base + bit
            })
        })
    })
}

/// f32 dot product with eight independent accumulators: a plain `.sum()` is one serial chain of
/// additions (floating point is not reassociated), which made the plane products latency-bound.
fn dot_f32(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (xa, xb) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += xa[l] * xb[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// ||a - b||^2 with four independent accumulators: the pre-image sums call this for every
/// plane member at every fixed-point step, and one serial chain of 36 additions made them
/// latency-bound.
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    for (xa, xb) in ca.zip(cb) {
        for l in 0..4 {
            let t = xa[l] - xb[l];
            acc[l] += t * t;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(u, v)| u * v).sum()
}

/// Solves L x = b for the row-stored lower-triangular L (only the first len(L) entries of b).
pub(crate) fn forward_solve(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let mut x = Vec::with_capacity(chol.len());
    for (i, row) in chol.iter().enumerate() {
        let s = b[i] - dot(&row[..i], &x[..i]);
        x.push(s / row[i]);
    }
    x
}

/// Solves L^T x = b.
pub(crate) fn backward_solve(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let k = chol.len();
    let mut x = b[..k].to_vec();
    for i in (0..k).rev() {
        x[i] /= chol[i][i];
        let xi = x[i];
        for (j, xj) in x.iter_mut().enumerate().take(i) {
            *xj -= chol[i][j] * xi;
        }
    }
    x
}
