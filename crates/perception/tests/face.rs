//! The face landmarker (FaceMesh V2 and its blend shapes) on a real photo (scikit-image's astronaut): the face-70 points must sit
//! where a face's are — eye contours around the body model's eyes, the subject's right eye on
//! the image left, the pupils inside their eye contours, the mouth below the eyes and the chin
//! lowest — which fails when the index table, the crops or the mapping back are wrong.
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_perception::blazepose;
use socialteach_perception::face::{face_region, FaceModel};
use socialteach_perception::pose::PoseModel;
use socialteach_types::Keypoint;

mod common;

#[test]
fn astronaut_face_keypoints_are_where_a_face_is() {
    let Some(dir) = common::models(&[
        "pose_landmark_full.onnx",
        "face_landmarks_detector.onnx",
        "face_blendshapes.onnx",
    ]) else {
        return;
    };
    let rgb = common::photo("astronaut.png");
    let pose = PoseModel::load(&dir.join("pose_landmark_full.onnx"))
        .unwrap()
        .run(&rgb)
        .unwrap();
    let region = face_region(&pose.landmarks, 0.5).expect("a face region");
    let face = FaceModel::load(&dir).unwrap().run(&rgb, &region).unwrap();
    assert!(face.presence > 0.9, "presence {}", face.presence);
    let k = |i: usize| face.keypoints[i];
    let centre = |r: std::ops::Range<usize>| {
        let n = r.len() as f32;
        let (x, y) = r.fold((0.0, 0.0), |(x, y), i| (x + k(i).x, y + k(i).y));
        (x / n, y / n)
    };
    let inside = |p: Keypoint, r: std::ops::Range<usize>| {
        let xs = r.clone().map(|i| k(i).x);
        let ys = r.map(|i| k(i).y);
        let (x0, x1) = xs.fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let (y0, y1) = ys.fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v), b.max(v)));
        (x0..=x1).contains(&p.x) && (y0 - 2.0..=y1 + 2.0).contains(&p.y)
    };
    // Each eye contour around the body model's eye of the same side (the body model's eyes,
    // from its 256-pixel input, are off by up to a third of the eye gap; the other eye is a
    // whole gap away).
    let eye_gap = pose.landmarks[blazepose::LEFT_EYE].x - pose.landmarks[blazepose::RIGHT_EYE].x;
    for (r, lm) in [
        (36..42, blazepose::RIGHT_EYE),
        (42..48, blazepose::LEFT_EYE),
    ] {
        let (x, y) = centre(r.clone());
        let l = pose.landmarks[lm];
        let d = (x - l.x).hypot(y - l.y);
        assert!(
            d < 0.5 * eye_gap,
            "eye {r:?} at ({x}, {y}), body model's at ({}, {})",
            l.x,
            l.y
        );
    }
    // Left to right in the image: right eye outer, inner corner, left eye inner, outer corner.
    assert!(k(36).x < k(39).x && k(39).x < k(42).x && k(42).x < k(45).x);
    // The pupils in their eyes.
    assert!(inside(k(68), 36..42), "{:?}", k(68));
    assert!(inside(k(69), 42..48), "{:?}", k(69));
    // Mouth below the eyes and above the chin; the chin the lowest jaw point.
    let eyes_y = centre(36..48).1;
    let mouth_y = centre(48..68).1;
    assert!(eyes_y < k(30).y && k(30).y < mouth_y && mouth_y < k(8).y);
    assert!((0..17).all(|i| k(i).y <= k(8).y + 1.0));
    // Mouth corners either side of the nose tip.
    assert!(k(48).x < k(30).x && k(30).x < k(54).x);
    assert!(face.keypoints.iter().all(|p| p.c > 0.9));
    // FaceMesh V2: 478 points, the irises' centres the pupils; the blend shapes scores in [0,
    // 1]; she looks into the camera: no eye looks far in, out, up or down, and her gaze is
    // within the default eye-contact threshold.
    assert_eq!(face.mesh.len(), 478);
    assert_eq!((face.mesh[468][0], face.mesh[473][0]), (k(68).x, k(69).x));
    assert_eq!(face.blendshapes.len(), 52);
    assert!(face.blendshapes.iter().all(|v| (0.0..=1.0).contains(v)));
    let look = face.look.expect("a face look");
    assert!(look.eyes.iter().flatten().all(|&v| v < 0.5), "{look:?}");
    let params = socialteach_social::FaceLookParams::default();
    let gaze = socialteach_social::face_look::look_gaze(&look, &params).expect("a gaze");
    assert!(gaze.angle_deg < params.threshold_deg, "{gaze:?}");
}
