//! The sampling drivers: every arm pair of a setup sampled (on the grid or at random)
//! into one dataset directory per pair, written atomically, and the check that a grid
//! dataset on disk is the one these inputs would write.

use std::path::{Path, PathBuf};

use super::super::output::create_dataset_dir;
use super::error::DatasetError;
use super::meta::{Sampling, ScaMeta};
use super::read::ScaDataset;
use super::write::ScaWriter;
use crate::kinematics::collision::PackagePaths;
use crate::kinematics::{JointKind, Setup};
use crate::sca::{
    GridSampleParams, MeshLabeler, PreparedPair, SampleError, SampleSummary, Shard, Truth,
};

fn grid_values(prep: &PreparedPair<'_>) -> [Vec<Vec<f64>>; 2] {
    prep.grids.each_ref().map(|g| {
        g.grid
            .axes()
            .iter()
            .zip(g.arm.arm.robot.joints())
            .map(|(axis, j)| match j.kind {
                JointKind::Revolute => axis.iter().map(|v| v.to_degrees()).collect(),
                JointKind::Prismatic => axis.clone(),
            })
            .collect()
    })
}

/// What `meta.json` records of a grid sampling run.
fn grid_sampling(params: &GridSampleParams, prep: &PreparedPair<'_>) -> Sampling {
    Sampling::Grid {
        step_deg: params.step.map(f64::to_degrees),
        grids: grid_values(prep),
        subsample: params.subsample.into(),
        seed: params.seed,
        rows: params.rows,
    }
}

/// Sub-directory name of an arm pair when a setup has several.
pub fn pair_dir_name(setup: &Setup, pair: usize) -> String {
    let (i, j) = setup.pairs[pair];
    format!("{}-{}", setup.arms[i].arm.name, setup.arms[j].arm.name)
}

/// Where each arm pair's dataset goes under `root`: the root itself for a single pair,
/// `root/<first>-<second>` otherwise.
fn pair_path(setup: &Setup, pair: usize, root: &Path) -> PathBuf {
    if setup.pairs.len() == 1 {
        root.to_path_buf()
    } else {
        root.join(pair_dir_name(setup, pair))
    }
}

/// One arm pair's result of [`sample_grid_to_dir`] / [`sample_random_to_dir`].
#[derive(Debug, Clone)]
pub struct WrittenDataset {
    pub path: PathBuf,
    pub summary: SampleSummary,
}

/// Samples every arm pair of `setup` on the grid and writes one dataset per pair under
/// `dest` (see [`pair_path`]), atomically. `truth` picks the labels' distance (mesh:
/// `package://` names through `packages`; joints are then always kept, so every row's
/// configurations can be checked against the geometry). `progress(pair, done, total)`.
#[allow(clippy::too_many_arguments)]
pub fn sample_grid_to_dir(
    setup: &Setup,
    params: &GridSampleParams,
    truth: Truth,
    packages: &PackagePaths,
    dest: &Path,
    force: bool,
    progress: &mut dyn FnMut(usize, u64, u64),
) -> Result<Vec<WrittenDataset>, DatasetError> {
    params
        .check()
        .map_err(|e| DatasetError::Usage(e.to_string()))?;
    let mut params = params.clone();
    params.keep_joints |= truth == Truth::Mesh;
    let params = &params;
    let out = create_dataset_dir(dest, force)?;
    let mut written = Vec::new();
    for pair in 0..setup.pairs.len() {
        let mut prep = PreparedPair::new(setup, pair, params.step, params.keep_joints, params.rows)
            .map_err(|e| DatasetError::Usage(e.to_string()))?;
        let mut meta = ScaMeta::new(
            setup,
            pair,
            grid_sampling(params, &prep),
            params.keep_joints,
        );
        if truth == Truth::Mesh {
            let labeler = MeshLabeler::new(setup, pair, packages)
                .map_err(|e| DatasetError::Usage(e.to_string()))?;
            meta.truth = labeler.truth();
            prep = prep.with_mesh(labeler);
        }
        let dir = pair_path(setup, pair, out.path());
        let mut writer = ScaWriter::create(&dir, &meta)?;
        let summary = prep
            .sample_grid(params, &mut writer, &mut |d, t| progress(pair, d, t))
            .map_err(sample_error)?;
        if meta.has_equivalents {
            writer.write_equivalents(&prep)?;
        }
        writer.finish(&meta.with_summary(&summary, params.shard))?;
        written.push(WrittenDataset {
            path: pair_path(setup, pair, dest),
            summary,
        });
    }
    out.commit()?;
    Ok(written)
}

/// Samples `count` random configuration pairs per arm pair (off the grid), or a shard's
/// part of them, and writes the kept ones, with joint values, like [`sample_grid_to_dir`].
/// `truth` picks the labels' distance (mesh: `package://` names through `packages`).
#[allow(clippy::too_many_arguments)]
pub fn sample_random_to_dir(
    setup: &Setup,
    count: u64,
    seed: u64,
    shard: Option<Shard>,
    truth: Truth,
    packages: &PackagePaths,
    dest: &Path,
    force: bool,
    progress: &mut dyn FnMut(usize, u64, u64),
) -> Result<Vec<WrittenDataset>, DatasetError> {
    if count == 0 {
        return Err(DatasetError::Usage(
            "--random: expected at least 1 pair".into(),
        ));
    }
    let out = create_dataset_dir(dest, force)?;
    let mut written = Vec::new();
    for pair in 0..setup.pairs.len() {
        let sampling = Sampling::Random {
            drawn: count,
            drawn_passing_filters: 0,
            seed,
        };
        let mesh = match truth {
            Truth::Spheres => None,
            Truth::Mesh => Some(
                MeshLabeler::new(setup, pair, packages)
                    .map_err(|e| DatasetError::Usage(e.to_string()))?,
            ),
        };
        let mut meta = ScaMeta::new(setup, pair, sampling, true);
        if let Some(m) = &mesh {
            meta.truth = m.truth();
        }
        let dir = pair_path(setup, pair, out.path());
        let mut writer = ScaWriter::create(&dir, &meta)?;
        let summary = crate::sca::sample_random(
            setup,
            pair,
            count,
            seed,
            shard,
            mesh.as_ref(),
            &mut writer,
            &mut |d, t| progress(pair, d, t),
        )
        .map_err(sample_error)?;
        let mut meta = meta.with_summary(&summary, shard);
        meta.sampling = Sampling::Random {
            drawn: count,
            drawn_passing_filters: summary.drawn_passing_filters.unwrap_or(0),
            seed,
        };
        writer.finish(&meta)?;
        written.push(WrittenDataset {
            path: pair_path(setup, pair, dest),
            summary,
        });
    }
    out.commit()?;
    Ok(written)
}

/// True when `dest` holds the dataset [`sample_grid_to_dir`] would write for these
/// inputs (same setup and robot texts, same sampling parameters), so it can be skipped.
pub fn grid_dataset_is_current(setup: &Setup, params: &GridSampleParams, dest: &Path) -> bool {
    (0..setup.pairs.len()).all(|pair| {
        let Ok(ds) = ScaDataset::open(&pair_path(setup, pair, dest)) else {
            return false;
        };
        let Ok(prep) = PreparedPair::new(setup, pair, params.step, params.keep_joints, params.rows)
        else {
            return false;
        };
        let mut want = ScaMeta::new(
            setup,
            pair,
            grid_sampling(params, &prep),
            params.keep_joints,
        );
        want.shard = params.shard;
        let mut have = ds.meta.clone();
        have.counts = want.counts.clone();
        have.rows = 0;
        have.checksums = None;
        have.tool_version = want.tool_version.clone();
        ds.meta.derived_from.is_empty() && have == want
    })
}

fn sample_error(e: SampleError) -> DatasetError {
    match e {
        SampleError::Sink(m) => DatasetError::Write(m),
        other => DatasetError::Usage(other.to_string()),
    }
}
