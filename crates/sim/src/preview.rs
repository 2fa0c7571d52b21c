//! Picture sheets of simulated sessions: RGB with skeletons and the ground-truth box over the
//! colour-mapped depth, for a few frames.

use socialteach_formats::session::Session;
use socialteach_types::{Rgb8Image, Skeleton};

use crate::{Result, SimError};

fn put(img: &mut Rgb8Image, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 {
        img.put(x as u32, y as u32, c);
    }
}

fn line(img: &mut Rgb8Image, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: [u8; 3]) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let (mut x, mut y, mut err) = (x0, y0, dx + dy);
    for _ in 0..4096 {
        put(img, x, y, c);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

fn rect(img: &mut Rgb8Image, x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3]) {
    for off in 0..2 {
        line(img, (x0 - off, y0 - off), (x1 + off, y0 - off), c);
        line(img, (x1 + off, y0 - off), (x1 + off, y1 + off), c);
        line(img, (x1 + off, y1 + off), (x0 - off, y1 + off), c);
        line(img, (x0 - off, y1 + off), (x0 - off, y0 - off), c);
    }
}

/// Blue (near) to red (far) over 0.3-5 m; black where depth is missing.
fn colour_map(z: f32) -> [u8; 3] {
    if z <= 0.0 {
        return [0, 0, 0];
    }
    let t = ((z - 0.3) / 4.7).clamp(0.0, 1.0);
    let seg = |a: f32, b: f32| ((t - a) / (b - a)).clamp(0.0, 1.0);
    let r = seg(0.4, 0.75);
    let g = if t < 0.5 {
        seg(0.1, 0.4)
    } else {
        1.0 - seg(0.75, 1.0)
    };
    let b = 1.0 - seg(0.35, 0.6);
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

fn draw_skeleton(img: &mut Rgb8Image, s: &Skeleton, scale: f64, ox: i64, oy: i64, c: [u8; 3]) {
    let at = |k: socialteach_types::Keypoint| {
        (
            ox + (f64::from(k.x) * scale) as i64,
            oy + (f64::from(k.y) * scale) as i64,
        )
    };
    for (a, b) in socialteach_types::skeleton::BODY_25_LIMBS {
        let (ka, kb) = (s.body[a], s.body[b]);
        if ka.c > 0.0 && kb.c > 0.0 {
            line(img, at(ka), at(kb), c);
        }
    }
    if let Some(face) = &s.face {
        for k in face.iter().filter(|k| k.c > 0.0) {
            let (x, y) = at(*k);
            put(img, x, y, [255, 255, 255]);
        }
    }
}

/// A sheet of `frames` (indices into the session): top row RGB with skeletons (teacher green,
/// others yellow) and the ground-truth box (red), bottom row depth. Tiles are half size.
pub fn sheet(session: &Session, frames: &[usize]) -> Result<Rgb8Image> {
    let k = session.manifest.intrinsics;
    let (tw, th) = (k.width / 2, k.height / 2);
    let mut out = Rgb8Image::new(tw * frames.len().max(1) as u32, th * 2);
    for (col, &f) in frames.iter().enumerate() {
        let frame = session.read_frame(f)?;
        let skeletons = session.read_skeletons(f)?;
        let truth: Option<serde_json::Value> = match &session.manifest.frames[f].truth {
            Some(rel) => {
                let path = session.path(rel);
                let text = std::fs::read_to_string(&path)
                    .map_err(|source| SimError::Read { path, source })?;
                serde_json::from_str(&text).ok()
            }
            None => None,
        };
        let ox = col as u32 * tw;
        for y in 0..th {
            for x in 0..tw {
                if let Some(c) = frame.rgb.get(2 * x, 2 * y) {
                    out.put(ox + x, y, c);
                }
                if let Some(z) = frame.depth.get_m(2 * x, 2 * y) {
                    out.put(ox + x, th + y, colour_map(z));
                }
            }
        }
        let teacher = truth
            .as_ref()
            .and_then(|t| t["teacher_skeleton_index"].as_u64());
        for (i, s) in skeletons.iter().enumerate() {
            let c = if teacher == Some(i as u64) {
                [40, 230, 60]
            } else {
                [250, 220, 40]
            };
            draw_skeleton(&mut out, s, 0.5, i64::from(ox), 0, c);
        }
        if let Some(b) = truth
            .as_ref()
            .and_then(|t| t["object_box_xywh"].as_array().cloned())
        {
            let v: Vec<f64> = b.iter().filter_map(serde_json::Value::as_f64).collect();
            if let [x, y, w, h] = v[..] {
                let (x0, y0) = (i64::from(ox) + (x / 2.0) as i64, (y / 2.0) as i64);
                let (x1, y1) = (x0 + (w / 2.0) as i64, y0 + (h / 2.0) as i64);
                rect(&mut out, x0, y0, x1, y1, [240, 30, 30]);
                rect(
                    &mut out,
                    x0,
                    y0 + i64::from(th),
                    x1,
                    y1 + i64::from(th),
                    [255, 255, 255],
                );
            }
        }
    }
    Ok(out)
}
