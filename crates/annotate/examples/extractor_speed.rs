//! Per-frame cost of both extractors on a simulated session's frames, one thread, side by
//! side: `cargo run --release -p socialteach-annotate --example extractor_speed -- SESSION_DIR`.
//! The hand-seeded extractor gets the teacher's skeleton and the holding hand from the
//! session's truth files, as `socialteach annotate --method hand` does.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver

use std::time::Instant;

use socialteach_annotate::distance::DispBlobber;
use socialteach_annotate::hand::{extract, Hand, HandParams};

fn stats(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[t.len() * 9 / 10])
}

fn main() {
    let dir = std::env::args()
        .nth(1)
        .expect("usage: extractor_speed SESSION_DIR");
    let session = socialteach_formats::session::Session::open(std::path::Path::new(&dir)).unwrap();
    let mut frames = Vec::new();
    for i in 0..session.len().min(50) {
        let frame = session.read_frame(i).unwrap();
        let rel = session.manifest.frames[i]
            .truth
            .clone()
            .expect("truth files");
        let truth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(session.path(&rel)).unwrap()).unwrap();
        let skeletons = session.read_skeletons(i).unwrap();
        let teacher = truth["teacher_skeleton_index"]
            .as_u64()
            .and_then(|t| skeletons.get(t as usize).cloned());
        let hand = if truth["holding_hand"] == "left" {
            Hand::Left
        } else {
            Hand::Right
        };
        frames.push((frame, teacher, hand));
    }
    let mut blobber = DispBlobber::new(Default::default());
    let params = HandParams::default();
    let (mut t_blob, mut t_hand) = (Vec::new(), Vec::new());
    let (mut n_blob, mut n_hand) = (0, 0);
    for _ in 0..3 {
        for (f, teacher, hand) in &frames {
            let t = Instant::now();
            n_blob += usize::from(blobber.run(&f.depth).is_some());
            t_blob.push(t.elapsed().as_secs_f64() * 1e3);
            if let Some(s) = teacher {
                let t = Instant::now();
                let ok = extract(&f.intrinsics, &f.rgb, &f.depth, s, *hand, &params).is_ok();
                n_hand += usize::from(ok);
                t_hand.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let (w, h) = (frames[0].0.intrinsics.width, frames[0].0.intrinsics.height);
    let (bm, bp) = stats(t_blob);
    let (hm, hp) = stats(t_hand);
    println!("{} frames x 3 at {w}x{h}, one thread:", frames.len());
    println!("  distance-based (dispBlobber): median {bm:.2} ms, p90 {bp:.2} ms ({n_blob} blobs)");
    println!("  hand-seeded:                  median {hm:.2} ms, p90 {hp:.2} ms ({n_hand} masks)");
}
