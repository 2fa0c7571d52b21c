//! `socialteach train-social` and `socialteach social` on simulated sessions, with the shipped
//! models.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

mod common;
use common::run;

fn sim(scenario: &str, object: &str, frames: &str, seed: &str, out: &str) -> String {
    let (code, _, err) = run(&[
        "sim",
        "--scenario",
        scenario,
        "--objects",
        object,
        "--frames",
        frames,
        "--seed",
        seed,
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{err}");
    format!("{out}/{object}")
}

fn models() -> (String, String) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    (
        format!("{root}/mutual-gaze.json"),
        format!("{root}/hand-selection.json"),
    )
}

#[test]
fn cues_on_a_session_with_distractors() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).display().to_string();
    let enrol = sim("constrained", "025_mug", "300", "31", &p("enrol"));
    let wd = sim("with-distractors", "011_banana", "120", "32", &p("wd"));
    let (mg, hs) = models();
    let (code, out, err) = run(&[
        "social",
        "--session",
        &wd,
        "--enrol",
        &enrol,
        "--mutual-gaze",
        &mg,
        "--hand-selection",
        &hs,
        "--out",
        &p("cues.jsonl"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let t = &r["truth"];
    assert_eq!(t["frames_with_wrong_person_as_teacher"], 0, "{r:#}");
    assert!(
        t["teacher_recognised_when_face_visible"].as_f64().unwrap() >= 0.98,
        "{r:#}"
    );
    assert!(t["mutual_gaze_accuracy"].as_f64().unwrap() >= 0.85, "{r:#}");
    assert!(
        t["hand_selection_accuracy"].as_f64().unwrap() >= 0.9,
        "{r:#}"
    );
    let events = r["eye_contact_events"].as_array().unwrap();
    assert!(!events.is_empty(), "{r:#}");
    for e in events {
        let l = e["latency_s"].as_f64().unwrap();
        assert!((1.4..=2.5).contains(&l), "{r:#}");
    }
    let lines = std::fs::read_to_string(p("cues.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 120);

    // Enrolling from a session with several people is refused.
    let (code, _, err) = run(&[
        "social",
        "--session",
        &wd,
        "--enrol",
        &wd,
        "--mutual-gaze",
        &mg,
        "--hand-selection",
        &hs,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("enrolment needs the teacher alone"), "{err}");
    // Models swapped.
    let (code, _, err) = run(&[
        "social",
        "--session",
        &wd,
        "--enrol",
        &enrol,
        "--mutual-gaze",
        &hs,
        "--hand-selection",
        &mg,
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("is a hand-selection model; expected mutual-gaze"),
        "{err}"
    );
}

#[test]
fn train_social_from_sessions_and_bad_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).display().to_string();
    let s1 = sim("constrained", "004_sugar_box", "60", "5", &p("a"));
    let s2 = sim("from-afar", "025_mug", "60", "6", &p("b"));
    let (code, out, err) = run(&[
        "train-social",
        "mutual-gaze",
        "--sessions",
        &s1,
        &s2,
        "--out",
        &p("mg.json"),
        "--grid",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["cross_validation"]["grid_points"], 9);
    assert!(
        r["cross_validation"]["cv_accuracy_mean"].as_f64().unwrap() > 0.7,
        "{r:#}"
    );
    assert!(std::path::Path::new(&p("mg.json")).is_file());
    // The model records the keypoints it learnt: simulated sessions' are the simulator's.
    assert_eq!(r["keypoints"], "socialteach-sim");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("mg.json")).unwrap()).unwrap();
    assert_eq!(saved["keypoints"], "socialteach-sim");

    // The calibration routine: the first 3 s labelled eye contact, after 5 s looking around
    // (1 s margin); no truth needed. A recording with several people is refused.
    let (code, out, err) = run(&[
        "train-social",
        "mutual-gaze",
        "--calibration",
        &s1,
        "--look-s",
        "3",
        "--out",
        &p("cal.json"),
        "--grid",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let n = r["cross_validation"]["samples"].as_u64().unwrap();
    let pos = r["cross_validation"]["positives"].as_u64().unwrap();
    // A calibration recording does not say whose keypoints it holds.
    assert!(r["keypoints"].is_null(), "{r:#}");
    // 60 frames at 7 fps: t < 2 s is 14 frames, t > 4 s is 32 frames (minus faceless ones).
    assert!(pos <= 14 && n - pos <= 32 && n >= 40, "{r:#}");
    let wd = sim("with-distractors", "025_mug", "40", "7", &p("c"));
    let (code, _, err) = run(&[
        "train-social",
        "mutual-gaze",
        "--calibration",
        &wd,
        "--look-s",
        "3",
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("calibration needs the teacher alone"), "{err}");

    // A CSV with the wrong number of columns.
    std::fs::write(p("bad.csv"), "0.1,0.2,1\n0.3,0.4,0\n").unwrap();
    let (code, _, err) = run(&[
        "train-social",
        "hand-selection",
        "--data",
        &p("bad.csv"),
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.csv"), "{err}");
    // A session without truth (the mini sample has none).
    let mini = concat!(env!("CARGO_MANIFEST_DIR"), "/../../samples/session-mini");
    let (code, _, err) = run(&[
        "train-social",
        "mutual-gaze",
        "--sessions",
        mini,
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("has no truth file"), "{err}");
}
