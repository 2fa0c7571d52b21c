//! `socialteach annotate`: automatic boxes for a recorded session's frames, by the
//! distance-based baseline or by the hand-seeded extractor with the session's own truth as
//! the social cues (the teacher's skeleton and the holding hand: the extractor with perfect
//! cues), optionally through the teaching loop's quality filter, optionally drawn.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use socialteach_annotate::distance::{DispBlobber, DispBlobberParams};
use socialteach_annotate::hand::HandParams;
use socialteach_annotate::quality::{QualityFilter, QualityParams};
use socialteach_formats::coco::CocoGroundTruth;
use socialteach_formats::session::Session;
use socialteach_formats::FormatError;
use socialteach_types::BBox;

use crate::Result;

/// How the boxes are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The distance-based baseline (iCub's dispBlobber: the closest depth blob).
    Distance,
    /// The hand-seeded extractor, given the teacher and the holding hand from the session's
    /// per-frame truth.
    Hand,
}

/// What to annotate and how.
#[derive(Debug, Clone, Copy)]
pub struct Options<'a> {
    /// The method.
    pub method: Method,
    /// `Some(n)`: n frames spread evenly over the session instead of all (n >= 1).
    pub sample: Option<usize>,
    /// Through the teaching loop's quality filter (frames in order); rejected boxes dropped.
    pub filter: bool,
    /// Every annotated frame drawn into this folder (truth green, the box and mask red);
    /// frames that miss the truth (IoU < 0.5, or no box) named `fail-...`.
    pub draw: Option<&'a Path>,
}

/// One box found: the frame and the box.
#[derive(Debug, Clone, Serialize)]
pub struct Found {
    /// The frame's id.
    pub frame_id: u64,
    /// The box.
    pub bbox: BBox,
}

/// A frame drawn as missing the truth.
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    /// The frame's id.
    pub frame_id: u64,
    /// The best IoU with the truth (`None`: no box).
    pub iou: Option<f64>,
    /// The drawing's file name.
    pub png: String,
}

/// What annotating the session gave.
#[derive(Debug, Clone)]
pub struct Annotated {
    /// The frames annotated (ids, in order).
    pub frame_ids: Vec<u64>,
    /// The boxes kept.
    pub found: Vec<Found>,
    /// Frames without a box from the method (the baseline's "no blob").
    pub no_box: usize,
    /// Frames the hand extractor skipped, by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Boxes the quality filter rejected, by reason.
    pub rejected: BTreeMap<&'static str, usize>,
    /// With drawing: the frames that missed the truth.
    pub failures: Vec<Failure>,
}

/// Annotates `session` as `opts` says.
pub fn annotate_session(session: &Session, opts: Options<'_>) -> Result<Annotated> {
    let gt = session.read_ground_truth()?;
    let n = session.len();
    let picks: Vec<usize> = match opts.sample {
        Some(0) => {
            return Err(socialteach_types::params::ParamError::new(
                "sample (--sample)",
                0,
                "must be at least 1",
            )
            .into())
        }
        Some(k) if k < n => (0..k).map(|i| i * n / k).collect(),
        _ => (0..n).collect(),
    };
    if let Some(dir) = opts.draw {
        std::fs::create_dir_all(dir).map_err(|e| crate::ExperimentError::io(dir, e))?;
    }
    let mut quality = QualityFilter::new(QualityParams::default());
    let mut blobber = DispBlobber::new(DispBlobberParams::default());
    let hand_params = HandParams::default();
    let mut out = Annotated {
        frame_ids: Vec::new(),
        found: Vec::new(),
        no_box: 0,
        skipped: BTreeMap::new(),
        rejected: BTreeMap::new(),
        failures: Vec::new(),
    };
    for &i in &picks {
        let frame = session.read_frame(i)?;
        out.frame_ids.push(frame.id);
        let found = match opts.method {
            Method::Distance => blobber.run(&frame.depth).map(|b| (b.bbox, b.mask)),
            Method::Hand => {
                let Some(truth) = socialteach_social::session::read_truth(session, i)? else {
                    return Err(FormatError::new(
                        session.root(),
                        format!("frames[{i}].truth"),
                        "the hand-seeded extractor needs the teacher and the holding hand from per-frame truth files, and this frame has none (use --method distance)",
                    )
                    .into());
                };
                let skeletons = session.read_skeletons(i)?;
                match truth.teacher_skeleton_index.and_then(|t| skeletons.get(t)) {
                    None => {
                        *out.skipped
                            .entry("teacher_not_detected".into())
                            .or_default() += 1;
                        None
                    }
                    Some(t) => match socialteach_annotate::hand::extract(
                        &frame.intrinsics,
                        &frame.rgb,
                        &frame.depth,
                        t,
                        truth.holding_hand,
                        &hand_params,
                    ) {
                        Ok(e) => Some((e.bbox, e.mask)),
                        Err(why) => {
                            *out.skipped.entry(format!("{why:?}")).or_default() += 1;
                            None
                        }
                    },
                }
            }
        };
        let found = match found {
            Some((b, mask)) if opts.filter => {
                match quality.check(
                    &frame.intrinsics,
                    &frame.depth,
                    &b,
                    &mask,
                    frame.timestamp_s,
                ) {
                    Ok(_) => Some((b, mask)),
                    Err(why) => {
                        *out.rejected.entry(why.name()).or_default() += 1;
                        None
                    }
                }
            }
            Some(f) => Some(f),
            None => {
                out.no_box += 1;
                None
            }
        };
        if let Some(dir) = opts.draw {
            let truth: Vec<BBox> = gt
                .iter()
                .flat_map(|gt| gt.annotations.iter())
                .filter(|x| x.image_id == frame.id)
                .filter_map(|x| BBox::from_xywh(x.bbox[0], x.bbox[1], x.bbox[2], x.bbox[3]).ok())
                .collect();
            let iou = found
                .as_ref()
                .map(|(b, _)| truth.iter().map(|t| t.iou(b)).fold(0.0f64, f64::max));
            let fail = !truth.is_empty() && iou.is_none_or(|v| v < 0.5);
            let name = format!(
                "{}frame-{:06}.png",
                if fail { "fail-" } else { "" },
                frame.id
            );
            if fail {
                out.failures.push(Failure {
                    frame_id: frame.id,
                    iou,
                    png: name.clone(),
                });
            }
            let img = crate::frames::annotated_frame(
                &frame.rgb,
                &truth,
                found.as_ref().map(|(b, _)| b),
                found.as_ref().map(|(_, m)| m),
            );
            crate::frames::save_png(img, &dir.join(&name))?;
        }
        if let Some((b, _)) = found {
            out.found.push(Found {
                frame_id: frame.id,
                bbox: b,
            });
        }
    }
    Ok(out)
}

/// `gt` restricted to the frames `frame_ids` (for evaluating a sample).
pub fn restrict(mut gt: CocoGroundTruth, frame_ids: &[u64]) -> CocoGroundTruth {
    let keep: std::collections::HashSet<u64> = frame_ids.iter().copied().collect();
    gt.images.retain(|i| keep.contains(&i.id));
    gt.annotations.retain(|x| keep.contains(&x.image_id));
    gt
}
