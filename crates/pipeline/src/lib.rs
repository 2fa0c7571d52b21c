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
mod learner;
pub mod live;
pub mod machine;
pub mod modules;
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
    /// The sound card could not be opened.
    #[error(transparent)]
    Microphone(#[from] socialteach_speech::mic::MicError),
    /// A thread that could not be started.
    #[error("cannot start a thread: {name}: {source}")]
    Thread {
        /// The thread's name.
        name: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A scene (a simulator, a camera) failed to give a frame.
    #[error("scene: {0}")]
    Scene(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The YARP transport failed (a port, the name server, a peer).
    #[error("yarp: {0}")]
    Yarp(#[from] socialteach_yarp::Error),
    /// A port's message that cannot be decoded.
    #[error("{port}: {source}")]
    Message {
        /// The port (`rgb:i`).
        port: &'static str,
        /// Why.
        #[source]
        source: socialteach_yarp::Error,
    },
    /// A port's image that does not make a valid image.
    #[error("{port}: {source}")]
    Image {
        /// The port.
        port: &'static str,
        /// Why.
        #[source]
        source: socialteach_types::TypesError,
    },
    /// A port's image of a pixel type the loop does not take.
    #[error("{port} got a [{got}] image; expected {expected}")]
    Pixel {
        /// The port.
        port: &'static str,
        /// The pixel type's vocab.
        got: String,
        /// What the port takes.
        expected: &'static str,
    },
    /// A detections Bottle that is not the detection demo's.
    #[error("detections bottle item {index}: {problem}")]
    DetectionsBottle {
        /// The item.
        index: usize,
        /// What is wrong with it.
        problem: String,
    },
    /// An annotations Bottle that is not `(frame label x_min y_min x_max y_max)`.
    #[error("annotations:i: {problem} in {text}")]
    AnnotationBottle {
        /// What is wrong.
        problem: String,
        /// The Bottle as text.
        text: String,
    },
    /// A lockstep replay with no loop to keep step with.
    #[error("a lockstep replay needs the loop it keeps step with (--connect PREFIX)")]
    LockstepAlone,
    /// An image a transport received but could not decode.
    #[error("{input}: {problem}")]
    BadImage {
        /// The input.
        input: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// A transport handed an input a message of another kind.
    #[error("{input}: got {got}, which this input does not take")]
    WrongMessage {
        /// The input.
        input: &'static str,
        /// What came.
        got: &'static str,
    },
    /// A frame without a depth image.
    #[error("no depth image on depth:i (is a depth source connected to it?)")]
    NoDepth,
    /// Images that do not make a frame (sizes, intrinsics, time).
    #[error("frame {id}: {source}")]
    Frame {
        /// The frame's id.
        id: u64,
        /// Why.
        #[source]
        source: socialteach_types::TypesError,
    },
    /// Face embeddings that do not pair with the skeletons.
    #[error("{from}: {embeddings} embeddings for {skeletons} skeletons")]
    FaceCount {
        /// Where they came from (`faces:i`, `perception`).
        from: &'static str,
        /// Embeddings.
        embeddings: usize,
        /// Skeletons.
        skeletons: usize,
    },
    /// An item of a faces Bottle that is not a list of numbers.
    #[error("faces:i item {index} is a {kind}, not a list")]
    FaceItem {
        /// The item.
        index: usize,
        /// What it is.
        kind: &'static str,
    },
    /// A value of a face embedding that is not a finite number.
    #[error("faces:i embedding {index} holds a {kind} that is not a finite number")]
    FaceValue {
        /// The embedding.
        index: usize,
        /// What the value is.
        kind: &'static str,
    },
    /// The people perceiver failed.
    #[error("perception: {0}")]
    Perception(#[source] socialteach_perception::PerceptionError),
    /// A port kind that the loop does not know.
    #[error("unknown {role} kind {kind:?} ({known})")]
    PortKind {
        /// `source` or `sink`.
        role: &'static str,
        /// The kind asked for.
        kind: String,
        /// The kinds there are.
        known: &'static str,
    },
    /// A label to train with no annotated frames.
    #[error("no annotated frames of {label} to train on")]
    NothingToTrain {
        /// The label.
        label: String,
    },
    /// A value the shared types refuse (a label, a box).
    #[error(transparent)]
    Types(#[from] socialteach_types::TypesError),
    /// A store with more frames than the source it resumes.
    #[error("the store holds {done} frames, the source only {source_len}")]
    StoreAhead {
        /// Frames in the store.
        done: usize,
        /// Frames in the source.
        source_len: usize,
    },
    /// A resumed recording whose replay differs from what was recorded.
    #[error("{}: frame {frame} (id {replayed}) replays differently from what was recorded (id {recorded}); the source or the settings changed", store.display())]
    ReplayDiffers {
        /// The store's folder.
        store: std::path::PathBuf,
        /// The frame.
        frame: usize,
        /// The replayed frame's id.
        replayed: u64,
        /// The recorded one's.
        recorded: u64,
    },
    /// A replay rate that is not a positive number.
    #[error("replay rate {rate} must be a positive number")]
    Rate {
        /// The rate.
        rate: f64,
    },
    /// A port that found no peer in time.
    #[error(
        "{port} could not connect to {target} within {wait_s:.1} s (is the live loop running?)"
    )]
    NoPeer {
        /// The port.
        port: String,
        /// The peer.
        target: String,
        /// How long it waited, s.
        wait_s: f64,
    },
    /// The live loop a lockstep replay feeds went away (its input no longer connected).
    #[error("the live loop went away: {target} is no longer connected after frame {frame} (replayed {frames} frames)")]
    PeerGone {
        /// The loop's input the replay wrote to.
        target: String,
        /// The last frame it did not report done.
        frame: u64,
        /// Frames sent.
        frames: usize,
    },
    /// A frame's people that do not make a skeleton Bottle.
    #[error("skeleton bottle of frame {frame}: {source}")]
    SkeletonBottle {
        /// The frame.
        frame: usize,
        /// Why.
        #[source]
        source: socialteach_yarp::BottleError,
    },
    /// A file or folder that cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}

impl PipelineError {
    /// A scene's own error, its source kept.
    pub fn scene(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        PipelineError::Scene(Box::new(e))
    }

    /// A file that cannot be read or written: `path` and why.
    pub fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        PipelineError::Io {
            path: path.display().to_string(),
            source: e,
        }
    }
}

/// A YARP failure as a pipeline error.
pub(crate) fn yarp_err(e: socialteach_yarp::Error) -> PipelineError {
    PipelineError::Yarp(e)
}

/// Writes JSON atomically and durably ([`socialteach_types::fs::write_atomic`]).
pub fn write_json_atomic(path: &std::path::Path, v: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| PipelineError::io(path, e.into()))?;
    socialteach_types::fs::write_atomic(path, text.as_bytes())
        .map_err(|e| PipelineError::io(path, e))
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, PipelineError>;

impl socialteach_types::Classify for PipelineError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            PipelineError::Format(e) => e.kind(),
            PipelineError::Social(e) => e.kind(),
            PipelineError::Detect(e) => e.kind(),
            PipelineError::Yarp(e) => e.kind(),
            PipelineError::Perception(e) => e.kind(),
            PipelineError::Types(e) => e.kind(),
            PipelineError::Io { source, .. } => socialteach_types::Kind::of_io(source),
            PipelineError::Microphone(e) => e.kind(),
            PipelineError::NoPeer { .. } | PipelineError::PeerGone { .. } => {
                socialteach_types::Kind::Network
            }
            PipelineError::Thread { .. } | PipelineError::Scene(_) => {
                socialteach_types::Kind::Internal
            }
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
