//! Simulated sessions as users get them: valid sessions, deterministic, with the scenario
//! physics that make the distance-based baseline fail.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_sim::objects::{by_name, OBJECTS};
use socialteach_sim::{simulate, Scenario, SimConfig};

fn run(
    scenario: Scenario,
    object: &str,
    frames: usize,
    seed: u64,
    dir: &std::path::Path,
) -> socialteach_sim::SimSummary {
    let cfg = SimConfig {
        scenario,
        object: by_name(object).unwrap(),
        frames,
        seed,
    };
    simulate(&cfg, dir, &mut |_| {}).unwrap()
}

#[test]
fn inspect_accepts_every_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    for (i, name) in [
        "constrained",
        "from-afar",
        "with-distractors",
        "test",
        "test-shifted",
    ]
    .iter()
    .enumerate()
    {
        let dir = tmp.path().join(name);
        let s = run(name.parse().unwrap(), OBJECTS[i].name, 6, 1, &dir);
        assert_eq!(s.frames, 6);
        let summary = socialteach_formats::inspect::inspect(&dir).unwrap();
        assert_eq!(summary.kind, "session");
        assert_eq!(summary.frames, 6);
        let session = socialteach_formats::session::Session::open(&dir).unwrap();
        let gt = session.read_ground_truth().unwrap().unwrap();
        assert_eq!(gt.categories[0].name, OBJECTS[i].name);
        assert!(
            summary.people_per_frame.iter().all(|&n| n >= 1),
            "{name}: teacher seen in every frame"
        );
    }
}

#[test]
fn same_seed_same_session() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run(Scenario::WithDistractors, "025_mug", 4, 7, &a);
    run(Scenario::WithDistractors, "025_mug", 4, 7, &b);
    for rel in [
        "rgb/000003.png",
        "depth/000003.png",
        "skeletons/000003_keypoints.json",
        "truth/000003.json",
        "ground_truth.json",
    ] {
        assert_eq!(
            std::fs::read(a.join(rel)).unwrap(),
            std::fs::read(b.join(rel)).unwrap(),
            "{rel}"
        );
    }
    let c = tmp.path().join("c");
    run(Scenario::WithDistractors, "025_mug", 4, 8, &c);
    assert_ne!(
        std::fs::read(a.join("rgb/000003.png")).unwrap(),
        std::fs::read(c.join("rgb/000003.png")).unwrap()
    );
}

#[test]
fn distractors_come_closer_than_the_held_object() {
    let tmp = tempfile::tempdir().unwrap();
    let s = run(
        Scenario::WithDistractors,
        "004_sugar_box",
        40,
        2,
        &tmp.path().join("d"),
    );
    let share = s.frames_distractor_closer as f64 / s.frames as f64;
    println!(
        "with-distractors: a distractor is closer than the object in {:.0} % of frames",
        100.0 * share
    );
    assert!(share >= 0.3, "{share}");
    let f = run(
        Scenario::FromAfar,
        "004_sugar_box",
        20,
        2,
        &tmp.path().join("f"),
    );
    assert_eq!(
        f.frames_distractor_closer, 0,
        "from-afar: the object stays the closest thing"
    );
}

#[test]
fn truth_files_carry_what_the_social_modules_need() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("t");
    run(Scenario::Constrained, "035_power_drill", 30, 5, &dir);
    let session = socialteach_formats::session::Session::open(&dir).unwrap();
    let mut contact = 0;
    for (i, f) in session.manifest.frames.iter().enumerate() {
        let t: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(session.path(f.truth.as_ref().unwrap())).unwrap(),
        )
        .unwrap();
        contact += usize::from(t["eye_contact"].as_bool().unwrap());
        let teacher = t["teacher_skeleton_index"].as_u64();
        let skeletons = session.read_skeletons(i).unwrap();
        if let Some(ti) = teacher {
            assert!((ti as usize) < skeletons.len());
        }
        if t["gaze_target"] == "object" {
            assert_eq!(t["looked_at_hand"], t["holding_hand"]);
        } else {
            assert!(t["looked_at_hand"].is_null());
        }
        let emb = &t["people"][0]["face_embedding"];
        if let Some(e) = emb.as_array() {
            assert_eq!(e.len(), 128);
        }
    }
    assert!(contact > 0 && contact < 30, "{contact}");
}
