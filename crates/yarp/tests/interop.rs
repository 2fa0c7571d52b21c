#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Our ports against real YARP 3.5: yarpserver, `yarp read|write|connect|disconnect|rpc|name`,
//! `yarpdev --device fakeFrameGrabber`. Each test in a network namespace of its own.

mod common;

use common::{in_netns, Yarp};
use socialteach_yarp::{parse_text, to_text, PixelType, Port, PortOptions, Value};
use std::time::{Duration, Instant};

const SEC: Duration = Duration::from_secs(1);

/// Bottles with every type, as `yarp write` reads them from a line.
const CORPUS: &[&str] = &[
    "hello world",
    "1 2 3",
    "1.5 2.5",
    r#"42 -7 3.14159 "a string" word (nested 1 2 (deep 2.5)) [vocb] {1 2 255}"#,
    "-2147483648 2147483647 12345678901 -98765432109",
    "0.1 -0.0 1e300 -2.5e-300 100.0",
    r#""with \"quotes\" and \\ slash" "" "tab	inside""#,
    "(a (b (c (d (e 1)))))",
    "() (()) (1 ()) [ok] [fail] [] {}",
    "/socialteach/rgb:i tcp://x 127.0.0.1",
    "(people ((Nose 320.5 120.25 0.9) (Neck 330.0 200.0 0.8)))",
];

fn same(a: &[Value], b: &[Value]) -> bool {
    // Printing loses nothing we compare: ints exactly, floats to the bit after a reparse.
    a == b
}

#[test]
fn our_port_registers_and_is_listed() {
    in_netns("our_port_registers_and_is_listed", || {
        let y = Yarp::start();
        let p = Port::open(&y.ns, "/st/probe", PortOptions::input(1)).unwrap();
        let list = y.run("yarp", &["name", "list"]);
        assert!(
            list.contains(&format!(
                "registration name /st/probe ip 127.0.0.1 port {}",
                p.addr().port()
            )),
            "{list}"
        );
        let c = y.ns.query("/st/probe").unwrap().unwrap();
        assert_eq!(c.port, p.addr().port());
        p.close();
        assert!(
            y.ns.query("/st/probe").unwrap().is_none(),
            "closing unregisters"
        );
    });
}

#[test]
fn yarp_write_reaches_our_reader() {
    in_netns("yarp_write_reaches_our_reader", || {
        let mut y = Yarp::start();
        let r = Port::open(&y.ns, "/st/r", PortOptions::input(64)).unwrap();
        let mut w = y.spawn("yarp", &["write", "/w", "/st/r"]);
        assert!(r.wait_input("/w", 10 * SEC), "yarp write never connected");
        for line in CORPUS {
            w.send(line);
            let m = r
                .read(5 * SEC)
                .unwrap()
                .unwrap_or_else(|| panic!("nothing for {line}"));
            assert_eq!(m.from, "/w");
            let got = m.bottle().unwrap();
            let want = parse_text(line).unwrap();
            assert!(same(&got, &want), "sent {line}\n got {}", to_text(&got));
        }
    });
}

#[test]
fn our_writer_reaches_yarp_read() {
    in_netns("our_writer_reaches_yarp_read", || {
        let mut y = Yarp::start();
        let rd = y.spawn("yarp", &["read", "/r"]);
        assert!(y.wait_name("/r", 10 * SEC));
        let w = Port::open(&y.ns, "/st/w", PortOptions::output()).unwrap();
        w.connect("/r").unwrap();
        // A C++ port registers a moment before it listens: the output keeps trying.
        assert!(w.wait_connected("/r", 5 * SEC));
        for line in CORPUS {
            let v = parse_text(line).unwrap();
            w.write(&v);
            let printed = rd
                .line(5 * SEC)
                .unwrap_or_else(|| panic!("yarp read printed nothing for {line}"));
            let back = parse_text(&printed).unwrap();
            assert!(same(&back, &v), "sent {line}\nyarp read printed {printed}");
        }
        // An envelope (Stamp) comes through as YARP's `envelope` option prints it.
        let rd2 = y.spawn("yarp", &["read", "/r2", "envelope"]);
        assert!(y.wait_name("/r2", 10 * SEC));
        w.connect("/r2").unwrap();
        // A C++ port registers a moment before it listens: the output keeps trying.
        assert!(w.wait_connected("/r2", 5 * SEC));
        w.write_stamped(
            &parse_text("7 8").unwrap(),
            socialteach_yarp::Stamp {
                seq: 12,
                time: 99.5,
            },
        );
        // `yarp read ... envelope` prints the envelope on its own line, then the data.
        let env = rd2.line(5 * SEC).unwrap();
        let data = rd2.line(5 * SEC).unwrap();
        assert_eq!((env.trim(), data.trim()), ("12 99.5", "7 8"));
    });
}

#[test]
fn yarp_connect_and_disconnect_our_ports() {
    in_netns("yarp_connect_and_disconnect_our_ports", || {
        let y = Yarp::start();
        let w = Port::open(&y.ns, "/st/w", PortOptions::output()).unwrap();
        let r = Port::open(&y.ns, "/st/r", PortOptions::input(8)).unwrap();
        let out = y.run("yarp", &["connect", "/st/w", "/st/r"]);
        assert!(out.contains("Added connection"), "{out}");
        assert!(w.wait_connected("/st/r", 5 * SEC));
        assert!(r.wait_input("/st/w", 5 * SEC));
        w.write(&parse_text("over yarp connect").unwrap());
        let m = r.read(5 * SEC).unwrap().unwrap();
        assert_eq!(to_text(&m.bottle().unwrap()), "over yarp connect");
        let out = y.run("yarp", &["disconnect", "/st/w", "/st/r"]);
        assert!(out.contains("Removed connection"), "{out}");
        let t = Instant::now();
        while !r.inputs().is_empty() {
            assert!(t.elapsed() < 5 * SEC, "disconnect did not reach the reader");
            std::thread::sleep(Duration::from_millis(20));
        }
        w.write(&parse_text("after disconnect").unwrap());
        assert!(r.read(Duration::from_millis(300)).unwrap().is_none());
        // Our output, connected by yarp, to a C++ reader too.
        let mut y = y;
        let rd = y.spawn("yarp", &["read", "/cr"]);
        assert!(y.wait_name("/cr", 10 * SEC));
        let out = y.run("yarp", &["connect", "/st/w", "/cr"]);
        assert!(out.contains("Added connection"), "{out}");
        assert!(w.wait_connected("/cr", 5 * SEC));
        w.write(&parse_text("to cpp 1").unwrap());
        assert_eq!(rd.line(5 * SEC).as_deref(), Some("to cpp 1"));
    });
}

#[test]
fn yarp_rpc_talks_to_our_rpc_port() {
    in_netns("yarp_rpc_talks_to_our_rpc_port", || {
        let mut y = Yarp::start();
        let _p = Port::open(
            &y.ns,
            "/st/rpc",
            PortOptions::rpc(|req| {
                let mut v = vec![Value::Vocab("ok".into())];
                v.extend(req.values.iter().cloned());
                v
            }),
        )
        .unwrap();
        let mut rpc = y.spawn("yarp", &["rpc", "/st/rpc"]);
        rpc.send("train mug 3");
        let l = rpc
            .line_where(10 * SEC, |l| l.starts_with("Response"))
            .unwrap();
        assert_eq!(l, "Response: [ok] train mug 3");
        rpc.send("(nested 1.5) \"two words\"");
        let l = rpc
            .line_where(10 * SEC, |l| l.starts_with("Response"))
            .unwrap();
        assert_eq!(l, "Response: [ok] (nested 1.5) \"two words\"");
    });
}

#[test]
fn fake_frame_grabber_images_reach_our_reader() {
    in_netns("fake_frame_grabber_images_reach_our_reader", || {
        let mut y = Yarp::start();
        let _dev = y.spawn(
            "yarpdev",
            &[
                "--device",
                "fakeFrameGrabber",
                "--name",
                "/grabber",
                "--width",
                "320",
                "--height",
                "240",
            ],
        );
        assert!(y.wait_name("/grabber", 20 * SEC), "yarpdev did not start");
        let r = Port::open(&y.ns, "/st/img", PortOptions::input(1)).unwrap();
        r.subscribe("/grabber").unwrap();
        let mut seen = 0;
        let mut last_seq = None;
        while seen < 5 {
            let m = r.read(10 * SEC).unwrap().expect("an image");
            let img = m.image().unwrap();
            assert_eq!(
                (img.width, img.height, img.pixel),
                (320, 240, PixelType::Rgb)
            );
            let st = m.stamp().expect("a Stamp envelope");
            if let Some(prev) = last_seq {
                assert!(st.seq > prev, "sequence goes up");
            }
            last_seq = Some(st.seq);
            seen += 1;
        }
    });
}

#[test]
fn reconnects_after_name_server_and_peer_restarts() {
    in_netns("reconnects_after_name_server_and_peer_restarts", || {
        let mut y = Yarp::start();
        let rd = y.spawn("yarp", &["read", "/r"]);
        assert!(y.wait_name("/r", 10 * SEC));
        let w = Port::open(&y.ns, "/st/w", PortOptions::output()).unwrap();
        w.connect("/r").unwrap();
        // A C++ port registers a moment before it listens: the output keeps trying.
        assert!(w.wait_connected("/r", 5 * SEC));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        // Stream seq numbers at 50 Hz from a thread.
        let w = std::sync::Arc::new(w);
        let writer = {
            let (w, stop) = (w.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut seq = 0i64;
                while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                    w.write(&[Value::Int(seq)]);
                    seq += 1;
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
        };
        let next = |t: &common::Tool| -> i64 {
            t.line(5 * SEC)
                .expect("a message")
                .trim()
                .parse()
                .expect("an int")
        };
        let a = next(&rd);
        // 1. The name server restarts: our port is registered again within 1 s, and the stream
        //    (which does not go through the server) loses nothing.
        y.kill_server();
        let killed = Instant::now();
        y.start_server();
        assert!(
            y.wait_name("/st/w", SEC + killed.elapsed()),
            "not re-registered"
        );
        let reregistered = killed.elapsed();
        let mut prev = a;
        for _ in 0..20 {
            let s = next(&rd);
            assert_eq!(
                s,
                prev + 1,
                "a message was lost while the name server restarted"
            );
            prev = s;
        }
        // 2. The reader restarts (on a new socket, registered with the new server): our output
        //    finds it again within 1 s.
        y.kill(&rd);
        std::thread::sleep(Duration::from_millis(300));
        let started = Instant::now();
        let rd = y.spawn("yarp", &["read", "/r"]);
        let first = next(&rd);
        // From starting the reader (its own start-up included) to its first message.
        let gap = started.elapsed();
        // After the first message the stream is whole again.
        let mut prev = first;
        for _ in 0..10 {
            let s = next(&rd);
            assert_eq!(s, prev + 1);
            prev = s;
        }
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        writer.join().unwrap();
        eprintln!(
            "re-registered {:.0} ms after the name server was killed; first message {:.0} ms after the reader was started",
            reregistered.as_secs_f64() * 1e3,
            gap.as_secs_f64() * 1e3
        );
        assert!(gap < SEC, "reconnection took {gap:?}");
    });
}

#[test]
fn resubscribes_when_the_camera_restarts() {
    in_netns("resubscribes_when_the_camera_restarts", || {
        let mut y = Yarp::start();
        let args = [
            "--device",
            "fakeFrameGrabber",
            "--name",
            "/grabber",
            "--width",
            "64",
            "--height",
            "48",
        ];
        let dev = y.spawn("yarpdev", &args);
        assert!(y.wait_name("/grabber", 20 * SEC));
        let r = Port::open(&y.ns, "/st/img", PortOptions::input(1)).unwrap();
        r.subscribe("/grabber").unwrap();
        assert!(r.read(10 * SEC).unwrap().is_some());
        y.kill(&dev);
        let t = Instant::now();
        while r.read(Duration::from_millis(100)).unwrap().is_some() {
            assert!(t.elapsed() < 5 * SEC);
        }
        // A killed process leaves its registration behind: clear it so that the wait below
        // sees the new camera's.
        y.ns.unregister("/grabber").unwrap();
        let _dev = y.spawn("yarpdev", &args);
        assert!(y.wait_name("/grabber", 20 * SEC));
        // Measured from the camera's registration (polled every 20 ms).
        let back = Instant::now();
        let m = r.read(10 * SEC).unwrap().expect("images again");
        let gap = back.elapsed();
        assert_eq!(m.from, "/grabber");
        eprintln!(
            "images again {:.0} ms after the camera registered",
            gap.as_secs_f64() * 1e3
        );
        assert!(gap < SEC, "resubscription took {gap:?}");
    });
}
