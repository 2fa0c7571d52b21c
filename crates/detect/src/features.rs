//! Features of boxes.
//!
//! The classical extractor needs no model file: each box is resampled to 24 x 24 and described
//! by
//! - HOG: 4 x 4 cells of 6 x 6 px, 9 unsigned orientation bins, magnitude-weighted with linear
//!   interpolation between bins, L2-Hys normalised (clip 0.2) over the 144 values;
//! - colour: a hue x saturation histogram (12 x 3) of the saturated pixels and a 4-bin value
//!   histogram of the unsaturated ones (hue and saturation change little with lighting),
//!   square-rooted (Hellinger) and L2-normalised, 40 values;
//! - size: the box's physical width and height from the median depth of its centre
//!   (`ln(size / 10 cm)`, weighted 0.3) and its share of valid depth; zeros without depth.
//!
//! 187 values per box.

use socialteach_types::BBox;

use crate::{DetectError, Result, View};

/// Anything that turns boxes of an image into fixed-length features.
pub trait FeatureExtractor {
    /// The extractor's name (recorded in models).
    fn name(&self) -> &'static str;
    /// Feature length.
    fn dim(&self) -> usize;
    /// Appends `boxes.len() * dim()` values (row-major) to `out`.
    fn extract(&mut self, view: &View<'_>, boxes: &[BBox], out: &mut Vec<f64>) -> Result<()>;
}

const PATCH: usize = 24;
const CELL: usize = 6;
const CELLS: usize = PATCH / CELL;
const BINS: usize = 9;
const HOG_DIM: usize = CELLS * CELLS * BINS;
const HUE_BINS: usize = 12;
const SAT_BINS: usize = 3;
const GRAY_BINS: usize = 4;
const COLOUR_DIM: usize = HUE_BINS * SAT_BINS + GRAY_BINS;
const SIZE_DIM: usize = 3;
/// Length of the classical feature.
pub const CLASSICAL_DIM: usize = HOG_DIM + COLOUR_DIM + SIZE_DIM;
const SIZE_WEIGHT: f64 = 0.3;

/// The classical extractor (see the module docs). Holds its scratch buffers.
#[derive(Clone, Debug, Default)]
pub struct ClassicalFeatures {
    rgb: Vec<[f32; 3]>,
    gray: Vec<f32>,
}

impl ClassicalFeatures {
    /// An extractor with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }
}

fn hsv(c: [f32; 3]) -> (f32, f32, f32) {
    let (r, g, b) = (c[0], c[1], c[2]);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let s = if max > 0.0 { delta / max } else { 0.0 };
    let h = if delta <= 0.0 {
        0.0
    } else if max == r {
        rem_euclid(f64::from((g - b) / delta), 6.0) as f32
    } else if max == g {
        (b - r) / delta + 2.0
    } else {
        (r - g) / delta + 4.0
    } / 6.0;
    (h, s, max)
}

impl FeatureExtractor for ClassicalFeatures {
    fn name(&self) -> &'static str {
        "classical"
    }

    fn dim(&self) -> usize {
        CLASSICAL_DIM
    }

    fn extract(&mut self, view: &View<'_>, boxes: &[BBox], out: &mut Vec<f64>) -> Result<()> {
        let (w, h) = (view.rgb.width() as usize, view.rgb.height() as usize);
        if let Some(d) = view.depth {
            if (d.width() as usize, d.height() as usize) != (w, h) {
                return Err(DetectError::SizeMismatch {
                    rgb: (w as u32, h as u32),
                    depth: (d.width(), d.height()),
                });
            }
        }
        let raw = view.rgb.as_raw();
        out.reserve(boxes.len() * CLASSICAL_DIM);
        for b in boxes {
            let Some(b) = b.clip(w as u32, h as u32) else {
                return Err(DetectError::BoxOutside {
                    image: None,
                    bbox: b.to_xywh(),
                    width: w as u32,
                    height: h as u32,
                });
            };
            self.resample(raw, w, h, &b);
            let start = out.len();
            out.resize(start + CLASSICAL_DIM, 0.0);
            let f = &mut out[start..];
            self.hog(&mut f[..HOG_DIM]);
            self.colour(&mut f[HOG_DIM..HOG_DIM + COLOUR_DIM]);
            size(view, &b, &mut f[HOG_DIM + COLOUR_DIM..]);
        }
        Ok(())
    }
}

impl ClassicalFeatures {
    /// Bilinear resampling of the box to PATCH x PATCH, RGB in [0, 1] and gray.
    fn resample(&mut self, raw: &[u8], w: usize, h: usize, b: &BBox) {
        self.rgb.clear();
        self.gray.clear();
        let (bw, bh) = (b.width(), b.height());
        // The columns' sample positions are the same on every row.
        let mut cols = [(0usize, 0usize, 0f32); PATCH];
        for (i, c) in cols.iter_mut().enumerate() {
            let x = (b.x0 + (i as f64 + 0.5) * bw / PATCH as f64 - 0.5).clamp(0.0, (w - 1) as f64);
            let (x0, fx) = (x.floor() as usize, (x - x.floor()) as f32);
            *c = (x0, (x0 + 1).min(w - 1), fx);
        }
        for j in 0..PATCH {
            let y = (b.y0 + (j as f64 + 0.5) * bh / PATCH as f64 - 0.5).clamp(0.0, (h - 1) as f64);
            let (y0, fy) = (floor(y) as usize, (y - floor(y)) as f32);
            let y1 = (y0 + 1).min(h - 1);
            let (r0, r1) = (
                &raw[y0 * w * 3..(y0 + 1) * w * 3],
                &raw[y1 * w * 3..(y1 + 1) * w * 3],
            );
            for &(x0, x1, fx) in &cols {
                let mut c = [0.0f32; 3];
                for (k, ck) in c.iter_mut().enumerate() {
                    let top =
                        f32::from(r0[x0 * 3 + k]) * (1.0 - fx) + f32::from(r0[x1 * 3 + k]) * fx;
                    let bot =
                        f32::from(r1[x0 * 3 + k]) * (1.0 - fx) + f32::from(r1[x1 * 3 + k]) * fx;
                    *ck = (top * (1.0 - fy) + bot * fy) / 255.0;
                }
                self.gray.push(0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]);
                self.rgb.push(c);
            }
        }
    }

    fn hog(&self, f: &mut [f64]) {
        let g = |x: usize, y: usize| self.gray[y * PATCH + x];
        for y in 0..PATCH {
            for x in 0..PATCH {
                let dx = g((x + 1).min(PATCH - 1), y) - g(x.saturating_sub(1), y);
                let dy = g(x, (y + 1).min(PATCH - 1)) - g(x, y.saturating_sub(1));
                let mag = f64::from((dx * dx + dy * dy).sqrt());
                if mag <= 0.0 {
                    continue;
                }
                let angle = rem_euclid(f64::from(fast_atan2(dy, dx)), std::f64::consts::PI);
                let pos = angle / std::f64::consts::PI * BINS as f64 - 0.5;
                let lo = floor(pos);
                let frac = pos - lo;
                let b0 = (lo as i64).rem_euclid(BINS as i64) as usize;
                let b1 = (b0 + 1) % BINS;
                let cell = (y / CELL) * CELLS + x / CELL;
                f[cell * BINS + b0] += mag * (1.0 - frac);
                f[cell * BINS + b1] += mag * frac;
            }
        }
        l2_hys(f);
    }

    fn colour(&self, f: &mut [f64]) {
        for &c in &self.rgb {
            let (hh, s, v) = hsv(c);
            if s > 0.2 && v > 0.15 {
                let hb = ((hh * HUE_BINS as f32) as usize).min(HUE_BINS - 1);
                let sb = (((s - 0.2) / 0.8 * SAT_BINS as f32) as usize).min(SAT_BINS - 1);
                f[hb * SAT_BINS + sb] += 1.0;
            } else {
                let vb = ((v * GRAY_BINS as f32) as usize).min(GRAY_BINS - 1);
                f[HUE_BINS * SAT_BINS + vb] += 1.0;
            }
        }
        for v in f.iter_mut() {
            *v = v.sqrt();
        }
        let n = f.iter().map(|v| v * v).sum::<f64>().sqrt();
        if n > 0.0 {
            f.iter_mut().for_each(|v| *v /= n);
        }
    }
}

/// `x.floor()`, the same value bit for bit for `|x| < 2^52`, without the library call (one
/// instruction only from SSE4.1 on, which the portable build does not assume): the gradient
/// bins take one per pixel of every box.
#[inline]
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t == x {
        x
    } else if t > x {
        t - 1.0
    } else {
        t
    }
}

/// `x.rem_euclid(m)` for `m > 0`, the same value, without the library's `fmod` where `|x| < m`
/// (where it gives `x`): the angles and hues here always are. The hue's `f32` goes through it
/// with the same result as in `f32`: the remainder is exact either way, and an `f64` sum of two
/// `f32` rounded to `f32` is their `f32` sum (`f64` has more than twice `f32`'s digits).
#[inline]
fn rem_euclid(x: f64, m: f64) -> f64 {
    let r = if x.abs() < m { x } else { x % m };
    if r < 0.0 {
        r + m
    } else {
        r
    }
}

/// atan2 to within 0.0015 rad (a 3rd-order minimax polynomial on [0, 1] and octant
/// folding): orientation binning at 20 degrees per bin needs no more.
fn fast_atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if mx == 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let mut r = ((-0.046_496_473 * s + 0.159_314_22) * s - 0.327_622_77) * s * a + a;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

fn l2_hys(f: &mut [f64]) {
    let norm = |f: &[f64]| f.iter().map(|v| v * v).sum::<f64>().sqrt() + 1e-9;
    let n = norm(f);
    for v in f.iter_mut() {
        *v = (*v / n).min(0.2);
    }
    let n = norm(f);
    f.iter_mut().for_each(|v| *v /= n);
}

/// Physical size of the box from the median valid depth of its central half.
fn size(view: &View<'_>, b: &BBox, f: &mut [f64]) {
    let Some(depth) = view.depth else { return };
    let mut zs = Vec::with_capacity(64);
    let n = 8;
    for j in 0..n {
        for i in 0..n {
            let x = b.x0 + b.width() * (0.25 + 0.5 * (i as f64 + 0.5) / n as f64);
            let y = b.y0 + b.height() * (0.25 + 0.5 * (j as f64 + 0.5) / n as f64);
            if let Some(z) = depth.get_m(x as u32, y as u32) {
                if z > 0.0 {
                    zs.push(f64::from(z));
                }
            }
        }
    }
    if zs.is_empty() {
        return;
    }
    zs.sort_by(f64::total_cmp);
    let z = zs[zs.len() / 2];
    let k = view.intrinsics;
    f[0] = SIZE_WEIGHT * (b.width() * z / k.fx / 0.1).ln();
    f[1] = SIZE_WEIGHT * (b.height() * z / k.fy / 0.1).ln();
    f[2] = SIZE_WEIGHT * zs.len() as f64 / (n * n) as f64;
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::{DepthImage, Intrinsics, Rgb8Image};

    #[test]
    fn fast_atan2_is_close() {
        for i in 0..720 {
            let a = (i as f32 / 720.0 - 0.5) * std::f32::consts::TAU * 0.999;
            for r in [0.01f32, 1.0, 300.0] {
                let (y, x) = (r * a.sin(), r * a.cos());
                assert!((fast_atan2(y, x) - y.atan2(x)).abs() < 0.0015, "{a}");
            }
        }
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }

    #[test]
    fn fixed_length_normalised_and_colour_sensitive() {
        let k = Intrinsics::default();
        let mut rgb = Rgb8Image::new(k.width, k.height);
        for y in 100..200 {
            for x in 100..200 {
                rgb.put(
                    x,
                    y,
                    if x < 150 {
                        [220, 30, 30]
                    } else {
                        [30, 30, 220]
                    },
                );
            }
        }
        let depth = DepthImage::from_metres(k.width, k.height, vec![1.0; 640 * 480]).unwrap();
        let view = View {
            rgb: &rgb,
            depth: Some(&depth),
            intrinsics: &k,
        };
        let mut fe = ClassicalFeatures::new();
        let boxes = [
            BBox::new(100.0, 100.0, 150.0, 200.0).unwrap(),
            BBox::new(150.0, 100.0, 200.0, 200.0).unwrap(),
            BBox::new(120.0, 100.0, 180.0, 200.0).unwrap(),
        ];
        let mut out = Vec::new();
        fe.extract(&view, &boxes, &mut out).unwrap();
        assert_eq!(out.len(), 3 * CLASSICAL_DIM);
        let row = |i: usize| &out[i * CLASSICAL_DIM..(i + 1) * CLASSICAL_DIM];
        let col = |i: usize| &row(i)[HOG_DIM..HOG_DIM + COLOUR_DIM];
        let n: f64 = col(0).iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-9);
        // Red and blue halves differ in colour; flat patches have no gradient.
        assert!(col(0).iter().zip(col(1)).any(|(a, b)| (a - b).abs() > 0.5));
        assert!(row(0)[..HOG_DIM].iter().all(|v| *v == 0.0));
        assert!(row(2)[..HOG_DIM].iter().any(|v| *v > 0.0));
        // 50 px at 1 m with fx 617: 8.1 cm wide.
        let w_m = (row(0)[HOG_DIM + COLOUR_DIM] / SIZE_WEIGHT).exp() * 0.1;
        assert!((w_m - 50.0 / 617.0).abs() < 1e-6, "{w_m}");
        let outside = [BBox::new(700.0, 10.0, 720.0, 20.0).unwrap()];
        assert!(fe.extract(&view, &outside, &mut out).is_err());
    }
}
