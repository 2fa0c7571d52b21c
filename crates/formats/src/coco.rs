//! COCO detection ground truth (`instances_*.json` layout), as sessions store it.
//!
//! Only what boxes need is read: `images`, `annotations` (`bbox`, `category_id`, `iscrowd`,
//! `area`) and `categories`; other keys (`info`, `licenses`, `segmentation`) are ignored.
//! Validation is stricter than pycocotools or hotcoco, so that a bad file fails with a named
//! field instead of a silently different score.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{read_text, FormatError, Result};

/// An image of a COCO file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoImage {
    /// Its id (annotations refer to it).
    pub id: u64,
    /// The image file, relative to the COCO file.
    pub file_name: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

/// A ground-truth box of a COCO file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoAnnotation {
    /// Its id.
    pub id: u64,
    /// The image it is on.
    pub image_id: u64,
    /// Its category.
    pub category_id: u64,
    /// `[x, y, width, height]` in pixels.
    pub bbox: [f64; 4],
    /// Area, pixels (`None`: the box's).
    #[serde(default)]
    pub area: Option<f64>,
    /// 1 for a crowd region (ignored by the evaluation), else 0.
    #[serde(default)]
    pub iscrowd: u8,
}

/// A category of a COCO file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoCategory {
    /// Its id.
    pub id: u64,
    /// Its name (the detector's label).
    pub name: String,
}

/// A COCO ground-truth file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoGroundTruth {
    /// The images.
    pub images: Vec<CocoImage>,
    /// The boxes.
    pub annotations: Vec<CocoAnnotation>,
    /// The categories.
    pub categories: Vec<CocoCategory>,
}

impl CocoGroundTruth {
    /// Reads and validates a COCO ground-truth file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Self::parse(&text, path)
    }

    /// Parses and checks a ground-truth file's text (`file` names it in errors).
    pub fn parse(text: &str, file: &Path) -> Result<Self> {
        let gt: Self = parse_json(text, file)?;
        gt.validate(file)?;
        Ok(gt)
    }

    fn validate(&self, file: &Path) -> Result<()> {
        let mut image_ids = HashSet::new();
        for (i, img) in self.images.iter().enumerate() {
            if !image_ids.insert(img.id) {
                return Err(FormatError::new(
                    file,
                    format!("images[{i}].id"),
                    format!("image id {} appears twice", img.id),
                ));
            }
        }
        let mut cat_ids = HashSet::new();
        for (i, c) in self.categories.iter().enumerate() {
            if !cat_ids.insert(c.id) {
                return Err(FormatError::new(
                    file,
                    format!("categories[{i}].id"),
                    format!("category id {} appears twice", c.id),
                ));
            }
        }
        let mut ann_ids = HashSet::new();
        for (i, a) in self.annotations.iter().enumerate() {
            let here = |f: &str| format!("annotations[{i}].{f}");
            if !ann_ids.insert(a.id) {
                return Err(FormatError::new(
                    file,
                    here("id"),
                    format!("annotation id {} appears twice", a.id),
                ));
            }
            if !image_ids.contains(&a.image_id) {
                return Err(FormatError::new(
                    file,
                    here("image_id"),
                    format!("no image has id {}", a.image_id),
                ));
            }
            if !cat_ids.contains(&a.category_id) {
                return Err(FormatError::new(
                    file,
                    here("category_id"),
                    format!("no category has id {}", a.category_id),
                ));
            }
            check_xywh(&a.bbox)
                .map_err(|why| FormatError::new(file, here("bbox"), why.to_string()))?;
            if let Some(area) = a.area {
                if !(area.is_finite() && area >= 0.0) {
                    return Err(FormatError::new(
                        file,
                        here("area"),
                        format!("{area} must be finite and >= 0"),
                    ));
                }
            }
            if a.iscrowd > 1 {
                return Err(FormatError::new(
                    file,
                    here("iscrowd"),
                    format!("{} must be 0 or 1", a.iscrowd),
                ));
            }
        }
        Ok(())
    }

    /// Annotations per category name.
    pub fn count_by_category(&self) -> BTreeMap<String, usize> {
        let names: BTreeMap<u64, &str> = self
            .categories
            .iter()
            .map(|c| (c.id, c.name.as_str()))
            .collect();
        let mut out = BTreeMap::new();
        for a in &self.annotations {
            let name = names.get(&a.category_id).copied().unwrap_or("?");
            *out.entry(name.to_string()).or_insert(0) += 1;
        }
        out
    }
}

/// A COCO box that is not one: a value not finite, or a negative width or height.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("{0:?} is not a box: values must be finite, width and height >= 0")]
pub struct NotABox(pub [f64; 4]);

/// A COCO `[x, y, width, height]` box: finite values, width and height `>= 0`.
pub fn check_xywh(b: &[f64; 4]) -> std::result::Result<(), NotABox> {
    let [x, y, w, h] = *b;
    if x.is_finite() && y.is_finite() && w.is_finite() && h.is_finite() && w >= 0.0 && h >= 0.0 {
        Ok(())
    } else {
        Err(NotABox(*b))
    }
}

/// Deserialises JSON, naming the failing field path (`frames[3].timestamp_s`).
pub fn parse_json<T: serde::de::DeserializeOwned>(text: &str, file: &Path) -> Result<T> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            crate::openpose::json_error(text, file, &inner)
        } else {
            let msg = inner.to_string();
            let msg = msg
                .find(" at line ")
                .map_or(msg.as_str(), |i| &msg[..i])
                .to_string();
            let field = if path == "." {
                "(root)".to_string()
            } else {
                path
            };
            FormatError::new(file, field, msg)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"images":[{"id":0,"file_name":"rgb/000000.png","width":640,"height":480}],
      "annotations":[{"id":1,"image_id":0,"category_id":3,"bbox":[10,20,30,40],"area":1200,"iscrowd":0}],
      "categories":[{"id":3,"name":"mug"}],"info":{"year":2026}}"#;

    #[test]
    fn reads_and_counts() {
        let gt = CocoGroundTruth::parse(GOOD, Path::new("gt.json")).unwrap();
        assert_eq!(gt.annotations[0].bbox, [10.0, 20.0, 30.0, 40.0]);
        assert_eq!(gt.count_by_category().get("mug"), Some(&1));
    }

    #[test]
    fn names_bad_fields() {
        let e = |t: String| {
            CocoGroundTruth::parse(&t, Path::new("gt.json"))
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            e(GOOD.replace("\"image_id\":0", "\"image_id\":7")),
            "gt.json: annotations[0].image_id: no image has id 7"
        );
        assert!(e(GOOD.replace("[10,20,30,40]", "[10,20,-30,40]")).contains("annotations[0].bbox"));
        assert!(e(GOOD.replace("[10,20,30,40]", "[10,20,30]"))
            .contains("annotations[0].bbox: invalid length 3"));
        assert!(e(GOOD.replace("\"width\":640", "\"width\":\"640\""))
            .starts_with("gt.json: images[0].width: invalid type"));
        assert!(e(GOOD.replace("\"category_id\":3", "\"category_id\":4"))
            .contains("no category has id 4"));
        assert!(e(GOOD[..50].to_string()).contains("truncated JSON"));
    }
}

/// One detection in the COCO results format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CocoDetection {
    /// The image it is on.
    pub image_id: u64,
    /// Its category.
    pub category_id: u64,
    /// `[x, y, width, height]`.
    pub bbox: [f64; 4],
    /// Confidence.
    pub score: f64,
}

/// Reads and validates a detections file against the ground truth; a detection of a category
/// the ground truth lacks is an error.
pub fn read_detections(path: &Path, gt: &CocoGroundTruth) -> Result<Vec<CocoDetection>> {
    read_detections_with(path, gt, false).map(|(d, _)| d)
}

/// Reads and validates a detections file for evaluation, as pycocotools evaluates it: the
/// detections of the ground truth's categories, and how many detections of other categories
/// were left out (everything else is validated as by [`read_detections`]).
pub fn read_detections_of_gt_categories(
    path: &Path,
    gt: &CocoGroundTruth,
) -> Result<(Vec<CocoDetection>, usize)> {
    read_detections_with(path, gt, true)
}

fn read_detections_with(
    path: &Path,
    gt: &CocoGroundTruth,
    leave_out_other_categories: bool,
) -> Result<(Vec<CocoDetection>, usize)> {
    let text = read_text(path)?;
    let dets: Vec<CocoDetection> = parse_json(&text, path).map_err(|mut e| {
        e.problem.push_str(
            " (a detections file is a JSON array of {image_id, category_id, bbox, score})",
        );
        e
    })?;
    let images: HashSet<u64> = gt.images.iter().map(|i| i.id).collect();
    let cats: HashSet<u64> = gt.categories.iter().map(|c| c.id).collect();
    for (i, d) in dets.iter().enumerate() {
        let here = |f: &str| format!("[{i}].{f}");
        if !images.contains(&d.image_id) {
            return Err(FormatError::new(
                path,
                here("image_id"),
                format!("{} is not an image of the ground truth", d.image_id),
            ));
        }
        if !cats.contains(&d.category_id) && !leave_out_other_categories {
            return Err(FormatError::new(
                path,
                here("category_id"),
                format!("{} is not a category of the ground truth", d.category_id),
            ));
        }
        check_xywh(&d.bbox).map_err(|why| FormatError::new(path, here("bbox"), why.to_string()))?;
        if !d.score.is_finite() {
            return Err(FormatError::new(
                path,
                here("score"),
                format!("{} is not a finite score", d.score),
            ));
        }
    }
    let before = dets.len();
    let kept: Vec<CocoDetection> = dets
        .into_iter()
        .filter(|d| cats.contains(&d.category_id))
        .collect();
    let left_out = before - kept.len();
    Ok((kept, left_out))
}
