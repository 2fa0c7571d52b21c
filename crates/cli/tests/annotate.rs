//! `socialteach annotate` then `socialteach eval` on a simulated session.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

mod common;
use common::run;

#[test]
fn distance_baseline_on_a_constrained_session() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s").display().to_string();
    let (code, _, err) = run(&[
        "sim",
        "--scenario",
        "constrained",
        "--objects",
        "004_sugar_box",
        "--frames",
        "8",
        "--seed",
        "2",
        "--out",
        &out,
    ]);
    assert_eq!(code, 0, "{err}");
    let session = format!("{out}/004_sugar_box");
    let dt = tmp.path().join("dt.json").display().to_string();
    let gt = tmp.path().join("gt.json").display().to_string();
    let (code, stdout, err) = run(&[
        "annotate",
        "--session",
        &session,
        "--method",
        "distance",
        "--out",
        &dt,
        "--sample",
        "4",
        "--gt-out",
        &gt,
    ]);
    assert_eq!(code, 0, "{err}");
    let rep: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(rep["frames"], 4);
    assert_eq!(rep["frame_ids"], serde_json::json!([0, 2, 4, 6]));
    let (code, stdout, err) = run(&["eval", "--gt", &gt, "--dt", &dt]);
    assert_eq!(code, 0, "{err}");
    let ev: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(ev["ap50_per_class"]["004_sugar_box"].as_f64().is_some());
    // The hand-seeded extractor, with the teacher and hand from the truth files.
    let (code, stdout, err) = run(&[
        "annotate",
        "--session",
        &session,
        "--method",
        "hand",
        "--out",
        &dt,
        "--sample",
        "4",
    ]);
    assert_eq!(code, 0, "{err}");
    let rep: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(rep["annotated"].as_u64().unwrap() >= 1, "{rep}");
    let (code, _, err) = run(&[
        "annotate",
        "--session",
        &session,
        "--method",
        "nearest",
        "--out",
        &dt,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("invalid value 'nearest'"), "{err}");
    // A recorded session without truth files cannot use --method hand yet.
    let sample = concat!(env!("CARGO_MANIFEST_DIR"), "/../../samples/session-mini");
    let (code, _, err) = run(&[
        "annotate",
        "--session",
        sample,
        "--method",
        "hand",
        "--out",
        &dt,
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("needs the teacher and the holding hand"),
        "{err}"
    );
}
