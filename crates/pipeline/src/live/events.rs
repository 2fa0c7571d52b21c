//! The loop's event log, `events.jsonl`: one JSON line per event, flushed once per frame.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::teach::LogEvent;
use crate::{PipelineError, Result};

/// Where the loop's events go (nowhere without an output folder).
pub(crate) struct EventLog {
    file: Option<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
}

impl EventLog {
    pub(crate) fn open(out: Option<&Path>) -> Result<Self> {
        let Some(dir) = out else {
            return Ok(Self {
                file: None,
                path: PathBuf::new(),
            });
        };
        std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
        let path = dir.join("events.jsonl");
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| PipelineError::io(&path, e))?;
        Ok(Self {
            file: Some(std::io::BufWriter::new(f)),
            path,
        })
    }

    pub(crate) fn write(&mut self, events: &[LogEvent]) -> Result<()> {
        if let Some(f) = &mut self.file {
            for e in events {
                let line = serde_json::to_string(e)
                    .map_err(|e| PipelineError::io(&self.path, e.into()))?;
                writeln!(f, "{line}").map_err(|e| PipelineError::io(&self.path, e))?;
            }
            // One flush per frame: a crash loses at most the frame being processed.
            f.flush().map_err(|e| PipelineError::io(&self.path, e))?;
        }
        Ok(())
    }

    /// Writes one event of the loop itself (not of the state machine) at time `t` (s).
    pub(crate) fn event(
        &mut self,
        t: f64,
        frame: u64,
        kind: &str,
        detail: serde_json::Value,
    ) -> Result<()> {
        self.write(&[LogEvent {
            t_ms: (t * 1000.0).round() as i64,
            frame,
            kind: kind.into(),
            detail,
        }])
    }
}

/// The detections sent, `detections.jsonl`: one JSON line per frame whose detections went out
/// (`{"frame", "t", "detections": [{"bbox": [x_min, y_min, x_max, y_max], "score", "label"}]}`),
/// flushed per line, so that what the robot detected can be evaluated afterwards.
pub(crate) struct DetectionLog {
    file: Option<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
}

impl DetectionLog {
    pub(crate) fn open(out: Option<&Path>) -> Result<Self> {
        let Some(dir) = out else {
            return Ok(Self {
                file: None,
                path: PathBuf::new(),
            });
        };
        std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
        let path = dir.join("detections.jsonl");
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| PipelineError::io(&path, e))?;
        Ok(Self {
            file: Some(std::io::BufWriter::new(f)),
            path,
        })
    }

    /// Writes the detections (score > 0, as sent) of frame `frame` at time `t` (s).
    pub(crate) fn write(
        &mut self,
        frame: u64,
        t: f64,
        dets: &[socialteach_types::Detection],
    ) -> Result<()> {
        let Some(f) = &mut self.file else {
            return Ok(());
        };
        let list: Vec<serde_json::Value> = dets
            .iter()
            .filter(|d| d.score > 0.0)
            .map(|d| {
                serde_json::json!({
                    "bbox": [d.bbox.x0, d.bbox.y0, d.bbox.x1, d.bbox.y1],
                    "score": d.score,
                    "label": d.label.as_str(),
                })
            })
            .collect();
        let line = serde_json::json!({ "frame": frame, "t": t, "detections": list });
        writeln!(f, "{line}").map_err(|e| PipelineError::io(&self.path, e))?;
        f.flush().map_err(|e| PipelineError::io(&self.path, e))
    }
}
