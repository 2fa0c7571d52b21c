//! Face identity embeddings: dlib's face-recognition ResNet (`dlib_face_recognition_resnet_model_v1`,
//! 128-D, trained for a Euclidean distance of about 0.6 between different people) in the port
//! of face-api.js (`@vladmandic/face-api`, whose weights and network code ship in the npm
//! package), converted to `face_recognition.onnx` by `scripts/convert-models` and checked
//! against face-api.js itself.
//!
//! Alignment as face-api.js does it by default: the box around the 68 face points grown by
//! a fifth of its width and height, padded to a square with black (the box centred), resized
//! to 150 x 150 (bilinear); the network takes RGB in 0..255 and subtracts its mean itself.

use std::path::Path;

use socialteach_types::{Keypoint, Rgb8Image, Skeleton};

use crate::crop::{crop, Region};
use crate::runtime::{self, Plan};
use crate::{PerceptionError, Result};

/// The name faces files and teacher models give this embedder's embedding space: dlib's
/// face-recognition ResNet as ported by face-api.js 1.7.15 (`face_recognition.onnx`).
pub const EMBEDDER: &str = crate::FACE_EMBEDDER;

/// Length of an embedding.
pub const DIM: usize = 128;
const SIDE: u32 = 150;

/// The face embedder (dlib's ResNet, 128-D) on aligned face crops.
pub struct FaceEmbedder {
    plan: Plan,
}

impl std::fmt::Debug for FaceEmbedder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FaceEmbedder")
    }
}

/// The aligned face box `(x0, y0, x1, y1)` of the 68 face points (those with confidence > 0).
pub fn face_box(face: &[Keypoint]) -> Option<(f32, f32, f32, f32)> {
    let seen: Vec<&Keypoint> = face.iter().take(68).filter(|k| k.c > 0.0).collect();
    if seen.len() < 20 {
        return None;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for k in seen {
        (x0, y0, x1, y1) = (x0.min(k.x), y0.min(k.y), x1.max(k.x), y1.max(k.y));
    }
    let (pw, ph) = (0.2 * (x1 - x0), 0.2 * (y1 - y0));
    let b = (x0 - pw / 2.0, y0 - ph / 2.0, x1 + pw / 2.0, y1 + ph / 2.0);
    (b.2 - b.0 > 4.0 && b.3 - b.1 > 4.0).then_some(b)
}

/// Euclidean distance between two embeddings.
pub fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

impl FaceEmbedder {
    /// Loads `face_recognition.onnx` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::from_models(&crate::Models::Dir(dir.to_path_buf()))
    }

    /// Loads `face_recognition.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self {
            plan: runtime::load_named(models, "face_recognition.onnx")?,
        })
    }

    /// The embedding of the face whose face-70 keypoints are `face`.
    pub fn embed(&self, rgb: &Rgb8Image, face: &[Keypoint]) -> Result<Vec<f32>> {
        let (x0, y0, x1, y1) = face_box(face).ok_or(PerceptionError::FaceKeypoints)?;
        // Padded to a square around the box's centre; what lies outside the box is black.
        let (w, h) = (x1 - x0, y1 - y0);
        let side = w.max(h);
        let region = Region {
            centre: ((x0 + x1) / 2.0, (y0 + y1) / 2.0),
            size: side,
            angle: 0.0,
        };
        let map = region.map(SIDE, false);
        let mut data = crop(rgb, &map, SIDE, (0.0, 255.0));
        let scale = SIDE as f32 / side;
        let (bx0, bx1) = ((side - w) / 2.0 * scale, (side + w) / 2.0 * scale);
        let (by0, by1) = ((side - h) / 2.0 * scale, (side + h) / 2.0 * scale);
        for v in 0..SIDE {
            for u in 0..SIDE {
                let (cu, cv) = (u as f32 + 0.5, v as f32 + 0.5);
                if cu < bx0 || cu > bx1 || cv < by0 || cv > by1 {
                    let i = ((v * SIDE + u) * 3) as usize;
                    data[i..i + 3].fill(0.0);
                }
            }
        }
        let out = runtime::run(&self.plan, data, SIDE, "face embedding")?;
        match out.into_iter().next() {
            Some(e) if e.len() == DIM => Ok(e),
            _ => Err(runtime::unexpected("face embedding")),
        }
    }
}

/// The social crate's embedder interface: the face-70 keypoints of the skeleton (as
/// `perception::face` gives them) align the face.
impl socialteach_social::face::FaceEmbedder for FaceEmbedder {
    fn dim(&self) -> usize {
        DIM
    }

    fn embed(
        &mut self,
        rgb: &Rgb8Image,
        person: &Skeleton,
    ) -> socialteach_social::Result<Option<Vec<f32>>> {
        let Some(face) = person.face.as_ref() else {
            return Ok(None);
        };
        if face_box(&face[..]).is_none() {
            return Ok(None);
        }
        FaceEmbedder::embed(self, rgb, &face[..])
            .map(Some)
            .map_err(|e| socialteach_social::SocialError::Embedding(Box::new(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_face_box_is_the_points_box_grown_by_a_fifth() {
        let mut face = vec![Keypoint::MISSING; 70];
        for (i, k) in face.iter_mut().take(68).enumerate() {
            *k = Keypoint::new(
                100.0 + (i % 10) as f32 * 10.0,
                50.0 + (i / 10) as f32 * 10.0,
                0.9,
            );
        }
        let (x0, y0, x1, y1) = face_box(&face).unwrap();
        // Points span x 100..190 and y 50..110.
        assert!((x0 - 91.0).abs() < 1e-4 && (x1 - 199.0).abs() < 1e-4);
        assert!((y0 - 44.0).abs() < 1e-4 && (y1 - 116.0).abs() < 1e-4);
        assert!(face_box(&face[..10]).is_none());
        assert_eq!(distance(&[0.0, 3.0], &[4.0, 0.0]), 5.0);
    }
}
