#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Our ports among themselves and against raw sockets: fan-out, slow readers, text carriers,
//! RPC, images, hostile peers. A real yarpserver is the name server (network namespace per test).

mod common;

use common::{in_netns, Yarp};
use socialteach_yarp::{
    parse_text, to_text, wire, Image, PixelType, Port, PortOptions, RpcClient, Stamp, Value,
};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

const SEC: Duration = Duration::from_secs(1);

#[test]
fn fans_out_and_slow_readers_only_lose_frames() {
    in_netns("fans_out_and_slow_readers_only_lose_frames", || {
        let y = Yarp::start();
        let w = Port::open(&y.ns, "/st/w", PortOptions::output()).unwrap();
        let fast = Port::open(&y.ns, "/st/fast", PortOptions::input(1000)).unwrap();
        let slow = Port::open(&y.ns, "/st/slow", PortOptions::input(1)).unwrap();
        w.connect("/st/fast").unwrap();
        // A C++ port registers a moment before it listens: the output keeps trying.
        assert!(w.wait_connected("/st/fast", 5 * SEC));
        w.connect("/st/slow").unwrap();
        // A C++ port registers a moment before it listens: the output keeps trying.
        assert!(w.wait_connected("/st/slow", 5 * SEC));
        let n = 300;
        for i in 0..n {
            w.write(&[Value::Int(i), Value::Blob(vec![0; 10_000])]);
            // The fast reader keeps up with a message every millisecond.
            std::thread::sleep(Duration::from_millis(1));
        }
        // The fast reader saw the messages in order; the last one arrived everywhere.
        let mut last_fast = -1;
        let mut got_fast = 0;
        while let Some(m) = fast.read(Duration::from_millis(500)).unwrap() {
            let i = m.bottle().unwrap()[0].as_f64().unwrap() as i64;
            assert!(i > last_fast, "out of order");
            last_fast = i;
            got_fast += 1;
        }
        assert_eq!(last_fast, n - 1);
        // The slow reader never read until now: its queue of one holds the newest message.
        let m = slow.read(SEC).unwrap().unwrap();
        assert_eq!(m.bottle().unwrap()[0], Value::Int(n - 1));
        assert!(slow.read(Duration::from_millis(100)).unwrap().is_none());
        let st = slow.stats();
        assert!(st.dropped_in > 0, "{st:?}");
        let ws = w.stats();
        assert_eq!(ws.written, n as u64);
        eprintln!("fast reader got {got_fast}/{n}; writer {ws:?}; slow reader {st:?}");
        assert!(got_fast >= n as usize / 2);
    });
}

#[test]
fn images_and_stamps_between_our_ports() {
    in_netns("images_and_stamps_between_our_ports", || {
        let y = Yarp::start();
        let w = Port::open(&y.ns, "/st/cam", PortOptions::output()).unwrap();
        let r = Port::open(&y.ns, "/st/depth:i", PortOptions::input(1)).unwrap();
        r.subscribe("/st/cam").unwrap();
        assert!(w.wait_connected("/st/depth:i", 5 * SEC));
        let depth: Vec<f32> = (0..640 * 480).map(|i| (i % 1000) as f32 * 0.001).collect();
        let img = Image::from_f32(640, 480, &depth).unwrap();
        w.write_image(&img, Some(Stamp { seq: 5, time: 1.25 }));
        let m = r.read(5 * SEC).unwrap().unwrap();
        assert_eq!(m.stamp(), Some(Stamp { seq: 5, time: 1.25 }));
        let back = m.image().unwrap();
        assert_eq!(
            (back.width, back.height, back.pixel),
            (640, 480, PixelType::Float)
        );
        assert_eq!(back.to_f32().unwrap(), depth);
    });
}

#[test]
fn text_carriers_serve_data_and_admin() {
    in_netns("text_carriers_serve_data_and_admin", || {
        let y = Yarp::start();
        let r = Port::open(&y.ns, "/st/r", PortOptions::input(8)).unwrap();
        let addr = r.addr();
        // CONNECT: text, no acks.
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(b"CONNECT /typist\r\n").unwrap();
        let mut rd = BufReader::new(s.try_clone().unwrap());
        let mut l = String::new();
        rd.read_line(&mut l).unwrap();
        assert_eq!(l, "Welcome /typist\r\n");
        s.write_all(b"D\r\nthis is the mug (1 2.5) \"q s\"\r\n")
            .unwrap();
        let m = r.read(5 * SEC).unwrap().unwrap();
        assert_eq!(m.from, "/typist");
        assert_eq!(
            to_text(&m.bottle().unwrap()),
            r#"this is the mug (1 2.5) "q s""#
        );
        s.write_all(b"q\r\n").unwrap();
        // CONNACK: admin with a reply line and <ACK>.
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(b"CONNACK admin\r\na\r\n[ver]\r\n").unwrap();
        let mut rd = BufReader::new(s.try_clone().unwrap());
        let lines: Vec<String> = (0..3)
            .map(|_| {
                let mut l = String::new();
                rd.read_line(&mut l).unwrap();
                l
            })
            .collect();
        assert_eq!(lines, ["Welcome admin\r\n", "[ver] 1 2 3\r\n", "<ACK>\r\n"]);
        s.write_all(b"a\r\n[list] [in]\r\n").unwrap();
        let mut l = String::new();
        rd.read_line(&mut l).unwrap();
        assert!(l.contains("admin"), "{l}");
        let mut ack = String::new();
        rd.read_line(&mut ack).unwrap();
        assert_eq!(ack, "<ACK>\r\n");
        s.write_all(b"x\r\n").unwrap();
        let mut l = String::new();
        rd.read_line(&mut l).unwrap();
        assert!(l.starts_with("-1 ") && l.contains("not understood"), "{l}");
    });
}

#[test]
fn rpc_client_calls_our_server_and_the_name_server() {
    in_netns("rpc_client_calls_our_server_and_the_name_server", || {
        let y = Yarp::start();
        let _srv = Port::open(
            &y.ns,
            "/st/rpc",
            PortOptions::rpc(|req| {
                let n = req.values.len() as i64;
                vec![Value::Vocab("ok".into()), Value::Int(n)]
            }),
        )
        .unwrap();
        let mut c = RpcClient::new(&y.ns, "/st/client", "/st/rpc", 5 * SEC).unwrap();
        for k in 0..5 {
            let req: Vec<Value> = (0..k).map(Value::Int).collect();
            assert_eq!(
                c.call(&req).unwrap(),
                vec![Value::Vocab("ok".into()), Value::Int(k)]
            );
        }
        // The name server answers `bot` requests with Bottles over the same carrier.
        let mut root = RpcClient::new(&y.ns, "/st/client", "/root", 5 * SEC).unwrap();
        let rep = root
            .call(&parse_text("bot query /st/rpc").unwrap())
            .unwrap();
        let text = to_text(&rep);
        assert!(text.contains("(name /st/rpc)"), "{text}");
        let e = RpcClient::new(&y.ns, "/st/client", "/st/none", SEC)
            .unwrap()
            .call(&[Value::Int(1)])
            .unwrap_err();
        assert!(e.to_string().contains("/st/none"), "{e}");
    });
}

#[test]
fn hostile_peers_are_cut_off_and_the_port_keeps_serving() {
    in_netns(
        "hostile_peers_are_cut_off_and_the_port_keeps_serving",
        || {
            let y = Yarp::start();
            let r = Port::open(&y.ns, "/st/r", PortOptions::input(8)).unwrap();
            let addr = r.addr();
            let attacks: Vec<Vec<u8>> = vec![
                b"GET / HTTP/1.0\r\n\r\n".to_vec(),
                // tcp, then a 2 GB name.
                [&wire::tcp_header()[..], &i32::MAX.to_le_bytes()].concat(),
                // tcp, name, then an index announcing a 1 GiB block.
                {
                    let mut b = wire::tcp_header().to_vec();
                    b.extend_from_slice(&3i32.to_le_bytes());
                    b.extend_from_slice(b"/x\0");
                    b.extend_from_slice(&wire::yarp_number(10));
                    b.extend_from_slice(&[1, 0]);
                    b.extend_from_slice(&[0xff; 8]);
                    b.extend_from_slice(&(1i32 << 30).to_le_bytes());
                    b
                },
                // tcp, name, a data message whose Bottle lies about its size.
                {
                    let mut b = wire::tcp_header().to_vec();
                    b.extend_from_slice(&3i32.to_le_bytes());
                    b.extend_from_slice(b"/y\0");
                    let cmd = [0u8, 0, 0, 0, b'~', b'D', 0, 1];
                    let bad = [0u8, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f];
                    let mut m = Vec::new();
                    wire::write_message(&mut m, &[&cmd, &bad]).unwrap();
                    b.extend_from_slice(&m);
                    b
                },
            ];
            let n = attacks.len();
            for (i, a) in attacks.into_iter().enumerate() {
                let mut s = TcpStream::connect(addr).unwrap();
                s.set_read_timeout(Some(5 * SEC)).unwrap();
                let _ = s.write_all(&a);
                if i == n - 1 {
                    // A well-framed message with bad content is acknowledged and the connection
                    // stays: this peer then hangs up.
                    s.shutdown(std::net::Shutdown::Write).unwrap();
                }
                let mut sink = Vec::new();
                // The port answers what it must and then closes, or just closes.
                let t = Instant::now();
                let _ = s.read_to_end(&mut sink);
                assert!(
                    t.elapsed() < 5 * SEC,
                    "the port kept a hostile connection open"
                );
            }
            // The bad Bottle was delivered as bytes; decoding it names the problem.
            if let Some(m) = r.read(Duration::from_millis(200)).unwrap() {
                let e = m.bottle().unwrap_err().to_string();
                assert!(e.contains("claims"), "{e}");
            }
            // A flood of idle connections: the port holds at most MAX_CONNECTIONS and closes
            // the rest at once.
            let idle: Vec<TcpStream> = (0..socialteach_yarp::MAX_CONNECTIONS)
                .map(|_| TcpStream::connect(addr).unwrap())
                .collect();
            std::thread::sleep(Duration::from_millis(300));
            let mut extra = TcpStream::connect(addr).unwrap();
            extra.set_read_timeout(Some(5 * SEC)).unwrap();
            let t = Instant::now();
            let mut b = [0u8; 1];
            assert_eq!(extra.read(&mut b).unwrap_or(0), 0);
            assert!(t.elapsed() < 2 * SEC, "the extra connection was kept");
            drop(idle);
            std::thread::sleep(Duration::from_millis(300));
            // Still serving.
            let w = Port::open(&y.ns, "/st/w", PortOptions::output()).unwrap();
            w.connect("/st/r").unwrap();
            // A C++ port registers a moment before it listens: the output keeps trying.
            assert!(w.wait_connected("/st/r", 5 * SEC));
            w.write(&parse_text("still here").unwrap());
            let m = r.read(5 * SEC).unwrap().unwrap();
            assert_eq!(to_text(&m.bottle().unwrap()), "still here");
        },
    );
}

#[test]
fn a_missing_name_server_is_a_clear_error() {
    // No namespace needed: nothing listens on this port.
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    drop(l);
    let ns = socialteach_yarp::NameServer::at(addr);
    let e = Port::open(&ns, "/st/x", PortOptions::input(1)).unwrap_err();
    assert!(e.to_string().contains("cannot reach name server"), "{e}");
}
