//! Banks of other people's faces, the negatives of teacher recognition, each with the embedder
//! that made it: a recogniser compares faces of one embedding space only.
//!
//! - [`FaceBank::real`]: dlib embeddings (the embedder of `socialteach perceive`) of real
//!   people's faces, `models/face-negatives-dlib.json` (built into every binary; made by
//!   `scripts/make_face_bank.py` from a photo of the npm package `@vladmandic/human`, MIT).
//! - The simulator's bank (synthetic identities) lives in `socialteach_sim::faces`; its
//!   embedder is [`SIMULATOR_EMBEDDER`]. It serves simulated sessions only.

use serde::Deserialize;

use crate::{Result, SocialError};

/// The embedder name of the simulator's synthetic embeddings.
pub const SIMULATOR_EMBEDDER: &str = "socialteach-sim";
/// The embedder of the real bank's faces (and of `socialteach perceive`'s): dlib's ResNet as
/// ported by face-api.js 1.7.15.
pub const REAL_EMBEDDER: &str = "dlib-resnet/face-api-1.7.15";

const REAL: &str = include_str!("../../../models/face-negatives-dlib.json");

/// Other people's face embeddings and the network that made them.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct FaceBank {
    /// The embedder the embeddings came from (its name in faces files).
    pub embedder: String,
    /// Where the faces came from, and their licence.
    #[serde(default)]
    pub provenance: String,
    /// One embedding per face.
    pub embeddings: Vec<Vec<f32>>,
}

impl FaceBank {
    /// The shipped bank of real people's dlib embeddings.
    pub fn real() -> Result<FaceBank> {
        serde_json::from_str(REAL)
            .map_err(|e| SocialError::ModelFile(format!("models/face-negatives-dlib.json: {e}")))
    }

    /// A bank of `embeddings` by the simulator.
    pub fn simulator(embeddings: Vec<Vec<f32>>) -> FaceBank {
        FaceBank {
            embedder: SIMULATOR_EMBEDDER.into(),
            provenance: "socialteach_sim::faces::recogniser_negatives".into(),
            embeddings,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_real_bank_is_dlib_embeddings_of_over_a_hundred_faces() {
        let b = FaceBank::real().unwrap();
        assert_eq!(b.embedder, "dlib-resnet/face-api-1.7.15");
        assert!(b.embeddings.len() >= 100, "{}", b.embeddings.len());
        assert!(b.embeddings.iter().all(|e| e.len() == 128));
        assert!(b.embeddings.iter().flatten().all(|v| v.is_finite()));
        // Mostly different people: the median distance between two of its faces is over
        // dlib's different-person distance of 0.6.
        let mut d = Vec::new();
        for (i, a) in b.embeddings.iter().enumerate() {
            for c in &b.embeddings[i + 1..] {
                d.push(
                    a.iter()
                        .zip(c)
                        .map(|(x, y)| (x - y).powi(2))
                        .sum::<f32>()
                        .sqrt(),
                );
            }
        }
        d.sort_by(f32::total_cmp);
        assert!(d[d.len() / 2] > 0.6, "median distance {}", d[d.len() / 2]);
    }

    #[test]
    fn a_recogniser_refuses_faces_of_another_embedder_naming_both() {
        let r = crate::TeacherRecognizer::with_bank(Default::default(), &FaceBank::real().unwrap())
            .unwrap();
        assert_eq!(r.embedder(), Some("dlib-resnet/face-api-1.7.15"));
        assert!(r.check_embedder("dlib-resnet/face-api-1.7.15", "x").is_ok());
        let e = r
            .check_embedder(SIMULATOR_EMBEDDER, "session s")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("session s") && e.contains(SIMULATOR_EMBEDDER) && e.contains("dlib"),
            "{e}"
        );
    }
}
