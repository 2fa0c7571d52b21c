//! Per-stage latency of perception on a 640 x 480 frame of a real photo (scikit-image's
//! astronaut centred on a grey 640 x 480 canvas): body landmarks, face mesh, and the two iris
//! crops, one thread, `RUNS` times each (default 20); prints median and 90th percentile per
//! stage and frames per second per person.
//!
//! `cargo run --release -p socialteach-perception --features onnx --example perception_speed -- 20`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark: a failure is the report

use std::path::Path;
use std::time::Instant;

use socialteach_perception::face::{face_region, FaceModel};
use socialteach_perception::pose::PoseModel;
use socialteach_types::Rgb8Image;

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() * 9 / 10).min(v.len() - 1)])
}

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let dir = socialteach_perception::models_dir();
    let photo = socialteach_formats::images::read_rgb(
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/astronaut.png"
        )),
        None,
    )
    .unwrap();
    let mut frame = Rgb8Image::new(640, 480);
    let (ox, oy) = ((640 - photo.width()) / 2, 0);
    for y in 0..480 {
        for x in 0..640 {
            let p = if x >= ox && x - ox < photo.width() && y < photo.height() {
                photo.get(x - ox, y + oy).unwrap_or([0, 0, 0])
            } else {
                [128, 128, 128]
            };
            frame.put(x, y, p);
        }
    }
    let pose_model = PoseModel::load(&dir.join("pose_landmark_full.onnx")).unwrap();
    let face_model = FaceModel::load(&dir).unwrap();
    let (mut pose_ms, mut face_ms) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        let t = Instant::now();
        let pose = pose_model.run(&frame).unwrap();
        pose_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let region = face_region(&pose.landmarks, 0.5).expect("a face");
        let t = Instant::now();
        let face = face_model.run(&frame, &region).unwrap();
        face_ms.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(face.presence > 0.5);
    }
    let (pm, p90) = stats(pose_ms);
    let (fm, f90) = stats(face_ms);
    println!("640x480, one thread, {runs} runs (median / p90):");
    println!("  body landmarks (pose_landmark_full, 256x256): {pm:.1} / {p90:.1} ms");
    println!("  face mesh + two iris crops (192x192, 2 x 64x64): {fm:.1} / {f90:.1} ms");
    println!(
        "  per person: {:.1} ms, {:.1} frames per second on one core",
        pm + fm,
        1000.0 / (pm + fm)
    );
}
