//! SCA sampling against docs/REFERENCE-FACTS.md, and the invariances the dataset relies on:
//! pruned = brute force, shards concatenate to the whole, threads do not matter, and
//! distinct rows are exactly the brute-force rows deduplicated.

use std::collections::BTreeMap;

use tandem::kinematics::Setup;
use tandem::sca::{
    feature_bits, GridSampleParams, PairRows, PairSink, PairingMode, PreparedPair, RowSelection,
    Shard, Subsample,
};

/// Keeps a digest of everything written, in order.
#[derive(Default)]
struct Collect {
    rows: Vec<([u64; 2], i8)>,
    feature_sum: f64,
}

impl PairSink for Collect {
    fn write(&mut self, rows: &PairRows<'_>) -> Result<(), String> {
        for i in 0..rows.len() {
            self.rows
                .push((rows.grid(i).unwrap(), rows.label(i).as_i8()));
            self.feature_sum += rows
                .features(i)
                .iter()
                .flat_map(|f| f.iter())
                .map(|&v| v as f64)
                .sum::<f64>();
        }
        Ok(())
    }
}

fn params(mode: PairingMode) -> GridSampleParams {
    GridSampleParams {
        step: Some(40f64.to_radians()),
        mode,
        rows: RowSelection::All,
        keep_joints: false,
        shard: None,
        subsample: Subsample::All,
        seed: 7,
    }
}

/// Both arms of the default setup's pair on a `step_deg` grid, without joints.
fn prepare(setup: &Setup, step_deg: f64, rows: RowSelection) -> PreparedPair<'_> {
    PreparedPair::new(setup, 0, Some(step_deg.to_radians()), false, rows).unwrap()
}

fn run(prep: &PreparedPair<'_>, p: &GridSampleParams) -> (Collect, tandem::sca::SampleSummary) {
    let mut sink = Collect::default();
    let s = prep.sample_grid(p, &mut sink, &mut |_, _| {}).unwrap();
    (sink, s)
}

#[test]
fn counts_at_40_deg_match_reference_and_brute_force() {
    let setup = Setup::embedded_default().unwrap();
    let prep = prepare(&setup, 40.0, RowSelection::All);
    let (pruned, s) = run(&prep, &params(PairingMode::Pruned));
    assert_eq!(s.accepted_configurations, [9286, 9286]);
    assert_eq!(s.decided, 86_229_796);
    assert_eq!(s.labelled, [351_780, 379_852]);
    assert_eq!(s.kept, s.labelled);
    assert!(
        s.examined < s.decided / 20,
        "examined {} of {}",
        s.examined,
        s.decided
    );
    let (brute, b) = run(&prep, &params(PairingMode::BruteForce));
    assert_eq!(b.examined, b.decided);
    assert_eq!(b.labelled, s.labelled);
    assert_eq!(pruned.rows, brute.rows);
    assert_eq!(pruned.feature_sum, brute.feature_sum);
}

/// Every written row keyed by its feature bits: label and summed multiplicity.
#[derive(Default)]
struct ByFeatures {
    rows: u64,
    seen: BTreeMap<Vec<u32>, (i8, u64)>,
}

impl PairSink for ByFeatures {
    fn write(&mut self, rows: &PairRows<'_>) -> Result<(), String> {
        for i in 0..rows.len() {
            self.rows += 1;
            let key: Vec<u32> = rows
                .features(i)
                .iter()
                .flat_map(|f| f.iter())
                .map(|&v| feature_bits(v))
                .collect();
            let label = rows.label(i).as_i8();
            let e = self.seen.entry(key).or_insert((label, 0));
            assert_eq!(e.0, label, "one feature vector with two labels");
            e.1 += rows.multiplicity(i);
        }
        Ok(())
    }
}

/// The distinct rows (pruned) are today's brute-force rows deduplicated: the same
/// feature vectors with the same labels, each written once, its multiplicity the
/// number of brute-force rows that repeat it.
#[test]
fn distinct_rows_are_the_brute_force_rows_deduplicated_at_40_deg() {
    let setup = Setup::embedded_default().unwrap();
    let all = prepare(&setup, 40.0, RowSelection::All);
    let mut brute = ByFeatures::default();
    all.sample_grid(&params(PairingMode::BruteForce), &mut brute, &mut |_, _| {})
        .unwrap();
    assert_eq!(brute.rows, 731_632);
    let distinct = prepare(&setup, 40.0, RowSelection::Distinct);
    let mut p = params(PairingMode::Pruned);
    p.rows = RowSelection::Distinct;
    let mut dedup = ByFeatures::default();
    let s = distinct
        .sample_grid(&p, &mut dedup, &mut |_, _| {})
        .unwrap();
    assert_eq!(
        dedup.rows,
        dedup.seen.len() as u64,
        "a feature vector written twice"
    );
    assert_eq!(dedup.rows, brute.seen.len() as u64);
    assert!(
        dedup.seen == brute.seen,
        "distinct rows differ from brute force deduplicated"
    );
    assert_eq!(s.accepted_configurations, [9286, 9286]);
    assert!(s.distinct_configurations[0] < 9286 / 2);
    assert_eq!(s.labelled_multiplicity, [351_780, 379_852]);
    assert_eq!(s.kept[0] + s.kept[1], dedup.rows);
    // Brute force over the distinct configurations agrees with the pruned run.
    p.mode = PairingMode::BruteForce;
    let mut dedup_brute = ByFeatures::default();
    distinct
        .sample_grid(&p, &mut dedup_brute, &mut |_, _| {})
        .unwrap();
    assert!(dedup_brute.seen == dedup.seen);
}

#[test]
fn counts_at_30_deg_match_reference() {
    let setup = Setup::embedded_default().unwrap();
    let prep = prepare(&setup, 30.0, RowSelection::All);
    let mut p = params(PairingMode::Pruned);
    p.step = Some(30f64.to_radians());
    let (_, s) = run(&prep, &p);
    assert_eq!(s.accepted_configurations, [27_992, 27_992]);
    assert_eq!(s.decided, 783_552_064);
    assert_eq!(s.labelled, [3_097_536, 3_334_464]);
}

/// Slow (brute force labels 7.8e8 pairs): `cargo test --release --test it sca:: -- --ignored`.
#[test]
#[ignore]
fn pruned_equals_brute_force_at_30_deg() {
    let setup = Setup::embedded_default().unwrap();
    let prep = prepare(&setup, 30.0, RowSelection::All);
    let mut p = params(PairingMode::Pruned);
    p.step = Some(30f64.to_radians());
    let (pruned, _) = run(&prep, &p);
    p.mode = PairingMode::BruteForce;
    let (brute, _) = run(&prep, &p);
    assert_eq!(pruned.rows, brute.rows);
    assert_eq!(pruned.feature_sum, brute.feature_sum);
}

#[test]
fn shards_partition_the_first_arm() {
    for n in [1usize, 3, 7] {
        let mut covered = Vec::new();
        for i in 1..=n {
            covered.extend(Shard::new(i, n).unwrap().range(100));
        }
        assert_eq!(covered, (0..100).collect::<Vec<_>>());
    }
    assert!(Shard::new(0, 3).is_err());
    assert!(Shard::new(4, 3).is_err());
}

#[test]
fn max_per_label_keeps_the_smallest_hashes_of_each_label() {
    let setup = Setup::embedded_default().unwrap();
    let prep = prepare(&setup, 40.0, RowSelection::All);
    let (all, _) = run(&prep, &params(PairingMode::Pruned));
    let mut p = params(PairingMode::Pruned);
    p.subsample = Subsample::MaxPerLabel(5000);
    let (sub, s) = run(&prep, &p);
    assert_eq!(s.kept, [5000, 5000]);
    assert_eq!(s.labelled, [351_780, 379_852]);
    // The same selection computed directly from the full output.
    let mut want = Vec::new();
    for label in [-1i8, 1] {
        let mut rows: Vec<_> = all
            .rows
            .iter()
            .filter(|r| r.1 == label)
            .map(|r| (tandem::sca::pair_hash(7, r.0[0], r.0[1]), r.0))
            .collect();
        rows.sort();
        want.extend(rows[..5000].iter().map(|r| (r.1, label)));
    }
    want.sort();
    assert_eq!(sub.rows, want);
}

/// Fails on its `fail_at`-th run of rows.
struct Failing {
    fail_at: usize,
    calls: usize,
}

impl PairSink for Failing {
    fn write(&mut self, _rows: &PairRows<'_>) -> Result<(), String> {
        self.calls += 1;
        if self.calls == self.fail_at {
            return Err("disk full".into());
        }
        Ok(())
    }
}

/// The sink runs on its own thread while labelling goes on: its first error stops the
/// run and is returned, whether it comes early or on the last rows.
#[test]
fn a_sink_error_stops_sampling_and_is_returned() {
    let setup = Setup::embedded_default().unwrap();
    let prep = prepare(&setup, 40.0, RowSelection::All);
    let mut total = Failing {
        fail_at: usize::MAX,
        calls: 0,
    };
    prep.sample_grid(&params(PairingMode::Pruned), &mut total, &mut |_, _| {})
        .unwrap();
    for fail_at in [1, total.calls / 2, total.calls] {
        let mut sink = Failing { fail_at, calls: 0 };
        let e = prep
            .sample_grid(&params(PairingMode::Pruned), &mut sink, &mut |_, _| {})
            .expect_err("the sink failed");
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(sink.calls, fail_at, "writes after the failure");
    }
    // With a per-label maximum the rows are written at the end, from the caller's thread.
    let mut p = params(PairingMode::Pruned);
    p.subsample = Subsample::MaxPerLabel(100);
    let mut sink = Failing {
        fail_at: 1,
        calls: 0,
    };
    assert!(prep.sample_grid(&p, &mut sink, &mut |_, _| {}).is_err());
}

/// With joints kept, every accepted configuration names its representative, which has
/// the same points; multiplicities count them.
#[test]
fn collapsed_configurations_record_their_equivalents() {
    let setup = Setup::embedded_default().unwrap();
    let step = Some(40f64.to_radians());
    let all = PreparedPair::new(&setup, 0, step, true, RowSelection::All).unwrap();
    let distinct = PreparedPair::new(&setup, 0, step, true, RowSelection::Distinct).unwrap();
    for (a, d) in all.configs.iter().zip(&distinct.configs) {
        let eq = d.equivalents.as_ref().unwrap();
        assert_eq!(eq.len(), a.len());
        let position =
            |grid: u64, set: &tandem::sca::ArmConfigs| set.grid_index.binary_search(&grid).unwrap();
        let mut counted = vec![0u64; d.len()];
        for (c, &[grid, representative]) in eq.iter().enumerate() {
            assert_eq!(grid, a.grid_index[c]);
            let r = position(representative, d);
            counted[r] += 1;
            let bits = |v: &[f32]| v.iter().map(|&x| feature_bits(x)).collect::<Vec<_>>();
            assert_eq!(bits(a.features_of(c)), bits(d.features_of(r)));
        }
        assert_eq!(counted, d.multiplicity);
        assert!(d.len() < a.len());
    }
}
