//! `socialteach perceive`: OpenPose-layout skeletons from real images (MediaPipe BlazePose,
//! detector, face mesh and iris, converted to ONNX, run by tract): BODY_25 and face-70 for
//! every person the detector finds.

use std::path::PathBuf;

use clap::Args;

use crate::Failure;

#[derive(Args)]
pub struct PerceiveArgs {
    /// A folder of PNG / JPEG images.
    #[arg(long)]
    images: PathBuf,
    /// Folder for the OpenPose JSON files (`NAME_keypoints.json`, BODY_25 and face-70, one per
    /// image).
    #[arg(long)]
    out: PathBuf,
    /// Also draw the keypoints on each image into DIR (PNG).
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
    /// People whose body (or face) model is less sure than this are left out (or their face).
    #[arg(long, default_value_t = 0.5)]
    min_presence: f32,
    /// Folder with the converted models (default: $SOCIALTEACH_MODELS or models/perception).
    #[arg(long)]
    models: Option<PathBuf>,
}

#[cfg(not(feature = "perception"))]
pub fn run(_a: PerceiveArgs) -> Result<(), Failure> {
    Err(Failure::other(
        "this build has no perception runtime: build with `cargo build --release -p socialteach --features perception`".into(),
    ))
}

#[cfg(feature = "perception")]
pub fn run(a: PerceiveArgs) -> Result<(), Failure> {
    use socialteach_perception::blazepose::to_body25;
    use socialteach_perception::face::{face_region, FaceModel};
    use socialteach_perception::persons::PersonDetector;
    use socialteach_perception::pose::PoseModel;

    let models = a
        .models
        .clone()
        .unwrap_or_else(socialteach_perception::models_dir);
    let model = PoseModel::load(&models.join("pose_landmark_full.onnx"))
        .map_err(|e| Failure::bad_input(e.to_string()))?;
    let faces = FaceModel::load(&models).map_err(|e| Failure::bad_input(e.to_string()))?;
    let detector = PersonDetector::load(&models.join("pose_detection.onnx"))
        .map_err(|e| Failure::bad_input(e.to_string()))?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(&a.images)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", a.images.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| matches!(x.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Failure::bad_input(format!(
            "{}: no PNG or JPEG images",
            a.images.display()
        )));
    }
    for dir in std::iter::once(&a.out).chain(a.draw.as_ref()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::other(format!("{}: {e}", dir.display())))?;
    }
    let mut people = 0usize;
    let mut ms = Vec::new();
    let mut face_ms = Vec::new();
    let mut detect_ms = Vec::new();
    let mut rows = Vec::new();
    for path in &files {
        let rgb = socialteach_formats::images::read_rgb(path, None)
            .map_err(|e| Failure::bad_input(e.to_string()))?;
        let t = std::time::Instant::now();
        let detected = detector
            .run(&rgb)
            .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
        detect_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let mut found = Vec::new();
        let mut presences = Vec::new();
        for person in &detected {
            let t = std::time::Instant::now();
            let pose = model
                .run_region(&rgb, &person.region)
                .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            if pose.presence < a.min_presence {
                presences
                    .push(serde_json::json!({"detector": person.score, "pose": pose.presence}));
                continue;
            }
            let mut s = to_body25(&pose.landmarks);
            // Face-70 (eye contours and pupils for the gaze features) where the face is seen.
            let mut face_presence = None;
            if let Some(region) = face_region(&pose.landmarks, 0.5) {
                let t = std::time::Instant::now();
                let face = faces
                    .run(&rgb, &region)
                    .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
                face_ms.push(t.elapsed().as_secs_f64() * 1e3);
                face_presence = Some(face.presence);
                if face.presence >= a.min_presence {
                    s.face = Some(face.keypoints);
                }
            }
            presences.push(serde_json::json!({
                "detector": person.score,
                "pose": pose.presence,
                "face": face_presence,
            }));
            found.push(s);
        }
        people += found.len();
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
        let json = a.out.join(format!("{stem}_keypoints.json"));
        socialteach_formats::openpose::write_file(&json, &found)
            .map_err(|e| Failure::other(e.to_string()))?;
        if let Some(dir) = &a.draw {
            let img = draw(&rgb, &found);
            let png = dir.join(format!("{stem}.png"));
            img.save(&png)
                .map_err(|e| Failure::other(format!("{}: {e}", png.display())))?;
        }
        rows.push(serde_json::json!({
            "image": path.display().to_string(),
            "people": found.len(),
            "detections": presences,
        }));
    }
    for v in [&mut ms, &mut face_ms, &mut detect_ms] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "{}",
        serde_json::json!({
            "images": files.len(),
            "people": people,
            "detector_ms_median": detect_ms.get(detect_ms.len() / 2),
            "pose_ms_median": ms.get(ms.len() / 2),
            "face_ms_median": face_ms.get(face_ms.len() / 2),
            "out": a.out.display().to_string(),
            "per_image": rows,
        })
    );
    Ok(())
}

/// Keypoints above confidence 0.3 and the limbs between them: the person's right side red,
/// left side blue, the middle green.
#[cfg(feature = "perception")]
fn draw(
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
