//! The exact distance oracle (`kinematics::collision::distance`) on a mesh robot against
//! a brute force: every triangle of one Panda against every triangle of another, by the
//! closed-form triangle-triangle distance (itself checked against parry's GJK in
//! `collision::mesh`'s unit tests). What is checked is the oracle's own work: posing,
//! the bounding-sphere orders and cut-offs, the clusters, the inside test.

use std::sync::Arc;

use nalgebra::{IsometryMatrix3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use tandem::kinematics::collision::distance::{closest_links, ArmShapes, PosedPieces};
use tandem::kinematics::collision::mesh::{triangle_distance, winding_number, Triangle};
use tandem::kinematics::collision::{CollisionModel, PackagePaths, PieceShape};
use tandem::kinematics::{uniform_configuration, Arm, Robot};
use tandem::sca::{MeshLabeler, MeshScratch};
use tandem::util::SplitMix64;

use crate::common::{ok, root, s};

struct WorldLink {
    triangles: Vec<Triangle>,
    /// Per triangle its centroid and the largest corner distance from it.
    spheres: Vec<(Point3<f64>, f64)>,
    /// One vertex per collision piece (for the inside test).
    probes: Vec<Point3<f64>>,
    centre: Point3<f64>,
    radius: f64,
}

fn world_links(model: &CollisionModel, frames: &[IsometryMatrix3<f64>]) -> Vec<WorldLink> {
    model
        .links
        .iter()
        .map(|l| {
            let f = frames[l.frame];
            let triangles: Vec<Triangle> = l.triangles.iter().map(|t| t.map(|p| f * p)).collect();
            let probes = l
                .pieces
                .iter()
                .map(|p| match &p.shape {
                    PieceShape::Mesh(t) => f * (p.pose * t[0][0]),
                    _ => f * (p.pose * Point3::origin()),
                })
                .collect();
            let n = 3.0 * triangles.len() as f64;
            let centre = Point3::from(
                triangles
                    .iter()
                    .flatten()
                    .map(|p| p.coords)
                    .sum::<Vector3<f64>>()
                    / n,
            );
            let radius = triangles
                .iter()
                .flatten()
                .map(|p| (p - centre).norm())
                .fold(0.0, f64::max);
            let spheres = triangles
                .iter()
                .map(|t| {
                    let c = Point3::from((t[0].coords + t[1].coords + t[2].coords) / 3.0);
                    (c, t.iter().map(|p| (p - c).norm()).fold(0.0, f64::max))
                })
                .collect();
            WorldLink {
                triangles,
                spheres,
                probes,
                centre,
                radius,
            }
        })
        .collect()
}

/// The least triangle-triangle distance over all link pairs and all their triangle
/// pairs. A link or triangle pair is skipped only when its bounding spheres are
/// farther apart than the best distance found so far, so the result is exact.
fn brute_surface_distance(a: &[WorldLink], b: &[WorldLink]) -> f64 {
    let mut best = f64::INFINITY;
    for la in a {
        for lb in b {
            if (la.centre - lb.centre).norm() - la.radius - lb.radius >= best {
                continue;
            }
            for (ta, (ca, ra)) in la.triangles.iter().zip(&la.spheres) {
                if (ca - lb.centre).norm() - ra - lb.radius >= best {
                    continue;
                }
                for (tb, (cb, rb)) in lb.triangles.iter().zip(&lb.spheres) {
                    if (ca - cb).norm() - ra - rb < best {
                        best = best.min(triangle_distance(ta, tb));
                        if best == 0.0 {
                            return 0.0;
                        }
                    }
                }
            }
        }
    }
    best
}

/// Whether a piece of one arm has its test point inside a link mesh of the other.
fn brute_inside(a: &[WorldLink], b: &[WorldLink]) -> bool {
    let into = |x: &[WorldLink], y: &[WorldLink]| {
        x.iter()
            .flat_map(|l| &l.probes)
            .any(|p| y.iter().any(|l| winding_number(&l.triangles, p) > 0.5))
    };
    into(a, b) || into(b, a)
}

/// 400 random configuration pairs (TANDEM_MESH_PAIRS=1000 for the 1,000 of BENCHMARKS.md,
/// about 100 CPU-s in the dev profile) of two Pandas whose bases are 0.45 m apart (facing
/// each other), so that contact, near misses and far pairs all occur: the oracle's
/// distance equals the brute force's to 1e-9 m, and its zeros are crossings or a piece
/// inside a mesh.
#[test]
fn panda_pair_distances_match_a_triangle_brute_force() {
    check_against_brute_force("kinematics/panda.toml", 0.45, 400);
}

/// The same on the iiwa 14's published collision meshes (ROS-Industrial's), bases
/// 0.6 m apart.
#[test]
fn iiwa14_pair_distances_match_a_triangle_brute_force() {
    check_against_brute_force("kinematics/iiwa14-mesh.toml", 0.6, 200);
}

/// `pairs` (or `TANDEM_MESH_PAIRS`) random configuration pairs of two copies of `robot_file`
/// facing each other `apart` metres away: the oracle against the brute force.
fn check_against_brute_force(robot_file: &str, apart: f64, pairs: usize) {
    let path = root().join(robot_file);
    let model = CollisionModel::load(&path, &PackagePaths::default()).unwrap();
    let shapes = ArmShapes::new(&model).unwrap();
    let robot = Arc::new(Robot::from_file(&path).unwrap());
    let arms = [
        Arm::new("a", robot.clone(), IsometryMatrix3::identity()),
        Arm::new(
            "b",
            robot.clone(),
            IsometryMatrix3::from_parts(
                Translation3::new(0.0, -apart, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI)
                    .to_rotation_matrix(),
            ),
        ),
    ];
    let pairs: usize = std::env::var("TANDEM_MESH_PAIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(pairs);
    let start = std::time::Instant::now();
    // Pair i draws from its own seed: the same pairs at any thread count.
    let results: Vec<(f64, f64, bool)> = (0..pairs)
        .into_par_iter()
        .map(|i| {
            let mut rng = SplitMix64::new(18 + i as u64);
            let mut states = arms.each_ref().map(|a| a.new_state());
            for (arm, state) in arms.iter().zip(&mut states) {
                let q = uniform_configuration(&arm.robot, &mut rng);
                arm.forward(&q, state);
            }
            let mut posed = [PosedPieces::default(), PosedPieces::default()];
            for k in 0..2 {
                shapes.pose(&states[k].chain.frames, &mut posed[k]);
            }
            let got = closest_links(
                &shapes,
                &posed[0],
                &shapes,
                &posed[1],
                f64::INFINITY,
                &mut Vec::new(),
            )
            .unwrap();
            let wa = world_links(&model, &states[0].chain.frames);
            let wb = world_links(&model, &states[1].chain.frames);
            let surface = brute_surface_distance(&wa, &wb);
            let inside = got.distance == 0.0 && surface > 1e-9 && brute_inside(&wa, &wb);
            (got.distance, surface, inside)
        })
        .collect();
    let (mut contacts, mut near, mut worst) = (0, 0, 0.0f64);
    for (got, surface, inside) in results {
        if got > 0.0 {
            worst = worst.max((got - surface).abs());
            assert!(
                (got - surface).abs() <= 1e-9,
                "oracle {got} vs brute force {surface}"
            );
            near += (got < 0.1) as usize;
        } else {
            contacts += 1;
            assert!(
                surface <= 1e-9 || inside,
                "oracle reports contact, brute force {surface} m and nothing inside"
            );
        }
    }
    eprintln!(
        "{robot_file}: {pairs} pairs: {contacts} contacts, {near} within 0.1 m, worst difference {worst:e} m, {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(
        contacts >= pairs / 20 && near >= pairs / 20,
        "{contacts} contacts, {near} near: too few to test"
    );
}

/// With a cutoff the oracle answers exactly the pairs whose exact distance is within
/// it, with the same distance (the labels' path: most pairs stop early).
#[test]
fn a_cutoff_keeps_exactly_the_pairs_within_it() {
    let path = root().join("kinematics/panda.toml");
    let model = CollisionModel::load(&path, &PackagePaths::default()).unwrap();
    let shapes = ArmShapes::new(&model).unwrap();
    // The hand's and fingers' boxes are convex solids; the link meshes are not convex.
    assert_eq!((shapes.piece_count(), shapes.convex_piece_count()), (17, 8));
    let robot = Arc::new(Robot::from_file(&path).unwrap());
    let arms = [
        Arm::new("a", robot.clone(), IsometryMatrix3::identity()),
        Arm::new(
            "b",
            robot.clone(),
            IsometryMatrix3::translation(0.0, -0.8, 0.0),
        ),
    ];
    let mut states = arms.each_ref().map(|a| a.new_state());
    let mut posed = [PosedPieces::default(), PosedPieces::default()];
    let mut rng = SplitMix64::new(3);
    let mut scratch = Vec::new();
    let cutoff = 0.13;
    let (mut within, mut beyond) = (0, 0);
    for _ in 0..500 {
        for (arm, state) in arms.iter().zip(&mut states) {
            let q = uniform_configuration(&arm.robot, &mut rng);
            arm.forward(&q, state);
        }
        for k in 0..2 {
            shapes.pose(&states[k].chain.frames, &mut posed[k]);
        }
        let exact = closest_links(
            &shapes,
            &posed[0],
            &shapes,
            &posed[1],
            f64::INFINITY,
            &mut scratch,
        )
        .unwrap();
        let cut = closest_links(&shapes, &posed[0], &shapes, &posed[1], cutoff, &mut scratch);
        match cut {
            Some(c) => {
                within += 1;
                assert_eq!(c, exact);
                assert!(c.distance <= cutoff);
            }
            None => {
                beyond += 1;
                assert!(
                    exact.distance > cutoff,
                    "{} within the cutoff, not reported",
                    exact.distance
                );
            }
        }
    }
    assert!(
        within > 50 && beyond > 50,
        "{within} within, {beyond} beyond"
    );
}

fn npy_f32(path: &std::path::Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap();
    let header = 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[header..]
        .chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// `sample sca --random N --truth mesh` on the dual Panda: the same bytes at 1 and 2
/// threads, the truth recorded, and every row's label the one its stored joint values
/// give through the oracle (to the f32 rounding of the joints).
#[test]
fn mesh_truth_random_sets_carry_the_labels_of_the_collision_geometry() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let setup = "kinematics/dual-panda.toml";
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        ok(&[
            "-q",
            "sample",
            "sca",
            setup,
            "--random",
            "6000",
            "--seed",
            "2",
            "--truth",
            "mesh",
            "-o",
            s(dir),
            "--threads",
            threads,
        ]);
    }
    for f in ["features.npy", "labels.npy", "joints.npy", "meta.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let info: serde_json::Value =
        serde_json::from_slice(&ok(&["dataset", "info", s(&a), "--json"]).stdout).unwrap();
    assert_eq!(info["truth"]["mesh"]["safety"], 0.0, "{info}");
    let band = info["truth"]["mesh"]["band"].as_array().unwrap();
    let band = [band[0].as_f64().unwrap(), band[1].as_f64().unwrap()];
    assert!((band[0] - 0.10).abs() < 1e-12 && (band[1] - 0.13).abs() < 1e-12);
    let text = String::from_utf8(ok(&["dataset", "info", s(&a)]).stdout).unwrap();
    assert!(text.contains("truth: mesh"), "{text}");

    let counts = assert_rows_carry_their_mesh_labels(&a, setup, band);
    assert!(counts[0] > 20 && counts[1] > 20, "{counts:?}");
}

/// Every row of the dual-Panda dataset `dir` has the label its stored joint values give
/// through the exact oracle (to the f32 rounding of the joints); the rows per label.
fn assert_rows_carry_their_mesh_labels(
    dir: &std::path::Path,
    setup: &str,
    band: [f64; 2],
) -> [usize; 2] {
    let setup = tandem::kinematics::Setup::from_file(&root().join(setup)).unwrap();
    let model = CollisionModel::load(
        &root().join("kinematics/panda.toml"),
        &PackagePaths::default(),
    )
    .unwrap();
    let shapes = ArmShapes::new(&model).unwrap();
    let joints = npy_f32(&dir.join("joints.npy"));
    let labels = std::fs::read(dir.join("labels.npy")).unwrap();
    let labels = &labels[labels.len() - joints.len() / 14..];
    let mut states = [0, 1].map(|k| setup.arms[k].arm.new_state());
    let mut posed = [PosedPieces::default(), PosedPieces::default()];
    let mut counts = [0; 2];
    for (r, l) in labels.iter().enumerate() {
        for k in 0..2 {
            let q: Vec<f64> = joints[r * 14 + 7 * k..r * 14 + 7 * (k + 1)]
                .iter()
                .map(|&v| v as f64)
                .collect();
            setup.arms[k].arm.forward(&q, &mut states[k]);
            shapes.pose(&states[k].chain.frames, &mut posed[k]);
        }
        let dist = closest_links(
            &shapes,
            &posed[0],
            &shapes,
            &posed[1],
            f64::INFINITY,
            &mut Vec::new(),
        )
        .unwrap()
        .distance;
        let slack = 1e-5;
        match *l as i8 {
            -1 => assert!(dist <= slack, "row {r}: collided at {dist} m"),
            1 => assert!(
                dist >= band[0] - slack && dist <= band[1] + slack,
                "row {r}: boundary at {dist} m"
            ),
            other => panic!("row {r}: label {other}"),
        }
        counts[(*l as i8 == 1) as usize] += 1;
    }
    counts
}

/// `sample sca --truth mesh` on a coarse dual-Panda grid: pruned by the sphere index and
/// brute force (every pair through the oracle) write the same bytes, so pruning loses no
/// pair; threads do not matter; joints are kept; every row's label is its geometry's.
#[test]
fn mesh_truth_grid_pruned_equals_brute_force() {
    let d = tempfile::tempdir().unwrap();
    let setup = "kinematics/dual-panda.toml";
    let runs = [
        ("pruned", "2", false),
        ("brute", "1", true),
        ("pruned1", "1", false),
    ];
    let sample90 = |dir: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "-q",
            "sample",
            "sca",
            setup,
            "--step",
            "90",
            "--truth",
            "mesh",
            "-o",
            s(dir),
        ];
        args.extend_from_slice(extra);
        ok(&args);
    };
    for (name, threads, brute) in runs {
        let mut extra = vec!["--threads", threads];
        if brute {
            extra.push("--brute-force");
        }
        sample90(&d.path().join(name), &extra);
    }
    let (pruned, brute) = (d.path().join("pruned"), d.path().join("brute"));
    for f in ["features.npy", "labels.npy", "joints.npy", "pairs.npy"] {
        let want = std::fs::read(pruned.join(f)).unwrap();
        assert_eq!(
            want,
            std::fs::read(brute.join(f)).unwrap(),
            "{f}: brute force"
        );
        let one = std::fs::read(d.path().join("pruned1").join(f)).unwrap();
        assert_eq!(want, one, "{f}: 1 thread");
    }
    let info: serde_json::Value =
        serde_json::from_slice(&ok(&["dataset", "info", s(&pruned), "--json"]).stdout).unwrap();
    assert!(info["truth"]["mesh"].is_object(), "{info}");
    let counts = assert_rows_carry_their_mesh_labels(&pruned, setup, [0.10, 0.13]);
    assert!(counts[0] > 20 && counts[1] > 20, "{counts:?}");

    // With --max-per-label only pairs whose hash could still be chosen are labelled;
    // the rows must be those of labelling every pair and then choosing.
    let few = d.path().join("few");
    sample90(&few, &["--max-per-label", "40", "--seed", "5"]);
    let rows = |dir: &std::path::Path| {
        let pairs = npy_u64(&dir.join("pairs.npy"));
        let labels = std::fs::read(dir.join("labels.npy")).unwrap();
        let labels = labels[labels.len() - pairs.len() / 2..].to_vec();
        (0..labels.len())
            .map(|r| ([pairs[2 * r], pairs[2 * r + 1]], labels[r] as i8))
            .collect::<Vec<_>>()
    };
    let mut want = Vec::new();
    for label in [-1i8, 1] {
        let mut of_label: Vec<_> = rows(&pruned)
            .into_iter()
            .filter(|(_, l)| *l == label)
            .map(|(g, l)| (tandem::sca::pair_hash(5, g[0], g[1]), g, l))
            .collect();
        of_label.sort();
        want.extend(of_label.into_iter().take(40).map(|(_, g, l)| (g, l)));
    }
    want.sort();
    assert_eq!(rows(&few), want);
}

fn npy_u64(path: &std::path::Path) -> Vec<u64> {
    let bytes = std::fs::read(path).unwrap();
    let header = 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[header..]
        .chunks(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// A label needs the distance exactly only where it decides (at or above the band's
/// bottom, and whether it is at most the safety distance): the label search refines no
/// further, and must give every pair the label of the exact distance.
#[test]
fn label_precision_gives_the_labels_of_the_exact_distance() {
    let setup =
        tandem::kinematics::Setup::from_file(&root().join("kinematics/dual-panda.toml")).unwrap();
    let labeler = MeshLabeler::new(&setup, 0, &PackagePaths::default()).unwrap();
    let band = labeler.spec().band;
    let mut rng = SplitMix64::new(41);
    let mut states = [0, 1].map(|k| setup.arms[k].arm.new_state());
    let mut scratch = MeshScratch::default();
    // Collided, dropped below the band, boundary, beyond the band.
    let mut seen = [0usize; 4];
    for _ in 0..5000 {
        for (k, state) in states.iter_mut().enumerate() {
            let arm = &setup.arms[k].arm;
            let q = uniform_configuration(&arm.robot, &mut rng);
            arm.forward(&q, state);
        }
        let exact = labeler.closest_within(&states[0], &states[1], band[1], &mut scratch);
        let fast = labeler.label_distance(&states[0], &states[1], band[1], &mut scratch);
        let want = labeler.classify(exact.map(|c| c.distance));
        assert_eq!(
            labeler.classify(fast),
            want,
            "exact {exact:?}, label distance {fast:?}"
        );
        let k = match exact.map(|c| c.distance) {
            Some(d) if d <= 0.0 => 0,
            Some(d) if d < band[0] => 1,
            Some(_) => 2,
            None => 3,
        };
        seen[k] += 1;
    }
    assert!(seen.iter().all(|n| *n >= 10), "{seen:?}");
}

#[test]
fn mesh_truth_needs_collision_geometry() {
    let d = tempfile::tempdir().unwrap();
    let out = crate::common::tandem(&[
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--random",
        "100",
        "--truth",
        "mesh",
        "-o",
        s(&d.path().join("x")),
    ]);
    crate::common::assert_input_error(&out, &["arm `left`", "DH parameters"]);
    let out = crate::common::tandem(&[
        "sample",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--step",
        "90",
        "--truth",
        "mesh",
        "-o",
        s(&d.path().join("y")),
    ]);
    crate::common::assert_input_error(&out, &["arm `left`", "DH parameters"]);
}

/// `verify sca --truth mesh` (one short scenario): every run carries its closest mesh approach (links named,
/// the sphere distance then), failures are mesh contacts, and the summary says so.
#[test]
fn verify_with_mesh_truth_reports_the_closest_mesh_approach() {
    let out = ok(&[
        "-q",
        "verify",
        "sca",
        "kinematics/dual-panda.toml",
        "--exact-boundary",
        "--scenarios",
        "1",
        "--no-fig14",
        "--seed",
        "3",
        "--duration",
        "2",
        "--truth",
        "mesh",
        "--json",
        "-",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let summary = &v["summary"];
    assert_eq!(summary["truth"], "mesh", "{summary}");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 1);
    let mut least = f64::INFINITY;
    for r in results {
        let m = &r["run"]["mesh"];
        let d = m["min_distance"].as_f64().unwrap();
        least = least.min(d);
        assert!(d >= 0.0 && d.is_finite(), "{m}");
        assert_eq!(r["failed"], m["contact"], "{r}");
        assert_eq!(m["contact"].as_bool().unwrap(), d <= 0.0);
        for l in m["links"].as_array().unwrap() {
            assert!(l.as_str().unwrap().starts_with("panda_"), "{m}");
        }
        // The spheres cover the meshes: they are never farther apart than the meshes.
        assert!(m["sphere_distance"].as_f64().unwrap() <= d + 1e-9, "{m}");
    }
    assert_eq!(summary["mesh_min_distance"].as_f64().unwrap(), least);
    let out = crate::common::tandem(&[
        "verify",
        "sca",
        "kinematics/dual-iiwa.toml",
        "--exact-boundary",
        "--scenarios",
        "1",
        "--truth",
        "mesh",
    ]);
    crate::common::assert_input_error(&out, &["mesh truth", "DH parameters"]);
}

/// `tandem run --truth mesh --barrier 3` on the dual Panda (tiny budgets): both sampling
/// stages and the closed loop (at that barrier) use the collision geometry, the split and subsampled sets keep the
/// truth, every evaluation names it, and the report states the truth of every figure.
#[test]
fn run_with_mesh_truth_labels_and_judges_by_the_geometry() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    let out = ok(&[
        "run",
        "--json",
        "--setup",
        "kinematics/dual-panda.toml",
        "--truth",
        "mesh",
        "--step",
        "90",
        "--max-per-label",
        "200",
        "--kmax",
        "100",
        "--random-pairs",
        "20000",
        "--random-train-points",
        "100",
        "--scenarios",
        "1",
        "--max-failures",
        "1",
        "--no-fig14",
        "--no-ds",
        "--barrier",
        "3",
        "--workspace-values",
        "6",
        "--workspace-heldout",
        "2000",
        "--gmm-k",
        "4..6",
        "--max-fpr",
        "1",
        "--min-tpr",
        "0",
        "--min-reachable-above",
        "0.05",
        "--out",
        s(&run),
    ]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let command = |name: &str| {
        v["stages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == name)
            .unwrap_or_else(|| panic!("no stage {name}: {v}"))["command"]
            .as_str()
            .unwrap()
            .to_string()
    };
    for stage in ["sca-dataset", "sca-random", "verify"] {
        assert!(
            command(stage).contains("--truth mesh"),
            "{stage}: {}",
            command(stage)
        );
    }
    assert!(
        command("verify").contains("--barrier 3"),
        "{}",
        command("verify")
    );
    for set in ["sca-90deg-train", "sca-90deg-test", "sca-random-train-100"] {
        let info: serde_json::Value = serde_json::from_slice(
            &ok(&[
                "dataset",
                "info",
                s(&run.join("datasets").join(set)),
                "--json",
            ])
            .stdout,
        )
        .unwrap();
        assert!(info["truth"]["mesh"].is_object(), "{set}: {info}");
    }
    for section in ["boundary", "boundary-offgrid"] {
        let path = run.join("report").join(format!("{section}.json"));
        let e: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert!(e["truth"]["mesh"].is_object(), "{section}: {e}");
    }
    let verify: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("report/verify.json")).unwrap())
            .unwrap();
    assert_eq!(verify["summary"]["truth"], "mesh", "{}", verify["summary"]);
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(
        report.contains("Truth of every figure") && report.contains("collision geometry"),
        "{report}"
    );
    assert!(report.contains("labels from"), "{report}");
    assert!(
        report.contains("with barrier 3 (Gamma held at 4)"),
        "{report}"
    );
}

/// The shipped iiwa 14 with collision meshes: every link's mesh loads (8 pieces), its
/// fitted spheres cover them (so mesh truth may prune by sphere distance),
/// and its flange is where the DH table puts it (0.36 + 0.42 + 0.40 + 0.126 m above the
/// base when stretched out).
#[test]
fn the_iiwa14_mesh_cell_has_covered_collision_geometry() {
    let setup =
        tandem::kinematics::Setup::from_file(&root().join("kinematics/dual-iiwa14-mesh.toml"))
            .unwrap();
    let labeler = MeshLabeler::new(&setup, 0, &PackagePaths::default()).unwrap();
    assert!(
        labeler.spheres_cover(),
        "cover gap {:?}",
        labeler.cover_gap()
    );
    for shapes in labeler.shapes() {
        assert_eq!(shapes.piece_count(), 8);
        // The wrist links' meshes are closed and convex: exact hulls, not triangles.
        assert_eq!(shapes.convex_piece_count(), 2);
    }
    let arm = &setup.arms[0].arm;
    let mut state = arm.new_state();
    arm.forward(&[0.0; 7], &mut state);
    let flange = state.end_effector();
    assert!(
        (flange.z - 1.306).abs() < 1e-9 && flange.x.abs() < 1e-9,
        "{flange}"
    );
}

/// Spheres that leave the meshes uncovered cannot prune mesh labels: grid sampling says
/// so on one line and names `--brute-force` (exit 2), before anything is written.
#[test]
fn mesh_truth_refuses_to_prune_by_spheres_that_do_not_cover() {
    let d = tempfile::tempdir().unwrap();
    let urdf =
        root().join("kinematics/example-robot-data/robots/panda_description/urdf/panda.urdf");
    let robot = d.path().join("panda-one-ball.toml");
    std::fs::write(
        &robot,
        format!(
            "name = \"panda-one-ball\"\n[units]\nangle = \"deg\"\nlength = \"m\"\n\
             [urdf]\nfile = \"{}\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_link8\"\nhold = {{ panda_finger_joint1 = 0.04 }}\n\
             [[point]]\nname = \"elbow\"\nat = {{ link = \"panda_link4\" }}\nradius = 0.05\n",
            urdf.display()
        ),
    )
    .unwrap();
    let setup = d.path().join("cell.toml");
    std::fs::write(
        &setup,
        "name = \"one-ball\"\n[units]\nangle = \"deg\"\nlength = \"m\"\n[grid]\n\
         panda_joint1 = { step = 90 }\npanda_joint2 = { step = 90 }\n\
         panda_joint3 = { fixed = 0 }\npanda_joint4 = { values = [-90] }\n\
         panda_joint5 = { fixed = 0 }\npanda_joint6 = { fixed = 90 }\n\
         panda_joint7 = { fixed = 0 }\n\
         [[arm]]\nname = \"left\"\nrobot = \"panda-one-ball.toml\"\n\
         base = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }\n\
         [[arm]]\nname = \"right\"\nrobot = \"panda-one-ball.toml\"\n\
         base = { xyz = [0.0, -1.0, 0.0], rpy = [0.0, 0.0, 0.0] }\n\
         [[pair]]\narms = [\"left\", \"right\"]\n\
         [labels]\nrule = \"paper\"\nboundary = [0.2, 0.23]\nmesh_band = [0.1, 0.13]\n",
    )
    .unwrap();
    let out_dir = d.path().join("out");
    let out = crate::common::tandem(&[
        "sample",
        "sca",
        s(&setup),
        "--truth",
        "mesh",
        "-o",
        s(&out_dir),
    ]);
    crate::common::assert_input_error(&out, &["arm `", "--brute-force", "outside every sphere"]);
    assert!(
        !out_dir.exists(),
        "a refused run left {}",
        out_dir.display()
    );
}

/// The derived iiwa 7 (iiwa 7 link lengths, the iiwa 14's meshes): the default cell with
/// it has the default cell's features at the same q (1e-12 m at 200 random pairs of
/// configurations), so the default boundary can be judged against its meshes; all 8
/// link meshes load, link_1 and link_3 shortened so that their joint housings sit on
/// the iiwa 7's joint axes (their tops scaled by 0.34/0.36 and 0.40/0.42).
#[test]
fn the_derived_iiwa7_has_the_default_cells_features_and_meshes() {
    use tandem::kinematics::Setup;
    let dh = Setup::from_file(&root().join("kinematics/dual-iiwa.toml")).unwrap();
    let mesh = Setup::from_file(&root().join("kinematics/dual-iiwa-mesh.toml")).unwrap();
    let (a, b) = (dh.arm_pair(0), mesh.arm_pair(0));
    assert_eq!(a.feature_dim(), b.feature_dim());
    let mut rng = SplitMix64::new(7);
    let (mut s1, mut s2) = (a.first.new_state(), a.second.new_state());
    let (mut t1, mut t2) = (b.first.new_state(), b.second.new_state());
    let (mut fa, mut fb) = (vec![0.0; a.feature_dim()], vec![0.0; b.feature_dim()]);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let qi = uniform_configuration(&a.first.robot, &mut rng);
        let qj = uniform_configuration(&a.second.robot, &mut rng);
        a.features(&qi, &qj, &mut s1, &mut s2, &mut fa);
        b.features(&qi, &qj, &mut t1, &mut t2, &mut fb);
        for (x, y) in fa.iter().zip(&fb) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(worst < 1e-12, "features differ by {worst} m");
    let labeler = MeshLabeler::new(&mesh, 0, &PackagePaths::default()).unwrap();
    for shapes in labeler.shapes() {
        assert_eq!(shapes.piece_count(), 8);
    }
    // The six 0.10 m spheres of the paper's layout leave the links' housings uncovered;
    // the 12 fitted to the meshes (`dual-iiwa-mesh-fitted.toml`) cover them.
    assert!(!labeler.spheres_cover());
    let fitted = Setup::from_file(&root().join("kinematics/dual-iiwa-mesh-fitted.toml")).unwrap();
    let labeler = MeshLabeler::new(&fitted, 0, &PackagePaths::default()).unwrap();
    assert!(
        labeler.spheres_cover(),
        "cover gap {:?}",
        labeler.cover_gap()
    );
    // Each link's mesh is the iiwa 14's, scaled along z by 0.34/0.36 (link_1) and
    // 0.40/0.42 (link_3), unscaled elsewhere: compare the vertices' heights in link frames.
    let load = |file: &str| CollisionModel::load(&root().join(file), &PackagePaths::default());
    let (seven, fourteen) = (
        load("kinematics/iiwa7-mesh.toml").unwrap(),
        load("kinematics/iiwa14-mesh.toml").unwrap(),
    );
    let top = |m: &CollisionModel, link: &str| {
        let g = m.links.iter().find(|l| l.link == link).unwrap();
        let inverse = g.pieces[0].pose.inverse();
        g.vertices()
            .iter()
            .map(|v| (inverse * v).z)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    for (link, scale) in [
        ("base_link", 1.0),
        ("link_1", 0.34 / 0.36),
        ("link_2", 1.0),
        ("link_3", 0.40 / 0.42),
        ("link_7", 1.0),
    ] {
        let (a, b) = (top(&seven, link), top(&fourteen, link));
        assert!(
            (a - scale * b).abs() < 1e-9,
            "{link}: top {a} vs {b} x {scale}"
        );
    }
}

/// `robot spheres --pad M` writes the spheres the same fit gives without it, each radius
/// grown by M and the margin recorded in `[fit]`: the shipped padded Panda
/// (`panda-padded.spheres.toml`) is panda.spheres.toml's fit plus 0.02 m, sphere for
/// sphere. A negative margin is refused in one line (exit 2).
#[test]
fn padded_spheres_are_the_fitted_ones_grown_by_the_margin() {
    let d = tempfile::tempdir().unwrap();
    let k = root().join("kinematics");
    let robot = d.path().join("p.toml");
    let text = std::fs::read_to_string(k.join("panda.toml"))
        .unwrap()
        .replace(
            "file = \"example-robot-data",
            &format!("file = \"{}/example-robot-data", k.display()),
        )
        .replace(
            "spheres = \"panda.spheres.toml\"",
            "spheres = \"p.spheres.toml\"",
        );
    std::fs::write(&robot, text).unwrap();
    let args = [
        "robot",
        "spheres",
        s(&robot),
        "--budget",
        "12",
        "--seed",
        "0",
        "--pad",
        "0.02",
    ];
    ok(&args);
    let sidecar = |p: &std::path::Path| -> Vec<(String, String, f64)> {
        let t: toml::Table = std::fs::read_to_string(p).unwrap().parse().unwrap();
        t["point"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                (
                    p["name"].to_string(),
                    p["offset"].to_string(),
                    p["radius"].as_float().unwrap(),
                )
            })
            .collect()
    };
    // Sphere for sphere: the same name and centre, the radius + 0.02 m.
    let assert_padded = |padded: &[(String, String, f64)], fitted: &[(String, String, f64)]| {
        assert_eq!(padded.len(), fitted.len());
        for ((n1, o1, r1), (n2, o2, r2)) in padded.iter().zip(fitted) {
            assert_eq!((n1, o1, *r1), (n2, o2, r2 + 0.02));
        }
    };
    let padded = sidecar(&d.path().join("p.spheres.toml"));
    assert_padded(&padded, &sidecar(&k.join("panda.spheres.toml")));
    assert_eq!(sidecar(&k.join("panda-padded.spheres.toml")), padded);
    // The shipped padded UR5 likewise.
    assert_padded(
        &sidecar(&k.join("ur5-padded.spheres.toml")),
        &sidecar(&k.join("ur5.spheres.toml")),
    );
    for cell in ["dual-panda-padded", "ur5-panda-padded"] {
        ok(&["setup", "check", &format!("kinematics/{cell}.toml")]);
    }
    let written = std::fs::read_to_string(d.path().join("p.spheres.toml")).unwrap();
    assert!(written.contains("\npad = 0.02\n") && written.contains("--pad 0.02`"));
    let out = crate::common::tandem(&[
        "robot",
        "spheres",
        s(&robot),
        "--budget",
        "12",
        "--pad=-0.01",
        "--force",
    ]);
    crate::common::assert_input_error(&out, &["--pad -0.01"]);
}
