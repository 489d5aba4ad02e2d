//! The exact distance oracle (`kinematics::collision::distance`) on a mesh robot against
//! an independent brute force: every triangle of one Panda against every triangle of
//! another, with a closed-form triangle-triangle distance written here.

use std::sync::Arc;

use nalgebra::{IsometryMatrix3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use tandem::kinematics::collision::distance::{closest_links, ArmShapes, PosedPieces};
use tandem::kinematics::collision::mesh::{winding_number, Triangle};
use tandem::kinematics::collision::{CollisionModel, PackagePaths, PieceShape};
use tandem::kinematics::{Arm, Robot};
use tandem::util::SplitMix64;

use crate::common::root;

fn unit(rng: &mut SplitMix64) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Closest point of triangle `t` to `p` (Ericson, Real-Time Collision Detection 5.1.5).
fn closest_on_triangle(p: &Point3<f64>, t: &Triangle) -> Point3<f64> {
    let (a, b, c) = (t[0], t[1], t[2]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// Distance between segments p0-p1 and q0-q1 (Ericson 5.1.9).
fn segment_distance(p0: &Point3<f64>, p1: &Point3<f64>, q0: &Point3<f64>, q1: &Point3<f64>) -> f64 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    let (c, b) = (d1.dot(&r), d1.dot(&d2));
    let denom = a * e - b * b;
    let mut s = if denom > 1e-18 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    ((p0 + d1 * s) - (q0 + d2 * t)).norm()
}

/// Whether segment p-q crosses triangle t (Moller-Trumbore, parameter in [0, 1]).
fn segment_crosses(p: &Point3<f64>, q: &Point3<f64>, t: &Triangle) -> bool {
    let dir = q - p;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = dir.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-18 {
        return false;
    }
    let s = p - t[0];
    let u = s.dot(&h) / det;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let qv = s.cross(&e1);
    let v = dir.dot(&qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    (0.0..=1.0).contains(&(e2.dot(&qv) / det))
}

/// Triangle-triangle distance: 0 when they cross, else the least of the six
/// vertex-face and nine edge-edge distances.
fn triangle_distance(a: &Triangle, b: &Triangle) -> f64 {
    for k in 0..3 {
        if segment_crosses(&a[k], &a[(k + 1) % 3], b) || segment_crosses(&b[k], &b[(k + 1) % 3], a)
        {
            return 0.0;
        }
    }
    let mut d = f64::INFINITY;
    for p in a {
        d = d.min((p - closest_on_triangle(p, b)).norm());
    }
    for p in b {
        d = d.min((p - closest_on_triangle(p, a)).norm());
    }
    for i in 0..3 {
        for j in 0..3 {
            d = d.min(segment_distance(
                &a[i],
                &a[(i + 1) % 3],
                &b[j],
                &b[(j + 1) % 3],
            ));
        }
    }
    d
}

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

/// 1,000 random configuration pairs of two Pandas whose bases are 0.45 m apart (facing
/// each other), so that contact, near misses and far pairs all occur: the oracle's
/// distance equals the brute force's to 1e-9 m, and its zeros are crossings or a piece
/// inside a mesh.
#[test]
fn panda_pair_distances_match_a_triangle_brute_force() {
    let path = root().join("kinematics/panda.toml");
    let model = CollisionModel::load(&path, &PackagePaths::default()).unwrap();
    let shapes = ArmShapes::new(&model).unwrap();
    let robot = Arc::new(Robot::from_file(&path).unwrap());
    let arms = [
        Arm::new("a", robot.clone(), IsometryMatrix3::identity()),
        Arm::new(
            "b",
            robot.clone(),
            IsometryMatrix3::from_parts(
                Translation3::new(0.0, -0.45, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI)
                    .to_rotation_matrix(),
            ),
        ),
    ];
    let pairs: usize = std::env::var("TANDEM_MESH_PAIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000);
    let start = std::time::Instant::now();
    // Pair i draws from its own seed: the same pairs at any thread count.
    let results: Vec<(f64, f64, bool)> = (0..pairs)
        .into_par_iter()
        .map(|i| {
            let mut rng = SplitMix64::new(18 + i as u64);
            let mut states = arms.each_ref().map(|a| a.new_state());
            for (arm, state) in arms.iter().zip(&mut states) {
                let q: Vec<f64> = arm
                    .robot
                    .chain()
                    .joints()
                    .iter()
                    .map(|j| j.limits.lower + (j.limits.upper - j.limits.lower) * unit(&mut rng))
                    .collect();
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
        "{pairs} pairs: {contacts} contacts, {near} within 0.1 m, worst difference {worst:e} m, {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(
        contacts >= pairs / 20 && near >= pairs / 20,
        "{contacts} contacts, {near} near: too few to test"
    );
}
