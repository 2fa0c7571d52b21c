#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The loop in closed loop with the simulator: the camera follows the robot's gaze, so during
//! acquisition the held object stays nearer the middle of the image than a still camera
//! keeps it, and the annotations still match the truth of what this camera saw.

use socialteach_experiment::sim_scene::SimScene;
use socialteach_formats::session::Session;
use socialteach_pipeline::machine::MachineParams;
use socialteach_pipeline::teach::{teach, teach_in, Method, ScriptedTeacher, TeachResult};
use socialteach_sim::{objects, Scenario, SimConfig};
use socialteach_social::session::read_truth;
use socialteach_types::{BBox, Hand};

#[path = "../../pipeline/tests/common/mod.rs"]
mod common;
use common::{cues_enrolled_by, sim};

/// Mean distance of the true object box centre from the image centre over the annotated
/// frames (pixels), after checking every annotation against the truth of its frame.
fn off_centre(s: &Session, r: &TeachResult) -> f64 {
    let gt = s.read_ground_truth().unwrap().unwrap();
    let mut d = Vec::new();
    for a in &r.annotations {
        let g = gt
            .annotations
            .iter()
            .find(|g| g.image_id == a.frame_id)
            .expect("truth of an annotated frame");
        let g = BBox::from_xywh(g.bbox[0], g.bbox[1], g.bbox[2], g.bbox[3]).unwrap();
        assert!(
            a.bbox.iou(&g) > 0.3,
            "frame {}: {:?} vs {g:?}",
            a.frame_id,
            a.bbox
        );
        let (cx, cy) = g.centre();
        d.push((cx - 320.0).hypot(cy - 240.0));
    }
    d.iter().sum::<f64>() / d.len() as f64
}

#[test]
fn the_camera_follows_the_gaze_and_keeps_the_object_in_the_middle() {
    let dir = tempfile::tempdir().unwrap();
    let enrol = sim(Scenario::Test, 70, 98, &dir.path().join("enrol"));
    let cues = |s: &Session| cues_enrolled_by(s, 60);
    let config = SimConfig {
        scenario: Scenario::Constrained,
        object: objects::by_name("004_sugar_box").unwrap(),
        frames: 100,
        seed: 3,
    };
    let params = MachineParams {
        target_frames: 40,
        ..MachineParams::default()
    };

    // Still camera: the recorded sequence.
    let still_dir = dir.path().join("still");
    socialteach_sim::simulate(&config, &still_dir, &mut |_| {}).unwrap();
    let still = Session::open(&still_dir).unwrap();
    let hand: Hand = read_truth(&still, 0).unwrap().unwrap().holding_hand;
    let mut teacher = ScriptedTeacher::new("004_sugar_box", 0.5).holding(Some(hand));
    let r_still = teach(
        &still,
        &mut cues(&enrol),
        Method::Ours,
        params,
        &mut teacher,
    )
    .unwrap();

    // Closed loop: the same teacher and scene, the camera turned by the gaze controller.
    let seen_dir = dir.path().join("seen");
    let profile = socialteach_experiment::profile::Profile::default();
    let truth_file = dir.path().join("seen-truth.jsonl");
    let mut scene = SimScene::create(
        &config,
        Some(&seen_dir),
        &truth_file,
        "closed loop",
        &profile,
    )
    .unwrap();
    assert_eq!(scene.holding_hand().parse::<Hand>().unwrap(), hand);
    let mut teacher = ScriptedTeacher::new("004_sugar_box", 0.5).holding(Some(hand));
    let r_seen = teach_in(
        &mut scene,
        &mut cues(&enrol),
        Method::Ours,
        params,
        &mut teacher,
    )
    .unwrap();
    let gt = scene.finish().unwrap();
    let seen = Session::open(&seen_dir).unwrap();
    // The truth kept is the session's: one line per frame, the same COCO boxes.
    assert_eq!(seen.read_ground_truth().unwrap().as_ref(), Some(&gt));
    let lines = std::fs::read_to_string(&truth_file).unwrap();
    assert_eq!(lines.lines().count(), seen.len());
    let secs = profile.seconds();
    assert!(
        secs["render frames"] > 0.0 && secs["write frames (PNG)"] > 0.0,
        "{secs:?}"
    );

    assert!(
        r_still.annotations.len() >= 20,
        "{}",
        r_still.annotations.len()
    );
    assert!(
        r_seen.annotations.len() >= 30,
        "{}",
        r_seen.annotations.len()
    );
    let (a, b) = (off_centre(&still, &r_still), off_centre(&seen, &r_seen));
    println!("object off the image centre while collecting: still {a:.0} px, following {b:.0} px");
    assert!(b < 0.6 * a, "following {b:.0} px vs still {a:.0} px");
    // The camera really turned, and the truth of each frame says where it looked.
    let last = r_seen.annotations.last().unwrap().frame_index;
    let t: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(seen_dir.join(format!("truth/{last:06}.json"))).unwrap(),
    )
    .unwrap();
    let turn = t["camera"]["azimuth_deg"]
        .as_f64()
        .unwrap()
        .hypot(t["camera"]["elevation_deg"].as_f64().unwrap());
    assert!(turn > 2.0, "{t}");
}
