//! Scenarios of one's own (`tandem verify sca --targets FILE`): the Fig. 14 case is tied
//! to the default placement, so on another cell a researcher names the motions that
//! matter there — per scenario each arm's start configuration and end-effector target,
//! the fields of [`Scenario`] — in a small TOML file:
//!
//! ```toml
//! [units]
//! angle = "deg"            # start configurations: "deg" or "rad"; targets are in m
//!
//! [[scenario]]
//! name = "reach-across"
//! start.left = [0, -40, 0, 70, 0, 0, 0]
//! start.right = [0, -40, 0, 70, 0, 0, 0]
//! target.left = [0.5, -0.9, 0.5]
//! target.right = [0.5, -0.4, 0.5]
//! ```
//!
//! Every error names the file and the line (or the field) and what was expected.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use super::scenario::{Scenario, ScenarioKind};
use super::VerifyError;
use crate::kinematics::Setup;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetsFile {
    units: Spanned<UnitsTable>,
    #[serde(default)]
    scenario: Vec<Spanned<ScenarioEntry>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UnitsTable {
    angle: Spanned<String>,
    #[serde(default)]
    length: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioEntry {
    name: Spanned<String>,
    start: BTreeMap<String, Spanned<Vec<f64>>>,
    target: BTreeMap<String, Spanned<[f64; 3]>>,
}

/// Reads the scenarios of `path` for `setup` (arms in setup order, starts in rad).
pub fn read_targets(path: &Path, setup: &Setup) -> Result<Vec<Scenario>, VerifyError> {
    let text = std::fs::read_to_string(path).map_err(|e| VerifyError::TargetsFile {
        path: path.to_path_buf(),
        line: 0,
        message: format!("cannot read: {e}"),
    })?;
    parse_targets(&text, path, setup)
}

/// [`read_targets`] of a file's text.
pub fn parse_targets(text: &str, path: &Path, setup: &Setup) -> Result<Vec<Scenario>, VerifyError> {
    let line_of = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
    let err = |offset: usize, message: String| VerifyError::TargetsFile {
        path: path.to_path_buf(),
        line: line_of(offset),
        message,
    };
    let file: TargetsFile = toml::from_str(text).map_err(|e| {
        let at = e.span().map_or(0, |s| s.start);
        err(at, e.message().trim().replace('\n', " "))
    })?;
    let angle = &file.units.get_ref().angle;
    let to_rad = match angle.get_ref().as_str() {
        "deg" => f64::to_radians as fn(f64) -> f64,
        "rad" => (|v: f64| v) as fn(f64) -> f64,
        other => {
            return Err(err(
                angle.span().start,
                format!("units.angle: expected \"deg\" or \"rad\", got \"{other}\""),
            ))
        }
    };
    if let Some(length) = &file.units.get_ref().length {
        if length.get_ref() != "m" {
            return Err(err(
                length.span().start,
                format!(
                    "units.length: expected \"m\" (targets are in metres), got \"{}\"",
                    length.get_ref()
                ),
            ));
        }
    }
    if file.scenario.is_empty() {
        return Err(err(
            file.units.span().start,
            "expected at least one [[scenario]] table".into(),
        ));
    }
    let arm_names: Vec<&str> = setup.arms.iter().map(|a| a.arm.name.as_str()).collect();
    let mut out: Vec<Scenario> = Vec::with_capacity(file.scenario.len());
    for entry in &file.scenario {
        let e = entry.get_ref();
        let name = e.name.get_ref().trim();
        let at_name = e.name.span().start;
        if name.is_empty() || name == "fig14" || name.starts_with("random-") {
            return Err(err(
                at_name,
                format!("scenario.name: expected a name of one's own (not empty, `fig14` or `random-*`), got \"{name}\""),
            ));
        }
        if out.iter().any(|s| s.name == name) {
            return Err(err(
                at_name,
                format!("scenario.name: \"{name}\" is given twice"),
            ));
        }
        for (table, keys) in [
            ("start", e.start.keys().collect::<Vec<_>>()),
            ("target", e.target.keys().collect()),
        ] {
            if let Some(k) = keys.iter().find(|k| !arm_names.contains(&k.as_str())) {
                return Err(err(
                    entry.span().start,
                    format!(
                        "scenario \"{name}\": {table}.{k}: no such arm in {} (arms: {})",
                        setup.name,
                        arm_names.join(", ")
                    ),
                ));
            }
        }
        let mut start = Vec::new();
        let mut targets = Vec::with_capacity(setup.arms.len());
        for a in &setup.arms {
            let arm = &a.arm;
            let missing = |table: &str| {
                err(
                    at_name,
                    format!(
                        "scenario \"{name}\": expected {table}.{} (every arm of {} needs a start and a target)",
                        arm.name, setup.name
                    ),
                )
            };
            let q = e.start.get(&arm.name).ok_or_else(|| missing("start"))?;
            let t = e.target.get(&arm.name).ok_or_else(|| missing("target"))?;
            let at = q.span().start;
            if q.get_ref().len() != arm.dof() {
                return Err(err(
                    at,
                    format!(
                        "scenario \"{name}\": start.{}: expected {} joint values ({}), got {}",
                        arm.name,
                        arm.dof(),
                        arm.robot.name,
                        q.get_ref().len()
                    ),
                ));
            }
            for (v, j) in q.get_ref().iter().zip(arm.robot.joints()) {
                let rad = match j.kind {
                    crate::kinematics::JointKind::Revolute => to_rad(*v),
                    _ => *v,
                };
                let (lo, hi) = (j.limits.lower, j.limits.upper);
                if !(rad.is_finite() && lo <= rad && rad <= hi) {
                    return Err(err(
                        at,
                        format!(
                            "scenario \"{name}\": start.{}: joint {} = {v} is outside its limits [{lo:.4}, {hi:.4}] rad",
                            arm.name, j.name
                        ),
                    ));
                }
                start.push(rad);
            }
            let target = *t.get_ref();
            if target.iter().any(|v| !v.is_finite()) {
                return Err(err(
                    t.span().start,
                    format!(
                        "scenario \"{name}\": target.{}: expected finite x, y, z in m",
                        arm.name
                    ),
                ));
            }
            targets.push(target);
        }
        out.push(Scenario {
            name: name.to_string(),
            kind: ScenarioKind::Targets,
            start,
            targets,
            draws: 1,
            simulated: 1,
            goal: None,
        });
    }
    Ok(out)
}
