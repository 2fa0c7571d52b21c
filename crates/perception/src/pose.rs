//! BlazePose (`pose_landmark_full.onnx`, 256 x 256 RGB in [0, 1], NHWC) on one person's image.
//!
//! The image is letterboxed into a square (centred, black borders), resized to 256 x 256
//! (bilinear) and run; the 39 x 5 landmark output (x, y, z in input pixels, visibility and
//! presence as logits) is mapped back to image pixels. The second output is the probability
//! that a person is there at all. Without MediaPipe's person detector the whole image is the
//! crop, so the person should fill a good part of it.

use std::path::Path;

use image::{imageops, RgbImage};
use socialteach_types::Rgb8Image;
use tract_onnx::prelude::*;

use crate::blazepose::{Landmark, LANDMARKS};
use crate::crop::{crop, Region};
use crate::{PerceptionError, Result};

const SIDE: u32 = 256;

/// One person's landmarks and how sure the model is that a person is there.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub landmarks: [Landmark; LANDMARKS],
    pub presence: f32,
}

pub struct PoseModel {
    plan: Arc<TypedRunnableModel>,
}

impl std::fmt::Debug for PoseModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PoseModel")
    }
}

fn model_err(path: &Path, e: impl std::fmt::Display) -> PerceptionError {
    PerceptionError::Model {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}

impl PoseModel {
    /// Loads `pose_landmark_full.onnx` from `path`.
    pub fn load(path: &Path) -> Result<Self> {
        if !path.is_file() {
            return Err(model_err(
                path,
                "no such model file (run scripts/convert-models, or set SOCIALTEACH_MODELS)",
            ));
        }
        let plan = tract_onnx::onnx()
            .model_for_path(path)
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| model_err(path, format!("{e:#}")))?;
        Ok(Self { plan })
    }

    /// The pose of the person in `region` of `rgb` (from [`crate::persons::PersonDetector`]).
    pub fn run_region(&self, rgb: &Rgb8Image, region: &Region) -> Result<Pose> {
        if !(region.size.is_finite() && region.size > 1.0) {
            return Err(PerceptionError::Input(format!(
                "body region of size {}",
                region.size
            )));
        }
        let map = region.map(SIDE, false);
        let data = crop(rgb, &map, SIDE, (0.0, 1.0));
        let (lm, presence) = self.infer(data)?;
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
            presence,
        })
    }

    /// The landmark output (39 x 5) and the presence probability for one 256 x 256 input.
    fn infer(&self, data: Vec<f32>) -> Result<(Vec<f32>, f32)> {
        let tensor =
            tract_ndarray::Array4::from_shape_vec((1, SIDE as usize, SIDE as usize, 3), data)
                .map_err(|e| PerceptionError::Input(e.to_string()))?;
        let out = self
            .plan
            .run(tvec!(Tensor::from(tensor).into()))
            .map_err(|e| PerceptionError::Input(format!("pose model: {e:#}")))?;
        let shape_err = || PerceptionError::Input("pose model: unexpected outputs".into());
        let values = |k: usize| -> Result<Vec<f32>> {
            let t = out.get(k).ok_or_else(shape_err)?;
            let view = t.to_plain_array_view::<f32>().map_err(|_| shape_err())?;
            Ok(view.iter().copied().collect())
        };
        let (lm, flag) = (values(0)?, values(1)?);
        if lm.len() < LANDMARKS * 5 || flag.is_empty() {
            return Err(shape_err());
        }
        Ok((lm, flag[0]))
    }

    /// The pose of the one person in `rgb` (the whole image letterboxed).
    pub fn run(&self, rgb: &Rgb8Image) -> Result<Pose> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(PerceptionError::Input("the image is empty".into()));
        }
        let side = w.max(h);
        let (ox, oy) = ((side - w) / 2, (side - h) / 2);
        let src = RgbImage::from_raw(w, h, rgb.as_raw().to_vec())
            .ok_or_else(|| PerceptionError::Input(format!("{w}x{h}: wrong buffer size")))?;
        let mut square = RgbImage::new(side, side);
        imageops::overlay(&mut square, &src, i64::from(ox), i64::from(oy));
        let input = imageops::resize(&square, SIDE, SIDE, imageops::FilterType::Triangle);
        let data: Vec<f32> = input
            .as_raw()
            .iter()
            .map(|&v| f32::from(v) / 255.0)
            .collect();
        let (lm, presence) = self.infer(data)?;
        // Input pixels -> image pixels.
        let scale = side as f32 / SIDE as f32;
        let mut landmarks = [Landmark::default(); LANDMARKS];
        for (i, l) in landmarks.iter_mut().enumerate() {
            let v = &lm[i * 5..i * 5 + 5];
            *l = Landmark {
                x: v[0] * scale - ox as f32,
                y: v[1] * scale - oy as f32,
                z: v[2] * scale,
                visibility: sigmoid(v[3]),
                presence: sigmoid(v[4]),
            };
        }
        Ok(Pose {
            landmarks,
            presence,
        })
    }
}
