//! Hand selection (paper Sec. III D): which of the teacher's hands they look at.
//!
//! Two rules, each on the input it measures better on:
//! - a person our perception measured (a [`FaceLook`] on the skeleton: FaceMesh V2's head pose
//!   and blend shapes): the hand whose wrist lies nearer the gaze's direction in the image,
//!   seen from between the pupils ([`hand_by_gaze`]; validated on real faces labelled by the
//!   way they look, docs/social.md);
//! - any other skeleton (OpenPose's, the simulator's): the paper's calibrated RBF-SVM on the
//!   same 38-D face feature as mutual gaze, whose positive class is "looks towards the right
//!   hand".
//!
//! [`FaceLook`]: socialteach_types::FaceLook

use serde::{Deserialize, Serialize};
use socialteach_types::{Hand, Skeleton};

use socialteach_types::skeleton::{body, face};

use crate::cue_model::{CueKind, CueModel};
use crate::face_look::{look_gaze, FaceLookParams};
use crate::features::face_feature;
use crate::{Result, SocialError};

/// The selected hand and the confidence in it, in [0.5, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandChoice {
    /// The hand.
    pub hand: Hand,
    /// The calibrated probability of that hand.
    pub confidence: f64,
}

impl HandChoice {
    /// The more likely hand of a probability that it is the right one.
    fn of(p_right: f64) -> Self {
        if p_right >= 0.5 {
            HandChoice {
                hand: Hand::Right,
                confidence: p_right,
            }
        } else {
            HandChoice {
                hand: Hand::Left,
                confidence: 1.0 - p_right,
            }
        }
    }
}

/// Hand selection: the SVM on the teacher's face feature (right hand positive).
#[derive(Clone, Debug)]
pub struct HandSelector {
    model: CueModel,
    look: FaceLookParams,
}

impl HandSelector {
    /// The cue model behind the choice.
    pub fn model(&self) -> &CueModel {
        &self.model
    }

    /// A selector with `model` (checked to be a hand-selection model).
    pub fn new(model: CueModel) -> Result<Self> {
        if model.kind != CueKind::HandSelection {
            return Err(SocialError::ModelFile(format!(
                "a {} model cannot select hands",
                model.kind.name()
            )));
        }
        Ok(Self {
            model,
            look: FaceLookParams::default(),
        })
    }

    /// The hand the person looks towards; `None` without a usable face. A skeleton with a
    /// face look is judged by its gaze ([`hand_by_gaze`]), any other by the SVM.
    pub fn select(&self, sk: &Skeleton) -> Result<Option<HandChoice>> {
        if let Some(look) = &sk.look {
            return Ok(look_gaze(look, &self.look).and_then(|g| hand_by_gaze(sk, g.direction)));
        }
        let Some(f) = face_feature(sk) else {
            return Ok(None);
        };
        Ok(Some(HandChoice::of(self.model.probability_one(&f)?)))
    }
}

/// Width of the confidence's logistic in the difference of the two wrists' angles (degrees).
pub const GAZE_HAND_SOFTNESS_DEG: f64 = 10.0;

/// The hand whose wrist lies nearer the gaze's direction in the image (the camera-frame
/// direction's x and y, under weak perspective), seen from the middle of the pupils (the body's
/// eyes without a face); the confidence is a logistic in the difference of the two angles
/// ([`GAZE_HAND_SOFTNESS_DEG`]). `None` without both wrists (confidence > 0.1) or a gaze
/// that points straight at the camera.
pub fn hand_by_gaze(sk: &Skeleton, gaze_direction: [f64; 3]) -> Option<HandChoice> {
    let seen = |k: socialteach_types::Keypoint| k.c > 0.1 && k.x.is_finite() && k.y.is_finite();
    let (r, l) = match sk.face.as_deref() {
        Some(f) if seen(f[face::R_PUPIL]) && seen(f[face::L_PUPIL]) => {
            (f[face::R_PUPIL], f[face::L_PUPIL])
        }
        _ => (sk.body_kp(body::R_EYE), sk.body_kp(body::L_EYE)),
    };
    if !(seen(r) && seen(l)) {
        return None;
    }
    let eye = (0.5 * f64::from(r.x + l.x), 0.5 * f64::from(r.y + l.y));
    let d = (gaze_direction[0], gaze_direction[1]);
    let n = d.0.hypot(d.1);
    if n.is_nan() || n <= 1e-6 {
        return None;
    }
    let angle = |w: usize| -> Option<f64> {
        let k = sk.body_kp(w);
        if !seen(k) {
            return None;
        }
        let v = (f64::from(k.x) - eye.0, f64::from(k.y) - eye.1);
        let m = v.0.hypot(v.1);
        (m > 1e-9).then(|| {
            ((d.0 * v.0 + d.1 * v.1) / (n * m))
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
    };
    let (a_right, a_left) = (angle(body::R_WRIST)?, angle(body::L_WRIST)?);
    Some(HandChoice::of(
        1.0 / (1.0 + ((a_right - a_left) / GAZE_HAND_SOFTNESS_DEG).exp()),
    ))
}

#[cfg(test)]
mod gaze_tests {
    use super::*;
    use socialteach_types::{FaceLook, Keypoint};

    fn person() -> Skeleton {
        let mut sk = Skeleton::default();
        // Facing the camera: the subject's right side on the image's left.
        sk.body[body::R_EYE] = Keypoint::new(290.0, 100.0, 0.9);
        sk.body[body::L_EYE] = Keypoint::new(310.0, 100.0, 0.9);
        sk.body[body::R_WRIST] = Keypoint::new(220.0, 300.0, 0.9);
        sk.body[body::L_WRIST] = Keypoint::new(380.0, 300.0, 0.9);
        sk
    }

    #[test]
    fn the_gaze_picks_the_wrist_it_points_to() {
        let sk = person();
        // Down and to the image's left: the subject's right hand.
        let c = hand_by_gaze(&sk, [-0.4, 0.6, -0.7]).unwrap();
        assert_eq!(c.hand, Hand::Right);
        assert!(c.confidence > 0.9);
        let c = hand_by_gaze(&sk, [0.4, 0.6, -0.7]).unwrap();
        assert_eq!(c.hand, Hand::Left);
        // Straight at the camera: no direction in the image.
        assert!(hand_by_gaze(&sk, [0.0, 0.0, -1.0]).is_none());
        let mut hidden = sk.clone();
        hidden.body[body::L_WRIST] = Keypoint::MISSING;
        assert!(hand_by_gaze(&hidden, [0.4, 0.6, -0.7]).is_none());
    }

    #[test]
    fn a_skeleton_with_a_face_look_is_judged_by_its_gaze() {
        let mut sk = person();
        // The head turned down towards the image's right (the subject's left), eyes neutral.
        let (s, c) = (0.5f32, 0.75f32.sqrt());
        sk.look = Some(FaceLook {
            camera_from_head: [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]],
            eyes: [[0.0, 0.0, 0.0, 0.8]; 2],
        });
        let selector =
            HandSelector::new(crate::shipped::cue_model(CueKind::HandSelection).unwrap()).unwrap();
        assert_eq!(selector.select(&sk).unwrap().unwrap().hand, Hand::Left);
    }
}
