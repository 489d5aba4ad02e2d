//! The closed loop judged by the arms' collision geometry (`verify sca --truth mesh`):
//! at every cycle the exact distance between each arm pair's collision pieces, the
//! closest approach of a run with its links and the sphere distance at that moment, and
//! contact when the meshes come within the setup's safety distance.

use serde::Serialize;

use crate::kinematics::collision::PackagePaths;
use crate::kinematics::{ArmState, Setup};
use crate::sca::{MeshLabeler, MeshScratch, MeshTruthError};

/// Exact distances for every arm pair of a setup.
#[derive(Clone)]
pub struct MeshJudge {
    pairs: Vec<(usize, usize)>,
    labelers: Vec<MeshLabeler>,
    safety: f64,
}

/// What the meshes did in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshRunMetrics {
    /// Smallest distance between the collision pieces of two arms, m (0: contact).
    pub min_distance: f64,
    pub min_distance_time: f64,
    /// The arm pair (index into the setup's pairs) and its links at that moment.
    pub pair: usize,
    pub links: [String; 2],
    /// The smallest sphere surface distance of that pair at that moment, m.
    pub sphere_distance: f64,
    /// The meshes came within the safety distance.
    pub contact: bool,
    pub first_contact_time: Option<f64>,
}

/// Per-run state of a [`MeshJudge`]: the closest approach so far.
pub struct MeshWatch<'j> {
    judge: &'j MeshJudge,
    scratch: MeshScratch,
    pub metrics: MeshRunMetrics,
}

impl MeshJudge {
    pub fn new(setup: &Setup, packages: &PackagePaths) -> Result<Self, MeshTruthError> {
        let labelers = (0..setup.pairs.len())
            .map(|k| MeshLabeler::new(setup, k, packages))
            .collect::<Result<Vec<_>, _>>()?;
        let safety = labelers.first().map_or(0.0, |l| l.spec().safety);
        Ok(MeshJudge {
            pairs: setup.pairs.clone(),
            labelers,
            safety,
        })
    }

    pub fn safety(&self) -> f64 {
        self.safety
    }

    pub fn watch(&self) -> MeshWatch<'_> {
        MeshWatch {
            judge: self,
            scratch: MeshScratch::default(),
            metrics: MeshRunMetrics {
                min_distance: f64::INFINITY,
                min_distance_time: 0.0,
                pair: 0,
                links: [String::new(), String::new()],
                sphere_distance: f64::INFINITY,
                contact: false,
                first_contact_time: None,
            },
        }
    }
}

impl MeshWatch<'_> {
    /// Looks at the arms' states at time `t`. Only pairs closer than the closest
    /// approach so far are measured exactly (the rest stop at the bounding spheres).
    pub fn observe(&mut self, t: f64, states: &[ArmState], sphere_distance: impl Fn(usize) -> f64) {
        let m = &mut self.metrics;
        for (k, (&(i, j), l)) in self
            .judge
            .pairs
            .iter()
            .zip(&self.judge.labelers)
            .enumerate()
        {
            // Before contact only a closer approach matters; at contact, its first time.
            let cutoff = if m.contact {
                m.min_distance
            } else {
                m.min_distance.max(self.judge.safety)
            };
            let Some(c) = l.closest_within(&states[i], &states[j], cutoff, &mut self.scratch)
            else {
                continue;
            };
            if c.distance < m.min_distance {
                let [a, b] = l.shapes();
                m.min_distance = c.distance;
                m.min_distance_time = t;
                m.pair = k;
                m.links = [
                    a.link_name(c.links[0]).into(),
                    b.link_name(c.links[1]).into(),
                ];
                m.sphere_distance = sphere_distance(k);
            }
            if c.distance <= self.judge.safety && !m.contact {
                m.contact = true;
                m.first_contact_time = Some(t);
            }
        }
    }
}
