//! Hand selection two ways on sessions with truth: the shipped SVM on the 19 face keypoints,
//! and the gaze ray (head pose and pupils, no training): the hand whose wrist lies nearer the
//! ray's direction in the image, seen from between the eyes. Counts, over the frames where the
//! teacher looks at one of their hands, how often each picks the hand the truth says.
//!
//! ```sh
//! cargo run --release -p socialteach -- sim --scenario constrained --objects all --frames 100 --seed 200 --out /tmp/hands
//! cargo run --release -p socialteach-social --example hand_by_ray -- /tmp/hands/*
//! ```

use std::path::PathBuf;

use socialteach_formats::session::Session;
use socialteach_social::gaze_ray::gaze_ray;
use socialteach_social::session::read_truth;
use socialteach_social::{shipped, CueKind, GazeRayParams, HandSelector};
use socialteach_types::skeleton::{body, face};
use socialteach_types::{Hand, Skeleton};

/// The hand the gaze ray points nearer to: the angle, in the image, between the ray's
/// direction and the line from the middle of the pupils to each wrist.
fn ray_hand(sk: &Skeleton, params: &GazeRayParams) -> Option<Hand> {
    let f = sk.face.as_ref()?;
    let ray = gaze_ray(&f[..], params)?;
    let (r, l) = (f[face::R_PUPIL], f[face::L_PUPIL]);
    if r.c <= 0.0 || l.c <= 0.0 {
        return None;
    }
    let eye = (0.5 * f64::from(r.x + l.x), 0.5 * f64::from(r.y + l.y));
    let d = (ray.direction[0], ray.direction[1]);
    let n = d.0.hypot(d.1);
    if n < 1e-9 {
        return None;
    }
    let angle = |w: usize| -> Option<f64> {
        let k = sk.body_kp(w);
        if k.c <= 0.0 {
            return None;
        }
        let v = (f64::from(k.x) - eye.0, f64::from(k.y) - eye.1);
        let m = v.0.hypot(v.1);
        (m > 1e-9).then(|| ((d.0 * v.0 + d.1 * v.1) / (n * m)).clamp(-1.0, 1.0).acos())
    };
    match (angle(body::R_WRIST), angle(body::L_WRIST)) {
        (Some(a), Some(b)) => Some(if a <= b { Hand::Right } else { Hand::Left }),
        _ => None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        return Err("give session folders with truth (socialteach sim)".into());
    }
    let svm = HandSelector::new(shipped::cue_model(CueKind::HandSelection)?)?;
    let params = GazeRayParams::default();
    let (mut frames, mut svm_n, mut svm_ok, mut ray_n, mut ray_ok, mut both, mut both_agree) =
        (0, 0, 0, 0, 0, 0, 0);
    for dir in &dirs {
        let s = Session::open(dir)?;
        for i in 0..s.len() {
            let Some(truth) = read_truth(&s, i)? else {
                continue;
            };
            let (Some(want), Some(t)) = (truth.looked_at_hand, truth.teacher_skeleton_index) else {
                continue;
            };
            let people = s.read_skeletons(i)?;
            let Some(sk) = people.get(t) else { continue };
            frames += 1;
            let a = svm.select(sk)?.map(|c| c.hand);
            let b = ray_hand(sk, &params);
            if let Some(h) = a {
                svm_n += 1;
                svm_ok += usize::from(h == want);
            }
            if let Some(h) = b {
                ray_n += 1;
                ray_ok += usize::from(h == want);
            }
            if let (Some(x), Some(y)) = (a, b) {
                both += 1;
                both_agree += usize::from(x == y);
            }
        }
    }
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    println!(
        "{frames} frames where the teacher looks at a hand, {} sessions",
        dirs.len()
    );
    println!(
        "SVM (shipped model): decided {svm_n}, right {svm_ok} ({:.1} % of decided)",
        pct(svm_ok, svm_n)
    );
    println!(
        "gaze ray: decided {ray_n}, right {ray_ok} ({:.1} % of decided)",
        pct(ray_ok, ray_n)
    );
    println!(
        "both decided {both}, agreeing {both_agree} ({:.1} %)",
        pct(both_agree, both)
    );
    Ok(())
}
