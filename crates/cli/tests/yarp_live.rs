#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The whole loop over YARP: `socialteach replay` plays a simulated session as camera,
//! yarpOpenPose and face embedder into `socialteach run`, which engages, hears the command,
//! collects annotations, trains and publishes detections, read by C++ `yarp read` and driven by
//! C++ `yarp rpc`. A real yarpserver, in a network namespace of the test's own.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

#[path = "../../yarp/tests/common/mod.rs"]
mod common;

use common::{in_netns, Yarp};
use socialteach_types::BBox;
use std::path::{Path, PathBuf};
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

/// Sends `cmd` to `/socialteach/rpc` with C++ `yarp rpc`; the reply's `Response:` line.
fn rpc(y: &Yarp, cmd: &str) -> String {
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
        assert_eq!(
            rpc(&y, "status"),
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
        let status = rpc(&y, "status");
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
        // A frame skipped as bad input says why in the event log.
        let bad: Vec<String> = std::fs::read_to_string(out.join("events.jsonl"))
            .unwrap()
            .lines()
            .filter(|l| l.contains("\"bad_input\""))
            .map(String::from)
            .collect();
        assert!(bad.is_empty(), "{bad:?}");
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
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        let rec = two_people_session(d);
        let y = Yarp::start();
        let ns = "127.0.0.1:10000";
        let out = d.join("run");
        // The whole image only: this test is about the loop perceiving, not about distance.
        let mut run = start_run(&y, d, &["--idle-stop", "3", "--perceive", "--tiles", "1"]);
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
        wait_exit(&mut run, &d.join("run.err"), 30 * SEC);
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

/// Eight frames of the two-people photo, one a second, flat depth at 1.5 m, no skeletons or
/// faces: what a camera gives.
#[cfg(feature = "perception")]
fn two_people_session(d: &Path) -> PathBuf {
    use socialteach_formats::session::SessionWriter;
    use socialteach_types::{DepthImage, Frame, Intrinsics};
    let rgb = socialteach_formats::images::read_rgb(
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../perception/tests/data/two-people.png"
        )),
        None,
    )
    .unwrap();
    let rec = d.join("rec");
    let mut w = SessionWriter::create(&rec, "photo", Some("test"), Intrinsics::default()).unwrap();
    for i in 0..8u64 {
        let depth = DepthImage::from_metres(640, 480, vec![1.5; 640 * 480]).unwrap();
        let f = Frame::new(i, i as f64, rgb.clone(), depth, Intrinsics::default()).unwrap();
        w.add_frame(&f, None).unwrap();
    }
    w.finish().unwrap();
    rec
}

/// A recording of real photos: each frame one of `photos` (from the perception test data),
/// scaled to 55-95 % of the frame's height, mirrored every other frame and placed at a
/// position that moves from frame to frame on a grey background (so no two frames are the
/// same image), flat depth at 1.2 m, `fps` frames per second.
#[cfg(feature = "perception")]
fn photo_session(dir: &Path, photos: &[(&str, usize)], fps: f64) {
    use socialteach_formats::session::SessionWriter;
    use socialteach_types::{DepthImage, Frame, Intrinsics, Rgb8Image};
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../perception/tests/data");
    let mut w = SessionWriter::create(dir, "person", Some("test"), Intrinsics::default()).unwrap();
    let mut i = 0u64;
    for (name, n) in photos {
        let photo = image::open(data.join(name)).unwrap().into_rgb8();
        for k in 0..*n {
            // A deterministic walk over scales and positions.
            let s = 0.55 + 0.4 * ((k * 37 % 101) as f64 / 100.0);
            let h = (480.0 * s) as u32;
            let wd = (f64::from(photo.width()) * f64::from(h) / f64::from(photo.height())) as u32;
            let mut p =
                image::imageops::resize(&photo, wd, h, image::imageops::FilterType::Triangle);
            if k % 2 == 1 {
                image::imageops::flip_horizontal_in_place(&mut p);
            }
            let mut canvas = image::RgbImage::from_pixel(640, 480, image::Rgb([120, 120, 120]));
            let x = ((640 - wd.min(640)) as usize * (k * 53 % 97) / 96) as i64;
            let y = ((480 - h) as usize * (k * 29 % 89) / 88) as i64;
            image::imageops::overlay(&mut canvas, &p, x, y);
            let rgb = Rgb8Image::from_raw(640, 480, canvas.into_raw()).unwrap();
            let depth = DepthImage::from_metres(640, 480, vec![1.2; 640 * 480]).unwrap();
            let f = Frame::new(i, i as f64 / fps, rgb, depth, Intrinsics::default()).unwrap();
            w.add_frame(&f, None).unwrap();
            i += 1;
        }
    }
    w.finish().unwrap();
}

/// The perceived session `src` played `n` frames long into `out`: frame `i` is `src`'s frame
/// `i % len` with its skeletons and face embeddings (a still camera sees near-identical frames
/// many times over; perceiving each copy again would cost the test minutes).
#[cfg(feature = "perception")]
fn cycle(src: &Path, n: usize, fps: f64, out: &Path) {
    use socialteach_formats::session::{Session, SessionWriter};
    use socialteach_types::Frame;
    let s = Session::open(src).unwrap();
    let by = s.faces_embedder(0).unwrap().unwrap();
    let mut w = SessionWriter::create(out, "person", Some("test"), s.manifest.intrinsics).unwrap();
    for i in 0..n {
        let k = i % s.len();
        let f = s.read_frame(k).unwrap();
        let f = Frame::new(i as u64, i as f64 / fps, f.rgb, f.depth, f.intrinsics).unwrap();
        w.add_frame(&f, Some(&s.read_skeletons(k).unwrap()))
            .unwrap();
        w.set_faces_by(&s.read_faces(k).unwrap().unwrap(), Some(&by))
            .unwrap();
    }
    w.finish().unwrap();
}

/// The people of `rec` perceived into `out` (skeletons, face-70 with pupils, dlib embeddings).
#[cfg(feature = "perception")]
fn perceive(rec: &Path, out: &Path) {
    let o = Command::new(BIN)
        .args(["perceive", "--session"])
        .arg(rec)
        .arg("--out")
        .arg(out)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Starts `socialteach run` with no enrolled teacher, the teachers file `teachers` and the
/// gaze ray, output in `out`; waits for its rpc port.
#[cfg(feature = "perception")]
fn start_run_without_teacher(
    y: &Yarp,
    teachers: &Path,
    out: &Path,
    err: &Path,
) -> std::process::Child {
    let mut run = Command::new(BIN)
        .args(["run", "--yarp", "--name-server", "127.0.0.1:10000"])
        .args(["--idle-stop", "3", "--eye-contact", "ray"])
        .arg("--teachers")
        .arg(teachers)
        .arg("--out")
        .arg(out)
        .env("RUST_LOG", "error")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(err).unwrap())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !y.wait_name("/socialteach/rpc", Duration::from_millis(200)) {
        if run.try_wait().unwrap().is_some() || t.elapsed() > 60 * SEC {
            panic!(
                "run did not open its ports: {}",
                std::fs::read_to_string(err).unwrap_or_default()
            );
        }
    }
    run
}

#[cfg(feature = "perception")]
fn replay(session: &Path) -> serde_json::Value {
    let o = Command::new(BIN)
        .args(["replay", "--yarp", "--name-server", "127.0.0.1:10000"])
        .args(["--connect", "/socialteach", "--say", "", "--lockstep"])
        .arg("--session")
        .arg(session)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Waits at most `limit` for `run` to exit, and checks that it succeeded (its stderr in `err`).
#[cfg(feature = "perception")]
fn wait_exit(run: &mut std::process::Child, err: &Path, limit: Duration) {
    let t = Instant::now();
    let st = loop {
        if let Some(st) = run.try_wait().unwrap() {
            break st;
        }
        assert!(t.elapsed() < limit, "run did not stop");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        st.success(),
        "{}",
        std::fs::read_to_string(err).unwrap_or_default()
    );
}

/// Enrolment on line from real faces (paper Sec. III B): `run` starts knowing no one; rpc
/// `enrol barack` while a recording of two real photos of one man (Barack Obama, 64 frames
/// jittered in scale, position and mirror image, perceived by our perception, played 420
/// frames long in lockstep, so that no frame is dropped and the faces collected are the same
/// on any machine) plays makes it collect his faces,
/// train after 300 (one batch) and say that it knows him; the teachers file keeps him. A second `run`
/// started from that file recognises him in a third photo it never saw (obama2.jpg) and does
/// not take another man (Joe Biden) for him.
#[cfg(feature = "perception")]
#[test]
fn a_teacher_enrolled_on_line_from_real_faces_is_recognised_after_a_restart() {
    in_netns(
        "a_teacher_enrolled_on_line_from_real_faces_is_recognised_after_a_restart",
        || {
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            photo_session(
                &d.join("enrol-rec"),
                &[("obama.jpg", 32), ("obama3.jpg", 32)],
                15.0,
            );
            photo_session(
                &d.join("test-rec"),
                &[("obama2.jpg", 12), ("biden.jpg", 12)],
                15.0,
            );
            perceive(&d.join("enrol-rec"), &d.join("enrol-64"));
            cycle(&d.join("enrol-64"), 420, 20.0, &d.join("enrol"));
            perceive(&d.join("test-rec"), &d.join("test"));
            let y = Yarp::start();
            let teachers = d.join("teachers.json");
            let err = d.join("run.err");
            let mut run = start_run_without_teacher(&y, &teachers, &d.join("run"), &err);
            assert_eq!(rpc(&y, "teachers"), "Response: [ok]");
            assert_eq!(rpc(&y, "enrol barack"), "Response: [ok] barack");
            let rsum = replay(&d.join("enrol"));
            let known = rpc(&y, "teachers");
            wait_exit(&mut run, &err, 60 * SEC);
            let sum: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(d.join("run/summary.json")).unwrap())
                    .unwrap();
            let trace = std::fs::read_to_string(d.join("run/trace.json")).unwrap();
            let heard: Vec<&str> = rsum["heard"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|v| v.as_str())
                .collect();
            assert!(
                heard.contains(&"Nice to meet you, barack. Now I know you."),
                "{heard:?}\n{sum}\n{trace}"
            );
            assert_eq!(known, "Response: [ok] barack");
            assert_eq!(sum["teachers"], serde_json::json!(["barack"]), "{sum}");
            let events = std::fs::read_to_string(d.join("run/events.jsonl")).unwrap();
            let round = events
                .lines()
                .find(|l| l.contains("\"enrol_round\""))
                .expect("an enrolment round");
            eprintln!("{round}");
            assert!(events.contains("\"teachers_saved\""));
            let file: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&teachers).unwrap()).unwrap();
            assert_eq!(file["embedder"], "dlib-resnet/face-api-1.7.15");
            assert_eq!(file["teachers"][0]["name"], "barack");
            assert_eq!(file["teachers"][0]["faces"].as_array().unwrap().len(), 300);

            // A restart: the teacher comes from the file.
            let err2 = d.join("run2.err");
            let mut run2 = start_run_without_teacher(&y, &teachers, &d.join("run2"), &err2);
            assert_eq!(rpc(&y, "teachers"), "Response: [ok] barack");
            replay(&d.join("test"));
            wait_exit(&mut run2, &err2, 60 * SEC);
            let events = std::fs::read_to_string(d.join("run2/events.jsonl")).unwrap();
            let (mut obama, mut obama_seen, mut biden, mut biden_seen) = (0, 0, 0, 0);
            for l in events.lines() {
                let e: serde_json::Value = serde_json::from_str(l).unwrap();
                if e["kind"] != "cues" {
                    continue;
                }
                let found = !e["detail"]["teacher"].is_null();
                if e["frame"].as_u64().unwrap() < 12 {
                    obama += 1;
                    obama_seen += usize::from(found);
                } else {
                    biden += 1;
                    biden_seen += usize::from(found);
                }
            }
            eprintln!(
                "recognised in {obama_seen}/{obama} frames of obama2.jpg, {biden_seen}/{biden} of biden.jpg"
            );
            assert!(obama >= 8 && biden >= 8, "{obama} {biden}");
            assert!(obama_seen * 10 >= obama * 8, "{obama_seen}/{obama}");
            // Biden is never taken for him by his face; tracking may carry the teacher over
            // for the first frames after the cut.
            let first_biden: Vec<bool> = events
                .lines()
                .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
                .filter(|e| e["kind"] == "cues" && e["frame"].as_u64().unwrap() >= 12)
                .map(|e| e["detail"]["teacher"]["found"] == "face")
                .collect();
            assert!(first_biden.iter().all(|f| !f), "{first_biden:?}");
        },
    );
}

/// The robot hears its teacher: a microphone on the robot (YARP's own AudioRecorderWrapper
/// over audioFromFileDevice, which plays a WAV file as a microphone, in a loop) streams
/// "this is the mug" as 44.1 kHz Sound in 50 ms chunks; `run --from
/// audio=/microphone/audio:o` hears it, and with the simulated teacher in eye contact (the
/// replay says nothing) the loop collects and learns the mug. Prints the latency from the end
/// of the voice to the reading in the loop.
#[test]
fn run_hears_the_command_from_a_yarp_microphone() {
    if socialteach_speech::audio_support().is_err() || !tool_works("espeak-ng") {
        assert!(
            std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_none(),
            "pocketsphinx or espeak-ng is missing, and SOCIALTEACH_REQUIRE_SPEECH is set"
        );
        eprintln!("skipping: pocketsphinx or espeak-ng is missing");
        return;
    }
    in_netns("run_hears_the_command_from_a_yarp_microphone", || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        sim("constrained", 150, 2, &d.join("teach"));
        // The words, then 4 s of silence: the file plays again every 5.2 s or so. Mono at
        // 44.1 kHz (resampled here): YARP 3.5's audioFromFileDevice plays a stereo file at
        // half speed (it steps one sample, not one frame, through the interleaved data).
        let wav = d.join("said.wav");
        let st = Command::new("espeak-ng")
            .args(["-v", "en-us", "-w"])
            .arg(d.join("raw.wav"))
            .arg("this is the mug")
            .status()
            .unwrap();
        assert!(st.success());
        let st = Command::new("sox")
            .arg(d.join("raw.wav"))
            .args(["-r", "44100", "-c", "1", "-b", "16"])
            .arg(&wav)
            .args(["pad", "0", "4"])
            .status()
            .unwrap();
        assert!(st.success());
        // The device's channels and rate are its AUDIO_BASE group's (a configuration file).
        let ini = d.join("mic.ini");
        std::fs::write(
            &ini,
            format!(
                "device AudioRecorderWrapper\nsubdevice audioFromFileDevice\nfile_name {}\n\
                 name /microphone\nstart\nmin_samples_over_network 2205\n\
                 max_samples_over_network 2205\n[AUDIO_BASE]\nchannels 1\nrate 44100\n",
                wav.display()
            ),
        )
        .unwrap();
        let mut y = Yarp::start();
        let ns = "127.0.0.1:10000";
        let _mic = y.spawn("yarpdev", &["--from", ini.to_str().unwrap()]);
        assert!(
            y.wait_name("/microphone/audio:o", 20 * SEC),
            "the microphone did not start"
        );
        let out = d.join("run");
        let mut run = start_run(
            &y,
            d,
            &["--idle-stop", "2", "--from", "audio=/microphone/audio:o"],
        );
        let replay = Command::new(BIN)
            .args(["replay", "--yarp", "--name-server", ns])
            .args(["--connect", "/socialteach", "--rate", "1", "--say", ""])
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
        wait_exit(&mut run, &d.join("run.err"), 30 * SEC);
        let sum: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
        let heard: Vec<serde_json::Value> = events
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|e| e["kind"] == "heard")
            .map(|e| e["detail"].clone())
            .collect();
        for h in &heard {
            eprintln!(
                "heard {:?} margin {} decode {:.0} ms latency {:.0} ms",
                h["text"], h["margin"], h["decode_ms"], h["latency_ms"]
            );
        }
        // Every whole utterance is the command (one cut by the robot's own speech, or by the
        // run's end, may not be); the first ones at least.
        let right = heard
            .iter()
            .filter(|h| h["text"] == "this is the mug" && h["command"]["label"] == "025_mug")
            .count();
        assert!(right >= 2 && right + 1 >= heard.len(), "{heard:#?}");
        assert!(
            events.contains("\"utterance_start\"") && events.contains("\"utterance_end\""),
            "no utterance events"
        );
        assert!(
            !events.contains("\"audio_error\""),
            "audio errors in the log"
        );
        assert_eq!(sum["audio_lost"], 0, "{sum}");
        // What it heard made the robot collect the mug.
        assert!(
            events.contains("\"action\":\"collect\",\"hand\":\"left\",\"label\":\"025_mug\""),
            "no collection"
        );
        assert_eq!(sum["labels"][0], "025_mug", "{sum}");
        assert!(sum["annotations"].as_u64().unwrap() >= 20, "{sum}");
        let mut lat: Vec<f64> = sum["heard_latency_ms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        lat.sort_by(f64::total_cmp);
        eprintln!(
            "{} utterances heard over YARP; latency from the voice's end to the loop: median {:.0} ms, max {:.0} ms",
            lat.len(),
            lat[lat.len() / 2],
            lat[lat.len() - 1]
        );
    });
}

fn tool_works(name: &str) -> bool {
    Command::new(name)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A lockstep replay whose loop goes away (here `run --max-frames 5` ends after five frames)
/// stops at the first frame not reported done, naming the loop's input, instead of waiting
/// out every frame left.
#[test]
fn a_lockstep_replay_stops_when_the_loop_goes_away() {
    in_netns("a_lockstep_replay_stops_when_the_loop_goes_away", || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        sim("constrained", 40, 2, &d.join("teach"));
        let y = Yarp::start();
        let mut run = start_run(&y, d, &["--max-frames", "5"]);
        let t = Instant::now();
        let replay = Command::new(BIN)
            .args(["replay", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args(["--connect", "/socialteach", "--lockstep", "3"])
            .arg("--session")
            .arg(d.join("teach/025_mug"))
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        let took = t.elapsed();
        wait_exit(&mut run, &d.join("run.err"), 30 * SEC);
        let err = String::from_utf8_lossy(&replay.stderr);
        assert!(!replay.status.success(), "{err}");
        assert!(
            err.contains(
                "the live loop went away: /socialteach/rgb:i is no longer connected after frame"
            ),
            "{err}"
        );
        // One wait of 3 s, not 35.
        assert!(took < 20 * SEC, "{took:?}");
    });
}
