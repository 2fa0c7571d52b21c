//! Two people in one 640 x 480 frame (`tests/data/two-people.png`: scikit-image's astronaut,
//! and the same photo mirrored and smaller, on a grey canvas): the person detector finds both, and the landmark, face-mesh and
//! iris models on each body region give each person's own keypoints.
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_perception::blazepose::to_body25;
use socialteach_perception::face::{face_region, FaceModel};
use socialteach_perception::persons::PersonDetector;
use socialteach_perception::pose::PoseModel;
use socialteach_types::skeleton::body;
use socialteach_types::Rgb8Image;

mod common;

/// The test frame (see tests/data/PROVENANCE.md) and the horizontal span of each photo in it.
fn two_people() -> (Rgb8Image, [(u32, u32); 2]) {
    let rgb = common::photo("two-people.png");
    (rgb, [(10, 310), (360, 620)])
}

#[test]
fn finds_both_people_and_gives_each_their_keypoints() {
    let Some(dir) = common::models(&common::PEOPLE) else {
        return;
    };
    let (frame, spans) = two_people();
    let people = PersonDetector::load(&dir.join("pose_detection.onnx"))
        .unwrap()
        .run(&frame)
        .unwrap();
    assert_eq!(people.len(), 2, "{people:?}");
    let pose = PoseModel::load(&dir.join("pose_landmark_full.onnx")).unwrap();
    let faces = FaceModel::load(&dir).unwrap();
    let mut noses: Vec<f32> = Vec::new();
    for p in &people {
        // The face box lies in one of the two photos.
        let (x0, _, x1, _) = p.face_box;
        let span = spans
            .iter()
            .find(|(a, b)| x0 >= *a as f32 - 5.0 && x1 <= *b as f32 + 5.0)
            .expect("face box inside one photo");
        let result = pose.run_region(&frame, &p.region).unwrap();
        assert!(result.presence > 0.5, "presence {}", result.presence);
        let s = to_body25(&result.landmarks);
        let k = |i: usize| s.body[i];
        let nose = k(body::NOSE);
        assert!(nose.c > 0.5 && nose.x >= span.0 as f32 && nose.x <= span.1 as f32);
        assert!(
            nose.x > x0 && nose.x < x1,
            "nose {nose:?} in its face box {:?}",
            p.face_box
        );
        assert!(k(body::R_EYE).x < k(body::L_EYE).x);
        assert!(k(body::R_EYE).y < nose.y && nose.y < k(body::NECK).y);
        let region = face_region(&result.landmarks, 0.5).expect("face region");
        let face = faces.run(&frame, &region).unwrap();
        assert!(face.presence > 0.9);
        let kp = &face.keypoints;
        assert!(kp[68].x < kp[69].x && kp[68].x > x0 && kp[69].x < x1);
        noses.push(nose.x);
    }
    noses.sort_by(f32::total_cmp);
    assert!(noses[0] < 320.0 && noses[1] > 320.0, "{noses:?}");
}

/// The six people around the table in insightface's group photo (tests/data/group.jpg), by the
/// horizontal position of their nose, left to right, drawn by hand: whole-image detection finds
/// three of them, the 3 x 3 tiles all six, each once.
#[test]
fn tiles_find_everyone_in_a_group_photo_once() {
    let Some(dir) = common::models(&common::PEOPLE) else {
        return;
    };
    let rgb = common::photo("group.jpg");
    let detector = PersonDetector::load(&dir.join("pose_detection.onnx")).unwrap();
    let pose = PoseModel::load(&dir.join("pose_landmark_full.onnx")).unwrap();
    let faces = FaceModel::load(&dir).unwrap();
    // Nose x of each person, and their face's vertical extent (forehead, chin), approximately.
    let truth: [(f32, (f32, f32)); 6] = [
        (60.0, (140.0, 200.0)),
        (165.0, (85.0, 140.0)),
        (255.0, (140.0, 205.0)),
        (395.0, (175.0, 240.0)),
        (490.0, (25.0, 100.0)),
        (590.0, (130.0, 200.0)),
    ];
    let whole = detector.run(&rgb).unwrap();
    assert!(whole.len() < 6, "whole image: {}", whole.len());
    let people = detector.run_tiled(&rgb, 3).unwrap();
    assert_eq!(people.len(), 6, "{people:?}");
    let mut matched = [false; 6];
    for p in &people {
        let r = pose.run_region(&rgb, &p.region).unwrap();
        let s = to_body25(&r.landmarks);
        let nose = s.body[body::NOSE];
        let (i, &(x, (top, chin))) = truth
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 .0 - nose.x).abs().total_cmp(&(b.1 .0 - nose.x).abs()))
            .unwrap();
        assert!(
            (nose.x - x).abs() < 30.0 && nose.y > top && nose.y < chin,
            "nose at ({}, {}), nearest person at x {x}",
            nose.x,
            nose.y
        );
        assert!(!matched[i], "person {i} found twice");
        matched[i] = true;
        let region = face_region(&r.landmarks, 0.5).expect("a face");
        let face = faces.run(&rgb, &region).unwrap();
        // The face's eye contours sit on this person's face.
        let eye = face.keypoints[36];
        assert!(
            (eye.x - x).abs() < 40.0 && eye.y > top - 10.0 && eye.y < chin,
            "{eye:?}"
        );
    }
}
