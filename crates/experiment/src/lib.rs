//! The paper's experiment on the simulator (`socialteach demo`), apart from the robot's runtime
//! (`socialteach-pipeline`), which it drives like any other scene:
//!
//! - [`annotation`]: `socialteach annotate`, boxes for a recorded session's frames by the
//!   baseline or the hand-seeded extractor with the session's truth as the cues.
//! - [`cues`]: the social cues a command starts from (the teacher enrolled from a session or a
//!   teachers file, with the face bank of their embedding space: real people's or the
//!   simulator's).
//! - [`detection`]: `socialteach train` and `detect`, the on-line detector on recorded data
//!   (COCO annotations in, COCO results out).
//! - [`frames`]: pictures of frames (boxes drawn, thumbnails, strips).
//! - [`sessions`]: `socialteach sim`, simulated sessions written as recorded ones.
//! - [`sim_scene`]: the simulator as a scene the robot takes part in (the camera follows the
//!   gaze controller, the teacher reacts to being heard).
//! - [`demo`]: every scenario through the whole loop with ours and the distance-based
//!   baseline, the annotations scored, detectors trained and tested, as in Tables I-IV.
//! - [`report`]: the tables beside the paper's, strips of annotated frames, bar charts, the
//!   Markdown and HTML reports.
//! - [`watch`]: the demo shown live on a view (`demo --view`), one sequence at a time.

#![warn(missing_docs)]

pub mod annotation;
pub mod cues;
pub mod demo;
pub mod detection;
pub mod frames;
pub mod profile;
pub mod report;
pub mod sessions;
pub mod sim_scene;
pub mod watch;

/// What can go wrong in the experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The teaching loop failed.
    #[error(transparent)]
    Pipeline(#[from] socialteach_pipeline::PipelineError),
    /// A session or ground-truth file could not be read or written.
    #[error(transparent)]
    Format(#[from] socialteach_formats::FormatError),
    /// The social cues failed.
    #[error(transparent)]
    Social(#[from] socialteach_social::SocialError),
    /// The detector failed.
    #[error(transparent)]
    Detect(#[from] socialteach_detect::DetectError),
    /// The evaluation failed.
    #[error(transparent)]
    Eval(#[from] socialteach_eval::EvalError),
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] socialteach_sim::SimError),
    /// A worker thread of the experiment panicked.
    #[error("a worker thread panicked")]
    Worker,
    /// A job not run because another one failed first.
    #[error("a job did not run because another failed")]
    Skipped,
    /// Test sequences with too few faces for the on-line enrolment.
    #[error("the test sequences hold too few faces to enrol the teacher")]
    TooFewFaces,
    /// A session the experiment wrote without its ground truth.
    #[error("{}: no ground truth", session.display())]
    NoGroundTruth {
        /// The session's folder.
        session: std::path::PathBuf,
    },
    /// A value the shared types refuse (a label).
    #[error(transparent)]
    Types(#[from] socialteach_types::TypesError),
    /// A parameter out of its range.
    #[error(transparent)]
    Param(#[from] socialteach_types::params::ParamError),
    /// The embedded chart font did not load.
    #[error("charts: the embedded DejaVu Sans font did not load")]
    Font,
    /// The simulator's teaching scene asked for frames out of order or past its end.
    #[error("simulated frame {asked} asked for, {next}")]
    SceneOrder {
        /// The frame asked for.
        asked: usize,
        /// What comes next (`frame 3 next`, `after the last`).
        next: String,
    },
    /// A simulated frame's truth that does not parse.
    #[error("simulated frame {frame}: truth: {source}")]
    SceneTruth {
        /// The frame.
        frame: usize,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A chart or an image of the report that cannot be drawn.
    #[error("{path}: drawing: {problem}")]
    Drawing {
        /// The file it was for.
        path: String,
        /// What the drawing library said.
        problem: String,
    },
    /// An image of a training set whose proposals or features failed.
    #[error("{} image {image}: {source}", annotations.display())]
    TrainImage {
        /// The annotations file.
        annotations: std::path::PathBuf,
        /// The image's id.
        image: u64,
        /// Why.
        #[source]
        source: socialteach_detect::DetectError,
    },
    /// Training annotations without a box.
    #[error("the annotations hold no boxes: nothing to train")]
    NoBoxes,
    /// An image folder given without the ground truth that lists its images.
    #[error("{} is not a session: pass --coco with the images list", path.display())]
    NotSession {
        /// The folder.
        path: std::path::PathBuf,
    },
    /// An output that does not serialise.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A file or folder of the output that cannot be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}

impl ExperimentError {
    /// An output that cannot be written: `path` and why.
    pub fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.display().to_string(),
            source: e,
        }
    }
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, ExperimentError>;

impl socialteach_types::Classify for ExperimentError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            ExperimentError::Pipeline(e) => e.kind(),
            ExperimentError::Format(e) => e.kind(),
            ExperimentError::Social(e) => e.kind(),
            ExperimentError::Detect(e) => e.kind(),
            ExperimentError::Eval(e) => e.kind(),
            ExperimentError::Sim(e) => e.kind(),
            ExperimentError::Types(e) => e.kind(),
            ExperimentError::Io { source, .. } => socialteach_types::Kind::of_io(source),
            ExperimentError::Font => socialteach_types::Kind::MissingInstall,
            ExperimentError::TrainImage { source, .. } => source.kind(),
            ExperimentError::Worker
            | ExperimentError::Skipped
            | ExperimentError::Drawing { .. }
            | ExperimentError::Json { .. } => socialteach_types::Kind::Internal,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
