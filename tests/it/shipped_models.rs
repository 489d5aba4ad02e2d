//! The shipped default models (`models/<setup>/`, made by `scripts/ship-models.sh`):
//! every file is the one its card lists, every model loads, the boundary was trained on
//! the setup file shipped today (sha256), its SVMGrad export is the same function, and
//! on a freshly sampled off-grid set (a seed no run uses) the boundary meets the figures on
//! its card within sampling error; each workspace GMM gives its card's figures on its
//! held-out set and on random configurations it never met, both drawn again.

use crate::common;

use std::path::{Path, PathBuf};

use crate::common::{ok, s};
use serde_json::Value;
use sha2::{Digest, Sha256};
use tandem::model::{read_svmgrad, ModelFile, ModelKind};

/// The setups whose default models `models/` must carry.
const SHIPPED: [&str; 2] = ["dual-iiwa", "fender"];

fn card(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("card.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn shipped() -> Vec<(PathBuf, Value)> {
    SHIPPED
        .iter()
        .map(|name| {
            let dir = common::root().join("models").join(name);
            let c = card(&dir);
            assert_eq!(c["setup"], *name);
            (dir, c)
        })
        .collect()
}

/// `tandem eval MODEL DATA --json EXTRA...` (which must succeed), parsed.
fn eval_json(model: &Path, data: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["-q", "eval", s(model), s(data), "--json"];
    args.extend(extra);
    serde_json::from_slice(&ok(&args).stdout).unwrap()
}

/// A sampled rate may differ from the card's by four binomial standard deviations of the
/// fresh sample (at the card's rate, at least one pair's worth) and 0.2 points.
fn assert_close(what: &str, fresh: f64, card: f64, n: f64) {
    let sd = (card * (1.0 - card) / n).sqrt().max(1.0 / n);
    assert!(
        (fresh - card).abs() <= 4.0 * sd + 0.002,
        "{what}: {fresh:.4} on the fresh sample of {n}, card says {card:.4}"
    );
}

#[test]
fn shipped_files_match_their_cards_and_setups() {
    for (dir, c) in shipped() {
        let setup = common::root().join(c["setup_file"].as_str().unwrap());
        let setup_hash = sha256(&setup);
        assert_eq!(
            c["setup_sha256"].as_str().unwrap(),
            setup_hash,
            "{}: retrain with scripts/ship-models.sh, the setup changed",
            setup.display()
        );
        let files = c["files"].as_object().unwrap();
        assert!(
            !files.is_empty(),
            "{}: the card lists no files",
            dir.display()
        );
        for (name, hash) in files {
            assert_eq!(
                sha256(&dir.join(name)),
                hash.as_str().unwrap(),
                "{}/{name}",
                dir.display()
            );
        }
        // Every model file present is on the card, and loads as its kind.
        for entry in std::fs::read_dir(&dir).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().to_string();
            if name.ends_with(".tndm") {
                assert!(files.contains_key(&name), "{name} is not on the card");
                let kind = match name.as_str() {
                    "boundary.tndm" => ModelKind::Boundary,
                    "ds.tndm" => ModelKind::LpvDs,
                    _ => ModelKind::WorkspaceGmm,
                };
                ModelFile::load_kind(&dir.join(&name), kind).unwrap();
            }
        }
        let model = ModelFile::load(&dir.join("boundary.tndm")).unwrap();
        assert_eq!(model.meta.param("setup_sha256"), Some(setup_hash.as_str()));
        let b = ModelFile::load_boundary(&dir.join("boundary.tndm")).unwrap();
        assert_eq!(
            b.basis_count() as u64,
            c["boundary"]["basis_vectors"].as_u64().unwrap()
        );
        // The SVMGrad text is the same Gamma (printed to 8 decimals).
        let svm =
            read_svmgrad(&dir.join(c["boundary"]["svmgrad"].as_str().unwrap()), None).unwrap();
        assert_eq!(svm.basis_count(), b.basis_count());
        let x: Vec<f64> = (0..b.dim()).map(|k| 0.1 * (k % 7) as f64 - 0.3).collect();
        let (g1, g2) = (b.gamma(&x).unwrap(), svm.gamma(&x).unwrap());
        assert!(
            (g1 - g2).abs() < 1e-4 * (1.0 + g1.abs()),
            "Gamma {g1} vs {g2}"
        );
    }
}

#[test]
fn shipped_boundaries_meet_their_cards_on_fresh_off_grid_pairs() {
    for (dir, c) in shipped() {
        let setup = c["setup_file"].as_str().unwrap();
        let t = tempfile::tempdir().unwrap();
        let data = t.path().join("fresh");
        // 3 M random configuration pairs (a few thousand labelled), a seed no run uses.
        ok(&[
            "-q",
            "sample",
            "sca",
            setup,
            "--random",
            "3000000",
            "--seed",
            "424242",
            "-o",
            s(&data),
        ]);
        let boundary = dir.join("boundary.tndm");
        let fresh = eval_json(&boundary, &data, &[]);
        let want = &c["boundary"]["offgrid_test"];
        let conf = &fresh["confusion"];
        let collided = (conf["fp"].as_u64().unwrap() + conf["tn"].as_u64().unwrap()) as f64;
        let free = (conf["tp"].as_u64().unwrap() + conf["fn"].as_u64().unwrap()) as f64;
        assert!(
            collided > 500.0 && free > 500.0,
            "{}: too few fresh pairs",
            dir.display()
        );
        let name = dir.display();
        assert_close(
            &format!("{name} FPR"),
            fresh["fpr"].as_f64().unwrap(),
            want["fpr"].as_f64().unwrap(),
            collided,
        );
        assert_close(
            &format!("{name} TPR"),
            fresh["tpr"].as_f64().unwrap(),
            want["tpr"].as_f64().unwrap(),
            free,
        );
    }
}

#[test]
fn shipped_workspace_models_give_their_cards_figures_on_regenerated_sets() {
    for (dir, c) in shipped() {
        let setup = c["setup_file"].as_str().unwrap();
        for (arm, w) in c["workspace"].as_object().unwrap() {
            let model = dir.join(w["file"].as_str().unwrap());
            // The held-out set and a set the model never met (random configurations of
            // two seeds), drawn again: the card's counts exactly. The card, not this test,
            // says whether they clear `tandem eval`'s 98 % floor.
            for (draws, card) in [
                (&w["heldout"], &w["evaluation"]["reachable_above"]),
                (&w["unseen"], &w["unseen"]["reachable_above"]),
            ] {
                let t = tempfile::tempdir().unwrap();
                let data = t.path().join("random");
                let (count, seed) = (draws["count"].to_string(), draws["seed"].to_string());
                ok(&[
                    "-q",
                    "sample",
                    "workspace",
                    setup,
                    "--arm",
                    arm,
                    "--random",
                    &count,
                    "--seed",
                    &seed,
                    "-o",
                    s(&data),
                ]);
                let fresh = eval_json(&model, &data, &["--min-reachable-above", "0"]);
                let share = &fresh["reachable_above"];
                let what = format!(
                    "{} {arm}, {count} configurations, seed {seed}",
                    dir.display()
                );
                assert_eq!(share["count"], card["count"], "{what}");
                assert_eq!(share["expected_side"], card["expected_side"], "{what}");
            }
        }
    }
}
