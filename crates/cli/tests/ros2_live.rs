#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `run --ros2` against a real DDS peer: Eclipse Cyclone DDS (PyPI `cyclonedds`, the DDS of
//! ROS 2's rmw_cyclonedds_cpp) in Python, with ROS 2's topic and type names and message
//! layouts of its own, plays a simulated session as realsense2_camera would; the loop's
//! detections reach it equal to those of `run --yarp` on the same session replayed over a
//! real yarpserver. In a network namespace of the test's own (multicast on loopback).
#![allow(clippy::disallowed_methods)] // fixtures are written directly

#[path = "../../yarp/tests/common/mod.rs"]
mod common;

use common::{in_netns, Yarp};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");
const SEC: Duration = Duration::from_secs(1);

fn ok(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "socialteach {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Whether the DDS peer can run (cyclonedds, numpy, Pillow); with
/// `SOCIALTEACH_REQUIRE_PYTHON=1`, as in CI, its absence is a failure.
fn have_peer() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import cyclonedds, numpy, PIL"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("SOCIALTEACH_REQUIRE_PYTHON").is_none(),
            "python3 with cyclonedds, numpy and Pillow is needed (pip install cyclonedds numpy pillow)"
        );
        eprintln!("skipping: python3 with cyclonedds is not installed");
    }
    ok
}

fn wait_exit(c: &mut std::process::Child, err: &Path, limit: Duration) {
    let t = Instant::now();
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            assert!(
                st.success(),
                "run ended with {st}: {}",
                std::fs::read_to_string(err).unwrap_or_default()
            );
            return;
        }
        if t.elapsed() > limit {
            let _ = c.kill();
            panic!(
                "run did not end: {}",
                std::fs::read_to_string(err).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `f` in a network namespace of the test's own with multicast on loopback (Cyclone DDS
/// discovers over multicast only on an interface that says it can); nothing when the peer
/// cannot run.
fn in_dds_netns(name: &str, f: impl FnOnce()) {
    if std::env::var_os("SOCIALTEACH_IN_NETNS").is_none() && !have_peer() {
        return;
    }
    in_netns(name, || {
        let st = Command::new("ip")
            .args(["link", "set", "lo", "multicast", "on"])
            .status()
            .unwrap();
        assert!(st.success());
        f();
    });
}

/// The Cyclone DDS peer playing `session` (its report to `out`, `extra` arguments); on its
/// failure `run` is ended and both sides' errors reported.
fn play_peer(session: &str, out: &str, extra: &[&str], run: &mut std::process::Child, err: &Path) {
    let peer = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../ros2/tests/dds_peer.py"
        ))
        .args([session, out])
        .args(extra)
        .output()
        .unwrap();
    if !peer.status.success() {
        let _ = run.kill();
        panic!(
            "dds_peer: {}\nrun --ros2: {}",
            String::from_utf8_lossy(&peer.stderr),
            std::fs::read_to_string(err).unwrap_or_default()
        );
    }
}

/// A simulated session of the mug (constrained scenario) into `out`.
fn sim_mug(frames: &str, seed: &str, out: &str) {
    ok(&[
        "sim",
        "--scenario",
        "constrained",
        "--objects",
        "025_mug",
        "--frames",
        frames,
        "--seed",
        seed,
        "--out",
        out,
    ]);
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// detections.jsonl: frame time in microseconds -> the detections.
fn logged(p: &Path) -> BTreeMap<i64, serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|v| {
            (
                (v["t"].as_f64().unwrap() * 1e6).round() as i64,
                v["detections"].clone(),
            )
        })
        .collect()
}

fn same_detections(a: &serde_json::Value, b: &serde_json::Value, what: &str) {
    let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
    assert_eq!(a.len(), b.len(), "{what}: {a:?} / {b:?}");
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x["label"], y["label"], "{what}");
        let close = |p: &serde_json::Value, q: &serde_json::Value, tol: f64| {
            (p.as_f64().unwrap() - q.as_f64().unwrap()).abs() <= tol
        };
        assert!(close(&x["score"], &y["score"], 1e-9), "{what}: {x} / {y}");
        for i in 0..4 {
            assert!(
                close(&x["bbox"][i], &y["bbox"][i], 1e-6),
                "{what}: {x} / {y}"
            );
        }
    }
}

#[cfg(all(feature = "ros2", feature = "perception"))]
#[test]
fn run_ros2_with_a_cyclone_dds_peer_detects_as_run_yarp_does() {
    const NAME: &str = "run_ros2_with_a_cyclone_dds_peer_detects_as_run_yarp_does";
    in_dds_netns(NAME, || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = |s: &str| d.join(s).display().to_string();
        // A model of the mug, trained on a session whose first frames the loop plays (the
        // test is of the transport: it wants boxes on every frame).
        sim_mug("30", "1", &p("train"));
        sim_mug("8", "1", &p("play"));
        let train = p("train/025_mug");
        ok(&[
            "train",
            "--annotations",
            &format!("{train}/ground_truth.json"),
            "--images",
            &train,
            "--out",
            &p("m.json"),
        ]);
        let session = p("play/025_mug");
        let common_args = ["--tiles", "1", "--model", &p("m.json")];

        // Over YARP: replay in lockstep into run --perceive.
        let y = Yarp::start();
        let mut run = Command::new(BIN)
            .args(["run", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args(["--perceive", "--idle-stop", "3", "--out", &p("yarp")])
            .args(common_args)
            .env("RUST_LOG", "error")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("yarp.err")).unwrap())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while !y.wait_name("/socialteach/rpc", Duration::from_millis(200)) {
            assert!(
                run.try_wait().unwrap().is_none() && t.elapsed() < 60 * SEC,
                "run --yarp did not open its ports: {}",
                std::fs::read_to_string(d.join("yarp.err")).unwrap_or_default()
            );
        }
        let o = Command::new(BIN)
            .args(["replay", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args([
                "--connect",
                "/socialteach",
                "--lockstep",
                "--session",
                &session,
            ])
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        wait_exit(&mut run, &d.join("yarp.err"), 60 * SEC);
        drop(y);

        // Over ROS 2: the Cyclone DDS peer plays the same session.
        let t_ros = Instant::now();
        let mut run = Command::new(BIN)
            .args([
                "run",
                "--ros2",
                "--ros2-view",
                "--idle-stop",
                "5",
                "--out",
                &p("ros2"),
            ])
            .args(common_args)
            .env("RUST_LOG", "error")
            .env_remove("ROS_DOMAIN_ID")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("ros2.err")).unwrap())
            .spawn()
            .unwrap();
        play_peer(
            &session,
            &p("peer.json"),
            &["--speech", "good morning", "--speech-at", "2"],
            &mut run,
            &d.join("ros2.err"),
        );
        wait_exit(&mut run, &d.join("ros2.err"), 60 * SEC);
        let ros_s = t_ros.elapsed().as_secs_f64();

        let (sy, sr) = (
            json(&d.join("yarp/summary.json")),
            json(&d.join("ros2/summary.json")),
        );
        assert_eq!(sy["frames"], 8, "{sy}");
        assert_eq!(sr["frames"], 8, "{sr}");
        assert_eq!(sr["bad_frames"], 0, "{sr}");
        assert_eq!(sr["heard"], serde_json::json!(["good morning"]), "{sr}");
        assert_eq!(sr["final_state"], sy["final_state"]);
        assert_eq!(sr["perceived_people"], sy["perceived_people"]);
        // The same detections, frame by frame, over the two transports.
        let (dy, dr) = (
            logged(&d.join("yarp/detections.jsonl")),
            logged(&d.join("ros2/detections.jsonl")),
        );
        assert_eq!(dy.len(), 8, "{dy:?}");
        assert_eq!(dy.keys().collect::<Vec<_>>(), dr.keys().collect::<Vec<_>>());
        let mut boxes = 0;
        for (t, a) in &dy {
            same_detections(a, &dr[t], &format!("frame at {t} us, yarp / ros2"));
            boxes += a.as_array().unwrap().len();
        }
        assert!(boxes >= 8, "the model detected {boxes} boxes in 8 frames");
        // And as the peer decoded them, with its own vision_msgs 4.x layouts.
        let peer = json(&d.join("peer.json"));
        let got: BTreeMap<i64, &serde_json::Value> = peer["detections"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                let us = m["sec"].as_i64().unwrap() * 1_000_000
                    + (m["nanosec"].as_f64().unwrap() / 1e3).round() as i64;
                (us, m)
            })
            .collect();
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            dr.keys().collect::<Vec<_>>()
        );
        for (t, m) in &got {
            assert_eq!(m["frame_id"], "camera_color_optical_frame");
            same_detections(
                &m["detections"],
                &dr[t],
                &format!("frame at {t} us, peer / ros2"),
            );
            for det in m["detections"].as_array().unwrap() {
                assert_eq!(det["theta"], 0.0);
                assert_eq!(det["orientation_w"], 1.0);
            }
        }
        // Lockstep on the state topic; commands answered; the last state kept for a late
        // subscriber (transient local).
        let states = peer["states"].as_array().unwrap();
        assert_eq!(states.len(), 8, "{states:?}");
        assert!(
            peer["first_reply"].as_str().unwrap().starts_with("[ok]"),
            "{peer}"
        );
        assert!(
            peer["final_reply"].as_str().unwrap().contains("025_mug"),
            "{}",
            peer["final_reply"]
        );
        assert_eq!(peer["late_state"][0]["frame"], states[7]["frame"]);
        // The people, in our message package's layout: as many as the loop perceived.
        let people = peer["people"].as_array().unwrap();
        assert_eq!(people.len(), 8, "{people:?}");
        let n: u64 = people.iter().map(|m| m["people"].as_u64().unwrap()).sum();
        assert_eq!(serde_json::json!(n), sr["perceived_people"]);
        for m in people {
            for (b, f) in m["body_points"]
                .as_array()
                .unwrap()
                .iter()
                .zip(m["face_points"].as_array().unwrap())
            {
                assert_eq!(b, 25, "{m}");
                assert!(f == 0 || f == 70, "{m}");
            }
        }
        // The annotated view: a JPEG of the frame with the detections' boxes drawn in orange.
        let view = &peer["view"];
        assert_eq!(view["format"], "jpeg", "{view}");
        let img = image::open(view["file"].as_str().unwrap())
            .unwrap()
            .to_rgb8();
        assert_eq!(img.dimensions(), (640, 480));
        if let Some(keep) = std::env::var_os("SOCIALTEACH_KEEP_VIEW") {
            std::fs::copy(view["file"].as_str().unwrap(), keep).unwrap();
        }
        let us = view["sec"].as_i64().unwrap() * 1_000_000
            + (view["nanosec"].as_f64().unwrap() / 1e3).round() as i64;
        let dets = dr[&us].as_array().unwrap();
        let mut orange = 0;
        for det in dets {
            let b: Vec<f64> = (0..4).map(|i| det["bbox"][i].as_f64().unwrap()).collect();
            let (x, y) = (
                ((b[0] + b[2]) / 2.0).round() as u32,
                b[1].round().max(0.0) as u32 + 1,
            );
            let px = img.get_pixel(x.min(639), y.min(479)).0;
            eprintln!("view: detection {b:?}, top edge pixel {px:?}");
            if px[0] > 170 && px[2] < 120 && px[1] > 60 && px[1] < 190 {
                orange += 1;
            }
        }
        assert_eq!(
            orange,
            dets.len(),
            "the boxes in the view are not where the detections are"
        );
        eprintln!(
            "run --ros2 with the Cyclone DDS peer: discovery {:.2} s, 8 frames and {boxes} boxes equal to run --yarp, {ros_s:.1} s in all",
            peer["discovered_s"].as_f64().unwrap()
        );
    });
}

/// `run --ros2` into `D/ros2`, its stderr in `D/ros2.err`, logging at `log`, as the hostile
/// tests start it.
fn start_run_ros2(d: &Path, log: &str) -> std::process::Child {
    Command::new(BIN)
        .args(["run", "--ros2", "--tiles", "1", "--idle-stop", "5"])
        .args(["--out", &d.join("ros2").display().to_string()])
        .env("RUST_LOG", log)
        .env_remove("ROS_DOMAIN_ID")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(d.join("ros2.err")).unwrap())
        .spawn()
        .unwrap()
}

/// A thread that follows process `pid`'s peak resident memory (kB) until it ends.
fn watch_peak_rss(
    pid: u32,
) -> (
    std::sync::Arc<std::sync::atomic::AtomicU64>,
    std::thread::JoinHandle<()>,
) {
    let peak = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let watch = {
        let peak = peak.clone();
        std::thread::spawn(move || {
            while let Some(kb) = peak_rss_kb(pid) {
                peak.fetch_max(kb, std::sync::atomic::Ordering::SeqCst);
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    (peak, watch)
}

/// The peak resident memory (VmHWM, kB) of process `pid`, if it still runs.
fn peak_rss_kb(pid: u32) -> Option<u64> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()?
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// A hostile participant on the domain beside the honest camera: after every honest frame, at
/// its stamp, 20 colour images claiming 65535 x 65535 pixels, 20 claiming u32::MAX squared, 20
/// of an unknown encoding and 20 depth images cut short. The loop processes every honest
/// frame (the peer waits for the state of each), logs the bad ones as bad input naming the
/// limit, and its memory stays bounded.
#[cfg(all(feature = "ros2", feature = "perception"))]
#[test]
fn a_hostile_participant_beside_the_camera_does_not_stop_the_loop() {
    const NAME: &str = "a_hostile_participant_beside_the_camera_does_not_stop_the_loop";
    in_dds_netns(NAME, || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = |s: &str| d.join(s).display().to_string();
        sim_mug("8", "1", &p("play"));
        let session = p("play/025_mug");
        let mut run = start_run_ros2(d, "error");
        let (peak, watch) = watch_peak_rss(run.id());
        play_peer(
            &session,
            &p("peer.json"),
            &["--hostile", "20"],
            &mut run,
            &d.join("ros2.err"),
        );
        wait_exit(&mut run, &d.join("ros2.err"), 60 * SEC);
        watch.join().unwrap();
        let peer_out = json(&d.join("peer.json"));
        assert_eq!(peer_out["sent_bad"], 8 * 80, "{}", peer_out["sent_bad"]);
        let states = peer_out["states"].as_array().unwrap();
        let sum = json(&d.join("ros2/summary.json"));
        let events = std::fs::read_to_string(d.join("ros2/events.jsonl")).unwrap();
        let bad: Vec<&str> = events
            .lines()
            .filter(|l| l.contains("\"bad_input\""))
            .collect();
        let peak_mb = peak.load(std::sync::atomic::Ordering::SeqCst) as f64 / 1024.0;
        eprintln!(
            "hostile participant: {} bad images sent, {} logged as bad input, {} states for the 8 honest frames, peak RSS {peak_mb:.0} MB; summary {sum}",
            peer_out["sent_bad"],
            bad.len(),
            states.len()
        );
        // Every honest frame was stepped (the peer waited for each one's state)...
        assert!(states.len() >= 8, "{} states", states.len());
        assert!(sum["frames"].as_u64().unwrap() >= 8, "{sum}");
        // ... the bad ones were logged with the limit they broke ...
        assert!(
            bad.iter().any(|l| l.contains("MAX_IMAGE_PIXELS")),
            "{bad:?}"
        );
        assert!(bad.iter().any(|l| l.contains("yuv-evil")), "{bad:?}");
        // ... and no claim was allocated: the loop stays well under one such image (13 GB),
        // near its 212-216 MB without the attacker (docs/ros2.md: under 400 MB).
        assert!(peak_mb > 0.0 && peak_mb < 400.0, "peak RSS {peak_mb} MB");
    });
}

/// A participant flooding our topics at a steady 400 messages a second for the whole session
/// (`dds_flood.py`): images claiming 65535^2 and u32::MAX^2 pixels, garbage under the Image
/// and CameraInfo type names, `std_msgs/String` on the colour topic, an Image on the heard
/// topic, a string claiming 4 GiB and non-UTF-8 bytes on the heard and command topics. The
/// loop steps every honest frame of a 30-frame session (the peer waits for each one's state),
/// logs what it cannot read as bad input with the reason, answers the peer's `status`, and its
/// memory stays bounded (peak RSS printed).
#[cfg(all(feature = "ros2", feature = "perception"))]
#[test]
fn a_flood_of_garbage_and_wrong_types_does_not_stop_the_loop() {
    const NAME: &str = "a_flood_of_garbage_and_wrong_types_does_not_stop_the_loop";
    in_dds_netns(NAME, || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = |s: &str| d.join(s).display().to_string();
        sim_mug("30", "1", &p("play"));
        let session = p("play/025_mug");
        let mut flood = Command::new("python3")
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../ros2/tests/dds_flood.py"
            ))
            .args([&p("flood.json"), "--rate", "400", "--seconds", "300"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("flood.err")).unwrap())
            .spawn()
            .unwrap();
        let mut run = start_run_ros2(d, "warn");
        let (peak, watch) = watch_peak_rss(run.id());
        let started = Instant::now();
        play_peer(
            &session,
            &p("peer.json"),
            &[],
            &mut run,
            &d.join("ros2.err"),
        );
        let played_s = started.elapsed().as_secs_f64();
        // The flooder is ours: ended by its PID, it writes what it sent.
        let st = Command::new("kill")
            .args(["-TERM", &flood.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        assert!(
            flood.wait().unwrap().success(),
            "{}",
            std::fs::read_to_string(d.join("flood.err")).unwrap_or_default()
        );
        wait_exit(&mut run, &d.join("ros2.err"), 60 * SEC);
        watch.join().unwrap();
        let sent = json(&d.join("flood.json"));
        let peer_out = json(&d.join("peer.json"));
        let states = peer_out["states"].as_array().unwrap();
        let sum = json(&d.join("ros2/summary.json"));
        let events = std::fs::read_to_string(d.join("ros2/events.jsonl")).unwrap();
        let bad: Vec<&str> = events
            .lines()
            .filter(|l| l.contains("\"bad_input\""))
            .collect();
        let err = std::fs::read_to_string(d.join("ros2.err")).unwrap();
        let peak_mb = peak.load(std::sync::atomic::Ordering::SeqCst) as f64 / 1024.0;
        eprintln!(
            "flood: {} messages at {:.0}/s over {:.1} s ({played_s:.1} s to play 30 frames); {} states; {} logged as bad input; peak RSS {peak_mb:.0} MB; sent {}",
            sent["total"], sent["rate"].as_f64().unwrap(), sent["seconds"].as_f64().unwrap(),
            states.len(), bad.len(), sent["sent"]
        );
        // The flood ran through the whole session (both start Python and wait a second for
        // discovery) ...
        assert!(sent["rate"].as_f64().unwrap() > 300.0, "{sent}");
        assert!(
            sent["seconds"].as_f64().unwrap() >= played_s - 5.0,
            "{sent}"
        );
        // ... every honest frame was stepped and the command answered ...
        assert!(states.len() >= 30, "{} states", states.len());
        assert!(sum["frames"].as_u64().unwrap() >= 30, "{sum}");
        assert!(
            peer_out["final_reply"].as_str().unwrap().contains("[ok]"),
            "{}",
            peer_out["final_reply"]
        );
        // ... what it could not read was logged, by reason ...
        assert!(
            bad.iter().any(|l| l.contains("MAX_IMAGE_PIXELS")),
            "{bad:?}"
        );
        assert!(bad.iter().any(|l| l.contains("does not decode")), "{bad:?}");
        // docs/ros2.md: 40 to 47 logged a second of the session in five runs (the newest 8
        // refused images wait for the loop's log at any time, so the count follows the
        // loop's pace and the session's length).
        let per_s = bad.len() as f64 / played_s;
        assert!(
            per_s >= 30.0,
            "{} bad inputs logged, {per_s:.1} a second",
            bad.len()
        );
        assert!(err.contains("heard topic does not decode"), "{err}");
        assert!(err.contains("command topic does not decode"), "{err}");
        // ... and memory stayed bounded (docs/ros2.md: 233-237 MB, under 400 MB).
        assert!(peak_mb > 0.0 && peak_mb < 400.0, "peak RSS {peak_mb} MB");
    });
}

/// `run --ros2 --ros2-audio /audio`: the Cyclone DDS peer is also a microphone as audio_common's
/// audio_capture_node is (AudioInfo on /audio_info, AudioData on /audio, 48 kHz mono in 50 ms
/// messages, in real time) and says "this is the mug" twice while it plays the camera; the loop
/// hears both, logs each reading with its n-best, and prints the latency from the voice's end.
#[cfg(all(feature = "ros2", feature = "perception"))]
#[test]
fn run_ros2_hears_a_microphone_topic() {
    const NAME: &str = "run_ros2_hears_a_microphone_topic";
    if socialteach_speech::audio_support().is_err() {
        assert!(
            std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_none(),
            "pocketsphinx is missing, and SOCIALTEACH_REQUIRE_SPEECH is set"
        );
        return;
    }
    in_dds_netns(NAME, || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = |s: &str| d.join(s).display().to_string();
        sim_mug("60", "1", &p("play"));
        let st = Command::new("espeak-ng")
            .args(["-v", "en-us", "-w", &p("raw.wav"), "this is the mug"])
            .status()
            .unwrap();
        assert!(st.success());
        let st = Command::new("sox")
            .args([
                &p("raw.wav"),
                "-r",
                "48000",
                "-c",
                "1",
                "-b",
                "16",
                &p("said.wav"),
            ])
            .args(["pad", "0.5", "1.5", "repeat", "1"])
            .status()
            .unwrap();
        assert!(st.success());
        let mut run = Command::new(BIN)
            .args(["run", "--ros2", "--tiles", "1", "--idle-stop", "5"])
            .args(["--ros2-audio", "/audio", "--out", &p("ros2")])
            .env("RUST_LOG", "error")
            .env_remove("ROS_DOMAIN_ID")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("ros2.err")).unwrap())
            .spawn()
            .unwrap();
        play_peer(
            &p("play/025_mug"),
            &p("peer.json"),
            &["--audio", &p("said.wav")],
            &mut run,
            &d.join("ros2.err"),
        );
        wait_exit(&mut run, &d.join("ros2.err"), 60 * SEC);
        let peer = json(&d.join("peer.json"));
        let sum = json(&d.join("ros2/summary.json"));
        let events = std::fs::read_to_string(d.join("ros2/events.jsonl")).unwrap();
        let heard: Vec<serde_json::Value> = events
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|e| e["kind"] == "heard")
            .map(|e| e["detail"].clone())
            .collect();
        eprintln!(
            "{} audio messages sent; heard {heard:?}; summary {sum}",
            peer["audio_messages"]
        );
        assert!(peer["audio_messages"].as_u64().unwrap() >= 120, "{peer}");
        // Both utterances heard as "this is ..."; the words themselves at least once (espeak-ng's
        // "mug" is close to "bowl" for the recogniser, whose dither is seeded by the clock).
        assert_eq!(heard.len(), 2, "{heard:?}");
        for h in &heard {
            assert_eq!(h["command"]["command"], "this_is", "{h}");
            assert!(!h["nbest"].as_array().unwrap().is_empty(), "{h}");
        }
        assert!(
            heard
                .iter()
                .any(|h| h["text"] == "this is the mug" && h["command"]["label"] == "025_mug"),
            "{heard:?}"
        );
        assert!(
            !events.contains("\"audio_error\""),
            "audio errors in the log"
        );
        assert_eq!(sum["audio_lost"], 0, "{sum}");
        assert_eq!(sum["utterances"], 2, "{sum}");
        eprintln!(
            "over ROS 2: latency from the voice's end to the loop {:.0} ms (decoding {:.0} ms)",
            heard[0]["latency_ms"].as_f64().unwrap(),
            heard[0]["decode_ms"].as_f64().unwrap()
        );
    });
}
