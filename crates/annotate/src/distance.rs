//! The distance-based baseline: iCub's `dispBlobber` (robotology, Tanis Mar and Giulia Pasquale,
//! 2015; used by Maiettini et al. 2017/2020 for on-line detection learning), step by step as
//! summarised in DESIGN.md, with its iCub application defaults. It is the baseline: it is kept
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
    Linear { near_m: f32, far_m: f32 },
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

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DispBlobberParams {
    pub to_gray: DepthToGray,
    pub min_blob_size: usize,
    pub max_blob_size: usize,
    pub background_thresh: u8,
    pub ratio_low: f64,
    pub ratio_high: f64,
    pub margin: u32,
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
    pub bbox: BBox,
    pub mask: Mask,
    pub area: usize,
}

/// Reusable buffers, so a frame allocates nothing after the first.
#[derive(Debug, Default)]
pub struct DispBlobber {
    pub params: DispBlobberParams,
    a: Vec<u8>,
    b: Vec<u8>,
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

impl DispBlobber {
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
        out.extend(depth.as_metres().iter().map(|&z| {
            if z <= 0.0 {
                0
            } else {
                (255.0 * ((far_m - z) / (far_m - near_m)).clamp(0.0, 1.0)).round() as u8
            }
        }));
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
        let mut blurred = vec![0u8; n];
        blur(&gray, &mut self.b, &mut blurred, w, h, 1.5);
        for v in blurred.iter_mut() {
            if *v <= p.background_thresh {
                *v = 0;
            }
        }
        morph(&mut blurred, &mut self.b, w, h, 4, true);
        blur(&blurred, &mut self.b, &mut gray, w, h, 2.0);
        morph(&mut gray, &mut self.b, w, h, 2, false);
        let disp = gray;
        // Closest blob of at least min_blob_size: paint smaller ones black and retry. Pixels
        // are visited brightest first (counting sort; ties by position, as minMaxLoc), so the
        // retries cost one pass in all.
        let mut aux = disp.clone();
        let mut counts = [0usize; 256];
        for &v in &aux {
            counts[usize::from(v)] += 1;
        }
        let mut start = [0usize; 256];
        let mut acc = 0;
        for v in (0..256).rev() {
            start[v] = acc;
            acc += counts[v];
        }
        let mut order = vec![0u32; n];
        for (i, &v) in aux.iter().enumerate() {
            order[start[usize::from(v)]] = i as u32;
            start[usize::from(v)] += 1;
        }
        if self.fill.len() != n {
            self.fill = vec![0; n];
            self.gen = 0;
        }
        let mut found = None;
        for &i in &order {
            let i = i as usize;
            let m = aux[i];
            if m == 0 {
                break;
            }
            self.gen = self.gen.wrapping_add(1).max(1);
            let max = f64::from(m);
            let range = (max - max / p.ratio_low, max + max / p.ratio_high);
            let size = Self::flood(
                &mut self.fill,
                (&mut self.stack, &mut self.region),
                &aux,
                (w, h),
                i,
                range,
                self.gen,
            );
            if size >= p.min_blob_size {
                found = Some((i, range));
                break;
            }
            for &q in &self.region {
                aux[q as usize] = 0;
            }
        }
        let Some((seed, range)) = found else {
            self.a = disp;
            return None;
        };
        // The blob on the filtered image, from that seed and range.
        self.gen = self.gen.wrapping_add(1).max(1);
        let area = Self::flood(
            &mut self.fill,
            (&mut self.stack, &mut self.region),
            &disp,
            (w, h),
            seed,
            range,
            self.gen,
        );
        let mut bits = vec![0u8; n];
        for &q in &self.region {
            bits[q as usize] = 1;
        }
        self.a = disp;
        if !(p.min_blob_size < area && area < p.max_blob_size) {
            return None;
        }
        let mask = Mask::from_raw(w as u32, h as u32, &bits).ok()?;
        let b = mask.bbox()?;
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
