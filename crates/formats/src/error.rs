use std::path::Path;

/// A problem with an input: which file, which field inside it, and what was wrong.
///
/// Displays as one line: `FILE: FIELD: PROBLEM`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {field}: {problem}")]
pub struct FormatError {
    /// The file.
    pub file: String,
    /// The field (a JSON path, a column, `(image)`).
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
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
        }
    }

    /// An I/O failure on `file` (not found, permission, ...).
    pub fn io(file: impl AsRef<Path>, err: &std::io::Error) -> Self {
        let problem = match err.kind() {
            std::io::ErrorKind::NotFound => "file not found".to_string(),
            _ => err.to_string(),
        };
        Self::new(file, "(file)", problem)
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
