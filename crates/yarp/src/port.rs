//! Ports: a listening socket registered with the name server, serving the tcp, text and
//! text_ack carriers, with any of
//! - a buffered input (latest-frame semantics over a bounded queue: when the reader is slow the
//!   oldest message is dropped, the writer never waits),
//! - outputs that fan out to several readers (each output has its own thread and a bounded
//!   queue, one message by default, so a slow reader loses frames and never blocks `write`),
//!   kept alive across restarts of the reader (reconnection polls the name server),
//! - an RPC handler (`d` requests from `yarp rpc` or [`RpcClient`]),
//! - admin (`[add]`, `[del]`, `[list]`, `[ver]`, `[help]`), so `yarp connect` and
//!   `yarp disconnect` work on our ports.
//!
//! A keeper thread re-registers the port when the name server restarts and re-subscribes inputs
//! asked for with [`Port::subscribe`] when their source restarts.

use crate::binary;
use crate::bottle::{self, Value};
use crate::error::{Error, Result};
use crate::image::Image;
use crate::name::{check_name, Contact, NameServer};
use crate::wire::{self, Carrier, Command};
use std::collections::VecDeque;
use std::io::{BufReader, BufWriter, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the keeper checks the registration and the subscriptions, and how long a broken
/// output waits before it tries again: reconnection takes well under a second.
pub const RETRY: Duration = Duration::from_millis(150);
/// How often a port checks that the name server still knows it.
pub const REGISTRATION_CHECK: Duration = Duration::from_millis(450);
/// Connect and handshake limit for outgoing connections.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);
/// A reader that has not acknowledged a message in this time is taken as gone.
pub const ACK_TIMEOUT: Duration = Duration::from_secs(5);

/// A request to an RPC port.
#[derive(Debug)]
pub struct Request<'a> {
    /// The sender's name (`/port`, or `anon_rpc`, `admin` for tools).
    pub from: &'a str,
    /// The request.
    pub values: &'a [Value],
}

/// What an RPC port answers.
pub type Handler = dyn Fn(&Request<'_>) -> Vec<Value> + Send + Sync;

/// How a port is opened.
pub struct PortOptions {
    /// Address to listen on and to register; `None` (the default): the name server's
    /// [`NameServer::local_host`].
    pub host: Option<std::net::IpAddr>,
    /// Messages kept for [`Port::read`]; 0 = no input. 1 gives latest-frame semantics.
    pub queue: usize,
    /// Messages each output keeps for a reader that is slow or reconnecting: 1 (the default)
    /// sends the newest only (frames); more keeps a bounded backlog, oldest dropped first
    /// (speech, annotations: messages that must not be replaced by the next).
    pub out_queue: usize,
    /// Answers `d` requests.
    pub rpc: Option<Arc<Handler>>,
}

impl std::fmt::Debug for PortOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PortOptions")
            .field("host", &self.host)
            .field("queue", &self.queue)
            .field("out_queue", &self.out_queue)
            .field("rpc", &self.rpc.is_some())
            .finish()
    }
}

impl Default for PortOptions {
    fn default() -> Self {
        PortOptions {
            host: None,
            queue: 1,
            out_queue: 1,
            rpc: None,
        }
    }
}

impl PortOptions {
    /// An output-only port.
    pub fn output() -> PortOptions {
        PortOptions {
            queue: 0,
            ..PortOptions::default()
        }
    }

    /// An output that keeps up to `backlog` messages per reader instead of the newest only.
    pub fn strict_output(backlog: usize) -> PortOptions {
        PortOptions {
            queue: 0,
            out_queue: backlog.max(1),
            ..PortOptions::default()
        }
    }

    /// An input keeping the newest `queue` messages.
    pub fn input(queue: usize) -> PortOptions {
        PortOptions {
            queue: queue.max(1),
            ..PortOptions::default()
        }
    }

    /// An RPC server.
    pub fn rpc(handler: impl Fn(&Request<'_>) -> Vec<Value> + Send + Sync + 'static) -> Self {
        PortOptions {
            queue: 0,
            rpc: Some(Arc::new(handler)),
            ..PortOptions::default()
        }
    }
}

/// A message that arrived.
#[derive(Clone, Debug, PartialEq)]
pub struct Received {
    /// The sending port.
    pub from: String,
    /// The envelope (`D <env>`), e.g. a Stamp `seq time`.
    pub envelope: Option<String>,
    /// The payload.
    pub body: Body,
}

/// A message's payload: raw bytes from tcp, or a Bottle read from a text carrier.
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    /// The message as it arrived and where the payload starts in it (after the port command;
    /// kept this way so that a frame is never copied on arrival).
    Binary {
        /// The whole message.
        message: Vec<u8>,
        /// Where the payload starts.
        start: usize,
    },
    /// A Bottle read from a text carrier.
    Text(Vec<Value>),
}

impl Received {
    /// The payload as a Bottle.
    pub fn bottle(&self) -> Result<Vec<Value>> {
        match &self.body {
            Body::Binary { message, start } => Ok(binary::decode(&message[*start..])?),
            Body::Text(v) => Ok(v.clone()),
        }
    }

    /// The payload as an image.
    pub fn image(&self) -> Result<Image> {
        match &self.body {
            Body::Binary { message, start } => Ok(Image::decode(&message[*start..])?),
            Body::Text(_) => Err(Error::Protocol(format!(
                "{} sent text where an image was expected",
                self.from
            ))),
        }
    }

    /// The payload as a Sound (a microphone's `audio:o`).
    pub fn sound(&self) -> Result<crate::Sound> {
        match &self.body {
            Body::Binary { message, start } => Ok(crate::Sound::decode(&message[*start..])?),
            Body::Text(_) => Err(Error::Protocol(format!(
                "{} sent text where a sound was expected",
                self.from
            ))),
        }
    }

    /// The envelope as a Stamp, if it is one.
    pub fn stamp(&self) -> Option<Stamp> {
        self.envelope.as_deref().and_then(Stamp::parse)
    }
}

/// YARP's `Stamp` envelope: a sequence number and a time in seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamp {
    /// Sequence number.
    pub seq: i64,
    /// Time, seconds.
    pub time: f64,
}

impl Stamp {
    /// A Stamp from its envelope text (`seq time`).
    pub fn parse(text: &str) -> Option<Stamp> {
        let v = bottle::parse_text(text).ok()?;
        match v.as_slice() {
            [Value::Int(seq), t] => Some(Stamp {
                seq: *seq,
                time: t.as_f64()?,
            }),
            _ => None,
        }
    }

    /// The envelope text.
    pub fn text(&self) -> String {
        bottle::to_text(&[Value::Int(self.seq), Value::Float(self.time)])
    }
}

/// Counters of one port.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Messages handed to `write`.
    pub written: u64,
    /// Messages delivered to a reader (counted once per reader).
    pub sent: u64,
    /// Messages an output replaced before its reader took them (slow or absent reader).
    pub dropped_out: u64,
    /// Messages that arrived.
    pub received: u64,
    /// Messages the input queue dropped because the reader was slow.
    pub dropped_in: u64,
}

struct Outgoing {
    cmd: Vec<u8>,
    payload: Arc<Vec<u8>>,
}

struct Slot {
    msgs: VecDeque<Arc<Outgoing>>,
    closing: bool,
    connected: bool,
}

struct Output {
    target: String,
    slot: Mutex<Slot>,
    wake: Condvar,
}

/// An output and its thread.
type OutputEntry = (Arc<Output>, Option<JoinHandle<()>>);

struct InputConn {
    id: u64,
    from: String,
    carrier: &'static str,
    stream: TcpStream,
}

struct Inner {
    name: String,
    ns: NameServer,
    host: String,
    addr: SocketAddr,
    closed: AtomicBool,
    queue: usize,
    out_queue: usize,
    inbox: Mutex<VecDeque<Received>>,
    arrived: Condvar,
    rpc: Option<Arc<Handler>>,
    outputs: Mutex<Vec<OutputEntry>>,
    inputs: Mutex<Vec<InputConn>>,
    pulls: Mutex<Vec<(String, Option<Instant>)>>,
    next_id: AtomicU64,
    written: AtomicU64,
    sent: AtomicU64,
    dropped_out: AtomicU64,
    received: AtomicU64,
    dropped_in: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A thread that panicked while holding a lock leaves data that is still consistent here
    // (every critical section is a few assignments); keep serving rather than propagate.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// An open YARP port. Closing (or dropping) it unregisters the name and closes connections.
pub struct Port {
    inner: Arc<Inner>,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Port {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Port")
            .field("name", &self.inner.name)
            .field("addr", &self.inner.addr)
            .finish()
    }
}

impl Port {
    /// Binds a socket, registers `name` with the name server and starts serving.
    pub fn open(ns: &NameServer, name: &str, opts: PortOptions) -> Result<Port> {
        check_name(name)?;
        let ip = match opts.host {
            Some(ip) => ip,
            None => ns.local_host()?,
        };
        let listener = TcpListener::bind((ip, 0))
            .map_err(Error::io(&format!("binding a socket for {name} on {ip}")))?;
        let addr = listener
            .local_addr()
            .map_err(Error::io("reading the bound address"))?;
        let host = ip.to_string();
        ns.register(name, &host, addr.port())?;
        let inner = Arc::new(Inner {
            name: name.to_string(),
            ns: ns.clone(),
            host,
            addr,
            closed: AtomicBool::new(false),
            queue: opts.queue,
            out_queue: opts.out_queue.max(1),
            inbox: Mutex::new(VecDeque::new()),
            arrived: Condvar::new(),
            rpc: opts.rpc,
            outputs: Mutex::new(Vec::new()),
            inputs: Mutex::new(Vec::new()),
            pulls: Mutex::new(Vec::new()),
            next_id: AtomicU64::new(1),
            written: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped_out: AtomicU64::new(0),
            received: AtomicU64::new(0),
            dropped_in: AtomicU64::new(0),
        });
        let accept = {
            let inner = inner.clone();
            std::thread::Builder::new()
                .name(format!("yarp accept {name}"))
                .spawn(move || accept_loop(inner, listener))
                .map_err(Error::io("starting the accept thread"))?
        };
        let keeper = {
            let inner = inner.clone();
            std::thread::Builder::new()
                .name(format!("yarp keeper {name}"))
                .spawn(move || keeper_loop(inner))
                .map_err(Error::io("starting the keeper thread"))?
        };
        Ok(Port {
            inner,
            threads: vec![accept, keeper],
        })
    }

    /// The port's name.
    pub fn name(&self) -> &str {
        &self.inner.name
    }

    /// The socket the port listens on.
    pub fn addr(&self) -> SocketAddr {
        self.inner.addr
    }

    /// Sends a Bottle to every reader.
    pub fn write(&self, values: &[Value]) {
        self.write_bytes(None, binary::encode(values));
    }

    /// Sends a Bottle with a Stamp envelope.
    pub fn write_stamped(&self, values: &[Value], stamp: Stamp) {
        self.write_bytes(Some(stamp.text()), binary::encode(values));
    }

    /// Sends an image, with a Stamp envelope when given (as iCub's grabbers do).
    pub fn write_image(&self, image: &Image, stamp: Option<Stamp>) {
        self.write_bytes(stamp.map(|s| s.text()), image.encode());
    }

    /// Sends packed pixel rows as an image without making an [`Image`] first (one copy, into
    /// the message).
    pub fn write_pixels(
        &self,
        width: usize,
        height: usize,
        pixel: crate::PixelType,
        data: &[u8],
        stamp: Option<Stamp>,
    ) -> Result<()> {
        let mut out = Vec::new();
        crate::image::encode_pixels(width, height, pixel, data, &mut out)?;
        self.write_bytes(stamp.map(|s| s.text()), out);
        Ok(())
    }

    /// Sends depth in metres as a float image (`ImageOf<PixelFloat>`), straight from `depth_m`.
    pub fn write_depth(
        &self,
        width: usize,
        height: usize,
        depth_m: &[f32],
        stamp: Option<Stamp>,
    ) -> Result<()> {
        let mut out = Vec::new();
        crate::image::encode_f32(width, height, depth_m, &mut out)?;
        self.write_bytes(stamp.map(|s| s.text()), out);
        Ok(())
    }

    /// Sends a Sound (as a microphone's `AudioRecorderWrapper` does), with a Stamp envelope
    /// when given.
    pub fn write_sound(&self, sound: &crate::Sound, stamp: Option<Stamp>) -> Result<()> {
        let out = sound.encode()?;
        self.write_bytes(stamp.map(|s| s.text()), out);
        Ok(())
    }

    /// Sends an already encoded payload (a Bottle or an image) with an optional envelope.
    pub fn write_bytes(&self, envelope: Option<String>, payload: Vec<u8>) {
        self.inner.written.fetch_add(1, Ordering::Relaxed);
        let msg = Arc::new(Outgoing {
            cmd: Command::Data {
                reply: false,
                envelope,
            }
            .encode(),
            payload: Arc::new(payload),
        });
        for (out, _) in lock(&self.inner.outputs).iter() {
            let mut slot = lock(&out.slot);
            slot.msgs.push_back(msg.clone());
            while slot.msgs.len() > self.inner.out_queue {
                slot.msgs.pop_front();
                self.inner.dropped_out.fetch_add(1, Ordering::Relaxed);
            }
            out.wake.notify_one();
        }
    }

    /// The next message, waiting up to `timeout`; `Ok(None)` when nothing came.
    pub fn read(&self, timeout: Duration) -> Result<Option<Received>> {
        if self.inner.queue == 0 {
            return Err(Error::Protocol(format!(
                "{} was opened without an input queue",
                self.inner.name
            )));
        }
        let deadline = Instant::now() + timeout;
        let mut inbox = lock(&self.inner.inbox);
        loop {
            if let Some(m) = inbox.pop_front() {
                return Ok(Some(m));
            }
            if self.inner.closed.load(Ordering::SeqCst) {
                return Err(Error::Closed(self.inner.name.clone()));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            inbox = self
                .inner
                .arrived
                .wait_timeout(inbox, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// Adds an output to the port `target` and keeps it: when the reader goes away the output
    /// reconnects as soon as the name server knows the reader again. Returns whether the first
    /// connection succeeded (the output stays either way; [`Port::disconnect`] removes it).
    pub fn connect(&self, target: &str) -> Result<bool> {
        check_name(target)?;
        Ok(add_output(&self.inner, target, true).is_ok())
    }

    /// Removes the output to `target` (politely closing it); `false` when there was none.
    pub fn disconnect(&self, target: &str) -> bool {
        remove_output(&self.inner, target)
    }

    /// Keeps an input from `source`: asks `source` to connect to us (as `yarp connect source
    /// us` would) now and again whenever that connection is missing.
    pub fn subscribe(&self, source: &str) -> Result<()> {
        check_name(source)?;
        let mut pulls = lock(&self.inner.pulls);
        if !pulls.iter().any(|(s, _)| s == source) {
            pulls.push((source.to_string(), None));
        }
        drop(pulls);
        resubscribe(&self.inner);
        Ok(())
    }

    /// Names of the ports we send to, and whether each is connected now.
    pub fn outputs(&self) -> Vec<(String, bool)> {
        lock(&self.inner.outputs)
            .iter()
            .map(|(o, _)| (o.target.clone(), lock(&o.slot).connected))
            .collect()
    }

    /// Names of the ports connected to us.
    pub fn inputs(&self) -> Vec<String> {
        lock(&self.inner.inputs)
            .iter()
            .map(|c| c.from.clone())
            .collect()
    }

    /// Waits until an output to `target` is connected.
    pub fn wait_connected(&self, target: &str, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.outputs().iter().any(|(t, c)| t == target && *c) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// Waits until `source` is connected to us.
    pub fn wait_input(&self, source: &str, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.inputs().iter().any(|f| f == source) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// Messages counted so far.
    pub fn stats(&self) -> Stats {
        let i = &self.inner;
        Stats {
            written: i.written.load(Ordering::Relaxed),
            sent: i.sent.load(Ordering::Relaxed),
            dropped_out: i.dropped_out.load(Ordering::Relaxed),
            received: i.received.load(Ordering::Relaxed),
            dropped_in: i.dropped_in.load(Ordering::Relaxed),
        }
    }

    /// Closes outputs politely, drops inputs, unregisters the name and stops the threads.
    pub fn close(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        let inner = &self.inner;
        if inner.closed.swap(true, Ordering::SeqCst) {
            return;
        }
        let outs: Vec<_> = lock(&inner.outputs).drain(..).collect();
        for (o, _) in &outs {
            lock(&o.slot).closing = true;
            o.wake.notify_all();
        }
        for (_, h) in outs {
            if let Some(h) = h {
                let _ = h.join();
            }
        }
        for c in lock(&inner.inputs).iter() {
            let _ = c.stream.shutdown(Shutdown::Both);
        }
        inner.arrived.notify_all();
        let _ = inner.ns.unregister(&inner.name);
        // Wake the accept loop.
        let _ = TcpStream::connect_timeout(&inner.addr, CONNECT_TIMEOUT);
        for h in self.threads.drain(..) {
            let _ = h.join();
        }
    }
}

impl Drop for Port {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Connections a port serves at once; more are closed at once (a flood cannot exhaust threads).
pub const MAX_CONNECTIONS: usize = 256;

fn accept_loop(inner: Arc<Inner>, listener: TcpListener) {
    let live = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    for stream in listener.incoming() {
        if inner.closed.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        if live.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
            note(&inner, "too many connections: refusing one");
            continue;
        }
        live.fetch_add(1, Ordering::SeqCst);
        let (inner, live) = (inner.clone(), live.clone());
        let spawned = std::thread::Builder::new()
            .name(format!("yarp in {}", inner.name))
            .spawn({
                let live = live.clone();
                move || {
                    if let Err(e) = serve(&inner, stream) {
                        if !inner.closed.load(Ordering::SeqCst) {
                            note(&inner, &format!("input connection ended: {e}"));
                        }
                    }
                    live.fetch_sub(1, Ordering::SeqCst);
                }
            });
        if spawned.is_err() {
            live.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// A connection-level event worth a warning (a peer that vanished, a malformed message): through
/// the `log` facade, so the program decides where it goes (`socialteach`: stderr, `RUST_LOG`).
fn note(inner: &Inner, msg: &str) {
    log::warn!("[yarp {}] {msg}", inner.name);
}

/// Serves one accepted connection until it closes.
fn serve(inner: &Arc<Inner>, stream: TcpStream) -> Result<()> {
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(Error::io("setting a timeout"))?;
    let _ = stream.set_nodelay(true);
    let mut r = BufReader::with_capacity(1 << 16, stream.try_clone().map_err(Error::io("clone"))?);
    let header = match wire::read8(&mut r, "the carrier header") {
        Ok(h) => h,
        // The accept loop's own wake-up, or a port scanner.
        Err(_) => return Ok(()),
    };
    let carrier = wire::identify(&header)?;
    let mut w = BufWriter::new(stream.try_clone().map_err(Error::io("clone"))?);
    match carrier {
        Carrier::Tcp { acks } => {
            let from = wire::read_name(&mut r)?;
            w.write_all(&wire::yarp_number(inner.addr.port() as i32))
                .and_then(|_| w.flush())
                .map_err(Error::io("answering the tcp header"))?;
            // A stream may stay idle for long: no read timeout after the handshake.
            stream
                .set_read_timeout(None)
                .map_err(Error::io("clearing the timeout"))?;
            let id = track_input(inner, &from, "tcp", &stream)?;
            let res = serve_tcp(inner, &from, acks, &mut r, &mut w);
            untrack_input(inner, id);
            res
        }
        Carrier::Text | Carrier::TextAck => {
            let ack = carrier == Carrier::TextAck;
            let from = wire::read_line(&mut r)?
                .unwrap_or_default()
                .trim()
                .to_string();
            w.write_all(format!("Welcome {from}\r\n").as_bytes())
                .and_then(|_| w.flush())
                .map_err(Error::io("answering the text header"))?;
            stream
                .set_read_timeout(None)
                .map_err(Error::io("clearing the timeout"))?;
            let id = track_input(inner, &from, if ack { "text_ack" } else { "text" }, &stream)?;
            let res = serve_text(inner, &from, ack, &mut r, &mut w);
            untrack_input(inner, id);
            res
        }
        Carrier::NameServer => Err(Error::Protocol(
            "a name-server command was sent to a port".into(),
        )),
    }
}

fn track_input(inner: &Inner, from: &str, carrier: &'static str, s: &TcpStream) -> Result<u64> {
    let id = inner.next_id.fetch_add(1, Ordering::Relaxed);
    let stream = s.try_clone().map_err(Error::io("clone"))?;
    lock(&inner.inputs).push(InputConn {
        id,
        from: from.to_string(),
        carrier,
        stream,
    });
    Ok(id)
}

fn untrack_input(inner: &Inner, id: u64) {
    let mut gone = Vec::new();
    lock(&inner.inputs).retain(|c| {
        if c.id == id {
            gone.push(c.from.clone());
        }
        c.id != id
    });
    // A subscribed source that went away is asked again at the keeper's next look.
    for (src, asked) in lock(&inner.pulls).iter_mut() {
        if gone.contains(src) {
            *asked = None;
        }
    }
}

fn deliver(inner: &Inner, msg: Received) {
    inner.received.fetch_add(1, Ordering::Relaxed);
    if inner.queue == 0 {
        return;
    }
    let mut inbox = lock(&inner.inbox);
    while inbox.len() >= inner.queue {
        inbox.pop_front();
        inner.dropped_in.fetch_add(1, Ordering::Relaxed);
    }
    inbox.push_back(msg);
    inner.arrived.notify_one();
}

fn serve_tcp(
    inner: &Arc<Inner>,
    from: &str,
    acks: bool,
    r: &mut BufReader<TcpStream>,
    w: &mut BufWriter<TcpStream>,
) -> Result<()> {
    loop {
        let Some(body) = wire::read_message(r)? else {
            return Ok(());
        };
        let (cmd, used) = Command::decode(&body)?;
        let mut reply: Option<Vec<u8>> = None;
        let mut quit = false;
        match cmd {
            Command::Data {
                reply: want,
                envelope,
            } => {
                if want {
                    let values = binary::decode(&body[used..]);
                    reply = Some(binary::encode(&match (&inner.rpc, values) {
                        (Some(h), Ok(v)) => h(&Request { from, values: &v }),
                        (Some(_), Err(e)) => vec![
                            Value::Vocab("fail".into()),
                            Value::Str(format!("request is not a bottle: {e}")),
                        ],
                        (None, _) => Vec::new(),
                    }));
                }
                if inner.rpc.is_none() || !want {
                    deliver(
                        inner,
                        Received {
                            from: from.to_string(),
                            envelope,
                            body: Body::Binary {
                                message: body,
                                start: used,
                            },
                        },
                    );
                }
            }
            Command::Admin => {
                let v = binary::decode(&body[used..])?;
                reply = Some(binary::encode(&admin(inner, from, &v)));
            }
            Command::Quit => quit = true,
            Command::Other(c) => {
                return Err(Error::Protocol(format!(
                    "port command {c:?} is not served (only d, D, a, q)"
                )))
            }
        }
        if let Some(rep) = reply {
            w.write_all(&rep).map_err(Error::io("sending a reply"))?;
        }
        if acks {
            wire::write_ack(w)?;
        } else {
            w.flush().map_err(Error::io("sending a reply"))?;
        }
        if quit {
            return Ok(());
        }
    }
}

fn serve_text(
    inner: &Arc<Inner>,
    from: &str,
    ack: bool,
    r: &mut BufReader<TcpStream>,
    w: &mut BufWriter<TcpStream>,
) -> Result<()> {
    loop {
        let Some(line) = wire::read_line(r)? else {
            return Ok(());
        };
        let cmd = if line.is_empty() {
            continue;
        } else {
            Command::decode(&{
                let mut b = (line.len() as i32 + 1).to_le_bytes().to_vec();
                b.extend_from_slice(&[b'~', 0, 0, 1]);
                b.extend_from_slice(line.as_bytes());
                b.push(0);
                b
            })?
            .0
        };
        let mut reply: Option<Vec<Value>> = None;
        match cmd {
            Command::Quit => {
                if ack {
                    let _ = w.write_all(b"<ACK>\r\n").and_then(|_| w.flush());
                }
                return Ok(());
            }
            Command::Data {
                reply: want,
                envelope,
            } => {
                let text = wire::read_line(r)?.unwrap_or_default();
                let values = bottle::parse_text(&text);
                if want && inner.rpc.is_some() {
                    reply = Some(match (&inner.rpc, values) {
                        (Some(h), Ok(v)) => h(&Request { from, values: &v }),
                        (_, Err(e)) => vec![
                            Value::Vocab("fail".into()),
                            Value::Str(format!("request is not a bottle: {e}")),
                        ],
                        (None, Ok(_)) => Vec::new(),
                    });
                } else {
                    match values {
                        Ok(v) => deliver(
                            inner,
                            Received {
                                from: from.to_string(),
                                envelope,
                                body: Body::Text(v),
                            },
                        ),
                        Err(e) => note(inner, &format!("{from} sent a bad text bottle: {e}")),
                    }
                    if want {
                        reply = Some(Vec::new());
                    }
                }
            }
            Command::Admin => {
                let text = wire::read_line(r)?.unwrap_or_default();
                reply = Some(match bottle::parse_text(&text) {
                    Ok(v) => admin(inner, from, &v),
                    Err(e) => fail(&format!("admin message is not a bottle: {e}")),
                });
            }
            Command::Other(c) => {
                reply = Some(fail(&format!(
                    "Port command {c:?} not understood; this port serves d, D, a and q"
                )));
            }
        }
        if let Some(rep) = reply {
            w.write_all(bottle::to_text(&rep).as_bytes())
                .and_then(|_| w.write_all(b"\r\n"))
                .map_err(Error::io("sending a text reply"))?;
        }
        if ack {
            w.write_all(b"<ACK>\r\n")
                .map_err(Error::io("sending <ACK>"))?;
        }
        w.flush().map_err(Error::io("sending a text reply"))?;
    }
}

fn fail(msg: &str) -> Vec<Value> {
    vec![Value::Int(-1), Value::Str(format!("{msg}\r\n"))]
}

fn ok(msg: &str) -> Vec<Value> {
    vec![Value::Int(0), Value::Str(format!("{msg}\r\n"))]
}

/// `carrier://name` or `carrier:/name` or `/name` → name (tcp-like carriers only).
fn parse_target(t: &str) -> std::result::Result<String, String> {
    match t.split_once(":/") {
        None => Ok(t.to_string()),
        Some((carrier, rest)) => {
            if !matches!(carrier, "tcp" | "fast_tcp" | "") {
                return Err(format!(
                    "carrier {carrier} is not offered by this port (tcp only)"
                ));
            }
            Ok(if rest.starts_with('/') {
                rest.to_string()
            } else {
                format!("/{rest}")
            })
        }
    }
}

/// Admin commands (`PortCore::adminBlock`): the ones `yarp connect`, `yarp disconnect` and
/// `yarp ping`-style tools use.
fn admin(inner: &Arc<Inner>, _from: &str, v: &[Value]) -> Vec<Value> {
    let cmd = match v.first() {
        Some(Value::Vocab(s)) | Some(Value::Str(s)) => s.as_str(),
        _ => "",
    };
    let arg = v.get(1).and_then(|a| match a {
        Value::Str(s) | Value::Vocab(s) => Some(s.as_str()),
        _ => None,
    });
    match cmd {
        "ver" => vec![
            Value::Vocab("ver".into()),
            Value::Int(1),
            Value::Int(2),
            Value::Int(3),
        ],
        "help" => [
            "[help] # give this help",
            "[ver] # report protocol version information",
            "[add] $portname # add an output connection",
            "[del] $portname # remove an input or output connection",
            "[list] [in] # list input connections",
            "[list] [out] # list output connections",
            "[list] [in] $portname # give details for input",
            "[list] [out] $portname # give details for output",
        ]
        .iter()
        .map(|s| Value::Str(s.to_string()))
        .collect(),
        "add" => {
            let Some(t) = arg else {
                return fail("[add] needs a port name");
            };
            let target = match parse_target(t) {
                Ok(n) => n,
                Err(e) => return fail(&e),
            };
            if check_name(&target).is_err() {
                return fail(&format!("{t} is not a port name"));
            }
            if lock(&inner.outputs).iter().any(|(o, _)| o.target == target) {
                return fail(&format!(
                    "Already connected from {} to {target}",
                    inner.name
                ));
            }
            match add_output(inner, &target, false) {
                Ok(()) => ok(&format!("Added connection from {} to {t}", inner.name)),
                Err(e) => fail(&format!(
                    "Failure: cannot connect {} to {target}: {e}",
                    inner.name
                )),
            }
        }
        "del" => {
            let Some(t) = arg else {
                return fail("[del] needs a port name");
            };
            let target = parse_target(t).unwrap_or_else(|_| t.to_string());
            let mut done = remove_output(inner, &target);
            lock(&inner.pulls).retain(|(s, _)| s != &target);
            for c in lock(&inner.inputs).iter().filter(|c| c.from == target) {
                let _ = c.stream.shutdown(Shutdown::Both);
                done = true;
            }
            if done {
                ok(&format!(
                    "Removed connection from {} to {target}",
                    inner.name
                ))
            } else {
                fail(&format!(
                    "Could not find an incoming or outgoing connection to {target}"
                ))
            }
        }
        "list" => {
            let dir = arg.unwrap_or("");
            let name = v.get(2).and_then(|a| {
                a.as_str().or(match a {
                    Value::Vocab(s) => Some(s.as_str()),
                    _ => None,
                })
            });
            match (dir, name) {
                ("out", None) => lock(&inner.outputs)
                    .iter()
                    .filter(|(o, _)| lock(&o.slot).connected)
                    .map(|(o, _)| Value::Str(o.target.clone()))
                    .collect(),
                ("out", Some(n)) => lock(&inner.outputs)
                    .iter()
                    .find(|(o, _)| o.target == n && lock(&o.slot).connected)
                    .map(|(o, _)| connection_info(&inner.name, &o.target, "tcp"))
                    .unwrap_or_default(),
                ("in", None) => lock(&inner.inputs)
                    .iter()
                    .map(|c| Value::Str(c.from.clone()))
                    .collect(),
                ("in", Some(n)) => lock(&inner.inputs)
                    .iter()
                    .find(|c| c.from == n)
                    .map(|c| connection_info(&c.from, &inner.name, c.carrier))
                    .unwrap_or_default(),
                _ => fail("[list] needs [in] or [out]"),
            }
        }
        other => fail(&format!(
            "admin command [{other}] is not served; try [help]"
        )),
    }
}

fn connection_info(from: &str, to: &str, carrier: &str) -> Vec<Value> {
    let pair = |k: &str, v: &str| Value::List(vec![Value::Str(k.into()), Value::Str(v.into())]);
    vec![pair("from", from), pair("to", to), pair("carrier", carrier)]
}

/// Opens a tcp connection to `target` and does the handshake.
fn dial(ns: &NameServer, from: &str, target: &str) -> Result<TcpStream> {
    let c = ns
        .query(target)?
        .ok_or_else(|| Error::NotFound(target.to_string()))?;
    dial_contact(&c, from)
}

fn dial_contact(c: &Contact, from: &str) -> Result<TcpStream> {
    let what = format!("connecting to {} at {}:{}", c.name, c.host, c.port);
    let mut s =
        TcpStream::connect_timeout(&c.addr()?, CONNECT_TIMEOUT).map_err(Error::io(&what))?;
    let _ = s.set_nodelay(true);
    s.set_read_timeout(Some(CONNECT_TIMEOUT))
        .and_then(|_| s.set_write_timeout(Some(ACK_TIMEOUT)))
        .map_err(Error::io(&what))?;
    s.write_all(&wire::tcp_header()).map_err(Error::io(&what))?;
    wire::write_name(&mut s, from)?;
    let reply = wire::read8(&mut s, &format!("the tcp header reply of {}", c.name))?;
    if wire::parse_yarp_number(&reply).is_none() {
        return Err(Error::Protocol(format!(
            "{} answered the tcp header with {reply:02x?}",
            c.name
        )));
    }
    s.set_read_timeout(Some(ACK_TIMEOUT))
        .map_err(Error::io(&what))?;
    Ok(s)
}

fn add_output(inner: &Arc<Inner>, target: &str, persistent: bool) -> Result<()> {
    let first = dial(&inner.ns, &inner.name, target);
    if first.is_err() && !persistent {
        return first.map(|_| ());
    }
    let out = Arc::new(Output {
        target: target.to_string(),
        slot: Mutex::new(Slot {
            msgs: VecDeque::new(),
            closing: false,
            connected: first.is_ok(),
        }),
        wake: Condvar::new(),
    });
    let (res, stream) = match first {
        Ok(s) => (Ok(()), Some(s)),
        Err(e) => (Err(e), None),
    };
    let h = {
        let inner = inner.clone();
        let out = out.clone();
        std::thread::Builder::new()
            .name(format!("yarp out {target}"))
            .spawn(move || output_loop(inner, out, stream))
            .map_err(Error::io("starting an output thread"))?
    };
    let mut outs = lock(&inner.outputs);
    outs.retain(|(o, _)| o.target != target);
    outs.push((out, Some(h)));
    res
}

fn remove_output(inner: &Inner, target: &str) -> bool {
    let removed: Vec<_> = {
        let mut outs = lock(&inner.outputs);
        let (gone, keep): (Vec<_>, Vec<_>) = outs.drain(..).partition(|(o, _)| o.target == target);
        *outs = keep;
        gone
    };
    let any = !removed.is_empty();
    for (o, h) in removed {
        lock(&o.slot).closing = true;
        o.wake.notify_all();
        // The admin reply may come from this output's own peer: do not wait for the thread.
        drop(h);
    }
    any
}

fn output_loop(inner: Arc<Inner>, out: Arc<Output>, mut stream: Option<TcpStream>) {
    loop {
        if let Some(s) = stream.take() {
            lock(&out.slot).connected = true;
            let res = pump(&inner, &out, s);
            lock(&out.slot).connected = false;
            match res {
                Ok(()) => return, // closed on purpose
                Err(e) => note(&inner, &format!("output to {} broke: {e}", out.target)),
            }
        }
        // Wait, then look the reader up again (it may have restarted on another socket).
        {
            let slot = lock(&out.slot);
            let (slot, _) = out
                .wake
                .wait_timeout_while(slot, RETRY, |s| !s.closing)
                .unwrap_or_else(|p| p.into_inner());
            if slot.closing {
                return;
            }
        }
        if inner.closed.load(Ordering::SeqCst) {
            return;
        }
        stream = dial(&inner.ns, &inner.name, &out.target).ok();
    }
}

/// Sends messages from the slot until closed (`Ok`) or the connection breaks (`Err`).
fn pump(inner: &Inner, out: &Output, s: TcpStream) -> Result<()> {
    let mut r = BufReader::new(s.try_clone().map_err(Error::io("clone"))?);
    let mut w = s;
    loop {
        let msg = {
            let mut slot = lock(&out.slot);
            loop {
                if slot.closing {
                    break None;
                }
                if let Some(m) = slot.msgs.pop_front() {
                    break Some(m);
                }
                slot = out.wake.wait(slot).unwrap_or_else(|p| p.into_inner());
            }
        };
        let Some(msg) = msg else {
            let _ = wire::write_message(&mut w, &[&Command::Quit.encode()]);
            let _ = wire::read_ack(&mut r);
            let _ = w.shutdown(Shutdown::Both);
            return Ok(());
        };
        let res = wire::write_message(&mut w, &[&msg.cmd, &msg.payload])
            .and_then(|_| wire::read_ack(&mut r));
        // On error this message was in flight: it is lost, the next goes to the new connection.
        res?;
        inner.sent.fetch_add(1, Ordering::Relaxed);
    }
}

fn keeper_loop(inner: Arc<Inner>) {
    let mut checked = Instant::now();
    while !inner.closed.load(Ordering::SeqCst) {
        std::thread::sleep(RETRY);
        if inner.closed.load(Ordering::SeqCst) {
            return;
        }
        resubscribe(&inner);
        // A restarted name server has forgotten us: register again. Checked twice a second,
        // not at every tick, to keep the name server's load low with many ports.
        if checked.elapsed() < REGISTRATION_CHECK {
            continue;
        }
        checked = Instant::now();
        match inner.ns.query(&inner.name) {
            Ok(Some(c)) if c.port == inner.addr.port() => {}
            Ok(found) => {
                if inner
                    .ns
                    .register(&inner.name, &inner.host, inner.addr.port())
                    .is_ok()
                {
                    note(
                        &inner,
                        &format!("registered again with the name server (it had {found:?})"),
                    );
                }
            }
            Err(_) => {}
        }
    }
}

/// Asks each subscribed source that is not connected to us to connect.
fn resubscribe(inner: &Arc<Inner>) {
    let connected: Vec<String> = lock(&inner.inputs).iter().map(|c| c.from.clone()).collect();
    let mut todo = Vec::new();
    {
        let mut pulls = lock(&inner.pulls);
        for (src, asked) in pulls.iter_mut() {
            if connected.contains(src) {
                // Connected: when it drops, ask again at once.
                *asked = None;
                continue;
            }
            let recent = asked.is_some_and(|t| t.elapsed() < Duration::from_millis(600));
            if !connected.contains(src) && !recent {
                todo.push(src.clone());
            }
        }
    }
    for src in todo {
        let add = vec![
            Value::Vocab("add".into()),
            Value::Str(format!("tcp:/{}", inner.name)),
        ];
        match admin_request(&inner.ns, &src, &add) {
            Ok(r) if matches!(r.first(), Some(Value::Int(0))) => {
                // Give the new connection time to arrive before asking again.
                for (s, asked) in lock(&inner.pulls).iter_mut() {
                    if *s == src {
                        *asked = Some(Instant::now());
                    }
                }
            }
            Ok(r) => note(
                inner,
                &format!("{src} refused to connect to us: {}", bottle::to_text(&r)),
            ),
            Err(_) => {}
        }
    }
}

/// Sends an admin Bottle to the port `target` and returns its reply (binary admin over tcp).
pub fn admin_request(ns: &NameServer, target: &str, values: &[Value]) -> Result<Vec<Value>> {
    let s = dial(ns, "admin", target)?;
    request(s, &Command::Admin, values)
}

fn request(s: TcpStream, cmd: &Command, values: &[Value]) -> Result<Vec<Value>> {
    let mut r = BufReader::new(s.try_clone().map_err(Error::io("clone"))?);
    let mut w = s;
    let mut ask = |cmd: &Command, payload: &[u8]| -> Result<Vec<Value>> {
        wire::write_message(&mut w, &[&cmd.encode(), payload])?;
        let (v, _) = binary::read_from(&mut r, wire::MAX_MESSAGE)?;
        wire::read_ack(&mut r)?;
        Ok(v)
    };
    let v = ask(cmd, &binary::encode(values))?;
    let _ = wire::write_message(&mut w, &[&Command::Quit.encode()]);
    let _ = wire::read_ack(&mut r);
    Ok(v)
}

/// Asks `source` to send to `dest` (what `yarp connect source dest` does).
pub fn connect_ports(ns: &NameServer, source: &str, dest: &str) -> Result<()> {
    let r = admin_request(
        ns,
        source,
        &[
            Value::Vocab("add".into()),
            Value::Str(format!("tcp:/{dest}")),
        ],
    )?;
    match r.first() {
        Some(Value::Int(0)) => Ok(()),
        _ => Err(Error::Protocol(format!(
            "{source} would not connect to {dest}: {}",
            bottle::to_text(&r)
        ))),
    }
}

/// An RPC client: sends a request Bottle, waits for the reply. Reconnects once on failure.
#[derive(Debug)]
pub struct RpcClient {
    ns: NameServer,
    name: String,
    target: String,
    conn: Option<(BufReader<TcpStream>, TcpStream)>,
    timeout: Duration,
}

impl RpcClient {
    /// `name` is how we introduce ourselves (YARP tools use `anon_rpc`).
    pub fn new(ns: &NameServer, name: &str, target: &str, timeout: Duration) -> Result<Self> {
        check_name(target)?;
        Ok(RpcClient {
            ns: ns.clone(),
            name: name.to_string(),
            target: target.to_string(),
            conn: None,
            timeout,
        })
    }

    /// Sends `values` and waits for the reply (reconnecting once if the server went away).
    pub fn call(&mut self, values: &[Value]) -> Result<Vec<Value>> {
        match self.try_call(values) {
            Ok(v) => Ok(v),
            Err(Error::Timeout(w)) => {
                self.conn = None;
                Err(Error::Timeout(w))
            }
            Err(_) => {
                self.conn = None;
                self.try_call(values)
            }
        }
    }

    fn try_call(&mut self, values: &[Value]) -> Result<Vec<Value>> {
        if self.conn.is_none() {
            let s = dial(&self.ns, &self.name, &self.target)?;
            s.set_read_timeout(Some(self.timeout))
                .map_err(Error::io("setting a timeout"))?;
            let r = BufReader::new(s.try_clone().map_err(Error::io("clone"))?);
            self.conn = Some((r, s));
        }
        let Some((r, w)) = self.conn.as_mut() else {
            return Err(Error::Closed(self.target.clone()));
        };
        let cmd = Command::Data {
            reply: true,
            envelope: None,
        };
        wire::write_message(w, &[&cmd.encode(), &binary::encode(values)])?;
        let (v, _) = binary::read_from(&mut *r, wire::MAX_MESSAGE)
            .map_err(|e| Error::Protocol(format!("reply of {}: {e}", self.target)))?;
        wire::read_ack(r)?;
        Ok(v)
    }
}

impl Drop for RpcClient {
    fn drop(&mut self) {
        if let Some((mut r, mut w)) = self.conn.take() {
            let _ = wire::write_message(&mut w, &[&Command::Quit.encode()]);
            let _ = wire::read_ack(&mut r);
        }
    }
}
