//! End-to-end perception latency on a 640 x 480 frame with two people
//! (`tests/data/two-people.png`): the person detector, then per person the body landmarks on
//! its region and the face landmarker (FaceMesh V2, run twice, and the blend shapes); on one
//! thread, stage by stage, and with the people in parallel (a thread each, as on the two cores
//! here). `RUNS` frames (default 20); prints median and 90th percentile per stage and for the
//! whole frame, and frames per second.
//!
//! `cargo run --release -p socialteach-perception --features onnx --example perception_speed -- 20`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark: a failure is the report

use std::time::Instant;

use socialteach_perception::face::{face_region, FaceModel};
use socialteach_perception::persons::PersonDetector;
use socialteach_perception::pose::PoseModel;

mod common;
use common::{ms, stats};

fn main() {
    let runs = common::runs(20);
    let dir = socialteach_perception::models_dir();
    let frame = common::two_people();
    let detector = PersonDetector::load(&dir.join("pose_detection.onnx")).unwrap();
    let pose_model = PoseModel::load(&dir.join("pose_landmark_full.onnx")).unwrap();
    let face_model = FaceModel::load(&dir).unwrap();
    // Two cores: the people of a frame in parallel, one thread each.
    let mut two = Vec::new();
    for _ in 0..runs {
        let t0 = Instant::now();
        let found = detector.run(&frame).unwrap();
        std::thread::scope(|s| {
            for p in &found {
                let (frame, pose_model, face_model) = (&frame, &pose_model, &face_model);
                s.spawn(move || {
                    let r = pose_model.run_region(frame, &p.region).unwrap();
                    if let Some(region) = face_region(&r.landmarks, 0.5) {
                        face_model.run(frame, &region).unwrap();
                    }
                });
            }
        });
        two.push(ms(t0));
    }
    let (mut det, mut pose, mut face, mut total) = (vec![], vec![], vec![], vec![]);
    let mut people = 0;
    for _ in 0..runs {
        let t0 = Instant::now();
        let t = Instant::now();
        let found = detector.run(&frame).unwrap();
        det.push(ms(t));
        people = found.len();
        for p in &found {
            let t = Instant::now();
            let r = pose_model.run_region(&frame, &p.region).unwrap();
            pose.push(ms(t));
            if let Some(region) = face_region(&r.landmarks, 0.5) {
                let t = Instant::now();
                face_model.run(&frame, &region).unwrap();
                face.push(ms(t));
            }
        }
        total.push(ms(t0));
    }
    println!("640x480, {people} people, one thread, {runs} frames (median / p90):");
    for (name, v) in [
        ("person detector (224x224)", det),
        ("body landmarks per person (256x256)", pose),
        (
            "face landmarker (FaceMesh V2 twice, blend shapes) per person",
            face,
        ),
    ] {
        let (m, p) = stats(v);
        println!("  {name}: {m:.1} / {p:.1} ms");
    }
    let (m, p) = stats(total);
    println!(
        "  whole frame: {m:.1} / {p:.1} ms, {:.1} frames per second",
        1000.0 / m
    );
    let (m, p) = stats(two);
    println!(
        "  whole frame, the people in parallel (one thread each): {m:.1} / {p:.1} ms, {:.1} frames per second",
        1000.0 / m
    );
}
