#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The view's server against bad clients: malformed requests, a hundred event streams at
//! once, a client that never reads; the loop's side never waits, and only the address given
//! listens. Loopback only, bounded loops.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use socialteach_view::{ViewServer, MAX_STREAMS};

mod common;
use common::{frame, step};

/// The status line and body of one request sent raw.
fn raw(addr: std::net::SocketAddr, request: &[u8]) -> (String, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let text = String::from_utf8_lossy(&out).into_owned();
    let status = text.lines().next().unwrap_or_default().to_string();
    let body = text
        .split("\r\n\r\n")
        .nth(1)
        .unwrap_or_default()
        .to_string();
    (status, body)
}

fn get(addr: std::net::SocketAddr, path: &str) -> (String, String) {
    raw(
        addr,
        format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes(),
    )
}

/// The first line of an event stream's reply (its status), leaving the stream open.
fn open_stream(addr: std::net::SocketAddr) -> (TcpStream, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
        .unwrap();
    let mut buf = [0u8; 64];
    let n = s.read(&mut buf).unwrap_or(0);
    let status = String::from_utf8_lossy(&buf[..n])
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    (s, status)
}

#[test]
fn bad_clients_do_not_stop_the_view_or_the_loop() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let addr = view.addr();
    assert_eq!(addr.ip().to_string(), "127.0.0.1");
    // Only that address listens: the kernel's socket table has it bound to 127.0.0.1.
    let tcp = std::fs::read_to_string("/proc/net/tcp").unwrap();
    let port = format!(":{:04X}", addr.port());
    let listening: Vec<&str> = tcp
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .nth(1)
                .is_some_and(|a| a.ends_with(&port))
        })
        .filter(|l| l.split_whitespace().nth(3) == Some("0A"))
        .collect();
    assert_eq!(listening.len(), 1, "{listening:?}");
    assert!(
        listening[0].contains(&format!("0100007F{port}")),
        "{listening:?}"
    );

    let (st, body) = get(addr, "/");
    assert!(st.contains("200"), "{st}");
    assert!(body.contains("<canvas"), "the page");
    // Malformed and unknown requests get an answer and change nothing.
    let (st, _) = raw(addr, b"\x00\x01garbage\r\n\r\n");
    assert!(st.contains(" 400"), "{st}");
    assert!(get(addr, "/nothing").0.contains("404"));
    assert!(get(addr, "/frame/abc.jpg").0.contains("404"));
    assert!(get(addr, "/frame/99.jpg").0.contains("404"));
    let (st, body) = raw(
        addr,
        b"POST /command HTTP/1.1\r\nHost: x\r\nContent-Length: 6\r\nConnection: close\r\n\r\nstatus",
    );
    assert!(st.contains("403"), "{st}");
    assert!(body.contains("--view-commands"), "{body}");
    assert!(raw(
        addr,
        b"PUT / HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
    )
    .0
    .contains("405"));

    // A client that never reads its stream, and a hundred more streams at once: 32 are
    // served, the others refused.
    let (_stuck, st) = open_stream(addr);
    assert!(st.contains("200"), "{st}");
    let mut streams = Vec::new();
    let (mut served, mut refused) = (1, 0);
    for _ in 0..100 {
        let (s, st) = open_stream(addr);
        if st.contains("200") {
            served += 1;
        } else if st.contains("503") {
            refused += 1;
        }
        streams.push(s);
    }
    assert_eq!((served, refused), (MAX_STREAMS, 101 - MAX_STREAMS));

    // The loop's side goes on: 300 frames handed over while the streams stand (nobody reads
    // them), and the newest is what a new request sees.
    let sink = view.sink();
    for id in 0..300 {
        // Snapshots are made at most MAX_SNAPSHOTS_PER_S times a second: the last frame comes
        // after that time, so that it has one.
        if id == 299 {
            std::thread::sleep(Duration::from_millis(100));
        }
        step(sink, &frame(id));
    }
    // A frame given to the encoder is published once its JPEG is made, so the newest state
    // may lag the loop by that one encoding.
    let mut snap = serde_json::Value::Null;
    for _ in 0..100 {
        let (_, body) = get(addr, "/state.json");
        snap = serde_json::from_str(&body).unwrap();
        if snap["frame"] == 299 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(snap["frame"], 299);
    assert_eq!(snap["state"], "Idle");
    drop(streams);
    // A stream whose browser went away is freed at the next event it cannot send.
    for id in 300..305 {
        if id == 304 {
            std::thread::sleep(Duration::from_millis(100));
        }
        step(sink, &frame(id));
    }
    std::thread::sleep(Duration::from_millis(300));
    let (mut s, st) = open_stream(addr);
    assert!(st.contains("200"), "{st}");
    // A new stream gets the newest image's snapshot (an older frame when frame 304 had no
    // image of its own) and then the newest state, as two events that may come in one read
    // or two.
    let mut got = String::new();
    let mut buf = [0u8; 4096];
    for _ in 0..20 {
        let n = s.read(&mut buf).unwrap_or(0);
        got.push_str(&String::from_utf8_lossy(&buf[..n]));
        if n == 0 || got.contains("\"frame\":304") {
            break;
        }
    }
    assert!(got.contains("\"frame\":304"), "{got}");
    // Images are encoded at most MAX_IMAGES_PER_S a second, skipped while the encoder is busy,
    // never waited for: a frame a while after the last image has its own.
    std::thread::sleep(Duration::from_millis(200));
    step(sink, &frame(305));
    let mut jpeg = false;
    for _ in 0..50 {
        if get(addr, "/frame/305.jpg").0.contains("200") {
            jpeg = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(jpeg, "no JPEG of frame 305");
}

#[test]
fn a_bad_address_is_refused_with_the_reason() {
    let e = ViewServer::start("localhost", false, 1.5).unwrap_err();
    assert!(e.to_string().contains("IP:PORT"), "{e}");
}

/// Commands only from the view's own page: the token it carries, its own origin, the view's
/// own address; another site's post, a request without the token and a page reached through
/// another name are refused, and nothing reaches the loop.
#[test]
fn commands_need_the_pages_token_and_origin() {
    let view = ViewServer::start("127.0.0.1:0", true, 1.5).unwrap();
    let addr = view.addr();
    let token = view.token().unwrap().to_string();
    assert_eq!(token.len(), 32);
    assert_ne!(
        ViewServer::start("127.0.0.1:0", true, 1.5)
            .unwrap()
            .token()
            .unwrap(),
        token,
        "a new token per start"
    );
    let host = format!("127.0.0.1:{}", addr.port());
    let page = |host: &str| {
        raw(
            addr,
            format!("GET / HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes(),
        )
        .1
    };
    assert!(page(&host).contains(&format!("content=\"{token}\"")));
    assert!(page(&format!("localhost:{}", addr.port())).contains(&token));
    // A name that resolves here (DNS rebinding) gets the page without the token.
    let rebound = page(&format!("evil.example:{}", addr.port()));
    assert!(rebound.contains("<canvas") && !rebound.contains(&token));
    let post = |headers: &str| {
        raw(
            addr,
            format!(
                "POST /command HTTP/1.1\r\n{headers}Content-Length: 6\r\nConnection: close\r\n\r\nstatus"
            )
            .as_bytes(),
        )
    };
    for (headers, why) in [
        (format!("Host: {host}\r\n"), "missing or wrong view token"),
        (
            format!("Host: {host}\r\nX-View-Token: 0123\r\n"),
            "missing or wrong view token",
        ),
        (
            format!("Host: {host}\r\nOrigin: http://evil.example\r\nX-View-Token: {token}\r\n"),
            "Origin",
        ),
        (
            format!(
                "Host: evil.example:{}\r\nX-View-Token: {token}\r\n",
                addr.port()
            ),
            "not through another name",
        ),
        (
            format!("X-View-Token: {token}\r\n"),
            "not through another name",
        ),
    ] {
        let (st, body) = post(&headers);
        assert!(st.contains("403"), "{headers}: {st}");
        assert!(body.contains(why), "{headers}: {body}");
    }
    let requests = view.requests().unwrap();
    assert!(
        requests.try_recv().is_err(),
        "a refused command reached the loop"
    );
    // The page's own request: it reaches the loop, whose reply comes back.
    let ok = std::thread::scope(|s| {
        let h = s.spawn(|| {
            post(&format!(
                "Host: {host}\r\nOrigin: http://{host}\r\nX-View-Token: {token}\r\n"
            ))
        });
        let rpc = requests.recv_timeout(Duration::from_secs(10)).unwrap();
        assert_eq!(socialteach_yarp::to_text(&rpc.request), "status");
        rpc.reply
            .send(vec![socialteach_yarp::Value::Vocab("ok".into())])
            .unwrap();
        h.join().unwrap()
    });
    assert!(ok.0.contains("200"), "{ok:?}");
    assert!(ok.1.contains("[ok]"), "{ok:?}");
}

/// Commands the loop has not answered yet (a busy loop) hold at most MAX_COMMANDS threads:
/// the next is refused with 503 while they wait, and commands are taken again once they are
/// answered.
#[test]
fn commands_waiting_for_the_loop_hold_at_most_max_commands() {
    use socialteach_view::MAX_COMMANDS;
    let view = ViewServer::start("127.0.0.1:0", true, 1.5).unwrap();
    let addr = view.addr();
    let token = view.token().unwrap().to_string();
    let host = format!("127.0.0.1:{}", addr.port());
    let command = format!(
        "POST /command HTTP/1.1\r\nHost: {host}\r\nX-View-Token: {token}\r\nContent-Length: 6\r\nConnection: close\r\n\r\nstatus"
    );
    let requests = view.requests().unwrap();
    std::thread::scope(|s| {
        let waiting: Vec<_> = (0..MAX_COMMANDS)
            .map(|_| s.spawn(|| raw(addr, command.as_bytes())))
            .collect();
        // The loop takes them and does not answer yet.
        let held: Vec<_> = (0..MAX_COMMANDS)
            .map(|_| requests.recv_timeout(Duration::from_secs(10)).unwrap())
            .collect();
        let (st, body) = raw(addr, command.as_bytes());
        assert!(st.contains("503"), "{st}");
        assert!(body.contains("MAX_COMMANDS"), "{body}");
        assert!(
            requests.try_recv().is_err(),
            "the refused command reached the loop"
        );
        for rpc in held {
            rpc.reply
                .send(vec![socialteach_yarp::Value::Vocab("ok".into())])
                .unwrap();
        }
        for w in waiting {
            assert!(w.join().unwrap().0.contains("200"));
        }
    });
    // Answered: commands are taken again.
    let ok = std::thread::scope(|s| {
        let h = s.spawn(|| raw(addr, command.as_bytes()));
        let rpc = requests.recv_timeout(Duration::from_secs(10)).unwrap();
        rpc.reply
            .send(vec![socialteach_yarp::Value::Vocab("ok".into())])
            .unwrap();
        h.join().unwrap()
    });
    assert!(ok.0.contains("200") && ok.1.contains("[ok]"), "{ok:?}");
}
