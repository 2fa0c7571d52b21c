//! BlazePose (`pose_landmark_full.onnx`, or `pose_landmark_lite.onnx`: [`BodyModel`]; 256 x 256
//! RGB in [0, 1], NHWC) on a body region.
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

/// Which of BlazePose's landmark models runs (the same inputs and outputs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BodyModel {
    /// `pose_landmark_full.onnx` (GHUM full, MediaPipe's default).
    #[default]
    Full,
    /// `pose_landmark_lite.onnx` (GHUM lite: about a third of full's time on this CPU).
    Lite,
}

impl BodyModel {
    /// The model's file name.
    pub fn file(self) -> &'static str {
        match self {
            BodyModel::Full => "pose_landmark_full.onnx",
            BodyModel::Lite => "pose_landmark_lite.onnx",
        }
    }
}

/// One person's landmarks and how sure the model is that a person is there.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// The 33 landmarks.
    pub landmarks: [Landmark; LANDMARKS],
    /// Probability that a person is there.
    pub presence: f32,
    /// The body region the landmarks give for the next frame (MediaPipe's
    /// `pose_landmarks_to_roi`: the two alignment points, the mid-hip and a point on the circle
    /// around the body, output landmarks 33 and 34, turned into a region as the detector's are);
    /// `None` for degenerate points.
    pub next_region: Option<Region>,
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
        Self::variant(models, BodyModel::Full)
    }

    /// Loads the body model `which` of `models`.
    pub fn variant(models: &crate::Models, which: BodyModel) -> Result<Self> {
        Ok(Self {
            plan: runtime::load_named(models, which.file())?,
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
        if lm.len() < (LANDMARKS + 2) * 5 || flag.is_empty() {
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
        let aux = |i: usize| map.apply(lm[i * 5], lm[i * 5 + 1]);
        Ok(Pose {
            landmarks,
            presence: flag[0],
            next_region: crate::persons::body_region(aux(LANDMARKS), aux(LANDMARKS + 1)),
        })
    }
}
