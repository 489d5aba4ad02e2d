//! Multi-arm setup descriptions (TOML): which robots stand where, which pairs are checked
//! for self-collision, each arm's joint-grid description, its end-effector half-space
//! filters, and the label thresholds. This module only reads and validates the
//! description; the toolchain's `sca` stage gives the grids and labels their meaning.
//! Only with the `setup` feature. The embedded default setup is the repository's
//! `kinematics/dual-iiwa.toml` (and its robot files) at build time.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use serde::Deserialize;

use super::arm::{Arm, ArmPair};
use super::chain::transform_xyz_rpy;
use super::error::{KinematicsError, Result};
use super::robot::Robot;
use super::units::Units;

/// The default setup shipped with tandem (two iiwa 7 facing each other, docs/REFERENCE-FACTS.md).
pub const DEFAULT_SETUP_NAME: &str = "kinematics/dual-iiwa.toml";
const DEFAULT_SETUP_TEXT: &str = include_str!("../../../kinematics/dual-iiwa.toml");
const EMBEDDED_ROBOTS: &[(&str, &str)] = &[
    ("iiwa7.toml", include_str!("../../../kinematics/iiwa7.toml")),
    (
        "iiwa14.toml",
        include_str!("../../../kinematics/iiwa14.toml"),
    ),
];

/// One joint's grid as described (angles in rad, lengths in m).
#[derive(Debug, Clone, PartialEq)]
pub enum GridAxisSpec {
    /// `from` upward in steps of `step`, up to `to` inclusive (a `--step` override
    /// replaces the step and keeps the range).
    Range { from: f64, to: f64, step: f64 },
    /// An explicit list (a fixed joint is a list of one).
    Values(Vec<f64>),
}

/// `min <= normal . p <= max` on the end-effector position in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HalfSpace {
    pub normal: Vector3<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl HalfSpace {
    #[inline]
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        let v = self.normal.dot(&p.coords);
        self.min.is_none_or(|m| v >= m) && self.max.is_none_or(|m| v <= m)
    }
}

/// Which label rule decides collided / boundary pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelRule {
    /// Paper eq. (27): minimum centre distance against the closest pair's radii and the band.
    Paper,
    /// SCA_data_construction: boundary when any pair lies strictly inside the band.
    Reference,
}

impl std::fmt::Display for LabelRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LabelRule::Paper => "paper",
            LabelRule::Reference => "reference",
        })
    }
}

/// What the boundary band `[b-, b+]` bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BandMeasure {
    /// The minimum centre distance (`boundary = [...]`; the reference setups).
    #[default]
    Centre,
    /// The minimum surface distance over point pairs, centre distance minus the pair's
    /// radii sum (`surface_band = [...]`): the same band for spheres of any radii.
    Surface,
}

impl BandMeasure {
    pub fn is_centre(&self) -> bool {
        *self == BandMeasure::Centre
    }
}

/// The label thresholds of a setup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelSpec {
    pub rule: LabelRule,
    /// A fixed collision distance (m); `None` uses the radii of the closest point pair.
    pub collision_distance: Option<f64>,
    /// `[b-, b+]` in m, on the distance `band` names.
    pub boundary: [f64; 2],
    pub band: BandMeasure,
    /// The thresholds on the arms' exact collision-geometry distance (`--truth mesh`);
    /// `None` when the setup gives none and none follows from the sphere band.
    pub mesh: Option<MeshLabelSpec>,
}

/// Labels from the distance between the arms' collision geometry (meshes or URDF
/// primitives): collided at or below `safety`, boundary within `band`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshLabelSpec {
    /// m; 0 makes only contact collided.
    pub safety: f64,
    /// `[b-, b+]` in m with `safety < b-`.
    pub band: [f64; 2],
}

/// One arm of a setup.
#[derive(Debug, Clone)]
pub struct SetupArm {
    pub arm: Arm,
    /// The robot file as named in the setup, and its text (recorded in dataset metadata).
    pub robot_file: PathBuf,
    pub robot_text: String,
    /// One entry per joint, in joint order.
    pub grid: Vec<GridAxisSpec>,
    pub filters: Vec<HalfSpace>,
}

impl SetupArm {
    /// True when the end effector at this state passes every filter.
    #[inline]
    pub fn accepts(&self, end_effector: &Point3<f64>) -> bool {
        self.filters.iter().all(|h| h.contains(end_effector))
    }
}

/// A validated multi-arm setup.
#[derive(Debug, Clone)]
pub struct Setup {
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    /// The setup file's own text (hashed into dataset metadata).
    pub text: String,
    pub arms: Vec<SetupArm>,
    /// Pairs of arm indices checked for self-collision, first < second.
    pub pairs: Vec<(usize, usize)>,
    pub labels: LabelSpec,
    /// C and sigma published for this cell (`[boundary]`); `None` has the toolchain
    /// choose them for the cell's own data.
    pub boundary: Option<BoundaryHyperParameters>,
}

/// A boundary's SVM hyper-parameters as a setup gives them (sigma in m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryHyperParameters {
    pub c: f64,
    pub sigma: f64,
}

impl Setup {
    /// Reads a setup; robot files are resolved relative to the setup file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse(&text, path, &|rel| {
            let p = dir.join(rel);
            let t = std::fs::read_to_string(&p).map_err(|e| KinematicsError::io(&p, e))?;
            Ok((p, t))
        })
    }

    /// The embedded default setup (`kinematics/dual-iiwa.toml` at build time).
    pub fn embedded_default() -> Result<Self> {
        Self::parse(DEFAULT_SETUP_TEXT, Path::new(DEFAULT_SETUP_NAME), &|rel| {
            EMBEDDED_ROBOTS
                .iter()
                .find(|(name, _)| Path::new(name) == rel)
                .map(|(name, text)| (Path::new("kinematics").join(name), text.to_string()))
                .ok_or_else(|| {
                    KinematicsError::invalid(
                        Path::new(DEFAULT_SETUP_NAME),
                        "arm.robot",
                        format!("{} is not embedded", rel.display()),
                    )
                })
        })
    }

    /// Parses a setup whose robot files are fetched by `resolve` (path as written -> path
    /// and text).
    pub fn parse(
        text: &str,
        path: &Path,
        resolve: &dyn Fn(&Path) -> Result<(PathBuf, String)>,
    ) -> Result<Self> {
        let file: SetupFile =
            toml::from_str(text).map_err(|e| KinematicsError::toml(path, text, e))?;
        file.build(text, path, resolve)
    }

    /// The arm pair `k` as kinematics.
    pub fn arm_pair(&self, k: usize) -> ArmPair {
        let (i, j) = self.pairs[k];
        ArmPair::new(self.arms[i].arm.clone(), self.arms[j].arm.clone())
    }

    pub fn arm_index(&self, name: &str) -> Option<usize> {
        self.arms.iter().position(|a| a.arm.name == name)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SetupFile {
    name: String,
    #[serde(default)]
    description: String,
    units: Units,
    #[serde(default)]
    grid: Option<BTreeMap<String, GridAxisFile>>,
    #[serde(rename = "arm")]
    arms: Vec<ArmFile>,
    #[serde(default, rename = "pair")]
    pairs: Option<Vec<PairFile>>,
    labels: LabelsFile,
    #[serde(default)]
    boundary: Option<BoundaryFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundaryFile {
    c: f64,
    /// In the setup's length unit, like the features.
    sigma: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    name: String,
    robot: PathBuf,
    #[serde(default)]
    base: PoseFile,
    #[serde(default, rename = "filter")]
    filters: Vec<HalfSpaceFile>,
    #[serde(default)]
    grid: Option<BTreeMap<String, GridAxisFile>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HalfSpaceFile {
    #[serde(default)]
    axis: Option<String>,
    #[serde(default)]
    normal: Option<[f64; 3]>,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    max: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridAxisFile {
    #[serde(default)]
    from: Option<f64>,
    #[serde(default)]
    to: Option<f64>,
    #[serde(default)]
    step: Option<f64>,
    #[serde(default)]
    values: Option<Vec<f64>>,
    #[serde(default)]
    fixed: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PairFile {
    arms: [String; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LabelsFile {
    rule: LabelRule,
    #[serde(default)]
    boundary: Option<[f64; 2]>,
    #[serde(default)]
    surface_band: Option<[f64; 2]>,
    #[serde(default)]
    collision_distance: Option<f64>,
    /// Mesh truth: boundary band on the collision-geometry distance.
    #[serde(default)]
    mesh_band: Option<[f64; 2]>,
    /// Mesh truth: collided at or below this collision-geometry distance.
    #[serde(default)]
    safety_distance: Option<f64>,
}

impl SetupFile {
    fn build(
        self,
        text: &str,
        path: &Path,
        resolve: &dyn Fn(&Path) -> Result<(PathBuf, String)>,
    ) -> Result<Setup> {
        let units = self.units;
        let len = |v: f64| units.length.to_m(v);
        if self.arms.is_empty() {
            return Err(KinematicsError::invalid(
                path,
                "arm",
                "expected at least one [[arm]]",
            ));
        }
        let mut arms: Vec<SetupArm> = Vec::with_capacity(self.arms.len());
        for (k, a) in self.arms.iter().enumerate() {
            let field = format!("arm[{k}]");
            if arms.iter().any(|b| b.arm.name == a.name) {
                return Err(KinematicsError::invalid(
                    path,
                    format!("{field}.name"),
                    format!("duplicate arm name `{}`", a.name),
                ));
            }
            let (robot_path, robot_text) = resolve(&a.robot).map_err(|e| match e {
                // The setup's field names the file that could not be read.
                KinematicsError::Io { path: file, source } => KinematicsError::invalid(
                    path,
                    format!("{field}.robot"),
                    format!("cannot read robot file {}: {source}", file.display()),
                ),
                other => other,
            })?;
            let robot = Robot::from_toml_str(&robot_text, &robot_path)?;
            let xyz = a.base.xyz.map(len);
            let rpy = a.base.rpy.map(|v| units.angle.to_rad(v));
            if xyz.iter().chain(&rpy).any(|v| !v.is_finite()) {
                return Err(KinematicsError::invalid(
                    path,
                    format!("{field}.base"),
                    "expected finite numbers",
                ));
            }
            let filters = a
                .filters
                .iter()
                .enumerate()
                .map(|(i, h)| h.build(path, &format!("{field}.filter[{i}]"), units))
                .collect::<Result<Vec<_>>>()?;
            let grid_spec = match (&a.grid, &self.grid) {
                (Some(g), _) => (g, format!("{field}.grid")),
                (None, Some(g)) => (g, "grid".to_string()),
                (None, None) => {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("{field}.grid"),
                        "no joint grid: give [grid] for all arms or [arm.grid] for this one",
                    ))
                }
            };
            let grid = build_grid(path, &grid_spec.1, grid_spec.0, &robot, units)?;
            arms.push(SetupArm {
                arm: Arm::new(a.name.clone(), Arc::new(robot), transform_xyz_rpy(xyz, rpy)),
                robot_file: a.robot.clone(),
                robot_text,
                grid,
                filters,
            });
        }

        let pairs = match &self.pairs {
            // Every pair is checked unless the file says otherwise.
            None => (0..arms.len())
                .flat_map(|i| (i + 1..arms.len()).map(move |j| (i, j)))
                .collect(),
            Some(list) => {
                let mut pairs: Vec<(usize, usize)> = Vec::new();
                for (k, p) in list.iter().enumerate() {
                    let field = format!("pair[{k}].arms");
                    let find = |n: &str| {
                        arms.iter().position(|a| a.arm.name == n).ok_or_else(|| {
                            KinematicsError::invalid(path, &field, format!("no arm named `{n}`"))
                        })
                    };
                    let (i, j) = (find(&p.arms[0])?, find(&p.arms[1])?);
                    if i == j {
                        return Err(KinematicsError::invalid(
                            path,
                            &field,
                            "a pair needs two different arms",
                        ));
                    }
                    let pair = (i.min(j), i.max(j));
                    if pairs.contains(&pair) {
                        return Err(KinematicsError::invalid(path, &field, "pair listed twice"));
                    }
                    pairs.push(pair);
                }
                pairs
            }
        };

        let (b, band, band_field) = match (self.labels.boundary, self.labels.surface_band) {
            (Some(b), None) => (b.map(len), BandMeasure::Centre, "labels.boundary"),
            (None, Some(b)) => (b.map(len), BandMeasure::Surface, "labels.surface_band"),
            _ => {
                return Err(KinematicsError::invalid(
                    path,
                    "labels",
                    "give exactly one of boundary = [b-, b+] (centre distance) or surface_band = [b-, b+] (surface distance)",
                ))
            }
        };
        if !(b[0].is_finite() && b[1].is_finite() && 0.0 < b[0] && b[0] < b[1]) {
            return Err(KinematicsError::invalid(
                path,
                band_field,
                format!("expected 0 < b- < b+, got [{}, {}]", b[0], b[1]),
            ));
        }
        let collision_distance = self.labels.collision_distance.map(len);
        if let (Some(_), BandMeasure::Surface) = (collision_distance, band) {
            return Err(KinematicsError::invalid(
                path,
                "labels.collision_distance",
                "a surface band measures from the spheres' surfaces: collided is a surface distance below 0, so no collision_distance",
            ));
        }
        if let Some(c) = collision_distance {
            if !(c.is_finite() && c > 0.0 && c <= b[0]) {
                return Err(KinematicsError::invalid(
                    path,
                    "labels.collision_distance",
                    format!("expected 0 < distance <= b- ({}), got {c}", b[0]),
                ));
            }
        }

        let mesh = self.mesh_labels(path, b, band, collision_distance, &arms, len)?;

        let boundary = match &self.boundary {
            None => None,
            Some(b) => {
                let sigma = len(b.sigma);
                for (field, v) in [("boundary.c", b.c), ("boundary.sigma", sigma)] {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(KinematicsError::invalid(
                            path,
                            field,
                            format!("expected a positive number, got {v}"),
                        ));
                    }
                }
                Some(BoundaryHyperParameters { c: b.c, sigma })
            }
        };

        Ok(Setup {
            boundary,
            name: self.name,
            description: self.description,
            path: path.to_path_buf(),
            text: text.to_string(),
            arms,
            pairs,
            labels: LabelSpec {
                rule: self.labels.rule,
                collision_distance,
                boundary: b,
                band,
                mesh,
            },
        })
    }

    /// The mesh-truth thresholds: as given, or the sphere band read as a surface
    /// distance (a centre band less the radii sum when that is the same for every
    /// sphere pair), with safety 0.
    fn mesh_labels(
        &self,
        path: &Path,
        b: [f64; 2],
        band: BandMeasure,
        collision_distance: Option<f64>,
        arms: &[SetupArm],
        len: impl Fn(f64) -> f64,
    ) -> Result<Option<MeshLabelSpec>> {
        let safety = self.labels.safety_distance.map(&len).unwrap_or(0.0);
        if !(safety.is_finite() && safety >= 0.0) {
            return Err(KinematicsError::invalid(
                path,
                "labels.safety_distance",
                format!("expected a distance >= 0, got {safety}"),
            ));
        }
        let band = match (self.labels.mesh_band.map(|m| m.map(&len)), band) {
            (Some(m), _) => Some((m, "labels.mesh_band")),
            (None, BandMeasure::Surface) => Some((b, "labels.surface_band")),
            (None, BandMeasure::Centre) => {
                let radii: Vec<f64> = arms
                    .iter()
                    .flat_map(|a| a.arm.robot.points().iter().map(|p| p.radius))
                    .collect();
                let uniform = radii.iter().all(|r| *r == radii[0]);
                collision_distance
                    .or(uniform.then(|| 2.0 * radii[0]))
                    .map(|c| ([b[0] - c, b[1] - c], "labels.boundary"))
            }
        };
        let Some((band, field)) = band else {
            return Ok(None);
        };
        if !(band[0].is_finite() && band[1].is_finite() && safety < band[0] && band[0] < band[1]) {
            return Err(KinematicsError::invalid(
                path,
                field,
                format!(
                    "as a mesh-distance band: expected safety_distance ({safety}) < b- < b+, got [{}, {}]",
                    band[0], band[1]
                ),
            ));
        }
        Ok(Some(MeshLabelSpec { safety, band }))
    }
}

impl HalfSpaceFile {
    fn build(&self, path: &Path, field: &str, units: Units) -> Result<HalfSpace> {
        let normal = match (&self.axis, self.normal) {
            (Some(a), None) => match a.as_str() {
                "x" => Vector3::x(),
                "y" => Vector3::y(),
                "z" => Vector3::z(),
                other => {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("{field}.axis"),
                        format!("expected \"x\", \"y\" or \"z\", got \"{other}\""),
                    ))
                }
            },
            (None, Some(n)) => {
                let v = Vector3::from(n);
                if !(v.iter().all(|x| x.is_finite()) && v.norm() > 0.0) {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("{field}.normal"),
                        "expected a finite, non-zero vector",
                    ));
                }
                v.normalize()
            }
            _ => {
                return Err(KinematicsError::invalid(
                    path,
                    field,
                    "give exactly one of axis or normal",
                ))
            }
        };
        let min = self.min.map(|v| units.length.to_m(v));
        let max = self.max.map(|v| units.length.to_m(v));
        if min.is_none() && max.is_none() {
            return Err(KinematicsError::invalid(
                path,
                field,
                "give min, max or both",
            ));
        }
        if min.iter().chain(&max).any(|v| !v.is_finite()) {
            return Err(KinematicsError::invalid(
                path,
                field,
                "expected finite min/max",
            ));
        }
        if let (Some(lo), Some(hi)) = (min, max) {
            if lo > hi {
                return Err(KinematicsError::invalid(
                    path,
                    field,
                    format!("min {lo} is above max {hi}"),
                ));
            }
        }
        Ok(HalfSpace { normal, min, max })
    }
}

/// `v` to 9 decimals, so a limit converted from degrees and back prints as typed.
fn round9(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

fn build_grid(
    path: &Path,
    field: &str,
    spec: &BTreeMap<String, GridAxisFile>,
    robot: &Robot,
    units: Units,
) -> Result<Vec<GridAxisSpec>> {
    for name in spec.keys() {
        if !robot.joints().iter().any(|j| &j.name == name) {
            return Err(KinematicsError::invalid(
                path,
                format!("{field}.{name}"),
                format!("robot `{}` has no joint named `{name}`", robot.name),
            ));
        }
    }
    let mut grid = Vec::with_capacity(robot.dof());
    for joint in robot.joints() {
        let f = format!("{field}.{}", joint.name);
        let g = spec.get(&joint.name).ok_or_else(|| {
            KinematicsError::invalid(
                path,
                &f,
                "missing: every joint needs a grid entry (range, values or fixed)",
            )
        })?;
        let conv = |v: f64| match joint.kind {
            super::chain::JointKind::Revolute => units.angle.to_rad(v),
            super::chain::JointKind::Prismatic => units.length.to_m(v),
        };
        let lim = joint.limits;
        // Limits in the file's own unit, for messages about values typed in it.
        let limits_text = match joint.kind {
            super::chain::JointKind::Revolute => format!(
                "the joint limits [{}, {}] {}",
                round9(units.angle.from_rad(lim.lower)),
                round9(units.angle.from_rad(lim.upper)),
                units.angle.symbol()
            ),
            super::chain::JointKind::Prismatic => format!(
                "the joint limits [{}, {}] {}",
                round9(units.length.from_m(lim.lower)),
                round9(units.length.from_m(lim.upper)),
                units.length.symbol()
            ),
        };
        // Grid values may sit on the limits; allow for rounding of degree conversions.
        let tol = 1e-9;
        let in_limits = |v: f64| v >= lim.lower - tol && v <= lim.upper + tol;
        let axis =
            match (g.from, g.to, g.step, &g.values, g.fixed) {
                (from, to, Some(step), None, None) => {
                    let step = conv(step);
                    let from = from.map(conv).unwrap_or(lim.lower);
                    let to = to.map(conv).unwrap_or(lim.upper);
                    if !(step.is_finite() && step > 0.0) {
                        return Err(KinematicsError::invalid(
                            path,
                            format!("{f}.step"),
                            "expected a positive step",
                        ));
                    }
                    if !(from.is_finite() && to.is_finite() && from <= to) {
                        return Err(KinematicsError::invalid(path, &f, "expected from <= to"));
                    }
                    if !in_limits(from) || !in_limits(to) {
                        return Err(KinematicsError::invalid(
                            path,
                            &f,
                            format!(
                                "range [{}, {}] reaches outside {limits_text}",
                                g.from.map_or("limit".into(), |v| v.to_string()),
                                g.to.map_or("limit".into(), |v| v.to_string()),
                            ),
                        ));
                    }
                    GridAxisSpec::Range { from, to, step }
                }
                (None, None, None, Some(values), None) => {
                    if values.is_empty() {
                        return Err(KinematicsError::invalid(
                            path,
                            format!("{f}.values"),
                            "expected at least one value",
                        ));
                    }
                    let v: Vec<f64> = values.iter().map(|&v| conv(v)).collect();
                    if let Some(i) = v.iter().position(|x| !x.is_finite() || !in_limits(*x)) {
                        return Err(KinematicsError::invalid(
                            path,
                            format!("{f}.values[{i}]"),
                            format!("{} is not a finite value within {limits_text}", values[i]),
                        ));
                    }
                    GridAxisSpec::Values(v)
                }
                (None, None, None, None, Some(fixed)) => {
                    let v = conv(fixed);
                    if !v.is_finite() || !in_limits(v) {
                        return Err(KinematicsError::invalid(
                            path,
                            format!("{f}.fixed"),
                            format!("{fixed} is not a finite value within {limits_text}"),
                        ));
                    }
                    GridAxisSpec::Values(vec![v])
                }
                _ => return Err(KinematicsError::invalid(
                    path,
                    &f,
                    "expected { step } (full range), { from, to, step }, { values } or { fixed }",
                )),
            };
        grid.push(axis);
    }
    Ok(grid)
}
