//! The simulator as a [`Scene`]: every frame is rendered with the camera where the robot's
//! gaze controller has brought it by that frame's time, the teacher looks at the object once
//! they have named it, and every frame the robot saw is written as a session (with its truth),
//! so that annotation quality, detector training and the report read what this robot saw.

use std::path::Path;

use socialteach_formats::session::SessionWriter;
use socialteach_sim::{GroundTruthBuilder, Look, SimConfig, Teaching, FPS};
use socialteach_social::session::FrameTruth;

use crate::ExperimentError;
use socialteach_pipeline::machine::Command;
use socialteach_pipeline::teach::{FrameData, Scene};
use socialteach_pipeline::{PipelineError, Result};

/// A simulated teaching sequence as a [`Scene`]: the camera follows the robot's gaze, the
/// teacher hears what the robot said, and every frame seen is written as a session.
#[derive(Debug)]
pub struct SimScene {
    teaching: Teaching,
    writer: SessionWriter,
    gt: GroundTruthBuilder,
}

impl SimScene {
    /// A new sequence whose frames are written to the session folder `out` (which must not
    /// hold one already).
    pub fn create(config: &SimConfig, out: &Path, name: &str) -> Result<Self> {
        let teaching = Teaching::new(config).map_err(PipelineError::scene)?;
        let writer = SessionWriter::create(
            out,
            name,
            Some("simulator, closed loop"),
            teaching.intrinsics(),
        )?;
        Ok(Self {
            teaching,
            writer,
            gt: GroundTruthBuilder::new(config.object.name),
        })
    }

    /// Which hand holds the object.
    pub fn holding_hand(&self) -> &'static str {
        self.teaching.holding_hand()
    }

    /// Writes the ground truth and the manifest.
    pub fn finish(mut self) -> Result<()> {
        self.writer.set_ground_truth(&self.gt.finish())?;
        self.writer.finish()?;
        Ok(())
    }
}

impl Scene for SimScene {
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
        let f = self
            .teaching
            .step(Look {
                azimuth_deg,
                elevation_deg,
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
        self.writer.add_frame_with_truth(
            &f.frame,
            Some(&f.skeletons),
            Some(&f.truth),
            Some(&f.mask),
        )?;
        self.gt.add(&f);
        let truth: FrameTruth = serde_json::from_value(f.truth).map_err(|source| {
            PipelineError::scene(ExperimentError::SceneTruth { frame: i, source })
        })?;
        let faces = truth.faces(f.skeletons.len());
        Ok((f.frame, f.skeletons, faces))
    }
}
