//! Enrolling a teacher from a recorded session: every visible face of the teacher, alone in
//! front of the robot, goes to the recogniser until it has seen enough of them (paper
//! Sec. III B: batches of faces, each one a round of the on-line SVM).

use socialteach_formats::session::Session;

use crate::session::frame_faces;
use crate::teacher::{RoundReport, TeacherRecognizer};
use crate::{Result, SocialError};

/// How an enrolment went: the recogniser's rounds and how many faces it took.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Enrolment {
    /// The recogniser's training rounds.
    pub rounds: Vec<RoundReport>,
    /// Faces given to the recogniser.
    pub faces: usize,
    /// Frames read.
    pub frames: usize,
}

/// Enrols `name` from the faces of `session`, frame by frame, until the recogniser counts them
/// enrolled. Every frame must hold at most one person (the teacher alone); a session with
/// fewer visible faces than one batch is refused.
pub fn enrol_from_session(
    recognizer: &mut TeacherRecognizer,
    name: &str,
    session: &Session,
) -> Result<Enrolment> {
    let mut out = Enrolment {
        rounds: Vec::new(),
        faces: 0,
        frames: 0,
    };
    // The session's faces must come from the recogniser's embedding space: a faces file names
    // its embedder (older ones name none and are taken as they are); a session without faces
    // files has the simulator's (its truth).
    if let Some(first) = session.manifest.frames.first() {
        let by = match first.faces {
            Some(_) => session.faces_embedder(0)?,
            None => Some(crate::bank::SIMULATOR_EMBEDDER.into()),
        };
        if let Some(by) = by {
            recognizer.check_embedder(&by, &session.root().display().to_string())?;
        }
    }
    for i in 0..session.len() {
        let people = session.read_skeletons(i)?.len();
        if people > 1 {
            return Err(SocialError::NotAlone {
                session: session.root().to_path_buf(),
                frame: i,
                people,
                task: "enrolment",
            });
        }
        let faces = frame_faces(session, i, people)?.ok_or_else(|| SocialError::NoFaces {
            session: session.root().to_path_buf(),
            frame: i,
        })?;
        out.frames += 1;
        for f in faces.into_iter().flatten() {
            out.faces += 1;
            if let Some(r) = recognizer.add_sample(name, &f)? {
                out.rounds.push(r);
            }
        }
        if recognizer.is_enrolled(name) {
            break;
        }
    }
    if out.rounds.is_empty() {
        return Err(SocialError::TooFewFaces {
            session: session.root().to_path_buf(),
            needed: recognizer.params().batch,
        });
    }
    Ok(out)
}
