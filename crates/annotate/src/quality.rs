//! The annotation quality filter: rejects an annotation whose mask is implausible for an object
//! held by a person, before it becomes training data.
//!
//! Checks, in order (the first that fails names the rejection):
//! 1. pixel area: at least `min_area_px`, at most `max_area_frac` of the image;
//! 2. size at its depth: the box's longer side, in metres at the median depth of the mask, within
//!    `[min_size_m, max_size_m]` — the expected pixel range therefore scales as `1 / z`;
//! 3. depth spread: the interquartile range of the mask's depths at most `max_depth_iqr_m` (a
//!    mask that ran from the object onto the body behind it or the wall has two depth modes;
//!    the interquartile range ignores the few border pixels that dilation adds);
//! 4. jump: within `recent_s` of the last accepted box, the centre moved at most `max_jump` of
//!    that box's diagonal.
//!
//! The same filter serves both extractors; it judges the mask, not how it was made.

use serde::{Deserialize, Serialize};
use socialteach_types::{BBox, DepthImage, Intrinsics, Mask};

/// The quality filter's limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QualityParams {
    /// Smallest mask area, pixels.
    pub min_area_px: f64,
    /// Largest box area, as a fraction of the image.
    pub max_area_frac: f64,
    /// The box's longer side at its depth, metres: the held objects' range (YCB objects are
    /// 5-33 cm; the margin admits a hand's width and segmentation slack).
    pub min_size_m: f64,
    /// Largest longer side at its depth, metres.
    pub max_size_m: f64,
    /// Interquartile range of the mask's depths, metres.
    pub max_depth_iqr_m: f64,
    /// Largest centre jump from the last accepted box, in its diagonals, within `recent_s`.
    pub max_jump: f64,
    /// How long the last accepted box counts for the jump test, seconds.
    pub recent_s: f64,
}

impl socialteach_types::params::ParamGuard for QualityParams {
    type Checked = ();

    /// Sizes and areas finite and > 0, each range's low end under its high end, the fraction at most 1.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{non_negative, positive, ParamError};
        positive("min_area_px", self.min_area_px)?;
        positive("max_area_frac", self.max_area_frac)?;
        if self.max_area_frac > 1.0 {
            return Err(ParamError::new(
                "max_area_frac",
                self.max_area_frac,
                "a fraction of the image: at most 1",
            ));
        }
        positive("min_size_m", self.min_size_m)?;
        positive("max_size_m", self.max_size_m)?;
        if self.min_size_m > self.max_size_m {
            return Err(ParamError::new(
                "min_size_m, max_size_m",
                format!("{}, {}", self.min_size_m, self.max_size_m),
                "the low end must not pass the high end",
            ));
        }
        positive("max_depth_iqr_m", self.max_depth_iqr_m)?;
        positive("max_jump", self.max_jump)?;
        non_negative("recent_s", self.recent_s)?;
        Ok(())
    }
}

impl Default for QualityParams {
    fn default() -> Self {
        Self {
            min_area_px: 80.0,
            max_area_frac: 0.25,
            min_size_m: 0.03,
            max_size_m: 0.45,
            max_depth_iqr_m: 0.15,
            max_jump: 1.0,
            recent_s: 1.0,
        }
    }
}

/// Why an annotation is implausible.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Implausible {
    /// The mask is smaller than `min_area_px`.
    TooSmall,
    /// The box covers more of the image than `max_area_frac`.
    TooBig,
    /// No pixel of the mask has a depth, so its size cannot be judged.
    NoDepth,
    /// Its size at its depth is outside the held objects' range.
    SizeAtDepth,
    /// Its depths spread over more than `max_depth_iqr_m`.
    DepthSpread,
    /// Its centre jumped from the last accepted box.
    Jump,
}

impl Implausible {
    /// Every reason, in report order.
    pub const ALL: [Implausible; 6] = [
        Implausible::TooSmall,
        Implausible::TooBig,
        Implausible::NoDepth,
        Implausible::SizeAtDepth,
        Implausible::DepthSpread,
        Implausible::Jump,
    ];

    /// The reason's name in reports (`too_small`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Implausible::TooSmall => "too_small",
            Implausible::TooBig => "too_big",
            Implausible::NoDepth => "no_depth",
            Implausible::SizeAtDepth => "size_at_depth",
            Implausible::DepthSpread => "depth_spread",
            Implausible::Jump => "jump",
        }
    }
}

/// What the filter measured on an accepted mask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Median depth of the mask, metres.
    pub depth_m: f64,
    /// Longer side of the box at that depth, metres.
    pub size_m: f64,
    /// Interquartile range of the mask's depths, metres.
    pub depth_iqr_m: f64,
}

/// Depth quantiles of the mask's pixels inside `bbox` (pixels without depth left out).
fn mask_depths(mask: &Mask, depth: &DepthImage, bbox: &BBox, buf: &mut Vec<f32>) {
    buf.clear();
    let (w, h) = (
        mask.width().min(depth.width()),
        mask.height().min(depth.height()),
    );
    let x0 = (bbox.x0.max(0.0) as u32).min(w);
    let y0 = (bbox.y0.max(0.0) as u32).min(h);
    let x1 = (bbox.x1.ceil().max(0.0) as u32).min(w);
    let y1 = (bbox.y1.ceil().max(0.0) as u32).min(h);
    let bits = mask.as_raw();
    let z = depth.as_metres();
    let (mw, dw) = (mask.width() as usize, depth.width() as usize);
    for y in y0 as usize..y1 as usize {
        for x in x0 as usize..x1 as usize {
            if bits[y * mw + x] != 0 {
                let v = z[y * dw + x];
                if v > 0.0 {
                    buf.push(v);
                }
            }
        }
    }
}

fn quantile(sorted: &[f32], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    f64::from(sorted[i])
}

/// Reusable state: the last accepted box, and a buffer for depths.
#[derive(Clone, Debug, Default)]
pub struct QualityFilter {
    /// The limits.
    pub params: QualityParams,
    last: Option<(f64, BBox)>,
    depths: Vec<f32>,
}

impl QualityFilter {
    /// A filter with `params` and no box accepted yet.
    pub fn new(params: QualityParams) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    /// Forgets the last accepted box (a new object, or a new session).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Judges the annotation `bbox` / `mask` of the frame at `t_s` seconds; an accepted one
    /// becomes the reference for the next jump test.
    pub fn check(
        &mut self,
        k: &Intrinsics,
        depth: &DepthImage,
        bbox: &BBox,
        mask: &Mask,
        t_s: f64,
    ) -> Result<Measured, Implausible> {
        let q = self.params;
        let area = bbox.area();
        if area < q.min_area_px {
            return Err(Implausible::TooSmall);
        }
        if area > q.max_area_frac * f64::from(k.width) * f64::from(k.height) {
            return Err(Implausible::TooBig);
        }
        mask_depths(mask, depth, bbox, &mut self.depths);
        if self.depths.is_empty() {
            return Err(Implausible::NoDepth);
        }
        self.depths.sort_unstable_by(f32::total_cmp);
        let z = quantile(&self.depths, 0.5);
        let size_m = (bbox.width() / k.fx).max(bbox.height() / k.fy) * z;
        if !(q.min_size_m..=q.max_size_m).contains(&size_m) {
            return Err(Implausible::SizeAtDepth);
        }
        let iqr = quantile(&self.depths, 0.75) - quantile(&self.depths, 0.25);
        if iqr > q.max_depth_iqr_m {
            return Err(Implausible::DepthSpread);
        }
        if let Some((tl, lb)) = self.last {
            if t_s - tl <= q.recent_s {
                let (cx, cy) = bbox.centre();
                let (lx, ly) = lb.centre();
                let diag = lb.width().hypot(lb.height());
                if (cx - lx).hypot(cy - ly) > q.max_jump * diag {
                    return Err(Implausible::Jump);
                }
            }
        }
        self.last = Some((t_s, *bbox));
        Ok(Measured {
            depth_m: z,
            size_m,
            depth_iqr_m: iqr,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Intrinsics = Intrinsics::REALSENSE_D435_640X480;

    /// A `w x h` pixel square at `(x, y)` whose pixels have depth `z` (left half) and `z2`
    /// (right half), on an empty background.
    fn scene(x: u32, y: u32, w: u32, h: u32, z: f32, z2: f32) -> (DepthImage, Mask, BBox) {
        let mut d = DepthImage::new(640, 480);
        let mut m = Mask::new(640, 480);
        for yy in y..y + h {
            for xx in x..x + w {
                d.put_m(xx, yy, if xx < x + w / 2 { z } else { z2 })
                    .unwrap();
                m.set(xx, yy, true);
            }
        }
        let b = m.bbox().unwrap();
        (d, m, b)
    }

    #[test]
    fn accepts_an_object_and_scales_its_size_with_depth() {
        let mut f = QualityFilter::new(QualityParams::default());
        // 100 px at 1 m is 16 cm; the same 100 px at 4 m would be 65 cm.
        let (d, m, b) = scene(200, 200, 100, 60, 1.0, 1.02);
        let got = f.check(&K, &d, &b, &m, 0.0).unwrap();
        assert!((got.size_m - 100.0 / K.fx).abs() < 0.01, "{got:?}");
        let (d, m, b) = scene(200, 200, 100, 60, 4.0, 4.0);
        assert_eq!(f.check(&K, &d, &b, &m, 5.0), Err(Implausible::SizeAtDepth));
        // 10 px at 1 m is 1.6 cm: too small for a held object, though 100 px^2 passes the
        // pixel-area test.
        let (d, m, b) = scene(200, 200, 10, 10, 1.0, 1.0);
        assert_eq!(f.check(&K, &d, &b, &m, 9.0), Err(Implausible::SizeAtDepth));
    }

    #[test]
    fn rejects_a_mask_spread_over_two_depths() {
        let mut f = QualityFilter::new(QualityParams::default());
        let (d, m, b) = scene(200, 200, 100, 60, 0.8, 1.4);
        assert_eq!(f.check(&K, &d, &b, &m, 0.0), Err(Implausible::DepthSpread));
        let (d, m, b) = scene(200, 200, 100, 60, 0.8, 0.9);
        assert!(f.check(&K, &d, &b, &m, 0.0).is_ok());
    }

    #[test]
    fn rejects_jumps_and_masks_without_depth() {
        let mut f = QualityFilter::new(QualityParams::default());
        let (d, m, b) = scene(100, 100, 60, 60, 1.0, 1.0);
        assert!(f.check(&K, &d, &b, &m, 0.0).is_ok());
        let (d2, m2, b2) = scene(400, 300, 60, 60, 1.0, 1.0);
        assert_eq!(f.check(&K, &d2, &b2, &m2, 0.5), Err(Implausible::Jump));
        // Long enough after the last accepted box, the jump is allowed.
        assert!(f.check(&K, &d2, &b2, &m2, 2.0).is_ok());
        let empty = DepthImage::new(640, 480);
        assert_eq!(f.check(&K, &empty, &b, &m, 3.0), Err(Implausible::NoDepth));
        assert_eq!(
            f.check(&K, &d, &BBox::new(0.0, 0.0, 5.0, 5.0).unwrap(), &m, 4.0),
            Err(Implausible::TooSmall)
        );
    }

    #[test]
    fn the_annotators_parameters_are_checked_naming_the_one_out_of_range() {
        use socialteach_types::params::ParamGuard;
        QualityParams::default().check().unwrap();
        crate::distance::DispBlobberParams::default()
            .check()
            .unwrap();
        crate::hand::HandParams::default().check().unwrap();
        let e = QualityParams {
            min_size_m: 0.5,
            ..QualityParams::default()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.name, "min_size_m, max_size_m", "{e}");
        let e = crate::distance::DispBlobberParams {
            min_blob_size: 0,
            ..Default::default()
        }
        .check()
        .unwrap_err();
        assert!(e.name.starts_with("min_blob_size"), "{e}");
        let e = crate::hand::HandParams {
            min_confidence: 1.5,
            ..Default::default()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.name, "min_confidence", "{e}");
    }
}
