//! Social cues (paper Sec. III B-D): who the teacher is, whether they look at the robot, and
//! which of their hands they look at.
//!
//! - [`features`]: the 19 face keypoints and their normalised 38-D feature.
//! - [`face`]: face crops from keypoints and the [`face::FaceEmbedder`] trait.
//! - [`teacher`]: on-line teacher recognition from face embeddings, and teacher tracking by the
//!   MidHip keypoint while the face is not visible.
//! - [`gaze`]: the mutual-gaze classifier at run time (3-frame vote, the eye-contact event).
//! - [`gaze_ray`]: eye contact from the face's geometry (head pose and pupils), for real
//!   cameras.
//! - [`hand`]: hand selection from the teacher's gaze.
//! - [`cue_model`]: the calibrated RBF-SVM behind mutual gaze and hand selection, its training
//!   and its file.
//! - [`enrol`]: enrolling a teacher from a recorded session.
//! - [`shipped`]: the cue models built into every binary.
//! - [`session`]: cue datasets and per-frame observations read from recorded sessions.

pub mod bank;
mod canonical_face;
pub mod cue_model;
pub mod cues;
pub mod cues_file;
pub mod enrol;
pub mod face;
pub mod features;
pub mod gaze;
pub mod gaze_ray;
pub mod hand;
pub mod session;
pub mod shipped;
pub mod teacher;

pub use bank::FaceBank;
pub use cue_model::{CueKind, CueModel, CueTraining};
pub use cues::{FrameCues, SocialCues};
pub use enrol::{enrol_from_session, Enrolment};
pub use gaze::{EyeContact, EyeContactParams, GazeEstimator, MutualGaze};
pub use gaze_ray::{GazeRay, GazeRayParams};
pub use hand::HandSelector;
pub use teacher::{
    Recognition, RecognizerParams, TeacherRecognizer, TeacherTracker, TrackerParams,
};

#[derive(Debug, thiserror::Error)]
pub enum SocialError {
    #[error(transparent)]
    Learn(#[from] socialteach_learn::LearnError),
    #[error(transparent)]
    Format(#[from] socialteach_formats::FormatError),
    /// Training data that cannot be used.
    #[error("{0}")]
    Data(String),
    /// A model file that cannot be used.
    #[error("social-cue model: {0}")]
    ModelFile(String),
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
}

pub type Result<T> = std::result::Result<T, SocialError>;
