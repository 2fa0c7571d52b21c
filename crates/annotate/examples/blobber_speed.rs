//! Per-frame cost of the distance baseline on a session's depth frames:
//! `cargo run --release -p socialteach-annotate --example blobber_speed -- SESSION_DIR`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver

use std::time::Instant;

fn main() {
    let dir = std::env::args()
        .nth(1)
        .expect("usage: blobber_speed SESSION_DIR");
    let session = socialteach_formats::session::Session::open(std::path::Path::new(&dir)).unwrap();
    let frames: Vec<_> = (0..session.len().min(50))
        .map(|i| session.read_frame(i).unwrap().depth)
        .collect();
    let mut b = socialteach_annotate::distance::DispBlobber::new(Default::default());
    let mut times = Vec::new();
    let mut found = 0;
    for _ in 0..3 {
        for d in &frames {
            let t = Instant::now();
            found += usize::from(b.run(d).is_some());
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "dispBlobber on {} frames x 3: median {:.2} ms, p90 {:.2} ms per 640x480 frame ({} blobs)",
        frames.len(),
        times[times.len() / 2],
        times[times.len() * 9 / 10],
        found
    );
}
