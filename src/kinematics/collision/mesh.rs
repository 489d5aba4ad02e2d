//! Triangle soups: collision meshes read through mesh-loader (STL, Collada, OBJ), the
//! URDF primitives tessellated so that the tessellation encloses the true shape, and
//! the geometry the sphere fit and its checks need (enclosed volume, inside test by
//! generalised winding number, subdivision, seeded surface samples, closed-form
//! triangle-triangle distances).

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{IsometryMatrix3, Point3, Vector3};

use crate::util::SplitMix64;

/// A triangle by its three corners.
pub type Triangle = [Point3<f64>; 3];

/// Why a mesh file gave no triangles.
#[derive(Debug)]
pub enum MeshReadError {
    Io(std::io::Error),
    Unsupported(String),
    Empty,
}

/// Reads every mesh of a mesh file (scaled per axis), as triangles.
pub fn read_mesh(path: &Path, scale: [f64; 3]) -> Result<Vec<Triangle>, MeshReadError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !matches!(ext.as_str(), "stl" | "dae" | "obj") {
        return Err(MeshReadError::Unsupported(format!(
            "unsupported mesh format `.{ext}`: expected .stl, .dae or .obj"
        )));
    }
    let bytes = std::fs::read(path).map_err(MeshReadError::Io)?;
    if bytes.is_empty() {
        return Err(MeshReadError::Empty);
    }
    let scene = mesh_loader::Loader::default()
        .load_from_slice(&bytes, path)
        .map_err(MeshReadError::Io)?;
    let mut tris = Vec::new();
    for mesh in &scene.meshes {
        let v = |i: u32| -> Option<Point3<f64>> {
            let p = mesh.vertices.get(i as usize)?;
            Some(Point3::new(
                p[0] as f64 * scale[0],
                p[1] as f64 * scale[1],
                p[2] as f64 * scale[2],
            ))
        };
        for f in &mesh.faces {
            if let (Some(a), Some(b), Some(c)) = (v(f[0]), v(f[1]), v(f[2])) {
                tris.push([a, b, c]);
            }
        }
    }
    if tris.is_empty() {
        return Err(MeshReadError::Empty);
    }
    if tris
        .iter()
        .flatten()
        .any(|p| !p.coords.iter().all(|x| x.is_finite()))
    {
        return Err(MeshReadError::Unsupported(
            "a vertex is not a finite number".into(),
        ));
    }
    Ok(tris)
}

/// A box of `size` centred at the origin (12 triangles, exact).
pub fn box_triangles(size: [f64; 3]) -> Vec<Triangle> {
    let h = Vector3::from(size) / 2.0;
    let corner = |i: usize| {
        Point3::new(
            if i & 1 == 0 { -h.x } else { h.x },
            if i & 2 == 0 { -h.y } else { h.y },
            if i & 4 == 0 { -h.z } else { h.z },
        )
    };
    // Each face as a quad of corner indices, wound outwards.
    const FACES: [[usize; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    FACES
        .iter()
        .flat_map(|q| {
            [
                [corner(q[0]), corner(q[1]), corner(q[2])],
                [corner(q[0]), corner(q[2]), corner(q[3])],
            ]
        })
        .collect()
}

/// Segments around a circle: the polygon circumscribes the circle (its edges touch it).
const AROUND: usize = 24;

/// A cylinder of `radius` and `length` along z, centred at the origin, as a
/// circumscribed prism (every point of the cylinder is inside the prism).
pub fn cylinder_triangles(radius: f64, length: f64) -> Vec<Triangle> {
    let r = radius / (PI / AROUND as f64).cos();
    let h = length / 2.0;
    let ring = |z: f64, k: usize| {
        let t = 2.0 * PI * k as f64 / AROUND as f64;
        Point3::new(r * t.cos(), r * t.sin(), z)
    };
    let mut tris = Vec::with_capacity(4 * AROUND);
    for k in 0..AROUND {
        let (a0, a1) = (ring(-h, k), ring(-h, k + 1));
        let (b0, b1) = (ring(h, k), ring(h, k + 1));
        tris.push([a0, a1, b1]);
        tris.push([a0, b1, b0]);
        tris.push([Point3::new(0.0, 0.0, -h), a1, a0]);
        tris.push([Point3::new(0.0, 0.0, h), b0, b1]);
    }
    tris
}

/// A UV sphere of `radius` whose faces all lie outside the sphere (vertices pushed out
/// by the largest face's sag), shifted by `centre_z` and with its equator stretched into
/// a cylinder of half-length `half` (a capsule when `half > 0`).
fn capsule_like(radius: f64, half: f64) -> Vec<Triangle> {
    const RINGS: usize = 12;
    let unit = |i: usize, k: usize| {
        let phi = PI * i as f64 / RINGS as f64;
        let t = 2.0 * PI * k as f64 / AROUND as f64;
        Vector3::new(phi.sin() * t.cos(), phi.sin() * t.sin(), phi.cos())
    };
    let mut quads = Vec::new();
    for i in 0..RINGS {
        for k in 0..AROUND {
            quads.push([(i, k), (i + 1, k), (i + 1, k + 1), (i, k + 1)]);
        }
    }
    let mut unit_tris: Vec<[Vector3<f64>; 3]> = Vec::new();
    for q in &quads {
        let v = q.map(|(i, k)| unit(i, k));
        for t in [[v[0], v[1], v[2]], [v[0], v[2], v[3]]] {
            if (t[1] - t[0]).cross(&(t[2] - t[0])).norm() > 1e-12 {
                unit_tris.push(t);
            }
        }
    }
    // The smallest distance of a face plane from the centre: scale by its inverse.
    let sag = unit_tris
        .iter()
        .map(|t| {
            let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
            n.dot(&t[0]).abs()
        })
        .fold(f64::INFINITY, f64::min);
    let s = radius / sag;
    let place = |v: &Vector3<f64>| {
        let z = if v.z > 1e-12 {
            half
        } else if v.z < -1e-12 {
            -half
        } else {
            0.0
        };
        Point3::new(v.x * s, v.y * s, v.z * s + z)
    };
    let mut tris: Vec<Triangle> = unit_tris.iter().map(|t| t.map(|v| place(&v))).collect();
    if half > 0.0 {
        tris.extend(cylinder_triangles(radius, 2.0 * half));
    }
    tris
}

/// A sphere of `radius` at the origin, as an enclosing polyhedron.
pub fn sphere_triangles(radius: f64) -> Vec<Triangle> {
    capsule_like(radius, 0.0)
}

/// A capsule (cylinder of `length` along z with hemispherical caps), enclosed.
pub fn capsule_triangles(radius: f64, length: f64) -> Vec<Triangle> {
    capsule_like(radius, length / 2.0)
}

pub fn transform(tris: &mut [Triangle], t: &IsometryMatrix3<f64>) {
    for tri in tris {
        for p in tri.iter_mut() {
            *p = t * *p;
        }
    }
}

pub fn area(t: &Triangle) -> f64 {
    (t[1] - t[0]).cross(&(t[2] - t[0])).norm() / 2.0
}

/// The volume a closed, outward-wound mesh encloses (divergence theorem); its absolute
/// value, so that inward winding gives the same number.
pub fn enclosed_volume(tris: &[Triangle]) -> f64 {
    tris.iter()
        .map(|t| t[0].coords.dot(&t[1].coords.cross(&t[2].coords)) / 6.0)
        .sum::<f64>()
        .abs()
}

/// Generalised winding number of `p` (Jacobson et al. 2013): about 1 inside a closed
/// mesh, about 0 outside, whatever the winding's sign convention (absolute value).
pub fn winding_number(tris: &[Triangle], p: &Point3<f64>) -> f64 {
    let mut omega = 0.0;
    for t in tris {
        let a = t[0] - p;
        let b = t[1] - p;
        let c = t[2] - p;
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        let num = a.dot(&b.cross(&c));
        let den = la * lb * lc + a.dot(&b) * lc + b.dot(&c) * la + c.dot(&a) * lb;
        omega += 2.0 * num.atan2(den);
    }
    (omega / (4.0 * PI)).abs()
}

/// Splits triangles at the midpoint of their longest edge until no edge is longer than
/// `max_edge`. The pieces cover exactly the same surface.
pub fn subdivide(tris: &[Triangle], max_edge: f64) -> Vec<Triangle> {
    let mut out = Vec::with_capacity(tris.len());
    let mut stack: Vec<Triangle> = tris.to_vec();
    while let Some(t) = stack.pop() {
        let e = [
            (t[1] - t[0]).norm(),
            (t[2] - t[1]).norm(),
            (t[0] - t[2]).norm(),
        ];
        let (k, longest) =
            e.iter().enumerate().fold(
                (0, 0.0),
                |acc, (i, &l)| if l > acc.1 { (i, l) } else { acc },
            );
        if longest <= max_edge {
            out.push(t);
            continue;
        }
        let (i, j, o) = (k, (k + 1) % 3, (k + 2) % 3);
        let m = nalgebra::center(&t[i], &t[j]);
        stack.push([t[i], m, t[o]]);
        stack.push([m, t[j], t[o]]);
    }
    out
}

/// Closest point of triangle `t` to `p` (Ericson, Real-Time Collision Detection 5.1.5).
pub fn closest_on_triangle(p: &Point3<f64>, t: &Triangle) -> Point3<f64> {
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
pub fn segment_distance(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> f64 {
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
pub fn triangle_distance(a: &Triangle, b: &Triangle) -> f64 {
    for k in 0..3 {
        if segment_crosses(&a[k], &a[(k + 1) % 3], b) || segment_crosses(&b[k], &b[(k + 1) % 3], a)
        {
            return 0.0;
        }
    }
    closest_features(a, b)
}

/// The unit normal of a triangle (zero for a degenerate one).
pub fn unit_normal(t: &Triangle) -> Vector3<f64> {
    let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
    let len = n.norm();
    if len > 1e-300 {
        n / len
    } else {
        Vector3::zeros()
    }
}

/// [`triangle_distance`] when it is below `bound`; otherwise possibly only a lower bound
/// that is at least `bound`. `na` and `nb` are the triangles' [`unit_normal`]s. A
/// triangle wholly on one side of the other's plane is at least its nearest vertex's
/// height above that plane away and cannot cross the other: most triangle pairs of two
/// nearby meshes are dismissed by these six dot products.
pub fn triangle_distance_below(
    a: &Triangle,
    na: &Vector3<f64>,
    b: &Triangle,
    nb: &Vector3<f64>,
    bound: f64,
) -> f64 {
    // The least height of `t` above the plane (n, o) when all of `t` is strictly on one
    // side of it.
    let height = |n: &Vector3<f64>, o: &Point3<f64>, t: &Triangle| {
        let h = t.map(|p| n.dot(&(p - o)));
        if h.iter().all(|x| *x > 0.0) {
            Some(h[0].min(h[1]).min(h[2]))
        } else if h.iter().all(|x| *x < 0.0) {
            Some(-(h[0].max(h[1]).max(h[2])))
        } else {
            None
        }
    };
    let above_a = height(na, &a[0], b);
    let above_b = height(nb, &b[0], a);
    let separated = match (above_a, above_b) {
        (Some(x), Some(y)) => Some(x.max(y)),
        (x, y) => x.or(y),
    };
    if let Some(h) = separated {
        if h >= bound {
            return h;
        }
    } else if (0..3).any(|k| {
        segment_crosses(&a[k], &a[(k + 1) % 3], b) || segment_crosses(&b[k], &b[(k + 1) % 3], a)
    }) {
        return 0.0;
    }
    closest_features(a, b)
}

/// The least of the six vertex-face and nine edge-edge distances.
fn closest_features(a: &Triangle, b: &Triangle) -> f64 {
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

/// A uniform random number in [0, 1) from the seeded generator.
pub fn unit(rng: &mut SplitMix64) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `count` points spread over the surface by area (seeded).
pub fn surface_samples(tris: &[Triangle], count: usize, rng: &mut SplitMix64) -> Vec<Point3<f64>> {
    let mut cumulative = Vec::with_capacity(tris.len());
    let mut total = 0.0;
    for t in tris {
        total += area(t);
        cumulative.push(total);
    }
    if total <= 0.0 {
        return tris.iter().map(|t| t[0]).take(count).collect();
    }
    (0..count)
        .map(|_| {
            let x = unit(rng) * total;
            let k = cumulative.partition_point(|&c| c < x).min(tris.len() - 1);
            let t = &tris[k];
            let (mut u, mut v) = (unit(rng), unit(rng));
            if u + v > 1.0 {
                u = 1.0 - u;
                v = 1.0 - v;
            }
            t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_enclose_their_shape_and_close_up() {
        let b = box_triangles([0.2, 0.4, 0.6]);
        assert!((enclosed_volume(&b) - 0.048).abs() < 1e-12);
        assert!(winding_number(&b, &Point3::new(0.09, 0.19, 0.29)) > 0.99);
        assert!(winding_number(&b, &Point3::new(0.11, 0.0, 0.0)) < 0.01);
        let r = 0.1;
        let c = cylinder_triangles(r, 0.5);
        let v = enclosed_volume(&c);
        let exact = PI * r * r * 0.5;
        assert!(v > exact && v < exact * 1.02, "{v} vs {exact}");
        let s = sphere_triangles(r);
        let v = enclosed_volume(&s);
        let exact = 4.0 / 3.0 * PI * r.powi(3);
        assert!(v > exact && v < exact * 1.1, "{v} vs {exact}");
        // Points of the true sphere are inside the polyhedron.
        let mut rng = SplitMix64::new(3);
        for _ in 0..200 {
            let d = Vector3::new(
                unit(&mut rng) - 0.5,
                unit(&mut rng) - 0.5,
                unit(&mut rng) - 0.5,
            )
            .normalize();
            assert!(winding_number(&s, &Point3::from(d * r * 0.999)) > 0.99);
        }
        let cap = capsule_triangles(r, 0.4);
        assert!(winding_number(&cap, &Point3::new(0.0, 0.0, 0.2 + 0.099)) > 0.99);
        assert!(winding_number(&cap, &Point3::new(0.0, 0.0, 0.2 + 0.13)) < 0.01);
    }

    /// The closed form against parry's GJK on 20,000 random triangle pairs, half of
    /// them close enough to cross.
    #[test]
    fn triangle_distances_match_gjk() {
        use parry3d_f64::math::{Pose, Vector};
        let mut rng = SplitMix64::new(11);
        let point = |spread: f64, rng: &mut SplitMix64| {
            Point3::new(
                (unit(rng) - 0.5) * spread,
                (unit(rng) - 0.5) * spread,
                (unit(rng) - 0.5) * spread,
            )
        };
        let (mut worst, mut crossing) = (0.0f64, 0);
        for k in 0..20_000 {
            let shift = Vector3::new(if k % 2 == 0 { 0.05 } else { 0.4 }, 0.0, 0.0);
            let a = [
                point(0.3, &mut rng),
                point(0.3, &mut rng),
                point(0.3, &mut rng),
            ];
            let b = [0, 1, 2].map(|_| point(0.3, &mut rng) + shift);
            let v = |p: &Point3<f64>| Vector::new(p.x, p.y, p.z);
            let ta = parry3d_f64::shape::Triangle::new(v(&a[0]), v(&a[1]), v(&a[2]));
            let tb = parry3d_f64::shape::Triangle::new(v(&b[0]), v(&b[1]), v(&b[2]));
            let want = parry3d_f64::query::distance(&Pose::IDENTITY, &ta, &Pose::IDENTITY, &tb)
                .unwrap()
                .distance;
            let got = triangle_distance(&a, &b);
            crossing += (want == 0.0) as usize;
            worst = worst.max((got - want).abs());
        }
        assert!(worst <= 1e-9, "worst difference {worst:e}");
        assert!(crossing > 1000, "only {crossing} crossing pairs");
    }

    #[test]
    fn subdivision_keeps_area_and_bounds_edges() {
        let b = box_triangles([1.0, 0.2, 0.2]);
        let s = subdivide(&b, 0.05);
        let a0: f64 = b.iter().map(area).sum();
        let a1: f64 = s.iter().map(area).sum();
        assert!((a0 - a1).abs() < 1e-12);
        assert!(s
            .iter()
            .all(|t| (0..3).all(|i| (t[i] - t[(i + 1) % 3]).norm() <= 0.05 + 1e-15)));
    }
}
