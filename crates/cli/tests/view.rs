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
        let o = Command::new(BIN)
            .args(["replay", "--yarp", "--name-server", "127.0.0.1:10000"])
            .args([
                "--connect",
                "/socialteach",
                "--lockstep",
                "--session",
                &p("teach/025_mug"),
            ])
            .env("RUST_LOG", "error")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
