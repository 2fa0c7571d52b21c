/// Errors raised when a value would break a type's invariant.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TypesError {
    /// A buffer does not have the length its declared size needs.
    #[error("{what}: expected {expected} values for {width}x{height}, got {actual}")]
    BufferSize {
        /// The buffer.
        what: &'static str,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// Values that size needs.
        expected: usize,
        /// Values given.
        actual: usize,
    },
    /// Two images that must share a size do not.
    #[error("{what}: size {actual_w}x{actual_h} does not match {expected_w}x{expected_h}")]
    SizeMismatch {
        /// The image.
        what: &'static str,
        /// Expected width.
        expected_w: u32,
        /// Expected height.
        expected_h: u32,
        /// Its width.
        actual_w: u32,
        /// Its height.
        actual_h: u32,
    },
    /// A depth value that is neither a distance nor the invalid marker 0.
    #[error("depth at pixel ({x}, {y}) is {value}: depth must be finite and >= 0 (0 = invalid)")]
    BadDepth {
        /// Column.
        x: u32,
        /// Row.
        y: u32,
        /// The value.
        value: f32,
    },
    /// A numeric field outside its domain.
    #[error("{field} is {value}: {reason}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is out of range.
        reason: &'static str,
    },
    /// A label that cannot name an object.
    #[error("label {0:?} is invalid: use 1-64 characters of letters, digits, '_', '-' or ' '")]
    BadLabel(String),
}

/// Result with [`TypesError`].
pub type Result<T> = std::result::Result<T, TypesError>;

impl crate::Classify for TypesError {
    /// Every one is an input that does not make the type (sizes, depth, ranges, labels).
    fn kind(&self) -> crate::Kind {
        crate::Kind::BadInput
    }
}
