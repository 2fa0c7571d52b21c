//! The distance-based baseline: iCub's `dispBlobber` (robotology, Tanis Mar and Giulia Pasquale,
//! 2015; used by Maiettini et al. 2017/2020 for on-line detection learning), step by step as
//! the public code of robotology's `dispBlobber` module does it, with its iCub application
//! defaults. It is the baseline: it is kept
//! as the original, not improved.
//!
//! 1. depth to an 8-bit "disparity" image, closer = brighter ([`DepthToGray`]);
//! 2. Gaussian blur, sigma 1.5 (5x5); 3. threshold to zero at `background_thresh`;
//! 4. dilate x4 (3x3); 5. Gaussian blur, sigma 2 (5x5); 6. erode x2 (3x3);
//! 7. from the brightest pixel, flood fill (4-connected, fixed range: seed - max/ratio_low to
//!    seed + max/ratio_high); a fill smaller than `min_blob_size` is painted black and the next
//!    brightest pixel tried;
//! 8. the largest connected blob of that fill with `min_blob_size < area < max_blob_size`;
//!    its box, grown by `margin`.
//!
//! Gaussian blur reflects at the borders (OpenCV's default `BORDER_REFLECT_101`); dilation and
//! erosion ignore pixels outside the image (OpenCV's default border values for morphology).

use socialteach_types::{BBox, DepthImage, Mask};

/// How depth becomes the 8-bit image dispBlobber reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DepthToGray {
    /// `255 (far - z) / (far - near)`, clamped; missing depth is 0 (black).
    Linear {
        /// Depth that maps to 255, metres.
        near_m: f32,
        /// Depth that maps to 0, metres.
        far_m: f32,
    },
}

impl Default for DepthToGray {
    /// 0.3-3.5 m: the range of the RealSense on iCub's head where a teacher stands; with
    /// `background_thresh` 100 everything beyond 2.24 m is background.
    fn default() -> Self {
        DepthToGray::Linear {
            near_m: 0.3,
            far_m: 3.5,
        }
    }
}

/// dispBlobber's parameters (the iCub application's defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DispBlobberParams {
    /// How depth becomes the 8-bit image.
    pub to_gray: DepthToGray,
    /// Smallest blob, pixels (smaller fills are painted black and the next brightest pixel tried).
    pub min_blob_size: usize,
    /// Largest blob, pixels.
    pub max_blob_size: usize,
    /// Gray levels below this (far) are background.
    pub background_thresh: u8,
    /// The flood fill takes gray levels down to `seed - max / ratio_low`.
    pub ratio_low: f64,
    /// ... and up to `seed + max / ratio_high`.
    pub ratio_high: f64,
    /// Pixels the box grows by on each side.
    pub margin: u32,
}

impl socialteach_types::params::ParamGuard for DispBlobberParams {
    type Checked = ();

    /// Blob sizes at least 1 and in order, the ratios finite, > 0 and in order.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{positive, ParamError};
        if self.min_blob_size < 1 || self.min_blob_size > self.max_blob_size {
            return Err(ParamError::new(
                "min_blob_size, max_blob_size",
                format!("{}, {}", self.min_blob_size, self.max_blob_size),
                "need 1 <= min_blob_size <= max_blob_size",
            ));
        }
        positive("ratio_low", self.ratio_low)?;
        positive("ratio_high", self.ratio_high)?;
        if self.ratio_low > self.ratio_high {
            return Err(ParamError::new(
                "ratio_low, ratio_high",
                format!("{}, {}", self.ratio_low, self.ratio_high),
                "the low end must not pass the high end",
            ));
        }
        Ok(())
    }
}

impl Default for DispBlobberParams {
    /// The iCub application values (640x480).
    fn default() -> Self {
        Self {
            to_gray: DepthToGray::default(),
            min_blob_size: 100,
            max_blob_size: 50_000,
            background_thresh: 100,
            ratio_low: 10.0,
            ratio_high: 100.0,
            margin: 1,
        }
    }
}

/// The blob and its box.
#[derive(Clone, Debug, PartialEq)]
pub struct Blob {
    /// The blob's box (grown by the margin).
    pub bbox: BBox,
    /// Its pixels.
    pub mask: Mask,
    /// Its area, pixels.
    pub area: usize,
}

/// Reusable buffers, so a frame allocates nothing after the first.
#[derive(Debug, Default)]
pub struct DispBlobber {
    /// The parameters.
    pub params: DispBlobberParams,
    a: Vec<u8>,
    b: Vec<u8>,
    c: Vec<u8>,
    aux: Vec<u8>,
    /// Flood-fill visit marks: a pixel belongs to the current fill when its mark is `gen`.
    fill: Vec<u32>,
    gen: u32,
    stack: Vec<u32>,
    region: Vec<u32>,
}

fn gauss5(sigma: f64) -> [u32; 5] {
    // 8-bit fixed point (sum 256), as OpenCV's integer path for 8-bit images.
    let w: Vec<f64> = (-2..=2)
        .map(|i: i32| (-(f64::from(i * i)) / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = w.iter().sum();
    let mut k = [0u32; 5];
    for (o, v) in k.iter_mut().zip(&w) {
        *o = (v / s * 256.0).round() as u32;
    }
    let total: u32 = k.iter().sum();
    k[2] = (k[2] + 256).saturating_sub(total);
    k
}

fn reflect101(i: i64, n: i64) -> usize {
    let mut i = i;
    if n == 1 {
        return 0;
    }
    while i < 0 || i >= n {
        i = if i < 0 { -i } else { 2 * n - 2 - i };
    }
    i as usize
}

/// Separable 5x5 Gaussian blur of `src` into `dst` (via `tmp`).
fn blur(src: &[u8], tmp: &mut [u8], dst: &mut [u8], w: usize, h: usize, sigma: f64) {
    let k = gauss5(sigma);
    let k16 = k.map(|v| v as u16);
    let tap = |get: &dyn Fn(usize) -> u8, c: usize, n: usize| -> u8 {
        let mut acc = 128u32;
        if c >= 2 && c + 2 < n {
            for (t, kv) in k.iter().enumerate() {
                acc += kv * u32::from(get(c + t - 2));
            }
        } else {
            for (t, kv) in k.iter().enumerate() {
                acc += kv * u32::from(get(reflect101(c as i64 + t as i64 - 2, n as i64)));
            }
        }
        (acc >> 8) as u8
    };
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        for x in 2..w.saturating_sub(2) {
            // Weights sum to 256: the 8-bit products sum to <= 65 408, so 16-bit lanes suffice.
            let v = 128u16
                + k16[0] * u16::from(row[x - 2])
                + k16[1] * u16::from(row[x - 1])
                + k16[2] * u16::from(row[x])
                + k16[3] * u16::from(row[x + 1])
                + k16[4] * u16::from(row[x + 2]);
            out[x] = (v >> 8) as u8;
        }
        for x in (0..w.min(2)).chain(w.saturating_sub(2).max(2)..w) {
            out[x] = tap(&|i| row[i], x, w);
        }
    }
    for y in 0..h {
        if y >= 2 && y + 2 < h {
            let rows: [&[u8]; 5] = std::array::from_fn(|t| &tmp[(y + t - 2) * w..(y + t - 1) * w]);
            let out = &mut dst[y * w..(y + 1) * w];
            for x in 0..w {
                let v = 128u16
                    + k16[0] * u16::from(rows[0][x])
                    + k16[1] * u16::from(rows[1][x])
                    + k16[2] * u16::from(rows[2][x])
                    + k16[3] * u16::from(rows[3][x])
                    + k16[4] * u16::from(rows[4][x]);
                out[x] = (v >> 8) as u8;
            }
        } else {
            for x in 0..w {
                dst[y * w + x] = tap(&|i| tmp[i * w + x], y, h);
            }
        }
    }
}

/// `iterations` of 3x3 max (dilate) or min (erode); a 3x3 square applied n times is a
/// (2n+1)x(2n+1) square, done separably. Pixels outside the image are ignored.
fn morph(buf: &mut [u8], tmp: &mut [u8], w: usize, h: usize, iterations: usize, dilate: bool) {
    let r = iterations;
    let pick = |a: u8, b: u8| if dilate { a.max(b) } else { a.min(b) };
    // Horizontal: r passes of a 3-wide window, written over whole rows so they vectorise.
    tmp.copy_from_slice(buf);
    let mut line = vec![0u8; w];
    for _ in 0..r {
        for y in 0..h {
            let row = &mut tmp[y * w..(y + 1) * w];
            line.copy_from_slice(row);
            if w >= 2 {
                for (o, (&a, &b)) in row[1..].iter_mut().zip(line.iter().zip(&line[1..])) {
                    *o = pick(*o, pick(a, b));
                }
                for (o, &b) in row[..w - 1].iter_mut().zip(&line[1..]) {
                    *o = pick(*o, b);
                }
            }
        }
    }
    for y in 0..h {
        let (lo, hi) = (y.saturating_sub(r), (y + r).min(h - 1));
        let out = &mut buf[y * w..(y + 1) * w];
        out.copy_from_slice(&tmp[y * w..(y + 1) * w]);
        for yy in lo..=hi {
            let src = &tmp[yy * w..(yy + 1) * w];
            for (o, &v) in out.iter_mut().zip(src) {
                *o = pick(*o, v);
            }
        }
    }
}

struct ToGray<'a> {
    depth: &'a [f32],
    out: &'a mut [u8],
    near_m: f32,
    far_m: f32,
}

impl pulp::WithSimd for ToGray<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let ToGray {
            depth,
            out,
            near_m,
            far_m,
        } = self;
        for (o, &z) in out.iter_mut().zip(depth) {
            let r = (255.0 * ((far_m - z) / (far_m - near_m)).clamp(0.0, 1.0)).round();
            // r is a whole number in [0, 255]: r + 2^23 is exact and holds r in its low mantissa
            // bits, read without a float-to-int conversion (which Rust saturates lane by lane).
            let v = ((r + 8_388_608.0).to_bits() & 0xff) as u8;
            *o = if z <= 0.0 { 0 } else { v };
        }
    }
}

/// The brightest pixel of `img` and its value, the first in raster order among equals (as
/// OpenCV's `minMaxLoc`).
fn brightest(img: &[u8]) -> (usize, u8) {
    let max = img.iter().copied().max().unwrap_or(0);
    (img.iter().position(|&v| v == max).unwrap_or(0), max)
}

/// After this many blobs that were too small, the rest are visited in one sorted pass instead
/// of one scan of the image per blob.
const SCAN_RETRIES: usize = 16;

impl DispBlobber {
    /// A blobber with `params`; buffers grow on the first frame.
    pub fn new(params: DispBlobberParams) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    /// The 8-bit image dispBlobber reads.
    pub fn to_gray(&self, depth: &DepthImage, out: &mut Vec<u8>) {
        let DepthToGray::Linear { near_m, far_m } = self.params.to_gray;
        out.clear();
        out.resize(depth.as_metres().len(), 0);
        // Compiled for the CPU (SSE4.1 rounds in registers; the baseline build calls `roundf`
        // per pixel); the same values either way.
        pulp::Arch::new().dispatch(ToGray {
            depth: depth.as_metres(),
            out,
            near_m,
            far_m,
        });
    }

    /// Flood fill of `img` from `seed` (4-connected, values in `[lo, hi]`) into `self.fill`
    /// marked with `mark`; returns the number of pixels.
    fn flood(
        fill: &mut [u32],
        (stack, region): (&mut Vec<u32>, &mut Vec<u32>),
        img: &[u8],
        (w, h): (usize, usize),
        seed: usize,
        (lo, hi): (f64, f64),
        mark: u32,
    ) -> usize {
        let inside = |v: u8| f64::from(v) >= lo && f64::from(v) <= hi;
        stack.clear();
        region.clear();
        stack.push(seed as u32);
        fill[seed] = mark;
        while let Some(p) = stack.pop() {
            region.push(p);
            let p = p as usize;
            let (x, y) = (p % w, p / w);
            let mut visit = |q: usize| {
                if fill[q] != mark && inside(img[q]) {
                    fill[q] = mark;
                    stack.push(q as u32);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        region.len()
    }

    /// Step 7 on the filtered image `disp`: the seed and fill range of the closest blob of at
    /// least `min_blob_size`, and whether smaller fills were painted black on the way (then
    /// the blob must be flooded again on `disp`; otherwise it is in `self.region`).
    #[allow(clippy::type_complexity)]
    fn search(&mut self, disp: &[u8], w: usize, h: usize) -> (Option<(usize, (f64, f64))>, bool) {
        let p = self.params;
        let n = w * h;
        // Closest blob of at least min_blob_size: from the brightest pixel (first in raster
        // order among equals, as minMaxLoc), flood; paint a smaller fill black and retry. The
        // first retries scan the image; after SCAN_RETRIES the remaining pixels are visited
        // brightest first from one counting sort, so the retries cost one pass in all.
        let mut aux = std::mem::take(&mut self.aux);
        aux.clear();
        aux.extend_from_slice(disp);
        if self.fill.len() != n {
            self.fill = vec![0; n];
            self.gen = 0;
        }
        let mut found = None;
        let mut painted = false;
        let mut try_seed = |this: &mut Self, aux: &mut [u8], i: usize, m: u8| -> bool {
            this.gen = this.gen.wrapping_add(1).max(1);
            let max = f64::from(m);
            let range = (max - max / p.ratio_low, max + max / p.ratio_high);
            let size = Self::flood(
                &mut this.fill,
                (&mut this.stack, &mut this.region),
                aux,
                (w, h),
                i,
                range,
                this.gen,
            );
            if size >= p.min_blob_size {
                found = Some((i, range));
                return true;
            }
            for &q in &this.region {
                aux[q as usize] = 0;
            }
            painted = true;
            false
        };
        let mut done = false;
        for _ in 0..SCAN_RETRIES {
            let (i, m) = brightest(&aux);
            if m == 0 || try_seed(self, &mut aux, i, m) {
                done = true;
                break;
            }
        }
        if !done {
            let mut counts = [0usize; 256];
            for &v in aux.iter() {
                counts[usize::from(v)] += 1;
            }
            let mut start = [0usize; 256];
            let mut acc = 0;
            for v in (0..256).rev() {
                start[v] = acc;
                acc += counts[v];
            }
            let mut order = vec![0u32; n - counts[0]];
            for (i, &v) in aux.iter().enumerate() {
                if v != 0 {
                    order[start[usize::from(v)]] = i as u32;
                    start[usize::from(v)] += 1;
                }
            }
            for &i in &order {
                let i = i as usize;
                let m = aux[i];
                // Painted black by an earlier, too small fill: not a candidate any more.
                if m == 0 {
                    continue;
                }
                if try_seed(self, &mut aux, i, m) {
                    break;
                }
            }
        }
        self.aux = aux;
        (found, painted)
    }

    /// Runs the baseline on one depth frame; `None` when no blob qualifies.
    pub fn run(&mut self, depth: &DepthImage) -> Option<Blob> {
        let (w, h) = (depth.width() as usize, depth.height() as usize);
        if w == 0 || h == 0 {
            return None;
        }
        let p = self.params;
        let mut gray = std::mem::take(&mut self.a);
        self.to_gray(depth, &mut gray);
        let n = w * h;
        self.b.resize(n, 0);
        let mut blurred = std::mem::take(&mut self.c);
        blurred.resize(n, 0);
        blur(&gray, &mut self.b, &mut blurred, w, h, 1.5);
        for v in blurred.iter_mut() {
            if *v <= p.background_thresh {
                *v = 0;
            }
        }
        morph(&mut blurred, &mut self.b, w, h, 4, true);
        blur(&blurred, &mut self.b, &mut gray, w, h, 2.0);
        self.c = blurred;
        morph(&mut gray, &mut self.b, w, h, 2, false);
        let disp = gray;
        let (found, painted) = self.search(&disp, w, h);
        let Some((seed, range)) = found else {
            self.a = disp;
            return None;
        };
        // The blob on the filtered image, from that seed and range. When no fill was painted
        // black, `aux` is still the filtered image and the seed's fill is that blob already.
        let area = if painted {
            self.gen = self.gen.wrapping_add(1).max(1);
            Self::flood(
                &mut self.fill,
                (&mut self.stack, &mut self.region),
                &disp,
                (w, h),
                seed,
                range,
                self.gen,
            )
        } else {
            self.region.len()
        };
        self.a = disp;
        if !(p.min_blob_size < area && area < p.max_blob_size) {
            return None;
        }
        let mut mask = Mask::new(w as u32, h as u32);
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &q in &self.region {
            let (x, y) = (q as usize % w, q as usize / w);
            mask.set(x as u32, y as u32, true);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
        }
        let b = BBox {
            x0: x0 as f64,
            y0: y0 as f64,
            x1: x1 as f64,
            y1: y1 as f64,
        };
        let m = f64::from(p.margin);
        let bbox = BBox {
            x0: b.x0 - m,
            y0: b.y0 - m,
            x1: b.x1 + m,
            y1: b.y1 + m,
        }
        .clip(w as u32, h as u32)?;
        Some(Blob { bbox, mask, area })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(obj_z: f32, obj: (u32, u32, u32, u32), body_z: f32) -> DepthImage {
        let (w, h) = (160u32, 120u32);
        let mut d = DepthImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut z = 3.0;
                if (50..110).contains(&x) && y > 20 {
                    z = body_z;
                }
                if (obj.0..obj.2).contains(&x) && (obj.1..obj.3).contains(&y) {
                    z = obj_z;
                }
                d.put_m(x, y, z).unwrap();
            }
        }
        d
    }

    #[test]
    fn takes_the_closest_blob() {
        let mut b = DispBlobber::new(DispBlobberParams::default());
        let blob = b.run(&scene(0.6, (60, 40, 80, 70), 1.0)).unwrap();
        // The dilation grows the blob by about 4 px a side (then erosion takes 2 back).
        assert!(
            (blob.bbox.x0 - 60.0).abs() <= 6.0 && (blob.bbox.x1 - 80.0).abs() <= 6.0,
            "{:?}",
            blob.bbox
        );
        assert!(
            (blob.bbox.y0 - 40.0).abs() <= 6.0 && (blob.bbox.y1 - 70.0).abs() <= 6.0,
            "{:?}",
            blob.bbox
        );
    }

    #[test]
    fn skips_closer_fills_smaller_than_the_minimum() {
        // On a filtered image: closer plateaus of 49 px (under min_blob_size 100), then the
        // object's 400 px plateau. Each small one is flooded, found too small and painted
        // black, and the next brightest pixel still standing is tried. One plateau exercises
        // the scanning retries, 26 the sorted pass after them.
        let (w, h) = (160usize, 120usize);
        for plateaus in [1usize, 26] {
            let mut img = vec![0u8; w * h];
            for k in 0..plateaus {
                let (x0, y0) = (2 + (k % 13) * 12, 2 + (k / 13) * 10);
                for y in y0..y0 + 7 {
                    for x in x0..x0 + 7 {
                        img[y * w + x] = 250 - k as u8;
                    }
                }
            }
            for y in 60..80 {
                for x in 70..90 {
                    img[y * w + x] = 200;
                }
            }
            let mut b = DispBlobber::new(DispBlobberParams::default());
            b.fill = vec![0; w * h];
            let (found, painted) = b.search(&img, w, h);
            let (seed, _) = found.unwrap_or_else(|| panic!("{plateaus} plateaus: no blob"));
            assert!(painted);
            assert_eq!((seed % w, seed / w), (70, 60), "{plateaus} plateaus");
        }
    }

    #[test]
    fn nothing_beyond_the_background_threshold() {
        let mut b = DispBlobber::new(DispBlobberParams::default());
        assert!(b.run(&scene(2.8, (60, 40, 80, 70), 3.0)).is_none());
        assert!(b.run(&DepthImage::new(64, 48)).is_none());
    }

    #[test]
    fn blurs_keep_constant_images_and_morphology_grows() {
        let w = 9;
        let src = vec![77u8; w * w];
        let (mut t, mut d) = (vec![0; w * w], vec![0; w * w]);
        blur(&src, &mut t, &mut d, w, w, 1.5);
        assert!(d.iter().all(|&v| v == 77));
        let mut img = vec![0u8; w * w];
        img[4 * w + 4] = 200;
        morph(&mut img, &mut t, w, w, 2, true);
        assert_eq!(img.iter().filter(|&&v| v == 200).count(), 25);
        morph(&mut img, &mut t, w, w, 2, false);
        assert_eq!(img.iter().filter(|&&v| v == 200).count(), 1);
    }
}
