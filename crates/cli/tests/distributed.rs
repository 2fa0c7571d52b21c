#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The loop spread over three hosts (network namespaces on one bridge, 10.77.0.1-3): yarpserver
//! on host 1, the detection module (`socialteach detect --yarp`) on host 2, `socialteach run
//! --detector` and the replayed session on host 3; C++ `yarp read` on host 1 reads the
//! module's detections from host 2. The same session replayed in lockstep into the loop with
//! its detector in process gives the same annotations, the same model and the same detections.
//! Then the module is killed and restarted on its host while the loop runs: the loop goes on,
//! logs what it missed, and takes the detections again when the module is back.

#[path = "../../yarp/tests/common/mod.rs"]
mod common;

use common::hosts::{bridge, spawn, start_yarpserver, Children, Host};
use common::{in_netns, yarp_build, Tool};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");
const TEST: &str = "the_loop_spread_over_three_hosts_learns_and_detects_as_in_one_process";
const NS: &str = "10.77.0.1:10000";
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

/// `socialteach ARGS` on `host`, with the name server on host 1.
fn ours(host: &Host, args: &[&str]) -> Command {
    let mut c = host.command(Path::new(BIN));
    c.args(args)
        .args(["--yarp", "--name-server", NS])
        .env("RUST_LOG", "warn")
        .env_remove("YARP_IP");
    c
}

/// Starts `run` on host 3 (teacher enrolled from `d/enrol`, output in `out`, `extra` added)
/// and waits until its rpc port is registered.
fn start_run(
    h: &Host,
    lookup: &Host,
    y: (&Path, &Path),
    d: &Path,
    out: &Path,
    extra: &[&str],
    children: &mut Children,
) -> Tool {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let mut c = ours(h, &["run"]);
    c.args(extra)
        .arg("--enrol")
        .arg(d.join("enrol/025_mug"))
        .arg("--out")
        .arg(out)
        .arg("--mutual-gaze")
        .arg(models.join("mutual-gaze.json"))
        .arg("--hand-selection")
        .arg(models.join("hand-selection.json"))
        .args(["--idle-stop", "3"]);
    let err = out.with_extension("err");
    let tool = spawn(c, children, Some(&err));
    wait_registered(lookup, y, "/socialteach/rpc", &err);
    tool
}

/// Waits until `name` is registered (asked from `lookup`); `err` explains a failure.
fn wait_registered(lookup: &Host, (build, conf): (&Path, &Path), name: &str, err: &Path) {
    let t = Instant::now();
    while !lookup
        .name_query(build, conf, name)
        .contains(&format!("registration name {name} "))
    {
        assert!(
            t.elapsed() < 90 * SEC,
            "{name} was not registered: {}",
            std::fs::read_to_string(err).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Replays `session` from host 3 in lockstep with the loop; its summary.
fn replay(h: &Host, session: &Path) -> serde_json::Value {
    let o = ours(h, &["replay", "--connect", "/socialteach", "--lockstep"])
        .arg("--session")
        .arg(session)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Waits (bounded) for a process started with [`spawn`] to end by itself.
fn wait_end(children: &mut Children, pid: u32, what: &str, limit: Duration) {
    let t = Instant::now();
    let c = children.0.iter_mut().find(|c| c.id() == pid).unwrap();
    loop {
        if let Some(st) = c.try_wait().unwrap() {
            assert!(st.success(), "{what} ended with {st}");
            return;
        }
        assert!(t.elapsed() < limit, "{what} did not end");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

/// A detections.jsonl: frame -> its detections.
fn detections(p: &Path) -> BTreeMap<u64, serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["frame"].as_u64().unwrap(), v["detections"].clone())
        })
        .collect()
}

/// The kinds of the events in an events.jsonl, with their details.
fn events(p: &Path) -> Vec<(String, serde_json::Value)> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|v| {
            (
                v["kind"].as_str().unwrap_or("").to_string(),
                v["detail"].clone(),
            )
        })
        .collect()
}

/// Where `a` and `b` first differ (a path such as `model.classes[0].alpha`), leaving out the
/// training times (`train_s`).
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter()
                .filter(|k| k.as_str() != "train_s")
                .find_map(|k| match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => first_difference(p, q, &format!("{at}.{k}")),
                    _ => Some(format!("{at}.{k} (in one only)")),
                })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (p, q))| first_difference(p, q, &format!("{at}[{i}]"))),
        _ if a == b => None,
        _ => Some(format!("{at}: {} vs {}", short(a), short(b))),
    }
}

fn short(v: &serde_json::Value) -> String {
    let t = v.to_string();
    t.chars().take(80).collect()
}

/// Starts the detection module on `h` with its model and output in `dir`.
fn start_module(h: &Host, dir: &Path, children: &mut Children) -> u32 {
    let mut c = ours(h, &["detect"]);
    c.args(["--from", "/replay/rgb:o", "--from-depth", "/replay/depth:o"])
        .arg("--model")
        .arg(dir.join("model.json"))
        .arg("--out")
        .arg(dir);
    std::fs::create_dir_all(dir).unwrap();
    let _tool = spawn(c, children, Some(&dir.join("stderr")));
    children.0.last().unwrap().id()
}

#[test]
fn the_loop_spread_over_three_hosts_learns_and_detects_as_in_one_process() {
    in_netns(TEST, || {
        let build: PathBuf = yarp_build().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        sim("constrained", 150, 2, &d.join("teach"));
        let session = d.join("teach/025_mug");
        bridge();
        let (h1, h2, h3) = (Host::new(1), Host::new(2), Host::new(3));
        let conf = d.join("conf");
        std::fs::create_dir_all(&conf).unwrap();
        let y = (build.as_path(), conf.as_path());
        let mut children = Children::default();
        start_yarpserver(&h1, &h3, &build, &conf, &mut children);

        // One process: the loop with its detector in process, on host 3.
        let single = d.join("single");
        let run = start_run(&h3, &h1, y, d, &single, &[], &mut children);
        let pid = children.0.last().unwrap().id();
        let rs = replay(&h3, &session);
        assert_eq!(rs["frames"], 150, "{rs}");
        assert_eq!(rs["unacknowledged"], 0, "{rs}");
        wait_end(&mut children, pid, "the single-process run", 60 * SEC);
        drop(run);

        // Three hosts: the detection module on host 2, the loop using it on host 3.
        let module = d.join("module");
        let module_pid = start_module(&h2, &module, &mut children);
        wait_registered(&h3, y, "/socialteach/detection/rpc", &module.join("stderr"));
        let query = h1.name_query(&build, &conf, "/socialteach/detection/detections:o");
        assert!(query.contains(&format!("ip {} ", h2.ip)), "{query}");
        let mut read = h1.yarp(&build, &conf, "yarp");
        read.args(["read", "/cpp/dets", "/socialteach/detection/detections:o"]);
        let cpp = spawn(read, &mut children, None);
        let dist = d.join("distributed");
        let run = start_run(
            &h3,
            &h1,
            y,
            d,
            &dist,
            &["--detector", "/socialteach/detection"],
            &mut children,
        );
        let pid = children.0.last().unwrap().id();
        let query = h1.name_query(&build, &conf, "/socialteach/state:o");
        assert!(query.contains(&format!("ip {} ", h3.ip)), "{query}");
        let rd = replay(&h3, &session);
        assert_eq!(rd["unacknowledged"], 0, "{rd}");
        assert_eq!(rd["heard"], rs["heard"], "the robot said something else");
        wait_end(&mut children, pid, "the distributed run", 60 * SEC);
        drop(run);
        let line = cpp
            .line_where(10 * SEC, |l| l.contains("025_mug"))
            .expect("C++ yarp read on host 1 got no detection from host 2");
        assert!(line.starts_with("(("), "{line}");

        // The same annotations, the same model, the same detections.
        let (a1, a2) = (
            json(&single.join("annotations.json")),
            json(&dist.join("annotations.json")),
        );
        // README and docs/yarp.md: the same 60 annotations (one of slack).
        let n = a1.as_array().unwrap().len();
        assert!(
            (59..=61).contains(&n),
            "{n} annotations, where the docs say 60"
        );
        assert_eq!(a1, a2, "the annotations differ");
        let (s1, s2) = (
            json(&single.join("summary.json")),
            json(&dist.join("summary.json")),
        );
        assert_eq!(s1["frames"], 150, "{s1}");
        assert_eq!(s2["frames"], 150, "{s2}");
        assert_eq!(s2["labels"], serde_json::json!(["025_mug"]), "{s2}");
        let failed: Vec<_> = events(&dist.join("events.jsonl"))
            .into_iter()
            .filter(|e| e.0 == "detector_failed")
            .collect();
        assert!(failed.is_empty(), "{failed:?}");
        // The same model, but for how long its training took.
        let m1 = json(&single.join("model.json"));
        let m2 = json(&module.join("model.json"));
        assert_eq!(
            first_difference(&m1, &m2, "model"),
            None,
            "the module's model differs from the loop's own"
        );
        let d1 = detections(&single.join("detections.jsonl"));
        let d2 = detections(&dist.join("detections.jsonl"));
        let dm = detections(&module.join("detections.jsonl"));
        // The loop passed on what the module sent (all of it but what came after its last
        // frame), and the module detected as the loop's own detector did.
        for (frame, dets) in &d2 {
            assert_eq!(
                dm.get(frame),
                Some(dets),
                "frame {frame}: passed on changed"
            );
        }
        assert!(
            d2.len() + 3 >= dm.len(),
            "{} of {} passed on",
            d2.len(),
            dm.len()
        );
        // docs/yarp.md: 31 to 45 of the loop's 50 (the module skips the images that come while
        // it is busy, so the count follows the machine's load).
        assert!(
            dm.len() >= 30,
            "only {} frames detected by the module, where the docs say 31 to 45",
            dm.len()
        );
        // The loop's own detector skips the frames it collects; the module, which does not
        // know the loop's state, detects the newest image once trained: the frame whose
        // collection ended the teaching is detected by the module only.
        let annotated: std::collections::BTreeSet<u64> = a1
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a["frame_id"].as_u64().unwrap())
            .collect();
        let mut module_only = 0;
        for (frame, dets) in &dm {
            match d1.get(frame) {
                Some(d) => assert_eq!(
                    d, dets,
                    "frame {frame}: the module's detections differ from the loop's own"
                ),
                None => {
                    assert!(
                        annotated.contains(frame),
                        "frame {frame}: detected by the module only, and not a collected frame"
                    );
                    module_only += 1;
                }
            }
        }
        assert!(
            module_only <= 1,
            "{module_only} collected frames detected by the module"
        );
        eprintln!(
            "{n} annotations identical; model identical; {} frames detected in process, {} by the module on host 2, identical on the {} both detected",
            d1.len(),
            dm.len(),
            dm.len() - module_only
        );

        // The module killed and restarted on its host while the loop runs.
        let again = d.join("again");
        let run = start_run(
            &h3,
            &h1,
            y,
            d,
            &again,
            &["--detector", "/socialteach/detection"],
            &mut children,
        );
        let pid = children.0.last().unwrap().id();
        let h3_replay = std::thread::scope(|s| {
            let r = s.spawn(|| replay(&h3, &session));
            // Detections flow (the module knows the mug from its model file) ...
            let t = Instant::now();
            while detections(&again.join("detections.jsonl")).is_empty() {
                assert!(t.elapsed() < 60 * SEC, "no detection reached the loop");
                std::thread::sleep(Duration::from_millis(100));
            }
            // ... until the module dies.
            let m = children
                .0
                .iter_mut()
                .find(|c| c.id() == module_pid)
                .unwrap();
            m.kill().unwrap();
            m.wait().unwrap();
            let lost = |kind: &str| {
                events(&again.join("events.jsonl"))
                    .iter()
                    .any(|e| e.0 == kind)
            };
            let t = Instant::now();
            while !lost("module_lost") {
                assert!(
                    t.elapsed() < 60 * SEC,
                    "the loop did not notice the module gone"
                );
                std::thread::sleep(Duration::from_millis(100));
            }
            start_module(&h2, &module, &mut children);
            let t = Instant::now();
            while !lost("module_back") {
                assert!(
                    t.elapsed() < 60 * SEC,
                    "the loop did not take the module back"
                );
                std::thread::sleep(Duration::from_millis(100));
            }
            r.join().unwrap()
        });
        assert_eq!(
            h3_replay["unacknowledged"], 0,
            "the loop blocked: {h3_replay}"
        );
        wait_end(&mut children, pid, "the run across the restart", 60 * SEC);
        drop(run);
        let ev = events(&again.join("events.jsonl"));
        let back = ev.iter().find(|e| e.0 == "module_back").unwrap();
        let missed = back.1["missed_frames"].as_u64().unwrap();
        let sum = json(&again.join("summary.json"));
        assert_eq!(sum["frames"], 150, "{sum}");
        let after = detections(&again.join("detections.jsonl"));
        // The restarted module detects the mug again (from its model file, then retrained by
        // this run's loop, which teaches the mug again on top of it: not the first run's model,
        // so its boxes and scores are not the first run's): after the restart, the best box of
        // each frame it detected lies on the session's truth.
        let back_frame = std::fs::read_to_string(again.join("events.jsonl"))
            .unwrap()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|v| v["kind"] == "module_back")
            .and_then(|v| v["frame"].as_u64())
            .unwrap();
        let gt = json(&session.join("ground_truth.json"));
        let truth: BTreeMap<u64, [f64; 4]> = gt["annotations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                let b: Vec<f64> = (0..4).map(|i| a["bbox"][i].as_f64().unwrap()).collect();
                (
                    a["image_id"].as_u64().unwrap(),
                    [b[0], b[1], b[0] + b[2], b[1] + b[3]],
                )
            })
            .collect();
        let iou = |p: [f64; 4], q: [f64; 4]| {
            let inter = (p[2].min(q[2]) - p[0].max(q[0])).max(0.0)
                * (p[3].min(q[3]) - p[1].max(q[1])).max(0.0);
            let area = |r: [f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
            inter / (area(p) + area(q) - inter)
        };
        // Each frame's best box: its label and its IoU with the truth.
        let best_boxes = |dets: &mut dyn Iterator<Item = (&u64, &serde_json::Value)>| {
            let mut got = Vec::new();
            for (frame, dets) in dets {
                let (Some(t), Some(best)) = (
                    truth.get(frame),
                    dets.as_array().unwrap().iter().max_by(|a, b| {
                        a["score"]
                            .as_f64()
                            .unwrap()
                            .total_cmp(&b["score"].as_f64().unwrap())
                    }),
                ) else {
                    continue;
                };
                let b: [f64; 4] = std::array::from_fn(|i| best["bbox"][i].as_f64().unwrap());
                got.push((*frame, best["label"].clone(), iou(b, *t)));
            }
            got
        };
        let on_the_truth =
            |boxes: &[(u64, serde_json::Value, f64)]| boxes.iter().filter(|b| b.2 >= 0.5).count();
        let in_process = best_boxes(&mut d1.iter());
        // docs/yarp.md: the restart's figure beside the in-process detector's.
        eprintln!(
            "in process: best box on the truth on {} of {}",
            on_the_truth(&in_process),
            in_process.len()
        );
        eprintln!("missed while the module was away: {missed}");
        // docs/yarp.md: 3 to 21 frames missed while the module was away (a restart takes a
        // few seconds of frames, more on a loaded machine).
        assert!((1..=25).contains(&missed), "{missed} missed: {back:?}");
        let restarted = best_boxes(&mut after.iter().filter(|(f, _)| **f >= back_frame));
        for (frame, label, _) in &restarted {
            assert_eq!(label, "025_mug", "frame {frame}");
        }
        let (compared, on_truth) = (restarted.len(), on_the_truth(&restarted));
        assert!(
            compared >= 5,
            "{compared} frames detected after the restart"
        );
        // docs/yarp.md: 71 to 76 % in three runs (the in-process detector of the first run: 94 %
        // of its frames); two thirds held.
        assert!(
            on_truth * 3 >= compared * 2,
            "after the restart, {on_truth} of {compared} best boxes on the truth: {:.2?}",
            restarted.iter().map(|b| (b.0, b.2)).collect::<Vec<_>>()
        );
        eprintln!(
            "module killed and restarted: the loop stepped all 150 frames, missed detections on {missed}, got {} frames' detections in all, after the restart the best box on the truth (IoU >= 0.5) on {on_truth} of {compared}; failed requests: {}",
            after.len(),
            ev.iter().filter(|e| e.0 == "detector_failed").count()
        );
    });
}

/// Eight frames of a real photo with two people (scikit-image's astronaut and her mirror
/// image, as in the `run --perceive` test), flat depth at 1.5 m: a camera recording, no
/// skeletons.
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

/// The per-frame social cues of an events.jsonl: frame -> (teacher, eye contact, hand).
fn cues(p: &Path) -> BTreeMap<u64, serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["kind"] == "cues")
        .map(|v| (v["frame"].as_u64().unwrap(), v["detail"].clone()))
        .collect()
}

/// Perception on host 2 (`perceive --yarp`), the loop on host 3 (`run --perception`), the
/// name server on host 1: the loop's people, frame by frame, are those of `run --perceive` on
/// the same recording in one process.
#[cfg(feature = "perception")]
#[test]
fn perception_on_another_host_feeds_the_loop_as_run_perceive_does() {
    const NAME: &str = "perception_on_another_host_feeds_the_loop_as_run_perceive_does";
    in_netns(NAME, || {
        let build: PathBuf = yarp_build().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        sim("constrained", 400, 1, &d.join("enrol"));
        let rec = two_people_session(d);
        bridge();
        let (h1, h2, h3) = (Host::new(1), Host::new(2), Host::new(3));
        let conf = d.join("conf");
        std::fs::create_dir_all(&conf).unwrap();
        let y = (build.as_path(), conf.as_path());
        let mut children = Children::default();
        start_yarpserver(&h1, &h3, &build, &conf, &mut children);

        // One process: run --perceive on host 3.
        let single = d.join("single");
        let run = start_run(
            &h3,
            &h1,
            y,
            d,
            &single,
            &["--perceive", "--tiles", "1"],
            &mut children,
        );
        let pid = children.0.last().unwrap().id();
        let rs = replay(&h3, &rec);
        assert_eq!(rs["unacknowledged"], 0, "{rs}");
        wait_end(&mut children, pid, "run --perceive", 60 * SEC);
        drop(run);

        // Perception on host 2.
        let mut c = ours(&h2, &["perceive"]);
        c.args(["--from", "/replay/rgb:o", "--tiles", "1"]);
        let err = d.join("perceive.err");
        let _module = spawn(c, &mut children, Some(&err));
        wait_registered(&h3, y, "/socialteach/perception/faces:o", &err);
        let query = h1.name_query(&build, &conf, "/socialteach/perception/target:o");
        assert!(query.contains(&format!("ip {} ", h2.ip)), "{query}");
        let dist = d.join("distributed");
        let run = start_run(
            &h3,
            &h1,
            y,
            d,
            &dist,
            // Perception takes 0.3-0.9 s an image here, the programs sharing two cores.
            &[
                "--perception",
                "/socialteach/perception",
                "--pairing-wait",
                "5",
            ],
            &mut children,
        );
        let pid = children.0.last().unwrap().id();
        let rd = replay(&h3, &rec);
        assert_eq!(rd["unacknowledged"], 0, "{rd}");
        wait_end(&mut children, pid, "run --perception", 60 * SEC);
        drop(run);

        let (s1, s2) = (
            json(&single.join("summary.json")),
            json(&dist.join("summary.json")),
        );
        assert_eq!(s1["frames"], 8, "{s1}");
        assert_eq!(s1["perceived_people"], 16, "{s1}");
        // The module may miss the first image while it subscribes to the replay: that frame
        // is stepped with nobody (no skeleton had come yet, so none is waited for).
        let frames = s2["frames"].as_u64().unwrap();
        assert_eq!(frames + s2["unpaired_frames"].as_u64().unwrap(), 8, "{s2}");
        assert!(s2["port_people"].as_u64().unwrap() >= 14, "{s2}");
        // Frame by frame the same people and the same cues, from the first frame the module
        // perceived (it may miss the first images while it subscribes to the replay; those
        // are stepped with nobody, no skeleton having come yet).
        let (c1, c2) = (
            cues(&single.join("events.jsonl")),
            cues(&dist.join("events.jsonl")),
        );
        let first = c2
            .iter()
            .find(|(_, c)| c["people"] != 0)
            .map(|(f, _)| *f)
            .expect("no frame with people from the module");
        assert!(
            first <= 2,
            "the module's people came from frame {first} only"
        );
        let mut same = 0;
        for (frame, c) in c2.range(first..) {
            assert_eq!(c["people"], 2, "frame {frame}: {c}");
            assert_eq!(c1.get(frame), Some(c), "frame {frame}: other cues");
            same += 1;
        }
        assert!(same >= 6, "{same} frames compared");
        eprintln!("perception on host 2: {same} frames with the same cues as run --perceive; {s2}");
    });
}
