use serde::{Deserialize, Serialize};

use crate::error::{Result, TypesError};

/// A 3-D point (or vector) in metres in the camera frame (x right, y down, z forward: the
/// pinhole / OpenCV / RealSense convention), with the vector arithmetic the simulator's
/// geometry uses.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct Point3 {
    /// Metres, image right.
    pub x: f64,
    /// Metres, image down.
    pub y: f64,
    /// Metres, forward (depth).
    pub z: f64,
}

impl Point3 {
    /// The point `(x, y, z)`.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }

    /// Euclidean distance in metres.
    pub fn distance(&self, other: &Point3) -> f64 {
        ((self.x - other.x).powi(2) + (self.y - other.y).powi(2) + (self.z - other.z).powi(2))
            .sqrt()
    }

    /// Dot product.
    pub fn dot(self, o: Point3) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Cross product.
    pub fn cross(self, o: Point3) -> Point3 {
        Point3::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }

    /// Length of the vector.
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }

    /// The unit vector along this one (the zero vector stays zero).
    pub fn normalized(self) -> Point3 {
        let n = self.norm();
        if n > 0.0 {
            self * (1.0 / n)
        } else {
            self
        }
    }
}

impl std::ops::Add for Point3 {
    type Output = Point3;
    fn add(self, o: Point3) -> Point3 {
        Point3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl std::ops::Sub for Point3 {
    type Output = Point3;
    fn sub(self, o: Point3) -> Point3 {
        Point3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl std::ops::Mul<f64> for Point3 {
    type Output = Point3;
    fn mul(self, s: f64) -> Point3 {
        Point3::new(self.x * s, self.y * s, self.z * s)
    }
}

impl std::ops::Neg for Point3 {
    type Output = Point3;
    fn neg(self) -> Point3 {
        Point3::new(-self.x, -self.y, -self.z)
    }
}

/// Pinhole intrinsics of an undistorted (rectified) image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal lengths in pixels.
    pub fx: f64,
    /// Vertical focal length, pixels.
    pub fy: f64,
    /// Principal point in pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::REALSENSE_D435_640X480
    }
}

impl Intrinsics {
    /// Nominal colour-stream intrinsics of an Intel RealSense D435 at 640x480, with depth
    /// aligned to colour, as iCub's head-mounted RealSense streams it (the `realsense2` YARP
    /// device with the RGB frame as alignment frame, so RGB and depth share these values).
    ///
    /// Why these numbers: the D435 colour sensor has a 69.4 deg horizontal field of view over
    /// 1920 px at 16:9, i.e. fx = 960 / tan(34.7 deg) = 1386 px; the 640x480 mode keeps the
    /// central 1440x1080 (4:3) and scales it by 1/2.25, giving fx = fy ~ 616 px. Factory
    /// calibrations of individual units read 615-618 px with the principal point within a few
    /// pixels of the centre; we use 617 px and the exact centre. Replace them with the values
    /// your camera reports (`rs-enumerate-devices -c`) when you have a real unit.
    pub const REALSENSE_D435_640X480: Intrinsics = Intrinsics {
        width: 640,
        height: 480,
        fx: 617.0,
        fy: 617.0,
        cx: 320.0,
        cy: 240.0,
    };

    /// Checks that the values can describe a camera.
    pub fn check(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(TypesError::OutOfRange {
                field: "intrinsics.width/height",
                value: f64::from(self.width.min(self.height)),
                reason: "image size must be at least 1x1",
            });
        }
        for (field, v) in [("intrinsics.fx", self.fx), ("intrinsics.fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TypesError::OutOfRange {
                    field,
                    value: v,
                    reason: "focal length must be finite and > 0",
                });
            }
        }
        for (field, v) in [("intrinsics.cx", self.cx), ("intrinsics.cy", self.cy)] {
            if !v.is_finite() {
                return Err(TypesError::OutOfRange {
                    field,
                    value: v,
                    reason: "principal point must be finite",
                });
            }
        }
        Ok(())
    }

    /// Back-projects pixel `(u, v)` at depth `depth_m` (along the optical axis) to a point in
    /// the camera frame. `None` when the depth is not a valid measurement (`<= 0` or not finite).
    pub fn deproject(&self, u_px: f64, v_px: f64, depth_m: f64) -> Option<Point3> {
        if !(depth_m.is_finite() && depth_m > 0.0) {
            return None;
        }
        Some(Point3 {
            x: (u_px - self.cx) * depth_m / self.fx,
            y: (v_px - self.cy) * depth_m / self.fy,
            z: depth_m,
        })
    }

    /// Projects a camera-frame point to pixel coordinates and its depth. `None` for points
    /// on or behind the image plane (`z <= 0`).
    pub fn project(&self, p: &Point3) -> Option<(f64, f64)> {
        if !(p.z.is_finite() && p.z > 0.0) {
            return None;
        }
        Some((self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// Whether pixel `(u, v)` lies inside the image.
    pub fn contains(&self, u_px: f64, v_px: f64) -> bool {
        u_px >= 0.0 && v_px >= 0.0 && u_px < f64::from(self.width) && v_px < f64::from(self.height)
    }

    /// Intrinsics for the same camera at another resolution (pixel-centre preserving scale).
    pub fn scaled(&self, width: u32, height: u32) -> Intrinsics {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        Intrinsics {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn principal_point_maps_to_optical_axis() {
        let k = Intrinsics::default();
        let p = k.deproject(320.0, 240.0, 1.5).unwrap();
        assert_eq!(p, Point3::new(0.0, 0.0, 1.5));
        assert!(k.deproject(10.0, 10.0, 0.0).is_none());
        assert!(k.deproject(10.0, 10.0, f64::NAN).is_none());
        assert!(k.project(&Point3::new(0.1, 0.1, -1.0)).is_none());
    }

    #[test]
    fn known_point() {
        // 0.1 m right and 0.05 m down at 2 m: u = 617 * 0.05 + 320, v = 617 * 0.025 + 240.
        let k = Intrinsics::default();
        let (u, v) = k.project(&Point3::new(0.1, 0.05, 2.0)).unwrap();
        assert!((u - 350.85).abs() < 1e-9 && (v - 255.425).abs() < 1e-9);
    }

    #[test]
    fn check_rejects_bad_values() {
        let mut k = Intrinsics::default();
        assert!(k.check().is_ok());
        k.fx = 0.0;
        assert!(k.check().unwrap_err().to_string().contains("intrinsics.fx"));
        k.fx = 600.0;
        k.cy = f64::NAN;
        assert!(k.check().is_err());
    }

    #[test]
    fn scaled_halves() {
        let k = Intrinsics::default().scaled(320, 240);
        assert_eq!((k.fx, k.fy), (308.5, 308.5));
        assert_eq!((k.cx, k.cy), (159.75, 119.75));
    }

    proptest! {
        #[test]
        fn project_inverts_deproject(u in 0.0f64..640.0, v in 0.0f64..480.0, z in 0.05f64..10.0) {
            let k = Intrinsics::default();
            let p = k.deproject(u, v, z).unwrap();
            let (u2, v2) = k.project(&p).unwrap();
            prop_assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9);
            prop_assert!((p.z - z).abs() < 1e-12);
        }
    }
}
