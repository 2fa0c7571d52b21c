//! The cues over a recorded session, frame by frame, scored against the session's truth when
//! it has one (`socialteach social`).

use std::io::Write as _;
use std::path::Path;

use serde::Serialize;
use socialteach_formats::session::Session;

use crate::session::{frame_faces, read_truth};
use crate::teacher::Found;
use crate::{Result, SocialCues, SocialError};

/// What to do besides running the cues.
#[derive(Clone, Copy, Debug, Default)]
pub struct ScoreOptions {
    /// Withhold every face embedding while the teacher looks at the object (as when the robot
    /// turns to the object and loses the faces): exercises teacher tracking. Needs truth.
    pub hide_faces_at_object: bool,
}

/// An eye-contact event and how long after the start of its eye-contact episode it came.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct EventLatency {
    /// The event's time, seconds.
    pub event_s: f64,
    /// Seconds since the last start of eye contact in the truth (`None`: no truth, or the
    /// event came before any).
    pub latency_s: Option<f64>,
}

/// The cues against the truth (the frames that have truth). A share is `None` where no
/// frame counts towards it.
#[derive(Clone, Debug, Serialize)]
pub struct TruthScore {
    /// The teacher recognised by the face where the teacher's face was visible.
    pub teacher_recognised_when_face_visible: Option<f64>,
    /// Frames with the teacher's face visible.
    pub face_visible_frames: usize,
    /// The teacher kept (tracked) where the teacher's face was hidden.
    pub teacher_kept_when_face_hidden: Option<f64>,
    /// Frames with the teacher present and the face hidden.
    pub face_hidden_frames: usize,
    /// Frames where another person was taken for the teacher.
    pub frames_with_wrong_person_as_teacher: usize,
    /// Mutual gaze right, over the frames with the teacher.
    pub mutual_gaze_accuracy: Option<f64>,
    /// Hand selection right, over the frames where the teacher looks at a hand and was found.
    pub hand_selection_accuracy: Option<f64>,
    /// Those frames.
    pub hand_frames: usize,
    /// Eye-contact episodes in the truth.
    pub eye_contact_episodes: usize,
}

/// The cues over a whole session.
#[derive(Clone, Debug, Serialize)]
pub struct SessionScore {
    /// Frames run.
    pub frames: usize,
    /// Each eye-contact event.
    pub eye_contact_events: Vec<EventLatency>,
    /// Against the truth (`None`: the session has none).
    pub truth: Option<TruthScore>,
    /// Seconds the cues took.
    pub seconds: f64,
}

#[derive(Default)]
struct Tally {
    frames: usize,
    face_visible: usize,
    face_recognised: usize,
    hidden: usize,
    hidden_tracked: usize,
    wrong_person: usize,
    gaze_frames: usize,
    gaze_correct: usize,
    hand_frames: usize,
    hand_correct: usize,
}

/// Runs `cues` over every frame of `session`; with `out`, writes one JSON line of cues per
/// frame there (atomically, when the run is through).
pub fn score_session(
    cues: &mut SocialCues,
    session: &Session,
    options: ScoreOptions,
    out: Option<&Path>,
) -> Result<SessionScore> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SocialError::Io { path, source }
    };
    let mut file = match out {
        Some(p) => Some(socialteach_types::fs::AtomicFile::create(p).map_err(io(p))?),
        None => None,
    };
    let mut tally = Tally::default();
    let mut events = Vec::new();
    let mut contact_starts = Vec::new();
    let mut prev_contact = false;
    let timer = std::time::Instant::now();
    for i in 0..session.len() {
        let sk = session.read_skeletons(i)?;
        let truth = read_truth(session, i)?;
        let mut faces = frame_faces(session, i, sk.len())?.ok_or_else(|| SocialError::NoFaces {
            session: session.root().to_path_buf(),
            frame: i,
        })?;
        if options.hide_faces_at_object
            && truth
                .as_ref()
                .is_some_and(|t| t.gaze_target.as_deref() == Some("object"))
        {
            faces.iter_mut().for_each(|f| *f = None);
        }
        let refs: Vec<Option<&[f32]>> = faces.iter().map(|f| f.as_deref()).collect();
        let t = session.manifest.frames[i].timestamp_s;
        let c = cues.step(t, &sk, &refs)?;
        if let (Some(w), Some(p)) = (file.as_mut(), out) {
            let line = serde_json::to_string(&c).map_err(|source| SocialError::Json {
                path: p.to_path_buf(),
                source,
            })?;
            writeln!(w, "{line}").map_err(io(p))?;
        }
        if c.gaze.event {
            events.push(t);
        }
        let Some(truth) = truth else { continue };
        tally.frames += 1;
        if truth.eye_contact && !prev_contact {
            contact_starts.push(t);
        }
        prev_contact = truth.eye_contact;
        let teacher_idx = truth.teacher_skeleton_index;
        let teacher_face = teacher_idx.is_some_and(|ti| faces.get(ti).is_some_and(|f| f.is_some()));
        let got = c.teacher.map(|o| o.skeleton);
        if let Some(g) = got {
            if Some(g) != teacher_idx {
                tally.wrong_person += 1;
            }
        }
        if teacher_face {
            tally.face_visible += 1;
            tally.face_recognised += usize::from(
                got == teacher_idx && c.teacher.is_some_and(|o| o.found == Found::Face),
            );
        } else if teacher_idx.is_some() {
            tally.hidden += 1;
            tally.hidden_tracked += usize::from(got == teacher_idx);
        }
        if teacher_idx.is_some() {
            tally.gaze_frames += 1;
            tally.gaze_correct += usize::from(c.gaze.eye_contact == truth.eye_contact);
        }
        if let (Some(h), Some(choice)) = (truth.looked_at_hand, c.hand) {
            if got == teacher_idx {
                tally.hand_frames += 1;
                tally.hand_correct += usize::from(choice.hand == h);
            }
        }
    }
    let seconds = timer.elapsed().as_secs_f64();
    if let (Some(w), Some(p)) = (file, out) {
        w.commit().map_err(io(p))?;
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    // Each event against the eye-contact episode it belongs to (the last start before it).
    let eye_contact_events = events
        .iter()
        .map(|&e| EventLatency {
            event_s: e,
            latency_s: contact_starts
                .iter()
                .rev()
                .find(|&&s| s <= e)
                .map(|s| e - s),
        })
        .collect();
    Ok(SessionScore {
        frames: session.len(),
        eye_contact_events,
        truth: (tally.frames > 0).then(|| TruthScore {
            teacher_recognised_when_face_visible: ratio(tally.face_recognised, tally.face_visible),
            face_visible_frames: tally.face_visible,
            teacher_kept_when_face_hidden: ratio(tally.hidden_tracked, tally.hidden),
            face_hidden_frames: tally.hidden,
            frames_with_wrong_person_as_teacher: tally.wrong_person,
            mutual_gaze_accuracy: ratio(tally.gaze_correct, tally.gaze_frames),
            hand_selection_accuracy: ratio(tally.hand_correct, tally.hand_frames),
            hand_frames: tally.hand_frames,
            eye_contact_episodes: contact_starts.len(),
        }),
        seconds,
    })
}
