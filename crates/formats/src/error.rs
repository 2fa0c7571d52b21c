use std::path::Path;

/// A problem with an input: which file, which field inside it, and what was wrong.
///
/// Displays as one line: `FILE: FIELD: PROBLEM`.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {field}: {problem}")]
pub struct FormatError {
    /// The file.
    pub file: String,
    /// The field (a JSON path, a column, `(image)`).
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
    /// The I/O failure behind it, when the file could not be read or written.
    #[source]
    pub io: Option<std::sync::Arc<std::io::Error>>,
}

/// Two errors are the same when they name the same file, field and problem.
impl PartialEq for FormatError {
    fn eq(&self, other: &Self) -> bool {
        (&self.file, &self.field, &self.problem) == (&other.file, &other.field, &other.problem)
    }
}

impl Eq for FormatError {}

impl socialteach_types::Classify for FormatError {
    /// A file that could not be opened is a missing file; any other I/O failure is sorted by
    /// its own kind; a problem in the content is bad input.
    fn kind(&self) -> socialteach_types::Kind {
        match &self.io {
            Some(e) => socialteach_types::Kind::of_io(e),
            None => socialteach_types::Kind::BadInput,
        }
    }
}

impl FormatError {
    /// An error in `file` at `field`: `problem`.
    pub fn new(
        file: impl AsRef<Path>,
        field: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        Self {
            file: file.as_ref().display().to_string(),
            field: field.into(),
            problem: problem.into(),
            io: None,
        }
    }

    /// An I/O failure on `file` (not found, permission, ...).
    pub fn io(file: impl AsRef<Path>, err: &std::io::Error) -> Self {
        let problem = match err.kind() {
            std::io::ErrorKind::NotFound => "file not found".to_string(),
            _ => err.to_string(),
        };
        Self {
            io: Some(std::sync::Arc::new(std::io::Error::new(
                err.kind(),
                err.to_string(),
            ))),
            ..Self::new(file, "(file)", problem)
        }
    }
}

/// Result with [`FormatError`].
pub type Result<T> = std::result::Result<T, FormatError>;

/// Reads a whole file as UTF-8 text.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, &e))?;
    String::from_utf8(bytes).map_err(|e| {
        FormatError::new(
            path,
            "(file)",
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}
