//! Regularised least squares with target whitening, for bounding-box refinement (the R-CNN box
//! regressor used by hsp-iit/online-detection): targets are centred and whitened by the
//! inverse square root of their covariance (+ 0.001 on the eigenvalues), a bias column is
//! appended to the features, and `(X'X + lambda I) W = X'Y` is solved by Cholesky.
//! Predictions are un-whitened: `([x 1] W) T^-1 + mu`.

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Par, Side};
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::{check_features, check_finite};
use socialteach_types::params::ParamError;

/// Added to the target-covariance eigenvalues before whitening.
pub const WHITENING_EPS: f64 = 0.001;

/// Box refinement by regularised least squares on whitened targets (R-CNN's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxRegressor {
    /// Regulariser.
    pub lambda: f64,
    /// `(d + 1) x t`, last row the bias.
    #[serde(with = "crate::mat_serde")]
    pub weights: Mat<f64>,
    /// Mean of the targets.
    pub mu: Vec<f64>,
    /// Un-whitening matrix `V diag(sqrt(D + eps)) V'`.
    #[serde(with = "crate::mat_serde")]
    pub t_inv: Mat<f64>,
}

impl BoxRegressor {
    /// Fits `targets` (`n x t`) from `x` (`n x d`).
    pub fn fit(x: MatRef<'_, f64>, targets: MatRef<'_, f64>, lambda: f64) -> Result<Self> {
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(LearnError::Param(ParamError::new(
                "lambda",
                lambda,
                "must be finite and >= 0",
            )));
        }
        let (n, d, t) = (x.nrows(), x.ncols(), targets.ncols());
        if n == 0 || targets.nrows() != n || t == 0 {
            return Err(LearnError::Targets {
                samples: n,
                rows: targets.nrows(),
                cols: t,
            });
        }
        check_finite(x)?;
        check_finite(targets)?;
        let mu: Vec<f64> = (0..t)
            .map(|j| (0..n).map(|i| targets[(i, j)]).sum::<f64>() / n as f64)
            .collect();
        let yc = Mat::from_fn(n, t, |i, j| targets[(i, j)] - mu[j]);
        let mut cov = Mat::<f64>::zeros(t, t);
        matmul(
            cov.as_mut(),
            Accum::Replace,
            yc.transpose(),
            yc.as_ref(),
            1.0 / n as f64,
            Par::Seq,
        );
        let evd = cov
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| LearnError::NoConvergence {
                what: "the target covariance's eigen-decomposition",
            })?;
        let v = evd.U();
        let s = evd.S();
        let whiten = |f: &dyn Fn(f64) -> f64| {
            Mat::from_fn(t, t, |a, b| {
                (0..t)
                    .map(|k| v[(a, k)] * f(s[k].max(0.0) + WHITENING_EPS) * v[(b, k)])
                    .sum()
            })
        };
        let tw = whiten(&|e| 1.0 / e.sqrt());
        let t_inv = whiten(&|e| e.sqrt());
        let mut yw = Mat::<f64>::zeros(n, t);
        matmul(
            yw.as_mut(),
            Accum::Replace,
            yc.as_ref(),
            tw.as_ref(),
            1.0,
            Par::Seq,
        );

        let xb = Mat::from_fn(n, d + 1, |i, j| if j < d { x[(i, j)] } else { 1.0 });
        let mut g = Mat::<f64>::zeros(d + 1, d + 1);
        matmul(
            g.as_mut(),
            Accum::Replace,
            xb.transpose(),
            xb.as_ref(),
            1.0,
            Par::Seq,
        );
        for i in 0..=d {
            g[(i, i)] += lambda;
        }
        let mut rhs = Mat::<f64>::zeros(d + 1, t);
        matmul(
            rhs.as_mut(),
            Accum::Replace,
            xb.transpose(),
            yw.as_ref(),
            1.0,
            Par::Seq,
        );
        let llt = g
            .llt(Side::Lower)
            .map_err(|_| LearnError::NotPositiveDefinite {
                what: "X'X + lambda I",
                hint: "raise lambda (collinear or too few samples)",
            })?;
        llt.solve_in_place(rhs.as_mut());
        Ok(Self {
            lambda,
            weights: rhs,
            mu,
            t_inv,
        })
    }

    /// Feature length.
    pub fn n_features(&self) -> usize {
        self.weights.nrows() - 1
    }

    /// Predicted targets `n x t`.
    pub fn predict(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
        check_features(x, self.n_features())?;
        let d = self.n_features();
        let xb = Mat::from_fn(x.nrows(), d + 1, |i, j| if j < d { x[(i, j)] } else { 1.0 });
        let mut w = Mat::<f64>::zeros(x.nrows(), self.weights.ncols());
        matmul(
            w.as_mut(),
            Accum::Replace,
            xb.as_ref(),
            self.weights.as_ref(),
            1.0,
            Par::Seq,
        );
        let mut out = Mat::<f64>::zeros(x.nrows(), self.weights.ncols());
        matmul(
            out.as_mut(),
            Accum::Replace,
            w.as_ref(),
            self.t_inv.as_ref(),
            1.0,
            Par::Seq,
        );
        for j in 0..out.ncols() {
            for i in 0..out.nrows() {
                out[(i, j)] += self.mu[j];
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_linear_map() {
        let n = 200;
        let x = Mat::from_fn(n, 3, |i, j| ((i * 7 + j * 13) % 17) as f64 / 17.0 - 0.5);
        let y = Mat::from_fn(n, 4, |i, j| {
            let r = [x[(i, 0)], x[(i, 1)], x[(i, 2)]];
            (j as f64 + 1.0) * r[j % 3] - 0.3 * r[(j + 1) % 3] + 0.1 * j as f64
        });
        let m = BoxRegressor::fit(x.as_ref(), y.as_ref(), 1e-9).unwrap();
        let p = m.predict(x.as_ref()).unwrap();
        for i in 0..n {
            for j in 0..4 {
                assert!((p[(i, j)] - y[(i, j)]).abs() < 1e-6);
            }
        }
        assert!(BoxRegressor::fit(x.as_ref(), y.as_ref(), -1.0).is_err());
        assert!(m.predict(Mat::<f64>::zeros(1, 2).as_ref()).is_err());
    }
}
