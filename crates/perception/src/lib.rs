//! Perception from real images: people's keypoints in OpenPose's layout, from pretrained
//! models that ship inside registry packages (converted by `scripts/convert-models`, committed
//! under `models/perception/`).
//!
//! - [`blazepose`]: MediaPipe BlazePose's 33 landmarks and their mapping onto BODY_25
//!   (always built);
//! - [`persons`] (feature `onnx`): BlazePose's person detector, one body region per person;
//! - [`pose`] (feature `onnx`): BlazePose `pose_landmark_full` run by tract-onnx on a body
//!   region (or the whole image for one person);
//! - [`face`] (feature `onnx`): MediaPipe's face landmarker (FaceMesh V2 with the irises, and
//!   the blend-shape model) on a face region, mapped onto OpenPose's face-70 (eye contours and
//!   pupils) and the face look (head pose and the eyes' blend shapes);
//! - [`faces`] (feature `onnx`): BlazeFace, for the faces the body path misses.
//!
//! - [`embed`] (feature `onnx`): 128-D face identity embeddings (dlib's ResNet, face-api.js's
//!   port).
//!
//! - [`objects`] (feature `onnx`): MobileNetV3-CenterNet (COCO) for region proposals and RoI
//!   features, and [`cnn`]: those as the detector's `ProposalSource` and `FeatureExtractor`.
//!
//! - [`people`] (feature `onnx`): the whole people pipeline (detector, pose, face, embedding, a
//!   thread per person, then BlazeFace for the faces the bodies missed; per-stage timings), the loop's [`PeoplePerceiver`]; [`batch`]: it over
//!   an image folder or a session; [`draw`]: skeletons drawn on their image; [`track`]
//!   (feature `onnx`): the people followed from frame to frame, the detectors run only to find
//!   newcomers.

#![warn(missing_docs)]

/// The name faces files and teacher models give the embedding space of this crate's face
/// embedder (dlib's ResNet as ported by face-api.js 1.7.15, `face_recognition.onnx`).
pub const FACE_EMBEDDER: &str = "dlib-resnet/face-api-1.7.15";

/// The name cue models give the keypoints this crate's pipeline produces (BlazePose's BODY_25
/// mapping, FaceMesh V2's face-68 and iris centres), as against the simulator's.
pub const KEYPOINTS: &str = "socialteach-perception";

#[cfg(feature = "onnx")]
pub mod batch;
pub mod blazepose;
#[cfg(feature = "onnx")]
pub mod cnn;
#[cfg(feature = "onnx")]
mod crop;
#[cfg(feature = "onnx")]
pub mod draw;
#[cfg(feature = "onnx")]
pub mod embed;
#[cfg(feature = "onnx")]
pub mod face;
#[cfg(feature = "onnx")]
pub mod faces;
#[cfg(feature = "onnx")]
pub mod objects;
#[cfg(feature = "onnx")]
pub mod people;
#[cfg(feature = "onnx")]
pub mod persons;
#[cfg(feature = "onnx")]
pub mod pose;
#[cfg(feature = "onnx")]
mod runtime;
#[cfg(feature = "shipped-models")]
pub mod shipped;
#[cfg(feature = "onnx")]
pub mod track;

use std::path::PathBuf;

use socialteach_types::{Rgb8Image, Skeleton};

/// What went wrong in perception.
#[derive(Debug, thiserror::Error)]
pub enum PerceptionError {
    /// A model file that is missing or cannot be run.
    #[error("{path}: {message}")]
    Model {
        /// The model file.
        path: String,
        /// Why.
        message: String,
    },
    /// An input file or folder that cannot be read.
    #[error("{}: {source}", path.display())]
    Open {
        /// The file or folder.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An input JSON file that does not parse.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// Where and why.
        #[source]
        source: serde_json::Error,
    },
    /// A folder without images.
    #[error("{}: no PNG or JPEG images", dir.display())]
    NoImages {
        /// The folder.
        dir: std::path::PathBuf,
    },
    /// An image with no pixels.
    #[error("the image is empty")]
    EmptyImage,
    /// An image too small for a network.
    #[error("{model} network: a {width} x {height} image is too small (at least {min} x {min})")]
    TooSmall {
        /// The network.
        model: &'static str,
        /// The image's width.
        width: u32,
        /// Its height.
        height: u32,
        /// The smallest side the network takes.
        min: u32,
    },
    /// Tiling asked for with no tiles.
    #[error("tiles must be at least 1")]
    NoTiles,
    /// A region of interest of no usable size.
    #[error("{what} region of size {size}")]
    Region {
        /// The region (`face`, `body`).
        what: &'static str,
        /// Its side.
        size: f32,
    },
    /// A face with too few keypoints to align it for the embedder.
    #[error("too few face keypoints to align the face")]
    FaceKeypoints,
    /// A network that returned outputs of other shapes than expected.
    #[error("{model} model: unexpected outputs")]
    Outputs {
        /// The network.
        model: String,
    },
    /// A network that failed to run.
    #[error("{model} model: {message}")]
    Inference {
        /// The network.
        model: String,
        /// The runtime's message.
        message: String,
    },
    /// A perception thread that panicked.
    #[error("{what}: a perception thread failed")]
    Thread {
        /// The image it worked on.
        what: String,
    },
    /// An error on a named image.
    #[error("{what}: {source}")]
    On {
        /// The image.
        what: String,
        /// What went wrong.
        #[source]
        source: Box<PerceptionError>,
    },
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// An input file (image, session) that cannot be read.
    #[error(transparent)]
    Read(#[from] socialteach_formats::FormatError),
    /// An output file that cannot be written.
    #[error("cannot write: {0}")]
    Write(#[source] socialteach_formats::FormatError),
    /// An output file or folder that cannot be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}

impl PerceptionError {
    /// Whether the error is about what was given (input, models) rather than about writing the
    /// output.
    pub fn is_input(&self) -> bool {
        !matches!(self, PerceptionError::Write(_) | PerceptionError::Io { .. })
    }
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, PerceptionError>;

/// Skeletons (BODY_25 with face-70) and their face embeddings (`None` without a face).
pub type People = (Vec<Skeleton>, Vec<Option<Vec<f32>>>);

/// The people in a camera image: what the teaching loop needs from perception when it is fed
/// camera images only (`socialteach run --perceive`). [`people::PeoplePipeline`] is the
/// implementation of the pretrained models.
pub trait PeoplePerceiver {
    /// The people in `rgb`: skeletons and, per skeleton, its face embedding.
    fn people(&mut self, rgb: &Rgb8Image) -> Result<People>;
}

/// Where the perception models come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Models {
    /// Built into the binary (feature `shipped-models`).
    Shipped,
    /// A folder of converted models (`scripts/convert-models` writes them).
    Dir(PathBuf),
}

impl Models {
    /// `$SOCIALTEACH_MODELS` if set; else the models built into the binary where this build has
    /// them; else the repository's `models/perception/`.
    pub fn from_env() -> Self {
        match std::env::var_os("SOCIALTEACH_MODELS") {
            Some(dir) => Models::Dir(PathBuf::from(dir)),
            None if cfg!(feature = "shipped-models") => Models::Shipped,
            None => Models::Dir(models_dir()),
        }
    }

    /// Where a model comes from, for messages.
    pub fn describe(&self) -> String {
        match self {
            Models::Shipped => "the models built into this binary".into(),
            Models::Dir(d) => d.display().to_string(),
        }
    }
}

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

impl socialteach_types::Classify for PerceptionError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            PerceptionError::Model { .. } => socialteach_types::Kind::MissingFile,
            PerceptionError::Open { source, .. } | PerceptionError::Io { source, .. } => {
                socialteach_types::Kind::of_io(source)
            }
            PerceptionError::Param(e) => e.kind(),
            PerceptionError::Read(e) | PerceptionError::Write(e) => e.kind(),
            PerceptionError::On { source, .. } => source.kind(),
            PerceptionError::Thread { .. }
            | PerceptionError::Inference { .. }
            | PerceptionError::Outputs { .. } => socialteach_types::Kind::Internal,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}

#[cfg(all(test, feature = "onnx"))]
mod tests {
    #[test]
    fn the_cnn_proposals_parameters_are_checked() {
        use socialteach_types::params::ParamGuard;
        crate::cnn::CnnProposalParams::default().check().unwrap();
        let e = crate::cnn::CnnProposalParams {
            nms_iou: 1.5,
            ..Default::default()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.name, "nms_iou", "{e}");
    }

    #[test]
    fn the_real_face_bank_is_in_this_embedders_space() {
        assert_eq!(
            super::FACE_EMBEDDER,
            socialteach_social::bank::REAL_EMBEDDER
        );
    }
}
