//! The object network (MobileNetV3-CenterNet, COCO) on real photos: scikit-image's coffee cup
//! and astronaut (tests/data/PROVENANCE.md), its proposals and RoI features as the detector
//! uses them.
#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_detect::features::FeatureExtractor;
use socialteach_detect::proposals::ProposalSource;
use socialteach_detect::View;
use socialteach_perception::cnn::{Cnn, CnnProposalParams};
use socialteach_perception::objects::{ObjectNet, COCO_LABELS, ROI_DIM};
use socialteach_types::{BBox, Intrinsics, Rgb8Image};

mod common;

/// The cup in coffee.png, handle included and saucer left out, drawn by hand on a 50 px grid.
fn cup() -> BBox {
    BBox::new(170.0, 20.0, 398.0, 300.0).unwrap()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[test]
fn the_best_box_of_the_coffee_photo_is_the_cup_and_of_the_astronaut_a_person() {
    let Some(dir) = common::models(&["centernet.onnx"]) else {
        return;
    };
    let net = ObjectNet::load(&dir).unwrap();
    let maps = net.run(&common::photo("coffee.png")).unwrap();
    let best = maps.boxes(5, &[]);
    for b in &best {
        println!(
            "coffee: {} {:.2} {:?}",
            COCO_LABELS[b.class], b.score, b.bbox
        );
    }
    assert_eq!(COCO_LABELS[best[0].class], "cup");
    let iou = best[0].bbox.iou(&cup());
    assert!(iou > 0.6, "cup box {:?}: IoU {iou:.2}", best[0].bbox);
    assert!(best.windows(2).all(|w| w[0].score >= w[1].score));

    let astronaut = common::photo("astronaut.png");
    let maps = net.run(&astronaut).unwrap();
    let best = maps.boxes(1, &[]);
    println!(
        "astronaut: {} {:.2} {:?}",
        COCO_LABELS[best[0].class], best[0].score, best[0].bbox
    );
    assert_eq!(COCO_LABELS[best[0].class], "person");
    // She fills the left two thirds of the photo, head to the bottom edge.
    let b = best[0].bbox;
    assert!(
        b.x0 < 60.0 && b.x1 > 300.0 && b.x1 < 420.0 && b.y0 < 60.0 && b.y1 > 450.0,
        "{b:?}"
    );
    // Skipping people gives no person.
    assert!(maps.boxes(20, &[0]).iter().all(|b| b.class != 0));
}

#[test]
fn proposals_find_the_cup_and_roi_features_tell_it_from_the_table() {
    let Some(dir) = common::models(&["centernet.onnx"]) else {
        return;
    };
    let rgb = common::photo("coffee.png");
    let k = Intrinsics::default();
    let view = View {
        rgb: &rgb,
        depth: None,
        intrinsics: &k,
    };
    let cnn = Cnn::load(&dir).unwrap();
    let mut proposals = cnn.proposals(CnnProposalParams::default());
    let mut features = cnn.features();
    let props = proposals.propose(&view).unwrap();
    assert!(!props.is_empty() && props.len() <= 300);
    let recall = props.iter().map(|p| p.bbox.iou(&cup())).fold(0.0, f64::max);
    println!(
        "{} proposals, best IoU with the cup {recall:.2}",
        props.len()
    );
    assert!(recall > 0.7);

    // The cup, the cup moved by a tenth of its size, and the wooden table in the bottom left.
    let moved = BBox::new(190.0, 45.0, 420.0, 320.0).unwrap();
    let table = BBox::new(0.0, 280.0, 120.0, 400.0).unwrap();
    let mut f = Vec::new();
    features
        .extract(&view, &[cup(), moved, table], &mut f)
        .unwrap();
    assert_eq!(f.len(), 3 * ROI_DIM);
    assert_eq!(features.dim(), ROI_DIM);
    let (c, m, t) = (&f[..ROI_DIM], &f[ROI_DIM..2 * ROI_DIM], &f[2 * ROI_DIM..]);
    for v in [c, m, t] {
        assert!(
            (dot(v, v) - 1.0).abs() < 1e-5,
            "RoI features are unit length"
        );
    }
    println!(
        "cosine cup/moved {:.3}, cup/table {:.3}",
        dot(c, m),
        dot(c, t)
    );
    assert!(dot(c, m) > dot(c, t) + 0.1);
    // Proposals and features of one image run the network once.
    assert_eq!(cnn.runs(), 1);
    let other = common::photo("astronaut.png");
    let v2 = View {
        rgb: &other,
        depth: None,
        intrinsics: &k,
    };
    features.extract(&v2, &[table], &mut f).unwrap();
    assert_eq!(cnn.runs(), 2);
}

#[test]
fn a_tiny_image_is_refused_with_its_size() {
    let Some(dir) = common::models(&["centernet.onnx"]) else {
        return;
    };
    let net = ObjectNet::load(&dir).unwrap();
    let err = net.run(&Rgb8Image::new(8, 300)).unwrap_err().to_string();
    assert!(err.contains("8 x 300"), "{err}");
}
