//! `tandem query boundary`: Gamma at a configuration pair agrees with the model evaluated
//! on the dataset's features of that pair, the label with the dataset's, and dGamma/dq
//! with finite differences of Gamma through the command itself.

use crate::common;
use crate::common::{ok, s, sample_sca, tandem};

use tandem::model::{Model, ModelFile};

fn npy_f32(path: &std::path::Path, cols: usize) -> Vec<Vec<f32>> {
    let b = std::fs::read(path).unwrap();
    b[128..]
        .chunks(4 * cols)
        .map(|r| {
            r.chunks(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect()
        })
        .collect()
}

fn query(model: &str, qi: &[f64], qj: &[f64]) -> serde_json::Value {
    let list = |q: &[f64]| {
        q.iter()
            .map(|v| format!("{v:e}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let out = ok(&[
        "query",
        "boundary",
        model,
        "--setup",
        "kinematics/dual-iiwa.toml",
        "--q",
        &list(qi),
        "--q",
        &list(qj),
        "--json",
    ]);
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn gamma_label_and_gradient_at_dataset_rows() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ds = d.join("ds");
    sample_sca(
        &ds,
        &["--step", "60", "--max-per-label", "200", "--keep-joints"],
    );
    let model = d.join("b.tndm");
    ok(&[
        "-q",
        "train",
        "svm",
        s(&ds),
        "-o",
        s(&model),
        "--kmax",
        "40",
    ]);
    // model info names the setup and gives the creation time as a date.
    let info = ok(&["model", "info", s(&model)]);
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(info.contains("param setup: dual-iiwa\n"), "{info}");
    assert!(
        info.contains("created: 20") && info.contains("Z (unix "),
        "{info}"
    );
    let Model::Boundary(b) = ModelFile::load(&model).unwrap().model else {
        panic!("not a boundary")
    };
    let features = npy_f32(&ds.join("features.npy"), 36);
    let joints = npy_f32(&ds.join("joints.npy"), 14);
    let labels: Vec<i8> = std::fs::read(ds.join("labels.npy")).unwrap()[128..]
        .iter()
        .map(|&v| v as i8)
        .collect();
    for row in (0..labels.len()).step_by(labels.len() / 12) {
        let q: Vec<f64> = joints[row].iter().map(|&v| v as f64).collect();
        let v = query(s(&model), &q[..7], &q[7..]);
        let x: Vec<f64> = features[row].iter().map(|&v| v as f64).collect();
        let want = b.gamma(&x).unwrap();
        let gamma = v["gamma"].as_f64().unwrap();
        // The dataset stores f32 features and joints: agreement to f32 precision.
        assert!(
            (gamma - want).abs() < 1e-4 * (1.0 + want.abs()),
            "row {row}: {gamma} vs {want}"
        );
        let surface = v["closest"]["surface_distance"].as_f64().unwrap();
        let near_threshold = [0.0, 0.1, 0.13].iter().any(|t| (surface - t).abs() < 1e-5);
        if !near_threshold {
            assert_eq!(
                v["label"].as_i64(),
                Some(labels[row] as i64),
                "row {row}: {v}"
            );
        }
        // Central differences of Gamma in q, for the first arm's q2 and the second's q4.
        for (arm, k) in [(0usize, 1usize), (1, 3)] {
            let h = 1e-5;
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[7 * arm + k] += h;
            qm[7 * arm + k] -= h;
            let fp = query(s(&model), &qp[..7], &qp[7..])["gamma"]
                .as_f64()
                .unwrap();
            let fm = query(s(&model), &qm[..7], &qm[7..])["gamma"]
                .as_f64()
                .unwrap();
            let fd = (fp - fm) / (2.0 * h);
            let g = v["grad_q"][arm][k].as_f64().unwrap();
            assert!(
                (fd - g).abs() < 1e-5 * (1.0 + g.abs()),
                "row {row} arm {arm} q{}: {g} vs finite difference {fd}",
                k + 1
            );
        }
    }
    // Text output names the arms and the closest spheres; bad --q counts are refused.
    let out = ok(&[
        "query",
        "boundary",
        s(&model),
        "--setup",
        "kinematics/dual-iiwa.toml",
        "--q",
        "0,0,0,0,0,0,0",
        "--q",
        "0,0,0,0,0,0,0",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("dGamma/dq left") && text.contains("closest spheres: left."),
        "{text}"
    );
    let out = tandem(&[
        "query",
        "boundary",
        s(&model),
        "--setup",
        "kinematics/dual-iiwa.toml",
        "--q",
        "0,0,0,0,0,0,0",
    ]);
    common::assert_input_error(&out, &["--q", "expected two"]);
}
