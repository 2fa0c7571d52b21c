//! The detector on small simulated sessions: training from ground truth, detection, model
//! files, adding and forgetting classes, bad inputs.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use socialteach_detect::detector::{ClassData, Runtime};
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{ClassicalFeatures, DetectorParams, OnlineDetector, TrainImage, View};
use socialteach_formats::session::Session;
use socialteach_sim::{objects, simulate, Scenario, SimConfig};
use socialteach_types::{BBox, Frame, Label};

fn session(dir: &std::path::Path, scenario: Scenario, object: &str, frames: usize) -> Session {
    let d = dir.join(scenario.name()).join(object);
    simulate(
        &SimConfig {
            scenario,
            object: objects::by_name(object).unwrap(),
            frames,
            seed: 4,
        },
        &d,
        &mut |_| {},
    )
    .unwrap();
    Session::open(&d).unwrap()
}

fn frames_and_boxes(s: &Session) -> Vec<(Frame, Vec<BBox>)> {
    let gt = s.read_ground_truth().unwrap().unwrap();
    (0..s.len())
        .map(|i| {
            let f = s.read_frame(i).unwrap();
            let boxes = gt
                .annotations
                .iter()
                .filter(|a| a.image_id == f.id)
                .map(|a| BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3]).unwrap())
                .collect();
            (f, boxes)
        })
        .collect()
}

fn data(rt: &mut Runtime<'_>, fb: &[(Frame, Vec<BBox>)], p: &DetectorParams) -> ClassData {
    let images: Vec<TrainImage<'_>> = fb
        .iter()
        .filter(|(_, b)| !b.is_empty())
        .map(|(f, b)| TrainImage {
            view: View {
                rgb: &f.rgb,
                depth: Some(&f.depth),
                intrinsics: &f.intrinsics,
            },
            boxes: b.clone(),
        })
        .collect();
    rt.prepare(&images, p).unwrap()
}

#[test]
fn trains_detects_round_trips_adds_and_forgets() {
    let tmp = tempfile::tempdir().unwrap();
    let mug = frames_and_boxes(&session(tmp.path(), Scenario::Constrained, "025_mug", 24));
    let boxc = frames_and_boxes(&session(
        tmp.path(),
        Scenario::Constrained,
        "004_sugar_box",
        24,
    ));
    let test = frames_and_boxes(&session(tmp.path(), Scenario::Test, "025_mug", 8));
    let p = DetectorParams {
        centres: 200,
        ..DetectorParams::default()
    };
    let mut props = DepthProposals::new(DepthProposalParams::default()).unwrap();
    let mut fe = ClassicalFeatures::new();
    let mut det = OnlineDetector::new(p.clone(), &fe).unwrap();
    let mut rt = Runtime {
        proposals: &mut props,
        features: &mut fe,
    };
    let d_mug = data(&mut rt, &mug, &p);
    let d_box = data(&mut rt, &boxc, &p);
    assert!(d_mug.n_positives() >= 24 && d_mug.n_negatives() > 100);
    let rep = det
        .add_class(&Label::new("025_mug").unwrap(), &d_mug)
        .unwrap();
    assert!(rep.fits >= 1 && rep.negatives_used <= rep.negatives_available);
    let mug_model = det.classes[0].clone();
    det.add_class(&Label::new("004_sugar_box").unwrap(), &d_box)
        .unwrap();
    // Adding a class leaves the first untouched.
    assert_eq!(det.classes[0], mug_model);
    assert_eq!(det.labels(), ["025_mug", "004_sugar_box"]);

    // The mug is found in most test frames, at the right place.
    let mut hits = 0;
    let mut all = Vec::new();
    for (f, boxes) in &test {
        let view = View {
            rgb: &f.rgb,
            depth: Some(&f.depth),
            intrinsics: &f.intrinsics,
        };
        let dets = rt.detect(&det, &view).unwrap();
        assert!(dets.len() <= p.max_detections);
        assert!(dets.windows(2).all(|w| w[0].score >= w[1].score));
        if let (Some(top), Some(g)) = (dets.first(), boxes.first()) {
            hits += usize::from(top.label.as_str() == "025_mug" && top.bbox.iou(g) >= 0.5);
        }
        all.push(dets);
    }
    assert!(hits >= 5, "{hits} of {} test frames", test.len());

    // Save and load: identical detections.
    let path = tmp.path().join("det.json");
    det.save(&path).unwrap();
    let back = OnlineDetector::load(&path).unwrap();
    for ((f, _), before) in test.iter().zip(&all) {
        let view = View {
            rgb: &f.rgb,
            depth: Some(&f.depth),
            intrinsics: &f.intrinsics,
        };
        assert_eq!(&rt.detect(&back, &view).unwrap(), before);
    }

    // Forgetting the box keeps the mug as it was.
    det.forget("004_sugar_box").unwrap();
    assert_eq!(det.classes, vec![mug_model]);
    let e = det.forget("037_scissors").unwrap_err().to_string();
    assert!(e.contains("no class \"037_scissors\""), "{e}");

    // Bad inputs.
    let (f, _) = &mug[0];
    let view = View {
        rgb: &f.rgb,
        depth: Some(&f.depth),
        intrinsics: &f.intrinsics,
    };
    let outside = TrainImage {
        view,
        boxes: vec![BBox::new(700.0, 10.0, 760.0, 50.0).unwrap()],
    };
    let e = rt.prepare(&[outside], &p).unwrap_err().to_string();
    assert!(e.contains("outside the 640x480 image"), "{e}");
    let e = det
        .add_class(
            &Label::new("empty").unwrap(),
            &ClassData {
                dim: d_mug.dim,
                ..ClassData::default()
            },
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("no positive samples"), "{e}");
    std::fs::write(
        &path,
        "{\"format\": \"socialteach-detector\", \"version\": 9}",
    )
    .unwrap();
    let e = OnlineDetector::load(&path).unwrap_err().to_string();
    assert!(e.contains("version Some(9)"), "{e}");
}
