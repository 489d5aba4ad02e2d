//! Resolution of URDF mesh file names: `package://NAME/REST` against the URDF's own tree
//! (an ancestor directory named NAME), `--package-path` directories and
//! `ROS_PACKAGE_PATH`, and `file://` or relative names against the URDF's directory.

use std::path::{Path, PathBuf};

/// Where `package://` names are looked for, in order after the URDF's own tree.
#[derive(Debug, Clone, Default)]
pub struct PackagePaths {
    /// Directories given with `--package-path` (each holds packages, or is one).
    pub dirs: Vec<PathBuf>,
}

impl PackagePaths {
    /// `dirs`, then the entries of `ROS_PACKAGE_PATH` (colon-separated).
    pub fn with_ros_package_path(dirs: Vec<PathBuf>) -> Self {
        let mut all = dirs;
        if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
            all.extend(std::env::split_paths(&ros).filter(|p| !p.as_os_str().is_empty()));
        }
        PackagePaths { dirs: all }
    }

    /// The file a mesh name in `urdf` refers to, or the places looked at (for the error).
    pub fn resolve(&self, urdf: &Path, name: &str) -> Result<PathBuf, Vec<PathBuf>> {
        let urdf_dir = urdf.parent().unwrap_or(Path::new("."));
        if let Some(rest) = name.strip_prefix("package://") {
            let (package, rel) = rest.split_once('/').unwrap_or((rest, ""));
            let mut tried = Vec::new();
            // The URDF's own tree: the nearest ancestor directory named after the package.
            for dir in urdf_dir.ancestors() {
                if dir.file_name().is_some_and(|n| n == package) {
                    let p = dir.join(rel);
                    if p.is_file() {
                        return Ok(p);
                    }
                    tried.push(p);
                }
            }
            for base in &self.dirs {
                let candidates = [
                    base.join(package).join(rel),
                    // The directory is the package itself.
                    base.join(rel),
                ];
                for (k, p) in candidates.into_iter().enumerate() {
                    if k == 1 && base.file_name().is_none_or(|n| n != package) {
                        continue;
                    }
                    if p.is_file() {
                        return Ok(p);
                    }
                    tried.push(p);
                }
            }
            return Err(tried);
        }
        let rel = name.strip_prefix("file://").unwrap_or(name);
        let p = if Path::new(rel).is_absolute() {
            PathBuf::from(rel)
        } else {
            urdf_dir.join(rel)
        };
        if p.is_file() {
            Ok(p)
        } else {
            Err(vec![p])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn package_names_resolve_in_the_urdf_tree_then_the_search_path() {
        let tmp = tempfile::tempdir().unwrap();
        let pkg = tmp.path().join("share/my_robot");
        std::fs::create_dir_all(pkg.join("urdf")).unwrap();
        std::fs::create_dir_all(pkg.join("meshes")).unwrap();
        std::fs::write(pkg.join("meshes/a.stl"), b"x").unwrap();
        let urdf = pkg.join("urdf/r.urdf");
        let none = PackagePaths::default();
        assert_eq!(
            none.resolve(&urdf, "package://my_robot/meshes/a.stl"),
            Ok(pkg.join("meshes/a.stl"))
        );
        assert_eq!(
            none.resolve(&urdf, "../meshes/a.stl"),
            Ok(pkg.join("urdf/../meshes/a.stl"))
        );
        // Elsewhere: only through a search path.
        let elsewhere = tmp.path().join("elsewhere/r.urdf");
        let tried = none
            .resolve(&elsewhere, "package://my_robot/meshes/a.stl")
            .unwrap_err();
        assert!(tried.is_empty());
        let paths = PackagePaths {
            dirs: vec![tmp.path().join("share")],
        };
        assert_eq!(
            paths.resolve(&elsewhere, "package://my_robot/meshes/a.stl"),
            Ok(pkg.join("meshes/a.stl"))
        );
        let paths = PackagePaths {
            dirs: vec![pkg.clone()],
        };
        assert_eq!(
            paths.resolve(&elsewhere, "package://my_robot/meshes/a.stl"),
            Ok(pkg.join("meshes/a.stl"))
        );
        assert!(paths
            .resolve(&elsewhere, "package://other/meshes/a.stl")
            .is_err());
    }
}
