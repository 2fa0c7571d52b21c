#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Which way a real person looks, left or right, the decision hand selection rests on (the
//! paper classifies the teacher's gaze direction, left or right): on the faces of the real
//! test set (`crates/perception/tests/data/eye-contact.json`) that look away to the image's
//! left or right, the face look's gaze yaw (the rule `HandSelector` uses on perceived people)
//! and the shipped 19-keypoint hand SVM (trained on the simulator; its "right hand" is the
//! image's left for a teacher facing the camera), side by side, against each labeller's
//! directions and against those both agree on.
//!
//! `cargo test -p socialteach --test hand_direction -- --nocapture` prints the table.

use std::path::{Path, PathBuf};

use socialteach_social::{face_look, shipped, CueKind, FaceLookParams, HandSelector};
use socialteach_types::{Hand, Skeleton};

mod common;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../perception/tests/data")
}

struct Face {
    image: String,
    nose: (f64, f64),
    /// Each labeller's direction (`left` / `right` towards the image's side, or another).
    labels: Vec<Option<String>>,
    agreed: Option<String>,
}

#[test]
fn left_and_right_on_real_faces_by_the_face_look_and_the_svm() {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("eye-contact.json")).unwrap())
            .unwrap();
    let match_px = v["match_px"].as_f64().unwrap();
    let faces: Vec<Face> = v["faces"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["label"] == "away")
        .map(|f| Face {
            image: f["image"].as_str().unwrap().into(),
            nose: (
                f["nose"][0].as_f64().unwrap(),
                f["nose"][1].as_f64().unwrap(),
            ),
            labels: f["direction_labels"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.as_str().map(String::from))
                .collect(),
            agreed: f["direction"].as_str().map(String::from),
        })
        .collect();
    assert_eq!(faces.len(), 25);
    let d = tempfile::tempdir().unwrap();
    let images = d.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    for f in &faces {
        let to = images.join(&f.image);
        if !to.exists() {
            std::fs::copy(data().join(&f.image), to).unwrap();
        }
    }
    let out = d.path().join("out");
    let (code, _, err) = common::run(&[
        "perceive",
        "--images",
        images.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let svm = HandSelector::new(shipped::cue_model(CueKind::HandSelection).unwrap()).unwrap();
    let params = FaceLookParams::default();
    // Per face: (face look says image-left, svm says image-left), None where not found.
    let said: Vec<(Option<bool>, Option<bool>)> = faces
        .iter()
        .map(|f| {
            let stem = Path::new(&f.image).file_stem().unwrap().to_str().unwrap();
            let people: Vec<Skeleton> = socialteach_formats::openpose::read_file(
                &out.join(format!("{stem}_keypoints.json")),
            )
            .unwrap();
            let best = people
                .iter()
                .filter_map(|p| {
                    let k = p.face.as_ref()?[30];
                    let dist = (f64::from(k.x) - f.nose.0).hypot(f64::from(k.y) - f.nose.1);
                    (dist < match_px).then_some((p, dist))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((sk, _)) = best else {
                return (None, None);
            };
            let look = face_look::skeleton_look(sk, &params).map(|(_, g)| g.yaw_deg < 0.0);
            // The SVM on the face alone (its feature has no wrists): the look removed.
            let plain = Skeleton {
                look: None,
                ..sk.clone()
            };
            let by_svm = svm.select(&plain).unwrap().map(|c| c.hand == Hand::Right);
            (look, by_svm)
        })
        .collect();
    println!("directions | faces | face look: right / found | hand SVM: right / found");
    println!("---|---|---|---");
    let mut agreed_look = (0, 0);
    for (name, pick) in [
        ("first labeller", 0usize),
        ("second labeller (blind)", 1),
        ("both agree", 2),
    ] {
        let (mut n, mut look, mut svm_) = (0, (0, 0), (0, 0));
        for (f, &(l, s)) in faces.iter().zip(&said) {
            let dir = match pick {
                2 => f.agreed.clone(),
                k => f.labels[k].clone(),
            };
            let left = match dir.as_deref() {
                Some("left") => true,
                Some("right") => false,
                _ => continue,
            };
            n += 1;
            if let Some(l) = l {
                look.1 += 1;
                look.0 += usize::from(l == left);
            }
            if let Some(s) = s {
                svm_.1 += 1;
                svm_.0 += usize::from(s == left);
            }
        }
        println!(
            "{name} | {n} | {} / {} | {} / {}",
            look.0, look.1, svm_.0, svm_.1
        );
        if pick == 2 {
            agreed_look = look;
        }
    }
    // The faces both labellers call left or right and that are found: measured 2 of 2
    // (docs/social.md, "Hand selection on real people"), one face of slack.
    assert!(agreed_look.1 + 1 >= 2, "{agreed_look:?}");
    assert!(agreed_look.0 + 1 >= 2, "{agreed_look:?}");
}
