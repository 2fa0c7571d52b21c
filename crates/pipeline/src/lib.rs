//! The teacher-learner loop (paper Fig. 2) and the demo that reruns the paper's experiment.
//!
//! - [`machine`]: the state machine, the only orchestrator, with its trace.
//! - [`gaze_ctrl`]: target pixel + depth -> azimuth / elevation through neck and eye dynamics.
//! - [`teach`]: one sequence through cues, machine, annotation and the quality filter.
//! - [`sim_scene`]: the simulator as a scene the robot takes part in (the camera follows the
//!   gaze controller, the teacher reacts to being heard).
//! - [`demo`]: the paper's experiment on the simulator, its tables and report.
//! - [`live`]: the loop live over YARP with iCub's port names; [`replay`] plays a session
//!   as camera, yarpOpenPose and face embeddings over YARP.

pub mod demo;
pub mod gaze_ctrl;
pub mod live;
pub mod machine;
pub mod record;
pub mod replay;
pub mod report;
pub mod sim_scene;
pub mod teach;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Format(#[from] socialteach_formats::FormatError),
    #[error(transparent)]
    Social(#[from] socialteach_social::SocialError),
    #[error(transparent)]
    Detect(#[from] socialteach_detect::DetectError),
    #[error(transparent)]
    Eval(#[from] socialteach_eval::EvalError),
    #[error(transparent)]
    Sim(#[from] socialteach_sim::SimError),
    #[error("{0}")]
    Input(String),
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl PipelineError {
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

pub type Result<T> = std::result::Result<T, PipelineError>;
