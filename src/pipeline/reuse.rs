//! Taking an earlier model's fit instead of fitting again (`train svm` / `train gmm
//! --reuse-fit`, `tandem run --from-models`). A model is taken only when its metadata
//! proves it is the fit the job would make: the same training data (by hash), every
//! parameter that decides the deterministic fit, and the same [`STAGE_OUTPUTS_VERSION`]
//! (bumped whenever a job writes something else for the same inputs). Otherwise the job
//! fits, and says why.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::meta::model_meta;
use super::stamp::STAGE_OUTPUTS_VERSION;
use super::train::FitChoice;
use super::{
    Context, Job, JobOutput, PipelineError, TrainBoundaryJob, TrainBoundaryOutput,
    TrainWorkspaceJob, TrainWorkspaceOutput, WorkspaceFitOutcome,
};
use crate::dataset::LoadedPoints;
use crate::model::{Model, ModelFile, ModelKind, ModelMeta};

/// The metadata key of [`STAGE_OUTPUTS_VERSION`], a fit parameter of every trained model.
pub const OUTPUTS_VERSION_KEY: &str = "stage_outputs_version";

/// The metadata key naming the model whose fit was taken (`PATH (sha256:...)`).
pub const REUSED_FIT_KEY: &str = "reused_fit";

/// The fit parameter recording this tandem's [`STAGE_OUTPUTS_VERSION`].
pub(super) fn outputs_version() -> (&'static str, String) {
    (OUTPUTS_VERSION_KEY, STAGE_OUTPUTS_VERSION.to_string())
}

/// An earlier model whose fit is this job's.
pub(super) struct SameFit {
    pub file: ModelFile,
    /// `PATH (sha256:...)`, as [`REUSED_FIT_KEY`] records it.
    pub provenance: String,
}

/// Reads the model at `path` (which must be of `kind`; `flag` names where it was given,
/// for errors) and checks that it is the fit of data `dataset_hash` with `params`
/// (the [`outputs_version`] among them) and without any of the `absent` keys. `Ok(Err)`
/// is the sentence saying why not; an unreadable or invalid file is an error.
pub(super) fn same_fit(
    flag: &str,
    path: &Path,
    kind: ModelKind,
    dataset_hash: &str,
    params: &[(&str, String)],
    absent: &[&str],
) -> Result<Result<SameFit, String>, PipelineError> {
    // The errors name the file.
    let bytes = std::fs::read(path)
        .map_err(PipelineError::io(path))
        .context(flag)?;
    let file = ModelFile::from_bytes_kind(&bytes, path, kind).context(flag)?;
    let same = file.meta.same_fit(dataset_hash, params).and_then(|()| {
        match absent
            .iter()
            .find_map(|k| file.meta.param(k).map(|v| (k, v)))
        {
            Some((k, v)) => Err(format!("it records {k} {v}, this fit none")),
            None => Ok(()),
        }
    });
    Ok(match same {
        Ok(()) => Ok(SameFit {
            provenance: format!(
                "{} (sha256:{})",
                path.display(),
                crate::dataset::sca::sha256_hex(&bytes)
            ),
            file,
        }),
        Err(why) => Err(format!(
            "not reusing {}: a different fit ({why})",
            path.display()
        )),
    })
}

/// How a training stage's model came to be, as the run records it: `trained` (with why
/// a given model was not reused, when the stage ran) or `reused from PATH (sha256:...)`,
/// as its model's metadata says; none for other stages and for a DS not saved.
pub(super) fn fit_note(job: &Job, output: Option<&JobOutput>) -> Option<String> {
    let not_reused = match output {
        Some(JobOutput::TrainBoundary(t)) => t.not_reused.as_ref(),
        Some(JobOutput::TrainWorkspace(t)) => match &t.fit {
            WorkspaceFitOutcome::Fitted { not_reused, .. } => not_reused.as_ref(),
            WorkspaceFitOutcome::Reused(_) => None,
        },
        _ => None,
    };
    let model = match job {
        Job::TrainBoundary(j) => &j.output,
        Job::TrainWorkspace(j) => &j.output,
        Job::FitDs(j) => &j.output,
        _ => return None,
    };
    let file = ModelFile::load(model).ok()?;
    Some(match (file.meta.param(REUSED_FIT_KEY), not_reused) {
        (Some(from), _) => format!("reused from {from}"),
        (None, Some(why)) => format!("trained; {why}"),
        (None, None) => "trained".into(),
    })
}

/// The models of a `--from-models` directory a run takes (when they are its fits): per
/// arm pair `boundary<suffix>.tndm`, per arm `workspace-<arm>.tndm`. Each file present
/// must be a valid model of its kind (checked before any stage runs); a missing file
/// is trained as usual, but a directory holding none of them is refused.
#[derive(Debug, Clone)]
pub(super) struct FromModels {
    dir: PathBuf,
}

impl FromModels {
    pub fn open(
        dir: &Path,
        boundaries: &[String],
        arms: &[String],
    ) -> Result<FromModels, PipelineError> {
        if !dir.is_dir() {
            return Err(PipelineError::invalid(format!(
                "--from-models {}: not a directory",
                dir.display()
            )));
        }
        let from = FromModels {
            dir: dir.to_path_buf(),
        };
        let mut found = 0;
        let expected = boundaries
            .iter()
            .map(|s| (format!("boundary{s}.tndm"), ModelKind::Boundary))
            .chain(
                arms.iter()
                    .map(|a| (format!("workspace-{a}.tndm"), ModelKind::WorkspaceGmm)),
            );
        let mut names = Vec::new();
        for (name, kind) in expected {
            if let Some(path) = from.model(&name) {
                // The error names the file.
                ModelFile::load_kind(&path, kind).context("--from-models")?;
                found += 1;
            }
            names.push(name);
        }
        if found == 0 {
            return Err(PipelineError::invalid(format!(
                "--from-models {}: holds none of {}",
                dir.display(),
                names.join(", ")
            )));
        }
        Ok(from)
    }

    /// `DIR/name` when it exists.
    pub fn model(&self, name: &str) -> Option<PathBuf> {
        let p = self.dir.join(name);
        p.exists().then_some(p)
    }
}

impl TrainBoundaryJob {
    /// Writes `same`'s boundary as this data's model: the earlier metadata (its data
    /// hash, parameters and training report) naming this data and the model reused.
    pub(super) fn reuse(
        &self,
        t0: Instant,
        n_points: usize,
        same: SameFit,
        path: &Path,
    ) -> Result<TrainBoundaryOutput, PipelineError> {
        let SameFit { file, provenance } = same;
        let Model::Boundary(boundary) = &file.model else {
            return Err(PipelineError::invalid(format!(
                "--reuse-fit {}: not a boundary",
                path.display()
            )));
        };
        let n_basis = boundary.basis_count();
        let earlier = &file.meta;
        let mut meta = model_meta(t0);
        meta.dataset_hash = earlier.dataset_hash.clone();
        for (key, value) in &earlier.params {
            meta = match key.as_str() {
                "data" => meta.with_param(key, self.data_names()),
                REUSED_FIT_KEY => meta,
                _ => meta.with_param(key, value),
            };
        }
        let meta = meta.with_param(REUSED_FIT_KEY, &provenance);
        let out = TrainBoundaryOutput {
            path: self.output.clone(),
            n_points,
            c: parsed(earlier, "c").unwrap_or(self.c),
            sigma: parsed(earlier, "sigma").unwrap_or(self.sigma),
            gamma_offset: self.gamma_offset,
            n_basis,
            iterations: parsed(earlier, "iterations"),
            converged: parsed(earlier, "converged"),
            final_violation: parsed(earlier, "final_violation"),
            seconds: 0.0,
            profile: None,
            cv: None,
            tune: None,
            reused_fit: Some(path.to_path_buf()),
            not_reused: None,
        };
        ModelFile::new(meta, file.model).save(&self.output, self.force)?;
        Ok(TrainBoundaryOutput {
            seconds: t0.elapsed().as_secs_f64(),
            ..out
        })
    }
}

/// Metadata value `key` parsed, when present and well-formed.
fn parsed<T: std::str::FromStr>(meta: &ModelMeta, key: &str) -> Option<T> {
    meta.param(key).and_then(|v| v.parse().ok())
}

impl TrainWorkspaceJob {
    /// Writes `same`'s mixture, selection and threshold as this data's model: the
    /// parameters that decide the fit are equal and the points bit-identical, so a refit
    /// would give the same mixture. The metadata names this data and records the reuse.
    pub(super) fn reuse(
        &self,
        t0: Instant,
        loaded: &LoadedPoints,
        same: SameFit,
        fit_params: &[(&str, String)],
        path: &Path,
    ) -> Result<TrainWorkspaceOutput, PipelineError> {
        let SameFit { file, provenance } = same;
        let copied = |key: &str| {
            file.meta.param(key).map(str::to_owned).ok_or_else(|| {
                PipelineError::invalid(format!(
                    "--reuse-fit {}: it records no {key}",
                    path.display()
                ))
            })
        };
        let choice = FitChoice {
            selected_k: copied("selected_k")?,
            threshold_pdf: copied("threshold_pdf")?,
            threshold_log_pdf: copied("threshold_log_pdf")?,
            selection: copied("selection")?,
        };
        let meta = self
            .meta(loaded, fit_params, &choice, t0)
            .with_param(REUSED_FIT_KEY, provenance);
        let selected_k = choice.selected_k.parse::<usize>().map_err(|_| {
            PipelineError::invalid(format!(
                "--reuse-fit {}: selected_k `{}` is not a count",
                path.display(),
                choice.selected_k
            ))
        })?;
        ModelFile::new(meta, file.model).save(&self.output, self.force)?;
        Ok(TrainWorkspaceOutput {
            path: self.output.clone(),
            n_points: loaded.points.nrows(),
            criterion: self.criterion,
            selected_k,
            fit: WorkspaceFitOutcome::Reused(path.to_path_buf()),
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}
