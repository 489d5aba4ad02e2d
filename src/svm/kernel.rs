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
    /// The centred data transposed (d x n, one feature per row): a new basis row K(z, X) is
    /// then d streaming multiply-adds over the points, eight points per instruction, instead
    /// of one short dot product and a horizontal sum per point.
    pub centered_t: Vec<f32>,
    pub norms: Vec<f32>,
    pub chunks: Vec<(usize, usize)>,
    /// 1 / the size of the whole training set: the 1/n of the 1-slack planes. It differs from
    /// 1 / `n` on a [`Self::subset`] (CPSP's shrinking sweeps only the points near the margin).
    pub inv_n: f64,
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
        let mut centered_t = vec![0.0f32; n * d];
        for (i, row) in centered.outer_iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                centered_t[j * n + i] = v;
            }
        }
        let chunks = column_chunks(n);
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
            centered_t,
            norms,
            chunks,
            inv_n: 1.0 / n as f64,
        }
    }

    /// The same problem owning its features (a copy of n x d f64: small beside K(B, X)).
    pub(crate) fn into_owned(self) -> Problem<'static> {
        Problem {
            x: CowArray::from(self.x.into_owned()),
            ..self
        }
    }

    /// The points `rows` (indices into this problem, any order) as a problem of their own with
    /// the same centring, kernel and 1/n: kernel values against a basis are the same bits as
    /// this problem's, so cached rows can be carried over column by column.
    pub(crate) fn subset(&self, rows: &[usize]) -> Problem<'static> {
        let (n, d) = (rows.len(), self.d);
        let mut x = Vec::with_capacity(n * d);
        let mut centered = Array2::<f32>::zeros((n, d));
        let mut centered_t = vec![0.0f32; n * d];
        for (a, &i) in rows.iter().enumerate() {
            x.extend_from_slice(self.row(i));
            centered.row_mut(a).assign(&self.centered.row(i));
            for j in 0..d {
                centered_t[j * n + a] = self.centered[[i, j]];
            }
        }
        let x = Array2::from_shape_vec((n, d), x).expect("rows of d features each");
        Problem {
            x: CowArray::from(x),
            y: rows.iter().map(|&i| self.y[i]).collect(),
            n,
            d,
            gamma: self.gamma,
            mean: self.mean.clone(),
            centered,
            centered_t,
            norms: rows.iter().map(|&i| self.norms[i]).collect(),
            chunks: column_chunks(n),
            inv_n: self.inv_n,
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

/// The fixed column chunks [s, e) of n points (`CHUNK_COLS` wide, the last one shorter).
fn column_chunks(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .step_by(CHUNK_COLS)
        .map(|s| (s, (s + CHUNK_COLS).min(n)))
        .collect()
}

/// The basis B, its Cholesky factor and the cached rows of K(B, X).
pub(crate) struct Basis {
    /// k x d, original coordinates, row-major.
    pub points: Vec<f64>,
    centered: Vec<f32>,
    norms: Vec<f32>,
    /// Lower-triangular L with L L^T = K_BB + jitter I; row i has i + 1 entries.
    pub chol: Vec<Vec<f64>>,
    /// Per column chunk: the first `cached_rows` rows of K(B, X_chunk), tile-major (see
    /// [`CacheTile`]).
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
            // Allocated zeroed up front (the pages are only touched when written), so growing
            // the cache never reallocates and transiently doubles a multi-GB buffer.
            cache: problem
                .chunks
                .iter()
                .map(|&(s, e)| vec![0.0f32; cache_capacity_rows * (e - s)])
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
        if r1 == r0 + 1 {
            // One new basis row: plain dots (a 1-row GEMM spent most of its time packing).
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { self.kernel_row_avx2(problem, r0, cols) };
            }
            return self.kernel_row(problem, r0, cols);
        }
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
                out.push(exp_f32(-gamma * d2));
            }
        }
        out
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn kernel_row_avx2(
        &self,
        problem: &Problem,
        r: usize,
        cols: (usize, usize),
    ) -> Vec<f32> {
        self.kernel_row(problem, r, cols)
    }

    /// K(b_r, X[s..e]) by the same expansion as [`Self::kernel_block`], on the transposed data:
    /// the dot products accumulate feature by feature over the points (vectorised across
    /// points), then d^2 and [`exp_f32`] per point, also vectorised.
    #[inline(always)]
    fn kernel_row(&self, problem: &Problem, r: usize, cols: (usize, usize)) -> Vec<f32> {
        let (s, e) = cols;
        let (n, d) = (problem.n, problem.d);
        let b = &self.centered[r * d..(r + 1) * d];
        let mut out = vec![0.0f32; e - s];
        for (j, &bj) in b.iter().enumerate() {
            let column = &problem.centered_t[j * n + s..j * n + e];
            for (o, &x) in out.iter_mut().zip(column) {
                *o += bj * x;
            }
        }
        let nb = self.norms[r];
        let gamma = problem.gamma as f32;
        for (o, &nx) in out.iter_mut().zip(&problem.norms[s..e]) {
            let d2 = (nb + nx - 2.0 * *o).max(0.0);
            *o = exp_f32(-gamma * d2);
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
        self.sweep(problem, (weights, bias), PlaneRule::OwnViolators)
    }

    /// One pass for the OCAS-style iteration: f_i at the working-set solution and the products
    /// of the plane cut between the previous best point and it, c_i = [y_i f_cut_i < 1] with
    /// f_cut = (1 - mu) f_best + mu f ([`cut_between`], the same bits the caller recomputes).
    pub(crate) fn pass_between(
        &self,
        problem: &Problem,
        weights: &[f64],
        bias: f64,
        best_f: &[f64],
        mu: f64,
    ) -> Pass {
        self.sweep(problem, (weights, bias), PlaneRule::Between { best_f, mu })
    }

    /// The tiled sweep behind [`Self::pass`] and [`Self::pass_between`].
    fn sweep(&self, problem: &Problem, expansion: (&[f64], f64), plane: PlaneRule) -> Pass {
        let k = self.len();
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        let parts: Vec<(Vec<f64>, Vec<f64>)> = (0..problem.chunks.len())
            .into_par_iter()
            .map(|chunk| {
                let (s, e) = problem.chunks[chunk];
                let block = (self.cached_rows < k)
                    .then(|| self.kernel_block(problem, (self.cached_rows, k), (s, e)));
                let chunk = SweepChunk {
                    cached: &self.cache[chunk],
                    capacity: self.cache_capacity_rows,
                    cached_rows: self.cached_rows,
                    block: block.as_deref().unwrap_or(&[]),
                    k,
                    s,
                    e,
                };
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU supports AVX2 (checked above).
                    return unsafe { chunk.run_avx2(problem, expansion, plane) };
                }
                chunk.run(problem, expansion, plane)
            })
            .collect();
        let mut f = Vec::with_capacity(problem.n);
        let mut products = vec![0.0; k];
        for (part_f, part_p) in parts {
            f.extend_from_slice(&part_f);
            for (t, p) in products.iter_mut().zip(part_p) {
                *t += p;
            }
        }
        products.iter_mut().for_each(|t| *t *= problem.inv_n);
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
                let mut members = Vec::new();
                let sums = planes
                    .iter()
                    .flat_map(|bits| {
                        members.clear();
                        members.extend(set_bits(bits, s, e));
                        member_sums(problem, &members, s, &[row.as_slice()])
                    })
                    .collect();
                (if cache_row { row } else { Vec::new() }, sums)
            })
            .collect();
        let mut products = vec![0.0; planes.len()];
        for (chunk, (row, sums)) in parts.into_iter().enumerate() {
            if cache_row {
                let cache = &mut self.cache[chunk];
                let capacity = self.cache_capacity_rows;
                for (t, part) in row.chunks(PASS_TILE).enumerate() {
                    let tile = CacheTile::new(t, part.len(), capacity);
                    tile.row_mut(cache, k).copy_from_slice(part);
                }
            }
            for (p, s) in products.iter_mut().zip(sums) {
                *p += s;
            }
        }
        if cache_row {
            self.cached_rows += 1;
        }
        products.iter_mut().for_each(|p| *p *= problem.inv_n);
        Some((l, products))
    }

    /// The products (1/n) sum_i c_i y_i K(b_j, x_i) of each plane (by its bits) with each basis
    /// row j in `rows`, `[plane][row]`: the sums [`Self::push`] computes for the planes it is
    /// given, in the same order, so the same bits. Rows come from the cache or are recomputed
    /// as `push` computed them; a plane's members in a chunk are found once for all rows.
    pub(crate) fn plane_products(
        &self,
        problem: &Problem,
        rows: std::ops::Range<usize>,
        planes: &[&[u64]],
    ) -> Vec<Vec<f64>> {
        let count = rows.len();
        let parts: Vec<Vec<f64>> = (0..problem.chunks.len())
            .into_par_iter()
            .map(|chunk| {
                let (s, e) = problem.chunks[chunk];
                let chunk_rows: Vec<Vec<f32>> = rows
                    .clone()
                    .map(|j| self.chunk_row(problem, chunk, j))
                    .collect();
                let rows: Vec<&[f32]> = chunk_rows.iter().map(|r| r.as_slice()).collect();
                let mut sums = Vec::with_capacity(planes.len() * count);
                let mut members: Vec<usize> = Vec::new();
                for bits in planes {
                    members.clear();
                    members.extend(set_bits(bits, s, e));
                    sums.extend(member_sums(problem, &members, s, &rows));
                }
                sums
            })
            .collect();
        let inv_n = problem.inv_n;
        let mut products = vec![0.0; planes.len() * count];
        for sums in parts {
            for (p, s) in products.iter_mut().zip(sums) {
                *p += s;
            }
        }
        products
            .chunks(count.max(1))
            .take(planes.len())
            .map(|row_products| row_products.iter().map(|p| p * inv_n).collect())
            .collect()
    }

    /// Row j of K(B, X) on column chunk `chunk`: from the cache, or recomputed exactly as
    /// [`Self::push`] computed it.
    fn chunk_row(&self, problem: &Problem, chunk: usize, j: usize) -> Vec<f32> {
        let (s, e) = problem.chunks[chunk];
        if j >= self.cached_rows {
            return self.kernel_block(problem, (j, j + 1), (s, e));
        }
        let cache = &self.cache[chunk];
        let mut row = Vec::with_capacity(e - s);
        for t0 in (0..e - s).step_by(PASS_TILE) {
            let width = PASS_TILE.min(e - s - t0);
            let tile = CacheTile::new(t0 / PASS_TILE, width, self.cache_capacity_rows);
            row.extend_from_slice(tile.row(cache, j));
        }
        row
    }

    /// Moves the cache to `new`, whose column q is column `origin[q]` of `old`, or a point
    /// `old` holds no values for (`None`), with room for `capacity_rows` rows: the first
    /// min(|B|, capacity_rows) rows are copied where `old` cached them and computed where it
    /// did not, into a new allocation. CPSP's shrinking puts left-out points back this way
    /// (computing only their columns); it narrows the cache with [`Self::compact`], in place.
    pub(crate) fn remap(
        &mut self,
        old: &Problem,
        new: &Problem,
        origin: &[Option<usize>],
        capacity_rows: usize,
    ) {
        let rows = self.len().min(capacity_rows);
        let carried = self.cached_rows.min(rows);
        let cache: Vec<Vec<f32>> = new
            .chunks
            .par_iter()
            .map(|&(s, e)| {
                let width = e - s;
                let columns = &origin[s..e];
                // Carried columns in runs that share a source tile and a destination tile:
                // each run copies a few lanes of consecutive rows of one source block.
                let runs = carried_runs(self, old, columns);
                // Columns `old` has no values for, computed for every row in one block.
                let missing: Vec<usize> = (0..width).filter(|&q| columns[q].is_none()).collect();
                let fresh = (!missing.is_empty() && rows > 0).then(|| {
                    let points: Vec<usize> = missing.iter().map(|&q| s + q).collect();
                    let sub = new.subset(&points);
                    self.kernel_block(&sub, (0, rows), (0, sub.n))
                });
                // Rows past what `old` cached (the budget holds more rows for fewer columns).
                let grown =
                    (carried < rows).then(|| self.kernel_block(new, (carried, rows), (s, e)));
                let mut out = vec![0.0f32; capacity_rows * width];
                let mut next_missing = 0;
                for t0 in (0..width).step_by(PASS_TILE) {
                    let t1 = (t0 + PASS_TILE).min(width);
                    let tile = CacheTile::new(t0 / PASS_TILE, t1 - t0, capacity_rows);
                    for run in runs.iter().filter(|r| r.column >= t0 && r.column < t1) {
                        let source = &self.cache[run.chunk];
                        let lanes = run.lanes.len();
                        for j in 0..carried {
                            let from = &source[run.start + j * run.stride..][..run.stride];
                            let to = &mut tile.row_mut(&mut out, j)[run.column - t0..][..lanes];
                            for (v, &lane) in to.iter_mut().zip(&run.lanes) {
                                *v = from[lane as usize];
                            }
                        }
                    }
                    if let Some(block) = &grown {
                        for j in carried..rows {
                            let at = (j - carried) * width;
                            tile.row_mut(&mut out, j)
                                .copy_from_slice(&block[at + t0..at + t1]);
                        }
                    }
                    if let Some(block) = &fresh {
                        let m = missing.len();
                        while next_missing < m && missing[next_missing] < t1 {
                            let q = missing[next_missing];
                            for j in 0..rows {
                                tile.row_mut(&mut out, j)[q - t0] = block[j * m + next_missing];
                            }
                            next_missing += 1;
                        }
                    }
                }
                out
            })
            .collect();
        self.cache = cache;
        self.cached_rows = rows;
        self.cache_capacity_rows = capacity_rows;
    }

    /// Narrows the cache in place to the columns `kept` (ascending indices into `old`, the
    /// problem the cache was filled for): new column q holds old column kept[q]. Only a
    /// small staging buffer is allocated and the chunks past the new last one are freed, so
    /// shrinking never raises the memory peak above the first cache.
    ///
    /// Why in place is safe: kept[q] >= q, so a destination tile lies at or before every
    /// tile it reads. Tiles go in batches in ascending order: a batch's new contents are
    /// gathered from the sources (in parallel, into the buffer) before any of its tiles is
    /// written, and later batches read only tiles at or after their own, never the ones
    /// written before.
    pub(crate) fn compact(&mut self, old: &Problem, kept: &[usize]) {
        /// Tiles per batch: a buffer of 64 x 3000 rows x 64 f32 (48 MB at k_max 3000).
        const BATCH_TILES: usize = 64;
        let rows = self.cached_rows;
        let capacity = self.cache_capacity_rows;
        let n = kept.len();
        let tiles_per_chunk = CHUNK_COLS / PASS_TILE;
        let width = |points: usize, t: usize| PASS_TILE.min(points - t * PASS_TILE);
        let start = |t: usize| (t % tiles_per_chunk) * PASS_TILE * capacity;
        if rows > 0 && n > 0 {
            let tiles = n.div_ceil(PASS_TILE);
            let mut staging: Vec<Vec<f32>> = Vec::new();
            for first in (0..tiles).step_by(BATCH_TILES) {
                let batch = first..(first + BATCH_TILES).min(tiles);
                staging.resize_with(batch.len(), Vec::new);
                let cache = &self.cache;
                staging
                    .par_iter_mut()
                    .zip(batch.clone())
                    .for_each(|(out, t)| {
                        let w = width(n, t);
                        out.resize(rows * w, 0.0);
                        // Consecutive columns from one source tile: a few lanes of each of
                        // its rows, the rows read in order.
                        let mut q = t * PASS_TILE;
                        while q < t * PASS_TILE + w {
                            let source = kept[q] / PASS_TILE;
                            let mut end = q + 1;
                            while end < t * PASS_TILE + w && kept[end] / PASS_TILE == source {
                                end += 1;
                            }
                            let lanes: Vec<usize> =
                                kept[q..end].iter().map(|&o| o % PASS_TILE).collect();
                            let stride = width(old.n, source);
                            let block = &cache[source / tiles_per_chunk][start(source)..];
                            let lane0 = q - t * PASS_TILE;
                            for j in 0..rows {
                                let from = &block[j * stride..(j + 1) * stride];
                                let to = &mut out[j * w + lane0..j * w + lane0 + lanes.len()];
                                for (v, &l) in to.iter_mut().zip(&lanes) {
                                    *v = from[l];
                                }
                            }
                            q = end;
                        }
                    });
                // The batch's tiles as disjoint blocks of their chunks, then written.
                let mut blocks: Vec<&mut [f32]> = Vec::with_capacity(batch.len());
                let (first_chunk, last_chunk) = (
                    batch.start / tiles_per_chunk,
                    (batch.end - 1) / tiles_per_chunk,
                );
                for (c, chunk) in self.cache[first_chunk..=last_chunk].iter_mut().enumerate() {
                    let c = first_chunk + c;
                    for (i, block) in chunk.chunks_mut(PASS_TILE * capacity).enumerate() {
                        if batch.contains(&(c * tiles_per_chunk + i)) {
                            blocks.push(block);
                        }
                    }
                }
                blocks
                    .par_iter_mut()
                    .zip(&staging)
                    .for_each(|(block, out)| block[..out.len()].copy_from_slice(out));
            }
        }
        self.cache.truncate(n.div_ceil(CHUNK_COLS));
    }

    /// sum_i y_i K(b_j, x_i) over every point of `problem` (in order, f64 sums of the f32
    /// kernel row).
    pub(crate) fn labelled_row_sum(&self, problem: &Problem, j: usize) -> f64 {
        let row = self.kernel_block(problem, (j, j + 1), (0, problem.n));
        let mut sum = -0.0f64;
        for (&v, &y) in row.iter().zip(&problem.y) {
            sum += y * v as f64;
        }
        sum
    }

    /// f_i = sum_j w_j K(b_j, x_i) + bias on every point of `problem`, computed afresh (no
    /// cache): CPSP's check of the points its shrinking left out. Row by row on the transposed
    /// data ([`Self::kernel_row`]): a chunk's f and kernel row stay in L1.
    pub(crate) fn expansion_values(
        &self,
        problem: &Problem,
        weights: &[f64],
        bias: f64,
    ) -> Vec<f64> {
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        let parts: Vec<Vec<f64>> = problem
            .chunks
            .par_iter()
            .map(|&cols| {
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU supports AVX2 (checked above).
                    return unsafe { self.expansion_chunk_avx2(problem, weights, bias, cols) };
                }
                self.expansion_chunk(problem, weights, bias, cols)
            })
            .collect();
        parts.concat()
    }

    /// [`Self::expansion_chunk`] compiled for AVX2 (no FMA: the portable bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn expansion_chunk_avx2(
        &self,
        problem: &Problem,
        weights: &[f64],
        bias: f64,
        cols: (usize, usize),
    ) -> Vec<f64> {
        self.expansion_chunk(problem, weights, bias, cols)
    }

    /// f on the columns `cols` of `problem` for [`Self::expansion_values`].
    #[inline(always)]
    fn expansion_chunk(
        &self,
        problem: &Problem,
        weights: &[f64],
        bias: f64,
        cols: (usize, usize),
    ) -> Vec<f64> {
        let mut f = vec![bias; cols.1 - cols.0];
        for (j, &w) in weights.iter().enumerate() {
            let row = self.kernel_row(problem, j, cols);
            for (a, &v) in f.iter_mut().zip(&row) {
                *a += w * v as f64;
            }
        }
        f
    }

    /// Row j of K(B, X) over every column of `problem` (cached or recomputed).
    #[cfg(test)]
    pub(crate) fn full_row(&self, problem: &Problem, j: usize) -> Vec<f32> {
        (0..problem.chunks.len())
            .flat_map(|c| self.chunk_row(problem, c, j))
            .collect()
    }

    /// Basis points as a k x d matrix.
    pub(crate) fn points_matrix(&self, d: usize) -> Array2<f64> {
        Array2::from_shape_vec((self.len(), d), self.points.clone())
            .expect("basis points are stored as k x d")
    }
}

/// Consecutive columns of one destination chunk whose cached values sit in one tile of the
/// source cache ([`Basis::remap`]).
struct CarriedRun {
    /// First destination column (within the chunk); the run never crosses a destination tile.
    column: usize,
    /// Source chunk, offset of the source tile's row 0, and its width (the row stride).
    chunk: usize,
    start: usize,
    stride: usize,
    /// Source lanes (columns within the source tile), one per destination column.
    lanes: Vec<u8>,
}

/// The runs of a destination chunk's carried columns (`columns[q]` = source column).
fn carried_runs(basis: &Basis, old: &Problem, columns: &[Option<usize>]) -> Vec<CarriedRun> {
    let mut runs: Vec<CarriedRun> = Vec::new();
    for (q, o) in columns.iter().enumerate() {
        let Some(i) = *o else { continue };
        let chunk = i / CHUNK_COLS;
        let (s, e) = old.chunks[chunk];
        let within = i - s;
        let t = within / PASS_TILE;
        let stride = PASS_TILE.min(e - s - t * PASS_TILE);
        let start = CacheTile::new(t, stride, basis.cache_capacity_rows).start;
        let lane = (within % PASS_TILE) as u8;
        match runs.last_mut() {
            Some(run)
                if run.chunk == chunk
                    && run.start == start
                    && run.column + run.lanes.len() == q
                    && q % PASS_TILE != 0 =>
            {
                run.lanes.push(lane)
            }
            _ => runs.push(CarriedRun {
                column: q,
                chunk,
                start,
                stride,
                lanes: vec![lane],
            }),
        }
    }
    runs
}

/// sum over a plane's members i (ascending) of y_i K(b, x_i), for each of `rows` (one chunk of
/// K(b, X) starting at column s): one pass over the members for all rows, each row's sum its
/// own chain of additions in member order (the chains of different rows overlap; one row at a
/// time, each sum waited on the latency of its previous addition). The one implementation
/// [`Basis::push`] and [`Basis::plane_products`] share, so both give the same bits.
fn member_sums(problem: &Problem, members: &[usize], s: usize, rows: &[&[f32]]) -> Vec<f64> {
    let mut sums = vec![-0.0f64; rows.len()];
    for &i in members {
        let y = problem.y[i];
        for (sum, row) in sums.iter_mut().zip(rows) {
            *sum += y * row[i - s] as f64;
        }
    }
    sums
}

/// Which plane's products a sweep computes.
#[derive(Clone, Copy)]
enum PlaneRule<'b> {
    /// The margin violators of the f computed in the same sweep.
    OwnViolators,
    /// The margin violators of [`cut_between`] of a given f (indexed like the training set) and
    /// the f computed in the same sweep.
    Between { best_f: &'b [f64], mu: f64 },
}

/// Where one tile (`PASS_TILE` columns) of a chunk's cached rows lives: a chunk's cache holds
/// its tiles one after the other, each with room for every row, so that a sweep reads one
/// contiguous block per tile (the rows of K(B, X) stored whole were thousands of 256-byte
/// pieces 8 KB apart, one memory stream per basis row).
struct CacheTile {
    /// Offset of the tile's block in the chunk's cache.
    start: usize,
    /// Columns in the tile (`PASS_TILE` but in a chunk's last tile).
    width: usize,
}

impl CacheTile {
    fn new(tile: usize, width: usize, capacity_rows: usize) -> Self {
        Self {
            start: tile * PASS_TILE * capacity_rows,
            width,
        }
    }

    fn row<'c>(&self, cache: &'c [f32], j: usize) -> &'c [f32] {
        let at = self.start + j * self.width;
        &cache[at..at + self.width]
    }

    fn row_mut<'c>(&self, cache: &'c mut [f32], j: usize) -> &'c mut [f32] {
        let at = self.start + j * self.width;
        &mut cache[at..at + self.width]
    }
}

/// One column chunk of a sweep: its rows of K(B, X_chunk), cached or recomputed.
struct SweepChunk<'a> {
    /// The chunk's cache, tile-major ([`CacheTile`]) with room for `capacity` rows.
    cached: &'a [f32],
    capacity: usize,
    cached_rows: usize,
    /// Rows `cached_rows..k` of the chunk, recomputed for this sweep.
    block: &'a [f32],
    k: usize,
    s: usize,
    e: usize,
}

impl SweepChunk<'_> {
    /// Columns t0..t1 (one tile) of every row, cached or recomputed, into `rows`.
    fn tile_rows<'r>(&'r self, t0: usize, t1: usize, rows: &mut Vec<&'r [f32]>) {
        let m = self.e - self.s;
        let tile = CacheTile::new(t0 / PASS_TILE, t1 - t0, self.capacity);
        rows.clear();
        rows.extend((0..self.cached_rows).map(|j| tile.row(self.cached, j)));
        rows.extend((0..self.k - self.cached_rows).map(|r| &self.block[r * m + t0..r * m + t1]));
    }

    /// [`Self::run`] compiled for AVX2 (no FMA: the same operations in the same order as the
    /// portable build, so the same bits, four f64 or eight f32 lanes wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(
        &self,
        problem: &Problem,
        expansion: (&[f64], f64),
        plane: PlaneRule,
    ) -> (Vec<f64>, Vec<f64>) {
        self.run(problem, expansion, plane)
    }

    /// f on the chunk (with an expansion) and the plane's partial products with every basis
    /// row, tile by tile so that a tile's rows of K stay in L2 between the two.
    #[inline(always)]
    fn run(
        &self,
        problem: &Problem,
        expansion: (&[f64], f64),
        plane: PlaneRule,
    ) -> (Vec<f64>, Vec<f64>) {
        let (k, s, e) = (self.k, self.s, self.e);
        let m = e - s;
        let mut rows: Vec<&[f32]> = Vec::with_capacity(k);
        let ys = &problem.y[s..e];
        let (weights, bias) = expansion;
        let mut f = vec![bias; m];
        let mut products = vec![0.0; k];
        let mut cy = [0.0f32; PASS_TILE];
        for t0 in (0..m).step_by(PASS_TILE) {
            let t1 = (t0 + PASS_TILE).min(m);
            self.tile_rows(t0, t1, &mut rows);
            let ft = &mut f[t0..t1];
            // Four rows per sweep: a quarter of the accumulator loads and stores.
            let mut j = 0;
            while j + 4 <= k {
                let (w0, w1, w2, w3) = (weights[j], weights[j + 1], weights[j + 2], weights[j + 3]);
                let (r0, r1, r2, r3) = (rows[j], rows[j + 1], rows[j + 2], rows[j + 3]);
                for ((((a, &v0), &v1), &v2), &v3) in ft.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
                    *a += w0 * v0 as f64 + w1 * v1 as f64 + w2 * v2 as f64 + w3 * v3 as f64;
                }
                j += 4;
            }
            for (jj, &w) in weights.iter().enumerate().take(k).skip(j) {
                for (a, &kv) in ft.iter_mut().zip(rows[jj]) {
                    *a += w * kv as f64;
                }
            }
            let any = match plane {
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
                PlaneRule::Between { best_f, mu } => {
                    let mut any = false;
                    let ft = &f[t0..t1];
                    let bt = &best_f[s + t0..s + t1];
                    for (((c, &fi), &bi), &yi) in cy.iter_mut().zip(ft).zip(bt).zip(&ys[t0..t1]) {
                        let violated = yi * cut_between(bi, fi, mu) < 1.0;
                        *c = if violated { yi as f32 } else { 0.0 };
                        any |= violated;
                    }
                    any
                }
            };
            if any {
                let cyt = &cy[..t1 - t0];
                for (p, row) in products.iter_mut().zip(&rows) {
                    *p += dot_f32(cyt, row) as f64;
                }
            }
        }
        (f, products)
    }
}

/// e^x in f32 for the kernel values of CPSP (x = -gamma d^2 <= 0): Cody-Waite reduction
/// x = n ln 2 + r and Cephes' degree-6 polynomial for e^r (relative error below 2e-7 on the
/// range that matters, tested against f64), scaled by 2^n through the exponent bits; below
/// e^-87 (1.6e-38) it returns 0. Plain arithmetic, so it vectorises (glibc's `expf` is a call
/// per value: half the cost of a new basis row) and gives the same bits on every platform.
#[inline(always)]
pub(crate) fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * LOG2E + 0.5).floor();
    let r = x - n * LN2_HI - n * LN2_LO;
    let z = r * r;
    let p = (((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2)
        * r
        + 1.666_666_5e-1)
        * r
        + 0.5)
        * z
        + r
        + 1.0;
    // 2^n through the exponent bits. n is an integer in [-126, 127]; adding 1.5 * 2^23 puts it
    // in the low mantissa bits exactly, read back with integer arithmetic: Rust's saturating
    // `n as i32` compiled to one scalar conversion per lane and kept this from vectorising.
    const MAGIC: f32 = 12_582_912.0;
    let biased = (n + MAGIC)
        .to_bits()
        .wrapping_sub(MAGIC.to_bits())
        .wrapping_add(127);
    let scaled = p * f32::from_bits(biased << 23);
    if x <= -87.0 {
        0.0
    } else {
        scaled
    }
}

/// f at the cutting point (1 - mu) w_best + mu w from f at the two points (f is linear in w).
/// One expression for the sweep and the caller, so both find the same plane members.
#[inline(always)]
pub(crate) fn cut_between(best: f64, f: f64, mu: f64) -> f64 {
    (1.0 - mu) * best + mu * f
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
#[inline(always)]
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

/// sum_i term(a_i, b_i) over the shorter of a and b with four independent accumulators: a
/// plain `.sum()` is one serial chain of additions (floating point is not reassociated), which
/// made the pre-image distances and the Cholesky solves latency-bound.
#[inline(always)]
fn sum4(a: &[f64], b: &[f64], term: impl Fn(f64, f64) -> f64) -> f64 {
    sum4_from([0.0; 4], a, b, term)
}

/// The four lanes of [`sum4`] over a and b (whose common length is a multiple of 4), to be
/// continued by [`sum4_from`]: a sum split this way has the bits of one [`sum4`].
#[inline(always)]
fn lanes4(a: &[f64], b: &[f64], term: impl Fn(f64, f64) -> f64) -> [f64; 4] {
    let n = a.len().min(b.len());
    debug_assert_eq!(n % 4, 0);
    let mut acc = [0.0f64; 4];
    for (xa, xb) in a[..n].chunks_exact(4).zip(b[..n].chunks_exact(4)) {
        for l in 0..4 {
            acc[l] += term(xa[l], xb[l]);
        }
    }
    acc
}

/// [`sum4`] continued from lanes `acc` (of a prefix whose length is a multiple of 4).
#[inline(always)]
fn sum4_from(mut acc: [f64; 4], a: &[f64], b: &[f64], term: impl Fn(f64, f64) -> f64) -> f64 {
    let n = a.len().min(b.len());
    let (ca, cb) = (a[..n].chunks_exact(4), b[..n].chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(&x, &y)| term(x, y))
        .sum();
    for (xa, xb) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += term(xa[l], xb[l]);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// ||a - b||^2 (the pre-image sums call this for every plane member at every fixed-point step).
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    sum4(a, b, |x, y| (x - y) * (x - y))
}

/// f64 dot product (k^2 / 2 terms in the Cholesky solves per new basis vector, plane and
/// pre-image).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    sum4(a, b, |x, y| x * y)
}

/// Rows per block of the triangular solves (a multiple of 4, see [`forward_solve`]).
const SOLVE_BLOCK: usize = 256;
/// Below this many rows the solves stay on the calling thread (the working-set QP's small
/// factors); above it the work outside the diagonal blocks runs in parallel. Either way the
/// bits are those of the plain serial solve.
const PARALLEL_SOLVE_ROWS: usize = 1024;

/// Solves L x = b for the row-stored lower-triangular L (only the first len(L) entries of b).
///
/// By blocks of [`SOLVE_BLOCK`] rows: each row's dot with the entries solved before its
/// block is computed in parallel (the four lanes of [`sum4`], the block start being a multiple
/// of 4), then continued serially inside the block, so every x_i has the bits of
/// `(b_i - dot(L_i[..i], x[..i])) / L_ii` at any thread count. k^2 / 2 terms per new basis
/// vector and plane were a serial part of every CPSP iteration.
pub(crate) fn forward_solve(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let k = chol.len();
    let mut x: Vec<f64> = Vec::with_capacity(k);
    let mut i0 = 0;
    while i0 < k {
        let i1 = (i0 + SOLVE_BLOCK).min(k);
        let solved = &x[..i0];
        let prefix = |i: usize| lanes4(&chol[i][..i0], solved, |p, q| p * q);
        let partial: Vec<[f64; 4]> = if k >= PARALLEL_SOLVE_ROWS && i0 > 0 {
            (i0..i1).into_par_iter().map(prefix).collect()
        } else {
            (i0..i1).map(prefix).collect()
        };
        for (i, acc) in (i0..i1).zip(partial) {
            let row = &chol[i];
            let s = b[i] - sum4_from(acc, &row[i0..i], &x[i0..i], |p, q| p * q);
            x.push(s / row[i]);
        }
        i0 = i1;
    }
    x
}

/// Solves L^T x = b.
///
/// By blocks of [`SOLVE_BLOCK`] rows from the bottom: a block is solved serially, then its
/// updates of every entry above it run in parallel over segments of those entries. Each entry
/// still receives its subtractions in the serial order (descending row), so the bits are the
/// plain column-sweep's at any thread count.
pub(crate) fn backward_solve(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let k = chol.len();
    let mut x = b[..k].to_vec();
    let mut j1 = k;
    while j1 > 0 {
        let j0 = j1.saturating_sub(SOLVE_BLOCK);
        for i in (j0..j1).rev() {
            x[i] /= chol[i][i];
            let xi = x[i];
            for (xj, l) in x[j0..i].iter_mut().zip(&chol[i][j0..i]) {
                *xj -= l * xi;
            }
        }
        let (above, block) = x.split_at_mut(j0);
        let update = |(segment, xs): (usize, &mut [f64])| {
            let base = segment * SOLVE_BLOCK;
            for i in (j0..j1).rev() {
                let xi = block[i - j0];
                for (xj, l) in xs.iter_mut().zip(&chol[i][base..]) {
                    *xj -= l * xi;
                }
            }
        };
        if k >= PARALLEL_SOLVE_ROWS {
            above
                .par_chunks_mut(SOLVE_BLOCK)
                .enumerate()
                .for_each(update);
        } else {
            above.chunks_mut(SOLVE_BLOCK).enumerate().for_each(update);
        }
        j1 = j0;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::hash::SplitMix64;

    fn problem_data(n: usize, d: usize) -> (Array2<f64>, Vec<f64>) {
        let mut rng = SplitMix64::new(5);
        let mut uniform = || rng.below(1 << 30) as f64 / (1u64 << 30) as f64;
        let x = Array2::from_shape_fn((n, d), |_| 3.0 * uniform() - 1.0);
        let y = (0..n)
            .map(|i| {
                if x[[i, 0]] + x[[i, 1]] > 0.9 {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect();
        (x, y)
    }

    /// The plain serial solves the blocked ones replace (row dot with `dot`, column sweep).
    fn forward_reference(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
        let mut x = Vec::with_capacity(chol.len());
        for (i, row) in chol.iter().enumerate() {
            let s = b[i] - dot(&row[..i], &x[..i]);
            x.push(s / row[i]);
        }
        x
    }

    fn backward_reference(chol: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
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

    /// The blocked, parallel triangular solves give the serial solves' bits, on 1 and 2
    /// threads, for sizes below and above the parallel threshold and off block boundaries.
    #[test]
    fn blocked_solves_give_the_serial_bits_at_any_thread_count() {
        let mut rng = SplitMix64::new(9);
        let mut uniform = || rng.below(1 << 30) as f64 / (1u64 << 30) as f64;
        for k in [1, 5, 255, 256, 257, 700, PARALLEL_SOLVE_ROWS + 77] {
            let chol: Vec<Vec<f64>> = (0..k)
                .map(|i| {
                    let mut row: Vec<f64> = (0..i).map(|_| 0.2 * (uniform() - 0.5)).collect();
                    row.push(0.5 + uniform());
                    row
                })
                .collect();
            let b: Vec<f64> = (0..k).map(|_| uniform() - 0.5).collect();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let (fwd, bwd) = (forward_reference(&chol, &b), backward_reference(&chol, &b));
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let (f, g) = pool.install(|| (forward_solve(&chol, &b), backward_solve(&chol, &b)));
                assert_eq!(bits(&f), bits(&fwd), "forward, k {k}, {threads} threads");
                assert_eq!(bits(&g), bits(&bwd), "backward, k {k}, {threads} threads");
            }
        }
    }

    /// Plane products deferred to one pass ([`Basis::plane_products`]) are the bits `push`
    /// computes for the planes it is given, for cached and recomputed rows alike.
    #[test]
    fn deferred_plane_products_match_push() {
        let (x, y) = problem_data(4500, 6);
        let y = ndarray::Array1::from(y);
        let problem = Problem::new(x.view(), y.view(), 0.6);
        let mut rng = SplitMix64::new(4);
        let planes: Vec<Vec<u64>> = (0..3)
            .map(|p| {
                (0..4500usize.div_ceil(64))
                    .map(|_| rng.next_u64() >> p)
                    .collect()
            })
            .collect();
        let plane_refs: Vec<&[u64]> = planes.iter().map(|p| p.as_slice()).collect();
        // Capacity 4: the first rows are cached, the later ones recomputed.
        let mut basis = Basis::new(&problem, 4);
        let mut pushed = Vec::new();
        for i in (0..4500).step_by(450) {
            if let Some((_, products)) = basis.push(&problem, problem.row(i), &plane_refs) {
                pushed.push(products);
            }
        }
        assert!(basis.len() > 4 && basis.cached_rows == 4);
        let deferred = basis.plane_products(&problem, 0..basis.len(), &plane_refs);
        for (p, row_products) in deferred.iter().enumerate() {
            for (j, &value) in row_products.iter().enumerate() {
                assert_eq!(
                    value.to_bits(),
                    pushed[j][p].to_bits(),
                    "plane {p}, row {j}"
                );
            }
        }
    }

    /// exp_f32 against f64 exp over the kernel's range: relative error below 2e-7 where the
    /// value is a normal f32, 0 below e^-87, exactly 1 at 0.
    #[test]
    fn exp_f32_is_accurate_on_the_kernel_range() {
        assert_eq!(exp_f32(0.0), 1.0);
        assert_eq!(exp_f32(-100.0), 0.0);
        assert_eq!(exp_f32(f32::NEG_INFINITY), 0.0);
        let mut worst = 0.0f64;
        for i in 0..=870_000 {
            let x = -(i as f32) * 1e-4;
            let exact = (x as f64).exp();
            let got = exp_f32(x) as f64;
            if x > -87.0 {
                worst = worst.max((got - exact).abs() / exact);
            } else {
                assert_eq!(got, 0.0);
            }
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    /// The one-row path (plain dots) gives the rows the GEMM path gives, to f32 rounding.
    #[test]
    fn single_kernel_rows_match_the_gemm_block() {
        let (x, y) = problem_data(3000, 9);
        let y = ndarray::Array1::from(y);
        let problem = Problem::new(x.view(), y.view(), 0.7);
        let mut basis = Basis::new(&problem, 0);
        for i in [3, 900, 2500, 17] {
            assert!(basis.push(&problem, problem.row(i), &[]).is_some());
        }
        let cols = (100, 2100);
        let gemm = basis.kernel_block(&problem, (0, 4), cols);
        for r in 0..4 {
            let row = basis.kernel_block(&problem, (r, r + 1), cols);
            assert_eq!(row.len(), 2000);
            for (a, b) in row.iter().zip(&gemm[r * 2000..(r + 1) * 2000]) {
                assert!((a - b).abs() <= 1e-5, "row {r}: {a} vs {b}");
            }
        }
        // The diagonal: K(b, b) = 1 for the basis point that is column 900 - 100.
        assert!((basis.kernel_block(&problem, (1, 2), cols)[800] - 1.0).abs() < 1e-5);
    }

    /// The fused pass: f at the expansion and the products of the plane cut between a given f
    /// and it agree with the same sums done term by term in f64 on exact kernel values, and the
    /// plane is the one the caller recomputes with `cut_between`.
    #[test]
    fn pass_between_gives_the_cut_plane_products() {
        let (x, y) = problem_data(5000, 7);
        let y = ndarray::Array1::from(y);
        let problem = Problem::new(x.view(), y.view(), 0.6);
        // Some rows cached, the rest recomputed in the pass.
        let mut basis = Basis::new(&problem, 6);
        for i in (0..5000).step_by(401) {
            basis.push(&problem, problem.row(i), &[]);
        }
        let k = basis.len();
        assert!(k > 6 && basis.cached_rows == 6);
        let weights: Vec<f64> = (0..k).map(|j| 0.4 * (j as f64 - 5.0)).collect();
        let best_f: Vec<f64> = (0..5000)
            .map(|i| ((i * 37) % 11) as f64 * 0.3 - 1.5)
            .collect();
        let (bias, mu) = (0.2, 0.3);
        let pass = basis.pass_between(&problem, &weights, bias, &best_f, mu);
        let d = problem.d;
        let mut products = vec![0.0; k];
        let mut members = 0;
        for (i, &best) in best_f.iter().enumerate() {
            let kx: Vec<f64> = (0..k)
                .map(|j| problem.exact_kernel(basis.point(j, d), problem.row(i)))
                .collect();
            let f = bias + dot(&weights, &kx);
            assert!((pass.f[i] - f).abs() <= 1e-4 * (1.0 + f.abs()), "f at {i}");
            if problem.y[i] * cut_between(best, pass.f[i], mu) < 1.0 {
                members += 1;
                for (p, kv) in products.iter_mut().zip(&kx) {
                    *p += problem.y[i] * kv / 5000.0;
                }
            }
        }
        assert!(members > 100 && members < 4900, "{members} members");
        for (a, b) in pass.products.iter().zip(&products) {
            assert!((a - b).abs() <= 1e-5, "{a} vs {b}");
        }
    }

    /// The AVX2 build of a sweep chunk computes the same bits as the portable one (no FMA,
    /// the same operations in the same order), for f and both kinds of plane products.
    #[test]
    fn avx2_sweep_gives_the_portable_bits() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::arch::is_x86_feature_detected!("avx2") {
                return;
            }
            let (x, y) = problem_data(2500, 6);
            let y = ndarray::Array1::from(y);
            let problem = Problem::new(x.view(), y.view(), 0.5);
            // Cache 5 rows, recompute the other 6.
            let mut basis = Basis::new(&problem, 5);
            for i in (0..2500).step_by(227) {
                basis.push(&problem, problem.row(i), &[]);
            }
            let k = basis.len();
            assert!(k > 5 && basis.cached_rows == 5);
            let weights: Vec<f64> = (0..k).map(|j| 0.3 * j as f64 - 1.1).collect();
            let best_f: Vec<f64> = (0..2500).map(|i| (i % 7) as f64 * 0.4 - 1.0).collect();
            for &(s, e) in &problem.chunks {
                let chunk = problem.chunks.iter().position(|c| c.0 == s).unwrap();
                let block = basis.kernel_block(&problem, (basis.cached_rows, k), (s, e));
                let sweep = SweepChunk {
                    cached: &basis.cache[chunk],
                    capacity: basis.cache_capacity_rows,
                    cached_rows: basis.cached_rows,
                    block: &block,
                    k,
                    s,
                    e,
                };
                for (expansion, plane) in [
                    ((weights.as_slice(), 0.25), PlaneRule::OwnViolators),
                    (
                        (weights.as_slice(), 0.0),
                        PlaneRule::Between {
                            best_f: &best_f,
                            mu: 0.1,
                        },
                    ),
                ] {
                    let portable = sweep.run(&problem, expansion, plane);
                    // SAFETY: AVX2 is available (checked above).
                    let avx2 = unsafe { sweep.run_avx2(&problem, expansion, plane) };
                    let to_bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(to_bits(&portable.0), to_bits(&avx2.0));
                    assert_eq!(to_bits(&portable.1), to_bits(&avx2.1));
                    assert!(portable.0.len() + portable.1.len() > 0);
                }
            }
        }
    }
}
