//! The simulator as a [`Scene`]: every frame is rendered with the camera where the robot's
//! gaze controller has brought it by that frame's time, and the teacher looks at the object
//! once they have named it. The truth of every frame the robot saw is kept (the COCO boxes,
//! and per frame the truth file), and the frames themselves are written as a
//! session only when asked (`keep_frames`): the demo learns from the frames as they come.

use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use socialteach_formats::coco::CocoGroundTruth;
use socialteach_formats::session::SessionWriter;
use socialteach_sim::{GroundTruthBuilder, Look, SimConfig, Teaching, FPS};
use socialteach_social::session::FrameTruth;
use socialteach_types::BBox;

use crate::profile::{part, Profile};
use crate::ExperimentError;
use socialteach_pipeline::machine::Command;
use socialteach_pipeline::teach::{FrameData, Scene};
use socialteach_pipeline::{PipelineError, Result};

/// A simulated teaching sequence as a [`Scene`]: the camera follows the robot's gaze, the
/// teacher hears what the robot said, the truth of every frame seen is kept, and the frames are
/// written as a session when asked.
pub struct SimScene<'p> {
    teaching: Teaching,
    writer: Option<SessionWriter>,
    gt: GroundTruthBuilder,
    /// One JSON line per frame: id, time, the truth file (phase, people, faces, object).
    truth_lines: Vec<u8>,
    truth_file: PathBuf,
    profile: &'p Profile,
    /// The latest frame's id and the object's true box in it, for a learner that wants it.
    object_box: ObjectBox,
}

/// The latest frame's id and the object's true box in it, shared with a learner.
pub type ObjectBox = Rc<Cell<Option<(u64, BBox)>>>;

impl std::fmt::Debug for SimScene<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimScene")
            .field("teaching", &self.teaching)
            .field("keeps_frames", &self.writer.is_some())
            .finish_non_exhaustive()
    }
}

impl<'p> SimScene<'p> {
    /// A new sequence whose truth goes to `truth_file` (JSON lines) at the end, and, when
    /// `frames_to` is given, whose frames are written there as a session (which must not hold
    /// one already). Rendering and writing are timed into `profile`.
    pub fn create(
        config: &SimConfig,
        frames_to: Option<&Path>,
        truth_file: &Path,
        name: &str,
        profile: &'p Profile,
    ) -> Result<Self> {
        let teaching = Teaching::new(config).map_err(PipelineError::scene)?;
        let writer = match frames_to {
            Some(out) => Some(SessionWriter::create(
                out,
                name,
                Some("simulator, closed loop"),
                teaching.intrinsics(),
            )?),
            None => None,
        };
        Ok(Self {
            teaching,
            writer,
            gt: GroundTruthBuilder::new(config.object.name),
            truth_lines: Vec::new(),
            truth_file: truth_file.to_path_buf(),
            profile,
            object_box: Rc::default(),
        })
    }

    /// Where the object's true box of the latest frame is published (its id and the box,
    /// when at least 30 pixels of the object are in view).
    pub fn object_box(&self) -> ObjectBox {
        self.object_box.clone()
    }

    /// Which hand holds the object.
    pub fn holding_hand(&self) -> &'static str {
        self.teaching.holding_hand()
    }

    /// Writes the truth (and the session's ground truth and manifest, when frames are
    /// written); gives the ground truth of every frame seen.
    pub fn finish(self) -> Result<CocoGroundTruth> {
        let gt = self.gt.finish();
        if let Some(mut w) = self.writer {
            w.set_ground_truth(&gt)?;
            w.finish()?;
        }
        write_file(&self.truth_file, &self.truth_lines)?;
        Ok(gt)
    }
}

/// Writes `bytes` to `path` atomically (a crash leaves the old file or the new one).
fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| PipelineError::scene(ExperimentError::io(path, e));
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io)?;
    }
    socialteach_types::fs::write_atomic(path, bytes).map_err(io)
}

impl Scene for SimScene<'_> {
    fn len(&self) -> usize {
        self.teaching.len()
    }

    fn frame(
        &mut self,
        i: usize,
        gaze: &dyn Fn(f64) -> (f64, f64),
        said: Option<&Command>,
    ) -> Result<FrameData> {
        if matches!(said, Some(Command::ThisIs(_))) {
            self.teaching.named();
        }
        let (azimuth_deg, elevation_deg) = gaze(i as f64 / FPS);
        let profile = self.profile;
        let f = profile
            .time(part::RENDER, || {
                self.teaching.step(Look {
                    azimuth_deg,
                    elevation_deg,
                })
            })
            .map_err(PipelineError::scene)?
            .ok_or_else(|| {
                PipelineError::scene(ExperimentError::SceneOrder {
                    asked: i,
                    next: "after the last".into(),
                })
            })?;
        if f.frame.id != i as u64 {
            return Err(PipelineError::scene(ExperimentError::SceneOrder {
                asked: i,
                next: format!("frame {} next", f.frame.id),
            }));
        }
        if let Some(w) = self.writer.as_mut() {
            profile.time(part::WRITE, || {
                w.add_frame_with_truth(&f.frame, Some(&f.skeletons), Some(&f.truth), Some(&f.mask))
            })?;
        }
        self.gt.add(&f);
        self.object_box.set(f.object.map(|(b, _)| (f.frame.id, b)));
        let line = serde_json::json!({
            "id": f.frame.id,
            "timestamp_s": f.frame.timestamp_s,
            "truth": &f.truth,
        });
        serde_json::to_writer(&mut self.truth_lines, &line)
            .map_err(|e| PipelineError::scene(ExperimentError::io(&self.truth_file, e.into())))?;
        self.truth_lines.push(b'\n');
        let truth: FrameTruth = serde_json::from_value(f.truth).map_err(|source| {
            PipelineError::scene(ExperimentError::SceneTruth { frame: i, source })
        })?;
        let faces = truth.faces(f.skeletons.len());
        Ok((f.frame, f.skeletons, faces))
    }
}
