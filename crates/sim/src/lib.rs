//! Synthetic RGB-D teaching sessions, written in the session format with exact ground truth.
//!
//! A scene (wall, floor, the teacher holding one YCB object, optional distractor people and
//! props) is posed for every frame at 7 frames per second, rendered by [`render`] to colour
//! and depth with the default intrinsics, degraded like a RealSense (depth noise growing with
//! the square of distance, holes at edges and grazing angles, limited range, millimetre
//! quantisation), and observed like OpenPose ([`people::observe`]). Faces are observed as
//! embeddings drawn from a per-identity model calibrated to a 128-D face embedding (see
//! [`faces`]), because no real face network can run on rendered heads.

#![warn(missing_docs)]

pub mod faces;
pub mod geom;
pub mod objects;
pub mod people;
pub mod preview;
pub mod render;
mod scene;

pub use scene::{
    simulate, GroundTruthBuilder, Look, Scenario, SimConfig, SimFrame, SimSummary, Teaching, FPS,
};

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario name that is not one of the five.
    #[error("unknown scenario {0:?}; use constrained, from-afar, with-distractors, test or test-shifted")]
    Scenario(String),
    /// An object name that is neither one of the nine YCB objects nor a procedural one.
    #[error("unknown object {0:?}; use one of the nine YCB names (e.g. 025_mug), a procedural object proc-000 to proc-199, or all")]
    Object(String),
    /// A sequence of no frames.
    #[error("a sequence needs at least 1 frame")]
    NoFrames,
    /// A sensor image of the wrong size (a bug of the renderer).
    #[error("the rendered sensor image: {0}")]
    Image(#[from] socialteach_types::TypesError),
    /// A session's file that could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The session could not be written.
    #[error(transparent)]
    Write(#[from] socialteach_formats::FormatError),
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, SimError>;

impl socialteach_types::Classify for SimError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            SimError::Write(e) => e.kind(),
            SimError::Image(_) => socialteach_types::Kind::Internal,
            SimError::Read { source, .. } => socialteach_types::Kind::of_io(source),
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
