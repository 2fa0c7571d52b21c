//! Face observations as embeddings: a model of a 128-D face-recognition embedding (FaceNet /
//! dlib style, unit vectors) instead of a network on rendered heads.
//!
//! Each identity has a unit mean `mu = normalize(s + h)`, with `s` shared by everyone and `h`
//! the identity's own direction (`|s| = |h| = 1`), so two identities' means are about 1.0
//! apart. An observation is `normalize(mu + sigma g / sqrt(128))`, `g` standard normal, with
//! `sigma = 0.28 + 0.06 z + 0.3 |angle| / (pi / 2)` growing with distance `z` (metres) and the
//! head's angle away from the camera: same-person distances fall around 0.3-0.5, different
//! people around 0.9-1.2 (the ranges of real 128-D embeddings, where 0.6 is dlib's threshold).

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// Length of the simulator's face embeddings.
pub const DIM: usize = 128;

fn unit(v: &mut [f64]) {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    for x in v.iter_mut() {
        *x /= n;
    }
}

fn gaussian(rng: &mut impl rand::Rng) -> Vec<f64> {
    (0..DIM).map(|_| StandardNormal.sample(rng)).collect()
}

/// The mean embedding of the identity `name` (the same for every session and seed).
pub fn identity_mean(name: &str) -> Vec<f64> {
    let mut shared_rng = rand::rngs::SmallRng::seed_from_u64(0x5eed_face);
    let mut s = gaussian(&mut shared_rng);
    unit(&mut s);
    let h_seed = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x1000_0000_01b3)
    });
    let mut h = gaussian(&mut rand::rngs::SmallRng::seed_from_u64(h_seed));
    unit(&mut h);
    let mut mu: Vec<f64> = s.iter().zip(&h).map(|(a, b)| a + b).collect();
    unit(&mut mu);
    mu
}

/// One observation of identity `mu` at distance `z_m` with the head `angle` radians away from
/// the camera.
pub fn observe(mu: &[f64], z_m: f64, angle: f64, rng: &mut impl rand::Rng) -> Vec<f32> {
    let sigma = 0.28 + 0.06 * z_m + 0.3 * angle.abs() / std::f64::consts::FRAC_PI_2;
    let g = gaussian(rng);
    let scale = sigma / (DIM as f64).sqrt();
    let mut e: Vec<f64> = mu.iter().zip(&g).map(|(m, n)| m + scale * n).collect();
    unit(&mut e);
    e.into_iter().map(|x| x as f32).collect()
}

/// The negatives every recogniser of the project starts from (the CLI's, the loop's, the
/// demo's and the tests'): 100 synthetic people x 10 observations, seed 7.
pub fn recogniser_negatives() -> Vec<Vec<f32>> {
    negative_bank(100, 10, 7)
}

/// A bank of other people's faces, the stand-in for LFW as the negatives of teacher
/// recognition: `identities` synthetic people (none of them a simulated teacher or distractor),
/// `per_identity` observations each at 0.8-3 m and up to 0.8 rad from frontal.
pub fn negative_bank(identities: usize, per_identity: usize, seed: u64) -> Vec<Vec<f32>> {
    use rand::Rng as _;
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(identities * per_identity);
    for i in 0..identities {
        let mu = identity_mean(&format!("bank-{i}"));
        for _ in 0..per_identity {
            let z = rng.random_range(0.8..3.0);
            let angle = rng.random_range(0.0..0.8);
            out.push(observe(&mu, z, angle, &mut rng));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dist(a: &[f32], b: &[f32]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| f64::from(x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn distances_are_calibrated() {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(1);
        let (a, b) = (identity_mean("teacher"), identity_mean("distractor-1"));
        assert_eq!(identity_mean("teacher"), a);
        let mut same = Vec::new();
        let mut diff = Vec::new();
        for _ in 0..200 {
            let (x, y) = (
                observe(&a, 1.0, 0.2, &mut rng),
                observe(&a, 2.0, 0.0, &mut rng),
            );
            same.push(dist(&x, &y));
            diff.push(dist(&x, &observe(&b, 1.5, 0.1, &mut rng)));
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!((0.3..=0.55).contains(&mean(&same)), "same {}", mean(&same));
        assert!(
            (0.9..=1.2).contains(&mean(&diff)),
            "different {}",
            mean(&diff)
        );
        let n: f64 = observe(&a, 1.0, 0.0, &mut rng)
            .iter()
            .map(|x| f64::from(*x).powi(2))
            .sum();
        assert!((n - 1.0).abs() < 1e-5);
    }
}
