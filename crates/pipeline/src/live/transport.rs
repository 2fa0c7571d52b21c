//! What the loop reads and writes, apart from the transport that carries it: YARP ports
//! (this crate's [`super::run_with`]) or another middleware (`socialteach-ros2`'s DDS topics),
//! through [`run_on`](super::run_on).
//!
//! A transport hands the loop [`Msg`]s on five [`Source`]s (rgb, depth, skeleton, faces,
//! speech) and takes what the loop decides through one [`Sink`]; rpc-style requests come on a
//! channel of [`Rpc`]. Messages of one camera frame carry the same [`Stamp`] sequence number
//! (YARP's envelope; a transport without one numbers the frames itself, pairing colour with
//! depth by time) and the loop pairs them by it.

use std::time::Duration;

use socialteach_social::FrameCues;
use socialteach_types::{DepthImage, Detection, Frame, Intrinsics, Rgb8Image, Skeleton};
use socialteach_yarp::{Received, Stamp, Value};

use crate::teach::{Annotation, GazeTarget};
use crate::Result;

pub use super::rpc::Rpc;

/// One message on one of the loop's inputs.
#[derive(Clone, Debug)]
pub enum Msg {
    /// As it came on a YARP port (decoded when the frame is built).
    Yarp(Received),
    /// A colour image, already decoded.
    Rgb {
        /// Its frame's number and capture time.
        stamp: Stamp,
        /// The pixels.
        image: Rgb8Image,
        /// The camera's intrinsics, when the transport has them (ROS 2's CameraInfo), over
        /// [`LiveConfig::intrinsics`](super::LiveConfig::intrinsics).
        intrinsics: Option<Intrinsics>,
    },
    /// A depth image aligned with the colour one, already decoded (millimetres; 0 = none).
    Depth {
        /// Its frame's number and capture time.
        stamp: Stamp,
        /// The depth.
        image: DepthImage,
    },
    /// An image that came but cannot be used (an unknown encoding, a short buffer): the frame
    /// is skipped and logged as bad input with the reason.
    Bad {
        /// Its frame's number and capture time.
        stamp: Stamp,
        /// What is wrong with it.
        problem: String,
    },
    /// Recognised speech.
    Text {
        /// What was heard.
        text: String,
        /// The recogniser's confidence, when it gives one.
        confidence: Option<f64>,
    },
    /// What the loop's own listener heard in the audio (an utterance began or ended, a
    /// reading, lost or unreadable audio).
    Heard(Box<socialteach_speech::listen::Heard>),
}

impl Msg {
    /// The message's Stamp, when it has one.
    pub fn stamp(&self) -> Option<Stamp> {
        match self {
            Msg::Yarp(r) => r.stamp(),
            Msg::Rgb { stamp, .. } | Msg::Depth { stamp, .. } | Msg::Bad { stamp, .. } => {
                Some(*stamp)
            }
            Msg::Text { .. } | Msg::Heard(_) => None,
        }
    }
}

/// One input of the loop.
pub trait Source: Send + Sync {
    /// The next message, waiting at most `timeout` (zero: only what is here).
    fn read(&self, timeout: Duration) -> Result<Option<Msg>>;
    /// Whether a writer is connected (its messages are then waited for from the first image).
    fn connected(&self) -> bool;
    /// Messages received, and those replaced by a newer one before the loop took them.
    fn counts(&self) -> (u64, u64) {
        (0, 0)
    }
    /// The robot says `text` now (a listener on this source stops hearing while it speaks).
    fn robot_speaks(&self, _text: &str) {}
}

/// One stepped frame as the loop saw it, for views of what the robot perceives and decides.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// What is being run, where the run has several parts (the demo's sequence: scenario,
    /// object, method); `None` for a live loop.
    pub title: Option<&'a str>,
    /// The frame.
    pub frame: &'a Frame,
    /// The people in it.
    pub skeletons: &'a [Skeleton],
    /// The social cues: the teacher, their eye contact, the hand.
    pub cues: Option<&'a FrameCues>,
    /// The name of the teacher followed, once one is known.
    pub teacher_name: Option<&'a str>,
    /// The machine's state after the frame.
    pub state: &'a str,
    /// The box collected on this frame.
    pub annotation: Option<&'a Annotation>,
    /// The frame's detections (score > 0), when the detector ran on it.
    pub detections: &'a [Detection],
    /// Why a frame the robot tried to collect gave no box (the quality filter's verdict).
    pub rejected: Option<&'a str>,
    /// What was heard since the last frame.
    pub heard: &'a [String],
    /// Each object trained and how long its training took, seconds.
    pub trained: &'a [(String, f64)],
    /// Time spent on this frame per stage, milliseconds (`frame` building with perception,
    /// `step` of the cues and the machine, `detect`).
    pub timings_ms: &'a [(&'static str, f64)],
}

/// Both sinks: everything the loop sends goes to the first, then to the second (a view beside
/// the transport).
pub struct Tee<'a>(pub &'a dyn Sink, pub &'a dyn Sink);

impl std::fmt::Debug for Tee<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Tee")
    }
}

impl Sink for Tee<'_> {
    fn seen(&self, v: &View<'_>) {
        self.0.seen(v);
        self.1.seen(v);
    }
    fn gaze(&self, g: &GazeTarget) {
        self.0.gaze(g);
        self.1.gaze(g);
    }
    fn state(&self, id: u64, t: f64, state: &str, said: &[&str]) {
        self.0.state(id, t, state, said);
        self.1.state(id, t, state, said);
    }
    fn say(&self, text: &str) {
        self.0.say(text);
        self.1.say(text);
    }
    fn annotation(&self, a: &Annotation) {
        self.0.annotation(a);
        self.1.annotation(a);
    }
    fn detections(&self, dets: &[Detection], stamp: Option<Stamp>) {
        self.0.detections(dets, stamp);
        self.1.detections(dets, stamp);
    }
    fn forward_detections(&self, values: &[Value], stamp: Option<Stamp>) {
        self.0.forward_detections(values, stamp);
        self.1.forward_detections(values, stamp);
    }
}

/// Where the loop's decisions go.
pub trait Sink {
    /// A stepped frame, with what the loop made of it (after the frame's other outputs).
    /// Default: nothing (YARP has no such port).
    fn seen(&self, _view: &View<'_>) {}
    /// A gaze command (where to look: the object, or the teacher's face).
    fn gaze(&self, g: &GazeTarget);
    /// The machine's state after frame `id` (`skipped` for a frame not stepped) and what it
    /// said in that frame.
    fn state(&self, id: u64, t: f64, state: &str, said: &[&str]);
    /// Text to say.
    fn say(&self, text: &str);
    /// A collected frame's annotation.
    fn annotation(&self, a: &Annotation);
    /// A frame's detections above the classifiers' decision boundary, with the frame's Stamp.
    fn detections(&self, dets: &[Detection], stamp: Option<Stamp>);
    /// Detections as a detection module sent them (its Bottle and Stamp), passed on.
    fn forward_detections(&self, values: &[Value], stamp: Option<Stamp>) {
        if let Ok(dets) = super::convert::parse_detections(values) {
            self.detections(&dets, stamp);
        }
    }
}

/// The loop's inputs.
#[allow(missing_debug_implementations)] // trait objects
pub struct Inputs {
    /// Colour images.
    pub rgb: Box<dyn Source>,
    /// Depth images aligned with them.
    pub depth: Box<dyn Source>,
    /// yarpOpenPose skeletons (not read with a perceiver).
    pub skeleton: Box<dyn Source>,
    /// Face embeddings, one per skeleton (not read with a perceiver).
    pub faces: Box<dyn Source>,
    /// Recognised speech.
    pub speech: Box<dyn Source>,
}

/// A source that never delivers anything (an input a transport does not have).
#[derive(Debug)]
pub struct Silent;

impl Source for Silent {
    fn read(&self, timeout: Duration) -> Result<Option<Msg>> {
        std::thread::sleep(timeout);
        Ok(None)
    }
    fn connected(&self) -> bool {
        false
    }
}

/// The colour image of a message.
pub(super) fn rgb_of(m: &Msg) -> Result<Rgb8Image> {
    match m {
        Msg::Yarp(r) => {
            super::convert::to_rgb(&r.image().map_err(|source| crate::PipelineError::Message {
                port: "rgb:i",
                source,
            })?)
        }
        Msg::Rgb { image, .. } => Ok(image.clone()),
        Msg::Bad { problem, .. } => Err(crate::PipelineError::BadImage {
            input: "rgb",
            problem: problem.clone(),
        }),
        _ => Err(crate::PipelineError::WrongMessage {
            input: "rgb",
            got: kind(m),
        }),
    }
}

/// The depth image of a message.
pub(super) fn depth_of(m: &Msg) -> Result<DepthImage> {
    match m {
        Msg::Yarp(r) => Ok(super::convert::to_depth(&r.image().map_err(|source| {
            crate::PipelineError::Message {
                port: "depth:i",
                source,
            }
        })?)?
        .0),
        Msg::Depth { image, .. } => Ok(image.clone()),
        Msg::Bad { problem, .. } => Err(crate::PipelineError::BadImage {
            input: "depth",
            problem: problem.clone(),
        }),
        _ => Err(crate::PipelineError::WrongMessage {
            input: "depth",
            got: kind(m),
        }),
    }
}

/// The Bottle of a message (skeletons, faces, speech over YARP).
pub(super) fn bottle_of(m: &Msg, port: &'static str) -> Result<Vec<Value>> {
    match m {
        Msg::Yarp(r) => r
            .bottle()
            .map_err(|source| crate::PipelineError::Message { port, source }),
        _ => Err(crate::PipelineError::WrongMessage {
            input: port,
            got: kind(m),
        }),
    }
}

fn kind(m: &Msg) -> &'static str {
    match m {
        Msg::Yarp(_) => "a YARP message",
        Msg::Rgb { .. } => "a colour image",
        Msg::Depth { .. } => "a depth image",
        Msg::Text { .. } => "text",
        Msg::Heard(_) => "heard audio",
        Msg::Bad { .. } => "a bad image",
    }
}
