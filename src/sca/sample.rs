//! Sampling one arm pair of a setup: on the joint grids (pruned or brute force, whole or
//! one shard, with optional stratified subsampling decided per pair from the seed), or
//! at random configurations off the grid. Kept pairs stream to a [`PairSink`] in a
//! canonical order, so the output depends on nothing but the inputs and the seed.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::grid::{ArmGrid, GridError};
use super::label::{BoundaryLabel, PairLabeler};
use super::mesh_label::{MeshLabeler, MeshScratch};
use super::pairing::{
    ArmConfigs, BlockResult, GridMeshTruth, KeptPair, PairEnumerator, PairTruth, PairingMode,
};
use crate::kinematics::{GridAxisSpec, Setup};
use crate::util::hash::pair_hash;

/// Errors of the sampling stage.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    #[error(transparent)]
    Grid(#[from] GridError),
    #[error("--shard {index}/{count}: expected 1 <= I <= N")]
    Shard { index: usize, count: usize },
    #[error("--keep-fraction: expected a fraction in (0, 1], got {0}")]
    Fraction(f64),
    #[error("--max-per-label: expected at least 1")]
    MaxPerLabel,
    #[error("arm {0} has more than 2^32 accepted configurations")]
    TooManyConfigurations(String),
    #[error("arm {arm}: its grid of {configurations} configurations needs up to {need:.1} GB to hold, more than the {available:.1} GB of memory available; use a coarser --step or fewer grid values")]
    Memory {
        arm: String,
        configurations: u64,
        need: f64,
        available: f64,
    },
    #[error("writing the dataset: {0}")]
    Sink(String),
    #[error("--truth mesh: the spheres of arm `{arm}` leave its collision geometry uncovered (a vertex {gap:.4} m outside every sphere), so pruning by sphere distance could miss pairs; give --brute-force, or refit the spheres (`tandem robot spheres`)")]
    MeshPruning { arm: String, gap: f64 },
    #[error("--truth mesh on the grid needs each distinct configuration's members (sampled with joints kept)")]
    MeshMembers,
}

/// Which share of the labelled pairs is written.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Subsample {
    All,
    /// Each labelled pair is kept with this probability (decided by its hash).
    KeepFraction(f64),
    /// The pairs with the smallest hashes, at most this many per label.
    MaxPerLabel(u64),
}

/// A shard `index` of `count` (1-based), splitting the first arm's configurations
/// into contiguous ranges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub fn new(index: usize, count: usize) -> Result<Self, SampleError> {
        if index == 0 || index > count {
            return Err(SampleError::Shard { index, count });
        }
        Ok(Shard { index, count })
    }

    /// This shard's part of `0..n`.
    pub fn range(&self, n: usize) -> std::ops::Range<usize> {
        let part = |i: usize| (i as u128 * n as u128 / self.count as u128) as usize;
        part(self.index - 1)..part(self.index)
    }
}

/// Which configuration pairs of the grid become rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RowSelection {
    /// One row per distinct feature vector: each arm's configurations with identical
    /// collision points are collapsed before pairing, and every row carries the number
    /// of configuration pairs it stands for.
    Distinct,
    /// One row per configuration pair, the grid's symmetric duplicates included.
    All,
}

impl RowSelection {
    /// What datasets written before the choice existed hold.
    pub fn legacy() -> Self {
        RowSelection::All
    }
}

/// Parameters of grid sampling.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GridSampleParams {
    /// Step (rad) replacing every revolute range axis' step.
    pub step: Option<f64>,
    pub mode: PairingMode,
    pub rows: RowSelection,
    pub keep_joints: bool,
    pub shard: Option<Shard>,
    pub subsample: Subsample,
    pub seed: u64,
}

impl GridSampleParams {
    pub fn check(&self) -> Result<(), SampleError> {
        match self.subsample {
            Subsample::KeepFraction(f) if !(f > 0.0 && f <= 1.0) => Err(SampleError::Fraction(f)),
            Subsample::MaxPerLabel(0) => Err(SampleError::MaxPerLabel),
            _ => Ok(()),
        }
    }
}

/// A run of kept pairs handed to a [`PairSink`], row after row.
#[derive(Debug, Clone, Copy)]
pub enum PairRows<'a> {
    /// Grid sampling: indices into the two arms' configuration tables (the sink gathers
    /// each row's points from them, so rows are copied once, straight into the file).
    Indexed {
        configs: [&'a ArmConfigs; 2],
        pairs: &'a [KeptPair],
    },
    /// Random sampling: rows built by the worker that drew them.
    Owned(&'a OwnedRows),
}

impl PairRows<'_> {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        match self {
            PairRows::Indexed { pairs, .. } => pairs.len(),
            PairRows::Owned(o) => o.labels.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Pair `i`'s points: the first arm's then the second's, xyz each, world frame.
    #[inline]
    pub fn features(&self, i: usize) -> [&[f32]; 2] {
        match self {
            PairRows::Indexed { configs, pairs } => {
                let p = pairs[i];
                [
                    configs[0].features_of(p.first as usize),
                    configs[1].features_of(p.second as usize),
                ]
            }
            PairRows::Owned(o) => {
                let row = &o.features[i * o.dims[0]..(i + 1) * o.dims[0]];
                let (a, b) = row.split_at(o.split[0]);
                [a, b]
            }
        }
    }

    #[inline]
    pub fn label(&self, i: usize) -> BoundaryLabel {
        match self {
            PairRows::Indexed { pairs, .. } => pairs[i].label,
            PairRows::Owned(o) => o.labels[i],
        }
    }

    /// Grid indices of pair `i`'s two configurations (grid sampling only).
    #[inline]
    pub fn grid(&self, i: usize) -> Option<[u64; 2]> {
        match self {
            PairRows::Indexed { configs, pairs } => {
                let p = pairs[i];
                Some([
                    configs[0].grid_index[p.first as usize],
                    configs[1].grid_index[p.second as usize],
                ])
            }
            PairRows::Owned(_) => None,
        }
    }

    /// Joint values of pair `i`'s two configurations (when kept).
    #[inline]
    pub fn joints(&self, i: usize) -> Option<[&[f32]; 2]> {
        match self {
            PairRows::Indexed { configs, pairs } => {
                let p = pairs[i];
                configs[0]
                    .joints_of(p.first as usize)
                    .zip(configs[1].joints_of(p.second as usize))
                    .map(|(a, b)| [a, b])
            }
            PairRows::Owned(o) => {
                let row = &o.joints[i * o.dims[1]..(i + 1) * o.dims[1]];
                let (a, b) = row.split_at(o.split[1]);
                Some([a, b])
            }
        }
    }

    /// How many configuration pairs row `i` stands for (1 unless collapsed).
    #[inline]
    pub fn multiplicity(&self, i: usize) -> u64 {
        match self {
            PairRows::Indexed { configs, pairs } => {
                let p = pairs[i];
                configs[0].multiplicity[p.first as usize]
                    * configs[1].multiplicity[p.second as usize]
            }
            PairRows::Owned(_) => 1,
        }
    }

    /// Pairs per label: collided, boundary.
    pub fn counts(&self) -> [u64; 2] {
        let n = self.len();
        let boundary = (0..n)
            .filter(|&i| self.label(i) == BoundaryLabel::Boundary)
            .count() as u64;
        [n as u64 - boundary, boundary]
    }
}

/// Rows of random sampling, stored whole: features and joint values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedRows {
    features: Vec<f32>,
    joints: Vec<f32>,
    labels: Vec<BoundaryLabel>,
    /// Values per row of features and joints, and where the second arm's start.
    dims: [usize; 2],
    split: [usize; 2],
}

impl OwnedRows {
    /// No rows yet, for arms of `points` collision points and `dofs` joints.
    fn new(points: [usize; 2], dofs: [usize; 2]) -> Self {
        OwnedRows {
            features: Vec::new(),
            joints: Vec::new(),
            labels: Vec::new(),
            dims: [3 * (points[0] + points[1]), dofs[0] + dofs[1]],
            split: [3 * points[0], dofs[0]],
        }
    }
}

/// Where kept pairs go (the dataset stage writes them to files). Runs of rows arrive
/// in the canonical order, on one thread (not necessarily the caller's).
pub trait PairSink: Send {
    fn write(&mut self, rows: &PairRows<'_>) -> Result<(), String>;
}

/// What a sampling run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SampleSummary {
    pub first_arm: String,
    pub second_arm: String,
    /// Grid size and accepted configurations per arm (grid sampling).
    pub grid_configurations: [u64; 2],
    pub accepted_configurations: [u64; 2],
    /// Accepted configurations left after collapsing identical point sets (grid
    /// sampling with distinct rows; else the accepted ones).
    pub distinct_configurations: [u64; 2],
    /// Pairs decided (the brute-force count of this shard, or random pairs drawn).
    pub decided: u64,
    /// Pairs whose label was computed.
    pub examined: u64,
    /// Labelled pairs before subsampling: collided, boundary. Under mesh truth with a
    /// subsample, only the pairs the subsample could keep are labelled (and counted).
    pub labelled: [u64; 2],
    /// Pairs written: collided, boundary.
    pub kept: [u64; 2],
    /// Configuration pairs the labelled and the written rows stand for (equal to
    /// `labelled` and `kept` unless rows are distinct).
    pub labelled_multiplicity: [u64; 2],
    pub kept_multiplicity: [u64; 2],
    /// Random sampling: pairs whose both end effectors passed the filters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drawn_passing_filters: Option<u64>,
    #[serde(skip)]
    pub seconds: f64,
}

/// Both arms of a pair prepared for sampling.
pub struct PreparedPair<'s> {
    pub setup: &'s Setup,
    pub pair: usize,
    pub grids: [ArmGrid<'s>; 2],
    pub configs: [ArmConfigs; 2],
    /// Accepted configurations per arm before any collapse.
    pub accepted: [u64; 2],
    pub labeler: PairLabeler,
    /// Labels from the collision geometry instead of the spheres ([`Self::with_mesh`]).
    pub mesh: Option<MeshLabeler>,
}

/// Refuses grids whose configurations could not all be held (every one passing the
/// filters: the bound known before the walk) in the memory this machine has available.
fn check_memory(grids: &[ArmGrid<'_>; 2], keep_joints: bool) -> Result<(), SampleError> {
    let Some(available) = available_memory() else {
        return Ok(());
    };
    let mut need = 0.0;
    for g in grids {
        let m = g.arm.arm.point_count() as f64;
        let joints = if keep_joints {
            4.0 * g.grid.dof() as f64
        } else {
            0.0
        };
        // Grid index, f64 points for labels, f32 features, and the point index's share.
        need += g.grid.len() as f64 * (8.0 + 24.0 * m + 12.0 * m + 4.0 * m + joints);
    }
    if need > available as f64 {
        let g = grids
            .iter()
            .max_by_key(|g| g.grid.len())
            .expect("two grids");
        return Err(SampleError::Memory {
            arm: g.arm.arm.name.clone(),
            configurations: g.grid.len(),
            need: need / 1e9,
            available: available as f64 / 1e9,
        });
    }
    Ok(())
}

/// `MemAvailable` of `/proc/meminfo` in bytes (Linux); `None` elsewhere.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl<'s> PreparedPair<'s> {
    /// Enumerates and filters both arms' grids (step in rad overrides range steps) and,
    /// for distinct rows, collapses each arm's identical point sets.
    pub fn new(
        setup: &'s Setup,
        pair: usize,
        step: Option<f64>,
        keep_joints: bool,
        rows: RowSelection,
    ) -> Result<Self, SampleError> {
        let (i, j) = setup.pairs[pair];
        let grids = [
            ArmGrid::new(&setup.arms[i], step)?,
            ArmGrid::new(&setup.arms[j], step)?,
        ];
        check_memory(&grids, keep_joints)?;
        let all = grids
            .each_ref()
            .map(|g| ArmConfigs::from_grid(g, keep_joints));
        let accepted = all.each_ref().map(|c| c.len() as u64);
        let configs = match rows {
            RowSelection::Distinct => all.map(ArmConfigs::collapse),
            RowSelection::All => all,
        };
        for (g, c) in grids.iter().zip(&configs) {
            if c.len() > u32::MAX as usize {
                return Err(SampleError::TooManyConfigurations(g.arm.arm.name.clone()));
            }
        }
        let labeler = PairLabeler::new(
            &setup.labels,
            &setup.arms[i].arm.robot,
            &setup.arms[j].arm.robot,
        );
        Ok(PreparedPair {
            setup,
            pair,
            grids,
            configs,
            accepted,
            labeler,
            mesh: None,
        })
    }

    /// Labels pairs by their collision geometry (mesh truth). The configurations must
    /// have been prepared with joints kept when rows are distinct, so that every row's
    /// member configurations are known.
    pub fn with_mesh(mut self, labeler: MeshLabeler) -> Self {
        self.mesh = Some(labeler);
        self
    }

    /// What decides the labels of `mode`'s pairs.
    fn truth(&self, mode: PairingMode) -> Result<PairTruth<'_>, SampleError> {
        let Some(mesh) = &self.mesh else {
            return Ok(PairTruth::Spheres(&self.labeler));
        };
        if mode == PairingMode::Pruned && !mesh.spheres_cover() {
            let gaps = mesh.cover_gap();
            let k = if gaps[0] >= gaps[1] { 0 } else { 1 };
            return Err(SampleError::MeshPruning {
                arm: self.grids[k].arm.arm.name.clone(),
                gap: gaps[k],
            });
        }
        let grids = [&self.grids[0], &self.grids[1]];
        let configs = [&self.configs[0], &self.configs[1]];
        GridMeshTruth::new(mesh, grids, configs)
            .map(PairTruth::Mesh)
            .ok_or(SampleError::MeshMembers)
    }

    fn names(&self) -> [String; 2] {
        self.grids.each_ref().map(|g| g.arm.arm.name.clone())
    }

    /// Labels every pair of the grids (or of one shard) and streams the kept ones to
    /// `sink`. `progress(done, total)` counts decided pairs.
    pub fn sample_grid(
        &self,
        params: &GridSampleParams,
        sink: &mut dyn PairSink,
        progress: &mut dyn FnMut(u64, u64),
    ) -> Result<SampleSummary, SampleError> {
        params.check()?;
        let start = Instant::now();
        let [a, b] = &self.configs;
        let range = params.shard.map(|s| s.range(a.len())).unwrap_or(0..a.len());
        let enumerator = PairEnumerator::new(a, b, self.truth(params.mode)?, params.mode);
        let seed = params.seed;
        let hash = |x: usize, y: usize| pair_hash(seed, a.grid_index[x], b.grid_index[y]);
        let multiplicity =
            |p: &KeptPair| a.multiplicity[p.first as usize] * b.multiplicity[p.second as usize];

        // Blocks of first-arm configurations, decided in parallel a window at a time and
        // handed on in order: memory stays bounded (a window's kept pairs, as indices)
        // and the output order is canonical.
        const BLOCK: usize = 8;
        const WINDOW: usize = 128;
        let blocks: Vec<std::ops::Range<usize>> = range
            .clone()
            .step_by(BLOCK)
            .map(|s| s..(s + BLOCK).min(range.end))
            .collect();
        let mut summary = SampleSummary {
            first_arm: String::new(),
            second_arm: String::new(),
            grid_configurations: self.grids.each_ref().map(|g| g.grid.len()),
            accepted_configurations: self.accepted,
            distinct_configurations: [a.len() as u64, b.len() as u64],
            decided: range.len() as u64 * b.len() as u64,
            examined: 0,
            labelled: [0; 2],
            kept: [0; 2],
            labelled_multiplicity: [0; 2],
            kept_multiplicity: [0; 2],
            drawn_passing_filters: None,
            seconds: 0.0,
        };
        [summary.first_arm, summary.second_arm] = self.names();
        let mut bottom = match params.subsample {
            Subsample::MaxPerLabel(n) => Some([
                BottomK::new(n, BoundaryLabel::Collided),
                BottomK::new(n, BoundaryLabel::Boundary),
            ]),
            _ => None,
        };
        // Writing window w overlaps labelling window w + 1: the sink runs on its own
        // thread, fed the kept pairs of each window in order. With a per-label maximum
        // the kept pairs are only known at the end, so nothing is written until then.
        let mut done = 0u64;
        let stream = bottom.is_none();
        std::thread::scope(|scope| {
            let (feed, windows) = std::sync::mpsc::sync_channel::<Vec<BlockResult>>(1);
            let writer = stream.then(|| {
                let sink = &mut *sink;
                scope.spawn(move || -> Result<(), SampleError> {
                    for block in windows.iter().flatten() {
                        let rows = PairRows::Indexed {
                            configs: [a, b],
                            pairs: &block.kept,
                        };
                        sink.write(&rows).map_err(SampleError::Sink)?;
                    }
                    Ok(())
                })
            });
            for window in blocks.chunks(WINDOW) {
                let limits = bottom.as_ref().map(|h| h.each_ref().map(BottomK::limit));
                // Whether some label could keep the pair (the limits only fall, so a
                // pair ruled out now would not be chosen at the end either).
                let may_keep = |x: usize, y: usize| match (params.subsample, limits) {
                    (Subsample::All, _) | (Subsample::MaxPerLabel(_), None) => true,
                    (Subsample::KeepFraction(f), _) => {
                        (hash(x, y) as f64) < f * 18_446_744_073_709_551_616.0
                    }
                    (Subsample::MaxPerLabel(_), Some(l)) => hash(x, y) <= l[0].max(l[1]),
                };
                let keep = |x: usize, y: usize, label: BoundaryLabel| match limits {
                    Some(l) => hash(x, y) <= l[label.index()],
                    None => may_keep(x, y),
                };
                let results: Vec<BlockResult> = window
                    .par_iter()
                    .map(|r| enumerator.block(r.clone(), &keep, &may_keep))
                    .collect();
                for block in &results {
                    summary.examined += block.examined;
                    for l in 0..2 {
                        summary.labelled[l] += block.labelled[l];
                        summary.labelled_multiplicity[l] += block.labelled_multiplicity[l];
                    }
                    for p in &block.kept {
                        match &mut bottom {
                            None => {
                                summary.kept[p.label.index()] += 1;
                                summary.kept_multiplicity[p.label.index()] += multiplicity(p);
                            }
                            Some(heaps) => heaps[p.label.index()]
                                .offer(hash(p.first as usize, p.second as usize), p),
                        }
                    }
                }
                // A closed feed means the writer failed: its error is collected below.
                if stream && feed.send(results).is_err() {
                    break;
                }
                done += window.iter().map(|r| r.len() as u64).sum::<u64>();
                progress(done * b.len() as u64, summary.decided);
            }
            drop(feed);
            match writer {
                Some(w) => w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
                None => Ok(()),
            }
        })?;
        if let Some(heaps) = bottom {
            let mut chosen: Vec<KeptPair> =
                heaps.into_iter().flat_map(BottomK::into_pairs).collect();
            chosen.sort_unstable_by_key(|p| (p.first, p.second));
            for p in &chosen {
                summary.kept[p.label.index()] += 1;
                summary.kept_multiplicity[p.label.index()] += multiplicity(p);
            }
            let rows = PairRows::Indexed {
                configs: [a, b],
                pairs: &chosen,
            };
            sink.write(&rows).map_err(SampleError::Sink)?;
        }
        summary.seconds = start.elapsed().as_secs_f64();
        Ok(summary)
    }
}

/// The `n` smallest (hash, first, second) of one label. Candidates collect in a buffer
/// that is cut back to the `n` smallest (a selection, linear time) whenever it holds half
/// as many again: a bottom-k stream of 10^8 pairs makes ~10^7 replacements, which a
/// binary heap of 2.7 M entries paid for with a cache-missing sift each (half the time
/// of a 20 deg run).
struct BottomK {
    n: usize,
    label: BoundaryLabel,
    items: Vec<(u64, u32, u32)>,
    /// The largest hash among the `n` kept after the last cut (`u64::MAX` before one).
    limit: u64,
}

impl BottomK {
    fn new(n: u64, label: BoundaryLabel) -> Self {
        BottomK {
            n: n.min(usize::MAX as u64) as usize,
            label,
            items: Vec::new(),
            limit: u64::MAX,
        }
    }

    /// Pairs hashing above this can no longer be chosen.
    fn limit(&self) -> u64 {
        self.limit
    }

    fn offer(&mut self, hash: u64, p: &KeptPair) {
        if hash > self.limit {
            return;
        }
        self.items.push((hash, p.first, p.second));
        if self.items.len() > self.n.saturating_add(self.n / 2) {
            self.cut();
        }
    }

    /// Keeps the `n` smallest items.
    fn cut(&mut self) {
        if self.items.len() <= self.n {
            return;
        }
        // n >= 1 (checked by GridSampleParams::check), so n - 1 is an index.
        self.items.select_nth_unstable(self.n - 1);
        self.items.truncate(self.n);
        self.limit = self.items[self.n - 1].0;
    }

    fn into_pairs(mut self) -> impl Iterator<Item = KeptPair> {
        self.cut();
        let label = self.label;
        self.items
            .into_iter()
            .map(move |(_, first, second)| KeptPair {
                first,
                second,
                label,
            })
    }
}

/// The interval a joint's random values are drawn from: the span of its grid axis
/// (the reference grid's q5 in {-170, 10} deg becomes [-170, 10] deg; a fixed joint stays fixed).
pub fn axis_span(axis: &GridAxisSpec) -> (f64, f64) {
    match axis {
        GridAxisSpec::Range { from, to, .. } => (*from, *to),
        GridAxisSpec::Values(v) => v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(*x), hi.max(*x))
            }),
    }
}

/// Draws `count` configuration pairs uniformly within each joint's grid span (off the
/// grid), keeps those whose end effectors pass the filters, labels them with the
/// setup's rule (or, with `mesh`, by their collision geometry) and streams the kept
/// ones (with joint values) to `sink`. Draw `i` comes
/// from stream `i / 4096` of ChaCha8 seeded with `seed`, so threads do not matter, and a
/// `shard` draws its part of those chunks ([`Shard::range`]) from the same streams: the
/// shards' rows, concatenated in order, are the unsharded run's.
#[allow(clippy::too_many_arguments)]
pub fn sample_random(
    setup: &Setup,
    pair: usize,
    count: u64,
    seed: u64,
    shard: Option<Shard>,
    mesh: Option<&MeshLabeler>,
    sink: &mut dyn PairSink,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<SampleSummary, SampleError> {
    const CHUNK: u64 = 4096;
    const WINDOW: u64 = 64;
    let start = Instant::now();
    let (i, j) = setup.pairs[pair];
    let arms = [&setup.arms[i], &setup.arms[j]];
    let spans: [Vec<(f64, f64)>; 2] = arms.map(|a| a.grid.iter().map(axis_span).collect());
    let labeler = PairLabeler::new(&setup.labels, &arms[0].arm.robot, &arms[1].arm.robot);
    let points = arms.map(|a| a.arm.point_count());
    let dofs = arms.map(|a| a.arm.dof());
    let mut summary = SampleSummary {
        first_arm: arms[0].arm.name.clone(),
        second_arm: arms[1].arm.name.clone(),
        grid_configurations: [0; 2],
        accepted_configurations: [0; 2],
        distinct_configurations: [0; 2],
        decided: 0,
        examined: 0,
        labelled: [0; 2],
        kept: [0; 2],
        labelled_multiplicity: [0; 2],
        kept_multiplicity: [0; 2],
        drawn_passing_filters: Some(0),
        seconds: 0.0,
    };
    let all_chunks = count.div_ceil(CHUNK);
    let mine = match shard {
        Some(s) => s.range(all_chunks as usize),
        None => 0..all_chunks as usize,
    };
    let (mut first_chunk, chunks) = (mine.start as u64, mine.end as u64);
    let draws = |c: u64| (c * CHUNK).min(count);
    summary.decided = draws(chunks) - draws(first_chunk);
    while first_chunk < chunks {
        let last = (first_chunk + WINDOW).min(chunks);
        let results: Vec<(u64, [u64; 2], OwnedRows)> = (first_chunk..last)
            .into_par_iter()
            .map(|c| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(c);
                let mut states = arms.map(|a| a.arm.new_state());
                let mut q = arms.map(|a| vec![0.0; a.arm.dof()]);
                let mut soa = arms.map(|a| vec![0.0; 3 * a.arm.point_count()]);
                let (mut passing, mut accepted) = (0u64, [0u64; 2]);
                let mut kept = OwnedRows::new(points, dofs);
                let mut scratch = MeshScratch::default();
                for _ in c * CHUNK..((c + 1) * CHUNK).min(count) {
                    let mut pass = true;
                    for s in 0..2 {
                        for (v, (lo, hi)) in q[s].iter_mut().zip(&spans[s]) {
                            *v = if lo < hi {
                                rng.random_range(*lo..=*hi)
                            } else {
                                *lo
                            };
                        }
                        arms[s].arm.forward(&q[s], &mut states[s]);
                        let ok = arms[s].accepts(&states[s].end_effector());
                        accepted[s] += ok as u64;
                        pass &= ok;
                    }
                    if !pass {
                        continue;
                    }
                    passing += 1;
                    for s in 0..2 {
                        let m = states[s].points.len();
                        for (k, p) in states[s].points.iter().enumerate() {
                            for axis in 0..3 {
                                soa[s][axis * m + k] = p[axis];
                            }
                        }
                    }
                    let label = match mesh {
                        Some(m) => m.label(&states[0], &states[1], &mut scratch),
                        None => labeler.label(&soa[0], &soa[1]),
                    };
                    if let Some(label) = label {
                        for st in &states {
                            kept.features.extend(
                                st.points
                                    .iter()
                                    .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]),
                            );
                        }
                        kept.joints.extend(q.iter().flatten().map(|&v| v as f32));
                        kept.labels.push(label);
                    }
                }
                (passing, accepted, kept)
            })
            .collect();
        for (passing, accepted, kept) in results {
            summary.examined += passing;
            summary.drawn_passing_filters =
                Some(summary.drawn_passing_filters.unwrap_or(0) + passing);
            for (total, n) in summary.accepted_configurations.iter_mut().zip(accepted) {
                *total += n;
            }
            let rows = PairRows::Owned(&kept);
            sink.write(&rows).map_err(SampleError::Sink)?;
            for (l, n) in rows.counts().into_iter().enumerate() {
                summary.labelled[l] += n;
                summary.kept[l] += n;
            }
        }
        progress(draws(last) - draws(mine.start as u64), summary.decided);
        first_chunk = last;
    }
    // Every random draw is its own configuration pair.
    summary.distinct_configurations = summary.accepted_configurations;
    summary.labelled_multiplicity = summary.labelled;
    summary.kept_multiplicity = summary.kept;
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}
