#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The view's server against clients that attack it: slow heads, header floods, bodies that
//! never come, pipelining into an event stream, streams that never read and a connection
//! flood. Each hits a named limit, and an honest client beside them is served throughout
//! while the loop's side hands frames over. Loopback only, bounded loops.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use socialteach_types::{BBox, Detection, Label};
use socialteach_view::http::{
    IDLE_TIMEOUT, MAX_BODY_BYTES, MAX_CONNECTIONS, MAX_HEADERS, MAX_HEAD_BYTES, REQUEST_TIMEOUT,
    WRITE_TIMEOUT,
};
use socialteach_view::{ViewServer, MAX_COMMANDS, MAX_STREAMS};

mod common;
use common::{frame, step, step_with};

/// Everything a connection answers to `request` until it closes (at most 20 s).
fn exchange(addr: SocketAddr, request: &[u8]) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    s.write_all(request).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

/// The honest client: the latest snapshot, on a connection of its own.
fn honest(addr: SocketAddr) -> String {
    exchange(
        addr,
        b"GET /state.json HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
    )
}

/// Runs `attack` while a loop thread hands frames over and the honest client asks for the
/// state every 100 ms; gives what the attack gave, the honest replies that were not 200, how
/// many were made and the frames handed over.
fn beside<T>(
    view: &ViewServer,
    detections: &[Detection],
    attack: impl FnOnce() -> T,
) -> (T, Vec<String>, usize, u64) {
    let addr = view.addr();
    let done = AtomicBool::new(false);
    let frames = AtomicU64::new(0);
    std::thread::scope(|s| {
        let sink = view.sink();
        let (done, frames) = (&done, &frames);
        s.spawn(move || {
            let mut id = 0;
            while !done.load(Ordering::SeqCst) {
                step_with(sink, &frame(id), detections);
                id += 1;
                frames.store(id, Ordering::SeqCst);
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        let watcher = s.spawn(move || {
            let (mut bad, mut asked) = (Vec::new(), 0);
            while !done.load(Ordering::SeqCst) {
                let r = honest(addr);
                asked += 1;
                if !r.starts_with("HTTP/1.1 200") {
                    bad.push(r);
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            (bad, asked)
        });
        let out = attack();
        done.store(true, Ordering::SeqCst);
        let (bad, asked) = watcher.join().unwrap();
        (out, bad, asked, frames.load(Ordering::SeqCst))
    })
}

#[test]
fn slow_heads_and_bodies_that_never_come_are_cut_at_request_timeout() {
    let view = ViewServer::start("127.0.0.1:0", true, 1.5).unwrap();
    let addr = view.addr();
    let token = view.token().unwrap().to_string();
    let host = format!("127.0.0.1:{}", addr.port());
    let ((replies, command), bad, asked, frames) = beside(&view, &[], || {
        std::thread::scope(|s| {
            // Eight clients send a head a byte every 200 ms, never ending it ...
            let slow: Vec<_> = (0..8)
                .map(|_| {
                    s.spawn(move || {
                        let mut c = TcpStream::connect(addr).unwrap();
                        c.set_read_timeout(Some(Duration::from_millis(200)))
                            .unwrap();
                        let started = Instant::now();
                        let head = b"GET /state.json HTTP/1.1\r\nX-Slow: ";
                        let mut got = Vec::new();
                        for i in 0..300 {
                            let byte = head.get(i).copied().unwrap_or(b'a');
                            if c.write_all(&[byte]).is_err() {
                                break;
                            }
                            let mut buf = [0u8; 512];
                            match c.read(&mut buf) {
                                Ok(0) => break,
                                Ok(n) => got.extend_from_slice(&buf[..n]),
                                Err(_) => {}
                            }
                            if !got.is_empty() {
                                // The rest of the reply, until the server closes.
                                c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
                                let _ = c.read_to_end(&mut got);
                                break;
                            }
                        }
                        (
                            String::from_utf8_lossy(&got).into_owned(),
                            started.elapsed(),
                        )
                    })
                })
                .collect();
            // ... and MAX_COMMANDS + 2 send a command's head and never its body.
            let bodiless: Vec<_> = (0..MAX_COMMANDS + 2)
                .map(|_| {
                    let host = host.clone();
                    let token = token.clone();
                    s.spawn(move || {
                        exchange(
                            addr,
                            format!("POST /command HTTP/1.1\r\nHost: {host}\r\nX-View-Token: {token}\r\nContent-Length: 6\r\n\r\nst")
                                .as_bytes(),
                        )
                    })
                })
                .collect();
            // Meanwhile the page's own command is read and answered: the held bodies are not
            // commands in flight.
            std::thread::sleep(Duration::from_millis(500));
            let requests = view.requests().unwrap();
            let ok = s.spawn(|| {
                exchange(
                    addr,
                    format!("POST /command HTTP/1.1\r\nHost: {host}\r\nX-View-Token: {token}\r\nContent-Length: 6\r\nConnection: close\r\n\r\nstatus")
                        .as_bytes(),
                )
            });
            let rpc = requests.recv_timeout(Duration::from_secs(5)).unwrap();
            rpc.reply
                .send(vec![socialteach_yarp::Value::Vocab("ok".into())])
                .unwrap();
            let command = ok.join().unwrap();
            let replies: Vec<(String, Duration)> = slow
                .into_iter()
                .map(|h| h.join().unwrap())
                .chain(
                    bodiless
                        .into_iter()
                        .map(|h| (h.join().unwrap(), Duration::ZERO)),
                )
                .collect();
            (replies, command)
        })
    });
    assert!(
        command.contains("200") && command.contains("[ok]"),
        "{command}"
    );
    for (reply, took) in &replies {
        assert!(reply.starts_with("HTTP/1.1 408"), "{reply}");
        assert!(reply.contains("REQUEST_TIMEOUT"), "{reply}");
        assert!(
            *took <= REQUEST_TIMEOUT + Duration::from_secs(2),
            "{took:?}"
        );
    }
    assert!(
        view.requests().unwrap().try_recv().is_err(),
        "a cut command reached the loop"
    );
    assert!(bad.is_empty(), "the honest client was refused: {bad:?}");
    println!(
        "slow heads: 8 slow and {} bodiless cut with 408; the honest client asked {asked} times, all served; {frames} frames handed over",
        MAX_COMMANDS + 2
    );
}

#[test]
fn header_floods_are_refused_naming_the_limit() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let addr = view.addr();
    let (replies, bad, asked, _) = beside(&view, &[], || {
        let mut replies = Vec::new();
        // Many short header lines, one endless line, and a body over the limit; each sent
        // from a thread of its own while the reply is read.
        let many: Vec<u8> = b"GET / HTTP/1.1\r\n"
            .iter()
            .copied()
            .chain((0..4000).flat_map(|i| format!("X-Flood-{i}: yes\r\n").into_bytes()))
            .collect();
        let long: Vec<u8> = b"GET / HTTP/1.1\r\nX-Long: "
            .iter()
            .copied()
            .chain(std::iter::repeat_n(b'a', 100_000))
            .collect();
        let body = format!(
            "POST /command HTTP/1.1\r\nHost: x\r\nContent-Length: {}\r\n\r\n",
            MAX_BODY_BYTES + 1
        )
        .into_bytes();
        for flood in [many, long, body] {
            let mut c = TcpStream::connect(addr).unwrap();
            c.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            let mut w = c.try_clone().unwrap();
            let writer = std::thread::spawn(move || {
                let _ = w.write_all(&flood);
            });
            let mut out = Vec::new();
            let _ = c.read_to_end(&mut out);
            writer.join().unwrap();
            replies.push(String::from_utf8_lossy(&out).into_owned());
        }
        replies
    });
    assert!(replies[0].starts_with("HTTP/1.1 431"), "{}", replies[0]);
    // A flood of short lines meets the count first, an endless line the bytes.
    assert!(replies[0].contains("MAX_HEADERS"), "{}", replies[0]);
    assert!(replies[1].starts_with("HTTP/1.1 431"), "{}", replies[1]);
    assert!(
        replies[1].contains(&format!("{MAX_HEAD_BYTES} (MAX_HEAD_BYTES)")),
        "{}",
        replies[1]
    );
    assert!(replies[2].starts_with("HTTP/1.1 413"), "{}", replies[2]);
    assert!(replies[2].contains("MAX_BODY_BYTES"), "{}", replies[2]);
    assert!(bad.is_empty(), "the honest client was refused: {bad:?}");
    assert!(asked > 0);
    let _ = MAX_HEADERS;
}

#[test]
fn pipelined_requests_are_answered_in_order_and_a_stream_holds_only_its_own_connection() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let addr = view.addr();
    step(view.sink(), &frame(0));
    // Three requests in one write: three replies, in order, on the one connection.
    for _ in 0..100 {
        if honest(addr).contains("\"frame\":0") {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let three = exchange(
        addr,
        b"GET /state.json HTTP/1.1\r\nHost: x\r\n\r\nGET /nothing HTTP/1.1\r\nHost: x\r\n\r\nGET /state.json HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
    );
    let statuses: Vec<&str> = three
        .split("HTTP/1.1 ")
        .skip(1)
        .map(|r| r.lines().next().unwrap_or_default())
        .collect();
    assert_eq!(statuses, ["200 OK", "404 Not Found", "200 OK"], "{three}");
    // An event stream and then a state request on one connection, never read: the
    // connection becomes the stream, and every other client is answered meanwhile.
    let mut pipelined = TcpStream::connect(addr).unwrap();
    pipelined
        .write_all(
            b"GET /events HTTP/1.1\r\nHost: x\r\n\r\nGET /state.json HTTP/1.1\r\nHost: x\r\n\r\n",
        )
        .unwrap();
    let ((), bad, asked, frames) =
        beside(&view, &[], || std::thread::sleep(Duration::from_secs(2)));
    assert!(bad.is_empty(), "{bad:?}");
    assert!(asked >= 5, "{asked}");
    assert!(frames > 0);
    pipelined
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut buf = vec![0u8; 8192];
    let n = pipelined.read(&mut buf).unwrap();
    let got = String::from_utf8_lossy(&buf[..n]);
    assert!(
        got.starts_with("HTTP/1.1 200 OK\r\nContent-Type: text/event-stream"),
        "{got}"
    );
}

#[test]
fn streams_that_never_read_are_closed_after_write_timeout() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let addr = view.addr();
    // Every stream slot taken by a client that never reads.
    let stuck: Vec<TcpStream> = (0..MAX_STREAMS)
        .map(|_| {
            let mut s = TcpStream::connect(addr).unwrap();
            s.write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
                .unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let refused = exchange(addr, b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(refused.starts_with("HTTP/1.1 503"), "{refused}");
    assert!(refused.contains("MAX_STREAMS"), "{refused}");
    // The loop goes on, with snapshots large enough to fill the stuck clients' buffers; once
    // a write has waited WRITE_TIMEOUT the stream is closed and its slot free.
    let started = Instant::now();
    // 300 detections: a snapshot of about 30 KB.
    let many: Vec<Detection> = (0..300)
        .map(|i| Detection {
            bbox: BBox::new(i as f64, 1.0, i as f64 + 50.0, 80.0).unwrap(),
            label: Label::new("mug").unwrap(),
            score: 0.5,
        })
        .collect();
    let (served, bad, _, frames) = beside(&view, &many, || {
        let limit = WRITE_TIMEOUT * 6;
        while started.elapsed() < limit {
            let mut s = TcpStream::connect(addr).unwrap();
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            s.write_all(b"GET /events HTTP/1.1\r\nHost: x\r\n\r\n")
                .unwrap();
            let mut buf = [0u8; 64];
            let n = s.read(&mut buf).unwrap_or(0);
            if buf[..n].starts_with(b"HTTP/1.1 200") {
                return Some(started.elapsed());
            }
            std::thread::sleep(Duration::from_millis(500));
        }
        None
    });
    let took = served.expect("no stream slot came free");
    assert!(
        took >= WRITE_TIMEOUT,
        "freed after {took:?}, before a write could time out"
    );
    assert!(bad.is_empty(), "{bad:?}");
    println!("a stream slot came free {took:?} after {} streams stopped reading ({frames} frames handed over)", stuck.len());
    drop(stuck);
}

#[test]
fn a_connection_flood_holds_max_connections_and_idle_ones_are_closed() {
    let view = ViewServer::start("127.0.0.1:0", false, 1.5).unwrap();
    let addr = view.addr();
    // Twice MAX_CONNECTIONS connections that never send anything.
    let mut flood: Vec<TcpStream> = Vec::new();
    for _ in 0..2 * MAX_CONNECTIONS {
        flood.push(TcpStream::connect(addr).unwrap());
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(view.connections(), MAX_CONNECTIONS);
    // Beyond the limit: a 503 naming it, and the connection closed.
    let mut refused = 0;
    for s in &mut flood[MAX_CONNECTIONS..] {
        s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut out = Vec::new();
        let _ = s.read_to_end(&mut out);
        if String::from_utf8_lossy(&out).contains("503")
            && String::from_utf8_lossy(&out).contains("MAX_CONNECTIONS")
        {
            refused += 1;
        }
    }
    assert_eq!(refused, MAX_CONNECTIONS);
    // The idle ones are closed after IDLE_TIMEOUT, and the honest client is served again.
    let started = Instant::now();
    let mut served = None;
    while started.elapsed() < IDLE_TIMEOUT * 3 {
        if honest(addr).starts_with("HTTP/1.1 200") {
            served = Some(started.elapsed());
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let took = served.expect("the honest client was never served again");
    assert!(took <= IDLE_TIMEOUT + Duration::from_secs(2), "{took:?}");
    for _ in 0..50 {
        if view.connections() == 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(view.connections(), 0);
    drop(flood);
}

/// The fuzz target's way in: bytes answered as one connection would answer them.
#[test]
fn answer_bytes_answers_like_a_socket() {
    let view = ViewServer::start("127.0.0.1:0", true, 1.5).unwrap();
    step(view.sink(), &frame(7));
    let ask = || {
        String::from_utf8(view.answer_bytes(
            b"GET /state.json HTTP/1.1\r\nHost: x\r\n\r\nGET /events HTTP/1.1\r\n\r\nGET / HTTP/1.1\r\n\r\n",
        ))
        .unwrap()
    };
    // The frame is published once its image is encoded.
    let mut out = ask();
    for _ in 0..100 {
        if out.contains("\"frame\":7") {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
        out = ask();
    }
    assert!(out.starts_with("HTTP/1.1 200 OK"), "{out}");
    assert!(out.contains("\"frame\":7"), "{out}");
    // The stream's head, and nothing after it on that connection.
    assert!(out.ends_with("Content-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n"), "{out}");
    let refused = String::from_utf8(
        view.answer_bytes(b"POST /command HTTP/1.1\r\nContent-Length: 6\r\n\r\nstatus"),
    )
    .unwrap();
    assert!(refused.starts_with("HTTP/1.1 403"), "{refused}");
}

/// The fuzz target's seeds (fuzz/corpus/view_http) are answered with status lines.
#[test]
fn the_fuzz_seeds_are_answered() {
    let view = ViewServer::start("127.0.0.1:0", true, 1.5).unwrap();
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/corpus/view_http");
    let mut seen = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let out = String::from_utf8(view.answer_bytes(&std::fs::read(&path).unwrap())).unwrap();
        let status = out.lines().next().unwrap_or_default().to_string();
        seen.push((
            path.file_name().unwrap().to_string_lossy().into_owned(),
            status,
        ));
    }
    seen.sort();
    let statuses: Vec<(&str, &str)> = seen.iter().map(|(f, s)| (f.as_str(), s.as_str())).collect();
    assert_eq!(
        statuses,
        [
            ("command.txt", "HTTP/1.1 403 Forbidden"),
            ("events.txt", "HTTP/1.1 200 OK"),
            ("page.txt", "HTTP/1.1 200 OK"),
            ("pipelined.txt", "HTTP/1.1 200 OK"),
        ]
    );
}
