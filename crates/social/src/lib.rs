//! Social cues (paper Sec. III B-D): who the teacher is, whether they look at the robot, and
//! which of their hands they look at.
//!
//! - [`features`]: the 19 face keypoints and their normalised 38-D feature.
//! - [`face`]: face crops from keypoints and the [`face::FaceEmbedder`] trait.
//! - [`teacher`]: on-line teacher recognition from face embeddings, and teacher tracking by the
//!   MidHip keypoint while the face is not visible.
//! - [`gaze`]: the mutual-gaze classifier at run time (3-frame vote, the eye-contact event).
//! - [`face_look`]: eye contact and the gaze direction from a face landmarker's head pose and
//!   blend shapes (FaceMesh V2), for perceived people.
//! - [`gaze_ray`]: eye contact from the face-70's geometry (head pose and pupils), for faces
//!   from other keypoint sources (OpenPose).
//! - [`hand`]: hand selection from the teacher's gaze.
//! - [`cue_model`]: the calibrated RBF-SVM behind mutual gaze and hand selection, its training
//!   and its file.
//! - [`enrol`]: enrolling a teacher from a recorded session.
//! - [`teachers`]: the teachers file (every enrolled teacher, kept between runs).
//! - [`shipped`]: the cue models built into every binary.
//! - [`session`]: cue datasets and per-frame observations read from recorded sessions.
//! - [`training`]: the cue models' training samples from every source, and the
//!   leave-participants-out protocol.
//! - [`scoring`]: the cues over a recorded session, scored against its truth.

#![warn(missing_docs)]

pub mod bank;
mod canonical_face;
pub mod cue_model;
pub mod cues;
pub mod cues_file;
pub mod enrol;
pub mod face;
pub mod face_look;
pub mod features;
pub mod gaze;
pub mod gaze_ray;
pub mod hand;
pub mod scoring;
pub mod session;
pub mod shipped;
pub mod teacher;
pub mod teachers;
pub mod training;

pub use bank::FaceBank;
pub use cue_model::{CueKind, CueModel, CueTraining};
pub use cues::{FrameCues, SocialCues, Stranger, StrangerWatch};
pub use enrol::{enrol_from_session, Enrolment};
pub use face_look::{FaceLookParams, LookGaze};
pub use gaze::{EyeContact, EyeContactParams, GazeEstimator, MutualGaze};
pub use gaze_ray::{GazeRay, GazeRayParams};
pub use hand::HandSelector;
pub use teacher::{
    Recognition, RecognizerParams, TeacherRecognizer, TeacherTracker, TrackerParams,
};

/// What went wrong in the social cues.
#[derive(Debug, thiserror::Error)]
pub enum SocialError {
    /// The learning library failed (a fit, a kernel, a shape).
    #[error(transparent)]
    Learn(#[from] socialteach_learn::LearnError),
    /// A session file could not be read.
    #[error(transparent)]
    Format(#[from] socialteach_formats::FormatError),
    /// A frame a session does not have.
    #[error("{}: no frame {frame}", session.display())]
    NoFrame {
        /// The session's folder.
        session: std::path::PathBuf,
        /// The frame asked for.
        frame: usize,
    },
    /// A frame with several people where the teacher must be alone.
    #[error("{}: frame {frame} has {people} people; {task} needs the teacher alone", session.display())]
    NotAlone {
        /// The session's folder.
        session: std::path::PathBuf,
        /// The frame.
        frame: usize,
        /// People in it.
        people: usize,
        /// What needs them alone (`enrolment`, `calibration`).
        task: &'static str,
    },
    /// A frame without face embeddings.
    #[error("{}: frame {frame} has no face embeddings (no faces file and no truth file); run `socialteach perceive --session` on it", session.display())]
    NoFaces {
        /// The session's folder.
        session: std::path::PathBuf,
        /// The frame.
        frame: usize,
    },
    /// A frame without the truth file that training from a session needs.
    #[error("{}: frame {frame} has no truth file; label real recordings with a CSV (--data) instead", session.display())]
    NoTruth {
        /// The session's folder.
        session: std::path::PathBuf,
        /// The frame.
        frame: usize,
    },
    /// A session with too few faces to enrol its teacher.
    #[error("{}: fewer than {needed} visible faces: not enough to enrol the teacher", session.display())]
    TooFewFaces {
        /// The session's folder.
        session: std::path::PathBuf,
        /// Faces one round needs.
        needed: usize,
    },
    /// Features and labels of different counts.
    #[error("{features} features for {labels} labels")]
    Samples {
        /// Feature vectors.
        features: usize,
        /// Labels.
        labels: usize,
    },
    /// Too few samples of a class for the cross-validation.
    #[error("{samples} training samples with {positives} positive and {negatives} negative: {folds}-fold cross-validation needs at least {folds} of each class")]
    TooFewPerClass {
        /// Samples.
        samples: usize,
        /// Positive ones.
        positives: usize,
        /// Negative ones.
        negatives: usize,
        /// Folds.
        folds: usize,
    },
    /// A face embedder (a network outside this crate) failed.
    #[error("face embedding: {0}")]
    Embedding(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// A model file that cannot be used.
    #[error("social-cue model: {0}")]
    ModelFile(String),
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// A file that could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A JSON file that does not parse (or a value that does not serialise).
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// Where and why.
        #[source]
        source: serde_json::Error,
    },
    /// A file of another kind than the one expected.
    #[error("{}: {problem}", path.display())]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// Faces from one embedding space given to a model of another.
    #[error("{what}: face embeddings by {got}, but {model} is by {expected}: the two embedding spaces cannot be compared")]
    Embedder {
        /// The faces (a session, a file).
        what: String,
        /// Their embedder.
        got: String,
        /// What holds the other space ("this teacher model's negatives").
        model: &'static str,
        /// The model's embedder.
        expected: String,
    },
    /// A face embedding of the wrong length.
    #[error("{what} has {got} values; the embeddings have {expected}")]
    EmbeddingLength {
        /// Which embedding.
        what: String,
        /// Its length.
        got: usize,
        /// The recogniser's.
        expected: usize,
    },
    /// A face embedding with a value that is not a finite number.
    #[error("{what}[{index}] is {value}")]
    NotFinite {
        /// Which embedding.
        what: String,
        /// The first bad value's index.
        index: usize,
        /// That value.
        value: f32,
    },
    /// Recognition needs other people's faces and the bank has none.
    #[error("the negative face bank is empty: recognition needs other people's faces")]
    EmptyBank,
    /// A teacher asked for that has no recognition model.
    #[error("teacher {0:?} has no recognition model yet")]
    NoModel(String),
    /// A CSV of training samples that does not parse.
    #[error("{}: {source}", path.display())]
    Csv {
        /// The file.
        path: std::path::PathBuf,
        /// Where and why.
        #[source]
        source: socialteach_learn::LearnError,
    },
    /// Calibration recordings given for a cue they do not label.
    #[error("calibration recordings label mutual gaze only, not {0}")]
    CalibrationCue(&'static str),
    /// A trial of the leave-participants-out protocol whose training failed.
    #[error("protocol trial {trial} ({held_out} participants held out): {source}; use more participants or hold fewer out")]
    ProtocolTrial {
        /// The trial.
        trial: usize,
        /// Participants held out per trial.
        held_out: usize,
        /// Why its training failed.
        #[source]
        source: Box<SocialError>,
    },
    /// Frames whose times go backwards.
    #[error("time went from {last_s} s to {t_s} s: frames must come in time order")]
    TimeOrder {
        /// The previous frame's time.
        last_s: f64,
        /// This frame's.
        t_s: f64,
    },
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, SocialError>;

impl socialteach_types::Classify for SocialError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            SocialError::Learn(e) => e.kind(),
            SocialError::Format(e) => e.kind(),
            SocialError::Param(e) => e.kind(),
            SocialError::Io { source, .. } => socialteach_types::Kind::of_io(source),
            SocialError::Embedding(_) => socialteach_types::Kind::Internal,
            SocialError::Csv { source, .. } => source.kind(),
            SocialError::ProtocolTrial { source, .. } => source.kind(),
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
