//! The on-line object detector (paper Sec. III E; Maiettini et al. 2019): region proposals,
//! a feature per proposal, one-vs-background FALKON per class trained with minibootstrap, and
//! RLS box refinement per class.
//!
//! - [`proposals`]: the [`proposals::ProposalSource`] trait, depth-contrast windows, depth
//!   segments, plain multi-scale windows, and their merge.
//! - [`features`]: the [`features::FeatureExtractor`] trait and the classical extractor (HOG +
//!   hue-saturation histogram + physical size from depth), which needs no model file.
//! - [`detector`]: training (minibootstrap, box refinement), inference (scores, refined boxes,
//!   per-class NMS), adding and forgetting classes, the model file.

#![warn(missing_docs)]

pub mod detector;
pub mod features;
pub mod proposals;

pub use detector::{ClassData, DetectorParams, OnlineDetector, Runtime, TrainImage, TrainReport};
pub use features::{ClassicalFeatures, FeatureExtractor};
pub use proposals::{DepthProposals, ProposalSource};

use socialteach_types::{DepthImage, Frame, Intrinsics, Rgb8Image};

/// What the detector looks at: a colour image and, when there is one, the aligned depth.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// The colour image.
    pub rgb: &'a Rgb8Image,
    /// The aligned depth, if any.
    pub depth: Option<&'a DepthImage>,
    /// The camera.
    pub intrinsics: &'a Intrinsics,
}

impl<'a> View<'a> {
    /// A camera frame's colour image, depth and intrinsics.
    pub fn of(frame: &'a Frame) -> Self {
        Self {
            rgb: &frame.rgb,
            depth: Some(&frame.depth),
            intrinsics: &frame.intrinsics,
        }
    }
}

/// What went wrong in the detector.
#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    /// The learning library failed.
    #[error(transparent)]
    Learn(#[from] socialteach_learn::LearnError),
    /// Training data that cannot be used.
    #[error("{0}")]
    Data(String),
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// A model file that cannot be used.
    #[error("detector model: {0}")]
    ModelFile(String),
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, DetectError>;
