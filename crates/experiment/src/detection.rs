//! The on-line detector on recorded data (`socialteach train` and `socialteach detect`):
//! trained on COCO annotations of sessions or image folders, and run over a folder's images
//! into COCO results with the categories of its ground truth.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use socialteach_detect::detector::{ClassData, Runtime, TrainReport};
use socialteach_detect::{OnlineDetector, TrainImage, View};
use socialteach_formats::coco::CocoGroundTruth;
use socialteach_formats::dataset::{read_boxes, ImageSource, SourceImage};
use socialteach_types::Label;

use crate::{ExperimentError, Result};

fn view_of(im: &SourceImage) -> View<'_> {
    View {
        rgb: &im.rgb,
        depth: im.depth.as_ref(),
        intrinsics: &im.intrinsics,
    }
}

/// What a training did.
#[derive(Clone, Debug, Serialize)]
pub struct Trained {
    /// Each class's training, in the classes' order.
    pub trained: Vec<TrainReport>,
    /// Seconds the proposals and features took.
    pub features_s: f64,
}

/// Adds to `detector` a class per label of the `(annotations, images)` pairs (COCO files and
/// the session or image folder each refers to); `progress(done, total)` after each image of
/// each file.
pub fn train_detector(
    detector: &mut OnlineDetector,
    sets: &[(PathBuf, PathBuf)],
    parts: &mut Runtime,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Trained> {
    let mut per_class: BTreeMap<String, ClassData> = BTreeMap::new();
    let timer = std::time::Instant::now();
    for (ann, dir) in sets {
        let (boxes, source) = read_boxes(ann, dir)?;
        let n: usize = boxes.values().map(|m| m.len()).sum();
        let mut done = 0;
        for (label, images) in &boxes {
            for (&id, bs) in images {
                let im = source.load(id)?;
                let d = parts
                    .prepare(
                        &[TrainImage {
                            view: view_of(&im),
                            boxes: bs.clone(),
                        }],
                        &detector.params,
                    )
                    .map_err(|source| ExperimentError::TrainImage {
                        annotations: ann.clone(),
                        image: id,
                        source,
                    })?;
                per_class.entry(label.clone()).or_default().append(d);
                done += 1;
                progress(done, n);
            }
        }
    }
    if per_class.is_empty() {
        return Err(ExperimentError::NoBoxes);
    }
    let features_s = timer.elapsed().as_secs_f64();
    let mut trained = Vec::new();
    for (label, data) in &per_class {
        trained.push(detector.add_class(&Label::new(label)?, data)?);
    }
    Ok(Trained {
        trained,
        features_s,
    })
}

/// A detection in COCO's results form.
#[derive(Clone, Debug, Serialize)]
pub struct CocoDetection {
    /// The image.
    pub image_id: u64,
    /// The class's category id.
    pub category_id: u64,
    /// `[x, y, width, height]`.
    pub bbox: [f64; 4],
    /// The detector's score.
    pub score: f64,
}

/// What a detection run wrote.
#[derive(Clone, Debug, Serialize)]
pub struct Detected {
    /// Every detection.
    pub detections: Vec<CocoDetection>,
    /// The category id of each class of the model.
    pub category_ids: BTreeMap<String, u64>,
    /// Seconds the detection took.
    pub seconds: f64,
}

/// The category ids of `labels`: as in the ground truth where it names the class; classes it
/// does not name get ids after its largest, so ids never collide.
pub fn category_ids(labels: &[&str], gt: Option<&CocoGroundTruth>) -> BTreeMap<String, u64> {
    let gt_cats: Vec<(&str, u64)> = gt
        .map(|gt| {
            gt.categories
                .iter()
                .map(|c| (c.name.as_str(), c.id))
                .collect()
        })
        .unwrap_or_default();
    let mut next = gt_cats.iter().map(|c| c.1).max().unwrap_or(0) + 1;
    let mut ids = BTreeMap::new();
    for &l in labels {
        let id = match gt_cats.iter().find(|c| c.0 == l) {
            Some(c) => c.1,
            None => {
                next += 1;
                next - 1
            }
        };
        ids.insert(l.to_string(), id);
    }
    ids
}

/// Runs `model` over every image of `images` (a session, or an image folder listed by the
/// ground truth at `coco`) and writes the COCO results to `out`; `progress(done, total)`
/// after each image.
pub fn detect_images(
    model: &OnlineDetector,
    images: &Path,
    coco: Option<&Path>,
    parts: &mut Runtime,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Detected> {
    let gt = coco.map(CocoGroundTruth::read).transpose()?;
    let source = ImageSource::open(images, gt.as_ref().map_or(&[], |g| &g.images[..]))?;
    if let (ImageSource::Folder { .. }, None) = (&source, coco) {
        return Err(ExperimentError::NotSession {
            path: images.to_path_buf(),
        });
    }
    let gt = match gt {
        Some(gt) => Some(gt),
        None => source.ground_truth()?,
    };
    let labels = model.labels();
    let category_ids = category_ids(&labels, gt.as_ref());
    // A label the ids miss cannot come from the model; were one to, it gets an unused id.
    let unused = category_ids.values().max().map_or(1, |m| m + 1);
    let ids = source.ids();
    let mut detections = Vec::new();
    let timer = std::time::Instant::now();
    for (k, &id) in ids.iter().enumerate() {
        let im = source.load(id)?;
        for d in parts.detect(model, &view_of(&im))? {
            detections.push(CocoDetection {
                image_id: id,
                category_id: category_ids
                    .get(d.label.as_str())
                    .copied()
                    .unwrap_or(unused),
                bbox: d.bbox.to_xywh(),
                score: d.score,
            });
        }
        progress(k + 1, ids.len());
    }
    let text = serde_json::to_string(&detections).map_err(|source| ExperimentError::Json {
        path: out.to_path_buf(),
        source,
    })?;
    socialteach_types::fs::write_atomic(out, text.as_bytes())
        .map_err(|e| ExperimentError::io(out, e))?;
    Ok(Detected {
        detections,
        category_ids,
        seconds: timer.elapsed().as_secs_f64(),
    })
}
