//! People in an image: MediaPipe's BlazePose detector (`pose_detection.onnx`, 224 x 224 RGB in
//! [-1, 1], NHWC), then one body region per person for the landmark model.
//!
//! The detector finds a person by the face: for each of its 2254 SSD anchors it gives a face
//! box, four alignment points (mid-hip, a point on the circle around the whole body, mid
//! shoulders, a point on the circle around the upper body) and a score. Anchors as MediaPipe's
//! `SsdAnchorsCalculator` builds them for this model (strides 8, 16, 32, 32, 32; two anchors per
//! cell and layer; layers of one stride share the grid; all anchors of size 1); decoding as its
//! `TensorsToDetectionsCalculator` (offsets / 224 around the anchor centre). Overlapping
//! detections are suppressed greedily (IoU 0.3; MediaPipe blends them instead). The body region
//! (as `pose_detection_to_roi`): centred on the mid-hip, twice the body circle's radius, 1.25
//! times larger, turned so the hip-to-circle line points up.

use std::path::Path;

use crate::crop::{crop, Region};
use crate::runtime::{self, Plan};
use crate::{PerceptionError, Result};
use socialteach_types::{BBox, Rgb8Image};

const SIDE: u32 = 224;
const ANCHORS: usize = 2254;
const COORDS: usize = 12;

/// One person found: the face box and alignment points in image pixels, and the body region.
#[derive(Clone, Debug, PartialEq)]
pub struct Person {
    /// Detection score.
    pub score: f32,
    /// Face box `(x0, y0, x1, y1)`. It marks where the face is, not how large it is: the
    /// model's box is always about a fifth of the square it looked at (128 pixels on the
    /// whole of a 640 x 480 image), whatever the face's size.
    pub face_box: (f32, f32, f32, f32),
    /// Mid-hip, body circle point, mid-shoulder, upper-body circle point.
    pub keypoints: [(f32, f32); 4],
    /// Where to run the landmark model.
    pub region: Region,
}

/// BlazePose's person detector (face-based, short range).
pub struct PersonDetector {
    plan: Plan,
    anchors: Vec<(f32, f32)>,
    /// Detections under this score are dropped.
    pub min_score: f32,
    /// Greedy suppression of detections overlapping a better one by more than this IoU.
    pub nms_iou: f32,
}

impl std::fmt::Debug for PersonDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PersonDetector")
            .field("min_score", &self.min_score)
            .field("nms_iou", &self.nms_iou)
            .finish_non_exhaustive()
    }
}

/// The `tiles` x `tiles` grid of overlapping squares of [`PersonDetector::run_tiled`] on a
/// `width` x `height` image (none for one tile): each `1.5 / tiles` of the shorter side,
/// spread evenly over the image.
pub fn tile_squares(width: u32, height: u32, tiles: u32) -> Vec<Region> {
    let (wf, hf) = (width as f32, height as f32);
    let mut squares = Vec::new();
    if tiles > 1 {
        let side = (1.5 / tiles as f32 * wf.min(hf)).max(16.0);
        let centre =
            |k: u32, len: f32| side / 2.0 + (len - side).max(0.0) * k as f32 / (tiles - 1) as f32;
        for ty in 0..tiles {
            for tx in 0..tiles {
                squares.push(Region {
                    centre: (centre(tx, wf), centre(ty, hf)),
                    size: side,
                    angle: 0.0,
                });
            }
        }
    }
    squares
}

/// The grid that automatic tiles add for a `width` x `height` image
/// (`socialteach_perception::people::PeopleParams::tiles`): one tile per
/// 240 pixels of the shorter side, 1 to 4 (2 at 640 x 480, so that a tile's square of 360
/// pixels shows a 20-pixel face at 12 pixels to the detector, where the whole image shows it
/// at 7; 1, no grid, at 320 x 240).
pub fn auto_tiles(width: u32, height: u32) -> u32 {
    ((width.min(height) as f32 / 240.0).round() as u32).clamp(1, 4)
}

/// The body region of a mid-hip and a point on the circle around the body (the detector's
/// alignment points, or the landmark model's, MediaPipe's `pose_detection_to_roi` and
/// `pose_landmarks_to_roi`): centred on the hip, twice the circle's radius, 1.25 times
/// larger, turned so the hip-to-circle line points up; `None` for degenerate points.
pub fn body_region(hip: (f32, f32), circle: (f32, f32)) -> Option<Region> {
    let radius = (circle.0 - hip.0).hypot(circle.1 - hip.1);
    // Turned so that hip -> circle points up (image -y).
    let angle = std::f32::consts::FRAC_PI_2 + (circle.1 - hip.1).atan2(circle.0 - hip.0);
    (radius.is_finite() && radius > 1.0 && hip.0.is_finite() && hip.1.is_finite()).then_some(
        Region {
            centre: hip,
            size: 2.0 * radius * 1.25,
            angle,
        },
    )
}

/// Anchor centres in [0, 1], in the model's output order.
fn anchors() -> Vec<(f32, f32)> {
    let mut out = Vec::with_capacity(ANCHORS);
    // (stride, anchors per cell): layers 2-4 share stride 32, two anchors each.
    for (stride, per_cell) in [(8u32, 2usize), (16, 2), (32, 6)] {
        let g = SIDE / stride;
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

/// Intersection over union of two boxes `(x0, y0, x1, y1)`.
pub(crate) fn iou(a: (f32, f32, f32, f32), b: (f32, f32, f32, f32)) -> f32 {
    let w = (a.2.min(b.2) - a.0.max(b.0)).max(0.0);
    let h = (a.3.min(b.3) - a.1.max(b.1)).max(0.0);
    let i = w * h;
    let u = (a.2 - a.0) * (a.3 - a.1) + (b.2 - b.0) * (b.3 - b.1) - i;
    if u > 0.0 {
        i / u
    } else {
        0.0
    }
}

impl PersonDetector {
    /// Loads `pose_detection.onnx` from `path`.
    pub fn load(path: &Path) -> Result<Self> {
        Ok(Self::with_plan(runtime::load(path)?))
    }

    /// Loads `pose_detection.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self::with_plan(runtime::load_named(
            models,
            "pose_detection.onnx",
        )?))
    }

    fn with_plan(plan: runtime::Plan) -> Self {
        Self {
            plan,
            anchors: anchors(),
            min_score: 0.5,
            nms_iou: 0.3,
        }
    }

    /// The people in `rgb`, best first: the detector on the whole image, letterboxed.
    pub fn run(&self, rgb: &Rgb8Image) -> Result<Vec<Person>> {
        self.run_tiled(rgb, 1)
    }

    /// The people in `rgb`, best first, from the whole image and, for `tiles` > 1, also from a
    /// `tiles` x `tiles` grid of overlapping squares (each `1.5 / tiles` of the shorter side,
    /// spread evenly over the image), which finds the smaller faces of a group further away:
    /// the detector sees the whole image at 224 x 224. Detections of all passes are suppressed
    /// together. Costs one detector run per square.
    pub fn run_tiled(&self, rgb: &Rgb8Image, tiles: u32) -> Result<Vec<Person>> {
        if tiles == 0 {
            return Err(PerceptionError::NoTiles);
        }
        self.run_in(rgb, &tile_squares(rgb.width(), rgb.height(), tiles))
    }

    /// The people in `rgb`, best first, from the whole image and from each of `squares` (image
    /// pixels, upright), suppressed together as in [`PersonDetector::run_tiled`]. Costs one
    /// detector run per square.
    pub fn run_in(&self, rgb: &Rgb8Image, squares: &[Region]) -> Result<Vec<Person>> {
        let mut cands = self.whole(rgb)?;
        for sq in squares {
            self.candidates(rgb, sq, &mut cands)?;
        }
        Ok(self.suppress(cands))
    }

    /// The people in `rgb`'s `squares` only, best first, leaving out those that are the same
    /// face as one of `seen` (found before, in the whole image), by the suppression of
    /// [`PersonDetector::run_tiled`].
    pub fn run_squares(
        &self,
        rgb: &Rgb8Image,
        squares: &[Region],
        seen: &[Person],
    ) -> Result<Vec<Person>> {
        if rgb.width() == 0 || rgb.height() == 0 {
            return Err(PerceptionError::EmptyImage);
        }
        // The ones seen first win every comparison, then go.
        let mut cands: Vec<Person> = seen
            .iter()
            .map(|p| Person {
                score: f32::INFINITY,
                ..p.clone()
            })
            .collect();
        for sq in squares {
            self.candidates(rgb, sq, &mut cands)?;
        }
        Ok(self
            .suppress(cands)
            .into_iter()
            .filter(|p| p.score.is_finite())
            .collect())
    }

    /// The detections on the whole image, letterboxed.
    fn whole(&self, rgb: &Rgb8Image) -> Result<Vec<Person>> {
        let (w, h) = (rgb.width(), rgb.height());
        if w == 0 || h == 0 {
            return Err(PerceptionError::EmptyImage);
        }
        let (wf, hf) = (w as f32, h as f32);
        let mut cands = Vec::new();
        self.candidates(
            rgb,
            &Region {
                centre: (wf / 2.0, hf / 2.0),
                size: wf.max(hf),
                angle: 0.0,
            },
            &mut cands,
        )?;
        Ok(cands)
    }

    /// The candidates of all squares, best first, one per face.
    fn suppress(&self, mut cands: Vec<Person>) -> Vec<Person> {
        cands.sort_by(|a, b| b.score.total_cmp(&a.score));
        // Suppressed: overlapping a better face by more than `nms_iou`, or (from another
        // square, where the same face comes out at another size) with either face's centre
        // inside the other's box.
        let inside = |a: (f32, f32, f32, f32), b: (f32, f32, f32, f32)| {
            let (cx, cy) = ((a.0 + a.2) / 2.0, (a.1 + a.3) / 2.0);
            cx >= b.0 && cx <= b.2 && cy >= b.1 && cy <= b.3
        };
        let mut kept: Vec<Person> = Vec::new();
        for c in cands {
            if kept.iter().all(|k| {
                iou(k.face_box, c.face_box) <= self.nms_iou
                    && !inside(k.face_box, c.face_box)
                    && !inside(c.face_box, k.face_box)
            }) {
                kept.push(c);
            }
        }
        kept
    }

    /// Squares to look for the faces of people whose bodies are `boxes` (image pixels; from an
    /// object detector's "person" boxes), for [`PersonDetector::run_in`]: for each box, a
    /// square 1.5 times its width (at most its height), centred across it and reaching a tenth
    /// of its side above its top, where the head is. The detector sees the whole image at
    /// 224 x 224, so a face of 25 pixels in a 640-pixel frame is 9 pixels to it; in the square
    /// of a person 2-3 m away it is 40-50. Boxes whose square would be over half the image's
    /// longer side are left out (the whole image shows them large enough), as are more than
    /// `max` boxes (the first, best, are kept).
    pub fn head_squares(boxes: &[BBox], width: u32, height: u32, max: usize) -> Vec<Region> {
        let longer = width.max(height) as f32;
        boxes
            .iter()
            .filter_map(|b| {
                let (w, h) = (b.width() as f32, b.height() as f32);
                let side = (1.5 * w).min(h.max(w)).max(16.0);
                (side <= longer / 2.0).then(|| Region {
                    centre: (b.centre().0 as f32, b.y0 as f32 - side / 10.0 + side / 2.0),
                    size: side,
                    angle: 0.0,
                })
            })
            .take(max)
            .collect()
    }

    /// The detector on the square `sq` of the image; appends its detections above the score.
    fn candidates(&self, rgb: &Rgb8Image, sq: &Region, cands: &mut Vec<Person>) -> Result<()> {
        let map = sq.map(SIDE, false);
        let data = crop(rgb, &map, SIDE, (-1.0, 1.0));
        let out = runtime::run(&self.plan, data, SIDE, "person detector")?;
        let (Some(reg), Some(scores)) = (out.first(), out.get(1)) else {
            return Err(runtime::unexpected("person detector"));
        };
        if reg.len() != ANCHORS * COORDS || scores.len() != ANCHORS {
            return Err(runtime::unexpected("person detector"));
        }
        // Model-input units ([0, 1] of the square) -> image pixels.
        let to_px = |x: f32, y: f32| map.apply(x * SIDE as f32, y * SIDE as f32);
        for (i, &(ax, ay)) in self.anchors.iter().enumerate() {
            let score = runtime::sigmoid(scores[i].clamp(-100.0, 100.0));
            if score < self.min_score {
                continue;
            }
            let r = &reg[i * COORDS..(i + 1) * COORDS];
            let s = SIDE as f32;
            let (cx, cy) = (r[0] / s + ax, r[1] / s + ay);
            let (bw, bh) = (r[2] / s, r[3] / s);
            let p0 = to_px(cx - bw / 2.0, cy - bh / 2.0);
            let p1 = to_px(cx + bw / 2.0, cy + bh / 2.0);
            let mut keypoints = [(0.0, 0.0); 4];
            for (k, kp) in keypoints.iter_mut().enumerate() {
                *kp = to_px(r[4 + 2 * k] / s + ax, r[5 + 2 * k] / s + ay);
            }
            let Some(region) = body_region(keypoints[0], keypoints[1]) else {
                continue;
            };
            cands.push(Person {
                score,
                face_box: (p0.0, p0.1, p1.0, p1.1),
                keypoints,
                region,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_follow_the_models_layout() {
        let a = anchors();
        assert_eq!(a.len(), ANCHORS);
        // The first two share the first stride-8 cell; the stride-32 block starts at 1960.
        assert_eq!(a[0], (0.5 / 28.0, 0.5 / 28.0));
        assert_eq!(a[1], a[0]);
        assert_eq!(a[1568], (0.5 / 14.0, 0.5 / 14.0));
        assert_eq!(a[1960], (0.5 / 7.0, 0.5 / 7.0));
        assert_eq!(a[ANCHORS - 1], (6.5 / 7.0, 6.5 / 7.0));
    }
}
