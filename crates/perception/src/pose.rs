//! BlazePose (`pose_landmark_full.onnx`, 256 x 256 RGB in [0, 1], NHWC) on a body region.
//!
//! The region (from [`crate::persons::PersonDetector`], or the whole image letterboxed for one
//! person who fills a good part of it) is cropped and resized to 256 x 256 (bilinear, black
//! outside the image) and run; the 39 x 5 landmark output (x, y, z in input pixels, visibility
//! and presence as logits) is mapped back to image pixels. The second output is the
//! probability that a person is there at all.

use std::path::Path;

use socialteach_types::Rgb8Image;

use crate::blazepose::{Landmark, LANDMARKS};
use crate::crop::{crop, Region};
use crate::runtime::{self, sigmoid, Plan};
use crate::{PerceptionError, Result};

const SIDE: u32 = 256;

/// One person's landmarks and how sure the model is that a person is there.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// The 33 landmarks.
    pub landmarks: [Landmark; LANDMARKS],
    /// Probability that a person is there.
    pub presence: f32,
}

/// BlazePose's landmark model.
pub struct PoseModel {
    plan: Plan,
}

impl std::fmt::Debug for PoseModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PoseModel")
    }
}

impl PoseModel {
    /// Loads `pose_landmark_full.onnx` from `path`.
    pub fn load(path: &Path) -> Result<Self> {
        Ok(Self {
            plan: runtime::load(path)?,
        })
    }

    /// Loads `pose_landmark_full.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self {
            plan: runtime::load_named(models, "pose_landmark_full.onnx")?,
        })
    }

    /// The pose of the one person in `rgb`: the whole image letterboxed (centred, black
    /// borders).
    pub fn run(&self, rgb: &Rgb8Image) -> Result<Pose> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(PerceptionError::EmptyImage);
        }
        self.run_region(
            rgb,
            &Region {
                centre: (w as f32 / 2.0, h as f32 / 2.0),
                size: w.max(h) as f32,
                angle: 0.0,
            },
        )
    }

    /// The pose of the person in `region` of `rgb`.
    pub fn run_region(&self, rgb: &Rgb8Image, region: &Region) -> Result<Pose> {
        if !(region.size.is_finite() && region.size > 1.0) {
            return Err(PerceptionError::Region {
                what: "body",
                size: region.size,
            });
        }
        let map = region.map(SIDE, false);
        let out = runtime::run(&self.plan, crop(rgb, &map, SIDE, (0.0, 1.0)), SIDE, "pose")?;
        let (Some(lm), Some(flag)) = (out.first(), out.get(1)) else {
            return Err(runtime::unexpected("pose"));
        };
        if lm.len() < LANDMARKS * 5 || flag.is_empty() {
            return Err(runtime::unexpected("pose"));
        }
        let scale = region.size / SIDE as f32;
        let mut landmarks = [Landmark::default(); LANDMARKS];
        for (i, l) in landmarks.iter_mut().enumerate() {
            let v = &lm[i * 5..i * 5 + 5];
            let (x, y) = map.apply(v[0], v[1]);
            *l = Landmark {
                x,
                y,
                z: v[2] * scale,
                visibility: sigmoid(v[3]),
                presence: sigmoid(v[4]),
            };
        }
        Ok(Pose {
            landmarks,
            presence: flag[0],
        })
    }
}
