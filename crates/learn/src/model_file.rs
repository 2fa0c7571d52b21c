//! Versioned model files: `{"format": "socialteach-model", "version": 1, "model": {...}}`.
//!
//! JSON with shortest round-trip floats (serde_json `float_roundtrip`), so a model loads back
//! bit for bit and predicts exactly as before saving.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::dataset::LabelCoding;
use crate::error::{LearnError, Result};
use crate::falkon::FalkonModel;
use crate::rls::BoxRegressor;
use crate::svm::SvmModel;

/// The `format` field of a model file.
pub const FORMAT_NAME: &str = "socialteach-model";
/// The version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Any model the learning core trains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum AnyModel {
    /// A C-SVC.
    Svm(SvmModel),
    /// A FALKON model.
    Falkon(FalkonModel),
    /// An RLS box regressor.
    BoxRegressor(BoxRegressor),
}

/// What a model file holds: the model, how its training labels were written, and a free-form
/// record of how it was trained (parameters, grid-search scores, timings).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// The model.
    pub model: AnyModel,
    /// How its training labels were written (CSV training).
    #[serde(default)]
    pub label_coding: Option<LabelCoding>,
    /// How it was trained.
    #[serde(default)]
    pub training: Option<serde_json::Value>,
}

impl From<AnyModel> for ModelFile {
    fn from(model: AnyModel) -> Self {
        Self {
            model,
            label_coding: None,
            training: None,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Envelope {
    format: String,
    version: u32,
    #[serde(flatten)]
    file: ModelFile,
}

/// Serialises a model file to text.
pub fn to_string(file: &ModelFile) -> Result<String> {
    serde_json::to_string(&Envelope {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        file: file.clone(),
    })
    .map_err(|e| LearnError::ModelFile(e.to_string()))
}

/// Checks the `format` and `version` fields of a versioned JSON file before the rest is read;
/// `what` names the kind of file in the "not a ..." message. Shared by every model file.
pub fn check_header(
    text: &str,
    what: &str,
    format: &str,
    version: u32,
) -> std::result::Result<(), String> {
    #[derive(Deserialize)]
    struct Header {
        format: Option<String>,
        version: Option<u32>,
    }
    let header: Header = serde_json::from_str(text).map_err(|e| format!("not a {what}: {e}"))?;
    if header.format.as_deref() != Some(format) {
        return Err(format!(
            "format is {:?}; expected {format:?}",
            header.format
        ));
    }
    if header.version != Some(version) {
        return Err(format!(
            "version {:?}; this build reads version {version}",
            header.version
        ));
    }
    Ok(())
}

/// Parses model file text, checking format and version first.
pub fn from_str(text: &str) -> Result<ModelFile> {
    check_header(text, "model file", FORMAT_NAME, FORMAT_VERSION).map_err(LearnError::ModelFile)?;
    let env: Envelope =
        serde_json::from_str(text).map_err(|e| LearnError::ModelFile(e.to_string()))?;
    Ok(env.file)
}

/// Writes a model file atomically (temporary file, fsync, rename).
pub fn save(file: &ModelFile, path: &Path) -> std::io::Result<()> {
    let text = to_string(file).map_err(|e| std::io::Error::other(e.to_string()))?;
    socialteach_types::fs::write_atomic(path, text.as_bytes())
}
