//! Validation summaries for `socialteach inspect`.

use std::path::Path;

use serde::Serialize;
use socialteach_types::Skeleton;

use crate::error::{FormatError, Result};
use crate::images::{self, DepthEncoding};
use crate::session::{Session, MANIFEST};
use crate::{openpose, yarp_openpose};

/// What `inspect` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// `openpose_json`, `openpose_folder`, `yarp_bottle`, `session` or `sessions_folder`.
    pub kind: &'static str,
    /// What was inspected.
    pub path: String,
    /// Frames (files, bottles, session frames).
    pub frames: usize,
    /// People in each frame.
    pub people_per_frame: Vec<usize>,
    /// For each frame, for each person, keypoints with confidence > 0.
    pub keypoints_per_person: Vec<Vec<usize>>,
    /// Sessions only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub session: Option<SessionSummary>,
    /// A folder of sessions: each session's summary (the counts above are over all of them).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sessions: Option<Vec<Summary>>,
}

/// One session in a summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionSummary {
    /// Its name.
    pub name: String,
    /// Where its frames come from.
    pub source: Option<String>,
    /// Its camera.
    pub intrinsics: socialteach_types::Intrinsics,
    /// How its depth is stored.
    pub depth_encoding: DepthEncoding,
    /// From first to last frame, seconds.
    pub duration_s: f64,
    /// Frames with a skeletons file.
    pub frames_with_skeletons: usize,
    /// Ground-truth annotations per category, when the session has ground truth.
    pub ground_truth: Option<std::collections::BTreeMap<String, usize>>,
}

/// Validates `path` (an OpenPose JSON file or folder, a yarpOpenPose bottle text file, or a
/// session folder) and summarises it.
pub fn inspect(path: &Path) -> Result<Summary> {
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, &e))?;
    if meta.is_dir() {
        if path.join(MANIFEST).is_file() {
            return inspect_session(path);
        }
        let files = match openpose::list_folder(path) {
            Ok(files) => files,
            Err(no_openpose) => {
                let sessions = find_sessions(path, SESSION_SEARCH_DEPTH)?;
                if sessions.is_empty() {
                    return Err(FormatError::new(
                        path,
                        "(folder)",
                        format!(
                            "{}, and no sessions ({MANIFEST}) in it or up to {SESSION_SEARCH_DEPTH} folders below",
                            no_openpose.problem.trim_end_matches(" in this folder")
                        ),
                    ));
                }
                return inspect_sessions(path, &sessions);
            }
        };
        let frames = files
            .iter()
            .map(|f| openpose::read_file(f))
            .collect::<Result<Vec<_>>>()?;
        return Ok(summary("openpose_folder", path, &frames, None));
    }
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        let people = openpose::read_file(path)?;
        Ok(summary(
            "openpose_json",
            path,
            std::slice::from_ref(&people),
            None,
        ))
    } else {
        let frames = yarp_openpose::read_file(path)?;
        Ok(summary("yarp_bottle", path, &frames, None))
    }
}

/// How many folders deep `inspect` looks for sessions in a folder that is not one (the demo
/// writes `sessions/SCENARIO/OBJECT/METHOD/`).
pub const SESSION_SEARCH_DEPTH: usize = 4;

/// The session folders at or below `dir`, down to `depth` levels, in path order.
fn find_sessions(dir: &Path, depth: usize) -> Result<Vec<std::path::PathBuf>> {
    let mut out = Vec::new();
    if dir.join(MANIFEST).is_file() {
        out.push(dir.to_path_buf());
        return Ok(out);
    }
    if depth == 0 {
        return Ok(out);
    }
    let mut subdirs = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| FormatError::io(dir, &e))? {
        let entry = entry.map_err(|e| FormatError::io(dir, &e))?;
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            subdirs.push(entry.path());
        }
    }
    subdirs.sort();
    for d in subdirs {
        out.extend(find_sessions(&d, depth - 1)?);
    }
    Ok(out)
}

fn inspect_sessions(dir: &Path, sessions: &[std::path::PathBuf]) -> Result<Summary> {
    let each = sessions
        .iter()
        .map(|s| inspect_session(s))
        .collect::<Result<Vec<_>>>()?;
    Ok(Summary {
        kind: "sessions_folder",
        path: dir.display().to_string(),
        frames: each.iter().map(|s| s.frames).sum(),
        people_per_frame: each
            .iter()
            .flat_map(|s| s.people_per_frame.clone())
            .collect(),
        keypoints_per_person: each
            .iter()
            .flat_map(|s| s.keypoints_per_person.clone())
            .collect(),
        session: None,
        sessions: Some(each),
    })
}

fn inspect_session(dir: &Path) -> Result<Summary> {
    let session = Session::open(dir)?;
    let m = &session.manifest;
    let (w, h) = (m.intrinsics.width, m.intrinsics.height);
    let mut frames = Vec::with_capacity(session.len());
    for (i, f) in m.frames.iter().enumerate() {
        check_header(&session.path(&f.rgb), w, h, true)?;
        check_header(
            &session.path(&f.depth),
            w,
            h,
            m.depth_encoding == DepthEncoding::Ho3d,
        )?;
        frames.push(session.read_skeletons(i)?);
    }
    let gt = session.read_ground_truth()?;
    let duration_s = match (m.frames.first(), m.frames.last()) {
        (Some(a), Some(b)) => b.timestamp_s - a.timestamp_s,
        _ => 0.0,
    };
    let extra = SessionSummary {
        name: m.name.clone(),
        source: m.source.clone(),
        intrinsics: m.intrinsics,
        depth_encoding: m.depth_encoding,
        duration_s,
        frames_with_skeletons: m.frames.iter().filter(|f| f.skeletons.is_some()).count(),
        ground_truth: gt.map(|g| g.count_by_category()),
    };
    Ok(summary("session", dir, &frames, Some(extra)))
}

/// Size and pixel format from the header: 8-bit colour, or 16-bit single channel for depth.
fn check_header(path: &Path, w: u32, h: u32, colour: bool) -> Result<()> {
    use image::ColorType;
    let (iw, ih, ct) = images::probe(path)?;
    if (iw, ih) != (w, h) {
        return Err(FormatError::new(
            path,
            "(image size)",
            format!("image is {iw}x{ih}; expected {w}x{h}"),
        ));
    }
    let ok = if colour {
        matches!(
            ct,
            ColorType::L8 | ColorType::La8 | ColorType::Rgb8 | ColorType::Rgba8
        )
    } else {
        ct == ColorType::L16
    };
    if !ok {
        let want = if colour {
            "8-bit colour"
        } else {
            "single-channel 16-bit (millimetres)"
        };
        return Err(FormatError::new(
            path,
            "(pixel format)",
            format!("found {ct:?}; expected {want}"),
        ));
    }
    Ok(())
}

fn summary(
    kind: &'static str,
    path: &Path,
    frames: &[Vec<Skeleton>],
    session: Option<SessionSummary>,
) -> Summary {
    Summary {
        kind,
        path: path.display().to_string(),
        frames: frames.len(),
        people_per_frame: frames.iter().map(Vec::len).collect(),
        keypoints_per_person: frames
            .iter()
            .map(|people| people.iter().map(|s| s.count_detected(0.0)).collect())
            .collect(),
        session,
        sessions: None,
    }
}
