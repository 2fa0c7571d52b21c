//! Times one simulated sequence: `cargo run --release -p socialteach-sim --example sim_speed -- SCENARIO FRAMES`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario = args
        .get(1)
        .map_or("with-distractors", String::as_str)
        .parse()
        .unwrap();
    let frames = args.get(2).map_or(300, |f| f.parse().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let cfg = socialteach_sim::SimConfig {
        scenario,
        object: socialteach_sim::objects::OBJECTS[0],
        frames,
        seed: 1,
    };
    let t = std::time::Instant::now();
    let s = socialteach_sim::simulate(&cfg, &dir.path().join("s"), &mut |_| {}).unwrap();
    let secs = t.elapsed().as_secs_f64();
    println!(
        "{} frames of {:?} in {secs:.2} s ({:.1} ms/frame); {s:?}",
        frames,
        cfg.scenario,
        1000.0 * secs / frames as f64
    );
}
