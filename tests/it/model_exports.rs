//! Exports to the C++ runtimes: byte-exact readMatrix and lpvDS YAML files for a small
//! 2-component 2-D model, SVMGrad round trips, and the strictness of every reader.

use std::path::Path;

use tandem::dataset::OutputError;

use ndarray::{arr1, arr2, arr3, Array2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem::gmm::GaussianMixture;
use tandem::model::*;

fn gmm2() -> GaussianMixture {
    GaussianMixture::new(
        arr1(&[0.25, 0.75]).view(),
        arr2(&[[0.5, -1.0], [2.0, 0.125]]).view(),
        arr3(&[[[1.0, 0.5], [0.5, 2.0]], [[0.25, 0.0], [0.0, 4.0]]]).view(),
    )
    .unwrap()
}

fn lpv2() -> LpvDsModel {
    // A_1 = [[-1, 0.5], [0, -2]], A_2 = [[-0.5, 0], [0.25, -1]].
    LpvDsModel::new(
        gmm2(),
        vec![-1.0, 0.5, 0.0, -2.0, -0.5, 0.0, 0.25, -1.0],
        vec![0.0, 0.1],
    )
    .unwrap()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

#[test]
fn workspace_gmm_export_is_byte_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ws");
    let ws = WorkspaceModel::new(gmm2(), 0.0125).unwrap();
    export_workspace_gmm(&dir, &ws, false).unwrap();
    assert_eq!(read(&dir, "prior.txt"), "0.25 0.75\n");
    assert_eq!(read(&dir, "mu.txt"), "0.5 2\n-1 0.125\n");
    assert_eq!(read(&dir, "Sigma.txt"), "1 0.5\n0.5 2\n0.25 0\n0 4\n");
    assert_eq!(read(&dir, "threshold.txt"), "0.0125\n");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 4);
    // Every file reads back strictly.
    assert_eq!(
        read_matrix(&dir.join("mu.txt")).unwrap(),
        arr2(&[[0.5, 2.0], [-1.0, 0.125]])
    );

    // An existing directory is kept unless forced, and then replaced whole.
    let e = export_workspace_gmm(&dir, &ws, false).unwrap_err();
    assert!(
        matches!(e, ModelError::Output(OutputError::Exists(_))),
        "{e}"
    );
    // A file of somebody else's inside: the directory is not the exporter's alone, so
    // not even --force replaces it.
    std::fs::write(dir.join("notes.txt"), "x").unwrap();
    let ws2 = WorkspaceModel::new(gmm2(), 0.5).unwrap();
    let e = export_workspace_gmm(&dir, &ws2, true).unwrap_err();
    assert!(
        matches!(e, ModelError::Output(OutputError::NotOurs { .. })),
        "{e}"
    );
    assert_eq!(read(&dir, "notes.txt"), "x");
    std::fs::remove_file(dir.join("notes.txt")).unwrap();
    export_workspace_gmm(&dir, &ws2, true).unwrap();
    assert_eq!(read(&dir, "threshold.txt"), "0.5\n");
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
}

#[test]
fn lpvds_matrix_export_is_byte_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("lpv");
    export_lpvds_matrices(&dir, &lpv2(), false).unwrap();
    assert_eq!(read(&dir, "A.txt"), "-1 0.5\n0 -2\n-0.5 0\n0.25 -1\n");
    assert_eq!(read(&dir, "prior.txt"), "0.25 0.75\n");
    assert_eq!(read(&dir, "mu.txt"), "0.5 2\n-1 0.125\n");
    assert_eq!(read(&dir, "sigma.txt"), "1 0.5\n0.5 2\n0.25 0\n0 4\n");
    assert_eq!(read(&dir, "attractor.txt"), "0 0.1\n");
}

#[test]
fn lpvds_yaml_is_byte_exact() {
    let x0 = arr2(&[[1.0, 2.0], [3.0, 4.0]]);
    let yaml = lpvds_model_yaml("demo", &lpv2(), x0.view(), 0.01).unwrap();
    let expected = "\
name: demo
K: 2.0
M: 2.0
Priors: [0.25, 0.75]
Mu: [0.5, -1.0, 2.0, 0.125]
Sigma: [1.0, 0.5, 0.5, 2.0, 0.25, 0.0, 0.0, 4.0]
A: [-1.0, 0.0, 0.5, -2.0, -0.5, 0.25, 0.0, -1.0]
attractor: [0.0, 0.1]
x0_all: [1.0, 3.0, 2.0, 4.0]
dt: 0.01
";
    assert_eq!(yaml, expected);

    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("demo.yml");
    let mu = gmm2().means().t().to_owned();
    let lpv = lpv2();
    let sigma = gmm2().covariances().to_owned();
    let input = LpvDsYaml {
        name: "demo",
        priors: &[0.25, 0.75],
        mu: mu.view(),
        sigma: sigma.view(),
        a: tandem::model::lpvds_a_view(&lpv),
        attractor: &[0.0, 0.1],
        x0_all: x0.view(),
        dt: 0.01,
    };
    write_lpvds_yaml(&p, &input, false).unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), expected);
    assert!(write_lpvds_yaml(&p, &input, false).is_err());
    let bad = LpvDsYaml {
        name: "two words",
        ..input.clone()
    };
    assert!(format_lpvds_yaml(&bad)
        .unwrap_err()
        .to_string()
        .starts_with("name:"));
    let bad = LpvDsYaml {
        dt: f64::NAN,
        ..input
    };
    assert!(format_lpvds_yaml(&bad).is_err());
}

fn random_boundary(rng: &mut ChaCha8Rng, d: usize, k: usize) -> RbfBoundary {
    let basis = (0..k * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let weights = (0..k).map(|_| rng.random_range(-50.0..50.0)).collect();
    RbfBoundary::new(d, 0.7333, rng.random_range(-1.0..1.0), basis, weights).unwrap()
}

#[test]
fn svmgrad_round_trip_keeps_gamma() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let b = random_boundary(&mut rng, 36, 200);
    let tmp = tempfile::tempdir().unwrap();
    let native = tmp.path().join("gamma.tndm");
    ModelFile::new(ModelMeta::now(), Model::Boundary(b.clone()))
        .save(&native, false)
        .unwrap();
    let Model::Boundary(loaded) = ModelFile::load_kind(&native, ModelKind::Boundary)
        .unwrap()
        .model
    else {
        unreachable!()
    };
    let txt = tmp.path().join("gamma.txt");
    write_svmgrad(&txt, &loaded, false).unwrap();
    let imported = read_svmgrad(&txt, Some(36)).unwrap();
    // Shortest round-trip numbers: the import is the same model, bit for bit.
    assert_eq!(imported, b);
    let mut g1 = [0.0; 36];
    let mut g2 = [0.0; 36];
    for _ in 0..50 {
        let x: Vec<f64> = (0..36).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a = b.gamma_gradient(&x, &mut g1).unwrap();
        let c = imported.gamma_gradient(&x, &mut g2).unwrap();
        assert!((a - c).abs() <= 1e-12 * a.abs().max(1e-300), "{a} vs {c}");
    }

    // Test data written from the boundary compares as identical after a round trip.
    let x = Array2::from_shape_fn((20, 36), |_| rng.random_range(-1.0..1.0));
    let y: Vec<f64> = (0..20)
        .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let data = SvmGradTestData::from_boundary(&b, x.view(), &y).unwrap();
    let dp = tmp.path().join("data.txt");
    write_svmgrad_test_data(&dp, &data, false).unwrap();
    let back = read_svmgrad_test_data(&dp).unwrap();
    assert_eq!(back, data);
    let c = compare_with_test_data(&imported, &back).unwrap();
    assert_eq!(
        (c.samples, c.max_gamma_diff, c.max_gradient_diff),
        (20, 0.0, 0.0)
    );
    // A perturbed boundary shows up in the comparison.
    let shifted = RbfBoundary::new(
        36,
        b.sigma(),
        b.bias() + 0.5,
        b.basis().to_vec(),
        b.weights().to_vec(),
    )
    .unwrap();
    let c = compare_with_test_data(&shifted, &back).unwrap();
    assert!((c.max_gamma_diff - 0.5).abs() < 1e-9, "{c:?}");
}

fn svm_err(text: &str, dim: Option<usize>) -> String {
    parse_svmgrad(text, Path::new("s.txt"), dim)
        .unwrap_err()
        .to_string()
}

#[test]
fn svmgrad_reader_checks_sizes() {
    let good = "2\n2\n-1\n0.5\n\n1.5 -2\n\n0 2\n1 3\n";
    let b = parse_svmgrad(good, Path::new("s.txt"), Some(2)).unwrap();
    assert_eq!(format_svmgrad(&b), good);
    assert_eq!(b.basis(), &[0.0, 1.0, 2.0, 3.0]);
    // SVMGrad itself reads with >>: any whitespace layout is accepted.
    assert!(parse_svmgrad("2 2 -1 0.5 1.5 -2 0 2 1 3", Path::new("s"), None).is_ok());

    let e = svm_err("2\n2\n-1\n0.5\n\n1.5 -2\n\n0 2\n1\n", None);
    assert!(
        e.starts_with("s.txt: line ") && e.contains("too few numbers"),
        "{e}"
    );
    let e = svm_err("2\n2\n-1\n0.5\n\n1.5 -2\n\n0 2\n1 3\n7\n", None);
    assert_eq!(e, "s.txt: line 10: extra number \"7\" after the 2 x 2 support vectors (header D = 2, nSV = 2)");
    let e = svm_err("2\n2\n-1\n0.5\n\n1.5 x\n\n0 2\n1 3\n", None);
    assert_eq!(e, "s.txt: line 6: y*alpha 2 of 2: \"x\" is not a number");
    let e = svm_err("2\n0\n-1\n0.5\n", None);
    assert_eq!(e, "s.txt: line 2: nSV is 0");
    let e = svm_err(good, Some(36));
    assert_eq!(e, "s.txt: line 1: D is 2, expected 36 features");
    let e = svm_err("2.0\n2\n", None);
    assert!(
        e.contains("line 1: D: \"2.0\" is not a whole number"),
        "{e}"
    );
    let e = svm_err("2\n99999999999\n-1\n0.5\n", None);
    assert!(e.contains("more numbers than the file can hold"), "{e}");
    let e = svm_err("2\n2\n-1\n-0.5\n\n1.5 -2\n\n0 2\n1 3\n", None);
    assert!(e.contains("invalid model: sigma"), "{e}");
    let e = svm_err("", None);
    assert!(e.contains("too few numbers: the file ends before D"), "{e}");
}

#[test]
fn svmgrad_test_data_reader_checks_sizes() {
    let good = "1\n2\n0.5 1\n1 -1\n0.25 -0.75\n0.1 0.2\n";
    let t = parse_svmgrad_test_data(good, Path::new("d.txt")).unwrap();
    assert_eq!(t.x, arr2(&[[0.5], [1.0]]));
    assert_eq!(format_svmgrad_test_data(&t).unwrap(), good);
    let e = parse_svmgrad_test_data("1\n2\n0.5 1\n1 -1\n0.25\n", Path::new("d.txt")).unwrap_err();
    assert!(e.to_string().contains("too few numbers"), "{e}");
    let e = parse_svmgrad_test_data(&format!("{good}3\n"), Path::new("d.txt")).unwrap_err();
    assert!(
        e.to_string().starts_with("d.txt: line 7: extra number"),
        "{e}"
    );
}

fn matrix_err(text: &str) -> String {
    parse_matrix(text, Path::new("mu.txt"))
        .unwrap_err()
        .to_string()
}

#[test]
fn readmatrix_reader_is_strict() {
    assert_eq!(
        parse_matrix("1 2\n3 4\n", Path::new("m")).unwrap(),
        arr2(&[[1.0, 2.0], [3.0, 4.0]])
    );
    assert_eq!(
        matrix_err(""),
        "mu.txt: line 1: empty file (expected at least one number)"
    );
    assert_eq!(
        matrix_err("1 2\n3\n"),
        "mu.txt: line 2: 1 numbers, but the first line has 2"
    );
    assert_eq!(
        matrix_err("1 2\r\n3 4\r\n"),
        "mu.txt: line 1: carriage return (CR): lines must end with LF only"
    );
    assert_eq!(
        matrix_err("1 2\n3 4"),
        "mu.txt: line 2: missing newline at the end of the file"
    );
    assert_eq!(
        matrix_err("1 2\n3 4\n\n"),
        "mu.txt: line 3: empty line (only one newline may end the file)"
    );
    assert_eq!(
        matrix_err("1 2 \n"),
        "mu.txt: line 1: leading or trailing space"
    );
    assert_eq!(
        matrix_err("1  2\n"),
        "mu.txt: line 1: numbers must be separated by exactly one space"
    );
    assert_eq!(
        matrix_err("1\t2\n"),
        "mu.txt: line 1: column 1: \"1\\t2\" is not a number"
    );
    assert_eq!(
        matrix_err("1 nan\n"),
        "mu.txt: line 1: column 2: \"nan\" is not a finite number"
    );
}

#[test]
fn readmatrix_limit_of_1e5_numbers() {
    let at_limit = Array2::from_elem((100, 1000), 0.5);
    let text = format_matrix("Sigma", at_limit.view()).unwrap();
    assert_eq!(parse_matrix(&text, Path::new("m")).unwrap(), at_limit);

    let over = Array2::from_elem((1, MAX_MATRIX_NUMBERS + 1), 1.0);
    let e = format_matrix("Sigma", over.view()).unwrap_err();
    assert!(
        e.to_string()
            .contains("exceeds the readMatrix limit of 100000"),
        "{e}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let e = write_matrix(&tmp.path().join("big.txt"), over.view(), false).unwrap_err();
    assert!(e.to_string().contains("big.txt: cannot export"), "{e}");
    assert!(!tmp.path().join("big.txt").exists());

    let mut text = "1 ".repeat(MAX_MATRIX_NUMBERS);
    text.push_str("1\n");
    let e = parse_matrix(&text, Path::new("m.txt")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "m.txt: line 1: more than 100000 numbers (the readMatrix limit)"
    );

    // A model too large for readMatrix is refused whole, nothing is written.
    let k = 10;
    let d = 101; // Sigma would be 1010 x 101 = 102,010 numbers.
    let means = Array2::<f64>::zeros((k, d));
    let covs =
        ndarray::Array3::from_shape_fn((k, d, d), |(_, i, j)| if i == j { 1.0 } else { 0.0 });
    let g = GaussianMixture::new(
        ndarray::Array1::from_elem(k, 0.1).view(),
        means.view(),
        covs.view(),
    )
    .unwrap();
    let ws = WorkspaceModel::new(g, 1e-3).unwrap();
    let e = export_workspace_gmm(&tmp.path().join("ws"), &ws, false).unwrap_err();
    assert!(e.to_string().contains("Sigma.txt"), "{e}");
    assert!(!tmp.path().join("ws").exists());
}
