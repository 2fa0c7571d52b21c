#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The bad-input matrix: each case of broken or hostile input through the whole loop gives a
//! defined outcome and no false annotation (every annotation overlaps the object's true box).

use socialteach_formats::session::Session;
use socialteach_pipeline::machine::MachineParams;
use socialteach_pipeline::teach::{teach, FrameData, FrameSource, Method, ScriptedTeacher};
use socialteach_social::SocialCues;
use socialteach_types::{BBox, DepthImage, Frame, Keypoint, Rgb8Image, Skeleton};
use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::{cues, sim};

type Perturb<'a> = dyn Fn(usize, &mut FrameData) + 'a;

struct Perturbed<'a> {
    s: &'a Session,
    f: &'a Perturb<'a>,
}

impl FrameSource for Perturbed<'_> {
    fn len(&self) -> usize {
        self.s.len()
    }
    fn frame(&self, i: usize) -> socialteach_pipeline::Result<FrameData> {
        let mut d = self.s.frame(i)?;
        (self.f)(i, &mut d);
        Ok(d)
    }
}

/// Annotations of the perturbed run, each checked against the true box.
fn run(cues: &mut SocialCues, s: &Session, gt: &BTreeMap<u64, BBox>, f: &Perturb<'_>) -> Vec<u64> {
    let src = Perturbed { s, f };
    let mut teacher = ScriptedTeacher::new("025_mug", 1.0);
    let r = teach(
        &src,
        cues,
        Method::Ours,
        MachineParams::default(),
        &mut teacher,
    )
    .unwrap();
    for a in &r.annotations {
        let g = gt
            .get(&a.frame_id)
            .expect("ground truth of an annotated frame");
        assert!(
            a.bbox.iou(g) > 0.3,
            "false annotation on frame {}: {:?} vs {:?}",
            a.frame_id,
            a.bbox,
            g
        );
    }
    r.annotations.iter().map(|a| a.frame_id).collect()
}

#[test]
fn every_bad_input_has_a_defined_outcome_and_no_false_annotation() {
    let d = tempfile::tempdir().unwrap();
    let enrol = sim(
        socialteach_sim::Scenario::Constrained,
        400,
        1,
        &d.path().join("enrol"),
    );
    let s = sim(
        socialteach_sim::Scenario::Constrained,
        90,
        3,
        &d.path().join("teach"),
    );
    let gt: BTreeMap<u64, BBox> = s
        .read_ground_truth()
        .unwrap()
        .unwrap()
        .annotations
        .iter()
        .map(|a| {
            (
                a.image_id,
                BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3]).unwrap(),
            )
        })
        .collect();
    let mut c = cues(&enrol);
    let base = run(&mut c, &s, &gt, &|_, _| {});
    assert!(
        base.len() >= 20,
        "the unperturbed run collects {} frames",
        base.len()
    );
    let first = base[0] as usize;

    // All-zero depth from the middle of acquisition on: nothing can be segmented there.
    let cut = first + 10;
    let zero = run(&mut c, &s, &gt, &move |i, d| {
        if i >= cut {
            d.0.depth = DepthImage::new(d.0.depth.width(), d.0.depth.height());
        }
    });
    assert!(
        zero.iter().all(|&id| (id as usize) < cut),
        "annotated a frame without depth"
    );
    assert!(!zero.is_empty());

    // Nobody in view: no engagement, no annotation.
    assert!(run(&mut c, &s, &gt, &|_, d| {
        d.1.clear();
        d.2.clear();
    })
    .is_empty());

    // Twenty people: the teacher and 19 faceless copies beside them.
    let crowd = run(&mut c, &s, &gt, &|_, d| {
        let Some(t) = d.1.first().cloned() else {
            return;
        };
        for k in 1..20 {
            let mut p = t.clone();
            for kp in p
                .body
                .iter_mut()
                .chain(p.face.iter_mut().flat_map(|f| f.iter_mut()))
            {
                if kp.c > 0.0 {
                    kp.x = (kp.x + 31.0 * k as f32) % 640.0;
                }
            }
            d.1.push(p);
            d.2.push(None);
        }
    });
    assert!(crowd.len() <= base.len());

    // Confidences above 1 (some pose models): weighed as 1, so the run where the surest
    // keypoints say 1.5 has the same outcome as the run where they say 1.
    let with_sure = |sure: f32| {
        move |_: usize, d: &mut FrameData| {
            for p in &mut d.1 {
                for kp in p
                    .body
                    .iter_mut()
                    .chain(p.face.iter_mut().flat_map(|f| f.iter_mut()))
                {
                    if kp.c >= 0.8 {
                        kp.c = sure;
                    }
                }
            }
        }
    };
    let over = run(&mut c, &s, &gt, &with_sure(1.5));
    let one = run(&mut c, &s, &gt, &with_sure(1.0));
    assert!(!one.is_empty());
    assert_eq!(over, one);

    // The teacher leaves mid-acquisition: nothing is annotated once they are gone.
    let leave = first + 5;
    let left = run(&mut c, &s, &gt, &move |i, d| {
        if i >= leave {
            d.1.clear();
            d.2.clear();
        }
    });
    assert!(left.iter().all(|&id| (id as usize) < leave));

    // A second person whose face embedding is nearly the teacher's, from the start: recognition
    // is ambiguous, nobody is taken for the teacher, nothing is annotated.
    let twin = run(&mut c, &s, &gt, &|_, d| {
        let (Some(t), Some(Some(e))) = (d.1.first().cloned(), d.2.first().cloned()) else {
            return;
        };
        let mut p: Skeleton = t;
        for kp in p
            .body
            .iter_mut()
            .chain(p.face.iter_mut().flat_map(|f| f.iter_mut()))
        {
            if kp.c > 0.0 {
                kp.x = (kp.x - 200.0).max(1.0);
            }
        }
        let near: Vec<f32> = e
            .iter()
            .enumerate()
            .map(|(j, v)| v + if j % 2 == 0 { 1e-4 } else { -1e-4 })
            .collect();
        d.1.push(p);
        d.2.push(Some(near));
    });
    assert!(
        twin.is_empty(),
        "annotated {} frames with a look-alike in view",
        twin.len()
    );
}

#[test]
fn broken_frames_are_refused_with_the_reason() {
    let intr = socialteach_types::Intrinsics::REALSENSE_D435_640X480;
    // Images of the wrong size.
    let e = Frame::new(
        0,
        0.0,
        Rgb8Image::new(640, 480),
        DepthImage::new(320, 240),
        intr,
    )
    .unwrap_err();
    assert!(e.to_string().contains("320"), "{e}");
    // NaN, infinite and negative depth from a sensor become invalid pixels, counted.
    let img =
        socialteach_yarp::Image::from_f32(2, 2, &[f32::NAN, f32::INFINITY, -1.0, 0.5]).unwrap();
    let (dimg, replaced) = socialteach_pipeline::live::to_depth(&img).unwrap();
    assert_eq!(replaced, 3);
    assert_eq!(dimg.as_metres(), &[0.0, 0.0, 0.0, 0.5]);
    // A skeleton bottle that is not one, and embeddings that do not match the skeletons.
    assert!(
        socialteach_formats::yarp_openpose::parse_bottle("((Nose 1 2))", Path::new("x")).is_err()
    );
    let faces = socialteach_yarp::parse_text("((0.1 0.2) ())").unwrap();
    let e = socialteach_pipeline::live::parse_faces(&faces, 3).unwrap_err();
    assert!(
        e.to_string().contains("2 embeddings for 3 skeletons"),
        "{e}"
    );
    let faces = socialteach_yarp::parse_text("((0.1 nan))").unwrap();
    assert!(socialteach_pipeline::live::parse_faces(&faces, 1).is_err());
    let _ = Keypoint::new(0.0, 0.0, 0.0);
}

#[test]
fn the_runtimes_parameters_are_checked_naming_the_one_out_of_range() {
    use socialteach_pipeline::machine::MachineParams;
    use socialteach_types::params::ParamGuard;
    MachineParams::default().check().unwrap();
    socialteach_pipeline::gaze_ctrl::GazeParams::default()
        .check()
        .unwrap();
    socialteach_pipeline::live::LiveConfig::default()
        .check()
        .unwrap();
    socialteach_pipeline::modules::detection::DetectionModule::default()
        .check()
        .unwrap();
    let bad = MachineParams {
        hand_confidence: 1.5,
        ..MachineParams::default()
    };
    let e = bad.check().unwrap_err();
    assert_eq!(e.name, "hand_confidence", "{e}");
    // A configuration checks the parameters it holds.
    let e = socialteach_pipeline::live::LiveConfig {
        machine: bad,
        ..Default::default()
    }
    .check()
    .unwrap_err();
    assert_eq!(e.name, "hand_confidence", "{e}");
    let mut live = socialteach_pipeline::live::LiveConfig::default();
    live.hearing.listen.vad.hangover_ms = 20;
    let e = live.check().unwrap_err();
    assert!(e.name.contains("--vad-hangover"), "{e}");
    let e = socialteach_pipeline::record::RecordConfig {
        method: socialteach_pipeline::teach::Method::Ours,
        machine: MachineParams::default(),
        max_frames: Some(0),
    }
    .check()
    .unwrap_err();
    assert!(e.name.starts_with("max_frames"), "{e}");
    let e = socialteach_pipeline::gaze_ctrl::GazeParams {
        neck_tau_s: f64::NAN,
        ..Default::default()
    }
    .check()
    .unwrap_err();
    assert_eq!(e.name, "neck_tau_s", "{e}");
}
