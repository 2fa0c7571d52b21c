//! Times one FALKON fit on a JSON problem and prints `{"seconds": ..., "pred": [...]}`.
//! Used by `bench/learn_vs_reference.py`, which times the numpy reference on the same data.
//!
//! Input JSON: `x_train` (rows), `y_train` (class labels 0..k-1, or +-1 for binary), `x_test`,
//! `centres` (indices), `sigma`, `lambda`, `maxiter`, `threads`, `precision` ("f32"/"f64").

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver: a bad file is fatal

use socialteach_types::params::ParamGuard;
use std::time::Instant;

use faer::Mat;
use socialteach_learn::falkon::{Centres, FalkonParams, Precision};

fn mat(v: &serde_json::Value) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: falkon_fit PROBLEM.json");
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let x = mat(&p["x_train"]);
    let labels: Vec<f64> = serde_json::from_value(p["y_train"].clone()).unwrap();
    let binary = labels.iter().all(|&l| l == 1.0 || l == -1.0);
    let k = if binary {
        1
    } else {
        labels.iter().fold(0.0f64, |a, &b| a.max(b)) as usize + 1
    };
    let y = Mat::from_fn(labels.len(), k, |i, j| {
        if binary {
            labels[i]
        } else if labels[i] as usize == j {
            1.0
        } else {
            0.0
        }
    });
    let params = FalkonParams {
        sigma: p["sigma"].as_f64().unwrap(),
        lambda: p["lambda"].as_f64().unwrap(),
        centres: Centres::Given {
            indices: serde_json::from_value(p["centres"].clone()).unwrap(),
        },
        maxiter: p["maxiter"].as_u64().unwrap() as usize,
        tol: 1e-7,
        precision: if p["precision"] == "f32" {
            Precision::F32
        } else {
            Precision::F64
        },
        threads: p["threads"].as_u64().unwrap_or(1) as usize,
        knm_cache_mb: std::env::var("KNM_MB")
            .ok()
            .map(|v| v.parse().unwrap())
            .unwrap_or(FalkonParams::default().knm_cache_mb),
        ..Default::default()
    }
    .check()
    .unwrap();
    let t = Instant::now();
    let model = params.fit(x.as_ref(), y.as_ref()).unwrap();
    let seconds = t.elapsed().as_secs_f64();
    let pred = model.predict(mat(&p["x_test"]).as_ref()).unwrap();
    let pred: Vec<Vec<f64>> = (0..pred.nrows())
        .map(|i| (0..k).map(|j| pred[(i, j)]).collect())
        .collect();
    println!("{}", serde_json::json!({"seconds": seconds, "pred": pred}));
}
