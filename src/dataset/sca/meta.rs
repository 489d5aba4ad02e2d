//! The `meta.json` schema: provenance (setup and robot texts with their hashes, the label
//! rule), how the pairs were drawn ([`Sampling`]), the counts, the derivations (splits,
//! subsamples) and the arrays' checksums.

use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{FORMAT, FORMAT_VERSION};
use crate::kinematics::{BandMeasure, LabelRule, Setup};
use crate::sca::{LabelTruth, RowSelection, SampleSummary, Shard, Subsample};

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

    pub(super) fn add(&mut self, o: &LabelCounts) {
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
    /// What `boundary` bounds; absent (centre distance) in every dataset before
    /// surface bands, so those files stay byte-identical.
    #[serde(default, skip_serializing_if = "BandMeasure::is_centre")]
    pub band: BandMeasure,
    /// Which distance decided the labels; absent (spheres) in sphere-labelled datasets,
    /// so those files stay byte-identical.
    #[serde(default, skip_serializing_if = "LabelTruth::is_spheres")]
    pub truth: LabelTruth,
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
            band: setup.labels.band,
            truth: LabelTruth::Spheres,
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
    pub(super) fn merge_key(&self) -> ScaMeta {
        let mut m = self.clone();
        m.shard = None;
        m.checksums = None;
        m.counts.decided = 0;
        m.counts.labelled = LabelCounts::default();
        m.counts.kept = LabelCounts::default();
        m.counts.labelled_multiplicity = None;
        m.counts.kept_multiplicity = None;
        m.rows = 0;
        // Off the grid, the filters' counts are the shard's draws'; they add up.
        if let Sampling::Random {
            drawn_passing_filters,
            ..
        } = &mut m.sampling
        {
            *drawn_passing_filters = 0;
            m.counts.accepted_configurations = [0; 2];
            m.counts.distinct_configurations = None;
        }
        m
    }
}
