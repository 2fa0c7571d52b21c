//! `socialteach sim`: simulated teaching sessions written as recorded ones, one per object,
//! and a picture sheet of the first.

use std::path::{Path, PathBuf};

use socialteach_sim::objects::{self, ObjectModel};
use socialteach_sim::{simulate, Scenario, SimConfig, SimError, SimSummary};

use crate::{ExperimentError, Result};

/// The sessions to write.
#[derive(Clone, Copy, Debug)]
pub struct SimSessions<'a> {
    /// constrained, from-afar, with-distractors, test or test-shifted.
    pub scenario: &'a str,
    /// `all` or a comma-separated list of object names (025_mug,011_banana,...).
    pub objects: &'a str,
    /// Frames per sequence (default: the scenario's).
    pub frames: Option<usize>,
    /// The first object's seed; the next ones count up from it.
    pub seed: u64,
    /// One session per object is written in `out/OBJECT`.
    pub out: &'a Path,
    /// Also write `out/preview.png`, a picture sheet of the first sequence.
    pub preview: bool,
}

/// What was written.
#[derive(Clone, Debug)]
pub struct Written {
    /// Each session's summary, in the objects' order.
    pub sessions: Vec<SimSummary>,
    /// The preview sheet, when asked for.
    pub preview: Option<PathBuf>,
}

fn parse_objects(list: &str) -> Result<Vec<ObjectModel>> {
    if list == "all" {
        return Ok(objects::OBJECTS.to_vec());
    }
    list.split(',')
        .map(|n| objects::by_name(n.trim()).ok_or_else(|| SimError::Object(n.into()).into()))
        .collect()
}

/// Writes the sessions of `spec`; `progress(object, frames done, frames in all)` after each
/// frame.
pub fn write_sim_sessions(
    spec: &SimSessions,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Written> {
    let scenario: Scenario = spec.scenario.parse()?;
    let objs = parse_objects(spec.objects)?;
    let frames = spec.frames.unwrap_or_else(|| scenario.default_frames());
    if frames == 0 {
        return Err(SimError::NoFrames.into());
    }
    std::fs::create_dir_all(spec.out).map_err(|e| ExperimentError::io(spec.out, e))?;
    let total = frames * objs.len();
    let mut sessions = Vec::new();
    for (i, obj) in objs.iter().enumerate() {
        let cfg = SimConfig {
            scenario,
            object: *obj,
            frames,
            seed: spec.seed.wrapping_add(i as u64),
        };
        let done = i * frames;
        let s = simulate(&cfg, &spec.out.join(obj.name), &mut |n| {
            progress(obj.name, done + n, total)
        })?;
        sessions.push(s);
    }
    let preview = if spec.preview {
        let session = socialteach_formats::session::Session::open(&spec.out.join(objs[0].name))?;
        let n = session.len();
        let picks: Vec<usize> = (0..4).map(|k| (k * (n - 1)) / 3).collect();
        let sheet = socialteach_sim::preview::sheet(&session, &picks)?;
        let path = spec.out.join("preview.png");
        socialteach_formats::images::write_rgb_png(&path, &sheet)?;
        Some(path)
    } else {
        None
    };
    Ok(Written { sessions, preview })
}
