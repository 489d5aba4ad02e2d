//! Merging the shards of one sampling run (on the grid or off it) into the dataset the
//! unsharded run writes, byte for byte, and telling which inputs two shards disagree on.

use std::path::{Path, PathBuf};

use super::error::{invalid, DatasetError};
use super::meta::{LabelCounts, Sampling, ScaMeta, SubsampleSpec};
use super::read::ScaDataset;
use super::split::{choose_by_key, multiplicity_counts};
use super::write::write_rows;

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
    if let Sampling::Random {
        drawn_passing_filters,
        ..
    } = &mut meta.sampling
    {
        let mut accepted = [0u64; 2];
        for s in &ordered {
            if let Sampling::Random {
                drawn_passing_filters: p,
                ..
            } = s.meta.sampling
            {
                *drawn_passing_filters += p;
            }
            for (a, n) in accepted
                .iter_mut()
                .zip(s.meta.counts.accepted_configurations)
            {
                *a += n;
            }
        }
        meta.counts.accepted_configurations = accepted;
        // Every random draw is its own configuration pair.
        meta.counts.distinct_configurations =
            first.meta.counts.distinct_configurations.map(|_| accepted);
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
