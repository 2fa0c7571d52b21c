//! Time of all social cues for one frame with 5 people (recognition of 5 faces, tracking,
//! mutual gaze and hand selection of the teacher), the embedder excluded, on one core.
//!
//!     cargo run --release -p socialteach-social --example cues_speed -- [MODELS_DIR]

use rand::{Rng, SeedableRng};
use socialteach_sim::faces::{identity_mean, observe, recogniser_negatives};
use socialteach_social::{
    CueKind, CueModel, EyeContactParams, HandSelector, MutualGaze, RecognizerParams, SocialCues,
    TeacherRecognizer,
};
use socialteach_types::skeleton::{body, FACE_70};
use socialteach_types::{Keypoint, Skeleton};

fn person(x: f32, rng: &mut impl Rng) -> Skeleton {
    let mut sk = Skeleton::default();
    for (i, k) in sk.body.iter_mut().enumerate() {
        *k = Keypoint::new(
            x + rng.random_range(-40.0..40.0),
            100.0 + 15.0 * i as f32,
            0.8,
        );
    }
    sk.body[body::NOSE] = Keypoint::new(x, 80.0, 0.9);
    sk.body[body::R_EYE] = Keypoint::new(x - 8.0, 74.0, 0.9);
    sk.body[body::L_EYE] = Keypoint::new(x + 8.0, 74.0, 0.9);
    sk.body[body::R_EAR] = Keypoint::new(x - 20.0, 78.0, 0.8);
    sk.body[body::L_EAR] = Keypoint::new(x + 20.0, 78.0, 0.8);
    let mut face = Box::new([Keypoint::MISSING; FACE_70]);
    for (i, k) in face.iter_mut().enumerate() {
        *k = Keypoint::new(
            x + rng.random_range(-15.0..15.0),
            70.0 + (i % 10) as f32,
            0.8,
        );
    }
    sk.face = Some(face);
    sk
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args().nth(1).unwrap_or_else(|| "models".into());
    let gaze = CueModel::load(
        format!("{dir}/mutual-gaze.json").as_ref(),
        CueKind::MutualGaze,
    )?;
    let hand = CueModel::load(
        format!("{dir}/hand-selection.json").as_ref(),
        CueKind::HandSelection,
    )?;
    let mut rng = rand::rngs::SmallRng::seed_from_u64(1);
    let mut rec = TeacherRecognizer::new(RecognizerParams::default(), &recogniser_negatives())?;
    let mu = identity_mean("teacher");
    while !rec.is_enrolled("teacher") {
        let f = observe(&mu, 1.5, 0.2, &mut rng);
        rec.add_sample("teacher", &f)?;
    }
    let mut cues = SocialCues::new(
        Some("teacher".into()),
        rec,
        MutualGaze::new(gaze, EyeContactParams::default())?,
        HandSelector::new(hand)?,
    )?;
    let people: Vec<Skeleton> = (0..5)
        .map(|i| person(80.0 + 120.0 * i as f32, &mut rng))
        .collect();
    let names = ["teacher", "a", "b", "c", "d"];
    let faces: Vec<Vec<f32>> = names
        .iter()
        .map(|n| observe(&identity_mean(n), 1.5, 0.2, &mut rng))
        .collect();
    let refs: Vec<Option<&[f32]>> = faces.iter().map(|f| Some(f.as_slice())).collect();
    let n = 5000;
    for i in 0..200 {
        cues.step(i as f64 / 30.0, &people, &refs)?;
    }
    let t = std::time::Instant::now();
    let mut found = 0;
    for i in 0..n {
        let c = cues.step((200 + i) as f64 / 30.0, &people, &refs)?;
        found += usize::from(c.teacher.is_some_and(|o| o.skeleton == 0));
    }
    let per = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "all social cues, 5 people, one core: {:.1} us per frame ({n} frames; teacher found in {found}; target <= 1000 us)",
        per * 1e6
    );
    Ok(())
}
