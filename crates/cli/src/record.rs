//! `socialteach record`: acquisition into the crash-safe store, resumable after a crash.

use std::path::PathBuf;

use clap::Args;
use socialteach_formats::session::Session;
use socialteach_formats::store::Store;
use socialteach_pipeline::machine::MachineParams;
use socialteach_pipeline::record::{record, RecordConfig};
use socialteach_pipeline::teach::{Method, ScriptedTeacher};

use crate::args::CueArgs;
use crate::{bad, Failure};

#[derive(Args)]
pub struct RecordArgs {
    /// The frames to acquire (a recorded or simulated session, played frame by frame).
    #[arg(long = "from")]
    source: PathBuf,
    #[command(flatten)]
    cues: CueArgs,
    /// The store folder; if it holds an interrupted recording, it is recovered and resumed.
    #[arg(long)]
    out: PathBuf,
    /// `ours` or `distance`.
    #[arg(long, default_value = "ours")]
    method: String,
    /// The object's label the scripted teacher names; default: the source's one category.
    #[arg(long)]
    label: Option<String>,
    /// Seconds between the robot's greeting and the teacher's words.
    #[arg(long, default_value_t = 1.0)]
    say_delay: f64,
    /// Stop after this many source frames.
    #[arg(long)]
    max_frames: Option<usize>,
    /// Also write the recorded session as a ROS 2 recording (MCAP, `ros2` profile: colour,
    /// aligned depth and camera info on realsense2_camera's topics) to this file.
    #[arg(long, value_name = "FILE")]
    mcap: Option<PathBuf>,
}

pub fn run(a: RecordArgs) -> Result<(), Failure> {
    let method: Method = a.method.parse().map_err(bad)?;
    let source = Session::open(&a.source)?;
    let label = match a.label {
        Some(l) => l,
        None => match source.read_ground_truth()? {
            Some(gt) if gt.categories.len() == 1 => gt.categories[0].name.clone(),
            _ => {
                return Err(bad(
                    "the source has no single ground-truth category: give --label",
                ))
            }
        },
    };
    let (mut cues, _) = a.cues.load()?;
    let (mut store, recovery) = Store::open_or_create(
        &a.out,
        &source.manifest.name,
        Some("socialteach record"),
        source.manifest.intrinsics,
    )?;
    eprintln!("{}", serde_json::json!({ "recovered": recovery }));
    let mut teacher = ScriptedTeacher::new(&label, a.say_delay);
    let config = RecordConfig {
        method,
        machine: MachineParams::default(),
        max_frames: a.max_frames,
    };
    socialteach_types::params::ParamGuard::check(&config)?;
    let sum = record(
        &source,
        &mut cues,
        &mut store,
        &config,
        &mut teacher,
        &mut |r| {
            // Printed only once the frame is durable: what this line reports survives a crash.
            // A reader that went away ends the command here, quietly: the store is consistent
            // after every commit, and running the command again resumes.
            outln!(
                "{}",
                serde_json::json!({ "committed": r.frame.id, "annotation": r.annotation.is_some() })
            );
        },
    )?;
    store.close()?;
    if let Some(m) = &a.mcap {
        let topics = socialteach_ros2::bag::Topics::default();
        let written = crate::ros2::export(&a.out, m, &topics)?;
        outln!("{}", serde_json::json!({ "mcap": written }));
    }
    outln!("{}", serde_json::json!({ "summary": sum }));
    Ok(())
}
