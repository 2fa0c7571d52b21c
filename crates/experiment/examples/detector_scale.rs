//! The on-line detector taught many objects one after another, as the robot would: each new
//! procedural object of the simulator (`proc-000` ...) added to the existing model from its
//! frames, and the model measured after 10, 30 and 100 objects.
//!
//! ```sh
//! cargo run --release -p socialteach-experiment --example detector_scale -- [COUNTS] [FRAMES] [TEST] [OUT]
//! ```
//!
//! COUNTS: the numbers of objects to measure at (default `10,30,100`); FRAMES: training frames
//! per object (default 300: the constrained scenario, the teacher holding it, a still camera, the
//! simulator's true boxes: this is the detector's benchmark, not the annotation's); TEST: held-out
//! frames per object (default 10, the `test` scenario); OUT: where `scale.json` and `scale.png`
//! go (default `scale-out`).
//!
//! Prints, per number of objects: the time to add the last object and the mean over the last ten,
//! the total training time, the model's size, the detection time per frame (the shared proposals
//! and features, and the classifiers' scoring), and mAP@0.5 on the held-out frames of every object
//! taught so far. The data (rendering, proposals, features) is made two objects at a time on two
//! threads; the objects are then added one by one with nothing else running, so the times to add
//! them are the detector's alone.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use socialteach_detect::detector::ClassData;
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{
    ClassicalFeatures, DetectorParams, FeatureExtractor, OnlineDetector, ProposalSource, Runtime,
    TrainImage, View,
};
use socialteach_formats::coco::{CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use socialteach_sim::objects::{procedural, ObjectModel};
use socialteach_sim::{Look, Scenario, SimConfig, Teaching};
use socialteach_types::{BBox, Label};

type Error = Box<dyn std::error::Error + Send + Sync>;

/// A held-out frame: its proposals, their features and the object's true box.
struct TestFrame {
    boxes: Vec<BBox>,
    feats: Vec<f64>,
    truth: Option<BBox>,
}

/// One object's training data and held-out frames, and the seconds spent on the held-out
/// frames' proposals and features (the shared part of detection).
struct ObjectData {
    data: ClassData,
    test: Vec<TestFrame>,
    shared_s: f64,
}

fn make(
    o: ObjectModel,
    frames: usize,
    test: usize,
    params: &DetectorParams,
) -> Result<ObjectData, Error> {
    let mut props = DepthProposals::new(DepthProposalParams::default())?;
    let mut fe = ClassicalFeatures::new();
    let mut data = ClassData::default();
    let sim = |scenario, frames| SimConfig {
        scenario,
        object: o,
        frames,
        seed: 1,
    };
    let mut t = Teaching::new(&sim(Scenario::Constrained, frames))?;
    while let Some(f) = t.step(Look::default())? {
        let Some((b, _)) = f.object else { continue };
        let mut rt = Runtime {
            proposals: &mut props,
            features: &mut fe,
        };
        data.append(rt.prepare(
            &[TrainImage {
                view: View::of(&f.frame),
                boxes: vec![b],
            }],
            params,
        )?);
    }
    let mut out = Vec::new();
    let mut shared_s = 0.0;
    let mut t = Teaching::new(&sim(Scenario::Test, test))?;
    while let Some(f) = t.step(Look::default())? {
        let clock = Instant::now();
        let view = View::of(&f.frame);
        let boxes: Vec<BBox> = props.propose(&view)?.iter().map(|p| p.bbox).collect();
        let mut feats = Vec::new();
        fe.extract(&view, &boxes, &mut feats)?;
        shared_s += clock.elapsed().as_secs_f64();
        out.push(TestFrame {
            boxes,
            feats,
            truth: f.object.map(|(b, _)| b),
        });
    }
    Ok(ObjectData {
        data,
        test: out,
        shared_s,
    })
}

/// What was measured after `objects` objects.
#[derive(serde::Serialize)]
struct Point {
    objects: usize,
    add_last_s: f64,
    add_mean_last_10_s: f64,
    train_total_s: f64,
    model_bytes: usize,
    shared_ms_per_frame: f64,
    scoring_ms_per_frame: f64,
    detect_ms_per_frame: f64,
    map50: f64,
    test_frames: usize,
}

fn evaluate(
    dir: &Path,
    det: &OnlineDetector,
    taught: &[(ObjectModel, Vec<TestFrame>)],
) -> Result<(f64, f64, usize), Error> {
    let cats: Vec<CocoCategory> = taught
        .iter()
        .enumerate()
        .map(|(i, (o, _))| CocoCategory {
            id: i as u64 + 1,
            name: o.name.into(),
        })
        .collect();
    let id_of: BTreeMap<&str, u64> = taught
        .iter()
        .enumerate()
        .map(|(i, (o, _))| (o.name, i as u64 + 1))
        .collect();
    let mut gt = CocoGroundTruth {
        images: Vec::new(),
        annotations: Vec::new(),
        categories: cats,
    };
    let mut dt = Vec::new();
    let mut scoring = 0.0;
    let mut n = 0;
    for (k, (o, frames)) in taught.iter().enumerate() {
        for (j, f) in frames.iter().enumerate() {
            let image_id = (k * 10_000 + j) as u64;
            gt.images.push(CocoImage {
                id: image_id,
                file_name: format!("{}/{j:06}", o.name),
                width: 640,
                height: 480,
            });
            if let Some(b) = f.truth {
                let xywh = b.to_xywh();
                gt.annotations.push(CocoAnnotation {
                    id: gt.annotations.len() as u64 + 1,
                    image_id,
                    category_id: id_of[o.name],
                    bbox: xywh,
                    area: Some(xywh[2] * xywh[3]),
                    iscrowd: 0,
                });
            }
            let clock = Instant::now();
            let found = det.detect_features(&f.boxes, &f.feats, 640, 480)?;
            scoring += clock.elapsed().as_secs_f64();
            n += 1;
            for d in found {
                dt.push(serde_json::json!({
                    "image_id": image_id,
                    "category_id": id_of[d.label.as_str()],
                    "bbox": d.bbox.to_xywh(),
                    "score": d.score,
                }));
            }
        }
    }
    std::fs::create_dir_all(dir)?;
    let (g, d) = (dir.join("ground_truth.json"), dir.join("detections.json"));
    std::fs::write(&g, serde_json::to_string(&gt)?)?;
    std::fs::write(&d, serde_json::to_string(&dt)?)?;
    let map = 100.0 * socialteach_eval::evaluate_files(&g, &d)?.map50;
    Ok((map, 1000.0 * scoring / n.max(1) as f64, n))
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let counts: Vec<usize> = args
        .first()
        .map_or("10,30,100", String::as_str)
        .split(',')
        .map(|c| c.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("COUNTS must be numbers separated by commas: {e}"))?;
    let num = |i: usize, default: usize| -> Result<usize, Error> {
        Ok(args
            .get(i)
            .map(|a| a.parse())
            .transpose()?
            .unwrap_or(default))
    };
    let (frames, test) = (num(1, 300)?, num(2, 10)?);
    let out = PathBuf::from(args.get(3).map_or("scale-out", String::as_str));
    let max = counts.iter().copied().max().unwrap_or(0);
    let objects = procedural(max);
    if objects.len() < max || max == 0 {
        return Err(format!(
            "COUNTS up to {} objects (the procedural ones)",
            objects.len()
        )
        .into());
    }
    let params = DetectorParams {
        threads: 2,
        ..DetectorParams::default()
    };
    let fe = ClassicalFeatures::new();
    let mut det = OnlineDetector::new(params.clone(), &fe)?;
    let mut taught: Vec<(ObjectModel, Vec<TestFrame>)> = Vec::new();
    let (mut adds, mut points, mut shared) = (Vec::new(), Vec::new(), 0.0);
    let clock = Instant::now();
    println!("{max} procedural objects x {frames} frames, {test} held-out frames each");
    for pair in objects.chunks(2) {
        // The data of two objects on two threads, then each added with nothing else running.
        let made: Vec<Result<ObjectData, Error>> = std::thread::scope(|s| {
            let hs: Vec<_> = pair
                .iter()
                .map(|&o| {
                    let p = &params;
                    s.spawn(move || make(o, frames, test, p))
                })
                .collect();
            hs.into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err("a data thread panicked".into()))
                })
                .collect()
        });
        for (&o, d) in pair.iter().zip(made) {
            let d = d?;
            let t = Instant::now();
            let report = det.add_class(&Label::new(o.name)?, &d.data)?;
            let add_s = t.elapsed().as_secs_f64();
            adds.push(add_s);
            shared += d.shared_s;
            taught.push((o, d.test));
            let n = taught.len();
            if counts.contains(&n) {
                let (map50, scoring_ms, n_frames) =
                    evaluate(&out.join(format!("eval-{n}")), &det, &taught)?;
                let shared_ms = 1000.0 * shared / n_frames.max(1) as f64;
                let last10 = &adds[adds.len().saturating_sub(10)..];
                let p = Point {
                    objects: n,
                    add_last_s: add_s,
                    add_mean_last_10_s: last10.iter().sum::<f64>() / last10.len() as f64,
                    train_total_s: adds.iter().sum(),
                    model_bytes: serde_json::to_vec(&det)?.len(),
                    shared_ms_per_frame: shared_ms,
                    scoring_ms_per_frame: scoring_ms,
                    detect_ms_per_frame: shared_ms + scoring_ms,
                    map50,
                    test_frames: n_frames,
                };
                println!(
                    "{n:>4} objects: add {:.3} s (mean of the last 10 {:.3} s; {} positives, {} of {} negatives used), trained {:.1} s in all, model {:.1} MB, detect {:.1} ms/frame ({:.1} proposals + features, {:.1} scoring), mAP@0.5 {:.1} on {} frames [{:.0} s]",
                    p.add_last_s,
                    p.add_mean_last_10_s,
                    report.positives,
                    report.negatives_used,
                    report.negatives_available,
                    p.train_total_s,
                    p.model_bytes as f64 / 1e6,
                    p.detect_ms_per_frame,
                    p.shared_ms_per_frame,
                    p.scoring_ms_per_frame,
                    p.map50,
                    p.test_frames,
                    clock.elapsed().as_secs_f64()
                );
                points.push(p);
            }
        }
    }
    std::fs::create_dir_all(&out)?;
    std::fs::write(
        out.join("scale.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "frames_per_object": frames,
            "test_frames_per_object": test,
            "add_s": adds,
            "points": points,
        }))?,
    )?;
    let pts = |f: &dyn Fn(&Point) -> f64| -> Vec<(f64, f64)> {
        points.iter().map(|p| (p.objects as f64, f(p))).collect()
    };
    let adds_ms: Vec<(f64, f64)> = adds
        .iter()
        .enumerate()
        .map(|(i, s)| (i as f64 + 1.0, 1000.0 * s))
        .collect();
    let top = |v: &[(f64, f64)]| v.iter().map(|p| p.1).fold(1.0, f64::max) * 1.25;
    let lines = [
        (
            "detection ms per frame".to_string(),
            [200u8, 80, 40],
            pts(&|p| p.detect_ms_per_frame),
        ),
        (
            "of which scoring".to_string(),
            [240u8, 160, 60],
            pts(&|p| p.scoring_ms_per_frame),
        ),
        (
            "mAP@0.5 (%)".to_string(),
            [40u8, 110, 200],
            pts(&|p| p.map50),
        ),
    ];
    let y_max = lines.iter().map(|l| top(&l.2)).fold(100.0, f64::max);
    socialteach_experiment::report::line_chart(
        &out.join("scale.png"),
        &format!("The detector taught {max} objects one after another ({frames} frames each)"),
        ("objects taught", "ms per frame; mAP@0.5 (%)"),
        y_max,
        &lines,
    )?;
    socialteach_experiment::report::line_chart(
        &out.join("scale-add.png"),
        "Time to add each object to the model",
        ("object number", "ms"),
        top(&adds_ms),
        &[("add_class".to_string(), [40u8, 110, 200], adds_ms.clone())],
    )?;
    println!(
        "wrote {} and {}",
        out.join("scale.json").display(),
        out.join("scale.png").display()
    );
    Ok(())
}
