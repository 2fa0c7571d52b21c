#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Teacher recognition on synthetic face embeddings (the simulator's embedding model), and
//! the cue-model file.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use rand::{Rng, SeedableRng};
use socialteach_sim::faces::{identity_mean, negative_bank, observe, recogniser_negatives};
use socialteach_social::features::N_FEATURES;
use socialteach_social::{CueKind, CueModel, CueTraining, RecognizerParams, TeacherRecognizer};

fn faces(name: &str, n: usize, seed: u64) -> Vec<Vec<f32>> {
    let mu = identity_mean(name);
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z = rng.random_range(0.8..2.5);
            let a = rng.random_range(0.0..1.0);
            observe(&mu, z, a, &mut rng)
        })
        .collect()
}

#[test]
fn enrols_and_tells_the_teacher_from_strangers() {
    let bank = recogniser_negatives();
    let mut r = TeacherRecognizer::new(RecognizerParams::default(), &bank).unwrap();
    let mut rounds = Vec::new();
    for f in faces("teacher", 900, 1) {
        if let Some(rep) = r.add_sample("teacher", &f).unwrap() {
            rounds.push(rep);
        }
        if r.is_enrolled("teacher") {
            break;
        }
    }
    assert!(r.is_enrolled("teacher"), "{rounds:?}");
    assert!(rounds.last().unwrap().validation_accuracy >= 0.99);
    let teacher = faces("teacher", 200, 2);
    let strangers: Vec<Vec<f32>> = ["distractor-1", "distractor-2", "someone"]
        .iter()
        .flat_map(|n| faces(n, 100, 3))
        .collect();
    let score = |v: &[Vec<f32>]| {
        let refs: Vec<Option<&[f32]>> = v.iter().map(|f| Some(f.as_slice())).collect();
        r.scores("teacher", &refs).unwrap()
    };
    let accepted = score(&teacher).iter().filter(|s| s.unwrap() > 0.5).count();
    let false_accepts = score(&strangers)
        .iter()
        .filter(|s| s.unwrap() > 0.5)
        .count();
    assert!(accepted >= 196, "{accepted}/200 teacher faces accepted");
    assert_eq!(false_accepts, 0);
    // In a frame: the teacher is picked out among strangers and a face-less skeleton.
    let frame: Vec<Option<&[f32]>> = vec![Some(&strangers[0]), None, Some(&teacher[0])];
    let got = r.recognise("teacher", &frame).unwrap().unwrap();
    assert_eq!(got.skeleton, 2);
}

#[test]
fn bad_embeddings_are_named() {
    assert!(TeacherRecognizer::new(RecognizerParams::default(), &[]).is_err());
    let bank = negative_bank(5, 4, 1);
    let mut r = TeacherRecognizer::new(RecognizerParams::default(), &bank).unwrap();
    let e = r.add_sample("t", &[0.0; 5]).unwrap_err().to_string();
    assert!(e.contains("has 5 values"), "{e}");
    let mut f = faces("t", 1, 1).remove(0);
    f[3] = f32::NAN;
    let e = r.add_sample("t", &f).unwrap_err().to_string();
    assert!(e.contains("[3] is NaN"), "{e}");
    let e = r.scores("t", &[]).unwrap_err().to_string();
    assert!(e.contains("no recognition model"), "{e}");
}

fn blobs(n: usize, seed: u64) -> (Vec<[f64; N_FEATURES]>, Vec<bool>) {
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..n {
        let pos = i % 2 == 0;
        let mut f = [0.0; N_FEATURES];
        for (j, v) in f.iter_mut().enumerate() {
            let centre = if pos && j < 4 { 0.3 } else { 0.0 };
            *v = centre + rng.random_range(-0.2..0.2);
        }
        x.push(f);
        y.push(pos);
    }
    (x, y)
}

#[test]
fn cue_model_trains_round_trips_and_checks_its_kind() {
    let (x, y) = blobs(120, 1);
    let (m, grid) = CueModel::train(CueKind::MutualGaze, &x, &y, &CueTraining::coarse(3)).unwrap();
    assert_eq!(grid.points.len(), 9);
    assert!(m.report.cv_accuracy_mean > 0.9, "{:?}", m.report);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mg.json");
    m.save(&path).unwrap();
    let back = CueModel::load(&path, CueKind::MutualGaze).unwrap();
    let (xt, _) = blobs(20, 2);
    for f in &xt {
        assert_eq!(
            m.probability_one(f).unwrap(),
            back.probability_one(f).unwrap()
        );
    }
    let e = CueModel::load(&path, CueKind::HandSelection)
        .unwrap_err()
        .to_string();
    assert!(e.contains("is a mutual-gaze model"), "{e}");
    std::fs::write(&path, "{\"format\": \"socialteach-model\"}").unwrap();
    let e = CueModel::load(&path, CueKind::MutualGaze)
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected \"socialteach-social-model\""), "{e}");
    // One class only.
    let e = CueModel::train(
        CueKind::MutualGaze,
        &x,
        &vec![true; x.len()],
        &CueTraining::coarse(2),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("0 negative"), "{e}");
}

#[test]
fn the_trackers_and_the_cue_trainings_parameters_are_checked() {
    use socialteach_types::params::ParamGuard;
    socialteach_social::TrackerParams::default()
        .check()
        .unwrap();
    socialteach_social::CueTraining::default().check().unwrap();
    let e = socialteach_social::TrackerParams {
        max_size_ratio: 0.5,
        ..Default::default()
    }
    .check()
    .unwrap_err();
    assert_eq!(e.name, "max_size_ratio", "{e}");
    let e = socialteach_social::CueTraining {
        folds: 1,
        ..socialteach_social::CueTraining::coarse(2)
    }
    .check()
    .unwrap_err();
    assert!(e.name.starts_with("folds"), "{e}");
    let e = socialteach_social::CueTraining::coarse(0)
        .check()
        .unwrap_err();
    assert!(e.name.contains("--grid"), "{e}");
}
