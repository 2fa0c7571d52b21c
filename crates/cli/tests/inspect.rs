//! `socialteach inspect` as a user runs it: on the shipped samples and on broken copies.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn sample(rel: &str) -> PathBuf {
    repo().join("samples").join(rel)
}

/// Runs `socialteach inspect PATH`: (exit code, stdout, stderr).
fn inspect(path: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .arg("inspect")
        .arg(path)
        .output()
        .expect("run socialteach");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Summary JSON with the machine-specific path removed.
fn summary(path: &Path) -> serde_json::Value {
    let (code, stdout, stderr) = inspect(path);
    assert_eq!(code, 0, "stderr: {stderr}");
    let mut v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON summary");
    v["path"] = "<path>".into();
    v
}

#[test]
fn openpose_folder_with_zero_one_and_three_people() {
    insta::assert_json_snapshot!(summary(&sample("openpose")));
}

#[test]
fn single_openpose_file() {
    let v = summary(&sample("openpose/teacher_000000000001_keypoints.json"));
    assert_eq!(v["kind"], "openpose_json");
    assert_eq!(v["people_per_frame"], serde_json::json!([3]));
}

#[test]
fn yarp_bottles() {
    insta::assert_json_snapshot!(summary(&sample("yarp/target.txt")));
}

#[test]
fn session_folder() {
    insta::assert_json_snapshot!(summary(&sample("session-mini")));
}

/// Writes `text` to a temporary OpenPose file and returns the one-line error of `inspect`.
fn broken(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad_000000000000_keypoints.json");
    std::fs::write(&p, text).unwrap();
    let (code, stdout, stderr) = inspect(&p);
    assert_eq!(code, 2, "stdout: {stdout} stderr: {stderr}");
    assert!(stdout.is_empty());
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(!stderr.contains("panicked"));
    stderr.replace(&dir.path().display().to_string(), "<tmp>")
}

fn good_text() -> String {
    std::fs::read_to_string(sample("openpose/teacher_000000000000_keypoints.json")).unwrap()
}

#[test]
fn truncated_json() {
    let good = good_text();
    let e = broken(&good[..good.len() * 2 / 3]);
    assert!(
        e.starts_with("error: <tmp>/bad_000000000000_keypoints.json: "),
        "{e}"
    );
    assert!(e.contains("truncated JSON"), "{e}");
}

#[test]
fn wrong_array_length() {
    let mut v: serde_json::Value = serde_json::from_str(&good_text()).unwrap();
    v["people"][0]["face_keypoints_2d"]
        .as_array_mut()
        .unwrap()
        .pop();
    let e = broken(&v.to_string());
    assert!(
        e.contains("people[0].face_keypoints_2d: has 209 numbers; expected 210"),
        "{e}"
    );
}

#[test]
fn non_number() {
    let mut v: serde_json::Value = serde_json::from_str(&good_text()).unwrap();
    v["people"][0]["pose_keypoints_2d"][4] = "12.5".into();
    let e = broken(&v.to_string());
    assert!(
        e.ends_with("people[0].pose_keypoints_2d[4]: expected a number, found string \"12.5\"\n"),
        "{e}"
    );
}

#[test]
fn nan_value() {
    let mut v: serde_json::Value = serde_json::from_str(&good_text()).unwrap();
    v["people"][0]["hand_left_keypoints_2d"][0] = 12345.0.into();
    let text = v.to_string().replacen("12345.0", "NaN", 1);
    let e = broken(&text);
    assert!(
        e.contains("hand_left_keypoints_2d (near): NaN at line 1"),
        "{e}"
    );
}

#[test]
fn negative_confidence() {
    let mut v: serde_json::Value = serde_json::from_str(&good_text()).unwrap();
    v["people"][0]["pose_keypoints_2d"][5] = (-0.25).into();
    let e = broken(&v.to_string());
    assert!(
        e.contains("people[0].pose_keypoints_2d[5]: confidence of keypoint 1 is -0.25; confidences must be >= 0"),
        "{e}"
    );
}

#[test]
fn binary_garbage_and_missing_path() {
    let e = broken("\u{0}\u{1}{\"people\": [ \u{7f}");
    assert!(e.contains("invalid JSON") || e.contains("truncated"), "{e}");
    // A missing file has its own exit code (docs/commands.md), and the system's reason.
    let (code, _, stderr) = inspect(Path::new("/nonexistent/socialteach/x.json"));
    assert_eq!(code, 3);
    assert_eq!(
        stderr,
        "error: /nonexistent/socialteach/x.json: (file): file not found\n  because: No such file or directory (os error 2)\n"
    );
}

#[test]
fn broken_bottle_names_line_and_part() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(sample("yarp/target.txt")).unwrap();
    let second = good
        .lines()
        .nth(1)
        .unwrap()
        .replacen("(LWrist ", "(LWrist x", 1);
    let p = dir.path().join("target.txt");
    std::fs::write(&p, format!("{}\n{second}\n", good.lines().next().unwrap())).unwrap();
    let (code, _, stderr) = inspect(&p);
    assert_eq!(code, 2);
    assert!(
        stderr.contains(": line 2: person[0].LWrist.x: expected a number, found string x"),
        "{stderr}"
    );
}

#[test]
fn session_with_wrong_image_size() {
    let dir = tempfile::tempdir().unwrap();
    let src = sample("session-mini");
    copy_dir(&src, dir.path());
    // Replace one depth map by an RGB file: wrong pixel format.
    std::fs::copy(
        src.join("rgb/000001.png"),
        dir.path().join("depth/000001.png"),
    )
    .unwrap();
    let (code, _, stderr) = inspect(dir.path());
    assert_eq!(code, 2);
    assert!(
        stderr.contains("depth/000001.png: (pixel format): found Rgb8"),
        "{stderr}"
    );
}

fn copy_dir(src: &Path, dst: &Path) {
    for entry in std::fs::read_dir(src).unwrap() {
        let entry = entry.unwrap();
        let to = dst.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            std::fs::create_dir_all(&to).unwrap();
            copy_dir(&entry.path(), &to);
        } else {
            std::fs::copy(entry.path(), to).unwrap();
        }
    }
}

#[test]
fn folder_of_sessions_names_each_session() {
    let dir = tempfile::tempdir().unwrap();
    for rel in ["constrained/mug", "constrained/sugar_box"] {
        let to = dir.path().join(rel);
        std::fs::create_dir_all(&to).unwrap();
        copy_dir(&sample("session-mini"), &to);
    }
    let (code, stdout, stderr) = inspect(dir.path());
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["kind"], "sessions_folder");
    let sessions = v["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 2);
    assert!(sessions[0]["path"]
        .as_str()
        .unwrap()
        .ends_with("constrained/mug"));
    assert!(sessions[1]["path"]
        .as_str()
        .unwrap()
        .ends_with("constrained/sugar_box"));
    // The counts are over both sessions of three frames each.
    assert_eq!(v["frames"], 6);
    assert_eq!(v["people_per_frame"].as_array().unwrap().len(), 6);
    // A folder with neither OpenPose files nor sessions says it looked for both.
    let empty = tempfile::tempdir().unwrap();
    let (code, _, stderr) = inspect(empty.path());
    assert_eq!(code, 2);
    assert!(
        stderr.contains("no OpenPose files (*_keypoints.json), and no sessions (manifest.json)"),
        "{stderr}"
    );
}

/// `socialteach inspect ... | head`: the reader is gone before the summary is written; the
/// command ends quietly (no panic message, exit code 0), as Unix tools do.
#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .arg("inspect")
        .arg(sample("session-mini"))
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.is_empty(), "stderr: {stderr}");
    assert_eq!(out.status.code(), Some(0), "{:?}", out.status);
}
