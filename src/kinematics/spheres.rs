//! Collision spheres fitted to a robot's collision geometry (`tandem robot spheres`): a
//! conservative cover of every link's surface within a sphere budget, its checks
//! (mesh vertices and seeded surface samples), the overshoot volume by sampling, and the
//! sidecar file the robot file names. The method is in docs/SPHERES.md: triangles are
//! split until no edge exceeds a length set by the link's size and sphere count, the
//! pieces are clustered by k-means on their centroids, and each sphere is an enclosing
//! ball of its pieces' corners. A ball is convex, so a ball holding a triangle's three
//! corners holds the whole triangle: the cover is exact, not a sampled approximation.

use nalgebra::{Point3, Vector3};

use super::collision::mesh::{self, Triangle};
use super::collision::{CollisionModel, LinkGeometry};
use crate::learn::Progress;
use crate::util::{splitmix, SplitMix64};

/// Added to every radius: the file round trip of a centre (link offsets through the
/// chain's transforms) moves it by about 1e-16 m; a corner exactly on the ball must stay in.
pub const RADIUS_MARGIN: f64 = 1e-9;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sphere {
    pub centre: Point3<f64>,
    pub radius: f64,
}

/// The spheres of one link, in the coordinates of its chain frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinkSpheres {
    pub link: String,
    pub frame: usize,
    pub spheres: Vec<Sphere>,
}

/// What the checks found for one link.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LinkFitReport {
    pub link: String,
    pub spheres: usize,
    /// Volume the mesh encloses (divergence theorem), m^3.
    pub mesh_volume: f64,
    /// Volume of the union of the spheres (sampled), m^3.
    pub union_volume: f64,
    /// Sphere union minus mesh (sampled: union points outside the mesh), m^3.
    pub overshoot_volume: f64,
    /// The largest distance by which a checked point lies outside every sphere (m);
    /// 0 when every mesh vertex and surface sample is covered.
    pub largest_gap: f64,
    /// Mesh vertices and surface samples checked.
    pub points_checked: usize,
}

#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct FitParams {
    /// Spheres for the whole arm.
    pub budget: usize,
    pub seed: u64,
    /// Surface samples per link for the cover check.
    pub check_samples: usize,
    /// Samples per link for the overshoot volume.
    pub volume_samples: usize,
    /// Added to every fitted radius (m, >= 0): a safety margin the labels then carry
    /// (labels on padded spheres call a pair collided `pad` m before the fitted spheres
    /// touch). The checks and volumes are of the padded spheres.
    pub pad: f64,
}

impl FitParams {
    pub fn new(budget: usize, seed: u64) -> Self {
        FitParams {
            budget,
            seed,
            check_samples: 5000,
            volume_samples: 20000,
            pad: 0.0,
        }
    }

    pub fn pad(mut self, pad: f64) -> Self {
        self.pad = pad;
        self
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SphereFit {
    pub params: FitParams,
    pub links: Vec<LinkSpheres>,
    pub reports: Vec<LinkFitReport>,
    /// Wall time of the checks (cover and sampled volumes), s.
    pub check_seconds: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SpheresError {
    #[error("--budget {budget}: the robot has {links} links with collision geometry and each needs at least one sphere")]
    BudgetTooSmall { budget: usize, links: usize },
    #[error("--pad {0}: expected a margin in m, finite and >= 0")]
    BadPad(f64),
}

/// The least relative shrink of a link's sphere union that earns it one more sphere.
const MIN_GAIN: f64 = 0.02;

/// Samples of the union volume that decide where the next sphere goes.
const GREEDY_VOLUME_SAMPLES: usize = 20_000;

/// Fits at most `params.budget` spheres to the model: one per link, then one more at a
/// time to the link whose sphere union (so its overshoot: the mesh is fixed) shrinks
/// most, while one more sphere shrinks some link's union by at least [`MIN_GAIN`].
pub fn fit(
    model: &CollisionModel,
    params: &FitParams,
    progress: &mut dyn Progress,
) -> Result<SphereFit, SpheresError> {
    let n = model.links.len();
    if !(params.pad.is_finite() && params.pad >= 0.0) {
        return Err(SpheresError::BadPad(params.pad));
    }
    if params.budget < n {
        return Err(SpheresError::BudgetTooSmall {
            budget: params.budget,
            links: n,
        });
    }
    progress.start("spheres fitted");
    let link_seed = |i: usize| splitmix(params.seed ^ splitmix(i as u64 + 1));
    let mut current: Vec<Vec<Sphere>> = Vec::with_capacity(n);
    let mut next: Vec<Vec<Sphere>> = Vec::with_capacity(n);
    for (i, g) in model.links.iter().enumerate() {
        current.push(fit_link(&g.triangles, 1, link_seed(i)));
        next.push(fit_link(&g.triangles, 2, link_seed(i)));
    }
    // The union's volume, sampled with the same numbers for k and k + 1 spheres.
    let volume = |s: &[Sphere]| union_volume(s, GREEDY_VOLUME_SAMPLES, params.seed);
    let mut used = n;
    let mut current_volume: Vec<f64> = current.iter().map(|s| volume(s)).collect();
    let mut next_volume: Vec<f64> = next.iter().map(|s| volume(s)).collect();
    progress.update(used as u64, params.budget as u64);
    while used < params.budget {
        // The link whose union shrinks most, relative to the arm's; a sphere that
        // shrinks its link's union by less than MIN_GAIN of it is not worth a feature.
        let best = (0..n)
            .filter(|&i| current_volume[i] - next_volume[i] > MIN_GAIN * current_volume[i])
            .max_by(|&i, &j| {
                (current_volume[i] - next_volume[i])
                    .total_cmp(&(current_volume[j] - next_volume[j]))
            });
        let Some(best) = best else { break };
        let k = current[best].len() + 1;
        current[best] = std::mem::take(&mut next[best]);
        current_volume[best] = next_volume[best];
        next[best] = fit_link(&model.links[best].triangles, k + 1, link_seed(best));
        next_volume[best] = volume(&next[best]);
        used += 1;
        progress.update(used as u64, params.budget as u64);
    }
    progress.finish();
    for sphere in current.iter_mut().flatten() {
        sphere.radius += params.pad;
    }
    progress.start("links checked");
    let t0 = std::time::Instant::now();
    let mut links = Vec::with_capacity(n);
    let mut reports = Vec::with_capacity(n);
    for (i, (g, spheres)) in model.links.iter().zip(current).enumerate() {
        reports.push(check_link(g, &spheres, params, link_seed(i) ^ 0x5eed));
        links.push(LinkSpheres {
            link: g.link.clone(),
            frame: g.frame,
            spheres,
        });
        progress.update(i as u64 + 1, n as u64);
    }
    progress.finish();
    Ok(SphereFit {
        params: *params,
        links,
        reports,
        check_seconds: t0.elapsed().as_secs_f64(),
    })
}

/// `k` spheres (fewer if the pieces fall into fewer clusters) covering `tris`.
pub fn fit_link(tris: &[Triangle], k: usize, seed: u64) -> Vec<Sphere> {
    let (lo, hi) = bounds(tris.iter().flatten());
    let diag = (hi - lo).norm();
    // Pieces small next to a sphere, so that clusters can follow the shape.
    let pieces = mesh::subdivide(tris, diag / (3.0 * k as f64));
    let centroids: Vec<Point3<f64>> = pieces
        .iter()
        .map(|t| Point3::from((t[0].coords + t[1].coords + t[2].coords) / 3.0))
        .collect();
    let assignment = kmeans(&centroids, k, seed);
    let mut clusters: Vec<Vec<Point3<f64>>> = vec![Vec::new(); k];
    for (t, &c) in pieces.iter().zip(&assignment) {
        clusters[c].extend_from_slice(t);
    }
    clusters
        .iter()
        .filter(|c| !c.is_empty())
        .map(|c| enclosing_ball(c))
        .collect()
}

fn bounds<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> (Point3<f64>, Point3<f64>) {
    let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
    let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// Lloyd's k-means with k-means++ seeding (seeded, deterministic); the cluster of each point.
fn kmeans(points: &[Point3<f64>], k: usize, seed: u64) -> Vec<usize> {
    let mut rng = SplitMix64::new(seed);
    let k = k.min(points.len()).max(1);
    let mut centres = vec![points[rng.below(points.len())]];
    let mut d2: Vec<f64> = points
        .iter()
        .map(|p| (p - centres[0]).norm_squared())
        .collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        if total <= 0.0 {
            break;
        }
        let x = mesh::unit(&mut rng) * total;
        let mut acc = 0.0;
        let mut pick = points.len() - 1;
        for (i, d) in d2.iter().enumerate() {
            acc += d;
            if acc > x {
                pick = i;
                break;
            }
        }
        let c = points[pick];
        centres.push(c);
        for (d, p) in d2.iter_mut().zip(points) {
            *d = d.min((p - c).norm_squared());
        }
    }
    let mut assignment = vec![0; points.len()];
    for _ in 0..30 {
        let mut changed = false;
        for (a, p) in assignment.iter_mut().zip(points) {
            let best = (0..centres.len())
                .min_by(|&i, &j| {
                    (p - centres[i])
                        .norm_squared()
                        .total_cmp(&(p - centres[j]).norm_squared())
                })
                .unwrap_or(0);
            changed |= *a != best;
            *a = best;
        }
        let mut sum = vec![Vector3::zeros(); centres.len()];
        let mut count = vec![0usize; centres.len()];
        for (a, p) in assignment.iter().zip(points) {
            sum[*a] += p.coords;
            count[*a] += 1;
        }
        for ((c, s), n) in centres.iter_mut().zip(&sum).zip(&count) {
            if *n > 0 {
                *c = Point3::from(s / *n as f64);
            }
        }
        if !changed {
            break;
        }
    }
    assignment
}

/// A ball holding every point: Ritter's ball, then Badoiu-Clarkson steps towards the
/// farthest point (kept when smaller); the radius is the largest distance from the
/// chosen centre plus [`RADIUS_MARGIN`], so the ball encloses whatever the centre.
pub fn enclosing_ball(points: &[Point3<f64>]) -> Sphere {
    let far = |c: &Point3<f64>| {
        points
            .iter()
            .map(|p| (p - c).norm())
            .enumerate()
            .fold((0, 0.0), |a, (i, d)| if d > a.1 { (i, d) } else { a })
    };
    let p1 = points[far(&points[0]).0];
    let p2 = points[far(&p1).0];
    let mut centre = nalgebra::center(&p1, &p2);
    let mut radius = (p2 - p1).norm() / 2.0;
    for p in points {
        let d = (p - centre).norm();
        if d > radius {
            let r = (radius + d) / 2.0;
            centre += (p - centre) * ((r - radius) / d);
            radius = r;
        }
    }
    let mut best = (centre, far(&centre).1);
    let mut c = centre;
    for i in 1..=200 {
        let (j, _) = far(&c);
        c += (points[j] - c) / (i as f64 + 1.0);
        let r = far(&c).1;
        if r < best.1 {
            best = (c, r);
        }
    }
    Sphere {
        centre: best.0,
        radius: best.1 + RADIUS_MARGIN,
    }
}

/// The volume of a union of spheres, by `samples` seeded points in its bounding box.
pub fn union_volume(spheres: &[Sphere], samples: usize, seed: u64) -> f64 {
    let (lo, hi) = sphere_bounds(spheres);
    let extent = hi - lo;
    let mut rng = SplitMix64::new(seed);
    let inside = (0..samples)
        .filter(|_| {
            let p = lo + random_in_box(&extent, &mut rng);
            gap(spheres, &p) <= 0.0
        })
        .count();
    extent.x * extent.y * extent.z * inside as f64 / samples as f64
}

fn sphere_bounds(spheres: &[Sphere]) -> (Point3<f64>, Point3<f64>) {
    let lo = spheres
        .iter()
        .map(|s| s.centre - Vector3::repeat(s.radius))
        .fold(Point3::from(Vector3::repeat(f64::INFINITY)), |a, b| {
            a.inf(&b)
        });
    let hi = spheres
        .iter()
        .map(|s| s.centre + Vector3::repeat(s.radius))
        .fold(Point3::from(Vector3::repeat(f64::NEG_INFINITY)), |a, b| {
            a.sup(&b)
        });
    (lo, hi)
}

fn random_in_box(extent: &Vector3<f64>, rng: &mut SplitMix64) -> Vector3<f64> {
    Vector3::new(
        extent.x * mesh::unit(rng),
        extent.y * mesh::unit(rng),
        extent.z * mesh::unit(rng),
    )
}

/// How far `p` lies outside every sphere (negative: inside one).
pub fn gap(spheres: &[Sphere], p: &Point3<f64>) -> f64 {
    spheres
        .iter()
        .map(|s| (p - s.centre).norm() - s.radius)
        .fold(f64::INFINITY, f64::min)
}

fn check_link(
    g: &LinkGeometry,
    spheres: &[Sphere],
    params: &FitParams,
    seed: u64,
) -> LinkFitReport {
    let mut rng = SplitMix64::new(seed);
    let mut points = g.vertices();
    points.extend(mesh::surface_samples(
        &g.triangles,
        params.check_samples,
        &mut rng,
    ));
    let largest_gap = points
        .iter()
        .map(|p| gap(spheres, p))
        .fold(0.0_f64, f64::max);
    // Sample the union's bounding box: the union's volume and the part outside the mesh.
    let (lo, hi) = sphere_bounds(spheres);
    let extent = hi - lo;
    let box_volume = extent.x * extent.y * extent.z;
    let (mut in_union, mut outside_mesh) = (0usize, 0usize);
    for _ in 0..params.volume_samples {
        let p = lo + random_in_box(&extent, &mut rng);
        if gap(spheres, &p) <= 0.0 {
            in_union += 1;
            if mesh::winding_number(&g.triangles, &p) < 0.5 {
                outside_mesh += 1;
            }
        }
    }
    let per = box_volume / params.volume_samples as f64;
    LinkFitReport {
        link: g.link.clone(),
        spheres: spheres.len(),
        mesh_volume: mesh::enclosed_volume(&g.triangles),
        union_volume: in_union as f64 * per,
        overshoot_volume: outside_mesh as f64 * per,
        largest_gap,
        points_checked: points.len(),
    }
}

/// The sidecar a robot file names with `spheres = "..."`: `[units]`, `[fit]` (how it
/// was made), and one `[[point]]` per sphere, placed on the chain link of its frame with
/// its centre as the offset (metres, shortest round-trip decimals).
pub fn sidecar_text(fit: &SphereFit, frame_names: &[String], command: &str) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# Collision spheres written by `{command}`.\n# Each covers part of one link's collision geometry (docs/SPHERES.md); the\n# offset is the centre in the frame of the chain link named by `at`.\n"
    ));
    s.push_str("[units]\nangle = \"deg\"\nlength = \"m\"\n\n[fit]\n");
    s.push_str(&format!(
        "method = \"kmeans-enclosing-balls\"\nbudget = {}\nseed = {}\n",
        fit.params.budget, fit.params.seed
    ));
    if fit.params.pad > 0.0 {
        s.push_str(&format!("pad = {:?}\n", fit.params.pad));
    }
    for l in &fit.links {
        for (i, sp) in l.spheres.iter().enumerate() {
            let c = sp.centre;
            s.push_str(&format!(
                "\n[[point]]\nname = \"{}/{i}\"\nat = {{ link = \"{}\" }}\noffset = [{:?}, {:?}, {:?}]\nradius = {:?}\n",
                l.link, frame_names[l.frame], c.x, c.y, c.z, sp.radius
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_corner_is_inside_and_more_spheres_are_tighter() {
        let mut tris = mesh::box_triangles([0.5, 0.1, 0.1]);
        tris.extend(mesh::cylinder_triangles(0.04, 0.3));
        let vol = |s: &[Sphere]| s.iter().map(|s| s.radius.powi(3)).sum::<f64>();
        let one = fit_link(&tris, 1, 7);
        let six = fit_link(&tris, 6, 7);
        assert_eq!(one.len(), 1);
        assert_eq!(six.len(), 6);
        assert!(
            vol(&six) < 0.5 * vol(&one),
            "{} vs {}",
            vol(&six),
            vol(&one)
        );
        let mut rng = SplitMix64::new(1);
        let samples = mesh::surface_samples(&tris, 3000, &mut rng);
        for p in tris.iter().flatten().chain(&samples) {
            assert!(gap(&one, p) <= 0.0 && gap(&six, p) <= 0.0);
        }
        // Same seed, same spheres.
        assert_eq!(six, fit_link(&tris, 6, 7));
    }

    #[test]
    fn the_enclosing_ball_of_a_box_is_close_to_its_circumsphere() {
        let tris = mesh::box_triangles([0.2, 0.2, 0.2]);
        let pts: Vec<_> = tris.iter().flatten().copied().collect();
        let b = enclosing_ball(&pts);
        let exact = 0.1 * 3f64.sqrt();
        assert!(b.radius >= exact && b.radius < exact * 1.01, "{}", b.radius);
    }
}
