//! URDF chains (through urdf-rs): the serial chain between a base link and a tip link,
//! with fixed joints folded into the neighbouring transforms.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{IsometryMatrix3, Unit, Vector3};

use super::chain::{transform_xyz_rpy, Anchor, ChainJoint, JointKind, JointLimits};
use super::error::{KinematicsError, Result};
use super::robot_file::{check_limits, FrameMap};

/// A chain read from a URDF: movable joints in order, every link on the chain as an
/// anchor, and the transform from the last movable joint's frame to the tip link.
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
        for (name, anchor) in &self.links.named {
            if anchor.offset == Vector3::zeros() && names[anchor.frame].is_empty() {
                names[anchor.frame] = name.clone();
            }
        }
        names
    }
}

fn one_line(s: impl std::fmt::Display) -> String {
    s.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Loads the chain from `base_link` to `tip_link` of a URDF file.
pub fn load_chain(path: &Path, base_link: &str, tip_link: &str) -> Result<UrdfChain> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    check_structure(path, &text)?;
    let robot = urdf_rs::read_from_string(&text)
        .map_err(|e| KinematicsError::invalid(path, "robot", one_line(e)))?;
    chain_from_urdf(&robot, path, base_link, tip_link)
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

    let mut joints = Vec::new();
    let mut named = vec![(base_link.to_string(), Anchor::origin(0))];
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
                named.push((
                    j.child.link.clone(),
                    Anchor {
                        frame: joints.len(),
                        offset: acc.translation.vector,
                    },
                ));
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
                named.push((j.child.link.clone(), Anchor::origin(joints.len())));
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
    let count = joints.len() + 1;
    Ok(UrdfChain {
        joints,
        links: FrameMap { named, count },
        tip: acc,
    })
}
