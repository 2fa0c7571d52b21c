/// Errors of the learning code.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LearnError {
    /// A hyperparameter outside its domain.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// Two sizes that must agree do not (`10 samples but 9 labels`).
    #[error("{left_len} {left} but {right_len} {right}")]
    Sizes {
        /// What the first size counts.
        left: &'static str,
        /// The first size.
        left_len: usize,
        /// What the second size counts.
        right: &'static str,
        /// The second size.
        right_len: usize,
    },
    /// Regression targets whose shape does not fit the samples.
    #[error("{samples} samples but targets are {rows}x{cols}")]
    Targets {
        /// Samples.
        samples: usize,
        /// Target rows.
        rows: usize,
        /// Target columns.
        cols: usize,
    },
    /// A set that must not be empty is (`the training set is empty`).
    #[error("{what} is empty")]
    Empty {
        /// The set, with its article.
        what: &'static str,
    },
    /// Samples with another number of features than the model's.
    #[error("the model expects {expected} features per sample, got {got}")]
    FeatureCount {
        /// The model's features.
        expected: usize,
        /// The samples'.
        got: usize,
    },
    /// Too few samples of a class for stratified folds.
    #[error(
        "{folds} folds need at least {folds} samples of each class; have {first} and {second}"
    )]
    TooFewPerClass {
        /// Folds asked for.
        folds: usize,
        /// Samples of the class of the first label.
        first: usize,
        /// Samples of the other class.
        second: usize,
    },
    /// More groups held out than there are.
    #[error("cannot hold out {held_out} of {groups} groups")]
    Groups {
        /// Groups asked to hold out.
        held_out: usize,
        /// Distinct groups.
        groups: usize,
    },
    /// A fold's decision function returned another number of decisions than samples.
    #[error("fold {fold}: {decisions} decisions for {samples} samples")]
    FoldDecisions {
        /// The fold.
        fold: usize,
        /// Decisions returned.
        decisions: usize,
        /// Samples in the fold.
        samples: usize,
    },
    /// A Nystrom centre index past the samples.
    #[error("centre index {index} is past the {samples} samples")]
    CentreIndex {
        /// The index.
        index: usize,
        /// Samples.
        samples: usize,
    },
    /// A Nystrom centre index given twice.
    #[error("centre index {index} appears twice")]
    DuplicateCentre {
        /// The index.
        index: usize,
    },
    /// A kernel block whose shape does not fit the targets and centres.
    #[error(
        "kernel rows {rows}x{cols} and targets {target_rows}x{target_cols} for {centres} centres"
    )]
    KernelShape {
        /// Kernel rows.
        rows: usize,
        /// Kernel columns.
        cols: usize,
        /// Target rows.
        target_rows: usize,
        /// Target columns.
        target_cols: usize,
        /// Centres.
        centres: usize,
    },
    /// A worker thread panicked.
    #[error("a {what} worker failed")]
    Worker {
        /// What it computed.
        what: &'static str,
    },
    /// An iterative decomposition did not converge.
    #[error("{what} did not converge")]
    NoConvergence {
        /// The decomposition.
        what: &'static str,
    },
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
    /// A CSV row that cannot be used.
    #[error("data: line {line}{}: {problem}", column.map(|c| format!(", column {}", c + 1)).unwrap_or_default())]
    Csv {
        /// The 1-based line.
        line: u64,
        /// The 0-based column, when one is at fault.
        column: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// A CSV with no data rows.
    #[error("data: no data rows")]
    NoRows,
    /// CSV rows of a width that does not fit.
    #[error("data: rows have {columns} column{}; {}", if *.columns == 1 { "" } else { "s" }, match .features {
        None => "need at least one feature and the label".to_string(),
        Some(d) => format!("the model expects {d} features (optionally followed by a label)"),
    })]
    Columns {
        /// Columns per row.
        columns: usize,
        /// Features the model expects; `None` when training.
        features: Option<usize>,
    },
    /// Labels coded both 0/1 and -1/1.
    #[error("data: labels mix 0 and -1; use 0/1 or -1/1")]
    MixedLabels,
    /// A model file that cannot be used.
    #[error("model file: {0}")]
    ModelFile(String),
}

/// Result with [`LearnError`].
pub type Result<T> = std::result::Result<T, LearnError>;

impl socialteach_types::Classify for LearnError {
    /// A failed worker thread is internal; every other is a problem of the data.
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            LearnError::Worker { .. } => socialteach_types::Kind::Internal,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
