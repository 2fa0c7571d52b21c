//! `socialteach classifier fit|predict`: train the learning core's classifiers on a CSV.

use socialteach_types::params::ParamGuard;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Subcommand, ValueEnum};
use faer::Mat;
use serde_json::json;
use socialteach_learn::cv::{
    fold_metrics, out_of_fold_decisions, stratified_kfold, MetricsSummary,
};
use socialteach_learn::dataset::{parse_csv, Table};
use socialteach_learn::falkon::{Centres, FalkonParams, Precision};
use socialteach_learn::grid::GridSearch;
use socialteach_learn::model_file::{self, AnyModel, ModelFile};
use socialteach_learn::platt::Platt;
use socialteach_learn::svm::{select_rows, ClassWeight, SvmParams};
use socialteach_learn::{Fit, Kernel, LearnError, Predict};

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

fn bad(file: &Path, e: impl std::fmt::Display) -> Failure {
    Failure::bad_input(format!("{}: {e}", file.display()))
}

fn read_table(path: &Path, n_features: Option<usize>) -> Result<Table, Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| bad(path, e))?;
    parse_csv(&text, n_features).map_err(|e| bad(path, e))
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

fn learn_err(data: &Path, e: LearnError) -> Failure {
    match e {
        LearnError::Param { .. } => Failure::bad_input(format!("{e}")),
        _ => bad(data, e),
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
    let table = read_table(&a.data, None)?;
    let y = table
        .y
        .clone()
        .ok_or_else(|| bad(&a.data, "no label column"))?;
    let x = table.x;
    let class_weight = parse_class_weight(&a.class_weight)
        .map_err(|e| Failure::bad_input(format!("--class-weight {e}")))?;
    let test_fold = stratified_kfold(&y, a.folds, None).map_err(|e| learn_err(&a.data, e))?;
    let started = Instant::now();
    let mut report = serde_json::Map::new();
    report.insert("data".into(), json!(a.data.display().to_string()));
    report.insert("samples".into(), json!(x.nrows()));
    report.insert("features".into(), json!(x.ncols()));
    report.insert("positives".into(), json!(y.iter().filter(|&&b| b).count()));

    // fit_decide(train, test) for cross-validated decisions, and the final model.
    let (model, oof): (AnyModel, Option<Vec<f64>>) = match a.method {
        Method::Svm => {
            if a.sigma.is_some() {
                return Err(Failure::bad_input(
                    "--sigma is a FALKON parameter; the SVM takes --gamma".into(),
                ));
            }
            let (c, gamma) = if let Some((cs, gammas)) = grid {
                let t = Instant::now();
                let search = GridSearch {
                    cs,
                    gammas,
                    test_fold: test_fold.clone(),
                    tol: a.tol,
                    class_weight,
                    threads: a.threads,
                };
                let rep = search
                    .run(x.as_ref(), &y)
                    .map_err(|e| learn_err(&a.data, e))?;
                let best = rep.best().clone();
                report.insert(
                    "grid".into(),
                    json!({
                        "points": rep.points.len(),
                        "folds": a.folds,
                        "seconds": t.elapsed().as_secs_f64(),
                        "best": {"c": best.c, "gamma": best.gamma, "mean_accuracy": best.mean_accuracy, "std_accuracy": best.std_accuracy},
                    }),
                );
                (best.c, best.gamma)
            } else {
                (
                    a.c.unwrap_or(1.0),
                    a.gamma
                        .unwrap_or_else(|| socialteach_learn::kernel::gamma_scale(x.as_ref())),
                )
            };
            let params = SvmParams {
                c,
                kernel: Kernel::rbf_gamma(gamma).map_err(|e| learn_err(&a.data, e))?,
                tol: a.tol,
                class_weight,
                ..Default::default()
            }
            .check()
            .map_err(|e| learn_err(&a.data, e.into()))?;
            report.insert("params".into(), json!({"method": "svm", "c": c, "gamma": gamma, "tol": a.tol, "class_weight": a.class_weight}));
            let t = Instant::now();
            let mut model = params
                .fit(x.as_ref(), &y)
                .map_err(|e| learn_err(&a.data, e))?;
            report.insert("fit_seconds".into(), json!(t.elapsed().as_secs_f64()));
            report.insert("support_vectors".into(), json!(model.support.len()));
            let oof = if a.no_probability {
                None
            } else {
                let dec = out_of_fold_decisions(&test_fold, |train, test| {
                    let yt: Vec<bool> = train.iter().map(|&i| y[i]).collect();
                    params
                        .fit(select_rows(x.as_ref(), train).as_ref(), &yt)?
                        .decision_function(select_rows(x.as_ref(), test).as_ref())
                })
                .map_err(|e| learn_err(&a.data, e))?;
                model.platt = Some(Platt::fit(&dec, &y));
                Some(dec)
            };
            (AnyModel::Svm(model), oof)
        }
        Method::Falkon => {
            if a.grid.is_some() || a.c.is_some() || a.gamma.is_some() {
                return Err(Failure::bad_input("--grid, --c and --gamma are SVM parameters; FALKON takes --sigma --lambda --centers --maxiter".into()));
            }
            let sigma = a
                .sigma
                .ok_or_else(|| Failure::bad_input("--method falkon needs --sigma".into()))?;
            let params = FalkonParams {
                sigma,
                lambda: a.lambda,
                centres: Centres::Uniform {
                    m: a.centers,
                    seed: a.seed,
                },
                maxiter: a.maxiter,
                precision: match a.precision {
                    PrecisionArg::F32 => Precision::F32,
                    PrecisionArg::F64 => Precision::F64,
                },
                threads: a.threads,
                ..Default::default()
            }
            .check()
            .map_err(|e| learn_err(&a.data, e.into()))?;
            report.insert("params".into(), json!({"method": "falkon", "sigma": sigma, "lambda": a.lambda, "centers": a.centers.min(x.nrows()), "maxiter": a.maxiter, "precision": format!("{:?}", params.params().precision).to_lowercase(), "seed": a.seed}));
            let targets = |idx: &[usize]| {
                Mat::from_fn(idx.len(), 1, |i, _| if y[idx[i]] { 1.0 } else { -1.0 })
            };
            let all: Vec<usize> = (0..y.len()).collect();
            let t = Instant::now();
            let model = params
                .fit(x.as_ref(), targets(&all).as_ref())
                .map_err(|e| learn_err(&a.data, e))?;
            report.insert("fit_seconds".into(), json!(t.elapsed().as_secs_f64()));
            report.insert("cg_iterations".into(), json!(model.iterations));
            let oof = if a.no_probability {
                None
            } else {
                let dec = out_of_fold_decisions(&test_fold, |train, test| {
                    params
                        .fit(
                            select_rows(x.as_ref(), train).as_ref(),
                            targets(train).as_ref(),
                        )?
                        .decision_function(select_rows(x.as_ref(), test).as_ref())
                })
                .map_err(|e| learn_err(&a.data, e))?;
                Some(dec)
            };
            // FALKON has no Platt field of its own: keep the sigmoid in the training record.
            if let Some(dec) = &oof {
                let p = Platt::fit(dec, &y);
                report.insert("platt".into(), json!({"a": p.a, "b": p.b}));
            }
            (AnyModel::Falkon(model), oof)
        }
    };
    if let Some(dec) = &oof {
        let m = MetricsSummary::of(&fold_metrics(&y, &test_fold, dec));
        report.insert("cv".into(), json!({"folds": a.folds, "metrics": m}));
    }
    report.insert(
        "total_seconds".into(),
        json!(started.elapsed().as_secs_f64()),
    );
    let training = serde_json::Value::Object(report);
    let file = ModelFile {
        model,
        label_coding: table.coding,
        training: Some(training.clone()),
    };
    model_file::save(&file, &a.out)
        .map_err(|e| Failure::other(format!("{}: cannot write: {e}", a.out.display())))?;
    outln!(
        "{}",
        serde_json::to_string_pretty(&training).unwrap_or_default()
    );
    Ok(())
}

fn predict(a: PredictArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&a.model).map_err(|e| bad(&a.model, e))?;
    let file = model_file::from_str(&text).map_err(|e| bad(&a.model, e))?;
    let n_features = match &file.model {
        AnyModel::Svm(m) => m.n_features(),
        AnyModel::Falkon(m) => m.centres.ncols(),
        AnyModel::BoxRegressor(_) => {
            return Err(bad(&a.model, "a box regressor is not a classifier"));
        }
    };
    let table = read_table(&a.data, Some(n_features))?;
    let x = table.x.as_ref();
    let (dec, prob): (Vec<f64>, Option<Vec<f64>>) = match &file.model {
        AnyModel::Svm(m) => (
            m.decision_function(x).map_err(|e| bad(&a.data, e))?,
            m.probability(x).map_err(|e| bad(&a.data, e))?,
        ),
        AnyModel::Falkon(m) => {
            let d = m.decision_function(x).map_err(|e| bad(&a.data, e))?;
            let platt = file
                .training
                .as_ref()
                .and_then(|t| t.get("platt"))
                .and_then(|p| {
                    Some(Platt {
                        a: p.get("a")?.as_f64()?,
                        b: p.get("b")?.as_f64()?,
                    })
                });
            let p = platt.map(|p| d.iter().map(|&v| p.probability(v)).collect());
            (d, p)
        }
        AnyModel::BoxRegressor(_) => {
            return Err(bad(&a.model, "a box regressor is not a classifier"))
        }
    };
    let coding = file
        .label_coding
        .unwrap_or(socialteach_learn::dataset::LabelCoding::ZeroOne);
    let mut out = String::from("label,decision,probability\n");
    for (i, d) in dec.iter().enumerate() {
        let p = prob.as_ref().map_or(String::new(), |p| format!("{}", p[i]));
        out.push_str(&format!("{},{d},{p}\n", coding.write(*d > 0.0)));
    }
    out!("{out}");
    if let Some(y) = &table.y {
        let correct = dec.iter().zip(y).filter(|(d, &l)| (**d > 0.0) == l).count();
        eprintln!(
            "accuracy {:.4} ({correct} of {})",
            correct as f64 / y.len() as f64,
            y.len()
        );
    }
    Ok(())
}
