//! `tandem eval` on workspace GMMs and LPV-DS models, and the report-sections API:
//! metrics on hand-built models whose answers are known analytically (a single
//! isotropic Gaussian centred at the iiwa's shoulder; the linear DS x_dot = -(x - x*)
//! with exact demonstrations), gates and exit codes, SVG that parses, wrong pairings.

use crate::common::{assert_input_error, ok, root, s, tandem};

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use ndarray::{arr1, arr2, arr3, Array2};
use tandem::gmm::GaussianMixture;
use tandem::kinematics::Robot;
use tandem::lpvds::{write_demonstration_csv, Demonstration};
use tandem::model::{LpvDsModel, Model, ModelFile, ModelMeta, RbfBoundary, WorkspaceModel};
use tandem::report::workspace::{reach_bound, PROBE_SHELL};
use tandem::report::{
    self, evaluate_lpvds, evaluate_workspace, LpvEvalOptions, LpvGates, ProbeParams, WorkspaceGates,
};

/// The iiwa 7 shoulder (docs/REFERENCE-FACTS.md: d1 = 0.34) and reach d3 + d5 + d7.
const SHOULDER: [f64; 3] = [0.0, 0.0, 0.34];
const REACH: f64 = 0.926;

/// N(shoulder, sigma^2 I) thresholded so that pdf >= delta exactly within radius r0.
fn ball_model(r0: f64) -> WorkspaceModel {
    let sigma2: f64 = 0.25;
    let gmm = GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[SHOULDER]).view(),
        arr3(&[[[sigma2, 0.0, 0.0], [0.0, sigma2, 0.0], [0.0, 0.0, sigma2]]]).view(),
    )
    .unwrap();
    let delta = (2.0 * PI * sigma2).powf(-1.5) * (-r0 * r0 / (2.0 * sigma2)).exp();
    WorkspaceModel::new(gmm, delta).unwrap()
}

fn iiwa7() -> Robot {
    Robot::from_file(&root().join("kinematics/iiwa7.toml")).unwrap()
}

/// `n` points at distance `r` from the shoulder, spread over directions.
fn shell_points(n: usize, r: f64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            // A Fibonacci sphere: deterministic, roughly uniform directions.
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = i as f64 * PI * (3.0 - 5f64.sqrt());
            let rho = (1.0 - z * z).sqrt();
            [
                SHOULDER[0] + r * rho * phi.cos(),
                SHOULDER[1] + r * rho * phi.sin(),
                SHOULDER[2] + r * z,
            ]
        })
        .collect()
}

fn to_array(points: &[[f64; 3]]) -> Array2<f64> {
    Array2::from_shape_fn((points.len(), 3), |(i, j)| points[i][j])
}

/// Volume of the part of a ball of radius `rho` more than `a` below its centre.
fn cap(rho: f64, a: f64) -> f64 {
    let h = rho - a;
    PI * h * h * (2.0 * rho + a) / 3.0
}

#[test]
fn workspace_fractions_match_the_analytic_values() {
    let robot = iiwa7();
    let b = reach_bound(&robot, 0.0);
    assert!((b.radius - REACH).abs() < 1e-12 && (b.center[2] - 0.34).abs() < 1e-12);
    let probes = ProbeParams {
        count: 4000,
        seed: 11,
        margin: 0.1,
    };
    let data = Path::new("mem");

    // No z cut: every probe is beyond the reach, at a radius uniform in
    // [R + m, R + m + shell]; the model accepts radii <= r0 = the middle.
    let mut pts = shell_points(97, 0.5);
    pts.extend(shell_points(3, 0.9));
    let pts = to_array(&pts);
    let r0 = REACH + 0.1 + 0.5 * PROBE_SHELL;
    let e = evaluate_workspace(
        &ball_model(r0),
        pts.view(),
        &robot,
        0.0,
        None,
        &probes,
        data,
    )
    .unwrap();
    assert_eq!(e.reachable_above.fraction, 1.0);
    assert_eq!(e.probes_by_kind.len(), 1);
    let f = e.unreachable_below.fraction;
    assert!((f - 0.5).abs() < 0.035, "{f}"); // 4.4 binomial sigmas
    assert_eq!(e.unreachable_below.count, 4000);

    // A z cut at 0.17: the floor probes fill the ball below z = 0.07, i.e. more than
    // a = 0.27 below the shoulder; those within r0 = 0.6 are accepted.
    let mut pts = shell_points(90, 0.3);
    pts.extend(shell_points(10, 0.8));
    let pts = to_array(&pts);
    let e = evaluate_workspace(
        &ball_model(0.6),
        pts.view(),
        &robot,
        0.0,
        Some(0.17),
        &probes,
        data,
    )
    .unwrap();
    assert_eq!(e.reachable_above.expected_side, 90);
    assert_eq!(e.reachable_above.fraction, 0.9);
    let by: Vec<f64> = e.probes_by_kind.iter().map(|g| g.share.fraction).collect();
    assert_eq!(by[0], 1.0, "beyond-reach probes are all outside r0");
    let expected = 1.0 - cap(0.6, 0.27) / cap(REACH, 0.27);
    assert!((by[1] - expected).abs() < 0.035, "{} vs {expected}", by[1]);

    // Gates report the shortfall.
    let gates = WorkspaceGates {
        min_reachable_above: Some(0.95),
        min_unreachable_below: Some(0.5),
    };
    let v = gates.check(&e);
    assert!(!v.passed);
    assert_eq!(v.failures.len(), 1);
    assert!(
        v.failures[0].contains(
            "reachable points above the threshold 90.0000% is below the minimum 95.0000% (by 5.0000 points)"
        ),
        "{v:?}"
    );
    assert!(WorkspaceGates::default().check(&e).failures.len() == 2);

    // A point beyond the reach bound is not of this robot.
    let far = to_array(&shell_points(4, REACH + 0.01));
    let err = evaluate_workspace(
        &ball_model(0.6),
        far.view(),
        &robot,
        0.0,
        None,
        &probes,
        data,
    )
    .unwrap_err();
    assert!(err.to_string().contains("beyond the reach bound"), "{err}");
}

/// x_dot = -(x - x*) from `x0`: positions and exact velocities every 0.01 s for 5 s.
fn linear_demo(x0: [f64; 2], target: [f64; 2], source: &str) -> Demonstration {
    let n = 501;
    let time: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
    let pos = Array2::from_shape_fn((n, 2), |(i, c)| {
        target[c] + (x0[c] - target[c]) * (-time[i]).exp()
    });
    let vel = Array2::from_shape_fn((n, 2), |(i, c)| target[c] - pos[[i, c]]);
    Demonstration {
        source: PathBuf::from(source),
        time,
        position: pos,
        velocity: Some(vel),
        acceleration: None,
    }
}

const TARGET: [f64; 2] = [1.0, -0.5];
const STARTS: [[f64; 2]; 3] = [[3.0, 1.0], [-2.0, 0.5], [0.0, -3.0]];

fn linear_model(rate: f64, with_p: bool) -> LpvDsModel {
    let gmm = GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[TARGET]).view(),
        arr3(&[[[1.0, 0.0], [0.0, 1.0]]]).view(),
    )
    .unwrap();
    let m = LpvDsModel::new(gmm, vec![rate, 0.0, 0.0, rate], TARGET.to_vec()).unwrap();
    if with_p {
        m.with_lyapunov(vec![1.0, 0.0, 0.0, 1.0], 1e-3).unwrap()
    } else {
        m
    }
}

fn demos() -> Vec<Demonstration> {
    STARTS
        .iter()
        .enumerate()
        .map(|(i, x0)| linear_demo(*x0, TARGET, &format!("demo_{i}.csv")))
        .collect()
}

#[test]
fn lpvds_metrics_match_the_exact_solution() {
    let demos = demos();
    let data = Path::new("mem");
    let e = evaluate_lpvds(
        &linear_model(-1.0, true),
        &demos,
        &LpvEvalOptions::default(),
        data,
    )
    .unwrap();
    // Exact velocities: no derivative error, no direction error.
    assert!(e.rmse < 1e-12 && e.e_dot < 1e-12, "{} {}", e.rmse, e.e_dot);
    // RK4 at the demonstrations' own step retraces them.
    assert!(e.dtw_mean < 1e-6, "{}", e.dtw_mean);
    // After the demonstration's 5 s the distance is e^-5 of the start's, under the 1%
    // convergence radius, so integration stops there.
    assert_eq!(e.converged, 3);
    let expected = STARTS
        .iter()
        .map(|x| ((x[0] - TARGET[0]).powi(2) + (x[1] - TARGET[1]).powi(2)).sqrt() * (-5f64).exp())
        .fold(0.0, f64::max);
    assert!(
        (e.final_error_max - expected).abs() < 1e-7 * expected,
        "{} vs {expected}",
        e.final_error_max
    );
    // P = I: A^T + A = -2 I.
    let c = e.certificate.as_ref().unwrap();
    assert!((c.certificate + 2.0).abs() < 1e-12 && e.certified());
    assert_eq!(c.p, vec![vec![1.0, 0.0], vec![0.0, 1.0]]);
    assert_eq!(e.paths.len(), 3);

    let pass = LpvGates {
        max_rmse: Some(1e-6),
        max_final_error: Some(2.0 * expected),
        require_certificate: true,
        require_convergence: true,
    };
    assert!(pass.check(&e).passed);
    let fail = LpvGates {
        max_final_error: Some(0.5 * expected),
        ..pass
    };
    let v = fail.check(&e);
    assert_eq!(v.failures.len(), 1);
    assert!(
        v.failures[0].starts_with("final distance to the target"),
        "{v:?}"
    );

    // Unstable (A = +0.1 I, P = I) and uncertified (no P) models fail the certificate.
    let unstable = evaluate_lpvds(
        &linear_model(0.1, true),
        &demos,
        &LpvEvalOptions::default(),
        data,
    )
    .unwrap();
    assert_eq!(unstable.converged, 0);
    let v = LpvGates::default().check(&unstable);
    assert_eq!(v.failures.len(), 2, "{v:?}");
    assert!(
        v.failures[0].starts_with("0 of 3 reproductions converged"),
        "{v:?}"
    );
    assert_eq!(
        v.failures[1],
        "stability certificate 2.0000e-1 is not negative"
    );

    // Certified but so slow that the reproductions stall short of the target: the
    // default gates fail on convergence alone, and only on it.
    let slow = evaluate_lpvds(
        &linear_model(-0.01, true),
        &demos,
        &LpvEvalOptions::default(),
        data,
    )
    .unwrap();
    assert!(slow.certified() && slow.converged < 3, "{}", slow.converged);
    let v = LpvGates::default().check(&slow);
    assert_eq!(v.failures.len(), 1, "{v:?}");
    assert!(
        v.failures[0].contains("reproductions converged to the target"),
        "{v:?}"
    );
    let lenient = LpvGates {
        require_convergence: false,
        ..LpvGates::default()
    };
    assert!(lenient.check(&slow).passed);
    let bare = evaluate_lpvds(
        &linear_model(-1.0, false),
        &demos,
        &LpvEvalOptions::default(),
        data,
    )
    .unwrap();
    assert!(bare.rmse < 1e-12 && bare.certificate.is_none());
    assert!(LpvGates::default().check(&bare).failures[0].contains("no Lyapunov matrix P"));

    // Sections: the table, the verdict, a plot that parses.
    let model = linear_model(-1.0, true);
    let sec = report::lpvds_section(Path::new("ds.tndm"), data, &model, &e, &fail).unwrap();
    let md = sec.to_markdown(2);
    assert!(md.starts_with("## LPV-DS `ds.tndm` on `mem`\n"));
    assert!(md.contains("| RMSE (velocity) |") && md.contains("**FAIL**: final distance"));
    check_svg(
        &sec.plots[0].1,
        &["demonstration", "reproduction", "target"],
    );
}

#[test]
fn second_order_1d_and_first_order_3d_models() {
    let data = Path::new("mem");
    // x'' = -x - 2 x' (critically damped), x* = 0.5, from rest at x0: x = x* + x0 (1 + t)
    // e^-t. P solves A^T P + P A = -I, so the certificate is -1.
    let n = 801;
    let demos: Vec<Demonstration> = [2.0, -1.0]
        .iter()
        .enumerate()
        .map(|(k, &x0)| {
            let time: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
            let col = |f: &dyn Fn(f64) -> f64| Array2::from_shape_fn((n, 1), |(i, _)| f(time[i]));
            Demonstration {
                source: PathBuf::from(format!("d{k}.csv")),
                position: col(&|t| 0.5 + x0 * (1.0 + t) * (-t).exp()),
                velocity: Some(col(&|t| -x0 * t * (-t).exp())),
                acceleration: Some(col(&|t| x0 * (t - 1.0) * (-t).exp())),
                time,
            }
        })
        .collect();
    let gmm = GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[[0.5, 0.0]]).view(),
        arr3(&[[[1.0, 0.0], [0.0, 1.0]]]).view(),
    )
    .unwrap();
    let model = LpvDsModel::with_order(2, gmm, vec![0.0, 1.0, -1.0, -2.0], vec![0.5])
        .unwrap()
        .with_lyapunov(vec![1.5, 0.5, 0.5, 0.5], 1e-4)
        .unwrap();
    let e = evaluate_lpvds(&model, &demos, &LpvEvalOptions::default(), data).unwrap();
    assert!(e.rmse < 1e-12, "acceleration RMSE {}", e.rmse);
    assert!(e.dtw_mean < 1e-5 && e.converged == 2, "{e:?}");
    assert!((e.certificate.as_ref().unwrap().certificate + 1.0).abs() < 1e-12);
    let sec = report::lpvds_section(
        Path::new("ds2.tndm"),
        data,
        &model,
        &e,
        &LpvGates::default(),
    )
    .unwrap();
    assert!(sec.to_markdown(2).contains("| RMSE (acceleration) |") && sec.verdict.passed);
    check_svg(&sec.plots[0].1, &["t (s)", "x1"]);

    // 3-D first order x_dot = -(x - x*): three projections.
    let target = [0.2, 0.1, -0.3];
    let demos: Vec<Demonstration> = [[1.0, 1.0, 1.0], [-1.0, 0.5, 0.0]]
        .iter()
        .enumerate()
        .map(|(k, x0)| {
            let time: Vec<f64> = (0..501).map(|i| i as f64 * 0.01).collect();
            let pos = Array2::from_shape_fn((501, 3), |(i, c)| {
                target[c] + (x0[c] - target[c]) * (-time[i]).exp()
            });
            let vel = Array2::from_shape_fn((501, 3), |(i, c)| target[c] - pos[[i, c]]);
            Demonstration {
                source: PathBuf::from(format!("d{k}.csv")),
                time,
                position: pos,
                velocity: Some(vel),
                acceleration: None,
            }
        })
        .collect();
    let gmm = GaussianMixture::new(
        arr1(&[1.0]).view(),
        arr2(&[target]).view(),
        arr3(&[[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]]).view(),
    )
    .unwrap();
    let a = vec![-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];
    let model = LpvDsModel::new(gmm, a, target.to_vec()).unwrap();
    let e = evaluate_lpvds(&model, &demos, &LpvEvalOptions::default(), data).unwrap();
    assert!(e.rmse < 1e-12 && e.certificate.is_none());
    let svg = report::plots::lpv_reproductions(&e, Some(&model), "3-D").unwrap();
    check_svg(&svg, &["x1", "x2", "x3", "target"]);
    // Demonstrations of another dimension are refused.
    let err = evaluate_lpvds(
        &linear_model(-1.0, true),
        &demos,
        &LpvEvalOptions::default(),
        data,
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("3 position columns, the model is 2-dimensional"),
        "{err}"
    );
}

fn check_svg(svg: &str, labels: &[&str]) {
    let doc = roxmltree::Document::parse(svg).unwrap();
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert!(
        doc.descendants()
            .filter(|n| n.has_tag_name("rect") || n.has_tag_name("polyline"))
            .count()
            > 3
    );
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect();
    for l in labels {
        assert!(texts.iter().any(|t| t == l), "`{l}` not in {texts:?}");
    }
}

fn save(path: &Path, meta: ModelMeta, model: Model) {
    ModelFile::new(meta, model).save(path, true).unwrap();
}

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

#[test]
fn eval_cli_workspace_and_lpvds_gates_reports_and_pairings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ws_data = d.join("ws");
    ok(&[
        "-q",
        "sample",
        "workspace",
        "kinematics/dual-iiwa.toml",
        "--arm",
        "right",
        "--values-per-joint",
        "4",
        "-o",
        s(&ws_data),
    ]);
    // r0 = 1.0 lies between the reach (0.926) and the probes (>= 1.026): every dataset
    // point is accepted, every beyond-reach probe rejected, every floor probe accepted.
    let ws_model = d.join("ws.tndm");
    save(
        &ws_model,
        ModelMeta::now().with_param("arm", "right"),
        Model::WorkspaceGmm(ball_model(1.0)),
    );
    let out = tandem(&["eval", s(&ws_model), s(&ws_data), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let v = json(&out);
    assert_eq!(v["kind"], "workspace");
    assert_eq!(v["reachable_above"]["fraction"], 1.0);
    assert_eq!(v["unreachable_below"]["fraction"], 0.5);
    assert_eq!(v["unreachable_below"]["count"], 10000);
    assert_eq!(v["probes_by_kind"][0]["kind"], "beyond_reach");
    assert_eq!(v["probes_by_kind"][0]["fraction"], 1.0);
    assert_eq!(v["probes_by_kind"][1]["kind"], "below_floor");
    assert_eq!(v["probes_by_kind"][1]["fraction"], 0.0);
    assert_eq!(v["passed"], false);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("gate failed: unreachable probes below the threshold 50.0000% is below the minimum 99.0000% (by 49.0000 points)"),
        "{err}"
    );
    // Same seed, same probes; the gate lowered to what holds passes, with reports.
    let md = d.join("ws.md");
    let plots = d.join("ws-plots");
    let out = tandem(&[
        "eval",
        s(&ws_model),
        s(&ws_data),
        "--min-unreachable-below",
        "0.5",
        "--probes",
        "2000",
        "--seed",
        "3",
        "--markdown",
        s(&md),
        "--plots",
        s(&plots),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("gates passed"));
    let text = std::fs::read_to_string(&md).unwrap();
    assert!(text.starts_with("### Workspace GMM `"), "{text}");
    assert!(text.contains("| held-out reachable points above the threshold | 100.0000%"));
    assert!(
        text.contains("| - below the z cut") && text.ends_with("**PASS**: every gate holds.\n")
    );
    check_svg(
        &std::fs::read_to_string(plots.join("workspace-log-pdf.svg")).unwrap(),
        &[
            "held-out reachable",
            "unreachable probes",
            "threshold log(delta)",
        ],
    );

    // LPV-DS: demonstrations of x_dot = -(x - x*) on disk, certified and bare models.
    let demo_dir = d.join("demos");
    std::fs::create_dir(&demo_dir).unwrap();
    for (i, demo) in demos().iter().enumerate() {
        write_demonstration_csv(demo, &demo_dir.join(format!("demo_{i}.csv")), 9).unwrap();
    }
    let ds = d.join("ds.tndm");
    save(
        &ds,
        ModelMeta::now(),
        Model::LpvDs(linear_model(-1.0, true)),
    );
    let out = tandem(&["eval", s(&ds), s(&demo_dir), "--max-rmse", "1e-6", "--json"]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(
        (v["kind"].as_str(), v["passed"].as_bool()),
        (Some("lpvds"), Some(true))
    );
    assert!(v["rmse"].as_f64().unwrap() < 1e-6, "{v}");
    assert_eq!(v["certificate"]["certificate"], -2.0);
    assert_eq!(v["reproductions"].as_array().unwrap().len(), 3);
    let out = tandem(&["eval", s(&ds), s(&demo_dir), "--max-final-error", "1e-6"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("gate failed: final distance to the target")
    );
    let plots = d.join("ds-plots");
    ok(&["-q", "eval", s(&ds), s(&demo_dir), "--plots", s(&plots)]);
    check_svg(
        &std::fs::read_to_string(plots.join("lpvds-reproductions.svg")).unwrap(),
        &["demonstration", "reproduction", "target", "x1", "x2"],
    );
    let bare = d.join("bare.tndm");
    save(
        &bare,
        ModelMeta::now(),
        Model::LpvDs(linear_model(-1.0, false)),
    );
    let out = tandem(&["eval", s(&bare), s(&demo_dir)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no Lyapunov matrix P"));

    // Wrong pairings and flags of another kind: one-line input errors.
    let sca = d.join("sca");
    ok(&[
        "-q",
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--step",
        "60",
        "--max-per-label",
        "50",
        "-o",
        s(&sca),
    ]);
    let left = d.join("left.tndm");
    save(
        &left,
        ModelMeta::now().with_param("arm", "left"),
        Model::WorkspaceGmm(ball_model(1.0)),
    );
    let npy = ws_data.join("points.npy");
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let boundary = d.join("b.tndm");
    save(
        &boundary,
        ModelMeta::now(),
        Model::Boundary(RbfBoundary::new(36, 0.5, 1.0, vec![0.0; 36], vec![0.0]).unwrap()),
    );
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["eval", s(&ws_model), s(&sca)],
            vec![
                "is an SCA dataset",
                "workspace GMM model",
                "tandem sample workspace",
            ],
        ),
        (
            vec!["eval", s(&ds), s(&ws_data)],
            vec![
                "is a workspace dataset",
                "LPV-DS model",
                "demonstration CSV",
            ],
        ),
        (
            vec!["eval", s(&ws_model), s(&demo_dir)],
            vec!["is a directory of demonstrations"],
        ),
        (
            vec!["eval", s(&ws_model), s(&npy)],
            vec!["bare NPY file has no robot"],
        ),
        (
            vec!["eval", s(&ws_model), s(&ws_data), "--max-rmse", "1"],
            vec![
                "--max-rmse: apply to LPV-DS models, not to",
                "(workspace GMM)",
            ],
        ),
        (
            vec![
                "eval",
                s(&ds),
                s(&demo_dir),
                "--max-fpr",
                "0.1",
                "--probes",
                "5",
            ],
            vec!["--max-fpr: apply to boundary models"],
        ),
        (
            vec!["eval", s(&left), s(&ws_data)],
            vec!["is of arm `right`", "trained for arm `left`"],
        ),
        (
            vec!["eval", s(&ws_model), s(&ws_data), "--probes", "0"],
            vec!["--probes: expected at least 1"],
        ),
        (
            vec![
                "eval",
                s(&ws_model),
                s(&ws_data),
                "--min-reachable-above",
                "2",
            ],
            vec!["--min-reachable-above: expected a fraction"],
        ),
        (
            vec!["eval", s(&ws_model), s(&empty)],
            vec!["not a dataset nor a directory of demonstrations"],
        ),
        (
            vec!["eval", s(&boundary), s(&demo_dir)],
            vec!["the boundary model", "is evaluated on an SCA dataset"],
        ),
    ];
    for (args, needles) in cases {
        assert_input_error(&tandem(&args), &needles);
    }
}
