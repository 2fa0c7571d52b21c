//! A session's images with its boxes as a COCO dataset or a YOLO dataset, so that the
//! automatically labelled frames can train other detectors (`socialteach export`).
//!
//! The boxes come from the session's ground truth, or from a file: COCO results (what
//! `socialteach annotate` writes; categories by the ground truth's ids) or the loop's
//! `annotations.json` ([`crate::annotations::Annotation`]; categories by label, numbered in
//! name order).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::annotations::Annotation;
use crate::coco::{read_detections, CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use crate::error::{FormatError, Result};
use crate::session::Session;

/// Where the boxes come from.
#[derive(Debug, Clone, Copy)]
pub enum Boxes<'a> {
    /// The session's ground truth.
    Truth,
    /// A file: COCO results (boxes scoring at least `min_score`) or the loop's
    /// `annotations.json`, told apart by their first entry.
    File {
        /// The file.
        path: &'a Path,
        /// With COCO results, the lowest score kept.
        min_score: f64,
    },
}

/// The dataset formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `images/` and `annotations.json`.
    Coco,
    /// `images/train`, `labels/train` (one line per box: class, centre and size in [0, 1])
    /// and `data.yaml`.
    Yolo,
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct ExportSummary {
    /// `coco` or `yolo`.
    pub format: &'static str,
    /// Images written.
    pub images: usize,
    /// Boxes written (YOLO: after clipping to the image; boxes left empty are dropped).
    pub boxes: usize,
    /// Categories.
    pub categories: usize,
    /// The folder.
    pub out: String,
}

/// The session's images and the boxes of `boxes`.
pub fn dataset(s: &Session, boxes: Boxes<'_>) -> Result<CocoGroundTruth> {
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
    let Boxes::File { path, min_score } = boxes else {
        let Some(gt) = gt else {
            return Err(FormatError::new(
                s.root(),
                "ground_truth.json",
                "the session has no ground truth; give the boxes' file",
            ));
        };
        return Ok(CocoGroundTruth { images, ..gt });
    };
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, &e))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| FormatError::new(path, "(json)", e.to_string()))?;
    let is_loop = value
        .as_array()
        .and_then(|v| v.first())
        .is_some_and(|x| x.get("label").is_some());
    let known: BTreeMap<u64, ()> = images.iter().map(|i| (i.id, ())).collect();
    let mut annotations = Vec::new();
    let categories: Vec<CocoCategory>;
    if is_loop {
        let anns: Vec<Annotation> = serde_json::from_value(value).map_err(|e| {
            FormatError::new(
                path,
                "(json)",
                format!("{e} (a loop annotations.json is [{{frame_id, label, bbox: {{x0, y0, x1, y1}}}}])"),
            )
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
                return Err(FormatError::new(
                    path,
                    format!("[{k}].frame_id"),
                    format!("frame {}, which the session does not have", x.frame_id),
                ));
            }
            let b = &x.bbox;
            let finite = [b.x0, b.y0, b.x1, b.y1].iter().all(|v| v.is_finite());
            if !(finite && b.x1 > b.x0 && b.y1 > b.y0) {
                return Err(FormatError::new(
                    path,
                    format!("[{k}].bbox"),
                    "an empty or non-finite box",
                ));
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
            return Err(FormatError::new(
                path,
                "category_id",
                format!(
                    "COCO results name categories by id: {} needs a ground truth that lists them",
                    s.root().display()
                ),
            ));
        };
        let dets = read_detections(path, &gt)?;
        categories = gt.categories.clone();
        for (k, d) in dets.iter().filter(|d| d.score >= min_score).enumerate() {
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

fn io(p: &Path, e: &std::io::Error) -> FormatError {
    FormatError::io(p, e)
}

fn create_dir(d: &Path) -> Result<()> {
    std::fs::create_dir_all(d).map_err(|e| io(d, &e))
}

fn prepare_out(out: &Path) -> Result<()> {
    if out.exists()
        && std::fs::read_dir(out)
            .map_err(|e| io(out, &e))?
            .next()
            .is_some()
    {
        return Err(FormatError::new(out, "(folder)", "exists and is not empty"));
    }
    create_dir(out)
}

/// Copies a frame's image to `dir` under a flat, unique name; gives the name.
fn copy_image(s: &Session, rel: &str, id: u64, dir: &Path) -> Result<String> {
    let src = s.path(rel);
    let ext = src.extension().and_then(|e| e.to_str()).unwrap_or("png");
    let name = format!("{id:06}.{ext}");
    let dst = dir.join(&name);
    std::fs::copy(&src, &dst).map_err(|e| io(&src, &e))?;
    Ok(name)
}

fn write(p: &Path, text: &str) -> Result<()> {
    socialteach_types::fs::write_atomic(p, text.as_bytes()).map_err(|e| io(p, &e))
}

/// Writes `data` (from [`dataset`]) of session `s` into the folder `out` (created; it must be
/// empty or absent) in `layout`.
pub fn write_dataset(
    s: &Session,
    data: &CocoGroundTruth,
    layout: Layout,
    out: &Path,
) -> Result<ExportSummary> {
    prepare_out(out)?;
    let out_name = out.display().to_string();
    match layout {
        Layout::Coco => {
            let img_dir = out.join("images");
            create_dir(&img_dir)?;
            let mut images = Vec::new();
            for im in &data.images {
                let name = copy_image(s, &im.file_name, im.id, &img_dir)?;
                images.push(CocoImage {
                    file_name: format!("images/{name}"),
                    ..im.clone()
                });
            }
            let dataset = CocoGroundTruth {
                images,
                annotations: data.annotations.clone(),
                categories: data.categories.clone(),
            };
            let p = out.join("annotations.json");
            let text = serde_json::to_string(&dataset)
                .map_err(|e| FormatError::new(&p, "(json)", e.to_string()))?;
            write(&p, &text)?;
            Ok(ExportSummary {
                format: "coco",
                images: dataset.images.len(),
                boxes: dataset.annotations.len(),
                categories: dataset.categories.len(),
                out: out_name,
            })
        }
        Layout::Yolo => {
            let img_dir = out.join("images/train");
            let lab_dir = out.join("labels/train");
            for d in [&img_dir, &lab_dir] {
                create_dir(d)?;
            }
            let mut per_image: BTreeMap<u64, Vec<&CocoAnnotation>> = BTreeMap::new();
            for x in &data.annotations {
                per_image.entry(x.image_id).or_default().push(x);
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
                let name = copy_image(s, &im.file_name, im.id, &img_dir)?;
                let (w, h) = (f64::from(im.width), f64::from(im.height));
                let mut lines = String::new();
                for x in per_image.get(&im.id).into_iter().flatten() {
                    let [bx, by, bw, bh] = x.bbox;
                    // Clipped to the image, as YOLO needs coordinates in [0, 1].
                    let (x0, y0) = (bx.clamp(0.0, w), by.clamp(0.0, h));
                    let (x1, y1) = ((bx + bw).clamp(0.0, w), (by + bh).clamp(0.0, h));
                    if x1 <= x0 || y1 <= y0 {
                        continue;
                    }
                    let Some(c) = index.get(&x.category_id) else {
                        return Err(FormatError::new(
                            s.root(),
                            format!("box {}", x.id),
                            format!("unknown category {}", x.category_id),
                        ));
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
                write(&lab_dir.join(stem), &lines)?;
            }
            let abs = std::fs::canonicalize(out).map_err(|e| io(out, &e))?;
            let mut yaml = format!(
                "# Exported by socialteach from {}\npath: {}\ntrain: images/train\nval: images/train\nnc: {}\nnames:\n",
                s.root().display(),
                abs.display(),
                data.categories.len()
            );
            for (i, c) in data.categories.iter().enumerate() {
                yaml.push_str(&format!("  {i}: {}\n", c.name));
            }
            write(&out.join("data.yaml"), &yaml)?;
            Ok(ExportSummary {
                format: "yolo",
                images: data.images.len(),
                boxes,
                categories: data.categories.len(),
                out: out_name,
            })
        }
    }
}
