#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `socialteach perceive` on a real photo: OpenPose JSON that our own reader accepts, a drawing,
//! and clear errors on bad input. Without the `perception` feature the command says how to get it.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

#[cfg(feature = "perception")]
#[test]
fn writes_openpose_json_for_a_photo() {
    let tmp = tempfile::tempdir().unwrap();
    let images = tmp.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../perception/tests/data/astronaut.png"
        ),
        images.join("astronaut.png"),
    )
    .unwrap();
    // Not an image: skipped by extension; an empty folder is refused.
    std::fs::write(images.join("notes.txt"), "not an image").unwrap();
    let out = tmp.path().join("out");
    let draw = tmp.path().join("draw");
    let o = run(&[
        "perceive",
        "--images",
        images.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--draw",
        draw.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["images"], 1);
    assert_eq!(summary["people"], 1);
    let people =
        socialteach_formats::openpose::read_file(&out.join("astronaut_keypoints.json")).unwrap();
    assert_eq!(people.len(), 1);
    assert!(people[0].body[0].c > 0.5, "nose {:?}", people[0].body[0]);
    // Face-70 with the gaze features' points: eye contours 36-47 and pupils 68, 69.
    let face = people[0].face.as_ref().expect("face keypoints");
    for i in (36..48).chain(68..70) {
        assert!(face[i].c > 0.5, "face {i}: {:?}", face[i]);
    }
    assert!(face[68].x < face[69].x, "her right pupil on the image left");
    assert!(
        summary["face_ms_median"].as_f64().unwrap() > 0.0,
        "{summary}"
    );
    assert!(
        summary["detector_ms_median"].as_f64().unwrap() > 0.0,
        "{summary}"
    );
    // One 128-D face embedding per person, in the keypoint file's order.
    let faces: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("astronaut_faces.json")).unwrap())
            .unwrap();
    assert_eq!(
        faces["embeddings"][0].as_array().unwrap().len(),
        128,
        "{faces}"
    );
    // The gaze features can be computed from these real keypoints; the shipped mutual-gaze
    // SVM, trained on simulated keypoints, gives her (looking into the camera) 0.14 (README,
    // docs/perception.md): it does not transfer to real keypoints, which is why eye contact on
    // perceived people is judged by the face look.
    let x = socialteach_social::features::face_feature(&people[0]).expect("gaze features");
    let svm =
        socialteach_social::shipped::cue_model(socialteach_social::CueKind::MutualGaze).unwrap();
    let p = svm.probability_one(&x).unwrap();
    eprintln!("the shipped mutual-gaze SVM on the astronaut: {p:.3}");
    assert!(
        (p - 0.14).abs() < 0.01,
        "the shipped SVM gives the astronaut {p:.3}, the docs 0.14"
    );
    let png = image::open(draw.join("astronaut.png")).unwrap();
    assert_eq!((png.width(), png.height()), (512, 512));

    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = run(&[
        "perceive",
        "--images",
        empty.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no PNG or JPEG images"));
    let o = run(&[
        "perceive",
        "--images",
        images.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--models",
        "/nonexistent",
    ]);
    assert_eq!(o.status.code(), Some(3), "a missing model file");
    assert!(String::from_utf8_lossy(&o.stderr).contains("pose_landmark_full.onnx"));
}

#[cfg(feature = "perception")]
#[test]
fn perceives_the_people_of_a_recorded_session() {
    use socialteach_formats::session::{Session, SessionWriter};
    use socialteach_types::{DepthImage, Frame, Intrinsics};
    let tmp = tempfile::tempdir().unwrap();
    let rgb = socialteach_formats::images::read_rgb(
        std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../perception/tests/data/two-people.png"
        )),
        None,
    )
    .unwrap();
    // A three-frame recording of the two-people photo, flat depth, no skeletons.
    let rec = tmp.path().join("rec");
    let mut w = SessionWriter::create(&rec, "photo", Some("test"), Intrinsics::default()).unwrap();
    for i in 0..3u64 {
        let depth = DepthImage::from_metres(640, 480, vec![1.5; 640 * 480]).unwrap();
        let f = Frame::new(i, i as f64 / 7.0, rgb.clone(), depth, Intrinsics::default()).unwrap();
        w.add_frame(&f, None).unwrap();
    }
    w.finish().unwrap();
    let out = tmp.path().join("perceived");
    let o = run(&[
        "perceive",
        "--session",
        rec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        summary["people_per_frame"],
        serde_json::json!([2, 2, 2]),
        "{summary}"
    );
    let s = Session::open(&out).unwrap();
    assert_eq!(s.len(), 3);
    // A session is one video: the people are followed, each keeps their id.
    assert_eq!(summary["tracking"], true, "{summary}");
    assert_eq!(summary["tracks"]["searched_from_scratch"], 1, "{summary}");
    let ids = |s: &Session, i: usize| -> Vec<Option<u32>> {
        s.read_skeletons(i).unwrap().iter().map(|p| p.id).collect()
    };
    let first = ids(&s, 0);
    assert!(
        first.iter().all(Option::is_some) && first[0] != first[1],
        "{first:?}"
    );
    assert!((1..3).all(|i| ids(&s, i) == first));
    for i in 0..3 {
        let people = s.read_skeletons(i).unwrap();
        assert_eq!(people.len(), 2);
        assert!(people.iter().all(|p| p.face.is_some()));
        assert_eq!(s.read_frame(i).unwrap().rgb, rgb);
        // A face embedding per person, and the loop's frame source takes them.
        let faces = s.read_faces(i).unwrap().expect("faces file");
        assert!(faces
            .iter()
            .all(|f| f.as_ref().is_some_and(|e| e.len() == 128)));
        let (_, sk, seen) = socialteach_pipeline::teach::FrameSource::frame(&s, i).unwrap();
        assert_eq!((sk.len(), seen), (2, faces));
    }
    // The two people are the same person (the photo and its mirror image): closer than the
    // 0.6 of different people.
    let f = s.read_faces(0).unwrap().unwrap();
    let d = socialteach_perception::embed::distance(f[0].as_ref().unwrap(), f[1].as_ref().unwrap());
    assert!(d < 0.4, "{d}");
    // The output is a new session: writing over it is refused.
    let o = run(&[
        "perceive",
        "--session",
        rec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("refusing to overwrite"));
    // --no-track: each frame on its own, no ids, the same people.
    let plain = tmp.path().join("plain");
    let o = run(&[
        "perceive",
        "--session",
        rec.to_str().unwrap(),
        "--out",
        plain.to_str().unwrap(),
        "--no-track",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["tracking"], false, "{summary}");
    assert_eq!(summary["people_per_frame"], serde_json::json!([2, 2, 2]));
    let p = Session::open(&plain).unwrap();
    assert!((0..3).all(|i| p.read_skeletons(i).unwrap().iter().all(|s| s.id.is_none())));
    // --track is for image folders; --no-track is not.
    let o = run(&[
        "perceive",
        "--session",
        rec.to_str().unwrap(),
        "--out",
        tmp.path().join("x").to_str().unwrap(),
        "--track",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--track is for --images"));
}

/// `perceive --images DIR --track`: the folder as one video's frames, in name order; each
/// person's id in `person_id` and in the faces file's `ids`. Without `--track` no ids.
#[cfg(feature = "perception")]
#[test]
fn an_image_folder_is_one_video_with_track() {
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let photo = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../perception/tests/data/two-people.png"
    ));
    for i in 0..3 {
        std::fs::copy(photo, frames.join(format!("frame_{i:02}.png"))).unwrap();
    }
    let ids_of = |out: &std::path::Path, i: usize| -> (Vec<serde_json::Value>, serde_json::Value) {
        let k: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("frame_{i:02}_keypoints.json"))).unwrap(),
        )
        .unwrap();
        let f: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("frame_{i:02}_faces.json"))).unwrap(),
        )
        .unwrap();
        (
            k["people"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["person_id"][0].clone())
                .collect(),
            f["ids"].clone(),
        )
    };
    let tracked = tmp.path().join("tracked");
    let o = run(&[
        "perceive",
        "--images",
        frames.to_str().unwrap(),
        "--out",
        tracked.to_str().unwrap(),
        "--track",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (first, faces) = ids_of(&tracked, 0);
    assert_eq!(first.len(), 2);
    assert!(first.iter().all(|v| v.as_i64().is_some_and(|n| n >= 0)) && first[0] != first[1]);
    assert_eq!(faces, serde_json::Value::Array(first.clone()));
    for i in 1..3 {
        assert_eq!(ids_of(&tracked, i).0, first);
    }
    let plain = tmp.path().join("plain");
    let o = run(&[
        "perceive",
        "--images",
        frames.to_str().unwrap(),
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (ids, faces) = ids_of(&plain, 0);
    assert_eq!(ids, vec![serde_json::json!(-1); 2]);
    assert_eq!(faces, serde_json::Value::Null);
}

#[cfg(not(feature = "perception"))]
#[test]
fn says_how_to_build_it() {
    let o = run(&["perceive", "--images", ".", "--out", "/tmp/unused"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("build the default binary"));
}
