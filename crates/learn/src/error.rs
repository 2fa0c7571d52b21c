/// Errors of the learning code.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LearnError {
    /// A hyperparameter outside its domain.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// Inconsistent sizes.
    #[error("{0}")]
    Shape(String),
    /// A feature that is not a finite number.
    #[error("sample {row}, feature {col} is {value}: features must be finite")]
    NotFinite {
        /// The sample.
        row: usize,
        /// The feature.
        col: usize,
        /// Its value.
        value: f64,
    },
    /// Training labels of one class only.
    #[error("all {n} training labels are {}: a binary classifier needs both classes", if *.positive { "positive" } else { "negative" })]
    OneClass {
        /// Samples.
        n: usize,
        /// Whether they are all positive.
        positive: bool,
    },
    /// A factorisation failed (matrix not positive definite at working precision).
    #[error("{what} is not positive definite at working precision; {hint}")]
    NotPositiveDefinite {
        /// The matrix.
        what: &'static str,
        /// What to try.
        hint: &'static str,
    },
    /// A data file that cannot be used (`line L, column C: problem`).
    #[error("data: {0}")]
    Data(String),
    /// A model file that cannot be used.
    #[error("model file: {0}")]
    ModelFile(String),
}

/// Result with [`LearnError`].
pub type Result<T> = std::result::Result<T, LearnError>;
