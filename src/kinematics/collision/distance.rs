//! Exact distances between the collision geometry of two posed arms: the ground truth
//! that sphere labels and learned boundaries are judged against. Every `<collision>`
//! piece becomes a parry3d shape once (URDF primitives exactly, meshes as triangle
//! meshes with their BVH); per configuration only the poses change.
//!
//! The distance of a configuration pair is the smallest distance between a piece of
//! one arm and a piece of the other, 0 when they touch or overlap. Piece pairs are
//! visited in the order of a lower bound (their bounding spheres' gap), and the search
//! stops as soon as no remaining pair can beat the best distance found, or, with a
//! cutoff, when every pair is farther than it (a label only needs "beyond the band").
//!
//! A capsule is measured as its axis segment less its radius (exact: a capsule is the
//! segment grown by a ball), since parry's GJK on its curved surface stops about 1e-5 m
//! short; spheres, boxes, segments and triangles have closed forms or polytope GJK.
//! Cylinders go through GJK and carry that error. Two meshes are compared cluster pair by
//! cluster pair with a closed-form triangle-triangle distance (`mesh`).
//!
//! A triangle mesh is a surface: a piece wholly inside a mesh of the other arm touches
//! none of its triangles. Such a piece is caught by testing one of its points against
//! the mesh (generalised winding number) and counts as distance 0.

use std::sync::Arc;

use nalgebra::{IsometryMatrix3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, Segment, SharedShape, TriMesh};

use super::mesh::{triangle_distance_below, unit_normal, winding_number, Triangle};
use super::{CollisionModel, PieceShape};

/// Why a collision model cannot give exact distances.
#[derive(Debug, thiserror::Error)]
pub enum DistanceError {
    #[error("link `{link}`: mesh has no usable triangles: {message}")]
    Mesh { link: String, message: String },
}

/// The collision pieces of one robot, as shapes for exact distance queries.
#[derive(Clone)]
pub struct ArmShapes {
    links: Vec<String>,
    pieces: Vec<Piece>,
    /// One past the largest chain frame a piece sits on.
    frames: usize,
}

#[derive(Clone)]
struct Piece {
    link: usize,
    frame: usize,
    /// Piece coordinates to chain-frame coordinates.
    pose: IsometryMatrix3<f64>,
    shape: SharedShape,
    /// The shape is `shape` grown by a ball of this radius (capsules: their segment).
    margin: f64,
    /// The triangles of a non-convex mesh piece (piece coordinates), for the inside
    /// test.
    mesh: Option<Arc<Vec<Triangle>>>,
    /// The same triangles in spatial clusters, for mesh-against-mesh distances.
    clusters: Option<Arc<MeshClusters>>,
    /// The convex hull of a non-convex mesh: its distance to another piece (or hull) is
    /// a lower bound of the mesh's, found by GJK in microseconds, so a far pair of
    /// meshes is dismissed without a triangle.
    hull: Option<SharedShape>,
    /// A point of the piece (piece coordinates): the test point of the inside test.
    probe: Point3<f64>,
    /// Bounding sphere, piece coordinates.
    centre: Point3<f64>,
    radius: f64,
}

/// The pieces of one arm placed in the world for one configuration.
#[derive(Debug, Clone, Default)]
pub struct PosedPieces {
    iso: Vec<IsometryMatrix3<f64>>,
    pose: Vec<Pose>,
    centre: Vec<Point3<f64>>,
}

/// The smallest distance between two posed arms and the links that realise it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestLinks {
    /// Metres; 0 when the arms touch or overlap.
    pub distance: f64,
    /// Link indices ([`ArmShapes::link_name`]) on the first and the second arm.
    pub links: [usize; 2],
}

impl ArmShapes {
    /// Builds the shapes of every piece of `model`.
    pub fn new(model: &CollisionModel) -> Result<Self, DistanceError> {
        let mut links = Vec::with_capacity(model.links.len());
        let mut pieces = Vec::new();
        for (k, link) in model.links.iter().enumerate() {
            links.push(link.link.clone());
            for p in &link.pieces {
                pieces.push(
                    Piece::new(k, link.frame, p.pose, &p.shape).map_err(|message| {
                        DistanceError::Mesh {
                            link: link.link.clone(),
                            message,
                        }
                    })?,
                );
            }
        }
        let frames = pieces.iter().map(|p| p.frame + 1).max().unwrap_or(0);
        Ok(ArmShapes {
            links,
            pieces,
            frames,
        })
    }

    pub fn link_name(&self, link: usize) -> &str {
        &self.links[link]
    }

    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    pub fn piece_count(&self) -> usize {
        self.pieces.len()
    }

    /// Pieces measured as convex solids (primitives and convex meshes) rather than as
    /// triangle surfaces.
    pub fn convex_piece_count(&self) -> usize {
        self.pieces.iter().filter(|p| p.mesh.is_none()).count()
    }

    /// Places every piece for a configuration whose chain frames (world coordinates,
    /// base applied: `ChainState::frames`) are `frames`.
    pub fn pose(&self, frames: &[IsometryMatrix3<f64>], out: &mut PosedPieces) {
        assert!(
            frames.len() >= self.frames,
            "{} chain frames given, the pieces need {}",
            frames.len(),
            self.frames
        );
        out.iso.clear();
        out.pose.clear();
        out.centre.clear();
        for p in &self.pieces {
            let iso = frames[p.frame] * p.pose;
            out.pose.push(to_pose(&iso));
            out.centre.push(iso * p.centre);
            out.iso.push(iso);
        }
    }
}

impl Piece {
    fn new(
        link: usize,
        frame: usize,
        pose: IsometryMatrix3<f64>,
        shape: &PieceShape,
    ) -> Result<Self, String> {
        let origin = Point3::origin();
        let mut margin = 0.0;
        let mut clusters = None;
        let mut hull = None;
        let (shape, mesh, probe, centre, radius) = match shape {
            PieceShape::Box { size } => {
                let h = Vector3::from(*size) / 2.0;
                let cuboid = Cuboid::new(Vector::new(h.x, h.y, h.z));
                (SharedShape::new(cuboid), None, origin, origin, h.norm())
            }
            PieceShape::Sphere { radius } => (
                SharedShape::new(Ball::new(*radius)),
                None,
                origin,
                origin,
                *radius,
            ),
            PieceShape::Capsule { radius, length } => {
                margin = *radius;
                let h = length / 2.0;
                let axis = Segment::new(Vector::new(0.0, 0.0, -h), Vector::new(0.0, 0.0, h));
                (SharedShape::new(axis), None, origin, origin, h + radius)
            }
            PieceShape::Cylinder { radius, length } => {
                // parry's cylinders run along y, URDF's along z: a quarter turn about x
                // is folded into the piece's pose below.
                let shape = SharedShape::new(Cylinder::new(length / 2.0, *radius));
                let r = (radius * radius + length * length / 4.0).sqrt();
                let turn = IsometryMatrix3::from_parts(
                    nalgebra::Translation3::identity(),
                    nalgebra::Rotation3::from_axis_angle(
                        &Vector3::x_axis(),
                        std::f64::consts::FRAC_PI_2,
                    ),
                );
                return Ok(Piece {
                    link,
                    frame,
                    pose: pose * turn,
                    shape,
                    margin: 0.0,
                    mesh: None,
                    clusters: None,
                    hull: None,
                    probe: origin,
                    centre: origin,
                    radius: r,
                });
            }
            PieceShape::Mesh(tris) => {
                let mut vertices: Vec<Vector> = Vec::with_capacity(3 * tris.len());
                let mut indices = Vec::with_capacity(tris.len());
                for t in tris.iter() {
                    let base = vertices.len() as u32;
                    vertices.extend(t.iter().map(|p| Vector::new(p.x, p.y, p.z)));
                    indices.push([base, base + 1, base + 2]);
                }
                let (centre, radius) = bounding_sphere(tris.iter().flatten());
                // A closed convex mesh bounds a convex solid: GJK on its hull is exact,
                // about a hundred times faster than triangle against triangle, and needs
                // no inside test.
                if is_convex(tris, radius) {
                    if let Some(hull) = SharedShape::convex_hull(&vertices) {
                        return Ok(Piece {
                            link,
                            frame,
                            pose,
                            shape: hull,
                            margin: 0.0,
                            mesh: None,
                            clusters: None,
                            hull: None,
                            probe: tris[0][0],
                            centre,
                            radius,
                        });
                    }
                }
                hull = SharedShape::convex_hull(&vertices);
                let mesh = TriMesh::new(vertices, indices).map_err(|e| e.to_string())?;
                clusters = Some(Arc::new(MeshClusters::new(tris)));
                (
                    SharedShape::new(mesh),
                    Some(tris.clone()),
                    tris[0][0],
                    centre,
                    radius,
                )
            }
        };
        Ok(Piece {
            link,
            frame,
            pose,
            shape,
            margin,
            mesh,
            clusters,
            hull,
            probe,
            centre,
            radius,
        })
    }

    /// The shape whose distance bounds this piece's from below (itself, or its hull).
    fn bounding_shape(&self) -> &dyn parry3d_f64::shape::Shape {
        self.hull.as_deref().unwrap_or(self.shape.as_ref())
    }
}

/// What a distance query must get right. An exact query measures every distance; a
/// label only needs the distance exactly where it decides between labels: at or above
/// `floor` (the band's bottom), and below it only whether it is at most `contact` (the
/// safety distance). Once a distance below the floor is found, the search looks only
/// for pairs within `contact`, which is what makes a label cheaper than a distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Precision {
    floor: f64,
    contact: f64,
}

impl Precision {
    /// Every distance exact.
    pub const EXACT: Precision = Precision {
        floor: f64::NEG_INFINITY,
        contact: f64::NEG_INFINITY,
    };

    /// Exact at or above `floor`; below it, exact enough to tell `<= contact` from
    /// `> contact` (`contact <= floor`).
    pub fn label(floor: f64, contact: f64) -> Precision {
        Precision {
            floor,
            contact: contact.min(floor),
        }
    }

    /// Whether a distance `best` already decides the answer (a label's contact).
    #[inline]
    fn reached(&self, best: f64) -> bool {
        best <= self.contact
    }

    /// The bound to search on with once `best` is found.
    #[inline]
    fn bound(&self, best: f64) -> f64 {
        if best < self.floor {
            // Strictly above contact, so that a pair exactly at it is still found.
            next_up(self.contact).min(best)
        } else {
            best
        }
    }
}

/// The next f64 above `x` (finite `x`): `f64::next_up` is newer than the crate's MSRV
/// (1.85).
fn next_up(x: f64) -> f64 {
    if x == 0.0 {
        f64::from_bits(1)
    } else if x > 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        f64::from_bits(x.to_bits() - 1)
    }
}

/// Leaves of at most this many triangles.
const CLUSTER: usize = 16;

/// A mesh's triangles grouped into small spatial clusters (a one-level bounding-sphere
/// hierarchy: recursive median splits of the centroids), each triangle and cluster with
/// its bounding sphere.
#[derive(Debug)]
struct MeshClusters {
    /// Reordered so that each cluster's triangles are contiguous.
    tris: Vec<Triangle>,
    normals: Vec<Vector3<f64>>,
    /// Each triangle's axis-aligned box (this mesh's coordinates).
    boxes: Vec<(Point3<f64>, Point3<f64>)>,
    spheres: Vec<(Point3<f64>, f64)>,
    clusters: Vec<(Point3<f64>, f64, std::ops::Range<usize>)>,
}

/// The corners of the axis-aligned box around `points`.
fn bounds<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> (Point3<f64>, Point3<f64>) {
    points.fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}

/// The box's centre and the largest distance of a point from it.
fn bounding_sphere<'a>(
    points: impl Iterator<Item = &'a Point3<f64>> + Clone,
) -> (Point3<f64>, f64) {
    let (lo, hi) = bounds(points.clone());
    let c = nalgebra::center(&lo, &hi);
    (c, points.map(|p| (p - c).norm()).fold(0.0, f64::max))
}

impl MeshClusters {
    fn new(tris: &[Triangle]) -> Self {
        // Collision meshes are made of long slivers, whose bounding spheres cull
        // nothing: split them (the same surface) to a quarter of the mesh's size
        // (Panda links: 0.35 ms per pair of nearby links against 0.49 unsplit, 1.4 at a
        // sixteenth).
        let (lo, hi) = bounds(tris.iter().flatten());
        let split = super::mesh::subdivide(tris, (hi - lo).norm() / 4.0);
        let tris = &split[..];
        let mut order: Vec<usize> = (0..tris.len()).collect();
        let centroid = |t: &Triangle| (t[0].coords + t[1].coords + t[2].coords) / 3.0;
        let mut ranges = Vec::new();
        let mut stack = Vec::new();
        stack.push(0..tris.len());
        while let Some(r) = stack.pop() {
            if r.len() <= CLUSTER {
                ranges.push(r);
                continue;
            }
            let part = &mut order[r.clone()];
            let (lo, hi) = part.iter().fold(
                (
                    Vector3::repeat(f64::INFINITY),
                    Vector3::repeat(f64::NEG_INFINITY),
                ),
                |(lo, hi), &k| {
                    let c = centroid(&tris[k]);
                    (lo.inf(&c), hi.sup(&c))
                },
            );
            let axis = (hi - lo).imax();
            let mid = part.len() / 2;
            part.select_nth_unstable_by(mid, |&a, &b| {
                centroid(&tris[a])[axis].total_cmp(&centroid(&tris[b])[axis])
            });
            stack.push(r.start + mid..r.end);
            stack.push(r.start..r.start + mid);
        }
        ranges.sort_by_key(|r| r.start);
        let tris: Vec<Triangle> = order.iter().map(|&k| tris[k]).collect();
        let spheres = tris.iter().map(|t| bounding_sphere(t.iter())).collect();
        let clusters = ranges
            .into_iter()
            .map(|r| {
                let (c, radius) = bounding_sphere(tris[r.clone()].iter().flatten());
                (c, radius, r)
            })
            .collect();
        MeshClusters {
            normals: tris.iter().map(unit_normal).collect(),
            boxes: tris.iter().map(|t| bounds(t.iter())).collect(),
            tris,
            spheres,
            clusters,
        }
    }

    /// The least triangle-triangle distance between this mesh and `other` placed by
    /// `rel` (other's coordinates to this one's), or infinity when nothing is closer
    /// than `bound`. Cluster and triangle pairs are skipped only when their
    /// bounding spheres are at least the best distance so far apart.
    fn distance(
        &self,
        rel: &IsometryMatrix3<f64>,
        other: &MeshClusters,
        bound: f64,
        precision: Precision,
    ) -> f64 {
        let other_centres: Vec<Point3<f64>> =
            other.clusters.iter().map(|(c, _, _)| rel * c).collect();
        let mut pairs = Vec::new();
        for (i, (ci, ri, _)) in self.clusters.iter().enumerate() {
            for (j, (cj, (_, rj, _))) in other_centres.iter().zip(&other.clusters).enumerate() {
                let gap = (ci - cj).norm() - ri - rj;
                if gap < bound {
                    pairs.push((gap, i, j));
                }
            }
        }
        pairs.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        // `best` is the least distance found, `bound` what a pair must beat to matter.
        let mut bound = bound;
        let mut best = f64::INFINITY;
        let mut moved: Vec<Option<MovedTriangle>> = vec![None; other.tris.len()];
        for (gap, i, j) in pairs {
            if gap >= bound {
                break;
            }
            let (_, _, ri) = &self.clusters[i];
            let (cj, rj) = (other_centres[j], other.clusters[j].1);
            for a in ri.clone() {
                let (ca, ra) = self.spheres[a];
                if (ca - cj).norm() - ra - rj >= bound {
                    continue;
                }
                for b in other.clusters[j].2.clone() {
                    let m = moved[b].get_or_insert_with(|| {
                        let t = other.tris[b].map(|p| rel * p);
                        MovedTriangle {
                            bounds: bounds(t.iter()),
                            tri: t,
                            normal: rel * other.normals[b],
                            centre: rel * other.spheres[b].0,
                        }
                    });
                    if (ca - m.centre).norm() - ra - other.spheres[b].1 >= bound
                        || box_gap(&self.boxes[a], &m.bounds) >= bound
                    {
                        continue;
                    }
                    let d = triangle_distance_below(
                        &self.tris[a],
                        &self.normals[a],
                        &m.tri,
                        &m.normal,
                        bound,
                    );
                    if d < bound {
                        best = best.min(d);
                        bound = precision.bound(best);
                    }
                    if best == 0.0 || precision.reached(best) {
                        return best;
                    }
                }
            }
        }
        best
    }
}

/// A triangle of the other mesh in this mesh's coordinates.
#[derive(Debug, Clone, Copy)]
struct MovedTriangle {
    tri: Triangle,
    normal: Vector3<f64>,
    centre: Point3<f64>,
    bounds: (Point3<f64>, Point3<f64>),
}

/// The distance between two axis-aligned boxes (0 when they overlap).
#[inline]
fn box_gap(a: &(Point3<f64>, Point3<f64>), b: &(Point3<f64>, Point3<f64>)) -> f64 {
    let mut g2 = 0.0;
    for k in 0..3 {
        let g = (b.0[k] - a.1[k]).max(a.0[k] - b.1[k]).max(0.0);
        g2 += g * g;
    }
    g2.sqrt()
}

/// Whether a closed mesh is convex: every vertex on the inner side of every face's
/// plane (to 1e-9 of the mesh's size), with the faces consistently wound.
fn is_convex(tris: &[Triangle], size: f64) -> bool {
    if super::mesh::enclosed_volume(tris) <= 0.0 {
        return false;
    }
    let tol = 1e-9 * size.max(1e-3);
    let mut sign = 0.0;
    for t in tris {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
        let len = n.norm();
        if len < 1e-14 {
            continue;
        }
        let n = n / len;
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for p in tris.iter().flatten() {
            let d = n.dot(&(p - t[0]));
            lo = lo.min(d);
            hi = hi.max(d);
        }
        // Every vertex on one side; the side the same for every face.
        let side = if hi <= tol {
            -1.0
        } else if lo >= -tol {
            1.0
        } else {
            return false;
        };
        if sign == 0.0 {
            sign = side;
        } else if side != sign {
            return false;
        }
    }
    sign != 0.0
}

fn to_pose(iso: &IsometryMatrix3<f64>) -> Pose {
    let r = iso.rotation.matrix();
    let m = parry3d_f64::math::Matrix::from_cols(
        Vector::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        Vector::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        Vector::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    let t = iso.translation.vector;
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rotation::from_mat3(&m).normalize(),
    )
}

/// The smallest distance between arm `a` posed as `pa` and arm `b` posed as `pb`, or
/// `None` when every piece pair is farther apart than `cutoff` (pass infinity for the
/// exact distance always). `scratch` is reused between calls.
pub fn closest_links(
    a: &ArmShapes,
    pa: &PosedPieces,
    b: &ArmShapes,
    pb: &PosedPieces,
    cutoff: f64,
    scratch: &mut Vec<(f64, u32, u32)>,
) -> Option<ClosestLinks> {
    closest_links_to(a, pa, b, pb, cutoff, Precision::EXACT, scratch)
}

/// [`closest_links`] to `precision`: below its floor the distance returned is only
/// known to be below the floor, and at most its contact distance exactly when the true
/// one is (the links are those of the distance returned).
pub fn closest_links_to(
    a: &ArmShapes,
    pa: &PosedPieces,
    b: &ArmShapes,
    pb: &PosedPieces,
    cutoff: f64,
    precision: Precision,
    scratch: &mut Vec<(f64, u32, u32)>,
) -> Option<ClosestLinks> {
    scratch.clear();
    for (i, (p, ci)) in a.pieces.iter().zip(&pa.centre).enumerate() {
        for (j, (q, cj)) in b.pieces.iter().zip(&pb.centre).enumerate() {
            let gap = (ci - cj).norm() - p.radius - q.radius;
            if gap <= cutoff {
                scratch.push((gap, i as u32, j as u32));
            }
        }
    }
    // A total order (ties by index), so the unstable sort is deterministic.
    scratch.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut best: Option<ClosestLinks> = None;
    for &(gap, i, j) in scratch.iter() {
        let bound = best.map_or(cutoff, |b| precision.bound(b.distance));
        // Nothing changes the answer once the arms touch (or, for a label, come within
        // the contact distance).
        if gap > bound || best.is_some_and(|b| b.distance == 0.0 || precision.reached(b.distance)) {
            break;
        }
        let (p, q) = (&a.pieces[i as usize], &b.pieces[j as usize]);
        let d = piece_distance(
            p,
            &pa.iso[i as usize],
            &pa.pose[i as usize],
            q,
            pb,
            j as usize,
            bound,
            precision,
        );
        if d <= cutoff && best.is_none_or(|b| d < b.distance) {
            best = Some(ClosestLinks {
                distance: d,
                links: [p.link, q.link],
            });
        }
    }
    best
}

/// The distance between two posed pieces; any value >= `bound` (infinity for mesh
/// pairs, which stop searching there) when they are at least that far apart.
#[allow(clippy::too_many_arguments)]
fn piece_distance(
    p: &Piece,
    p_iso: &IsometryMatrix3<f64>,
    p_pose: &Pose,
    q: &Piece,
    pb: &PosedPieces,
    j: usize,
    bound: f64,
    precision: Precision,
) -> f64 {
    let (q_iso, q_pose) = (&pb.iso[j], &pb.pose[j]);
    let gjk = |ps: &dyn parry3d_f64::shape::Shape, qs: &dyn parry3d_f64::shape::Shape| {
        parry3d_f64::query::distance(p_pose, ps, q_pose, qs)
            .map(|d| (d.distance - p.margin - q.margin).max(0.0))
            .unwrap_or_else(|_| {
                unreachable!("parry measures the distance between any two of these shapes")
            })
    };
    // Hulls contain the meshes: pieces whose hulls are `bound` apart are too (and a
    // piece inside the other's mesh is inside its hull, at hull distance 0).
    if (p.hull.is_some() || q.hull.is_some())
        && gjk(p.bounding_shape(), q.bounding_shape()) >= bound
    {
        return f64::INFINITY;
    }
    let d = match (&p.clusters, &q.clusters) {
        // parry's composite-against-shape query bounds the second mesh by one box and
        // so visits most triangles of the first (3 ms per Panda link pair): compare
        // the two meshes cluster pair by cluster pair instead.
        (Some(cp), Some(cq)) => cp.distance(&(p_iso.inverse() * q_iso), cq, bound, precision),
        _ => gjk(p.shape.as_ref(), q.shape.as_ref()),
    };
    if d > 0.0 && (inside(q, q_iso, p, p_iso) || inside(p, p_iso, q, q_iso)) {
        return 0.0;
    }
    d
}

/// Whether the probe point of `inner` lies inside the mesh `outer` (both posed).
fn inside(
    outer: &Piece,
    outer_iso: &IsometryMatrix3<f64>,
    inner: &Piece,
    inner_iso: &IsometryMatrix3<f64>,
) -> bool {
    let Some(tris) = &outer.mesh else {
        return false;
    };
    // The probe in the outer piece's coordinates; cheap rejection by its bounding sphere.
    let probe = outer_iso.inverse_transform_point(&(inner_iso * inner.probe));
    if (probe - outer.centre).norm() > outer.radius {
        return false;
    }
    winding_number(tris, &probe) > 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(shapes: Vec<PieceShape>) -> ArmShapes {
        let pieces = shapes
            .into_iter()
            .enumerate()
            .map(|(k, s)| Piece::new(k, 0, IsometryMatrix3::identity(), &s).unwrap())
            .collect::<Vec<_>>();
        ArmShapes {
            links: (0..pieces.len()).map(|k| format!("l{k}")).collect(),
            pieces,
            frames: 1,
        }
    }

    fn posed(a: &ArmShapes, at: IsometryMatrix3<f64>) -> PosedPieces {
        let mut out = PosedPieces::default();
        a.pose(&[at], &mut out);
        out
    }

    #[test]
    fn a_mesh_inside_another_counts_as_contact() {
        let big = arm(vec![PieceShape::Mesh(Arc::new(
            super::super::mesh::box_triangles([1.0, 1.0, 1.0]),
        ))]);
        let small = arm(vec![PieceShape::Mesh(Arc::new(
            super::super::mesh::box_triangles([0.1, 0.1, 0.1]),
        ))]);
        let at = |x: f64| IsometryMatrix3::translation(x, 0.0, 0.0);
        let mut scratch = Vec::new();
        let d = |x: f64, scratch: &mut Vec<_>| {
            closest_links(
                &big,
                &posed(&big, at(0.0)),
                &small,
                &posed(&small, at(x)),
                f64::INFINITY,
                scratch,
            )
            .unwrap()
            .distance
        };
        // Wholly inside: no triangle touches, the solids overlap.
        assert_eq!(d(0.1, &mut scratch), 0.0);
        // Outside: the small box spans x in [0.75, 0.85], the big one ends at 0.5.
        assert!((d(0.8, &mut scratch) - 0.25).abs() < 1e-12);
    }

    use crate::util::SplitMix64;

    fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * super::super::mesh::unit(rng)
    }

    fn random_pose(rng: &mut SplitMix64) -> IsometryMatrix3<f64> {
        let axis = Vector3::new(
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
        );
        let t = Vector3::new(
            uniform(rng, -0.25, 0.25),
            uniform(rng, -0.25, 0.25),
            uniform(rng, -0.25, 0.25),
        );
        IsometryMatrix3::from_parts(
            t.into(),
            nalgebra::Rotation3::new(axis.normalize() * uniform(rng, 0.0, 3.1)),
        )
    }

    fn oracle(
        a: &PieceShape,
        pa: IsometryMatrix3<f64>,
        b: &PieceShape,
        pb: IsometryMatrix3<f64>,
    ) -> f64 {
        let (x, y) = (arm(vec![a.clone()]), arm(vec![b.clone()]));
        closest_links(
            &x,
            &posed(&x, pa),
            &y,
            &posed(&y, pb),
            f64::INFINITY,
            &mut Vec::new(),
        )
        .unwrap()
        .distance
    }

    /// Spheres, capsules and boxes at 2,000 random poses each: the oracle against the
    /// closed forms (centre distance; segment distance; the clamped centre in box
    /// coordinates) to 1e-9 m.
    #[test]
    fn posed_primitives_match_their_closed_form_distances() {
        let mut rng = SplitMix64::new(7);
        let mut worst = [0.0f64; 3];
        let mut separated = [0usize; 3];
        for _ in 0..2000 {
            let (pa, pb) = (random_pose(&mut rng), random_pose(&mut rng));
            let (ra, rb) = (uniform(&mut rng, 0.02, 0.2), uniform(&mut rng, 0.02, 0.2));
            // Sphere - sphere.
            let want = ((pa.translation.vector - pb.translation.vector).norm() - ra - rb).max(0.0);
            let got = oracle(
                &PieceShape::Sphere { radius: ra },
                pa,
                &PieceShape::Sphere { radius: rb },
                pb,
            );
            worst[0] = worst[0].max((got - want).abs());
            separated[0] += (want > 0.0) as usize;
            // Capsule - capsule (length along z of each piece).
            let (la, lb) = (uniform(&mut rng, 0.05, 0.6), uniform(&mut rng, 0.05, 0.6));
            let ends = |p: &IsometryMatrix3<f64>, l: f64| {
                (
                    p * Point3::new(0.0, 0.0, -l / 2.0),
                    p * Point3::new(0.0, 0.0, l / 2.0),
                )
            };
            let ((a0, a1), (b0, b1)) = (ends(&pa, la), ends(&pb, lb));
            let want =
                (super::super::mesh::segment_distance(&a0, &a1, &b0, &b1) - ra - rb).max(0.0);
            let got = oracle(
                &PieceShape::Capsule {
                    radius: ra,
                    length: la,
                },
                pa,
                &PieceShape::Capsule {
                    radius: rb,
                    length: lb,
                },
                pb,
            );
            worst[1] = worst[1].max((got - want).abs());
            separated[1] += (want > 0.0) as usize;
            // Box - sphere.
            let size = [
                uniform(&mut rng, 0.05, 0.5),
                uniform(&mut rng, 0.05, 0.5),
                uniform(&mut rng, 0.05, 0.5),
            ];
            let c = pa.inverse_transform_point(&Point3::from(pb.translation.vector));
            let clamped = Point3::new(
                c.x.clamp(-size[0] / 2.0, size[0] / 2.0),
                c.y.clamp(-size[1] / 2.0, size[1] / 2.0),
                c.z.clamp(-size[2] / 2.0, size[2] / 2.0),
            );
            let want = ((c - clamped).norm() - rb).max(0.0);
            let got = oracle(
                &PieceShape::Box { size },
                pa,
                &PieceShape::Sphere { radius: rb },
                pb,
            );
            worst[2] = worst[2].max((got - want).abs());
            separated[2] += (want > 0.0) as usize;
        }
        for (k, what) in ["sphere-sphere", "capsule-capsule", "box-sphere"]
            .iter()
            .enumerate()
        {
            assert!(worst[k] <= 1e-9, "{what}: worst error {:e} m", worst[k]);
            // Both outcomes occur, so both branches were checked.
            assert!(
                separated[k] > 200 && separated[k] < 1800,
                "{what}: {} of 2000 apart",
                separated[k]
            );
        }
    }

    #[test]
    fn the_cutoff_reports_nothing_beyond_it() {
        let a = arm(vec![PieceShape::Sphere { radius: 0.1 }]);
        let pa = posed(&a, IsometryMatrix3::identity());
        let pb = posed(&a, IsometryMatrix3::translation(0.0, 0.5, 0.0));
        let mut s = Vec::new();
        assert!(closest_links(&a, &pa, &a, &pb, 0.2, &mut s).is_none());
        let c = closest_links(&a, &pa, &a, &pb, 0.31, &mut s).unwrap();
        assert!((c.distance - 0.3).abs() < 1e-15);
    }
}
