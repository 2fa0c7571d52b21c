//! Faces in an image, found directly: MediaPipe's short-range BlazeFace
//! (`face_detection_short_range.onnx`, 128 x 128 RGB in [-1, 1], NHWC), the first stage of
//! MediaPipe's face landmarker. The people pipeline uses it for the faces the body path misses
//! (a body the person detector did not find, or whose face region the body model put off the
//! face: crowded group photos, heads turned away, portraits without a body).
//!
//! Anchors as MediaPipe's `SsdAnchorsCalculator` builds them for this model (strides 8, 16,
//! 16, 16: two anchors per cell on the 16 x 16 grid, six on the 8 x 8; all of size 1); each
//! anchor gives a box (centre offset, width, height, in 128ths) and six points (the right eye,
//! the left eye, the nose tip, the mouth, the right and left ear tragions), decoded as its
//! `TensorsToDetectionsCalculator` does. Overlapping detections are suppressed greedily (IoU
//! 0.3). The face region for the mesh (as `face_detection_front_detection_to_roi`): centred on
//! the box, 1.5 times its larger side, turned with the eye line.

use std::path::Path;

use socialteach_types::Rgb8Image;

use crate::crop::{crop, Region};
use crate::persons::iou;
use crate::runtime::{self, sigmoid, Plan};
use crate::{PerceptionError, Result};

const SIDE: u32 = 128;
const ANCHORS: usize = 896;
const COORDS: usize = 16;

/// One face found, in image pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceFound {
    /// Detection score.
    pub score: f32,
    /// Face box `(x0, y0, x1, y1)`.
    pub face_box: (f32, f32, f32, f32),
    /// The subject's right eye, left eye, nose tip, mouth, right ear, left ear.
    pub keypoints: [(f32, f32); 6],
    /// Where to run the face mesh.
    pub region: Region,
}

/// BlazeFace, short range (faces within about 2 m of the camera, or larger in a tile).
pub struct FaceDetector {
    plan: Plan,
    anchors: Vec<(f32, f32)>,
    /// Detections under this score are dropped.
    pub min_score: f32,
    /// Greedy suppression of detections overlapping a better one by more than this IoU.
    pub nms_iou: f32,
}

impl std::fmt::Debug for FaceDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FaceDetector")
            .field("min_score", &self.min_score)
            .field("nms_iou", &self.nms_iou)
            .finish_non_exhaustive()
    }
}

fn anchors() -> Vec<(f32, f32)> {
    let mut out = Vec::with_capacity(ANCHORS);
    for (g, per_cell) in [(16u32, 2usize), (8, 6)] {
        for y in 0..g {
            for x in 0..g {
                for _ in 0..per_cell {
                    out.push(((x as f32 + 0.5) / g as f32, (y as f32 + 0.5) / g as f32));
                }
            }
        }
    }
    out
}

impl FaceDetector {
    /// Loads `face_detection_short_range.onnx` from `path`.
    pub fn load(path: &Path) -> Result<Self> {
        Ok(Self::with_plan(runtime::load(path)?))
    }

    /// Loads `face_detection_short_range.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self::with_plan(runtime::load_named(
            models,
            "face_detection_short_range.onnx",
        )?))
    }

    fn with_plan(plan: Plan) -> Self {
        Self {
            plan,
            anchors: anchors(),
            min_score: 0.5,
            nms_iou: 0.3,
        }
    }

    /// The faces in `rgb`, best first, from the whole image (letterboxed) and from each of
    /// `squares` (image pixels, upright), suppressed together. Costs one detector run per
    /// square and one for the whole image.
    pub fn run_in(&self, rgb: &Rgb8Image, squares: &[Region]) -> Result<Vec<FaceFound>> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(PerceptionError::EmptyImage);
        }
        let (wf, hf) = (w as f32, h as f32);
        let whole = Region {
            centre: (wf / 2.0, hf / 2.0),
            size: wf.max(hf),
            angle: 0.0,
        };
        let all: Vec<Region> = std::iter::once(whole)
            .chain(squares.iter().copied())
            .collect();
        self.run_on(rgb, &all)
    }

    /// The faces in `squares` of `rgb` only (image pixels, upright), best first, suppressed
    /// together as in [`FaceDetector::run_in`]. Costs one detector run per square.
    pub fn run_on(&self, rgb: &Rgb8Image, squares: &[Region]) -> Result<Vec<FaceFound>> {
        if rgb.width() == 0 || rgb.height() == 0 {
            return Err(PerceptionError::EmptyImage);
        }
        let mut cands = Vec::new();
        for sq in squares {
            self.candidates(rgb, sq, &mut cands)?;
        }
        cands.sort_by(|a, b| b.score.total_cmp(&a.score));
        // The same face from another square comes out at about the same box; a face's centre
        // inside a better one's box is that face too.
        let inside = |a: (f32, f32, f32, f32), b: (f32, f32, f32, f32)| {
            let (cx, cy) = ((a.0 + a.2) / 2.0, (a.1 + a.3) / 2.0);
            cx >= b.0 && cx <= b.2 && cy >= b.1 && cy <= b.3
        };
        let mut kept: Vec<FaceFound> = Vec::new();
        for c in cands {
            if kept.iter().all(|k| {
                iou(k.face_box, c.face_box) <= self.nms_iou && !inside(c.face_box, k.face_box)
            }) {
                kept.push(c);
            }
        }
        Ok(kept)
    }

    /// The detections in one square of `rgb`, added to `out`.
    fn candidates(&self, rgb: &Rgb8Image, sq: &Region, out: &mut Vec<FaceFound>) -> Result<()> {
        let map = sq.map(SIDE, false);
        let o = runtime::run(
            &self.plan,
            crop(rgb, &map, SIDE, (-1.0, 1.0)),
            SIDE,
            "face detector",
        )?;
        let (Some(boxes), Some(scores)) = (o.first(), o.get(1)) else {
            return Err(runtime::unexpected("face detector"));
        };
        if boxes.len() < ANCHORS * COORDS || scores.len() < ANCHORS {
            return Err(runtime::unexpected("face detector"));
        }
        let n = SIDE as f32;
        for (i, &(ax, ay)) in self.anchors.iter().enumerate() {
            let score = sigmoid(scores[i].clamp(-100.0, 100.0));
            if score.is_nan() || score < self.min_score {
                continue;
            }
            let r = &boxes[i * COORDS..(i + 1) * COORDS];
            // Crop pixels of the box centre, size and points.
            let (cx, cy) = (r[0] + ax * n, r[1] + ay * n);
            let (bw, bh) = (r[2], r[3]);
            let point = |k: usize| map.apply(r[4 + 2 * k] + ax * n, r[5 + 2 * k] + ay * n);
            let keypoints = [0, 1, 2, 3, 4, 5].map(point);
            let corners = [
                map.apply(cx - bw / 2.0, cy - bh / 2.0),
                map.apply(cx + bw / 2.0, cy + bh / 2.0),
            ];
            let face_box = (
                corners[0].0.min(corners[1].0),
                corners[0].1.min(corners[1].1),
                corners[0].0.max(corners[1].0),
                corners[0].1.max(corners[1].1),
            );
            let scale = sq.size / n;
            let size = 1.5 * bw.max(bh) * scale;
            let (re, le) = (keypoints[0], keypoints[1]);
            let angle = (le.1 - re.1).atan2(le.0 - re.0);
            let centre = map.apply(cx, cy);
            let finite = [face_box.0, face_box.1, face_box.2, face_box.3, size, angle]
                .iter()
                .all(|v| v.is_finite());
            if finite && size > 8.0 {
                out.push(FaceFound {
                    score,
                    face_box,
                    keypoints,
                    region: Region {
                        centre,
                        size,
                        angle,
                    },
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_are_mediapipes_896() {
        let a = anchors();
        assert_eq!(a.len(), ANCHORS);
        assert_eq!(a[0], (0.5 / 16.0, 0.5 / 16.0));
        assert_eq!(a[1], a[0]);
        assert_eq!(a[512], (0.5 / 8.0, 0.5 / 8.0));
        assert_eq!(a[ANCHORS - 1], (7.5 / 8.0, 7.5 / 8.0));
    }
}
