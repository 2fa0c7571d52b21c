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
    /// A colour image and a depth image of different sizes.
    #[error("rgb is {}x{} but depth is {}x{}", rgb.0, rgb.1, depth.0, depth.1)]
    SizeMismatch {
        /// The colour image's width and height.
        rgb: (u32, u32),
        /// The depth image's.
        depth: (u32, u32),
    },
    /// A box that does not overlap its image (`image`: the training image's index).
    #[error("{}box {bbox:?} is outside the {width}x{height} image", image.map(|i| format!("training image {i}: ")).unwrap_or_default())]
    BoxOutside {
        /// The training image, when the box is a training box.
        image: Option<usize>,
        /// The box as `[x, y, width, height]`.
        bbox: [f64; 4],
        /// The image's width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// Features of another length than the detector's.
    #[error("{what}: {got} values; the detector expects {expected}")]
    FeatureLength {
        /// Which features.
        what: String,
        /// Their length.
        got: usize,
        /// The detector's.
        expected: usize,
    },
    /// A class with nothing to learn from.
    #[error("class {label}: no {what} in its {images} images")]
    NoSamples {
        /// The class.
        label: String,
        /// What is missing ("positive samples (no boxes)", "negative proposals").
        what: &'static str,
        /// Its training images.
        images: usize,
    },
    /// A class the model does not know.
    #[error("no class {label:?}; the model knows {known:?}")]
    UnknownClass {
        /// The class asked for.
        label: String,
        /// The classes it knows.
        known: Vec<String>,
    },
    /// Depth-contrast proposals asked for a view without depth.
    #[error("depth-contrast proposals need a depth image")]
    NoDepth,
    /// A worker thread panicked.
    #[error("a {0} thread panicked")]
    Thread(&'static str),
    /// A proposal source or feature extractor of another crate failed.
    #[error("{0}")]
    External(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// A model file's text that is not a detector model (its header, or serde's words).
    #[error("detector model: {0}")]
    ModelFile(String),
    /// A model file that cannot be read or written.
    #[error("{}: {source}", path.display())]
    ModelIo {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A model file whose content cannot be used.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        #[source]
        source: Box<DetectError>,
    },
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, DetectError>;

impl socialteach_types::Classify for DetectError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            DetectError::Learn(e) => e.kind(),
            DetectError::Param(e) => e.kind(),
            DetectError::Thread(_) | DetectError::External(_) => socialteach_types::Kind::Internal,
            DetectError::ModelIo { source, .. } => socialteach_types::Kind::of_io(source),
            DetectError::InFile { source, .. } => source.kind(),
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
