//! `tandem fit lpvds`: fit a certified-stable LPV dynamical system to demonstrations and
//! save it as a native model file.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Subcommand;
use tandem::lpvds::{
    fit, load_demonstrations, ComponentCount, Constraint, LpvDsFit, LpvDsParams, Order, Stage,
};
use tandem::model::{read_matrix, LpvDsModel, Model, ModelFile, ModelMeta};

use super::{GlobalArgs, Outcome};

#[derive(Debug, Subcommand)]
pub enum FitCommand {
    /// LPV dynamical system (first order, or second-order SESODS) from a directory of
    /// demonstration CSV files.
    Lpvds(LpvdsArgs),
}

#[derive(Debug, clap::Args)]
pub struct LpvdsArgs {
    /// Directory of demonstration `*.csv` files.
    pub demos: PathBuf,
    /// Output model file (`.tndm`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Order of the dynamical system.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub order: u8,
    /// Stability constraint (default: o1 for order 1, alternating shared P for order 2).
    #[arg(long, value_enum)]
    pub constraint: Option<ConstraintArg>,
    /// The given P for `--constraint p` (readMatrix text: one row per line).
    #[arg(long, value_name = "FILE")]
    pub p_file: Option<PathBuf>,
    /// Number of scheduling components: `auto` (BIC over 1..=6) or K.
    #[arg(long, default_value = "auto", value_name = "auto|K")]
    pub k: String,
    /// Stability margin eps (default 1e-3 for order 1, 1e-4 for order 2).
    #[arg(long, value_name = "E")]
    pub eps: Option<f64>,
    /// Seed of the GMM initialisation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fit even when no negative certificate results (the model is then reported, not saved).
    #[arg(long)]
    pub allow_unstable: bool,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConstraintArg {
    /// `A_k + A_k^T < -eps I` (first order).
    O1,
    /// `A_k^T P + P A_k < -eps I` with P estimated from the data (first order).
    Pqlf,
    /// `A_k^T P + P A_k < -eps I` with the P of `--p-file`.
    P,
    /// Shared P alternating with the A_k (second order).
    Alternating,
}

impl ConstraintArg {
    fn name(self) -> &'static str {
        match self {
            ConstraintArg::O1 => "o1",
            ConstraintArg::Pqlf => "pqlf",
            ConstraintArg::P => "p",
            ConstraintArg::Alternating => "alternating",
        }
    }
}

fn parse_k(text: &str) -> Result<ComponentCount> {
    if text.eq_ignore_ascii_case("auto") {
        return Ok(ComponentCount::Auto { min: 1, max: 6 });
    }
    match text.trim().parse::<usize>() {
        Ok(k) if k >= 1 => Ok(ComponentCount::Fixed(k)),
        _ => anyhow::bail!("--k: expected `auto` or a count >= 1, got `{text}`"),
    }
}

fn stage_name(s: Stage) -> String {
    match s {
        Stage::Loading => "loading demonstrations".into(),
        Stage::Smoothing => "smoothing (Savitzky-Golay)".into(),
        Stage::Gmm => "fitting the scheduling GMM".into(),
        Stage::PEstimation => "estimating P".into(),
        Stage::Sdp => "solving the stability SDP".into(),
        Stage::Alternation {
            iteration,
            objective,
        } => format!("alternation {iteration} (objective {objective:.4e})"),
        Stage::Certificate => "computing the certificate".into(),
        Stage::Reproduction => "reproducing the demonstrations".into(),
    }
}

/// A spinner on stderr showing the current stage, silent when quiet.
struct Spinner {
    bar: Option<indicatif::ProgressBar>,
}

impl Spinner {
    fn new(quiet: bool) -> Self {
        let bar = (!quiet).then(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                    .expect("valid template"),
            );
            b.enable_steady_tick(Duration::from_millis(120));
            b
        });
        Spinner { bar }
    }

    fn stage(&self, s: Stage) {
        if let Some(b) = &self.bar {
            b.set_message(stage_name(s));
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

pub fn run(cmd: FitCommand, global: &GlobalArgs) -> Result<Outcome> {
    let FitCommand::Lpvds(args) = cmd;
    let order = if args.order == 2 {
        Order::Second
    } else {
        Order::First
    };
    let base = match order {
        Order::First => LpvDsParams::first_order(),
        Order::Second => LpvDsParams::second_order(),
    };
    let constraint_arg = args.constraint.unwrap_or(match order {
        Order::First => ConstraintArg::O1,
        Order::Second => ConstraintArg::Alternating,
    });
    if args.p_file.is_some() != (constraint_arg == ConstraintArg::P) {
        anyhow::bail!("--p-file: required with --constraint p and only with it");
    }
    let constraint = match constraint_arg {
        ConstraintArg::O1 => Constraint::O1,
        ConstraintArg::Pqlf => Constraint::Pqlf,
        ConstraintArg::Alternating => Constraint::Alternating,
        ConstraintArg::P => {
            let path = args.p_file.as_deref().expect("checked above");
            let m = read_matrix(path).with_context(|| "--p-file".to_string())?;
            Constraint::GivenP(m.outer_iter().map(|r| r.to_vec()).collect())
        }
    };
    let mut params = base
        .constraint(constraint)
        .components(parse_k(&args.k)?)
        .seed(args.seed)
        .allow_unstable(args.allow_unstable);
    if let Some(e) = args.eps {
        params = params.eps(e);
    }
    params.check().context("fit lpvds: invalid parameters")?;

    let start = Instant::now();
    let mut spinner = Spinner::new(global.quiet || args.json);
    spinner.stage(Stage::Loading);
    tandem::model::ModelFile::check_output(&args.output, args.force)?;
    let demos = load_demonstrations(&args.demos)
        .with_context(|| format!("reading demonstrations {}", args.demos.display()))?;
    let result = fit(&demos, &params, |s| spinner.stage(s));
    spinner.finish();
    let fitted = result.with_context(|| format!("fitting {}", args.demos.display()))?;
    let seconds = start.elapsed().as_secs_f64();

    let model =
        LpvDsModel::try_from(&fitted.model).context("converting the fit to a runtime model")?;
    let certified = model.is_certified();
    let x0_all: Vec<Vec<f64>> = demos
        .iter()
        .filter_map(|d| d.position.rows().into_iter().next().map(|r| r.to_vec()))
        .collect();
    let dt = tandem::lpvds::metrics::median_interval(demos.iter().map(|d| &d.time[..]));
    let saved = certified;
    if saved {
        let meta = ModelMeta {
            training_seconds: seconds,
            ..ModelMeta::now()
        }
        .with_param("demos", args.demos.display())
        .with_param("order", args.order)
        .with_param("constraint", constraint_arg.name())
        .with_param("k", &args.k)
        .with_param("eps", params.eps)
        .with_param("seed", args.seed)
        .with_param("n_demonstrations", fitted.report.n_demonstrations)
        .with_param("x0_all", serde_json::to_string(&x0_all)?)
        .with_param("dt", dt);
        ModelFile::new(meta, Model::LpvDs(model))
            .save(&args.output, args.force)
            .context("saving the model")?;
    }
    if args.json || !global.quiet {
        print_summary(&args, &fitted, seconds, saved)?;
    }
    if !saved {
        if !args.json {
            eprintln!(
                "error: stability certificate {:.3e} is not negative: {} not written",
                fitted.model.certificate(),
                args.output.display()
            );
        }
        return Ok(Outcome::GateFailed);
    }
    Ok(Outcome::Success)
}

fn print_summary(args: &LpvdsArgs, f: &LpvDsFit, seconds: f64, saved: bool) -> Result<()> {
    let m = &f.model;
    let r = &f.report;
    let metrics = r.metrics.as_ref();
    if args.json {
        let v = serde_json::json!({
            "path": saved.then_some(&args.output),
            "saved": saved,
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
            "seconds": seconds,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4e}"));
    outln!(
        "LPV-DS order {}, {:?}: K = {}, certificate {:.3e} ({}), eps {:.1e}, RMSE {}, e_dot {}, DTW {}, all converged: {}; {} demonstrations, {} samples in {:.2} s{}",
        m.order().as_usize(),
        m.constraint(),
        m.n_components(),
        m.certificate(),
        if m.certificate() < 0.0 { "certified" } else { "NOT certified" },
        m.eps(),
        fmt(metrics.map(|x| x.rmse)),
        fmt(metrics.map(|x| x.e_dot)),
        fmt(metrics.map(|x| x.dtw_mean)),
        metrics.map_or("-".to_string(), |x| x.all_converged.to_string()),
        r.n_demonstrations,
        r.n_samples,
        seconds,
        if saved {
            format!(" -> {}", args.output.display())
        } else {
            String::new()
        }
    );
    Ok(())
}
