//! A live view of what the robot perceives and decides, in any browser: `run --view`.
//!
//! A small HTTP server (tiny_http, threads of its own) on the address given (127.0.0.1 by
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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use socialteach_pipeline::live::transport::{Rpc, Sink, View};
use socialteach_pipeline::teach::{Annotation, GazeTarget};
use socialteach_types::{BBox, Detection, Rgb8Image, Skeleton};
use socialteach_yarp::{Stamp, Value};

/// At most this many event streams at once.
pub const MAX_STREAMS: usize = 32;
/// At most this many commands read and answered at once (each on a thread of its own, waiting
/// for its body and the loop's reply); more are refused with 503.
pub const MAX_COMMANDS: usize = 4;
/// Images encoded per second at most (the panel is updated every frame): a view needs no
/// more, and each costs the machine's cores some milliseconds.
pub const MAX_IMAGES_PER_S: f64 = 10.0;
/// JPEGs kept for the page to fetch.
pub const KEEP_FRAMES: usize = 4;
const PAGE: &str = include_str!("page.html");
const KEEP_TEXT: usize = 12;
const MIN_CONFIDENCE: f32 = 0.3;

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
#[error("view on {addr}: {problem}")]
pub struct ViewError {
    /// The address asked for.
    pub addr: String,
    /// Why.
    pub problem: String,
}

/// What the view shows, kept between frames.
#[derive(Default)]
struct Shared {
    /// The newest frame's snapshot and its number (counting every one published).
    snapshot: Arc<String>,
    snapshot_frame: Option<u64>,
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
    frame_times: VecDeque<Instant>,
    /// When the last image was offered to the encoder.
    last_image: Option<Instant>,
}

/// The numbers of the newest state and image snapshots an event stream has sent.
type Seen = (u64, u64);

/// A frame to encode: its id, its image and its snapshot, published once the JPEG is there.
type Encode = (u64, Rgb8Image, serde_json::Value);

/// The view's state: a [`Sink`] for the loop, read by the server's threads.
pub struct Hub {
    shared: Mutex<Shared>,
    changed: Condvar,
    encoder: SyncSender<Encode>,
    commands: bool,
    /// The eye-contact episode after which the robot engages, seconds (shown as a timer).
    engage_after_s: f64,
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
        });
        let weak = Arc::downgrade(&hub);
        let _ = std::thread::Builder::new()
            .name("view-jpeg".into())
            .spawn(move || {
                while let Ok((id, rgb, mut snap)) = rx.recv() {
                    let Some(hub) = weak.upgrade() else { break };
                    let mut out = Vec::new();
                    let ok = image::RgbImage::from_raw(rgb.width(), rgb.height(), rgb.into_raw())
                        .is_some_and(|img| {
                            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
                                .encode_image(&img)
                                .is_ok()
                        });
                    if ok {
                        if let Ok(mut s) = hub.shared.lock() {
                            push(&mut s.frames, (id, Arc::new(out)), KEEP_FRAMES);
                        }
                    } else {
                        snap["jpeg"] = serde_json::Value::Bool(false);
                    }
                    hub.publish(&snap, id, ok);
                }
            });
        hub
    }

    /// Publishes `snap` (of frame `frame`, with its image or not) and wakes the event
    /// streams. An image's snapshot may come after a newer frame's, sent while the image was
    /// encoding: it is then the newest image, not the newest state.
    fn publish(&self, snap: &serde_json::Value, frame: u64, with_image: bool) {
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
            .wait_timeout_while(s, timeout, |s| (s.version, s.image_version) == seen)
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
        if state_name != s.last_state {
            let from = std::mem::replace(&mut s.last_state, state_name.clone());
            push(
                &mut s.transitions,
                serde_json::json!({"t": f.timestamp_s, "frame": f.id, "from": from, "to": state_name}),
                KEEP_TEXT,
            );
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
        let snap = serde_json::json!({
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
            match self.encoder.try_send((f.id, f.rgb.clone(), snap)) {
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
        self.publish(&snap, f.id, false);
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
    hub: Arc<Hub>,
    addr: SocketAddr,
    server: Arc<tiny_http::Server>,
    requests: Option<Receiver<Rpc>>,
    token: Option<String>,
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

/// What a request to the view may do, from its headers.
struct Access<'a> {
    /// The listening port.
    port: u16,
    /// The commands' token (commands on).
    token: Option<&'a str>,
    /// Commands being read and answered.
    in_flight: Arc<AtomicUsize>,
}

impl Access<'_> {
    fn header<'r>(req: &'r tiny_http::Request, name: &str) -> Option<&'r str> {
        req.headers()
            .iter()
            .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
            .map(|h| h.value.as_str())
    }

    /// Whether the request's `Host` names this machine by address (an IP literal or
    /// `localhost`) and the view's port.
    fn host_is_ours(&self, req: &tiny_http::Request) -> bool {
        let Some(host) = Self::header(req, "Host") else {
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
    fn refuse_command(&self, req: &tiny_http::Request) -> Option<&'static str> {
        let token = self.token?;
        if !self.host_is_ours(req) {
            return Some("commands are taken only at the view's own address (IP:PORT or localhost:PORT), not through another name");
        }
        if let Some(origin) = Self::header(req, "Origin") {
            let host = Self::header(req, "Host").unwrap_or("");
            if origin != format!("http://{host}") {
                return Some("commands are taken only from the view's own page (Origin)");
            }
        }
        if Self::header(req, "X-View-Token") != Some(token) {
            return Some("missing or wrong view token (X-View-Token: the page sends it; it was printed at start-up)");
        }
        None
    }
}

impl std::fmt::Debug for ViewServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewServer")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

impl ViewServer {
    /// Listens on `addr` (`IP:PORT`, port 0 for a free one; only that address) and serves
    /// the view; with `commands`, `POST /command` requests reach the loop through
    /// [`Self::requests`].
    pub fn start(addr: &str, commands: bool, engage_after_s: f64) -> Result<ViewServer, ViewError> {
        let err = |problem: String| ViewError {
            addr: addr.to_string(),
            problem,
        };
        let sock: SocketAddr = addr
            .parse()
            .map_err(|e| err(format!("{e}: give IP:PORT, e.g. 127.0.0.1:8080")))?;
        let server = tiny_http::Server::http(sock).map_err(|e| err(e.to_string()))?;
        let bound = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| err("not an IP address".into()))?;
        let server = Arc::new(server);
        let hub = Hub::new(commands, engage_after_s);
        let (tx, rx) = channel::<Rpc>();
        let streams = Arc::new(AtomicUsize::new(0));
        let token = commands.then(new_token);
        {
            let (server, hub) = (server.clone(), Arc::downgrade(&hub));
            let token = token.clone();
            let port = bound.port();
            std::thread::Builder::new()
                .name("view-http".into())
                .spawn(move || {
                    let access = Access {
                        port,
                        token: token.as_deref(),
                        in_flight: Arc::new(AtomicUsize::new(0)),
                    };
                    for req in server.incoming_requests() {
                        let Some(hub) = hub.upgrade() else { break };
                        serve(req, &hub, &streams, commands.then_some(&tx), &access);
                    }
                })
                .map_err(|e| err(e.to_string()))?;
        }
        Ok(ViewServer {
            hub,
            addr: bound,
            server,
            requests: commands.then_some(rx),
            token,
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The loop's sink.
    pub fn sink(&self) -> &dyn Sink {
        self.hub.as_ref()
    }

    /// Requests from the page's buttons (with commands on).
    pub fn requests(&self) -> Option<&Receiver<Rpc>> {
        self.requests.as_ref()
    }

    /// The token a command must carry (with commands on): the page has it.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        self.server.unblock();
    }
}

/// Sends `resp` with its content type, never cached.
fn reply<R: std::io::Read>(
    req: tiny_http::Request,
    mut resp: tiny_http::Response<R>,
    content_type: &str,
) -> std::io::Result<()> {
    for (k, v) in [
        ("Content-Type", content_type),
        ("Cache-Control", "no-store"),
    ] {
        if let Ok(h) = tiny_http::Header::from_bytes(k, v) {
            resp.add_header(h);
        }
    }
    req.respond(resp)
}

fn text(req: tiny_http::Request, code: u16, body: &str) -> std::io::Result<()> {
    reply(
        req,
        tiny_http::Response::from_string(body).with_status_code(code),
        "text/plain; charset=utf-8",
    )
}

fn serve(
    req: tiny_http::Request,
    hub: &Arc<Hub>,
    streams: &Arc<AtomicUsize>,
    commands: Option<&Sender<Rpc>>,
    access: &Access<'_>,
) {
    use tiny_http::Method;
    let url = req.url().split('?').next().unwrap_or("").to_string();
    let method = req.method().clone();
    let r = match (&method, url.as_str()) {
        (Method::Get, "/") => {
            // The token only to a page reached at the view's own address.
            let token = access
                .token
                .filter(|_| access.host_is_ours(&req))
                .unwrap_or("");
            reply(
                req,
                tiny_http::Response::from_string(PAGE.replace("__VIEW_TOKEN__", token)),
                "text/html; charset=utf-8",
            )
        }
        (Method::Get, "/state.json") => {
            let (_, snap) = hub.snapshot();
            reply(
                req,
                tiny_http::Response::from_string(snap.as_str()),
                "application/json",
            )
        }
        (Method::Get, "/events") => {
            if streams.fetch_add(1, Ordering::SeqCst) >= MAX_STREAMS {
                streams.fetch_sub(1, Ordering::SeqCst);
                text(req, 503, "too many event streams; close some views")
            } else {
                let (hub, streams) = (hub.clone(), streams.clone());
                let spawned = std::thread::Builder::new()
                    .name("view-events".into())
                    .spawn(move || {
                        stream_events(req.into_writer(), &hub);
                        streams.fetch_sub(1, Ordering::SeqCst);
                    });
                if spawned.is_err() {
                    log::warn!("view: cannot start an event stream");
                }
                Ok(())
            }
        }
        (Method::Get, p) if p.starts_with("/frame/") && p.ends_with(".jpg") => {
            match p["/frame/".len()..p.len() - 4]
                .parse::<u64>()
                .ok()
                .and_then(|id| hub.jpeg(id))
            {
                Some(j) => reply(
                    req,
                    tiny_http::Response::from_data(j.as_slice().to_vec()),
                    "image/jpeg",
                ),
                None => text(req, 404, "no such frame (only the last few are kept)"),
            }
        }
        (Method::Post, "/command") => match commands {
            None => text(
                req,
                403,
                "commands are off: start the view with --view-commands",
            ),
            Some(_) if access.refuse_command(&req).is_some() => {
                let why = access.refuse_command(&req).unwrap_or_default();
                log::warn!("view: a command refused: {why}");
                text(req, 403, why)
            }
            Some(_) if access.in_flight.fetch_add(1, Ordering::SeqCst) >= MAX_COMMANDS => {
                access.in_flight.fetch_sub(1, Ordering::SeqCst);
                log::warn!("view: a command refused: {MAX_COMMANDS} already in flight");
                text(
                    req,
                    503,
                    "too many commands at once (MAX_COMMANDS); try again",
                )
            }
            Some(tx) => {
                // Read and answered on a thread of its own: a client that never sends its
                // body holds only that thread, and at most MAX_COMMANDS are held.
                let tx = tx.clone();
                let in_flight = access.in_flight.clone();
                let guard = InFlight(in_flight);
                let spawned = std::thread::Builder::new()
                    .name("view-command".into())
                    .spawn(move || {
                        let _guard = guard;
                        let mut req = req;
                        let mut body = String::new();
                        let read = std::io::Read::read_to_string(
                            &mut std::io::Read::take(req.as_reader(), 4096),
                            &mut body,
                        );
                        if read.is_err() {
                            let _ = text(req, 400, "the command is not UTF-8 text");
                            return;
                        }
                        let request: Vec<Value> = body
                            .split_whitespace()
                            .map(|w| Value::Str(w.to_string()))
                            .collect();
                        let (rtx, rrx) = channel();
                        let reply = if tx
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
                        let _ = text(req, 200, &reply);
                    });
                if spawned.is_err() {
                    log::warn!("view: cannot answer a command");
                }
                Ok(())
            }
        },
        (Method::Get, _) => text(req, 404, "not found"),
        _ => text(req, 405, "only GET (and POST /command)"),
    };
    if let Err(e) = r {
        log::debug!("view: {e}");
    }
}

/// Counts a command in flight until dropped (its thread ends, or never started).
struct InFlight(Arc<AtomicUsize>);

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Writes the event stream: the newest snapshot whenever there is one, a comment every 15 s
/// to keep the connection, until the browser goes away.
fn stream_events(mut w: Box<dyn Write + Send>, hub: &Hub) {
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    if w.write_all(head.as_bytes())
        .and_then(|()| w.flush())
        .is_err()
    {
        return;
    }
    let mut seen = (0, 0);
    loop {
        let r = match hub.wait_newer(seen, Duration::from_secs(15)) {
            Some((now, send)) => {
                seen = now;
                send.iter().try_for_each(|snap| write_event(&mut w, snap))
            }
            None => w.write_all(b": still here\n\n").and_then(|()| w.flush()),
        };
        if r.is_err() {
            return;
        }
    }
}

fn write_event(w: &mut Box<dyn Write + Send>, snap: &str) -> std::io::Result<()> {
    w.write_all(b"event: frame\ndata: ")?;
    w.write_all(snap.as_bytes())?;
    w.write_all(b"\n\n")?;
    w.flush()
}
