//! Rotated square crops for the models, sampled by hand (bilinear, one affine map per crop):
//! no image library in the build does rotated crops, and the same map brings the models'
//! points back to the image.

use socialteach_types::Rgb8Image;

/// A square, rotated region of the image: output pixel (u, v) of an `n` x `n` crop samples the
/// image at `a * (u, v) + t` with `a = size / n * R(angle)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Centre, pixels.
    pub centre: (f32, f32),
    /// Side, pixels.
    pub size: f32,
    /// Radians, image x towards image y.
    pub angle: f32,
}

impl Region {
    pub(crate) fn map(&self, n: u32, mirrored: bool) -> Affine {
        let s = self.size / n as f32;
        let (sin, cos) = self.angle.sin_cos();
        let half = n as f32 / 2.0;
        // Mirrored crops read u from the other side: u' = n - u.
        let m = if mirrored { -1.0 } else { 1.0 };
        let (a, b, d, e) = (cos * s * m, -sin * s, sin * s * m, cos * s);
        Affine {
            a,
            b,
            c: self.centre.0 - (a * half + b * half),
            d,
            e,
            f: self.centre.1 - (d * half + e * half),
        }
    }
}

/// Crop pixel -> image pixel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Affine {
    a: f32,
    b: f32,
    c: f32,
    d: f32,
    e: f32,
    f: f32,
}

impl Affine {
    /// The stretch of a whole `width` x `height` image onto an `n` x `n` input that samples
    /// output pixel (u, v) at (u * width / n, v * height / n): TensorFlow's `resize_bilinear`
    /// without aligned corners or half-pixel centres.
    pub(crate) fn stretch(width: u32, height: u32, n: u32) -> Self {
        let (sx, sy) = (width as f32 / n as f32, height as f32 / n as f32);
        // `crop` samples at map(u + 0.5) - 0.5.
        Affine {
            a: sx,
            b: 0.0,
            c: 0.5 - 0.5 * sx,
            d: 0.0,
            e: sy,
            f: 0.5 - 0.5 * sy,
        }
    }

    pub(crate) fn apply(&self, u: f32, v: f32) -> (f32, f32) {
        (
            self.a * u + self.b * v + self.c,
            self.d * u + self.e * v + self.f,
        )
    }
}

/// The `n` x `n` crop through `map` as NHWC floats from `range.0` (black, also outside the
/// image) to `range.1` (white), bilinear.
pub(crate) fn crop(rgb: &Rgb8Image, map: &Affine, n: u32, range: (f32, f32)) -> Vec<f32> {
    let (w, h) = (rgb.width() as i64, rgb.height() as i64);
    let raw = rgb.as_raw();
    let px = |x: i64, y: i64, ch: usize| -> f32 {
        if x < 0 || y < 0 || x >= w || y >= h {
            0.0
        } else {
            f32::from(raw[((y * w + x) * 3) as usize + ch])
        }
    };
    let mut out = Vec::with_capacity((n * n * 3) as usize);
    for v in 0..n {
        for u in 0..n {
            // Pixel centres.
            let (x, y) = map.apply(u as f32 + 0.5, v as f32 + 0.5);
            let (x, y) = (x - 0.5, y - 0.5);
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = (x - x0, y - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            for ch in 0..3 {
                let top = px(x0, y0, ch) * (1.0 - fx) + px(x0 + 1, y0, ch) * fx;
                let bottom = px(x0, y0 + 1, ch) * (1.0 - fx) + px(x0 + 1, y0 + 1, ch) * fx;
                let v = (top * (1.0 - fy) + bottom * fy) / 255.0;
                out.push(range.0 + v * (range.1 - range.0));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_map_the_crop_centre_to_the_region_centre_and_mirror() {
        let r = Region {
            centre: (100.0, 50.0),
            size: 64.0,
            angle: 0.3,
        };
        let m = r.map(32, false);
        let (x, y) = m.apply(16.0, 16.0);
        assert!((x - 100.0).abs() < 1e-4 && (y - 50.0).abs() < 1e-4);
        // One crop pixel along u is size / n image pixels along the turned x axis.
        let (x1, y1) = m.apply(17.0, 16.0);
        assert!(((x1 - x).hypot(y1 - y) - 2.0).abs() < 1e-4);
        assert!((((y1 - y).atan2(x1 - x)) - 0.3).abs() < 1e-4);
        // Mirrored: u runs the other way.
        let mm = r.map(32, true);
        let (xm, ym) = mm.apply(17.0, 16.0);
        assert!((xm - (2.0 * x - x1)).abs() < 1e-4 && (ym - (2.0 * y - y1)).abs() < 1e-4);
    }

    #[test]
    fn crops_sample_pixel_centres_and_scale_the_range() {
        let mut rgb = Rgb8Image::new(4, 4);
        rgb.put(1, 2, [255, 0, 255]);
        // A 4 x 4 crop of the whole image, unturned: the same pixels.
        let r = Region {
            centre: (2.0, 2.0),
            size: 4.0,
            angle: 0.0,
        };
        let c = crop(&rgb, &r.map(4, false), 4, (-1.0, 1.0));
        let at = |x: usize, y: usize, ch: usize| c[(y * 4 + x) * 3 + ch];
        assert!((at(1, 2, 0) - 1.0).abs() < 1e-6 && (at(1, 2, 1) + 1.0).abs() < 1e-6);
        assert!((at(0, 0, 0) + 1.0).abs() < 1e-6);
    }
}
