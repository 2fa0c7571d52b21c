//! `socialteach export`: a session's images with its boxes as a COCO dataset or a YOLO dataset,
//! so the automatically labelled frames can train other detectors.
//!
//! Boxes come from the session's ground truth, or from `--annotations`: COCO results (what
//! `socialteach annotate` writes) or the loop's `annotations.json` (`socialteach run`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use serde::Deserialize;
use socialteach_formats::coco::{CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use socialteach_formats::session::Session;

use crate::{bad, Failure};

#[derive(Args)]
pub struct ExportArgs {
    /// The session folder.
    #[arg(long)]
    session: PathBuf,
    /// `coco` (images/ + annotations.json), `yolo` (images/train, labels/train, data.yaml) or
    /// `mcap` (a ROS 2 recording: colour, aligned depth and camera info on the topics below,
    /// as rosbag2 and Foxglove read it).
    #[arg(long)]
    format: String,
    /// Output folder (created; must be empty or absent); with `mcap`, the file.
    #[arg(long)]
    out: PathBuf,
    /// With `mcap`: the topics.
    #[command(flatten)]
    topics: crate::ros2::TopicArgs,
    /// Boxes to export instead of the ground truth: COCO results JSON or a loop's
    /// annotations.json.
    #[arg(long)]
    annotations: Option<PathBuf>,
    /// With COCO results: keep boxes scoring at least this.
    #[arg(long, default_value_t = 0.0)]
    min_score: f64,
}

fn io(p: &Path, e: impl std::fmt::Display) -> Failure {
    Failure::other(format!("{}: {e}", p.display()))
}

/// A box of the loop's annotations.json.
#[derive(Deserialize)]
struct LoopAnnotation {
    frame_id: u64,
    label: String,
    bbox: LoopBox,
}

#[derive(Deserialize)]
struct LoopBox {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

/// The dataset to write: images of the session and their boxes.
fn dataset(a: &ExportArgs, s: &Session) -> Result<CocoGroundTruth, Failure> {
    let gt = s.read_ground_truth()?;
    let images: Vec<CocoImage> = s
        .manifest
        .frames
        .iter()
        .map(|f| CocoImage {
            id: f.id,
            file_name: f.rgb.clone(),
            width: s.manifest.intrinsics.width,
            height: s.manifest.intrinsics.height,
        })
        .collect();
    let Some(path) = &a.annotations else {
        let Some(gt) = gt else {
            return Err(bad(format!(
                "{} has no ground truth; give --annotations",
                s.root().display()
            )));
        };
        return Ok(CocoGroundTruth { images, ..gt });
    };
    let text = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("{}: {e}", path.display())))?;
    let is_loop = value
        .as_array()
        .and_then(|v| v.first())
        .is_some_and(|x| x.get("label").is_some());
    let known: BTreeMap<u64, ()> = images.iter().map(|i| (i.id, ())).collect();
    let mut annotations = Vec::new();
    let categories: Vec<CocoCategory>;
    if is_loop {
        let anns: Vec<LoopAnnotation> = serde_json::from_value(value).map_err(|e| {
            bad(format!("{}: {e} (a loop annotations.json is [{{frame_id, label, bbox: {{x0, y0, x1, y1}}}}])", path.display()))
        })?;
        let mut names: Vec<String> = anns.iter().map(|x| x.label.clone()).collect();
        names.sort();
        names.dedup();
        categories = names
            .iter()
            .enumerate()
            .map(|(i, n)| CocoCategory {
                id: i as u64 + 1,
                name: n.clone(),
            })
            .collect();
        for (k, x) in anns.iter().enumerate() {
            if !known.contains_key(&x.frame_id) {
                return Err(bad(format!(
                    "{}: annotation {k} is of frame {}, which the session does not have",
                    path.display(),
                    x.frame_id
                )));
            }
            let b = &x.bbox;
            let finite = [b.x0, b.y0, b.x1, b.y1].iter().all(|v| v.is_finite());
            if !(finite && b.x1 > b.x0 && b.y1 > b.y0) {
                return Err(bad(format!(
                    "{}: annotation {k} has an empty or non-finite box",
                    path.display()
                )));
            }
            let cat = names.iter().position(|n| n == &x.label).unwrap_or(0) as u64 + 1;
            annotations.push(CocoAnnotation {
                id: k as u64 + 1,
                image_id: x.frame_id,
                category_id: cat,
                bbox: [b.x0, b.y0, b.x1 - b.x0, b.y1 - b.y0],
                area: Some((b.x1 - b.x0) * (b.y1 - b.y0)),
                iscrowd: 0,
            });
        }
    } else {
        let Some(gt) = gt else {
            return Err(bad(format!(
                "COCO results name categories by id: {} needs a ground truth that lists them",
                s.root().display()
            )));
        };
        let dets = socialteach_eval::read_detections(path, &gt)?;
        categories = gt.categories.clone();
        for (k, d) in dets.iter().filter(|d| d.score >= a.min_score).enumerate() {
            annotations.push(CocoAnnotation {
                id: k as u64 + 1,
                image_id: d.image_id,
                category_id: d.category_id,
                bbox: d.bbox,
                area: Some(d.bbox[2] * d.bbox[3]),
                iscrowd: 0,
            });
        }
    }
    Ok(CocoGroundTruth {
        images,
        annotations,
        categories,
    })
}

fn prepare_out(out: &Path) -> Result<(), Failure> {
    if out.exists()
        && std::fs::read_dir(out)
            .map_err(|e| io(out, e))?
            .next()
            .is_some()
    {
        return Err(bad(format!("{} exists and is not empty", out.display())));
    }
    std::fs::create_dir_all(out).map_err(|e| io(out, e))
}

/// Copies a frame's image to `dir` under a flat, unique name; returns the name.
fn copy_image(s: &Session, rel: &str, id: u64, dir: &Path) -> Result<String, Failure> {
    let src = s.path(rel);
    let ext = src.extension().and_then(|e| e.to_str()).unwrap_or("png");
    let name = format!("{id:06}.{ext}");
    let dst = dir.join(&name);
    std::fs::copy(&src, &dst).map_err(|e| io(&src, e))?;
    Ok(name)
}

pub fn run(a: ExportArgs) -> Result<(), Failure> {
    if a.format == "mcap" {
        let sum = crate::ros2::export(&a.session, &a.out, &a.topics.topics())?;
        outln!("{sum}");
        return Ok(());
    }
    let s = Session::open(&a.session)?;
    let data = dataset(&a, &s)?;
    prepare_out(&a.out)?;
    let mut per_image: BTreeMap<u64, Vec<&CocoAnnotation>> = BTreeMap::new();
    for x in &data.annotations {
        per_image.entry(x.image_id).or_default().push(x);
    }
    let summary = match a.format.as_str() {
        "coco" => {
            let img_dir = a.out.join("images");
            std::fs::create_dir_all(&img_dir).map_err(|e| io(&img_dir, e))?;
            let mut images = Vec::new();
            for im in &data.images {
                let name = copy_image(&s, &im.file_name, im.id, &img_dir)?;
                images.push(CocoImage {
                    file_name: format!("images/{name}"),
                    ..im.clone()
                });
            }
            let out = CocoGroundTruth {
                images,
                annotations: data.annotations.clone(),
                categories: data.categories.clone(),
            };
            let text = serde_json::to_string(&out).map_err(|e| Failure::other(e.to_string()))?;
            let p = a.out.join("annotations.json");
            socialteach_types::fs::write_atomic(&p, text.as_bytes()).map_err(|e| io(&p, e))?;
            serde_json::json!({"format": "coco", "images": out.images.len(), "boxes": out.annotations.len(), "categories": out.categories.len(), "out": a.out.display().to_string()})
        }
        "yolo" => {
            let img_dir = a.out.join("images/train");
            let lab_dir = a.out.join("labels/train");
            for d in [&img_dir, &lab_dir] {
                std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
            }
            // YOLO classes are 0-based indices into `names`.
            let index: BTreeMap<u64, usize> = data
                .categories
                .iter()
                .enumerate()
                .map(|(i, c)| (c.id, i))
                .collect();
            let mut boxes = 0;
            for im in &data.images {
                let name = copy_image(&s, &im.file_name, im.id, &img_dir)?;
                let (w, h) = (f64::from(im.width), f64::from(im.height));
                let mut lines = String::new();
                for x in per_image.get(&im.id).into_iter().flatten() {
                    let [bx, by, bw, bh] = x.bbox;
                    // Clip to the image, as YOLO needs coordinates in [0, 1].
                    let (x0, y0) = (bx.clamp(0.0, w), by.clamp(0.0, h));
                    let (x1, y1) = ((bx + bw).clamp(0.0, w), (by + bh).clamp(0.0, h));
                    if x1 <= x0 || y1 <= y0 {
                        continue;
                    }
                    let Some(c) = index.get(&x.category_id) else {
                        return Err(bad(format!(
                            "box {} has unknown category {}",
                            x.id, x.category_id
                        )));
                    };
                    lines.push_str(&format!(
                        "{c} {:.6} {:.6} {:.6} {:.6}\n",
                        (x0 + x1) / 2.0 / w,
                        (y0 + y1) / 2.0 / h,
                        (x1 - x0) / w,
                        (y1 - y0) / h
                    ));
                    boxes += 1;
                }
                let stem = Path::new(&name).with_extension("txt");
                let p = lab_dir.join(stem);
                socialteach_types::fs::write_atomic(&p, lines.as_bytes()).map_err(|e| io(&p, e))?;
            }
            let abs = std::fs::canonicalize(&a.out).map_err(|e| io(&a.out, e))?;
            let mut yaml = format!(
                "# Exported by socialteach from {}\npath: {}\ntrain: images/train\nval: images/train\nnc: {}\nnames:\n",
                s.root().display(),
                abs.display(),
                data.categories.len()
            );
            for (i, c) in data.categories.iter().enumerate() {
                yaml.push_str(&format!("  {i}: {}\n", c.name));
            }
            let p = a.out.join("data.yaml");
            socialteach_types::fs::write_atomic(&p, yaml.as_bytes()).map_err(|e| io(&p, e))?;
            serde_json::json!({"format": "yolo", "images": data.images.len(), "boxes": boxes, "categories": data.categories.len(), "out": a.out.display().to_string()})
        }
        other => return Err(bad(format!("--format {other}: expected coco or yolo"))),
    };
    outln!(
        "{}",
        serde_json::to_string_pretty(&summary).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}
