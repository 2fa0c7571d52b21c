//! The live loop over ROS 2 topics (DDS, through `ros2-client` on RustDDS: no ROS installation).
//!
//! In, with the ROS 2 realsense2_camera 4.x names by default ([`Topics`]): colour
//! `sensor_msgs/Image`, aligned depth `sensor_msgs/Image` (16UC1 millimetres or 32FC1 metres),
//! `sensor_msgs/CameraInfo` (the intrinsics; images wait for the first one), all with
//! `SensorDataQoS`; and recognised speech, `std_msgs/String` on `PREFIX/heard`.
//!
//! Out, under the prefix (`/socialteach` by default), with rclcpp's default QoS (reliable,
//! volatile, keep last 10):
//!
//! | topic | type | content |
//! |---|---|---|
//! | `detections` | `vision_msgs/Detection2DArray` | each frame's detections (score > 0) once a class is known, the image's stamp |
//! | `annotations` | `vision_msgs/Detection2DArray` | every collected frame's box, score 1 |
//! | `gaze_target` | `geometry_msgs/PointStamped` | where the robot looks, in the camera's optical frame, metres |
//! | `said` | `std_msgs/String` | what the robot says |
//! | `state` | `std_msgs/String` | `{"frame","time","state","said"}` after every frame; transient local, keep last 1 (a late subscriber gets the current state) |
//! | `people` | `socialteach_msgs/People` (ours, `msg/`) | the people, the teacher, eye contact, the hand, after every frame |
//! | `view/compressed` | `sensor_msgs/CompressedImage` | with `view`: the annotated view, JPEG (SensorDataQoS) |
//! | `reply` | `std_msgs/String` | the answer to each `command` |
//!
//! Commands (`train mug`, `forget all`, `save`, `status`: the rpc port's words) come as
//! `std_msgs/String` on `PREFIX/command`; each answer goes to `PREFIX/reply`.
//!
//! ROS 2 images carry no sequence number: colour images are numbered as they come, and each
//! depth image takes the number of the colour image nearest in time (within half the colour
//! period), which is how the loop pairs them.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, sync_channel, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use socialteach_pipeline::live::transport::{Inputs, Msg, Rpc, Silent, Sink, Source, View};
use socialteach_pipeline::teach::{Annotation, GazeTarget};
use socialteach_types::{Detection, Intrinsics};
use socialteach_yarp::{Stamp, Value};

use crate::bag::{to_depth, to_rgb, Topics};
use socialteach_pipeline::live::{Hearing, HearingParams};
use socialteach_speech::listen::{AudioIn, Chunk};

use crate::msgs::{
    AudioData, AudioInfo, CameraInfo, CompressedImage, Detection2D, Detection2DArray, Header,
    Image, People, Person, Point, PointStamped, RosMessage, StringMsg, Time,
};
use crate::view::{draw, jpeg, Overlay};
use crate::{Result, Ros2Error};

/// Where the loop meets ROS 2.
#[derive(Clone, Debug)]
pub struct Ros2Config {
    /// The DDS domain (ROS_DOMAIN_ID; 0 by default).
    pub domain: u16,
    /// The node's name.
    pub node: String,
    /// The prefix of the topics the loop owns (`/socialteach`).
    pub prefix: String,
    /// The camera's topics.
    pub topics: Topics,
    /// Whether to publish the annotated view (`PREFIX/view/compressed`, a JPEG a frame,
    /// encoded beside the loop).
    pub view: bool,
    /// A microphone's topic (`audio_common_msgs/AudioData`, as audio_common's
    /// `audio_capture_node` publishes on `audio`), heard by the loop's own listener; its
    /// format comes on `TOPIC_info` (`AudioInfo`), and until one comes it is taken to be
    /// audio_capture's default, 16 kHz mono S16LE.
    pub audio: Option<String>,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Ros2Config {
            domain: 0,
            node: "socialteach".into(),
            prefix: "/socialteach".into(),
            topics: Topics::default(),
            view: false,
            audio: None,
        }
    }
}

fn dds_err(what: &str, e: impl std::fmt::Debug) -> Ros2Error {
    Ros2Error::Dds {
        what: what.into(),
        detail: format!("{e:?}"),
    }
}

/// rclcpp's default QoS: reliable, volatile, keep last 10.
fn default_qos() -> QosProfile {
    QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 10 })
}

/// rclcpp's `SensorDataQoS`: best effort, volatile, keep last 5.
fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default().history(ros2_client::qos::History::KeepLast { depth: 5 })
}

/// The state topic's QoS: reliable, transient local, keep last 1.
fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .durability(ros2_client::qos::Durability::TransientLocal)
        .history(ros2_client::qos::History::KeepLast { depth: 1 })
}

/// A ROS 2 type name from `package/msg/Type`.
fn type_name(full: &str) -> MessageTypeName {
    let mut parts = full.split('/');
    let pkg = parts.next().unwrap_or_default();
    let ty = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, ty)
}

/// The topic `name` of message type `M`.
fn topic<M: RosMessage>(
    node: &Node,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic> {
    let n = Name::parse(name).map_err(|e| Ros2Error::Dds {
        what: format!("topic {name:?}"),
        detail: format!("{e:?}"),
    })?;
    node.create_topic(&n, type_name(M::NAME), qos)
        .map_err(|e| dds_err(&format!("topic {name}"), e))
}

fn subscribe<M: RosMessage + 'static>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_subscription(&t, Some(qos))
        .map_err(|e| dds_err(&format!("cannot subscribe to {name}"), e))
}

fn publisher<M: RosMessage>(node: &mut Node, name: &str, qos: QosProfile) -> Result<Publisher<M>> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_publisher(&t, Some(qos))
        .map_err(|e| dds_err(&format!("cannot publish {name}"), e))
}

/// What the view's encoder gets: the header, the image and what to draw on it.
type ViewJob = (Header, socialteach_types::Rgb8Image, Overlay);

/// A thread that draws and encodes the view and publishes it; the loop hands it a frame only
/// when it is free (a slow encoder gets fewer frames and never slows the loop).
fn view_worker(p: Publisher<CompressedImage>) -> Result<SyncSender<ViewJob>> {
    let (tx, rx) = sync_channel::<ViewJob>(1);
    std::thread::Builder::new()
        .name("ros2-view".into())
        .spawn(move || {
            while let Ok((header, rgb, overlay)) = rx.recv() {
                match jpeg(&draw(&rgb, &overlay)) {
                    Ok(data) => publish_or_log(
                        &p,
                        "view",
                        CompressedImage {
                            header,
                            format: "jpeg".into(),
                            data,
                        },
                    ),
                    Err(e) => log::warn!("ros2: view not encoded: {e}"),
                }
            }
        })
        .map_err(|e| dds_err("cannot start the view thread", e))?;
    Ok(tx)
}

/// The node and what the loop reads and writes through it.
pub struct Ros2Node {
    // Kept alive: dropping the node ends its topics.
    _context: Context,
    node: Node,
    camera: Arc<Camera>,
    outputs: Outputs,
    audio: Mutex<Option<AudioTopics>>,
}

/// A microphone's topics.
struct AudioTopics {
    name: String,
    data: Subscription<AudioData>,
    info: Subscription<AudioInfo>,
}

impl std::fmt::Debug for Ros2Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros2Node").finish_non_exhaustive()
    }
}

impl Ros2Node {
    /// Joins the domain and creates the node, its subscriptions and publishers.
    pub fn open(config: &Ros2Config) -> Result<Self> {
        let context = Context::with_options(ContextOptions::new().domain_id(config.domain))
            .map_err(|e| dds_err("cannot join the DDS domain", e))?;
        let mut node = context
            .new_node(
                NodeName::new("/", &config.node).map_err(|e| dds_err("node name", e))?,
                NodeOptions::new(),
            )
            .map_err(|e| dds_err("cannot create the node", e))?;
        let t = &config.topics;
        let p = config.prefix.trim_end_matches('/');
        let sensor = sensor_qos();
        let colour = subscribe::<Image>(&mut node, &t.color, sensor.clone())?;
        let depth = subscribe::<Image>(&mut node, &t.depth, sensor.clone())?;
        let info = subscribe::<CameraInfo>(&mut node, &t.camera_info, sensor)?;
        let heard = subscribe::<StringMsg>(&mut node, &format!("{p}/heard"), default_qos())?;
        let command = subscribe::<StringMsg>(&mut node, &format!("{p}/command"), default_qos())?;
        let audio = match &config.audio {
            Some(a) => Some(AudioTopics {
                name: a.clone(),
                data: subscribe::<AudioData>(&mut node, a, default_qos())?,
                info: subscribe::<AudioInfo>(&mut node, &format!("{a}_info"), default_qos())?,
            }),
            None => None,
        };
        let n = &mut node;
        let outputs = Outputs {
            detections: publisher(n, &format!("{p}/detections"), default_qos())?,
            annotations: publisher(n, &format!("{p}/annotations"), default_qos())?,
            gaze: publisher(n, &format!("{p}/gaze_target"), default_qos())?,
            said: publisher(n, &format!("{p}/said"), default_qos())?,
            state: publisher(n, &format!("{p}/state"), latched_qos())?,
            people: publisher(n, &format!("{p}/people"), default_qos())?,
            view: if config.view {
                Some(view_worker(publisher(
                    n,
                    &format!("{p}/view/compressed"),
                    sensor_qos(),
                )?)?)
            } else {
                None
            },
            reply: Arc::new(Mutex::new(publisher(
                n,
                &format!("{p}/reply"),
                default_qos(),
            )?)),
            camera: Arc::new(Camera::new(colour, depth, info)),
            heard: Arc::new(Mutex::new(heard)),
            command: Arc::new(Mutex::new(Some(command))),
        };
        let camera = outputs.camera.clone();
        Ok(Ros2Node {
            _context: context,
            node,
            camera,
            outputs,
            audio: Mutex::new(audio),
        })
    }

    /// The loop's inputs: colour and depth from the camera, speech from `PREFIX/heard` and,
    /// with [`Ros2Config::audio`], what the loop's listener hears on the microphone's topic
    /// (the first call takes the microphone); skeletons and faces come from a perceiver in
    /// the loop (none on ROS 2's topics).
    pub fn inputs(&self, hearing: &HearingParams) -> Result<Inputs> {
        let text = Box::new(SpeechSource(
            self.outputs.heard.clone(),
            Throttle::default(),
        ));
        let audio = self.audio.lock().ok().and_then(|mut a| a.take());
        let speech: Box<dyn Source> = if audio.is_none() && hearing.microphone.is_none() {
            text
        } else {
            let mut h = Hearing::start(text, hearing.clone()).map_err(|e| Ros2Error::Dds {
                what: "hearing".into(),
                detail: e.to_string(),
            })?;
            if let Some(topics) = audio {
                h.feed_with("ros2-audio", move |input, stop| {
                    feed_audio(&topics, &input, &stop);
                })
                .map_err(|e| dds_err("cannot start the audio reader", e))?;
            }
            Box::new(h)
        };
        Ok(Inputs {
            rgb: Box::new(ColourSource(self.camera.clone())),
            depth: Box::new(DepthSource(self.camera.clone())),
            skeleton: Box::new(Silent),
            faces: Box::new(Silent),
            speech,
        })
    }

    /// Where the loop's decisions go.
    pub fn sink(&self) -> &dyn Sink {
        &self.outputs
    }

    /// The loop's requests from `PREFIX/command`, answered on `PREFIX/reply` by a thread
    /// that runs until `stop`.
    pub fn requests(&self, stop: Arc<AtomicBool>) -> Result<Receiver<Rpc>> {
        let (tx, rx) = channel::<Rpc>();
        let command = self
            .outputs
            .command
            .lock()
            .map_err(|_| dds_err("commands", "poisoned"))?
            .take()
            .ok_or_else(|| dds_err("commands", "already taken"))?;
        let reply = self.outputs.reply.clone();
        std::thread::Builder::new()
            .name("ros2-commands".into())
            .spawn(move || {
                let throttle = Throttle::default();
                while !stop.load(Ordering::SeqCst) {
                    let cmd = match command.take() {
                        Ok(Some((cmd, _))) => cmd,
                        Ok(None) => {
                            std::thread::sleep(Duration::from_millis(20));
                            continue;
                        }
                        Err(e) => {
                            throttle.warn(&format!("a message on the command topic does not decode as std_msgs/String: {e:?}"));
                            continue;
                        }
                    };
                    let request: Vec<Value> = cmd
                        .data
                        .split_whitespace()
                        .map(|w| Value::Str(w.to_string()))
                        .collect();
                    let (rtx, rrx) = channel();
                    if tx
                        .send(Rpc {
                            request,
                            reply: rtx,
                        })
                        .is_err()
                    {
                        break;
                    }
                    let answer = rrx
                        .recv_timeout(Duration::from_secs(60))
                        .map(|v| socialteach_yarp::to_text(&v))
                        .unwrap_or_else(|_| "[fail] \"busy for 60 s; try again\"".into());
                    if let Ok(p) = reply.lock() {
                        let _ = p.publish(StringMsg { data: answer });
                    }
                }
            })
            .map_err(|e| dds_err("cannot start the command thread", e))?;
        Ok(rx)
    }

    /// The node (for its graph, e.g. to count matched peers).
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// Colour images received and those replaced by a newer one before the loop took them.
    pub fn colour_counts(&self) -> (u64, u64) {
        self.camera.counts()
    }
}

/// The camera's subscriptions and the pairing of depth with colour.
struct Camera {
    colour: Mutex<Subscription<Image>>,
    depth: Mutex<Subscription<Image>>,
    info: Mutex<Subscription<CameraInfo>>,
    state: Mutex<Pairing>,
}

/// What the camera has received and not yet handed to the loop.
#[derive(Default)]
struct Pairing {
    intrinsics: Option<Intrinsics>,
    frame_id: String,
    next_seq: i64,
    /// Recent colour images: stamp (ns), number, whether a depth image took it.
    recent: VecDeque<(u64, i64, bool)>,
    /// Depth images that found no colour image yet: stamp (ns) and the message.
    waiting_depth: VecDeque<(u64, Image)>,
    rgb_out: VecDeque<Msg>,
    depth_out: VecDeque<Msg>,
    /// Images refused (claims beyond the limits, unknown encodings, data cut short), for the
    /// loop's log: kept apart, so that a participant sending bad images neither replaces a
    /// good colour image waiting for the loop nor takes a colour image's depth pairing.
    bad_out: VecDeque<Msg>,
    /// Images refused in all.
    refused: u64,
    /// The stamps of the numbered frames, to stamp what goes out.
    stamps: BTreeMap<i64, Time>,
    /// The newest frame handed out.
    last: Option<(i64, Time)>,
    /// Half the colour period, ns (the pairing tolerance).
    tolerance: u64,
    received: u64,
    dropped: u64,
    /// Colour images that came before any camera info (not usable: no intrinsics).
    before_info: u64,
}

const KEEP: usize = 64;

impl Camera {
    fn new(
        colour: Subscription<Image>,
        depth: Subscription<Image>,
        info: Subscription<CameraInfo>,
    ) -> Self {
        Camera {
            colour: Mutex::new(colour),
            depth: Mutex::new(depth),
            info: Mutex::new(info),
            state: Mutex::new(Pairing {
                tolerance: 17_000_000,
                ..Pairing::default()
            }),
        }
    }

    fn counts(&self) -> (u64, u64) {
        self.state
            .lock()
            .map(|s| (s.received, s.dropped))
            .unwrap_or_default()
    }

    /// Takes what has arrived on the three subscriptions and numbers it.
    fn pump(&self) -> socialteach_pipeline::Result<()> {
        let lock_err = || socialteach_pipeline::PipelineError::BadImage {
            input: "rgb",
            problem: "the camera's state is poisoned".into(),
        };
        let mut st = self.state.lock().map_err(|_| lock_err())?;
        if let Ok(info) = self.info.lock() {
            drain(&info, "camera info", |m| match m {
                Ok(ci) => {
                    let k = ci.intrinsics();
                    if k.check().is_ok() {
                        st.intrinsics = Some(k);
                    }
                }
                Err(problem) => st.undecodable(problem),
            });
        }
        if let Ok(colour) = self.colour.lock() {
            drain(&colour, "colour", |m| match m {
                Ok(im) => st.colour(im),
                Err(problem) => st.undecodable(problem),
            });
        }
        if let Ok(depth) = self.depth.lock() {
            drain(&depth, "depth", |m| match m {
                Ok(im) => st.depth(im),
                Err(problem) => st.undecodable(problem),
            });
        }
        Ok(())
    }
}

impl Pairing {
    fn colour(&mut self, im: Image) {
        let Some(k) = self.intrinsics else {
            self.before_info += 1;
            if self.before_info == 1 {
                log::warn!("colour images are waiting for the first camera info");
            }
            return;
        };
        let image = match to_rgb(&im) {
            Ok(image) => image,
            Err(problem) => {
                let stamp = Stamp {
                    seq: self.next_seq,
                    time: im.header.stamp.secs(),
                };
                self.next_seq += 1;
                self.refuse(Msg::Bad {
                    stamp,
                    problem: problem.to_string(),
                });
                return;
            }
        };
        let t = im.header.stamp.nanos();
        if let Some(&(prev, _, _)) = self.recent.back() {
            if t > prev {
                self.tolerance = ((t - prev) / 2).clamp(1_000_000, 100_000_000);
            }
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        self.received += 1;
        self.frame_id.clone_from(&im.header.frame_id);
        let stamp = Stamp {
            seq,
            time: im.header.stamp.secs(),
        };
        let msg = Msg::Rgb {
            stamp,
            image,
            intrinsics: Some(k.scaled(im.width, im.height)),
        };
        // Latest-frame semantics: a frame the loop has not taken is replaced.
        if !self.rgb_out.is_empty() {
            self.rgb_out.clear();
            self.dropped += 1;
        }
        self.rgb_out.push_back(msg);
        self.stamps.insert(seq, im.header.stamp);
        while self.stamps.len() > KEEP {
            self.stamps.pop_first();
        }
        self.recent.push_back((t, seq, false));
        while self.recent.len() > 16 {
            self.recent.pop_front();
        }
        // A depth image that came first.
        let tol = self.tolerance;
        if let Some(i) = nearest(self.waiting_depth.iter().map(|(d, _)| *d), t, tol) {
            if let Some((_, d)) = self.waiting_depth.remove(i) {
                self.emit_depth(seq, &d);
                if let Some(r) = self.recent.back_mut() {
                    r.2 = true;
                }
            }
        }
    }

    /// Keeps a refused image for the loop's log (the newest 8).
    /// A message on a camera topic that does not decode as its type (garbage, cut short,
    /// another type under the same name): refused as bad input, as an image that breaks a
    /// limit is.
    fn undecodable(&mut self, problem: String) {
        let time = self.last.map_or(0.0, |(_, t)| t.secs());
        self.refuse(Msg::Bad {
            stamp: Stamp { seq: -1, time },
            problem,
        });
    }

    fn refuse(&mut self, bad: Msg) {
        self.refused += 1;
        self.bad_out.push_back(bad);
        while self.bad_out.len() > 8 {
            self.bad_out.pop_front();
        }
    }

    fn depth(&mut self, im: Image) {
        // Checked before pairing: a bad depth image takes no colour image's place.
        if let Err(problem) = to_depth(&im) {
            let stamp = Stamp {
                seq: -1,
                time: im.header.stamp.secs(),
            };
            self.refuse(Msg::Bad {
                stamp,
                problem: problem.to_string(),
            });
            return;
        }
        let t = im.header.stamp.nanos();
        let free = self
            .recent
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.2)
            .map(|(i, r)| (i, r.0))
            .collect::<Vec<_>>();
        if let Some(j) = nearest(free.iter().map(|f| f.1), t, self.tolerance) {
            let i = free[j].0;
            self.recent[i].2 = true;
            let seq = self.recent[i].1;
            self.emit_depth(seq, &im);
        } else {
            self.waiting_depth.push_back((t, im));
            while self.waiting_depth.len() > 8 {
                self.waiting_depth.pop_front();
            }
        }
    }

    fn emit_depth(&mut self, seq: i64, im: &Image) {
        let stamp = Stamp {
            seq,
            time: im.header.stamp.secs(),
        };
        let msg = match to_depth(im) {
            Ok((image, _)) => Msg::Depth { stamp, image },
            Err(problem) => Msg::Bad {
                stamp,
                problem: problem.to_string(),
            },
        };
        self.depth_out.push_back(msg);
        while self.depth_out.len() > 8 {
            self.depth_out.pop_front();
        }
    }
}

/// The index of the value nearest `t` within `tol`.
fn nearest(values: impl Iterator<Item = u64>, t: u64, tol: u64) -> Option<usize> {
    values
        .enumerate()
        .map(|(i, v)| (i, v.abs_diff(t)))
        .filter(|&(_, d)| d <= tol)
        .min_by_key(|&(_, d)| d)
        .map(|(i, _)| i)
}

struct ColourSource(Arc<Camera>);
struct DepthSource(Arc<Camera>);
struct SpeechSource(Arc<Mutex<Subscription<StringMsg>>>, Throttle);

/// Warnings about one topic at most once a second, with the count since the last: a flood of
/// undecodable messages neither fills the log nor goes unsaid.
#[derive(Default)]
struct Throttle(Mutex<(Option<Instant>, u64)>);

impl Throttle {
    fn warn(&self, what: &str) {
        let Ok(mut t) = self.0.lock() else { return };
        t.1 += 1;
        if t.0
            .is_none_or(|last| last.elapsed() >= Duration::from_secs(1))
        {
            log::warn!("ros2: {what} ({} since the last such warning)", t.1);
            *t = (Some(Instant::now()), 0);
        }
    }
}

/// Messages taken from one topic per pump at most: a flood on one topic cannot hold the loop
/// in the pump; the rest wait in the reader's history (bounded by its QoS depth).
pub const MAX_TAKE_PER_PUMP: usize = 64;

/// Takes what has arrived on `sub` (at most [`MAX_TAKE_PER_PUMP`]), each message decoded or
/// why it does not decode. RustDDS moves past a sample that fails to decode, so one bad
/// message never blocks those after it.
fn drain<M: serde::de::DeserializeOwned + 'static>(
    sub: &Subscription<M>,
    topic: &str,
    mut each: impl FnMut(std::result::Result<M, String>),
) {
    for _ in 0..MAX_TAKE_PER_PUMP {
        match sub.take() {
            Ok(Some((m, _))) => each(Ok(m)),
            Ok(None) => break,
            Err(e) => each(Err(format!(
                "a message on the {topic} topic does not decode as its type: {e:?}"
            ))),
        }
    }
}

/// Waits up to `timeout` for `f` to give something, polling every 2 ms.
fn poll<T>(
    timeout: Duration,
    mut f: impl FnMut() -> socialteach_pipeline::Result<Option<T>>,
) -> socialteach_pipeline::Result<Option<T>> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = f()? {
            return Ok(Some(v));
        }
        if Instant::now() >= deadline {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

impl Source for ColourSource {
    fn read(&self, timeout: Duration) -> socialteach_pipeline::Result<Option<Msg>> {
        poll(timeout, || {
            self.0.pump()?;
            let mut st = self.0.state.lock().map_err(|_| poisoned("rgb"))?;
            // A good frame first; refused images when none is waiting.
            let m = st.rgb_out.pop_front().or_else(|| st.bad_out.pop_front());
            if let Some(s) = m.as_ref().and_then(Msg::stamp) {
                st.last = st.stamps.get(&s.seq).map(|t| (s.seq, *t));
            }
            Ok(m)
        })
    }
    fn connected(&self) -> bool {
        true
    }
    fn counts(&self) -> (u64, u64) {
        self.0.counts()
    }
}

impl Source for DepthSource {
    fn read(&self, timeout: Duration) -> socialteach_pipeline::Result<Option<Msg>> {
        poll(timeout, || {
            self.0.pump()?;
            let mut st = self.0.state.lock().map_err(|_| poisoned("depth"))?;
            Ok(st.depth_out.pop_front())
        })
    }
    fn connected(&self) -> bool {
        true
    }
}

impl Source for SpeechSource {
    fn read(&self, timeout: Duration) -> socialteach_pipeline::Result<Option<Msg>> {
        poll(timeout, || {
            let s = self.0.lock().map_err(|_| poisoned("speech"))?;
            Ok(match s.take() {
                Ok(Some((m, _))) => Some(Msg::Text {
                    text: m.data,
                    confidence: None,
                }),
                Ok(None) => None,
                Err(e) => {
                    self.1.warn(&format!(
                        "a message on the heard topic does not decode as std_msgs/String: {e:?}"
                    ));
                    None
                }
            })
        })
    }
    fn connected(&self) -> bool {
        false
    }
}

/// The rate and channels an `AudioInfo` gives, or why its audio cannot be heard.
fn audio_format(i: &AudioInfo) -> std::result::Result<(u32, usize), String> {
    let coding = i.coding_format.to_ascii_lowercase();
    if !(coding.is_empty() || coding == "wave" || coding == "raw") {
        return Err(format!(
            "the microphone sends {:?} audio; only raw samples are heard (audio_capture: format:=wave)",
            i.coding_format
        ));
    }
    if !i.sample_format.eq_ignore_ascii_case("S16LE") {
        return Err(format!(
            "the microphone sends {:?} samples; only S16LE is heard (audio_capture: sample_format:=S16LE)",
            i.sample_format
        ));
    }
    let channels = usize::from(i.channels);
    if channels == 0 || channels > socialteach_speech::listen::MAX_CHANNELS {
        return Err(format!("the microphone says {channels} channels"));
    }
    if i.sample_rate == 0 || i.sample_rate > socialteach_speech::listen::MAX_RATE {
        return Err(format!("the microphone says {} Hz", i.sample_rate));
    }
    Ok((i.sample_rate, channels))
}

/// Reads the microphone's topics into the listener until `stop` or the listener is gone:
/// its format from the info topic, each AudioData as a chunk; what cannot be heard is
/// reported (once per problem) and skipped.
fn feed_audio(t: &AudioTopics, input: &AudioIn, stop: &AtomicBool) {
    // audio_capture's defaults, until its AudioInfo says otherwise.
    let mut format: std::result::Result<(u32, usize), String> = Ok((16_000, 1));
    let mut told = String::new();
    let mut tell = |problem: String| {
        if problem != told {
            input.refuse(problem.clone());
            told = problem;
        }
    };
    while !stop.load(Ordering::Relaxed) && !input.stopped() {
        let mut busy = false;
        loop {
            match t.info.take() {
                Ok(Some((i, _))) => {
                    busy = true;
                    format = audio_format(&i).map_err(|e| format!("{}_info: {e}", t.name));
                    if let Err(e) = &format {
                        tell(e.clone());
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tell(format!("{}_info: unreadable AudioInfo: {e:?}", t.name));
                    break;
                }
            }
        }
        loop {
            match t.data.take() {
                Ok(Some((m, _))) => {
                    busy = true;
                    let arrived = Instant::now();
                    let Ok((rate, channels)) = format else {
                        continue;
                    };
                    match Chunk::from_le_bytes(rate, channels, &m.data, arrived) {
                        Ok(c) => {
                            input.push(c);
                        }
                        Err(e) => tell(format!("{}: {e}", t.name)),
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    tell(format!("{}: unreadable AudioData: {e:?}", t.name));
                    break;
                }
            }
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn poisoned(input: &'static str) -> socialteach_pipeline::PipelineError {
    socialteach_pipeline::PipelineError::BadImage {
        input,
        problem: "the transport's state is poisoned".into(),
    }
}

/// The publishers.
struct Outputs {
    detections: Publisher<Detection2DArray>,
    annotations: Publisher<Detection2DArray>,
    gaze: Publisher<PointStamped>,
    said: Publisher<StringMsg>,
    state: Publisher<StringMsg>,
    people: Publisher<People>,
    view: Option<SyncSender<ViewJob>>,
    reply: Arc<Mutex<Publisher<StringMsg>>>,
    camera: Arc<Camera>,
    heard: Arc<Mutex<Subscription<StringMsg>>>,
    command: Arc<Mutex<Option<Subscription<StringMsg>>>>,
}

impl Outputs {
    /// The header of frame `seq` (its image's own stamp), or of the newest frame.
    fn header(&self, seq: Option<i64>) -> Header {
        let Ok(st) = self.camera.state.lock() else {
            return Header::default();
        };
        let stamp = seq
            .and_then(|s| st.stamps.get(&s).copied())
            .or(st.last.map(|l| l.1))
            .unwrap_or_default();
        Header {
            stamp,
            frame_id: st.frame_id.clone(),
        }
    }

    fn intrinsics(&self) -> Option<Intrinsics> {
        self.camera.state.lock().ok().and_then(|s| s.intrinsics)
    }
}

fn publish_or_log<M>(p: &Publisher<M>, what: &str, m: M)
where
    M: serde::Serialize,
{
    if let Err(e) = p.publish(m) {
        log::warn!("ros2: {what} not published: {e}");
    }
}

impl Sink for Outputs {
    fn seen(&self, v: &View<'_>) {
        let header = self.header(Some(v.frame.id as i64));
        let teacher = v.cues.and_then(|c| c.teacher);
        let gaze = v.cues.map(|c| c.gaze);
        let hand = v.cues.and_then(|c| c.hand);
        let people = People {
            header: header.clone(),
            people: v
                .skeletons
                .iter()
                .map(|s| {
                    let face = s.face.as_deref().map_or(&[][..], |f| &f[..]);
                    Person {
                        body_x: s.body.iter().map(|k| k.x).collect(),
                        body_y: s.body.iter().map(|k| k.y).collect(),
                        body_confidence: s.body.iter().map(|k| k.c).collect(),
                        face_x: face.iter().map(|k| k.x).collect(),
                        face_y: face.iter().map(|k| k.y).collect(),
                        face_confidence: face.iter().map(|k| k.c).collect(),
                        id: s.id.and_then(|id| i32::try_from(id).ok()).unwrap_or(-1),
                    }
                })
                .collect(),
            teacher: teacher.map_or(-1, |t| t.skeleton as i32),
            teacher_found: match teacher.map(|t| t.found) {
                Some(socialteach_social::teacher::Found::Face) => "recognised".into(),
                Some(socialteach_social::teacher::Found::Tracking) => "tracked".into(),
                None => String::new(),
            },
            teacher_score: teacher.map_or(0.0, |t| t.score),
            eye_contact_probability: gaze.and_then(|g| g.probability).unwrap_or(f64::NAN),
            eye_contact: gaze.is_some_and(|g| g.eye_contact),
            eye_contact_s: gaze.and_then(|g| g.episode_s).unwrap_or(0.0),
            hand: match hand.map(|h| h.hand) {
                Some(socialteach_types::skeleton::Hand::Left) => "left".into(),
                Some(socialteach_types::skeleton::Hand::Right) => "right".into(),
                None => String::new(),
            },
            hand_confidence: hand.map_or(0.0, |h| h.confidence),
            state: v.state.to_string(),
        };
        publish_or_log(&self.people, "people", people);
        if let Some(tx) = &self.view {
            let overlay = Overlay {
                skeletons: v.skeletons.to_vec(),
                teacher: teacher.map(|t| t.skeleton),
                collected: v.annotation.map(|a| a.bbox),
                detections: v.detections.iter().map(|d| d.bbox).collect(),
            };
            // Busy: this frame is not drawn.
            let _ = tx.try_send((header, v.frame.rgb.clone(), overlay));
        }
    }

    fn gaze(&self, g: &GazeTarget) {
        let Some(k) = self.intrinsics() else {
            return;
        };
        let point = Point {
            x: (g.u - k.cx) * g.z_m / k.fx,
            y: (g.v - k.cy) * g.z_m / k.fy,
            z: g.z_m,
        };
        publish_or_log(
            &self.gaze,
            "gaze target",
            PointStamped {
                header: self.header(None),
                point,
            },
        );
    }

    fn state(&self, id: u64, t: f64, state: &str, said: &[&str]) {
        let data =
            serde_json::json!({ "frame": id, "time": t, "state": state, "said": said }).to_string();
        publish_or_log(&self.state, "state", StringMsg { data });
    }

    fn say(&self, text: &str) {
        publish_or_log(&self.said, "speech", StringMsg { data: text.into() });
    }

    fn annotation(&self, a: &Annotation) {
        let header = self.header(Some(a.frame_id as i64));
        let b = a.bbox;
        let d = Detection2D::of_box(header.clone(), [b.x0, b.y0, b.x1, b.y1], &a.label, 1.0);
        publish_or_log(
            &self.annotations,
            "annotation",
            Detection2DArray {
                header,
                detections: vec![d],
            },
        );
    }

    fn detections(&self, dets: &[Detection], stamp: Option<Stamp>) {
        let header = self.header(stamp.map(|s| s.seq));
        let detections = dets
            .iter()
            .filter(|d| d.score > 0.0)
            .map(|d| {
                let b = d.bbox;
                Detection2D::of_box(
                    header.clone(),
                    [b.x0, b.y0, b.x1, b.y1],
                    d.label.as_str(),
                    d.score,
                )
            })
            .collect();
        publish_or_log(
            &self.detections,
            "detections",
            Detection2DArray { header, detections },
        );
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn image(ns: u64, encoding: &str, bpp: u32) -> Image {
        Image {
            header: Header {
                stamp: Time {
                    sec: (ns / 1_000_000_000) as i32,
                    nanosec: (ns % 1_000_000_000) as u32,
                },
                frame_id: "cam".into(),
            },
            height: 2,
            width: 2,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: 2 * bpp,
            data: vec![1; (4 * bpp) as usize],
        }
    }

    fn seq(m: &Msg) -> i64 {
        m.stamp().unwrap().seq
    }

    #[test]
    fn depth_takes_the_number_of_the_nearest_colour_image_whichever_comes_first() {
        let mut p = Pairing {
            tolerance: 17_000_000,
            intrinsics: Some(Intrinsics::default()),
            ..Pairing::default()
        };
        const MS: u64 = 1_000_000;
        // Colour at 0, 33, 66 ms; depth 2 ms after the first (after it), 1 ms before the
        // second (before it), and one 40 ms away from everything (never paired).
        p.colour(image(1000 * MS, "rgb8", 3));
        p.depth(image(1002 * MS, "16UC1", 2));
        p.depth(image(1032 * MS, "32FC1", 4));
        p.colour(image(1033 * MS, "bgr8", 3));
        p.depth(image(1106 * MS, "16UC1", 2));
        p.colour(image(1066 * MS, "yuv422", 2));
        let depth: Vec<i64> = p.depth_out.iter().map(seq).collect();
        assert_eq!(depth, [0, 1]);
        // The loop takes the newest good colour image; the older one counts as dropped, and
        // the image it cannot read is kept apart for the log without replacing it.
        assert_eq!(p.rgb_out.len(), 1);
        assert_eq!(seq(&p.rgb_out[0]), 1);
        assert_eq!((p.received, p.dropped, p.refused), (2, 1, 1));
        assert!(matches!(&p.bad_out[0], Msg::Bad { problem, .. } if problem.contains("yuv422")));
        assert_eq!(p.waiting_depth.len(), 1);
        assert_eq!(p.stamps[&1].nanos(), 1033 * MS);
    }

    #[test]
    fn an_image_claiming_more_than_the_limits_is_bad_input_not_a_panic() {
        // What any participant on the domain can send: u32::MAX squared pixels (an overflowing
        // product before) and 65535 x 65535 (13 GB), each with a few bytes of data.
        let mut p = Pairing {
            tolerance: 17_000_000,
            intrinsics: Some(Intrinsics::default()),
            ..Pairing::default()
        };
        let mut c = image(1_000_000_000, "rgb8", 3);
        (c.width, c.height, c.step) = (u32::MAX, u32::MAX, u32::MAX);
        p.colour(c);
        let mut d = image(1_000_000_000, "16UC1", 2);
        (d.width, d.height, d.step) = (65_535, 65_535, 2 * 65_535);
        p.depth(d);
        let bad =
            |m: &Msg| matches!(m, Msg::Bad { problem, .. } if problem.contains("MAX_IMAGE_PIXELS"));
        assert!(bad(&p.bad_out[0]), "{:?}", p.bad_out[0]);
        assert!(bad(&p.bad_out[1]), "{:?}", p.bad_out[1]);
        assert!(p.rgb_out.is_empty() && p.depth_out.is_empty() && p.recent.is_empty());
        // The next honest images go through, paired with each other; a flood of bad ones
        // after them replaces neither, and at most 8 are kept for the log.
        p.colour(image(1_033_000_000, "rgb8", 3));
        for _ in 0..100 {
            let mut c = image(1_033_000_000, "rgb8", 3);
            (c.width, c.height, c.step) = (65_535, 65_535, 3 * 65_535);
            p.colour(c);
            let mut d = image(1_033_000_000, "16UC1", 2);
            d.data.truncate(3);
            p.depth(d);
        }
        p.depth(image(1_034_000_000, "16UC1", 2));
        assert!(matches!(&p.rgb_out[0], Msg::Rgb { .. }));
        assert_eq!(p.depth_out.len(), 1);
        assert_eq!(seq(&p.depth_out[0]), seq(&p.rgb_out[0]));
        assert_eq!((p.refused, p.bad_out.len()), (202, 8));
    }

    #[test]
    fn a_microphone_s_info_is_heard_or_refused_naming_what_to_set() {
        let info = |channels, rate, sample: &str, coding: &str| AudioInfo {
            channels,
            sample_rate: rate,
            sample_format: sample.into(),
            bitrate: 0,
            coding_format: coding.into(),
        };
        assert_eq!(
            audio_format(&info(2, 44_100, "S16LE", "wave")),
            Ok((44_100, 2))
        );
        assert_eq!(audio_format(&info(1, 16_000, "s16le", "")), Ok((16_000, 1)));
        // audio_capture_node's default format.
        let e = audio_format(&info(1, 16_000, "S16LE", "mp3")).unwrap_err();
        assert!(e.contains("\"mp3\"") && e.contains("format:=wave"), "{e}");
        let e = audio_format(&info(1, 16_000, "S24LE", "wave")).unwrap_err();
        assert!(e.contains("sample_format:=S16LE"), "{e}");
        assert!(audio_format(&info(0, 16_000, "S16LE", "wave"))
            .unwrap_err()
            .contains("0 channels"));
        assert!(audio_format(&info(1, 0, "S16LE", "wave"))
            .unwrap_err()
            .contains("0 Hz"));
        assert!(audio_format(&info(1, u32::MAX, "S16LE", "wave")).is_err());
    }

    #[test]
    fn colour_images_wait_for_the_camera_info() {
        let mut p = Pairing::default();
        p.colour(image(5, "rgb8", 3));
        assert!(p.rgb_out.is_empty());
        assert_eq!((p.before_info, p.received), (1, 0));
    }
}
