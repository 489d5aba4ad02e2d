//! Dataset jobs: the stratified train/test split and the stratified subsample of an SCA
//! dataset (rows with equal features always stay together).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{CommandLine, PipelineError, Progress};
use crate::dataset::{self, ScaDataset};

/// `tandem dataset split`: `PREFIX-train` and `PREFIX-test`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitJob {
    pub dataset: PathBuf,
    pub test_fraction: f64,
    pub seed: u64,
    /// Writes `PREFIX-train` and `PREFIX-test`.
    pub prefix: PathBuf,
    pub force: bool,
}

/// What a split wrote.
#[derive(Debug, Clone)]
pub struct SplitOutput {
    /// The train and the test half.
    pub halves: [PathBuf; 2],
    /// A half the split left empty (a tiny dataset or an extreme fraction).
    pub warnings: Vec<String>,
}

impl SplitJob {
    /// The two halves a split of `prefix` writes.
    pub fn halves(prefix: &std::path::Path) -> [PathBuf; 2] {
        let p = prefix.display();
        [
            PathBuf::from(format!("{p}-train")),
            PathBuf::from(format!("{p}-test")),
        ]
    }

    /// The fraction is checked by [`dataset::split`].
    pub fn check(&self) -> Result<(), PipelineError> {
        Ok(())
    }

    pub fn run(&self, _progress: &mut dyn Progress) -> Result<SplitOutput, PipelineError> {
        self.check()?;
        let ds = ScaDataset::open(&self.dataset)?;
        let halves = dataset::split(&ds, self.test_fraction, self.seed, &self.prefix, self.force)?;
        let mut warnings = Vec::new();
        for half in &halves {
            let rows = ScaDataset::open(half)?.meta.rows;
            if rows == 0 {
                warnings.push(format!(
                    "{}: the split left this half empty ({} rows in all, test fraction {})",
                    half.display(),
                    ds.meta.rows,
                    self.test_fraction
                ));
            }
        }
        Ok(SplitOutput { halves, warnings })
    }

    pub fn command(&self) -> CommandLine {
        CommandLine::new(&["dataset", "split"])
            .path(&self.dataset)
            .opt("--test-fraction", self.test_fraction)
            .opt("--seed", self.seed)
            .opt_path("-o", &self.prefix)
            .flag("--force", self.force)
    }
}

/// `tandem dataset subsample`: a stratified subsample of `n` rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubsampleJob {
    pub dataset: PathBuf,
    pub n: u64,
    pub seed: u64,
    pub output: PathBuf,
    pub force: bool,
}

impl SubsampleJob {
    /// `n` is checked against the dataset by [`dataset::subsample`].
    pub fn check(&self) -> Result<(), PipelineError> {
        Ok(())
    }

    pub fn run(&self, _progress: &mut dyn Progress) -> Result<PathBuf, PipelineError> {
        self.check()?;
        let ds = ScaDataset::open(&self.dataset)?;
        Ok(dataset::subsample(
            &ds,
            self.n,
            self.seed,
            &self.output,
            self.force,
        )?)
    }

    pub fn command(&self) -> CommandLine {
        CommandLine::new(&["dataset", "subsample"])
            .path(&self.dataset)
            .opt("-n", self.n)
            .opt("--seed", self.seed)
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
    }
}
