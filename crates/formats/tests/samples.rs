//! The shipped samples (written by `scripts/make_samples.py`, a second implementation of the
//! formats) read back consistently across formats.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use std::path::{Path, PathBuf};

use socialteach_formats::{openpose, session::Session, yarp_openpose};

fn samples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../samples")
}

#[test]
fn bottle_and_json_carry_the_same_people() {
    let files = openpose::list_folder(&samples().join("openpose")).unwrap();
    let bottles = yarp_openpose::read_file(&samples().join("yarp/target.txt")).unwrap();
    assert_eq!(bottles.len(), 2);
    for (file, from_bottle) in files.iter().zip(&bottles) {
        let from_json = openpose::read_file(file).unwrap();
        assert_eq!(from_json.len(), from_bottle.len());
        for (j, b) in from_json.iter().zip(from_bottle) {
            // yarpOpenPose never sends hands; body and face must match exactly.
            assert_eq!(j.body, b.body);
            assert_eq!(j.face, b.face);
            assert!(b.hand_left.is_none() && b.hand_right.is_none());
        }
    }
}

#[test]
fn openpose_round_trip_of_samples_is_exact() {
    for file in openpose::list_folder(&samples().join("openpose")).unwrap() {
        let people = openpose::read_file(&file).unwrap();
        let again = openpose::parse(&openpose::to_json(&people), &file).unwrap();
        assert_eq!(again, people, "{}", file.display());
    }
}

#[test]
fn session_frames_decode() {
    let s = Session::open(&samples().join("session-mini")).unwrap();
    assert_eq!(s.len(), 3);
    let f = s.read_frame(2).unwrap();
    assert_eq!((f.rgb.width(), f.rgb.height()), (640, 480));
    // Wall 3 m, teacher 1.6 m, box 1.3 m, top band invalid (see make_samples.py).
    assert_eq!(f.depth.get_m(5, 5), Some(0.0));
    assert_eq!(f.depth.get_m(5, 300), Some(3.0));
    assert_eq!(f.depth.get_m(320, 400), Some(1.6));
    let gt = s.read_ground_truth().unwrap().unwrap();
    let b = gt.annotations[2].bbox;
    let (u, v) = ((b[0] + b[2] / 2.0) as u32, (b[1] + b[3] / 2.0) as u32);
    assert_eq!(f.depth.get_m(u, v), Some(1.3));
    assert_eq!(f.rgb.get(u, v), Some([200, 30, 30]));
    assert_eq!(s.read_skeletons(0).unwrap().len(), 1);
}
