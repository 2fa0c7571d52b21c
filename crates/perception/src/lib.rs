//! Perception from real images: people's keypoints in OpenPose's layout, from pretrained
//! models that ship inside registry packages (converted by `scripts/convert-models`, committed
//! under `models/perception/`).
//!
//! - [`blazepose`]: MediaPipe BlazePose's 33 landmarks and their mapping onto BODY_25
//!   (always built);
//! - [`persons`] (feature `onnx`): BlazePose's person detector, one body region per person;
//! - [`pose`] (feature `onnx`): BlazePose `pose_landmark_full` run by tract-onnx on a body
//!   region (or the whole image for one person);
//! - [`face`] (feature `onnx`): face mesh and iris on the face region the body model gives,
//!   mapped onto OpenPose's face-70 (eye contours and pupils for the gaze features).
//!
//! - [`embed`] (feature `onnx`): 128-D face identity embeddings (dlib's ResNet, face-api.js's
//!   port).
//!
//! - [`objects`] (feature `onnx`): MobileNetV3-CenterNet (COCO) for region proposals and RoI
//!   features, and [`cnn`]: those as the detector's `ProposalSource` and `FeatureExtractor`.

pub mod blazepose;
#[cfg(feature = "onnx")]
pub mod cnn;
#[cfg(feature = "onnx")]
mod crop;
#[cfg(feature = "onnx")]
pub mod embed;
#[cfg(feature = "onnx")]
pub mod face;
#[cfg(feature = "onnx")]
pub mod objects;
#[cfg(feature = "onnx")]
pub mod persons;
#[cfg(feature = "onnx")]
pub mod pose;
#[cfg(feature = "onnx")]
mod runtime;

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    #[error("{path}: {message}")]
    Model { path: String, message: String },
    #[error("{0}")]
    Input(String),
}

pub type Result<T> = std::result::Result<T, PerceptionError>;

/// Where the converted models are: `$SOCIALTEACH_MODELS` if set, else the repository's
/// `models/perception/`.
pub fn models_dir() -> PathBuf {
    match std::env::var_os("SOCIALTEACH_MODELS") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/perception"
        )),
    }
}
