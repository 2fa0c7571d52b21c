//! FALKON (Rudi, Carratino & Rosasco 2017): Nystrom kernel ridge regression solved by
//! preconditioned conjugate gradient, as in the paper's Algorithm 1:
//!
//! ```text
//! T = chol(K_MM + eps M I)            (upper, T'T = K_MM + eps M I)
//! A = chol(T T' / M + lambda I)
//! solve  (A'^-1 T'^-1 K_nM' K_nM T^-1 A^-1 / n + lambda A'^-1 A^-1) beta = A'^-1 T'^-1 K_nM' y / n
//! by CG (maxiter, tolerance on the residual norm), then alpha = T^-1 A^-1 beta.
//! ```
//! `eps` defaults to the FALKON library's preconditioner epsilons, 1e-13 in `f64` and 1e-5 in
//! `f32` (the paper's MATLAB code uses machine epsilon, which fails to factor the nearly
//! singular `K_MM` of smooth kernels). Runs in `f32` or `f64`.
//! `K_nM` is kept in memory when it fits `knm_cache_mb` and recomputed in blocks of rows
//! otherwise. Several target columns are solved together, each with its own CG scalars.

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::BlockStructure;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};
use rand::seq::index::sample;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::kernel::{squared_norms, Kernel};
use crate::{check_finite, Scalar};

/// How the Nystrom centres are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Centres {
    /// `m` distinct training samples drawn uniformly with a seeded generator.
    Uniform { m: usize, seed: u64 },
    /// These training-set indices.
    Given { indices: Vec<usize> },
}

/// Working precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    F32,
    F64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalkonParams {
    /// Gaussian kernel length-scale: `exp(-|x - y|^2 / (2 sigma^2))`.
    pub sigma: f64,
    pub lambda: f64,
    pub centres: Centres,
    pub maxiter: usize,
    /// CG stops when every column's residual norm is below this.
    pub tol: f64,
    /// Jitter added to `K_MM` is `jitter * M`; `None` = 1e-13 (f64) or 1e-5 (f32).
    pub jitter: Option<f64>,
    pub precision: Precision,
    /// Keep `K_nM` in memory up to this size.
    pub knm_cache_mb: f64,
    pub threads: usize,
}

impl Default for FalkonParams {
    fn default() -> Self {
        Self {
            sigma: 1.0,
            lambda: 1e-6,
            centres: Centres::Uniform { m: 1000, seed: 0 },
            maxiter: 20,
            tol: 1e-7,
            jitter: None,
            precision: Precision::F64,
            knm_cache_mb: 2048.0,
            threads: 1,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ValidFalkonParams(FalkonParams);

impl FalkonParams {
    pub fn check(&self) -> Result<ValidFalkonParams> {
        let pos = crate::check_positive;
        pos("sigma", self.sigma)?;
        pos("lambda", self.lambda)?;
        pos("tol", self.tol)?;
        pos("knm_cache_mb", self.knm_cache_mb)?;
        if let Some(j) = self.jitter {
            pos("jitter", j)?;
        }
        if self.maxiter == 0 {
            return Err(LearnError::Param {
                name: "maxiter",
                value: 0.0,
                reason: "must be >= 1",
            });
        }
        match &self.centres {
            Centres::Uniform { m, .. } if *m == 0 => {
                return Err(LearnError::Param {
                    name: "centres.m",
                    value: 0.0,
                    reason: "must be >= 1",
                })
            }
            Centres::Given { indices } if indices.is_empty() => {
                return Err(LearnError::Param {
                    name: "centres.indices",
                    value: 0.0,
                    reason: "must not be empty",
                })
            }
            _ => {}
        }
        Ok(ValidFalkonParams(self.clone()))
    }
}

/// A trained FALKON model: `f(x) = K(x, centres) alpha` (one column of `alpha` per output).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalkonModel {
    pub kernel: Kernel,
    pub precision: Precision,
    #[serde(with = "crate::model_file::mat_serde")]
    pub centres: Mat<f64>,
    #[serde(with = "crate::model_file::mat_serde")]
    pub alpha: Mat<f64>,
    /// Indices of the centres in the training set.
    pub centre_indices: Vec<usize>,
    pub iterations: usize,
}

impl ValidFalkonParams {
    pub fn params(&self) -> &FalkonParams {
        &self.0
    }

    /// Fits `y` (`n x outputs`) from `x` (`n x d`), both in `f64`; the work runs in the
    /// configured precision.
    pub fn fit(&self, x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Result<FalkonModel> {
        match self.0.precision {
            Precision::F64 => self.fit_t::<f64>(x, y),
            Precision::F32 => {
                let x32 = Mat::<f32>::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] as f32);
                let y32 = Mat::<f32>::from_fn(y.nrows(), y.ncols(), |i, j| y[(i, j)] as f32);
                check_finite(x)?;
                self.fit_t::<f32>(x32.as_ref(), y32.as_ref())
            }
        }
    }

    fn fit_t<T: Scalar>(&self, x: MatRef<'_, T>, y: MatRef<'_, T>) -> Result<FalkonModel> {
        let p = &self.0;
        let n = x.nrows();
        if n == 0 || x.ncols() == 0 {
            return Err(LearnError::Shape("the training set is empty".into()));
        }
        if y.nrows() != n || y.ncols() == 0 {
            return Err(LearnError::Shape(format!(
                "{n} samples but targets are {}x{}",
                y.nrows(),
                y.ncols()
            )));
        }
        check_finite(x)?;
        check_finite(y)?;
        let par = if p.threads > 1 {
            Par::rayon(p.threads)
        } else {
            Par::Seq
        };
        let idx = pick_centres(&p.centres, n)?;
        let m = idx.len();
        let kernel = Kernel::gaussian_sigma(p.sigma)?;
        let c = Mat::<T>::from_fn(m, x.ncols(), |i, j| x[(idx[i], j)]);

        let (l, la) = preconditioner(p, kernel, c.as_ref(), par)?;
        let lam = T::from_f64(p.lambda);

        let knm = KnM::new(x, c.as_ref(), kernel, p.knm_cache_mb, par, p.threads.max(1));
        let inv_n = T::one() / T::from_f64(n as f64);
        let k = y.ncols();

        // Right-hand side: A'^-1 T'^-1 K_nM' y / n.
        let mut b = knm.t_mul(y, par);
        scale(b.as_mut(), inv_n);
        l.solve_lower_triangular_in_place(b.as_mut());
        la.solve_lower_triangular_in_place(b.as_mut());

        let bhb = |u: MatRef<'_, T>| -> Mat<T> {
            // v = A^-1 u (A = la' upper), w = T^-1 v (T = l' upper).
            let mut v = u.to_owned();
            la.transpose().solve_upper_triangular_in_place(v.as_mut());
            let mut w = v.clone();
            l.transpose().solve_upper_triangular_in_place(w.as_mut());
            let mut z = knm.t_mul_mul(w.as_ref(), par);
            scale(z.as_mut(), inv_n);
            l.solve_lower_triangular_in_place(z.as_mut());
            // + lambda v, then A'^-1.
            for j in 0..k {
                for i in 0..m {
                    z[(i, j)] += lam * v[(i, j)];
                }
            }
            la.solve_lower_triangular_in_place(z.as_mut());
            z
        };

        let (mut beta, iterations) = conjugate_gradient(&bhb, b, None, p.maxiter, p.tol);
        // alpha = T^-1 A^-1 beta.
        la.transpose()
            .solve_upper_triangular_in_place(beta.as_mut());
        l.transpose().solve_upper_triangular_in_place(beta.as_mut());
        Ok(FalkonModel {
            kernel,
            precision: self.0.precision,
            centres: Mat::from_fn(m, x.ncols(), |i, j| c[(i, j)].to_f64()),
            alpha: Mat::from_fn(m, k, |i, j| beta[(i, j)].to_f64()),
            centre_indices: idx,
            iterations,
        })
    }
}

impl FalkonModel {
    /// Predictions `n x outputs`, computed in the model's precision.
    pub fn predict(&self, x: MatRef<'_, f64>) -> Result<Mat<f64>> {
        crate::check_features(x, self.centres.ncols())?;
        match self.precision {
            Precision::F64 => {
                let k = self.kernel.matrix(x, self.centres.as_ref(), Par::Seq);
                let mut out = Mat::<f64>::zeros(x.nrows(), self.alpha.ncols());
                matmul(
                    out.as_mut(),
                    Accum::Replace,
                    k.as_ref(),
                    self.alpha.as_ref(),
                    1.0,
                    Par::Seq,
                );
                Ok(out)
            }
            Precision::F32 => {
                let f = |m: MatRef<'_, f64>| {
                    Mat::<f32>::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] as f32)
                };
                let (x32, c32, a32) = (f(x), f(self.centres.as_ref()), f(self.alpha.as_ref()));
                let k = self.kernel.matrix(x32.as_ref(), c32.as_ref(), Par::Seq);
                let mut out = Mat::<f32>::zeros(x.nrows(), self.alpha.ncols());
                matmul(
                    out.as_mut(),
                    Accum::Replace,
                    k.as_ref(),
                    a32.as_ref(),
                    1.0,
                    Par::Seq,
                );
                Ok(Mat::from_fn(out.nrows(), out.ncols(), |i, j| {
                    f64::from(out[(i, j)])
                }))
            }
        }
    }

    /// Binary decision values (first output column).
    pub fn decision_function(&self, x: MatRef<'_, f64>) -> Result<Vec<f64>> {
        let p = self.predict(x)?;
        Ok((0..p.nrows()).map(|i| p[(i, 0)]).collect())
    }
}

fn scale<T: Scalar>(mut m: MatMut<'_, T>, s: T) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            m[(i, j)] *= s;
        }
    }
}

fn col_dot<T: Scalar>(a: MatRef<'_, T>, b: MatRef<'_, T>, j: usize) -> T {
    (0..a.nrows()).map(|i| a[(i, j)] * b[(i, j)]).sum()
}

/// The centre indices for `n` samples.
pub fn pick_centres(centres: &Centres, n: usize) -> Result<Vec<usize>> {
    match centres {
        Centres::Uniform { m, seed } => {
            let m = (*m).min(n);
            let mut rng = rand::rngs::SmallRng::seed_from_u64(*seed);
            let mut idx = sample(&mut rng, n, m).into_vec();
            idx.sort_unstable();
            Ok(idx)
        }
        Centres::Given { indices } => {
            let mut seen = vec![false; n];
            for &i in indices {
                if i >= n {
                    return Err(LearnError::Shape(format!(
                        "centre index {i} is past the {n} samples"
                    )));
                }
                if std::mem::replace(&mut seen[i], true) {
                    return Err(LearnError::Shape(format!("centre index {i} appears twice")));
                }
            }
            Ok(indices.clone())
        }
    }
}

/// Centres for a one-vs-background detector: at most `m / 2` drawn from the positives, the rest
/// from the negatives (hsp-iit/online-detection's FALKON training).
pub fn centres_half_positive(y: &[bool], m: usize, seed: u64) -> Vec<usize> {
    let pos: Vec<usize> = (0..y.len()).filter(|&i| y[i]).collect();
    let neg: Vec<usize> = (0..y.len()).filter(|&i| !y[i]).collect();
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let n_pos = pos.len().min(m / 2);
    let n_neg = neg.len().min(m - n_pos);
    let mut out: Vec<usize> = sample(&mut rng, pos.len(), n_pos)
        .into_iter()
        .map(|i| pos[i])
        .collect();
    out.extend(
        sample(&mut rng, neg.len(), n_neg)
            .into_iter()
            .map(|i| neg[i]),
    );
    out.sort_unstable();
    out
}

/// `K_nM`, in memory or recomputed by row blocks.
struct KnM<'a, T: Scalar> {
    x: MatRef<'a, T>,
    c: MatRef<'a, T>,
    x_sq: Vec<T>,
    c_sq: Vec<T>,
    kernel: Kernel,
    full: Option<Mat<T>>,
    /// Rows per block when recomputing.
    block: usize,
    threads: usize,
}

impl<'a, T: Scalar> KnM<'a, T> {
    fn new(
        x: MatRef<'a, T>,
        c: MatRef<'a, T>,
        kernel: Kernel,
        cache_mb: f64,
        par: Par,
        threads: usize,
    ) -> Self {
        let bytes = (x.nrows() * c.nrows() * std::mem::size_of::<T>()) as f64;
        let x_sq = squared_norms(x);
        let c_sq = squared_norms(c);
        // Stored transposed (M x n, column-major) so that a block of samples is contiguous.
        let full = (bytes <= cache_mb * 1024.0 * 1024.0).then(|| {
            let mut k = Mat::<T>::zeros(c.nrows(), x.nrows());
            kernel.matrix_into(c, x, &c_sq, &x_sq, k.as_mut(), par);
            k
        });
        // Recomputed blocks of about 16 MiB per thread.
        let block = ((16.0 * 1024.0 * 1024.0)
            / (c.nrows().max(1) * std::mem::size_of::<T>()) as f64) as usize;
        Self {
            x,
            c,
            x_sq,
            c_sq,
            kernel,
            full,
            block: block.max(1),
            threads,
        }
    }

    /// Sum over blocks `b` of samples of `f(K_b', first sample of b, acc)`, where `K_b'` is the
    /// `M x |b|` transposed kernel block, split across threads; each thread accumulates its
    /// own `M x k` partial sum.
    fn reduce_blocks(
        &self,
        k: usize,
        f: impl Fn(MatRef<'_, T>, usize, MatMut<'_, T>) + Sync,
    ) -> Mat<T> {
        let n = self.x.nrows();
        let m = self.c.nrows();
        // In memory: blocks of ~256 KiB so that K_b stays in cache between its two uses.
        let rows = if self.full.is_some() {
            ((256 * 1024) / (m.max(1) * std::mem::size_of::<T>())).max(8)
        } else {
            self.block
        };
        let starts: Vec<usize> = (0..n).step_by(rows).collect();
        let threads = self.threads.min(starts.len()).max(1);
        let per = starts.len().div_ceil(threads);
        let work = |chunk: &[usize]| {
            let mut acc = Mat::<T>::zeros(m, k);
            let mut buf = if self.full.is_none() {
                Some(Mat::<T>::zeros(m, rows.min(n)))
            } else {
                None
            };
            for &start in chunk {
                let len = rows.min(n - start);
                match (&self.full, buf.as_mut()) {
                    (Some(full), _) => f(full.as_ref().subcols(start, len), start, acc.as_mut()),
                    (None, Some(buf)) => {
                        let mut kb = buf.as_mut().subcols_mut(0, len);
                        self.kernel.matrix_into(
                            self.c,
                            self.x.subrows(start, len),
                            &self.c_sq,
                            &self.x_sq[start..start + len],
                            kb.rb_mut(),
                            Par::Seq,
                        );
                        f(buf.as_ref().subcols(0, len), start, acc.as_mut());
                    }
                    (None, None) => {}
                }
            }
            acc
        };
        let mut parts: Vec<Mat<T>> = if threads == 1 {
            vec![work(&starts)]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = starts
                    .chunks(per)
                    .map(|chunk| s.spawn(move || work(chunk)))
                    .collect();
                handles.into_iter().filter_map(|h| h.join().ok()).collect()
            })
        };
        let mut out = parts.pop().unwrap_or_else(|| Mat::<T>::zeros(m, k));
        for p in parts {
            out += p;
        }
        out
    }

    /// `K_nM' y`.
    fn t_mul(&self, y: MatRef<'_, T>, _par: Par) -> Mat<T> {
        self.reduce_blocks(y.ncols(), |kbt, start, acc| {
            matmul(
                acc,
                Accum::Add,
                kbt,
                y.subrows(start, kbt.ncols()),
                T::one(),
                Par::Seq,
            );
        })
    }

    /// `K_nM' K_nM w`, each block used twice while it is in cache.
    fn t_mul_mul(&self, w: MatRef<'_, T>, _par: Par) -> Mat<T> {
        self.reduce_blocks(w.ncols(), |kbt, _, acc| {
            let mut t = Mat::<T>::zeros(kbt.ncols(), w.ncols());
            matmul(
                t.as_mut(),
                Accum::Replace,
                kbt.transpose(),
                w,
                T::one(),
                Par::Seq,
            );
            matmul(acc, Accum::Add, kbt, t.as_ref(), T::one(), Par::Seq);
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(n: usize) -> (Mat<f64>, Mat<f64>) {
        let x = Mat::from_fn(n, 1, |i, _| i as f64 / n as f64 * 6.0);
        let y = Mat::from_fn(n, 1, |i, _| (i as f64 / n as f64 * 6.0).sin());
        (x, y)
    }

    #[test]
    fn fits_a_sine_in_both_precisions_and_blocked() {
        let (x, y) = sine(400);
        for (precision, cache) in [
            (Precision::F64, 2048.0),
            (Precision::F32, 2048.0),
            (Precision::F64, 0.01),
        ] {
            let p = FalkonParams {
                sigma: 0.3,
                lambda: 1e-6,
                centres: Centres::Uniform { m: 50, seed: 1 },
                maxiter: 50,
                tol: 1e-10,
                precision,
                knm_cache_mb: cache,
                ..Default::default()
            }
            .check()
            .unwrap();
            let m = p.fit(x.as_ref(), y.as_ref()).unwrap();
            let pred = m.predict(x.as_ref()).unwrap();
            let err = (0..400)
                .map(|i| (pred[(i, 0)] - y[(i, 0)]).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-2, "{precision:?} {cache}: max error {err}");
        }
    }

    #[test]
    fn blocked_equals_cached() {
        let (x, y) = sine(300);
        let base = FalkonParams {
            sigma: 0.3,
            lambda: 1e-4,
            centres: Centres::Uniform { m: 40, seed: 2 },
            ..Default::default()
        };
        let a = base.check().unwrap().fit(x.as_ref(), y.as_ref()).unwrap();
        let b = FalkonParams {
            knm_cache_mb: 1e-4,
            ..base
        }
        .check()
        .unwrap()
        .fit(x.as_ref(), y.as_ref())
        .unwrap();
        for i in 0..40 {
            assert!(
                (a.alpha[(i, 0)] - b.alpha[(i, 0)]).abs() < 1e-8 * (1.0 + a.alpha[(i, 0)].abs())
            );
        }
    }

    #[test]
    fn centre_selection() {
        let y: Vec<bool> = (0..100).map(|i| i < 10).collect();
        let c = centres_half_positive(&y, 30, 0);
        assert_eq!(c.len(), 30);
        assert_eq!(c.iter().filter(|&&i| y[i]).count(), 10);
        let c = centres_half_positive(&(0..100).map(|i| i < 60).collect::<Vec<_>>(), 30, 0);
        assert_eq!(c.iter().filter(|&&i| i < 60).count(), 15);
        assert!(pick_centres(
            &Centres::Given {
                indices: vec![1, 1]
            },
            5
        )
        .is_err());
        assert!(pick_centres(&Centres::Given { indices: vec![7] }, 5).is_err());
        assert_eq!(
            pick_centres(&Centres::Uniform { m: 10, seed: 0 }, 4).unwrap(),
            vec![0, 1, 2, 3]
        );
    }

    #[test]
    fn bad_parameters() {
        assert!(FalkonParams {
            lambda: 0.0,
            ..Default::default()
        }
        .check()
        .is_err());
        assert!(FalkonParams {
            maxiter: 0,
            ..Default::default()
        }
        .check()
        .is_err());
        let (x, _) = sine(10);
        let p = FalkonParams::default().check().unwrap();
        let y = Mat::<f64>::zeros(9, 1);
        assert!(p.fit(x.as_ref(), y.as_ref()).is_err());
    }
}

/// The FALKON preconditioner for centres `c`: the lower factors of
/// `T = chol(K_MM + jitter M I)` (as `L = T'`) and `A = chol(T T' / M + lambda I)`.
fn preconditioner<T: Scalar>(
    p: &FalkonParams,
    kernel: Kernel,
    c: MatRef<'_, T>,
    par: Par,
) -> Result<(Mat<T>, Mat<T>)> {
    let m = c.nrows();
    let mut kmm = kernel.matrix(c, c, par);
    let default_jitter = if std::mem::size_of::<T>() == 4 {
        1e-5
    } else {
        1e-13
    };
    let jitter = T::from_f64(p.jitter.unwrap_or(default_jitter) * m as f64);
    for i in 0..m {
        kmm[(i, i)] += jitter;
    }
    let l = kmm
        .llt(Side::Lower)
        .map_err(|_| LearnError::NotPositiveDefinite {
            what: "K_MM + jitter",
            hint: "raise the jitter, use f64, or avoid duplicate centres",
        })?
        .L()
        .to_owned();
    // Only the lower triangle of T T' / M = L' L / M is formed and read.
    let mut s = Mat::<T>::zeros(m, m);
    faer::linalg::matmul::triangular::matmul(
        s.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        l.transpose(),
        BlockStructure::TriangularUpper,
        l.as_ref(),
        BlockStructure::TriangularLower,
        T::one() / T::from_f64(m as f64),
        par,
    );
    let lam = T::from_f64(p.lambda);
    for i in 0..m {
        s[(i, i)] += lam;
    }
    let la = s
        .llt(Side::Lower)
        .map_err(|_| LearnError::NotPositiveDefinite {
            what: "T T'/M + lambda I",
            hint: "raise lambda",
        })?
        .L()
        .to_owned();
    Ok((l, la))
}

/// Conjugate gradient on `H beta = b` with `H` applied by `h`, one set of scalars per column,
/// from `warm` (or zero); stops per column when its residual norm is below `tol`.
fn conjugate_gradient<T: Scalar>(
    h: &dyn Fn(MatRef<'_, T>) -> Mat<T>,
    b: Mat<T>,
    warm: Option<&Mat<T>>,
    maxiter: usize,
    tol: f64,
) -> (Mat<T>, usize) {
    let (m, k) = (b.nrows(), b.ncols());
    let mut r = b;
    let mut beta = match warm {
        Some(w) if w.nrows() == m && w.ncols() == k => {
            let hw = h(w.as_ref());
            for j in 0..k {
                for i in 0..m {
                    r[(i, j)] -= hw[(i, j)];
                }
            }
            w.clone()
        }
        _ => Mat::<T>::zeros(m, k),
    };
    let mut pdir = r.clone();
    let mut rs_old: Vec<T> = (0..k).map(|j| col_dot(r.as_ref(), r.as_ref(), j)).collect();
    let tol = T::from_f64(tol);
    let mut done: Vec<bool> = rs_old.iter().map(|&v| v.sqrt() < tol).collect();
    let mut iterations = 0;
    for _ in 0..maxiter {
        if done.iter().all(|&d| d) {
            break;
        }
        iterations += 1;
        let ap = h(pdir.as_ref());
        for j in 0..k {
            if done[j] {
                continue;
            }
            let a = rs_old[j] / col_dot(pdir.as_ref(), ap.as_ref(), j);
            for i in 0..m {
                beta[(i, j)] += a * pdir[(i, j)];
                r[(i, j)] -= a * ap[(i, j)];
            }
            let rs_new = col_dot(r.as_ref(), r.as_ref(), j);
            if rs_new.sqrt() < tol {
                done[j] = true;
            }
            let ratio = rs_new / rs_old[j];
            for i in 0..m {
                pdir[(i, j)] = r[(i, j)] + ratio * pdir[(i, j)];
            }
            rs_old[j] = rs_new;
        }
    }
    (beta, iterations)
}

/// FALKON with fixed centres, for callers that refit many times on growing or changing sample
/// sets (the detector's minibootstrap): the preconditioner depends only on the centres,
/// `lambda` and the jitter, so it is factorised once; kernel rows `K(x, C)` are computed by the
/// caller once per sample and reused; each solve may warm-start from the previous `beta`.
/// Solving with all rows of a sample set gives the same model as [`ValidFalkonParams::fit`]
/// with those centres.
#[derive(Clone, Debug)]
pub struct FixedCentres<T: Scalar> {
    pub kernel: Kernel,
    pub centres: Mat<T>,
    l: Mat<T>,
    la: Mat<T>,
    lambda: T,
    par: Par,
}

impl<T: Scalar> FixedCentres<T> {
    /// Factorises the preconditioner for `centres` with the parameters' sigma, lambda and
    /// jitter.
    pub fn new(params: &ValidFalkonParams, centres: MatRef<'_, T>) -> Result<Self> {
        let p = &params.0;
        let m = centres.nrows();
        if m == 0 {
            return Err(LearnError::Shape("no centres".into()));
        }
        check_finite(centres)?;
        let par = if p.threads > 1 {
            Par::rayon(p.threads)
        } else {
            Par::Seq
        };
        let kernel = Kernel::gaussian_sigma(p.sigma)?;
        let (l, la) = preconditioner(p, kernel, centres, par)?;
        let lambda = T::from_f64(p.lambda);
        Ok(Self {
            kernel,
            centres: centres.to_owned(),
            l,
            la,
            lambda,
            par,
        })
    }

    /// `K(x, C)`, `n x M`.
    pub fn kernel_rows(&self, x: MatRef<'_, T>) -> Mat<T> {
        self.kernel.matrix(x, self.centres.as_ref(), self.par)
    }

    /// Solves for targets `y` (`n x k`) from the kernel rows `knm` (`n x M`) of the same
    /// samples, by preconditioned CG; returns `beta` (to warm-start the next solve) and the
    /// iterations used.
    pub fn solve(
        &self,
        knm: MatRef<'_, T>,
        y: MatRef<'_, T>,
        warm: Option<&Mat<T>>,
        maxiter: usize,
        tol: f64,
    ) -> Result<(Mat<T>, usize)> {
        let (n, m, k) = (knm.nrows(), self.centres.nrows(), y.ncols());
        if knm.ncols() != m || y.nrows() != n || n == 0 {
            return Err(LearnError::Shape(format!(
                "kernel rows {}x{} and targets {}x{} for {m} centres",
                knm.nrows(),
                knm.ncols(),
                y.nrows(),
                y.ncols()
            )));
        }
        let par = self.par;
        let inv_n = T::one() / T::from_f64(n as f64);
        let (l, la, lam) = (&self.l, &self.la, self.lambda);
        let mut b = Mat::<T>::zeros(m, k);
        matmul(b.as_mut(), Accum::Replace, knm.transpose(), y, inv_n, par);
        l.solve_lower_triangular_in_place(b.as_mut());
        la.solve_lower_triangular_in_place(b.as_mut());
        let bhb = |u: MatRef<'_, T>| -> Mat<T> {
            let mut v = u.to_owned();
            la.transpose().solve_upper_triangular_in_place(v.as_mut());
            let mut w = v.clone();
            l.transpose().solve_upper_triangular_in_place(w.as_mut());
            let mut kw = Mat::<T>::zeros(n, k);
            matmul(kw.as_mut(), Accum::Replace, knm, w.as_ref(), T::one(), par);
            let mut z = Mat::<T>::zeros(m, k);
            matmul(
                z.as_mut(),
                Accum::Replace,
                knm.transpose(),
                kw.as_ref(),
                inv_n,
                par,
            );
            l.solve_lower_triangular_in_place(z.as_mut());
            for j in 0..k {
                for i in 0..m {
                    z[(i, j)] += lam * v[(i, j)];
                }
            }
            la.solve_lower_triangular_in_place(z.as_mut());
            z
        };
        let (beta, iterations) = conjugate_gradient(&bhb, b, warm, maxiter, tol);
        Ok((beta, iterations))
    }

    /// Decision values `K(x, C) alpha` of the first output from kernel rows and `beta`.
    pub fn decision_from_rows(&self, knm: MatRef<'_, T>, beta: &Mat<T>) -> Vec<f64> {
        let alpha = self.alpha(beta);
        let mut out = Mat::<T>::zeros(knm.nrows(), alpha.ncols());
        matmul(
            out.as_mut(),
            Accum::Replace,
            knm,
            alpha.as_ref(),
            T::one(),
            self.par,
        );
        (0..out.nrows()).map(|i| out[(i, 0)].to_f64()).collect()
    }

    fn alpha(&self, beta: &Mat<T>) -> Mat<T> {
        let mut a = beta.clone();
        self.la
            .transpose()
            .solve_upper_triangular_in_place(a.as_mut());
        self.l
            .transpose()
            .solve_upper_triangular_in_place(a.as_mut());
        a
    }

    /// The model for `beta`.
    pub fn model(&self, beta: &Mat<T>, precision: Precision, iterations: usize) -> FalkonModel {
        let alpha = self.alpha(beta);
        FalkonModel {
            kernel: self.kernel,
            precision,
            centres: Mat::from_fn(self.centres.nrows(), self.centres.ncols(), |i, j| {
                self.centres[(i, j)].to_f64()
            }),
            alpha: Mat::from_fn(alpha.nrows(), alpha.ncols(), |i, j| alpha[(i, j)].to_f64()),
            centre_indices: Vec::new(),
            iterations,
        }
    }
}

#[cfg(test)]
mod fixed_centres_tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn solving_all_rows_equals_fit_and_warm_starts_converge() {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(3);
        let (n, d) = (300, 4);
        let x = Mat::<f64>::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
        let y = Mat::<f64>::from_fn(n, 1, |i, _| {
            if x[(i, 0)] * x[(i, 1)] > 0.0 {
                1.0
            } else {
                -1.0
            }
        });
        let idx: Vec<usize> = (0..n).step_by(6).collect();
        let params = FalkonParams {
            sigma: 0.7,
            lambda: 1e-4,
            centres: Centres::Given {
                indices: idx.clone(),
            },
            maxiter: 50,
            tol: 1e-10,
            ..FalkonParams::default()
        }
        .check()
        .unwrap();
        let reference = params.fit(x.as_ref(), y.as_ref()).unwrap();
        let c = Mat::<f64>::from_fn(idx.len(), d, |i, j| x[(idx[i], j)]);
        let fc = FixedCentres::new(&params, c.as_ref()).unwrap();
        let rows = fc.kernel_rows(x.as_ref());
        let (beta, _) = fc
            .solve(rows.as_ref(), y.as_ref(), None, 50, 1e-10)
            .unwrap();
        let got = fc.decision_from_rows(rows.as_ref(), &beta);
        let want = reference.decision_function(x.as_ref()).unwrap();
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
        let model = fc.model(&beta, Precision::F64, 0);
        let again = model.decision_function(x.as_ref()).unwrap();
        for (a, b) in again.iter().zip(&want) {
            assert!((a - b).abs() < 1e-6);
        }
        // A warm start from the solution needs (almost) no iterations.
        let (_, it) = fc
            .solve(rows.as_ref(), y.as_ref(), Some(&beta), 50, 1e-8)
            .unwrap();
        assert!(it <= 1, "{it}");
        assert!(fc
            .solve(rows.as_ref(), y.as_ref().subrows(0, 10), None, 5, 1e-8)
            .is_err());
    }
}
