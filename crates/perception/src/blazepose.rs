//! MediaPipe BlazePose's 33 landmarks and their mapping onto OpenPose BODY_25.
//!
//! BlazePose (and OpenPose) name sides from the person's point of view: `left` is the person's
//! left hand, which a camera facing them sees on the image's right.
//!
//! | BODY_25 | from BlazePose |
//! |---|---|
//! | 0 nose | 0 nose |
//! | 1 neck | midpoint of 11 left and 12 right shoulder |
//! | 2-4 right shoulder, elbow, wrist | 12, 14, 16 |
//! | 5-7 left shoulder, elbow, wrist | 11, 13, 15 |
//! | 8 mid hip | midpoint of 23 left and 24 right hip |
//! | 9-11 right hip, knee, ankle | 24, 26, 28 |
//! | 12-14 left hip, knee, ankle | 23, 25, 27 |
//! | 15, 16 right, left eye | 5, 2 (eye centres) |
//! | 17, 18 right, left ear | 8, 7 |
//! | 19 left big toe, 22 right big toe | 31, 32 (foot index) |
//! | 20 left small toe, 23 right small toe | none (BlazePose has no small toe): missing |
//! | 21 left heel, 24 right heel | 29, 30 |
//!
//! A keypoint's confidence is the smaller of BlazePose's visibility and presence (both
//! probabilities); a midpoint's is the smaller of its two ends'.

use socialteach_types::skeleton::{body, BODY_25};
use socialteach_types::{Keypoint, Skeleton};

/// Landmarks BlazePose outputs for the body (it also outputs 6 auxiliary ones, not kept).
pub const LANDMARKS: usize = 33;

/// BlazePose landmark: nose.
pub const NOSE: usize = 0;
/// BlazePose landmark: left eye.
pub const LEFT_EYE: usize = 2;
/// BlazePose landmark: right eye.
pub const RIGHT_EYE: usize = 5;
/// BlazePose landmark: left ear.
pub const LEFT_EAR: usize = 7;
/// BlazePose landmark: right ear.
pub const RIGHT_EAR: usize = 8;
/// BlazePose landmark: left corner of the mouth.
pub const MOUTH_LEFT: usize = 9;
/// BlazePose landmark: right corner of the mouth.
pub const MOUTH_RIGHT: usize = 10;
/// BlazePose landmark: left shoulder.
pub const LEFT_SHOULDER: usize = 11;
/// BlazePose landmark: right shoulder.
pub const RIGHT_SHOULDER: usize = 12;
/// BlazePose landmark: left elbow.
pub const LEFT_ELBOW: usize = 13;
/// BlazePose landmark: right elbow.
pub const RIGHT_ELBOW: usize = 14;
/// BlazePose landmark: left wrist.
pub const LEFT_WRIST: usize = 15;
/// BlazePose landmark: right wrist.
pub const RIGHT_WRIST: usize = 16;
/// BlazePose landmark: left hip.
pub const LEFT_HIP: usize = 23;
/// BlazePose landmark: right hip.
pub const RIGHT_HIP: usize = 24;
/// BlazePose landmark: left knee.
pub const LEFT_KNEE: usize = 25;
/// BlazePose landmark: right knee.
pub const RIGHT_KNEE: usize = 26;
/// BlazePose landmark: left ankle.
pub const LEFT_ANKLE: usize = 27;
/// BlazePose landmark: right ankle.
pub const RIGHT_ANKLE: usize = 28;
/// BlazePose landmark: left heel.
pub const LEFT_HEEL: usize = 29;
/// BlazePose landmark: right heel.
pub const RIGHT_HEEL: usize = 30;
/// BlazePose landmark: left foot index.
pub const LEFT_FOOT_INDEX: usize = 31;
/// BlazePose landmark: right foot index.
pub const RIGHT_FOOT_INDEX: usize = 32;

/// One BlazePose landmark in image pixels; `visibility` and `presence` are probabilities.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Landmark {
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
    /// Depth relative to the hips, in the same scale as x (BlazePose's convention).
    pub z: f32,
    /// Probability that the landmark is visible (not occluded).
    pub visibility: f32,
    /// Probability that it is in the image.
    pub presence: f32,
}

impl Landmark {
    fn keypoint(&self) -> Keypoint {
        Keypoint::new(self.x, self.y, self.visibility.min(self.presence))
    }
}

/// BODY_25 index <- BlazePose index, for the keypoints taken directly.
const DIRECT: [(usize, usize); 20] = [
    (body::NOSE, NOSE),
    (body::R_SHOULDER, RIGHT_SHOULDER),
    (body::R_ELBOW, RIGHT_ELBOW),
    (body::R_WRIST, RIGHT_WRIST),
    (body::L_SHOULDER, LEFT_SHOULDER),
    (body::L_ELBOW, LEFT_ELBOW),
    (body::L_WRIST, LEFT_WRIST),
    (body::R_HIP, RIGHT_HIP),
    (10, RIGHT_KNEE),
    (11, RIGHT_ANKLE),
    (body::L_HIP, LEFT_HIP),
    (13, LEFT_KNEE),
    (14, LEFT_ANKLE),
    (body::R_EYE, RIGHT_EYE),
    (body::L_EYE, LEFT_EYE),
    (body::R_EAR, RIGHT_EAR),
    (body::L_EAR, LEFT_EAR),
    (19, LEFT_FOOT_INDEX),
    (21, LEFT_HEEL),
    (22, RIGHT_FOOT_INDEX),
];

fn midpoint(a: &Landmark, b: &Landmark) -> Keypoint {
    let (ka, kb) = (a.keypoint(), b.keypoint());
    Keypoint::new((ka.x + kb.x) / 2.0, (ka.y + kb.y) / 2.0, ka.c.min(kb.c))
}

/// The OpenPose BODY_25 skeleton of one BlazePose result (no face or hands).
pub fn to_body25(lm: &[Landmark; LANDMARKS]) -> Skeleton {
    let mut body = [Keypoint::MISSING; BODY_25];
    for (to, from) in DIRECT {
        body[to] = lm[from].keypoint();
    }
    body[24] = lm[RIGHT_HEEL].keypoint();
    body[body::NECK] = midpoint(&lm[LEFT_SHOULDER], &lm[RIGHT_SHOULDER]);
    body[body::MID_HIP] = midpoint(&lm[LEFT_HIP], &lm[RIGHT_HIP]);
    Skeleton {
        body,
        ..Skeleton::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_sides_and_midpoints() {
        let mut lm = [Landmark::default(); LANDMARKS];
        for (i, l) in lm.iter_mut().enumerate() {
            *l = Landmark {
                x: i as f32 * 10.0,
                y: i as f32,
                z: 0.0,
                visibility: 0.9,
                presence: 0.8,
            };
        }
        let s = to_body25(&lm);
        assert_eq!(s.body[body::R_WRIST].x, RIGHT_WRIST as f32 * 10.0);
        assert_eq!(s.body[body::L_WRIST].x, LEFT_WRIST as f32 * 10.0);
        assert_eq!(s.body[body::R_EYE].x, RIGHT_EYE as f32 * 10.0);
        assert_eq!(s.body[24].x, RIGHT_HEEL as f32 * 10.0);
        assert_eq!(s.body[body::NECK].x, (110.0 + 120.0) / 2.0);
        assert_eq!(s.body[body::MID_HIP].y, (23.0 + 24.0) / 2.0);
        assert_eq!(s.body[body::NOSE].c, 0.8);
        // No small toes in BlazePose.
        assert_eq!(s.body[20], Keypoint::MISSING);
        assert_eq!(s.body[23], Keypoint::MISSING);
        assert!(s.face.is_none() && s.hand_left.is_none());
    }
}
