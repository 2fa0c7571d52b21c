//! The object network's cost per 640 x 480 frame (`tests/data/two-people.png`), stage by stage:
//! the network (512 x 512), decoding the CNN proposals (1000 peaks, NMS, 300 kept) and the RoI
//! features of those 300 boxes, beside the classical features of the same boxes. `RUNS` frames
//! (default 10); medians and 90th percentiles.
//!
//! `cargo run --release -p socialteach-perception --features onnx --example objects_speed -- 10`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark: a failure is the report

use std::time::Instant;

use socialteach_detect::features::{ClassicalFeatures, FeatureExtractor};
use socialteach_detect::proposals::{nms_top_k, Proposal};
use socialteach_detect::View;
use socialteach_perception::cnn::CnnProposalParams;
use socialteach_perception::objects::ObjectNet;
use socialteach_types::{BBox, Intrinsics};

mod common;
use common::{ms, stats};

fn main() {
    let runs = common::runs(10);
    let frame = common::two_people();
    let net = ObjectNet::load(&socialteach_perception::models_dir()).unwrap();
    let params = CnnProposalParams::default();
    let k = Intrinsics::default();
    let view = View {
        rgb: &frame,
        depth: None,
        intrinsics: &k,
    };
    let mut classical = ClassicalFeatures::new();
    let (mut run, mut decode, mut roi, mut hog) = (vec![], vec![], vec![], vec![]);
    let mut kept = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let maps = net.run(&frame).unwrap();
        run.push(ms(t));
        let t = Instant::now();
        let cands: Vec<Proposal> = maps
            .boxes(params.peaks, &[0])
            .into_iter()
            .map(|b| Proposal {
                bbox: b.bbox,
                score: f64::from(b.score),
            })
            .collect();
        let props = nms_top_k(cands, params.nms_iou, params.top_k);
        decode.push(ms(t));
        kept = props.len();
        let boxes: Vec<BBox> = props.iter().map(|p| p.bbox).collect();
        let t = Instant::now();
        let mut f = Vec::new();
        for b in &boxes {
            maps.roi_feature(b, &mut f);
        }
        roi.push(ms(t));
        let t = Instant::now();
        let mut g = Vec::new();
        classical.extract(&view, &boxes, &mut g).unwrap();
        hog.push(ms(t));
    }
    println!("640x480, {runs} frames, one thread (median / p90):");
    for (name, v) in [
        ("object network (512x512)".to_string(), run),
        (format!("proposals: decode + NMS ({kept} kept)"), decode),
        (format!("RoI features of the {kept} boxes"), roi),
        (format!("classical features of the same {kept} boxes"), hog),
    ] {
        let (m, p) = stats(v);
        println!("  {name}: {m:.1} / {p:.1} ms");
    }
}
