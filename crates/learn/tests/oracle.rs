//! The learning core held to its oracles: scikit-learn 1.9.1 and numpy references, run on the
//! same data by `oracles/learn/make_fixtures.py` (fixtures in `tests/fixtures/`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use socialteach_types::params::ParamGuard;
use std::path::Path;

use faer::Mat;
use serde_json::Value;
use socialteach_learn::cv::stratified_kfold;
use socialteach_learn::falkon::{Centres, FalkonParams, Precision};
use socialteach_learn::grid::GridSearch;
use socialteach_learn::model_file::{self, AnyModel};
use socialteach_learn::platt::Platt;
use socialteach_learn::rls::BoxRegressor;
use socialteach_learn::svm::{ClassWeight, SvmParams};
use socialteach_learn::{Fit, Kernel, Predict};

fn fixture(name: &str) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn mat(v: &Value) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    let cols = rows.first().map_or(0, Vec::len);
    Mat::from_fn(rows.len(), cols, |i, j| rows[i][j])
}

fn vecf(v: &Value) -> Vec<f64> {
    serde_json::from_value(v.clone()).unwrap()
}

fn labels(v: &Value) -> Vec<bool> {
    vecf(v).into_iter().map(|l| l > 0.0).collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn svm_decision_values_match_sklearn() {
    let f = fixture("svm_cases.json");
    let tol = f["tol"].as_f64().unwrap();
    for case in f["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let class_weight = match &case["class_weight"] {
            Value::Null => ClassWeight::Uniform,
            Value::String(s) if s == "balanced" => ClassWeight::Balanced,
            w => ClassWeight::Manual {
                positive: w["positive"].as_f64().unwrap(),
                negative: w["negative"].as_f64().unwrap(),
            },
        };
        let params = SvmParams {
            c: case["c"].as_f64().unwrap(),
            kernel: Kernel::rbf_gamma(case["gamma"].as_f64().unwrap()).unwrap(),
            tol,
            class_weight,
            ..Default::default()
        }
        .check()
        .unwrap();
        let (xtr, ytr, xte) = (
            mat(&case["x_train"]),
            labels(&case["y_train"]),
            mat(&case["x_test"]),
        );
        let model = params.fit(xtr.as_ref(), &ytr).unwrap();
        let d_test = model.decision_function(xte.as_ref()).unwrap();
        let d_train = model.decision_function(xtr.as_ref()).unwrap();
        let e_test = max_abs_diff(&d_test, &vecf(&case["decision_test"]));
        let e_train = max_abs_diff(&d_train, &vecf(&case["decision_train"]));
        let n_sv = case["n_support"].as_u64().unwrap() as i64;
        let ours = model.support.len() as i64;
        println!("{name}: max |decision - sklearn| test {e_test:.2e}, train {e_train:.2e}; SVs {ours} vs {n_sv}");
        assert!(
            e_test < 1e-3 && e_train < 1e-3,
            "{name}: {e_test} {e_train}"
        );
        assert!(
            (ours - n_sv).abs() <= 2,
            "{name}: {ours} SVs vs sklearn {n_sv}"
        );
        assert!(model.converged);
    }
}

#[test]
fn stratified_folds_and_grid_choice_match_gridsearchcv() {
    let f = fixture("grid_gaze.json");
    let x = mat(&f["x"]);
    let y = labels(&f["y"]);
    let sk_folds: Vec<usize> = serde_json::from_value(f["test_fold"].clone()).unwrap();
    assert_eq!(stratified_kfold(&y, 5, None).unwrap(), sk_folds);
    let search = GridSearch {
        cs: vecf(&f["cs"]),
        gammas: vecf(&f["gammas"]),
        test_fold: sk_folds,
        tol: 1e-3,
        class_weight: ClassWeight::Uniform,
        threads: 2,
    };
    let report = search.run(x.as_ref(), &y).unwrap();
    let sk_scores = vecf(&f["mean_test_score"]);
    let ours: Vec<f64> = report.points.iter().map(|p| p.mean_accuracy).collect();
    // Same parameter order as ParameterGrid.
    assert_eq!(
        report.points.iter().map(|p| p.c).collect::<Vec<_>>(),
        vecf(&f["param_c"])
    );
    assert_eq!(
        report.points.iter().map(|p| p.gamma).collect::<Vec<_>>(),
        vecf(&f["param_gamma"])
    );
    let differing = ours
        .iter()
        .zip(&sk_scores)
        .filter(|(a, b)| (*a - *b).abs() > 1e-12)
        .count();
    let worst = max_abs_diff(&ours, &sk_scores);
    println!(
        "grid: {differing} of {} mean scores differ, worst by {worst:.4}; best C {} gamma {} (sklearn {} {})",
        ours.len(),
        report.best().c,
        report.best().gamma,
        f["best_c"],
        f["best_gamma"]
    );
    // One sample of one fold changes a mean accuracy by 1/770.
    assert!(worst <= 2.0 / 770.0 + 1e-12, "worst {worst}");
    assert_eq!(
        report.best_index,
        f["best_index"].as_u64().unwrap() as usize
    );
    assert_eq!(report.best().c, f["best_c"].as_f64().unwrap());
    assert_eq!(report.best().gamma, f["best_gamma"].as_f64().unwrap());
}

#[test]
fn platt_matches_sklearn_sigmoid_calibration() {
    for case in fixture("platt.json")["cases"].as_array().unwrap() {
        let p = Platt::fit(&vecf(&case["decision"]), &labels(&case["y"]));
        let (a, b) = (case["a"].as_f64().unwrap(), case["b"].as_f64().unwrap());
        println!(
            "platt: ours ({:.6}, {:.6}) sklearn ({a:.6}, {b:.6})",
            p.a, p.b
        );
        assert!(
            (p.a - a).abs() < 1e-3 * (1.0 + a.abs()) && (p.b - b).abs() < 1e-3 * (1.0 + b.abs())
        );
    }
}

fn falkon_case(c: &Value, maxiter: usize) -> (FalkonParams, Mat<f64>, Mat<f64>, Mat<f64>) {
    let x = mat(&c["x_train"]);
    let y_raw = vecf(&c["y_train"]);
    let params = FalkonParams {
        sigma: c["sigma"].as_f64().unwrap(),
        lambda: c["lambda"].as_f64().unwrap(),
        centres: Centres::Given {
            indices: serde_json::from_value(c["centres"].clone()).unwrap(),
        },
        maxiter,
        tol: 1e-7,
        ..Default::default()
    };
    let y = Mat::from_fn(y_raw.len(), 1, |i, _| y_raw[i]);
    (params, x, y, mat(&c["x_test"]))
}

#[test]
fn falkon_matches_numpy_reference() {
    let f = fixture("falkon.json");
    // Small regression set.
    let s = &f["small"];
    let x = mat(&s["x"]);
    let yv = vecf(&s["y"]);
    let y = Mat::from_fn(yv.len(), 1, |i, _| yv[i]);
    let p = FalkonParams {
        sigma: 1.5,
        lambda: 1e-5,
        centres: Centres::Given {
            indices: serde_json::from_value(s["centres"].clone()).unwrap(),
        },
        ..Default::default()
    };
    let m = p.check().unwrap().fit(x.as_ref(), y.as_ref()).unwrap();
    let e = max_abs_diff(
        &m.decision_function(mat(&s["x_test"]).as_ref()).unwrap(),
        &vecf(&s["pred"]),
    );
    println!("falkon small: max |pred - numpy| {e:.2e}");
    assert!(e < 1e-6);

    // make_circles, n = 10 000, M = 1000.
    let c = &f["circles"];
    let (p, x, y, xt) = falkon_case(c, 20);
    let m = p.check().unwrap().fit(x.as_ref(), y.as_ref()).unwrap();
    let pred = m.decision_function(xt.as_ref()).unwrap();
    let e = max_abs_diff(&pred, &vecf(&c["pred"]));
    let yt = vecf(&c["y_test"]);
    let err = pred
        .iter()
        .zip(&yt)
        .filter(|(p, t)| p.signum() != **t)
        .count() as f64
        / yt.len() as f64;
    println!(
        "falkon circles: max |pred - numpy| {e:.2e}; test error {:.2} % (numpy {:.2} %)",
        100.0 * err,
        100.0 * c["error"].as_f64().unwrap()
    );
    assert!(e < 1e-6);
    assert_eq!(err, c["error"].as_f64().unwrap());
}

#[test]
fn falkon_digits_matches_numpy_reference() {
    let f = fixture("falkon.json");
    let d = &f["digits"];
    let x = mat(&d["x_train"]);
    let ytr = vecf(&d["y_train"]);
    let y = Mat::from_fn(
        ytr.len(),
        10,
        |i, j| if ytr[i] as usize == j { 1.0 } else { 0.0 },
    );
    let params = FalkonParams {
        sigma: 10.0,
        lambda: 1e-7,
        centres: Centres::Given {
            indices: serde_json::from_value(d["centres"].clone()).unwrap(),
        },
        ..Default::default()
    };
    let xt = mat(&d["x_test"]);
    let model = params.check().unwrap().fit(x.as_ref(), y.as_ref()).unwrap();
    let pred = model.predict(xt.as_ref()).unwrap();
    let reference = mat(&d["pred"]);
    let mut worst: f64 = 0.0;
    for i in 0..pred.nrows() {
        for j in 0..10 {
            worst = worst.max((pred[(i, j)] - reference[(i, j)]).abs());
        }
    }
    let yte = vecf(&d["y_test"]);
    let wrong = (0..pred.nrows())
        .filter(|&i| {
            let arg = (0..10)
                .max_by(|&a, &b| pred[(i, a)].total_cmp(&pred[(i, b)]))
                .unwrap();
            arg != yte[i] as usize
        })
        .count();
    println!(
        "falkon digits: max |pred - numpy| {worst:.2e}; test error {wrong}/{} = {:.2} %",
        yte.len(),
        100.0 * wrong as f64 / yte.len() as f64
    );
    assert!(worst < 1e-6);
    assert_eq!(
        wrong as f64 / yte.len() as f64,
        d["error"].as_f64().unwrap()
    );

    // f32 gives the same classification error within one test image.
    let p32 = FalkonParams {
        precision: Precision::F32,
        ..params
    };
    let pred32 = p32
        .check()
        .unwrap()
        .fit(x.as_ref(), y.as_ref())
        .unwrap()
        .predict(xt.as_ref())
        .unwrap();
    let wrong32 = (0..pred32.nrows())
        .filter(|&i| {
            (0..10)
                .max_by(|&a, &b| pred32[(i, a)].total_cmp(&pred32[(i, b)]))
                .unwrap()
                != yte[i] as usize
        })
        .count();
    println!("falkon digits f32: test error {wrong32}/{}", yte.len());
    assert!(wrong32.abs_diff(wrong) <= 1);
}

#[test]
fn rls_matches_numpy_reference() {
    let f = fixture("rls.json");
    let (x, y, xt) = (mat(&f["x"]), mat(&f["y"]), mat(&f["x_test"]));
    for lam in ["0.1", "1000.0"] {
        let m = BoxRegressor::fit(x.as_ref(), y.as_ref(), lam.parse().unwrap()).unwrap();
        let p = m.predict(xt.as_ref()).unwrap();
        let r = mat(&f["pred"][lam]);
        let mut worst: f64 = 0.0;
        for i in 0..p.nrows() {
            for j in 0..p.ncols() {
                worst = worst.max((p[(i, j)] - r[(i, j)]).abs());
            }
        }
        println!("rls lambda {lam}: max |pred - numpy| {worst:.2e}");
        assert!(worst < 1e-8);
    }
}

#[test]
fn model_files_reload_with_identical_predictions() {
    let f = fixture("svm_cases.json");
    let case = &f["cases"][1];
    let (xtr, ytr, xte) = (
        mat(&case["x_train"]),
        labels(&case["y_train"]),
        mat(&case["x_test"]),
    );
    let svm = SvmParams {
        c: 10.0,
        kernel: Kernel::rbf_gamma(2.0).unwrap(),
        probability_folds: Some(5),
        ..Default::default()
    }
    .check()
    .unwrap()
    .fit(xtr.as_ref(), &ytr)
    .unwrap();
    let text = model_file::to_string(&AnyModel::Svm(svm.clone()).into()).unwrap();
    let AnyModel::Svm(back) = model_file::from_str(&text).unwrap().model else {
        panic!("kind")
    };
    assert_eq!(back, svm);
    assert_eq!(
        back.decision_function(xte.as_ref()).unwrap(),
        svm.decision_function(xte.as_ref()).unwrap()
    );
    assert_eq!(
        back.probability(xte.as_ref()).unwrap(),
        svm.probability(xte.as_ref()).unwrap()
    );

    let y = Mat::from_fn(ytr.len(), 1, |i, _| if ytr[i] { 1.0 } else { -1.0 });
    for precision in [Precision::F64, Precision::F32] {
        let fk = FalkonParams {
            sigma: 0.5,
            lambda: 1e-4,
            centres: Centres::Uniform { m: 50, seed: 3 },
            precision,
            ..Default::default()
        }
        .check()
        .unwrap()
        .fit(xtr.as_ref(), y.as_ref())
        .unwrap();
        let AnyModel::Falkon(back) = round_trip(AnyModel::Falkon(fk.clone())) else {
            panic!("kind")
        };
        assert_eq!(
            back.predict(xte.as_ref()).unwrap(),
            fk.predict(xte.as_ref()).unwrap()
        );
    }
    let rls = BoxRegressor::fit(xtr.as_ref(), xtr.as_ref(), 1.0).unwrap();
    let AnyModel::BoxRegressor(back) = round_trip(AnyModel::BoxRegressor(rls.clone())) else {
        panic!("kind")
    };
    assert_eq!(
        back.predict(xte.as_ref()).unwrap(),
        rls.predict(xte.as_ref()).unwrap()
    );

    assert!(model_file::from_str("{}")
        .unwrap_err()
        .to_string()
        .contains("format is None"));
    assert!(
        model_file::from_str(&text.replace("\"version\":1", "\"version\":9"))
            .unwrap_err()
            .to_string()
            .contains("version Some(9)")
    );
}

fn round_trip(model: AnyModel) -> AnyModel {
    let text = model_file::to_string(&model.into()).unwrap();
    model_file::from_str(&text).unwrap().model
}
