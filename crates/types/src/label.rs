use serde::{Deserialize, Serialize};

use crate::error::{Result, TypesError};

/// An object label as the teacher speaks it ("mug", "power drill", "011_banana").
///
/// 1-64 characters; letters, digits, `_`, `-` and single inner spaces. Stored as given
/// (case kept) so labels round-trip through COCO category names and YARP bottles.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Label(String);

impl Label {
    /// A label: 1-64 letters, digits, '_', '-' or single inner spaces.
    pub fn new(name: &str) -> Result<Self> {
        let ok_chars = name
            .chars()
            .all(|c| c.is_alphanumeric() || c == '_' || c == '-' || c == ' ');
        let ok_spaces = !name.starts_with(' ') && !name.ends_with(' ') && !name.contains("  ");
        if name.is_empty() || name.chars().count() > 64 || !ok_chars || !ok_spaces {
            return Err(TypesError::BadLabel(name.to_string()));
        }
        Ok(Self(name.to_string()))
    }

    /// The label's text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for Label {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl TryFrom<String> for Label {
    type Error = TypesError;
    fn try_from(s: String) -> Result<Self> {
        Label::new(&s)
    }
}

impl From<Label> for String {
    fn from(l: Label) -> String {
        l.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_object_names() {
        for ok in ["mug", "power drill", "011_banana", "Tazza-2", "tazzina"] {
            assert_eq!(Label::new(ok).unwrap().as_str(), ok);
        }
    }

    #[test]
    fn rejects_bad_names() {
        for bad in [
            "",
            " mug",
            "mug ",
            "two  spaces",
            "a/b",
            "(x)",
            &"x".repeat(65),
        ] {
            assert!(Label::new(bad).is_err(), "{bad:?}");
        }
    }
}
