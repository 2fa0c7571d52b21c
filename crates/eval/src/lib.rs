//! COCO bounding-box evaluation: the 12 standard statistics and AP@0.5 per class, computed by
//! `hotcoco` (checked bit-identical to pycocotools, see `tests/golden.rs`) after our own
//! validation of both files, because hotcoco is more lenient than pycocotools (unknown image
//! ids only warn, a missing `area` is filled from the box) and a bad file must fail with the
//! field named instead of giving a silently different score.

#![warn(missing_docs)]

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde::Serialize;
use socialteach_formats::coco::CocoGroundTruth;
pub use socialteach_formats::coco::{read_detections, CocoDetection};
use socialteach_formats::FormatError;

/// Names of the 12 COCO statistics, in pycocotools' `summarize()` order.
pub const STAT_NAMES: [&str; 12] = [
    "AP@[.50:.95] all 100",
    "AP@.50 all 100",
    "AP@.75 all 100",
    "AP small",
    "AP medium",
    "AP large",
    "AR all 1",
    "AR all 10",
    "AR all 100",
    "AR small",
    "AR medium",
    "AR large",
];

/// What went wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A malformed input file, with the field named.
    #[error(transparent)]
    Input(#[from] FormatError),
    /// The evaluator failed on validated input.
    #[error("evaluation failed: {0}")]
    Evaluator(String),
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, EvalError>;

/// What `socialteach eval` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// The 12 COCO statistics (`-1` where undefined, as pycocotools).
    pub stats: Vec<f64>,
    /// AP at IoU 0.5 (all areas, 100 detections) per category name; `-1` for a category with
    /// no ground truth.
    pub ap50_per_class: BTreeMap<String, f64>,
    /// `stats[1]`.
    pub map50: f64,
    /// Images of the ground truth.
    pub images: usize,
    /// Boxes of the ground truth (crowd boxes included).
    pub ground_truth_boxes: usize,
    /// Detections evaluated (those of the ground truth's categories).
    pub detections: usize,
    /// Detections of categories the ground truth does not have, left out as pycocotools
    /// leaves them out (it evaluates the ground truth's categories only).
    pub ignored_detections: usize,
}

/// Validates both files and evaluates.
pub fn evaluate_files(gt_path: &Path, dt_path: &Path) -> Result<EvalReport> {
    let gt = CocoGroundTruth::read(gt_path)?;
    if gt.annotations.iter().any(|a| a.area.is_none()) {
        let i = gt
            .annotations
            .iter()
            .position(|a| a.area.is_none())
            .unwrap_or(0);
        return Err(FormatError::new(
            gt_path,
            format!("annotations[{i}].area"),
            "missing; COCO evaluation bins boxes by it",
        )
        .into());
    }
    let (dets, ignored_detections) =
        socialteach_formats::coco::read_detections_of_gt_categories(dt_path, &gt)?;
    let coco_gt =
        hotcoco::coco::COCO::new(gt_path).map_err(|e| EvalError::Evaluator(e.to_string()))?;
    let report_empty = dets.is_empty();
    let mut stats = vec![-1.0; 12];
    let mut per_class = BTreeMap::new();
    let names: HashMap<u64, &str> = gt
        .categories
        .iter()
        .map(|c| (c.id, c.name.as_str()))
        .collect();
    if !report_empty {
        // The validated detections, not the file again: those of other categories are left
        // out here, which is what pycocotools' evaluation does with them.
        let anns = dets
            .iter()
            .map(|d| hotcoco::types::Annotation {
                image_id: d.image_id,
                category_id: d.category_id,
                bbox: Some(d.bbox),
                score: Some(d.score),
                ..Default::default()
            })
            .collect();
        let coco_dt = coco_gt
            .load_res_anns(anns)
            .map_err(|e| EvalError::Evaluator(e.to_string()))?;
        let mut ev =
            hotcoco::detection::COCOeval::new(coco_gt, coco_dt, hotcoco::params::IouType::Bbox);
        // evaluate + accumulate + summarize_lines (which fills `stats` without printing).
        ev.evaluate()
            .map_err(|e| EvalError::Evaluator(e.to_string()))?;
        ev.accumulate();
        let _ = ev.summarize_lines();
        stats = ev
            .stats()
            .map(<[f64]>::to_vec)
            .ok_or_else(|| EvalError::Evaluator("no statistics".into()))?;
        if let Some(acc) = ev.accumulated() {
            let s = acc.shape;
            for (k, cat) in acc.cat_ids.iter().enumerate() {
                let vals: Vec<f64> = (0..s.r)
                    .map(|r| acc.precision[s.precision_idx(0, r, k, 0, s.m - 1)])
                    .filter(|&p| p > -1.0)
                    .collect();
                let ap = if vals.is_empty() {
                    -1.0
                } else {
                    vals.iter().sum::<f64>() / vals.len() as f64
                };
                per_class.insert(names.get(cat).copied().unwrap_or("?").to_string(), ap);
            }
        }
    } else {
        for c in &gt.categories {
            let has_gt = gt
                .annotations
                .iter()
                .any(|a| a.category_id == c.id && a.iscrowd == 0);
            per_class.insert(c.name.clone(), if has_gt { 0.0 } else { -1.0 });
        }
        // No detections: AP and AR are 0 where ground truth exists (pycocotools cannot load an
        // empty result file at all).
        if gt.annotations.iter().any(|a| a.iscrowd == 0) {
            stats = vec![0.0; 12];
        }
    }
    Ok(EvalReport {
        map50: stats[1],
        stats,
        ap50_per_class: per_class,
        images: gt.images.len(),
        ground_truth_boxes: gt.annotations.len(),
        detections: dets.len(),
        ignored_detections,
    })
}

impl socialteach_types::Classify for EvalError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            EvalError::Input(e) => e.kind(),
            EvalError::Evaluator(_) => socialteach_types::Kind::Internal,
        }
    }
}
