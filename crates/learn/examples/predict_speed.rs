//! An `f32` FALKON prediction as the detector makes it (500 proposals x 187 features, 500
//! centres): `FalkonModel::predict` (the centres' copies made once, the kernel a block of rows at
//! a time) against the whole kernel matrix at once with the copies made per call (what it did
//! before), alternating, in one run; prints both medians, their ratio, and whether they agree
//! bit for bit. With MODELS above 1, each round scores the proposals with that many models one
//! after the other (a detector's classes: each model's centres held in memory), first one way
//! and then the other, and the times are per model.
//!
//!     cargo run --release -p socialteach-learn --example predict_speed -- [ROUNDS] [MODELS]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use socialteach_learn::falkon::{Centres, FalkonParams, Precision};
use socialteach_types::params::ParamGuard;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(30, |r| r.parse().expect("ROUNDS"));
    let models: usize = std::env::args()
        .nth(2)
        .map_or(1, |r| r.parse().expect("MODELS"));
    let (n, d) = (3000, 187);
    let x = Mat::from_fn(n, d, |i, j| ((i * 31 + j * 17) % 97) as f64 / 97.0);
    let y = Mat::from_fn(n, 1, |i, _| if i % 3 == 0 { 1.0 } else { -1.0 });
    let p = FalkonParams {
        sigma: 15.0,
        lambda: 1e-3,
        centres: Centres::Uniform { m: 500, seed: 0 },
        maxiter: 10,
        precision: Precision::F32,
        ..Default::default()
    }
    .check()
    .unwrap();
    let fitted = p.fit(x.as_ref(), y.as_ref()).unwrap();
    // Copies own their centres and coefficients, as separately trained classes do.
    let ms: Vec<_> = (0..models.max(1)).map(|_| fitted.clone()).collect();
    let q = x.as_ref().subrows(0, 500);
    let f = |a: MatRef<'_, f64>| Mat::<f32>::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] as f32);
    let whole = |m: &socialteach_learn::falkon::FalkonModel| {
        let k = m
            .kernel
            .matrix(f(q).as_ref(), f(m.centres.as_ref()).as_ref(), Par::Seq);
        let mut out = Mat::<f32>::zeros(q.nrows(), 1);
        matmul(
            out.as_mut(),
            Accum::Replace,
            k.as_ref(),
            f(m.alpha.as_ref()).as_ref(),
            1.0,
            Par::Seq,
        );
        out
    };
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let (mut pa, mut pb) = (Mat::<f64>::zeros(0, 0), Mat::<f32>::zeros(0, 0));
    let per = ms.len() as f64;
    for _ in 0..rounds {
        let t = std::time::Instant::now();
        for m in &ms {
            pa = m.predict(q).unwrap();
        }
        a.push(t.elapsed().as_secs_f64() / per);
        let t = std::time::Instant::now();
        for m in &ms {
            pb = whole(m);
        }
        b.push(t.elapsed().as_secs_f64() / per);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (ma, mb) = (med(&mut a), med(&mut b));
    let same = (0..q.nrows()).all(|i| pa[(i, 0)].to_bits() == f64::from(pb[(i, 0)]).to_bits());
    println!(
        "{} model(s): predict {:.3} ms, whole kernel matrix with copies per call {:.3} ms, ratio {:.2}; same bits: {same}",
        ms.len(),
        1e3 * ma,
        1e3 * mb,
        mb / ma
    );
}
