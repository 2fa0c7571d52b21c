//! The numerical core of socialteach: kernels, a C-SVC solved by SMO with libsvm's working-set
//! selection and shrinking, Platt scaling, cross-validation and grid search, FALKON (Nystrom
//! kernel ridge regression with the two-Cholesky preconditioner), and regularised least squares
//! with target whitening for box refinement. No image code.
//!
//! Conventions: samples are the rows of a [`faer::MatRef`]; binary labels are `bool`
//! (`true` = positive class); decision values are positive for the positive class.

#![warn(missing_docs)]

mod buffer;
pub mod cv;
pub mod dataset;
mod error;
pub mod falkon;
pub mod grid;
pub mod kernel;
pub mod mat_serde;
pub mod model_file;
pub mod platt;
pub mod rls;
pub mod svm;
pub mod table;

pub use error::{LearnError, Result};
pub use kernel::Kernel;
pub use socialteach_types::params::{ParamError, ParamGuard};

use faer::MatRef;

/// Floating-point types the linear-algebra code runs in (`f32`, `f64`).
pub trait Scalar:
    faer::traits::RealField
    + num_traits::Float
    + Copy
    + Send
    + Sync
    + std::fmt::Debug
    + std::iter::Sum
    + bytemuck::Pod
    + 'static
{
    /// The value from an f64 (rounded for f32).
    fn from_f64(v: f64) -> Self;
    /// The value as an f64.
    fn to_f64(self) -> f64;
}

impl Scalar for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Scalar for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

/// A binary classifier that can be trained.
pub trait Fit {
    /// What training gives.
    type Model;
    /// Trains on rows `x` with labels `y`.
    fn fit(&self, x: MatRef<'_, f64>, y: &[bool]) -> Result<Self::Model>;
}

/// A trained binary classifier.
pub trait Predict {
    /// Real-valued scores, positive for the positive class.
    fn decision_function(&self, x: MatRef<'_, f64>) -> Result<Vec<f64>>;

    /// Predicted labels (`decision > 0`).
    fn predict(&self, x: MatRef<'_, f64>) -> Result<Vec<bool>> {
        Ok(self
            .decision_function(x)?
            .into_iter()
            .map(|d| d > 0.0)
            .collect())
    }
}

/// A hyperparameter that must be finite and `> 0`.
pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<()> {
    Ok(socialteach_types::params::positive(name, value)?)
}

/// Checks a training set: sizes agree, values finite, both classes present.
pub(crate) fn check_training_set(x: MatRef<'_, f64>, y: &[bool]) -> Result<()> {
    if x.nrows() != y.len() {
        return Err(LearnError::Sizes {
            left: "samples",
            left_len: x.nrows(),
            right: "labels",
            right_len: y.len(),
        });
    }
    if x.nrows() == 0 || x.ncols() == 0 {
        return Err(LearnError::Empty {
            what: "the training set",
        });
    }
    check_finite(x)?;
    let pos = y.iter().filter(|&&b| b).count();
    if pos == 0 || pos == y.len() {
        return Err(LearnError::OneClass {
            n: y.len(),
            positive: pos > 0,
        });
    }
    Ok(())
}

/// Rejects NaN and infinities, naming the first one.
pub(crate) fn check_finite<T: Scalar>(x: MatRef<'_, T>) -> Result<()> {
    for j in 0..x.ncols() {
        for i in 0..x.nrows() {
            let v = x[(i, j)];
            if !v.is_finite() {
                return Err(LearnError::NotFinite {
                    row: i,
                    col: j,
                    value: v.to_f64(),
                });
            }
        }
    }
    Ok(())
}

/// Checks that `x` has the number of features a model was trained with.
pub(crate) fn check_features(x: MatRef<'_, f64>, expected: usize) -> Result<()> {
    if x.ncols() != expected {
        return Err(LearnError::FeatureCount {
            expected,
            got: x.ncols(),
        });
    }
    check_finite(x)
}
