//! Eye contact and the gaze direction from a face landmarker's measurement ([`FaceLook`]):
//! the route of MediaPipe's face landmarker, FaceMesh V2's 3-D points and its blend shapes.
//!
//! 1. Head pose ([`head_rotation`]): the rotation of the least-squares similarity (Kabsch,
//!    with scale) that carries MediaPipe's canonical face ([`CANONICAL_68`], its rigid points
//!    [`RIGID_POINTS`]: nose, eye and mouth corners) onto the same points of the 3-D mesh
//!    (image pixels; FaceMesh V2's depth is in the same scale as x).
//! 2. The eyes in the head: the blend-shape model's `eyeLookIn/Out` of both eyes give a yaw,
//!    `eyeLookUp/Down` a pitch, each score times [`FaceLookParams::eye_yaw_deg`] or
//!    [`FaceLookParams::eye_pitch_deg`] (the eye's turn at a full score), both eyes averaged.
//!    The rest pitch ([`FaceLookParams::pitch_offset_deg`]) is taken away from it.
//! 3. The gaze direction in the camera's frame is the head's rotation of that eye direction;
//!    its angle to the line back to the camera (weak perspective: the optical axis, as the
//!    geometric gaze ray's) gives eye contact under [`FaceLookParams::threshold_deg`], a
//!    logistic of width [`FaceLookParams::softness_deg`] around it.
//!
//! The thresholds and the eyes' gains are set on the calibration faces (docs/social.md); the
//! decision is held to the labelled real faces of `crates/perception/tests/data`.

use faer::Mat;
use serde::{Deserialize, Serialize};
use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::{FaceLook, Skeleton};

use crate::canonical_face::CANONICAL_68;
pub use crate::gaze_ray::RIGID_POINTS;

/// Face-mesh index of each of dlib's 68 points: jaw 0-16, brows 17-26, nose 27-35, eyes 36-47
/// (36 the subject's right eye's outer corner, 39 its inner; 42 the left eye's inner, 45 its
/// outer; then upper and lower lids), outer lips 48-59, inner lips 60-67. The same in FaceMesh
/// V1 and V2 (V2 adds the irises, 468-477).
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

/// The gaze estimate's gains and decision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaceLookParams {
    /// Eye contact when the gaze passes within this angle of the camera (degrees).
    pub threshold_deg: f64,
    /// Width of the probability's fall-off around the threshold (degrees).
    pub softness_deg: f64,
    /// The eye's sideways turn at a full `eyeLookIn` or `eyeLookOut` score (degrees).
    pub eye_yaw_deg: f64,
    /// The eye's vertical turn at a full `eyeLookUp` or `eyeLookDown` score (degrees).
    pub eye_pitch_deg: f64,
    /// The rest pitch: how far up (positive) the gaze of a face that looks ahead reads without
    /// this offset (degrees); taken away from the gaze and the head's direction. The canonical
    /// face's forward axis is not a face's line of sight.
    pub pitch_offset_deg: f64,
}

impl Default for FaceLookParams {
    /// The eyes' gains measured by moving a real face's irises on a 1.2 cm eyeball
    /// (`oracles/gaze/eye_gain.py`: 32.5 and 28.6 degrees per unit of score, the medians of
    /// turns of 5-28 degrees). Set on the 216 calibration faces
    /// (`scripts/calibrate_eye_contact.py`, docs/social.md, "Eye contact on real faces"): the
    /// rest pitch their median gaze pitch without it (-11.6 degrees), the threshold the 85th
    /// percentile of their gaze angles with it (17.8 degrees).
    fn default() -> Self {
        Self {
            threshold_deg: 18.0,
            softness_deg: 3.0,
            eye_yaw_deg: 32.5,
            eye_pitch_deg: 28.5,
            pitch_offset_deg: -11.6,
        }
    }
}

impl ParamGuard for FaceLookParams {
    type Checked = FaceLookParams;

    fn check(&self) -> Result<FaceLookParams, ParamError> {
        if !(self.threshold_deg > 0.0 && self.threshold_deg < 90.0) {
            return Err(ParamError::new(
                "threshold_deg",
                self.threshold_deg,
                "needs (0, 90)",
            ));
        }
        if !(self.softness_deg.is_finite() && self.softness_deg > 0.0) {
            return Err(ParamError::new(
                "softness_deg",
                self.softness_deg,
                "needs a finite number > 0",
            ));
        }
        for (name, v) in [
            ("eye_yaw_deg", self.eye_yaw_deg),
            ("eye_pitch_deg", self.eye_pitch_deg),
        ] {
            if !(0.0..=90.0).contains(&v) {
                return Err(ParamError::new(name, v, "needs [0, 90]"));
            }
        }
        if !(-45.0..=45.0).contains(&self.pitch_offset_deg) {
            return Err(ParamError::new(
                "pitch_offset_deg",
                self.pitch_offset_deg,
                "needs [-45, 45]",
            ));
        }
        Ok(*self)
    }
}

/// One person's gaze, from their [`FaceLook`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LookGaze {
    /// Angle between the gaze and the line back to the camera (degrees).
    pub angle_deg: f64,
    /// The gaze direction in the camera's frame (x right, y down, z away from the camera), unit.
    pub direction: [f64; 3],
    /// The gaze's yaw (degrees): positive towards the image's right, 0 towards the camera.
    pub yaw_deg: f64,
    /// The gaze's pitch (degrees): positive up.
    pub pitch_deg: f64,
    /// The head's facing direction in the camera's frame, unit.
    pub head_direction: [f64; 3],
    /// The head's yaw and pitch (degrees), as the gaze's.
    pub head_yaw_deg: f64,
    /// See `head_yaw_deg`.
    pub head_pitch_deg: f64,
    /// Angle between the head's facing direction and the line back to the camera (degrees).
    pub head_angle_deg: f64,
}

/// The canonical point `i` in the camera's axes at rest (x right, y down, z away).
fn model(i: usize) -> [f64; 3] {
    let p = CANONICAL_68[i];
    [p[0], -p[1], -p[2]]
}

/// The head's rotation (row-major, `camera_from_head`) from FaceMesh V2's 478 (or V1's 468)
/// 3-D points in image pixels; `None` for too few finite points or a degenerate fit.
pub fn head_rotation(mesh: &[[f32; 3]]) -> Option<[[f32; 3]; 3]> {
    let pts: Vec<([f64; 3], [f64; 3])> = RIGID_POINTS
        .iter()
        .filter_map(|&i| {
            let p = mesh.get(MESH_OF_68[i])?;
            p.iter().all(|v| v.is_finite()).then(|| {
                (
                    [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])],
                    model(i),
                )
            })
        })
        .collect();
    if pts.len() < crate::gaze_ray::MIN_RIGID_POINTS {
        return None;
    }
    let n = pts.len() as f64;
    let (mut pm, mut qm) = ([0.0; 3], [0.0; 3]);
    for (p, q) in &pts {
        for k in 0..3 {
            pm[k] += p[k] / n;
            qm[k] += q[k] / n;
        }
    }
    // H = sum (p - pm)(q - qm)^T: the image points against the model's.
    let h = Mat::<f64>::from_fn(3, 3, |r, c| {
        pts.iter()
            .map(|(p, q)| (p[r] - pm[r]) * (q[c] - qm[c]))
            .sum()
    });
    let svd = h.svd().ok()?;
    let (u, v) = (svd.U(), svd.V());
    // R = U diag(1, 1, d) V^T, d making it a rotation (not a reflection).
    let det = |m: faer::MatRef<'_, f64>| {
        m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
            - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
            + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
    };
    let d = if det(u) * det(v) < 0.0 { -1.0 } else { 1.0 };
    let mut r = [[0f32; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            let v = u[(i, 0)] * v[(j, 0)] + u[(i, 1)] * v[(j, 1)] + d * u[(i, 2)] * v[(j, 2)];
            *x = v as f32;
        }
    }
    r.iter().flatten().all(|v| v.is_finite()).then_some(r)
}

/// The yaw (positive towards the image's right) and pitch (positive up) of a direction in the
/// camera's frame, degrees; (0, 0) towards the camera.
pub fn yaw_pitch(d: [f64; 3]) -> (f64, f64) {
    (
        d[0].atan2(-d[2]).to_degrees(),
        (-d[1]).atan2(d[0].hypot(d[2])).to_degrees(),
    )
}

/// The gaze of a [`FaceLook`]; `None` for a measurement that is not finite.
pub fn look_gaze(look: &FaceLook, params: &FaceLookParams) -> Option<LookGaze> {
    let finite = look
        .camera_from_head
        .iter()
        .flatten()
        .all(|v| v.is_finite())
        && look.eyes.iter().flatten().all(|v| v.is_finite());
    if !finite {
        return None;
    }
    // Eye scores: in, out, up, down. In the head's frame (x to the subject's left), the right
    // eye looks left (+x) when it looks in, the left eye when it looks out.
    let [r, l] = look.eyes.map(|e| e.map(f64::from));
    let side = ((r[0] - r[1]) + (l[1] - l[0])) / 2.0;
    let down = ((r[3] - r[2]) + (l[3] - l[2])) / 2.0;
    let (yaw, pitch) = (
        (side * params.eye_yaw_deg).to_radians(),
        (down * params.eye_pitch_deg + params.pitch_offset_deg).to_radians(),
    );
    // Forward is -z in the head's frame; a downward pitch is +y.
    let in_head = [
        yaw.sin() * pitch.cos(),
        pitch.sin(),
        -yaw.cos() * pitch.cos(),
    ];
    let rot = look.camera_from_head.map(|row| row.map(f64::from));
    let apply = |v: [f64; 3]| {
        let mut o = [0.0; 3];
        for (i, oi) in o.iter_mut().enumerate() {
            *oi = (0..3).map(|j| rot[i][j] * v[j]).sum();
        }
        let norm = o.iter().map(|x| x * x).sum::<f64>().sqrt();
        o.map(|x| x / norm)
    };
    let direction = apply(in_head);
    let rest = params.pitch_offset_deg.to_radians();
    let head_direction = apply([0.0, rest.sin(), -rest.cos()]);
    if !direction
        .iter()
        .chain(&head_direction)
        .all(|v| v.is_finite())
    {
        return None;
    }
    let angle = |d: [f64; 3]| (-d[2]).clamp(-1.0, 1.0).acos().to_degrees();
    let (yaw_deg, pitch_deg) = yaw_pitch(direction);
    let (head_yaw_deg, head_pitch_deg) = yaw_pitch(head_direction);
    Some(LookGaze {
        angle_deg: angle(direction),
        direction,
        yaw_deg,
        pitch_deg,
        head_direction,
        head_yaw_deg,
        head_pitch_deg,
        head_angle_deg: angle(head_direction),
    })
}

/// The eye-contact probability of a gaze: a logistic in the angle, 0.5 at the threshold.
pub fn contact_probability(gaze: &LookGaze, params: &FaceLookParams) -> f64 {
    1.0 / (1.0 + ((gaze.angle_deg - params.threshold_deg) / params.softness_deg).exp())
}

/// The eye-contact probability of a skeleton's face look; `None` without one.
pub fn skeleton_look(sk: &Skeleton, params: &FaceLookParams) -> Option<(f64, LookGaze)> {
    let gaze = look_gaze(sk.look.as_ref()?, params)?;
    Some((contact_probability(&gaze, params), gaze))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The canonical face's points as a mesh seen by a camera: turned by `yaw` about the
    /// vertical axis, scaled and shifted.
    fn mesh(yaw_deg: f64) -> Vec<[f32; 3]> {
        let (s, c) = yaw_deg.to_radians().sin_cos();
        let mut m = vec![[f32::NAN; 3]; 478];
        for (i, &k) in MESH_OF_68.iter().enumerate() {
            let p = model(i);
            let q = [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]];
            m[k] = [
                (300.0 + 8.0 * q[0]) as f32,
                (200.0 + 8.0 * q[1]) as f32,
                (8.0 * q[2]) as f32,
            ];
        }
        m
    }

    #[test]
    fn a_frontal_face_faces_the_camera_and_a_turned_one_is_turned() {
        let p = FaceLookParams {
            pitch_offset_deg: 0.0,
            ..FaceLookParams::default()
        };
        let straight = FaceLook {
            camera_from_head: head_rotation(&mesh(0.0)).unwrap(),
            eyes: [[0.0; 4]; 2],
        };
        let g = look_gaze(&straight, &p).unwrap();
        assert!(g.angle_deg < 1e-3 && g.head_angle_deg < 1e-3, "{g:?}");
        assert!(contact_probability(&g, &p) > 0.99);
        // Turned 30 degrees: the face's forward (-z) goes to -x in the camera for a positive
        // turn of the points about y.
        let turned = FaceLook {
            camera_from_head: head_rotation(&mesh(30.0)).unwrap(),
            eyes: [[0.0; 4]; 2],
        };
        let g = look_gaze(&turned, &p).unwrap();
        assert!((g.head_angle_deg - 30.0).abs() < 1e-3, "{g:?}");
        assert!((g.head_yaw_deg + 30.0).abs() < 1e-3, "{g:?}");
        // The eyes turned back towards the camera by as much: the right eye looks out and the
        // left eye in (towards the subject's right, the image's left... and back to the camera).
        let back = 30.0 / p.eye_yaw_deg;
        let eyes_back = FaceLook {
            eyes: [[back as f32, 0.0, 0.0, 0.0], [0.0, back as f32, 0.0, 0.0]],
            ..turned
        };
        let g = look_gaze(&eyes_back, &p).unwrap();
        assert!(g.angle_deg < 1e-3, "{g:?}");
    }

    #[test]
    fn eyes_looking_down_pitch_the_gaze_down() {
        let p = FaceLookParams {
            pitch_offset_deg: 0.0,
            ..FaceLookParams::default()
        };
        let look = FaceLook {
            camera_from_head: head_rotation(&mesh(0.0)).unwrap(),
            eyes: [[0.0, 0.0, 0.0, 1.0]; 2],
        };
        let g = look_gaze(&look, &p).unwrap();
        assert!((g.pitch_deg + p.eye_pitch_deg).abs() < 1e-6, "{g:?}");
        assert!((g.angle_deg - p.eye_pitch_deg).abs() < 1e-6);
        assert!(contact_probability(&g, &p) < 0.05);
    }

    #[test]
    fn the_rest_pitch_is_taken_away() {
        let p = FaceLookParams {
            pitch_offset_deg: 10.0,
            ..FaceLookParams::default()
        };
        let look = FaceLook {
            camera_from_head: head_rotation(&mesh(0.0)).unwrap(),
            eyes: [[0.0; 4]; 2],
        };
        // A face reading 10 degrees up at rest now reads 10 degrees down when it is frontal.
        let g = look_gaze(&look, &p).unwrap();
        assert!((g.pitch_deg + 10.0).abs() < 1e-6 && (g.head_pitch_deg + 10.0).abs() < 1e-6);
    }

    #[test]
    fn bad_measurements_give_no_gaze() {
        assert!(head_rotation(&[[f32::NAN; 3]; 478]).is_none());
        assert!(head_rotation(&[]).is_none());
        let look = FaceLook {
            camera_from_head: [[f32::NAN; 3]; 3],
            eyes: [[0.0; 4]; 2],
        };
        assert!(look_gaze(&look, &FaceLookParams::default()).is_none());
        assert!(FaceLookParams {
            threshold_deg: 0.0,
            ..FaceLookParams::default()
        }
        .check()
        .is_err());
    }
}
