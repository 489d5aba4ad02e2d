//! SCA sampling against REFERENCE.md §8, and the invariances the dataset relies on:
//! pruned = brute force, shards concatenate to the whole, threads do not matter.

use tandem::kinematics::Setup;
use tandem::sca::{
    GridSampleParams, PairRecord, PairSink, PairingMode, PreparedPair, Shard, Subsample,
};

/// Keeps a digest of everything written, in order.
#[derive(Default)]
struct Collect {
    rows: Vec<([u64; 2], i8)>,
    feature_sum: f64,
}

impl PairSink for Collect {
    fn write(&mut self, r: &PairRecord<'_>) -> Result<(), String> {
        self.rows.push((r.grid.unwrap(), r.label.as_i8()));
        self.feature_sum += r.features.iter().flat_map(|f| f.iter()).map(|&v| v as f64).sum::<f64>();
        Ok(())
    }
}

fn params(mode: PairingMode) -> GridSampleParams {
    GridSampleParams {
        step: Some(40f64.to_radians()),
        mode,
        keep_joints: false,
        shard: None,
        subsample: Subsample::All,
        seed: 7,
    }
}

fn run(prep: &PreparedPair<'_>, p: &GridSampleParams) -> (Collect, tandem::sca::SampleSummary) {
    let mut sink = Collect::default();
    let s = prep.sample_grid(p, &mut sink, &mut |_, _| {}).unwrap();
    (sink, s)
}

#[test]
fn counts_at_40_deg_match_reference_and_brute_force() {
    let setup = Setup::embedded_default().unwrap();
    let prep = PreparedPair::new(&setup, 0, Some(40f64.to_radians()), false).unwrap();
    let (pruned, s) = run(&prep, &params(PairingMode::Pruned));
    assert_eq!(s.accepted_configurations, [9286, 9286]);
    assert_eq!(s.decided, 86_229_796);
    assert_eq!(s.labelled, [351_780, 379_852]);
    assert_eq!(s.kept, s.labelled);
    assert!(s.examined < s.decided / 20, "examined {} of {}", s.examined, s.decided);
    let (brute, b) = run(&prep, &params(PairingMode::BruteForce));
    assert_eq!(b.examined, b.decided);
    assert_eq!(b.labelled, s.labelled);
    assert_eq!(pruned.rows, brute.rows);
    assert_eq!(pruned.feature_sum, brute.feature_sum);
}
