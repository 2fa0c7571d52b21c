//! A person's 2-D keypoints in the OpenPose layout: BODY_25 body, face-70 (iBUG-68 + 2 pupils),
//! left and right hand-21.
//!
//! A keypoint OpenPose did not find is `(0, 0, 0)`; a part OpenPose was not asked for (face or
//! hands disabled, empty arrays in its JSON) is `None` here and reads as all-missing.

use serde::{Deserialize, Serialize};

/// Number of body keypoints in BODY_25.
pub const BODY_25: usize = 25;
/// Number of face keypoints (iBUG-68 + left/right pupil).
pub const FACE_70: usize = 70;
/// Number of keypoints per hand.
pub const HAND_21: usize = 21;

/// BODY_25 part names in index order, as OpenPose's `poseParameters.cpp` and yarpOpenPose's
/// `target:o` bottle spell them.
pub const BODY_25_NAMES: [&str; BODY_25] = [
    "Nose",
    "Neck",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LShoulder",
    "LElbow",
    "LWrist",
    "MidHip",
    "RHip",
    "RKnee",
    "RAnkle",
    "LHip",
    "LKnee",
    "LAnkle",
    "REye",
    "LEye",
    "REar",
    "LEar",
    "LBigToe",
    "LSmallToe",
    "LHeel",
    "RBigToe",
    "RSmallToe",
    "RHeel",
];

/// BODY_25 indices used across the project.
/// The BODY_25 limbs (keypoint pairs) drawn over images: torso, arms, legs, face.
pub const BODY_25_LIMBS: [(usize, usize); 18] = [
    (1, 8),
    (1, 2),
    (2, 3),
    (3, 4),
    (1, 5),
    (5, 6),
    (6, 7),
    (8, 9),
    (9, 10),
    (10, 11),
    (8, 12),
    (12, 13),
    (13, 14),
    (1, 0),
    (0, 15),
    (15, 17),
    (0, 16),
    (16, 18),
];

/// BODY_25 indices used across the project.
pub mod body {
    /// Nose.
    pub const NOSE: usize = 0;
    /// Neck.
    pub const NECK: usize = 1;
    /// Right shoulder.
    pub const R_SHOULDER: usize = 2;
    /// Right elbow.
    pub const R_ELBOW: usize = 3;
    /// Right wrist.
    pub const R_WRIST: usize = 4;
    /// Left shoulder.
    pub const L_SHOULDER: usize = 5;
    /// Left elbow.
    pub const L_ELBOW: usize = 6;
    /// Left wrist.
    pub const L_WRIST: usize = 7;
    /// Mid hip.
    pub const MID_HIP: usize = 8;
    /// Right hip.
    pub const R_HIP: usize = 9;
    /// Left hip.
    pub const L_HIP: usize = 12;
    /// Right eye.
    pub const R_EYE: usize = 15;
    /// Left eye.
    pub const L_EYE: usize = 16;
    /// Right ear.
    pub const R_EAR: usize = 17;
    /// Left ear.
    pub const L_EAR: usize = 18;
}

/// Face-70 indices used across the project (iBUG-68 numbering, pupils appended).
pub mod face {
    /// First and last index of the right eye contour (iBUG 36..=41).
    pub const R_EYE_CONTOUR: std::ops::RangeInclusive<usize> = 36..=41;
    /// First and last index of the left eye contour (iBUG 42..=47).
    pub const L_EYE_CONTOUR: std::ops::RangeInclusive<usize> = 42..=47;
    /// Right pupil.
    pub const R_PUPIL: usize = 68;
    /// Left pupil.
    pub const L_PUPIL: usize = 69;
}

/// One keypoint: pixel coordinates and OpenPose confidence (`0` = not detected).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Keypoint {
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
    /// Confidence (0: not detected).
    pub c: f32,
}

impl Keypoint {
    /// The value OpenPose writes for a keypoint it did not find.
    pub const MISSING: Keypoint = Keypoint {
        x: 0.0,
        y: 0.0,
        c: 0.0,
    };

    /// A keypoint at `(x, y)` with confidence `c`.
    pub const fn new(x: f32, y: f32, c: f32) -> Self {
        Self { x, y, c }
    }

    /// Detected with confidence above `min_c` (and so usable).
    pub fn is_detected(&self, min_c: f32) -> bool {
        self.c > min_c
    }
}

/// One of a person's hands (the person's own left / right).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hand {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

impl Hand {
    /// `left` / `right`.
    pub fn name(self) -> &'static str {
        match self {
            Hand::Left => "left",
            Hand::Right => "right",
        }
    }

    /// The BODY_25 wrist keypoint of this hand.
    pub fn wrist(self) -> usize {
        match self {
            Hand::Left => body::L_WRIST,
            Hand::Right => body::R_WRIST,
        }
    }
}

impl std::str::FromStr for Hand {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "left" => Ok(Hand::Left),
            "right" => Ok(Hand::Right),
            other => Err(format!("hand is {other:?}; expected left or right")),
        }
    }
}

/// Where a face looks, as a face landmarker measures it: the head's rotation (FaceMesh V2's 3-D
/// points fitted to MediaPipe's canonical face) and each eye's direction in the head (the
/// blend-shape model's `eyeLook*` scores). The social cues turn it into a gaze direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaceLook {
    /// The head's rotation, row-major: column `j` is the head's axis `j` in the camera's frame
    /// (x right, y down, z away from the camera). The head's axes are the camera's for a face
    /// that looks straight into it: x to the subject's left, y down, z into the head.
    pub camera_from_head: [[f32; 3]; 3],
    /// The subject's right eye, then the left: how much each looks in (towards the nose), out,
    /// up and down, each in [0, 1] (`eyeLookIn/Out/Up/Down`).
    pub eyes: [[f32; 4]; 2],
}

/// One person's keypoints.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    /// The 25 body keypoints.
    pub body: [Keypoint; BODY_25],
    /// The 70 face keypoints, when the face was detected.
    pub face: Option<Box<[Keypoint; FACE_70]>>,
    /// The 21 left-hand keypoints, when detected.
    pub hand_left: Option<Box<[Keypoint; HAND_21]>>,
    /// The 21 right-hand keypoints, when detected.
    pub hand_right: Option<Box<[Keypoint; HAND_21]>>,
    /// Where the face looks, when a face landmarker measured it (not in OpenPose's output).
    pub look: Option<FaceLook>,
    /// The person's track: the same number from frame to frame while perception follows them
    /// (OpenPose's `person_id`); `None` when frames are perceived one by one.
    pub id: Option<u32>,
}

impl Default for Skeleton {
    fn default() -> Self {
        Self {
            body: [Keypoint::MISSING; BODY_25],
            face: None,
            hand_left: None,
            hand_right: None,
            look: None,
            id: None,
        }
    }
}

impl Skeleton {
    /// Body keypoint `i` (BODY_25 index); missing when out of range.
    pub fn body_kp(&self, i: usize) -> Keypoint {
        self.body.get(i).copied().unwrap_or(Keypoint::MISSING)
    }

    /// Face keypoint `i` (face-70 index); missing when the face part is absent or out of range.
    pub fn face_kp(&self, i: usize) -> Keypoint {
        self.face
            .as_ref()
            .and_then(|f| f.get(i).copied())
            .unwrap_or(Keypoint::MISSING)
    }

    /// Every keypoint of the person (body, face, left hand, right hand).
    pub fn all_keypoints(&self) -> impl Iterator<Item = &Keypoint> {
        self.body
            .iter()
            .chain(self.face.iter().flat_map(|f| f.iter()))
            .chain(self.hand_left.iter().flat_map(|h| h.iter()))
            .chain(self.hand_right.iter().flat_map(|h| h.iter()))
    }

    /// Number of keypoints with confidence `> min_c`.
    pub fn count_detected(&self, min_c: f32) -> usize {
        self.all_keypoints()
            .filter(|k| k.is_detected(min_c))
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_indices() {
        assert_eq!(BODY_25_NAMES[body::R_WRIST], "RWrist");
        assert_eq!(BODY_25_NAMES[body::L_WRIST], "LWrist");
        assert_eq!(BODY_25_NAMES[body::MID_HIP], "MidHip");
        assert_eq!(BODY_25_NAMES[body::L_EAR], "LEar");
        assert_eq!(BODY_25_NAMES[24], "RHeel");
    }

    #[test]
    fn missing_parts_read_as_missing() {
        let mut s = Skeleton::default();
        assert_eq!(s.face_kp(face::L_PUPIL), Keypoint::MISSING);
        assert_eq!(s.body_kp(99), Keypoint::MISSING);
        s.body[body::NOSE] = Keypoint::new(320.0, 100.0, 0.9);
        let mut f = Box::new([Keypoint::MISSING; FACE_70]);
        f[face::R_PUPIL] = Keypoint::new(310.0, 95.0, 0.05);
        s.face = Some(f);
        assert_eq!(s.count_detected(0.0), 2);
        assert_eq!(s.count_detected(0.1), 1);
        assert_eq!(s.all_keypoints().count(), BODY_25 + FACE_70);
    }
}
