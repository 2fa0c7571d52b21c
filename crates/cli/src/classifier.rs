//! `socialteach classifier fit|predict`: train the learning core's classifiers on a CSV.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use socialteach_learn::falkon::Precision;
use socialteach_learn::svm::ClassWeight;
use socialteach_learn::table;

use crate::Failure;

#[derive(Subcommand)]
pub enum ClassifierCmd {
    /// Train a binary classifier on a CSV (features..., label) and write a model file.
    Fit(FitArgs),
    /// Print `label,decision,probability` for every row of a CSV.
    Predict(PredictArgs),
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Method {
    Svm,
    Falkon,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum PrecisionArg {
    F32,
    F64,
}

#[derive(Args)]
pub struct FitArgs {
    #[arg(long, value_enum)]
    method: Method,
    /// Training CSV: one sample per row, label (0/1 or -1/1) in the last column.
    #[arg(long)]
    data: PathBuf,
    /// Model file to write.
    #[arg(long)]
    out: PathBuf,
    /// SVM penalty.
    #[arg(long)]
    c: Option<f64>,
    /// RBF width in scikit-learn's convention, exp(-gamma |x-y|^2). Default: scikit-learn's
    /// "scale", 1 / (n_features * var(X)).
    #[arg(long)]
    gamma: Option<f64>,
    /// Grid search for the SVM, e.g. `C=3:10:40,gamma=1:10:40` (LO:HI:N, evenly spaced).
    #[arg(long)]
    grid: Option<String>,
    /// Cross-validation folds (stratified, unshuffled as scikit-learn's StratifiedKFold).
    #[arg(long, default_value_t = 5)]
    folds: usize,
    /// SVM stopping tolerance.
    #[arg(long, default_value_t = 1e-3)]
    tol: f64,
    /// `uniform`, `balanced`, or `POS:NEG` weights.
    #[arg(long, default_value = "uniform")]
    class_weight: String,
    /// FALKON Gaussian length-scale, exp(-|x-y|^2 / (2 sigma^2)).
    #[arg(long)]
    sigma: Option<f64>,
    /// FALKON regularisation.
    #[arg(long, default_value_t = 1e-6)]
    lambda: f64,
    /// FALKON Nystrom centres (at most the number of samples).
    #[arg(long, default_value_t = 1000)]
    centers: usize,
    /// FALKON conjugate-gradient iterations.
    #[arg(long, default_value_t = 20)]
    maxiter: usize,
    #[arg(long, value_enum, default_value = "f64")]
    precision: PrecisionArg,
    /// Seed for FALKON's centre draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Skip the Platt calibration (and the cross-validated metrics that come with it).
    #[arg(long)]
    no_probability: bool,
}

#[derive(Args)]
pub struct PredictArgs {
    #[arg(long)]
    model: PathBuf,
    /// CSV with the model's features per row (a trailing label column is allowed and ignored).
    #[arg(long)]
    data: PathBuf,
}

fn parse_range(spec: &str) -> Result<Vec<f64>, String> {
    let parts: Vec<&str> = spec.split(':').collect();
    let [lo, hi, n] = parts.as_slice() else {
        return Err(format!("{spec:?} is not LO:HI:N"));
    };
    let lo: f64 = lo.parse().map_err(|_| format!("{lo:?} is not a number"))?;
    let hi: f64 = hi.parse().map_err(|_| format!("{hi:?} is not a number"))?;
    let n: usize = n.parse().map_err(|_| format!("{n:?} is not a count"))?;
    if n == 0 || !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Err(format!("{spec:?}: need LO <= HI and N >= 1"));
    }
    Ok(socialteach_learn::grid::linspace(lo, hi, n))
}

fn parse_grid(spec: &str) -> Result<(Vec<f64>, Vec<f64>), String> {
    let (mut cs, mut gammas) = (None, None);
    for part in spec.split(',') {
        match part.split_once('=') {
            Some(("C" | "c", r)) => cs = Some(parse_range(r)?),
            Some(("gamma", r)) => gammas = Some(parse_range(r)?),
            _ => return Err(format!("{part:?}: expected C=LO:HI:N or gamma=LO:HI:N")),
        }
    }
    match (cs, gammas) {
        (Some(c), Some(g)) => Ok((c, g)),
        _ => Err("the grid needs both C=... and gamma=...".into()),
    }
}

fn parse_class_weight(s: &str) -> Result<ClassWeight, String> {
    match s {
        "uniform" => Ok(ClassWeight::Uniform),
        "balanced" => Ok(ClassWeight::Balanced),
        other => {
            let (p, n) = other
                .split_once(':')
                .ok_or_else(|| format!("{other:?}: use uniform, balanced or POS:NEG"))?;
            Ok(ClassWeight::Manual {
                positive: p.parse().map_err(|_| format!("{p:?} is not a number"))?,
                negative: n.parse().map_err(|_| format!("{n:?} is not a number"))?,
            })
        }
    }
}

pub fn run(cmd: ClassifierCmd) -> Result<(), Failure> {
    match cmd {
        ClassifierCmd::Fit(a) => fit(a),
        ClassifierCmd::Predict(a) => predict(a),
    }
}

fn fit(a: FitArgs) -> Result<(), Failure> {
    // Arguments first, so a typo fails before any work.
    let grid = a
        .grid
        .as_deref()
        .map(parse_grid)
        .transpose()
        .map_err(|e| Failure::bad_input(format!("--grid {e}")))?;
    let class_weight = parse_class_weight(&a.class_weight)
        .map_err(|e| Failure::bad_input(format!("--class-weight {e}")))?;
    let method = match a.method {
        Method::Svm => {
            if a.sigma.is_some() {
                return Err(Failure::bad_input(
                    "--sigma is a FALKON parameter; the SVM takes --gamma".into(),
                ));
            }
            table::Method::Svm {
                grid,
                c: a.c,
                gamma: a.gamma,
                tol: a.tol,
                class_weight,
                class_weight_name: a.class_weight.clone(),
            }
        }
        Method::Falkon => {
            if a.grid.is_some() || a.c.is_some() || a.gamma.is_some() {
                return Err(Failure::bad_input("--grid, --c and --gamma are SVM parameters; FALKON takes --sigma --lambda --centers --maxiter".into()));
            }
            table::Method::Falkon {
                sigma: a
                    .sigma
                    .ok_or_else(|| Failure::bad_input("--method falkon needs --sigma".into()))?,
                lambda: a.lambda,
                centres: a.centers,
                maxiter: a.maxiter,
                precision: match a.precision {
                    PrecisionArg::F32 => Precision::F32,
                    PrecisionArg::F64 => Precision::F64,
                },
                seed: a.seed,
            }
        }
    };
    let spec = table::FitSpec {
        method,
        folds: a.folds,
        threads: a.threads,
        probability: !a.no_probability,
    };
    let training = table::fit_csv(&a.data, &spec, &a.out)?;
    outln!(
        "{}",
        serde_json::to_string_pretty(&training).unwrap_or_default()
    );
    Ok(())
}

fn predict(a: PredictArgs) -> Result<(), Failure> {
    let p = table::predict_csv(&a.model, &a.data)?;
    let mut out = String::from("label,decision,probability\n");
    for (i, d) in p.decisions.iter().enumerate() {
        let prob = p
            .probabilities
            .as_ref()
            .map_or(String::new(), |q| format!("{}", q[i]));
        out.push_str(&format!("{},{d},{prob}\n", p.coding.write(*d > 0.0)));
    }
    out!("{out}");
    if let Some(y) = &p.labels {
        let correct = p
            .decisions
            .iter()
            .zip(y)
            .filter(|(d, &l)| (**d > 0.0) == l)
            .count();
        eprintln!(
            "accuracy {:.4} ({correct} of {})",
            correct as f64 / y.len() as f64,
            y.len()
        );
    }
    Ok(())
}
