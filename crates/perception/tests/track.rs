//! People followed from frame to frame on videos made from real photos (the scenes of
//! `examples/common/sequence.rs`, shortened): each person is found once in every frame, keeps
//! one id, and has the face-70 the per-frame mode gives; the detectors run only on the first
//! frame and the scans.
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_perception::people::{PeopleParams, PeoplePipeline};
use socialteach_perception::track::{PeopleTracker, TrackParams};
use socialteach_perception::Models;

mod common;
#[path = "../examples/common/sequence.rs"]
mod sequence;

const FRAMES: usize = 15;

/// Found once per frame, each person's id per frame, face-70 distances, the tracker's counts.
type Followed = (
    Vec<bool>,
    Vec<Vec<Option<u32>>>,
    Vec<f32>,
    socialteach_perception::track::TrackCounts,
);

/// Per frame of scene `name` (FRAMES frames): whether everyone was found once, each person's
/// id, and the face-70 distance to the per-frame mode's in face widths (per person and frame
/// where both have the face); and the tracker's counts.
fn follow(name: &str) -> Followed {
    let models = Models::from_env();
    let actors = sequence::actors(&mut sequence::measuring_pipeline());
    let background = sequence::background();
    let scene = sequence::scenes(FRAMES)
        .into_iter()
        .find(|s| s.name == name)
        .unwrap();
    let mut per_frame = PeoplePipeline::load(&models, PeopleParams::default()).unwrap();
    let mut tracker = PeopleTracker::new(
        PeoplePipeline::load(&models, PeopleParams::default()).unwrap(),
        TrackParams::default(),
    )
    .unwrap();
    let (mut once, mut ids, mut dist) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..FRAMES {
        let (rgb, truth) = sequence::frame(&background, &actors, &scene, i);
        let tracked = tracker.people(&rgb, name).unwrap();
        let reference = per_frame.people(&rgb, name).unwrap();
        let (on, found_once) = sequence::matches(&tracked.skeletons, &truth);
        let (on_ref, _) = sequence::matches(&reference.skeletons, &truth);
        once.push(found_once);
        ids.push(
            on.iter()
                .map(|k| k.and_then(|k| tracked.skeletons[k].id))
                .collect(),
        );
        for (p, place) in truth.iter().enumerate() {
            let (Some(a), Some(b)) = (on[p], on_ref[p]) else {
                continue;
            };
            if let (Some(fa), Some(fb)) = (
                tracked.skeletons[a].face.as_deref(),
                reference.skeletons[b].face.as_deref(),
            ) {
                dist.push(sequence::face_distance(fa, fb) / place.face);
            }
        }
    }
    (once, ids, dist, tracker.counts())
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

#[test]
fn two_near_people_are_followed_with_their_ids_and_faces() {
    if common::models(&common::PEOPLE).is_none() {
        return;
    }
    let (once, ids, dist, counts) = follow("two near");
    // docs/perception.md: found once in every frame; face-70 0.005 face widths from the
    // per-frame mode's (median; held with half of that again as slack).
    assert!(once.iter().all(|&o| o), "found once: {once:?}");
    let first = &ids[0];
    assert!(first[0].is_some() && first[1].is_some() && first[0] != first[1]);
    assert!(ids.iter().all(|f| f == first), "ids: {ids:?}");
    assert!(
        dist.len() >= 2 * FRAMES - 1,
        "{} faces compared",
        dist.len()
    );
    let m = median(dist);
    assert!(
        m <= 0.01,
        "face-70 to the per-frame mode's: median {m} face widths"
    );
    // The detectors ran from scratch on the first frame only; the faces' embeddings were
    // reused in most frames.
    assert_eq!(counts.searches, 1, "{counts:?}");
    assert!(counts.reused > counts.embedded, "{counts:?}");
}

#[test]
fn a_person_far_away_is_followed_once_found() {
    if common::models(&common::PEOPLE).is_none() {
        return;
    }
    let (once, ids, _, counts) = follow("far");
    // docs/perception.md: found once in 97 % of the frames (29 of 30).
    let n = once.iter().filter(|&&o| o).count();
    assert!(
        n + 1 >= FRAMES,
        "found once in {n} of {FRAMES} frames: {once:?}"
    );
    let seen: Vec<u32> = ids.iter().filter_map(|f| f[0]).collect();
    assert!(seen.windows(2).all(|w| w[0] == w[1]), "ids: {ids:?}");
    assert!(counts.searches <= 2, "{counts:?}");
}
