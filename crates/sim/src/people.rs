//! Articulated people: joints from a pose, body primitives, and keypoints in the OpenPose
//! layout (BODY_25 + face-70) with OpenPose-like errors.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use socialteach_types::skeleton::{BODY_25, FACE_70};
use socialteach_types::{Intrinsics, Keypoint, Skeleton};

use crate::geom::{v3, Rot, V3};
use crate::render::{Buffers, Material, Pattern, Primitive, Shape, SurfaceId};

/// Appearance and size of one person.
#[derive(Clone, Debug)]
pub struct Person {
    /// Their name in the truth files.
    pub name: String,
    /// The surface id of their body (masks, truth).
    pub surface: SurfaceId,
    /// Body scale (1 = 1.75 m).
    pub scale: f64,
    /// Skin colour, linear RGB.
    pub skin: [f32; 3],
    /// Hair colour.
    pub hair: [f32; 3],
    /// Shirt colour.
    pub shirt: [f32; 3],
    /// Trousers colour.
    pub trousers: [f32; 3],
}

/// Where a person is and what they do in one frame.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    /// Ground point under the pelvis (y = floor).
    pub feet: V3,
    /// Direction the body faces (horizontal).
    pub facing: V3,
    /// Direction the head faces.
    pub head_dir: V3,
    /// Direction the eyes look.
    pub gaze_dir: V3,
    /// Wrist targets; `None` = arm hanging.
    pub right_wrist: Option<V3>,
    /// Left wrist target.
    pub left_wrist: Option<V3>,
    /// Leg swing phase for walking (0 = standing).
    pub stride: f64,
}

/// 3-D joints of a posed person.
#[derive(Clone, Debug)]
pub struct Joints {
    /// BODY_25 joints.
    pub body: [V3; BODY_25],
    /// Face-70 points.
    pub face: [V3; FACE_70],
    /// Outward normal of each face point (for visibility).
    pub face_normal: [V3; FACE_70],
    /// Centre of the head.
    pub head_centre: V3,
    /// Orientation of the head.
    pub head_rot: Rot,
    /// Centre of the right hand.
    pub right_hand: V3,
    /// Centre of the left hand.
    pub left_hand: V3,
}

impl Joints {
    /// The joints in the frame of a camera at the origin turned by `cam` (camera to world).
    pub fn to_camera(&self, cam: &Rot) -> Joints {
        let f = |v: V3| cam.apply_inv(v);
        Joints {
            body: self.body.map(f),
            face: self.face.map(f),
            face_normal: self.face_normal.map(f),
            head_centre: f(self.head_centre),
            head_rot: Rot {
                cols: self.head_rot.cols.map(f),
            },
            right_hand: f(self.right_hand),
            left_hand: f(self.left_hand),
        }
    }
}

const HEAD_R: f64 = 0.1;

/// Face-70 in the head frame (x = the person's right, y down, z forward), unit head radius.
fn face_template() -> [V3; FACE_70] {
    let mut p = [V3::default(); FACE_70];
    for (i, q) in p.iter_mut().enumerate().take(17) {
        let th = std::f64::consts::PI * i as f64 / 16.0;
        *q = v3(0.75 * th.cos(), 0.2 + 0.8 * th.sin(), 0.6 + 0.3 * th.sin());
    }
    for i in 0..5 {
        p[17 + i] = v3(0.65 - 0.1 * i as f64, -0.45, 0.85);
        p[22 + i] = v3(-0.25 - 0.1 * i as f64, -0.45, 0.85);
    }
    for i in 0..4 {
        p[27 + i] = v3(0.0, -0.3 + 0.11 * i as f64, 0.95 + 0.05 * i as f64);
    }
    for i in 0..5 {
        p[31 + i] = v3(0.2 - 0.1 * i as f64, 0.25, 1.0);
    }
    for (e, cx) in [(36, 0.32), (42, -0.32)] {
        for k in 0..6 {
            let a = std::f64::consts::PI * 2.0 * k as f64 / 6.0;
            let s = if cx > 0.0 { 1.0 } else { -1.0 };
            p[e + k] = v3(cx + s * 0.12 * a.cos(), -0.25 + 0.05 * a.sin(), 0.88);
        }
    }
    for k in 0..12 {
        let a = std::f64::consts::PI * 2.0 * k as f64 / 12.0;
        p[48 + k] = v3(0.25 * a.cos(), 0.55 + 0.12 * a.sin(), 0.85);
    }
    for k in 0..8 {
        let a = std::f64::consts::PI * 2.0 * k as f64 / 8.0;
        p[60 + k] = v3(0.15 * a.cos(), 0.55 + 0.05 * a.sin(), 0.86);
    }
    p[68] = v3(0.32, -0.25, 0.9);
    p[69] = v3(-0.32, -0.25, 0.9);
    p
}

fn arm(shoulder: V3, target: V3, l1: f64, l2: f64, outward: V3) -> (V3, V3) {
    let to = target - shoulder;
    let d = to.norm().clamp(0.05, (l1 + l2) * 0.999);
    let u = to.normalized();
    let wrist = shoulder + u * d;
    let a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let h = (l1 * l1 - a * a).max(0.0).sqrt();
    let bend = v3(0.0, 1.0, 0.0) * 0.6 + outward * 0.8;
    let perp = (bend - u * bend.dot(u)).normalized();
    (shoulder + u * a + perp * h, wrist)
}

impl Person {
    /// The 3-D joints of this person in `pose`, standing on the floor at `floor_y`.
    pub fn joints(&self, pose: &Pose, floor_y: f64) -> Joints {
        let s = self.scale;
        let fwd = v3(pose.facing.x, 0.0, pose.facing.z).normalized();
        let up = v3(0.0, -1.0, 0.0);
        // The person's right (a person facing the camera has it on the image left).
        let right = v3(0.0, 1.0, 0.0).cross(fwd);
        let mid_hip = v3(pose.feet.x, floor_y - 0.95 * s, pose.feet.z);
        let neck = mid_hip + up * (0.55 * s);
        let head_centre = neck + up * (0.16 * s) + fwd * (0.02 * s);
        let head_rot = Rot::looking(pose.head_dir);
        let r_sh = neck + right * (0.19 * s) + up * (-0.02 * s);
        let l_sh = neck - right * (0.19 * s) + up * (-0.02 * s);
        let hang = |sh: V3, side: f64| sh + up * (-0.52 * s) + right * (side * 0.06 * s);
        let (l1, l2) = (0.29 * s, 0.27 * s);
        let (r_el, r_wr) = arm(
            r_sh,
            pose.right_wrist.unwrap_or_else(|| hang(r_sh, 1.0)),
            l1,
            l2,
            right,
        );
        let (l_el, l_wr) = arm(
            l_sh,
            pose.left_wrist.unwrap_or_else(|| hang(l_sh, -1.0)),
            l1,
            l2,
            -right,
        );
        let r_hip = mid_hip + right * (0.1 * s);
        let l_hip = mid_hip - right * (0.1 * s);
        let swing = (pose.stride).sin() * 0.25;
        let leg = |hip: V3, ph: f64| {
            let knee = hip + up * (-0.45 * s) + fwd * (0.45 * s * ph);
            let ankle = v3(hip.x, floor_y - 0.08 * s, hip.z) + fwd * (0.9 * s * ph);
            (knee, ankle)
        };
        let (r_kn, r_an) = leg(r_hip, swing);
        let (l_kn, l_an) = leg(l_hip, -swing);
        let hp = |q: V3| head_centre + head_rot.apply(q * (HEAD_R * s));
        let mut body = [V3::default(); BODY_25];
        body[0] = hp(v3(0.0, 0.05, 1.05));
        body[1] = neck;
        body[2] = r_sh;
        body[3] = r_el;
        body[4] = r_wr;
        body[5] = l_sh;
        body[6] = l_el;
        body[7] = l_wr;
        body[8] = mid_hip;
        body[9] = r_hip;
        body[10] = r_kn;
        body[11] = r_an;
        body[12] = l_hip;
        body[13] = l_kn;
        body[14] = l_an;
        body[15] = hp(v3(0.32, -0.25, 0.9));
        body[16] = hp(v3(-0.32, -0.25, 0.9));
        body[17] = hp(v3(0.95, -0.1, 0.0));
        body[18] = hp(v3(-0.95, -0.1, 0.0));
        body[19] = l_an + fwd * (0.16 * s) - right * (0.03 * s);
        body[20] = l_an + fwd * (0.14 * s) - right * (0.07 * s);
        body[21] = l_an - fwd * (0.05 * s);
        body[22] = r_an + fwd * (0.16 * s) + right * (0.03 * s);
        body[23] = r_an + fwd * (0.14 * s) + right * (0.07 * s);
        body[24] = r_an - fwd * (0.05 * s);
        let tmpl = face_template();
        // Pupils follow the gaze, within the eye opening.
        let g = head_rot.apply_inv(pose.gaze_dir.normalized());
        let shift = v3(
            (g.x * 0.15).clamp(-0.08, 0.08),
            (g.y * 0.06).clamp(-0.04, 0.04),
            0.0,
        );
        let mut face = [V3::default(); FACE_70];
        let mut face_normal = [V3::default(); FACE_70];
        for i in 0..FACE_70 {
            let q = if i >= 68 { tmpl[i] + shift } else { tmpl[i] };
            face[i] = hp(q);
            face_normal[i] = head_rot.apply(q.normalized());
        }
        Joints {
            body,
            face,
            face_normal,
            head_centre,
            head_rot,
            right_hand: r_wr + (r_wr - r_el).normalized() * (0.06 * s),
            left_hand: l_wr + (l_wr - l_el).normalized() * (0.06 * s),
        }
    }

    /// Body primitives for rendering.
    pub fn primitives(&self, j: &Joints, out: &mut Vec<Primitive>) {
        let s = self.scale;
        let m = |colour| Material {
            colour,
            pattern: Pattern::Plain,
            id: self.surface,
        };
        let shirt = Material {
            colour: self.shirt,
            pattern: Pattern::Stripes {
                other: [
                    self.shirt[0] * 0.8,
                    self.shirt[1] * 0.8,
                    self.shirt[2] * 0.8,
                ],
                period: 0.06,
            },
            id: self.surface,
        };
        let b = &j.body;
        let cap = |a: V3, bb: V3, r: f64, mat: Material| Primitive {
            shape: Shape::Capsule { a, b: bb, r },
            material: mat,
        };
        out.push(cap(
            b[1] + v3(0.0, 0.06 * s, 0.0),
            b[8] + v3(0.0, -0.05 * s, 0.0),
            0.15 * s,
            shirt,
        ));
        out.push(cap(b[2], b[5], 0.07 * s, shirt));
        out.push(Primitive {
            shape: Shape::Sphere {
                c: j.head_centre,
                r: HEAD_R * s,
            },
            material: m(self.skin),
        });
        out.push(Primitive {
            shape: Shape::Sphere {
                c: j.head_centre + j.head_rot.apply(v3(0.0, -0.2, -0.25) * (HEAD_R * s)),
                r: HEAD_R * s * 0.98,
            },
            material: m(self.hair),
        });
        for e in [15usize, 16] {
            out.push(Primitive {
                shape: Shape::Sphere {
                    c: b[e],
                    r: 0.012 * s,
                },
                material: m([0.95, 0.95, 0.95]),
            });
        }
        for p in [68usize, 69] {
            let c = j.face[p] + j.face_normal[p] * (0.004 * s);
            out.push(Primitive {
                shape: Shape::Sphere { c, r: 0.006 * s },
                material: m([0.08, 0.06, 0.05]),
            });
        }
        out.push(cap(b[1], j.head_centre, 0.045 * s, m(self.skin)));
        for (sh, el, wr, hand) in [
            (b[2], b[3], b[4], j.right_hand),
            (b[5], b[6], b[7], j.left_hand),
        ] {
            out.push(cap(sh, el, 0.05 * s, shirt));
            out.push(cap(el, wr, 0.04 * s, m(self.skin)));
            out.push(Primitive {
                shape: Shape::Sphere {
                    c: hand,
                    r: 0.045 * s,
                },
                material: m(self.skin),
            });
        }
        for (hip, kn, an) in [(b[9], b[10], b[11]), (b[12], b[13], b[14])] {
            out.push(cap(hip, kn, 0.075 * s, m(self.trousers)));
            out.push(cap(kn, an, 0.06 * s, m(self.trousers)));
        }
        out.push(cap(b[11], b[22], 0.045 * s, m([0.1, 0.1, 0.1])));
        out.push(cap(b[14], b[19], 0.045 * s, m([0.1, 0.1, 0.1])));
    }
}

/// How OpenPose-like the simulated detections are.
#[derive(Clone, Copy, Debug)]
pub struct DetectorModel {
    /// Probability that a visible keypoint is dropped.
    pub drop: f64,
    /// Probability per person and frame that left and right arms are swapped.
    pub swap: f64,
}

impl Default for DetectorModel {
    fn default() -> Self {
        Self {
            drop: 0.03,
            swap: 0.01,
        }
    }
}

/// The OpenPose view of a person, or `None` when the person is not in view.
pub fn observe(
    person: &Person,
    j: &Joints,
    k: &Intrinsics,
    buffers: &Buffers,
    model: &DetectorModel,
    rng: &mut impl Rng,
) -> Option<Skeleton> {
    let jitter_unit = Normal::new(0.0, 1.0).ok()?;
    let see = |p: V3, facing: Option<V3>, face: bool, rng: &mut dyn rand::RngCore| -> Keypoint {
        if p.z <= 0.1 {
            return Keypoint::MISSING;
        }
        let u = k.fx * p.x / p.z + k.cx;
        let v = k.fy * p.y / p.z + k.cy;
        if !k.contains(u, v) {
            return Keypoint::MISSING;
        }
        let i = (v as u32 * k.width + u as u32) as usize;
        // Hidden behind another surface: OpenPose still infers a joint just behind something
        // close to it (a wrist behind the held object), with less confidence, and loses it
        // behind something far in front (a person passing by).
        let zb = f64::from(buffers.depth[i]);
        let hidden = zb < p.z - 0.05 && buffers.id[i] != person.surface;
        if hidden && zb < p.z - 0.5 {
            return Keypoint::MISSING;
        }
        let mut c = (0.92 - 0.09 * (p.z - 0.8).max(0.0)).clamp(0.15, 0.95);
        if hidden {
            c *= 0.45;
        }
        if let Some(n) = facing {
            let view = (-p).normalized();
            let cos = n.dot(view);
            if cos <= 0.05 {
                return Keypoint::MISSING;
            }
            c *= cos.sqrt();
        }
        if face {
            c *= 0.85;
        }
        c += 0.06 * jitter_unit.sample(rng);
        if rng.random::<f64>() < model.drop || c < 0.05 {
            return Keypoint::MISSING;
        }
        let sigma = 0.8 + 0.6 * p.z;
        Keypoint::new(
            (u + sigma * jitter_unit.sample(rng)) as f32,
            (v + sigma * jitter_unit.sample(rng)) as f32,
            c.clamp(0.05, 0.98) as f32,
        )
    };
    let mut sk = Skeleton::default();
    for (i, p) in j.body.iter().enumerate() {
        let facing = match i {
            0 | 15 | 16 => Some(j.head_rot.apply(v3(0.0, 0.0, 1.0))),
            17 => Some(j.head_rot.apply(v3(1.0, 0.0, 0.3).normalized())),
            18 => Some(j.head_rot.apply(v3(-1.0, 0.0, 0.3).normalized())),
            _ => None,
        };
        sk.body[i] = see(*p, facing, false, rng);
    }
    let mut face = Box::new([Keypoint::MISSING; FACE_70]);
    for i in 0..FACE_70 {
        face[i] = see(j.face[i], Some(j.face_normal[i]), true, rng);
    }
    if face.iter().any(|k| k.c > 0.0) {
        sk.face = Some(face);
    }
    let visible = sk.body.iter().filter(|k| k.c > 0.0).count();
    if visible < 3 {
        return None;
    }
    if rng.random::<f64>() < model.swap {
        for (a, b) in [(2, 5), (3, 6), (4, 7)] {
            sk.body.swap(a, b);
        }
    }
    Some(sk)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn teacher() -> Person {
        Person {
            name: "t".into(),
            surface: 10,
            scale: 1.0,
            skin: [0.8, 0.6, 0.5],
            hair: [0.2, 0.1, 0.05],
            shirt: [0.2, 0.3, 0.7],
            trousers: [0.2, 0.2, 0.2],
        }
    }

    #[test]
    fn facing_person_has_right_side_on_image_left() {
        let p = teacher();
        let pose = Pose {
            feet: v3(0.0, 1.35, 2.0),
            facing: v3(0.0, 0.0, -1.0),
            head_dir: v3(0.0, 0.0, -1.0),
            gaze_dir: v3(0.0, 0.0, -1.0),
            right_wrist: None,
            left_wrist: None,
            stride: 0.0,
        };
        let j = p.joints(&pose, 1.35);
        assert!(
            j.body[4].x < j.body[7].x,
            "right wrist left of left wrist in the image"
        );
        assert!(j.body[15].x < j.body[16].x);
        assert!(j.face[36].x < j.face[45].x);
        assert!(j.body[0].z < j.head_centre.z, "nose towards the camera");
        // Head about 1.7 m above the floor.
        assert!(
            (1.35 - j.head_centre.y - 1.62).abs() < 0.08,
            "{}",
            1.35 - j.head_centre.y
        );
    }
}
