//! Times the closed-loop frame (`Teaching::step`) as the demo's robots use it: a still camera,
//! and a camera that turns a little every frame (following an object), per scenario; prints
//! ms per frame and a checksum of every frame's colour, depth, mask and truth, so that a faster
//! renderer can be shown to make the same frames.
//!
//!     cargo run --release -p socialteach-sim --example step_speed -- [FRAMES]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver

use socialteach_sim::{Look, Scenario, SimConfig, Teaching};

/// FNV-1a over bytes, folded into `h`.
fn fold(h: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .map_or(300, |f| f.parse().expect("FRAMES: a number"));
    for turning in [false, true] {
        for s in [
            Scenario::Constrained,
            Scenario::FromAfar,
            Scenario::WithDistractors,
        ] {
            let cfg = SimConfig {
                scenario: s,
                object: socialteach_sim::objects::OBJECTS[4],
                frames,
                seed: 3,
            };
            let mut t = Teaching::new(&cfg).unwrap();
            let mut sum = 0xcbf2_9ce4_8422_2325u64;
            let mut secs = 0.0;
            let mut f = 0usize;
            loop {
                let look = if turning {
                    Look {
                        azimuth_deg: 6.0 * (0.05 * f as f64).sin(),
                        elevation_deg: -12.0 + 2.0 * (0.07 * f as f64).cos(),
                    }
                } else {
                    Look::default()
                };
                let clock = std::time::Instant::now();
                let fr = t.step(look).unwrap();
                secs += clock.elapsed().as_secs_f64();
                let Some(fr) = fr else {
                    break;
                };
                if f == 40 {
                    t.named();
                }
                fold(&mut sum, fr.frame.rgb.as_raw());
                for z in fr.frame.depth.as_metres() {
                    fold(&mut sum, &z.to_le_bytes());
                }
                fold(&mut sum, &[u8::from(fr.mask.get(320, 240))]);
                fold(&mut sum, fr.truth.to_string().as_bytes());
                f += 1;
            }
            println!(
                "{:<17} {:<8} {:6.2} ms/frame  checksum {sum:016x}",
                s.name(),
                if turning { "turning" } else { "still" },
                1000.0 * secs / f as f64,
            );
        }
    }
}
