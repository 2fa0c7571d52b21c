//! The social cues a command starts from: the teacher enrolled from a recorded session and
//! those of a teachers file, with the negatives of their embedding space (real people's faces,
//! or the simulator's bank for simulated sessions), and the cue models.

use std::path::Path;

use socialteach_formats::session::Session;
use socialteach_social::bank::{REAL_EMBEDDER, SIMULATOR_EMBEDDER};
use socialteach_social::shipped::cue_model_or;
use socialteach_social::teacher::RoundReport;
use socialteach_social::{
    enrol_from_session, CueKind, EyeContactParams, FaceBank, HandSelector, MutualGaze,
    RecognizerParams, SocialCues, TeacherRecognizer,
};

use crate::Result;

/// The negative face banks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bank {
    /// Real people's dlib embeddings, for faces by our perception.
    Real,
    /// The simulator's bank, for simulated sessions.
    Simulator,
}

/// Where the cues come from.
#[derive(Clone, Copy, Debug, Default)]
pub struct CueSetup<'a> {
    /// The name the enrolled teacher gets.
    pub name: &'a str,
    /// A session of the teacher alone in front of the robot.
    pub enrol_session: Option<&'a Path>,
    /// A teachers file (a missing one is a new one).
    pub teachers: Option<&'a Path>,
    /// The negatives; default: the enrolment session's embedding space, else the teachers
    /// file's, else real people's.
    pub bank: Option<Bank>,
    /// A mutual-gaze model file (default: the shipped one).
    pub mutual_gaze: Option<&'a Path>,
    /// A hand-selection model file (default: the shipped one).
    pub hand_selection: Option<&'a Path>,
}

/// The embedder named by a teachers file (`None`: not recorded, or no file yet).
fn teachers_embedder(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("embedder")?.as_str().map(String::from)
}

/// The cues: the teacher enrolled from `setup.enrol_session` as `setup.name` and those of
/// the teachers file, and the enrolment's rounds (none without an enrolment session). The
/// session's teacher is followed from the start; else whoever is recognised first.
pub fn load_cues(setup: &CueSetup) -> Result<(SocialCues, Vec<RoundReport>)> {
    let gaze_model = cue_model_or(setup.mutual_gaze, CueKind::MutualGaze)?;
    let hand_model = cue_model_or(setup.hand_selection, CueKind::HandSelection)?;
    let es = setup.enrol_session.map(Session::open).transpose()?;
    let embedder = match &es {
        Some(es) => match es.manifest.frames.first() {
            Some(f) if f.faces.is_some() => es.faces_embedder(0)?,
            _ => Some(SIMULATOR_EMBEDDER.into()),
        },
        None => setup.teachers.and_then(teachers_embedder),
    };
    let kind = setup.bank.unwrap_or(match embedder.as_deref() {
        Some(SIMULATOR_EMBEDDER) => Bank::Simulator,
        Some(REAL_EMBEDDER) => Bank::Real,
        // Older faces files name no embedder: they came from the simulator's sessions.
        _ if es.is_some() => Bank::Simulator,
        _ => Bank::Real,
    });
    let bank = match kind {
        Bank::Real => FaceBank::real()?,
        Bank::Simulator => FaceBank::simulator(socialteach_sim::faces::recogniser_negatives()),
    };
    let mut recognizer = TeacherRecognizer::with_bank(RecognizerParams::default(), &bank)?;
    if let Some(path) = setup.teachers.filter(|p| p.exists()) {
        socialteach_social::teachers::load(&mut recognizer, path)?;
    }
    let rounds = match &es {
        Some(es) => enrol_from_session(&mut recognizer, setup.name, es)?.rounds,
        None => Vec::new(),
    };
    let cues = SocialCues::new(
        es.is_some().then(|| setup.name.to_string()),
        recognizer,
        MutualGaze::new(gaze_model, EyeContactParams::default())?,
        HandSelector::new(hand_model)?,
    )?;
    Ok((cues, rounds))
}
