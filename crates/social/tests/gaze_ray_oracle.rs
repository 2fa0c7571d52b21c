#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The gaze ray against its numpy reference (`oracles/gaze/gaze_ray.py`) on the faces our
//! perception found in the real test photos.

use socialteach_social::gaze_ray::{gaze_ray, GazeRayParams};
use socialteach_types::Keypoint;

#[test]
fn angles_equal_the_numpy_reference_on_real_faces() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gaze_ray_oracle.json"),
    )
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let faces = v["faces"].as_array().unwrap();
    assert!(faces.len() >= 20, "{} faces", faces.len());
    let p = GazeRayParams::default();
    for (i, f) in faces.iter().enumerate() {
        let k: Vec<Keypoint> = f
            .as_array()
            .unwrap()
            .chunks(3)
            .map(|c| {
                Keypoint::new(
                    c[0].as_f64().unwrap() as f32,
                    c[1].as_f64().unwrap() as f32,
                    c[2].as_f64().unwrap() as f32,
                )
            })
            .collect();
        let r = gaze_ray(&k, &p).unwrap_or_else(|| panic!("face {i}: no ray"));
        let want = v["angle_deg"][i].as_f64().unwrap();
        let head = v["head_deg"][i].as_f64().unwrap();
        // The keypoints are f32 in the files; both sides compute in f64 from them.
        assert!(
            (r.angle_deg - want).abs() < 1e-6,
            "face {i}: {} vs {want}",
            r.angle_deg
        );
        assert!(
            (r.head_deg - head).abs() < 1e-6,
            "face {i}: head {} vs {head}",
            r.head_deg
        );
    }
}
