//! Region proposals.
//!
//! Without a CNN objectness model, the RGB-D proposals are *depth-contrast windows*: windows
//! over the image at scales whose physical size (window pixels x depth / focal length) is that
//! of a hand-held object, ranked by how much nearer their inside is than a ring around them.
//! A held object in front of the body or a wall scores high; a patch of flat wall scores zero.
//! Means come from integral images of the valid depth, so each window costs O(1). The top
//! scoring windows after non-maximum suppression are the proposals. Without depth,
//! [`GridWindows`] gives plain multi-scale windows.

use serde::{Deserialize, Serialize};
use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::BBox;

use crate::{DetectError, Result, View};

/// A candidate box with an objectness score (higher first).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// The box.
    pub bbox: BBox,
    /// Objectness.
    pub score: f64,
}

/// Anything that proposes boxes for an image.
pub trait ProposalSource {
    /// The source's name.
    fn name(&self) -> &'static str;
    /// Proposals for `view`, best first.
    fn propose(&mut self, view: &View<'_>) -> Result<Vec<Proposal>>;
}

/// Depth-contrast windows' parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepthProposalParams {
    /// Window sizes (geometric mean of width and height), pixels.
    pub scales_px: Vec<f64>,
    /// Width / height ratios.
    pub aspects: Vec<f64>,
    /// Window step as a share of its size.
    pub stride: f64,
    /// Physical size range of the objects, metres.
    pub object_size_m: (f64, f64),
    /// Depth range considered, metres.
    pub depth_m: (f64, f64),
    /// Minimum relative depth contrast `(ring - inside) / inside`.
    pub min_contrast: f64,
    /// The ring is the window grown by this share of its size on each side.
    pub ring: f64,
    /// Non-maximum suppression IoU among proposals.
    pub nms_iou: f64,
    /// Proposals kept per image.
    pub top_k: usize,
}

impl Default for DepthProposalParams {
    fn default() -> Self {
        Self {
            scales_px: (0..15).map(|i| 16.0 * 2f64.powf(i as f64 / 3.0)).collect(),
            aspects: vec![0.33, 0.5, 0.75, 1.0, 1.33, 2.0, 3.0],
            stride: 0.15,
            object_size_m: (0.04, 0.4),
            depth_m: (0.2, 4.0),
            min_contrast: 0.03,
            ring: 0.5,
            nms_iou: 0.8,
            top_k: 500,
        }
    }
}

impl ParamGuard for DepthProposalParams {
    /// The proposals take their parameters as they are, once checked.
    type Checked = DepthProposalParams;

    fn check(&self) -> std::result::Result<DepthProposalParams, ParamError> {
        for (n, list) in [("scales_px", &self.scales_px), ("aspects", &self.aspects)] {
            if list.is_empty() {
                return Err(ParamError::new(n, "[]", "needs at least one value"));
            }
            if let Some(v) = list.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(ParamError::new(n, v, "every value must be finite and > 0"));
            }
        }
        if !(self.stride > 0.0 && self.stride <= 1.0) {
            return Err(ParamError::new("stride", self.stride, "needs (0, 1]"));
        }
        if !(self.nms_iou > 0.0 && self.nms_iou <= 1.0) {
            return Err(ParamError::new("nms_iou", self.nms_iou, "needs (0, 1]"));
        }
        if self.top_k == 0 {
            return Err(ParamError::new("top_k", 0, "must be at least 1"));
        }
        Ok(self.clone())
    }
}

/// Depth-contrast windows (see the module docs).
#[derive(Clone, Debug)]
pub struct DepthProposals {
    /// The parameters.
    pub params: DepthProposalParams,
    sum: Vec<f64>,
    count: Vec<u32>,
}

impl DepthProposals {
    /// Proposals with `params` (checked).
    pub fn new(params: DepthProposalParams) -> Result<Self> {
        params.check()?;
        Ok(Self {
            params,
            sum: Vec::new(),
            count: Vec::new(),
        })
    }
}

/// One row of the integral images of the valid depth's sum and count.
#[derive(Clone, Copy)]
struct Row<'a> {
    sum: &'a [f64],
    count: &'a [u32],
}

/// Sum and count of valid depth over `[x0, x1) x [y0, y1)` from the integral images' rows
/// `y0` (`top`) and `y1` (`bottom`).
#[inline]
fn rect(top: Row<'_>, bottom: Row<'_>, x0: usize, x1: usize) -> (f64, u32) {
    let s = bottom.sum[x1] - top.sum[x1] - bottom.sum[x0] + top.sum[x0];
    let c = bottom.count[x1] + top.count[x0] - top.count[x1] - bottom.count[x0];
    (s, c)
}

impl ProposalSource for DepthProposals {
    fn name(&self) -> &'static str {
        "depth-contrast"
    }

    fn propose(&mut self, view: &View<'_>) -> Result<Vec<Proposal>> {
        let Some(depth) = view.depth else {
            return Err(DetectError::NoDepth);
        };
        let (w, h) = (depth.width() as usize, depth.height() as usize);
        if (view.rgb.width() as usize, view.rgb.height() as usize) != (w, h) {
            return Err(DetectError::SizeMismatch {
                rgb: (view.rgb.width(), view.rgb.height()),
                depth: (w as u32, h as u32),
            });
        }
        let p = &self.params;
        let w1 = w + 1;
        self.sum.clear();
        self.sum.resize(w1 * (h + 1), 0.0);
        self.count.clear();
        self.count.resize(w1 * (h + 1), 0);
        let d = depth.as_metres();
        for y in 0..h {
            let mut rs = 0.0;
            let mut rc = 0u32;
            for x in 0..w {
                let z = d[y * w + x];
                if z > 0.0 && f64::from(z) >= p.depth_m.0 && f64::from(z) <= p.depth_m.1 {
                    rs += f64::from(z);
                    rc += 1;
                }
                self.sum[(y + 1) * w1 + x + 1] = self.sum[y * w1 + x + 1] + rs;
                self.count[(y + 1) * w1 + x + 1] = self.count[y * w1 + x + 1] + rc;
            }
        }
        let fx = view.intrinsics.fx;
        // The division-free tests' bounds, widened by a relative 1e-9 (far more than the
        // rounding of either form); none where the intrinsics would turn the inequalities.
        let widen = |v: f64, up: bool| v + if up { 1e-9 } else { -1e-9 } * v.abs();
        let (size_lo, size_hi, contrast_at) = if fx > 0.0 && fx.is_finite() {
            (
                widen(p.object_size_m.0 * fx, false),
                widen(p.object_size_m.1 * fx, true),
                widen(1.0 + p.min_contrast, false),
            )
        } else {
            (f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY)
        };
        let mut cands = Best::new(p.top_k);
        for &s in &p.scales_px {
            for &a in &p.aspects {
                let bw = (s * a.sqrt()).round().max(4.0) as usize;
                let bh = (s / a.sqrt()).round().max(4.0) as usize;
                if bw >= w || bh >= h {
                    continue;
                }
                let step = ((s * p.stride).round() as usize).max(2);
                let gx = ((p.ring * bw as f64).round() as usize).max(2);
                let gy = ((p.ring * bh as f64).round() as usize).max(2);
                // Windows may stick out of the image by up to half their size (objects cut
                // by the border); they are clipped.
                let (hx, hy) = (bw as i64 / 2, bh as i64 / 2);
                let (sum, count) = (&self.sum, &self.count);
                let row = |y: usize| Row {
                    sum: &sum[y * w1..(y + 1) * w1],
                    count: &count[y * w1..(y + 1) * w1],
                };
                let mut y = -hy;
                while y + bh as i64 - hy <= h as i64 {
                    let y0 = y.max(0) as usize;
                    let y1 = ((y + bh as i64) as usize).min(h);
                    let (oy0, oy1) = (y0.saturating_sub(gy), (y1 + gy).min(h));
                    let (top, bottom) = (row(y0), row(y1));
                    let (otop, obottom) = (row(oy0), row(oy1));
                    let mut x = -hx;
                    while x + bw as i64 - hx <= w as i64 {
                        let x0 = x.max(0) as usize;
                        let x1 = ((x + bw as i64) as usize).min(w);
                        x += step as i64;
                        if x1 <= x0 + 2 || y1 <= y0 + 2 {
                            continue;
                        }
                        let (cw, ch) = (x1 - x0, y1 - y0);
                        let (si, ci) = rect(top, bottom, x0, x1);
                        // Most windows fail the size or the contrast test: both are first
                        // tried without a division, with a margin that cannot turn a pass
                        // into a failure (the size `s * z_in / fx` in range as the inside's
                        // depth sum in range for its count; the contrast `(z_ring - z_in) /
                        // z_in >= min` as `z_ring * count >= (1 + min) * sum`), and the
                        // windows that pass take the tests as they were.
                        if 2 * ci as usize >= cw * ch {
                            let cf = f64::from(ci);
                            let sized = s * si;
                            if sized < size_lo * cf || sized > size_hi * cf {
                                continue;
                            }
                            let (ox0, ox1) = (x0.saturating_sub(gx), (x1 + gx).min(w));
                            let (so, co) = rect(otop, obottom, ox0, ox1);
                            let (sr, cr) = (so - si, co - ci);
                            // Invalid ring pixels (beyond range, holes) count as far.
                            let ring_px = ((ox1 - ox0) * (oy1 - oy0) - cw * ch) as f64;
                            let far = (ring_px - f64::from(cr)) * p.depth_m.1;
                            if (sr + far) * cf < contrast_at * si * ring_px.max(1.0) {
                                continue;
                            }
                            let z_in = si / cf;
                            let size_m = s * z_in / fx;
                            if size_m >= p.object_size_m.0 && size_m <= p.object_size_m.1 {
                                let z_ring = (sr + far) / ring_px.max(1.0);
                                let contrast = (z_ring - z_in) / z_in;
                                if contrast >= p.min_contrast {
                                    if let Ok(b) =
                                        BBox::new(x0 as f64, y0 as f64, x1 as f64, y1 as f64)
                                    {
                                        cands.offer(Proposal {
                                            bbox: b,
                                            score: contrast,
                                        });
                                    }
                                }
                            }
                        }
                    }
                    y += step as i64;
                }
            }
        }
        Ok(nms_ranked(cands.v, p.nms_iou, p.top_k))
    }
}

/// The best `10 * top_k` windows offered so far, by score and then offer order (what
/// [`nms_top_k`] keeps of them all), without holding the often ~10^5 others: each holds its
/// offer number, the list is cut back to the best when it doubles, and a window no better
/// than the worst kept then is not taken (it comes later, so it loses a tie).
struct Best {
    v: Vec<(usize, Proposal)>,
    keep: usize,
    offered: usize,
    worst: Option<f64>,
}

impl Best {
    fn new(top_k: usize) -> Self {
        Self {
            v: Vec::new(),
            keep: top_k.saturating_mul(10),
            offered: 0,
            worst: None,
        }
    }

    #[inline]
    fn offer(&mut self, p: Proposal) {
        let i = self.offered;
        self.offered += 1;
        if self.worst.is_some_and(|w| p.score <= w) {
            return;
        }
        self.v.push((i, p));
        if self.v.len() >= self.keep.saturating_mul(2).max(1024) {
            self.v.select_nth_unstable_by(self.keep - 1, rank);
            self.v.truncate(self.keep);
            self.worst = self.v.iter().map(|c| c.1.score).reduce(f64::min);
        }
    }
}

/// Higher score first, ties in offer order.
fn rank(a: &(usize, Proposal), b: &(usize, Proposal)) -> std::cmp::Ordering {
    b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0))
}

/// Depth-contrast windows where the view has depth, plain multi-scale windows where it has
/// none: the proposals of `socialteach train` and `socialteach detect` on sessions and image
/// folders alike.
#[derive(Clone, Debug)]
pub struct DepthOrGrid {
    /// For views with depth.
    pub depth: DepthProposals,
    /// For views without.
    pub grid: GridWindows,
}

impl DepthOrGrid {
    /// Both with their default parameters.
    pub fn new() -> Result<Self> {
        Ok(Self {
            depth: DepthProposals::new(DepthProposalParams::default())?,
            grid: GridWindows::default(),
        })
    }
}

impl ProposalSource for DepthOrGrid {
    fn name(&self) -> &'static str {
        "depth-contrast or grid windows"
    }

    fn propose(&mut self, view: &View<'_>) -> Result<Vec<Proposal>> {
        if view.depth.is_some() {
            self.depth.propose(view)
        } else {
            self.grid.propose(view)
        }
    }
}

/// Plain multi-scale windows (for images without depth), all with score 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridWindows {
    /// Window sizes, pixels.
    pub scales_px: Vec<f64>,
    /// Width / height ratios.
    pub aspects: Vec<f64>,
    /// Step between windows, as a fraction of their size.
    pub stride: f64,
}

impl Default for GridWindows {
    fn default() -> Self {
        Self {
            scales_px: (0..6).map(|i| 24.0 * 2f64.powf(i as f64 / 2.0)).collect(),
            aspects: vec![0.5, 1.0, 2.0],
            stride: 0.5,
        }
    }
}

impl ProposalSource for GridWindows {
    fn name(&self) -> &'static str {
        "grid-windows"
    }

    fn propose(&mut self, view: &View<'_>) -> Result<Vec<Proposal>> {
        let (w, h) = (f64::from(view.rgb.width()), f64::from(view.rgb.height()));
        let mut out = Vec::new();
        for &s in &self.scales_px {
            for &a in &self.aspects {
                let (bw, bh) = (s * a.sqrt(), s / a.sqrt());
                let step = (s * self.stride).max(2.0);
                let mut y = 0.0;
                while y + bh <= h {
                    let mut x = 0.0;
                    while x + bw <= w {
                        if let Ok(b) = BBox::new(x, y, x + bw, y + bh) {
                            out.push(Proposal {
                                bbox: b,
                                score: 0.0,
                            });
                        }
                        x += step;
                    }
                    y += step;
                }
            }
        }
        Ok(out)
    }
}

/// Greedy non-maximum suppression by score, stopping at `top_k` boxes. Only the best
/// `10 * top_k` candidates are considered.
pub fn nms_top_k(cands: Vec<Proposal>, iou: f64, top_k: usize) -> Vec<Proposal> {
    nms_ranked(cands.into_iter().enumerate().collect(), iou, top_k)
}

/// [`nms_top_k`] of candidates numbered in the order they came (ties go to the earlier).
fn nms_ranked(mut cands: Vec<(usize, Proposal)>, iou: f64, top_k: usize) -> Vec<Proposal> {
    // By score, ties in input order (what a stable sort gives), but only the best
    // `10 * top_k` of the often ~10^5 windows are sorted.
    let keep = top_k.saturating_mul(10);
    if cands.len() > keep {
        cands.select_nth_unstable_by(keep, rank);
        cands.truncate(keep);
    }
    cands.sort_unstable_by(rank);
    let mut kept: Vec<Proposal> = Vec::with_capacity(top_k);
    for (_, c) in cands {
        if kept.len() >= top_k {
            break;
        }
        if kept.iter().all(|k| k.bbox.iou(&c.bbox) <= iou) {
            kept.push(c);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::{DepthImage, Intrinsics, Rgb8Image};

    #[test]
    fn the_bounded_list_keeps_what_sorting_them_all_keeps() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::SmallRng::seed_from_u64(3);
        for (n, top_k) in [(50, 3), (3_000, 3), (20_000, 40), (20_000, 500)] {
            // Few distinct scores, so that many windows tie and the offer order decides.
            let all: Vec<Proposal> = (0..n)
                .map(|_| {
                    let (x, y) = (rng.random_range(0.0..600.0), rng.random_range(0.0..440.0));
                    let (w, h) = (rng.random_range(4.0..40.0), rng.random_range(4.0..40.0));
                    Proposal {
                        bbox: BBox::new(x, y, x + w, y + h).unwrap(),
                        score: f64::from(rng.random_range(0..25u8)) / 10.0,
                    }
                })
                .collect();
            let mut best = Best::new(top_k);
            for p in &all {
                best.offer(*p);
            }
            assert!(best.v.len() <= (20 * top_k).max(1024), "{n} {top_k}");
            let kept = nms_ranked(best.v, 0.5, top_k);
            assert_eq!(
                kept,
                nms_top_k(all, 0.5, top_k),
                "{n} candidates, top {top_k}"
            );
            assert!(!kept.is_empty());
        }
    }

    /// Every window scored plainly (a division per test, every window kept before the
    /// selection): what the scan's division-free tests and bounded list must give.
    fn plain_proposals(p: &DepthProposalParams, depth: &DepthImage, fx: f64) -> Vec<Proposal> {
        let (w, h) = (depth.width() as usize, depth.height() as usize);
        let d = depth.as_metres();
        // The same integral images as the scan (so the same sums, to the bit).
        let w1 = w + 1;
        let (mut is, mut ic) = (vec![0.0f64; w1 * (h + 1)], vec![0u32; w1 * (h + 1)]);
        for y in 0..h {
            let (mut rs, mut rc) = (0.0, 0u32);
            for x in 0..w {
                let z = d[y * w + x];
                if z > 0.0 && f64::from(z) >= p.depth_m.0 && f64::from(z) <= p.depth_m.1 {
                    rs += f64::from(z);
                    rc += 1;
                }
                is[(y + 1) * w1 + x + 1] = is[y * w1 + x + 1] + rs;
                ic[(y + 1) * w1 + x + 1] = ic[y * w1 + x + 1] + rc;
            }
        }
        let sum = |x0: usize, x1: usize, y0: usize, y1: usize| {
            let (t, b) = (y0 * w1, y1 * w1);
            let s = is[b + x1] - is[t + x1] - is[b + x0] + is[t + x0];
            let c = ic[b + x1] + ic[t + x0] - ic[t + x1] - ic[b + x0];
            (s, c)
        };
        let mut all = Vec::new();
        for &s in &p.scales_px {
            for &a in &p.aspects {
                let bw = (s * a.sqrt()).round().max(4.0) as usize;
                let bh = (s / a.sqrt()).round().max(4.0) as usize;
                if bw >= w || bh >= h {
                    continue;
                }
                let step = ((s * p.stride).round() as usize).max(2) as i64;
                let gx = ((p.ring * bw as f64).round() as usize).max(2);
                let gy = ((p.ring * bh as f64).round() as usize).max(2);
                let (hx, hy) = (bw as i64 / 2, bh as i64 / 2);
                let mut y = -hy;
                while y + bh as i64 - hy <= h as i64 {
                    let (y0, y1) = (y.max(0) as usize, ((y + bh as i64) as usize).min(h));
                    let mut x = -hx;
                    while x + bw as i64 - hx <= w as i64 {
                        let (x0, x1) = (x.max(0) as usize, ((x + bw as i64) as usize).min(w));
                        x += step;
                        if x1 <= x0 + 2 || y1 <= y0 + 2 {
                            continue;
                        }
                        let (si, ci) = sum(x0, x1, y0, y1);
                        if (2 * ci as usize) < (x1 - x0) * (y1 - y0) {
                            continue;
                        }
                        let z_in = si / f64::from(ci);
                        let size_m = s * z_in / fx;
                        if size_m < p.object_size_m.0 || size_m > p.object_size_m.1 {
                            continue;
                        }
                        let (ox0, ox1) = (x0.saturating_sub(gx), (x1 + gx).min(w));
                        let (oy0, oy1) = (y0.saturating_sub(gy), (y1 + gy).min(h));
                        let (so, co) = sum(ox0, ox1, oy0, oy1);
                        let ring_px = ((ox1 - ox0) * (oy1 - oy0) - (x1 - x0) * (y1 - y0)) as f64;
                        let far = (ring_px - f64::from(co - ci)) * p.depth_m.1;
                        let z_ring = (so - si + far) / ring_px.max(1.0);
                        let contrast = (z_ring - z_in) / z_in;
                        if contrast >= p.min_contrast {
                            let b = BBox::new(x0 as f64, y0 as f64, x1 as f64, y1 as f64);
                            all.push(Proposal {
                                bbox: b.unwrap(),
                                score: contrast,
                            });
                        }
                    }
                    y += step;
                }
            }
        }
        nms_top_k(all, p.nms_iou, p.top_k)
    }

    #[test]
    fn the_scan_keeps_what_scoring_every_window_plainly_keeps() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::SmallRng::seed_from_u64(11);
        // A smaller image and fewer scales than the defaults (the plain sums cost a window's
        // area each), with boxes near and far, holes and depth beyond range, and windows at
        // the size and contrast bounds.
        let (w, h) = (96u32, 72u32);
        let k = Intrinsics {
            width: w,
            height: h,
            fx: 92.0,
            fy: 92.0,
            cx: 48.0,
            cy: 36.0,
        };
        let params = DepthProposalParams {
            scales_px: (0..8).map(|i| 6.0 * 2f64.powf(i as f64 / 3.0)).collect(),
            // Every window that passes is kept (no suppression, no cut): a window lost or
            // gained at a bound shows.
            nms_iou: 1.0,
            top_k: 100_000,
            ..DepthProposalParams::default()
        };
        let mut props = DepthProposals::new(params.clone()).unwrap();
        for round in 0..3 {
            let mut d = vec![rng.random_range(1.5f32..3.5); (w * h) as usize];
            for b in 0..rng.random_range(2..8) {
                let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
                let (bw, bh) = (rng.random_range(3..36), rng.random_range(3..30));
                let z = match rng.random_range(0..4) {
                    _ if b == 0 => rng.random_range(0.3f32..1.2),
                    0 => 0.0,
                    1 => 5.0,
                    _ => rng.random_range(0.3f32..2.5),
                };
                for y in y0..(y0 + bh).min(h) {
                    for x in x0..(x0 + bw).min(w) {
                        d[(y * w + x) as usize] = z;
                    }
                }
            }
            for v in d.iter_mut().filter(|v| **v > 0.0) {
                *v += rng.random_range(-0.004f32..0.004);
            }
            let depth = DepthImage::from_metres(w, h, d).unwrap();
            let rgb = Rgb8Image::new(w, h);
            let view = View {
                rgb: &rgb,
                depth: Some(&depth),
                intrinsics: &k,
            };
            let got = props.propose(&view).unwrap();
            let want = plain_proposals(&params, &depth, k.fx);
            assert!(
                want.len() > 100,
                "round {round}: {} proposals to compare",
                want.len()
            );
            assert_eq!(got, want, "round {round}");
        }
    }

    #[test]
    fn a_near_square_in_front_of_a_wall_is_the_top_proposal() {
        let k = Intrinsics::default();
        let (w, h) = (k.width, k.height);
        let mut d = vec![2.0f32; (w * h) as usize];
        // A 60 x 40 px box at 0.6 m: 5.8 x 3.9 cm... make it 100 x 80 px (~10 x 8 cm).
        for y in 200..280 {
            for x in 300..400 {
                d[(y * w + x) as usize] = 0.6;
            }
        }
        let depth = DepthImage::from_metres(w, h, d).unwrap();
        let rgb = Rgb8Image::new(w, h);
        let view = View {
            rgb: &rgb,
            depth: Some(&depth),
            intrinsics: &k,
        };
        let mut p = DepthProposals::new(DepthProposalParams::default()).unwrap();
        let props = p.propose(&view).unwrap();
        assert!(!props.is_empty());
        let truth = BBox::new(300.0, 200.0, 400.0, 280.0).unwrap();
        let best = props.iter().map(|p| p.bbox.iou(&truth)).fold(0.0, f64::max);
        assert!(best > 0.7, "best IoU {best}");
        assert!(props[0].bbox.iou(&truth) > 0.5, "{:?}", props[0]);
        // Flat wall only: nothing.
        let flat = DepthImage::from_metres(w, h, vec![2.0; (w * h) as usize]).unwrap();
        let view = View {
            depth: Some(&flat),
            ..view
        };
        assert!(p.propose(&view).unwrap().is_empty());
    }

    #[test]
    fn nms_keeps_the_best_of_overlapping_boxes() {
        let b = |x: f64, s: f64| Proposal {
            bbox: BBox::new(x, 0.0, x + 10.0, 10.0).unwrap(),
            score: s,
        };
        let kept = nms_top_k(vec![b(0.0, 0.5), b(1.0, 0.9), b(50.0, 0.1)], 0.5, 10);
        assert_eq!(kept.len(), 2);
        assert_eq!(kept[0].score, 0.9);
        assert_eq!(nms_top_k(vec![b(0.0, 0.5), b(50.0, 0.1)], 0.5, 1).len(), 1);
    }

    #[test]
    fn nms_orders_like_a_stable_sort_of_every_candidate() {
        // Many windows with tied scores: the partial selection must keep the same boxes, in
        // the same order, as sorting them all stably.
        let cands: Vec<Proposal> = (0..5000)
            .map(|i| {
                let x = f64::from((i * 37) % 600);
                let y = f64::from((i * 11) % 400);
                Proposal {
                    bbox: BBox::new(x, y, x + 20.0 + f64::from(i % 7), y + 30.0).unwrap(),
                    score: f64::from((i * 7919) % 97) / 97.0,
                }
            })
            .collect();
        let mut all = cands.clone();
        all.sort_by(|a, b| b.score.total_cmp(&a.score));
        all.truncate(10 * 40);
        let mut want: Vec<Proposal> = Vec::new();
        for c in all {
            if want.len() < 40 && want.iter().all(|k| k.bbox.iou(&c.bbox) <= 0.5) {
                want.push(c);
            }
        }
        let got = nms_top_k(cands, 0.5, 40);
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!((g.bbox, g.score), (w.bbox, w.score));
        }
    }
}
