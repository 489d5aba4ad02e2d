//! Bad collision geometry, in the style of tests/it/bad_inputs.rs: a missing, unreadable
//! or empty mesh, an unsupported format, a non-serial chain, a `package://` that
//! resolves nowhere. Each must end with exit code 2 in one line on stderr that names
//! the file and the link (or joint) at fault, without a panic, and write no sidecar.

use crate::common::{root, s};

use std::path::{Path, PathBuf};
use std::process::Command;

/// A copy of the shipped Panda (robot file, URDF tree, meshes) in a temporary directory.
fn panda_copy() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let k = tmp.path().join("k");
    let src = root().join("kinematics");
    let tree = "example-robot-data/robots/panda_description";
    for rel in ["urdf/panda.urdf", "LICENSE"] {
        let to = k.join(tree).join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(src.join(tree).join(rel), to).unwrap();
    }
    let meshes = src.join(tree).join("meshes/collision");
    let to = k.join(tree).join("meshes/collision");
    std::fs::create_dir_all(&to).unwrap();
    for e in std::fs::read_dir(meshes).unwrap().flatten() {
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
    std::fs::copy(src.join("panda.toml"), k.join("panda.toml")).unwrap();
    (tmp, k)
}

fn edit(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{} has no `{from}`", path.display());
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

fn spheres(k: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args([
            "robot",
            "spheres",
            s(&k.join("panda.toml")),
            "--budget",
            "12",
        ])
        .args(extra)
        .env_remove("ROS_PACKAGE_PATH")
        .output()
        .unwrap()
}

/// Exit 2, one line, every needle in it, and no sidecar written.
fn fails_with(k: &Path, out: std::process::Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
    assert!(!k.join("panda.spheres.toml").exists());
}

const URDF: &str = "example-robot-data/robots/panda_description/urdf/panda.urdf";
const MESHES: &str = "example-robot-data/robots/panda_description/meshes/collision";

#[test]
fn a_missing_mesh_names_the_link_and_the_places_looked_at() {
    let (_t, k) = panda_copy();
    std::fs::remove_file(k.join(MESHES).join("link3.stl")).unwrap();
    let out = spheres(&k, &[]);
    fails_with(
        &k,
        out,
        &[
            "panda.urdf",
            "link `panda_link3`",
            "link3.stl",
            "resolves nowhere",
        ],
    );
}

#[test]
fn an_unreadable_mesh_names_the_file_and_the_link() {
    let (_t, k) = panda_copy();
    // A binary STL whose header promises more triangles than the file holds.
    let p = k.join(MESHES).join("link5.stl");
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let out = spheres(&k, &[]);
    fails_with(&k, out, &["link `panda_link5`", "link5.stl", "cannot read"]);
}

#[test]
fn an_empty_mesh_names_the_file_and_the_link() {
    let (_t, k) = panda_copy();
    std::fs::write(k.join(MESHES).join("hand.stl"), b"").unwrap();
    let out = spheres(&k, &[]);
    fails_with(&k, out, &["link `panda_hand`", "hand.stl", "empty"]);
}

#[test]
fn an_unsupported_format_names_the_file_and_the_link() {
    let (_t, k) = panda_copy();
    std::fs::copy(
        k.join(MESHES).join("link1.stl"),
        k.join(MESHES).join("link1.ply"),
    )
    .unwrap();
    edit(&k.join(URDF), "collision/link1.stl", "collision/link1.ply");
    let out = spheres(&k, &[]);
    fails_with(
        &k,
        out,
        &["link `panda_link1`", "link1.ply", "unsupported mesh format"],
    );
}

#[test]
fn a_package_that_resolves_nowhere_says_how_to_point_at_it() {
    let (_t, k) = panda_copy();
    edit(
        &k.join(URDF),
        "package://example-robot-data/robots/panda_description/meshes/collision/link2.stl",
        "package://franka_description/meshes/collision/link2.stl",
    );
    let out = spheres(&k, &[]);
    fails_with(
        &k,
        out,
        &[
            "link `panda_link2`",
            "package://franka_description",
            "--package-path",
        ],
    );
    // Pointed at by --package-path, it resolves.
    let pkg = k.join("pkgs/franka_description/meshes/collision");
    std::fs::create_dir_all(&pkg).unwrap();
    std::fs::copy(k.join(MESHES).join("link2.stl"), pkg.join("link2.stl")).unwrap();
    let out = spheres(&k, &["--package-path", s(&k.join("pkgs")), "-q"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(k.join("panda.spheres.toml").exists());
}

#[test]
fn a_non_serial_chain_names_the_joint() {
    let (_t, k) = panda_copy();
    // Without the held fingers, the hand's finger joints branch off the chain.
    edit(
        &k.join("panda.toml"),
        "hold = { panda_finger_joint1 = 0.04 }",
        "",
    );
    let out = spheres(&k, &[]);
    fails_with(
        &k,
        out,
        &[
            "panda.urdf",
            "joint `panda_finger_joint1`",
            "not a serial chain",
        ],
    );
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["robot", "show", s(&k.join("panda.toml"))])
        .output()
        .unwrap();
    fails_with(
        &k,
        out,
        &["joint `panda_finger_joint1`", "not a serial chain"],
    );
}

#[test]
fn a_mimic_joint_on_the_chain_is_refused() {
    let (_t, k) = panda_copy();
    edit(
        &k.join(URDF),
        "<axis xyz=\"0 0 1\"/>\n        <limit effort=\"12.0\" lower=\"-2.8973\" upper=\"2.8973\" velocity=\"2.61\"/>",
        "<axis xyz=\"0 0 1\"/>\n        <mimic joint=\"panda_joint1\"/>\n        <limit effort=\"12.0\" lower=\"-2.8973\" upper=\"2.8973\" velocity=\"2.61\"/>",
    );
    let out = spheres(&k, &[]);
    fails_with(&k, out, &["panda.urdf", ".mimic", "not supported"]);
}

#[test]
fn a_missing_sidecar_says_which_command_writes_it() {
    let (_t, k) = panda_copy();
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["robot", "show", s(&k.join("panda.toml"))])
        .output()
        .unwrap();
    fails_with(&k, out, &["panda.toml", "spheres", "tandem robot spheres"]);
}
