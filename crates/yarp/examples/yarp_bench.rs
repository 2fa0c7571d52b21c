#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
//! Side-by-side benchmark of our ports against C++ YARP 3.5: a writer sends 640x480 RGB and
//! float depth (two ports, a Stamp with the send time on each), a reader pairs them by sequence
//! number and measures pairs per second and latency. Every combination of C++ and Rust writer
//! and reader runs in one go, unpaced (throughput) and at 30 Hz (latency at the camera rate):
//! first over loopback, then across hosts (the writer and the reader each in a network
//! namespace of its own, joined by veth pairs to a bridge that holds the name server, as two
//! machines on one switch).
//!
//!   cargo run --release -p socialteach-yarp --example yarp_bench [-- SECONDS]
//!
//! Needs the test YARP build (`scripts/build-yarp.sh`) and g++; it compiles the C++ peer
//! (`bench/yarp_peer.cpp`) once into the YARP cache folder, then runs everything inside a
//! network namespace of its own. `yarp_bench peer write|read PREFIX SECONDS [HZ]` is the Rust
//! peer, with the same output as the C++ one.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use socialteach_yarp::{connect_ports, NameServer, PixelType, Port, PortOptions, Stamp};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const W: usize = 640;
const H: usize = 480;

fn wall() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn ns() -> NameServer {
    NameServer::from_conf().unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    })
}

fn peer_write(prefix: &str, secs: f64, hz: f64) {
    let ns = ns();
    let rgb = Port::open(&ns, &format!("{prefix}/rgb:o"), PortOptions::output()).expect("open");
    let depth = Port::open(&ns, &format!("{prefix}/depth:o"), PortOptions::output()).expect("open");
    let t0 = Instant::now();
    while rgb.outputs().iter().all(|o| !o.1) || depth.outputs().iter().all(|o| !o.1) {
        if t0.elapsed() > Duration::from_secs(30) {
            std::process::exit(4);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut seq = 0i64;
    let start = Instant::now();
    let mut d = vec![0f32; W * H];
    let mut rgb_px = vec![0u8; W * H * 3];
    while start.elapsed().as_secs_f64() < secs {
        let st = Stamp { seq, time: wall() };
        for (i, v) in d.iter_mut().enumerate() {
            *v = 0.5 + 0.001 * ((i as i64 + seq) % 1000) as f32;
        }
        depth.write_depth(W, H, &d, Some(st)).expect("depth");
        rgb_px.fill((seq & 0xff) as u8);
        rgb.write_pixels(W, H, PixelType::Rgb, &rgb_px, Some(st))
            .expect("rgb");
        seq += 1;
        if hz > 0.0 {
            let next = Duration::from_secs_f64(seq as f64 / hz);
            if let Some(wait) = next.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    println!(
        "{{\"written\": {seq}, \"seconds\": {:.3}}}",
        start.elapsed().as_secs_f64()
    );
}

fn peer_read(prefix: &str, secs: f64) {
    let ns = ns();
    let rgb = Port::open(&ns, &format!("{prefix}/rgb:i"), PortOptions::input(1)).expect("open");
    let depth = Port::open(&ns, &format!("{prefix}/depth:i"), PortOptions::input(1)).expect("open");
    let start = Instant::now();
    let deadline = start + Duration::from_secs_f64(secs);
    let mut lat = Vec::new();
    let (mut pairs, mut bad, mut last_depth) = (0usize, 0usize, -1i64);
    let (mut first, mut last) = (0.0, 0.0);
    'outer: while Instant::now() < deadline {
        let Some(r) = rgb.read(deadline - Instant::now()).expect("read") else {
            break;
        };
        let rs = r.stamp().expect("stamp");
        let img = r.image().expect("rgb image");
        while last_depth < rs.seq {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(m) = depth.read(left).expect("read") else {
                break 'outer;
            };
            last_depth = m.stamp().expect("stamp").seq;
            let d = m.image().expect("depth image");
            if (d.width, d.height, d.pixel) != (W, H, PixelType::Float) {
                bad += 1;
            }
        }
        if (img.width, img.height) != (W, H) {
            bad += 1;
        }
        if last_depth == rs.seq {
            let t = wall();
            if pairs == 0 {
                first = t;
            }
            last = t;
            pairs += 1;
            lat.push((t - rs.time) * 1000.0);
        }
    }
    lat.sort_by(f64::total_cmp);
    let q = |p: f64| {
        lat.get(((p * lat.len() as f64) as usize).min(lat.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    };
    let mean = lat.iter().sum::<f64>() / lat.len().max(1) as f64;
    println!(
        "{{\"pairs\": {pairs}, \"bad\": {bad}, \"span_s\": {:.4}, \"latency_ms\": {{\"mean\": {mean:.3}, \"p50\": {:.3}, \"p95\": {:.3}, \"max\": {:.3}}}}}",
        last - first,
        q(0.5),
        q(0.95),
        lat.last().copied().unwrap_or(0.0)
    );
}

fn yarp_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SOCIALTEACH_YARP_DIR") {
        return PathBuf::from(d);
    }
    let cache = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache")
        });
    cache.join("socialteach/yarp/build")
}

/// Compiles the C++ peer against the YARP build (once).
fn cpp_peer(build: &Path) -> PathBuf {
    let exe = build.join("bin/socialteach_yarp_peer");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/yarp_peer.cpp");
    let fresh = |e: &Path| {
        let m = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        matches!((m(e), m(&src)), (Some(a), Some(b)) if a >= b)
    };
    if !fresh(&exe) {
        let s = build.join("../src/yarp-3.5.0/src");
        let inc = |p: PathBuf| format!("-I{}", p.display());
        let st = Command::new("g++")
            .args([
                "-O2",
                "-std=c++17",
                "-include",
                "utility",
                "-include",
                "cstdint",
                "-include",
                "limits",
            ])
            .arg(&src)
            .arg(inc(s.join("libYARP_os/src")))
            .arg(inc(s.join("libYARP_sig/src")))
            .arg(inc(s.join("libYARP_conf/src")))
            .arg(inc(build.join("src/libYARP_conf/src")))
            .arg(inc(build.join("src/libYARP_os/src")))
            .arg(format!("-L{}", build.join("lib").display()))
            .args(["-lYARP_os", "-lYARP_sig", "-lYARP_init", "-lpthread", "-o"])
            .arg(&exe)
            .status()
            .expect("g++");
        assert!(st.success(), "compiling the C++ peer failed");
    }
    exe
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("peer") {
        let secs: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(5.0);
        match args.get(2).map(String::as_str) {
            Some("write") => peer_write(
                &args[3],
                secs,
                args.get(5).and_then(|s| s.parse().ok()).unwrap_or(0.0),
            ),
            Some("read") => peer_read(&args[3], secs),
            _ => eprintln!("usage: yarp_bench peer write|read PREFIX SECONDS [HZ]"),
        }
        return;
    }
    let secs: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let build = yarp_dir();
    if !build.join("bin/yarpserver").exists() {
        eprintln!(
            "no YARP build in {} (run scripts/build-yarp.sh)",
            build.display()
        );
        std::process::exit(2);
    }
    if std::env::var_os("SOCIALTEACH_IN_NETNS").is_none() {
        let cpp = cpp_peer(&build);
        let exe = std::env::current_exe().expect("exe");
        let st = Command::new("unshare")
            .args([
                "-n",
                "sh",
                "-c",
                "ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"",
            ])
            .arg(&exe)
            .arg(secs.to_string())
            .env("SOCIALTEACH_IN_NETNS", "1")
            .env("SOCIALTEACH_CPP_PEER", cpp)
            .status()
            .expect("unshare");
        std::process::exit(st.code().unwrap_or(1));
    }
    let cpp = PathBuf::from(std::env::var_os("SOCIALTEACH_CPP_PEER").expect("peer"));
    let conf = std::env::temp_dir().join(format!("socialteach-yarp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&conf).expect("conf dir");
    let env = |c: &mut Command| {
        c.env("LD_LIBRARY_PATH", build.join("lib"))
            .env("YARP_CONFIG_HOME", &conf)
            .env("YARP_DATA_DIRS", build.join("share/yarp"))
            .env("RUST_LOG", "error");
    };
    // The name server on the bridge's address: reachable over loopback and from the hosts.
    let sh = |cmd: &str| {
        let st = Command::new("sh").args(["-c", cmd]).status().expect("sh");
        assert!(st.success(), "{cmd}");
    };
    sh("ip link add br0 type bridge && ip addr add 10.77.0.254/24 dev br0 && ip link set br0 up");
    let hosts: Vec<std::process::Child> = (1..=2)
        .map(|n| {
            let holder = Command::new("unshare")
                .args(["-n", "sleep", "3600"])
                .spawn()
                .expect("unshare");
            let pid = holder.id();
            let ours = std::fs::read_link("/proc/self/ns/net").expect("ns");
            while std::fs::read_link(format!("/proc/{pid}/ns/net")).ok().as_ref() == Some(&ours) {
                std::thread::sleep(Duration::from_millis(10));
            }
            sh(&format!(
                "ip link add h{n} type veth peer name eth0 netns {pid} && ip link set h{n} master br0 up && \
                 nsenter -t {pid} -n sh -c 'ip link set lo up && ip addr add 10.77.0.{n}/24 dev eth0 && \
                 ip link set eth0 up && ip route add 224.0.0.0/4 dev eth0'"
            ));
            holder
        })
        .collect();
    std::fs::write(conf.join("yarp.conf"), "10.77.0.254 10000 yarp\n").expect("yarp.conf");
    let mut server = Command::new(build.join("bin/yarpserver"));
    server.args(["--ip", "10.77.0.254", "--socket", "10000", "--write"]);
    env(&mut server);
    let mut server = server
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("yarpserver");
    let ns = NameServer::at("10.77.0.254:10000".parse().expect("addr"));
    let t = Instant::now();
    while ns.query("/root").ok().flatten().is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "yarpserver did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let me = std::env::current_exe().expect("exe");
    // A peer on host `on` (its namespace's holder), else beside the name server.
    let peer = |lang: &str,
                role: &str,
                prefix: &str,
                secs: f64,
                hz: f64,
                on: Option<u32>|
     -> std::process::Child {
        let program = if lang == "C++" {
            cpp.clone()
        } else {
            me.clone()
        };
        let mut c = match on {
            Some(pid) => {
                let mut c = Command::new("nsenter");
                c.args(["-t", &pid.to_string(), "-n"]).arg(program);
                c
            }
            None => Command::new(program),
        };
        if lang != "C++" {
            c.arg("peer");
        }
        c.args([role, prefix, &secs.to_string(), &hz.to_string()]);
        env(&mut c);
        c.stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("peer")
    };
    println!("640x480 RGB + float depth, {secs} s per run; pairs/s at the reader");
    println!(
        "| link | writer -> reader | rate | pairs/s | MB/s | latency mean / p50 / p95 / max (ms) |"
    );
    println!("|---|---|---|---|---|---|");
    let mut run = 0;
    let links = [
        ("loopback", None, None),
        ("two hosts", Some(hosts[0].id()), Some(hosts[1].id())),
    ];
    for (link, on_w, on_r) in links {
        for hz in [0.0, 30.0] {
            for (wl, rl) in [
                ("C++", "C++"),
                ("Rust", "Rust"),
                ("Rust", "C++"),
                ("C++", "Rust"),
            ] {
                run += 1;
                let (w, r) = (format!("/b{run}/w"), format!("/b{run}/r"));
                let reader = peer(rl, "read", &r, secs + 3.0, 0.0, on_r);
                let writer = peer(wl, "write", &w, secs, hz, on_w);
                let t = Instant::now();
                while ns.query(&format!("{r}/depth:i")).ok().flatten().is_none()
                    || ns.query(&format!("{w}/depth:o")).ok().flatten().is_none()
                {
                    assert!(t.elapsed() < Duration::from_secs(20), "peers did not start");
                    std::thread::sleep(Duration::from_millis(10));
                }
                for s in ["rgb", "depth"] {
                    // A C++ port registers before it listens: retry for a moment.
                    let t = Instant::now();
                    while let Err(e) =
                        connect_ports(&ns, &format!("{w}/{s}:o"), &format!("{r}/{s}:i"))
                    {
                        assert!(t.elapsed() < Duration::from_secs(5), "connect: {e}");
                        std::thread::sleep(Duration::from_millis(20));
                    }
                }
                let wo = writer.wait_with_output().expect("writer");
                let ro = reader.wait_with_output().expect("reader");
                // C++ YARP logs on stdout too: the result is the last line.
                let text = String::from_utf8_lossy(&ro.stdout);
                let rj: serde_json::Value = text
                    .lines()
                    .rev()
                    .find_map(|l| serde_json::from_str(l).ok())
                    .unwrap_or(serde_json::Value::Null);
                let _ = wo;
                let pairs = rj["pairs"].as_f64().unwrap_or(0.0);
                let span = rj["span_s"].as_f64().unwrap_or(0.0).max(1e-9);
                let rate = pairs / span;
                let mb = rate * (W * H * 7) as f64 / 1e6;
                let l = &rj["latency_ms"];
                println!(
                "| {link} | {wl} -> {rl} | {} | {rate:.0} | {mb:.0} | {:.2} / {:.2} / {:.2} / {:.2} |{}",
                if hz > 0.0 { "30 Hz" } else { "max" },
                l["mean"].as_f64().unwrap_or(f64::NAN),
                l["p50"].as_f64().unwrap_or(f64::NAN),
                l["p95"].as_f64().unwrap_or(f64::NAN),
                l["max"].as_f64().unwrap_or(f64::NAN),
                if rj["bad"].as_u64().unwrap_or(1) == 0 {
                    ""
                } else {
                    " BAD IMAGES"
                }
            );
            }
        }
    }
    let _ = server.kill();
    let _ = server.wait();
    for mut h in hosts {
        let _ = h.kill();
        let _ = h.wait();
    }
    let _ = std::fs::remove_dir_all(&conf);
}
