//! URDF chains (through urdf-rs): the serial chain between a base link and a tip link,
//! with fixed joints folded into the neighbouring transforms, and the pose of every link
//! that rides on a chain frame (the chain's own links, links hung on them by fixed
//! joints, and off-chain branches such as gripper fingers, held at a given joint value
//! or following their `<mimic>` master). Collision geometry is the toolchain's: this
//! module only says which chain frame carries each link, and where.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Unit, Vector3};

use super::chain::{transform_xyz_rpy, ChainJoint, JointKind, JointLimits};
use super::error::{KinematicsError, Result};
use super::robot_file::{check_limits, FrameMap};

/// A URDF link and the chain frame that carries it: `pose` maps the link's coordinates
/// into those of chain frame `frame` (0 is the base link, `i` follows movable joint `i`).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFrame {
    pub name: String,
    pub frame: usize,
    pub pose: IsometryMatrix3<f64>,
    /// False for links off the chain (on a branch that leaves the base-tip path).
    pub on_chain: bool,
}

/// A chain read from a URDF: movable joints in order, every link that rides on a chain
/// frame, and the transform from the last movable joint's frame to the tip link.
#[derive(Debug, Clone)]
pub struct UrdfChain {
    pub joints: Vec<ChainJoint>,
    pub(crate) links: FrameMap,
    pub tip: IsometryMatrix3<f64>,
}

impl UrdfChain {
    /// Frame names 0..=dof: the base link, then the child link of each movable joint.
    pub fn frame_names(&self) -> Vec<String> {
        let mut names = vec![String::new(); self.joints.len() + 1];
        for link in &self.links.named {
            if link.on_chain
                && link.pose.translation.vector == Vector3::zeros()
                && names[link.frame].is_empty()
            {
                names[link.frame] = link.name.clone();
            }
        }
        names
    }

    /// Every link carried by a chain frame, chain links first (base to tip), then the
    /// branches in the URDF's joint order.
    pub fn link_frames(&self) -> &[LinkFrame] {
        &self.links.named
    }
}

fn one_line(s: impl std::fmt::Display) -> String {
    s.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Loads the chain from `base_link` to `tip_link` of a URDF file. `hold` gives the value
/// (rad or m) of movable joints off the chain (a gripper's fingers); `<mimic>` joints
/// follow their master. Any other movable joint off the chain makes it non-serial.
pub fn load_chain(
    path: &Path,
    base_link: &str,
    tip_link: &str,
    hold: &HashMap<String, f64>,
) -> Result<UrdfChain> {
    let robot = read_urdf(path)?;
    chain_from_urdf(&robot, path, base_link, tip_link, hold)
}

/// Reads and checks a URDF file (structure with line numbers, then urdf-rs).
pub fn read_urdf(path: &Path) -> Result<urdf_rs::Robot> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    check_structure(path, &text)?;
    urdf_rs::read_from_string(&text)
        .map_err(|e| KinematicsError::invalid(path, "robot", one_line(e)))
}

/// Checks what urdf-rs takes on trust, with line numbers: well-formed XML, unique link
/// and joint names, and joints whose parent and child are declared links, each link the
/// child of at most one joint.
fn check_structure(path: &Path, text: &str) -> Result<()> {
    let doc = roxmltree::Document::parse(text).map_err(|e| KinematicsError::Syntax {
        path: path.to_path_buf(),
        line: e.pos().row as usize,
        message: one_line(e),
    })?;
    let line = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row as usize;
    let at = |n: roxmltree::Node, message: String| KinematicsError::Syntax {
        path: path.to_path_buf(),
        line: line(n),
        message,
    };
    let root = doc.root_element();
    let mut links: HashMap<&str, roxmltree::Node> = HashMap::new();
    for l in root.children().filter(|n| n.has_tag_name("link")) {
        let name = l
            .attribute("name")
            .ok_or_else(|| at(l, "<link> without a name".into()))?;
        if let Some(first) = links.insert(name, l) {
            return Err(at(
                l,
                format!(
                    "link `{name}` declared twice (first on line {})",
                    line(first)
                ),
            ));
        }
    }
    let mut joints: HashMap<&str, roxmltree::Node> = HashMap::new();
    let mut child_of: HashMap<&str, &str> = HashMap::new();
    for j in root.children().filter(|n| n.has_tag_name("joint")) {
        let name = j
            .attribute("name")
            .ok_or_else(|| at(j, "<joint> without a name".into()))?;
        if let Some(first) = joints.insert(name, j) {
            return Err(at(
                j,
                format!(
                    "joint `{name}` declared twice (first on line {})",
                    line(first)
                ),
            ));
        }
        for role in ["parent", "child"] {
            let el = j
                .children()
                .find(|n| n.has_tag_name(role))
                .ok_or_else(|| at(j, format!("joint `{name}` has no <{role}>")))?;
            let link = el
                .attribute("link")
                .ok_or_else(|| at(el, format!("joint `{name}`: <{role}> without link=")))?;
            if !links.contains_key(link) {
                return Err(at(
                    el,
                    format!("joint `{name}`: {role} link `{link}` is not declared (no <link name=\"{link}\">)"),
                ));
            }
            if role == "child" {
                if let Some(other) = child_of.insert(link, name) {
                    return Err(at(
                        el,
                        format!("link `{link}` is the child of joints `{other}` and `{name}`: not a tree"),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Extracts the chain from a parsed URDF (`path` names the file in errors).
pub fn chain_from_urdf(
    robot: &urdf_rs::Robot,
    path: &Path,
    base_link: &str,
    tip_link: &str,
    hold: &HashMap<String, f64>,
) -> Result<UrdfChain> {
    let has_link = |name: &str| robot.links.iter().any(|l| l.name == name);
    for (field, link) in [("urdf.base_link", base_link), ("urdf.tip_link", tip_link)] {
        if !has_link(link) {
            return Err(KinematicsError::invalid(
                path,
                field,
                format!("link `{link}` does not exist in the URDF"),
            ));
        }
    }
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();

    // Walk up from the tip; the chain exists only if the walk meets the base.
    let mut path_joints = Vec::new();
    let mut link = tip_link;
    while link != base_link {
        match by_child.get(link) {
            Some(j) => {
                if path_joints.len() > robot.joints.len() {
                    return Err(KinematicsError::invalid(
                        path,
                        "robot",
                        "the URDF's joints form a loop",
                    ));
                }
                path_joints.push(*j);
                link = j.parent.link.as_str();
            }
            None => {
                return Err(KinematicsError::invalid(
                    path,
                    "urdf.tip_link",
                    format!(
                        "no chain of joints leads from link `{base_link}` to link `{tip_link}`"
                    ),
                ))
            }
        }
    }
    path_joints.reverse();

    if let Some(j) = path_joints.iter().find(|j| j.mimic.is_some()) {
        return Err(KinematicsError::invalid(
            path,
            format!("joint `{}`.mimic", j.name),
            "a <mimic> joint between base_link and tip_link is not supported (coupled chain joints); choose a tip before it",
        ));
    }

    let mut joints = Vec::new();
    let chain_link = |name: &str, frame: usize, pose: IsometryMatrix3<f64>| LinkFrame {
        name: name.to_string(),
        frame,
        pose,
        on_chain: true,
    };
    let mut named = vec![chain_link(base_link, 0, IsometryMatrix3::identity())];
    // Fixed transforms since the last movable joint's frame.
    let mut acc = IsometryMatrix3::identity();
    for j in path_joints {
        let field = format!("joint `{}`", j.name);
        let origin = transform_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => None,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                Some(JointKind::Revolute)
            }
            urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
            ref other => {
                return Err(KinematicsError::invalid(
                    path,
                    field,
                    format!(
                        "unsupported joint type {other:?}: expected revolute, continuous, prismatic or fixed"
                    ),
                ))
            }
        };
        match kind {
            None => {
                acc *= origin;
                named.push(chain_link(&j.child.link, joints.len(), acc));
            }
            Some(kind) => {
                let axis = Vector3::from(j.axis.xyz.0);
                let axis = Unit::try_new(axis, 1e-12).ok_or_else(|| {
                    KinematicsError::invalid(
                        path,
                        format!("{field}.axis"),
                        "expected a non-zero axis",
                    )
                })?;
                let limits = if j.joint_type == urdf_rs::JointType::Continuous {
                    // Continuous joints have no limits; one turn covers every pose.
                    JointLimits {
                        lower: -std::f64::consts::PI,
                        upper: std::f64::consts::PI,
                        velocity: j.limit.velocity,
                    }
                } else {
                    JointLimits {
                        lower: j.limit.lower,
                        upper: j.limit.upper,
                        velocity: j.limit.velocity,
                    }
                };
                check_limits(path, &field, &limits)?;
                joints.push(ChainJoint::new(
                    j.name.clone(),
                    kind,
                    limits,
                    acc * origin,
                    axis,
                    IsometryMatrix3::identity(),
                ));
                acc = IsometryMatrix3::identity();
                named.push(chain_link(
                    &j.child.link,
                    joints.len(),
                    IsometryMatrix3::identity(),
                ));
            }
        }
    }
    if joints.is_empty() {
        return Err(KinematicsError::invalid(
            path,
            "urdf.tip_link",
            format!("the chain from `{base_link}` to `{tip_link}` has no movable joint"),
        ));
    }
    add_branches(robot, path, hold, &mut named)?;
    let count = joints.len() + 1;
    Ok(UrdfChain {
        joints,
        links: FrameMap { named, count },
        tip: acc,
    })
}

/// Adds the links hung on chain links off the base-tip path: through fixed joints, or
/// through movable joints at their held value (`hold`; a `<mimic>` joint at
/// `multiplier * master + offset`, its master held). Any other movable joint is an error.
fn add_branches(
    robot: &urdf_rs::Robot,
    path: &Path,
    hold: &HashMap<String, f64>,
    named: &mut Vec<LinkFrame>,
) -> Result<()> {
    let by_name: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
    let on_chain: Vec<&str> = named.iter().map(|l| l.name.as_str()).collect();
    let on_chain: Vec<String> = on_chain.into_iter().map(String::from).collect();
    let held_value = |j: &urdf_rs::Joint| -> Result<f64> {
        let own = |j: &urdf_rs::Joint| {
            hold.get(&j.name).copied().ok_or_else(|| {
                KinematicsError::invalid(
                    path,
                    format!("joint `{}`", j.name),
                    format!(
                        "movable joint off the chain at link `{}` (not a serial chain): hold it with [urdf] hold = {{ {} = VALUE }}, or choose another base_link/tip_link",
                        j.parent.link, j.name
                    ),
                )
            })
        };
        match &j.mimic {
            None => own(j),
            Some(m) => {
                let master = by_name.get(m.joint.as_str()).ok_or_else(|| {
                    KinematicsError::invalid(
                        path,
                        format!("joint `{}`.mimic", j.name),
                        format!("mimics joint `{}`, which does not exist", m.joint),
                    )
                })?;
                if on_chain.contains(&master.child.link) {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("joint `{}`.mimic", j.name),
                        format!(
                            "mimics chain joint `{}`: a branch that moves with the chain is not supported",
                            m.joint
                        ),
                    ));
                }
                Ok(m.multiplier.unwrap_or(1.0) * own(master)? + m.offset.unwrap_or(0.0))
            }
        }
    };
    for name in hold.keys() {
        if !by_name.contains_key(name.as_str()) {
            return Err(KinematicsError::invalid(
                path,
                format!("urdf.hold.{name}"),
                "no joint of that name in the URDF",
            ));
        }
    }
    // Parents come before children only by luck of file order: sweep until stable.
    loop {
        let mut added = false;
        for j in &robot.joints {
            if named.iter().any(|l| l.name == j.child.link) {
                continue;
            }
            let Some(parent) = named.iter().find(|l| l.name == j.parent.link).cloned() else {
                continue;
            };
            let origin = transform_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
            let motion = match j.joint_type {
                urdf_rs::JointType::Fixed => IsometryMatrix3::identity(),
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    let axis = Unit::try_new(Vector3::from(j.axis.xyz.0), 1e-12);
                    let axis = axis.ok_or_else(|| {
                        KinematicsError::invalid(
                            path,
                            format!("joint `{}`.axis", j.name),
                            "expected a non-zero axis",
                        )
                    })?;
                    let r = Rotation3::from_axis_angle(&axis, held_value(j)?);
                    IsometryMatrix3::from_parts(Translation3::identity(), r)
                }
                urdf_rs::JointType::Prismatic => {
                    let axis = Vector3::from(j.axis.xyz.0);
                    let t = axis.try_normalize(1e-12).ok_or_else(|| {
                        KinematicsError::invalid(
                            path,
                            format!("joint `{}`.axis", j.name),
                            "expected a non-zero axis",
                        )
                    })? * held_value(j)?;
                    IsometryMatrix3::from_parts(Translation3::from(t), Rotation3::identity())
                }
                ref other => {
                    return Err(KinematicsError::invalid(
                        path,
                        format!("joint `{}`", j.name),
                        format!("unsupported joint type {other:?} on a branch of the chain"),
                    ))
                }
            };
            named.push(LinkFrame {
                name: j.child.link.clone(),
                frame: parent.frame,
                pose: parent.pose * origin * motion,
                on_chain: false,
            });
            added = true;
        }
        if !added {
            return Ok(());
        }
    }
}
