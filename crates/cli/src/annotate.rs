//! `socialteach annotate`: automatic ground truth for a session, as COCO results JSON.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use socialteach_annotate::distance::{DispBlobber, DispBlobberParams};
use socialteach_annotate::hand::Hand;
use socialteach_annotate::quality::{QualityFilter, QualityParams};
use socialteach_formats::session::Session;
use socialteach_types::BBox;

use crate::Failure;

#[derive(Clone, Copy, ValueEnum)]
pub enum Method {
    /// The distance-based baseline (iCub's dispBlobber: the closest depth blob).
    Distance,
    /// The hand-seeded extractor (the paper's). Until the social-cue modules exist it takes the
    /// teacher's skeleton and the holding hand from the session's truth files (simulated
    /// sessions), i.e. it is evaluated with perfect social cues.
    Hand,
}

#[derive(Args)]
pub struct AnnotateArgs {
    #[arg(long)]
    session: PathBuf,
    #[arg(long, value_enum)]
    method: Method,
    /// COCO results JSON to write (image_id = frame id, score 1).
    #[arg(long)]
    out: PathBuf,
    /// Annotate N frames spread evenly over the session instead of all.
    #[arg(long)]
    sample: Option<usize>,
    /// Also write the session's ground truth restricted to the annotated frames (for
    /// `socialteach eval`).
    #[arg(long)]
    gt_out: Option<PathBuf>,
    /// Pass the annotations through the quality filter of the teaching loop (size at depth,
    /// depth spread, jumps; frames in order) and drop the rejected ones; the summary counts
    /// each reason and the rejection rate.
    #[arg(long)]
    filter: bool,
    /// Draw every annotated frame into DIR as PNG (ground truth green, the annotation and its
    /// mask red); frames whose annotation misses the truth (IoU < 0.5, or none) are named
    /// `fail-...` and listed in the summary with their IoU.
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
}

pub fn run(a: AnnotateArgs) -> Result<(), Failure> {
    let session = Session::open(&a.session)?;
    let gt = session.read_ground_truth()?;
    let category = gt
        .as_ref()
        .and_then(|gt| gt.categories.first().map(|c| c.id))
        .unwrap_or(1);
    let n = session.len();
    let picks: Vec<usize> = match a.sample {
        Some(0) => return Err(Failure::bad_input("--sample must be at least 1".into())),
        Some(k) if k < n => (0..k).map(|i| i * n / k).collect(),
        _ => (0..n).collect(),
    };
    if let Some(dir) = &a.draw {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::other(format!("{}: {e}", dir.display())))?;
    }
    let mut quality = QualityFilter::new(QualityParams::default());
    let mut rejected = std::collections::BTreeMap::<&'static str, usize>::new();
    let mut failures = Vec::new();
    let mut blobber = DispBlobber::new(DispBlobberParams::default());
    let hand_params = socialteach_annotate::hand::HandParams::default();
    let mut skips = std::collections::BTreeMap::<String, usize>::new();
    let mut dets = Vec::new();
    let mut images = Vec::new();
    let mut missed = 0usize;
    for &i in &picks {
        let frame = session.read_frame(i)?;
        images.push(frame.id);
        let found = match a.method {
            Method::Distance => blobber.run(&frame.depth).map(|b| (b.bbox, b.mask)),
            Method::Hand => {
                let entry = &session.manifest.frames[i];
                let rel = entry.truth.as_ref().ok_or_else(|| {
                    Failure::bad_input(format!(
                        "{}: frame {}: --method hand needs the teacher and the holding hand; without the social-cue modules they come from per-frame truth files, and this session has none",
                        a.session.display(),
                        entry.id
                    ))
                })?;
                let path = session.path(rel);
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
                let truth: serde_json::Value = serde_json::from_str(&text)
                    .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
                let skeletons = session.read_skeletons(i)?;
                let teacher = truth["teacher_skeleton_index"]
                    .as_u64()
                    .and_then(|t| skeletons.get(t as usize));
                let hand = if truth["holding_hand"] == "left" {
                    Hand::Left
                } else {
                    Hand::Right
                };
                match teacher {
                    None => {
                        *skips.entry("teacher_not_detected".into()).or_default() += 1;
                        None
                    }
                    Some(t) => match socialteach_annotate::hand::extract(
                        &frame.intrinsics,
                        &frame.rgb,
                        &frame.depth,
                        t,
                        hand,
                        &hand_params,
                    ) {
                        Ok(e) => Some((e.bbox, e.mask)),
                        Err(why) => {
                            *skips.entry(format!("{why:?}")).or_default() += 1;
                            None
                        }
                    },
                }
            }
        };
        let found = match found {
            Some((b, mask)) if a.filter => {
                match quality.check(
                    &frame.intrinsics,
                    &frame.depth,
                    &b,
                    &mask,
                    frame.timestamp_s,
                ) {
                    Ok(_) => Some((b, mask)),
                    Err(why) => {
                        *rejected.entry(why.name()).or_default() += 1;
                        None
                    }
                }
            }
            other => other,
        };
        if let Some(dir) = &a.draw {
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
                failures.push(serde_json::json!({"frame_id": frame.id, "iou": iou, "png": name}));
            }
            let img = socialteach_experiment::report::annotated_frame(
                &frame.rgb,
                &truth,
                found.as_ref().map(|(b, _)| b),
                found.as_ref().map(|(_, m)| m),
            );
            let path = dir.join(&name);
            socialteach_experiment::report::save_png(img, &path)
                .map_err(|e| Failure::other(format!("{}: {e}", path.display())))?;
        }
        match found.map(|(b, _)| b) {
            Some(b) => dets.push(serde_json::json!({
                "image_id": frame.id,
                "category_id": category,
                "bbox": b.to_xywh(),
                "score": 1.0,
            })),
            None => missed += 1,
        }
    }
    let kept = dets.len();
    let rejected_total: usize = rejected.values().sum();
    if let Some(path) = &a.gt_out {
        let Some(mut gt) = gt else {
            return Err(Failure::bad_input(format!(
                "{}: the session has no ground truth for --gt-out",
                a.session.display()
            )));
        };
        let keep: std::collections::HashSet<u64> = images.iter().copied().collect();
        gt.images.retain(|i| keep.contains(&i.id));
        gt.annotations.retain(|x| keep.contains(&x.image_id));
        let text = serde_json::to_string(&gt).map_err(|e| Failure::other(e.to_string()))?;
        socialteach_types::fs::write_atomic(path, text.as_bytes())
            .map_err(|e| Failure::other(format!("{}: {e}", path.display())))?;
    }
    let text = serde_json::to_string(&dets).map_err(|e| Failure::other(e.to_string()))?;
    socialteach_types::fs::write_atomic(&a.out, text.as_bytes())
        .map_err(|e| Failure::other(format!("{}: {e}", a.out.display())))?;
    outln!(
        "{}",
        serde_json::json!({
            "frames": picks.len(),
            "annotated": kept,
            "no_blob": missed - rejected_total,
            "skipped": skips,
            "filter": a.filter.then(|| serde_json::json!({
                "rejected": rejected,
                "rejection_rate": if kept + rejected_total > 0 { rejected_total as f64 / (kept + rejected_total) as f64 } else { 0.0 },
            })),
            "failures": a.draw.as_ref().map(|_| failures),
            "frame_ids": images,
            "out": a.out.display().to_string(),
        })
    );
    Ok(())
}
