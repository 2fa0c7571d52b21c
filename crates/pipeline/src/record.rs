//! Acquisition into the crash-safe store: each frame of a source goes through the teaching
//! loop and is committed with its skeletons, its annotation and its events. After a crash the
//! store keeps every committed frame; `record` replays the committed part of the source
//! through the loop (nothing is written; the annotations must come out the same) to restore
//! the loop's state, and continues with the next frame.

use serde::Serialize;
use socialteach_formats::store::{Record, Store, StoredAnnotation};
use socialteach_social::SocialCues;

use crate::machine::MachineParams;
use crate::teach::{FrameSource, Method, ScriptedTeacher, Stepper};
use crate::{PipelineError, Result};

/// What a recording run did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecordSummary {
    /// Frames already in the store when this run began (replayed, not written).
    pub resumed_after: usize,
    /// Frames this run committed.
    pub committed: usize,
    /// Annotations collected.
    pub annotations: usize,
    /// Frames in the store at the end.
    pub frames_in_store: usize,
}

/// How the loop runs while recording.
#[derive(Clone, Copy, Debug)]
pub struct RecordConfig {
    /// How the robot segments the shown object.
    pub method: Method,
    /// The state machine's parameters.
    pub machine: MachineParams,
    /// Stop after this many source frames (counting those already stored).
    pub max_frames: Option<usize>,
}

/// Records `source` into `store` from where the store stands. `on_commit` hears of every
impl socialteach_types::params::ParamGuard for RecordConfig {
    type Checked = ();

    /// The machine's parameters; a frame limit of at least 1.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        self.machine.check()?;
        if let Some(n) = self.max_frames {
            socialteach_types::params::at_least("max_frames (--max-frames)", n, 1)?;
        }
        Ok(())
    }
}

/// committed frame (after it is durable).
pub fn record(
    source: &dyn FrameSource,
    cues: &mut SocialCues,
    store: &mut Store,
    config: &RecordConfig,
    teacher: &mut ScriptedTeacher,
    on_commit: &mut dyn FnMut(&Record),
) -> Result<RecordSummary> {
    cues.reset();
    let mut stepper = Stepper::new(config.method, config.machine);
    let max_frames = config.max_frames;
    let done = store.records().len();
    if done > source.len() {
        return Err(PipelineError::StoreAhead {
            done,
            source_len: source.len(),
        });
    }
    let mut sum = RecordSummary {
        resumed_after: done,
        ..RecordSummary::default()
    };
    let end = max_frames.map_or(source.len(), |m| m.min(source.len()));
    for i in 0..end {
        let (frame, skeletons, faces) = source.frame(i)?;
        let (_, out) = stepper.step_scripted(cues, &frame, &skeletons, &faces, teacher)?;
        let annotation = out.annotation.map(|a| StoredAnnotation {
            frame_id: a.frame_id,
            label: a.label,
            bbox: a.bbox,
        });
        if i < done {
            // Already committed: the replay must agree with what was stored.
            let r = &store.records()[i];
            if r.frame.id != frame.id || r.annotation != annotation {
                return Err(PipelineError::ReplayDiffers {
                    store: store.root().to_path_buf(),
                    frame: i,
                    replayed: frame.id,
                    recorded: r.frame.id,
                });
            }
            continue;
        }
        let events = out
            .events
            .iter()
            .map(|e| serde_json::to_value(e).unwrap_or_default())
            .collect();
        let has = annotation.is_some();
        store.commit(&frame, &skeletons, annotation, events)?;
        sum.committed += 1;
        sum.annotations += usize::from(has);
        if let Some(r) = store.records().last() {
            on_commit(r);
        }
    }
    sum.frames_in_store = store.records().len();
    Ok(sum)
}
