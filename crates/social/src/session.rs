//! Cue datasets and observations from recorded sessions.
//!
//! Simulated sessions carry per-frame truth JSON (see `docs/session-format.md`): which skeleton
//! is the teacher, whether they look at the camera, which hand they look at, and the face
//! embedding of every person whose face is visible. Real recordings carry none of these; their
//! labels come from a labelled CSV or the calibration routine.

use serde::Deserialize;
use socialteach_formats::session::Session;
use socialteach_formats::FormatError;
use socialteach_types::params::ParamError;
use socialteach_types::Hand;

use crate::cue_model::CueKind;
use crate::features::{face_feature, N_FEATURES};
use crate::{Result, SocialError};

/// One person in a frame's truth.
#[derive(Clone, Debug, Deserialize)]
pub struct TruthPerson {
    /// The person's name in the simulation.
    pub name: String,
    /// Their skeleton in the frame's list (`None`: not detected).
    pub skeleton_index: Option<usize>,
    /// Their face embedding as the simulator's embedder gives it (`None`: face not visible).
    #[serde(default)]
    pub face_embedding: Option<Vec<f32>>,
}

/// The fields of a frame's truth JSON that the social cues use.
#[derive(Clone, Debug, Deserialize)]
pub struct FrameTruth {
    /// The frame's time, seconds.
    pub timestamp_s: f64,
    /// The teacher's skeleton in the frame's list.
    pub teacher_skeleton_index: Option<usize>,
    /// Whether the teacher looks at the camera.
    pub eye_contact: bool,
    /// The hand that holds the object.
    pub holding_hand: Hand,
    /// The hand the teacher looks at, if any.
    pub looked_at_hand: Option<Hand>,
    /// `camera`, `object` or `away`.
    #[serde(default)]
    pub gaze_target: Option<String>,
    /// Every person in view.
    #[serde(default)]
    pub people: Vec<TruthPerson>,
}

impl FrameTruth {
    /// The face embedding of each of `n` skeletons (`None` where the face is not visible).
    pub fn faces(&self, n: usize) -> Vec<Option<Vec<f32>>> {
        let mut out = vec![None; n];
        for p in &self.people {
            if let (Some(i), Some(e)) = (p.skeleton_index, &p.face_embedding) {
                if let Some(o) = out.get_mut(i) {
                    *o = Some(e.clone());
                }
            }
        }
        out
    }

    /// The name of the person behind skeleton `i`.
    pub fn person_of(&self, i: usize) -> Option<&str> {
        self.people
            .iter()
            .find(|p| p.skeleton_index == Some(i))
            .map(|p| p.name.as_str())
    }
}

/// Reads frame `index`'s truth; `None` when the session has no truth for it.
pub fn read_truth(session: &Session, index: usize) -> Result<Option<FrameTruth>> {
    let Some(entry) = session.manifest.frames.get(index) else {
        return Err(SocialError::NoFrame {
            session: session.root().to_path_buf(),
            frame: index,
        });
    };
    let Some(rel) = &entry.truth else {
        return Ok(None);
    };
    let path = session.path(rel);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| FormatError::new(&path, "", format!("cannot read: {e}")))?;
    let truth: FrameTruth = serde_json::from_str(&text)
        .map_err(|e| FormatError::new(&path, "", format!("not a frame truth file: {e}")))?;
    Ok(Some(truth))
}

/// The face embedding of each of frame `index`'s `people` skeletons: from the session's faces
/// file (`socialteach perceive --session`), else from the simulator's truth file; `None` when
/// the frame has neither.
pub fn frame_faces(
    session: &Session,
    index: usize,
    people: usize,
) -> Result<Option<Vec<Option<Vec<f32>>>>> {
    if let Some(faces) = session.read_faces(index)? {
        return Ok(Some(faces));
    }
    Ok(read_truth(session, index)?.map(|t| t.faces(people)))
}

/// Labelled face features of one session's teacher for a cue.
#[derive(Clone, Debug, Default)]
pub struct CueSamples {
    /// The 38-D face features.
    pub x: Vec<[f64; N_FEATURES]>,
    /// Their labels.
    pub y: Vec<bool>,
    /// Frames skipped: no teacher skeleton, or too few face keypoints.
    pub skipped: usize,
}

/// Mutual gaze: every frame with the teacher's face, labelled by eye contact. Hand selection:
/// the frames where the teacher looks at one of their hands, positive for the right hand.
pub fn cue_samples(session: &Session, kind: CueKind) -> Result<CueSamples> {
    let mut out = CueSamples::default();
    for i in 0..session.len() {
        let Some(truth) = read_truth(session, i)? else {
            return Err(SocialError::NoTruth {
                session: session.root().to_path_buf(),
                frame: i,
            });
        };
        let label = match kind {
            CueKind::MutualGaze => truth.eye_contact,
            CueKind::HandSelection => match truth.looked_at_hand {
                Some(h) => h == Hand::Right,
                None => continue,
            },
        };
        let skeletons = session.read_skeletons(i)?;
        let Some(f) = truth
            .teacher_skeleton_index
            .and_then(|t| skeletons.get(t))
            .and_then(face_feature)
        else {
            out.skipped += 1;
            continue;
        };
        out.x.push(f);
        out.y.push(label);
    }
    Ok(out)
}

/// Mutual-gaze samples from a calibration recording: the teacher alone, told "look at the
/// robot" for the first `look_s` seconds and "now look around" after. Frames within
/// `margin_s` of the switch are left out (people take a moment to comply). Needs no truth.
pub fn calibration_samples(session: &Session, look_s: f64, margin_s: f64) -> Result<CueSamples> {
    if !(look_s.is_finite() && look_s > 0.0 && margin_s.is_finite() && margin_s >= 0.0) {
        return Err(ParamError::new(
            "look_s, margin_s",
            format!("{look_s}, {margin_s}"),
            "need a positive look time and a non-negative margin",
        )
        .into());
    }
    let t0 = session
        .manifest
        .frames
        .first()
        .map_or(0.0, |f| f.timestamp_s);
    let mut out = CueSamples::default();
    for (i, f) in session.manifest.frames.iter().enumerate() {
        let t = f.timestamp_s - t0;
        let label = if t < look_s - margin_s {
            true
        } else if t > look_s + margin_s {
            false
        } else {
            continue;
        };
        let skeletons = session.read_skeletons(i)?;
        if skeletons.len() > 1 {
            return Err(SocialError::NotAlone {
                session: session.root().to_path_buf(),
                frame: i,
                people: skeletons.len(),
                task: "calibration",
            });
        }
        match skeletons.first().and_then(face_feature) {
            Some(x) => {
                out.x.push(x);
                out.y.push(label);
            }
            None => out.skipped += 1,
        }
    }
    Ok(out)
}
