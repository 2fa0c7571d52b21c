//! The teacher-learner loop live over YARP, with iCub's port names and formats.
//!
//! Ports (prefix `/socialteach` by default):
//!
//! | port | direction | content |
//! |---|---|---|
//! | `rgb:i` | in | `yarp::sig::Image` rgb / bgr / rgba / mono (iCub grabber, RealSense `rgbImage:o`), optional Stamp |
//! | `depth:i` | in | float image in metres (`depthImage:o`) or mono16 in millimetres, aligned with rgb |
//! | `skeleton:i` | in | yarpOpenPose `target:o` bottles |
//! | `faces:i` | in | one face embedding per skeleton, same order: `((f f ...) () ...)`, `()` = no face |
//! | `speech:i` | in | recognised speech as text (`"this is the mug"`) |
//! | `audio:i` | in | `yarp::sig::Sound` from a microphone (`AudioRecorderWrapper`'s `/microphone/audio:o`), heard by the loop's own listener ([`Hearing`]) when `--from audio=PORT` is given |
//! | `detections:o` | out | `((x_min y_min x_max y_max score label) ...)`, score > 0, per frame once a class is known, with the frame's Stamp |
//! | `annotations:o` | out | `(frame label x_min y_min x_max y_max)` for every collected frame |
//! | `gaze/angles:o` | out | iKinGazeCtrl `angles:i`: `abs azimuth elevation vergence` |
//! | `gaze/mono:o` | out | iKinGazeCtrl `mono:i`: `left u v z` |
//! | `speech:o` | out | text for iSpeak |
//! | `state:o` | out | `(frame state (said ...))` after every frame (`skipped` when not stepped), with its Stamp |
//! | `rpc` | rpc | `help`, `status`, `train <label>`, `forget <label>`, `forget all`, `teachers`, `enrol <name>`, `forget teacher <name>`, `save [path]`, `load [path]`, `quit` |
//!
//! Frames pair by Stamp sequence number when the inputs carry Stamps (as a replay and iCub's
//! grabbers do), else by arrival. Skeletons and face embeddings come on `skeleton:i` and
//! `faces:i` (from a replay, yarpOpenPose, or any module that computes them), or, with a
//! [`PeoplePerceiver`] given to [`run_with`] (`socialteach run --perceive`), from the camera
//! image itself, and the two ports are then not read; without embeddings the teacher is never
//! recognised, which `status` reports.
//!
//! Teachers are enrolled on line ("I am NAME" on `speech:i`, or rpc `enrol NAME`) and, with
//! [`LiveConfig::teachers`], kept in a teachers file ([`socialteach_social::teachers`])
//! rewritten after each enrolment and each "forget teacher NAME".

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use serde::Serialize;
use socialteach_detect::DetectorParams;
use socialteach_social::SocialCues;
use socialteach_types::Intrinsics;
use socialteach_yarp::NameServer;

use crate::machine::MachineParams;
use crate::teach::Method;
use crate::Result;

mod convert;
pub(crate) mod events;
pub(crate) mod frame;
pub mod hearing;

mod main_loop;
mod ports;
pub(crate) mod remote;
pub(crate) mod rpc;
pub mod transport;

pub use convert::{
    detections_bottle, faces_bottle, parse_detections, parse_faces, to_depth, to_rgb, SURE_SPEECH,
};
pub use hearing::{Hearing, HearingParams};
pub use socialteach_perception::{People, PeoplePerceiver};

/// The default of [`LiveConfig::pairing_wait_s`], seconds.
pub const PAIRING_WAIT_S: f64 = 0.5;

/// How the live loop runs.
#[derive(Clone, Debug)]
pub struct LiveConfig {
    /// Port name prefix.
    pub prefix: String,
    /// How the robot segments the shown object.
    pub method: Method,
    /// The state machine's parameters.
    pub machine: MachineParams,
    /// The detector's parameters.
    pub detector: DetectorParams,
    /// Camera intrinsics; default: the D435 at the image's size.
    pub intrinsics: Option<Intrinsics>,
    /// Source ports to subscribe to (`rgb`, `depth`, `skeleton`, `faces`, `speech`).
    pub sources: Vec<(String, String)>,
    /// Reader ports to send to (`detections`, `annotations`, `gaze/angles`, `gaze/mono`,
    /// `speech`), e.g. `/iKinGazeCtrl/angles:i`, `/iSpeak`.
    pub sinks: Vec<(String, String)>,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
    /// Stop when no frame came for this long (after the first) while the loop was free to take
    /// one.
    pub idle_stop_s: Option<f64>,
    /// How long an image waits for the depth, skeletons and faces of its Stamp, seconds
    /// (0.5 by default); longer than the people's source takes to perceive an image (a
    /// perception module on another machine), shorter than it takes to notice one gone.
    pub pairing_wait_s: f64,
    /// Where the trace, events, annotations and model go.
    pub out: Option<PathBuf>,
    /// A detector model to start from (`load` with no path loads it again).
    pub model: Option<PathBuf>,
    /// The teachers file, rewritten whenever a teacher is enrolled or forgotten.
    pub teachers: Option<PathBuf>,
    /// A detection module's prefix (`socialteach detect --yarp`, `/socialteach/detection`)
    /// to use instead of the in-process detector.
    pub detector_module: Option<String>,
    /// How the loop hears audio, when an audio source is given.
    pub hearing: HearingParams,
}

/// The waits of the loop and of the detection module, seconds: the pairing wait 0 or more, the
/// idle stop more than 0.
pub(crate) fn check_waits(
    pairing_wait_s: f64,
    idle_stop_s: Option<f64>,
) -> std::result::Result<(), socialteach_types::params::ParamError> {
    use socialteach_types::params::{non_negative, positive};
    non_negative("pairing_wait_s (--pairing-wait)", pairing_wait_s)?;
    if let Some(s) = idle_stop_s {
        positive("idle_stop_s (--idle-stop)", s)?;
    }
    Ok(())
}

impl socialteach_types::params::ParamGuard for LiveConfig {
    type Checked = ();

    /// The waits in seconds (the pairing wait 0 or more, the idle stop more than 0), the
    /// detector's parameters and the hearing's.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        check_waits(self.pairing_wait_s, self.idle_stop_s)?;
        self.detector.check()?;
        self.hearing.check()?;
        self.machine.check()?;
        Ok(())
    }
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            prefix: "/socialteach".into(),
            method: Method::Ours,
            machine: MachineParams::default(),
            detector: DetectorParams::default(),
            intrinsics: None,
            sources: Vec::new(),
            sinks: Vec::new(),
            max_frames: None,
            idle_stop_s: None,
            pairing_wait_s: PAIRING_WAIT_S,
            out: None,
            model: None,
            teachers: None,
            detector_module: None,
            hearing: HearingParams::default(),
        }
    }
}

/// What a live run did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LiveSummary {
    /// Frames stepped.
    pub frames: usize,
    /// Frames skipped for bad input (each logged with the reason).
    pub bad_frames: usize,
    /// Images skipped because their depth or skeleton partner (same Stamp) did not arrive
    /// within the pairing wait while that port was otherwise streaming: a message lost or late
    /// in transit, not bad input. Each is logged as `unpaired`, naming the port.
    pub unpaired_frames: usize,
    /// Annotations collected.
    pub annotations: usize,
    /// Objects the detector knows at the end.
    pub labels: Vec<String>,
    /// Text heard on speech:i.
    pub heard: Vec<String>,
    /// Utterances the loop's own listener decoded (audio on `audio:i`, a ROS 2 audio topic,
    /// the sound card).
    pub utterances: usize,
    /// For each, from the end of the teacher's voice (as the audio's arrival tells) to the
    /// reading in the loop, milliseconds: the listener's hangover, the decoding and the wait
    /// for the next frame.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub heard_latency_ms: Vec<f64>,
    /// Audio chunks lost because the listener fell behind.
    pub audio_lost: u64,
    /// Text said on speech:o.
    pub said: Vec<String>,
    /// Frames whose detections were sent.
    pub detections_sent: usize,
    /// The machine's state at the end.
    pub final_state: String,
    /// Seconds each training took, per object.
    pub train_s: Vec<(String, f64)>,
    /// Images that arrived on rgb:i, and those replaced by a newer one before the loop took
    /// them (the loop was busy: latest-frame semantics).
    pub rgb_received: u64,
    /// See `rgb_received`.
    pub rgb_dropped: u64,
    /// With a perceiver: the people it found over all frames, and its median time per frame.
    pub perceived_people: usize,
    /// Without a perceiver: the people read from `skeleton:i` over all frames (from a replay,
    /// yarpOpenPose or `socialteach perceive --yarp`).
    pub port_people: usize,
    /// The perceiver's median time per frame, milliseconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub perceive_ms_median: Option<f64>,
    /// The perceiver's time per frame, milliseconds.
    #[serde(skip)]
    pub perceive_ms: Vec<f64>,
    /// The teachers known at the end (enrolled before or during the run).
    pub teachers: Vec<String>,
}

/// Opens the ports, runs until `stop` is set (or a configured limit), writes what it did.
pub fn run(
    ns: &NameServer,
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
) -> Result<LiveSummary> {
    run_with(ns, cues, config, stop, None)
}

/// [`run`], with the people perceived from each image by `perceiver` when one is given
/// (`skeleton:i` and `faces:i` are then not read).
pub fn run_with(
    ns: &NameServer,
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
    perceiver: Option<&mut dyn PeoplePerceiver>,
) -> Result<LiveSummary> {
    run_with_view(ns, cues, config, stop, perceiver, None)
}

/// A view beside the loop: everything the loop sends goes to `sink` too, and requests from
/// `requests` are served as the rpc port's.
#[derive(Clone, Copy)]
pub struct Beside<'a> {
    /// Where the loop's outputs go besides the transport.
    pub sink: &'a dyn transport::Sink,
    /// Requests from the view, when it takes commands.
    pub requests: Option<&'a std::sync::mpsc::Receiver<transport::Rpc>>,
}

impl std::fmt::Debug for Beside<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Beside")
    }
}

/// [`run_with`], with a view beside the loop.
pub fn run_with_view(
    ns: &NameServer,
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
    perceiver: Option<&mut dyn PeoplePerceiver>,
    beside: Option<Beside<'_>>,
) -> Result<LiveSummary> {
    let inputs = ports::open_inputs(ns, config)?;
    let outputs = ports::YarpOutputs::open(ns, config)?;
    let (rpc_port, requests) = rpc::open(ns, config)?;
    let learner = match &config.detector_module {
        Some(m) => {
            remote::LoopDetector::Remote(Box::new(remote::RemoteDetector::open(ns, config, m)?))
        }
        None => remote::LoopDetector::Local(Box::new(crate::learner::LiveLearner::new(
            &config.detector,
            config.model.as_deref(),
        )?)),
    };
    let tee;
    let sink: &dyn transport::Sink = match beside {
        Some(b) => {
            tee = transport::Tee(&outputs, b.sink);
            &tee
        }
        None => &outputs,
    };
    let io = main_loop::Io {
        inputs: &inputs,
        outputs: sink,
        requests: &requests,
        more_requests: beside.and_then(|b| b.requests),
    };
    let result = main_loop::run(cues, config, stop, io, learner, perceiver);
    drop(rpc_port);
    result
}

/// Another transport's side of the loop.
#[derive(Clone, Copy)]
pub struct Transport<'a> {
    /// Its inputs.
    pub inputs: &'a transport::Inputs,
    /// Where the loop's decisions go.
    pub outputs: &'a dyn transport::Sink,
    /// Its requests (train, forget, save, ...).
    pub requests: &'a std::sync::mpsc::Receiver<transport::Rpc>,
}

impl std::fmt::Debug for Transport<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Transport")
    }
}

/// The loop on another transport (the in-process detector; [`LiveConfig::sources`], `sinks`
/// and `detector_module` are YARP's and not used here).
pub fn run_on(
    transport: Transport<'_>,
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
    perceiver: Option<&mut dyn PeoplePerceiver>,
    beside: Option<Beside<'_>>,
) -> Result<LiveSummary> {
    let Transport {
        inputs,
        outputs,
        requests,
    } = transport;
    let learner = remote::LoopDetector::Local(Box::new(crate::learner::LiveLearner::new(
        &config.detector,
        config.model.as_deref(),
    )?));
    let tee;
    let sink: &dyn transport::Sink = match beside {
        Some(b) => {
            tee = transport::Tee(outputs, b.sink);
            &tee
        }
        None => outputs,
    };
    let io = main_loop::Io {
        inputs,
        outputs: sink,
        requests,
        more_requests: beside.and_then(|b| b.requests),
    };
    main_loop::run(cues, config, stop, io, learner, perceiver)
}

/// Keeps the loop's stop flag for a Ctrl-C handler.
pub fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}
