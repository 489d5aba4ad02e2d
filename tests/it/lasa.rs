//! LASA handwriting shapes under the ds-opt protocol (issue 20), when the data is at
//! hand: `scripts/fetch-lasa.sh` writes it to `target/lasa` (or set `LASA_DIR`). Without
//! it every test here prints a message and passes, so CI needs no download; the full
//! benchmark is `scripts/bench-lasa.sh`.

use std::path::PathBuf;

use tandem::lpvds::dsopt::{score, SimulationOptions};
use tandem::lpvds::{fit_directory, load_demonstrations, Constraint, LpvDsParams};

fn lasa_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("LASA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/lasa"));
    if dir.join("Snake/train").is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: no LASA data at {} (run scripts/fetch-lasa.sh)",
            dir.display()
        );
        None
    }
}

/// Snake (a loop the position-only O1 fit cuts): the P-QLF fit with the searched P
/// converges from every test start and has a lower ds-opt velocity error than O1.
#[test]
fn snake_pqlf_beats_o1_on_the_test_demonstrations() {
    let Some(dir) = lasa_dir() else { return };
    let shape = dir.join("Snake");
    let test = load_demonstrations(&shape.join("test")).unwrap();
    let pairs: Vec<_> = test
        .iter()
        .map(|d| (d.position.view(), d.velocity.as_ref().unwrap().view()))
        .collect();
    let run = |c: Constraint| {
        let params = LpvDsParams::first_order().constraint(c);
        let f = fit_directory(&shape.join("train"), &params, |_| {}).unwrap();
        assert!(f.model.certificate() < 0.0);
        let s = score(&f.model, &pairs, &SimulationOptions::default()).unwrap();
        let last = |r: &ndarray::Array2<f64>| {
            let x = r.row(r.nrows() - 1);
            (x[0] * x[0] + x[1] * x[1]).sqrt()
        };
        (s.rmse, s.reproductions.iter().map(last).fold(0.0, f64::max))
    };
    let (o1, _) = run(Constraint::O1);
    let (pqlf, worst_end) = run(Constraint::Pqlf);
    println!(
        "Snake ds-opt RMSE: o1 {o1:.3}, pqlf {pqlf:.3}; worst final distance {worst_end:.3} mm"
    );
    assert!(pqlf < o1, "{pqlf} vs {o1}");
    assert!(
        worst_end < 1.0,
        "a reproduction ends {worst_end} mm from the target"
    );
}
