//! Test harness for interoperability with real YARP 3.5 (built by `scripts/build-yarp.sh`).
//!
//! Every test runs in a network namespace of its own: the test binary re-runs itself under
//! `unshare -n` with loopback up and multicast routed to it, so each test has its own
//! `yarpserver` on 127.0.0.1:10000 and nothing leaves the machine.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

pub mod hosts;

use socialteach_yarp::NameServer;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// Where YARP was built: `$SOCIALTEACH_YARP_DIR` or the CI cache.
pub fn yarp_build() -> Option<PathBuf> {
    let dir = match std::env::var_os("SOCIALTEACH_YARP_DIR") {
        Some(d) => PathBuf::from(d),
        None => {
            let cache = std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
            cache.join("socialteach/yarp/build")
        }
    };
    dir.join("bin/yarpserver").exists().then_some(dir)
}

/// Runs `body` inside a fresh network namespace, or returns `false` when it cannot (after
/// printing why; with `SOCIALTEACH_REQUIRE_YARP=1`, as in CI, that is a failure instead).
pub fn in_netns(test: &str, body: impl FnOnce()) {
    let skip = |why: &str| {
        if std::env::var_os("SOCIALTEACH_REQUIRE_YARP").is_some() {
            panic!("{test}: {why}, and SOCIALTEACH_REQUIRE_YARP is set");
        }
        eprintln!("skipping {test}: {why}");
    };
    if yarp_build().is_none() {
        return skip("real YARP is not built (run scripts/build-yarp.sh)");
    }
    if std::env::var_os("SOCIALTEACH_IN_NETNS").is_some() {
        body();
        return;
    }
    let exe = std::env::current_exe().expect("test executable");
    let status = Command::new("unshare")
        .args(["-n", "sh", "-c"])
        .arg("ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"")
        .arg(&exe)
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env("SOCIALTEACH_IN_NETNS", "1")
        .env("RUST_LOG", "error")
        .status();
    match status {
        Ok(s) if s.success() => {}
        Ok(s) => {
            // unshare itself failing (no privileges) exits 1 before the test runs.
            if s.code() == Some(1) && !can_unshare() {
                skip("cannot create a network namespace (unshare -n needs root)");
            } else {
                panic!("{test} failed inside its network namespace ({s})");
            }
        }
        Err(e) => skip(&format!("cannot run unshare: {e}")),
    }
}

fn can_unshare() -> bool {
    Command::new("unshare")
        .args(["-n", "true"])
        .status()
        .is_ok_and(|s| s.success())
}

/// A yarpserver of the test's own and the environment to run YARP tools against it.
pub struct Yarp {
    pub build: PathBuf,
    pub conf: tempfile::TempDir,
    pub ns: NameServer,
    server: Option<Child>,
    children: Vec<Child>,
}

impl Yarp {
    pub fn start() -> Yarp {
        let build = yarp_build().expect("yarp build");
        let conf = tempfile::tempdir().expect("tempdir");
        let ns = NameServer::at("127.0.0.1:10000".parse().expect("addr"));
        let mut y = Yarp {
            build,
            conf,
            ns,
            server: None,
            children: Vec::new(),
        };
        y.start_server();
        y
    }

    pub fn command(&self, tool: &str) -> Command {
        let mut c = Command::new("stdbuf");
        c.arg("-oL").arg(self.build.join("bin").join(tool));
        c.env("LD_LIBRARY_PATH", self.build.join("lib"))
            .env("YARP_DATA_DIRS", self.build.join("share/yarp"))
            .env("YARP_CONFIG_HOME", self.conf.path())
            .env(
                "PATH",
                format!("{}:/usr/bin:/bin", self.build.join("bin").display()),
            );
        c
    }

    pub fn start_server(&mut self) {
        let child = self
            .command("yarpserver")
            .args(["--ip", "127.0.0.1", "--socket", "10000", "--write"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start yarpserver");
        self.server = Some(child);
        let t = Instant::now();
        while self.ns.query("/root").ok().flatten().is_none() {
            assert!(
                t.elapsed() < Duration::from_secs(20),
                "yarpserver did not start"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn kill_server(&mut self) {
        if let Some(mut s) = self.server.take() {
            let _ = s.kill();
            let _ = s.wait();
        }
    }

    /// Runs a YARP tool to completion; returns its stdout.
    pub fn run(&self, tool: &str, args: &[&str]) -> String {
        let out = self
            .command(tool)
            .args(args)
            .stderr(Stdio::null())
            .output()
            .expect("run yarp tool");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// Starts a long-running YARP tool; its stdout lines (YARP's own log lines removed) come on
    /// the channel.
    pub fn spawn(&mut self, tool: &str, args: &[&str]) -> Tool {
        let mut child = self
            .command(tool)
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn yarp tool");
        let tool = Tool::of(&mut child);
        self.children.push(child);
        tool
    }

    /// Kills a tool started with [`Yarp::spawn`].
    pub fn kill(&mut self, tool: &Tool) {
        if let Some(i) = self.children.iter().position(|c| c.id() == tool.pid) {
            let mut c = self.children.remove(i);
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Waits until `name` is registered.
    pub fn wait_name(&self, name: &str, timeout: Duration) -> bool {
        let t = Instant::now();
        while t.elapsed() < timeout {
            if self.ns.query(name).ok().flatten().is_some() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }
}

impl Drop for Yarp {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        self.kill_server();
    }
}

pub struct Tool {
    pub pid: u32,
    pub stdin: Option<ChildStdin>,
    pub lines: Receiver<String>,
}

impl Tool {
    /// A started process with piped stdin and stdout as a [`Tool`]: its stdout lines come on
    /// the channel, YARP's own log lines left out and a test binary's `test NAME ... ` prefix
    /// taken off.
    pub fn of(child: &mut Child) -> Tool {
        let stdout = child.stdout.take().expect("stdout");
        let stdin = child.stdin.take();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(mut line) = line else { break };
                if line.starts_with('[') && line.contains("] |yarp") {
                    continue;
                }
                if let Some(i) = line.find(" ... ").filter(|_| line.starts_with("test ")) {
                    line = line[i + 5..].to_string();
                }
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Tool {
            pid: child.id(),
            stdin,
            lines: rx,
        }
    }

    pub fn send(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().expect("stdin");
        writeln!(stdin, "{line}").expect("write to tool");
        stdin.flush().expect("flush");
    }

    pub fn line(&self, timeout: Duration) -> Option<String> {
        self.lines.recv_timeout(timeout).ok()
    }

    /// Skips lines until one satisfies `f`.
    pub fn line_where(&self, timeout: Duration, f: impl Fn(&str) -> bool) -> Option<String> {
        let t = Instant::now();
        while let Some(rest) = timeout.checked_sub(t.elapsed()) {
            match self.lines.recv_timeout(rest) {
                Ok(l) if f(&l) => return Some(l),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        None
    }
}
