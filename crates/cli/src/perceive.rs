//! `socialteach perceive`: OpenPose-layout skeletons from real images (MediaPipe BlazePose,
//! detector, face mesh and iris, converted to ONNX, run by tract): BODY_25 and face-70 for
//! every person the detector finds.

use std::path::PathBuf;

use clap::Args;

use crate::Failure;

#[derive(Args)]
pub struct PerceiveArgs {
    /// A folder of PNG / JPEG images.
    #[arg(long, required_unless_present = "session", conflicts_with = "session")]
    images: Option<PathBuf>,
    /// A recorded session (`socialteach record`, or any session folder): its frames' skeletons
    /// and face embeddings are perceived and a copy of the session with them is written to
    /// `--out`, ready for `social` and the teaching loop.
    #[arg(long)]
    session: Option<PathBuf>,
    /// With `--images`: folder for the OpenPose JSON files (`NAME_keypoints.json`, BODY_25 and
    /// face-70, one per image) and the face embeddings (`NAME_faces.json`, 128-D per person,
    /// in the same order). With `--session`: the new session folder.
    #[arg(long)]
    out: PathBuf,
    /// Also draw the keypoints on each image into DIR (PNG).
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
    /// People whose body (or face) model is less sure than this are left out (or their face).
    #[arg(long, default_value_t = 0.5)]
    min_presence: f32,
    /// Also run the person detector on a TILES x TILES grid of overlapping squares, for groups
    /// whose faces are small in the whole image (1: the whole image only; each square costs a
    /// detector run, ~35 ms).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    tiles: u32,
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

/// The models and the per-stage timings.
#[cfg(feature = "perception")]
pub(crate) struct Perceiver {
    detector: socialteach_perception::persons::PersonDetector,
    pose: socialteach_perception::pose::PoseModel,
    faces: socialteach_perception::face::FaceModel,
    embedder: socialteach_perception::embed::FaceEmbedder,
    min_presence: f32,
    tiles: u32,
    detect_ms: Vec<f64>,
    pose_ms: Vec<f64>,
    face_ms: Vec<f64>,
    embed_ms: Vec<f64>,
}

#[cfg(feature = "perception")]
impl Perceiver {
    fn load(a: &PerceiveArgs) -> Result<Self, Failure> {
        Self::with(a.models.clone(), a.min_presence, a.tiles)
    }

    /// The models from `models` (default: `socialteach_perception::models_dir`).
    pub(crate) fn with(
        models: Option<PathBuf>,
        min_presence: f32,
        tiles: u32,
    ) -> Result<Self, Failure> {
        let models = models.unwrap_or_else(socialteach_perception::models_dir);
        let bad = |e: socialteach_perception::PerceptionError| Failure::bad_input(e.to_string());
        Ok(Self {
            pose: socialteach_perception::pose::PoseModel::load(
                &models.join("pose_landmark_full.onnx"),
            )
            .map_err(bad)?,
            faces: socialteach_perception::face::FaceModel::load(&models).map_err(bad)?,
            embedder: socialteach_perception::embed::FaceEmbedder::load(&models).map_err(bad)?,
            detector: socialteach_perception::persons::PersonDetector::load(
                &models.join("pose_detection.onnx"),
            )
            .map_err(bad)?,
            min_presence,
            tiles,
            detect_ms: Vec::new(),
            pose_ms: Vec::new(),
            face_ms: Vec::new(),
            embed_ms: Vec::new(),
        })
    }

    /// Every person in `rgb` (BODY_25, with face-70 where the face is seen), their face
    /// embeddings (128-D, `None` without a face) and what each model said of them; the people
    /// in parallel, a thread each. `what` names the image in errors.
    #[allow(clippy::type_complexity)]
    fn people(
        &mut self,
        rgb: &socialteach_types::Rgb8Image,
        what: &str,
    ) -> Result<
        (
            Vec<socialteach_types::Skeleton>,
            Vec<Option<Vec<f32>>>,
            Vec<serde_json::Value>,
        ),
        Failure,
    > {
        use socialteach_perception::blazepose::to_body25;
        use socialteach_perception::face::face_region;
        type One = (
            Option<(socialteach_types::Skeleton, Option<Vec<f32>>)>,
            serde_json::Value,
            f64,
            Option<f64>,
            Option<f64>,
        );
        let bad =
            |e: socialteach_perception::PerceptionError| Failure::bad_input(format!("{what}: {e}"));
        let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        let detected = self.detector.run_tiled(rgb, self.tiles).map_err(bad)?;
        self.detect_ms.push(ms(t));
        let (pose_model, faces, embedder) = (&self.pose, &self.faces, &self.embedder);
        let min_presence = self.min_presence;
        let one = |person: &socialteach_perception::persons::Person| -> Result<One, Failure> {
            let t = std::time::Instant::now();
            let pose = pose_model.run_region(rgb, &person.region).map_err(bad)?;
            let pose_ms = ms(t);
            if pose.presence < min_presence {
                let said = serde_json::json!({"detector": person.score, "pose": pose.presence});
                return Ok((None, said, pose_ms, None, None));
            }
            let mut s = to_body25(&pose.landmarks);
            // Face-70 (eye contours and pupils for the gaze features) where the face is seen.
            let (mut face_presence, mut face_ms, mut embed_ms, mut embedding) =
                (None, None, None, None);
            if let Some(region) = face_region(&pose.landmarks, 0.5) {
                let t = std::time::Instant::now();
                let face = faces.run(rgb, &region).map_err(bad)?;
                face_ms = Some(ms(t));
                face_presence = Some(face.presence);
                if face.presence >= min_presence {
                    let t = std::time::Instant::now();
                    embedding = Some(embedder.embed(rgb, &face.keypoints[..]).map_err(bad)?);
                    embed_ms = Some(ms(t));
                    s.face = Some(face.keypoints);
                }
            }
            let said = serde_json::json!({
                "detector": person.score,
                "pose": pose.presence,
                "face": face_presence,
            });
            Ok((Some((s, embedding)), said, pose_ms, face_ms, embed_ms))
        };
        let results: Vec<Result<One, Failure>> = std::thread::scope(|scope| {
            let handles: Vec<_> = detected
                .iter()
                .map(|person| scope.spawn(move || one(person)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(Failure::other(format!(
                            "{what}: a perception thread failed"
                        )))
                    })
                })
                .collect()
        });
        let (mut found, mut embeddings, mut said) = (Vec::new(), Vec::new(), Vec::new());
        for r in results {
            let (s, v, pose_ms, face_ms, embed_ms) = r?;
            self.pose_ms.push(pose_ms);
            self.face_ms.extend(face_ms);
            self.embed_ms.extend(embed_ms);
            if let Some((s, e)) = s {
                found.push(s);
                embeddings.push(e);
            }
            said.push(v);
        }
        Ok((found, embeddings, said))
    }

    /// Median milliseconds per stage.
    fn timings(&mut self) -> serde_json::Value {
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        serde_json::json!({
            "detector_ms_median": median(&mut self.detect_ms),
            "pose_ms_median": median(&mut self.pose_ms),
            "face_ms_median": median(&mut self.face_ms),
            "embed_ms_median": median(&mut self.embed_ms),
        })
    }
}

#[cfg(feature = "perception")]
pub fn run(a: PerceiveArgs) -> Result<(), Failure> {
    let mut p = Perceiver::load(&a)?;
    if let Some(dir) = &a.draw {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::other(format!("{}: {e}", dir.display())))?;
    }
    let mut summary = match (&a.images, &a.session) {
        (Some(images), _) => on_images(&a, images, &mut p)?,
        (None, Some(session)) => on_session(&a, session, &mut p)?,
        (None, None) => return Err(Failure::bad_input("give --images or --session".into())),
    };
    if let (Some(m), serde_json::Value::Object(t)) = (summary.as_object_mut(), p.timings()) {
        m.extend(t);
    }
    println!("{summary}");
    Ok(())
}

#[cfg(feature = "perception")]
fn draw_into(
    dir: Option<&PathBuf>,
    stem: &str,
    rgb: &socialteach_types::Rgb8Image,
    people: &[socialteach_types::Skeleton],
) -> Result<(), Failure> {
    if let Some(dir) = dir {
        let png = dir.join(format!("{stem}.png"));
        draw(rgb, people)
            .save(&png)
            .map_err(|e| Failure::other(format!("{}: {e}", png.display())))?;
    }
    Ok(())
}

#[cfg(feature = "perception")]
fn on_images(
    a: &PerceiveArgs,
    images: &std::path::Path,
    p: &mut Perceiver,
) -> Result<serde_json::Value, Failure> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(images)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", images.display())))?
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
            images.display()
        )));
    }
    std::fs::create_dir_all(&a.out)
        .map_err(|e| Failure::other(format!("{}: {e}", a.out.display())))?;
    let mut people = 0usize;
    let mut rows = Vec::new();
    for path in &files {
        let rgb = socialteach_formats::images::read_rgb(path, None)
            .map_err(|e| Failure::bad_input(e.to_string()))?;
        let (found, embeddings, said) = p.people(&rgb, &path.display().to_string())?;
        people += found.len();
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
        let json = a.out.join(format!("{stem}_keypoints.json"));
        socialteach_formats::openpose::write_file(&json, &found)
            .map_err(|e| Failure::other(e.to_string()))?;
        // The face embedding of each person, in the keypoint file's order (null: no face).
        let faces = a.out.join(format!("{stem}_faces.json"));
        std::fs::write(
            &faces,
            serde_json::json!({ "embeddings": embeddings }).to_string(),
        )
        .map_err(|e| Failure::other(format!("{}: {e}", faces.display())))?;
        draw_into(a.draw.as_ref(), stem, &rgb, &found)?;
        rows.push(serde_json::json!({
            "image": path.display().to_string(),
            "people": found.len(),
            "detections": said,
        }));
    }
    Ok(serde_json::json!({
        "images": files.len(),
        "people": people,
        "out": a.out.display().to_string(),
        "per_image": rows,
    }))
}

/// A copy of the session with perceived skeletons and face embeddings (a faces file per
/// frame): the frames, the per-frame truth and masks and the ground truth carried over;
/// skeletons already there are replaced.
#[cfg(feature = "perception")]
fn on_session(
    a: &PerceiveArgs,
    dir: &std::path::Path,
    p: &mut Perceiver,
) -> Result<serde_json::Value, Failure> {
    use socialteach_formats::session::{Session, SessionWriter};
    let bad = |e: socialteach_formats::FormatError| Failure::bad_input(e.to_string());
    let s = Session::open(dir).map_err(bad)?;
    let m = &s.manifest;
    let mut w = SessionWriter::create(
        &a.out,
        &format!("{} (skeletons by socialteach perceive)", m.name),
        m.source.as_deref(),
        m.intrinsics,
    )
    .map_err(bad)?;
    let mut people = 0usize;
    let mut per_frame = Vec::new();
    for i in 0..s.len() {
        let f = s.read_frame(i).map_err(bad)?;
        let entry = &m.frames[i];
        let (found, embeddings, _) =
            p.people(&f.rgb, &format!("{} frame {}", dir.display(), f.id))?;
        people += found.len();
        per_frame.push(found.len());
        let truth = match &entry.truth {
            Some(rel) => {
                let path = s.path(rel);
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
                Some(
                    serde_json::from_str::<serde_json::Value>(&text)
                        .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?,
                )
            }
            None => None,
        };
        let mask = match &entry.mask {
            Some(rel) => Some(
                socialteach_formats::images::read_mask_png(
                    &s.path(rel),
                    Some((f.rgb.width(), f.rgb.height())),
                )
                .map_err(bad)?,
            ),
            None => None,
        };
        w.add_frame_with_truth(&f, Some(&found), truth.as_ref(), mask.as_ref())
            .map_err(|e| Failure::other(e.to_string()))?;
        w.set_faces(&embeddings)
            .map_err(|e| Failure::other(e.to_string()))?;
        draw_into(a.draw.as_ref(), &format!("{:06}", f.id), &f.rgb, &found)?;
    }
    if let Some(gt) = s.read_ground_truth().map_err(bad)? {
        w.set_ground_truth(&gt)
            .map_err(|e| Failure::other(e.to_string()))?;
    }
    w.finish().map_err(|e| Failure::other(e.to_string()))?;
    Ok(serde_json::json!({
        "session": dir.display().to_string(),
        "frames": s.len(),
        "people": people,
        "people_per_frame": per_frame,
        "out": a.out.display().to_string(),
    }))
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

/// The loop's perceiver (`socialteach run --perceive`).
#[cfg(feature = "perception")]
impl socialteach_pipeline::live::PeoplePerceiver for Perceiver {
    fn people(
        &mut self,
        rgb: &socialteach_types::Rgb8Image,
    ) -> Result<(Vec<socialteach_types::Skeleton>, Vec<Option<Vec<f32>>>), String> {
        Perceiver::people(self, rgb, "rgb:i")
            .map(|(s, e, _)| (s, e))
            .map_err(|f| f.message().to_string())
    }
}
