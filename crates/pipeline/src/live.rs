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
//! | `detections:o` | out | `((x_min y_min x_max y_max score label) ...)`, score > 0, per frame once a class is known |
//! | `annotations:o` | out | `(frame label x_min y_min x_max y_max)` for every collected frame |
//! | `gaze/angles:o` | out | iKinGazeCtrl `angles:i`: `abs azimuth elevation vergence` |
//! | `gaze/mono:o` | out | iKinGazeCtrl `mono:i`: `left u v z` |
//! | `speech:o` | out | text for iSpeak |
//! | `rpc` | rpc | `help`, `status`, `train <label>`, `forget <label>`, `forget all`, `save [path]`, `load [path]`, `quit` |
//!
//! Frames pair by Stamp sequence number when the inputs carry Stamps (as a replay and iCub's
//! grabbers do), else by arrival. Skeletons and face embeddings come on `skeleton:i` and
//! `faces:i` (from a replay, yarpOpenPose, or any module that computes them), or, with a
//! [`PeoplePerceiver`] given to [`run_with`] (`socialteach run --perceive`), from the camera
//! image itself, and the two ports are then not read; without embeddings the teacher is never
//! recognised, which `status` reports.

use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;
use socialteach_detect::features::ClassicalFeatures;
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{ClassData, DetectorParams, OnlineDetector, Runtime, TrainImage, View};
use socialteach_social::SocialCues;
use socialteach_types::{DepthImage, Frame, Intrinsics, Label, Rgb8Image, Skeleton};
use socialteach_yarp::{Image, NameServer, PixelType, Port, PortOptions, Received, Value};

use crate::machine::{Action, Command, MachineParams, Speaker, Utterance};
use crate::teach::{Annotation, Learner, LogEvent, Method, Stepper};
use crate::{yarp_err, PipelineError, Result};

/// How the live loop runs.
#[derive(Clone, Debug)]
pub struct LiveConfig {
    /// Port name prefix.
    pub prefix: String,
    pub method: Method,
    pub machine: MachineParams,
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
    /// Stop when no frame came for this long (after the first).
    pub idle_stop_s: Option<f64>,
    /// Where the trace, events, annotations and model go.
    pub out: Option<PathBuf>,
    /// A detector model to start from (`load` with no path loads it again).
    pub model: Option<PathBuf>,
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
            out: None,
            model: None,
        }
    }
}

/// What a live run did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LiveSummary {
    pub frames: usize,
    /// Frames skipped for bad input (each logged with the reason).
    pub bad_frames: usize,
    /// Images skipped because their depth partner (same Stamp) did not arrive within the
    /// pairing wait while depth:i was otherwise streaming: a message lost or late in transit,
    /// not bad input. Each is logged as `unpaired`.
    pub unpaired_frames: usize,
    pub annotations: usize,
    pub labels: Vec<String>,
    pub heard: Vec<String>,
    pub said: Vec<String>,
    pub detections_sent: usize,
    pub final_state: String,
    pub train_s: Vec<(String, f64)>,
    /// Images that arrived on rgb:i, and those replaced by a newer one before the loop took
    /// them (the loop was busy: latest-frame semantics).
    pub rgb_received: u64,
    pub rgb_dropped: u64,
    /// With a perceiver: the people it found over all frames, and its median time per frame.
    pub perceived_people: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub perceive_ms_median: Option<f64>,
    #[serde(skip)]
    pub perceive_ms: Vec<f64>,
}

struct Rpc {
    request: Vec<Value>,
    reply: Sender<Vec<Value>>,
}

struct Inputs {
    rgb: Port,
    depth: Port,
    skeleton: Port,
    faces: Port,
    speech: Port,
}

struct Outputs {
    detections: Port,
    annotations: Port,
    angles: Port,
    mono: Port,
    speech: Port,
}

/// How long an image waits for the depth, skeletons and faces with its Stamp.
const PAIRING_WAIT: Duration = Duration::from_millis(500);

/// Messages of one input kept until paired with an rgb frame.
#[derive(Default)]
struct Latest {
    queue: VecDeque<Received>,
    ever: bool,
}

impl Latest {
    fn pull(&mut self, port: &Port) -> Result<()> {
        while let Some(m) = port.read(Duration::ZERO).map_err(yarp_err)? {
            self.ever = true;
            self.queue.push_back(m);
            while self.queue.len() > 8 {
                self.queue.pop_front();
            }
        }
        Ok(())
    }

    /// The message for Stamp `seq` (or the newest when stamps are absent), once it is here.
    fn take(&mut self, seq: Option<i64>) -> Option<Received> {
        match seq {
            Some(s) => {
                while self
                    .queue
                    .front()
                    .is_some_and(|m| m.stamp().is_some_and(|st| st.seq < s))
                {
                    self.queue.pop_front();
                }
                match self.queue.front() {
                    Some(m) if m.stamp().is_none_or(|st| st.seq == s) => self.queue.pop_front(),
                    _ => None,
                }
            }
            None => self.queue.pop_back().inspect(|_| self.queue.clear()),
        }
    }
}

/// Converts a YARP image to RGB.
pub fn to_rgb(img: &Image) -> Result<Rgb8Image> {
    let (w, h) = (img.width as u32, img.height as u32);
    let data = match img.pixel {
        PixelType::Rgb => img.data.clone(),
        PixelType::Bgr => img
            .data
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect(),
        PixelType::Rgba => img
            .data
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        PixelType::Mono => img.data.iter().flat_map(|&g| [g, g, g]).collect(),
        other => {
            return Err(PipelineError::Input(format!(
                "rgb:i got a [{}] image; expected rgb, bgr, rgba or mono",
                other.vocab()
            )))
        }
    };
    Rgb8Image::from_raw(w, h, data).map_err(|e| PipelineError::Input(format!("rgb:i: {e}")))
}

/// Converts a YARP depth image (float metres or mono16 millimetres); NaN, infinite and
/// negative depths become invalid (0). Returns the map and how many pixels were replaced.
pub fn to_depth(img: &Image) -> Result<(DepthImage, usize)> {
    let (w, h) = (img.width as u32, img.height as u32);
    let bad = |e: socialteach_types::TypesError| PipelineError::Input(format!("depth:i: {e}"));
    match img.pixel {
        PixelType::Float => {
            DepthImage::from_metres_sanitised(w, h, img.to_f32().unwrap_or_default()).map_err(bad)
        }
        PixelType::Mono16 => DepthImage::from_millimetres(w, h, &img.to_u16().unwrap_or_default())
            .map(|d| (d, 0))
            .map_err(bad),
        other => Err(PipelineError::Input(format!(
            "depth:i got a [{}] image; expected float metres [dec] or millimetres [mo16]",
            other.vocab()
        ))),
    }
}

/// Face embeddings per skeleton: `((f ...) () ...)`.
pub fn parse_faces(values: &[Value], people: usize) -> Result<Vec<Option<Vec<f32>>>> {
    let list = match values {
        [Value::List(l)] => l.as_slice(),
        [] => &[],
        _ => values,
    };
    if list.len() != people {
        return Err(PipelineError::Input(format!(
            "faces:i has {} embeddings for {people} skeletons",
            list.len()
        )));
    }
    list.iter()
        .enumerate()
        .map(|(i, v)| match v {
            Value::List(e) if e.is_empty() => Ok(None),
            Value::List(e) => e
                .iter()
                .map(|x| {
                    x.as_f64()
                        .filter(|f| f.is_finite())
                        .map(|f| f as f32)
                        .ok_or_else(|| {
                            PipelineError::Input(format!(
                                "faces:i embedding {i} holds a {} that is not a finite number",
                                x.kind()
                            ))
                        })
                })
                .collect::<Result<Vec<f32>>>()
                .map(Some),
            other => Err(PipelineError::Input(format!(
                "faces:i item {i} is a {}, not a list",
                other.kind()
            ))),
        })
        .collect()
}

/// The embeddings as a Bottle (what a replay sends).
pub fn faces_bottle(faces: &[Option<Vec<f32>>]) -> Vec<Value> {
    vec![Value::List(
        faces
            .iter()
            .map(|f| {
                Value::List(
                    f.iter()
                        .flatten()
                        .map(|&x| Value::Float(f64::from(x)))
                        .collect(),
                )
            })
            .collect(),
    )]
}

/// A recogniser's confidence on `speech:i` below this makes the robot confirm what it heard.
pub const SURE_SPEECH: f64 = 0.5;

/// What `speech:i` carries: the words, and optionally a last number in [0, 1], the
/// recogniser's confidence (`"this is the mug" 0.42`).
fn speech_of(values: &[Value]) -> (String, Option<f64>) {
    match values.split_last() {
        Some((Value::Float(c), words)) if !words.is_empty() && (0.0..=1.0).contains(c) => {
            (text_of(words), Some(*c))
        }
        _ => (text_of(values), None),
    }
}

fn text_of(values: &[Value]) -> String {
    values
        .iter()
        .map(|v| match v {
            Value::Str(s) | Value::Vocab(s) => s.clone(),
            other => socialteach_yarp::to_text(std::slice::from_ref(other)),
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Collects features of annotated frames as they come and trains the detector on `Train`.
struct LiveLearner {
    detector: OnlineDetector,
    params: DetectorParams,
    features: ClassicalFeatures,
    proposals: DepthProposals,
    data: std::collections::BTreeMap<String, ClassData>,
    trained: Vec<(String, f64)>,
}

impl Learner for LiveLearner {
    fn collected(&mut self, frame: &Frame, a: &Annotation) -> Result<()> {
        let view = View {
            rgb: &frame.rgb,
            depth: Some(&frame.depth),
            intrinsics: &frame.intrinsics,
        };
        let mut rt = Runtime {
            proposals: &mut self.proposals,
            features: &mut self.features,
        };
        let d = rt.prepare(
            &[TrainImage {
                view,
                boxes: vec![a.bbox],
            }],
            &self.params,
        )?;
        self.data.entry(a.label.clone()).or_default().append(d);
        Ok(())
    }

    fn train(&mut self, label: &str) -> Result<()> {
        let Some(data) = self.data.get(label) else {
            return Err(PipelineError::Input(format!(
                "no annotated frames of {label} to train on"
            )));
        };
        let l = Label::new(label).map_err(|e| PipelineError::Input(e.to_string()))?;
        let r = self.detector.add_class(&l, data)?;
        self.trained.push((label.to_string(), r.train_s));
        Ok(())
    }
}

pub use socialteach_perception::{People, PeoplePerceiver};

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
    let p = |s: &str| format!("{}/{s}", config.prefix);
    let open = |name: &str, opts: PortOptions| Port::open(ns, &p(name), opts).map_err(yarp_err);
    let inputs = Inputs {
        rgb: open("rgb:i", PortOptions::input(1))?,
        depth: open("depth:i", PortOptions::input(4))?,
        skeleton: open("skeleton:i", PortOptions::input(4))?,
        faces: open("faces:i", PortOptions::input(4))?,
        speech: open("speech:i", PortOptions::input(16))?,
    };
    let outputs = Outputs {
        detections: open("detections:o", PortOptions::output())?,
        annotations: open("annotations:o", PortOptions::strict_output(256))?,
        angles: open("gaze/angles:o", PortOptions::output())?,
        mono: open("gaze/mono:o", PortOptions::output())?,
        speech: open("speech:o", PortOptions::strict_output(64))?,
    };
    let (rpc_tx, rpc_rx) = channel::<Rpc>();
    let rpc_tx = std::sync::Mutex::new(rpc_tx);
    let rpc = open(
        "rpc",
        PortOptions::rpc(move |req| {
            let (tx, rx) = channel();
            let sent = rpc_tx
                .lock()
                .map(|s| {
                    s.send(Rpc {
                        request: req.values.to_vec(),
                        reply: tx,
                    })
                    .is_ok()
                })
                .unwrap_or(false);
            if !sent {
                return vec![Value::Vocab("fail".into()), Value::Str("stopping".into())];
            }
            rx.recv_timeout(Duration::from_secs(30))
                .unwrap_or_else(|_| {
                    vec![
                        Value::Vocab("fail".into()),
                        Value::Str("busy (training?) for 30 s; try again".into()),
                    ]
                })
        }),
    )?;
    for (kind, src) in &config.sources {
        let port = match kind.as_str() {
            "rgb" => &inputs.rgb,
            "depth" => &inputs.depth,
            "skeleton" => &inputs.skeleton,
            "faces" => &inputs.faces,
            "speech" => &inputs.speech,
            other => {
                return Err(PipelineError::Input(format!(
                    "unknown source kind {other:?} (rgb, depth, skeleton, faces, speech)"
                )))
            }
        };
        port.subscribe(src).map_err(yarp_err)?;
    }
    for (kind, dst) in &config.sinks {
        let port = match kind.as_str() {
            "detections" => &outputs.detections,
            "annotations" => &outputs.annotations,
            "gaze/angles" => &outputs.angles,
            "gaze/mono" => &outputs.mono,
            "speech" => &outputs.speech,
            other => {
                return Err(PipelineError::Input(format!(
                    "unknown sink kind {other:?} (detections, annotations, gaze/angles, gaze/mono, speech)"
                )))
            }
        };
        port.connect(dst).map_err(yarp_err)?;
    }
    let result = run_loop(cues, config, stop, &inputs, &outputs, &rpc_rx, perceiver);
    drop(rpc);
    result
}

struct EventLog {
    file: Option<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
}

impl EventLog {
    fn open(out: Option<&Path>) -> Result<Self> {
        let Some(dir) = out else {
            return Ok(Self {
                file: None,
                path: PathBuf::new(),
            });
        };
        std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
        let path = dir.join("events.jsonl");
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| PipelineError::io(&path, e))?;
        Ok(Self {
            file: Some(std::io::BufWriter::new(f)),
            path,
        })
    }

    fn write(&mut self, events: &[LogEvent]) -> Result<()> {
        if let Some(f) = &mut self.file {
            for e in events {
                let line =
                    serde_json::to_string(e).map_err(|e| PipelineError::io(&self.path, e))?;
                writeln!(f, "{line}").map_err(|e| PipelineError::io(&self.path, e))?;
            }
            // One flush per frame: a crash loses at most the frame being processed.
            f.flush().map_err(|e| PipelineError::io(&self.path, e))?;
        }
        Ok(())
    }
}

fn run_loop(
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
    inputs: &Inputs,
    outputs: &Outputs,
    rpc: &Receiver<Rpc>,
    mut perceiver: Option<&mut dyn PeoplePerceiver>,
) -> Result<LiveSummary> {
    cues.reset();
    let fe = ClassicalFeatures::new();
    let detector = match &config.model {
        Some(m) if m.exists() => OnlineDetector::load(m)?,
        _ => OnlineDetector::new(config.detector.clone(), &fe)?,
    };
    let mut learner = LiveLearner {
        detector,
        params: config.detector.clone(),
        features: fe,
        proposals: DepthProposals::new(DepthProposalParams::default())?,
        data: Default::default(),
        trained: Vec::new(),
    };
    let mut stepper = Stepper::new(config.method, config.machine);
    let mut log = EventLog::open(config.out.as_deref())?;
    let mut sum = LiveSummary::default();
    let mut depth = Latest::default();
    let mut skel = Latest::default();
    let mut faces = Latest::default();
    let start = Instant::now();
    let mut last_frame = Instant::now();
    let mut last_t = f64::NEG_INFINITY;
    let mut counter: u64 = 0;
    let mut pending: VecDeque<Utterance> = VecDeque::new();
    let mut quit = false;
    let mut annotations: Vec<Annotation> = Vec::new();
    while !stop.load(Ordering::SeqCst) && !quit {
        while let Ok(r) = rpc.try_recv() {
            let reply = rpc_command(
                &r.request,
                &mut learner,
                &stepper,
                &sum,
                &mut pending,
                &mut quit,
                config,
            );
            if r.reply.send(reply).is_err() {
                // The rpc connection closed before its reply: there is no one to tell.
            }
        }
        let Some(msg) = inputs
            .rgb
            .read(Duration::from_millis(100))
            .map_err(yarp_err)?
        else {
            if let Some(idle) = config.idle_stop_s {
                if sum.frames > 0 && last_frame.elapsed().as_secs_f64() > idle {
                    break;
                }
            }
            continue;
        };
        last_frame = Instant::now();
        let stamp = msg.stamp();
        let seq = stamp.map(|s| s.seq);
        // Wait (briefly) for the depth, skeletons and faces of this frame.
        let deadline = Instant::now() + PAIRING_WAIT;
        let (d, s, f) = loop {
            depth.pull(&inputs.depth)?;
            if perceiver.is_none() {
                skel.pull(&inputs.skeleton)?;
                faces.pull(&inputs.faces)?;
            }
            let arrived = |l: &Latest| -> bool {
                match seq {
                    Some(q) => l
                        .queue
                        .iter()
                        .any(|m| m.stamp().is_none_or(|st| st.seq >= q)),
                    None => !l.queue.is_empty(),
                }
            };
            // Skeletons and faces are waited for once they have ever come; depth always (a
            // frame needs it, and the first image may come before the first depth image).
            let ready = |l: &Latest| -> bool { !l.ever || arrived(l) };
            if (arrived(&depth) && ready(&skel) && ready(&faces)) || Instant::now() >= deadline {
                break (depth.take(seq), skel.take(seq), faces.take(seq));
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        let t = stamp
            .map_or_else(|| start.elapsed().as_secs_f64(), |s| s.time)
            .max(last_t);
        last_t = t;
        counter += 1;
        let id = seq.map_or(counter, |s| s.max(0) as u64);
        if d.is_none() && depth.ever {
            // depth:i streams, but not this frame's image: skip it without calling it bad.
            sum.unpaired_frames += 1;
            log.write(&[LogEvent {
                t_ms: (t * 1000.0).round() as i64,
                frame: id,
                kind: "unpaired".into(),
                detail: serde_json::json!({
                    "missing": "depth:i",
                    "waited_ms": PAIRING_WAIT.as_millis() as u64,
                }),
            }])?;
            continue;
        }
        // The frame, its people from the ports or, with a perceiver, from the image.
        let built = build_frame(config, id, t, &msg, d.as_ref(), s.as_ref(), f.as_ref()).and_then(
            |(frame, skeletons, faces)| match perceiver.as_deref_mut() {
                None => Ok((frame, skeletons, faces)),
                Some(p) => {
                    let t0 = Instant::now();
                    let (sk, fs) = p
                        .people(&frame.rgb)
                        .map_err(|e| PipelineError::Input(format!("perception: {e}")))?;
                    if sk.len() != fs.len() {
                        return Err(PipelineError::Input(format!(
                            "perception: {} embeddings for {} skeletons",
                            fs.len(),
                            sk.len()
                        )));
                    }
                    sum.perceived_people += sk.len();
                    sum.perceive_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                    Ok((frame, sk, fs))
                }
            },
        );
        let (frame, skeletons, face_list) = match built {
            Ok(x) => x,
            Err(e) => {
                sum.bad_frames += 1;
                log.write(&[LogEvent {
                    t_ms: (t * 1000.0).round() as i64,
                    frame: id,
                    kind: "bad_input".into(),
                    detail: serde_json::json!({ "error": e.to_string() }),
                }])?;
                continue;
            }
        };
        // Speech heard on speech:i (no speaker localisation: accepted while engaged).
        while let Some(m) = inputs.speech.read(Duration::ZERO).map_err(yarp_err)? {
            let (text, confidence) = m.bottle().map(|v| speech_of(&v)).unwrap_or_default();
            sum.heard.push(text.clone());
            match crate::machine::parse_command(&text) {
                Some(command) => pending.push_back(Utterance {
                    command,
                    speaker: Speaker::Unknown,
                    confident: confidence.is_none_or(|c| c >= SURE_SPEECH),
                }),
                None => log.write(&[LogEvent {
                    t_ms: (t * 1000.0).round() as i64,
                    frame: id,
                    kind: "speech_not_understood".into(),
                    detail: serde_json::json!({ "text": text }),
                }])?,
            }
        }
        let said = pending.pop_front();
        let out = stepper.step(
            cues,
            &frame,
            &skeletons,
            &face_list,
            said.as_ref(),
            &mut learner,
        )?;
        sum.frames += 1;
        for g in &out.gaze {
            outputs.angles.write(std::slice::from_ref(&g.angles));
            outputs.mono.write(&[
                Value::Str("left".into()),
                Value::Float(g.u),
                Value::Float(g.v),
                Value::Float(g.z_m),
            ]);
        }
        for a in &out.actions {
            match a {
                Action::Say { text } => {
                    outputs.speech.write(&[Value::Str(text.clone())]);
                    sum.said.push(text.clone());
                }
                Action::Forget { label } => {
                    // "Forget the X" for an X the detector does not know: said in the log.
                    if let Err(e) = learner.detector.forget(label) {
                        log.write(&[LogEvent {
                            t_ms: (t * 1000.0).round() as i64,
                            frame: id,
                            kind: "forget_failed".into(),
                            detail: serde_json::json!({ "label": label, "error": e.to_string() }),
                        }])?;
                    }
                    learner.data.remove(label);
                }
                Action::ForgetAll => {
                    for l in learner
                        .detector
                        .labels()
                        .iter()
                        .map(|s| s.to_string())
                        .collect::<Vec<_>>()
                    {
                        if let Err(e) = learner.detector.forget(&l) {
                            log.write(&[LogEvent {
                                t_ms: (t * 1000.0).round() as i64,
                                frame: id,
                                kind: "forget_failed".into(),
                                detail: serde_json::json!({ "label": l, "error": e.to_string() }),
                            }])?;
                        }
                    }
                    learner.data.clear();
                }
                _ => {}
            }
        }
        if let Some(a) = &out.annotation {
            let b = a.bbox;
            outputs.annotations.write(&[
                Value::Int(a.frame_id as i64),
                Value::Str(a.label.clone()),
                Value::Float(b.x0),
                Value::Float(b.y0),
                Value::Float(b.x1),
                Value::Float(b.y1),
            ]);
            annotations.push(a.clone());
        }
        log.write(&out.events)?;
        // Detections on every frame once a class is known, except while collecting.
        let collecting = out
            .actions
            .iter()
            .any(|a| matches!(a, Action::Collect { .. }));
        if !learner.detector.classes.is_empty() && !collecting {
            let view = View {
                rgb: &frame.rgb,
                depth: Some(&frame.depth),
                intrinsics: &frame.intrinsics,
            };
            let mut rt = Runtime {
                proposals: &mut learner.proposals,
                features: &mut learner.features,
            };
            let dets = rt.detect(&learner.detector, &view)?;
            // Above the classifiers' decision boundary only.
            let list: Vec<Value> = dets
                .iter()
                .filter(|d| d.score > 0.0)
                .map(|d| {
                    Value::List(vec![
                        Value::Float(d.bbox.x0),
                        Value::Float(d.bbox.y0),
                        Value::Float(d.bbox.x1),
                        Value::Float(d.bbox.y1),
                        Value::Float(d.score),
                        Value::Str(d.label.to_string()),
                    ])
                })
                .collect();
            outputs.detections.write(&[Value::List(list)]);
            sum.detections_sent += 1;
        }
        if config.max_frames.is_some_and(|m| sum.frames >= m) {
            break;
        }
    }
    let st = inputs.rgb.stats();
    sum.rgb_received = st.received;
    sum.rgb_dropped = st.dropped_in;
    sum.annotations = annotations.len();
    sum.labels = learner
        .detector
        .labels()
        .iter()
        .map(|s| s.to_string())
        .collect();
    sum.final_state = format!("{:?}", stepper.machine().state());
    if !sum.perceive_ms.is_empty() {
        let mut v = sum.perceive_ms.clone();
        v.sort_by(f64::total_cmp);
        sum.perceive_ms_median = Some(v[v.len() / 2]);
    }
    sum.train_s = learner.trained.clone();
    if let Some(dir) = &config.out {
        let write = |name: &str, v: &dyn erased::Json| -> Result<()> {
            let path = dir.join(name);
            crate::write_json_atomic(&path, &v.json())
        };
        write("trace.json", &stepper.machine().trace().to_vec())?;
        write("annotations.json", &annotations)?;
        write("summary.json", &sum)?;
        if !learner.detector.classes.is_empty() {
            learner.detector.save(&dir.join("model.json"))?;
        }
    }
    Ok(sum)
}

mod erased {
    /// A value that can be written as JSON (object-safe).
    pub trait Json {
        fn json(&self) -> serde_json::Value;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> serde_json::Value {
            serde_json::to_value(self).unwrap_or_default()
        }
    }
}

type Built = (Frame, Vec<Skeleton>, Vec<Option<Vec<f32>>>);

fn build_frame(
    config: &LiveConfig,
    id: u64,
    t: f64,
    rgb: &Received,
    depth: Option<&Received>,
    skel: Option<&Received>,
    faces: Option<&Received>,
) -> Result<Built> {
    let rgb_img = to_rgb(
        &rgb.image()
            .map_err(|e| PipelineError::Input(format!("rgb:i: {e}")))?,
    )?;
    let Some(depth) = depth else {
        return Err(PipelineError::Input(
            "no depth image on depth:i (is a depth source connected to it?)".into(),
        ));
    };
    let (depth_img, _) = to_depth(
        &depth
            .image()
            .map_err(|e| PipelineError::Input(format!("depth:i: {e}")))?,
    )?;
    let intr = config
        .intrinsics
        .unwrap_or_default()
        .scaled(rgb_img.width(), rgb_img.height());
    let frame = Frame::new(id, t, rgb_img, depth_img, intr)
        .map_err(|e| PipelineError::Input(format!("frame {id}: {e}")))?;
    let skeletons = match skel {
        Some(m) => {
            let v = m
                .bottle()
                .map_err(|e| PipelineError::Input(format!("skeleton:i: {e}")))?;
            socialteach_formats::yarp_openpose::parse_bottle(
                &socialteach_yarp::to_text(&v),
                Path::new("skeleton:i"),
            )?
        }
        None => Vec::new(),
    };
    let face_list = match faces {
        Some(m) => parse_faces(
            &m.bottle()
                .map_err(|e| PipelineError::Input(format!("faces:i: {e}")))?,
            skeletons.len(),
        )?,
        None => vec![None; skeletons.len()],
    };
    Ok((frame, skeletons, face_list))
}

fn ok(v: Vec<Value>) -> Vec<Value> {
    let mut r = vec![Value::Vocab("ok".into())];
    r.extend(v);
    r
}

fn fail(msg: &str) -> Vec<Value> {
    vec![Value::Vocab("fail".into()), Value::Str(msg.into())]
}

const HELP: &[&str] = &[
    "help: this list",
    "status: state, frames, labels",
    "train <label>: learn the object the teacher shows (as if they said \"this is the <label>\")",
    "forget <label> | forget all: remove one or every learnt object",
    "save [path]: write the detector model",
    "load [path]: read a detector model",
    "quit: stop the loop (the trace and model are written)",
];

fn rpc_command(
    req: &[Value],
    learner: &mut LiveLearner,
    stepper: &Stepper,
    sum: &LiveSummary,
    pending: &mut VecDeque<Utterance>,
    quit: &mut bool,
    config: &LiveConfig,
) -> Vec<Value> {
    let words: Vec<String> = req
        .iter()
        .map(|v| match v {
            Value::Str(s) | Value::Vocab(s) => s.clone(),
            other => socialteach_yarp::to_text(std::slice::from_ref(other)),
        })
        .collect();
    let arg = words.get(1).cloned();
    let default_model = || {
        config
            .model
            .clone()
            .or_else(|| config.out.as_ref().map(|d| d.join("model.json")))
    };
    match words.first().map(String::as_str) {
        Some("help") => HELP.iter().map(|s| Value::Str(s.to_string())).collect(),
        Some("status") => ok(vec![
            Value::List(vec![
                Value::Str("state".into()),
                Value::Str(format!("{:?}", stepper.machine().state())),
            ]),
            Value::List(vec![
                Value::Str("frames".into()),
                Value::Int(sum.frames as i64),
            ]),
            Value::List(
                std::iter::once(Value::Str("labels".into()))
                    .chain(
                        learner
                            .detector
                            .labels()
                            .iter()
                            .map(|l| Value::Str(l.to_string())),
                    )
                    .collect(),
            ),
        ]),
        Some("train") => match arg {
            Some(l) if Label::new(&l).is_ok() => {
                pending.push_back(Utterance::sure(
                    Command::ThisIs(l.clone()),
                    Speaker::Teacher,
                ));
                ok(vec![Value::Str(l)])
            }
            Some(l) => fail(&format!("{l:?} is not a valid label")),
            None => fail("train needs a label"),
        },
        Some("forget") => match arg.as_deref() {
            Some("all") => {
                pending.push_back(Utterance::sure(Command::ForgetAll, Speaker::Teacher));
                ok(vec![])
            }
            Some(l) => {
                if learner.detector.labels().contains(&l) {
                    pending.push_back(Utterance::sure(
                        Command::Forget(l.to_string()),
                        Speaker::Teacher,
                    ));
                    ok(vec![Value::Str(l.into())])
                } else {
                    fail(&format!("{l} is not a known object"))
                }
            }
            None => fail("forget needs a label or all"),
        },
        Some("save") => match arg.map(PathBuf::from).or_else(default_model) {
            Some(p) => match learner.detector.save(&p) {
                Ok(()) => ok(vec![Value::Str(p.display().to_string())]),
                Err(e) => fail(&e.to_string()),
            },
            None => fail("save needs a path (no --model or --out given)"),
        },
        Some("load") => match arg.map(PathBuf::from).or_else(default_model) {
            Some(p) => match OnlineDetector::load(&p) {
                Ok(d) => {
                    learner.detector = d;
                    ok(vec![Value::Str(p.display().to_string())])
                }
                Err(e) => fail(&e.to_string()),
            },
            None => fail("load needs a path"),
        },
        Some("quit") => {
            *quit = true;
            ok(vec![])
        }
        Some(other) => fail(&format!("unknown command {other:?}; try help")),
        None => fail("empty request; try help"),
    }
}

/// Keeps the loop's stop flag for a Ctrl-C handler.
pub fn stop_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}
