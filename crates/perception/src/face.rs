//! Face-70 keypoints (OpenPose's face layout: dlib's 68 points and the two pupils) from
//! MediaPipe's face mesh and iris models, for the gaze features (eye contours 36-47, pupils
//! 68 and 69).
//!
//! 1. The face region comes from the body model's face landmarks (as MediaPipe's holistic
//!    graph does): centred between the nose and the middle of eyes and mouth, 1.6 times the
//!    ear-to-ear distance (or 3.2 times eyes-to-mouth) wide, turned with the eye line.
//! 2. `face_landmark.onnx` (192 x 192 RGB in [0, 1]) gives 468 mesh points in the crop and a
//!    face-presence logit; the points are mapped back to the image.
//! 3. Each eye: a 64 x 64 crop centred between its corners (mesh 33 / 133 and 362 / 263), 2.3
//!    times the corner distance wide, the subject's right eye mirrored (the model is trained on
//!    left eyes); `iris_landmark.onnx` gives the iris centre, the pupil.
//! 4. The 68 points are taken from the mesh by the index table [`MESH_OF_68`]; 68 is the
//!    subject's right pupil (near 36-41), 69 the left.
//!
//! The crops are [`crate::crop`]'s rotated, bilinear ones.

use std::path::Path;

use socialteach_types::skeleton::FACE_70;
use socialteach_types::{Keypoint, Rgb8Image};

use crate::blazepose::{self, Landmark, LANDMARKS};
use crate::crop::crop;
pub use crate::crop::Region;
use crate::runtime::{self, sigmoid, Plan};
use crate::{PerceptionError, Result};

/// Face-mesh index of each of dlib's 68 points: jaw 0-16, brows 17-26, nose 27-35, eyes 36-47
/// (36 the subject's right eye's outer corner, 39 its inner; 42 the left eye's inner, 45 its
/// outer; then upper and lower lids), outer lips 48-59, inner lips 60-67.
pub const MESH_OF_68: [usize; 68] = [
    127, 234, 93, 132, 58, 136, 150, 176, 152, 400, 379, 365, 288, 361, 323, 454, 356, // jaw
    70, 63, 105, 66, 107, // right brow
    336, 296, 334, 293, 300, // left brow
    168, 197, 5, 4, // nose bridge
    75, 97, 2, 326, 305, // nostrils
    33, 160, 158, 133, 153, 144, // right eye
    362, 385, 387, 263, 373, 380, // left eye
    61, 39, 37, 0, 267, 269, 291, 405, 314, 17, 84, 181, // outer lips
    78, 82, 13, 312, 308, 317, 14, 87, // inner lips
];

const MESH_POINTS: usize = 468;
const MESH_SIDE: u32 = 192;
const IRIS_SIDE: u32 = 64;

/// The face region from the body model's landmarks, or `None` when the face is not seen well
/// enough (eyes or nose under `min_visibility`).
pub fn face_region(lm: &[Landmark; LANDMARKS], min_visibility: f32) -> Option<Region> {
    let seen = |i: usize| lm[i].visibility.min(lm[i].presence) >= min_visibility;
    if !(seen(blazepose::NOSE) && seen(blazepose::LEFT_EYE) && seen(blazepose::RIGHT_EYE)) {
        return None;
    }
    let p = |i: usize| (lm[i].x, lm[i].y);
    let mid = |a: (f32, f32), b: (f32, f32)| ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
    let dist = |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).hypot(a.1 - b.1);
    let eyes = mid(p(blazepose::LEFT_EYE), p(blazepose::RIGHT_EYE));
    let mouth = mid(p(blazepose::MOUTH_LEFT), p(blazepose::MOUTH_RIGHT));
    let centre = mid(mid(eyes, mouth), p(blazepose::NOSE));
    let size =
        (1.6 * dist(p(blazepose::LEFT_EAR), p(blazepose::RIGHT_EAR))).max(3.2 * dist(eyes, mouth));
    // The subject's right eye is on the image left: the eye line runs from it to the left eye.
    let (r, l) = (p(blazepose::RIGHT_EYE), p(blazepose::LEFT_EYE));
    let angle = (l.1 - r.1).atan2(l.0 - r.0);
    (size.is_finite() && size > 8.0).then_some(Region {
        centre,
        size,
        angle,
    })
}

/// The face keypoints of one face.
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    /// OpenPose face-70 keypoints in image pixels; confidence the face-presence probability.
    pub keypoints: Box<[Keypoint; FACE_70]>,
    /// How sure the mesh model is that a face is in the region.
    pub presence: f32,
    /// The 468 mesh points in image pixels.
    pub mesh: Vec<(f32, f32)>,
}

/// FaceMesh V1 and the iris model: face-70 keypoints with pupils.
pub struct FaceModel {
    mesh: Plan,
    iris: Plan,
}

impl std::fmt::Debug for FaceModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FaceModel")
    }
}

impl FaceModel {
    /// Loads `face_landmark.onnx` and `iris_landmark.onnx` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::from_models(&crate::Models::Dir(dir.to_path_buf()))
    }

    /// Loads `face_landmark.onnx` and `iris_landmark.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self {
            mesh: runtime::load_named(models, "face_landmark.onnx")?,
            iris: runtime::load_named(models, "iris_landmark.onnx")?,
        })
    }

    /// The face in `region` of `rgb`. The mesh runs twice: on `region`, then on the region
    /// its own points give (as MediaPipe's face tracking takes the next crop from the last
    /// landmarks), which corrects a region the body model placed off the face.
    pub fn run(&self, rgb: &Rgb8Image, region: &Region) -> Result<Face> {
        if !(region.size.is_finite() && region.size > 0.0) {
            return Err(PerceptionError::Region {
                what: "face",
                size: region.size,
            });
        }
        let (first, _) = self.mesh(rgb, region)?;
        let refined = mesh_region(&first).unwrap_or(*region);
        let (mesh, presence) = self.mesh(rgb, &refined)?;
        let region = &refined;
        let mut keypoints = Box::new([Keypoint::MISSING; FACE_70]);
        for (k, &m) in MESH_OF_68.iter().enumerate() {
            keypoints[k] = Keypoint::new(mesh[m].0, mesh[m].1, presence);
        }
        // The pupils: the subject's right eye (33 outer, 133 inner corner) mirrored, then the
        // left eye (362 inner, 263 outer).
        for (slot, (outer, inner), mirrored) in [(68, (33, 133), true), (69, (263, 362), false)] {
            let (a, b) = (mesh[outer], mesh[inner]);
            let width = (a.0 - b.0).hypot(a.1 - b.1);
            let eye = Region {
                centre: ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0),
                size: 2.3 * width,
                angle: region.angle,
            };
            if eye.size < 4.0 {
                continue;
            }
            let emap = eye.map(IRIS_SIDE, mirrored);
            let out = runtime::run(
                &self.iris,
                crop(rgb, &emap, IRIS_SIDE, (0.0, 1.0)),
                IRIS_SIDE,
                "iris",
            )?;
            let Some(iris) = out.get(1).filter(|v| v.len() >= 3) else {
                return Err(PerceptionError::Outputs {
                    model: "iris".into(),
                });
            };
            let (x, y) = emap.apply(iris[0], iris[1]);
            keypoints[slot] = Keypoint::new(x, y, presence);
        }
        Ok(Face {
            keypoints,
            presence,
            mesh,
        })
    }

    /// The 468 mesh points (image pixels) in `region` and the face-presence probability.
    fn mesh(&self, rgb: &Rgb8Image, region: &Region) -> Result<(Vec<(f32, f32)>, f32)> {
        let map = region.map(MESH_SIDE, false);
        let out = runtime::run(
            &self.mesh,
            crop(rgb, &map, MESH_SIDE, (0.0, 1.0)),
            MESH_SIDE,
            "face mesh",
        )?;
        let (Some(points), Some(flag)) = (out.first(), out.get(1)) else {
            return Err(runtime::unexpected("face mesh"));
        };
        if points.len() < MESH_POINTS * 3 || flag.is_empty() {
            return Err(runtime::unexpected("face mesh"));
        }
        let mesh = (0..MESH_POINTS)
            .map(|i| map.apply(points[3 * i], points[3 * i + 1]))
            .collect();
        Ok((mesh, sigmoid(flag[0])))
    }
}

/// The face region a mesh gives: turned with its eye line (33 to 263), centred on the mesh's
/// box in that orientation, 1.5 times the box's longer side (MediaPipe's landmarks-to-region
/// rule); `None` for a degenerate mesh.
fn mesh_region(mesh: &[(f32, f32)]) -> Option<Region> {
    let (r, l) = (*mesh.get(33)?, *mesh.get(263)?);
    let angle = (l.1 - r.1).atan2(l.0 - r.0);
    let (c, s) = (angle.cos(), angle.sin());
    // Box of the points turned by -angle.
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for &(x, y) in mesh {
        let (u, v) = (c * x + s * y, -s * x + c * y);
        x0 = x0.min(u);
        x1 = x1.max(u);
        y0 = y0.min(v);
        y1 = y1.max(v);
    }
    let (u, v) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let centre = (c * u - s * v, s * u + c * v);
    let size = 1.5 * (x1 - x0).max(y1 - y0);
    (size.is_finite() && size > 8.0 && centre.0.is_finite() && centre.1.is_finite()).then_some(
        Region {
            centre,
            size,
            angle,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_table_has_distinct_mesh_points() {
        let mut v = MESH_OF_68.to_vec();
        v.sort_unstable();
        v.dedup();
        assert_eq!(v.len(), 68);
        assert!(v.iter().all(|&i| i < MESH_POINTS));
    }
}
