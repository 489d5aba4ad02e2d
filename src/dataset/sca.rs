//! SCA dataset directories: `features.npy` (n x D f32: points of the first arm then the
//! second, xyz each, world frame), `labels.npy` (n i8: -1 collided, +1 boundary),
//! `pairs.npy` (n x 2 u64 grid indices, grid sampling), `joints.npy` (n x (dof_i + dof_j)
//! f32, optional), `multiplicity.npy` (n u64: the configuration pairs each row stands
//! for, when grid rows are distinct), `equivalents.npy` (distinct rows with joints kept:
//! every accepted configuration as (arm 0 or 1, grid index, its representative's grid
//! index), u64) and `meta.json` (provenance and counts). `np.load` opens each array.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::npy::{Dtype, NpyError, NpyReader, NpyWriter};
use super::output::{AtomicFile, OutputError};
use crate::kinematics::{JointKind, LabelRule, Setup};
use crate::sca::{
    feature_bits, pair_hash, splitmix, BoundaryLabel, GridSampleParams, PairRows, PairSink,
    PreparedPair, RowSelection, SampleError, SampleSummary, Shard, Subsample,
};

pub const FORMAT: &str = "tandem-sca-dataset";
pub const FORMAT_VERSION: u32 = 1;

/// Errors of the dataset stage.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Npy(#[from] NpyError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
    /// Writing failed (the message names the file), e.g. a full disk.
    #[error("{0}")]
    Write(String),
}

fn invalid(path: &Path, message: impl Into<String>) -> DatasetError {
    DatasetError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A description file recorded with its hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceFile {
    pub path: String,
    pub sha256: String,
    pub text: String,
}

impl SourceFile {
    pub fn new(path: &Path, text: &str) -> Self {
        SourceFile {
            path: path.display().to_string(),
            sha256: sha256_hex(text.as_bytes()),
            text: text.to_string(),
        }
    }
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Per-label counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelCounts {
    pub collided: u64,
    pub boundary: u64,
}

impl LabelCounts {
    pub fn from_array(a: [u64; 2]) -> Self {
        LabelCounts {
            collided: a[0],
            boundary: a[1],
        }
    }

    pub fn total(&self) -> u64 {
        self.collided + self.boundary
    }

    fn add(&mut self, o: &LabelCounts) {
        self.collided += o.collided;
        self.boundary += o.boundary;
    }
}

/// How the pairs were drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Sampling {
    Grid {
        /// The `--step` override, degrees.
        step_deg: Option<f64>,
        /// Grid values of every joint of both arms, degrees (m for prismatic joints).
        grids: [Vec<Vec<f64>>; 2],
        subsample: SubsampleSpec,
        seed: u64,
        /// One row per distinct feature vector, or per configuration pair (datasets from
        /// before this field hold every pair).
        #[serde(default = "RowSelection::legacy")]
        rows: RowSelection,
    },
    Random {
        drawn: u64,
        drawn_passing_filters: u64,
        seed: u64,
    },
}

/// Serializable form of [`Subsample`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SubsampleSpec {
    All,
    KeepFraction(f64),
    MaxPerLabel(u64),
}

impl std::fmt::Display for SubsampleSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SubsampleSpec::All => write!(f, "all pairs"),
            SubsampleSpec::KeepFraction(p) => write!(f, "keep fraction {p}"),
            SubsampleSpec::MaxPerLabel(n) => write!(f, "at most {n} per label"),
        }
    }
}

impl From<Subsample> for SubsampleSpec {
    fn from(s: Subsample) -> Self {
        match s {
            Subsample::All => SubsampleSpec::All,
            Subsample::KeepFraction(f) => SubsampleSpec::KeepFraction(f),
            Subsample::MaxPerLabel(n) => SubsampleSpec::MaxPerLabel(n),
        }
    }
}

/// Counts recorded with a dataset. `labelled` counts every labelled pair of the
/// sampled space; `kept` the rows written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaCounts {
    pub grid_configurations: [u64; 2],
    pub accepted_configurations: [u64; 2],
    pub decided: u64,
    pub labelled: LabelCounts,
    pub kept: LabelCounts,
    /// Accepted configurations per arm after collapsing identical point sets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distinct_configurations: Option<[u64; 2]>,
    /// Configuration pairs the labelled and the kept rows stand for (the sums of
    /// their multiplicities).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labelled_multiplicity: Option<LabelCounts>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kept_multiplicity: Option<LabelCounts>,
}

/// A later operation that produced this dataset from another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Derivation {
    pub operation: String,
    pub source_rows: u64,
    pub seed: u64,
    pub parameter: f64,
}

/// `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaMeta {
    pub format: String,
    pub format_version: u32,
    pub tool_version: String,
    pub setup_name: String,
    pub setup: SourceFile,
    pub robots: [SourceFile; 2],
    pub arms: [String; 2],
    pub rule: LabelRule,
    /// `None`: the radii of the closest point pair.
    pub collision_distance: Option<f64>,
    pub boundary: [f64; 2],
    pub sampling: Sampling,
    pub shard: Option<Shard>,
    pub counts: ScaCounts,
    pub rows: u64,
    pub feature_names: Vec<String>,
    pub joint_names: Option<Vec<String>>,
    pub has_pairs: bool,
    pub derived_from: Vec<Derivation>,
    /// CRC-32 of each array's data bytes (after the NPY header) as 8 hex digits, by file
    /// name; checked whenever an array is read whole. Absent in datasets written before
    /// tandem recorded them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksums: Option<std::collections::BTreeMap<String, String>>,
    /// `multiplicity.npy` is present.
    #[serde(default)]
    pub has_multiplicity: bool,
    /// `equivalents.npy` is present.
    #[serde(default)]
    pub has_equivalents: bool,
}

impl ScaMeta {
    /// Metadata for one sampled pair of `setup` (counts filled in by [`ScaMeta::with_summary`]).
    pub fn new(setup: &Setup, pair: usize, sampling: Sampling, keep_joints: bool) -> Self {
        let (i, j) = setup.pairs[pair];
        let arms = [&setup.arms[i], &setup.arms[j]];
        let feature_names = arms
            .iter()
            .flat_map(|a| {
                a.arm.robot.points().iter().flat_map(move |p| {
                    ["x", "y", "z"].map(|c| format!("{}.{}.{c}", a.arm.name, p.name))
                })
            })
            .collect();
        let joint_names = keep_joints.then(|| {
            arms.iter()
                .flat_map(|a| {
                    a.arm
                        .robot
                        .joints()
                        .iter()
                        .map(move |j| format!("{}.{}", a.arm.name, j.name))
                })
                .collect()
        });
        let has_pairs = matches!(sampling, Sampling::Grid { .. });
        let has_multiplicity = matches!(
            sampling,
            Sampling::Grid {
                rows: RowSelection::Distinct,
                ..
            }
        );
        ScaMeta {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            tool_version: env!("CARGO_PKG_VERSION").into(),
            setup_name: setup.name.clone(),
            setup: SourceFile::new(&setup.path, &setup.text),
            robots: arms.map(|a| SourceFile::new(&a.robot_file, &a.robot_text)),
            arms: arms.map(|a| a.arm.name.clone()),
            rule: setup.labels.rule,
            collision_distance: setup.labels.collision_distance,
            boundary: setup.labels.boundary,
            sampling,
            shard: None,
            counts: ScaCounts {
                grid_configurations: [0; 2],
                accepted_configurations: [0; 2],
                decided: 0,
                labelled: LabelCounts::default(),
                kept: LabelCounts::default(),
                distinct_configurations: None,
                labelled_multiplicity: None,
                kept_multiplicity: None,
            },
            rows: 0,
            feature_names,
            joint_names,
            has_pairs,
            derived_from: Vec::new(),
            checksums: None,
            has_multiplicity,
            has_equivalents: has_multiplicity && keep_joints,
        }
    }

    pub fn with_summary(mut self, s: &SampleSummary, shard: Option<Shard>) -> Self {
        self.counts = ScaCounts {
            grid_configurations: s.grid_configurations,
            accepted_configurations: s.accepted_configurations,
            decided: s.decided,
            labelled: LabelCounts::from_array(s.labelled),
            kept: LabelCounts::from_array(s.kept),
            distinct_configurations: Some(s.distinct_configurations),
            labelled_multiplicity: Some(LabelCounts::from_array(s.labelled_multiplicity)),
            kept_multiplicity: Some(LabelCounts::from_array(s.kept_multiplicity)),
        };
        self.rows = s.kept[0] + s.kept[1];
        self.shard = shard;
        self
    }

    pub fn feature_dim(&self) -> usize {
        self.feature_names.len()
    }

    /// The setup identity that shards must share to be merged.
    fn merge_key(&self) -> ScaMeta {
        let mut m = self.clone();
        m.shard = None;
        m.checksums = None;
        m.counts.decided = 0;
        m.counts.labelled = LabelCounts::default();
        m.counts.kept = LabelCounts::default();
        m.counts.labelled_multiplicity = None;
        m.counts.kept_multiplicity = None;
        m.rows = 0;
        m
    }
}

const FEATURES: &str = "features.npy";
const LABELS: &str = "labels.npy";
const PAIRS: &str = "pairs.npy";
const JOINTS: &str = "joints.npy";
const MULTIPLICITY: &str = "multiplicity.npy";
const EQUIVALENTS: &str = "equivalents.npy";
const META: &str = "meta.json";

/// Streams kept pairs into the arrays of one dataset directory.
pub struct ScaWriter {
    dir: PathBuf,
    features: NpyWriter,
    labels: NpyWriter,
    pairs: Option<NpyWriter>,
    joints: Option<NpyWriter>,
    multiplicity: Option<NpyWriter>,
    counts: [u64; 2],
}

impl ScaWriter {
    /// Creates the arrays in `dir` (an existing, empty directory).
    pub fn create(dir: &Path, meta: &ScaMeta) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        Ok(ScaWriter {
            dir: dir.to_path_buf(),
            features: NpyWriter::create(&dir.join(FEATURES), Dtype::F32, Some(meta.feature_dim()))?,
            labels: NpyWriter::create(&dir.join(LABELS), Dtype::I8, None)?,
            pairs: meta
                .has_pairs
                .then(|| NpyWriter::create(&dir.join(PAIRS), Dtype::U64, Some(2)))
                .transpose()?,
            joints: meta
                .joint_names
                .as_ref()
                .map(|j| NpyWriter::create(&dir.join(JOINTS), Dtype::F32, Some(j.len())))
                .transpose()?,
            multiplicity: meta
                .has_multiplicity
                .then(|| NpyWriter::create(&dir.join(MULTIPLICITY), Dtype::U64, None))
                .transpose()?,
            counts: [0; 2],
        })
    }

    /// Finishes the arrays and writes `meta.json` (its `rows` and kept counts must agree
    /// with what was written).
    pub fn finish(self, meta: &ScaMeta) -> Result<(), DatasetError> {
        let rows = self.features.rows();
        if rows != meta.rows || LabelCounts::from_array(self.counts) != meta.counts.kept {
            return Err(invalid(
                &self.dir,
                format!("wrote {rows} rows but the metadata says {}", meta.rows),
            ));
        }
        let mut sums = Checksums::new();
        sums.insert(FEATURES.into(), crc_hex(self.features.finish()?));
        sums.insert(LABELS.into(), crc_hex(self.labels.finish()?));
        if let Some(p) = self.pairs {
            sums.insert(PAIRS.into(), crc_hex(p.finish()?));
        }
        if let Some(j) = self.joints {
            sums.insert(JOINTS.into(), crc_hex(j.finish()?));
        }
        if let Some(m) = self.multiplicity {
            sums.insert(MULTIPLICITY.into(), crc_hex(m.finish()?));
        }
        let mut meta = meta.clone();
        meta.checksums = Some(sums);
        write_meta(&self.dir, &meta)
    }

    /// Writes `equivalents.npy`: every accepted configuration of both arms with its
    /// representative, as [`crate::sca::ArmConfigs::collapse`] recorded them.
    pub fn write_equivalents(&self, prep: &PreparedPair<'_>) -> Result<(), DatasetError> {
        let mut w = NpyWriter::create(&self.dir.join(EQUIVALENTS), Dtype::U64, Some(3))?;
        for (arm, configs) in prep.configs.iter().enumerate() {
            for [grid, representative] in configs.equivalents.iter().flatten() {
                let mut row = [0u8; 24];
                row[..8].copy_from_slice(&(arm as u64).to_le_bytes());
                row[8..16].copy_from_slice(&grid.to_le_bytes());
                row[16..].copy_from_slice(&representative.to_le_bytes());
                w.push_raw(&row)?;
            }
        }
        // Per arm and copied whole by splits, it is not among the checksummed arrays.
        w.finish()?;
        Ok(())
    }
}

impl PairSink for ScaWriter {
    fn write(&mut self, rows: &PairRows<'_>) -> Result<(), String> {
        let n = rows.len();
        let res = (|| -> Result<(), NpyError> {
            self.features.extend_rows_with(n, |i, dst| {
                let [a, b] = rows.features(i);
                let (da, db) = dst.split_at_mut(4 * a.len());
                f32_bytes(a, da);
                f32_bytes(b, db);
            })?;
            self.labels
                .extend_rows_with(n, |i, dst| dst[0] = rows.label(i).as_i8() as u8)?;
            if let Some(w) = &mut self.pairs {
                w.extend_rows_with(n, |i, dst| {
                    let g = rows.grid(i).unwrap_or_default();
                    dst[..8].copy_from_slice(&g[0].to_le_bytes());
                    dst[8..].copy_from_slice(&g[1].to_le_bytes());
                })?;
            }
            if let Some(w) = &mut self.joints {
                w.extend_rows_with(n, |i, dst| {
                    let [a, b] = rows.joints(i).unwrap_or_default();
                    let (da, db) = dst.split_at_mut(4 * a.len());
                    f32_bytes(a, da);
                    f32_bytes(b, db);
                })?;
            }
            if let Some(w) = &mut self.multiplicity {
                w.extend_rows_with(n, |i, dst| {
                    dst.copy_from_slice(&rows.multiplicity(i).to_le_bytes())
                })?;
            }
            Ok(())
        })();
        for (total, n) in self.counts.iter_mut().zip(rows.counts()) {
            *total += n;
        }
        res.map_err(|e| e.to_string())
    }
}

/// Little-endian bytes of `v` into `dst` (of exactly `4 * v.len()` bytes).
#[inline]
fn f32_bytes(v: &[f32], dst: &mut [u8]) {
    #[cfg(target_endian = "little")]
    dst.copy_from_slice(bytemuck::cast_slice(v));
    #[cfg(not(target_endian = "little"))]
    for (d, x) in dst.chunks_exact_mut(4).zip(v) {
        d.copy_from_slice(&x.to_le_bytes());
    }
}

/// `f32 x 36`, `i8`: an array row as numpy would describe it.
fn shape(dtype: Dtype, cols: Option<usize>) -> String {
    let t = match dtype {
        Dtype::F32 => "f32",
        Dtype::F64 => "f64",
        Dtype::I8 => "i8",
        Dtype::U64 => "u64",
    };
    match cols {
        Some(c) => format!("{t} x {c}"),
        None => t.to_string(),
    }
}

/// The fields (dotted paths) in which two JSON values differ, at most `limit` of them,
/// each with both values: what tells one shard's parameters from another's.
fn differences(a: &serde_json::Value, b: &serde_json::Value, limit: usize) -> Vec<String> {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, at: &str, out: &mut Vec<String>) {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(x), Object(y)) => {
                for (k, va) in x {
                    let path = if at.is_empty() {
                        k.clone()
                    } else {
                        format!("{at}.{k}")
                    };
                    match y.get(k) {
                        Some(vb) => walk(va, vb, &path, out),
                        None => out.push(format!("{path}: {va} vs absent")),
                    }
                }
            }
            _ if a != b => {
                let short = |v: &serde_json::Value| {
                    let t = v.to_string();
                    if t.len() > 40 {
                        format!(
                            "{}...",
                            &t[..t.char_indices().nth(37).map_or(t.len(), |c| c.0)]
                        )
                    } else {
                        t
                    }
                };
                out.push(format!("{at}: {} vs {}", short(a), short(b)))
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out);
    // Inputs first: counts follow from them.
    out.sort_by_key(|d| d.starts_with("counts."));
    out.truncate(limit);
    out
}

type Checksums = std::collections::BTreeMap<String, String>;

fn crc_hex(crc: u32) -> String {
    format!("{crc:08x}")
}

fn write_meta(dir: &Path, meta: &ScaMeta) -> Result<(), DatasetError> {
    let path = dir.join(META);
    let mut text = serde_json::to_string_pretty(meta).map_err(|e| invalid(&path, e.to_string()))?;
    text.push('\n');
    let mut f = std::fs::File::create(&path).map_err(io(&path))?;
    f.write_all(text.as_bytes()).map_err(io(&path))?;
    f.sync_all().map_err(io(&path))
}

/// An SCA dataset on disk.
#[derive(Debug, Clone)]
pub struct ScaDataset {
    pub dir: PathBuf,
    pub meta: ScaMeta,
}

impl ScaDataset {
    /// Opens a dataset directory and checks that its arrays agree with `meta.json`.
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let meta_path = dir.join(META);
        if !meta_path.exists() {
            let sub: Vec<String> = std::fs::read_dir(dir)
                .map(|rd| {
                    rd.filter_map(|e| e.ok())
                        .filter(|e| e.path().join(META).exists())
                        .map(|e| e.path().display().to_string())
                        .collect()
                })
                .unwrap_or_default();
            return Err(invalid(
                dir,
                if sub.is_empty() {
                    "not a tandem dataset (no meta.json)".to_string()
                } else {
                    format!(
                        "not a dataset (no meta.json); datasets inside: {}",
                        sub.join(", ")
                    )
                },
            ));
        }
        let text = std::fs::read_to_string(&meta_path).map_err(io(&meta_path))?;
        let meta: ScaMeta = serde_json::from_str(&text)
            .map_err(|e| invalid(&meta_path, format!("line {}: {e}", e.line())))?;
        if meta.format != FORMAT || meta.format_version != FORMAT_VERSION {
            return Err(invalid(
                &meta_path,
                format!(
                    "format {} v{}: expected {FORMAT} v{FORMAT_VERSION}",
                    meta.format, meta.format_version
                ),
            ));
        }
        let ds = ScaDataset {
            dir: dir.to_path_buf(),
            meta,
        };
        let check = |name: &str, dtype: Dtype, cols: Option<usize>| -> Result<(), DatasetError> {
            let r = NpyReader::open(&dir.join(name))?;
            if r.dtype != dtype || r.cols != cols || r.rows != ds.meta.rows {
                return Err(invalid(
                    &dir.join(name),
                    format!(
                        "expected {} rows of {} (as meta.json says), found {} rows of {}",
                        ds.meta.rows,
                        shape(dtype, cols),
                        r.rows,
                        shape(r.dtype, r.cols)
                    ),
                ));
            }
            Ok(())
        };
        check(FEATURES, Dtype::F32, Some(ds.meta.feature_dim()))?;
        check(LABELS, Dtype::I8, None)?;
        if ds.meta.has_pairs {
            check(PAIRS, Dtype::U64, Some(2))?;
        }
        if let Some(j) = &ds.meta.joint_names {
            check(JOINTS, Dtype::F32, Some(j.len()))?;
        }
        if ds.meta.has_multiplicity {
            check(MULTIPLICITY, Dtype::U64, None)?;
        }
        if ds.meta.has_equivalents {
            let path = dir.join(EQUIVALENTS);
            let r = NpyReader::open(&path)?;
            if r.dtype != Dtype::U64 || r.cols != Some(3) {
                return Err(invalid(&path, "expected rows of 3 u64"));
            }
        }
        Ok(ds)
    }

    pub fn features_path(&self) -> PathBuf {
        self.dir.join(FEATURES)
    }

    /// Opens one of the dataset's arrays for reading in order; its data are checked
    /// against the CRC-32 in `meta.json` once the last row is read.
    pub fn reader(&self, name: &str) -> Result<NpyReader, DatasetError> {
        let path = self.dir.join(name);
        let r = NpyReader::open(&path)?;
        match self.meta.checksums.as_ref().and_then(|c| c.get(name)) {
            None => Ok(r),
            Some(hex) => {
                let crc = u32::from_str_radix(hex, 16).map_err(|_| {
                    invalid(
                        &self.dir.join(META),
                        format!("checksums.\"{name}\": expected 8 hex digits, got {hex:?}"),
                    )
                })?;
                Ok(r.expect_crc(crc)?)
            }
        }
    }

    /// The features' reader (see [`ScaDataset::reader`]).
    pub fn features_reader(&self) -> Result<NpyReader, DatasetError> {
        self.reader(FEATURES)
    }

    /// Reads every array whole, checking each against its recorded CRC-32 and the label
    /// counts against `meta.json`. Returns whether checksums were recorded at all.
    pub fn verify(&self) -> Result<bool, DatasetError> {
        // The labels (checksum and counts), then every other array's checksum.
        self.labels()?;
        for name in self.arrays().into_iter().filter(|n| *n != LABELS) {
            let mut r = self.reader(name)?;
            let mut buf = vec![0u8; r.row_len() * 4096];
            let mut left = r.rows;
            while left > 0 {
                let n = left.min(4096);
                r.next_raw(&mut buf[..n as usize * r.row_len()])?;
                left -= n;
            }
        }
        Ok(self.meta.checksums.is_some())
    }

    /// All labels.
    pub fn labels(&self) -> Result<Vec<i8>, DatasetError> {
        let path = self.dir.join(LABELS);
        let mut r = self.reader(LABELS)?;
        let mut out = vec![0u8; r.rows as usize];
        r.next_raw(&mut out)?;
        let labels: Vec<i8> = out.into_iter().map(|b| b as i8).collect();
        if let Some(i) = labels
            .iter()
            .position(|l| BoundaryLabel::from_i8(*l).is_none())
        {
            return Err(invalid(
                &path,
                format!("row {i}: label {} is not -1 or +1", labels[i]),
            ));
        }
        let [collided, boundary] = count_labels(&labels);
        let kept = &self.meta.counts.kept;
        if LabelCounts::from_array([collided, boundary]) != *kept {
            return Err(invalid(
                &self.dir.join(META),
                format!(
                    "counts.kept: says {} collided / {} boundary, labels.npy holds {collided} / {boundary}",
                    kept.collided, kept.boundary
                ),
            ));
        }
        Ok(labels)
    }

    /// Grid indices per row, when the dataset was sampled on the grid.
    pub fn pairs(&self) -> Result<Option<Vec<[u64; 2]>>, DatasetError> {
        if !self.meta.has_pairs {
            return Ok(None);
        }
        let mut r = self.reader(PAIRS)?;
        let mut buf = [0u8; 16];
        let mut out = Vec::with_capacity(r.rows as usize);
        for _ in 0..r.rows {
            r.next_raw(&mut buf)?;
            out.push([
                u64::from_le_bytes(buf[..8].try_into().expect("8 bytes")),
                u64::from_le_bytes(buf[8..].try_into().expect("8 bytes")),
            ]);
        }
        Ok(Some(out))
    }

    /// The configuration pairs each row stands for (all 1 without `multiplicity.npy`).
    pub fn multiplicity(&self) -> Result<Vec<u64>, DatasetError> {
        if !self.meta.has_multiplicity {
            return Ok(vec![1; self.meta.rows as usize]);
        }
        let path = self.dir.join(MULTIPLICITY);
        let mut r = self.reader(MULTIPLICITY)?;
        let mut buf = vec![0u8; 8 * r.rows as usize];
        r.next_raw(&mut buf)?;
        let m: Vec<u64> = buf
            .chunks_exact(8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect();
        if let Some(i) = m.iter().position(|&v| v == 0) {
            return Err(invalid(&path, format!("row {i}: multiplicity 0")));
        }
        Ok(m)
    }

    /// Per row a hash of its feature vector under `seed` (equal features, equal key;
    /// -0.0 and +0.0 alike): what keeps a split or subsample from putting one feature
    /// vector on both sides.
    pub fn feature_keys(&self, seed: u64) -> Result<Vec<u64>, DatasetError> {
        let mut r = self.features_reader()?;
        let mut buf = vec![0u8; r.row_len()];
        let mut keys = Vec::with_capacity(r.rows as usize);
        for _ in 0..r.rows {
            r.next_raw(&mut buf)?;
            let mut h = splitmix(seed);
            for v in buf.chunks_exact(4) {
                let bits = feature_bits(f32::from_le_bytes(v.try_into().expect("4 bytes")));
                h = splitmix(h ^ bits as u64);
            }
            keys.push(h);
        }
        Ok(keys)
    }

    /// Rows with distinct feature vectors (counted by their 64-bit feature keys).
    pub fn distinct_rows(&self) -> Result<u64, DatasetError> {
        let keys: std::collections::HashSet<u64> = self.feature_keys(0)?.into_iter().collect();
        Ok(keys.len() as u64)
    }

    /// Features (n x D, f64) and labels (-1.0 / +1.0) for the learners.
    pub fn load_xy(&self) -> Result<(ndarray::Array2<f64>, ndarray::Array1<f64>), DatasetError> {
        let labels = self.labels()?;
        let mut r = self.features_reader()?;
        let mut buf = vec![0u8; r.row_len()];
        let mut x = Vec::with_capacity(labels.len() * self.meta.feature_dim());
        for _ in 0..labels.len() {
            r.next_raw(&mut buf)?;
            super::npy::decode_f64(r.dtype, &buf, &mut x);
        }
        let x = ndarray::Array2::from_shape_vec((labels.len(), self.meta.feature_dim()), x)
            .map_err(|e| invalid(&self.features_path(), e.to_string()))?;
        let y = labels.iter().map(|&l| l as f64).collect();
        Ok((x, y))
    }

    /// Features and labels of several datasets of the same arm pair, one after another
    /// (e.g. grid pairs and off-grid random pairs for one boundary). Every dataset must
    /// have the first one's setup and feature names.
    pub fn load_xy_union(
        sets: &[ScaDataset],
    ) -> Result<(ndarray::Array2<f64>, ndarray::Array1<f64>), DatasetError> {
        let first = sets
            .first()
            .ok_or_else(|| DatasetError::Usage("no training dataset given".into()))?;
        for s in &sets[1..] {
            if s.meta.feature_names != first.meta.feature_names {
                return Err(invalid(
                    &s.dir.join(META),
                    format!(
                        "feature_names: expected those of {} ({} features)",
                        first.dir.display(),
                        first.meta.feature_dim()
                    ),
                ));
            }
            if s.meta.setup.sha256 != first.meta.setup.sha256 {
                return Err(invalid(
                    &s.dir.join(META),
                    format!(
                        "setup.sha256: expected the setup of {} ({})",
                        first.dir.display(),
                        &first.meta.setup.sha256[..12]
                    ),
                ));
            }
        }
        let parts = sets
            .iter()
            .map(|s| s.load_xy())
            .collect::<Result<Vec<_>, _>>()?;
        let xs: Vec<_> = parts.iter().map(|(x, _)| x.view()).collect();
        let ys: Vec<_> = parts.iter().map(|(_, y)| y.view()).collect();
        let x = ndarray::concatenate(ndarray::Axis(0), &xs)
            .map_err(|e| invalid(&first.dir, e.to_string()))?;
        let y = ndarray::concatenate(ndarray::Axis(0), &ys)
            .map_err(|e| invalid(&first.dir, e.to_string()))?;
        Ok((x, y))
    }

    /// The identity of a union of datasets: [`ScaDataset::identity_hash`] of a single
    /// one, else SHA-256 of their identity hashes joined by newlines, in order.
    pub fn union_identity_hash(sets: &[ScaDataset]) -> Result<String, DatasetError> {
        if let [one] = sets {
            return one.identity_hash();
        }
        let hashes = sets
            .iter()
            .map(|s| s.identity_hash())
            .collect::<Result<Vec<_>, _>>()?;
        Ok(sha256_hex(hashes.join("\n").as_bytes()))
    }

    /// SHA-256 of `meta.json`: the dataset's identity (it records the setup hash, the
    /// sampling parameters, the counts and any split or subsample).
    pub fn identity_hash(&self) -> Result<String, DatasetError> {
        let p = self.dir.join(META);
        Ok(sha256_hex(&std::fs::read(&p).map_err(io(&p))?))
    }

    /// The arrays present (one row per pair), with their file names.
    fn arrays(&self) -> Vec<&'static str> {
        let mut a = vec![FEATURES, LABELS];
        if self.meta.has_pairs {
            a.push(PAIRS);
        }
        if self.meta.joint_names.is_some() {
            a.push(JOINTS);
        }
        if self.meta.has_multiplicity {
            a.push(MULTIPLICITY);
        }
        a
    }

    /// The key that orders rows for selection: the pair hash of the grid indices (stable
    /// across shards and subsets) or of the row number.
    fn row_keys(&self, seed: u64) -> Result<Vec<u64>, DatasetError> {
        Ok(match self.pairs()? {
            Some(p) => p.iter().map(|[a, b]| pair_hash(seed, *a, *b)).collect(),
            None => (0..self.meta.rows)
                .map(|i| pair_hash(seed, u64::MAX, i))
                .collect(),
        })
    }
}

/// Copies the rows where `keep[i]` from `sources` (in order) into a new dataset at `dest`.
fn write_rows(
    sources: &[&ScaDataset],
    keep: &[Vec<bool>],
    meta: &ScaMeta,
    dest: &Path,
    force: bool,
) -> Result<PathBuf, DatasetError> {
    let out = super::output::create_dataset_dir(dest, force)?;
    let mut sums = Checksums::new();
    for name in sources[0].arrays() {
        let mut writer: Option<NpyWriter> = None;
        for (src, keep) in sources.iter().zip(keep) {
            let mut r = src.reader(name)?;
            let w = match &mut writer {
                Some(w) => w,
                None => writer.insert(NpyWriter::create(&out.path().join(name), r.dtype, r.cols)?),
            };
            let mut buf = vec![0u8; r.row_len()];
            for k in keep {
                r.next_raw(&mut buf)?;
                if *k {
                    w.push_raw(&buf)?;
                }
            }
        }
        if let Some(w) = writer {
            if w.rows() != meta.rows {
                return Err(invalid(dest, "row count mismatch while copying"));
            }
            sums.insert(name.into(), crc_hex(w.finish()?));
        }
    }
    if sources[0].meta.has_equivalents {
        // Per arm, not per row: the same in every shard and every subset.
        let from = sources[0].dir.join(EQUIVALENTS);
        let to = out.path().join(EQUIVALENTS);
        std::fs::copy(&from, &to).map_err(io(&from))?;
    }
    let mut meta = meta.clone();
    meta.checksums = Some(sums);
    write_meta(out.path(), &meta)?;
    Ok(out.commit()?)
}

/// Marks, per label, the `quota[label]` rows with the smallest keys, and with them every
/// other row of the last key taken: rows of one key (one feature vector) stay together,
/// so a quota may be exceeded by the rest of a group.
fn choose_groups_by_key(labels: &[i8], keys: &[u64], quota: [u64; 2]) -> Vec<bool> {
    let mut chosen = choose_by_key(labels, keys, quota);
    for li in 0..2 {
        let label = [-1i8, 1][li];
        let last = labels
            .iter()
            .zip(keys)
            .zip(&chosen)
            .filter(|((l, _), c)| **l == label && **c)
            .map(|((_, k), _)| *k)
            .max();
        if let Some(last) = last {
            for (c, (l, k)) in chosen.iter_mut().zip(labels.iter().zip(keys)) {
                *c |= *l == label && *k == last;
            }
        }
    }
    chosen
}

/// Marks, per label, the `quota[label]` rows with the smallest keys.
fn choose_by_key(labels: &[i8], keys: &[u64], quota: [u64; 2]) -> Vec<bool> {
    let mut chosen = vec![false; labels.len()];
    for (li, label) in [BoundaryLabel::Collided, BoundaryLabel::Boundary]
        .iter()
        .enumerate()
    {
        let mut rows: Vec<(u64, usize)> = labels
            .iter()
            .enumerate()
            .filter(|(_, l)| **l == label.as_i8())
            .map(|(i, _)| (keys[i], i))
            .collect();
        let q = (quota[li] as usize).min(rows.len());
        if q < rows.len() {
            rows.select_nth_unstable(q);
        }
        for &(_, i) in &rows[..q] {
            chosen[i] = true;
        }
    }
    chosen
}

fn count_labels(labels: &[i8]) -> [u64; 2] {
    let c = labels.iter().filter(|l| **l == -1).count() as u64;
    [c, labels.len() as u64 - c]
}

fn derived(
    ds: &ScaDataset,
    chosen: &[bool],
    labels: &[i8],
    op: Derivation,
) -> Result<ScaMeta, DatasetError> {
    let mut meta = ds.meta.clone();
    let kept: Vec<i8> = labels
        .iter()
        .zip(chosen)
        .filter(|(_, c)| **c)
        .map(|(l, _)| *l)
        .collect();
    meta.counts.kept = LabelCounts::from_array(count_labels(&kept));
    if meta.counts.kept_multiplicity.is_some() {
        let m = ds.multiplicity()?;
        meta.counts.kept_multiplicity = Some(multiplicity_counts(labels, &m, chosen));
    }
    meta.rows = kept.len() as u64;
    meta.derived_from.push(op);
    Ok(meta)
}

/// Sums of the multiplicities of the chosen rows, per label.
fn multiplicity_counts(labels: &[i8], multiplicity: &[u64], chosen: &[bool]) -> LabelCounts {
    let mut sum = [0u64; 2];
    for ((l, m), c) in labels.iter().zip(multiplicity).zip(chosen) {
        if *c {
            sum[(*l == 1) as usize] += m;
        }
    }
    LabelCounts::from_array(sum)
}

/// Stratified, deterministic, disjoint split: per label, `round(f * n_label)` rows
/// (those with the smallest feature keys under `seed`, see
/// [`ScaDataset::feature_keys`]) go to `PREFIX-test`, the rest to `PREFIX-train`. Rows
/// with one feature vector go to the same half, so no test row's features occur in the
/// training half. Returns the two paths.
pub fn split(
    ds: &ScaDataset,
    test_fraction: f64,
    seed: u64,
    prefix: &Path,
    force: bool,
) -> Result<[PathBuf; 2], DatasetError> {
    if !(test_fraction > 0.0 && test_fraction < 1.0) {
        return Err(DatasetError::Usage(format!(
            "--test-fraction: expected a fraction in (0, 1), got {test_fraction}"
        )));
    }
    let labels = ds.labels()?;
    let keys = ds.feature_keys(seed)?;
    let counts = count_labels(&labels);
    let quota = counts.map(|c| (c as f64 * test_fraction).round() as u64);
    let test = choose_groups_by_key(&labels, &keys, quota);
    let train: Vec<bool> = test.iter().map(|t| !t).collect();
    let name = |suffix: &str| {
        let mut s = prefix.as_os_str().to_owned();
        s.push(suffix);
        PathBuf::from(s)
    };
    let (train_path, test_path) = (name("-train"), name("-test"));
    for p in [&train_path, &test_path] {
        super::output::check_destination(p, force, super::output::DATASET)?;
    }
    let op = |part: &str| Derivation {
        operation: format!("split:{part}"),
        source_rows: ds.meta.rows,
        seed,
        parameter: test_fraction,
    };
    let train_meta = derived(ds, &train, &labels, op("train"))?;
    let test_meta = derived(ds, &test, &labels, op("test"))?;
    let a = write_rows(&[ds], &[train], &train_meta, &train_path, force)?;
    let b = write_rows(&[ds], &[test], &test_meta, &test_path, force)?;
    Ok([a, b])
}

/// A stratified subsample of `n` rows: each label keeps its share of `n` (rounded, the
/// remainder to the boundary class), chosen by smallest feature key under `seed`, so
/// subsamples of two disjoint halves stay disjoint in features and rows of one feature
/// vector are taken together (the last group may add a few rows over `n`).
pub fn subsample(
    ds: &ScaDataset,
    n: u64,
    seed: u64,
    dest: &Path,
    force: bool,
) -> Result<PathBuf, DatasetError> {
    let labels = ds.labels()?;
    let counts = count_labels(&labels);
    let total = counts[0] + counts[1];
    if n == 0 || n > total {
        return Err(DatasetError::Usage(format!(
            "-n: expected 1..={total} (the dataset's rows), got {n}"
        )));
    }
    let collided = ((n as f64) * counts[0] as f64 / total as f64).round() as u64;
    let quota = [
        collided.min(counts[0]),
        (n - collided.min(counts[0])).min(counts[1]),
    ];
    let keys = ds.feature_keys(seed)?;
    let chosen = choose_groups_by_key(&labels, &keys, quota);
    let meta = derived(
        ds,
        &chosen,
        &labels,
        Derivation {
            operation: "subsample".into(),
            source_rows: ds.meta.rows,
            seed,
            parameter: n as f64,
        },
    )?;
    write_rows(&[ds], &[chosen], &meta, dest, force)
}

/// Merges the shards 1..=N of one sampling run into the dataset the unsharded run
/// writes, byte for byte.
pub fn merge(shards: &[ScaDataset], dest: &Path, force: bool) -> Result<PathBuf, DatasetError> {
    let first = shards
        .first()
        .ok_or_else(|| DatasetError::Usage("merge: no shards given".into()))?;
    let count = match first.meta.shard {
        Some(s) => s.count,
        None => return Err(invalid(&first.dir, "not a shard (no shard in meta.json)")),
    };
    let mut ordered: Vec<Option<&ScaDataset>> = vec![None; count];
    for s in shards {
        let sh = s
            .meta
            .shard
            .ok_or_else(|| invalid(&s.dir, "not a shard (no shard in meta.json)"))?;
        if sh.count != count {
            return Err(invalid(
                &s.dir,
                format!("shard of {} parts, others have {count}", sh.count),
            ));
        }
        if s.meta.merge_key() != first.meta.merge_key() {
            let json = |m: &ScaMeta| serde_json::to_value(m.merge_key()).unwrap_or_default();
            return Err(invalid(
                &s.dir,
                format!(
                    "was sampled with other inputs than {}: {}",
                    first.dir.display(),
                    differences(&json(&s.meta), &json(&first.meta), 3).join("; ")
                ),
            ));
        }
        if ordered[sh.index - 1].replace(s).is_some() {
            return Err(invalid(
                &s.dir,
                format!("shard {}/{count} given twice", sh.index),
            ));
        }
    }
    if let Some(missing) = ordered.iter().position(Option::is_none) {
        return Err(DatasetError::Usage(format!(
            "merge: shard {}/{count} is missing",
            missing + 1
        )));
    }
    let ordered: Vec<&ScaDataset> = ordered.into_iter().map(|s| s.expect("checked")).collect();
    let mut meta = first.meta.merge_key();
    let mut labelled_multiplicity = LabelCounts::default();
    for s in &ordered {
        meta.counts.decided += s.meta.counts.decided;
        meta.counts.labelled.add(&s.meta.counts.labelled);
        if let Some(m) = &s.meta.counts.labelled_multiplicity {
            labelled_multiplicity.add(m);
        }
    }
    let with_multiplicity = first.meta.counts.labelled_multiplicity.is_some();
    meta.counts.labelled_multiplicity = with_multiplicity.then_some(labelled_multiplicity);
    // A bounded subsample is global: keep the smallest hashes over all shards.
    let (keep, kept) = match &first.meta.sampling {
        Sampling::Grid {
            subsample: SubsampleSpec::MaxPerLabel(n),
            seed,
            ..
        } => {
            let mut labels = Vec::new();
            let mut keys = Vec::new();
            let mut multiplicity = Vec::new();
            for s in &ordered {
                labels.extend(s.labels()?);
                keys.extend(s.row_keys(*seed)?);
                multiplicity.extend(s.multiplicity()?);
            }
            let chosen = choose_by_key(&labels, &keys, [*n, *n]);
            meta.counts.kept_multiplicity =
                with_multiplicity.then(|| multiplicity_counts(&labels, &multiplicity, &chosen));
            let mut kept = [0u64; 2];
            for (l, c) in labels.iter().zip(&chosen) {
                if *c {
                    kept[(*l == 1) as usize] += 1;
                }
            }
            let mut offset = 0;
            let keep: Vec<Vec<bool>> = ordered
                .iter()
                .map(|s| {
                    let part = chosen[offset..offset + s.meta.rows as usize].to_vec();
                    offset += s.meta.rows as usize;
                    part
                })
                .collect();
            (keep, kept)
        }
        _ => {
            let mut kept = LabelCounts::default();
            let mut kept_multiplicity = LabelCounts::default();
            for s in &ordered {
                kept.add(&s.meta.counts.kept);
                if let Some(m) = &s.meta.counts.kept_multiplicity {
                    kept_multiplicity.add(m);
                }
            }
            meta.counts.kept_multiplicity = with_multiplicity.then_some(kept_multiplicity);
            (
                ordered
                    .iter()
                    .map(|s| vec![true; s.meta.rows as usize])
                    .collect(),
                [kept.collided, kept.boundary],
            )
        }
    };
    meta.counts.kept = LabelCounts::from_array(kept);
    meta.rows = kept[0] + kept[1];
    write_rows(&ordered, &keep, &meta, dest, force)
}

/// Text formats for other tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// Header row of feature names then `label`; one row per pair.
    Csv,
    /// SVM-light / libsvm: `+1 1:x 2:y ...` (1-based feature indices).
    SvmLight,
}

/// Writes the dataset as CSV or SVM-light text.
pub fn export(
    ds: &ScaDataset,
    format: ExportFormat,
    dest: &Path,
    force: bool,
) -> Result<PathBuf, DatasetError> {
    let (out, file) = AtomicFile::create(dest, force)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
    let labels = ds.labels()?;
    let mut r = ds.features_reader()?;
    let mut buf = vec![0u8; r.row_len()];
    let mut row = Vec::with_capacity(ds.meta.feature_dim());
    let werr = io(dest);
    let mut line = String::with_capacity(1024);
    if format == ExportFormat::Csv {
        line.push_str(&ds.meta.feature_names.join(","));
        line.push_str(",label\n");
    }
    for l in labels {
        r.next_raw(&mut buf)?;
        row.clear();
        super::npy::decode_f64(Dtype::F32, &buf, &mut row);
        use std::fmt::Write as _;
        match format {
            ExportFormat::Csv => {
                for v in &row {
                    let _ = write!(line, "{},", *v as f32);
                }
                let _ = writeln!(line, "{l}");
            }
            ExportFormat::SvmLight => {
                line.push_str(if l > 0 { "+1" } else { "-1" });
                for (k, v) in row.iter().enumerate() {
                    let _ = write!(line, " {}:{}", k + 1, *v as f32);
                }
                line.push('\n');
            }
        }
        if line.len() > 1 << 16 {
            w.write_all(line.as_bytes()).map_err(io(dest))?;
            line.clear();
        }
    }
    w.write_all(line.as_bytes()).map_err(io(dest))?;
    let file = w.into_inner().map_err(|e| DatasetError::Io {
        path: dest.to_path_buf(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(werr)?;
    Ok(out.commit()?)
}

fn grid_values(prep: &PreparedPair<'_>) -> [Vec<Vec<f64>>; 2] {
    prep.grids.each_ref().map(|g| {
        g.grid
            .axes()
            .iter()
            .zip(g.arm.arm.robot.joints())
            .map(|(axis, j)| match j.kind {
                JointKind::Revolute => axis.iter().map(|v| v.to_degrees()).collect(),
                JointKind::Prismatic => axis.clone(),
            })
            .collect()
    })
}

/// What `meta.json` records of a grid sampling run.
fn grid_sampling(params: &GridSampleParams, prep: &PreparedPair<'_>) -> Sampling {
    Sampling::Grid {
        step_deg: params.step.map(f64::to_degrees),
        grids: grid_values(prep),
        subsample: params.subsample.into(),
        seed: params.seed,
        rows: params.rows,
    }
}

/// Sub-directory name of an arm pair when a setup has several.
pub fn pair_dir_name(setup: &Setup, pair: usize) -> String {
    let (i, j) = setup.pairs[pair];
    format!("{}-{}", setup.arms[i].arm.name, setup.arms[j].arm.name)
}

/// Where each arm pair's dataset goes under `root`: the root itself for a single pair,
/// `root/<first>-<second>` otherwise.
fn pair_path(setup: &Setup, pair: usize, root: &Path) -> PathBuf {
    if setup.pairs.len() == 1 {
        root.to_path_buf()
    } else {
        root.join(pair_dir_name(setup, pair))
    }
}

/// One arm pair's result of [`sample_grid_to_dir`] / [`sample_random_to_dir`].
#[derive(Debug, Clone)]
pub struct WrittenDataset {
    pub path: PathBuf,
    pub summary: SampleSummary,
}

/// Samples every arm pair of `setup` on the grid and writes one dataset per pair under
/// `dest` (see [`pair_path`]), atomically. `progress(pair, done, total)`.
pub fn sample_grid_to_dir(
    setup: &Setup,
    params: &GridSampleParams,
    dest: &Path,
    force: bool,
    progress: &mut dyn FnMut(usize, u64, u64),
) -> Result<Vec<WrittenDataset>, DatasetError> {
    params
        .check()
        .map_err(|e| DatasetError::Usage(e.to_string()))?;
    let out = super::output::create_dataset_dir(dest, force)?;
    let mut written = Vec::new();
    for pair in 0..setup.pairs.len() {
        let prep = PreparedPair::new(setup, pair, params.step, params.keep_joints, params.rows)
            .map_err(|e| DatasetError::Usage(e.to_string()))?;
        let meta = ScaMeta::new(
            setup,
            pair,
            grid_sampling(params, &prep),
            params.keep_joints,
        );
        let dir = pair_path(setup, pair, out.path());
        let mut writer = ScaWriter::create(&dir, &meta)?;
        let summary = prep
            .sample_grid(params, &mut writer, &mut |d, t| progress(pair, d, t))
            .map_err(sample_error)?;
        if meta.has_equivalents {
            writer.write_equivalents(&prep)?;
        }
        writer.finish(&meta.with_summary(&summary, params.shard))?;
        written.push(WrittenDataset {
            path: pair_path(setup, pair, dest),
            summary,
        });
    }
    out.commit()?;
    Ok(written)
}

/// Samples `count` random configuration pairs per arm pair (off the grid) and writes
/// the kept ones, with joint values, like [`sample_grid_to_dir`].
pub fn sample_random_to_dir(
    setup: &Setup,
    count: u64,
    seed: u64,
    dest: &Path,
    force: bool,
    progress: &mut dyn FnMut(usize, u64, u64),
) -> Result<Vec<WrittenDataset>, DatasetError> {
    if count == 0 {
        return Err(DatasetError::Usage(
            "--random: expected at least 1 pair".into(),
        ));
    }
    let out = super::output::create_dataset_dir(dest, force)?;
    let mut written = Vec::new();
    for pair in 0..setup.pairs.len() {
        let sampling = Sampling::Random {
            drawn: count,
            drawn_passing_filters: 0,
            seed,
        };
        let meta = ScaMeta::new(setup, pair, sampling, true);
        let dir = pair_path(setup, pair, out.path());
        let mut writer = ScaWriter::create(&dir, &meta)?;
        let summary =
            crate::sca::sample_random(setup, pair, count, seed, &mut writer, &mut |d, t| {
                progress(pair, d, t)
            })
            .map_err(sample_error)?;
        let mut meta = meta.with_summary(&summary, None);
        meta.sampling = Sampling::Random {
            drawn: count,
            drawn_passing_filters: summary.drawn_passing_filters.unwrap_or(0),
            seed,
        };
        writer.finish(&meta)?;
        written.push(WrittenDataset {
            path: pair_path(setup, pair, dest),
            summary,
        });
    }
    out.commit()?;
    Ok(written)
}

/// True when `dest` holds the dataset [`sample_grid_to_dir`] would write for these
/// inputs (same setup and robot texts, same sampling parameters), so it can be skipped.
pub fn grid_dataset_is_current(setup: &Setup, params: &GridSampleParams, dest: &Path) -> bool {
    (0..setup.pairs.len()).all(|pair| {
        let Ok(ds) = ScaDataset::open(&pair_path(setup, pair, dest)) else {
            return false;
        };
        let Ok(prep) = PreparedPair::new(setup, pair, params.step, params.keep_joints, params.rows)
        else {
            return false;
        };
        let mut want = ScaMeta::new(
            setup,
            pair,
            grid_sampling(params, &prep),
            params.keep_joints,
        );
        want.shard = params.shard;
        let mut have = ds.meta.clone();
        have.counts = want.counts.clone();
        have.rows = 0;
        have.checksums = None;
        have.tool_version = want.tool_version.clone();
        ds.meta.derived_from.is_empty() && have == want
    })
}

fn sample_error(e: SampleError) -> DatasetError {
    match e {
        SampleError::Sink(m) => DatasetError::Write(m),
        other => DatasetError::Usage(other.to_string()),
    }
}
