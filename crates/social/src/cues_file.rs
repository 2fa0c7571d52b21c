//! `NAME_cues.json`: what the social cues say of each person of an image, beside OpenPose's
//! `NAME_keypoints.json` (`socialteach perceive --images`):
//!
//! ```json
//! {"estimator": "gaze-ray", "people": [{"eye_contact": 0.93, "gaze_angle_deg": 4.3, ...}]}
//! ```
//!
//! One entry per person in the keypoint file's order; `eye_contact` is the probability in
//! [0, 1] the given estimator gives (the one the teaching loop uses on that input), `null` when
//! the face is not seen well enough to judge.

use std::path::Path;

use serde::{Deserialize, Serialize};
use socialteach_types::Skeleton;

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
    /// The geometric gaze ray's angle to the camera (degrees), whatever the estimator.
    pub gaze_angle_deg: Option<f64>,
    /// The head's angle to the camera (degrees).
    pub head_angle_deg: Option<f64>,
    /// The gaze direction in the camera's frame (x right, y down, z away from the camera).
    pub gaze_direction: Option<[f64; 3]>,
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CuesFile {
    /// `gaze-ray` or `svm`.
    pub estimator: String,
    /// One entry per person, in the keypoint file's order.
    pub people: Vec<PersonCues>,
}

/// The cues of each skeleton by `estimator`.
pub fn image_cues(skeletons: &[Skeleton], estimator: &GazeEstimator) -> Result<CuesFile> {
    let ray_params = match estimator {
        GazeEstimator::Ray(p) => *p,
        GazeEstimator::Svm(_) => GazeRayParams::default(),
    };
    let people = skeletons
        .iter()
        .map(|sk| {
            let p = estimator.probability(sk)?;
            let ray = skeleton_contact(sk, &ray_params).map(|(_, r)| r);
            Ok(PersonCues {
                eye_contact: p,
                looks_at_camera: p.map(|p| p > 0.5),
                gaze_angle_deg: ray.map(|r| r.angle_deg),
                head_angle_deg: ray.map(|r| r.head_deg),
                gaze_direction: ray.map(|r| r.direction),
            })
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
