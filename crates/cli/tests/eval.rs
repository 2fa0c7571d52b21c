//! `socialteach eval` on the golden COCO files.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::Path;
use std::process::Command;

#[test]
fn prints_stats_and_rejects_bad_files() {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../eval/tests/golden/many_classes");
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .args(["eval", "--gt"])
        .arg(case.join("gt.json"))
        .arg("--dt")
        .arg(case.join("dt.json"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(case.join("expected.json")).unwrap())
            .unwrap();
    assert_eq!(v["stats"], expected["stats"]);
    assert_eq!(v["ap50_per_class"].as_object().unwrap().len(), 25);
    assert_eq!(v["map50"], expected["stats"][1]);

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("dt.json");
    std::fs::write(
        &bad,
        r#"[{"image_id":1000,"category_id":1,"bbox":[1,2,3],"score":0.5}]"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .args(["eval", "--gt"])
        .arg(case.join("gt.json"))
        .arg("--dt")
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("dt.json: [0].bbox: invalid length 3"), "{err}");
    assert_eq!(err.lines().count(), 1);
}
