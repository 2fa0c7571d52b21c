use crate::error::{Result, TypesError};

/// An 8-bit RGB image, row-major, channels interleaved (`r g b r g b ...`).
#[derive(Clone, PartialEq, Eq)]
pub struct Rgb8Image {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl std::fmt::Debug for Rgb8Image {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Rgb8Image({}x{})", self.width, self.height)
    }
}

impl Rgb8Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Wraps interleaved RGB bytes; the length must be `width * height * 3`.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        let expected = width as usize * height as usize * 3;
        if data.len() != expected {
            return Err(TypesError::BufferSize {
                what: "RGB8 image",
                width,
                height,
                expected,
                actual: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The interleaved bytes.
    pub fn as_raw(&self) -> &[u8] {
        &self.data
    }

    /// The interleaved bytes, to write.
    pub fn as_raw_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The interleaved bytes, owned.
    pub fn into_raw(self) -> Vec<u8> {
        self.data
    }

    /// The pixel at `(x, y)`, or `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// Sets the pixel at `(x, y)`; outside the image it does nothing and returns false.
    pub fn put(&mut self, x: u32, y: u32, rgb: [u8; 3]) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.data[i..i + 3].copy_from_slice(&rgb);
        true
    }
}

/// A depth map in metres, row-major. Every value is finite and `>= 0`; `0` marks a pixel
/// without a measurement (the RealSense and YARP convention).
#[derive(Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    depth_m: Vec<f32>,
}

impl std::fmt::Debug for DepthImage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DepthImage({}x{})", self.width, self.height)
    }
}

impl DepthImage {
    /// A map with no valid pixel.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            depth_m: vec![0.0; width as usize * height as usize],
        }
    }

    /// Wraps metres; rejects a wrong length and any NaN, infinite or negative value,
    /// naming the first offending pixel.
    pub fn from_metres(width: u32, height: u32, depth_m: Vec<f32>) -> Result<Self> {
        check_len(width, height, depth_m.len())?;
        // One pass without an early exit (it vectorises), the position only for an error.
        let bad = depth_m
            .iter()
            .fold(false, |bad, d| bad | !(d.is_finite() & (*d >= 0.0)));
        if let Some(i) = bad
            .then(|| depth_m.iter().position(|d| !(d.is_finite() && *d >= 0.0)))
            .flatten()
        {
            return Err(TypesError::BadDepth {
                x: (i % width as usize) as u32,
                y: (i / width as usize) as u32,
                value: depth_m[i],
            });
        }
        Ok(Self {
            width,
            height,
            depth_m,
        })
    }

    /// Wraps metres from a sensor that marks missing pixels with NaN, infinities or negative
    /// values: those become `0` (invalid). Returns the map and how many pixels were replaced.
    pub fn from_metres_sanitised(
        width: u32,
        height: u32,
        mut depth_m: Vec<f32>,
    ) -> Result<(Self, usize)> {
        check_len(width, height, depth_m.len())?;
        let mut replaced = 0;
        for d in &mut depth_m {
            if !(d.is_finite() && *d >= 0.0) {
                *d = 0.0;
                replaced += 1;
            }
        }
        Ok((
            Self {
                width,
                height,
                depth_m,
            },
            replaced,
        ))
    }

    /// From integer millimetres (16-bit PNG, RealSense `z16`): `0` stays invalid.
    pub fn from_millimetres(width: u32, height: u32, depth_mm: &[u16]) -> Result<Self> {
        check_len(width, height, depth_mm.len())?;
        Ok(Self {
            width,
            height,
            // Division (not * 1e-3) so whole millimetres map to the nearest f32 (3000 -> 3.0).
            depth_m: depth_mm.iter().map(|&mm| f32::from(mm) / 1000.0).collect(),
        })
    }

    /// To integer millimetres, rounded; distances beyond 65.535 m saturate.
    pub fn to_millimetres(&self) -> Vec<u16> {
        self.depth_m
            .iter()
            .map(|&d| (d * 1000.0).round().min(f32::from(u16::MAX)) as u16)
            .collect()
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Depths in metres, row-major (0 = invalid).
    pub fn as_metres(&self) -> &[f32] {
        &self.depth_m
    }

    /// Depth at `(x, y)` in metres (`0` = invalid), or `None` outside the map.
    pub fn get_m(&self, x: u32, y: u32) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        Some(self.depth_m[y as usize * self.width as usize + x as usize])
    }

    /// Sets the depth at `(x, y)`; rejects NaN, infinite and negative values.
    pub fn put_m(&mut self, x: u32, y: u32, depth_m: f32) -> Result<bool> {
        if !(depth_m.is_finite() && depth_m >= 0.0) {
            return Err(TypesError::BadDepth {
                x,
                y,
                value: depth_m,
            });
        }
        if x >= self.width || y >= self.height {
            return Ok(false);
        }
        self.depth_m[y as usize * self.width as usize + x as usize] = depth_m;
        Ok(true)
    }

    /// Number of pixels with a measurement.
    pub fn valid_count(&self) -> usize {
        self.depth_m.iter().filter(|&&d| d > 0.0).count()
    }
}

fn check_len(width: u32, height: u32, actual: usize) -> Result<()> {
    let expected = width as usize * height as usize;
    if actual != expected {
        return Err(TypesError::BufferSize {
            what: "depth image",
            width,
            height,
            expected,
            actual,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_rejects_wrong_length() {
        let err = Rgb8Image::from_raw(2, 2, vec![0; 11]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "RGB8 image: expected 12 values for 2x2, got 11"
        );
    }

    #[test]
    fn rgb_get_put_bounds() {
        let mut img = Rgb8Image::new(3, 2);
        assert!(img.put(2, 1, [1, 2, 3]));
        assert!(!img.put(3, 0, [9, 9, 9]));
        assert_eq!(img.get(2, 1), Some([1, 2, 3]));
        assert_eq!(img.get(0, 2), None);
        assert_eq!(&img.as_raw()[15..18], &[1, 2, 3]);
    }

    #[test]
    fn depth_rejects_nan_and_names_pixel() {
        let err =
            DepthImage::from_metres(3, 2, vec![0.0, 1.0, 2.0, 0.5, f32::NAN, 1.0]).unwrap_err();
        assert!(matches!(err, TypesError::BadDepth { x: 1, y: 1, value } if value.is_nan()));
        assert!(err.to_string().contains("pixel (1, 1)"));
        assert!(DepthImage::from_metres(1, 1, vec![-0.1]).is_err());
        assert!(DepthImage::from_metres(1, 1, vec![f32::INFINITY]).is_err());
    }

    #[test]
    fn depth_sanitised_counts_replacements() {
        let (d, n) =
            DepthImage::from_metres_sanitised(2, 2, vec![f32::NAN, 1.0, -3.0, f32::NEG_INFINITY])
                .unwrap();
        assert_eq!(n, 3);
        assert_eq!(d.as_metres(), &[0.0, 1.0, 0.0, 0.0]);
        assert_eq!(d.valid_count(), 1);
    }

    #[test]
    fn millimetre_round_trip() {
        let mm = [0u16, 1, 500, 1234, 65535];
        let d = DepthImage::from_millimetres(5, 1, &mm).unwrap();
        assert_eq!(d.get_m(2, 0), Some(0.5));
        assert_eq!(d.to_millimetres(), mm.to_vec());
        let far = DepthImage::from_metres(1, 1, vec![100.0]).unwrap();
        assert_eq!(far.to_millimetres(), vec![65535]);
    }
}
