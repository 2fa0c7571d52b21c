//! `socialteach sim` from the command line.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

mod common;
use common::run;

#[test]
fn writes_sessions_and_a_preview() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s").display().to_string();
    let (code, stdout, err) = run(&[
        "sim",
        "--scenario",
        "from-afar",
        "--objects",
        "025_mug,037_scissors",
        "--frames",
        "3",
        "--seed",
        "4",
        "--out",
        &out,
        "--preview",
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary.as_array().unwrap().len(), 2);
    assert!(tmp.path().join("s/025_mug/manifest.json").is_file());
    assert!(tmp
        .path()
        .join("s/037_scissors/ground_truth.json")
        .is_file());
    let (w, h) = image_size(&tmp.path().join("s/preview.png"));
    assert_eq!((w, h), (4 * 320, 2 * 240));
    let (code, _, err) = run(&["inspect", &format!("{out}/037_scissors")]);
    assert_eq!(code, 0, "{err}");
}

fn image_size(p: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(p).unwrap();
    // PNG IHDR: width and height big-endian at bytes 16..24.
    (
        u32::from_be_bytes(bytes[16..20].try_into().unwrap()),
        u32::from_be_bytes(bytes[20..24].try_into().unwrap()),
    )
}

#[test]
fn bad_arguments_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().display().to_string();
    let (code, _, err) = run(&["sim", "--scenario", "beach", "--out", &out]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown scenario \"beach\""), "{err}");
    let (code, _, err) = run(&[
        "sim",
        "--scenario",
        "test",
        "--objects",
        "025_mug,teapot",
        "--out",
        &out,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown object \"teapot\""), "{err}");
}
