//! Reading dataset directories: [`ScaDataset::open`] checks the arrays against
//! `meta.json`; readers verify each array's CRC-32 as it is streamed; labels, grid
//! indices, multiplicities, feature keys and the features for the learners.

use std::path::{Path, PathBuf};

use super::super::npy::{Dtype, NpyReader};
use super::error::{invalid, io, DatasetError};
use super::meta::{sha256_hex, LabelCounts, ScaMeta};
use super::split::count_labels;
use super::{
    EQUIVALENTS, FEATURES, FORMAT, FORMAT_VERSION, JOINTS, LABELS, META, MULTIPLICITY, PAIRS,
};
use crate::sca::BoundaryLabel;
use crate::util::hash::{feature_key, pair_hash, row_key};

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
        // Another kind of tandem dataset (a workspace set, say) is named as such, not as
        // an unknown field of this one.
        let format = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("format")?.as_str().map(str::to_string));
        if let Some(format) = format.filter(|f| f != FORMAT) {
            return Err(invalid(
                &meta_path,
                format!(
                    "a {format} dataset: expected a {FORMAT} one (made by `tandem sample sca`)"
                ),
            ));
        }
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
            let values = buf
                .chunks_exact(4)
                .map(|v| f32::from_le_bytes(v.try_into().expect("4 bytes")));
            keys.push(feature_key(seed, values));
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
        let mut x = Vec::with_capacity(labels.len() * self.meta.feature_dim());
        self.features_reader()?
            .next_rows_f64(labels.len(), &mut x)?;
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
    pub(super) fn arrays(&self) -> Vec<&'static str> {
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
    pub(super) fn row_keys(&self, seed: u64) -> Result<Vec<u64>, DatasetError> {
        Ok(match self.pairs()? {
            Some(p) => p.iter().map(|[a, b]| pair_hash(seed, *a, *b)).collect(),
            None => (0..self.meta.rows).map(|i| row_key(seed, i)).collect(),
        })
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
