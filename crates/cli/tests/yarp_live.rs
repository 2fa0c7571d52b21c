#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The whole loop over YARP: `socialteach replay` plays a simulated session as camera,
//! yarpOpenPose and face embedder into `socialteach run`, which engages, hears the command,
//! collects annotations, trains and publishes detections, read by C++ `yarp read` and driven by
//! C++ `yarp rpc`. A real yarpserver, in a network namespace of the test's own.

#[path = "../../yarp/tests/common/mod.rs"]
mod common;

use common::{in_netns, Yarp};
use socialteach_types::BBox;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");
const SEC: Duration = Duration::from_secs(1);

fn sim(scenario: &str, frames: usize, seed: u64, out: &Path) {
    let st = Command::new(BIN)
        .args(["sim", "--scenario", scenario, "--objects", "025_mug"])
        .args(["--frames", &frames.to_string(), "--seed", &seed.to_string()])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
}

/// Starts `socialteach run` on the name server at 127.0.0.1:10000 (the teacher enrolled from
/// `d/enrol/025_mug`, output in `d/run`, stderr in `d/run.err`, `extra` arguments added) and
/// waits until its rpc port is registered.
fn start_run(y: &Yarp, d: &Path, extra: &[&str]) -> std::process::Child {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut run = Command::new(BIN)
        .args(["run", "--yarp", "--name-server", "127.0.0.1:10000"])
        .args(extra)
        .arg("--enrol")
        .arg(d.join("enrol/025_mug"))
        .arg("--out")
        .arg(d.join("run"))
        .arg("--mutual-gaze")
        .arg(models.join("mutual-gaze.json"))
        .arg("--hand-selection")
        .arg(models.join("hand-selection.json"))
        .env("RUST_LOG", "error")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(d.join("run.err")).unwrap())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !y.wait_name("/socialteach/rpc", Duration::from_millis(200)) {
        if run.try_wait().unwrap().is_some() || t.elapsed() > 60 * SEC {
            panic!(
                "run did not open its ports: {}",
                std::fs::read_to_string(d.join("run.err")).unwrap_or_default()
            );
        }
    }
    run
}

#[test]
fn replay_into_run_learns_the_object_over_yarp() {
    in_netns("replay_into_run_learns_the_object_over_yarp", || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        sim("constrained", 150, 2, &d.join("teach"));
        let mut y = Yarp::start();
        let ns = "127.0.0.1:10000";
        let out = d.join("run");
        let mut run = start_run(&y, d, &["--idle-stop", "2"]);
        let dets = y.spawn("yarp", &["read", "/dets", "/socialteach/detections:o"]);
        let rpc = |cmd: &str| -> String {
            let mut c = y
                .command("yarp")
                .args(["rpc", "/socialteach/rpc"])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            use std::io::Write;
            writeln!(c.stdin.take().unwrap(), "{cmd}").unwrap();
            let o = c.wait_with_output().unwrap();
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .find(|l| l.starts_with("Response"))
                .unwrap_or_default()
                .to_string()
        };
        assert_eq!(
            rpc("status"),
            "Response: [ok] (state Idle) (frames 0) (labels)"
        );
        let replay = Command::new(BIN)
            .args([
                "replay",
                "--yarp",
                "--name-server",
                ns,
                "--connect",
                "/socialteach",
            ])
            // The recorded rate (7 fps, as the paper acquires): at twice that, the debug-build
            // loop on a loaded 2-core machine kept too few frames to reach its 60 annotations
            // (45 measured, before and after the architecture changes alike).
            .args(["--rate", "1"])
            .arg("--session")
            .arg(d.join("teach/025_mug"))
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        assert!(
            replay.status.success(),
            "{}",
            String::from_utf8_lossy(&replay.stderr)
        );
        let rsum: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
        assert_eq!(rsum["frames"], 150);
        assert_eq!(rsum["said"][0], "this is the 025_mug");
        let heard: Vec<&str> = rsum["heard"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|v| v.as_str())
            .collect();
        assert!(heard.contains(&"Hello! I am listening."), "{heard:?}");
        assert!(heard.contains(&"Now I know the 025_mug."), "{heard:?}");
        let status = rpc("status");
        assert!(status.contains("(labels \"025_mug\")"), "{status}");
        // A detection reached the C++ reader.
        let line = dets
            .line_where(10 * SEC, |l| l.contains("025_mug"))
            .expect("no detection on /socialteach/detections:o");
        assert!(line.starts_with("(("), "{line}");
        let t = Instant::now();
        let st = loop {
            if let Some(st) = run.try_wait().unwrap() {
                break st;
            }
            assert!(
                t.elapsed() < 30 * SEC,
                "run did not stop when the frames stopped"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        assert!(st.success());
        let sum: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        // Every image crossed YARP; the loop processed what it had time for (when the machine
        // is loaded it skips to the newest frame, by design, and an image whose depth partner
        // is late past the pairing wait is skipped as unpaired, not as bad input).
        assert_eq!(sum["rgb_received"], 150, "{sum}");
        let frames = sum["frames"].as_u64().unwrap();
        let unpaired = sum["unpaired_frames"].as_u64().unwrap();
        assert!(unpaired <= 5, "{sum}");
        assert_eq!(
            frames + sum["rgb_dropped"].as_u64().unwrap() + unpaired,
            150,
            "{sum}"
        );
        assert!(frames >= 50, "{sum}");
        assert_eq!(sum["bad_frames"], 0);
        assert_eq!(sum["labels"][0], "025_mug");
        let n = sum["annotations"].as_u64().unwrap();
        assert!(n >= 20, "only {n} annotations");
        // The annotations match the simulator's ground truth: images, depth, skeletons and
        // faces crossed YARP intact and in step.
        let gt: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("teach/025_mug/ground_truth.json")).unwrap(),
        )
        .unwrap();
        let anns: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("annotations.json")).unwrap())
                .unwrap();
        let mut ious = Vec::new();
        for a in anns.as_array().unwrap() {
            let id = a["frame_id"].as_u64().unwrap();
            let b: BBox = serde_json::from_value(a["bbox"].clone()).unwrap();
            let g = gt["annotations"]
                .as_array()
                .unwrap()
                .iter()
                .find(|g| g["image_id"].as_u64() == Some(id))
                .expect("ground truth of an annotated frame");
            let v: Vec<f64> = g["bbox"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            ious.push(b.iou(&BBox::from_xywh(v[0], v[1], v[2], v[3]).unwrap()));
        }
        let mean = ious.iter().sum::<f64>() / ious.len() as f64;
        eprintln!("{n} annotations over YARP, mean IoU with ground truth {mean:.3}");
        assert!(mean > 0.5, "mean IoU {mean}");
        let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
        assert!(events.lines().count() > 150);
        assert!(out.join("model.json").exists() && out.join("trace.json").exists());
    });
}

/// `run --perceive`: the loop perceives the people in each camera image itself. A recording
/// of a real photo with two people (scikit-image's astronaut and her mirror image), replayed
/// as a camera with no skeletons or faces, comes out with two perceived people per frame.
#[cfg(feature = "perception")]
#[test]
fn run_perceives_the_people_in_the_camera_images() {
    in_netns("run_perceives_the_people_in_the_camera_images", || {
        use socialteach_formats::session::SessionWriter;
        use socialteach_types::{DepthImage, Frame, Intrinsics};
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        let rgb = socialteach_formats::images::read_rgb(
            Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../perception/tests/data/two-people.png"
            )),
            None,
        )
        .unwrap();
        let rec = d.join("rec");
        let mut w =
            SessionWriter::create(&rec, "photo", Some("test"), Intrinsics::default()).unwrap();
        for i in 0..8u64 {
            let depth = DepthImage::from_metres(640, 480, vec![1.5; 640 * 480]).unwrap();
            let f = Frame::new(i, i as f64, rgb.clone(), depth, Intrinsics::default()).unwrap();
            w.add_frame(&f, None).unwrap();
        }
        w.finish().unwrap();
        let y = Yarp::start();
        let ns = "127.0.0.1:10000";
        let out = d.join("run");
        let mut run = start_run(&y, d, &["--idle-stop", "3", "--perceive"]);
        // One frame a second: the loop has time to perceive each.
        let replay = Command::new(BIN)
            .args([
                "replay",
                "--yarp",
                "--name-server",
                ns,
                "--connect",
                "/socialteach",
            ])
            .arg("--session")
            .arg(&rec)
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        assert!(
            replay.status.success(),
            "{}",
            String::from_utf8_lossy(&replay.stderr)
        );
        let t = Instant::now();
        let st = loop {
            if let Some(st) = run.try_wait().unwrap() {
                break st;
            }
            assert!(t.elapsed() < 30 * SEC, "run did not stop");
            std::thread::sleep(Duration::from_millis(100));
        };
        assert!(
            st.success(),
            "{}",
            std::fs::read_to_string(d.join("run.err")).unwrap_or_default()
        );
        let sum: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        eprintln!("{sum}");
        let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
        for l in events.lines().filter(|l| l.contains("bad_input")) {
            eprintln!("{l}");
        }
        let frames = sum["frames"].as_u64().unwrap();
        assert!(frames >= 6, "{sum}");
        assert_eq!(sum["bad_frames"], 0, "{sum}");
        assert_eq!(
            sum["perceived_people"].as_u64().unwrap(),
            2 * frames,
            "{sum}"
        );
        assert!(sum["perceive_ms_median"].as_f64().unwrap() > 0.0, "{sum}");
    });
}
