use crate::camera::Intrinsics;
use crate::error::{Result, TypesError};
use crate::image::{DepthImage, Rgb8Image};

/// One RGB-D frame: colour and depth registered to the same pixels (depth aligned to colour),
/// the intrinsics of that shared image, and when it was taken.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Frame number within its session, strictly increasing.
    pub id: u64,
    /// Capture time in seconds (session-relative or epoch; monotonic within a session).
    pub timestamp_s: f64,
    /// The colour image.
    pub rgb: Rgb8Image,
    /// The depth image, aligned with the colour image.
    pub depth: DepthImage,
    /// The camera.
    pub intrinsics: Intrinsics,
}

impl Frame {
    /// A frame whose images agree with each other and with the intrinsics.
    pub fn new(
        id: u64,
        timestamp_s: f64,
        rgb: Rgb8Image,
        depth: DepthImage,
        intrinsics: Intrinsics,
    ) -> Result<Self> {
        intrinsics.check()?;
        if !timestamp_s.is_finite() {
            return Err(TypesError::OutOfRange {
                field: "timestamp_s",
                value: timestamp_s,
                reason: "timestamp must be finite",
            });
        }
        for (what, w, h) in [
            ("rgb image", rgb.width(), rgb.height()),
            ("depth image", depth.width(), depth.height()),
        ] {
            if (w, h) != (intrinsics.width, intrinsics.height) {
                return Err(TypesError::SizeMismatch {
                    what,
                    expected_w: intrinsics.width,
                    expected_h: intrinsics.height,
                    actual_w: w,
                    actual_h: h,
                });
            }
        }
        Ok(Self {
            id,
            timestamp_s,
            rgb,
            depth,
            intrinsics,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_must_agree() {
        let k = Intrinsics::default();
        let ok = Frame::new(
            0,
            0.0,
            Rgb8Image::new(640, 480),
            DepthImage::new(640, 480),
            k,
        );
        assert!(ok.is_ok());
        let err = Frame::new(
            0,
            0.0,
            Rgb8Image::new(640, 480),
            DepthImage::new(320, 240),
            k,
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "depth image: size 320x240 does not match 640x480"
        );
        assert!(Frame::new(
            0,
            f64::NAN,
            Rgb8Image::new(640, 480),
            DepthImage::new(640, 480),
            k
        )
        .is_err());
    }
}
