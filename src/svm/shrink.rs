//! Shrinking for CPSP (SVM-light's and LIBSVM's heuristic, on the 1-slack problem): points that
//! stayed well outside the margin for a while are left out of the sweeps over K(B, X), the
//! cache is compacted to the points left in, and before training stops every left-out point
//! is evaluated at the answer and the gap is checked on the whole training set.
//!
//! Why it is safe: any subset of margin violators gives a valid 1-slack constraint, so the
//! working set's dual stays a lower bound however the planes were cut; a left-out point only
//! makes the tracked primal too low (its hinge is taken as 0), and the final check replaces the
//! tracked primal by the true one. If the true gap is above epsilon, the left-out points that
//! came back near the margin (y f < [`SHRINK_MARGIN`]) are put back (their kernel columns
//! computed into the cache) and the iterations go on; a stop is accepted only with the gap
//! on every point within epsilon (or at the iteration limit, with the true gap reported).
//!
//! Why it pays: on the default plan's 190 k training pairs, 85 % of the points end with
//! y f > 2, and the sweep streams |B| x n cached values every iteration (BENCHMARKS.md).
//!
//! Indices: planes' bits, f and the best point's f are in the active points' order (ascending
//! indices into the full set); a plane's members that were left out after it was cut are kept
//! as full-set indices with their points ([`Outside`]) and enter its products with new basis
//! vectors through their own kernel rows.

use rayon::prelude::*;

use super::cpsp::{hash_bits, Plane};
use super::kernel::{set_bits, Basis, Problem};

/// A point is a candidate once y f > this at both the working-set solution and the best point...
pub(super) const SHRINK_MARGIN: f64 = 2.0;
/// ... for this many consecutive iterations.
pub(super) const SHRINK_AFTER: u16 = 5;
/// Compact when the candidates are at least this fraction of the active points (a compaction
/// reads the cache once, about one sweep).
const SHRINK_BATCH: f64 = 0.1;
/// Nor for fewer candidates than this (small problems are not worth it).
const SHRINK_MIN_POINTS: usize = 4096;
/// Nor when fewer points than this would stay in the sweeps: a plane needs points to cut
/// (on data this well separated the final check decides anyway).
const SHRINK_MIN_KEPT: usize = 1024;

/// Which points the sweeps cover.
pub(super) struct ActiveSet {
    /// Ascending indices into the full training set.
    indices: Vec<usize>,
    /// Those points as a problem of their own; `None` while every point is active.
    problem: Option<Problem<'static>>,
    /// Consecutive iterations each active point spent beyond [`SHRINK_MARGIN`].
    calm: Vec<u16>,
    enabled: bool,
    /// [`SHRINK_MIN_POINTS`] and [`SHRINK_MIN_KEPT`] (lowered by the tests).
    min_points: usize,
    min_kept: usize,
    /// Times the active set was narrowed.
    pub(super) compactions: usize,
    /// Times points were put back because the check at a stop found the gap above epsilon.
    pub(super) restores: usize,
}

impl ActiveSet {
    pub(super) fn new(n: usize, enabled: bool) -> Self {
        Self {
            indices: (0..n).collect(),
            problem: None,
            calm: vec![0; n],
            enabled,
            min_points: SHRINK_MIN_POINTS,
            min_kept: SHRINK_MIN_KEPT,
            compactions: 0,
            restores: 0,
        }
    }

    /// The problem the sweeps run on.
    pub(super) fn problem<'a>(&'a self, full: &'a Problem<'static>) -> &'a Problem<'static> {
        self.problem.as_ref().unwrap_or(full)
    }

    /// Points left out of the sweeps now.
    pub(super) fn left_out(&self, full: &Problem) -> usize {
        full.n - self.indices.len()
    }

    /// Counts, per active point, the consecutive iterations with y f > [`SHRINK_MARGIN`] at both
    /// the working-set solution (`f`) and the best point (`best_f`).
    pub(super) fn observe(&mut self, full: &Problem, f: &[f64], best_f: &[f64]) {
        if !self.enabled {
            return;
        }
        let y = match &self.problem {
            Some(problem) => &problem.y,
            None => &full.y,
        };
        for (((c, &yi), &fi), &bi) in self.calm.iter_mut().zip(y).zip(f).zip(best_f) {
            if yi * fi > SHRINK_MARGIN && yi * bi > SHRINK_MARGIN {
                *c = c.saturating_add(1);
            } else {
                *c = 0;
            }
        }
    }

    /// Leaves out the points calm for [`SHRINK_AFTER`] iterations if there are enough of them:
    /// a new active problem, the cache narrowed to it in place, planes and the best point's f
    /// remapped. Returns whether it did.
    pub(super) fn maybe_shrink(
        &mut self,
        full: &Problem<'static>,
        basis: &mut Basis,
        planes: &mut [Plane],
        best_f: &mut Vec<f64>,
    ) -> bool {
        if !self.enabled {
            return false;
        }
        let candidates = self.calm.iter().filter(|&&c| c >= SHRINK_AFTER).count();
        if candidates < self.min_points
            || (candidates as f64) < SHRINK_BATCH * self.indices.len() as f64
            || self.indices.len() - candidates < self.min_kept
        {
            return false;
        }
        let keep: Vec<bool> = self.calm.iter().map(|&c| c < SHRINK_AFTER).collect();
        let kept: Vec<usize> = (0..keep.len()).filter(|&a| keep[a]).collect();
        let indices: Vec<usize> = kept.iter().map(|&a| self.indices[a]).collect();
        let problem = full.subset(&indices);
        basis.compact(self.problem(full), &kept);
        // New position of every old active position (None: left out).
        let mut position = vec![None; keep.len()];
        for (new, &old) in kept.iter().enumerate() {
            position[old] = Some(new);
        }
        let old_n = keep.len();
        let old_indices = &self.indices;
        planes.par_iter_mut().for_each(|plane| {
            let mut bits = vec![0u64; indices.len().div_ceil(64)];
            let mut outside = Vec::new();
            for old in set_bits(&plane.bits, 0, old_n) {
                match position[old] {
                    Some(new) => bits[new / 64] |= 1 << (new % 64),
                    None => outside.push(old_indices[old]),
                }
            }
            if !outside.is_empty() {
                outside.extend_from_slice(&plane.outside.indices);
                outside.sort_unstable();
                plane.outside.set(full, outside);
            }
            plane.hash = hash_bits(&bits);
            plane.bits = bits;
        });
        *best_f = kept.iter().map(|&a| best_f[a]).collect();
        self.calm = kept.iter().map(|&a| self.calm[a]).collect();
        self.indices = indices;
        self.problem = Some(problem);
        self.compactions += 1;
        true
    }

    /// The full-set indices of the points left out, ascending.
    pub(super) fn left_out_indices(&self, n: usize) -> Vec<usize> {
        let mut out = Vec::with_capacity(n - self.indices.len());
        let mut next = self.indices.iter().peekable();
        for i in 0..n {
            if next.peek() == Some(&&i) {
                next.next();
            } else {
                out.push(i);
            }
        }
        out
    }

    /// Puts the left-out points `back` (full-set indices, ascending, with f at the best point)
    /// into the sweeps: their cache columns are computed, planes get those outside members
    /// back as bits, the best point's f gains their values.
    pub(super) fn put_back(
        &mut self,
        full: &Problem<'static>,
        basis: &mut Basis,
        planes: &mut [Plane],
        best_f: &mut Vec<f64>,
        back: &[(usize, f64)],
        capacity: impl Fn(usize) -> usize,
    ) {
        // Merge the two ascending lists; `origin` is the old active position or None.
        let total = self.indices.len() + back.len();
        let mut indices = Vec::with_capacity(total);
        let mut origin = Vec::with_capacity(total);
        let mut f = Vec::with_capacity(total);
        let mut calm = Vec::with_capacity(total);
        let (mut a, mut b) = (0, 0);
        while a < self.indices.len() || b < back.len() {
            let take_old =
                b == back.len() || (a < self.indices.len() && self.indices[a] < back[b].0);
            if take_old {
                indices.push(self.indices[a]);
                origin.push(Some(a));
                f.push(best_f[a]);
                calm.push(self.calm[a]);
                a += 1;
            } else {
                indices.push(back[b].0);
                origin.push(None);
                f.push(back[b].1);
                calm.push(0);
                b += 1;
            }
        }
        let problem = (indices.len() < full.n).then(|| full.subset(&indices));
        let new = problem.as_ref().unwrap_or(full);
        basis.remap(self.problem(full), new, &origin, capacity(indices.len()));
        // New position of every old active position, and of every returning point.
        let mut position = vec![0usize; self.indices.len()];
        let mut returning = std::collections::HashMap::with_capacity(back.len());
        for (new, o) in origin.iter().enumerate() {
            match o {
                Some(old) => position[*old] = new,
                None => {
                    returning.insert(indices[new], new);
                }
            }
        }
        let old_n = self.indices.len();
        planes.par_iter_mut().for_each(|plane| {
            let mut bits = vec![0u64; indices.len().div_ceil(64)];
            let mut set = |p: usize| bits[p / 64] |= 1 << (p % 64);
            for old in set_bits(&plane.bits, 0, old_n) {
                set(position[old]);
            }
            let before = plane.outside.indices.len();
            let staying: Vec<usize> = plane
                .outside
                .indices
                .iter()
                .copied()
                .filter(|i| match returning.get(i) {
                    Some(&p) => {
                        set(p);
                        false
                    }
                    None => true,
                })
                .collect();
            if staying.len() < before {
                plane.outside.set(full, staying);
            }
            plane.hash = hash_bits(&bits);
            plane.bits = bits;
        });
        *best_f = f;
        self.calm = calm;
        self.indices = indices;
        self.problem = problem;
        self.restores += 1;
    }
}

/// A plane's members that shrinking left out after the plane was cut: their full-set indices
/// (ascending) and the points themselves, whose kernel rows give the plane's products with
/// new basis vectors (the active members' come from the cached rows).
#[derive(Default)]
pub(super) struct Outside {
    pub(super) indices: Vec<usize>,
    points: Option<Problem<'static>>,
}

impl Outside {
    pub(super) fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Sets the members (ascending full-set indices) and their points.
    fn set(&mut self, full: &Problem<'static>, indices: Vec<usize>) {
        self.points = (!indices.is_empty()).then(|| full.subset(&indices));
        self.indices = indices;
    }

    /// (1/n) sum over the members of y_i K(b_j, x_i): their part of the plane's product with
    /// basis vector j.
    pub(super) fn product(&self, basis: &Basis, j: usize) -> f64 {
        self.points.as_ref().map_or(0.0, |points| {
            basis.labelled_row_sum(points, j) * points.inv_n
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::hash::SplitMix64;

    /// n points in d dimensions, labels by the first coordinate's sign.
    fn data(n: usize, d: usize, seed: u64) -> (ndarray::Array2<f64>, ndarray::Array1<f64>) {
        let mut rng = SplitMix64::new(seed);
        let x = ndarray::Array2::from_shape_fn((n, d), |_| {
            rng.below(1 << 30) as f64 / (1u64 << 30) as f64 * 2.0 - 1.0
        });
        let y = x.column(0).mapv(|v| if v > 0.0 { 1.0 } else { -1.0 });
        (x, y)
    }

    /// A plane's members as full-set indices, ascending: active ones by its bits, and the
    /// left-out ones.
    fn all_members(plane: &Plane, active: &ActiveSet) -> Vec<usize> {
        let mut all: Vec<usize> = set_bits(&plane.bits, 0, active.indices.len())
            .map(|a| active.indices[a])
            .chain(plane.outside.indices.iter().copied())
            .collect();
        all.sort_unstable();
        all
    }

    /// Every cached value of the active problem's column a, row j, as bits.
    fn cache_bits(basis: &Basis, problem: &Problem) -> Vec<Vec<u32>> {
        let rows = basis.cached_rows;
        let mut columns = vec![Vec::with_capacity(rows); problem.n];
        for j in 0..rows {
            let row = basis.full_row(problem, j);
            for (a, v) in row.iter().enumerate() {
                columns[a].push(v.to_bits());
            }
        }
        columns
    }

    /// Shrinking and putting back keep every plane's members (bits + outside), every carried
    /// cache value (bit for bit) and the best point's f attached to the right points, for
    /// active sets whose last tile is narrower than the source's, a whole number of tiles,
    /// and several chunks; returning points get the kernel values (within f32 rounding).
    #[test]
    fn shrinking_and_putting_back_keep_points_planes_and_cache_together() {
        let (n, d) = (5000, 5);
        let (x, y) = data(n, d, 3);
        let full = Problem::new(x.view(), y.view(), 0.8).into_owned();
        // 8 basis rows, 6 cached: the put-back (room for 9) also fills the rows the cache had
        // no room for.
        let mut basis = Basis::new(&full, 6);
        for i in (0..n).step_by(700) {
            basis.push(&full, full.row(i), &[]);
        }
        assert_eq!((basis.len(), basis.cached_rows), (8, 6));
        let original = cache_bits(&basis, &full);
        let mut rng = SplitMix64::new(5);
        let members: Vec<Vec<usize>> = (0..3)
            .map(|p| (0..n).filter(|_| rng.below(3 + p) == 0).collect())
            .collect();
        let mut planes: Vec<Plane> = members
            .iter()
            .map(|m| {
                let mut bits = vec![0u64; n.div_ceil(64)];
                for &i in m {
                    bits[i / 64] |= 1 << (i % 64);
                }
                Plane {
                    hash: hash_bits(&bits),
                    bits,
                    offset: 0.0,
                    bias_component: 0.0,
                    whitened: Vec::new(),
                    last_active: 0,
                    outside: Outside::default(),
                }
            })
            .collect();
        let mut best_f: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut active = ActiveSet::new(n, true);
        (active.min_points, active.min_kept) = (1, 1);
        // Three rounds of leaving points out: a partial last tile, then exact tiles.
        for (round, keep_every) in [3usize, 2, 5].into_iter().enumerate() {
            let m = active.indices.len();
            active.calm = (0..m)
                .map(|a| {
                    if a % keep_every == 0 || a < 100 {
                        0
                    } else {
                        SHRINK_AFTER
                    }
                })
                .collect();
            if round == 1 {
                // Make the active count a multiple of the tile width.
                let kept = active.calm.iter().filter(|&&c| c == 0).count();
                let extra = kept.next_multiple_of(64) - kept;
                for c in active.calm.iter_mut().filter(|c| **c > 0).take(extra) {
                    *c = 0;
                }
            }
            assert!(active.maybe_shrink(&full, &mut basis, &mut planes, &mut best_f));
            let problem = active.problem(&full);
            assert_eq!(problem.n, active.indices.len());
            if round == 1 {
                assert_eq!(problem.n % 64, 0);
            }
            let now = cache_bits(&basis, problem);
            for (a, &i) in active.indices.iter().enumerate() {
                assert_eq!(now[a], original[i], "round {round}, point {i}");
                assert_eq!(best_f[a], i as f64);
                assert_eq!(problem.row(a), full.row(i));
            }
            for (plane, m) in planes.iter().zip(&members) {
                assert_eq!(&all_members(plane, &active), m);
                assert_eq!(plane.hash, hash_bits(&plane.bits));
            }
        }
        assert_eq!(active.compactions, 3);
        // Put back every other left-out point, with f values to carry.
        let back: Vec<(usize, f64)> = active
            .left_out_indices(n)
            .into_iter()
            .step_by(2)
            .map(|i| (i, i as f64))
            .collect();
        let before = active.indices.len();
        active.put_back(&full, &mut basis, &mut planes, &mut best_f, &back, |_| 9);
        let problem = active.problem(&full);
        assert_eq!(active.indices.len(), before + back.len());
        assert!(active.indices.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(basis.cached_rows, basis.len());
        let now = cache_bits(&basis, problem);
        for (a, &i) in active.indices.iter().enumerate() {
            assert_eq!(best_f[a], i as f64);
            if back.binary_search_by_key(&i, |b| b.0).is_err() {
                assert_eq!(now[a][..original[i].len()], original[i][..], "point {i}");
            }
            for (j, &bits) in now[a].iter().enumerate() {
                let exact = full.exact_kernel(basis.point(j, d), full.row(i));
                assert!(
                    (f32::from_bits(bits) as f64 - exact).abs() < 1e-5,
                    "point {i}"
                );
            }
        }
        for (plane, m) in planes.iter().zip(&members) {
            assert_eq!(&all_members(plane, &active), m);
            assert!(plane
                .outside
                .indices
                .iter()
                .all(|i| active.indices.binary_search(i).is_err()));
            // The left-out members' products are their kernel rows' (f32 values, f64 sums).
            if !plane.outside.is_empty() {
                let exact: f64 = plane
                    .outside
                    .indices
                    .iter()
                    .map(|&i| full.y[i] * full.exact_kernel(full.row(i), basis.point(0, d)))
                    .sum::<f64>()
                    * full.inv_n;
                let got = plane.outside.product(&basis, 0);
                assert!((got - exact).abs() < 1e-6, "{got} vs {exact}");
            }
        }
    }
}
