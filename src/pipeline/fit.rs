//! The demonstration DS job: a certified-stable LPV dynamical system (first order, or
//! the second-order SESODS form) fitted to a directory of demonstration CSV files.

use std::path::PathBuf;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::meta::model_meta;
use super::{invalid, CommandLine, Context, PipelineError, Progress};
use crate::learn::{Checked, Fit, Params};
use crate::lpvds::{
    load_demonstrations, ComponentCount, Constraint, LpvDsFit, LpvDsParams, Order, Stage,
};
use crate::model::{read_matrix, LpvDsModel, Model, ModelFile};

/// The stability constraint of the fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DsConstraint {
    /// `A_k + A_k^T < -eps I` (first order).
    O1,
    /// `A_k^T P + P A_k < -eps I` with P learned from the data (first order).
    Pqlf,
    /// `A_k^T P + P A_k < -eps I` with a given P.
    P,
    /// Shared P alternating with the A_k (second order).
    Alternating,
}

impl DsConstraint {
    pub fn name(self) -> &'static str {
        match self {
            DsConstraint::O1 => "o1",
            DsConstraint::Pqlf => "pqlf",
            DsConstraint::P => "p",
            DsConstraint::Alternating => "alternating",
        }
    }
}

/// `tandem fit lpvds`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitDsJob {
    /// Directory of demonstration `*.csv` files.
    pub demos: PathBuf,
    pub output: PathBuf,
    /// 1 or 2.
    pub order: u8,
    /// Default: pqlf for order 1, alternating for order 2.
    pub constraint: Option<DsConstraint>,
    /// The given P for [`DsConstraint::P`] (readMatrix text).
    pub p_file: Option<PathBuf>,
    /// `auto` (BIC over 1..=6) or K.
    pub k: String,
    pub eps: Option<f64>,
    pub seed: u64,
    /// Fit even when no negative certificate results (the model is then not saved).
    pub allow_unstable: bool,
    pub force: bool,
}

/// What a DS fit made. A fit without a negative certificate is reported, not saved.
#[derive(Debug, Clone)]
pub struct FitDsOutput {
    pub fit: LpvDsFit,
    pub saved: bool,
    pub path: PathBuf,
    pub seconds: f64,
}

impl FitDsOutput {
    /// The fit's summary as `tandem fit lpvds --json` prints it.
    pub fn summary_json(&self) -> serde_json::Value {
        let (m, r) = (&self.fit.model, &self.fit.report);
        let metrics = r.metrics.as_ref();
        serde_json::json!({
            "path": self.saved.then_some(&self.path),
            "saved": self.saved,
            "order": m.order().as_usize(),
            "constraint": format!("{:?}", m.constraint()),
            "k": m.n_components(),
            "eps": m.eps(),
            "certificate": m.certificate(),
            "component_certificates": m.component_certificates(),
            "objective": r.objective,
            "alternations": r.alternations,
            "rmse": metrics.map(|x| x.rmse),
            "e_dot": metrics.map(|x| x.e_dot),
            "dtw_mean": metrics.map(|x| x.dtw_mean),
            "all_converged": metrics.map(|x| x.all_converged),
            "n_demonstrations": r.n_demonstrations,
            "n_samples": r.n_samples,
            "seconds": self.seconds,
        })
    }
}

impl FitDsJob {
    /// A first-order fit of `demos` with K chosen by BIC.
    pub fn new(demos: impl Into<PathBuf>, output: impl Into<PathBuf>) -> Self {
        FitDsJob {
            demos: demos.into(),
            output: output.into(),
            order: 1,
            constraint: None,
            p_file: None,
            k: "auto".into(),
            eps: None,
            seed: 0,
            allow_unstable: false,
            force: false,
        }
    }

    fn order(&self) -> Order {
        if self.order == 2 {
            Order::Second
        } else {
            Order::First
        }
    }

    fn constraint(&self) -> DsConstraint {
        self.constraint.unwrap_or(match self.order() {
            Order::First => DsConstraint::Pqlf,
            Order::Second => DsConstraint::Alternating,
        })
    }

    fn components(&self) -> Result<ComponentCount, PipelineError> {
        if self.k.eq_ignore_ascii_case("auto") {
            return Ok(ComponentCount::Auto { min: 1, max: 6 });
        }
        match self.k.trim().parse::<usize>() {
            Ok(k) if k >= 1 => Ok(ComponentCount::Fixed(k)),
            _ => invalid!("--k: expected `auto` or a count >= 1, got `{}`", self.k),
        }
    }

    /// The learner's parameters, checked (reads the `p_file`).
    pub fn params(&self) -> Result<Checked<LpvDsParams>, PipelineError> {
        if !(1..=2).contains(&self.order) {
            invalid!("--order: expected 1 or 2, got {}", self.order);
        }
        let base = match self.order() {
            Order::First => LpvDsParams::first_order(),
            Order::Second => LpvDsParams::second_order(),
        };
        let kind = self.constraint();
        if self.p_file.is_some() != (kind == DsConstraint::P) {
            invalid!("--p-file: required with --constraint p and only with it");
        }
        let constraint = match kind {
            DsConstraint::O1 => Constraint::O1,
            DsConstraint::Pqlf => Constraint::Pqlf,
            DsConstraint::Alternating => Constraint::Alternating,
            DsConstraint::P => {
                let path = self.p_file.as_deref().expect("checked above");
                let m = read_matrix(path).context("--p-file")?;
                Constraint::GivenP(m.outer_iter().map(|r| r.to_vec()).collect())
            }
        };
        let mut params = base
            .constraint(constraint)
            .components(self.components()?)
            .seed(self.seed)
            .allow_unstable(self.allow_unstable);
        if let Some(e) = self.eps {
            params = params.eps(e);
        }
        params.check().context("fit lpvds: invalid parameters")
    }

    pub fn check(&self) -> Result<(), PipelineError> {
        self.params().map(|_| ())
    }

    pub fn run(&self, progress: &mut dyn Progress) -> Result<FitDsOutput, PipelineError> {
        let params = self.params()?;
        let start = Instant::now();
        progress.message(&Stage::Loading.to_string());
        ModelFile::check_output(&self.output, self.force)?;
        let demos = load_demonstrations(&self.demos)
            .with_context(|| format!("reading demonstrations {}", self.demos.display()));
        let demos = match demos {
            Ok(d) => d,
            Err(e) => {
                progress.finish();
                return Err(e);
            }
        };
        let fitted = params
            .fit(&demos[..], progress)
            .with_context(|| format!("fitting {}", self.demos.display()))?;
        let seconds = start.elapsed().as_secs_f64();

        let model =
            LpvDsModel::try_from(&fitted.model).context("converting the fit to a runtime model")?;
        let saved = model.is_certified();
        if saved {
            let x0_all: Vec<Vec<f64>> = demos
                .iter()
                .filter_map(|d| d.position.rows().into_iter().next().map(|r| r.to_vec()))
                .collect();
            let dt = crate::lpvds::metrics::median_interval(demos.iter().map(|d| &d.time[..]));
            let meta = model_meta(start)
                .with_param("demos", self.demos.display())
                .with_param("order", self.order)
                .with_param("constraint", self.constraint().name())
                .with_param("k", &self.k)
                .with_param("eps", params.eps)
                .with_param("seed", self.seed)
                .with_param("n_demonstrations", fitted.report.n_demonstrations)
                .with_param("x0_all", serde_json::to_string(&x0_all)?)
                .with_param("dt", dt);
            ModelFile::new(meta, Model::LpvDs(model))
                .save(&self.output, self.force)
                .context("saving the model")?;
        }
        Ok(FitDsOutput {
            fit: fitted,
            saved,
            path: self.output.clone(),
            seconds,
        })
    }

    pub fn command(&self) -> CommandLine {
        CommandLine::new(&["fit", "lpvds"])
            .path(&self.demos)
            .opt_some("--order", (self.order != 1).then_some(self.order))
            .opt_some("--constraint", self.constraint.map(DsConstraint::name))
            .opt_path_some("--p-file", self.p_file.as_deref())
            .opt_some("--k", (self.k != "auto").then_some(&self.k))
            .opt_some("--eps", self.eps)
            .opt("--seed", self.seed)
            .flag("--allow-unstable", self.allow_unstable)
            .opt_path("-o", &self.output)
            .flag("--force", self.force)
    }
}
