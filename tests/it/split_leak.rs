//! Held-out sets that cannot leak: `dataset split` and `dataset subsample` keep every
//! feature vector on one side, so no test row's features occur in the training half,
//! even on a dataset that repeats feature vectors (`sample sca --all-rows`, where the
//! grid's symmetries repeat most rows) and for off-grid random pairs.

use crate::common::{ok, s, sample_sca, split_dataset};

use std::collections::HashSet;
use std::path::Path;

use tandem::dataset::npy::NpyReader;
use tandem::sca::feature_bits;

/// Every feature row of a dataset as its bits.
fn feature_rows(dir: &Path) -> Vec<Vec<u32>> {
    let mut r = NpyReader::open(&dir.join("features.npy")).unwrap();
    let mut buf = vec![0u8; r.row_len()];
    (0..r.rows)
        .map(|_| {
            r.next_raw(&mut buf).unwrap();
            buf.chunks_exact(4)
                .map(|b| feature_bits(f32::from_le_bytes(b.try_into().unwrap())))
                .collect()
        })
        .collect()
}

fn subsample(ds: &Path, n: &str, out: &Path) {
    ok(&[
        "-q",
        "dataset",
        "subsample",
        s(ds),
        "-n",
        n,
        "--seed",
        "4",
        "-o",
        s(out),
    ]);
}

/// Rows of `test` whose features occur in `train`.
fn shared(train: &Path, test: &Path) -> usize {
    let seen: HashSet<Vec<u32>> = feature_rows(train).into_iter().collect();
    feature_rows(test)
        .iter()
        .filter(|r| seen.contains(*r))
        .count()
}

#[test]
fn no_test_row_of_a_grid_split_occurs_in_the_training_half() {
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("all");
    sample_sca(&ds, &["--step", "40", "--all-rows"]);
    let rows = feature_rows(&ds);
    let distinct: HashSet<&Vec<u32>> = rows.iter().collect();
    // The case that matters: most rows repeat another's features.
    assert!(
        distinct.len() * 2 < rows.len(),
        "{} distinct of {}",
        distinct.len(),
        rows.len()
    );
    let [train, test] = split_dataset(&ds, &d.path().join("sp"), "0.5", "2");
    assert_eq!(shared(&train, &test), 0);
    // Complete: the halves hold every row of the dataset.
    let (a, b) = (feature_rows(&train), feature_rows(&test));
    assert_eq!(a.len() + b.len(), rows.len());
    assert!(!a.is_empty() && !b.is_empty());
    // Subsamples of the halves stay disjoint, and a subsample takes a feature vector's
    // rows together.
    let (sub_train, sub_test) = (d.path().join("tr-5000"), d.path().join("te-5000"));
    subsample(&train, "5000", &sub_train);
    subsample(&test, "5000", &sub_test);
    assert_eq!(shared(&sub_train, &sub_test), 0);
    let sub_rows = feature_rows(&sub_train);
    let sub_distinct: HashSet<&Vec<u32>> = sub_rows.iter().collect();
    let in_train = a.iter().filter(|r| sub_distinct.contains(r)).count();
    assert_eq!(in_train, sub_rows.len());

    // The default (distinct rows) has nothing to leak and splits alike.
    let distinct_ds = d.path().join("distinct");
    sample_sca(&distinct_ds, &["--step", "40"]);
    assert_eq!(feature_rows(&distinct_ds).len(), distinct.len());
    let [train, test] = split_dataset(&distinct_ds, &d.path().join("dp"), "0.5", "2");
    assert_eq!(shared(&train, &test), 0);
}

#[test]
fn no_test_row_of_an_off_grid_split_occurs_in_the_training_half() {
    let d = tempfile::tempdir().unwrap();
    let ds = d.path().join("rnd");
    sample_sca(&ds, &["--random", "300000", "--seed", "5"]);
    let [train, test] = split_dataset(&ds, &d.path().join("rp"), "0.5", "6");
    assert!(feature_rows(&test).len() > 100);
    assert_eq!(shared(&train, &test), 0);
}
