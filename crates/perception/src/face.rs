//! Face-70 keypoints (OpenPose's face layout: dlib's 68 points and the two pupils) and where the
//! face looks, from MediaPipe's face landmarker: FaceMesh V2 (478 3-D points with the irises)
//! and its blend-shape model.
//!
//! 1. The face region comes from the body model's face landmarks (as MediaPipe's holistic
//!    graph does): centred between the nose and the middle of eyes and mouth, 1.6 times the
//!    ear-to-ear distance (or 3.2 times eyes-to-mouth) wide, turned with the eye line.
//! 2. `face_landmarks_detector.onnx` (256 x 256 RGB in [0, 1]) gives 478 points (x, y in the
//!    crop, z in the same scale) and a face-presence logit; the points are mapped back to the
//!    image. It runs twice, the second time on the region its own points give.
//! 3. The 68 points are taken from the mesh by the index table [`MESH_OF_68`]; 68 is the
//!    subject's right pupil (the iris centre 468, near 36-41), 69 the left (473).
//! 4. `face_blendshapes.onnx` takes 146 of the points in image pixels ([`BLENDSHAPE_POINTS`],
//!    MediaPipe's `face_blendshapes_graph.cc`) and gives the 52 blend-shape scores; with the
//!    head's rotation (the mesh fitted to the canonical face,
//!    [`socialteach_social::face_look::head_rotation`]) they make the face's [`FaceLook`].
//!
//! The crops are [`crate::crop`]'s rotated, bilinear ones.

use std::path::Path;

pub use socialteach_social::face_look::MESH_OF_68;
use socialteach_types::skeleton::FACE_70;
use socialteach_types::{FaceLook, Keypoint, Rgb8Image};

use crate::blazepose::{self, Landmark, LANDMARKS};
use crate::crop::crop;
pub use crate::crop::Region;
use crate::runtime::{self, sigmoid, Plan};
use crate::{PerceptionError, Result};

/// The 146 mesh points the blend-shape model takes, in its order (MediaPipe's
/// `mediapipe/tasks/cc/vision/face_landmarker/face_blendshapes_graph.cc`,
/// `kLandmarksSubsetIdxs`).
pub const BLENDSHAPE_POINTS: [usize; 146] = [
    0, 1, 4, 5, 6, 7, 8, 10, 13, 14, 17, 21, 33, 37, 39, 40, 46, 52, 53, 54, 55, 58, 61, 63, 65,
    66, 67, 70, 78, 80, 81, 82, 84, 87, 88, 91, 93, 95, 103, 105, 107, 109, 127, 132, 133, 136,
    144, 145, 146, 148, 149, 150, 152, 153, 154, 155, 157, 158, 159, 160, 161, 162, 163, 168, 172,
    173, 176, 178, 181, 185, 191, 195, 197, 234, 246, 249, 251, 263, 267, 269, 270, 276, 282, 283,
    284, 285, 288, 291, 293, 295, 296, 297, 300, 308, 310, 311, 312, 314, 317, 318, 321, 323, 324,
    332, 334, 336, 338, 356, 361, 362, 365, 373, 374, 375, 377, 378, 379, 380, 381, 382, 384, 385,
    386, 387, 388, 389, 390, 397, 398, 400, 402, 405, 409, 415, 454, 466, 468, 469, 470, 471, 472,
    473, 474, 475, 476, 477,
];

/// The blend-shape scores of the eyes in [`FaceLook::eyes`] order: the subject's right eye's
/// `eyeLookInRight`, `eyeLookOutRight`, `eyeLookUpRight`, `eyeLookDownRight`, then the left
/// eye's (MediaPipe's names are the subject's sides: an iris moved towards the image's right
/// raises `eyeLookInRight` and `eyeLookOutLeft`, checked in the converter's notes).
pub const EYE_SCORES: [[usize; 4]; 2] = [[14, 16, 18, 12], [13, 15, 17, 11]];

const MESH_POINTS: usize = 478;
const MESH_SIDE: u32 = 256;
/// The iris centres: the subject's right eye's, then the left's.
const IRIS_CENTRES: [usize; 2] = [468, 473];
const BLENDSHAPES: usize = 52;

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
    /// The 478 mesh points in image pixels (z in the same scale, smaller nearer the camera).
    pub mesh: Vec<[f32; 3]>,
    /// The 52 blend-shape scores, in MediaPipe's order.
    pub blendshapes: Vec<f32>,
    /// Where the face looks (`None` when the head's rotation cannot be fitted).
    pub look: Option<FaceLook>,
    /// The face region the mesh gives for the next frame (MediaPipe's landmarks-to-region
    /// rule); `None` for a degenerate mesh.
    pub next_region: Option<Region>,
}

/// MediaPipe's face landmarker (FaceMesh V2 and the blend-shape model): face-70 keypoints with
/// pupils, and where the face looks.
pub struct FaceModel {
    mesh: Plan,
    blendshapes: Plan,
}

impl std::fmt::Debug for FaceModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("FaceModel")
    }
}

impl FaceModel {
    /// Loads `face_landmarks_detector.onnx` and `face_blendshapes.onnx` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::from_models(&crate::Models::Dir(dir.to_path_buf()))
    }

    /// Loads `face_landmarks_detector.onnx` and `face_blendshapes.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self {
            mesh: runtime::load_named(models, "face_landmarks_detector.onnx")?,
            blendshapes: runtime::load_named(models, "face_blendshapes.onnx")?,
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
        self.run_once(rgb, &refined)
    }

    /// The face in `region` of `rgb` from one pass of the mesh: for a region that already
    /// holds the face well, such as the last frame's [`Face::next_region`] (MediaPipe's face
    /// tracking).
    pub fn run_once(&self, rgb: &Rgb8Image, region: &Region) -> Result<Face> {
        if !(region.size.is_finite() && region.size > 0.0) {
            return Err(PerceptionError::Region {
                what: "face",
                size: region.size,
            });
        }
        let (mesh, presence) = self.mesh(rgb, region)?;
        let mut keypoints = Box::new([Keypoint::MISSING; FACE_70]);
        for (k, &m) in MESH_OF_68.iter().enumerate() {
            keypoints[k] = Keypoint::new(mesh[m][0], mesh[m][1], presence);
        }
        for (slot, &iris) in [68, 69].iter().zip(&IRIS_CENTRES) {
            keypoints[*slot] = Keypoint::new(mesh[iris][0], mesh[iris][1], presence);
        }
        let blendshapes = self.blendshapes(&mesh)?;
        let look =
            socialteach_social::face_look::head_rotation(&mesh).map(|camera_from_head| FaceLook {
                camera_from_head,
                eyes: EYE_SCORES.map(|eye| eye.map(|i| blendshapes[i])),
            });
        Ok(Face {
            keypoints,
            presence,
            next_region: mesh_region(&mesh),
            mesh,
            blendshapes,
            look,
        })
    }

    /// The 478 mesh points (image pixels) in `region` and the face-presence probability.
    fn mesh(&self, rgb: &Rgb8Image, region: &Region) -> Result<(Vec<[f32; 3]>, f32)> {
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
        let depth_scale = region.size / MESH_SIDE as f32;
        let mesh = (0..MESH_POINTS)
            .map(|i| {
                let (x, y) = map.apply(points[3 * i], points[3 * i + 1]);
                [x, y, points[3 * i + 2] * depth_scale]
            })
            .collect();
        Ok((mesh, sigmoid(flag[0])))
    }

    /// The 52 blend-shape scores of a mesh.
    fn blendshapes(&self, mesh: &[[f32; 3]]) -> Result<Vec<f32>> {
        let input: Vec<f32> = BLENDSHAPE_POINTS
            .iter()
            .flat_map(|&i| [mesh[i][0], mesh[i][1]])
            .collect();
        let out = runtime::run_shaped(&self.blendshapes, input, &[1, 146, 2], "blend shapes")?;
        match out.first() {
            Some(scores) if scores.len() == BLENDSHAPES => Ok(scores.clone()),
            _ => Err(runtime::unexpected("blend shapes")),
        }
    }
}

/// The face region a mesh gives: turned with its eye line (33 to 263), centred on the mesh's
/// box in that orientation, 1.5 times the box's longer side (MediaPipe's landmarks-to-region
/// rule); `None` for a degenerate mesh.
fn mesh_region(mesh: &[[f32; 3]]) -> Option<Region> {
    let (r, l) = (*mesh.get(33)?, *mesh.get(263)?);
    let angle = (l[1] - r[1]).atan2(l[0] - r[0]);
    let (c, s) = (angle.cos(), angle.sin());
    // Box of the points turned by -angle.
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for &[x, y, _] in mesh {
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
        assert!(BLENDSHAPE_POINTS.iter().all(|&i| i < MESH_POINTS));
        assert!(EYE_SCORES.iter().flatten().all(|&i| i < BLENDSHAPES));
    }
}
