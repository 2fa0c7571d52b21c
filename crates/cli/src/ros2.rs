//! `socialteach import --mcap`, `export --format mcap`, `record --mcap`: ROS 2 recordings
//! (MCAP, `ros2` profile) in and out.

use std::path::{Path, PathBuf};

use clap::Args;
use socialteach_formats::session::Session;
use socialteach_ros2::bag::{self, Topics};

use crate::Failure;

/// The topics of a ROS 2 recording, defaulting to realsense2_camera 4.x's with aligned depth.
#[derive(Args, Clone)]
pub struct TopicArgs {
    /// Colour images (`sensor_msgs/Image`: rgb8, bgr8, rgba8, bgra8, mono8).
    #[arg(long, default_value = "/camera/camera/color/image_raw")]
    color: String,
    /// Depth aligned to the colour images (`sensor_msgs/Image`: 16UC1 or mono16 millimetres,
    /// 32FC1 metres).
    #[arg(
        long,
        default_value = "/camera/camera/aligned_depth_to_color/image_raw"
    )]
    depth: String,
    /// The colour camera's `sensor_msgs/CameraInfo` (the intrinsics).
    #[arg(long, default_value = "/camera/camera/color/camera_info")]
    camera_info: String,
}

impl TopicArgs {
    pub(crate) fn topics(&self) -> Topics {
        Topics {
            color: self.color.clone(),
            depth: self.depth.clone(),
            camera_info: self.camera_info.clone(),
        }
    }
}

#[derive(Args)]
pub struct ImportArgs {
    /// A ROS 2 recording: a rosbag2 folder (metadata.yaml, MCAP storage) or a bare .mcap file.
    #[arg(long)]
    mcap: PathBuf,
    /// The session folder to write (must not exist).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    topics: TopicArgs,
}

pub fn import(a: ImportArgs) -> Result<(), Failure> {
    let sum = bag::import(&a.mcap, &a.out, &a.topics.topics())?;
    let text = serde_json::to_string_pretty(&sum).map_err(|e| Failure::other(e.to_string()))?;
    outln!("{text}");
    Ok(())
}

/// Writes the session at `session` as an MCAP file at `out`; the summary as JSON.
pub(crate) fn export(
    session: &Path,
    out: &Path,
    topics: &Topics,
) -> Result<serde_json::Value, Failure> {
    let s = Session::open(session)?;
    let sum = bag::export(&s, out, topics)?;
    serde_json::to_value(sum).map_err(|e| Failure::other(e.to_string()))
}
