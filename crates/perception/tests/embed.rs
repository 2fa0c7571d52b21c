//! Face identity embeddings on real photos: three portraits of one person and one of another
//! (`face_recognition`'s test images, see tests/data/PROVENANCE.md), and the astronaut with her
//! mirror image, and the six people of insightface's group photo. Every same-person pair must be
//! closer than every different-person pair.
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_perception::blazepose::to_body25;
use socialteach_perception::embed::{distance, FaceEmbedder};
use socialteach_perception::face::{face_region, FaceModel};
use socialteach_perception::persons::PersonDetector;
use socialteach_perception::pose::PoseModel;
use socialteach_social::face::FaceEmbedder as SocialEmbedder;

mod common;

#[test]
fn the_same_person_is_closer_than_another_on_every_pair() {
    let Some(dir) = common::models(&[
        "pose_detection.onnx",
        "pose_landmark_full.onnx",
        "face_landmarks_detector.onnx",
        "face_blendshapes.onnx",
        "face_recognition.onnx",
    ]) else {
        return;
    };
    let detector = PersonDetector::load(&dir.join("pose_detection.onnx")).unwrap();
    let pose = PoseModel::load(&dir.join("pose_landmark_full.onnx")).unwrap();
    let faces = FaceModel::load(&dir).unwrap();
    let mut embedder = FaceEmbedder::load(&dir).unwrap();
    // (identity, embedding) of every face in the photos.
    let mut seen: Vec<(String, String, Vec<f32>)> = Vec::new();
    for (who, file) in [
        ("obama", "obama.jpg"),
        ("obama", "obama2.jpg"),
        ("obama", "obama3.jpg"),
        ("biden", "biden.jpg"),
        ("astronaut", "astronaut.png"),
        ("astronaut", "two-people.png"),
        // Six different people (insightface's group photo; the detector needs its 3 x 3 tiles).
        ("group", "group.jpg"),
    ] {
        let rgb = common::photo(file);
        let tiles = if who == "group" { 3 } else { 1 };
        let people = detector.run_tiled(&rgb, tiles).unwrap();
        assert!(!people.is_empty(), "{file}: nobody found");
        for (k, p) in people.iter().enumerate() {
            let r = pose.run_region(&rgb, &p.region).unwrap();
            let region = face_region(&r.landmarks, 0.5).expect("a face");
            let face = faces.run(&rgb, &region).unwrap();
            let mut s = to_body25(&r.landmarks);
            s.face = Some(face.keypoints);
            let e = embedder.embed(&rgb, &s.face.as_ref().unwrap()[..]).unwrap();
            assert_eq!(e.len(), 128);
            // The social crate's interface gives the same embedding, and none without a face.
            let via_trait = SocialEmbedder::embed(&mut embedder, &rgb, &s).unwrap();
            assert_eq!(via_trait.as_deref(), Some(&e[..]));
            s.face = None;
            assert_eq!(
                SocialEmbedder::embed(&mut embedder, &rgb, &s).unwrap(),
                None
            );
            // Everyone in the group is someone else.
            let id = if who == "group" {
                format!("group{k}")
            } else {
                who.to_string()
            };
            seen.push((id, format!("{file}#{k}"), e));
        }
    }
    assert_eq!(seen.len(), 13);
    let (mut same, mut other) = (Vec::new(), Vec::new());
    for i in 0..seen.len() {
        for j in i + 1..seen.len() {
            let d = distance(&seen[i].2, &seen[j].2);
            let pair = format!("{} ~ {}: {d:.3}", seen[i].1, seen[j].1);
            if seen[i].0 == seen[j].0 {
                same.push((d, pair));
            } else {
                other.push((d, pair));
            }
        }
    }
    same.sort_by(|a, b| a.0.total_cmp(&b.0));
    other.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, p) in same.iter().chain(&other) {
        println!("{p}");
    }
    let worst_same = same.last().unwrap();
    let best_other = &other[0];
    assert!(
        worst_same.0 < best_other.0,
        "farthest same-person pair {} is not closer than nearest different pair {}",
        worst_same.1,
        best_other.1
    );
}
