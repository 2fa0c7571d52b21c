//! The hand-seeded extractor (the paper's method): segment the object held in the teacher's
//! selected hand from depth, seeded at the hand.
//!
//! 1. The hand: the wrist keypoint pushed along the forearm (elbow to wrist) by a quarter of
//!    its length; its depth is the median of the valid depth in a window around it.
//! 2. A region grown in 3-D from the pixels near the hand: 4-neighbours join when their depth
//!    step is within the sensor noise at that distance, and when their 3-D point is within
//!    `max_extent_m` of the hand (the pixel window scales as 1 / depth).
//! 3. The forearm and hand are cut away: points behind the wrist along the forearm axis and
//!    within a forearm's radius of it, and skin-coloured pixels within a hand's radius of the
//!    wrist.
//! 4. The connected component holding the seed; its mask and box.
//!
//! No per-object tuning. Without a confident wrist or a valid depth near it, nothing is output
//! for the frame (never a guess), and the caller counts it.

use socialteach_types::skeleton::body;
use socialteach_types::{BBox, DepthImage, Intrinsics, Mask, Point3, Rgb8Image, Skeleton};

/// Which hand holds the object.
pub use socialteach_types::Hand;

/// The hand-seeded extractor's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandParams {
    /// Wrist and elbow confidence needed.
    pub min_confidence: f32,
    /// Largest distance from the hand of any object point, metres.
    pub max_extent_m: f64,
    /// Depth step allowed between neighbours: `base + per_m2 * z^2` metres.
    pub step_base_m: f64,
    /// Growth of the allowed step with depth, metres per square metre.
    pub step_per_m2: f64,
    /// Hand radius around the wrist for the skin cut, metres.
    pub hand_radius_m: f64,
    /// Points behind the wrist closer than this to the forearm axis are the arm, metres.
    pub forearm_radius_m: f64,
    /// Smallest blob kept, pixels.
    pub min_area: usize,
}

impl socialteach_types::params::ParamGuard for HandParams {
    type Checked = ();

    /// The confidence 0 to 1, the distances finite and > 0 (the step's growth >= 0), a blob of at least 1 pixel.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{at_least, non_negative, positive, ParamError};
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return Err(ParamError::new(
                "min_confidence",
                self.min_confidence,
                "must be 0 to 1",
            ));
        }
        positive("max_extent_m", self.max_extent_m)?;
        positive("step_base_m", self.step_base_m)?;
        non_negative("step_per_m2", self.step_per_m2)?;
        positive("hand_radius_m", self.hand_radius_m)?;
        positive("forearm_radius_m", self.forearm_radius_m)?;
        at_least("min_area", self.min_area, 1)?;
        Ok(())
    }
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            min_confidence: 0.2,
            max_extent_m: 0.28,
            step_base_m: 0.015,
            step_per_m2: 0.012,
            hand_radius_m: 0.07,
            forearm_radius_m: 0.07,
            min_area: 30,
        }
    }
}

/// Why a frame got no annotation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Skip {
    /// The wrist or elbow is not confident enough.
    LowConfidence,
    /// No depth at or around the hand.
    NoDepth,
    /// The object region is smaller than `min_area`.
    TooSmall,
}

/// The object found in the hand.
#[derive(Clone, Debug, PartialEq)]
pub struct Extraction {
    /// Its box.
    pub bbox: BBox,
    /// Its pixels.
    pub mask: Mask,
    /// Its area, pixels.
    pub area: usize,
    /// The hand's position in the camera frame, metres.
    pub hand_m: Point3,
}

/// Simple RGB skin rule (Kovac et al. 2003, daylight): R > 95, G > 40, B > 20,
/// max - min > 15, |R - G| > 15, R > G, R > B.
fn is_skin([r, g, b]: [u8; 3]) -> bool {
    let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
    r > 95
        && g > 40
        && b > 20
        && r.max(g).max(b) - r.min(g).min(b) > 15
        && (r - g).abs() > 15
        && r > g
        && r > b
}

fn median_depth(depth: &DepthImage, u: f64, v: f64, radius: i64) -> Option<f32> {
    let mut vals = Vec::new();
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            let (x, y) = (u as i64 + dx, v as i64 + dy);
            if x >= 0 && y >= 0 {
                if let Some(z) = depth.get_m(x as u32, y as u32) {
                    if z > 0.0 {
                        vals.push(z);
                    }
                }
            }
        }
    }
    if vals.is_empty() {
        return None;
    }
    let mid = vals.len() / 2;
    Some(*vals.select_nth_unstable_by(mid, f32::total_cmp).1)
}

/// Extracts the object held in `hand` of `teacher`.
pub fn extract(
    k: &Intrinsics,
    rgb: &Rgb8Image,
    depth: &DepthImage,
    teacher: &Skeleton,
    hand: Hand,
    p: &HandParams,
) -> Result<Extraction, Skip> {
    let (wi, ei) = match hand {
        Hand::Right => (body::R_WRIST, body::R_ELBOW),
        Hand::Left => (body::L_WRIST, body::L_ELBOW),
    };
    let (wr, el) = (teacher.body_kp(wi), teacher.body_kp(ei));
    if wr.c < p.min_confidence || el.c < p.min_confidence {
        return Err(Skip::LowConfidence);
    }
    let (wx, wy) = (f64::from(wr.x), f64::from(wr.y));
    let (fx, fy) = (wx - f64::from(el.x), wy - f64::from(el.y));
    let (hx, hy) = (wx + 0.25 * fx, wy + 0.25 * fy);
    let z_hand = median_depth(depth, hx, hy, 6).ok_or(Skip::NoDepth)?;
    let hand_m = k
        .deproject(hx, hy, f64::from(z_hand))
        .ok_or(Skip::NoDepth)?;
    let wrist_m = k
        .deproject(
            wx,
            wy,
            f64::from(median_depth(depth, wx, wy, 6).unwrap_or(z_hand)),
        )
        .ok_or(Skip::NoDepth)?;
    let elbow_z = median_depth(depth, f64::from(el.x), f64::from(el.y), 6).unwrap_or(z_hand);
    let elbow_m = k
        .deproject(f64::from(el.x), f64::from(el.y), f64::from(elbow_z))
        .ok_or(Skip::NoDepth)?;
    // Forearm axis, elbow to wrist, in 3-D.
    let axis = {
        let a = [
            wrist_m.x - elbow_m.x,
            wrist_m.y - elbow_m.y,
            wrist_m.z - elbow_m.z,
        ];
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt().max(1e-6);
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let (w, h) = (depth.width() as i64, depth.height() as i64);
    let win = (p.max_extent_m * k.fx / f64::from(z_hand)).ceil() as i64;
    let (x0, x1) = ((hx as i64 - win).max(0), (hx as i64 + win).min(w - 1));
    let (y0, y1) = ((hy as i64 - win).max(0), (hy as i64 + win).min(h - 1));
    if x0 > x1 || y0 > y1 {
        return Err(Skip::NoDepth);
    }
    let skin_r_px = p.hand_radius_m * k.fx / f64::from(z_hand);
    let point = |x: i64, y: i64| -> Option<Point3> {
        let z = depth.get_m(x as u32, y as u32)?;
        if z <= 0.0 {
            return None;
        }
        k.deproject(x as f64 + 0.5, y as f64 + 0.5, f64::from(z))
    };
    // The forearm cut needs a forearm that reaches back from the hand. When the elbow's pixel
    // is not farther than the hand, the elbow is hidden behind the held object (its keypoint
    // is a guess and its depth is the object's): the axis would cut the object, so skip it.
    let arm_visible = f64::from(elbow_z) > f64::from(z_hand) + 0.05;
    // Squared distances, compared without square roots.
    let max_extent_sq = p.max_extent_m * p.max_extent_m;
    let forearm_sq = p.forearm_radius_m * p.forearm_radius_m;
    let skin_r_sq = skin_r_px * skin_r_px;
    let allowed = |x: i64, y: i64, q: &Point3| -> bool {
        let d = [q.x - hand_m.x, q.y - hand_m.y, q.z - hand_m.z];
        if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > max_extent_sq {
            return false;
        }
        // Behind the wrist along the forearm and close to its axis: the arm.
        let rel = [q.x - wrist_m.x, q.y - wrist_m.y, q.z - wrist_m.z];
        let t = rel[0] * axis[0] + rel[1] * axis[1] + rel[2] * axis[2];
        if arm_visible && t < -0.01 {
            let perp = [
                rel[0] - t * axis[0],
                rel[1] - t * axis[1],
                rel[2] - t * axis[2],
            ];
            if perp[0] * perp[0] + perp[1] * perp[1] + perp[2] * perp[2] < forearm_sq {
                return false;
            }
        }
        let d_px_sq = (x as f64 - wx).powi(2) + (y as f64 - wy).powi(2);
        !(d_px_sq < skin_r_sq && rgb.get(x as u32, y as u32).is_some_and(is_skin))
    };
    let bw = (x1 - x0 + 1) as usize;
    let bh = (y1 - y0 + 1) as usize;
    let mut seen = vec![false; bw * bh];
    let idx = |x: i64, y: i64| (y - y0) as usize * bw + (x - x0) as usize;
    let mut stack = Vec::new();
    // Seeds: allowed pixels within a hand radius of the hand point, at the hand's depth.
    let seed_r = (skin_r_px as i64).max(2);
    for y in (hy as i64 - seed_r).max(y0)..=(hy as i64 + seed_r).min(y1) {
        for x in (hx as i64 - seed_r).max(x0)..=(hx as i64 + seed_r).min(x1) {
            if let Some(q) = point(x, y) {
                if (q.z - hand_m.z).abs() < 0.08 && allowed(x, y, &q) {
                    seen[idx(x, y)] = true;
                    stack.push((x, y, q));
                }
            }
        }
    }
    let mut mask = Mask::new(depth.width(), depth.height());
    let mut area = 0;
    let (mut bx0, mut by0, mut bx1, mut by1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    while let Some((x, y, q)) = stack.pop() {
        mask.set(x as u32, y as u32, true);
        area += 1;
        (bx0, by0, bx1, by1) = (bx0.min(x), by0.min(y), bx1.max(x + 1), by1.max(y + 1));
        let step = p.step_base_m + p.step_per_m2 * q.z * q.z;
        for (nx, ny) in [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)] {
            if nx < x0 || nx > x1 || ny < y0 || ny > y1 || seen[idx(nx, ny)] {
                continue;
            }
            if let Some(nq) = point(nx, ny) {
                if (nq.z - q.z).abs() <= step && allowed(nx, ny, &nq) {
                    seen[idx(nx, ny)] = true;
                    stack.push((nx, ny, nq));
                }
            }
        }
    }
    if area < p.min_area {
        return Err(Skip::TooSmall);
    }
    // The box of the filled pixels (what `mask.bbox()` would find, without a scan of the image).
    let bbox = BBox {
        x0: bx0 as f64,
        y0: by0 as f64,
        x1: bx1 as f64,
        y1: by1 as f64,
    };
    Ok(Extraction {
        bbox,
        mask,
        area,
        hand_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::Keypoint;

    #[test]
    fn segments_the_box_in_front_of_the_hand_and_not_the_body() {
        let k = Intrinsics::default();
        let mut depth = DepthImage::new(640, 480);
        let rgb = Rgb8Image::new(640, 480);
        for y in 0..480 {
            for x in 0..640 {
                let mut z = 3.0;
                if (250..390).contains(&x) && y > 120 {
                    z = 1.0; // body
                }
                if (330..380).contains(&x) && (200..270).contains(&y) {
                    z = 0.6; // held box
                }
                depth.put_m(x, y, z).unwrap();
            }
        }
        let mut s = Skeleton::default();
        s.body[body::R_ELBOW] = Keypoint::new(300.0, 300.0, 0.8);
        s.body[body::R_WRIST] = Keypoint::new(335.0, 260.0, 0.8);
        let e = extract(&k, &rgb, &depth, &s, Hand::Right, &HandParams::default()).unwrap();
        assert!(
            (e.bbox.x0 - 330.0).abs() <= 1.0 && (e.bbox.x1 - 380.0).abs() <= 1.0,
            "{:?}",
            e.bbox
        );
        assert!(
            (e.bbox.y0 - 200.0).abs() <= 1.0 && (e.bbox.y1 - 270.0).abs() <= 1.0,
            "{:?}",
            e.bbox
        );
        // No confident wrist, no guess.
        s.body[body::R_WRIST].c = 0.05;
        assert_eq!(
            extract(&k, &rgb, &depth, &s, Hand::Right, &HandParams::default()).unwrap_err(),
            Skip::LowConfidence
        );
        s.body[body::R_WRIST].c = 0.8;
        assert_eq!(
            extract(
                &k,
                &rgb,
                &DepthImage::new(640, 480),
                &s,
                Hand::Right,
                &HandParams::default()
            )
            .unwrap_err(),
            Skip::NoDepth
        );
    }
}
