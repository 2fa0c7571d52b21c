//! The teacher-learner loop (paper Fig. 2) and the demo that reruns the paper's experiment.
//!
//! - [`machine`]: the state machine, the only orchestrator, with its trace.
//! - [`gaze_ctrl`]: target pixel + depth -> azimuth / elevation through neck and eye dynamics.
//! - [`teach`]: one sequence through cues, machine, annotation and the quality filter.
//! - [`demo`]: the paper's experiment on the simulator, its tables and report.

pub mod demo;
pub mod gaze_ctrl;
pub mod machine;
pub mod report;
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

pub type Result<T> = std::result::Result<T, PipelineError>;
