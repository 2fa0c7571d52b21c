//! Binary classifiers trained on a table of samples (a CSV) and applied to another, as
//! `socialteach classifier fit|predict` does: the SVM (with an optional grid search) or
//! FALKON, cross-validated decisions for the Platt sigmoid and the metrics, and the model file
//! with its training record.

use std::path::{Path, PathBuf};
use std::time::Instant;

use faer::Mat;
use serde_json::json;

use crate::cv::{fold_metrics, out_of_fold_decisions, stratified_kfold, MetricsSummary};
use crate::dataset::{parse_csv, LabelCoding, Table};
use crate::falkon::{Centres, FalkonParams, Precision};
use crate::grid::GridSearch;
use crate::model_file::{self, AnyModel, ModelFile};
use crate::platt::Platt;
use crate::svm::{select_rows, ClassWeight, SvmParams};
use crate::{Fit, Kernel, LearnError, ParamGuard, Predict};

/// What went wrong with a table or its model file.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A file that could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The model file that could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A table or model file whose content is wrong, or a fit that its data defeats.
    #[error("{}: {source}", path.display())]
    Data {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: LearnError,
    },
    /// A training table without labels.
    #[error("{}: no label column", path.display())]
    NoLabels {
        /// The file.
        path: PathBuf,
    },
    /// A model file that holds no classifier.
    #[error("{}: a box regressor is not a classifier", path.display())]
    NotClassifier {
        /// The file.
        path: PathBuf,
    },
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] crate::ParamError),
}

impl socialteach_types::Classify for TableError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            TableError::Read { source, .. } | TableError::Write { source, .. } => {
                socialteach_types::Kind::of_io(source)
            }
            TableError::Data { source, .. } => source.kind(),
            TableError::Param(e) => e.kind(),
            TableError::NoLabels { .. } | TableError::NotClassifier { .. } => {
                socialteach_types::Kind::BadInput
            }
        }
    }
}

/// The classifier and its parameters.
#[derive(Clone, Debug)]
pub enum Method {
    /// The C-SVC with an RBF kernel.
    Svm {
        /// `(C values, gamma values)` to search, or none for `c` and `gamma`.
        grid: Option<(Vec<f64>, Vec<f64>)>,
        /// The penalty (default 1).
        c: Option<f64>,
        /// The RBF width, exp(-gamma |x-y|^2) (default: scikit-learn's "scale").
        gamma: Option<f64>,
        /// Stopping tolerance.
        tol: f64,
        /// The class weights.
        class_weight: ClassWeight,
        /// How the class weights were given, for the training record.
        class_weight_name: String,
    },
    /// FALKON with a Gaussian kernel.
    Falkon {
        /// Length-scale, exp(-|x-y|^2 / (2 sigma^2)).
        sigma: f64,
        /// Regularisation.
        lambda: f64,
        /// Nystrom centres (at most the number of samples).
        centres: usize,
        /// Conjugate-gradient iterations.
        maxiter: usize,
        /// Working precision.
        precision: Precision,
        /// The centre draw's seed.
        seed: u64,
    },
}

/// A fit of a table.
#[derive(Clone, Debug)]
pub struct FitSpec {
    /// The classifier.
    pub method: Method,
    /// Cross-validation folds (stratified, unshuffled as scikit-learn's StratifiedKFold).
    pub folds: usize,
    /// Worker threads.
    pub threads: usize,
    /// Calibrate probabilities (Platt on out-of-fold decisions) and report the cross-validated
    /// metrics.
    pub probability: bool,
}

/// Reads and parses a CSV table (`n_features`: `None` for training, the label last).
pub fn read_table(path: &Path, n_features: Option<usize>) -> Result<Table, TableError> {
    let text = std::fs::read_to_string(path).map_err(|source| TableError::Read {
        path: path.into(),
        source,
    })?;
    parse_csv(&text, n_features).map_err(|source| TableError::Data {
        path: path.into(),
        source,
    })
}

/// Trains `spec`'s classifier on the CSV at `data` and writes its model file to `out`;
/// returns the training record the file holds (the data, the parameters, the grid search,
/// the cross-validated metrics, the times).
pub fn fit_csv(data: &Path, spec: &FitSpec, out: &Path) -> Result<serde_json::Value, TableError> {
    let on_data = |source: LearnError| match source {
        LearnError::Param(e) => TableError::Param(e),
        source => TableError::Data {
            path: data.into(),
            source,
        },
    };
    let table = read_table(data, None)?;
    let y = table
        .y
        .clone()
        .ok_or_else(|| TableError::NoLabels { path: data.into() })?;
    let x = table.x;
    let test_fold = stratified_kfold(&y, spec.folds, None).map_err(on_data)?;
    let started = Instant::now();
    let mut report = serde_json::Map::new();
    report.insert("data".into(), json!(data.display().to_string()));
    report.insert("samples".into(), json!(x.nrows()));
    report.insert("features".into(), json!(x.ncols()));
    report.insert("positives".into(), json!(y.iter().filter(|&&b| b).count()));

    let (model, oof): (AnyModel, Option<Vec<f64>>) = match &spec.method {
        Method::Svm {
            grid,
            c,
            gamma,
            tol,
            class_weight,
            class_weight_name,
        } => {
            let (c, gamma) = if let Some((cs, gammas)) = grid {
                let t = Instant::now();
                let search = GridSearch {
                    cs: cs.clone(),
                    gammas: gammas.clone(),
                    test_fold: test_fold.clone(),
                    tol: *tol,
                    class_weight: *class_weight,
                    threads: spec.threads,
                };
                let rep = search.run(x.as_ref(), &y).map_err(on_data)?;
                let best = rep.best().clone();
                report.insert(
                    "grid".into(),
                    json!({
                        "points": rep.points.len(),
                        "folds": spec.folds,
                        "seconds": t.elapsed().as_secs_f64(),
                        "best": {"c": best.c, "gamma": best.gamma, "mean_accuracy": best.mean_accuracy, "std_accuracy": best.std_accuracy},
                    }),
                );
                (best.c, best.gamma)
            } else {
                (
                    c.unwrap_or(1.0),
                    gamma.unwrap_or_else(|| crate::kernel::gamma_scale(x.as_ref())),
                )
            };
            let params = SvmParams {
                c,
                kernel: Kernel::rbf_gamma(gamma).map_err(on_data)?,
                tol: *tol,
                class_weight: *class_weight,
                ..Default::default()
            }
            .check()?;
            report.insert("params".into(), json!({"method": "svm", "c": c, "gamma": gamma, "tol": tol, "class_weight": class_weight_name}));
            let t = Instant::now();
            let mut model = params.fit(x.as_ref(), &y).map_err(on_data)?;
            report.insert("fit_seconds".into(), json!(t.elapsed().as_secs_f64()));
            report.insert("support_vectors".into(), json!(model.support.len()));
            let oof = if spec.probability {
                let dec = out_of_fold_decisions(&test_fold, |train, test| {
                    let yt: Vec<bool> = train.iter().map(|&i| y[i]).collect();
                    params
                        .fit(select_rows(x.as_ref(), train).as_ref(), &yt)?
                        .decision_function(select_rows(x.as_ref(), test).as_ref())
                })
                .map_err(on_data)?;
                model.platt = Some(Platt::fit(&dec, &y));
                Some(dec)
            } else {
                None
            };
            (AnyModel::Svm(model), oof)
        }
        Method::Falkon {
            sigma,
            lambda,
            centres,
            maxiter,
            precision,
            seed,
        } => {
            let params = FalkonParams {
                sigma: *sigma,
                lambda: *lambda,
                centres: Centres::Uniform {
                    m: *centres,
                    seed: *seed,
                },
                maxiter: *maxiter,
                precision: *precision,
                threads: spec.threads,
                ..Default::default()
            }
            .check()?;
            report.insert("params".into(), json!({"method": "falkon", "sigma": sigma, "lambda": lambda, "centers": (*centres).min(x.nrows()), "maxiter": maxiter, "precision": format!("{:?}", params.params().precision).to_lowercase(), "seed": seed}));
            let targets = |idx: &[usize]| {
                Mat::from_fn(idx.len(), 1, |i, _| if y[idx[i]] { 1.0 } else { -1.0 })
            };
            let all: Vec<usize> = (0..y.len()).collect();
            let t = Instant::now();
            let model = params
                .fit(x.as_ref(), targets(&all).as_ref())
                .map_err(on_data)?;
            report.insert("fit_seconds".into(), json!(t.elapsed().as_secs_f64()));
            report.insert("cg_iterations".into(), json!(model.iterations));
            let oof = if spec.probability {
                let dec = out_of_fold_decisions(&test_fold, |train, test| {
                    params
                        .fit(
                            select_rows(x.as_ref(), train).as_ref(),
                            targets(train).as_ref(),
                        )?
                        .decision_function(select_rows(x.as_ref(), test).as_ref())
                })
                .map_err(on_data)?;
                Some(dec)
            } else {
                None
            };
            // FALKON's model has no sigmoid of its own: the training record keeps it, and
            // `predict_csv` reads it back.
            if let Some(dec) = &oof {
                let p = Platt::fit(dec, &y);
                report.insert(PLATT.into(), json!(p));
            }
            (AnyModel::Falkon(model), oof)
        }
    };
    if let Some(dec) = &oof {
        let m = MetricsSummary::of(&fold_metrics(&y, &test_fold, dec));
        report.insert("cv".into(), json!({"folds": spec.folds, "metrics": m}));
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
    model_file::save(&file, out).map_err(|source| TableError::Write {
        path: out.into(),
        source,
    })?;
    Ok(training)
}

/// The training record's field with a FALKON model's Platt sigmoid.
const PLATT: &str = "platt";

/// A classifier's outputs on a table.
#[derive(Clone, Debug)]
pub struct Predictions {
    /// The decision value of each row (positive: the positive class).
    pub decisions: Vec<f64>,
    /// The calibrated probability of each row, where the model has a sigmoid.
    pub probabilities: Option<Vec<f64>>,
    /// How the model's training labels were written (0/1 when not recorded).
    pub coding: LabelCoding,
    /// The table's labels, when it has a label column.
    pub labels: Option<Vec<bool>>,
}

/// Applies the classifier of the model file at `model` to every row of the CSV at `data`.
pub fn predict_csv(model: &Path, data: &Path) -> Result<Predictions, TableError> {
    let on = |path: &Path| {
        let path = path.to_path_buf();
        move |source| TableError::Data { path, source }
    };
    let text = std::fs::read_to_string(model).map_err(|source| TableError::Read {
        path: model.into(),
        source,
    })?;
    let file = model_file::from_str(&text).map_err(on(model))?;
    let n_features = match &file.model {
        AnyModel::Svm(m) => m.n_features(),
        AnyModel::Falkon(m) => m.centres.ncols(),
        AnyModel::BoxRegressor(_) => {
            return Err(TableError::NotClassifier { path: model.into() });
        }
    };
    let table = read_table(data, Some(n_features))?;
    let x = table.x.as_ref();
    let (decisions, probabilities) = match &file.model {
        AnyModel::Svm(m) => (
            m.decision_function(x).map_err(on(data))?,
            m.probability(x).map_err(on(data))?,
        ),
        AnyModel::Falkon(m) => {
            let d = m.decision_function(x).map_err(on(data))?;
            let platt: Option<Platt> = file
                .training
                .as_ref()
                .and_then(|t| t.get(PLATT))
                .and_then(|p| serde_json::from_value(p.clone()).ok());
            let p = platt.map(|p| d.iter().map(|&v| p.probability(v)).collect());
            (d, p)
        }
        AnyModel::BoxRegressor(_) => {
            return Err(TableError::NotClassifier { path: model.into() });
        }
    };
    Ok(Predictions {
        decisions,
        probabilities,
        coding: file.label_coding.unwrap_or(LabelCoding::ZeroOne),
        labels: table.y,
    })
}
