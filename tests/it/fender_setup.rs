//! `kinematics/fender.toml`, the geometry of the authors' published Fender boundaries:
//! tandem's features for it have the structure of the published ones (each arm's
//! constant P0 and P1, the sixth point at the wrist centre), and every published test
//! point is a configuration of tandem's 20 deg grid that passes the setup's filters.

use crate::common;

use std::collections::HashMap;

use nalgebra::Point3;
use tandem::kinematics::Setup;
use tandem::model::read_svmgrad_test_data;
use tandem::sca::ArmGrid;

fn fender() -> Setup {
    Setup::from_file(&common::root().join("kinematics/fender.toml")).unwrap()
}

/// The published feature vectors' constants (first 18 features the iiwa 14's points).
const P0_P1: [[[f64; 3]; 2]; 2] = [
    [[0.0, -1.3, 0.324383], [0.0, -1.3, 0.504383]],
    [[0.0, 0.0, 0.17], [0.0, 0.0, 0.34]],
];

#[test]
fn fender_points_have_the_published_structure() {
    let setup = fender();
    assert_eq!(setup.arms.len(), 2);
    assert_eq!(setup.pairs, vec![(0, 1)]);
    for (a, arm) in setup.arms.iter().enumerate() {
        assert_eq!(arm.arm.point_count(), 6);
        let grid = ArmGrid::new(arm, None).unwrap();
        let mut visited = 0;
        // Every 97th configuration: a spread over all joints.
        let len = grid.grid.len();
        grid.walk(0..len, |i, _q, s| {
            if i % 97 != 0 {
                return;
            }
            visited += 1;
            for (p, want) in P0_P1[a].iter().enumerate() {
                let err = (s.points[p] - Point3::from(*want)).norm();
                assert!(
                    err < 1e-12,
                    "arm {a} point {p} at grid index {i}: off by {err:e}"
                );
            }
            // P5 is the wrist centre o5, so P4 = (o4 + o5) / 2 puts it at 2 P4 - P3.
            let o5 = Point3::from(2.0 * s.points[4].coords - s.points[3].coords);
            assert!((s.points[5] - o5).norm() < 1e-12, "arm {a} index {i}");
            assert!((s.end_effector() - s.points[5]).norm() < 1e-12);
        });
        assert!(visited > 3000, "arm {a}: {visited} configurations visited");
    }
}

/// An arm's distinct 18-vectors with whether they pass the filters, by elbow cell.
type ArmTable = (HashMap<[i64; 3], Vec<usize>>, Vec<([f64; 18], bool)>);

/// 5 mm cells of a point, for finding grid configurations near a published one.
fn cell(p: &[f64]) -> [i64; 3] {
    [0, 1, 2].map(|k| (p[k] / 0.005).floor() as i64)
}

#[test]
fn every_published_test_point_is_a_fender_grid_configuration() {
    let Some(dir) =
        common::published_fender("every_published_test_point_is_a_fender_grid_configuration")
    else {
        return;
    };
    let setup = fender();
    // Each arm's distinct 18-vectors on the grid (q5..q7 move no point here), indexed by
    // the cell of their elbow P3, with whether the configuration passes the filters.
    let tables: Vec<ArmTable> = setup
        .arms
        .iter()
        .map(|arm| {
            let grid = ArmGrid::new(arm, None).unwrap();
            let mut rows: Vec<([f64; 18], bool)> = Vec::new();
            let mut by_cell: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
            grid.walk(0..grid.grid.len(), |_, q, s| {
                if (q[4] + 170f64.to_radians()).abs() > 1e-12
                    || (q[5] + 120f64.to_radians()).abs() > 1e-12
                {
                    return; // the first q5, q6 values only: the others repeat the points
                }
                let mut v = [0.0; 18];
                for (p, x) in s.points.iter().enumerate() {
                    v[3 * p..3 * p + 3].copy_from_slice(x.coords.as_slice());
                }
                by_cell.entry(cell(&v[9..12])).or_default().push(rows.len());
                rows.push((v, arm.accepts(&s.end_effector())));
            });
            (by_cell, rows)
        })
        .collect();
    assert_eq!(tables[0].1.len(), 18 * 13 * 18 * 13);
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with("Data-Fender.txt") {
            continue;
        }
        files += 1;
        let data = read_svmgrad_test_data(&path).unwrap();
        assert_eq!(data.x.ncols(), 36, "{name}");
        for (m, row) in data.x.outer_iter().enumerate() {
            for (a, (by_cell, rows)) in tables.iter().enumerate() {
                let published: Vec<f64> = row.iter().skip(18 * a).take(18).copied().collect();
                let c = cell(&published[9..12]);
                let mut best = (f64::INFINITY, false);
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            let key = [c[0] + dx, c[1] + dy, c[2] + dz];
                            for &r in by_cell.get(&key).into_iter().flatten() {
                                let (v, accepted) = &rows[r];
                                let d = v
                                    .iter()
                                    .zip(&published)
                                    .map(|(x, y)| (x - y).abs())
                                    .fold(0.0, f64::max);
                                if d < best.0 {
                                    best = (d, *accepted);
                                }
                            }
                        }
                    }
                }
                // The published files print six decimals.
                assert!(
                    best.0 < 2e-5,
                    "{name} point {m} arm {a}: nearest grid configuration {:e} m away",
                    best.0
                );
                assert!(
                    best.1,
                    "{name} point {m} arm {a}: its configuration fails the setup's filters"
                );
            }
        }
    }
    assert_eq!(files, 7, "published test-data files in {}", dir.display());
}
