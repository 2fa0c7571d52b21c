//! `socialteach train-social` (mutual gaze / hand selection models) and `socialteach social`
//! (all social cues over a recorded session, scored against its truth when it has one).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use serde_json::json;
use socialteach_formats::session::Session;
use socialteach_social::scoring::{score_session, ScoreOptions};
use socialteach_social::training::{leave_participants_out, Samples, Sources};
use socialteach_social::{CueKind, CueModel, CueTraining};

use crate::args::{session_keypoints, warn_keypoints, CueArgs};
use crate::Failure;

#[derive(Clone, Copy, ValueEnum)]
pub enum Cue {
    /// Does the teacher look at the robot?
    MutualGaze,
    /// Which hand does the teacher look at?
    HandSelection,
}

#[derive(Args)]
pub struct TrainSocialArgs {
    #[arg(value_enum)]
    cue: Cue,
    /// Session folders with per-frame truth (simulated sessions); labels come from the truth.
    #[arg(long, num_args = 1.., required_unless_present_any = ["data", "calibration"])]
    sessions: Vec<PathBuf>,
    /// Mutual gaze: calibration recordings of the current teacher and camera ("look at the
    /// robot for --look-s seconds, now look around"), labelled by time; no truth needed.
    #[arg(long, num_args = 1..)]
    calibration: Vec<PathBuf>,
    /// Seconds of looking at the robot at the start of each calibration recording.
    #[arg(long, default_value_t = 20.0)]
    look_s: f64,
    /// Frames this close to the switch (seconds) are left out.
    #[arg(long, default_value_t = 1.0)]
    margin_s: f64,
    /// Or a labelled CSV: 38 feature columns (the face feature) and a 0/1 label.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Model file to write.
    #[arg(long)]
    out: PathBuf,
    /// Grid points per axis over C in [3, 10] and gamma in [1, 10] (40: the public code's).
    #[arg(long, default_value_t = 40)]
    grid: usize,
    #[arg(long, default_value_t = 5)]
    folds: usize,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Hand selection: also evaluate by the paper's protocol, each session one participant,
    /// this many held out per trial (needs more sessions than that).
    #[arg(long, default_value_t = 5)]
    protocol_test: usize,
    #[arg(long, default_value_t = 5)]
    protocol_trials: usize,
    /// The source of the training keypoints, recorded in the model (`socialteach-sim`,
    /// `socialteach-perception`, or any name). Default: `socialteach-perception` when the
    /// sessions' faces were embedded by `socialteach perceive`, `socialteach-sim` for other
    /// sessions, none for --data and --calibration alone.
    #[arg(long)]
    keypoints: Option<String>,
}

fn kind(c: Cue) -> CueKind {
    match c {
        Cue::MutualGaze => CueKind::MutualGaze,
        Cue::HandSelection => CueKind::HandSelection,
    }
}

pub fn train(a: TrainSocialArgs) -> Result<(), Failure> {
    let kind = kind(a.cue);
    // Arguments first, so a typo fails before any work.
    let training = CueTraining {
        folds: a.folds,
        threads: a.threads.max(1),
        ..CueTraining::coarse(a.grid)
    };
    socialteach_types::params::ParamGuard::check(&training)?;
    let samples = Samples::gather(
        kind,
        &Sources {
            csv: a.data.clone(),
            sessions: a.sessions.clone(),
            calibration: a.calibration.clone(),
            look_s: a.look_s,
            margin_s: a.margin_s,
        },
    )?;
    let start = std::time::Instant::now();
    let (mut model, _) = CueModel::train(kind, &samples.x, &samples.y, &training)?;
    model.keypoints = match &a.keypoints {
        Some(k) => Some(k.clone()),
        None => match a.sessions.first() {
            Some(dir) => Some(session_keypoints(&Session::open(dir)?)?.to_string()),
            None => None,
        },
    };
    let fit_s = start.elapsed().as_secs_f64();
    model.save(&a.out)?;
    let mut report = json!({
        "cue": kind.name(),
        "model": a.out.display().to_string(),
        "frames_skipped_without_face": samples.skipped,
        "cross_validation": model.report,
        "support_vectors": model.svm.support.len(),
        "keypoints": model.keypoints,
        "train_s": fit_s,
    });
    // The paper's protocol, each session one participant.
    if kind == CueKind::HandSelection && a.sessions.len() > a.protocol_test && a.protocol_test > 0 {
        report["protocol"] = json!(leave_participants_out(
            kind,
            &samples,
            a.protocol_test,
            a.protocol_trials,
            &training
        )?);
    }
    outln!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}

#[derive(Args)]
pub struct SocialArgs {
    /// The session to run the cues on.
    #[arg(long)]
    session: PathBuf,
    #[command(flatten)]
    cues: CueArgs,
    /// Write one JSON line of cues per frame here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Withhold every face embedding while the teacher looks at the object (as when the robot
    /// turns to the object and loses the faces): exercises teacher tracking. Needs truth.
    #[arg(long)]
    hide_faces_at_object: bool,
}

pub fn run(a: SocialArgs) -> Result<(), Failure> {
    let (mut cues, enrolment) = a.cues.load()?;
    let session = Session::open(&a.session)?;
    warn_keypoints(&cues, session_keypoints(&session)?);
    let score = score_session(
        &mut cues,
        &session,
        ScoreOptions {
            hide_faces_at_object: a.hide_faces_at_object,
        },
        a.out.as_deref(),
    )?;
    let mut report = json!(score);
    report["session"] = json!(a.session.display().to_string());
    report["enrolment"] = enrolment;
    outln!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}
