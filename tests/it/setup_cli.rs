//! `tandem setup show`: every arm of a setup placed and posed, as text/JSON (world
//! sphere centres) and as an SVG (one group per arm and view).

use crate::common::{self, assert_input_error, root, s, tandem};
use nalgebra::{Point3, Rotation3, Vector3};

/// A copy of dual-iiwa whose right arm is turned (roll, pitch, yaw 10, 20, 30 deg), so
/// that a missing or transposed base rotation shows in the world positions.
fn turned_setup(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("kinematics/dual-iiwa.toml")).unwrap();
    let text = text.replace(
        "base = { xyz = [0.0, -1.3, 0.144383], rpy = [0.0, 0.0, 0.0] }",
        "base = { xyz = [0.0, -1.3, 0.144383], rpy = [10.0, 20.0, 30.0] }",
    );
    assert!(text.contains("rpy = [10.0, 20.0, 30.0]"));
    std::fs::copy(root().join("kinematics/iiwa7.toml"), dir.join("iiwa7.toml")).unwrap();
    let path = dir.join("turned.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn world_sphere_centres_are_robot_fk_moved_by_the_base() {
    let tmp = tempfile::tempdir().unwrap();
    let setup = turned_setup(tmp.path());
    let q = "10,-40,5,70,-20,30,0";
    let arg = format!("right={q}");
    let out = common::ok(&["setup", "show", s(&setup), "--q", &arg, "--deg", "--json"]);
    let view: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let right = &view["arms"][1];
    assert_eq!(right["name"], "right");
    let fk = common::ok(&[
        "robot",
        "fk",
        "kinematics/iiwa7.toml",
        "--q",
        q,
        "--deg",
        "--json",
    ]);
    let fk: serde_json::Value = serde_json::from_slice(&fk.stdout).unwrap();
    let points = fk["points"].as_array().unwrap();
    let spheres = right["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), points.len());
    let r =
        Rotation3::from_euler_angles(10f64.to_radians(), 20f64.to_radians(), 30f64.to_radians());
    let t = Vector3::new(0.0, -1.3, 0.144383);
    for (sphere, p) in spheres.iter().zip(points) {
        let local = numbers(p);
        let want = r * Point3::new(local[0], local[1], local[2]) + t;
        let got = numbers(&sphere["centre"]);
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-12, "{sphere} vs {want}");
        }
    }
    // The left arm was not given: zeros, at the origin.
    assert!(numbers(&view["arms"][0]["q"]).iter().all(|v| *v == 0.0));
    assert!((numbers(&right["base_rpy"])[2] - 30f64.to_radians()).abs() < 1e-12);
    // The text prints the same centres.
    let text = common::ok(&["setup", "show", s(&setup), "--q", &arg, "--deg"]);
    let text = String::from_utf8(text.stdout).unwrap();
    let c = numbers(&spheres[3]["centre"]);
    let row = text
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with("P3 "))
        .unwrap();
    for v in &c {
        assert!(row.contains(&format!("{v:.6}")), "{row} vs {c:?}");
    }
    assert!(
        text.contains("rpy (10.000000, 20.000000, 30.000000) deg"),
        "{text}"
    );
}

#[test]
fn svg_has_one_group_per_arm_and_view_with_its_spheres_and_meshes() {
    let tmp = tempfile::tempdir().unwrap();
    let svg = tmp.path().join("cell.svg");
    let args = [
        "setup",
        "show",
        "kinematics/ur5-panda.toml",
        "--q",
        "panda=0,-30,0,-120,0,90,45",
        "--deg",
        "--svg",
        s(&svg),
        "-q",
    ];
    common::ok(&args);
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG is XML");
    let setup =
        tandem::kinematics::Setup::from_file(&root().join("kinematics/ur5-panda.toml")).unwrap();
    for a in &setup.arms {
        let groups: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("g") && n.attribute("data-arm") == Some(&a.arm.name))
            .collect();
        assert_eq!(
            groups.len(),
            3,
            "{}: one group in each of 3 views",
            a.arm.name
        );
        for g in groups {
            let count = |tag: &str| g.children().filter(|c| c.has_tag_name(tag)).count();
            assert_eq!(count("circle"), a.arm.robot.points().len());
            assert!(count("polygon") > 0, "{}: mesh outlines", a.arm.name);
            let label = g.children().find(|c| c.has_tag_name("text")).unwrap();
            assert_eq!(label.text(), Some(a.arm.name.as_str()));
        }
    }
    for view in [
        "top (x right, y up)",
        "front (x right, z up)",
        "side (y right, z up)",
    ] {
        assert!(text.contains(view), "{view}");
    }
    assert_eq!(
        text.matches(">0.5 m</text>").count(),
        3,
        "a scale bar per view"
    );
    // No overwrite without --force.
    assert_input_error(&tandem(&args), &["cell.svg"]);
    let mut forced = args.to_vec();
    forced.push("--force");
    common::ok(&forced);
}

#[test]
fn a_dh_setup_draws_spheres_only() {
    let tmp = tempfile::tempdir().unwrap();
    let svg = tmp.path().join("dual.svg");
    common::ok(&[
        "setup",
        "show",
        "kinematics/dual-iiwa.toml",
        "--svg",
        s(&svg),
        "-q",
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(text.matches("<circle ").count(), 3 * 12);
    assert_eq!(text.matches("<polygon ").count(), 0);
}

#[test]
fn bad_joint_values_are_one_line() {
    let show = |q: &str| tandem(&["setup", "show", "kinematics/dual-iiwa.toml", "--q", q]);
    assert_input_error(
        &show("lft=0,0,0,0,0,0,0"),
        &["--q lft", "no such arm", "left, right"],
    );
    assert_input_error(
        &show("left=0,0"),
        &["--q left", "expected 7 joint values", "got 2"],
    );
    assert_input_error(&show("0,0,0,0,0,0,0"), &["expected ARM=Q1,Q2,..."]);
    assert_input_error(&show("left=0,x,0,0,0,0,0"), &["--q left", "`x`"]);
    let twice = tandem(&[
        "setup",
        "show",
        "kinematics/dual-iiwa.toml",
        "--q",
        "left=0,0,0,0,0,0,0",
        "--q",
        "left=0,0,0,0,0,0,0",
    ]);
    assert_input_error(&twice, &["--q left: given twice"]);
}
