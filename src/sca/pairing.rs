//! Pair enumeration: every configuration of one arm against every configuration of the
//! other, decided without visiting the pairs that cannot be kept.
//!
//! A pair can only be kept if some point of one arm lies within the labeler's reach
//! (b+) of some point of the other. The second arm's points go into a uniform grid of
//! cells of half that reach; each point of a first-arm configuration looks up the cells
//! around it, marks the second-arm configurations with a point within reach in a bitset,
//! and only those are labelled. The work grows with the number of candidate pairs, not
//! with N_a x N_b. Brute force labels every pair with the same kernel and gives the same
//! output, in the same order (first arm's configuration, then second arm's, ascending).
//!
//! Before pairing, an arm's configurations with identical collision points (as the f32
//! features the dataset stores) can be collapsed into one ([`ArmConfigs::collapse`]): on
//! the iiwa, (q1 + 180, -q2), (q3 + 180, -q4) and (q5 + 180, -q6) place every point
//! alike, and a grid whose step divides 180 holds both partners, so most configuration
//! pairs would repeat a feature row that is already labelled.
//!
//! Under mesh truth ([`GridMeshTruth`]) a row's label comes from the collision geometry
//! of every configuration pair it stands for: the partners that share sphere centres do
//! not share meshes (a link turned half a revolution about its axis is another shape),
//! so the row takes the smallest mesh distance over its members' pairs. A feature row
//! is collided when any configuration pair behind it is.

use rayon::prelude::*;

use super::grid::ArmGrid;
use super::label::{BoundaryLabel, PairLabeler};
use super::mesh_label::{MeshLabeler, MeshScratch};
use crate::kinematics::ArmState;
use crate::util::hash::feature_bits;

/// The accepted configurations of one arm with their collision points, computed once.
#[derive(Debug, Clone)]
pub struct ArmConfigs {
    /// Grid index of every accepted configuration, ascending.
    pub grid_index: Vec<u64>,
    /// Points per configuration.
    pub points: usize,
    /// Per configuration `[x_0..x_m, y_0..y_m, z_0..z_m]` (f64, for labels).
    pub soa: Vec<f64>,
    /// Per configuration `[x_0, y_0, z_0, x_1, ...]` (f32, the dataset features).
    pub features: Vec<f32>,
    /// Per configuration the joint values (f32), when requested.
    pub joints: Option<Vec<f32>>,
    pub dof: usize,
    /// Per configuration the number of accepted grid configurations it stands for (1
    /// until collapsed).
    pub multiplicity: Vec<u64>,
    /// After [`ArmConfigs::collapse`] with joints kept: every accepted grid
    /// configuration as (its grid index, its representative's grid index), ascending.
    pub equivalents: Option<Vec<[u64; 2]>>,
}

impl ArmConfigs {
    /// Walks the grid once, keeping the configurations that pass the arm's filters.
    pub fn from_grid(grid: &ArmGrid<'_>, keep_joints: bool) -> Self {
        const CHUNK: u64 = 8192;
        let m = grid.arm.arm.point_count();
        let dof = grid.grid.dof();
        let n = grid.grid.len();
        let parts: Vec<ArmConfigs> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut part = ArmConfigs::empty(m, dof, keep_joints);
                grid.walk(c * CHUNK..((c + 1) * CHUNK).min(n), |i, q, state| {
                    if grid.arm.accepts(&state.end_effector()) {
                        part.push(i, q, &state.points);
                    }
                });
                part
            })
            .collect();
        let mut all = ArmConfigs::empty(m, dof, keep_joints);
        for p in parts {
            all.extend(p);
        }
        all
    }

    pub fn empty(points: usize, dof: usize, keep_joints: bool) -> Self {
        ArmConfigs {
            grid_index: Vec::new(),
            points,
            soa: Vec::new(),
            features: Vec::new(),
            joints: keep_joints.then(Vec::new),
            dof,
            multiplicity: Vec::new(),
            equivalents: None,
        }
    }

    /// One configuration per distinct set of collision points: the first in grid order
    /// represents the others and counts them in its multiplicity. Points are compared as
    /// the f32 features the dataset stores (the symmetric partners differ by rounding,
    /// about 1e-16 m, far below the 0.1 m radii), so two distinct rows never share a
    /// feature vector. With joints kept, the representative of every configuration is
    /// recorded in `equivalents`.
    pub fn collapse(self) -> ArmConfigs {
        let mut out = ArmConfigs::empty(self.points, self.dof, self.joints.is_some());
        let mut first_of: std::collections::HashMap<Vec<u32>, usize> =
            std::collections::HashMap::with_capacity(self.len());
        let mut equivalents = Vec::with_capacity(self.len());
        let width = 3 * self.points;
        for c in 0..self.len() {
            let key = self
                .features_of(c)
                .iter()
                .map(|&v| feature_bits(v))
                .collect();
            let next = out.len();
            let d = *first_of.entry(key).or_insert(next);
            if d == next {
                out.grid_index.push(self.grid_index[c]);
                out.soa.extend_from_slice(self.soa_of(c));
                out.features.extend_from_slice(self.features_of(c));
                if let (Some(dst), Some(q)) = (&mut out.joints, self.joints_of(c)) {
                    dst.extend_from_slice(q);
                }
                out.multiplicity.push(0);
            }
            out.multiplicity[d] += self.multiplicity[c];
            equivalents.push([self.grid_index[c], out.grid_index[d]]);
        }
        debug_assert_eq!(out.features.len(), out.len() * width);
        out.equivalents = self.joints.is_some().then_some(equivalents);
        out
    }

    /// Appends one configuration.
    pub fn push(&mut self, index: u64, q: &[f64], points: &[nalgebra::Point3<f64>]) {
        self.grid_index.push(index);
        for axis in 0..3 {
            self.soa.extend(points.iter().map(|p| p[axis]));
        }
        for p in points {
            self.features.extend([p.x as f32, p.y as f32, p.z as f32]);
        }
        if let Some(j) = &mut self.joints {
            j.extend(q.iter().map(|&v| v as f32));
        }
        self.multiplicity.push(1);
    }

    fn extend(&mut self, other: ArmConfigs) {
        self.grid_index.extend(other.grid_index);
        self.soa.extend(other.soa);
        self.features.extend(other.features);
        if let (Some(a), Some(b)) = (&mut self.joints, other.joints) {
            a.extend(b);
        }
        self.multiplicity.extend(other.multiplicity);
    }

    pub fn len(&self) -> usize {
        self.grid_index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grid_index.is_empty()
    }

    #[inline]
    pub fn soa_of(&self, c: usize) -> &[f64] {
        &self.soa[c * 3 * self.points..(c + 1) * 3 * self.points]
    }

    #[inline]
    pub fn features_of(&self, c: usize) -> &[f32] {
        &self.features[c * 3 * self.points..(c + 1) * 3 * self.points]
    }

    pub fn joints_of(&self, c: usize) -> Option<&[f32]> {
        self.joints
            .as_ref()
            .map(|j| &j[c * self.dof..(c + 1) * self.dof])
    }
}

/// A kept pair: indices into the two arms' [`ArmConfigs`], and its label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeptPair {
    pub first: u32,
    pub second: u32,
    pub label: BoundaryLabel,
}

/// What one block of first-arm configurations produced.
#[derive(Debug, Clone, Default)]
pub struct BlockResult {
    /// Kept pairs in ascending (first, second) order.
    pub kept: Vec<KeptPair>,
    /// Pairs whose label was computed.
    pub examined: u64,
    /// Kept pairs per label before any subsampling filter (collided, boundary).
    pub labelled: [u64; 2],
    /// The configuration pairs those stand for (products of the two multiplicities).
    pub labelled_multiplicity: [u64; 2],
}

/// Uniform grid over the second arm's points. Points near the base repeat across
/// configurations (a point that only q1..q4 move takes one position for every value of
/// q5..q7), so each distinct position is stored once as a site with the ascending list
/// of configurations that put a point there: a query tests distances per site, not per
/// configuration (at 30 deg about 30x fewer tests).
#[derive(Debug, Clone)]
pub struct PointIndex {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// Start of each cell's sites (CSR), one more than the cell count.
    start: Vec<u32>,
    sites: Vec<Site>,
    /// The configurations of every site, site after site.
    configs: Vec<u32>,
    reach: f64,
}

#[derive(Debug, Clone, Copy)]
struct Site {
    p: [f64; 3],
    /// This site's range in `configs`.
    configs: [u32; 2],
}

impl PointIndex {
    /// Indexes every point of every configuration of `arm`; cells are `reach / 2` wide so
    /// a query visits at most 5 x 5 x 5 cells and few sites outside the sphere.
    pub fn new(arm: &ArmConfigs, reach: f64) -> Self {
        let m = arm.points;
        let cell = reach / 2.0;
        let point = |c: usize, k: usize| {
            let s = arm.soa_of(c);
            [s[k], s[m + k], s[2 * m + k]]
        };
        // Distinct positions (bitwise) in order of first appearance, with their
        // configurations in ascending order.
        let mut site_of: std::collections::HashMap<[u64; 3], usize> =
            std::collections::HashMap::new();
        let mut positions: Vec<[f64; 3]> = Vec::new();
        let mut members: Vec<Vec<u32>> = Vec::new();
        for c in 0..arm.len() {
            for k in 0..m {
                let p = point(c, k);
                let id = *site_of.entry(p.map(f64::to_bits)).or_insert_with(|| {
                    positions.push(p);
                    members.push(Vec::new());
                    positions.len() - 1
                });
                // Two points of one configuration at the same place count once.
                if members[id].last() != Some(&(c as u32)) {
                    members[id].push(c as u32);
                }
            }
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &positions {
            for axis in 0..3 {
                lo[axis] = lo[axis].min(p[axis]);
                hi[axis] = hi[axis].max(p[axis]);
            }
        }
        if positions.is_empty() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        // Cells of at least `reach / 2`; wider where the points spread so far (a setup
        // typed in mm, bases kilometres apart) that the cell count would outgrow the
        // sites: a query then visits fewer, fuller cells, with the same hits.
        let extent = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let max_cells = (4 * positions.len()).max(1 << 12) as f64;
        let cubes = extent
            .iter()
            .map(|e| (e / cell).floor() + 1.0)
            .product::<f64>();
        let cell = if cubes > max_cells && cubes.is_finite() {
            let widest = extent.iter().copied().fold(0.0, f64::max);
            cell.max(widest / max_cells.cbrt())
        } else if !cubes.is_finite() {
            f64::MAX
        } else {
            cell
        };
        let dims = [0, 1, 2].map(|a| ((extent[a] / cell).floor() as usize).min(1 << 20) + 1);
        let cell_of = |p: [f64; 3]| {
            let i = [0, 1, 2].map(|a| (((p[a] - lo[a]) / cell) as usize).min(dims[a] - 1));
            (i[0] * dims[1] + i[1]) * dims[2] + i[2]
        };
        let ncells = dims[0] * dims[1] * dims[2];
        let mut count = vec![0u32; ncells + 1];
        for p in &positions {
            count[cell_of(*p) + 1] += 1;
        }
        for i in 0..ncells {
            count[i + 1] += count[i];
        }
        let start = count.clone();
        let mut fill = count;
        let mut sites = vec![
            Site {
                p: [0.0; 3],
                configs: [0, 0]
            };
            positions.len()
        ];
        let mut configs = Vec::with_capacity(members.iter().map(Vec::len).sum());
        for (p, list) in positions.iter().zip(&members) {
            let cell = cell_of(*p);
            let from = configs.len() as u32;
            configs.extend_from_slice(list);
            sites[fill[cell] as usize] = Site {
                p: *p,
                configs: [from, configs.len() as u32],
            };
            fill[cell] += 1;
        }
        PointIndex {
            origin: lo,
            cell,
            dims,
            start,
            sites,
            configs,
            reach,
        }
    }

    /// Calls `hit` with the configuration of every indexed point within reach of `p`.
    #[inline]
    pub fn for_each_within(&self, p: [f64; 3], mut hit: impl FnMut(u32)) {
        let r = self.reach;
        let r2 = r * r;
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for a in 0..3 {
            let l = ((p[a] - r - self.origin[a]) / self.cell).floor();
            let h = ((p[a] + r - self.origin[a]) / self.cell).floor();
            if h < 0.0 || l > (self.dims[a] - 1) as f64 {
                return;
            }
            lo[a] = l.max(0.0) as usize;
            hi[a] = (h as usize).min(self.dims[a] - 1);
        }
        // Distance from p to a cell's slab along one axis.
        let gap = |a: usize, i: usize| {
            let c0 = self.origin[a] + i as f64 * self.cell;
            let c1 = c0 + self.cell;
            if p[a] < c0 {
                c0 - p[a]
            } else if p[a] > c1 {
                p[a] - c1
            } else {
                0.0
            }
        };
        for i in lo[0]..=hi[0] {
            let gx = gap(0, i).powi(2);
            for j in lo[1]..=hi[1] {
                let gy = gx + gap(1, j).powi(2);
                if gy > r2 {
                    continue;
                }
                let row = (i * self.dims[1] + j) * self.dims[2];
                for k in lo[2]..=hi[2] {
                    if gy + gap(2, k).powi(2) > r2 {
                        continue;
                    }
                    let cell = row + k;
                    let (s, e) = (self.start[cell] as usize, self.start[cell + 1] as usize);
                    for site in &self.sites[s..e] {
                        let d2 = (site.p[0] - p[0]).powi(2)
                            + (site.p[1] - p[1]).powi(2)
                            + (site.p[2] - p[2]).powi(2);
                        if d2 <= r2 {
                            let [from, to] = site.configs;
                            for &c in &self.configs[from as usize..to as usize] {
                                hit(c);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// How pairs are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PairingMode {
    /// Only candidates from the spatial index are labelled.
    Pruned,
    /// Every pair is labelled.
    BruteForce,
}

/// The grid configurations each of an arm's (collapsed) configurations stands for.
#[derive(Debug, Clone)]
pub struct Members {
    /// Start of each configuration's members in `grid_index` (one more than the
    /// configurations).
    start: Vec<usize>,
    grid_index: Vec<u64>,
}

impl Members {
    /// From the equivalents [`ArmConfigs::collapse`] recorded; `None` when configurations
    /// were collapsed without joints kept (the members were not recorded).
    pub fn of(configs: &ArmConfigs) -> Option<Members> {
        let Some(equivalents) = &configs.equivalents else {
            if configs.multiplicity.iter().any(|m| *m != 1) {
                return None;
            }
            return Some(Members {
                start: (0..=configs.len()).collect(),
                grid_index: configs.grid_index.clone(),
            });
        };
        let owner: Vec<usize> = equivalents
            .iter()
            .map(|[_, rep]| {
                configs
                    .grid_index
                    .binary_search(rep)
                    .expect("a representative is one of the configurations")
            })
            .collect();
        let mut start = vec![0usize; configs.len() + 1];
        for &d in &owner {
            start[d + 1] += 1;
        }
        for d in 0..configs.len() {
            start[d + 1] += start[d];
        }
        let mut fill = start.clone();
        let mut grid_index = vec![0u64; equivalents.len()];
        // Equivalents ascend by grid index, so each configuration's members do too.
        for ([g, _], d) in equivalents.iter().zip(owner) {
            grid_index[fill[d]] = *g;
            fill[d] += 1;
        }
        Some(Members { start, grid_index })
    }

    /// The grid indices configuration `c` stands for, ascending.
    pub fn of_config(&self, c: usize) -> &[u64] {
        &self.grid_index[self.start[c]..self.start[c + 1]]
    }
}

/// Mesh truth on the grid: both arms' grids (to pose any member configuration) and the
/// members of every configuration.
pub struct GridMeshTruth<'a> {
    pub labeler: &'a MeshLabeler,
    grids: [&'a ArmGrid<'a>; 2],
    members: [Members; 2],
}

impl<'a> GridMeshTruth<'a> {
    /// `None` when a collapsed arm did not record its members (joints not kept).
    pub fn new(
        labeler: &'a MeshLabeler,
        grids: [&'a ArmGrid<'a>; 2],
        configs: [&ArmConfigs; 2],
    ) -> Option<Self> {
        Some(GridMeshTruth {
            labeler,
            grids,
            members: [Members::of(configs[0])?, Members::of(configs[1])?],
        })
    }

    fn scratch(&self) -> MeshBlock {
        MeshBlock {
            first: Vec::new(),
            second: self.grids[1].arm.arm.new_state(),
            q: self.grids.map(|g| vec![0.0; g.grid.dof()]),
            scratch: MeshScratch::default(),
        }
    }

    /// Poses every member of first-arm configuration `a`.
    fn pose_first(&self, a: usize, s: &mut MeshBlock) {
        let grid = self.grids[0];
        let members = self.members[0].of_config(a);
        s.first
            .resize_with(members.len(), || grid.arm.arm.new_state());
        for (g, state) in members.iter().zip(&mut s.first) {
            grid.grid.configuration(*g, &mut s.q[0]);
            grid.arm.arm.forward(&s.q[0], state);
        }
    }

    /// The label of the posed first configuration against second-arm configuration `b`:
    /// the smallest mesh distance over all member pairs, stopping at the first contact.
    fn label(&self, b: usize, s: &mut MeshBlock) -> Option<BoundaryLabel> {
        let spec = self.labeler.spec();
        let grid = self.grids[1];
        let mut best: Option<f64> = None;
        for g in self.members[1].of_config(b) {
            grid.grid.configuration(*g, &mut s.q[1]);
            grid.arm.arm.forward(&s.q[1], &mut s.second);
            for first in &s.first {
                // Only a smaller distance can change the row's label; below the band
                // only a contact can.
                let cutoff = match best {
                    None => spec.band[1],
                    Some(d) if d < spec.band[0] => spec.safety,
                    Some(d) => d,
                };
                if let Some(d) =
                    self.labeler
                        .label_distance(first, &s.second, cutoff, &mut s.scratch)
                {
                    best = Some(best.map_or(d, |e| e.min(d)));
                    if d <= spec.safety {
                        return Some(BoundaryLabel::Collided);
                    }
                }
            }
        }
        self.labeler.classify(best)
    }
}

/// One block's buffers for mesh labels.
struct MeshBlock {
    /// The posed members of the current first-arm configuration.
    first: Vec<ArmState>,
    second: ArmState,
    q: [Vec<f64>; 2],
    scratch: MeshScratch,
}

/// Which distance labels the pairs the enumerator visits.
pub enum PairTruth<'a> {
    /// The spheres of the configurations' points.
    Spheres(&'a PairLabeler),
    /// The collision geometry of every member configuration.
    Mesh(GridMeshTruth<'a>),
}

impl PairTruth<'_> {
    /// The sphere-centre distance beyond which no pair can be kept. Under mesh truth
    /// (spheres covering the geometry) with a margin for the f32 rounding by which a
    /// member's points may differ from its representative's.
    pub fn reach(&self) -> f64 {
        match self {
            PairTruth::Spheres(l) => l.reach(),
            PairTruth::Mesh(m) => m.labeler.reach() + 1e-5,
        }
    }
}

/// Labels every pair of one first-arm block `first` (a range of indices into `a`)
/// against all of `b`. `keep` sees every labelled pair and decides whether it is kept
/// (subsampling); it must be a pure function of its arguments for results to be
/// independent of threads. Pruning under mesh truth is exact only when the spheres cover
/// the geometry ([`MeshLabeler::spheres_cover`]); the caller checks.
pub struct PairEnumerator<'a> {
    pub first: &'a ArmConfigs,
    pub second: &'a ArmConfigs,
    pub truth: PairTruth<'a>,
    index: Option<PointIndex>,
}

impl<'a> PairEnumerator<'a> {
    pub fn new(
        first: &'a ArmConfigs,
        second: &'a ArmConfigs,
        truth: PairTruth<'a>,
        mode: PairingMode,
    ) -> Self {
        let index = match mode {
            PairingMode::Pruned => Some(PointIndex::new(second, truth.reach())),
            PairingMode::BruteForce => None,
        };
        PairEnumerator {
            first,
            second,
            truth,
            index,
        }
    }

    /// Decides all pairs of first-arm configurations `range` (ascending output).
    /// `may_keep` says, before a pair is labelled, whether `keep` could keep it under
    /// some label; under mesh truth a pair it rules out is not labelled at all (a mesh
    /// label costs a thousand sphere labels), and is not counted as labelled either.
    pub fn block(
        &self,
        range: std::ops::Range<usize>,
        keep: &(dyn Fn(usize, usize, BoundaryLabel) -> bool + Sync),
        may_keep: &(dyn Fn(usize, usize) -> bool + Sync),
    ) -> BlockResult {
        let mut out = BlockResult::default();
        let nb = self.second.len();
        let m = self.first.points;
        let mut marks = vec![0u64; nb.div_ceil(64)];
        let mut mesh = match &self.truth {
            PairTruth::Mesh(t) => Some((t, t.scratch())),
            PairTruth::Spheres(_) => None,
        };
        for a in range {
            let sa = self.first.soa_of(a);
            if let Some((t, s)) = &mut mesh {
                t.pose_first(a, s);
            }
            let mut decide = |b: usize, out: &mut BlockResult| {
                let label = match (&self.truth, &mut mesh) {
                    (_, Some((t, s))) => {
                        if !may_keep(a, b) {
                            return;
                        }
                        out.examined += 1;
                        t.label(b, s)
                    }
                    (PairTruth::Spheres(l), None) => {
                        out.examined += 1;
                        l.label(sa, self.second.soa_of(b))
                    }
                    (PairTruth::Mesh(_), None) => unreachable!("mesh buffers are made above"),
                };
                if let Some(label) = label {
                    out.labelled[label.index()] += 1;
                    out.labelled_multiplicity[label.index()] +=
                        self.first.multiplicity[a] * self.second.multiplicity[b];
                    if keep(a, b, label) {
                        out.kept.push(KeptPair {
                            first: a as u32,
                            second: b as u32,
                            label,
                        });
                    }
                }
            };
            match &self.index {
                None => (0..nb).for_each(|b| decide(b, &mut out)),
                Some(index) => {
                    for k in 0..m {
                        index.for_each_within([sa[k], sa[m + k], sa[2 * m + k]], |b| {
                            marks[b as usize / 64] |= 1 << (b % 64);
                        });
                    }
                    // Visit marked configurations in ascending order, clearing the marks.
                    for (w, word) in marks.iter_mut().enumerate() {
                        let mut bits = *word;
                        *word = 0;
                        while bits != 0 {
                            let b = w * 64 + bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            decide(b, &mut out);
                        }
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Five grid configurations collapsed into three: the members of each, ascending.
    #[test]
    fn members_list_every_configuration_a_row_stands_for() {
        let mut c = ArmConfigs::empty(1, 1, true);
        for (g, x) in [(3u64, 0.0), (5, 1.0), (8, 0.0), (9, 2.0), (12, 1.0)] {
            c.push(g, &[0.0], &[nalgebra::Point3::new(x, 0.0, 0.0)]);
        }
        let single = Members::of(&c).unwrap();
        assert_eq!(single.of_config(3), &[9]);
        let collapsed = c.collapse();
        assert_eq!(collapsed.grid_index, vec![3, 5, 9]);
        let m = Members::of(&collapsed).unwrap();
        assert_eq!(m.of_config(0), &[3, 8]);
        assert_eq!(m.of_config(1), &[5, 12]);
        assert_eq!(m.of_config(2), &[9]);
        // Collapsed without joints, the members are not known.
        let mut bare = ArmConfigs::empty(1, 1, false);
        for g in [1u64, 2] {
            bare.push(g, &[0.0], &[nalgebra::Point3::origin()]);
        }
        assert!(Members::of(&bare.collapse()).is_none());
    }
}
