//! Ports across machines: three network namespaces joined by veth pairs to a bridge in a
//! fourth (the test's own), each with an address of its own on 10.77.0.0/24, as three hosts on
//! one switch. yarpserver runs on "host 1" (10.77.0.1); our ports on "host 2", which knows
//! only the name server's address; C++ `yarp read` and `yarp write` on "host 3". Our ports must
//! register and listen on the address that routes to the name server (10.77.0.2), not on
//! loopback, so that host 3 can reach them, and reach C++ ports on host 3 in turn.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::hosts::{bridge, spawn, start_yarpserver, Children, Host};
use common::{in_netns, yarp_build};
use socialteach_yarp::{NameServer, Port, PortOptions, Value};
use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};

const TEST: &str = "ports_on_another_host_register_the_address_that_routes_to_the_name_server";
const ROLE: &str = "SOCIALTEACH_HOSTS_ROLE";
const NS: &str = "10.77.0.1:10000";

/// Host 2's side, run by the test binary re-entered there: opens `/far/out` and `/far/in`,
/// says where they listen, writes `hello N` every 50 ms and says what arrives on `/far/in`,
/// for at most 60 s or until stdin closes.
fn ports_role() {
    let ns = NameServer::at(NS.parse().unwrap());
    let out = Port::open(&ns, "/far/out", PortOptions::output()).unwrap();
    let input = Port::open(&ns, "/far/in", PortOptions::input(8)).unwrap();
    println!("listening {} {}", out.addr(), input.addr());
    // Not on loopback: nothing answers there.
    let loopback: SocketAddr = ([127, 0, 0, 1], out.addr().port()).into();
    println!(
        "loopback {}",
        if TcpStream::connect_timeout(&loopback, Duration::from_millis(500)).is_ok() {
            "answers"
        } else {
            "refused"
        }
    );
    let (done_tx, done) = channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::stdin().read_line(&mut line);
        let _ = done_tx.send(());
    });
    let t = Instant::now();
    let mut n = 0;
    while t.elapsed() < Duration::from_secs(60) && done.try_recv().is_err() {
        out.write(&[Value::Str("hello".into()), Value::Int(n)]);
        n += 1;
        while let Some(m) = input.read(Duration::ZERO).unwrap() {
            let text = socialteach_yarp::to_text(&m.bottle().unwrap());
            println!("got {text} from {}", m.from);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn ports_on_another_host_register_the_address_that_routes_to_the_name_server() {
    if std::env::var_os(ROLE).is_some() {
        return ports_role();
    }
    in_netns(TEST, || {
        let build: PathBuf = yarp_build().unwrap();
        bridge();
        let (h1, h2, h3) = (Host::new(1), Host::new(2), Host::new(3));
        let conf = tempfile::tempdir().unwrap();
        let mut children = Children::default();
        start_yarpserver(&h1, &h3, &build, conf.path(), &mut children);

        let mut ours = h2.command(&std::env::current_exe().unwrap());
        ours.args([TEST, "--exact", "--nocapture", "--test-threads=1"])
            .env(ROLE, "ports")
            .env_remove("YARP_IP");
        let ours_err = conf.path().join("ours.err");
        let mut ours = spawn(ours, &mut children, Some(&ours_err));
        let wait = Duration::from_secs(20);
        let listening = ours
            .line_where(wait, |l| l.starts_with("listening"))
            .unwrap_or_else(|| {
                panic!(
                    "our ports did not open on host 2: {}",
                    std::fs::read_to_string(&ours_err).unwrap_or_default()
                )
            });
        assert!(
            listening
                .split_whitespace()
                .skip(1)
                .all(|a| a.starts_with(&format!("{}:", h2.ip))),
            "our ports should listen on {} only: {listening}",
            h2.ip
        );
        assert_eq!(
            ours.line_where(wait, |l| l.starts_with("loopback"))
                .as_deref(),
            Some("loopback refused")
        );
        let query = h3.name_query(&build, conf.path(), "/far/out");
        assert!(
            query.contains(&format!("ip {} ", h2.ip)),
            "/far/out should be registered at {}: {query}",
            h2.ip
        );

        // C++ reads our output from host 3 and writes to our input from there.
        let mut read = h3.yarp(&build, conf.path(), "yarp");
        read.args(["read", "/cpp/read", "/far/out"]);
        let read = spawn(read, &mut children, None);
        let hello = read
            .line_where(wait, |l| l.starts_with("hello"))
            .expect("C++ yarp read on host 3 got nothing from host 2");
        assert!(
            hello
                .split_whitespace()
                .nth(1)
                .is_some_and(|n| n.parse::<i32>().is_ok()),
            "{hello}"
        );
        let mut write = h3.yarp(&build, conf.path(), "yarp");
        write.args(["write", "/cpp/write", "/far/in"]);
        let mut write = spawn(write, &mut children, None);
        let got = {
            let t = Instant::now();
            loop {
                write.send("ping 7");
                if let Some(l) =
                    ours.line_where(Duration::from_millis(500), |l| l.starts_with("got"))
                {
                    break l;
                }
                assert!(
                    t.elapsed() < wait,
                    "nothing from C++ yarp write on host 3 reached host 2"
                );
            }
        };
        assert_eq!(got, "got ping 7 from /cpp/write");
        eprintln!(
            "host 2 {listening}; host 3 queried: {}; C++ read on host 3: {hello}; host 2 {got}",
            query.trim()
        );

        if let Some(stdin) = ours.stdin.as_mut() {
            let _ = writeln!(stdin);
        }
        drop(children);
    });
}
