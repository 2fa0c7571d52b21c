//! `socialteach annotate`: automatic ground truth for a session, as COCO results JSON.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use socialteach_experiment::annotation::{self, Options};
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
    let result = annotation::annotate_session(
        &session,
        Options {
            method: match a.method {
                Method::Distance => annotation::Method::Distance,
                Method::Hand => annotation::Method::Hand,
            },
            sample: a.sample,
            filter: a.filter,
            draw: a.draw.as_deref(),
        },
    )?;
    let gt = session.read_ground_truth()?;
    let category = gt
        .as_ref()
        .and_then(|gt| gt.categories.first().map(|c| c.id))
        .unwrap_or(1);
    if let Some(path) = &a.gt_out {
        let Some(gt) = gt else {
            return Err(Failure::bad_input(format!(
                "{}: the session has no ground truth for --gt-out",
                a.session.display()
            )));
        };
        let gt = annotation::restrict(gt, &result.frame_ids);
        let text = serde_json::to_string(&gt).map_err(|e| Failure::other(e.to_string()))?;
        socialteach_types::fs::write_atomic(path, text.as_bytes())
            .map_err(|e| Failure::other(format!("{}: {e}", path.display())))?;
    }
    let dets: Vec<serde_json::Value> = result
        .found
        .iter()
        .map(|f| {
            serde_json::json!({
                "image_id": f.frame_id,
                "category_id": category,
                "bbox": f.bbox.to_xywh(),
                "score": 1.0,
            })
        })
        .collect();
    let text = serde_json::to_string(&dets).map_err(|e| Failure::other(e.to_string()))?;
    socialteach_types::fs::write_atomic(&a.out, text.as_bytes())
        .map_err(|e| Failure::other(format!("{}: {e}", a.out.display())))?;
    let kept = result.found.len();
    let rejected_total: usize = result.rejected.values().sum();
    outln!(
        "{}",
        serde_json::json!({
            "frames": result.frame_ids.len(),
            "annotated": kept,
            "no_blob": result.no_box,
            "skipped": result.skipped,
            "filter": a.filter.then(|| serde_json::json!({
                "rejected": result.rejected,
                "rejection_rate": if kept + rejected_total > 0 { rejected_total as f64 / (kept + rejected_total) as f64 } else { 0.0 },
            })),
            "failures": a.draw.as_ref().map(|_| &result.failures),
            "frame_ids": result.frame_ids,
            "out": a.out.display().to_string(),
        })
    );
    Ok(())
}
