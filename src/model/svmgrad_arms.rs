//! The sidecar of an SVMGrad export, `FILE.arms.toml`: which arm's collision-sphere
//! centres are features 1..3m and which the rest, in which frame and units, for which
//! setup. The SVMGrad text itself has no room for it (its bytes are fixed by the
//! authors' C++ reader, docs/FORMATS.md section 3), and a controller that feeds the arms
//! in the wrong order gets a Gamma of the mirrored cell without any error.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{ModelError, ModelMeta, ValidationError};
use crate::kinematics::Setup;

/// The `format` value of every sidecar.
pub const ARMS_FORMAT: &str = "tandem-svmgrad-arms";
/// The layout version this build writes and reads.
pub const ARMS_FORMAT_VERSION: u32 = 1;
/// The frame the features are in (what `ArmPair::features` computes).
pub const ARMS_FRAME: &str =
    "world: the setup's frame, each arm's base placed as the setup places it";

/// The model parameters that record the pair (training writes them; import reads them
/// from the sidecar): arm names and their sphere counts, comma-separated, first arm first.
pub const ARMS_PARAM: &str = "arms";
pub const ARM_SPHERES_PARAM: &str = "arm_spheres";

/// One arm's block of features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFeatures {
    pub name: String,
    /// Collision spheres of the arm: 3 features (x, y, z of the centre) each.
    pub spheres: usize,
    /// First and last feature of the arm, 1-based and inclusive.
    pub features: [usize; 2],
    /// The spheres' names in feature order, when the export knew the setup.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<String>,
}

/// The whole sidecar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SvmgradArms {
    pub format: String,
    pub format_version: u32,
    /// The SVMGrad file's name (the sidecar sits next to it).
    pub model: String,
    /// Features of the model (3 x the spheres of both arms).
    pub dim: usize,
    pub setup: String,
    /// sha256 of the setup file's text, when known (what `verify sca` compares).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setup_sha256: Option<String>,
    pub frame: String,
    pub units: String,
    /// The pair: the first arm's features first.
    #[serde(rename = "arm")]
    pub arms: Vec<ArmFeatures>,
}

/// `FILE.arms.toml` next to the SVMGrad file `FILE`.
pub fn arms_sidecar_path(svmgrad: &Path) -> PathBuf {
    let mut name = svmgrad.file_name().unwrap_or_default().to_os_string();
    name.push(".arms.toml");
    svmgrad.with_file_name(name)
}

impl SvmgradArms {
    /// The sidecar of model `model_name` (D = `dim`) for the arms `arms` (name, sphere
    /// names or only their count), first arm first.
    pub fn new(
        model_name: &str,
        dim: usize,
        setup: &str,
        setup_sha256: Option<String>,
        arms: [(String, usize, Vec<String>); 2],
    ) -> Result<Self, ValidationError> {
        let mut next = 1;
        let arms: Vec<ArmFeatures> = arms
            .into_iter()
            .map(|(name, spheres, points)| {
                let features = [next, next + 3 * spheres - 1];
                next += 3 * spheres;
                ArmFeatures {
                    name,
                    spheres,
                    features,
                    points,
                }
            })
            .collect();
        let s = SvmgradArms {
            format: ARMS_FORMAT.into(),
            format_version: ARMS_FORMAT_VERSION,
            model: model_name.into(),
            dim,
            setup: setup.into(),
            setup_sha256,
            frame: ARMS_FRAME.into(),
            units: "m".into(),
            arms,
        };
        s.check()?;
        Ok(s)
    }

    /// From the setup the model was trained on and the pair's index in it.
    pub fn from_setup(
        model_name: &str,
        dim: usize,
        setup: &Setup,
        pair: usize,
    ) -> Result<Self, ValidationError> {
        let &(i, j) = setup.pairs.get(pair).ok_or_else(|| {
            ValidationError::new(
                "pair",
                format!(
                    "{} has {} arm pair(s), no pair {pair}",
                    setup.name,
                    setup.pairs.len()
                ),
            )
        })?;
        let arm = |k: usize| {
            let a = &setup.arms[k].arm;
            let names: Vec<String> = a.robot.points().iter().map(|p| p.name.clone()).collect();
            (a.name.clone(), names.len(), names)
        };
        let sha = crate::dataset::sca::sha256_hex(setup.text.as_bytes());
        SvmgradArms::new(model_name, dim, &setup.name, Some(sha), [arm(i), arm(j)])
    }

    /// From a model's metadata: `None` when it does not name its arms (models trained
    /// before the parameters were recorded, or imported without a sidecar).
    pub fn from_meta(
        model_name: &str,
        dim: usize,
        meta: &ModelMeta,
    ) -> Option<Result<Self, ValidationError>> {
        let names: Vec<&str> = meta.param(ARMS_PARAM)?.split(',').collect();
        let counts: Vec<&str> = meta.param(ARM_SPHERES_PARAM)?.split(',').collect();
        let setup = meta.param("setup").unwrap_or("unknown");
        let sha = meta.param("setup_sha256").map(str::to_owned);
        let bad = || {
            ValidationError::new(
                ARM_SPHERES_PARAM,
                "expected two arm names and two sphere counts in the model's metadata",
            )
        };
        let arms = match (&names[..], &counts[..]) {
            ([a, b], [m, n]) => match (m.parse::<usize>(), n.parse::<usize>()) {
                (Ok(m), Ok(n)) => [
                    (a.to_string(), m, Vec::new()),
                    (b.to_string(), n, Vec::new()),
                ],
                _ => return Some(Err(bad())),
            },
            _ => return Some(Err(bad())),
        };
        Some(SvmgradArms::new(model_name, dim, setup, sha, arms))
    }

    /// Format, version, two arms whose blocks tile 1..=dim in order.
    pub fn check(&self) -> Result<(), ValidationError> {
        if self.format != ARMS_FORMAT {
            return Err(ValidationError::new(
                "format",
                format!("expected \"{ARMS_FORMAT}\", got \"{}\"", self.format),
            ));
        }
        if self.format_version != ARMS_FORMAT_VERSION {
            return Err(ValidationError::new(
                "format_version",
                format!(
                    "expected {ARMS_FORMAT_VERSION}, got {} (written by another tandem)",
                    self.format_version
                ),
            ));
        }
        if self.units != "m" {
            return Err(ValidationError::new(
                "units",
                format!("expected \"m\", got \"{}\"", self.units),
            ));
        }
        if self.arms.len() != 2 {
            return Err(ValidationError::new(
                "arm",
                format!("expected two [[arm]] tables, got {}", self.arms.len()),
            ));
        }
        let mut next = 1;
        for (k, a) in self.arms.iter().enumerate() {
            let field = |f: &str| format!("arm[{k}].{f}");
            let want = [next, next + 3 * a.spheres.max(1) - 1];
            if a.spheres == 0 {
                return Err(ValidationError::new(
                    field("spheres"),
                    "expected at least 1",
                ));
            }
            if a.features != want {
                return Err(ValidationError::new(
                    field("features"),
                    format!(
                        "expected [{}, {}] (3 per sphere, after the arms before), got [{}, {}]",
                        want[0], want[1], a.features[0], a.features[1]
                    ),
                ));
            }
            if !a.points.is_empty() && a.points.len() != a.spheres {
                return Err(ValidationError::new(
                    field("points"),
                    format!("expected {} names, got {}", a.spheres, a.points.len()),
                ));
            }
            next = want[1] + 1;
        }
        if next - 1 != self.dim {
            return Err(ValidationError::new(
                "dim",
                format!(
                    "the arms' spheres give {} features (3 per sphere), the model has {}",
                    next - 1,
                    self.dim
                ),
            ));
        }
        Ok(())
    }

    /// The sidecar's text: a comment saying what it is, then the TOML.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("plain strings and numbers serialise");
        format!(
            "# Which arm's collision-sphere centres are which features of the SVMGrad model\n\
             # `{}` (tandem, docs/FORMATS.md section 3.1). Features are x, y, z of each\n\
             # sphere centre in turn; the first [[arm]]'s come first.\n{body}",
            self.model
        )
    }

    /// Parses a sidecar, naming the file and the line or field at fault; checks the
    /// dimension against the model's when given.
    pub fn parse(text: &str, path: &Path, dim: Option<usize>) -> Result<Self, ModelError> {
        let s: SvmgradArms = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                .unwrap_or(1);
            ModelError::syntax(path, line, e.message().trim().replace('\n', " "))
        })?;
        s.check().map_err(|e| e.in_file(path))?;
        if let Some(d) = dim.filter(|&d| d != s.dim) {
            return Err(ValidationError::new(
                "dim",
                format!("expected the model's D = {d}, got {}", s.dim),
            )
            .in_file(path));
        }
        Ok(s)
    }

    /// Reads `FILE.arms.toml` next to `svmgrad` when there is one.
    pub fn read_next_to(svmgrad: &Path, dim: usize) -> Result<Option<Self>, ModelError> {
        let path = arms_sidecar_path(svmgrad);
        match std::fs::read_to_string(&path) {
            Ok(text) => SvmgradArms::parse(&text, &path, Some(dim)).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(ModelError::io(path, "read", e)),
        }
    }

    /// The model parameters that carry the pair (and the setup) in a native file.
    pub fn meta_params(&self) -> Vec<(&'static str, String)> {
        let mut p = vec![("setup", self.setup.clone())];
        if let Some(sha) = &self.setup_sha256 {
            p.push(("setup_sha256", sha.clone()));
        }
        let join = |f: &dyn Fn(&ArmFeatures) -> String| {
            self.arms.iter().map(f).collect::<Vec<_>>().join(",")
        };
        p.push((ARMS_PARAM, join(&|a| a.name.clone())));
        p.push((ARM_SPHERES_PARAM, join(&|a| a.spheres.to_string())));
        p
    }

    /// `left (features 1..18), right (19..36)`.
    pub fn summary(&self) -> String {
        self.arms
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let word = if k == 0 { "features " } else { "" };
                format!("{} ({word}{}..{})", a.name, a.features[0], a.features[1])
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> SvmgradArms {
        SvmgradArms::new(
            "b.txt",
            36,
            "dual-iiwa",
            Some("ab".into()),
            [
                ("left".into(), 6, Vec::new()),
                ("right".into(), 6, Vec::new()),
            ],
        )
        .unwrap()
    }

    #[test]
    fn round_trips_and_tiles_the_features() {
        let s = sample();
        assert_eq!(s.arms[0].features, [1, 18]);
        assert_eq!(s.arms[1].features, [19, 36]);
        let back = SvmgradArms::parse(&s.to_toml(), Path::new("b.txt.arms.toml"), Some(36));
        assert_eq!(back.unwrap(), s);
        assert_eq!(s.summary(), "left (features 1..18), right (19..36)");
    }

    #[test]
    fn wrong_dimension_and_blocks_are_named() {
        let s = sample();
        let e = SvmgradArms::parse(&s.to_toml(), Path::new("x.toml"), Some(72)).unwrap_err();
        assert!(
            e.to_string().contains("dim: expected the model's D = 72"),
            "{e}"
        );
        let text = s
            .to_toml()
            .replace("features = [19, 36]", "features = [20, 37]");
        let e = SvmgradArms::parse(&text, Path::new("x.toml"), None).unwrap_err();
        assert!(
            e.to_string().contains("arm[1].features: expected [19, 36]"),
            "{e}"
        );
        let e = SvmgradArms::parse("format = 3\n", Path::new("x.toml"), None).unwrap_err();
        assert!(e.to_string().starts_with("x.toml: line 1:"), "{e}");
    }

    #[test]
    fn the_models_record_gives_the_same_blocks() {
        let meta = ModelMeta::default()
            .with_param("setup", "ur5-panda")
            .with_param(ARMS_PARAM, "ur5,panda")
            .with_param(ARM_SPHERES_PARAM, "12,10");
        let s = SvmgradArms::from_meta("b.txt", 66, &meta).unwrap().unwrap();
        assert_eq!(s.arms[1].name, "panda");
        assert_eq!(s.arms[1].features, [37, 66]);
        assert_eq!(s.setup_sha256, None);
        // A record that does not add up to the model's D is refused, not written.
        assert!(SvmgradArms::from_meta("b.txt", 72, &meta).unwrap().is_err());
        assert!(SvmgradArms::from_meta("b.txt", 72, &ModelMeta::default()).is_none());
    }

    #[test]
    fn sidecar_path_appends_to_the_file_name() {
        assert_eq!(
            arms_sidecar_path(Path::new("out/boundary-svmgrad.txt")),
            Path::new("out/boundary-svmgrad.txt.arms.toml")
        );
    }
}
