//! Joint grids: the discrete configurations of one arm, enumerated in lexicographic
//! order (first joint slowest), and their end-effector filtering.

use rayon::prelude::*;

use crate::kinematics::{ArmState, GridAxisSpec, JointKind, SetupArm};

/// Why a grid cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("grid step override must be positive and finite, got {0}")]
    BadStep(f64),
    #[error("joint {joint}: the grid has no values")]
    Empty { joint: usize },
    #[error("the grid has {count:.3e} configurations per arm, more than the {} a run can enumerate; use a coarser --step or fewer values", MAX_CONFIGURATIONS)]
    TooLarge { count: f64 },
    #[error("joint {}: the grid step gives {count:.3e} values, more than {}; use a coarser step", joint + 1, MAX_AXIS_VALUES)]
    TooManyValues { joint: usize, count: f64 },
}

/// Values one joint may take on a grid (1 deg steps over a full turn need 361).
pub const MAX_AXIS_VALUES: usize = 1 << 20;

/// Configurations one arm's grid may have: configurations are indexed by u32 once
/// filtered, and walking 2^32 of them already takes minutes.
pub const MAX_CONFIGURATIONS: u64 = 1 << 32;

/// The values every joint takes on the grid (rad for revolute joints, m for prismatic).
#[derive(Debug, Clone, PartialEq)]
pub struct JointGrid {
    axes: Vec<Vec<f64>>,
    len: u64,
}

impl JointGrid {
    /// Builds the grid of one arm. `step_override` (rad) replaces the step of every
    /// revolute range axis, keeping its range; value lists are kept as they are.
    pub fn from_spec(
        spec: &[GridAxisSpec],
        kinds: &[JointKind],
        step_override: Option<f64>,
    ) -> Result<Self, GridError> {
        if let Some(s) = step_override {
            if !(s.is_finite() && s > 0.0) {
                return Err(GridError::BadStep(s));
            }
        }
        let axes: Vec<Vec<f64>> = spec
            .iter()
            .zip(kinds)
            .map(|(axis, kind)| match axis {
                GridAxisSpec::Values(v) => (v.len() as f64, Some(v.clone())),
                GridAxisSpec::Range { from, to, step } => {
                    let step = match (step_override, kind) {
                        (Some(s), JointKind::Revolute) => s,
                        _ => *step,
                    };
                    range_values(*from, *to, step)
                }
            })
            .enumerate()
            .map(|(joint, (count, values))| values.ok_or(GridError::TooManyValues { joint, count }))
            .collect::<Result<_, _>>()?;
        Self::from_axes(axes)
    }

    /// A grid from explicit per-joint values.
    pub fn from_axes(axes: Vec<Vec<f64>>) -> Result<Self, GridError> {
        let mut len: u64 = 1;
        for (joint, a) in axes.iter().enumerate() {
            if a.is_empty() {
                return Err(GridError::Empty { joint });
            }
            len = len
                .checked_mul(a.len() as u64)
                .filter(|l| *l <= MAX_CONFIGURATIONS)
                .ok_or_else(|| GridError::TooLarge {
                    count: axes.iter().map(|a| a.len() as f64).product(),
                })?;
        }
        Ok(JointGrid { axes, len })
    }

    pub fn axes(&self) -> &[Vec<f64>] {
        &self.axes
    }

    pub fn dof(&self) -> usize {
        self.axes.len()
    }

    /// Number of configurations.
    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Per-joint value indices of configuration `index` (last joint fastest).
    #[inline]
    pub fn digits(&self, mut index: u64, out: &mut [usize]) {
        for (d, a) in out.iter_mut().zip(&self.axes).rev() {
            let n = a.len() as u64;
            *d = (index % n) as usize;
            index /= n;
        }
    }

    /// Joint values of configuration `index`.
    #[inline]
    pub fn configuration(&self, mut index: u64, out: &mut [f64]) {
        for (q, a) in out.iter_mut().zip(&self.axes).rev() {
            let n = a.len() as u64;
            *q = a[(index % n) as usize];
            index /= n;
        }
    }
}

/// `from, from + step, ...` up to `to` inclusive, tolerant of rounding in degree
/// conversions (docs/REFERENCE-FACTS.md: values start at the lower limit and step up).
/// The value count, and the values unless they would exceed [`MAX_AXIS_VALUES`]
/// (checked before anything is allocated).
fn range_values(from: f64, to: f64, step: f64) -> (f64, Option<Vec<f64>>) {
    let count = ((to - from) / step + 1e-9).floor() + 1.0;
    if count.is_nan() || count > MAX_AXIS_VALUES as f64 {
        return (count, None);
    }
    let n = count as usize;
    (
        count,
        Some((0..n).map(|k| from + k as f64 * step).collect()),
    )
}

/// One arm's grid together with the arm and its filters.
#[derive(Debug, Clone)]
pub struct ArmGrid<'a> {
    pub arm: &'a SetupArm,
    pub grid: JointGrid,
}

/// Configurations per parallel work item; fixed so results never depend on threads.
const CHUNK: u64 = 4096;

impl<'a> ArmGrid<'a> {
    pub fn new(arm: &'a SetupArm, step_override: Option<f64>) -> Result<Self, GridError> {
        let kinds: Vec<JointKind> = arm.arm.robot.joints().iter().map(|j| j.kind).collect();
        let grid = JointGrid::from_spec(&arm.grid, &kinds, step_override)?;
        Ok(ArmGrid { arm, grid })
    }

    /// Visits configurations `range` in grid order with their forward kinematics. Sines
    /// and cosines are tabulated per grid value, and only the frames after the slowest
    /// joint that changed are recomputed, so most steps cost one or two links.
    pub fn walk(&self, range: std::ops::Range<u64>, mut visit: impl FnMut(u64, &[f64], &ArmState)) {
        let arm = &self.arm.arm;
        let chain = arm.robot.chain();
        let n = self.grid.dof();
        let trig: Vec<Vec<(f64, f64)>> = self
            .grid
            .axes()
            .iter()
            .map(|a| a.iter().map(|v| v.sin_cos()).collect())
            .collect();
        let mut state = arm.new_state();
        let mut digits = vec![0usize; n];
        let mut q = vec![0.0; n];
        let mut t = vec![(0.0, 1.0); n];
        let mut first_changed = 0;
        let mut index = range.start;
        if index < range.end {
            self.grid.digits(index, &mut digits);
        }
        while index < range.end {
            for j in first_changed..n {
                q[j] = self.grid.axes()[j][digits[j]];
                t[j] = trig[j][digits[j]];
            }
            chain.forward_from(first_changed, &arm.base, &q, &t, &mut state.chain);
            arm.update_points(&mut state);
            visit(index, &q, &state);
            // Odometer increment: the last joint fastest.
            index += 1;
            let mut j = n;
            while j > 0 {
                j -= 1;
                digits[j] += 1;
                if digits[j] < self.grid.axes()[j].len() {
                    break;
                }
                digits[j] = 0;
            }
            first_changed = j;
        }
    }

    /// Indices of the grid configurations whose end effector passes the arm's filters,
    /// in grid order.
    pub fn accepted(&self) -> Vec<u64> {
        let chunks = self.grid.len().div_ceil(CHUNK);
        let parts: Vec<Vec<u64>> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let mut kept = Vec::new();
                let end = ((c + 1) * CHUNK).min(self.grid.len());
                self.walk(c * CHUNK..end, |i, _, state| {
                    if self.arm.accepts(&state.end_effector()) {
                        kept.push(i);
                    }
                });
                kept
            })
            .collect();
        parts.concat()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_includes_the_upper_end_in_degrees() {
        let v = range_values(
            (-170f64).to_radians(),
            170f64.to_radians(),
            20f64.to_radians(),
        )
        .1
        .unwrap();
        assert_eq!(v.len(), 18);
        let v = range_values(
            (-120f64).to_radians(),
            120f64.to_radians(),
            40f64.to_radians(),
        )
        .1
        .unwrap();
        assert_eq!(v.len(), 7);
        assert!((v[6] - 120f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn a_tiny_step_is_refused_before_anything_is_allocated() {
        let spec = [GridAxisSpec::Range {
            from: -3.0,
            to: 3.0,
            step: 1e-11,
        }];
        let err = JointGrid::from_spec(&spec, &[JointKind::Revolute], None).unwrap_err();
        assert!(
            matches!(err, GridError::TooManyValues { joint: 0, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("joint 1"), "{err}");
        let big = vec![vec![0.0; 1 << 11]; 3];
        let err = JointGrid::from_axes(big).unwrap_err();
        assert!(matches!(err, GridError::TooLarge { .. }), "{err}");
    }

    #[test]
    fn configuration_order_is_lexicographic() {
        let g = JointGrid::from_axes(vec![vec![0.0, 1.0], vec![10.0, 11.0, 12.0]]).unwrap();
        assert_eq!(g.len(), 6);
        let mut q = [0.0; 2];
        g.configuration(4, &mut q);
        assert_eq!(q, [1.0, 11.0]);
        let mut d = [0; 2];
        g.digits(5, &mut d);
        assert_eq!(d, [1, 2]);
    }

    #[test]
    fn walk_matches_forward_kinematics_from_scratch() {
        let setup = crate::kinematics::Setup::embedded_default().unwrap();
        let arm = &setup.arms[1];
        let g = ArmGrid::new(arm, Some(50f64.to_radians())).unwrap();
        let mut fresh = arm.arm.new_state();
        let mut q = vec![0.0; 7];
        let mut seen = 0;
        g.walk(17..g.grid.len(), |i, walked_q, state| {
            g.grid.configuration(i, &mut q);
            assert_eq!(walked_q, &q[..]);
            arm.arm.forward(&q, &mut fresh);
            for (a, b) in state.points.iter().zip(&fresh.points) {
                assert!((a - b).norm() < 1e-12);
            }
            seen += 1;
        });
        assert_eq!(seen, g.grid.len() - 17);
    }

    #[test]
    fn empty_axis_is_an_error() {
        assert!(matches!(
            JointGrid::from_axes(vec![vec![1.0], vec![]]),
            Err(GridError::Empty { joint: 1 })
        ));
    }
}

/// Grid sizes of one arm before and after its end-effector filters.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ArmGridCount {
    pub arm: String,
    pub robot: String,
    /// Values per joint.
    pub values_per_joint: Vec<usize>,
    pub configurations: u64,
    pub accepted: u64,
}

/// The Cartesian product a brute-force labelling of one arm pair would face.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PairCount {
    pub first: String,
    pub second: String,
    pub brute_force_pairs: u128,
}

/// Grid sizes of a whole setup.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct GridSummary {
    pub arms: Vec<ArmGridCount>,
    pub pairs: Vec<PairCount>,
}

/// Counts every arm's grid before and after filtering, and the brute-force pair count
/// of every checked pair.
pub fn grid_summary(
    setup: &crate::kinematics::Setup,
    step_override: Option<f64>,
) -> Result<GridSummary, GridError> {
    let mut arms = Vec::with_capacity(setup.arms.len());
    for a in &setup.arms {
        let g = ArmGrid::new(a, step_override)?;
        arms.push(ArmGridCount {
            arm: a.arm.name.clone(),
            robot: a.arm.robot.name.clone(),
            values_per_joint: g.grid.axes().iter().map(Vec::len).collect(),
            configurations: g.grid.len(),
            accepted: g.accepted().len() as u64,
        });
    }
    let pairs = setup
        .pairs
        .iter()
        .map(|&(i, j)| PairCount {
            first: arms[i].arm.clone(),
            second: arms[j].arm.clone(),
            brute_force_pairs: arms[i].accepted as u128 * arms[j].accepted as u128,
        })
        .collect();
    Ok(GridSummary { arms, pairs })
}
