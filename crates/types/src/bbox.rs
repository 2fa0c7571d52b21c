use serde::{Deserialize, Serialize};

use crate::error::{Result, TypesError};
use crate::label::Label;

/// An axis-aligned box in continuous pixel coordinates: `x0 <= x1`, `y0 <= y1`, the box covers
/// `[x0, x1) x [y0, y1)`. A box around pixel columns 10..=19 is `x0 = 10, x1 = 20`.
///
/// Areas and IoU use the continuous convention of COCO / pycocotools (`w = x1 - x0`, no `+1`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge, pixels.
    pub x0: f64,
    /// Top edge, pixels.
    pub y0: f64,
    /// Right edge, pixels.
    pub x1: f64,
    /// Bottom edge, pixels.
    pub y1: f64,
}

impl BBox {
    /// A box from its corners; rejects non-finite values and inverted corners.
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Result<Self> {
        for (field, v) in [
            ("bbox.x0", x0),
            ("bbox.y0", y0),
            ("bbox.x1", x1),
            ("bbox.y1", y1),
        ] {
            if !v.is_finite() {
                return Err(TypesError::OutOfRange {
                    field,
                    value: v,
                    reason: "box corners must be finite",
                });
            }
        }
        if x1 < x0 {
            return Err(TypesError::OutOfRange {
                field: "bbox.x1",
                value: x1,
                reason: "x1 must be >= x0",
            });
        }
        if y1 < y0 {
            return Err(TypesError::OutOfRange {
                field: "bbox.y1",
                value: y1,
                reason: "y1 must be >= y0",
            });
        }
        Ok(Self { x0, y0, x1, y1 })
    }

    /// From COCO `[x, y, width, height]`.
    pub fn from_xywh(x: f64, y: f64, w: f64, h: f64) -> Result<Self> {
        if !(w.is_finite() && w >= 0.0) {
            return Err(TypesError::OutOfRange {
                field: "bbox.width",
                value: w,
                reason: "width must be finite and >= 0",
            });
        }
        if !(h.is_finite() && h >= 0.0) {
            return Err(TypesError::OutOfRange {
                field: "bbox.height",
                value: h,
                reason: "height must be finite and >= 0",
            });
        }
        Self::new(x, y, x + w, y + h)
    }

    /// To COCO `[x, y, width, height]`.
    pub fn to_xywh(&self) -> [f64; 4] {
        [self.x0, self.y0, self.width(), self.height()]
    }

    /// `x1 - x0`.
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    /// `y1 - y0`.
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    /// Width times height.
    pub fn area(&self) -> f64 {
        self.width() * self.height()
    }

    /// The centre `(x, y)`.
    pub fn centre(&self) -> (f64, f64) {
        ((self.x0 + self.x1) * 0.5, (self.y0 + self.y1) * 0.5)
    }

    /// The overlap of two boxes, `None` when they do not overlap with positive area.
    pub fn intersection(&self, other: &BBox) -> Option<BBox> {
        let x0 = self.x0.max(other.x0);
        let y0 = self.y0.max(other.y0);
        let x1 = self.x1.min(other.x1);
        let y1 = self.y1.min(other.y1);
        (x1 > x0 && y1 > y0).then_some(BBox { x0, y0, x1, y1 })
    }

    /// Intersection over union; `0` when both boxes are empty.
    pub fn iou(&self, other: &BBox) -> f64 {
        let inter = self.intersection(other).map_or(0.0, |b| b.area());
        let union = self.area() + other.area() - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }

    /// The box clipped to a `width x height` image; `None` when nothing is left.
    pub fn clip(&self, width: u32, height: u32) -> Option<BBox> {
        let b = BBox {
            x0: self.x0.clamp(0.0, f64::from(width)),
            y0: self.y0.clamp(0.0, f64::from(height)),
            x1: self.x1.clamp(0.0, f64::from(width)),
            y1: self.y1.clamp(0.0, f64::from(height)),
        };
        (b.area() > 0.0).then_some(b)
    }

    /// The box grown by `margin_px` on every side (shrunk when negative, never inverted).
    pub fn expand(&self, margin_px: f64) -> BBox {
        let (cx, cy) = self.centre();
        BBox {
            x0: (self.x0 - margin_px).min(cx),
            y0: (self.y0 - margin_px).min(cy),
            x1: (self.x1 + margin_px).max(cx),
            y1: (self.y1 + margin_px).max(cy),
        }
    }
}

/// One detection: a box, its class and a score (higher = more confident).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// The box.
    pub bbox: BBox,
    /// The class.
    pub label: Label,
    /// The score.
    pub score: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn xywh_round_trip() {
        let b = BBox::from_xywh(10.0, 20.0, 30.0, 40.0).unwrap();
        assert_eq!(b, BBox::new(10.0, 20.0, 40.0, 60.0).unwrap());
        assert_eq!(b.to_xywh(), [10.0, 20.0, 30.0, 40.0]);
        assert_eq!(b.area(), 1200.0);
    }

    #[test]
    fn iou_known_values() {
        let a = BBox::new(0.0, 0.0, 10.0, 10.0).unwrap();
        let b = BBox::new(5.0, 0.0, 15.0, 10.0).unwrap();
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(a.iou(&a), 1.0);
        let far = BBox::new(20.0, 20.0, 30.0, 30.0).unwrap();
        assert_eq!(a.iou(&far), 0.0);
        let touching = BBox::new(10.0, 0.0, 20.0, 10.0).unwrap();
        assert_eq!(a.iou(&touching), 0.0);
        let empty = BBox::new(3.0, 3.0, 3.0, 3.0).unwrap();
        assert_eq!(empty.iou(&empty), 0.0);
    }

    #[test]
    fn rejects_bad_boxes() {
        assert!(BBox::new(5.0, 0.0, 4.0, 1.0)
            .unwrap_err()
            .to_string()
            .contains("bbox.x1"));
        assert!(BBox::new(f64::NAN, 0.0, 4.0, 1.0).is_err());
        assert!(BBox::from_xywh(0.0, 0.0, -1.0, 1.0).is_err());
    }

    #[test]
    fn clip_and_expand() {
        let b = BBox::new(-5.0, 10.0, 20.0, 500.0).unwrap();
        assert_eq!(
            b.clip(640, 480),
            Some(BBox::new(0.0, 10.0, 20.0, 480.0).unwrap())
        );
        assert_eq!(
            BBox::new(700.0, 0.0, 710.0, 5.0).unwrap().clip(640, 480),
            None
        );
        let e = BBox::new(10.0, 10.0, 12.0, 12.0).unwrap().expand(-5.0);
        assert_eq!(e.area(), 0.0);
        assert_eq!(e.centre(), (11.0, 11.0));
    }

    fn any_box() -> impl Strategy<Value = BBox> {
        (0.0f64..600.0, 0.0f64..400.0, 0.0f64..100.0, 0.0f64..100.0)
            .prop_map(|(x, y, w, h)| BBox::from_xywh(x, y, w, h).unwrap())
    }

    proptest! {
        #[test]
        fn iou_is_symmetric_and_bounded(a in any_box(), b in any_box()) {
            let (ab, ba) = (a.iou(&b), b.iou(&a));
            prop_assert!((ab - ba).abs() < 1e-12);
            prop_assert!((0.0..=1.0).contains(&ab));
        }
    }
}
