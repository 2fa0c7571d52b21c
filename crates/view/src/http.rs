//! The view's HTTP/1.1 server: requests read under named limits, a thread per connection
//! from a bounded number, read and write timeouts on every socket.
//!
//! Why not a crate's server: tiny_http (used before) has no setting for the size or number of
//! a request's header lines, nor for timeouts or its connection threads; hyper and the servers
//! built on it bring an async runtime (tokio) for a page, a stream and a few small replies.
//! The request head is parsed by `httparse` (the parser hyper uses, no dependencies) into a
//! fixed array of [`MAX_HEADERS`]; what is written here is the reading under limits, the
//! connection count and the replies.
//!
//! Each connection has its own thread, so a slow, stalled or pipelining client holds only its
//! own connection: no head-of-line stall between clients. At most [`MAX_CONNECTIONS`] are
//! served at once (the next is answered 503 and closed); a request's head and body must come
//! within [`REQUEST_TIMEOUT`] of its first byte, a kept-alive connection waits at most
//! [`IDLE_TIMEOUT`] for the next request, and a write that cannot go on for [`WRITE_TIMEOUT`]
//! (a client that never reads) closes the connection.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A request's head (request line and header lines) is at most this many bytes (431 beyond).
pub const MAX_HEAD_BYTES: usize = 8 * 1024;
/// A request has at most this many header lines (431 beyond).
pub const MAX_HEADERS: usize = 32;
/// A request's body is at most this many bytes (413 beyond); only `POST /command` has one.
pub const MAX_BODY_BYTES: usize = 4096;
/// Connections served at once, event streams included (more are answered 503 and closed).
pub const MAX_CONNECTIONS: usize = 64;
/// A request's head and body must come within this time of its first byte (408 beyond).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(10);
/// A kept-alive connection waits this long for its next request, then closes.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(5);
/// A write that cannot go on for this long (a client that does not read) closes the
/// connection.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(10);

/// A request as read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// `GET`, `POST`, ...
    pub method: String,
    /// The target without its query.
    pub path: String,
    /// Header lines, names as sent.
    pub headers: Vec<(String, String)>,
    /// The body (at most [`MAX_BODY_BYTES`]).
    pub body: Vec<u8>,
    /// Whether the connection stays open after the reply.
    pub keep_alive: bool,
}

impl Request {
    /// The first header of that name (any case), if its value is text.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// Why no request was read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The client closed the connection (or kept it idle past [`IDLE_TIMEOUT`]) between
    /// requests: nothing to answer.
    #[error("the connection closed")]
    Closed,
    /// A request began and did not end within [`REQUEST_TIMEOUT`] (or the client closed in
    /// its middle).
    #[error("the request did not come whole within {REQUEST_TIMEOUT:?} (REQUEST_TIMEOUT)")]
    Timeout,
    /// A named limit was hit.
    #[error("{what} is over {limit} ({name})")]
    TooLarge {
        /// What was too large.
        what: &'static str,
        /// The limit.
        limit: usize,
        /// The limit's constant.
        name: &'static str,
        /// The status to answer.
        status: u16,
    },
    /// Not an HTTP/1.x request we can read.
    #[error("malformed request: {0}")]
    Malformed(String),
    /// The socket failed.
    #[error("reading the request: {0}")]
    Io(#[source] io::Error),
}

impl ReadError {
    /// The status to answer with, or `None` to close without an answer.
    pub fn status(&self) -> Option<u16> {
        match self {
            ReadError::Closed | ReadError::Io(_) => None,
            ReadError::Timeout => Some(408),
            ReadError::TooLarge { status, .. } => Some(*status),
            ReadError::Malformed(_) => Some(400),
        }
    }
}

/// A connection a request is read from: a socket, or bytes in memory.
pub trait Conn: Read + Write {
    /// The longest the next read may wait.
    fn set_read_timeout(&mut self, d: Duration) -> io::Result<()>;
    /// Whether this connection can carry an event stream (a socket) or only replies (bytes
    /// in memory, for fuzzing).
    fn streams(&self) -> bool;
    /// Closes after an error reply so that the client can read it: stops writing, then reads
    /// and drops what the client is still sending (at most [`LINGER_BYTES`], for at most
    /// [`LINGER`]) before the socket closes. Closing with unread bytes would reset the
    /// connection, and a reset can discard the reply before the client reads it.
    fn finish(&mut self);
}

/// Each connection's send buffer in the kernel, bytes: what a client that stops reading can
/// leave queued before a write waits (and [`WRITE_TIMEOUT`] starts): a frame's JPEG and a
/// few snapshots, not the several MiB the kernel would grow it to.
pub const SEND_BUFFER_BYTES: usize = 256 * 1024;

/// After an error reply, at most this many bytes still coming are read and dropped ...
pub const LINGER_BYTES: usize = 256 * 1024;
/// ... for at most this long.
pub const LINGER: Duration = Duration::from_secs(1);

impl Conn for TcpStream {
    fn set_read_timeout(&mut self, d: Duration) -> io::Result<()> {
        TcpStream::set_read_timeout(self, Some(d.max(Duration::from_millis(1))))
    }
    fn streams(&self) -> bool {
        true
    }
    fn finish(&mut self) {
        let _ = self.shutdown(std::net::Shutdown::Write);
        let until = Instant::now() + LINGER;
        let mut dropped = 0;
        let mut chunk = [0u8; 4096];
        while dropped < LINGER_BYTES {
            let Some(left) = until.checked_duration_since(Instant::now()) else {
                break;
            };
            if Conn::set_read_timeout(self, left).is_err() {
                break;
            }
            match self.read(&mut chunk) {
                Ok(0) | Err(_) => break,
                Ok(n) => dropped += n,
            }
        }
    }
}

/// Bytes in memory as a connection: reads `input`, keeps what is written.
#[derive(Debug, Default)]
pub struct Memory<'a> {
    /// What is left to read.
    pub input: &'a [u8],
    /// What was written.
    pub output: Vec<u8>,
}

impl Read for Memory<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.input.read(buf)
    }
}

impl Write for Memory<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.output.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Conn for Memory<'_> {
    fn set_read_timeout(&mut self, _: Duration) -> io::Result<()> {
        Ok(())
    }
    fn streams(&self) -> bool {
        false
    }
    fn finish(&mut self) {}
}

/// Reads one connection's requests in order, keeping the bytes a pipelining client sent
/// ahead for the next request.
#[derive(Debug, Default)]
pub struct Reader {
    buf: Vec<u8>,
}

fn too_large(what: &'static str, limit: usize, name: &'static str, status: u16) -> ReadError {
    ReadError::TooLarge {
        what,
        limit,
        name,
        status,
    }
}

fn timed_out(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
    )
}

impl Reader {
    /// Reads more bytes before `deadline` (or [`IDLE_TIMEOUT`] when nothing of a request has
    /// come yet); `Ok(false)` at the end of the connection.
    fn fill<C: Conn>(
        &mut self,
        c: &mut C,
        started: &mut Option<Instant>,
    ) -> Result<bool, ReadError> {
        let wait = match started {
            None => IDLE_TIMEOUT,
            Some(t) => match REQUEST_TIMEOUT.checked_sub(t.elapsed()) {
                Some(left) if !left.is_zero() => left,
                _ => return Err(ReadError::Timeout),
            },
        };
        c.set_read_timeout(wait).map_err(ReadError::Io)?;
        let mut chunk = [0u8; 4096];
        loop {
            match c.read(&mut chunk) {
                Ok(0) => return Ok(false),
                Ok(n) => {
                    started.get_or_insert_with(Instant::now);
                    self.buf.extend_from_slice(&chunk[..n]);
                    return Ok(true);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) if timed_out(&e) => {
                    return Err(if started.is_some() {
                        ReadError::Timeout
                    } else {
                        ReadError::Closed
                    })
                }
                Err(e) => return Err(ReadError::Io(e)),
            }
        }
    }

    /// The next request, read whole under the limits.
    pub fn next<C: Conn>(&mut self, c: &mut C) -> Result<Request, ReadError> {
        let mut started = (!self.buf.is_empty()).then(Instant::now);
        let (head_len, mut req, body_len) = loop {
            if !self.buf.is_empty() {
                if let Some(parsed) = parse_head(&self.buf)? {
                    break parsed;
                }
                if self.buf.len() >= MAX_HEAD_BYTES {
                    return Err(too_large(
                        "the request's head",
                        MAX_HEAD_BYTES,
                        "MAX_HEAD_BYTES",
                        431,
                    ));
                }
            }
            if !self.fill(c, &mut started)? {
                return Err(if self.buf.is_empty() {
                    ReadError::Closed
                } else {
                    ReadError::Timeout
                });
            }
        };
        while self.buf.len() < head_len + body_len {
            if !self.fill(c, &mut started)? {
                return Err(ReadError::Timeout);
            }
        }
        req.body = self.buf[head_len..head_len + body_len].to_vec();
        self.buf.drain(..head_len + body_len);
        Ok(req)
    }
}

/// The request whose head `buf` begins with, its head's length and its body's, or `None`
/// while the head is not whole.
fn parse_head(buf: &[u8]) -> Result<Option<(usize, Request, usize)>, ReadError> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut parsed = httparse::Request::new(&mut headers);
    let head_len = match parsed.parse(buf) {
        Ok(httparse::Status::Complete(n)) => n,
        Ok(httparse::Status::Partial) => return Ok(None),
        Err(httparse::Error::TooManyHeaders) => {
            return Err(too_large(
                "the number of header lines",
                MAX_HEADERS,
                "MAX_HEADERS",
                431,
            ))
        }
        Err(e) => return Err(ReadError::Malformed(e.to_string())),
    };
    if head_len > MAX_HEAD_BYTES {
        return Err(too_large(
            "the request's head",
            MAX_HEAD_BYTES,
            "MAX_HEAD_BYTES",
            431,
        ));
    }
    let method = parsed.method.unwrap_or_default().to_string();
    let target = parsed.path.unwrap_or_default();
    let path = target.split('?').next().unwrap_or_default().to_string();
    let version = parsed.version.unwrap_or(0);
    let mut out = Vec::with_capacity(parsed.headers.len());
    let mut length: Option<usize> = None;
    let mut close = version == 0;
    for h in parsed.headers.iter() {
        let value = std::str::from_utf8(h.value)
            .map_err(|_| ReadError::Malformed(format!("header {} is not UTF-8 text", h.name)))?
            .trim()
            .to_string();
        if h.name.eq_ignore_ascii_case("Content-Length") {
            let n = value.parse::<u64>().map_err(|_| {
                ReadError::Malformed(format!("Content-Length {value:?} is not a number"))
            })?;
            if length.is_some_and(|l| l as u64 != n) {
                return Err(ReadError::Malformed(
                    "two different Content-Length headers".into(),
                ));
            }
            if n > MAX_BODY_BYTES as u64 {
                return Err(too_large(
                    "the request's body",
                    MAX_BODY_BYTES,
                    "MAX_BODY_BYTES",
                    413,
                ));
            }
            length = Some(n as usize);
        } else if h.name.eq_ignore_ascii_case("Transfer-Encoding") {
            return Err(ReadError::Malformed(
                "bodies sent in chunks (Transfer-Encoding) are not taken: send Content-Length"
                    .into(),
            ));
        } else if h.name.eq_ignore_ascii_case("Connection") {
            let v = value.to_ascii_lowercase();
            if v.split(',').any(|t| t.trim() == "close") {
                close = true;
            } else if v.split(',').any(|t| t.trim() == "keep-alive") {
                close = false;
            }
        }
        out.push((h.name.to_string(), value));
    }
    Ok(Some((
        head_len,
        Request {
            method,
            path,
            headers: out,
            body: Vec::new(),
            keep_alive: !close,
        },
        length.unwrap_or(0),
    )))
}

/// The reason phrase of the statuses the view answers with.
fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "Status",
    }
}

/// Writes a whole reply, with its length, never cached.
pub fn respond<W: Write>(
    w: &mut W,
    status: u16,
    content_type: &str,
    body: &[u8],
    keep_alive: bool,
) -> io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status} {}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: {}\r\n\r\n",
        reason(status),
        body.len(),
        if keep_alive { "keep-alive" } else { "close" },
    );
    // A short reply goes out in one write (one segment on the wire), so that a client that
    // reads once (or is cut by the close after an error reply) gets its body with its head.
    if body.len() <= ONE_WRITE_BYTES {
        let mut all = Vec::with_capacity(head.len() + body.len());
        all.extend_from_slice(head.as_bytes());
        all.extend_from_slice(body);
        w.write_all(&all)?;
    } else {
        w.write_all(head.as_bytes())?;
        w.write_all(body)?;
    }
    w.flush()
}

/// Replies up to this size (head apart) are written with their head in one write.
const ONE_WRITE_BYTES: usize = 16 * 1024;

/// A listening server: accepts connections on a thread of its own and hands each to
/// `serve` on a thread of its own, at most [`MAX_CONNECTIONS`] at once.
pub struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    active: Arc<AtomicUsize>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

/// Counts a connection until dropped.
struct Slot(Arc<AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Server {
    /// Serves each connection `listener` accepts with `serve`.
    pub fn start<F>(listener: TcpListener, serve: F) -> io::Result<Server>
    where
        F: Fn(TcpStream) + Send + Sync + 'static,
    {
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let active = Arc::new(AtomicUsize::new(0));
        let serve = Arc::new(serve);
        {
            let (stop, active) = (stop.clone(), active.clone());
            std::thread::Builder::new()
                .name("view-http".into())
                .spawn(move || {
                    for conn in listener.incoming() {
                        if stop.load(Ordering::SeqCst) {
                            break;
                        }
                        let Ok(mut conn) = conn else { continue };
                        let _ = conn.set_write_timeout(Some(WRITE_TIMEOUT));
                        let _ =
                            socket2::SockRef::from(&conn).set_send_buffer_size(SEND_BUFFER_BYTES);
                        let _ = conn.set_nodelay(true);
                        if active.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
                            active.fetch_sub(1, Ordering::SeqCst);
                            log::warn!(
                                "view: a connection refused: {MAX_CONNECTIONS} already open (MAX_CONNECTIONS)"
                            );
                            // A few hundred bytes into a new socket's empty buffer: this
                            // write does not wait for the client.
                            let _ = conn.set_write_timeout(Some(Duration::from_millis(100)));
                            let _ = respond(
                                &mut conn,
                                503,
                                "text/plain; charset=utf-8",
                                b"too many connections to the view (MAX_CONNECTIONS); try again",
                                false,
                            );
                            continue;
                        }
                        let slot = Slot(active.clone());
                        let serve = serve.clone();
                        let spawned = std::thread::Builder::new()
                            .name("view-conn".into())
                            .spawn(move || {
                                let _slot = slot;
                                serve(conn);
                            });
                        if spawned.is_err() {
                            log::warn!("view: cannot start a connection's thread");
                        }
                    }
                })?;
        }
        Ok(Server { addr, stop, active })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Connections being served now.
    pub fn connections(&self) -> usize {
        self.active.load(Ordering::SeqCst)
    }
}

impl Drop for Server {
    /// Stops accepting (the connections being served end on their own).
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        let mut wake = self.addr;
        if wake.ip().is_unspecified() {
            wake.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
        }
        let _ = TcpStream::connect_timeout(&wake, Duration::from_secs(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_all(bytes: &[u8]) -> Vec<Result<Request, String>> {
        let mut c = Memory {
            input: bytes,
            output: Vec::new(),
        };
        let mut r = Reader::default();
        let mut out = Vec::new();
        for _ in 0..10 {
            match r.next(&mut c) {
                Ok(req) => out.push(Ok(req)),
                Err(ReadError::Closed) => break,
                Err(e) => {
                    out.push(Err(e.to_string()));
                    break;
                }
            }
        }
        out
    }

    #[test]
    fn pipelined_requests_are_read_in_order_with_their_bodies() {
        let got = read_all(
            b"GET /a?x=1 HTTP/1.1\r\nHost: h\r\n\r\nPOST /b HTTP/1.1\r\nContent-Length: 3\r\n\r\nabcGET /c HTTP/1.0\r\n\r\n",
        );
        assert_eq!(got.len(), 3, "{got:?}");
        let [a, b, c] = [&got[0], &got[1], &got[2]].map(|r| r.as_ref().unwrap());
        assert_eq!((a.method.as_str(), a.path.as_str()), ("GET", "/a"));
        assert_eq!(a.header("host"), Some("h"));
        assert!(a.keep_alive);
        assert_eq!(b.body, b"abc");
        assert_eq!(c.path, "/c");
        assert!(!c.keep_alive, "HTTP/1.0 closes");
    }

    #[test]
    fn every_limit_is_named_when_hit() {
        let long = format!(
            "GET / HTTP/1.1\r\nX: {}\r\n\r\n",
            "a".repeat(MAX_HEAD_BYTES)
        );
        let many = format!(
            "GET / HTTP/1.1\r\n{}\r\n",
            (0..=MAX_HEADERS)
                .map(|i| format!("H{i}: v\r\n"))
                .collect::<String>()
        );
        let body = format!(
            "POST /command HTTP/1.1\r\nContent-Length: {}\r\n\r\n",
            MAX_BODY_BYTES + 1
        );
        for (input, name, status) in [
            (long.as_str(), "MAX_HEAD_BYTES", 431),
            (many.as_str(), "MAX_HEADERS", 431),
            (body.as_str(), "MAX_BODY_BYTES", 413),
        ] {
            let mut c = Memory {
                input: input.as_bytes(),
                output: Vec::new(),
            };
            let e = Reader::default().next(&mut c).unwrap_err();
            assert!(e.to_string().contains(name), "{e}");
            assert_eq!(e.status(), Some(status));
        }
        // Exactly at the limits is taken.
        let at = format!(
            "GET / HTTP/1.1\r\n{}\r\n",
            (0..MAX_HEADERS)
                .map(|i| format!("H{i}: v\r\n"))
                .collect::<String>()
        );
        assert!(read_all(at.as_bytes())[0].is_ok());
    }

    #[test]
    fn malformed_and_cut_requests_are_answered_not_read() {
        for (input, status) in [
            (&b"\x00\x01garbage\r\n\r\n"[..], Some(400)),
            (b"GET / HTTP/1.1\r\nContent-Length: x\r\n\r\n", Some(400)),
            (
                b"GET / HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n",
                Some(400),
            ),
            (
                b"POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n",
                Some(400),
            ),
            (b"GET / HTTP/1.1\r\nHost", Some(408)),
            (b"POST / HTTP/1.1\r\nContent-Length: 9\r\n\r\nab", Some(408)),
            (b"", None),
        ] {
            let mut c = Memory {
                input,
                output: Vec::new(),
            };
            let e = Reader::default().next(&mut c).unwrap_err();
            assert_eq!(
                e.status(),
                status,
                "{e}: {:?}",
                String::from_utf8_lossy(input)
            );
        }
    }
}
