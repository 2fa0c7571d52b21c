//! The classifier behind mutual gaze and hand selection: an RBF C-SVC on the 38-D face
//! feature, hyperparameters by k-fold grid search, then Platt (sigmoid) calibration, as
//! `GridSearchCV(SVC(kernel="rbf"))` followed by `CalibratedClassifierCV(method="sigmoid")` in
//! the public mutual-gaze code. Saved as a versioned JSON file.

use std::path::Path;

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};
use socialteach_learn::cv::stratified_kfold;
use socialteach_learn::grid::{linspace, GridReport, GridSearch};
use socialteach_learn::model_file;
use socialteach_learn::svm::{ClassWeight, SvmModel, SvmParams};
use socialteach_learn::ParamGuard;
use socialteach_learn::{Fit, Kernel, Predict};

use crate::features::N_FEATURES;
use crate::{Result, SocialError};

/// The `format` field of a cue model file.
pub const FORMAT_NAME: &str = "socialteach-social-model";
/// The version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// What a cue model decides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CueKind {
    /// Positive: the person looks at the robot.
    MutualGaze,
    /// Positive: the person looks towards their right hand.
    HandSelection,
}

impl CueKind {
    /// The cue's name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            CueKind::MutualGaze => "mutual-gaze",
            CueKind::HandSelection => "hand-selection",
        }
    }
}

/// The hyperparameter grid and folds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CueTraining {
    /// C values of the grid.
    pub cs: Vec<f64>,
    /// Gamma values of the grid.
    pub gammas: Vec<f64>,
    /// Cross-validation folds.
    pub folds: usize,
    /// Threads of the grid search.
    pub threads: usize,
}

impl Default for CueTraining {
    /// The public code's grid: C 40 values in [3, 10], gamma 40 values in [1, 10], 5 folds.
    fn default() -> Self {
        Self {
            cs: linspace(3.0, 10.0, 40),
            gammas: linspace(1.0, 10.0, 40),
            folds: 5,
            threads: 1,
        }
    }
}

impl CueTraining {
    /// A coarser grid over the same ranges (for quick runs and tests).
    pub fn coarse(n: usize) -> Self {
        Self {
            cs: linspace(3.0, 10.0, n),
            gammas: linspace(1.0, 10.0, n),
            ..Self::default()
        }
    }
}

impl socialteach_types::params::ParamGuard for CueTraining {
    type Checked = ();

    /// A grid of at least one point, every value finite and > 0; at least 2 folds and 1 thread.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{positive, ParamError};
        if self.cs.is_empty() || self.gammas.is_empty() {
            return Err(ParamError::new(
                "cs, gammas (--grid)",
                format!("{} x {}", self.cs.len(), self.gammas.len()),
                "the grid needs at least one point",
            ));
        }
        for &c in &self.cs {
            positive("cs", c)?;
        }
        for &g in &self.gammas {
            positive("gammas", g)?;
        }
        if self.folds < 2 {
            return Err(ParamError::new(
                "folds (--folds)",
                self.folds,
                "must be at least 2",
            ));
        }
        if self.threads < 1 {
            return Err(ParamError::new(
                "threads (--threads)",
                self.threads,
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

/// Cross-validation summary stored with the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CueReport {
    /// Training samples.
    pub samples: usize,
    /// Positive samples among them.
    pub positives: usize,
    /// The chosen C.
    pub c: f64,
    /// The chosen gamma.
    pub gamma: f64,
    /// Mean cross-validation accuracy at the chosen point.
    pub cv_accuracy_mean: f64,
    /// Its standard deviation over the folds.
    pub cv_accuracy_std: f64,
    /// Grid points tried.
    pub grid_points: usize,
    /// Folds.
    pub folds: usize,
}

/// A trained, calibrated cue classifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CueModel {
    /// What it decides.
    pub kind: CueKind,
    /// The calibrated SVM.
    pub svm: SvmModel,
    /// Its cross-validation.
    pub report: CueReport,
    /// Where the keypoints it was trained on came from ([`SIMULATOR_KEYPOINTS`], or a
    /// perception's name such as `socialteach-perception`); `None`: not recorded. A model used
    /// on keypoints of another source is warned about: the 38-D feature is only as good as the
    /// keypoints' agreement with the training ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keypoints: Option<String>,
}

/// The keypoint source of simulated sessions (the simulator's projected joints).
pub const SIMULATOR_KEYPOINTS: &str = "socialteach-sim";

#[derive(Serialize, Deserialize)]
struct Envelope {
    format: String,
    version: u32,
    #[serde(flatten)]
    model: CueModel,
}

fn to_mat(x: &[[f64; N_FEATURES]]) -> Mat<f64> {
    Mat::from_fn(x.len(), N_FEATURES, |i, j| x[i][j])
}

impl CueModel {
    /// Grid search, refit on all samples with the best point, Platt calibration on 5-fold
    /// out-of-fold decisions. Also returns the full grid report.
    pub fn train(
        kind: CueKind,
        x: &[[f64; N_FEATURES]],
        y: &[bool],
        training: &CueTraining,
    ) -> Result<(CueModel, GridReport)> {
        socialteach_types::params::ParamGuard::check(training)?;
        if x.len() != y.len() {
            return Err(SocialError::Samples {
                features: x.len(),
                labels: y.len(),
            });
        }
        let positives = y.iter().filter(|&&b| b).count();
        let negatives = y.len() - positives;
        if positives < training.folds || negatives < training.folds {
            return Err(SocialError::TooFewPerClass {
                samples: y.len(),
                positives,
                negatives,
                folds: training.folds,
            });
        }
        let xm = to_mat(x);
        let search = GridSearch {
            cs: training.cs.clone(),
            gammas: training.gammas.clone(),
            test_fold: stratified_kfold(y, training.folds, None)?,
            tol: 1e-3,
            class_weight: ClassWeight::Uniform,
            threads: training.threads.max(1),
        };
        let grid = search.run(xm.as_ref(), y)?;
        let best = grid.best();
        let params = SvmParams {
            c: best.c,
            kernel: Kernel::rbf_gamma(best.gamma)?,
            probability_folds: Some(5),
            ..SvmParams::default()
        }
        .check()?;
        let svm = params.fit(xm.as_ref(), y)?;
        let report = CueReport {
            samples: y.len(),
            positives,
            c: best.c,
            gamma: best.gamma,
            cv_accuracy_mean: best.mean_accuracy,
            cv_accuracy_std: best.std_accuracy,
            grid_points: grid.points.len(),
            folds: training.folds,
        };
        Ok((
            CueModel {
                kind,
                svm,
                report,
                keypoints: None,
            },
            grid,
        ))
    }

    /// Calibrated probability of the positive class for each feature row.
    pub fn probability(&self, x: MatRef<'_, f64>) -> Result<Vec<f64>> {
        match self.svm.probability(x)? {
            Some(p) => Ok(p),
            None => Ok(self
                .svm
                .decision_function(x)?
                .into_iter()
                .map(|d| 1.0 / (1.0 + (-d).exp()))
                .collect()),
        }
    }

    /// Probability of the positive class for one feature.
    pub fn probability_one(&self, x: &[f64; N_FEATURES]) -> Result<f64> {
        let m = faer::MatRef::from_row_major_slice(x.as_slice(), 1, N_FEATURES);
        Ok(self.probability(m)?[0])
    }

    /// The model as a versioned JSON file's text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(&Envelope {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            model: self.clone(),
        })
        .map_err(|e| SocialError::ModelFile(e.to_string()))
    }

    /// A model from a file's text, checking its format, version and feature count.
    pub fn from_json(text: &str) -> Result<CueModel> {
        model_file::check_header(text, "social-cue model", FORMAT_NAME, FORMAT_VERSION)
            .map_err(SocialError::ModelFile)?;
        let env: Envelope =
            serde_json::from_str(text).map_err(|e| SocialError::ModelFile(e.to_string()))?;
        if env.model.svm.n_features() != N_FEATURES {
            return Err(SocialError::ModelFile(format!(
                "the model takes {} features; the face feature has {N_FEATURES}",
                env.model.svm.n_features()
            )));
        }
        Ok(env.model)
    }

    /// A warning when this model is used on keypoints from `source` but was trained on
    /// another source's (`None` when they agree or the model does not say).
    pub fn keypoint_mismatch(&self, source: &str) -> Option<String> {
        let trained = self.keypoints.as_deref()?;
        (trained != source).then(|| {
            format!(
                "the {} model was trained on keypoints by {trained}, but runs on keypoints by {source}: its decisions are not validated there",
                self.kind.name()
            )
        })
    }

    /// Reads a model file, checking that it is of `kind`.
    pub fn load(path: &Path, kind: CueKind) -> Result<CueModel> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SocialError::ModelFile(format!("{}: {e}", path.display())))?;
        let m = Self::from_json(&text)
            .map_err(|e| SocialError::ModelFile(format!("{}: {e}", path.display())))?;
        if m.kind != kind {
            return Err(SocialError::ModelFile(format!(
                "{} is a {} model; expected {}",
                path.display(),
                m.kind.name(),
                kind.name()
            )));
        }
        Ok(m)
    }

    /// Writes the model atomically (temporary file, fsync, rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        socialteach_types::fs::write_atomic(path, self.to_json()?.as_bytes())
            .map_err(|e| SocialError::ModelFile(format!("{}: {e}", path.display())))
    }
}
