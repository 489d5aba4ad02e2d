//! Spheres of different radii and surface bands changed the label code: the reference
//! iiwa setups must still give byte-identical datasets. `tandem sample sca` of this build
//! against the sha256 of every array file, recorded on 2026-12-20 (commit f7059d8). Until
//! then this test compared with a binary of main from before the label change, which a
//! clone does not have (the test skipped in CI); the digests pin the same bytes anywhere.

use crate::common::{s, tandem};

use sha2::{Digest, Sha256};

/// (setup, --step, dataset directory inside the output, file, sha256) at --seed 3.
const DIGESTS: &[(&str, &str, &str, &str, &str)] = &[
    (
        "dual-iiwa",
        "45",
        "",
        "features.npy",
        "5ba1601f92fe7ea2ed7adaca8bf093fc9dd5149edc5f1c9a59fa6e6699b4ab26",
    ),
    (
        "dual-iiwa",
        "45",
        "",
        "labels.npy",
        "3a2672b03b902b6153d3510d61b732c30e01ffeba0542f610c958653672b0f9d",
    ),
    (
        "dual-iiwa",
        "45",
        "",
        "multiplicity.npy",
        "e9790d008e0803f3979bdbf0ed0513ffaeeb54dfb0e9678a4df9cd90634758ed",
    ),
    (
        "dual-iiwa",
        "45",
        "",
        "pairs.npy",
        "6fced978641ea90c8f370fc7889dfee888c2de57074031292fdbf58124c6796f",
    ),
    (
        "tri-iiwa",
        "60",
        "left-right",
        "features.npy",
        "fead3041073204dde5b0ecb499a4e5f08839ac75d97601f727718282ca2aca5a",
    ),
    (
        "tri-iiwa",
        "60",
        "left-right",
        "labels.npy",
        "2af42a55822586a6c8cf505f52ba1f7fc9709c1d539c9b0d2fb9f57796a84e88",
    ),
    (
        "tri-iiwa",
        "60",
        "left-right",
        "multiplicity.npy",
        "e78928a47116a5d8c41376e8940a70215d6a7e02bfcae0ff79d7b822d8d57324",
    ),
    (
        "tri-iiwa",
        "60",
        "left-right",
        "pairs.npy",
        "46724089fcb6a0ff3ae65b705986a65d142f8e276e422113ac6c237a4f90da4c",
    ),
    (
        "tri-iiwa",
        "60",
        "left-third",
        "features.npy",
        "ab236ede9cde851129db22906aa5596b931792fac00bd2ad5021d894c9cb885d",
    ),
    (
        "tri-iiwa",
        "60",
        "left-third",
        "labels.npy",
        "d3b2ab9b2ef977bffa2eb49faafc6c17ed658cd994cbe525eb8da75b06479b35",
    ),
    (
        "tri-iiwa",
        "60",
        "left-third",
        "multiplicity.npy",
        "7b7da20182cd5bcd7018d2444380dae89f7cb2b00e817dc7681905381c61a67c",
    ),
    (
        "tri-iiwa",
        "60",
        "left-third",
        "pairs.npy",
        "f27be79ec01e860095ba31ecaaca2a0e7412b12c9d541919324cc2f18cd102e4",
    ),
    (
        "tri-iiwa",
        "60",
        "right-third",
        "features.npy",
        "f4b68b32387437047563d0af55d785a350fc323b41b4b964f856dd6a9bb0ef8d",
    ),
    (
        "tri-iiwa",
        "60",
        "right-third",
        "labels.npy",
        "0d9f4db1246565a9a900c9b7d4a71cc85b0de4f48540bb61b66cf43d5d065086",
    ),
    (
        "tri-iiwa",
        "60",
        "right-third",
        "multiplicity.npy",
        "148a14cb5c3c8f2098fa89899c6250cc662b853b895b51b998470689f640df95",
    ),
    (
        "tri-iiwa",
        "60",
        "right-third",
        "pairs.npy",
        "2ac29a3b40a53ab6a861590e33cfef98984ddc04454e70ca73117bc6e23645be",
    ),
];

#[test]
fn reference_setups_give_the_recorded_datasets_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    for setup in ["dual-iiwa", "tri-iiwa"] {
        let step = DIGESTS.iter().find(|d| d.0 == setup).unwrap().1;
        let out = tmp.path().join(setup);
        let file = format!("kinematics/{setup}.toml");
        let run = tandem(&[
            "sample",
            "sca",
            &file,
            "--step",
            step,
            "--seed",
            "3",
            "-o",
            s(&out),
            "-q",
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        for (_, _, dir, name, want) in DIGESTS.iter().filter(|d| d.0 == setup) {
            let bytes = std::fs::read(out.join(dir).join(name)).unwrap();
            let got = format!("{:x}", Sha256::digest(&bytes));
            assert_eq!(
                &got, want,
                "{setup} {dir}/{name} differs from the recorded bytes"
            );
        }
    }
}
