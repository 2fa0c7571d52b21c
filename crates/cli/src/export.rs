//! `socialteach export`: a session's images with its boxes as a COCO dataset or a YOLO dataset,
//! so the automatically labelled frames can train other detectors.
//!
//! Boxes come from the session's ground truth, or from `--annotations`: COCO results (what
//! `socialteach annotate` writes) or the loop's `annotations.json` (`socialteach run`).

use std::path::PathBuf;

use clap::Args;
use socialteach_formats::export::{self, Boxes, Layout};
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

pub fn run(a: ExportArgs) -> Result<(), Failure> {
    if a.format == "mcap" {
        let sum = crate::ros2::export(&a.session, &a.out, &a.topics.topics())?;
        outln!("{sum}");
        return Ok(());
    }
    let layout = match a.format.as_str() {
        "coco" => Layout::Coco,
        "yolo" => Layout::Yolo,
        other => {
            return Err(bad(format!(
                "--format {other}: expected coco, yolo or mcap"
            )))
        }
    };
    let s = Session::open(&a.session)?;
    let boxes = match &a.annotations {
        Some(path) => Boxes::File {
            path,
            min_score: a.min_score,
        },
        None => Boxes::Truth,
    };
    let data = export::dataset(&s, boxes)?;
    let summary = export::write_dataset(&s, &data, layout, &a.out)?;
    outln!(
        "{}",
        serde_json::to_string_pretty(&summary).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}
