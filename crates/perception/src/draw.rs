//! Skeletons drawn on their image, for looking at what perception found.

/// Keypoints above confidence 0.3 and the limbs between them: the person's right side red,
/// left side blue, the middle green.
pub fn draw_people(
    rgb: &socialteach_types::Rgb8Image,
    people: &[socialteach_types::Skeleton],
) -> image::RgbImage {
    use socialteach_types::skeleton::BODY_25_NAMES;
    let (w, h) = (rgb.width(), rgb.height());
    let mut img =
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb(rgb.get(x, y).unwrap_or([0, 0, 0])));
    let colour = |i: usize| -> [u8; 3] {
        let name = BODY_25_NAMES[i];
        if name.starts_with('R') {
            [230, 40, 40]
        } else if name.starts_with('L') {
            [40, 90, 230]
        } else {
            [40, 200, 60]
        }
    };
    let dot = |img: &mut image::RgbImage, x: f32, y: f32, r: i32, c: [u8; 3]| {
        for dy in -r..=r {
            for dx in -r..=r {
                let (px, py) = (x as i32 + dx, y as i32 + dy);
                if px >= 0
                    && py >= 0
                    && (px as u32) < w
                    && (py as u32) < h
                    && dx * dx + dy * dy <= r * r
                {
                    img.put_pixel(px as u32, py as u32, image::Rgb(c));
                }
            }
        }
    };
    for s in people {
        for (a, b) in socialteach_types::skeleton::BODY_25_LIMBS {
            let (ka, kb) = (s.body[a], s.body[b]);
            if ka.c < 0.3 || kb.c < 0.3 {
                continue;
            }
            let steps = ((kb.x - ka.x).hypot(kb.y - ka.y) as usize).max(1);
            for k in 0..=steps {
                let t = k as f32 / steps as f32;
                dot(
                    &mut img,
                    ka.x + t * (kb.x - ka.x),
                    ka.y + t * (kb.y - ka.y),
                    1,
                    colour(b),
                );
            }
        }
        for (i, k) in s.body.iter().enumerate() {
            if k.c >= 0.3 {
                dot(&mut img, k.x, k.y, 4, colour(i));
            }
        }
        // Face-70: yellow, the eye contours and pupils (the gaze features) cyan.
        for (i, k) in s.face.iter().flat_map(|f| f.iter().enumerate()) {
            if k.c >= 0.3 {
                let gaze = (36..48).contains(&i) || i >= 68;
                let c = if gaze { [0, 220, 255] } else { [255, 220, 0] };
                dot(&mut img, k.x, k.y, if i >= 68 { 2 } else { 1 }, c);
            }
        }
    }
    img
}
