//! Pictures of frames: a frame with its boxes drawn, thumbnails and their strips, PNG output
//! (`socialteach annotate`'s drawings, the demo's strips).

use std::path::Path;

use image::{imageops, Rgb, RgbImage};
use socialteach_formats::coco::CocoGroundTruth;
use socialteach_types::{BBox, Mask, Rgb8Image};

use crate::{ExperimentError, Result};

fn draw_box(img: &mut RgbImage, b: &BBox, c: [u8; 3], thick: u32) {
    let (w, h) = img.dimensions();
    let x0 = (b.x0.max(0.0) as u32).min(w - 1);
    let y0 = (b.y0.max(0.0) as u32).min(h - 1);
    let x1 = (b.x1.max(0.0) as u32).min(w - 1);
    let y1 = (b.y1.max(0.0) as u32).min(h - 1);
    for t in 0..thick {
        for x in x0..=x1 {
            for y in [y0.saturating_add(t).min(h - 1), y1.saturating_sub(t)] {
                img.put_pixel(x, y, Rgb(c));
            }
        }
        for y in y0..=y1 {
            for x in [x0.saturating_add(t).min(w - 1), x1.saturating_sub(t)] {
                img.put_pixel(x, y, Rgb(c));
            }
        }
    }
}

/// One frame drawn for inspection: the ground-truth boxes green, `mask` tinted red, `bbox` red.
pub fn annotated_frame(
    rgb: &Rgb8Image,
    gt: &[BBox],
    bbox: Option<&BBox>,
    mask: Option<&Mask>,
) -> RgbImage {
    let (w, h) = (rgb.width(), rgb.height());
    let mut img = RgbImage::from_fn(w, h, |x, y| Rgb(rgb.get(x, y).unwrap_or([0, 0, 0])));
    if let Some(m) = mask {
        for y in 0..h.min(m.height()) {
            for x in 0..w.min(m.width()) {
                if m.get(x, y) {
                    let p = img.get_pixel_mut(x, y);
                    p.0 = [
                        ((u16::from(p.0[0]) + 255) / 2) as u8,
                        p.0[1] / 2,
                        p.0[2] / 2,
                    ];
                }
            }
        }
    }
    for g in gt {
        draw_box(&mut img, g, [0, 200, 0], 2);
    }
    if let Some(b) = bbox {
        draw_box(&mut img, b, [230, 0, 0], 2);
    }
    img
}

/// Size of the thumbnails in the strips.
pub const THUMB: (u32, u32) = (213, 160);

/// A collected frame, small, for the strips: its thumbnail, the scale from the frame to it,
/// and the box the robot collected.
#[derive(Clone, Debug)]
pub struct Thumb {
    /// The frame's id.
    pub frame_id: u64,
    /// The frame, [`THUMB`] in size.
    pub image: RgbImage,
    /// Thumbnail pixels per frame pixel, across and down.
    pub scale: (f64, f64),
    /// The collected box, in the frame's pixels.
    pub annotation: BBox,
}

impl Thumb {
    /// The thumbnail of frame `frame_id` (`rgb`) with its collected box.
    pub fn of(rgb: &Rgb8Image, frame_id: u64, annotation: BBox) -> Option<Self> {
        let (w, h) = (rgb.width(), rgb.height());
        let img = RgbImage::from_raw(w, h, rgb.as_raw().to_vec())?;
        let image = imageops::resize(&img, THUMB.0, THUMB.1, imageops::FilterType::Triangle);
        Some(Self {
            frame_id,
            image,
            scale: (
                f64::from(THUMB.0) / f64::from(w),
                f64::from(THUMB.1) / f64::from(h),
            ),
            annotation,
        })
    }
}

fn scaled(b: &BBox, (sx, sy): (f64, f64)) -> Option<BBox> {
    BBox::new(b.x0 * sx, b.y0 * sy, b.x1 * sx, b.y1 * sy).ok()
}

/// A strip of up to `n` of `thumbs`, evenly spaced: the ground truth (`gt`, by frame id)
/// green, the collected box red.
pub fn strip(out: &Path, thumbs: &[Thumb], gt: &CocoGroundTruth, n: usize) -> Result<()> {
    let picks: Vec<&Thumb> = if thumbs.len() <= n {
        thumbs.iter().collect()
    } else {
        (0..n).map(|i| &thumbs[i * thumbs.len() / n]).collect()
    };
    let (tw, th) = THUMB;
    let mut sheet = RgbImage::from_pixel(tw * n as u32, th, Rgb([255, 255, 255]));
    for (k, t) in picks.iter().enumerate() {
        let mut img = t.image.clone();
        for a in gt.annotations.iter().filter(|a| a.image_id == t.frame_id) {
            if let Ok(g) = BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3]) {
                if let Some(g) = scaled(&g, t.scale) {
                    draw_box(&mut img, &g, [0, 200, 0], 1);
                }
            }
        }
        if let Some(b) = scaled(&t.annotation, t.scale) {
            draw_box(&mut img, &b, [230, 0, 0], 1);
        }
        imageops::overlay(&mut sheet, &img, i64::from(k as u32 * tw), 0);
    }
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(sheet, out)
}

/// An image of the report written as PNG through the formats crate (atomically).
pub fn save_png(img: RgbImage, path: &Path) -> Result<()> {
    let (w, h) = img.dimensions();
    let rgb = socialteach_types::Rgb8Image::from_raw(w, h, img.into_raw())?;
    socialteach_formats::images::write_rgb_png(path, &rgb)?;
    Ok(())
}
