//! The paper's experiment on the simulator (`socialteach demo`), apart from the robot's runtime
//! (`socialteach-pipeline`), which it drives like any other scene:
//!
//! - [`sim_scene`]: the simulator as a scene the robot takes part in (the camera follows the
//!   gaze controller, the teacher reacts to being heard).
//! - [`demo`]: every scenario through the whole loop with ours and the distance-based
//!   baseline, the annotations scored, detectors trained and tested, as in Tables I-IV.
//! - [`report`]: the tables beside the paper's, strips of annotated frames, bar charts, the
//!   Markdown and HTML reports.

#![warn(missing_docs)]

pub mod demo;
pub mod profile;
pub mod report;
pub mod sim_scene;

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
    /// A file or folder of the output that cannot be written.
    #[error("{path}: {message}")]
    Io {
        /// The file or folder.
        path: String,
        /// Why.
        message: String,
    },
}

impl ExperimentError {
    /// An output that cannot be written: `path` and why.
    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        ExperimentError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, ExperimentError>;
