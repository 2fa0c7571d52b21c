//! Eye contact from the geometry of a face: one gaze ray per person, from the face-70 keypoints
//! alone (ours, or OpenPose's with its pupils 68 and 69), with no model trained on our
//! simulator.
//!
//! 1. Head pose: a weak-perspective fit (scale, rotation, shift; least squares, then the
//!    nearest rotation) of MediaPipe's canonical face ([`CANONICAL_68`]) to the rigid points
//!    of the face: the nose (27-35), the eye corners (36, 39, 42, 45), the mouth corners (48,
//!    54).
//! 2. Each eye: its eyeball centre sits [`GazeRayParams::eyeball_depth_cm`] behind the middle
//!    of its two corners (along the fitted head's depth axis), and its pupil on the eyeball's
//!    sphere of radius [`GazeRayParams::eyeball_radius_cm`]. The pupil's image offset from the
//!    eyeball centre's projection, divided by the projected radius, is the sine of the angle
//!    between the gaze ray and the line back to the camera (in a weak-perspective view, the
//!    line of sight). The two eyes are averaged.
//! 3. Eye contact when that angle is under [`GazeRayParams::threshold_deg`]; the probability
//!    falls off around it as a logistic of width [`GazeRayParams::softness_deg`].
//!
//! The face's own image rotation, scale, position and a mirror image leave the angle as it is
//! (the fit absorbs them), which the real-photo tests check.

use serde::{Deserialize, Serialize};
use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::{Keypoint, Skeleton};

pub use crate::canonical_face::CANONICAL_68;
// A point counts as the 19-keypoint feature's do (not at (0, 0), finite, confidence > 0.1).
use crate::features::valid as ok;

/// The face points the head-pose fit uses: rigid on the skull (the nose, the eye and mouth
/// corners), unlike the jaw line, brows and lips.
pub const RIGID_POINTS: [usize; 15] = [27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45, 48, 54];
/// At least this many rigid points are needed for the head pose.
pub const MIN_RIGID_POINTS: usize = 8;

/// The estimate's geometry and decision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GazeRayParams {
    /// Eye contact when the gaze ray passes within this angle of the camera (degrees).
    pub threshold_deg: f64,
    /// Width of the probability's fall-off around the threshold (degrees): 0.73 at one width
    /// inside, 0.27 at one width outside.
    pub softness_deg: f64,
    /// The eyeball's radius (cm; the human eye's is about 1.2).
    pub eyeball_radius_cm: f64,
    /// How far the eyeball's centre lies behind the middle of the eye corners (cm).
    pub eyeball_depth_cm: f64,
}

impl Default for GazeRayParams {
    fn default() -> Self {
        Self {
            threshold_deg: 15.0,
            softness_deg: 3.0,
            eyeball_radius_cm: 1.2,
            eyeball_depth_cm: 0.5,
        }
    }
}

impl ParamGuard for GazeRayParams {
    type Checked = GazeRayParams;

    fn check(&self) -> Result<GazeRayParams, ParamError> {
        if !(self.threshold_deg > 0.0 && self.threshold_deg < 90.0) {
            return Err(ParamError::new(
                "threshold_deg",
                self.threshold_deg,
                "needs (0, 90)",
            ));
        }
        for (name, v) in [
            ("softness_deg", self.softness_deg),
            ("eyeball_radius_cm", self.eyeball_radius_cm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(name, v, "needs a finite number > 0"));
            }
        }
        if !(self.eyeball_depth_cm.is_finite() && self.eyeball_depth_cm >= 0.0) {
            return Err(ParamError::new(
                "eyeball_depth_cm",
                self.eyeball_depth_cm,
                "needs a finite number >= 0",
            ));
        }
        Ok(*self)
    }
}

/// One person's gaze ray.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GazeRay {
    /// Angle between the gaze ray and the line back to the camera (degrees).
    pub angle_deg: f64,
    /// The gaze direction in the camera's frame (x right, y down, z away from the camera), unit.
    pub direction: [f64; 3],
    /// Angle between the head's facing direction and the line back to the camera (degrees).
    pub head_deg: f64,
    /// How many eyes the ray is made of (1 or 2).
    pub eyes: usize,
}

/// The canonical point `i` in the camera's axes (x right, y down, z away from the camera).
fn model(i: usize) -> [f64; 3] {
    let p = CANONICAL_68[i];
    [p[0], -p[1], -p[2]]
}

/// The weak-perspective pose: image ≈ scale · rows · (model − model mean) + image mean.
struct Pose {
    scale: f64,
    /// The camera's x and y axes in the model's frame (orthonormal rows).
    rows: [[f64; 3]; 2],
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.abs() <= 1e-12 || d.is_nan() {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][c] = b[r];
        }
        *xc = det(m) / d;
    }
    Some(x)
}

/// Fits the pose to the rigid points that are seen.
fn fit_pose(face: &[Keypoint]) -> Option<Pose> {
    let pts: Vec<([f64; 2], [f64; 3])> = RIGID_POINTS
        .iter()
        .filter(|&&i| face.get(i).is_some_and(ok))
        .map(|&i| ([f64::from(face[i].x), f64::from(face[i].y)], model(i)))
        .collect();
    if pts.len() < MIN_RIGID_POINTS {
        return None;
    }
    let n = pts.len() as f64;
    let mut pm = [0.0; 2];
    let mut qm = [0.0; 3];
    for (p, q) in &pts {
        for k in 0..2 {
            pm[k] += p[k] / n;
        }
        for k in 0..3 {
            qm[k] += q[k] / n;
        }
    }
    // M (2 x 3) = A B^-1 with A = sum p q^T, B = sum q q^T (centred): the least-squares map.
    let mut a = [[0.0; 3]; 2];
    let mut b = [[0.0; 3]; 3];
    for (p, q) in &pts {
        let p = [p[0] - pm[0], p[1] - pm[1]];
        let q = [q[0] - qm[0], q[1] - qm[1], q[2] - qm[2]];
        for r in 0..3 {
            for c in 0..3 {
                b[r][c] += q[r] * q[c];
            }
            for (k, ak) in a.iter_mut().enumerate() {
                ak[r] += p[k] * q[r];
            }
        }
    }
    // B is symmetric: row k of M solves B m_k = a_k.
    let m = [solve3(b, a[0])?, solve3(b, a[1])?];
    // The nearest scaled rotation: M = S R with S = (M M^T)^(1/2), a 2 x 2 symmetric square
    // root in closed form.
    let dot = |u: &[f64; 3], v: &[f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let (g00, g01, g11) = (dot(&m[0], &m[0]), dot(&m[0], &m[1]), dot(&m[1], &m[1]));
    let det = g00 * g11 - g01 * g01;
    if det <= 0.0 || det.is_nan() {
        return None;
    }
    let sd = det.sqrt();
    let t = (g00 + g11 + 2.0 * sd).sqrt();
    // S = (G + sqrt(det) I) / t; S^-1 = (S's adjugate) / det(S), det(S) = sqrt(det(G)).
    let s = [[(g00 + sd) / t, g01 / t], [g01 / t, (g11 + sd) / t]];
    let ds = s[0][0] * s[1][1] - s[0][1] * s[1][0];
    let inv = [[s[1][1] / ds, -s[0][1] / ds], [-s[1][0] / ds, s[0][0] / ds]];
    let mut rows = [[0.0; 3]; 2];
    for (r, row) in rows.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = inv[r][0] * m[0][c] + inv[r][1] * m[1][c];
        }
    }
    let scale = (s[0][0] + s[1][1]) / 2.0;
    (scale.is_finite() && scale > 0.0).then_some(Pose { scale, rows })
}

/// The gaze ray of a face-70 keypoint set (`None` when the face, its eye corners or its pupils
/// are not seen well enough).
pub fn gaze_ray(face: &[Keypoint], params: &GazeRayParams) -> Option<GazeRay> {
    if face.len() < 70 {
        return None;
    }
    let pose = fit_pose(face)?;
    // The eyeball centre's offset from the corners' middle, in the image: scale · rows · (0, 0,
    // depth) (behind the face is +z in the model's camera-oriented frame).
    let back = [
        pose.scale * pose.rows[0][2] * params.eyeball_depth_cm,
        pose.scale * pose.rows[1][2] * params.eyeball_depth_cm,
    ];
    let radius = pose.scale * params.eyeball_radius_cm;
    let mut w = [0.0; 2];
    let mut eyes = 0;
    for (a, b, pupil) in [(36, 39, 68), (42, 45, 69)] {
        let (ka, kb, kp) = (face[a], face[b], face[pupil]);
        if !(ok(&ka) && ok(&kb) && ok(&kp)) {
            continue;
        }
        let centre = [
            (f64::from(ka.x) + f64::from(kb.x)) / 2.0 + back[0],
            (f64::from(ka.y) + f64::from(kb.y)) / 2.0 + back[1],
        ];
        w[0] += (f64::from(kp.x) - centre[0]) / radius;
        w[1] += (f64::from(kp.y) - centre[1]) / radius;
        eyes += 1;
    }
    if eyes == 0 {
        return None;
    }
    let w = [w[0] / eyes as f64, w[1] / eyes as f64];
    let sine = w[0].hypot(w[1]).min(1.0);
    let z = -(1.0 - sine * sine).max(0.0).sqrt();
    let norm = (w[0] * w[0] + w[1] * w[1] + z * z).sqrt();
    let direction = [w[0] / norm, w[1] / norm, z / norm];
    // The head's facing direction (towards the camera at rest) is the model's -z; its camera
    // z component is -(rows[0] x rows[1]).z.
    let r = pose.rows;
    let r3z = r[0][0] * r[1][1] - r[0][1] * r[1][0];
    Some(GazeRay {
        angle_deg: sine.asin().to_degrees(),
        direction,
        head_deg: r3z.abs().min(1.0).acos().to_degrees(),
        eyes,
    })
}

/// The eye-contact probability of a ray: a logistic in the angle, 0.5 at the threshold.
pub fn contact_probability(ray: &GazeRay, params: &GazeRayParams) -> f64 {
    1.0 / (1.0 + ((ray.angle_deg - params.threshold_deg) / params.softness_deg).exp())
}

/// The eye-contact probability of a skeleton's face; `None` without a usable face.
pub fn skeleton_contact(sk: &Skeleton, params: &GazeRayParams) -> Option<(f64, GazeRay)> {
    let face = sk.face.as_ref()?;
    let ray = gaze_ray(&face[..], params)?;
    Some((contact_probability(&ray, params), ray))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    /// The canonical face seen by a weak-perspective camera: turned by `yaw` (about the
    /// vertical), scaled by `s`, shifted, with pupils looking along `gaze` (yaw, pitch of the
    /// eyes in the head).
    fn render(yaw: f64, s: f64, eyes: (f64, f64), p: &GazeRayParams) -> Vec<Keypoint> {
        let (c, sn) = (yaw.cos(), yaw.sin());
        // Rotation about the camera's y axis.
        let rot = |q: [f64; 3]| [c * q[0] + sn * q[2], q[1], -sn * q[0] + c * q[2]];
        let proj = |q: [f64; 3]| {
            let r = rot(q);
            Keypoint::new((300.0 + s * r[0]) as f32, (200.0 + s * r[1]) as f32, 0.9)
        };
        let mut face: Vec<Keypoint> = (0..68).map(|i| proj(model(i))).collect();
        for (a, b) in [(36, 39), (42, 45)] {
            let (qa, qb) = (model(a), model(b));
            let mid = [
                (qa[0] + qb[0]) / 2.0,
                (qa[1] + qb[1]) / 2.0,
                (qa[2] + qb[2]) / 2.0,
            ];
            let centre = [mid[0], mid[1], mid[2] + p.eyeball_depth_cm];
            // Gaze in the head: towards the camera (-z) turned by the eyes' yaw and pitch.
            let g = [
                eyes.0.sin() * eyes.1.cos(),
                eyes.1.sin(),
                -eyes.0.cos() * eyes.1.cos(),
            ];
            let r = p.eyeball_radius_cm;
            face.push(proj([
                centre[0] + r * g[0],
                centre[1] + r * g[1],
                centre[2] + r * g[2],
            ]));
        }
        face
    }

    #[test]
    fn a_frontal_face_looking_at_the_camera_has_a_zero_angle() {
        let p = GazeRayParams::default();
        let ray = gaze_ray(&render(0.0, 12.0, (0.0, 0.0), &p), &p).unwrap();
        assert!(ray.angle_deg < 0.5, "{ray:?}");
        assert!(ray.head_deg < 0.5, "{ray:?}");
        assert_eq!(ray.eyes, 2);
    }

    #[test]
    fn the_angle_is_the_gaze_angle_whatever_the_head_does() {
        let p = GazeRayParams::default();
        // A head turned 30 degrees whose eyes turn back by 30 looks at the camera (the head's
        // turn takes its forward direction to -x, the eyes' to +x); one whose eyes stay in the
        // head looks 30 degrees away, and one whose eyes turn on with the head 60.
        let back = gaze_ray(
            &render(
                std::f64::consts::FRAC_PI_6,
                10.0,
                (std::f64::consts::FRAC_PI_6, 0.0),
                &p,
            ),
            &p,
        )
        .unwrap();
        assert!(back.angle_deg < 2.0, "{back:?}");
        assert!((back.head_deg - 30.0).abs() < 2.0, "{back:?}");
        let away = gaze_ray(
            &render(std::f64::consts::FRAC_PI_6, 10.0, (0.0, 0.0), &p),
            &p,
        )
        .unwrap();
        assert!((away.angle_deg - 30.0).abs() < 2.0, "{away:?}");
        let further = gaze_ray(
            &render(
                std::f64::consts::FRAC_PI_6,
                10.0,
                (-std::f64::consts::FRAC_PI_6, 0.0),
                &p,
            ),
            &p,
        )
        .unwrap();
        assert!((further.angle_deg - 60.0).abs() < 2.0, "{further:?}");
        // Eyes turned up 20 degrees in a frontal head.
        let up = gaze_ray(&render(0.0, 10.0, (0.0, 0.349), &p), &p).unwrap();
        assert!((up.angle_deg - 20.0).abs() < 1.0, "{up:?}");
        assert!(contact_probability(&back, &p) > 0.9);
        assert!(contact_probability(&away, &p) < 0.1);
    }

    #[test]
    fn too_few_points_or_no_pupils_give_no_ray() {
        let p = GazeRayParams::default();
        let mut face = render(0.0, 12.0, (0.0, 0.0), &p);
        face[68] = Keypoint::MISSING;
        face[69] = Keypoint::MISSING;
        assert!(gaze_ray(&face, &p).is_none());
        let mut face = render(0.0, 12.0, (0.0, 0.0), &p);
        for &i in &RIGID_POINTS[..8] {
            face[i] = Keypoint::MISSING;
        }
        assert!(gaze_ray(&face, &p).is_none());
        assert!(gaze_ray(&face[..40], &p).is_none());
    }

    #[test]
    fn parameters_out_of_range_are_refused_by_name() {
        let p = GazeRayParams {
            threshold_deg: 95.0,
            ..Default::default()
        };
        let e = p.check().unwrap_err().to_string();
        assert!(e.contains("threshold_deg"), "{e}");
    }
}
