//! Ports across machines: three network namespaces joined by veth pairs to a bridge in a
//! fourth (the test's own), each with an address of its own on 10.77.0.0/24, as three hosts on
//! one switch. yarpserver runs on "host 1" (10.77.0.1); our ports on "host 2", which knows
//! only the name server's address; C++ `yarp read` and `yarp write` on "host 3". Our ports must
//! register and listen on the address that routes to the name server (10.77.0.2), not on
//! loopback, so that host 3 can reach them, and reach C++ ports on host 3 in turn.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{in_netns, yarp_build, Tool};
use socialteach_yarp::{NameServer, Port, PortOptions, Value};
use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};

const TEST: &str = "ports_on_another_host_register_the_address_that_routes_to_the_name_server";
const ROLE: &str = "SOCIALTEACH_HOSTS_ROLE";
const NS: &str = "10.77.0.1:10000";

fn sh(cmd: &str) {
    let s = Command::new("sh").args(["-c", cmd]).status().expect("sh");
    assert!(s.success(), "{cmd}: {s}");
}

/// A process holding a network namespace of its own, wired to the bridge as 10.77.0.`n`.
struct Host {
    holder: Child,
    ip: String,
}

impl Host {
    fn new(n: u8) -> Host {
        let holder = Command::new("unshare")
            .args(["-n", "sleep", "300"])
            .spawn()
            .expect("unshare");
        let pid = holder.id();
        let ours = std::fs::read_link("/proc/self/ns/net").unwrap();
        let t = Instant::now();
        while std::fs::read_link(format!("/proc/{pid}/ns/net"))
            .ok()
            .as_ref()
            == Some(&ours)
        {
            assert!(
                t.elapsed() < Duration::from_secs(5),
                "unshare -n did not start"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        let ip = format!("10.77.0.{n}");
        sh(&format!(
            "ip link add h{n} type veth peer name eth0 netns {pid} && ip link set h{n} master br0 up"
        ));
        sh(&format!(
            "nsenter -t {pid} -n sh -c 'ip link set lo up && ip addr add {ip}/24 dev eth0 && \
             ip link set eth0 up && ip route add 224.0.0.0/4 dev eth0'"
        ));
        Host { holder, ip }
    }

    /// `program` run on this host.
    fn command(&self, program: &Path) -> Command {
        let mut c = Command::new("nsenter");
        c.args(["-t", &self.holder.id().to_string(), "-n", "stdbuf", "-oL"])
            .arg(program);
        c
    }

    /// A YARP tool run on this host against the name server of `conf`.
    fn yarp(&self, build: &Path, conf: &Path, tool: &str) -> Command {
        let mut c = self.command(&build.join("bin").join(tool));
        c.env("LD_LIBRARY_PATH", build.join("lib"))
            .env("YARP_DATA_DIRS", build.join("share/yarp"))
            .env("YARP_CONFIG_HOME", conf)
            .env_remove("YARP_IP");
        c
    }

    /// What C++ `yarp name query NAME` run on this host prints.
    fn name_query(&self, build: &Path, conf: &Path, name: &str) -> String {
        let out = self
            .yarp(build, conf, "yarp")
            .args(["name", "query", name])
            .stderr(Stdio::null())
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        let _ = self.holder.kill();
        let _ = self.holder.wait();
    }
}

/// The processes a test started on its hosts, ended (by their PIDs) however the test ends.
#[derive(Default)]
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Starts `c` as a [`Tool`]; its stderr goes to `err` when given.
fn spawn(mut c: Command, children: &mut Children, err: Option<&Path>) -> Tool {
    let stderr = match err {
        Some(p) => Stdio::from(std::fs::File::create(p).unwrap()),
        None => Stdio::null(),
    };
    let mut child = c
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .expect("spawn");
    let tool = Tool::of(&mut child);
    children.0.push(child);
    tool
}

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
        sh("ip link add br0 type bridge && ip link set br0 up");
        let (h1, h2, h3) = (Host::new(1), Host::new(2), Host::new(3));
        let conf = tempfile::tempdir().unwrap();
        std::fs::write(
            conf.path().join("yarp.conf"),
            format!("{} 10000 yarp\n", h1.ip),
        )
        .unwrap();
        let mut children = Children::default();
        let mut server = h1.yarp(&build, conf.path(), "yarpserver");
        server.args(["--ip", &h1.ip, "--socket", "10000"]);
        let _server = spawn(server, &mut children, None);
        // The name server answers from host 3.
        let t = Instant::now();
        loop {
            if h3
                .name_query(&build, conf.path(), "/root")
                .contains("registration name /root")
            {
                break;
            }
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "yarpserver did not start on host 1"
            );
            std::thread::sleep(Duration::from_millis(200));
        }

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
