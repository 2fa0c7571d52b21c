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
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rand::seq::index::sample;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::buffer::Buffer;
use crate::error::{LearnError, Result};
use crate::kernel::{squared_norms, Kernel};
use crate::{check_finite, Scalar};
use socialteach_types::params::{positive, ParamError, ParamGuard};

/// How the Nystrom centres are chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Centres {
    /// `m` distinct training samples drawn uniformly with a seeded generator.
    Uniform {
        /// How many.
        m: usize,
        /// Seed of the draw.
        seed: u64,
    },
    /// These training-set indices.
    Given {
        /// The indices.
        indices: Vec<usize>,
    },
}

/// Working precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// Single precision.
    F32,
    /// Double precision.
    F64,
}

/// FALKON's hyperparameters. Validate with [`ParamGuard::check`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalkonParams {
    /// Gaussian kernel length-scale: `exp(-|x - y|^2 / (2 sigma^2))`.
    pub sigma: f64,
    /// Regulariser.
    pub lambda: f64,
    /// The Nystrom centres.
    pub centres: Centres,
    /// Conjugate-gradient iterations at most.
    pub maxiter: usize,
    /// CG stops when every column's residual norm is below this.
    pub tol: f64,
    /// Jitter added to `K_MM` is `jitter * M`; `None` = 1e-13 (f64) or 1e-5 (f32).
    pub jitter: Option<f64>,
    /// Working precision.
    pub precision: Precision,
    /// Keep `K_nM` in memory up to this size.
    pub knm_cache_mb: f64,
    /// Threads.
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

/// Checked [`FalkonParams`], ready to fit.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidFalkonParams(FalkonParams);

impl ParamGuard for FalkonParams {
    type Checked = ValidFalkonParams;

    fn check(&self) -> std::result::Result<ValidFalkonParams, ParamError> {
        let pos = positive;
        pos("sigma", self.sigma)?;
        pos("lambda", self.lambda)?;
        pos("tol", self.tol)?;
        pos("knm_cache_mb", self.knm_cache_mb)?;
        if let Some(j) = self.jitter {
            pos("jitter", j)?;
        }
        if self.maxiter == 0 {
            return Err(ParamError::new("maxiter", 0, "must be >= 1"));
        }
        match &self.centres {
            Centres::Uniform { m, .. } if *m == 0 => {
                return Err(ParamError::new("centres.m", 0, "must be >= 1"))
            }
            Centres::Given { indices } if indices.is_empty() => {
                return Err(ParamError::new(
                    "centres.indices",
                    "[]",
                    "must not be empty",
                ))
            }
            _ => {}
        }
        Ok(ValidFalkonParams(self.clone()))
    }
}

/// A trained FALKON model: `f(x) = K(x, centres) alpha` (one column of `alpha` per output).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FalkonModel {
    /// The kernel.
    pub kernel: Kernel,
    /// The working precision it was trained in.
    pub precision: Precision,
    /// The centres, one per row.
    #[serde(with = "crate::mat_serde")]
    pub centres: Mat<f64>,
    /// The coefficients, one column per output.
    #[serde(with = "crate::mat_serde")]
    pub alpha: Mat<f64>,
    /// Indices of the centres in the training set.
    pub centre_indices: Vec<usize>,
    /// Conjugate-gradient iterations run.
    pub iterations: usize,
    /// The centres and coefficients in `f32` and the centres' squared norms, made on the first
    /// prediction in `f32` (each prediction made them before: a detector scores every frame
    /// with every class).
    #[serde(skip)]
    cache32: Cache32,
}

/// Rows of the kernel matrix computed at once by an `f32` prediction.
const PREDICT_ROWS: usize = 128;

/// [`FalkonModel`]'s `f32` copies. Made for the centres and coefficients it was made from
/// (their addresses and shapes): a model whose fields were replaced makes fresh copies.
#[derive(Default)]
struct Cache32(std::sync::OnceLock<Prepared32>);

struct Prepared32 {
    made_from: [usize; 6],
    centres: Mat<f32>,
    alpha: Mat<f32>,
    centres_sq: Vec<f32>,
}

impl Clone for Cache32 {
    fn clone(&self) -> Self {
        Cache32::default()
    }
}

impl PartialEq for Cache32 {
    /// A cache is no part of what a model is.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for Cache32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.get().is_some() {
            "f32 copies made"
        } else {
            "no f32 copies yet"
        })
    }
}

impl FalkonModel {
    fn key32(&self) -> [usize; 6] {
        [
            self.centres.as_ptr() as usize,
            self.centres.nrows(),
            self.centres.ncols(),
            self.alpha.as_ptr() as usize,
            self.alpha.nrows(),
            self.alpha.ncols(),
        ]
    }

    fn make32(&self) -> Prepared32 {
        let f =
            |m: MatRef<'_, f64>| Mat::<f32>::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] as f32);
        let centres = f(self.centres.as_ref());
        Prepared32 {
            made_from: self.key32(),
            centres_sq: crate::kernel::squared_norms(centres.as_ref()),
            centres,
            alpha: f(self.alpha.as_ref()),
        }
    }
}

impl ValidFalkonParams {
    /// The parameters.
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
            return Err(LearnError::Empty {
                what: "the training set",
            });
        }
        if y.nrows() != n || y.ncols() == 0 {
            return Err(LearnError::Targets {
                samples: n,
                rows: y.nrows(),
                cols: y.ncols(),
            });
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

        let pre = Preconditioner::new(p, kernel, c.as_ref(), par)?;
        let (knm, mut b) = KnM::new(x, c.as_ref(), kernel, p.knm_cache_mb, p.threads.max(1), y);
        let inv_n = T::one() / T::from_f64(n as f64);
        scale(b.as_mut(), inv_n);
        let b = pre.rhs(b);
        let bhb = |u: MatRef<'_, T>| {
            pre.apply(u, |w| {
                let mut z = knm.t_mul_mul(w);
                scale(z.as_mut(), inv_n);
                z
            })
        };
        let (beta, iterations) = conjugate_gradient(&bhb, b, None, p.maxiter, p.tol);
        let alpha = pre.alpha(&beta);
        Ok(FalkonModel {
            kernel,
            precision: self.0.precision,
            centres: Mat::from_fn(m, x.ncols(), |i, j| c[(i, j)].to_f64()),
            alpha: Mat::from_fn(m, alpha.ncols(), |i, j| alpha[(i, j)].to_f64()),
            centre_indices: idx,
            iterations,
            cache32: Cache32::default(),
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
                let fresh;
                let p = match self.cache32.0.get_or_init(|| self.make32()) {
                    p if p.made_from == self.key32() => p,
                    _ => {
                        fresh = self.make32();
                        &fresh
                    }
                };
                let x32 = Mat::<f32>::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] as f32);
                let x_sq = crate::kernel::squared_norms(x32.as_ref());
                // What `Kernel::matrix` and the product with the coefficients do, with the
                // centres' norms made once, a block of rows at a time: the kernel block stays
                // in the cache between the two (each row's values are computed alike).
                let n = x.nrows();
                let mut k = Mat::<f32>::zeros(PREDICT_ROWS.min(n), p.centres.nrows());
                let mut out = Mat::<f32>::zeros(n, self.alpha.ncols());
                for r0 in (0..n).step_by(PREDICT_ROWS) {
                    let len = PREDICT_ROWS.min(n - r0);
                    let mut kb = k.as_mut().subrows_mut(0, len);
                    self.kernel.matrix_into(
                        x32.as_ref().subrows(r0, len),
                        p.centres.as_ref(),
                        &x_sq[r0..r0 + len],
                        &p.centres_sq,
                        kb.rb_mut(),
                        Par::Seq,
                    );
                    matmul(
                        out.as_mut().subrows_mut(r0, len),
                        Accum::Replace,
                        kb.rb(),
                        p.alpha.as_ref(),
                        1.0,
                        Par::Seq,
                    );
                }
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
                    return Err(LearnError::CentreIndex {
                        index: i,
                        samples: n,
                    });
                }
                if std::mem::replace(&mut seen[i], true) {
                    return Err(LearnError::DuplicateCentre { index: i });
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
    /// In memory: one transposed (`M x len`, column-major) slice of samples per thread,
    /// `(first sample, len, values)`, each allocated and written by the thread that reads it,
    /// in a [`Buffer`] (zeroed by the system on first touch, in huge pages where it can).
    full: Option<Vec<Slice<T>>>,
    /// Rows per block when recomputing.
    block: usize,
    threads: usize,
}

/// `K_nM'` for samples `start..start + len`, `M x len` column-major.
struct Slice<T> {
    start: usize,
    len: usize,
    values: Buffer<T>,
}

impl<'a, T: Scalar> KnM<'a, T> {
    /// The kernel between samples `x` and centres `c`, and `K_nM' y` computed on the way
    /// (while each block of the kernel is still in cache).
    fn new(
        x: MatRef<'a, T>,
        c: MatRef<'a, T>,
        kernel: Kernel,
        cache_mb: f64,
        threads: usize,
        y: MatRef<'_, T>,
    ) -> (Self, Mat<T>) {
        let bytes = (x.nrows() * c.nrows() * std::mem::size_of::<T>()) as f64;
        let n = x.nrows();
        let mut knm = Self {
            x,
            c,
            x_sq: squared_norms(x),
            c_sq: squared_norms(c),
            kernel,
            full: None,
            // Recomputed blocks of about 16 MiB per thread.
            block: (((16.0 * 1024.0 * 1024.0)
                / (c.nrows().max(1) * std::mem::size_of::<T>()) as f64)
                as usize)
                .max(1),
            threads,
        };
        if bytes > cache_mb * 1024.0 * 1024.0 {
            let kty = knm.t_mul(y);
            return (knm, kty);
        }
        let threads = threads.min(n).max(1);
        let per = n.div_ceil(threads);
        let rows = knm.cache_rows();
        let this = &knm;
        let build = move |start: usize| -> (Slice<T>, Mat<T>) {
            let len = per.min(n - start);
            let m = this.c.nrows();
            // Allocated here so that the first touch of its pages is spread over the threads.
            let mut values = Buffer::<T>::zeroed(m * len);
            let mut block = MatMut::from_column_major_slice_mut(values.as_mut_slice(), m, len);
            let mut kty = Mat::<T>::zeros(m, y.ncols());
            for s in (0..len).step_by(rows) {
                let l = rows.min(len - s);
                let mut kb = block.rb_mut().subcols_mut(s, l);
                this.kernel.matrix_into(
                    this.c,
                    this.x.subrows(start + s, l),
                    &this.c_sq,
                    &this.x_sq[start + s..start + s + l],
                    kb.rb_mut(),
                    Par::Seq,
                );
                matmul(
                    kty.as_mut(),
                    Accum::Add,
                    block.rb().subcols(s, l),
                    y.subrows(start + s, l),
                    T::one(),
                    Par::Seq,
                );
            }
            (Slice { start, len, values }, kty)
        };
        let starts: Vec<usize> = (0..n).step_by(per).collect();
        let parts: Vec<(Slice<T>, Mat<T>)> = if starts.len() == 1 {
            vec![build(0)]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = starts
                    .iter()
                    .map(|&st| s.spawn(move || build(st)))
                    .collect();
                handles.into_iter().filter_map(|h| h.join().ok()).collect()
            })
        };
        let mut kty = Mat::<T>::zeros(c.nrows(), y.ncols());
        let mut full = Vec::with_capacity(parts.len());
        for (chunk, part) in parts {
            kty += part;
            full.push(chunk);
        }
        knm.full = Some(full);
        (knm, kty)
    }

    /// Samples per block of an in-memory `K_nM`: ~256 KiB, so a block stays in cache
    /// between its two uses.
    fn cache_rows(&self) -> usize {
        ((256 * 1024) / (self.c.nrows().max(1) * std::mem::size_of::<T>())).max(8)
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
        let f = &f;
        let parts: Vec<Mat<T>> = match &self.full {
            Some(full) => {
                let rows = self.cache_rows();
                let work = move |slice: &Slice<T>| {
                    let block =
                        MatRef::from_column_major_slice(slice.values.as_slice(), m, slice.len);
                    let mut acc = Mat::<T>::zeros(m, k);
                    for s in (0..block.ncols()).step_by(rows) {
                        let len = rows.min(block.ncols() - s);
                        f(block.subcols(s, len), slice.start + s, acc.as_mut());
                    }
                    acc
                };
                if full.len() == 1 {
                    full.iter().map(work).collect()
                } else {
                    std::thread::scope(|s| {
                        let handles: Vec<_> = full
                            .iter()
                            .map(|chunk| s.spawn(move || work(chunk)))
                            .collect();
                        handles.into_iter().filter_map(|h| h.join().ok()).collect()
                    })
                }
            }
            None => {
                let rows = self.block;
                let starts: Vec<usize> = (0..n).step_by(rows).collect();
                let threads = self.threads.min(starts.len()).max(1);
                let per = starts.len().div_ceil(threads);
                let work = move |chunk: &[usize]| {
                    let mut acc = Mat::<T>::zeros(m, k);
                    let mut buf = Mat::<T>::zeros(m, rows.min(n));
                    for &start in chunk {
                        let len = rows.min(n - start);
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
                    acc
                };
                if threads == 1 {
                    vec![work(&starts)]
                } else {
                    std::thread::scope(|s| {
                        let handles: Vec<_> = starts
                            .chunks(per)
                            .map(|chunk| s.spawn(move || work(chunk)))
                            .collect();
                        handles.into_iter().filter_map(|h| h.join().ok()).collect()
                    })
                }
            }
        };
        let mut parts = parts;
        let mut out = parts.pop().unwrap_or_else(|| Mat::<T>::zeros(m, k));
        for p in parts {
            out += p;
        }
        out
    }

    /// `K_nM' y`.
    fn t_mul(&self, y: MatRef<'_, T>) -> Mat<T> {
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
    fn t_mul_mul(&self, w: MatRef<'_, T>) -> Mat<T> {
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
    fn f32_copies_are_made_once_and_follow_the_fields() {
        // 20 features, so that the kernel goes through the matrix product.
        let x = Mat::from_fn(300, 20, |i, j| ((i * (j + 1)) as f64 * 0.013).sin());
        let y = Mat::from_fn(300, 1, |i, _| {
            (0..20).map(|j| x[(i, j)]).sum::<f64>().tanh()
        });
        let p = FalkonParams {
            sigma: 2.0,
            lambda: 1e-6,
            centres: Centres::Uniform { m: 40, seed: 2 },
            maxiter: 30,
            precision: Precision::F32,
            ..Default::default()
        }
        .check()
        .unwrap();
        let mut m = p.fit(x.as_ref(), y.as_ref()).unwrap();
        let first = m.predict(x.as_ref()).unwrap();
        // The same as the whole kernel matrix at once (300 rows: blocks of 128, 128 and 44).
        let f =
            |a: MatRef<'_, f64>| Mat::<f32>::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] as f32);
        let k = m.kernel.matrix(
            f(x.as_ref()).as_ref(),
            f(m.centres.as_ref()).as_ref(),
            Par::Seq,
        );
        let mut whole = Mat::<f32>::zeros(300, 1);
        matmul(
            whole.as_mut(),
            Accum::Replace,
            k.as_ref(),
            f(m.alpha.as_ref()).as_ref(),
            1.0,
            Par::Seq,
        );
        for i in 0..300 {
            assert_eq!(
                first[(i, 0)].to_bits(),
                f64::from(whole[(i, 0)]).to_bits(),
                "row {i}"
            );
        }
        assert!(format!("{m:?}").contains("f32 copies made"));
        assert_eq!(m.predict(x.as_ref()).unwrap(), first);
        // A copy (no copies yet) predicts the same, and a model is equal to its copy.
        let copy = m.clone();
        assert!(format!("{copy:?}").contains("no f32 copies yet"));
        assert_eq!(copy, m);
        assert_eq!(copy.predict(x.as_ref()).unwrap(), first);
        // New coefficients: the predictions follow them, not the old copies.
        m.alpha = Mat::from_fn(m.alpha.nrows(), 1, |i, _| m.alpha[(i, 0)] * 2.0);
        let doubled = m.predict(x.as_ref()).unwrap();
        let fresh = FalkonModel {
            cache32: Cache32::default(),
            ..m.clone()
        };
        assert_eq!(doubled, fresh.predict(x.as_ref()).unwrap());
        assert!((doubled[(7, 0)] - 2.0 * first[(7, 0)]).abs() < 1e-4);
    }

    #[test]
    fn blocked_equals_cached() {
        let (x, y) = sine(300);
        let base = FalkonParams {
            sigma: 0.3,
            lambda: 1e-4,
            centres: Centres::Uniform { m: 40, seed: 2 },
            // Converged far below the default tolerance, so that sums taken in another order
            // (other block and thread splits) cannot stop CG at another iterate.
            maxiter: 500,
            tol: 1e-13,
            ..Default::default()
        };
        let a = base.check().unwrap().fit(x.as_ref(), y.as_ref()).unwrap();
        // Blocked and in memory, on 1 to 3 threads (300 samples do not split evenly by 3).
        let pa = a.predict(x.as_ref()).unwrap();
        for (cache, threads) in [(1e-4, 1), (1e-4, 2), (2048.0, 2), (2048.0, 3), (1e-4, 3)] {
            let b = FalkonParams {
                knm_cache_mb: cache,
                threads,
                ..base.clone()
            }
            .check()
            .unwrap()
            .fit(x.as_ref(), y.as_ref())
            .unwrap();
            let pb = b.predict(x.as_ref()).unwrap();
            for i in 0..x.nrows() {
                assert!(
                    (pa[(i, 0)] - pb[(i, 0)]).abs() < 1e-9,
                    "cache {cache} MB, {threads} threads: {} vs {}",
                    pa[(i, 0)],
                    pb[(i, 0)]
                );
            }
        }
    }

    #[test]
    fn column_sweeps_equal_faer_solves() {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(5);
        use rand::Rng;
        let m = 37;
        // A well-conditioned lower factor; its upper triangle holds junk that must be ignored.
        let l = Mat::from_fn(m, m, |i, j| {
            if i == j {
                2.0 + rng.random::<f64>()
            } else {
                rng.random::<f64>() - 0.5
            }
        });
        let mut lower = l.clone();
        for j in 1..m {
            for i in 0..j {
                lower[(i, j)] = 0.0;
            }
        }
        for k in [1, 3, 6] {
            let b = Mat::from_fn(m, k, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
            let mut ours = b.clone();
            lower_solve(lower.as_ref(), ours.as_mut());
            let mut theirs = b.clone();
            lower.solve_lower_triangular_in_place(theirs.as_mut());
            let mut ours_t = b.clone();
            lower_t_solve(lower.as_ref(), ours_t.as_mut());
            let mut theirs_t = b.clone();
            lower
                .transpose()
                .solve_upper_triangular_in_place(theirs_t.as_mut());
            for j in 0..k {
                for i in 0..m {
                    assert!((ours[(i, j)] - theirs[(i, j)]).abs() < 1e-12, "k {k}");
                    assert!((ours_t[(i, j)] - theirs_t[(i, j)]).abs() < 1e-12, "k {k}");
                }
            }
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
/// `T = chol(K_MM + jitter M I)` (as `l = T'`) and `A = chol(T T' / M + lambda I)` (as
/// `la = A'`), and `lambda`.
#[derive(Clone, Debug)]
struct Preconditioner<T: Scalar> {
    m: usize,
    l: Buffer<T>,
    la: Buffer<T>,
    lambda: T,
}

impl<T: Scalar> Preconditioner<T> {
    fn new(p: &FalkonParams, kernel: Kernel, c: MatRef<'_, T>, par: Par) -> Result<Self> {
        let m = c.nrows();
        let c_sq = squared_norms(c);
        let mut kmm = Buffer::<T>::zeroed(m * m);
        let mut kmm_mat = MatMut::from_column_major_slice_mut(kmm.as_mut_slice(), m, m);
        kernel.matrix_into(c, c, &c_sq, &c_sq, kmm_mat.rb_mut(), par);
        let default_jitter = if std::mem::size_of::<T>() == 4 {
            1e-5
        } else {
            1e-13
        };
        let jitter = T::from_f64(p.jitter.unwrap_or(default_jitter) * m as f64);
        for i in 0..m {
            kmm_mat[(i, i)] += jitter;
        }
        cholesky_lower(kmm_mat, par).map_err(|_| LearnError::NotPositiveDefinite {
            what: "K_MM + jitter",
            hint: "raise the jitter, use f64, or avoid duplicate centres",
        })?;
        let l = kmm;
        let l_mat = MatRef::from_column_major_slice(l.as_slice(), m, m);
        // Only the lower triangle of T T' / M = L' L / M is formed and read.
        let mut s = Buffer::<T>::zeroed(m * m);
        let mut s_mat = MatMut::from_column_major_slice_mut(s.as_mut_slice(), m, m);
        faer::linalg::matmul::triangular::matmul(
            s_mat.rb_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            l_mat.transpose(),
            BlockStructure::TriangularUpper,
            l_mat,
            BlockStructure::TriangularLower,
            T::one() / T::from_f64(m as f64),
            par,
        );
        let lam = T::from_f64(p.lambda);
        for i in 0..m {
            s_mat[(i, i)] += lam;
        }
        cholesky_lower(s_mat, par).map_err(|_| LearnError::NotPositiveDefinite {
            what: "T T'/M + lambda I",
            hint: "raise lambda",
        })?;
        Ok(Self {
            m,
            l,
            la: s,
            lambda: lam,
        })
    }

    /// `T'`, lower triangular.
    fn l(&self) -> MatRef<'_, T> {
        MatRef::from_column_major_slice(self.l.as_slice(), self.m, self.m)
    }

    /// `A'`, lower triangular.
    fn la(&self) -> MatRef<'_, T> {
        MatRef::from_column_major_slice(self.la.as_slice(), self.m, self.m)
    }

    /// The right-hand side `A'^-1 T'^-1 rhs` from `rhs = K_nM' y / n`.
    fn rhs(&self, mut b: Mat<T>) -> Mat<T> {
        lower_solve(self.l(), b.as_mut());
        lower_solve(self.la(), b.as_mut());
        b
    }

    /// The preconditioned operator applied to `u`:
    /// `A'^-1 (T'^-1 kk(T^-1 A^-1 u) + lambda A^-1 u)`, where `kk(w) = K_nM' K_nM w / n`.
    fn apply(&self, u: MatRef<'_, T>, kk: impl Fn(MatRef<'_, T>) -> Mat<T>) -> Mat<T> {
        let mut v = u.to_owned();
        lower_t_solve(self.la(), v.as_mut());
        let mut w = v.clone();
        lower_t_solve(self.l(), w.as_mut());
        let mut z = kk(w.as_ref());
        lower_solve(self.l(), z.as_mut());
        for j in 0..z.ncols() {
            for i in 0..z.nrows() {
                z[(i, j)] += self.lambda * v[(i, j)];
            }
        }
        lower_solve(self.la(), z.as_mut());
        z
    }

    /// The coefficients `alpha = T^-1 A^-1 beta`.
    fn alpha(&self, beta: &Mat<T>) -> Mat<T> {
        let mut a = beta.clone();
        lower_t_solve(self.la(), a.as_mut());
        lower_t_solve(self.l(), a.as_mut());
        a
    }
}

/// Replaces the lower triangle of the symmetric matrix `a` by its Cholesky factor and zeroes
/// the upper triangle, in place (faer's `llt` would copy the matrix in and the factor out).
fn cholesky_lower<T: Scalar>(mut a: MatMut<'_, T>, par: Par) -> std::result::Result<(), ()> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor;
    let n = a.nrows();
    let mut mem = MemBuffer::new(factor::cholesky_in_place_scratch::<T>(
        n,
        par,
        Default::default(),
    ));
    factor::cholesky_in_place(
        a.rb_mut(),
        Default::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    )
    .map_err(|_| ())?;
    for j in 1..n {
        for i in 0..j {
            a[(i, j)] = T::zero();
        }
    }
    Ok(())
}

/// Solves `l x = b` in place for lower-triangular `l`. A few columns are solved one by one
/// with contiguous, vectorised column sweeps (faer's blocked solver is several times slower
/// for one right-hand side, which is what every CG iteration has); more go to faer.
fn lower_solve<T: Scalar>(l: MatRef<'_, T>, mut b: MatMut<'_, T>) {
    if b.ncols() > SWEEP_MAX_COLUMNS {
        l.solve_lower_triangular_in_place(b);
        return;
    }
    for j in 0..b.ncols() {
        pulp::Arch::new().dispatch(Sweep {
            l,
            x: b.rb_mut().col_mut(j),
            transposed: false,
        });
    }
}

/// Solves `l' x = b` in place for lower-triangular `l` (so `l'` is upper triangular).
fn lower_t_solve<T: Scalar>(l: MatRef<'_, T>, mut b: MatMut<'_, T>) {
    if b.ncols() > SWEEP_MAX_COLUMNS {
        l.transpose().solve_upper_triangular_in_place(b);
        return;
    }
    for j in 0..b.ncols() {
        pulp::Arch::new().dispatch(Sweep {
            l,
            x: b.rb_mut().col_mut(j),
            transposed: true,
        });
    }
}

/// Right-hand sides up to this many columns are solved by [`Sweep`].
const SWEEP_MAX_COLUMNS: usize = 4;

/// One triangular solve with one right-hand side, by columns of the column-major `l`:
/// forward substitution as axpy updates, or back substitution of `l'` as dot products.
struct Sweep<'a, 'b, T: Scalar> {
    l: MatRef<'a, T>,
    x: faer::ColMut<'b, T>,
    transposed: bool,
}

impl<T: Scalar> pulp::WithSimd for Sweep<'_, '_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Sweep {
            l,
            mut x,
            transposed,
        } = self;
        let m = l.nrows();
        // A copy of one column (M values) costs nothing next to the M^2 / 2 of the sweep.
        let mut xs: Vec<T> = (0..m).map(|i| x[i]).collect();
        let col = |j: usize| -> Vec<T> { (0..m).map(|i| l[(i, j)]).collect() };
        for step in 0..m {
            let j = if transposed { m - 1 - step } else { step };
            let column = l.col(j);
            let stored;
            let cj: &[T] = match column.try_as_col_major() {
                Some(c) => c.as_slice(),
                None => {
                    stored = col(j);
                    &stored
                }
            };
            let (head, tail) = xs.split_at_mut(j + 1);
            let below = &cj[j + 1..];
            if transposed {
                head[j] = (head[j] - dot(below, tail)) / cj[j];
            } else {
                head[j] /= cj[j];
                let xj = head[j];
                for (t, &v) in tail.iter_mut().zip(below) {
                    *t -= xj * v;
                }
            }
        }
        for (i, v) in xs.iter().enumerate() {
            x[i] = *v;
        }
    }
}

/// `a . b` with eight partial sums, so that the loop vectorises.
#[inline(always)]
fn dot<T: Scalar>(a: &[T], b: &[T]) -> T {
    let mut acc = [T::zero(); 8];
    let (a8, ar) = a.split_at(a.len() - a.len() % 8);
    let (b8, br) = b.split_at(a8.len());
    for (ca, cb) in a8.chunks_exact(8).zip(b8.chunks_exact(8)) {
        for k in 0..8 {
            acc[k] += ca[k] * cb[k];
        }
    }
    let mut sum = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (&va, &vb) in ar.iter().zip(br) {
        sum += va * vb;
    }
    sum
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
    /// The kernel.
    pub kernel: Kernel,
    /// The centres, one per row.
    pub centres: Mat<T>,
    pre: Preconditioner<T>,
    par: Par,
}

impl<T: Scalar> FixedCentres<T> {
    /// Factorises the preconditioner for `centres` with the parameters' sigma, lambda and
    /// jitter.
    pub fn new(params: &ValidFalkonParams, centres: MatRef<'_, T>) -> Result<Self> {
        let p = &params.0;
        let m = centres.nrows();
        if m == 0 {
            return Err(LearnError::Empty {
                what: "the set of centres",
            });
        }
        check_finite(centres)?;
        let par = if p.threads > 1 {
            Par::rayon(p.threads)
        } else {
            Par::Seq
        };
        let kernel = Kernel::gaussian_sigma(p.sigma)?;
        let pre = Preconditioner::new(p, kernel, centres, par)?;
        Ok(Self {
            kernel,
            centres: centres.to_owned(),
            pre,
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
            return Err(LearnError::KernelShape {
                rows: knm.nrows(),
                cols: knm.ncols(),
                target_rows: y.nrows(),
                target_cols: y.ncols(),
                centres: m,
            });
        }
        let par = self.par;
        let inv_n = T::one() / T::from_f64(n as f64);
        let mut b = Mat::<T>::zeros(m, k);
        matmul(b.as_mut(), Accum::Replace, knm.transpose(), y, inv_n, par);
        let b = self.pre.rhs(b);
        let bhb = |u: MatRef<'_, T>| {
            self.pre.apply(u, |w| {
                let mut kw = Mat::<T>::zeros(n, k);
                matmul(kw.as_mut(), Accum::Replace, knm, w, T::one(), par);
                let mut z = Mat::<T>::zeros(m, k);
                matmul(
                    z.as_mut(),
                    Accum::Replace,
                    knm.transpose(),
                    kw.as_ref(),
                    inv_n,
                    par,
                );
                z
            })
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
        self.pre.alpha(beta)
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
            cache32: Cache32::default(),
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
