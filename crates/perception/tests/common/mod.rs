//! The converted models' folder for the tests, or a printed reason to skip when they are absent
//! (a checkout without `models/perception/`, e.g. a trimmed copy). With
//! `SOCIALTEACH_REQUIRE_MODELS=1` (CI) a missing model fails instead.
#![allow(dead_code, clippy::panic, clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use socialteach_types::Rgb8Image;

/// The models that give people's keypoints: person and face detectors, body landmarks, face
/// mesh V2 and its blend shapes.
pub const PEOPLE: [&str; 5] = [
    "pose_detection.onnx",
    "face_detection_short_range.onnx",
    "pose_landmark_full.onnx",
    "face_landmarks_detector.onnx",
    "face_blendshapes.onnx",
];

pub fn models(files: &[&str]) -> Option<PathBuf> {
    let dir = socialteach_perception::models_dir();
    let missing: Vec<&str> = files
        .iter()
        .copied()
        .filter(|f| !dir.join(f).is_file())
        .collect();
    if missing.is_empty() {
        return Some(dir);
    }
    let why = format!(
        "{}: missing {} (run scripts/convert-models, or set SOCIALTEACH_MODELS)",
        dir.display(),
        missing.join(", ")
    );
    if std::env::var_os("SOCIALTEACH_REQUIRE_MODELS").is_some_and(|v| v == "1") {
        panic!("{why}");
    }
    eprintln!("skipped: {why}");
    None
}

/// A photo from `tests/data/` (see its PROVENANCE.md).
pub fn photo(name: &str) -> Rgb8Image {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    socialteach_formats::images::read_rgb(&path, None).unwrap()
}
