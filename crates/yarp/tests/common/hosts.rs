//! Hosts for the tests across machines: network namespaces joined by veth pairs to a bridge in
//! the test's own, each with an address of its own on 10.77.0.0/24, as hosts on one switch.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use super::Tool;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `cmd` with `sh -c`; a failure fails the test.
pub fn sh(cmd: &str) {
    let s = Command::new("sh").args(["-c", cmd]).status().expect("sh");
    assert!(s.success(), "{cmd}: {s}");
}

/// A process holding a network namespace of its own, wired to the bridge as 10.77.0.`n`.
pub struct Host {
    holder: Child,
    /// Its address.
    pub ip: String,
}

impl Host {
    /// Host `n` (10.77.0.`n`), wired to the bridge `br0` (made by [`bridge`]).
    pub fn new(n: u8) -> Host {
        let holder = Command::new("unshare")
            .args(["-n", "sleep", "3600"])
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
    pub fn command(&self, program: &Path) -> Command {
        let mut c = Command::new("nsenter");
        c.args(["-t", &self.holder.id().to_string(), "-n", "stdbuf", "-oL"])
            .arg(program);
        c
    }

    /// A YARP tool run on this host against the name server of `conf`.
    pub fn yarp(&self, build: &Path, conf: &Path, tool: &str) -> Command {
        let mut c = self.command(&build.join("bin").join(tool));
        c.env("LD_LIBRARY_PATH", build.join("lib"))
            .env("YARP_DATA_DIRS", build.join("share/yarp"))
            .env("YARP_CONFIG_HOME", conf)
            .env_remove("YARP_IP");
        c
    }

    /// What C++ `yarp name query NAME` run on this host prints.
    pub fn name_query(&self, build: &Path, conf: &Path, name: &str) -> String {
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
pub struct Children(pub Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Starts `c` as a [`Tool`]; its stderr goes to `err` when given.
pub fn spawn(mut c: Command, children: &mut Children, err: Option<&Path>) -> Tool {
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

/// The bridge `br0` in the test's own namespace, with the address 10.77.0.254 so that the
/// test itself can reach the hosts.
pub fn bridge() {
    sh("ip link add br0 type bridge && ip addr add 10.77.0.254/24 dev br0 && ip link set br0 up");
}

/// Starts yarpserver on `host` at port 10000, with `conf/yarp.conf` naming it, and waits until
/// it answers from `asker`.
pub fn start_yarpserver(
    host: &Host,
    asker: &Host,
    build: &Path,
    conf: &Path,
    children: &mut Children,
) {
    std::fs::write(conf.join("yarp.conf"), format!("{} 10000 yarp\n", host.ip)).unwrap();
    let mut server = host.yarp(build, conf, "yarpserver");
    server.args(["--ip", &host.ip, "--socket", "10000"]);
    let _server = spawn(server, children, None);
    let t = Instant::now();
    while !asker
        .name_query(build, conf, "/root")
        .contains("registration name /root")
    {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "yarpserver did not start on {}",
            host.ip
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}
