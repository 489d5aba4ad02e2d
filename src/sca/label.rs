//! Labels of configuration pairs from sphere-centre distances (docs/CONCEPTS.md):
//! collided (-1), boundary (+1), or dropped.

use crate::kinematics::{BandMeasure, LabelRule, LabelSpec, Robot};

/// The class of a kept configuration pair. Positive is the boundary ("free") class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[repr(i8)]
pub enum BoundaryLabel {
    Collided = -1,
    Boundary = 1,
}

impl BoundaryLabel {
    pub fn as_i8(self) -> i8 {
        self as i8
    }

    /// Index for per-label tables: 0 collided, 1 boundary.
    pub fn index(self) -> usize {
        match self {
            BoundaryLabel::Collided => 0,
            BoundaryLabel::Boundary => 1,
        }
    }

    pub fn from_i8(v: i8) -> Option<Self> {
        match v {
            -1 => Some(BoundaryLabel::Collided),
            1 => Some(BoundaryLabel::Boundary),
            _ => None,
        }
    }
}

/// Decides labels for one arm pair. Points come as structure-of-arrays per configuration
/// (`[x_0..x_m, y_0..y_m, z_0..z_m]`) so the distance loop vectorises.
#[derive(Debug, Clone)]
pub struct PairLabeler {
    rule: LabelRule,
    /// Collision distance of every point pair (row-major, first arm's points as rows).
    collision: Vec<f64>,
    band: [f64; 2],
    points_first: usize,
    points_second: usize,
    /// No pair with a point pair farther apart than this can be kept.
    reach: f64,
    /// The collision distance when it is the same for every point pair (the usual
    /// case), which lets the paper rule skip tracking the closest pair.
    uniform_collision: Option<f64>,
    band_measure: BandMeasure,
}

impl PairLabeler {
    pub fn new(spec: &LabelSpec, first: &Robot, second: &Robot) -> Self {
        let collision: Vec<f64> = first
            .points()
            .iter()
            .flat_map(|p| {
                second
                    .points()
                    .iter()
                    .map(move |q| spec.collision_distance.unwrap_or(p.radius + q.radius))
            })
            .collect();
        let max_collision = collision.iter().cloned().fold(0.0, f64::max);
        let uniform_collision = collision
            .iter()
            .all(|c| *c == collision[0])
            .then(|| collision[0]);
        let reach = match spec.band {
            BandMeasure::Centre => spec.boundary[1].max(max_collision),
            // A surface distance of b+ is a centre distance of b+ plus the radii sum.
            BandMeasure::Surface => spec.boundary[1] + max_collision,
        };
        PairLabeler {
            band_measure: spec.band,
            uniform_collision,
            rule: spec.rule,
            band: spec.boundary,
            reach,
            collision,
            points_first: first.points().len(),
            points_second: second.points().len(),
        }
    }

    /// The largest centre distance at which a point pair can make a configuration pair
    /// kept: pruning may skip any pair whose points are all farther apart.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    pub fn points_first(&self) -> usize {
        self.points_first
    }

    pub fn points_second(&self) -> usize {
        self.points_second
    }

    /// Labels one configuration pair from its points (SoA, see the type's doc).
    #[inline]
    pub fn label(&self, a: &[f64], b: &[f64]) -> Option<BoundaryLabel> {
        let (ma, mb) = (self.points_first, self.points_second);
        debug_assert_eq!(a.len(), 3 * ma);
        debug_assert_eq!(b.len(), 3 * mb);
        let (ax, ay, az) = (&a[..ma], &a[ma..2 * ma], &a[2 * ma..]);
        let (bx, by, bz) = (&b[..mb], &b[mb..2 * mb], &b[2 * mb..]);
        match (self.rule, self.uniform_collision) {
            (LabelRule::Paper, _) if self.band_measure == BandMeasure::Surface => {
                // The smallest surface distance decides: below 0 collided, in the band
                // boundary (paper eq. 27 with each pair's own radii).
                let mut best = f64::INFINITY;
                for k in 0..ma {
                    for l in 0..mb {
                        let d = ((ax[k] - bx[l]).powi(2)
                            + (ay[k] - by[l]).powi(2)
                            + (az[k] - bz[l]).powi(2))
                        .sqrt()
                            - self.collision[k * mb + l];
                        best = best.min(d);
                    }
                }
                if best < 0.0 {
                    Some(BoundaryLabel::Collided)
                } else if best >= self.band[0] && best <= self.band[1] {
                    Some(BoundaryLabel::Boundary)
                } else {
                    None
                }
            }
            (LabelRule::Paper, Some(collision)) => {
                let d2 = match (ma, mb) {
                    (6, 6) => min_d2_fixed::<6, 6>(a, b),
                    (7, 7) => min_d2_fixed::<7, 7>(a, b),
                    _ => min_d2(a, b, ma, mb),
                };
                let d = d2.sqrt();
                if d < collision {
                    Some(BoundaryLabel::Collided)
                } else if d >= self.band[0] && d <= self.band[1] {
                    Some(BoundaryLabel::Boundary)
                } else {
                    None
                }
            }
            (LabelRule::Paper, None) => {
                // Paper eq. (27): the closest centres decide, against their own radii.
                let mut best = f64::INFINITY;
                let mut arg = 0;
                for k in 0..ma {
                    for l in 0..mb {
                        let d2 = (ax[k] - bx[l]).powi(2)
                            + (ay[k] - by[l]).powi(2)
                            + (az[k] - bz[l]).powi(2);
                        if d2 < best {
                            best = d2;
                            arg = k * mb + l;
                        }
                    }
                }
                let d = best.sqrt();
                if d < self.collision[arg] {
                    Some(BoundaryLabel::Collided)
                } else if d >= self.band[0] && d <= self.band[1] {
                    Some(BoundaryLabel::Boundary)
                } else {
                    None
                }
            }
            (LabelRule::Reference, _) => {
                // SCA_data_construction: any overlapping pair collides; otherwise any pair
                // strictly inside the band makes the configuration a boundary one.
                let mut in_band = false;
                for k in 0..ma {
                    for l in 0..mb {
                        let d = ((ax[k] - bx[l]).powi(2)
                            + (ay[k] - by[l]).powi(2)
                            + (az[k] - bz[l]).powi(2))
                        .sqrt();
                        let c = self.collision[k * mb + l];
                        if d < c {
                            return Some(BoundaryLabel::Collided);
                        }
                        let b = match self.band_measure {
                            BandMeasure::Centre => d,
                            BandMeasure::Surface => d - c,
                        };
                        in_band |= b > self.band[0] && b < self.band[1];
                    }
                }
                in_band.then_some(BoundaryLabel::Boundary)
            }
        }
    }
}

/// Smallest squared centre distance, for point counts known at compile time: the loops
/// unroll and the per-column minima vectorise.
#[inline(always)]
fn min_d2_fixed<const MA: usize, const MB: usize>(a: &[f64], b: &[f64]) -> f64 {
    // Fixed-size views: the length checks fold away and the loops unroll.
    fn view<const M: usize>(s: &[f64], i: usize) -> &[f64; M] {
        s[i * M..(i + 1) * M].try_into().expect("slice of length M")
    }
    let (ax, ay, az) = (view::<MA>(a, 0), view::<MA>(a, 1), view::<MA>(a, 2));
    let (bx, by, bz) = (view::<MB>(b, 0), view::<MB>(b, 1), view::<MB>(b, 2));
    let mut best = [f64::INFINITY; MB];
    for k in 0..MA {
        for l in 0..MB {
            let (dx, dy, dz) = (ax[k] - bx[l], ay[k] - by[l], az[k] - bz[l]);
            let d = dx * dx + dy * dy + dz * dz;
            best[l] = if d < best[l] { d } else { best[l] };
        }
    }
    best.iter()
        .fold(f64::INFINITY, |m, &d| if d < m { d } else { m })
}

/// [`min_d2_fixed`] for any point counts.
fn min_d2(a: &[f64], b: &[f64], ma: usize, mb: usize) -> f64 {
    let mut best = f64::INFINITY;
    for k in 0..ma {
        for l in 0..mb {
            let d = (a[k] - b[l]).powi(2)
                + (a[ma + k] - b[mb + l]).powi(2)
                + (a[2 * ma + k] - b[2 * mb + l]).powi(2);
            if d < best {
                best = d;
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Setup;

    fn soa(points: &[[f64; 3]]) -> Vec<f64> {
        let mut v = Vec::new();
        for axis in 0..3 {
            v.extend(points.iter().map(|p| p[axis]));
        }
        v
    }

    fn labeler(rule: LabelRule) -> PairLabeler {
        let setup = Setup::embedded_default().unwrap();
        let spec = LabelSpec {
            rule,
            ..setup.labels
        };
        PairLabeler::new(&spec, &setup.arms[0].arm.robot, &setup.arms[1].arm.robot)
    }

    /// Two arms of six points each; arm b's last point at distance `d` from arm a's last,
    /// everything else far apart.
    fn pair_at(d: f64, extra: Option<f64>) -> (Vec<f64>, Vec<f64>) {
        let a: Vec<[f64; 3]> = (0..6).map(|i| [0.0, 0.0, i as f64 * 0.1]).collect();
        let mut b: Vec<[f64; 3]> = (0..6).map(|i| [5.0, 0.0, i as f64 * 0.1]).collect();
        b[5] = [d, 0.0, 0.5];
        if let Some(e) = extra {
            b[4] = [e, 0.0, 0.0];
        }
        (soa(&a), soa(&b))
    }

    #[test]
    fn paper_rule_thresholds() {
        let l = labeler(LabelRule::Paper);
        let cases = [
            (0.19, Some(BoundaryLabel::Collided)),
            (0.25, None),
            (0.30, Some(BoundaryLabel::Boundary)),
            (0.315, Some(BoundaryLabel::Boundary)),
            (0.33, Some(BoundaryLabel::Boundary)),
            (0.34, None),
        ];
        for (d, want) in cases {
            let (a, b) = pair_at(d, None);
            assert_eq!(l.label(&a, &b), want, "d = {d}");
        }
        assert!((l.reach() - 0.33).abs() < 1e-15);
    }

    #[test]
    fn a_surface_band_equals_the_centre_band_for_equal_radii_and_follows_each_pairs_radii() {
        let setup = Setup::embedded_default().unwrap();
        let spec = LabelSpec {
            boundary: [0.10, 0.13],
            band: BandMeasure::Surface,
            ..setup.labels
        };
        let (ra, rb) = (&setup.arms[0].arm.robot, &setup.arms[1].arm.robot);
        let surface = PairLabeler::new(&spec, ra, rb);
        let centre = labeler(LabelRule::Paper);
        assert!((surface.reach() - 0.33).abs() < 1e-15);
        // Away from the band's edges (where d - 0.2 rounds), the two agree.
        for d in [0.19, 0.25, 0.305, 0.315, 0.325, 0.34] {
            let (a, b) = pair_at(d, None);
            assert_eq!(surface.label(&a, &b), centre.label(&a, &b), "d = {d}");
        }
        // With a larger sphere on arm b, its own radii sum decides.
        let mut big = (**rb).clone();
        let mut points = big.points().to_vec();
        points[5].radius = 0.2;
        big = Robot::from_parts(
            big.name.clone(),
            big.description.clone(),
            big.source.clone(),
            big.convention.clone(),
            big.chain().clone(),
            points,
            big.frame_names().to_vec(),
        );
        let l = PairLabeler::new(&spec, ra, &big);
        let (a, b) = pair_at(0.29, None); // surface distance -0.01 to the big sphere
        assert_eq!(l.label(&a, &b), Some(BoundaryLabel::Collided));
        let (a, b) = pair_at(0.415, None); // 0.115: in the surface band
        assert_eq!(l.label(&a, &b), Some(BoundaryLabel::Boundary));
        assert_eq!(surface.label(&a, &b), None); // 0.215 with the 0.1 sphere
    }

    #[test]
    fn rules_differ_where_the_reference_says() {
        // Minimum 0.25 (gap) but another pair at 0.31 (inside the band): the paper drops
        // the configuration, the reference calls it boundary.
        let (a, b) = pair_at(0.25, Some(0.31));
        assert_eq!(labeler(LabelRule::Paper).label(&a, &b), None);
        assert_eq!(
            labeler(LabelRule::Reference).label(&a, &b),
            Some(BoundaryLabel::Boundary)
        );
        // The reference band is open: exactly b+ is not boundary.
        let (a, b) = pair_at(0.33, None);
        assert_eq!(labeler(LabelRule::Reference).label(&a, &b), None);
        let (a, b) = pair_at(0.1, Some(0.31));
        assert_eq!(
            labeler(LabelRule::Reference).label(&a, &b),
            Some(BoundaryLabel::Collided)
        );
    }
}
