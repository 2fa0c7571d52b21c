//! Small 3-D vector and rotation types, in metres, camera frame (x right, y down, z forward).

/// The simulator's vectors are the project's camera-frame points.
pub use socialteach_types::Point3 as V3;

/// The vector `(x, y, z)`, in constant contexts.
pub const fn v3(x: f64, y: f64, z: f64) -> V3 {
    V3 { x, y, z }
}

/// A rotation as its three column vectors (the rotated x, y, z axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rot {
    /// The rotated x, y and z axes.
    pub cols: [V3; 3],
}

impl Rot {
    /// No rotation.
    pub const IDENTITY: Rot = Rot {
        cols: [v3(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0), v3(0.0, 0.0, 1.0)],
    };

    /// Rotation about the vertical (camera y) axis by `yaw`, then about the rotated x axis by
    /// `pitch`: maps the local forward `(0, 0, 1)` to
    /// `(sin yaw cos pitch, sin pitch, cos yaw cos pitch)` (positive pitch looks down).
    pub fn yaw_pitch(yaw: f64, pitch: f64) -> Rot {
        let (sy, cy) = yaw.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let ry = Rot {
            cols: [v3(cy, 0.0, -sy), v3(0.0, 1.0, 0.0), v3(sy, 0.0, cy)],
        };
        let rx = Rot {
            cols: [v3(1.0, 0.0, 0.0), v3(0.0, cp, -sp), v3(0.0, sp, cp)],
        };
        ry.then(&rx)
    }

    /// The rotation whose forward axis points along `dir`.
    pub fn looking(dir: V3) -> Rot {
        let d = dir.normalized();
        Rot::yaw_pitch(d.x.atan2(d.z), d.y.clamp(-1.0, 1.0).asin())
    }

    /// Yaw-pitch followed by a roll about the local forward axis: full orientation for objects.
    pub fn yaw_pitch_roll(yaw: f64, pitch: f64, roll: f64) -> Rot {
        let (sr, cr) = roll.sin_cos();
        let rz = Rot {
            cols: [v3(cr, sr, 0.0), v3(-sr, cr, 0.0), v3(0.0, 0.0, 1.0)],
        };
        Rot::yaw_pitch(yaw, pitch).then(&rz)
    }

    /// The rotated vector.
    pub fn apply(&self, v: V3) -> V3 {
        self.cols[0] * v.x + self.cols[1] * v.y + self.cols[2] * v.z
    }

    /// Inverse (transpose) applied to `v`.
    pub fn apply_inv(&self, v: V3) -> V3 {
        v3(
            self.cols[0].dot(v),
            self.cols[1].dot(v),
            self.cols[2].dot(v),
        )
    }

    /// `self * other`: apply `other` first, in this rotation's frame.
    pub fn then(&self, other: &Rot) -> Rot {
        Rot {
            cols: [
                self.apply(other.cols[0]),
                self.apply(other.cols[1]),
                self.apply(other.cols[2]),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_turns_forward_to_the_right_and_pitch_looks_down() {
        let r = Rot::yaw_pitch(std::f64::consts::FRAC_PI_2, 0.0);
        let f = r.apply(v3(0.0, 0.0, 1.0));
        assert!((f.x - 1.0).abs() < 1e-12 && f.z.abs() < 1e-12);
        let d = Rot::yaw_pitch(0.0, 0.3).apply(v3(0.0, 0.0, 1.0));
        assert!(d.y > 0.0);
        let dir = v3(-0.3, 0.2, -1.0).normalized();
        assert!((Rot::looking(dir).apply(v3(0.0, 0.0, 1.0)) - dir).norm() < 1e-12);
        let r = Rot::yaw_pitch_roll(0.4, -0.2, 1.1);
        let v = v3(0.3, -0.7, 2.0);
        let back = r.apply_inv(r.apply(v));
        assert!((back - v).norm() < 1e-12);
    }
}
