//! `socialteach train-social` (mutual gaze / hand selection models) and `socialteach social`
//! (all social cues over a recorded session, scored against its truth when it has one).

use std::io::Write as _;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use faer::Mat;
use serde_json::json;
use socialteach_formats::session::Session;
use socialteach_learn::cv::{leave_groups_out, BinaryMetrics, MetricsSummary};
use socialteach_learn::Predict;
use socialteach_social::cue_model::CueReport;
use socialteach_social::features::N_FEATURES;
use socialteach_social::session::{cue_samples, frame_faces, read_truth};
use socialteach_social::teacher::Found;
use socialteach_social::{CueKind, CueModel, CueTraining};

use crate::args::{session_keypoints, warn_keypoints, CueArgs};
use crate::{bad, Failure};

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
    if a.grid < 1 || a.folds < 2 {
        return Err(bad("--grid must be at least 1 and --folds at least 2"));
    }
    let mut x: Vec<[f64; N_FEATURES]> = Vec::new();
    let mut y = Vec::new();
    let mut groups = Vec::new();
    let mut skipped = 0;
    if let Some(path) = &a.data {
        let text =
            std::fs::read_to_string(path).map_err(|e| bad(format!("{}: {e}", path.display())))?;
        let t = socialteach_learn::dataset::parse_csv(&text, Some(N_FEATURES))
            .map_err(|e| bad(format!("{}: {e}", path.display())))?;
        let Some(labels) = t.y else {
            return Err(bad(format!("{}: no label column", path.display())));
        };
        for i in 0..t.x.nrows() {
            x.push(std::array::from_fn(|j| t.x[(i, j)]));
        }
        groups = vec![u32::MAX - 1; labels.len()];
        y = labels;
    }
    for (g, dir) in a.sessions.iter().enumerate() {
        let s = Session::open(dir)?;
        let samples = cue_samples(&s, kind)?;
        skipped += samples.skipped;
        groups.extend(std::iter::repeat_n(g as u32, samples.y.len()));
        x.extend(samples.x);
        y.extend(samples.y);
    }
    if !a.calibration.is_empty() && kind != CueKind::MutualGaze {
        return Err(bad("--calibration recordings label mutual gaze only"));
    }
    for dir in &a.calibration {
        let s = Session::open(dir)?;
        let samples = socialteach_social::session::calibration_samples(&s, a.look_s, a.margin_s)?;
        skipped += samples.skipped;
        groups.extend(std::iter::repeat_n(u32::MAX, samples.y.len()));
        x.extend(samples.x);
        y.extend(samples.y);
    }
    let training = CueTraining {
        folds: a.folds,
        threads: a.threads.max(1),
        ..CueTraining::coarse(a.grid)
    };
    let start = std::time::Instant::now();
    let (mut model, _) = CueModel::train(kind, &x, &y, &training)?;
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
        "frames_skipped_without_face": skipped,
        "cross_validation": model.report,
        "support_vectors": model.svm.support.len(),
        "keypoints": model.keypoints,
        "train_s": fit_s,
    });
    let n_groups = a.sessions.len();
    if kind == CueKind::HandSelection && n_groups > a.protocol_test && a.protocol_test > 0 {
        report["protocol"] = protocol(&x, &y, &groups, &a, &training)?;
    }
    outln!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}

/// Leave-participants-out trials: grid search and fit on the training sessions, test on the
/// held-out ones.
fn protocol(
    x: &[[f64; N_FEATURES]],
    y: &[bool],
    groups: &[u32],
    a: &TrainSocialArgs,
    training: &CueTraining,
) -> Result<serde_json::Value, Failure> {
    let splits = leave_groups_out(groups, a.protocol_test, a.protocol_trials, 0)?;
    let mut metrics = Vec::new();
    let mut chosen: Vec<CueReport> = Vec::new();
    for (trial, (train, test)) in splits.iter().enumerate() {
        let xt: Vec<_> = train.iter().map(|&i| x[i]).collect();
        let yt: Vec<_> = train.iter().map(|&i| y[i]).collect();
        let (m, _) = CueModel::train(CueKind::HandSelection, &xt, &yt, training).map_err(|e| {
            bad(format!(
                "protocol trial {trial} ({} sessions held out): {e}; use more sessions or a smaller --protocol-test",
                a.protocol_test
            ))
        })?;
        let xs = Mat::from_fn(test.len(), N_FEATURES, |i, j| x[test[i]][j]);
        let pred = m.svm.predict(xs.as_ref())?;
        let truth: Vec<bool> = test.iter().map(|&i| y[i]).collect();
        metrics.push(BinaryMetrics::new(&truth, &pred));
        chosen.push(m.report);
    }
    Ok(json!({
        "participants": groups.iter().collect::<std::collections::BTreeSet<_>>().len(),
        "held_out_per_trial": a.protocol_test,
        "trials": a.protocol_trials,
        "summary": MetricsSummary::of(&metrics),
        "per_trial": metrics,
    }))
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

/// Embeddings of the frame's skeletons: its faces file, else its truth file.
fn faces_of(session: &Session, i: usize, n: usize) -> Result<Vec<Option<Vec<f32>>>, Failure> {
    frame_faces(session, i, n)?.ok_or_else(|| {
        bad(format!(
            "{}: frame {i} has no face embeddings (no faces file and no truth file); run `socialteach perceive --session` on it",
            session.root().display()
        ))
    })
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

pub fn run(a: SocialArgs) -> Result<(), Failure> {
    let (mut cues, enrolment) = a.cues.load()?;
    let session = Session::open(&a.session)?;
    warn_keypoints(&cues, session_keypoints(&session)?);
    let mut out = match &a.out {
        Some(p) => Some(
            socialteach_types::fs::AtomicFile::create(p)
                .map_err(|e| Failure::other(format!("{}: {e}", p.display())))?,
        ),
        None => None,
    };
    let mut tally = Tally::default();
    let mut events = Vec::new();
    let mut contact_starts = Vec::new();
    let mut prev_contact = false;
    let timer = std::time::Instant::now();
    for i in 0..session.len() {
        let sk = session.read_skeletons(i)?;
        let truth = read_truth(&session, i)?;
        let mut faces = faces_of(&session, i, sk.len())?;
        if a.hide_faces_at_object
            && truth
                .as_ref()
                .is_some_and(|t| t.gaze_target.as_deref() == Some("object"))
        {
            faces.iter_mut().for_each(|f| *f = None);
        }
        let refs: Vec<Option<&[f32]>> = faces.iter().map(|f| f.as_deref()).collect();
        let t = session.manifest.frames[i].timestamp_s;
        let c = cues.step(t, &sk, &refs)?;
        if let Some(w) = out.as_mut() {
            let line = serde_json::to_string(&c).map_err(|e| Failure::other(e.to_string()))?;
            writeln!(w, "{line}")?;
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
    let elapsed = timer.elapsed().as_secs_f64();
    if let Some(w) = out {
        w.commit()?;
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    // Each event against the eye-contact episode it belongs to (the last start before it).
    let latencies: Vec<serde_json::Value> = events
        .iter()
        .map(|&e| {
            let start = contact_starts.iter().rev().find(|&&s| s <= e);
            json!({"event_s": e, "latency_s": start.map(|s| e - s)})
        })
        .collect();
    let report = json!({
        "session": a.session.display().to_string(),
        "frames": session.len(),
        "enrolment": enrolment,
        "eye_contact_events": latencies,
        "truth": (tally.frames > 0).then(|| json!({
            "teacher_recognised_when_face_visible": ratio(tally.face_recognised, tally.face_visible),
            "face_visible_frames": tally.face_visible,
            "teacher_kept_when_face_hidden": ratio(tally.hidden_tracked, tally.hidden),
            "face_hidden_frames": tally.hidden,
            "frames_with_wrong_person_as_teacher": tally.wrong_person,
            "mutual_gaze_accuracy": ratio(tally.gaze_correct, tally.gaze_frames),
            "hand_selection_accuracy": ratio(tally.hand_correct, tally.hand_frames),
            "hand_frames": tally.hand_frames,
            "eye_contact_episodes": contact_starts.len(),
        })),
        "seconds": elapsed,
    });
    outln!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}
