//! Times the depth-contrast proposals on simulated frames (a still and a turning camera) and
//! prints a checksum of every box and score, so that a faster implementation can be shown to
//! propose the same boxes.
//!
//!     cargo run --release -p socialteach-detect --example proposal_speed -- [FRAMES] [ROUNDS]
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark driver

use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{ClassicalFeatures, FeatureExtractor, ProposalSource, View};
use socialteach_sim::{Look, Scenario, SimConfig, Teaching};

fn main() {
    let mut args = std::env::args().skip(1);
    let frames: usize = args.next().map_or(40, |f| f.parse().expect("FRAMES"));
    let rounds: usize = args.next().map_or(3, |f| f.parse().expect("ROUNDS"));
    let mut seen = Vec::new();
    for (i, s) in [
        Scenario::Constrained,
        Scenario::FromAfar,
        Scenario::WithDistractors,
    ]
    .into_iter()
    .enumerate()
    {
        let cfg = SimConfig {
            scenario: s,
            object: socialteach_sim::objects::OBJECTS[i * 3],
            frames,
            seed: 5,
        };
        let mut t = Teaching::new(&cfg).unwrap();
        let mut f = 0usize;
        while let Some(fr) = t
            .step(Look {
                azimuth_deg: 5.0 * (0.05 * f as f64).sin(),
                elevation_deg: -10.0 * (f % 2) as f64,
            })
            .unwrap()
        {
            seen.push(fr.frame);
            f += 1;
        }
    }
    let mut props = DepthProposals::new(DepthProposalParams::default()).unwrap();
    let mut fe = ClassicalFeatures::new();
    for round in 0..rounds {
        let (mut tp, mut tf) = (0.0, 0.0);
        let mut sum = 0xcbf2_9ce4_8422_2325u64;
        let mut n = 0usize;
        let mut feats = Vec::new();
        for fr in &seen {
            let view = View::of(fr);
            let c = std::time::Instant::now();
            let p = props.propose(&view).unwrap();
            tp += c.elapsed().as_secs_f64();
            let boxes: Vec<_> = p.iter().map(|p| p.bbox).collect();
            feats.clear();
            let c = std::time::Instant::now();
            fe.extract(&view, &boxes, &mut feats).unwrap();
            tf += c.elapsed().as_secs_f64();
            n += p.len();
            for q in &p {
                for v in [q.bbox.x0, q.bbox.y0, q.bbox.x1, q.bbox.y1, q.score] {
                    sum = (sum ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
                }
            }
            for v in &feats {
                sum = (sum ^ v.to_bits()).wrapping_mul(0x100_0000_01b3);
            }
        }
        let m = seen.len() as f64;
        println!(
            "round {round}: {} frames, proposals {:.2} ms/frame, features {:.2} ms/frame ({} boxes a frame), checksum {sum:016x}",
            seen.len(),
            1000.0 * tp / m,
            1000.0 * tf / m,
            n / seen.len()
        );
    }
}
