//! Collision geometry of a URDF robot (toolchain only: the runtime never reads meshes):
//! every `<collision>` element of every link the chain carries, with its origin, as
//! triangles in the coordinates of the chain frame that carries the link. Meshes are
//! read through mesh-loader after `package://` resolution (`package`); primitives are
//! tessellated so that the triangles enclose them (`mesh`). Each `<collision>` element
//! is also kept as it is ([`CollisionPiece`]: the exact primitive, or the mesh) for the
//! exact distances of [`distance`].

pub mod distance;
pub mod mesh;
pub mod package;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{IsometryMatrix3, Point3};
use tandem_runtime::kinematics::chain::transform_xyz_rpy;
use tandem_runtime::kinematics::{urdf_robot_source, UrdfRobotSource};

pub use mesh::Triangle;
pub use package::PackagePaths;

use super::KinematicsError;

/// Why a robot's collision geometry could not be built. Each renders as one line
/// naming the URDF, the link and the mesh file at fault.
#[derive(Debug, thiserror::Error)]
pub enum CollisionError {
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    #[error("{}: link `{link}`: mesh `{name}` resolves nowhere (looked at: {})", urdf.display(), looked(tried))]
    Unresolved {
        urdf: PathBuf,
        link: String,
        name: String,
        tried: Vec<PathBuf>,
    },
    #[error("{}: link `{link}`: mesh {}: {message}", urdf.display(), file.display())]
    Mesh {
        urdf: PathBuf,
        link: String,
        file: PathBuf,
        message: String,
    },
    #[error("{}: link `{link}`: {message}", urdf.display())]
    Shape {
        urdf: PathBuf,
        link: String,
        message: String,
    },
    #[error("{}: no link between `{base}` and `{tip}` has a <collision> element", urdf.display())]
    NoGeometry {
        urdf: PathBuf,
        base: String,
        tip: String,
    },
}

fn looked(tried: &[PathBuf]) -> String {
    if tried.is_empty() {
        return "no ancestor directory of the URDF has the package's name; give --package-path or ROS_PACKAGE_PATH".into();
    }
    tried
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// One URDF link's collision geometry, in the coordinates of chain frame `frame`.
#[derive(Debug, Clone)]
pub struct LinkGeometry {
    pub link: String,
    pub frame: usize,
    /// Every piece's triangles (primitives tessellated, enclosing), in frame coordinates.
    pub triangles: Vec<Triangle>,
    /// The `<collision>` elements as they are, in the order of the URDF.
    pub pieces: Vec<CollisionPiece>,
}

/// One `<collision>` element: its shape in its own coordinates and where it sits in
/// the chain frame that carries it.
#[derive(Debug, Clone)]
pub struct CollisionPiece {
    /// Piece coordinates to chain-frame coordinates.
    pub pose: IsometryMatrix3<f64>,
    pub shape: PieceShape,
}

/// The exact shape of a `<collision>` element (URDF conventions: cylinders and
/// capsules along z, centred at the origin).
#[derive(Debug, Clone)]
pub enum PieceShape {
    Box {
        size: [f64; 3],
    },
    Cylinder {
        radius: f64,
        length: f64,
    },
    Capsule {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A mesh file's triangles (scaled), in piece coordinates.
    Mesh(Arc<Vec<Triangle>>),
}

impl LinkGeometry {
    /// The distinct corners of the triangles (the "mesh vertices").
    pub fn vertices(&self) -> Vec<Point3<f64>> {
        let mut v: Vec<Point3<f64>> = self.triangles.iter().flatten().copied().collect();
        v.sort_by(|a, b| {
            a.coords
                .iter()
                .zip(b.coords.iter())
                .map(|(x, y)| x.total_cmp(y))
                .find(|o| o.is_ne())
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        v.dedup();
        v
    }
}

/// The collision geometry of a robot: its URDF source and one entry per link that has
/// `<collision>` elements, chain links first.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    pub source: UrdfRobotSource,
    pub links: Vec<LinkGeometry>,
}

impl CollisionModel {
    /// Reads the collision geometry of the robot file `robot`.
    pub fn load(robot: &Path, packages: &PackagePaths) -> Result<Self, CollisionError> {
        let source = urdf_robot_source(robot)?;
        let urdf = tandem_runtime::kinematics::urdf::read_urdf(&source.urdf)?;
        let mut links = Vec::new();
        for lf in source.chain.link_frames() {
            let Some(link) = urdf.links.iter().find(|l| l.name == lf.name) else {
                continue;
            };
            let mut triangles = Vec::new();
            let mut pieces = Vec::new();
            for c in &link.collision {
                let (mut tris, exact) = shape(&source.urdf, &lf.name, &c.geometry, packages)?;
                let pose = lf.pose * transform_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0);
                mesh::transform(&mut tris, &pose);
                triangles.extend(tris);
                pieces.push(CollisionPiece { pose, shape: exact });
            }
            if !triangles.is_empty() {
                links.push(LinkGeometry {
                    link: lf.name.clone(),
                    frame: lf.frame,
                    triangles,
                    pieces,
                });
            }
        }
        if links.is_empty() {
            return Err(CollisionError::NoGeometry {
                urdf: source.urdf.clone(),
                base: source.base_link.clone(),
                tip: source.tip_link.clone(),
            });
        }
        Ok(CollisionModel { source, links })
    }
}

/// One `<geometry>` as triangles in its own coordinates, and as its exact shape.
fn shape(
    urdf: &Path,
    link: &str,
    g: &urdf_rs::Geometry,
    packages: &PackagePaths,
) -> Result<(Vec<Triangle>, PieceShape), CollisionError> {
    let bad = |message: String| CollisionError::Shape {
        urdf: urdf.to_path_buf(),
        link: link.to_string(),
        message,
    };
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!("{what} must be a positive number, got {v}")))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            let s = size.0;
            for v in s {
                positive("<box size>", v)?;
            }
            (mesh::box_triangles(s), PieceShape::Box { size: s })
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let (radius, length) = (
                positive("<cylinder radius>", *radius)?,
                positive("<cylinder length>", *length)?,
            );
            (
                mesh::cylinder_triangles(radius, length),
                PieceShape::Cylinder { radius, length },
            )
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            let (radius, length) = (
                positive("<capsule radius>", *radius)?,
                positive("<capsule length>", *length)?,
            );
            (
                mesh::capsule_triangles(radius, length),
                PieceShape::Capsule { radius, length },
            )
        }
        urdf_rs::Geometry::Sphere { radius } => {
            let radius = positive("<sphere radius>", *radius)?;
            (
                mesh::sphere_triangles(radius),
                PieceShape::Sphere { radius },
            )
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let file =
                packages
                    .resolve(urdf, filename)
                    .map_err(|tried| CollisionError::Unresolved {
                        urdf: urdf.to_path_buf(),
                        link: link.to_string(),
                        name: filename.clone(),
                        tried,
                    })?;
            let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
            for v in scale {
                if !(v.is_finite() && v != 0.0) {
                    return Err(bad(format!(
                        "mesh scale must be finite and non-zero, got {v}"
                    )));
                }
            }
            let tris = mesh::read_mesh(&file, scale).map_err(|e| CollisionError::Mesh {
                urdf: urdf.to_path_buf(),
                link: link.to_string(),
                file: file.clone(),
                message: match e {
                    mesh::MeshReadError::Io(e) => format!("cannot read: {}", one_line(&e)),
                    mesh::MeshReadError::Unsupported(m) => m,
                    mesh::MeshReadError::Empty => "empty: no triangles".into(),
                },
            })?;
            let exact = PieceShape::Mesh(Arc::new(tris.clone()));
            (tris, exact)
        }
    })
}

fn one_line(e: &dyn std::fmt::Display) -> String {
    e.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}
