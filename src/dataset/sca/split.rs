//! Stratified, deterministic selections of rows: the train/test split and the
//! subsample (both keep the rows of one feature vector together), and the per-label
//! choice by smallest key that merges of bounded grid shards share.

use std::path::{Path, PathBuf};

use super::super::output::{check_destination, DATASET};
use super::error::DatasetError;
use super::meta::{Derivation, LabelCounts, ScaMeta};
use super::read::ScaDataset;
use super::write::write_rows;
use crate::sca::BoundaryLabel;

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
pub(super) fn choose_by_key(labels: &[i8], keys: &[u64], quota: [u64; 2]) -> Vec<bool> {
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

pub(super) fn count_labels(labels: &[i8]) -> [u64; 2] {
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
pub(super) fn multiplicity_counts(
    labels: &[i8],
    multiplicity: &[u64],
    chosen: &[bool],
) -> LabelCounts {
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
        check_destination(p, force, DATASET)?;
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
