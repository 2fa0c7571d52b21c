//! Helpers shared by the pipeline's integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use socialteach_formats::session::Session;
use socialteach_social::session::read_truth;
use socialteach_social::{
    CueKind, CueModel, EyeContactParams, HandSelector, MutualGaze, RecognizerParams, SocialCues,
    TeacherRecognizer,
};
use std::path::Path;

/// Cues with the committed models and the teacher enrolled from the faces of `enrol`.
pub fn cues(enrol: &Session) -> SocialCues {
    cues_enrolled_by(enrol, RecognizerParams::default().batch)
}

/// The same, enrolment ending after `batch` faces.
pub fn cues_enrolled_by(enrol: &Session, batch: usize) -> SocialCues {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let bank = socialteach_sim::faces::recogniser_negatives();
    let params = RecognizerParams {
        batch,
        ..RecognizerParams::default()
    };
    let mut r = TeacherRecognizer::new(params, &bank).unwrap();
    'enrol: for i in 0..enrol.len() {
        for f in read_truth(enrol, i)
            .unwrap()
            .unwrap()
            .faces(enrol.read_skeletons(i).unwrap().len())
            .into_iter()
            .flatten()
        {
            r.add_sample("teacher", &f).unwrap();
            if r.is_enrolled("teacher") {
                break 'enrol;
            }
        }
    }
    assert!(r.is_enrolled("teacher"));
    SocialCues::new(
        Some("teacher".into()),
        r,
        MutualGaze::new(
            CueModel::load(&models.join("mutual-gaze.json"), CueKind::MutualGaze).unwrap(),
            EyeContactParams::default(),
        )
        .unwrap(),
        HandSelector::new(
            CueModel::load(&models.join("hand-selection.json"), CueKind::HandSelection).unwrap(),
        )
        .unwrap(),
    )
    .unwrap()
}

/// A simulated mug sequence written to `dir` (still camera).
pub fn sim(scenario: socialteach_sim::Scenario, frames: usize, seed: u64, dir: &Path) -> Session {
    let cfg = socialteach_sim::SimConfig {
        scenario,
        object: socialteach_sim::objects::by_name("025_mug").unwrap(),
        frames,
        seed,
    };
    socialteach_sim::simulate(&cfg, dir, &mut |_| {}).unwrap();
    Session::open(dir).unwrap()
}
