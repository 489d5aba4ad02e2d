//! Robot description files (TOML): a DH table or a URDF chain, joint limits, the tool,
//! the joint-sign convention, and the collision points with their radii (in the file or
//! in a spheres sidecar it names), read into a [`Robot`] in SI units. Only with the
//! `setup` feature (toml, urdf-rs, roxmltree).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{IsometryMatrix3, Vector3};
use serde::Deserialize;

use super::chain::{
    transform_xyz_rpy, Anchor, Chain, ChainJoint, JointKind, JointLimits, PointPlacement,
};
use super::error::{KinematicsError, Result};
use super::robot::{ChainSource, CollisionPoint, DhConvention, Robot, SignConvention};
use super::units::{LengthUnit, Units};
use super::urdf::{LinkFrame, UrdfChain};

impl Robot {
    /// Reads a robot description from a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses a robot description; `path` names the file in errors and resolves a URDF.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let file: RobotFile =
            toml::from_str(text).map_err(|e| KinematicsError::toml(path, text, e))?;
        file.build(path)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    source: Option<String>,
    units: Units,
    #[serde(default)]
    convention: Option<ConventionSpec>,
    #[serde(default)]
    dh: Option<DhSpec>,
    #[serde(default, rename = "joint")]
    joints: Vec<DhJointSpec>,
    #[serde(default)]
    urdf: Option<UrdfSpec>,
    #[serde(default)]
    tool: Option<ToolSpec>,
    #[serde(default, rename = "point")]
    points: Vec<PointSpec>,
    /// A sidecar file with more `[[point]]` tables (`tandem robot spheres` writes one).
    #[serde(default)]
    spheres: Option<PathBuf>,
}

/// A spheres sidecar: its own units and `[[point]]` tables; `[fit]` records how the
/// spheres were made and is not read.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpheresFile {
    units: Units,
    #[serde(default)]
    #[allow(dead_code)]
    fit: Option<toml::Table>,
    #[serde(default, rename = "point")]
    points: Vec<PointSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConventionSpec {
    name: String,
    ros_urdf_signs: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DhSpec {
    convention: DhConvention,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DhJointSpec {
    name: String,
    #[serde(default = "revolute")]
    kind: JointKind,
    a: f64,
    d: f64,
    alpha: f64,
    #[serde(default)]
    theta0: f64,
    limit: [f64; 2],
    velocity: f64,
}

fn revolute() -> JointKind {
    JointKind::Revolute
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UrdfSpec {
    file: PathBuf,
    base_link: String,
    tip_link: String,
    /// Values of movable joints off the chain (a gripper's fingers), in the file's units.
    #[serde(default)]
    hold: BTreeMap<String, f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolSpec {
    /// Extra length along z of the last frame (a longer d_n).
    #[serde(default)]
    d: Option<f64>,
    /// A full tool transform (length unit, angle unit of the file).
    #[serde(default)]
    xyz: Option<[f64; 3]>,
    #[serde(default)]
    rpy: Option<[f64; 3]>,
}

/// A frame named by index (DH) or link name (URDF).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum FrameRef {
    Index(usize),
    Name(String),
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum PointAt {
    Frame(FrameRef),
    Link(String),
    Midpoint([FrameRef; 2]),
    EndEffector,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointSpec {
    name: String,
    at: PointAt,
    /// A shift in the coordinates of the frame or link named by `at`.
    #[serde(default)]
    offset: Option<[f64; 3]>,
    radius: f64,
}

fn check_finite(path: &Path, field: &str, values: &[f64]) -> Result<()> {
    check_named_finite(path, field, &[("", values)])
}

/// Names the first non-finite value: `joint[2].d`, or `tool.xyz[1]` for an array.
fn check_named_finite(path: &Path, field: &str, named: &[(&str, &[f64])]) -> Result<()> {
    for (name, values) in named {
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                let mut f = field.to_string();
                if !name.is_empty() {
                    f = format!("{f}.{name}");
                }
                if values.len() > 1 {
                    f = format!("{f}[{i}]");
                }
                return Err(KinematicsError::invalid(
                    path,
                    f,
                    format!("expected a finite number, got {v}"),
                ));
            }
        }
    }
    Ok(())
}

/// Longest plausible reach of one arm (m): well beyond any industrial or gantry arm, far
/// below what a table typed in mm under `length = "m"` gives (an iiwa: 1,266 m).
pub const MAX_PLAUSIBLE_REACH_M: f64 = 50.0;

/// Refuses a chain whose reach bound is implausible for its length unit.
fn check_reach(path: &Path, chain: &Chain, units: Units) -> Result<()> {
    let reach = chain.reach_bound();
    if !(reach.is_finite() && reach <= MAX_PLAUSIBLE_REACH_M) {
        let unit = match units.length {
            LengthUnit::M => "the file says length = \"m\"; lengths in mm need length = \"mm\"",
            LengthUnit::Mm => "the file says length = \"mm\"",
        };
        return Err(KinematicsError::invalid(
            path,
            "units.length",
            format!(
                "the joint and tool lengths add up to {reach:.6e} m, more than the {MAX_PLAUSIBLE_REACH_M} m any arm reaches; check the unit: {unit}"
            ),
        ));
    }
    Ok(())
}

/// Checks joint limits shared by DH and URDF chains (values already in SI units).
pub(crate) fn check_limits(path: &Path, field: &str, l: &JointLimits) -> Result<()> {
    check_finite(path, field, &[l.lower, l.upper, l.velocity])?;
    if l.lower >= l.upper {
        return Err(KinematicsError::invalid(
            path,
            format!("{field}.limit"),
            format!("expected lower < upper, got [{}, {}]", l.lower, l.upper),
        ));
    }
    if l.velocity <= 0.0 {
        return Err(KinematicsError::invalid(
            path,
            format!("{field}.velocity"),
            format!("expected a positive velocity limit, got {}", l.velocity),
        ));
    }
    Ok(())
}

impl RobotFile {
    fn build(self, path: &Path) -> Result<Robot> {
        let units = self.units;
        let (chain_joints, source, frames, tip) = match (&self.dh, &self.urdf) {
            (Some(dh), None) => {
                if self.joints.is_empty() {
                    return Err(KinematicsError::invalid(
                        path,
                        "joint",
                        "a DH robot needs at least one [[joint]] table",
                    ));
                }
                let joints = build_dh_joints(path, dh.convention, &self.joints, units)?;
                let frames: Vec<_> = (0..=joints.len()).map(|i| i.to_string()).collect();
                let frame_map = FrameMap::dh(joints.len());
                (
                    joints,
                    ChainSource::Dh {
                        convention: dh.convention,
                    },
                    (frames, frame_map),
                    IsometryMatrix3::identity(),
                )
            }
            (None, Some(urdf)) => {
                if !self.joints.is_empty() {
                    return Err(KinematicsError::invalid(
                        path,
                        "joint",
                        "a URDF robot takes its joints from the URDF; remove the [[joint]] tables",
                    ));
                }
                let (file, loaded) = load_urdf_chain(path, urdf, units)?;
                let names = loaded.frame_names();
                (
                    loaded.joints,
                    ChainSource::Urdf {
                        file,
                        base_link: urdf.base_link.clone(),
                        tip_link: urdf.tip_link.clone(),
                    },
                    (names, loaded.links),
                    loaded.tip,
                )
            }
            (Some(_), Some(_)) => {
                return Err(KinematicsError::invalid(
                    path,
                    "urdf",
                    "give either [dh] with [[joint]] tables or [urdf], not both",
                ))
            }
            (None, None) => {
                return Err(KinematicsError::invalid(
                    path,
                    "dh",
                    "missing chain: expected a [dh] table with [[joint]] tables, or [urdf]",
                ))
            }
        };
        let (frame_names, frame_map) = frames;
        let dof = chain_joints.len();

        // A URDF tip link after fixed joints is part of the tool.
        let tool = match &self.tool {
            None => tip,
            Some(t) => tip * build_tool(path, t, units)?,
        };
        let chain = Chain::new(chain_joints, tool);
        check_reach(path, &chain, units)?;

        let convention = match (self.convention, &source) {
            (Some(c), _) => {
                if c.ros_urdf_signs.len() != dof {
                    return Err(KinematicsError::invalid(
                        path,
                        "convention.ros_urdf_signs",
                        format!(
                            "expected {dof} values (one per joint), got {}",
                            c.ros_urdf_signs.len()
                        ),
                    ));
                }
                if c.ros_urdf_signs.iter().any(|s| *s != 1.0 && *s != -1.0) {
                    return Err(KinematicsError::invalid(
                        path,
                        "convention.ros_urdf_signs",
                        "expected each value to be 1 or -1",
                    ));
                }
                SignConvention {
                    name: c.name,
                    ros_urdf_signs: c.ros_urdf_signs,
                }
            }
            (None, ChainSource::Urdf { .. }) => SignConvention {
                name: "urdf".into(),
                ros_urdf_signs: vec![1.0; dof],
            },
            (None, ChainSource::Dh { .. }) => {
                return Err(KinematicsError::invalid(
                    path,
                    "convention",
                    "a DH robot must say how its joint signs relate to the ROS URDF: \
                     add [convention] with name and ros_urdf_signs",
                ))
            }
        };

        // The file's own points, then the sidecar's (each with its own units and path).
        let mut specs: Vec<(&Path, Units, usize, &PointSpec)> = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| (path, units, i, p))
            .collect();
        let sidecar = match &self.spheres {
            None => None,
            Some(rel) => {
                let file = path.parent().map(|p| p.join(rel)).unwrap_or(rel.clone());
                let text = std::fs::read_to_string(&file).map_err(|e| {
                    KinematicsError::invalid(
                        path,
                        "spheres",
                        format!(
                            "cannot read {}: {e} (write it with `tandem robot spheres`)",
                            file.display()
                        ),
                    )
                })?;
                let sf: SpheresFile =
                    toml::from_str(&text).map_err(|e| KinematicsError::toml(&file, &text, e))?;
                Some((file, sf))
            }
        };
        if let Some((file, sf)) = &sidecar {
            specs.extend(
                sf.points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (file.as_path(), sf.units, i, p)),
            );
        }
        if specs.is_empty() {
            return Err(KinematicsError::invalid(
                path,
                "point",
                "expected at least one [[point]] (collision sphere), or spheres = \"FILE\"",
            ));
        }
        let mut points = Vec::with_capacity(specs.len());
        let mut seen = HashMap::new();
        for (path, units, i, p) in specs {
            let field = format!("point[{i}]");
            if seen.insert(p.name.clone(), i).is_some() {
                return Err(KinematicsError::invalid(
                    path,
                    format!("{field}.name"),
                    format!("duplicate point name `{}`", p.name),
                ));
            }
            let radius = units.length.to_m(p.radius);
            if !(radius.is_finite() && radius > 0.0) {
                return Err(KinematicsError::invalid(
                    path,
                    format!("{field}.radius"),
                    format!("expected a positive radius, got {}", p.radius),
                ));
            }
            let offset = match p.offset {
                None => Vector3::zeros(),
                Some(o) => {
                    check_finite(path, &format!("{field}.offset"), &o)?;
                    Vector3::from(o.map(|v| units.length.to_m(v)))
                }
            };
            let placement = match &p.at {
                PointAt::EndEffector => {
                    let ee = chain.end_effector_anchor();
                    let tool = chain.tool().rotation;
                    PointPlacement::At(Anchor {
                        frame: ee.frame,
                        offset: ee.offset + tool * offset,
                    })
                }
                PointAt::Frame(f) => PointPlacement::At(frame_map.resolve(
                    path,
                    &format!("{field}.at.frame"),
                    f,
                    offset,
                )?),
                PointAt::Link(name) => PointPlacement::At(frame_map.resolve(
                    path,
                    &format!("{field}.at.link"),
                    &FrameRef::Name(name.clone()),
                    offset,
                )?),
                PointAt::Midpoint(_) if p.offset.is_some() => {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("{field}.offset"),
                        "a midpoint takes no offset",
                    ))
                }
                PointAt::Midpoint([a, b]) => PointPlacement::Midpoint(
                    frame_map.resolve(path, &format!("{field}.at.midpoint"), a, offset)?,
                    frame_map.resolve(path, &format!("{field}.at.midpoint"), b, offset)?,
                ),
            };
            points.push(CollisionPoint {
                name: p.name.clone(),
                placement,
                radius,
            });
        }

        let mut description = self.description;
        if let Some(src) = self.source {
            if !description.is_empty() {
                description.push(' ');
            }
            description.push_str(&format!("(source: {src})"));
        }
        Ok(Robot::from_parts(
            self.name,
            description,
            source,
            convention,
            chain,
            points,
            frame_names,
        ))
    }
}

fn build_dh_joints(
    path: &Path,
    convention: DhConvention,
    specs: &[DhJointSpec],
    units: Units,
) -> Result<Vec<ChainJoint>> {
    let mut names = HashMap::new();
    let mut joints = Vec::with_capacity(specs.len());
    for (i, j) in specs.iter().enumerate() {
        let field = format!("joint[{i}]");
        if names.insert(j.name.clone(), i).is_some() {
            return Err(KinematicsError::invalid(
                path,
                format!("{field}.name"),
                format!("duplicate joint name `{}`", j.name),
            ));
        }
        check_named_finite(
            path,
            &field,
            &[
                ("a", &[j.a]),
                ("d", &[j.d]),
                ("alpha", &[j.alpha]),
                ("theta0", &[j.theta0]),
                ("limit", &j.limit),
                ("velocity", &[j.velocity]),
            ],
        )?;
        let a = units.length.to_m(j.a);
        let d = units.length.to_m(j.d);
        let alpha = units.angle.to_rad(j.alpha);
        let theta0 = units.angle.to_rad(j.theta0);
        let (limit_unit, velocity_unit) = match j.kind {
            JointKind::Revolute => (units.angle.to_rad(1.0), units.angle.to_rad(1.0)),
            JointKind::Prismatic => (units.length.to_m(1.0), units.length.to_m(1.0)),
        };
        let limits = JointLimits {
            lower: j.limit[0] * limit_unit,
            upper: j.limit[1] * limit_unit,
            velocity: j.velocity * velocity_unit,
        };
        check_limits(path, &field, &limits)?;
        let params = [a, d, alpha, theta0];
        joints.push(match convention {
            DhConvention::Standard => {
                ChainJoint::dh_standard(j.name.clone(), j.kind, limits, params)
            }
            DhConvention::Modified => {
                ChainJoint::dh_modified(j.name.clone(), j.kind, limits, params)
            }
        });
    }
    Ok(joints)
}

fn build_tool(path: &Path, t: &ToolSpec, units: Units) -> Result<IsometryMatrix3<f64>> {
    match (t.d, t.xyz, t.rpy) {
        (Some(d), None, None) => {
            check_finite(path, "tool.d", &[d])?;
            Ok(transform_xyz_rpy(
                [0.0, 0.0, units.length.to_m(d)],
                [0.0; 3],
            ))
        }
        (None, xyz, rpy) => {
            let xyz = xyz.unwrap_or([0.0; 3]);
            let rpy = rpy.unwrap_or([0.0; 3]);
            check_finite(path, "tool.xyz", &xyz)?;
            check_finite(path, "tool.rpy", &rpy)?;
            Ok(transform_xyz_rpy(
                xyz.map(|v| units.length.to_m(v)),
                rpy.map(|v| units.angle.to_rad(v)),
            ))
        }
        (Some(_), _, _) => Err(KinematicsError::invalid(
            path,
            "tool",
            "give either d (extra length along the last z axis) or xyz/rpy, not both",
        )),
    }
}

/// Resolves frame references of collision points to anchors.
#[derive(Debug, Clone)]
pub(crate) struct FrameMap {
    /// Named frames (URDF links) with their pose in a chain frame.
    pub(crate) named: Vec<LinkFrame>,
    /// Number of chain frames (dof + 1) addressable by index.
    pub(crate) count: usize,
}

impl FrameMap {
    fn dh(dof: usize) -> Self {
        FrameMap {
            named: Vec::new(),
            count: dof + 1,
        }
    }

    /// The anchor of `offset` given in the coordinates of frame or link `f`.
    fn resolve(
        &self,
        path: &Path,
        field: &str,
        f: &FrameRef,
        offset: Vector3<f64>,
    ) -> Result<Anchor> {
        match f {
            FrameRef::Index(i) if *i < self.count => Ok(Anchor {
                frame: *i,
                offset,
            }),
            FrameRef::Index(i) => Err(KinematicsError::invalid(
                path,
                field,
                format!("frame {i} does not exist (frames are 0..={})", self.count - 1),
            )),
            FrameRef::Name(n) => self
                .named
                .iter()
                .find(|l| &l.name == n)
                .map(|l| Anchor {
                    frame: l.frame,
                    offset: (l.pose * nalgebra::Point3::from(offset)).coords,
                })
                .ok_or_else(|| {
                    let known: Vec<_> = self.named.iter().map(|l| l.name.as_str()).collect();
                    KinematicsError::invalid(
                        path,
                        field,
                        if known.is_empty() {
                            format!("frame `{n}` does not exist: this robot's frames are numbered 0..={}", self.count - 1)
                        } else {
                            format!("link `{n}` is not on the chain (links: {})", known.join(", "))
                        },
                    )
                }),
        }
    }
}

/// Where a robot file's URDF chain comes from, in SI units, for tools that need more of
/// the URDF than the chain (the toolchain's collision geometry).
#[derive(Debug, Clone)]
pub struct UrdfRobotSource {
    /// The URDF file, resolved against the robot file's directory.
    pub urdf: PathBuf,
    pub base_link: String,
    pub tip_link: String,
    /// Held values of off-chain joints (rad or m).
    pub hold: HashMap<String, f64>,
    /// The spheres sidecar the robot file names, resolved (it need not exist yet).
    pub spheres: Option<PathBuf>,
    /// The chain and the pose of every link it carries.
    pub chain: UrdfChain,
}

/// Reads the `[urdf]` part of a robot file, without its collision points (they may be
/// what the caller is about to write).
pub fn urdf_robot_source(path: &Path) -> Result<UrdfRobotSource> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    let file: RobotFile =
        toml::from_str(&text).map_err(|e| KinematicsError::toml(path, &text, e))?;
    let urdf = file.urdf.as_ref().ok_or_else(|| {
        KinematicsError::invalid(
            path,
            "urdf",
            "not a URDF robot: collision geometry comes from a URDF's <collision> elements",
        )
    })?;
    let (urdf_path, chain) = load_urdf_chain(path, urdf, file.units)?;
    let hold = hold_in_si(path, urdf, file.units, &super::urdf::read_urdf(&urdf_path)?)?;
    Ok(UrdfRobotSource {
        urdf: urdf_path,
        base_link: urdf.base_link.clone(),
        tip_link: urdf.tip_link.clone(),
        hold,
        spheres: file
            .spheres
            .as_ref()
            .map(|rel| path.parent().map(|p| p.join(rel)).unwrap_or(rel.clone())),
        chain,
    })
}

/// `[urdf] hold` in rad / m, by the kind of each named joint in the URDF.
fn hold_in_si(
    path: &Path,
    urdf: &UrdfSpec,
    units: Units,
    robot: &urdf_rs::Robot,
) -> Result<HashMap<String, f64>> {
    let mut hold = HashMap::new();
    for (name, v) in &urdf.hold {
        let field = format!("urdf.hold.{name}");
        check_finite(path, &field, &[*v])?;
        let joint = robot
            .joints
            .iter()
            .find(|j| &j.name == name)
            .ok_or_else(|| {
                KinematicsError::invalid(path, &field, "no joint of that name in the URDF")
            })?;
        let si = match joint.joint_type {
            urdf_rs::JointType::Prismatic => units.length.to_m(*v),
            _ => units.angle.to_rad(*v),
        };
        hold.insert(name.clone(), si);
    }
    Ok(hold)
}

/// Loads the chain a robot file's `[urdf]` names; errors in the robot file's own fields
/// name the robot file.
fn load_urdf_chain(path: &Path, urdf: &UrdfSpec, units: Units) -> Result<(PathBuf, UrdfChain)> {
    let file = path
        .parent()
        .map(|p| p.join(&urdf.file))
        .unwrap_or_else(|| urdf.file.clone());
    let robot = super::urdf::read_urdf(&file)?;
    let hold = hold_in_si(path, urdf, units, &robot)?;
    let loaded =
        super::urdf::chain_from_urdf(&robot, &file, &urdf.base_link, &urdf.tip_link, &hold)
            .map_err(|e| match e {
                // The robot file's own fields are at fault, not the URDF.
                KinematicsError::Invalid {
                    path: urdf_path,
                    field,
                    message,
                } if field.starts_with("urdf.") => KinematicsError::invalid(
                    path,
                    field,
                    format!("{message} ({})", urdf_path.display()),
                ),
                other => other,
            })?;
    Ok((file, loaded))
}
