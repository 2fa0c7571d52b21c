//! `evaluate_files` against pycocotools on the golden cases of `oracles/eval/make_golden.py`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::{Path, PathBuf};

use socialteach_eval::{evaluate_files, EvalError};

fn golden() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

#[test]
fn equals_pycocotools_to_1e9() {
    let mut cases: Vec<PathBuf> = std::fs::read_dir(golden())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    cases.sort();
    assert!(cases.len() >= 7);
    for case in cases {
        let report = evaluate_files(&case.join("gt.json"), &case.join("dt.json")).unwrap();
        let expected: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(case.join("expected.json")).unwrap())
                .unwrap();
        let stats: Vec<f64> = serde_json::from_value(expected["stats"].clone()).unwrap();
        let worst = report
            .stats
            .iter()
            .zip(&stats)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!(
            "{}: max |stat - pycocotools| = {worst:.1e}",
            case.file_name().unwrap().to_string_lossy()
        );
        assert!(worst <= 1e-9, "{case:?}: {:?} vs {stats:?}", report.stats);
        let ap50: std::collections::BTreeMap<String, f64> =
            serde_json::from_value(expected["ap50_per_class"].clone()).unwrap();
        assert_eq!(report.ap50_per_class.len(), ap50.len());
        for (name, want) in &ap50 {
            let got = report.ap50_per_class[name];
            assert!(
                (got - want).abs() <= 1e-9,
                "{case:?} {name}: {got} vs {want}"
            );
        }
        assert_eq!(report.map50, stats[1]);
        let left_out = expected["detections_of_other_categories"].as_u64().unwrap() as usize;
        assert_eq!(report.ignored_detections, left_out, "{case:?}");
    }
}

fn err(gt: &str, dt: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let (g, d) = (dir.path().join("gt.json"), dir.path().join("dt.json"));
    std::fs::write(&g, gt).unwrap();
    std::fs::write(&d, dt).unwrap();
    match evaluate_files(&g, &d) {
        Err(EvalError::Input(e)) => format!("{}: {}", e.field, e.problem),
        other => panic!("expected an input error, got {other:?}"),
    }
}

const GT: &str = r#"{"images":[{"id":1,"file_name":"a.png","width":640,"height":480}],
  "annotations":[{"id":1,"image_id":1,"category_id":1,"bbox":[10,10,50,50],"area":2500,"iscrowd":0}],
  "categories":[{"id":1,"name":"mug"}]}"#;

#[test]
fn malformed_inputs_name_the_field() {
    let ok = r#"[{"image_id":1,"category_id":1,"bbox":[10,10,50,50],"score":0.9}]"#;
    assert!(err(GT, &ok.replace("\"image_id\":1", "\"image_id\":5"))
        .starts_with("[0].image_id: 5 is not an image"));
    assert!(err(GT, &ok.replace("[10,10,50,50]", "[10,10,-5,50]")).starts_with("[0].bbox:"));
    assert!(err(GT, &ok.replace("0.9", "\"high\"")).starts_with("[0].score: invalid type"));
    assert!(err(GT, r#"{"annotations":[]}"#).starts_with("(root): invalid type: map"));
    assert!(err(&GT.replace(",\"area\":2500", ""), ok).contains("area: missing"));
    assert!(err(
        &GT.replace(
            "\"image_id\":1,\"category_id\"",
            "\"image_id\":3,\"category_id\""
        ),
        ok
    )
    .contains("no image has id 3"));
    assert!(err(&GT[..40], ok).contains("truncated JSON"));
}

#[test]
fn perfect_and_empty_detections() {
    let dir = tempfile::tempdir().unwrap();
    let (g, d) = (dir.path().join("gt.json"), dir.path().join("dt.json"));
    std::fs::write(&g, GT).unwrap();
    std::fs::write(
        &d,
        r#"[{"image_id":1,"category_id":1,"bbox":[10,10,50,50],"score":0.9}]"#,
    )
    .unwrap();
    let r = evaluate_files(&g, &d).unwrap();
    assert!(
        (r.map50 - 1.0).abs() < 1e-12 && (r.stats[0] - 1.0).abs() < 1e-12,
        "{:?}",
        r.stats
    );
    assert!((r.ap50_per_class["mug"] - 1.0).abs() < 1e-12);
    std::fs::write(&d, "[]").unwrap();
    let r = evaluate_files(&g, &d).unwrap();
    assert_eq!((r.map50, r.detections), (0.0, 0));
}
