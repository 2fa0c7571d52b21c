//! The robot's runtime: the teacher-learner loop (paper Fig. 2). The paper's experiment on
//! the simulator, which drives this loop, is the crate `socialteach-experiment`.
//!
//! - [`machine`]: the state machine, the only orchestrator, with its trace.
//! - [`gaze_ctrl`]: target pixel + depth -> azimuth / elevation through neck and eye dynamics.
//! - [`teach`]: one sequence through cues, machine, annotation and the quality filter; the
//!   [`teach::Scene`] a robot takes part in.
//! - [`live`]: the loop live over YARP with iCub's port names; [`replay`] plays a session
//!   as camera, yarpOpenPose and face embeddings over YARP.
//! - [`record`]: a session acquired through the loop into the crash-safe store.

#![warn(missing_docs)]

pub mod gaze_ctrl;
pub mod live;
pub mod machine;
pub mod record;
pub mod replay;
pub mod teach;

/// What went wrong in the runtime.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A session or message format could not be read or written.
    #[error(transparent)]
    Format(#[from] socialteach_formats::FormatError),
    /// The social cues failed.
    #[error(transparent)]
    Social(#[from] socialteach_social::SocialError),
    /// The detector failed.
    #[error(transparent)]
    Detect(#[from] socialteach_detect::DetectError),
    /// A scene (a simulator, a camera) failed to give a frame.
    #[error("scene: {0}")]
    Scene(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// Input that cannot be used (a frame, a port's message, a configuration), said with
    /// where it came from.
    #[error("{0}")]
    Input(String),
    /// A file or folder that cannot be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file or folder.
        path: String,
        /// Why.
        message: String,
    },
}

impl PipelineError {
    /// A scene's own error, its source kept.
    pub fn scene(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        PipelineError::Scene(Box::new(e))
    }

    /// A file that cannot be read or written: `path` and why.
    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        PipelineError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// A YARP failure as a pipeline error.
pub(crate) fn yarp_err(e: socialteach_yarp::Error) -> PipelineError {
    PipelineError::Input(format!("yarp: {e}"))
}

/// Writes JSON atomically and durably ([`socialteach_types::fs::write_atomic`]).
pub fn write_json_atomic(path: &std::path::Path, v: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| PipelineError::io(path, e))?;
    socialteach_types::fs::write_atomic(path, text.as_bytes())
        .map_err(|e| PipelineError::io(path, e))
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, PipelineError>;
