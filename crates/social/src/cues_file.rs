//! `NAME_cues.json`: what the social cues say of each person of an image, beside OpenPose's
//! `NAME_keypoints.json` (`socialteach perceive --images`):
//!
//! ```json
//! {"estimator": "face-look", "people": [{"eye_contact": 0.93, "gaze_angle_deg": 4.3,
//!   "gaze_yaw_deg": -2.1, "gaze_pitch_deg": 3.7, "head_yaw_deg": 12.0, ...}]}
//! ```
//!
//! One entry per person in the keypoint file's order; `eye_contact` is the probability in
//! [0, 1] the given estimator gives (the one the teaching loop uses on that input), `null` when
//! the face is not seen well enough to judge.

use std::path::Path;

use serde::{Deserialize, Serialize};
use socialteach_types::Skeleton;

use crate::face_look::{skeleton_look, yaw_pitch};
use crate::gaze::GazeEstimator;
use crate::gaze_ray::{skeleton_contact, GazeRayParams};
use crate::{Result, SocialError};

/// One person's entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PersonCues {
    /// The eye-contact probability, `null` without a usable face.
    pub eye_contact: Option<f64>,
    /// Whether that probability is over the decision threshold (0.5).
    pub looks_at_camera: Option<bool>,
    /// The gaze's angle to the line back to the camera (degrees): the face look's with the
    /// `face-look` estimator, else the geometric gaze ray's.
    pub gaze_angle_deg: Option<f64>,
    /// The gaze direction in the camera's frame (x right, y down, z away from the camera).
    pub gaze_direction: Option<[f64; 3]>,
    /// The gaze's yaw (degrees, positive towards the image's right, 0 towards the camera).
    pub gaze_yaw_deg: Option<f64>,
    /// The gaze's pitch (degrees, positive up).
    pub gaze_pitch_deg: Option<f64>,
    /// The head's angle to the camera (degrees).
    pub head_angle_deg: Option<f64>,
    /// The head's yaw (degrees, as the gaze's; the face look only).
    pub head_yaw_deg: Option<f64>,
    /// The head's pitch (degrees, as the gaze's; the face look only).
    pub head_pitch_deg: Option<f64>,
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CuesFile {
    /// `face-look`, `gaze-ray` or `svm`.
    pub estimator: String,
    /// One entry per person, in the keypoint file's order.
    pub people: Vec<PersonCues>,
}

/// The cues of each skeleton by `estimator`; the gaze's geometry is the face look's with the
/// `face-look` estimator, the gaze ray's otherwise.
pub fn image_cues(skeletons: &[Skeleton], estimator: &GazeEstimator) -> Result<CuesFile> {
    let people = skeletons
        .iter()
        .map(|sk| {
            let p = estimator.probability(sk)?;
            let mut c = PersonCues {
                eye_contact: p,
                looks_at_camera: p.map(|p| p > 0.5),
                gaze_angle_deg: None,
                gaze_direction: None,
                gaze_yaw_deg: None,
                gaze_pitch_deg: None,
                head_angle_deg: None,
                head_yaw_deg: None,
                head_pitch_deg: None,
            };
            match estimator {
                GazeEstimator::Look(params) => {
                    if let Some((_, g)) = skeleton_look(sk, params) {
                        c.gaze_angle_deg = Some(g.angle_deg);
                        c.gaze_direction = Some(g.direction);
                        c.gaze_yaw_deg = Some(g.yaw_deg);
                        c.gaze_pitch_deg = Some(g.pitch_deg);
                        c.head_angle_deg = Some(g.head_angle_deg);
                        c.head_yaw_deg = Some(g.head_yaw_deg);
                        c.head_pitch_deg = Some(g.head_pitch_deg);
                    }
                }
                GazeEstimator::Ray(_) | GazeEstimator::Svm(_) => {
                    let params = match estimator {
                        GazeEstimator::Ray(p) => *p,
                        _ => GazeRayParams::default(),
                    };
                    if let Some((_, r)) = skeleton_contact(sk, &params) {
                        let (yaw, pitch) = yaw_pitch(r.direction);
                        c.gaze_angle_deg = Some(r.angle_deg);
                        c.gaze_direction = Some(r.direction);
                        c.gaze_yaw_deg = Some(yaw);
                        c.gaze_pitch_deg = Some(pitch);
                        c.head_angle_deg = Some(r.head_deg);
                    }
                }
            }
            Ok(c)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(CuesFile {
        estimator: estimator.name().into(),
        people,
    })
}

/// Writes `cues` to `path` (atomically).
pub fn write_cues(path: &Path, cues: &CuesFile) -> Result<()> {
    let text = serde_json::to_string_pretty(cues).map_err(|source| SocialError::Json {
        path: path.into(),
        source,
    })?;
    socialteach_types::fs::write_atomic(path, text.as_bytes()).map_err(|source| SocialError::Io {
        path: path.into(),
        source,
    })
}

/// Reads a cues file.
pub fn read_cues(path: &Path) -> Result<CuesFile> {
    let text = std::fs::read_to_string(path).map_err(|source| SocialError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| SocialError::Json {
        path: path.into(),
        source,
    })
}
