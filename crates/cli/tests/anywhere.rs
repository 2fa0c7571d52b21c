//! The binary works from any folder: the shipped cue models and perception models come with it,
//! so a user outside the repository (here: a fresh temporary folder as the working directory,
//! no `SOCIALTEACH_MODELS`) runs the social cues and perception without naming model files.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

mod common;
use common::run_in;

#[test]
fn social_cues_run_outside_the_repository() {
    let tmp = tempfile::tempdir().unwrap();
    let wd = tmp.path();
    let (code, _, err) = run_in(
        wd,
        &[
            "sim",
            "--scenario",
            "constrained",
            "--objects",
            "025_mug",
            "--frames",
            "300",
            "--seed",
            "31",
            "--out",
            "s",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = run_in(
        wd,
        &["social", "--session", "s/025_mug", "--enrol", "s/025_mug"],
    );
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    // The shipped models ran: the teacher is recognised and mutual gaze is classified.
    let t = &r["truth"];
    assert!(
        t["teacher_recognised_when_face_visible"].as_f64().unwrap() > 0.9,
        "{r:#}"
    );
    assert!(t["mutual_gaze_accuracy"].as_f64().unwrap() > 0.8, "{r:#}");
    // A model file the user names is taken by path, relative to where they are.
    let (code, _, err) = run_in(
        wd,
        &[
            "social",
            "--session",
            "s/025_mug",
            "--enrol",
            "s/025_mug",
            "--mutual-gaze",
            "mine.json",
        ],
    );
    assert_eq!(code, 2);
    assert!(err.contains("mine.json"), "{err}");
}

#[cfg(feature = "perception")]
#[test]
fn perception_runs_outside_the_repository() {
    let tmp = tempfile::tempdir().unwrap();
    let wd = tmp.path();
    std::fs::create_dir_all(wd.join("images")).unwrap();
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../perception/tests/data/astronaut.png"
        ),
        wd.join("images/astronaut.png"),
    )
    .unwrap();
    let (code, out, err) = run_in(wd, &["perceive", "--images", "images", "--out", "out"]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["people"], 1, "{r:#}");
    assert!(wd.join("out/astronaut_keypoints.json").is_file());
    assert!(wd.join("out/astronaut_faces.json").is_file());
}
