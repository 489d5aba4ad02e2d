//! Writing dataset directories: [`ScaWriter`] streams the sampler's kept pairs into the
//! arrays and finishes them with `meta.json` (checksums recorded); [`write_rows`] copies
//! chosen rows of existing datasets into a new one (splits, subsamples, merges).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::super::npy::{Dtype, NpyError, NpyWriter};
use super::super::output::create_dataset_dir;
use super::error::{invalid, io, DatasetError};
use super::meta::{LabelCounts, ScaMeta};
use super::read::ScaDataset;
use super::{EQUIVALENTS, FEATURES, JOINTS, LABELS, META, MULTIPLICITY, PAIRS};
use crate::sca::{PairRows, PairSink, PreparedPair};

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

/// Copies the rows where `keep[i]` from `sources` (in order) into a new dataset at `dest`.
pub(super) fn write_rows(
    sources: &[&ScaDataset],
    keep: &[Vec<bool>],
    meta: &ScaMeta,
    dest: &Path,
    force: bool,
) -> Result<PathBuf, DatasetError> {
    let out = create_dataset_dir(dest, force)?;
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
