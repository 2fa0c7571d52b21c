//! Face crops from keypoints, and the embedder that turns a crop into an identity vector.

use socialteach_types::skeleton::body;
use socialteach_types::{BBox, Rgb8Image, Skeleton};

use crate::Result;

/// Keypoints below this confidence are ignored.
const MIN_CONFIDENCE: f32 = 0.1;

/// The face box of a skeleton in a `width` x `height` image: the detected face-70 keypoints
/// grown by 20 % per side; without the face part, a square around the nose sized by the
/// ear-to-ear (or eye-to-eye) distance. Clipped to the image; `None` when too little is seen or
/// the box is under 8 px.
pub fn face_box(sk: &Skeleton, width: u32, height: u32) -> Option<BBox> {
    let pts: Vec<(f32, f32)> = sk
        .face
        .iter()
        .flat_map(|f| f.iter())
        .filter(|k| k.is_detected(MIN_CONFIDENCE) && k.x.is_finite() && k.y.is_finite())
        .map(|k| (k.x, k.y))
        .collect();
    let b = if pts.len() >= 10 {
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for (x, y) in pts {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
        let (mx, my) = (0.2 * (x1 - x0), 0.2 * (y1 - y0));
        BBox::new(
            f64::from(x0 - mx),
            f64::from(y0 - my),
            f64::from(x1 + mx),
            f64::from(y1 + my),
        )
        .ok()?
    } else {
        let kp = |i| {
            let k = sk.body_kp(i);
            (k.is_detected(MIN_CONFIDENCE) && k.x.is_finite() && k.y.is_finite())
                .then_some((k.x, k.y))
        };
        let nose = kp(body::NOSE)?;
        let span = match (
            kp(body::R_EAR),
            kp(body::L_EAR),
            kp(body::R_EYE),
            kp(body::L_EYE),
        ) {
            (Some(a), Some(b), _, _) => 1.2 * (a.0 - b.0).hypot(a.1 - b.1),
            (_, _, Some(a), Some(b)) => 2.5 * (a.0 - b.0).hypot(a.1 - b.1),
            _ => return None,
        };
        BBox::new(
            f64::from(nose.0 - span / 2.0),
            f64::from(nose.1 - 0.6 * span),
            f64::from(nose.0 + span / 2.0),
            f64::from(nose.1 + 0.4 * span),
        )
        .ok()?
    };
    let b = b.clip(width, height)?;
    (b.width() >= 8.0 && b.height() >= 8.0).then_some(b)
}

/// Turns a person's face into an identity embedding, compared by Euclidean distance. The CNN
/// embedder (dlib's ResNet, aligned on the 68 face points) is `socialteach-perception`'s
/// `embed::FaceEmbedder`; simulated sessions carry embeddings.
pub trait FaceEmbedder {
    /// Length of the embeddings.
    fn dim(&self) -> usize;
    /// The embedding of `person`'s face in `rgb`; `None` when their keypoints do not place a
    /// face well enough for this embedder.
    fn embed(&mut self, rgb: &Rgb8Image, person: &Skeleton) -> Result<Option<Vec<f32>>>;
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::Keypoint;

    #[test]
    fn box_from_ears_and_clipping() {
        let mut sk = Skeleton::default();
        assert!(face_box(&sk, 640, 480).is_none());
        sk.body[body::NOSE] = Keypoint::new(100.0, 100.0, 0.9);
        sk.body[body::R_EAR] = Keypoint::new(80.0, 95.0, 0.9);
        sk.body[body::L_EAR] = Keypoint::new(120.0, 95.0, 0.9);
        let b = face_box(&sk, 640, 480).unwrap();
        assert!(
            (b.width() - 48.0).abs() < 0.5 && (b.x0 - 76.0).abs() < 0.5,
            "{b:?}"
        );
        sk.body[body::NOSE] = Keypoint::new(5.0, 5.0, 0.9);
        let c = face_box(&sk, 640, 480).unwrap();
        assert!(c.x0 >= 0.0 && c.y0 >= 0.0);
    }
}
