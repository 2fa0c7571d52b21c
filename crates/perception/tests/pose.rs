//! BlazePose on a real photo (scikit-image's astronaut, see tests/data/PROVENANCE.md): the
//! keypoints must sit where a body's are, which fails when the mapping or the image handling
//! is wrong (sides swapped, coordinates not mapped back, channels in the wrong order).
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_perception::blazepose::{self, to_body25};
use socialteach_perception::pose::PoseModel;
use socialteach_types::skeleton::body;

mod common;

#[test]
fn astronaut_keypoints_are_where_a_body_is() {
    let Some(dir) = common::models(&["pose_landmark_full.onnx"]) else {
        return;
    };
    let rgb = common::photo("astronaut.png");
    let pose = PoseModel::load(&dir.join("pose_landmark_full.onnx"))
        .unwrap()
        .run(&rgb)
        .unwrap();
    assert!(pose.presence > 0.5, "presence {}", pose.presence);
    let l = &pose.landmarks;
    let s = to_body25(l);
    let k = |i: usize| s.body[i];
    for i in [
        body::NOSE,
        body::NECK,
        body::R_SHOULDER,
        body::L_SHOULDER,
        body::R_EYE,
        body::L_EYE,
    ] {
        assert!(k(i).c > 0.5, "keypoint {i} confidence {}", k(i).c);
        assert!(
            (0.0..512.0).contains(&k(i).x) && (0.0..512.0).contains(&k(i).y),
            "keypoint {i} at {:?}",
            k(i)
        );
    }
    // Eyes above the nose, the nose above the mouth, the mouth above the neck.
    let mouth_y = (l[blazepose::MOUTH_LEFT].y + l[blazepose::MOUTH_RIGHT].y) / 2.0;
    assert!(k(body::R_EYE).y < k(body::NOSE).y && k(body::L_EYE).y < k(body::NOSE).y);
    assert!(k(body::NOSE).y < mouth_y && mouth_y < k(body::NECK).y);
    // She faces the camera: her right side is on the image's left.
    assert!(k(body::R_EYE).x < k(body::L_EYE).x);
    assert!(k(body::R_SHOULDER).x < k(body::NOSE).x && k(body::NOSE).x < k(body::L_SHOULDER).x);
    // The face is in the upper part of the photo, the shoulders a head below.
    assert!(k(body::NOSE).y < 256.0, "{:?}", k(body::NOSE));
    let eye_gap = k(body::L_EYE).x - k(body::R_EYE).x;
    assert!(eye_gap > 10.0 && eye_gap < 120.0, "eyes {eye_gap} px apart");
    assert!(k(body::NECK).y - k(body::NOSE).y > eye_gap);
}

#[test]
fn a_missing_model_is_a_clear_error() {
    let e = PoseModel::load(std::path::Path::new("/nonexistent/pose.onnx")).unwrap_err();
    assert!(e.to_string().contains("scripts/convert-models"), "{e}");
}
