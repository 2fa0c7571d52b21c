//! A live view of what the robot perceives and decides, in any browser: `run --view`.
//!
//! A small HTTP/1.1 server of its own ([`http`]: every limit named, a thread per connection
//! from a bounded number, timeouts on every socket) on the address given (127.0.0.1 by
//! default) serves:
//!
//! | path | what |
//! |---|---|
//! | `/` | the page (embedded: no CDN, works offline) |
//! | `/events` | Server-Sent Events: one JSON snapshot per stepped frame (see [`Hub`]) |
//! | `/state.json` | the latest snapshot |
//! | `/frame/ID.jpg` | frame ID's colour image, JPEG (the last few frames are kept) |
//! | `POST /command` | with commands on: the body is an rpc request (`train mug`, `status`); the reply as text |
//!
//! Commands are taken only from the page itself: a `POST /command` must carry the view's token
//! (`X-View-Token`; random per start, printed at start-up and written into the page) and, when
//! it has an `Origin`, the page's own (`http://HOST`), and its `Host` must be the address the
//! view listens on (an IP literal or `localhost` with the view's port): another web site open
//! in the operator's browser can neither read the token nor post in the page's name, and a
//! name that rebinds to this machine gets a page without the token.
//!
//! The loop never waits for the view: [`Hub`] is a [`Sink`] that keeps the latest snapshot
//! and hands the image to an encoder thread only when it is free; each event stream has its
//! own thread that sends the newest snapshot when it can (a slow or stuck browser gets fewer
//! frames), at most [`MAX_STREAMS`] streams at once (more are refused with 503), and memory
//! stays bounded (one snapshot, [`KEEP_FRAMES`] JPEGs).

use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use socialteach_pipeline::live::transport::{Rpc, Sink, View};
use socialteach_pipeline::teach::{Annotation, GazeTarget};
use socialteach_types::{BBox, Detection, Rgb8Image, Skeleton};
use socialteach_yarp::{Stamp, Value};

pub mod http;
use http::{respond, Conn, Reader, Request};

/// At most this many event streams at once.
pub const MAX_STREAMS: usize = 32;
/// At most this many commands read and answered at once (each on a thread of its own, waiting
/// for its body and the loop's reply); more are refused with 503.
pub const MAX_COMMANDS: usize = 4;
/// Images encoded per second at most (the panel is updated every frame): a view needs no
/// more, and each costs the machine's cores some milliseconds.
pub const MAX_IMAGES_PER_S: f64 = 10.0;
/// Snapshots made per second at most (besides those of a new state, title or run of frames,
/// a collected box or words heard, made at once).
pub const MAX_SNAPSHOTS_PER_S: f64 = 30.0;
/// JPEGs kept for the page to fetch.
pub const KEEP_FRAMES: usize = 4;
/// The strip charts' span: the last this many seconds of the frames' time.
pub const HISTORY_S: f64 = 20.0;
/// At most this many frames in the strip charts (a bound on memory and on each snapshot's size
/// whatever the frame rate).
pub const HISTORY_FRAMES: usize = 600;
const PAGE: &str = include_str!("page.html");
const KEEP_TEXT: usize = 12;
/// Titles listed as shown so far (the paper-scale demo shows about 40 sequences).
const KEEP_TITLES: usize = 64;
const MIN_CONFIDENCE: f32 = 0.3;

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// An address that is not `IP:PORT`.
    #[error("view on {addr}: {source}: give IP:PORT, e.g. 127.0.0.1:8080")]
    Address {
        /// The address asked for.
        addr: String,
        /// Why it does not parse.
        #[source]
        source: std::net::AddrParseError,
    },
    /// The address could not be listened on (in use, not this machine's).
    #[error("view on {addr}: {source}")]
    Listen {
        /// The address asked for.
        addr: SocketAddr,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

impl socialteach_types::Classify for ViewError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            ViewError::Address { .. } => socialteach_types::Kind::BadInput,
            ViewError::Listen { .. } => socialteach_types::Kind::Network,
        }
    }
}

/// What the view shows, kept between frames.
#[derive(Default)]
struct Shared {
    /// The newest frame's snapshot and its number (counting every one published).
    snapshot: Arc<String>,
    snapshot_frame: Option<(u64, u64)>,
    /// Counts the runs of frames (a frame numbered below the last starts the next: the demo's
    /// sequences, a replay from its start); snapshots are ordered by (epoch, frame).
    epoch: u64,
    last_frame: Option<u64>,
    version: u64,
    /// The newest snapshot that came with its image, and its number.
    image_snapshot: Option<Arc<String>>,
    image_version: u64,
    frames: VecDeque<(u64, Arc<Vec<u8>>)>,
    transitions: VecDeque<serde_json::Value>,
    last_state: String,
    heard: VecDeque<serde_json::Value>,
    said: VecDeque<serde_json::Value>,
    collected: BTreeMap<String, usize>,
    /// The strip charts' points, oldest first.
    history: VecDeque<Point>,
    /// The titles shown (the demo's sequences), with the frame and time each began.
    titles: VecDeque<serde_json::Value>,
    frame_times: VecDeque<Instant>,
    /// When the last image was offered to the encoder.
    last_image: Option<Instant>,
    /// When the last snapshot was made.
    last_snapshot: Option<Instant>,
}

/// One frame's point in the strip charts (in the snapshot: `[t, p, ep, label, score]`, each
/// `null` where the frame had none).
#[derive(Clone, Debug)]
struct Point {
    /// The frame's time, seconds.
    t: f64,
    /// The eye-contact probability, where the cues had the teacher's face.
    p: Option<f32>,
    /// The eye-contact episode so far, seconds (the engagement timer).
    ep: Option<f64>,
    /// The detector's best detection: label and score, where it ran and found one.
    det: Option<(String, f32)>,
}

/// Adds `p` to the strip charts: a frame earlier than the last starts them again (a new
/// sequence, a replay from its start); points older than [`HISTORY_S`] before it, and beyond
/// [`HISTORY_FRAMES`], are dropped.
fn record(h: &mut VecDeque<Point>, p: Point) {
    if h.back().is_some_and(|l| p.t < l.t) {
        h.clear();
    }
    let t = p.t;
    push(h, p, HISTORY_FRAMES);
    while h.front().is_some_and(|f| f.t < t - HISTORY_S) {
        h.pop_front();
    }
}

/// The numbers of the newest state and image snapshots an event stream has sent.
type Seen = (u64, u64);

/// A frame to encode: its id, its image and its snapshot, published once the JPEG is there.
type Encode = ((u64, u64), Rgb8Image, serde_json::Value);

/// The view's state: a [`Sink`] for the loop, read by the server's threads.
pub struct Hub {
    shared: Mutex<Shared>,
    changed: Condvar,
    encoder: SyncSender<Encode>,
    commands: bool,
    /// The eye-contact episode after which the robot engages, seconds (shown as a timer).
    engage_after_s: f64,
    /// The view has stopped: event streams end.
    closed: AtomicBool,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

/// Whether `last` is never, or at least `gap` before `now`.
fn due(last: Option<Instant>, now: Instant, gap: Duration) -> bool {
    match last {
        None => true,
        Some(t) => now.duration_since(t) >= gap,
    }
}

fn push<T>(q: &mut VecDeque<T>, v: T, keep: usize) {
    q.push_back(v);
    while q.len() > keep {
        q.pop_front();
    }
}

/// The box around a skeleton's seen body keypoints.
fn body_box(s: &Skeleton) -> Option<[f32; 4]> {
    let seen: Vec<_> = s.body.iter().filter(|k| k.c >= MIN_CONFIDENCE).collect();
    if seen.is_empty() {
        return None;
    }
    let mut b = [f32::MAX, f32::MAX, f32::MIN, f32::MIN];
    for k in seen {
        b = [b[0].min(k.x), b[1].min(k.y), b[2].max(k.x), b[3].max(k.y)];
    }
    Some(b)
}

fn bbox(b: &BBox) -> [f64; 4] {
    [b.x0, b.y0, b.x1, b.y1]
}

impl Hub {
    fn new(commands: bool, engage_after_s: f64) -> Arc<Hub> {
        let (tx, rx) = sync_channel::<Encode>(1);
        let hub = Arc::new(Hub {
            shared: Mutex::new(Shared::default()),
            changed: Condvar::new(),
            encoder: tx,
            commands,
            engage_after_s,
            closed: AtomicBool::new(false),
        });
        let weak = Arc::downgrade(&hub);
        let _ = std::thread::Builder::new()
            .name("view-jpeg".into())
            .spawn(move || {
                while let Ok((key, rgb, mut snap)) = rx.recv() {
                    let Some(hub) = weak.upgrade() else { break };
                    let mut out = Vec::new();
                    let ok = image::RgbImage::from_raw(rgb.width(), rgb.height(), rgb.into_raw())
                        .is_some_and(|img| {
                            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
                                .encode_image(&img)
                                .is_ok()
                        });
                    // An image of an earlier run of frames is not kept: its number may be
                    // one of the new run's.
                    let ok = ok
                        && hub.shared.lock().is_ok_and(|mut s| {
                            let now = s.epoch == key.0;
                            if now {
                                push(&mut s.frames, (key.1, Arc::new(out)), KEEP_FRAMES);
                            }
                            now
                        });
                    if !ok {
                        snap["jpeg"] = serde_json::Value::Bool(false);
                    }
                    hub.publish(&snap, key, ok);
                }
            });
        hub
    }

    /// Publishes `snap` (of frame `frame`, with its image or not) and wakes the event
    /// streams. An image's snapshot may come after a newer frame's, sent while the image was
    /// encoding: it is then the newest image, not the newest state.
    fn publish(&self, snap: &serde_json::Value, frame: (u64, u64), with_image: bool) {
        if let Ok(mut s) = self.shared.lock() {
            let text = Arc::new(snap.to_string());
            if with_image {
                s.image_snapshot = Some(text.clone());
                s.image_version += 1;
            }
            if !matches!(s.snapshot_frame, Some(f) if frame < f) {
                s.snapshot = text;
                s.snapshot_frame = Some(frame);
                s.version += 1;
            }
        }
        self.changed.notify_all();
    }

    /// The newest frame's snapshot and its number.
    pub fn snapshot(&self) -> (u64, Arc<String>) {
        self.shared
            .lock()
            .map(|s| (s.version, s.snapshot.clone()))
            .unwrap_or_default()
    }

    /// Waits (at most `timeout`) for snapshots newer than `seen` (the numbers of the newest
    /// state and image sent); gives the new numbers and what to send, in order.
    fn wait_newer(&self, seen: (u64, u64), timeout: Duration) -> Option<(Seen, Vec<Arc<String>>)> {
        let s = self.shared.lock().ok()?;
        let (s, _) = self
            .changed
            .wait_timeout_while(s, timeout, |s| {
                (s.version, s.image_version) == seen && !self.closed()
            })
            .ok()?;
        let now = (s.version, s.image_version);
        if now == seen {
            return None;
        }
        let mut send = Vec::new();
        if let Some(image) = s.image_snapshot.as_ref().filter(|_| now.1 != seen.1) {
            send.push(image.clone());
        }
        if now.0 != seen.0 && !send.iter().any(|x| Arc::ptr_eq(x, &s.snapshot)) {
            send.push(s.snapshot.clone());
        }
        Some((now, send))
    }

    fn closed(&self) -> bool {
        self.closed.load(Ordering::SeqCst)
    }

    /// Ends the event streams.
    fn close(&self) {
        self.closed.store(true, Ordering::SeqCst);
        self.changed.notify_all();
    }

    fn jpeg(&self, id: u64) -> Option<Arc<Vec<u8>>> {
        let s = self.shared.lock().ok()?;
        s.frames.iter().find(|f| f.0 == id).map(|f| f.1.clone())
    }
}

impl Sink for Hub {
    fn seen(&self, v: &View<'_>) {
        let Ok(mut s) = self.shared.lock() else {
            return;
        };
        let f = v.frame;
        let now = Instant::now();
        let restarted = s.last_frame.is_some_and(|l| f.id < l);
        if restarted {
            s.epoch += 1;
            s.frames.clear();
        }
        s.last_frame = Some(f.id);
        let key = (s.epoch, f.id);
        push(&mut s.frame_times, now, 30);
        let fps = match (s.frame_times.front(), s.frame_times.len()) {
            (Some(first), n) if n > 1 => {
                let dt = now.duration_since(*first).as_secs_f64();
                if dt > 0.0 {
                    (n - 1) as f64 / dt
                } else {
                    0.0
                }
            }
            _ => 0.0,
        };
        for h in v.heard {
            push(
                &mut s.heard,
                serde_json::json!({"t": f.timestamp_s, "frame": f.id, "text": h}),
                KEEP_TEXT,
            );
        }
        let state_name = v
            .state
            .split([' ', '{'])
            .next()
            .unwrap_or(v.state)
            .to_string();
        let state_changed = state_name != s.last_state;
        if state_changed {
            let from = std::mem::replace(&mut s.last_state, state_name.clone());
            push(
                &mut s.transitions,
                serde_json::json!({"t": f.timestamp_s, "frame": f.id, "from": from, "to": state_name}),
                KEEP_TEXT,
            );
        }
        let mut title_changed = false;
        if let Some(title) = v.title {
            if s.titles.back().and_then(|b| b["title"].as_str()) != Some(title) {
                title_changed = true;
                push(
                    &mut s.titles,
                    serde_json::json!({"t": f.timestamp_s, "frame": f.id, "title": title}),
                    KEEP_TITLES,
                );
            }
        }
        let teacher = v.cues.and_then(|c| c.teacher);
        let people: Vec<serde_json::Value> = v
            .skeletons
            .iter()
            .enumerate()
            .map(|(i, sk)| {
                serde_json::json!({
                    "box": body_box(sk),
                    "keypoints": sk.body.iter().map(|k| (k.c >= MIN_CONFIDENCE).then_some([k.x, k.y])).collect::<Vec<_>>(),
                    "teacher": teacher.is_some_and(|t| t.skeleton == i),
                })
            })
            .collect();
        let gaze = v.cues.map(|c| c.gaze);
        let hand = v.cues.and_then(|c| c.hand);
        let best = v
            .detections
            .iter()
            .max_by(|a, b| a.score.total_cmp(&b.score))
            .map(|d| (d.label.as_str().to_string(), d.score as f32));
        record(
            &mut s.history,
            Point {
                t: f.timestamp_s,
                p: gaze.and_then(|g| g.probability).map(|p| p as f32),
                ep: gaze.and_then(|g| g.episode_s),
                det: best,
            },
        );
        // The snapshot (its JSON, the charts' points) is made at most MAX_SNAPSHOTS_PER_S
        // times a second, and at once on a new state, title or run of frames, a collected box
        // or words heard: a loop faster than that (the demo) is not slowed by building and
        // sending what no page can show, and no state is left out.
        let at_once = restarted
            || state_changed
            || title_changed
            || v.annotation.is_some()
            || !v.heard.is_empty();
        if !at_once
            && !due(
                s.last_snapshot,
                now,
                Duration::from_secs_f64(1.0 / MAX_SNAPSHOTS_PER_S),
            )
        {
            return;
        }
        s.last_snapshot = Some(now);
        let snap = serde_json::json!({
            "epoch": key.0,
            "title": v.title,
            "titles": s.titles,
            "frame": f.id,
            "t": f.timestamp_s,
            "width": f.rgb.width(),
            "height": f.rgb.height(),
            "state": state_name,
            "state_detail": v.state,
            "transitions": s.transitions,
            "people": people,
            "teacher": teacher.map(|t| serde_json::json!({
                "index": t.skeleton,
                "name": v.teacher_name,
                "found": format!("{:?}", t.found),
                "score": t.score,
            })),
            "eye_contact": gaze.map(|g| serde_json::json!({
                "probability": g.probability,
                "on": g.eye_contact,
                "episode_s": g.episode_s,
                "engage_after_s": self.engage_after_s,
            })),
            "hand": hand.map(|h| serde_json::json!({
                "hand": format!("{:?}", h.hand),
                "confidence": h.confidence,
            })),
            "collecting_box": v.annotation.map(|a| bbox(&a.bbox)),
            "rejected": v.rejected,
            "detections": v.detections.iter().map(|d| serde_json::json!({
                "label": d.label.as_str(),
                "score": d.score,
                "bbox": bbox(&d.bbox),
            })).collect::<Vec<_>>(),
            "heard": s.heard,
            "said": s.said,
            "collected": s.collected,
            "history": {
                "span_s": HISTORY_S,
                "points": s.history.iter().map(|p| serde_json::json!([
                    p.t, p.p, p.ep, p.det.as_ref().map(|d| &d.0), p.det.as_ref().map(|d| d.1)
                ])).collect::<Vec<_>>(),
            },
            "trained": v.trained.iter().map(|(l, t)| serde_json::json!({"label": l, "train_s": t})).collect::<Vec<_>>(),
            "fps": fps,
            "timings_ms": v.timings_ms.iter().map(|(k, ms)| (k.to_string(), serde_json::json!(ms))).collect::<serde_json::Map<_, _>>(),
            "commands": self.commands,
            "jpeg": true,
        });
        let image_due = due(
            s.last_image,
            now,
            Duration::from_secs_f64(1.0 / MAX_IMAGES_PER_S),
        );
        if image_due {
            s.last_image = Some(now);
        }
        drop(s);
        // The snapshot goes out with its image once encoded, so that the page draws each
        // overlay on its own frame; between images, or while the encoder is busy with an
        // earlier frame, it goes out at once without one (the page updates its panel and keeps
        // the last image).
        let snap = if image_due {
            match self.encoder.try_send((key, f.rgb.clone(), snap)) {
                Ok(()) => return,
                Err(
                    TrySendError::Full((_, _, snap)) | TrySendError::Disconnected((_, _, snap)),
                ) => snap,
            }
        } else {
            snap
        };
        let mut snap = snap;
        snap["jpeg"] = serde_json::Value::Bool(false);
        self.publish(&snap, key, false);
    }

    fn gaze(&self, _: &GazeTarget) {}

    fn state(&self, id: u64, t: f64, _: &str, said: &[&str]) {
        if let Ok(mut s) = self.shared.lock() {
            for text in said {
                push(
                    &mut s.said,
                    serde_json::json!({"t": t, "frame": id, "text": text}),
                    KEEP_TEXT,
                );
            }
        }
    }

    /// What is said comes with the frame's state (and its frame number) instead.
    fn say(&self, _: &str) {}

    fn annotation(&self, a: &Annotation) {
        if let Ok(mut s) = self.shared.lock() {
            *s.collected.entry(a.label.clone()).or_default() += 1;
        }
    }

    fn detections(&self, _: &[Detection], _: Option<Stamp>) {}

    fn forward_detections(&self, _: &[Value], _: Option<Stamp>) {}
}

/// The view's server.
pub struct ViewServer {
    service: Arc<Service>,
    server: http::Server,
    requests: Option<Receiver<Rpc>>,
}

/// 128 random bits as hex, from two of the standard library's randomly keyed hashers (seeded
/// by the operating system): no random-number crate with OS seeding is in the build.
fn new_token() -> String {
    use std::hash::{BuildHasher, Hasher};
    let part = || {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos()),
        );
        h.finish()
    };
    format!("{:016x}{:016x}", part(), part())
}

/// What every connection shares: the hub, the commands' way to the loop and what a request
/// may do.
struct Service {
    hub: Arc<Hub>,
    /// Event streams open.
    streams: AtomicUsize,
    /// Commands being read and answered.
    in_flight: Arc<AtomicUsize>,
    /// To the loop (commands on).
    commands: Option<Sender<Rpc>>,
    /// The listening port.
    port: u16,
    /// The commands' token (commands on).
    token: Option<String>,
}

const TEXT: &str = "text/plain; charset=utf-8";

/// What a connection does after a reply.
enum Next {
    /// Reads the next request (when the client keeps the connection).
    More,
    /// Closes.
    Close,
}

impl Service {
    /// Whether the request's `Host` names this machine by address (an IP literal or
    /// `localhost`) and the view's port.
    fn host_is_ours(&self, req: &Request) -> bool {
        let Some(host) = req.header("Host") else {
            return false;
        };
        let Some((name, port)) = host.rsplit_once(':') else {
            return false;
        };
        let name = name.trim_start_matches('[').trim_end_matches(']');
        port.parse::<u16>() == Ok(self.port)
            && (name.eq_ignore_ascii_case("localhost") || name.parse::<std::net::IpAddr>().is_ok())
    }

    /// Why a command request is refused, or `None` to take it.
    fn refuse_command(&self, req: &Request) -> Option<&'static str> {
        let token = self.token.as_deref()?;
        if !self.host_is_ours(req) {
            return Some("commands are taken only at the view's own address (IP:PORT or localhost:PORT), not through another name");
        }
        if let Some(origin) = req.header("Origin") {
            let host = req.header("Host").unwrap_or("");
            if origin != format!("http://{host}") {
                return Some("commands are taken only from the view's own page (Origin)");
            }
        }
        if req.header("X-View-Token") != Some(token) {
            return Some("missing or wrong view token (X-View-Token: the page sends it; it was printed at start-up)");
        }
        None
    }

    /// Serves one connection's requests in order until it closes, fails or becomes an event
    /// stream.
    fn serve<C: Conn>(&self, c: &mut C) {
        let mut reader = Reader::default();
        loop {
            let req = match reader.next(c) {
                Ok(req) => req,
                Err(e) => {
                    if let Some(status) = e.status() {
                        log::warn!("view: a request refused: {e}");
                        if respond(c, status, TEXT, e.to_string().as_bytes(), false).is_ok() {
                            c.finish();
                        }
                    }
                    return;
                }
            };
            match self.answer(&req, c) {
                Ok(Next::More) if req.keep_alive => {}
                Ok(_) => return,
                Err(e) => {
                    log::debug!("view: {e}");
                    return;
                }
            }
        }
    }

    fn reply<C: Conn>(
        &self,
        c: &mut C,
        req: &Request,
        status: u16,
        content_type: &str,
        body: &[u8],
    ) -> std::io::Result<Next> {
        respond(c, status, content_type, body, req.keep_alive)?;
        Ok(Next::More)
    }

    fn answer<C: Conn>(&self, req: &Request, c: &mut C) -> std::io::Result<Next> {
        let hub = &self.hub;
        match (req.method.as_str(), req.path.as_str()) {
            ("GET", "/") => {
                // The token only to a page reached at the view's own address.
                let token = self
                    .token
                    .as_deref()
                    .filter(|_| self.host_is_ours(req))
                    .unwrap_or("");
                let page = PAGE.replace("__VIEW_TOKEN__", token);
                self.reply(c, req, 200, "text/html; charset=utf-8", page.as_bytes())
            }
            ("GET", "/state.json") => {
                let (_, snap) = hub.snapshot();
                self.reply(c, req, 200, "application/json", snap.as_bytes())
            }
            ("GET", "/events") => {
                if self.streams.fetch_add(1, Ordering::SeqCst) >= MAX_STREAMS {
                    self.streams.fetch_sub(1, Ordering::SeqCst);
                    // Closed after the refusal: a refused page that retries holds no
                    // connection meanwhile.
                    respond(
                        c,
                        503,
                        TEXT,
                        b"too many event streams (MAX_STREAMS); close some views",
                        false,
                    )?;
                    return Ok(Next::Close);
                }
                let r = stream_events(c, hub);
                self.streams.fetch_sub(1, Ordering::SeqCst);
                r.map(|()| Next::Close)
            }
            ("GET", p) if p.starts_with("/frame/") && p.ends_with(".jpg") => {
                match p["/frame/".len()..p.len() - 4]
                    .parse::<u64>()
                    .ok()
                    .and_then(|id| hub.jpeg(id))
                {
                    Some(j) => self.reply(c, req, 200, "image/jpeg", &j),
                    None => self.reply(
                        c,
                        req,
                        404,
                        TEXT,
                        b"no such frame (only the last few are kept)",
                    ),
                }
            }
            ("POST", "/command") => self.command(req, c),
            ("GET", _) => self.reply(c, req, 404, TEXT, b"not found"),
            _ => self.reply(c, req, 405, TEXT, b"only GET (and POST /command)"),
        }
    }

    /// A command: refused, or handed to the loop and its reply awaited (at most 30 s) on this
    /// connection's thread, at most [`MAX_COMMANDS`] at once.
    fn command<C: Conn>(&self, req: &Request, c: &mut C) -> std::io::Result<Next> {
        let Some(tx) = &self.commands else {
            return self.reply(
                c,
                req,
                403,
                TEXT,
                b"commands are off: start the view with --view-commands",
            );
        };
        if let Some(why) = self.refuse_command(req) {
            log::warn!("view: a command refused: {why}");
            return self.reply(c, req, 403, TEXT, why.as_bytes());
        }
        if self.in_flight.fetch_add(1, Ordering::SeqCst) >= MAX_COMMANDS {
            self.in_flight.fetch_sub(1, Ordering::SeqCst);
            log::warn!("view: a command refused: {MAX_COMMANDS} already in flight");
            return self.reply(
                c,
                req,
                503,
                TEXT,
                b"too many commands at once (MAX_COMMANDS); try again",
            );
        }
        let _guard = InFlight(self.in_flight.clone());
        let Ok(body) = std::str::from_utf8(&req.body) else {
            return self.reply(c, req, 400, TEXT, b"the command is not UTF-8 text");
        };
        let request: Vec<Value> = body
            .split_whitespace()
            .map(|w| Value::Str(w.to_string()))
            .collect();
        let (rtx, rrx) = channel();
        let answer = if tx
            .send(Rpc {
                request,
                reply: rtx,
            })
            .is_ok()
        {
            rrx.recv_timeout(Duration::from_secs(30))
                .map(|v| socialteach_yarp::to_text(&v))
                .unwrap_or_else(|_| "[fail] \"busy for 30 s\"".into())
        } else {
            "[fail] \"the loop has stopped\"".into()
        };
        self.reply(c, req, 200, TEXT, answer.as_bytes())
    }
}

impl std::fmt::Debug for ViewServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewServer")
            .field("addr", &self.server.addr())
            .finish_non_exhaustive()
    }
}

impl ViewServer {
    /// Listens on `addr` (`IP:PORT`, port 0 for a free one; only that address) and serves
    /// the view; with `commands`, `POST /command` requests reach the loop through
    /// [`Self::requests`].
    pub fn start(addr: &str, commands: bool, engage_after_s: f64) -> Result<ViewServer, ViewError> {
        let sock: SocketAddr = addr.parse().map_err(|source| ViewError::Address {
            addr: addr.to_string(),
            source,
        })?;
        let listen = |source| ViewError::Listen { addr: sock, source };
        // Bound first (port 0 becomes a free port), then the service that knows its port.
        let listener = std::net::TcpListener::bind(sock).map_err(listen)?;
        let port = listener.local_addr().map_err(listen)?.port();
        let (tx, rx) = channel::<Rpc>();
        let service = Arc::new(Service {
            hub: Hub::new(commands, engage_after_s),
            streams: AtomicUsize::new(0),
            in_flight: Arc::new(AtomicUsize::new(0)),
            commands: commands.then_some(tx),
            port,
            token: commands.then(new_token),
        });
        let svc = service.clone();
        let server =
            http::Server::start(listener, move |mut conn| svc.serve(&mut conn)).map_err(listen)?;
        Ok(ViewServer {
            service,
            server,
            requests: commands.then_some(rx),
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.server.addr()
    }

    /// The loop's sink.
    pub fn sink(&self) -> &(dyn Sink + Send + Sync) {
        self.service.hub.as_ref()
    }

    /// Requests from the page's buttons (with commands on).
    pub fn requests(&self) -> Option<&Receiver<Rpc>> {
        self.requests.as_ref()
    }

    /// The token a command must carry (with commands on): the page has it.
    pub fn token(&self) -> Option<&str> {
        self.service.token.as_deref()
    }

    /// Connections being served now (event streams included).
    pub fn connections(&self) -> usize {
        self.server.connections()
    }

    /// Answers `request` (the bytes a client would send on one connection, any number of
    /// requests) as the server would, without a socket: what it would write back. An event
    /// stream's request gets its head only. For fuzzing and tests.
    pub fn answer_bytes(&self, request: &[u8]) -> Vec<u8> {
        let mut c = http::Memory {
            input: request,
            output: Vec::new(),
        };
        self.service.serve(&mut c);
        c.output
    }
}

impl Drop for ViewServer {
    /// Stops accepting and ends the event streams.
    fn drop(&mut self) {
        self.service.hub.close();
    }
}

/// Counts a command in flight until dropped.
struct InFlight(Arc<AtomicUsize>);

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Writes the event stream: the newest snapshot whenever there is one, a comment every 15 s
/// to keep the connection, until the browser goes away (a write fails or waits past
/// [`http::WRITE_TIMEOUT`]) or the view closes. In memory, the head only.
fn stream_events<C: Conn>(w: &mut C, hub: &Hub) -> std::io::Result<()> {
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    w.write_all(head.as_bytes())?;
    w.flush()?;
    if !w.streams() {
        return Ok(());
    }
    let mut seen = (0, 0);
    while !hub.closed() {
        match hub.wait_newer(seen, Duration::from_secs(15)) {
            Some((now, send)) => {
                seen = now;
                for snap in &send {
                    write_event(w, snap)?;
                }
            }
            None if hub.closed() => break,
            None => {
                w.write_all(b": still here\n\n")?;
                w.flush()?;
            }
        }
    }
    Ok(())
}

fn write_event<W: Write>(w: &mut W, snap: &str) -> std::io::Result<()> {
    w.write_all(b"event: frame\ndata: ")?;
    w.write_all(snap.as_bytes())?;
    w.write_all(b"\n\n")?;
    w.flush()
}
