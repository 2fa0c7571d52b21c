//! The converted models built into the binary (feature `shipped-models`, on in the default
//! `socialteach` build), so that `cargo install` gives a binary that perceives from any folder.
//! They are the files of the repository's `models/perception/` (licences and provenance in
//! its `PROVENANCE.md`), byte for byte.

macro_rules! shipped {
    ($($name:literal),* $(,)?) => {
        /// The bytes of the shipped model file `name`.
        pub(crate) fn bytes(name: &str) -> Option<&'static [u8]> {
            match name {
                $($name => Some(include_bytes!(concat!("../../../models/perception/", $name))),)*
                _ => None,
            }
        }

        /// The names of the shipped model files.
        pub const NAMES: &[&str] = &[$($name),*];
    };
}

shipped!(
    "pose_detection.onnx",
    "pose_landmark_full.onnx",
    "pose_landmark_lite.onnx",
    "face_landmarks_detector.onnx",
    "face_blendshapes.onnx",
    "face_detection_short_range.onnx",
    "face_recognition.onnx",
    "centernet.onnx",
);

#[cfg(test)]
mod tests {
    #[test]
    fn the_shipped_models_are_the_repositorys_files() -> std::io::Result<()> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/perception");
        for name in super::NAMES {
            let on_disk = std::fs::read(dir.join(name))?;
            assert!(super::bytes(name) == Some(on_disk.as_slice()), "{name}");
        }
        assert!(super::bytes("nonexistent.onnx").is_none());
        Ok(())
    }
}
