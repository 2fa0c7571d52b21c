//! `socialteach classifier fit|predict` as a researcher runs it on their own CSV files.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::Path;

mod common;
use common::run;

/// Two noisy rings: label 1 inside radius 1, written with a header and -1/1 labels.
fn rings_csv(dir: &Path, n: usize) -> String {
    let mut s = String::from("x,y,label\n");
    for i in 0..n {
        let a = i as f64 * 2.399_963;
        let inner = i % 2 == 0;
        let r = if inner { 0.5 } else { 1.5 } + ((i * 7919) % 100) as f64 / 250.0 - 0.2;
        s.push_str(&format!(
            "{},{},{}\n",
            r * a.cos(),
            r * a.sin(),
            if inner { 1 } else { -1 }
        ));
    }
    let p = dir.join("rings.csv");
    std::fs::write(&p, s).unwrap();
    p.display().to_string()
}

#[test]
fn svm_grid_fit_then_predict() {
    let dir = tempfile::tempdir().unwrap();
    let data = rings_csv(dir.path(), 120);
    let model = dir.path().join("m.json").display().to_string();
    let (code, out, err) = run(&[
        "classifier",
        "fit",
        "--method",
        "svm",
        "--data",
        &data,
        "--out",
        &model,
        "--grid",
        "C=0.5:4:3,gamma=0.5:2:3",
        "--folds",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["grid"]["points"], 9);
    assert!(
        report["cv"]["metrics"]["accuracy"]["mean"]
            .as_f64()
            .unwrap()
            > 0.9,
        "{report}"
    );
    let (code, out, err) = run(&["classifier", "predict", "--model", &model, "--data", &data]);
    assert_eq!(code, 0, "{err}");
    let mut lines = out.lines();
    assert_eq!(lines.next(), Some("label,decision,probability"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 120);
    for r in &rows {
        assert!(
            r[0] == "1" || r[0] == "-1",
            "labels keep the -1/1 coding: {r:?}"
        );
        let d: f64 = r[1].parse().unwrap();
        let p: f64 = r[2].parse().unwrap();
        assert_eq!(r[0] == "1", d > 0.0);
        assert!((0.0..=1.0).contains(&p));
    }
    assert!(err.starts_with("accuracy "), "{err}");
}

#[test]
fn falkon_fit_then_predict() {
    let dir = tempfile::tempdir().unwrap();
    let data = rings_csv(dir.path(), 200);
    let model = dir.path().join("f.json").display().to_string();
    let (code, out, err) = run(&[
        "classifier",
        "fit",
        "--method",
        "falkon",
        "--data",
        &data,
        "--out",
        &model,
        "--sigma",
        "0.5",
        "--lambda",
        "1e-6",
        "--centers",
        "60",
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        report["cv"]["metrics"]["accuracy"]["mean"]
            .as_f64()
            .unwrap()
            > 0.9,
        "{report}"
    );
    let (code, out, _) = run(&["classifier", "predict", "--model", &model, "--data", &data]);
    assert_eq!(code, 0);
    let second = out.lines().nth(1).unwrap();
    assert_eq!(second.split(',').count(), 3);
    assert!(
        !second.ends_with(','),
        "FALKON models carry a Platt sigmoid too: {second}"
    );
}

fn fit_err(csv: &str, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.csv");
    std::fs::write(&p, csv).unwrap();
    let data = p.display().to_string();
    let model = dir.path().join("m.json").display().to_string();
    let mut args = vec![
        "classifier",
        "fit",
        "--method",
        "svm",
        "--data",
        &data,
        "--out",
        &model,
    ];
    args.extend_from_slice(extra);
    let (code, out, err) = run(&args);
    assert_eq!(code, 2, "stdout {out} stderr {err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!Path::new(&model).exists(), "no model written on bad input");
    err.replace(&data, "bad.csv")
}

#[test]
fn bad_csv_is_rejected_with_one_line() {
    assert_eq!(
        fit_err("1,2,1\n3,4\n", &[]),
        "error: bad.csv: data: line 2: has 2 columns; the first row has 3\n"
    );
    assert_eq!(
        fit_err("1,2,1\n3,abc,0\n", &[]),
        "error: bad.csv: data: line 2, column 2: \"abc\" is not a number\n"
    );
    assert_eq!(
        fit_err("1,2,1\n3,nan,0\n", &[]),
        "error: bad.csv: data: line 2, column 2: NaN is not a finite number\n"
    );
    assert_eq!(
        fit_err("1,2,1\n3,4,1\n5,6,1\n", &["--folds", "2"]),
        "error: bad.csv: all 3 training labels are positive: a binary classifier needs both classes\n"
    );
    assert!(
        fit_err("1,2,1\n3,4,0\n", &["--grid", "C=1:2"]).contains("--grid \"1:2\" is not LO:HI:N")
    );
    assert!(
        fit_err("1,2,1\n3,4,0\n5,6,1\n7,8,0\n", &["--c=-1", "--folds", "2"])
            .contains("parameter C = -1")
    );
}

#[test]
fn one_class_only() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("one.csv");
    std::fs::write(&p, "1,2,1\n3,4,1\n5,6,1\n").unwrap();
    let data = p.display().to_string();
    let (code, _, err) = run(&[
        "classifier",
        "fit",
        "--method",
        "svm",
        "--data",
        &data,
        "--out",
        "/tmp/never.json",
        "--folds",
        "2",
        "--no-probability",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("need at least 2 samples of each class") || err.contains("both classes"),
        "{err}"
    );
}

#[test]
fn predict_rejects_wrong_width_and_bad_model() {
    let dir = tempfile::tempdir().unwrap();
    let data = rings_csv(dir.path(), 40);
    let model = dir.path().join("m.json").display().to_string();
    let (code, _, err) = run(&[
        "classifier",
        "fit",
        "--method",
        "svm",
        "--data",
        &data,
        "--out",
        &model,
        "--c",
        "1",
        "--gamma",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let wide = dir.path().join("wide.csv");
    std::fs::write(&wide, "1,2,3,4\n").unwrap();
    let (code, _, err) = run(&[
        "classifier",
        "predict",
        "--model",
        &model,
        "--data",
        &wide.display().to_string(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("rows have 4 columns; the model expects 2 features"),
        "{err}"
    );
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{\"format\":\"other\"}").unwrap();
    let (code, _, err) = run(&[
        "classifier",
        "predict",
        "--model",
        &junk.display().to_string(),
        "--data",
        &data,
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("model file: format is Some(\"other\")"),
        "{err}"
    );
}
