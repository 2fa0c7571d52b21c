//! `socialteach annotate`: automatic ground truth for a session, as COCO results JSON.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use socialteach_annotate::distance::{DispBlobber, DispBlobberParams};
use socialteach_annotate::hand::Hand;
use socialteach_formats::session::Session;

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
}

pub fn run(a: AnnotateArgs) -> Result<(), Failure> {
    let session = Session::open(&a.session).map_err(|e| Failure::bad_input(e.to_string()))?;
    let gt = session
        .read_ground_truth()
        .map_err(|e| Failure::bad_input(e.to_string()))?;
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
    let mut blobber = DispBlobber::new(DispBlobberParams::default());
    let hand_params = socialteach_annotate::hand::HandParams::default();
    let mut skips = std::collections::BTreeMap::<String, usize>::new();
    let mut dets = Vec::new();
    let mut images = Vec::new();
    let mut missed = 0usize;
    for &i in &picks {
        let frame = session
            .read_frame(i)
            .map_err(|e| Failure::bad_input(e.to_string()))?;
        images.push(frame.id);
        let bbox = match a.method {
            Method::Distance => blobber.run(&frame.depth).map(|b| b.bbox),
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
                let skeletons = session
                    .read_skeletons(i)
                    .map_err(|e| Failure::bad_input(e.to_string()))?;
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
                        Ok(e) => Some(e.bbox),
                        Err(why) => {
                            *skips.entry(format!("{why:?}")).or_default() += 1;
                            None
                        }
                    },
                }
            }
        };
        match bbox {
            Some(b) => dets.push(serde_json::json!({
                "image_id": frame.id,
                "category_id": category,
                "bbox": b.to_xywh(),
                "score": 1.0,
            })),
            None => missed += 1,
        }
    }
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
        std::fs::write(path, text)
            .map_err(|e| Failure::other(format!("{}: {e}", path.display())))?;
    }
    let text = serde_json::to_string(&dets).map_err(|e| Failure::other(e.to_string()))?;
    std::fs::write(&a.out, text)
        .map_err(|e| Failure::other(format!("{}: {e}", a.out.display())))?;
    println!(
        "{}",
        serde_json::json!({"frames": picks.len(), "annotated": dets.len(), "no_blob": missed, "skipped": skips, "frame_ids": images, "out": a.out.display().to_string()})
    );
    Ok(())
}
