//! The 19 face keypoints and their normalised feature, shared by mutual gaze and hand
//! selection.
//!
//! From hsp-iit/mutual-gaze-classifier-demo (Lombardi 2022): BODY_25 indices [0, 15, 16, 17,
//! 18] (nose, eyes, ears) and face-70 indices [36..47, 68, 69] (eye contours, pupils). A joint
//! is valid when it is not at (0, 0) and its confidence is > 0.1. Offsets from the centroid of
//! the valid joints are divided by the largest joint-to-centroid distance; invalid joints are
//! (0, 0). The classifier input is the 38 values (x * c, y * c).

use socialteach_types::skeleton::body;
use socialteach_types::{Keypoint, Skeleton};

/// Number of keypoints in the feature.
pub const N_JOINTS: usize = 19;
/// Length of the classifier input: (x * c, y * c) per joint.
pub const N_FEATURES: usize = 2 * N_JOINTS;
/// A joint counts when its confidence is above this.
pub const MIN_CONFIDENCE: f32 = 0.1;
/// At least this many valid joints are needed for a feature.
pub const MIN_VALID_JOINTS: usize = 3;

const BODY_JOINTS: [usize; 5] = [
    body::NOSE,
    body::R_EYE,
    body::L_EYE,
    body::R_EAR,
    body::L_EAR,
];
const FACE_JOINTS: [usize; 14] = [36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 68, 69];

/// The 19 keypoints in feature order (face keypoints missing when the face part is absent).
pub fn face_joints(sk: &Skeleton) -> [Keypoint; N_JOINTS] {
    let mut out = [Keypoint::MISSING; N_JOINTS];
    for (o, &i) in out.iter_mut().zip(&BODY_JOINTS) {
        *o = sk.body_kp(i);
    }
    for (o, &i) in out[BODY_JOINTS.len()..].iter_mut().zip(&FACE_JOINTS) {
        *o = sk.face_kp(i);
    }
    out
}

/// A keypoint counts: not at (0, 0), finite, confidence above [`MIN_CONFIDENCE`].
pub(crate) fn valid(k: &Keypoint) -> bool {
    !(k.x == 0.0 && k.y == 0.0) && k.c > MIN_CONFIDENCE && k.x.is_finite() && k.y.is_finite()
}

/// The normalised, confidence-weighted 38-D feature of a skeleton's face; `None` when fewer
/// than [`MIN_VALID_JOINTS`] joints are valid (the face is not seen well enough to judge).
pub fn face_feature(sk: &Skeleton) -> Option<[f64; N_FEATURES]> {
    let joints = face_joints(sk);
    let valid_joints: Vec<&Keypoint> = joints.iter().filter(|k| valid(k)).collect();
    if valid_joints.len() < MIN_VALID_JOINTS {
        return None;
    }
    let n = valid_joints.len() as f64;
    let cx = valid_joints.iter().map(|k| f64::from(k.x)).sum::<f64>() / n;
    let cy = valid_joints.iter().map(|k| f64::from(k.y)).sum::<f64>() / n;
    let scale = valid_joints
        .iter()
        .map(|k| (f64::from(k.x) - cx).hypot(f64::from(k.y) - cy))
        .fold(0.0, f64::max);
    if scale <= 0.0 {
        return None;
    }
    let mut out = [0.0; N_FEATURES];
    for (i, k) in joints.iter().enumerate() {
        if valid(k) {
            // Some pose models report confidences above 1: weigh them as 1.
            let c = f64::from(k.c).min(1.0);
            out[2 * i] = (f64::from(k.x) - cx) / scale * c;
            out[2 * i + 1] = (f64::from(k.y) - cy) / scale * c;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(dx: f32) -> Skeleton {
        let mut sk = Skeleton::default();
        sk.body[body::NOSE] = Keypoint::new(100.0 + dx, 100.0, 0.9);
        sk.body[body::R_EYE] = Keypoint::new(90.0, 90.0, 0.9);
        sk.body[body::L_EYE] = Keypoint::new(110.0, 90.0, 0.9);
        sk.body[body::R_EAR] = Keypoint::new(80.0, 95.0, 0.05);
        sk
    }

    #[test]
    fn confidences_above_one_weigh_as_one() {
        let a = face(0.0);
        let mut b = face(0.0);
        b.body[body::NOSE].c = 1.0;
        let mut c = face(0.0);
        c.body[body::NOSE].c = 1.7;
        assert_eq!(face_feature(&b), face_feature(&c));
        assert_ne!(face_feature(&a), face_feature(&c));
    }

    #[test]
    fn invariant_to_translation_and_scale() {
        let a = face(0.0);
        let mut b = face(0.0);
        for k in b.body.iter_mut() {
            if k.c > 0.0 {
                k.x = 3.0 * k.x + 50.0;
                k.y = 3.0 * k.y - 20.0;
            }
        }
        let (fa, fb) = (face_feature(&a).unwrap(), face_feature(&b).unwrap());
        for (x, y) in fa.iter().zip(&fb) {
            assert!((x - y).abs() < 1e-9);
        }
        // The farthest valid joint is at distance 1 (times its confidence).
        let max = (0..N_JOINTS)
            .map(|i| fa[2 * i].hypot(fa[2 * i + 1]))
            .fold(0.0, f64::max);
        assert!((max - 0.9).abs() < 1e-6, "{max}");
        // The ear below the confidence threshold is (0, 0).
        assert_eq!((fa[6], fa[7]), (0.0, 0.0));
        assert_ne!(face_feature(&face(5.0)).unwrap(), fa);
    }

    #[test]
    fn too_few_joints_is_none() {
        let mut sk = Skeleton::default();
        sk.body[body::NOSE] = Keypoint::new(100.0, 100.0, 0.9);
        sk.body[body::R_EYE] = Keypoint::new(90.0, 90.0, 0.9);
        assert!(face_feature(&sk).is_none());
        sk.body[body::L_EYE] = Keypoint::new(f32::NAN, 90.0, 0.9);
        assert!(face_feature(&sk).is_none());
    }
}
