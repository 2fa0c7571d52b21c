//! Detector benchmark on simulated sessions (ground-truth boxes as annotations):
//! training time of 9 classes with cached features, minibootstrap against all negatives at
//! once (time and mAP@0.5 side by side), and inference time per 640x480 frame.
//!
//!     cargo run --release -p socialteach-detect --example detector_bench -- [FRAMES] [WORKDIR]
//!
//! FRAMES per training sequence (default 300); sessions are cached in WORKDIR
//! (default: a temporary folder).
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::{Path, PathBuf};
use std::time::Instant;

use socialteach_detect::detector::{ClassData, Runtime};
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{
    ClassicalFeatures, DetectorParams, FeatureExtractor, OnlineDetector, ProposalSource,
    TrainImage, View,
};
use socialteach_formats::session::Session;
use socialteach_sim::objects::{Size, OBJECTS};
use socialteach_sim::{simulate, Scenario, SimConfig};
use socialteach_types::{BBox, Label};

type Res<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;
/// Per test session: its class index and per frame (id, proposals, features, truth boxes).
type TestSet = (usize, Vec<(u64, Vec<BBox>, Vec<f64>, Vec<BBox>)>);

fn sessions(work: &Path, s: Scenario, frames: usize) -> Res<Vec<PathBuf>> {
    let dirs: Vec<PathBuf> = OBJECTS
        .iter()
        .map(|o| work.join(s.name()).join(o.name))
        .collect();
    std::thread::scope(|sc| -> Res<()> {
        let mut hs = Vec::new();
        for half in [0, 1] {
            let dirs = &dirs;
            hs.push(sc.spawn(move || -> Res<()> {
                for (i, o) in OBJECTS.iter().enumerate().filter(|(i, _)| i % 2 == half) {
                    if !dirs[i].join("manifest.json").is_file() {
                        simulate(
                            &SimConfig {
                                scenario: s,
                                object: *o,
                                frames,
                                seed: 11,
                            },
                            &dirs[i],
                            &mut |_| {},
                        )?;
                    }
                }
                Ok(())
            }));
        }
        for h in hs {
            h.join().map_err(|_| "simulation thread panicked")??;
        }
        Ok(())
    })?;
    Ok(dirs)
}

fn gt_boxes(s: &Session) -> Res<Vec<Vec<BBox>>> {
    let gt = s.read_ground_truth()?.ok_or("no ground truth")?;
    Ok(s.manifest
        .frames
        .iter()
        .map(|f| {
            gt.annotations
                .iter()
                .filter(|a| a.image_id == f.id)
                .filter_map(|a| BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3]).ok())
                .collect()
        })
        .collect())
}

fn evaluate(work: &Path, name: &str, det: &OnlineDetector, tests: &[TestSet]) -> Res<f64> {
    let mut images = Vec::new();
    let mut anns = Vec::new();
    let mut dets = Vec::new();
    for (ci, frames) in tests {
        for (fid, props, feats, truth) in frames {
            let id = *ci as u64 * 100_000 + fid;
            images.push(
                serde_json::json!({"id": id, "file_name": "x.png", "width": 640, "height": 480}),
            );
            for t in truth {
                let b = t.to_xywh();
                anns.push(serde_json::json!({"id": anns.len() + 1, "image_id": id, "category_id": ci + 1, "bbox": b, "area": b[2] * b[3], "iscrowd": 0}));
            }
            for d in det.detect_features(props, feats, 640, 480)? {
                let c = OBJECTS
                    .iter()
                    .position(|o| o.name == d.label.as_str())
                    .ok_or("label")?;
                dets.push(serde_json::json!({"image_id": id, "category_id": c + 1, "bbox": d.bbox.to_xywh(), "score": d.score}));
            }
        }
    }
    let cats: Vec<_> = OBJECTS
        .iter()
        .enumerate()
        .map(|(i, o)| serde_json::json!({"id": i + 1, "name": o.name}))
        .collect();
    let gt = work.join(format!("{name}-gt.json"));
    let dt = work.join(format!("{name}-dt.json"));
    std::fs::write(
        &gt,
        serde_json::json!({"images": images, "annotations": anns, "categories": cats}).to_string(),
    )?;
    std::fs::write(&dt, serde_json::Value::Array(dets).to_string())?;
    Ok(100.0 * socialteach_eval::evaluate_files(&gt, &dt)?.map50)
}

fn main() -> Res<()> {
    let frames: usize = std::env::args().nth(1).map_or(Ok(300), |a| a.parse())?;
    let tmp;
    let work = match std::env::args().nth(2) {
        Some(w) => PathBuf::from(w),
        None => {
            tmp = std::env::temp_dir().join(format!("socialteach-detector-bench-{frames}"));
            tmp
        }
    };
    let t = Instant::now();
    let train = sessions(&work, Scenario::Constrained, frames)?;
    let test = sessions(&work, Scenario::Test, 40)?;
    println!(
        "simulated 9 x {frames} training + 9 x 40 test frames ({:.1} s; cached in {})",
        t.elapsed().as_secs_f64(),
        work.display()
    );

    // Every proposal with IoU < 0.3 is a negative here (up to 500 per image), so that "all
    // negatives at once" means all of them; minibootstrap sees 10 batches of 2000.
    let params = DetectorParams {
        threads: 2,
        negatives_per_image: 500,
        ..DetectorParams::default()
    };
    let mut props = DepthProposals::new(DepthProposalParams::default())?;
    let mut fe = ClassicalFeatures::new();
    let t = Instant::now();
    let mut data: Vec<(Label, ClassData)> = Vec::new();
    for (o, dir) in OBJECTS.iter().zip(&train) {
        let s = Session::open(dir)?;
        let boxes = gt_boxes(&s)?;
        let mut d = ClassData::default();
        for (i, b) in boxes.iter().enumerate() {
            if b.is_empty() {
                continue;
            }
            let f = s.read_frame(i)?;
            let view = View {
                rgb: &f.rgb,
                depth: Some(&f.depth),
                intrinsics: &f.intrinsics,
            };
            let mut rt = Runtime {
                proposals: &mut props,
                features: &mut fe,
            };
            d.append(rt.prepare(
                &[TrainImage {
                    view,
                    boxes: b.clone(),
                }],
                &params,
            )?);
        }
        data.push((Label::new(o.name)?, d));
    }
    println!(
        "features of the training sets: {:.1} s (not part of the training time)",
        t.elapsed().as_secs_f64()
    );

    // Test features once.
    let mut tests = Vec::new();
    let mut infer_props = DepthProposals::new(DepthProposalParams::default())?;
    let mut prop_s = 0.0;
    let mut feat_s = 0.0;
    let mut n_test = 0;
    for (ci, dir) in test.iter().enumerate() {
        let s = Session::open(dir)?;
        let boxes = gt_boxes(&s)?;
        let mut v = Vec::new();
        for (i, b) in boxes.into_iter().enumerate() {
            let f = s.read_frame(i)?;
            let view = View {
                rgb: &f.rgb,
                depth: Some(&f.depth),
                intrinsics: &f.intrinsics,
            };
            let t0 = Instant::now();
            let ps: Vec<BBox> = infer_props
                .propose(&view)?
                .into_iter()
                .map(|p| p.bbox)
                .collect();
            let t1 = Instant::now();
            let mut feats = Vec::new();
            fe.extract(&view, &ps, &mut feats)?;
            feat_s += t1.elapsed().as_secs_f64();
            prop_s += (t1 - t0).as_secs_f64();
            n_test += 1;
            v.push((f.id, ps, feats, b));
        }
        tests.push((ci, v));
    }

    let mut results = Vec::new();
    for (name, bootstrap) in [("minibootstrap", params.bootstrap), ("all negatives", None)] {
        let mut det = OnlineDetector::new(
            DetectorParams {
                bootstrap,
                ..params.clone()
            },
            &fe,
        )?;
        let t = Instant::now();
        let mut negs = 0;
        for (l, d) in &data {
            negs += det.add_class(l, d)?.negatives_used;
        }
        let train_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let map = evaluate(&work, &name.replace(' ', "-"), &det, &tests)?;
        let score_s = t.elapsed().as_secs_f64();
        println!("{name:>14}: train 9 classes {train_s:.2} s ({negs} negatives in the final fits), mAP@0.5 {map:.1} on test");
        results.push((train_s, map, det, score_s));
    }
    // The paper's protocol: one detector per object size, tested on that size's objects.
    for size in [Size::Small, Size::Medium, Size::Big] {
        let mut det = OnlineDetector::new(params.clone(), &fe)?;
        for ((l, d), o) in data.iter().zip(OBJECTS.iter()) {
            if o.size == size {
                det.add_class(l, d)?;
            }
        }
        let split: Vec<_> = tests
            .iter()
            .filter(|(ci, _)| OBJECTS[*ci].size == size)
            .cloned()
            .collect();
        let map = evaluate(&work, &format!("{size:?}"), &det, &split)?;
        println!("  {size:?} split (3 classes, minibootstrap): mAP@0.5 {map:.1} on test");
    }
    println!(
        "minibootstrap vs all negatives: {:.1}x less training time, mAP {:+.1} points",
        results[1].0 / results[0].0,
        results[0].1 - results[1].1
    );
    // Inference: proposals + features + 9 classifiers and regressors + NMS, per frame.
    let det = &results[0].2;
    let t = Instant::now();
    for (_, frames) in &tests {
        for (_, ps, feats, _) in frames {
            det.detect_features(ps, feats, 640, 480)?;
        }
    }
    let score_ms = 1000.0 * t.elapsed().as_secs_f64() / n_test as f64;
    let (p_ms, f_ms) = (
        1000.0 * prop_s / n_test as f64,
        1000.0 * feat_s / n_test as f64,
    );
    println!(
        "inference per 640x480 frame (9 classes, no CNN): proposals {p_ms:.1} ms + features {f_ms:.1} ms + scoring/refinement/NMS {score_ms:.1} ms = {:.1} ms",
        p_ms + f_ms + score_ms
    );
    Ok(())
}
