//! Kernels.
//!
//! The Gaussian (RBF) kernel has two common parametrisations, both accepted here:
//! - scikit-learn / libsvm: `k(x, y) = exp(-gamma * |x - y|^2)`;
//! - FALKON / on-line detection: `k(x, y) = exp(-|x - y|^2 / (2 sigma^2))`,
//!
//! so `gamma = 1 / (2 sigma^2)`. The kernel is stored by `gamma`.

use faer::linalg::matmul::matmul;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::Scalar;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Kernel {
    /// `k(x, y) = x . y`
    Linear,
    /// `k(x, y) = exp(-gamma |x - y|^2)`
    Rbf { gamma: f64 },
}

impl Kernel {
    /// RBF kernel in scikit-learn's parametrisation.
    pub fn rbf_gamma(gamma: f64) -> Result<Self> {
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(LearnError::Param {
                name: "gamma",
                value: gamma,
                reason: "must be finite and > 0",
            });
        }
        Ok(Kernel::Rbf { gamma })
    }

    /// Gaussian kernel in FALKON's parametrisation (`gamma = 1 / (2 sigma^2)`).
    pub fn gaussian_sigma(sigma: f64) -> Result<Self> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(LearnError::Param {
                name: "sigma",
                value: sigma,
                reason: "must be finite and > 0",
            });
        }
        Self::rbf_gamma(1.0 / (2.0 * sigma * sigma))
    }

    /// The FALKON length-scale of an RBF kernel.
    pub fn sigma(&self) -> Option<f64> {
        match self {
            Kernel::Rbf { gamma } => Some((1.0 / (2.0 * gamma)).sqrt()),
            Kernel::Linear => None,
        }
    }

    /// `k(a, b)` for two vectors of the same length.
    pub fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        match self {
            Kernel::Linear => a.iter().zip(b).map(|(x, y)| x * y).sum(),
            Kernel::Rbf { gamma } => {
                let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
                (-gamma * d2).exp()
            }
        }
    }

    /// The kernel matrix `K[i, j] = k(a_i, b_j)` between the rows of `a` and of `b`.
    pub fn matrix<T: Scalar>(&self, a: MatRef<'_, T>, b: MatRef<'_, T>, par: Par) -> Mat<T> {
        let mut out = Mat::<T>::zeros(a.nrows(), b.nrows());
        self.matrix_into(
            a,
            b,
            &squared_norms(a),
            &squared_norms(b),
            out.as_mut(),
            par,
        );
        out
    }

    /// [`matrix`](Self::matrix) into `out`, with the squared row norms precomputed.
    pub fn matrix_into<T: Scalar>(
        &self,
        a: MatRef<'_, T>,
        b: MatRef<'_, T>,
        a_sq: &[T],
        b_sq: &[T],
        mut out: faer::MatMut<'_, T>,
        par: Par,
    ) {
        matmul(
            out.rb_mut(),
            Accum::Replace,
            a,
            b.transpose(),
            T::one(),
            par,
        );
        if let Kernel::Rbf { gamma } = self {
            let g = T::from_f64(*gamma);
            for j in 0..out.ncols() {
                for i in 0..out.nrows() {
                    let dot = out[(i, j)];
                    let d2 = (a_sq[i] + b_sq[j] - (dot + dot)).max(T::zero());
                    out[(i, j)] = (-(g * d2)).exp();
                }
            }
        }
    }
}

/// Squared Euclidean norm of every row.
pub fn squared_norms<T: Scalar>(x: MatRef<'_, T>) -> Vec<T> {
    let mut out = vec![T::zero(); x.nrows()];
    for j in 0..x.ncols() {
        for (i, o) in out.iter_mut().enumerate() {
            let v = x[(i, j)];
            *o += v * v;
        }
    }
    out
}

/// Squared Euclidean distances between all rows of `x` (symmetric, zero diagonal).
pub fn squared_distances(x: MatRef<'_, f64>, par: Par) -> Mat<f64> {
    let sq = squared_norms(x);
    let mut d = Mat::<f64>::zeros(x.nrows(), x.nrows());
    matmul(d.as_mut(), Accum::Replace, x, x.transpose(), 1.0, par);
    for j in 0..x.nrows() {
        for i in 0..x.nrows() {
            d[(i, j)] = if i == j {
                0.0
            } else {
                (sq[i] + sq[j] - 2.0 * d[(i, j)]).max(0.0)
            };
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conventions_agree() {
        let k = Kernel::gaussian_sigma(2.0).unwrap();
        assert_eq!(k, Kernel::Rbf { gamma: 0.125 });
        assert!((k.sigma().unwrap() - 2.0).abs() < 1e-12);
        let (a, b) = ([1.0, 2.0], [3.0, -1.0]);
        // |a - b|^2 = 13; exp(-13 / 8).
        assert!((k.eval(&a, &b) - (-13.0f64 / 8.0).exp()).abs() < 1e-15);
        assert!(Kernel::rbf_gamma(0.0).is_err());
        assert!(Kernel::gaussian_sigma(f64::NAN).is_err());
    }

    #[test]
    fn matrix_matches_pairwise_eval() {
        let a = Mat::<f64>::from_fn(5, 3, |i, j| (i * 3 + j) as f64 * 0.37 - 2.0);
        let b = Mat::<f64>::from_fn(4, 3, |i, j| ((i + 2) * (j + 1)) as f64 * 0.21 - 1.0);
        for k in [Kernel::Linear, Kernel::rbf_gamma(0.3).unwrap()] {
            let m = k.matrix(a.as_ref(), b.as_ref(), Par::Seq);
            for i in 0..5 {
                for j in 0..4 {
                    let ai: Vec<f64> = (0..3).map(|c| a[(i, c)]).collect();
                    let bj: Vec<f64> = (0..3).map(|c| b[(j, c)]).collect();
                    assert!((m[(i, j)] - k.eval(&ai, &bj)).abs() < 1e-12);
                }
            }
        }
        let k = Kernel::rbf_gamma(0.3).unwrap();
        let a32 = Mat::<f32>::from_fn(5, 3, |i, j| a[(i, j)] as f32);
        let b32 = Mat::<f32>::from_fn(4, 3, |i, j| b[(i, j)] as f32);
        let m64 = k.matrix(a.as_ref(), b.as_ref(), Par::Seq);
        let m32 = k.matrix(a32.as_ref(), b32.as_ref(), Par::Seq);
        for i in 0..5 {
            for j in 0..4 {
                assert!((f64::from(m32[(i, j)]) - m64[(i, j)]).abs() < 1e-5);
            }
        }
    }
}
