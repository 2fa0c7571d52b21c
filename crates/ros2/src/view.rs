//! The annotated view: the colour image with what the robot perceives and decides drawn on it
//! (every skeleton, the teacher's box, the collected box, the detections), as a JPEG.

use socialteach_types::{BBox, Rgb8Image, Skeleton};

/// What is drawn on one frame.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// The people.
    pub skeletons: Vec<Skeleton>,
    /// Index of the teacher in `skeletons`.
    pub teacher: Option<usize>,
    /// The box collected on this frame.
    pub collected: Option<BBox>,
    /// The detections' boxes.
    pub detections: Vec<BBox>,
}

/// Teacher yellow, collected box green, detections orange, other people's keypoints cyan.
const TEACHER: [u8; 3] = [250, 220, 30];
const COLLECTED: [u8; 3] = [40, 220, 60];
const DETECTION: [u8; 3] = [250, 120, 20];
const PERSON: [u8; 3] = [40, 200, 230];
const MIN_CONFIDENCE: f32 = 0.3;

fn rect(img: &mut image::RgbImage, b: &BBox, width: i64, c: [u8; 3]) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    if !(b.x0.is_finite() && b.y0.is_finite() && b.x1.is_finite() && b.y1.is_finite()) {
        return;
    }
    let (x0, y0, x1, y1) = (
        (b.x0.round() as i64).clamp(0, w - 1),
        (b.y0.round() as i64).clamp(0, h - 1),
        (b.x1.round() as i64).clamp(0, w - 1),
        (b.y1.round() as i64).clamp(0, h - 1),
    );
    let mut put = |x: i64, y: i64| {
        if (0..w).contains(&x) && (0..h).contains(&y) {
            img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for k in 0..width {
        for x in x0..=x1 {
            put(x, y0 + k);
            put(x, y1 - k);
        }
        for y in y0..=y1 {
            put(x0 + k, y);
            put(x1 - k, y);
        }
    }
}

fn dot(img: &mut image::RgbImage, x: f32, y: f32, r: i64, c: [u8; 3]) {
    if !(x.is_finite() && y.is_finite()) {
        return;
    }
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            let (px, py) = (cx + dx, cy + dy);
            if dx * dx + dy * dy <= r * r && (0..w).contains(&px) && (0..h).contains(&py) {
                img.put_pixel(px as u32, py as u32, image::Rgb(c));
            }
        }
    }
}

/// The box around a skeleton's seen body keypoints.
pub fn body_box(s: &Skeleton) -> Option<BBox> {
    let seen: Vec<_> = s.body.iter().filter(|k| k.c >= MIN_CONFIDENCE).collect();
    if seen.is_empty() {
        return None;
    }
    let f = |g: fn(&&socialteach_types::Keypoint) -> f32, max: bool| {
        seen.iter()
            .map(g)
            .fold(if max { f32::MIN } else { f32::MAX }, |a, b| {
                if max {
                    a.max(b)
                } else {
                    a.min(b)
                }
            })
    };
    Some(BBox {
        x0: f64::from(f(|k| k.x, false)),
        y0: f64::from(f(|k| k.y, false)),
        x1: f64::from(f(|k| k.x, true)),
        y1: f64::from(f(|k| k.y, true)),
    })
}

/// `rgb` with `overlay` drawn on it.
pub fn draw(rgb: &Rgb8Image, overlay: &Overlay) -> image::RgbImage {
    let mut img = image::RgbImage::from_raw(rgb.width(), rgb.height(), rgb.as_raw().to_vec())
        .unwrap_or_else(|| image::RgbImage::new(rgb.width(), rgb.height()));
    for (i, s) in overlay.skeletons.iter().enumerate() {
        let teacher = overlay.teacher == Some(i);
        let c = if teacher { TEACHER } else { PERSON };
        for k in s.body.iter().filter(|k| k.c >= MIN_CONFIDENCE) {
            dot(&mut img, k.x, k.y, 3, c);
        }
        if teacher {
            if let Some(b) = body_box(s) {
                rect(&mut img, &b, 3, TEACHER);
            }
        }
    }
    for b in &overlay.detections {
        rect(&mut img, b, 3, DETECTION);
    }
    if let Some(b) = &overlay.collected {
        rect(&mut img, b, 3, COLLECTED);
    }
    img
}

/// `img` as a JPEG of quality 80.
pub fn jpeg(img: &image::RgbImage) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 80)
        .encode_image(img)
        .map_err(|e| e.to_string())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_boxes_are_drawn_where_they_are_and_the_jpeg_decodes() {
        let rgb = Rgb8Image::new(64, 48);
        let o = Overlay {
            collected: Some(BBox {
                x0: 10.0,
                y0: 10.0,
                x1: 30.0,
                y1: 20.0,
            }),
            detections: vec![BBox {
                x0: 40.0,
                y0: 5.0,
                x1: 60.0,
                y1: 40.0,
            }],
            ..Overlay::default()
        };
        let img = draw(&rgb, &o);
        assert_eq!(img.get_pixel(20, 10).0, COLLECTED);
        assert_eq!(img.get_pixel(40, 20).0, DETECTION);
        assert_eq!(img.get_pixel(20, 15).0, [0, 0, 0]);
        let j = jpeg(&img).unwrap();
        let back = image::load_from_memory(&j).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (64, 48));
    }
}
