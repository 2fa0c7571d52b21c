//! Platt scaling: `P(positive | f) = 1 / (1 + exp(A f + B))`, fitted by the Newton method with
//! backtracking of Lin, Lin & Weng (2007), "A note on Platt's probabilistic outputs for support
//! vector machines" (the algorithm of libsvm's `sigmoid_train`), with Platt's prior-corrected
//! targets `(N+ + 1) / (N+ + 2)` and `1 / (N- + 2)`.

use serde::{Deserialize, Serialize};

/// Platt's sigmoid: `P(positive | f) = 1 / (1 + exp(a f + b))`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Platt {
    /// Slope.
    pub a: f64,
    /// Offset.
    pub b: f64,
}

/// `log(1 + exp(-|t|))`-stable pieces of the negative log-likelihood.
fn nll(dec: &[f64], t: &[f64], a: f64, b: f64) -> f64 {
    dec.iter()
        .zip(t)
        .map(|(&f, &ti)| {
            let z = f * a + b;
            if z >= 0.0 {
                ti * z + (-z).exp().ln_1p()
            } else {
                (ti - 1.0) * z + z.exp().ln_1p()
            }
        })
        .sum()
}

impl Platt {
    /// Fits the sigmoid to decision values `dec` with labels `y`.
    pub fn fit(dec: &[f64], y: &[bool]) -> Platt {
        let prior1 = y.iter().filter(|&&b| b).count() as f64;
        let prior0 = y.len() as f64 - prior1;
        let (max_iter, min_step, sigma, eps) = (100, 1e-10, 1e-12, 1e-5);
        let hi = (prior1 + 1.0) / (prior1 + 2.0);
        let lo = 1.0 / (prior0 + 2.0);
        let t: Vec<f64> = y.iter().map(|&b| if b { hi } else { lo }).collect();
        let mut a = 0.0;
        let mut b = ((prior0 + 1.0) / (prior1 + 1.0)).ln();
        let mut fval = nll(dec, &t, a, b);
        for _ in 0..max_iter {
            let (mut h11, mut h22, mut h21, mut g1, mut g2) = (sigma, sigma, 0.0, 0.0, 0.0);
            for (&f, &ti) in dec.iter().zip(&t) {
                let z = f * a + b;
                let (p, q) = if z >= 0.0 {
                    let e = (-z).exp();
                    (e / (1.0 + e), 1.0 / (1.0 + e))
                } else {
                    let e = z.exp();
                    (1.0 / (1.0 + e), e / (1.0 + e))
                };
                let d2 = p * q;
                h11 += f * f * d2;
                h22 += d2;
                h21 += f * d2;
                let d1 = ti - p;
                g1 += f * d1;
                g2 += d1;
            }
            if g1.abs() < eps && g2.abs() < eps {
                break;
            }
            let det = h11 * h22 - h21 * h21;
            let da = -(h22 * g1 - h21 * g2) / det;
            let db = -(-h21 * g1 + h11 * g2) / det;
            let gd = g1 * da + g2 * db;
            let mut step = 1.0;
            while step >= min_step {
                let (na, nb) = (a + step * da, b + step * db);
                let nf = nll(dec, &t, na, nb);
                if nf < fval + 1e-4 * step * gd {
                    a = na;
                    b = nb;
                    fval = nf;
                    break;
                }
                step /= 2.0;
            }
            if step < min_step {
                break;
            }
        }
        Platt { a, b }
    }

    /// `P(positive | decision)`.
    pub fn probability(&self, decision: f64) -> f64 {
        let z = decision * self.a + self.b;
        if z >= 0.0 {
            let e = (-z).exp();
            e / (1.0 + e)
        } else {
            1.0 / (1.0 + z.exp())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotone_and_calibrated_direction() {
        let dec: Vec<f64> = (0..40).map(|i| (i as f64 - 20.0) / 5.0).collect();
        let y: Vec<bool> = dec
            .iter()
            .enumerate()
            .map(|(i, &d)| d > 0.0 || i % 7 == 0)
            .collect();
        let p = Platt::fit(&dec, &y);
        assert!(p.a < 0.0, "{p:?}");
        assert!(p.probability(3.0) > 0.9 && p.probability(-3.0) < 0.3);
        assert!(p.probability(1.0) > p.probability(0.0));
        let extreme = p.probability(-1e6);
        assert!(extreme.is_finite() && (0.0..=1.0).contains(&extreme));
    }
}
