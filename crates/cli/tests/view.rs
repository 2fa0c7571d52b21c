#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `run --view` watched in a real browser: Debian's Chromium, headless, driven by Selenium
//! through chromedriver, while a simulated session is replayed in lockstep over a real
//! yarpserver into the loop. The page shows the states in order, draws the teacher's and the
//! collected box where they are (pixels sampled from its screenshot), and its numbers are those
//! of the loop's own logs. In a network namespace of the test's own.

#[path = "../../yarp/tests/common/mod.rs"]
mod common;

use common::{in_netns, Yarp};
use std::io::BufRead;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");
const SEC: Duration = Duration::from_secs(1);

/// Whether Chromium, chromedriver and Selenium are here; with `SOCIALTEACH_REQUIRE_PYTHON=1`,
/// as in CI, their absence is a failure.
fn have_browser() -> bool {
    let ok = Path::new("/usr/bin/chromium").exists()
        && Path::new("/usr/bin/chromedriver").exists()
        && Command::new("python3")
            .args(["-c", "import selenium, PIL"])
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("SOCIALTEACH_REQUIRE_PYTHON").is_none(),
            "chromium, chromium-driver (apt) and selenium (pip) are needed"
        );
        eprintln!("skipping: no chromium, chromedriver or selenium");
    }
    ok
}

fn ok(args: &[&str]) {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "socialteach {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `GET /state.json` of the view at `addr`, when it answers with a snapshot.
fn state_json(addr: &str) -> Option<serde_json::Value> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    s.write_all(b"GET /state.json HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .ok()?;
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let text = String::from_utf8_lossy(&out).into_owned();
    serde_json::from_str(text.split("\r\n\r\n").nth(1)?).ok()
}

fn iou(a: &[f64], b: &[f64]) -> f64 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let i = ix * iy;
    i / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - i)
}

#[test]
fn the_live_view_in_chromium_shows_what_the_loop_decides() {
    const NAME: &str = "the_live_view_in_chromium_shows_what_the_loop_decides";
    if std::env::var_os("SOCIALTEACH_IN_NETNS").is_none() && !have_browser() {
        return;
    }
    in_netns(NAME, || {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = |s: &str| d.join(s).display().to_string();
        let sim = |frames: &str, seed: &str, out: &str| {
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
                &p(out),
            ])
        };
        sim("400", "1", "enrol");
        sim("150", "2", "teach");
        let y = Yarp::start();
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        let mut run = Command::new(BIN)
            .args(["run", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args(["--view", "--idle-stop", "4", "--out", &p("run")])
            .arg("--enrol")
            .arg(d.join("enrol/025_mug"))
            .arg("--mutual-gaze")
            .arg(models.join("mutual-gaze.json"))
            .arg("--hand-selection")
            .arg(models.join("hand-selection.json"))
            .env("RUST_LOG", "error")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The address it prints.
        let mut err = std::io::BufReader::new(run.stderr.take().unwrap());
        let t = Instant::now();
        let url = loop {
            let mut line = String::new();
            assert!(err.read_line(&mut line).unwrap() > 0, "run ended: no view");
            if let Some(rest) = line.split("view at ").nth(1) {
                break rest.split_whitespace().next().unwrap().to_string();
            }
            assert!(t.elapsed() < 60 * SEC, "no view address");
        };
        assert!(url.starts_with("http://127.0.0.1:"), "{url}");
        std::thread::spawn(move || for _ in err.lines() {});
        while !y.wait_name("/socialteach/rpc", Duration::from_millis(200)) {
            assert!(t.elapsed() < 60 * SEC, "run did not open its ports");
        }
        let mut browser = Command::new("python3")
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../view/tests/browser.py"
            ))
            .args([&url, &p("seen.json"), &p("shots")])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut bout = std::io::BufReader::new(browser.stdout.take().unwrap());
        let mut line = String::new();
        bout.read_line(&mut line).unwrap();
        assert_eq!(line.trim(), "ready", "the browser did not load the page");
        // The replay shown on a view of its own too (`replay --view`; the test's own network
        // namespace, so a fixed port): polled while it plays, what it shows is the frames it
        // sends and, in lockstep, the states the loop reported for them.
        const REPLAY_VIEW: &str = "127.0.0.1:18094";
        let replay = Command::new(BIN)
            .args(["replay", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args([
                "--connect",
                "/socialteach",
                "--lockstep",
                "--session",
                &p("teach/025_mug"),
                "--view",
                REPLAY_VIEW,
            ])
            .env("RUST_LOG", "error")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut replay_shown: Vec<(String, String)> = Vec::new();
        let mut replay = replay;
        while replay.try_wait().unwrap().is_none() {
            if let Some(v) = state_json(REPLAY_VIEW) {
                let seen = (
                    v["state"].as_str().unwrap_or_default().to_string(),
                    v["title"].as_str().unwrap_or_default().to_string(),
                );
                if replay_shown.last() != Some(&seen) {
                    replay_shown.push(seen);
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let o = replay.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(&format!("view at http://{REPLAY_VIEW}/")),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let replay_states: Vec<&str> = replay_shown.iter().map(|s| s.0.as_str()).collect();
        assert!(
            replay_shown
                .iter()
                .all(|s| s.1.starts_with("replaying ") && s.1.ends_with(", in lockstep)")),
            "{replay_shown:?}"
        );
        assert!(
            replay_states.contains(&"Acquiring"),
            "the replay's view showed {replay_states:?}"
        );
        let st = browser.wait().unwrap();
        assert!(st.success(), "browser.py failed");
        let t = Instant::now();
        while run.try_wait().unwrap().is_none() {
            assert!(t.elapsed() < 60 * SEC, "run did not end");
            std::thread::sleep(Duration::from_millis(100));
        }
        let seen = json(&d.join("seen.json"));
        let sum = json(&d.join("run/summary.json"));
        eprintln!("page: {}", seen["panel"]);

        // The states in order: waiting, engaged by eye contact, the label heard (selecting the
        // hand), collecting, then engaged again once trained.
        let states: Vec<&str> = seen["states"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap())
            .collect();
        let want = ["Idle", "Engaged", "SelectingHand", "Acquiring", "Engaged"];
        let mut k = 0;
        for s in &states {
            if k < want.len() && *s == want[k] {
                k += 1;
            }
        }
        assert_eq!(k, want.len(), "states shown: {states:?}");

        // The numbers on the page are the loop's.
        let panel = &seen["panel"];
        let n = sum["annotations"].as_u64().unwrap();
        assert!(n >= 20, "{sum}");
        assert_eq!(panel["collected"], format!("025_mug: {n}"), "{panel}");
        let train_s = sum["train_s"][0][1].as_f64().unwrap();
        assert_eq!(
            panel["trained"],
            format!("025_mug in {train_s:.2} s"),
            "{panel}"
        );
        assert!(
            panel["heard"]
                .as_str()
                .unwrap()
                .contains("this is the 025_mug"),
            "{panel}"
        );
        assert!(
            panel["said"]
                .as_str()
                .unwrap()
                .contains("Now I know the 025_mug."),
            "{panel}"
        );
        // And those of its event log: the frames collected, and what was said on which frame.
        let events: Vec<serde_json::Value> = std::fs::read_to_string(d.join("run/events.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let logged = events.iter().filter(|e| e["kind"] == "annotation").count();
        assert_eq!(panel["collected"], format!("025_mug: {logged}"), "{panel}");
        let said: Vec<String> = events
            .iter()
            .filter(|e| e["kind"] == "action" && e["detail"]["action"] == "say")
            .map(|e| {
                format!(
                    "frame {}: {}",
                    e["frame"],
                    e["detail"]["text"].as_str().unwrap()
                )
            })
            .collect();
        let shown: Vec<&str> = panel["said"].as_str().unwrap().lines().collect();
        assert!(!said.is_empty());
        assert_eq!(
            shown,
            said[said.len().saturating_sub(shown.len())..],
            "{panel}"
        );

        // The screenshot while collecting: the collected box where the session's truth has the
        // mug, drawn in green; the teacher's box drawn in yellow.
        let shot = &seen["shots"]["collecting"];
        let snap = &shot["snapshot"];
        let frame = snap["frame"].as_u64().unwrap();
        let b: Vec<f64> = (0..4)
            .map(|i| snap["collecting_box"][i].as_f64().unwrap())
            .collect();
        let gt = json(&d.join("teach/025_mug/ground_truth.json"));
        // The session's truth box of a frame, corners.
        let truth_of = |frame: u64| -> [f64; 4] {
            let g = gt["annotations"]
                .as_array()
                .unwrap()
                .iter()
                .find(|g| g["image_id"].as_u64() == Some(frame))
                .unwrap_or_else(|| panic!("no truth of frame {frame}, which the page shows"));
            let b: Vec<f64> = (0..4).map(|i| g["bbox"][i].as_f64().unwrap()).collect();
            [b[0], b[1], b[0] + b[2], b[1] + b[3]]
        };
        let gb = truth_of(frame);
        let overlap = iou(&b, &gb);
        assert!(overlap > 0.5, "frame {frame}: shown {b:?}, truth {gb:?}");
        // A pixel a screenshot's record holds.
        let px = |shot: &serde_json::Value, k: &str| -> Vec<u64> {
            shot[k]
                .as_array()
                .unwrap_or_else(|| panic!("{k}: {shot}"))
                .iter()
                .map(|v| v.as_u64().unwrap())
                .collect()
        };
        let (green, yellow) = (px(shot, "collected_px"), px(shot, "teacher_px"));
        assert!(
            green[1] > 150 && green[0] < 90 && green[2] < 120,
            "collected box pixel {green:?}"
        );
        assert!(
            yellow[0] > 200 && yellow[1] > 170 && yellow[2] < 90,
            "teacher box pixel {yellow:?}"
        );
        // The screenshot once trained: the detector's best box, drawn in orange, where the
        // session's truth has the mug on that frame.
        let shot = &seen["shots"]["trained"];
        let snap = &shot["snapshot"];
        let tframe = snap["frame"].as_u64().unwrap();
        let det = &shot["detection"];
        assert_eq!(det["label"], "025_mug", "{shot}");
        let db: Vec<f64> = (0..4).map(|i| det["bbox"][i].as_f64().unwrap()).collect();
        let tb = truth_of(tframe);
        let det_overlap = iou(&db, &tb);
        assert!(
            det_overlap > 0.5,
            "frame {tframe}: detection {db:?}, truth {tb:?}"
        );
        let orange = px(shot, "detection_px");
        assert!(
            orange[0] > 200 && (80..170).contains(&orange[1]) && orange[2] < 70,
            "detection box pixel {orange:?}"
        );
        // The strip charts at the end: the last HISTORY_S seconds of eye contact and of the
        // detector's best score, drawn (coloured pixels in each chart of the screenshot), and
        // one bar of collected frames, the mug's.
        let charts = &seen["charts"];
        let last = &seen["last"];
        let points = last["history"]["points"].as_array().unwrap();
        assert_eq!(charts["points"], points.len(), "{charts}");
        let span = points.last().unwrap()[0].as_f64().unwrap() - points[0][0].as_f64().unwrap();
        assert!(span <= socialteach_view::HISTORY_S, "{span}");
        assert!(points.len() > 50, "{} points", points.len());
        assert_eq!(charts["labels"], serde_json::json!(["025_mug"]), "{charts}");
        assert_eq!(charts["collected"], 1, "{charts}");
        for c in ["chart-eye", "chart-score", "chart-collected"] {
            let n = seen["chart_px"][c].as_u64().unwrap();
            assert!(n > 100, "{c}: {n} coloured pixels");
        }
        if let Some(keep) = std::env::var_os("SOCIALTEACH_KEEP_SHOTS") {
            let keep = Path::new(&keep);
            std::fs::create_dir_all(keep).unwrap();
            for f in ["collecting.png", "trained.png", "end.png"] {
                let _ = std::fs::copy(d.join("shots").join(f), keep.join(f));
            }
        }
        eprintln!(
            "the view in Chromium: states {states:?}; collected box on frame {frame} IoU {overlap:.2} with the truth; {n} collected, trained in {train_s:.2} s; the detection drawn on frame {tframe} IoU {det_overlap:.2} with the truth"
        );
    });
}

/// `demo --quick --view` watched in Chromium from its start to its end: the page follows one
/// sequence at a time through the enrolment, the lessons (both methods) and the test frames,
/// the states of the machine in each, and draws its strip charts; the demo's tables are those
/// of the same run without the view.
#[test]
fn the_demo_in_chromium_shows_each_stage() {
    if !have_browser() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut demo = Command::new(BIN)
        .args(["demo", "--quick", "--view", "--out"])
        .arg(d.join("demo"))
        .env("RUST_LOG", "error")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(demo.stderr.take().unwrap());
    let t = Instant::now();
    let url = loop {
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "demo ended: no view");
        if let Some(rest) = line.split("view at ").nth(1) {
            break rest.split_whitespace().next().unwrap().to_string();
        }
        assert!(t.elapsed() < 60 * SEC, "no view address");
    };
    std::thread::spawn(move || for _ in err.lines() {});
    let browser = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../view/tests/browser.py"
        ))
        .args([&url])
        .arg(d.join("seen.json"))
        .arg(d.join("shots"))
        .args(["--quiet", "8", "--limit", "900"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let st = demo.wait().unwrap();
    assert!(st.success(), "demo failed");
    let o = browser.wait_with_output().unwrap();
    assert!(o.status.success(), "browser.py failed");
    let seen = json(&d.join("seen.json"));
    // The titles the page lists as shown so far (the view keeps the last 64: all of them
    // here), from the demo's start, whenever the browser came.
    let titles: Vec<&str> = seen["last"]["titles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["title"].as_str().unwrap())
        .collect();
    eprintln!(
        "titles shown: {titles:#?}\nstates shown: {}",
        seen["states"]
    );
    assert!(titles[0].starts_with("enrolment"), "{titles:?}");
    for m in ["ours", "distance-based"] {
        assert!(
            titles
                .iter()
                .any(|t| t.starts_with("teaching:") && t.contains(&format!("/ {m} ("))),
            "no lesson of {m}: {titles:?}"
        );
    }
    assert!(
        titles.last().unwrap().starts_with("testing on"),
        "{titles:?}"
    );
    let states: Vec<&str> = seen["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    for s in ["Engaged", "Acquiring", "Testing"] {
        assert!(states.contains(&s), "{s} not shown: {states:?}");
    }
    // It ends on a test sequence: the detector's scores and the frames collected are drawn
    // (eye contact has no points there; the live loop's test holds that chart).
    for c in ["chart-score", "chart-collected"] {
        let n = seen["chart_px"][c].as_u64().unwrap();
        assert!(n > 100, "{c}: {n} coloured pixels");
    }
    // The view changes nothing of the run.
    let with = json(&d.join("demo/results.json"));
    let o = Command::new(BIN)
        .args(["demo", "--quick", "--out"])
        .arg(d.join("plain"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let without = json(&d.join("plain/results.json"));
    for k in ["annotation_map", "detection_map", "sequences"] {
        assert_eq!(with[k], without[k], "{k}");
    }
    if let Some(keep) = std::env::var_os("SOCIALTEACH_KEEP_SHOTS") {
        let keep = Path::new(&keep);
        std::fs::create_dir_all(keep).unwrap();
        let _ = std::fs::copy(d.join("shots/end.png"), keep.join("demo-end.png"));
    }
}
