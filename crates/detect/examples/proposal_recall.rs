//! Proposal recall on sessions with ground truth: the share of boxes with a proposal at IoU
//! >= 0.5 / 0.7, and proposals per image.
//!
//!     cargo run --release -p socialteach-detect --example proposal_recall -- SESSION...

use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{ProposalSource, View};
use socialteach_formats::session::Session;
use socialteach_types::BBox;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let top_k = std::env::var("TOPK")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DepthProposalParams::default().top_k);
    let mut p = DepthProposals::new(DepthProposalParams {
        top_k,
        ..DepthProposalParams::default()
    })?;
    for dir in std::env::args().skip(1) {
        let s = Session::open(std::path::Path::new(&dir))?;
        let gt = s
            .read_ground_truth()?
            .ok_or("session without ground truth")?;
        let (mut n, mut r5, mut r7, mut props, mut best_sum) = (0, 0, 0, 0, 0.0);
        let t = std::time::Instant::now();
        let mut secs = 0.0;
        for (i, e) in s.manifest.frames.iter().enumerate() {
            let f = s.read_frame(i)?;
            let view = View {
                rgb: &f.rgb,
                depth: Some(&f.depth),
                intrinsics: &f.intrinsics,
            };
            let t0 = std::time::Instant::now();
            let ps = p.propose(&view)?;
            secs += t0.elapsed().as_secs_f64();
            props += ps.len();
            for a in gt.annotations.iter().filter(|a| a.image_id == e.id) {
                let b = BBox::from_xywh(a.bbox[0], a.bbox[1], a.bbox[2], a.bbox[3])?;
                let best = ps.iter().map(|p| p.bbox.iou(&b)).fold(0.0, f64::max);
                n += 1;
                r5 += usize::from(best >= 0.5);
                r7 += usize::from(best >= 0.7);
                best_sum += best;
            }
        }
        println!(
            "{dir}: {n} boxes, recall@0.5 {:.3}, @0.7 {:.3}, mean best IoU {:.3}, {:.0} proposals/image, {:.1} ms/image proposing ({:.1} s total)",
            r5 as f64 / n as f64,
            r7 as f64 / n as f64,
            best_sum / n as f64,
            props as f64 / s.len() as f64,
            1000.0 * secs / s.len() as f64,
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
