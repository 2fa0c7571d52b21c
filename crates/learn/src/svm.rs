//! C-support vector classification, solved by SMO.
//!
//! The solver follows libsvm 3.x (`Solver::Solve`, Chang & Lin): second-order working-set
//! selection (Fan, Chen & Lin 2005, "WSS 3"), the analytic two-variable update with clipping,
//! shrinking with gradient reconstruction, and `rho` from the free support vectors. Written
//! from the algorithm's description; with the same `C`, `gamma` and a tight tolerance it
//! reproduces scikit-learn's `SVC` decision values (see `tests/oracle.rs`).
//!
//! Kernel columns come from a precomputed matrix (small problems, grid search) or from an LRU
//! column cache bounded in memory (`cache_mb`, as libsvm's `cache_size`).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::kernel::{squared_norms, Kernel};
use crate::platt::Platt;
use crate::{check_features, check_training_set, Fit, Predict};
use socialteach_types::params::{positive, ParamError, ParamGuard};

/// libsvm's guard for non-positive curvature.
const TAU: f64 = 1e-12;

/// How the per-sample penalty `C_i = C * w(y_i)` is weighted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ClassWeight {
    /// `w = 1` for both classes.
    Uniform,
    /// scikit-learn's `"balanced"`: `w(c) = n / (2 n_c)`.
    Balanced,
    /// Explicit weights.
    Manual {
        /// Weight of the positive class.
        positive: f64,
        /// Weight of the negative class.
        negative: f64,
    },
}

impl ClassWeight {
    /// `(w_positive, w_negative)` for the labels `y`.
    pub fn weights(&self, y: &[bool]) -> (f64, f64) {
        match *self {
            ClassWeight::Uniform => (1.0, 1.0),
            ClassWeight::Manual { positive, negative } => (positive, negative),
            ClassWeight::Balanced => {
                let n = y.len() as f64;
                let pos = y.iter().filter(|&&b| b).count() as f64;
                (n / (2.0 * pos.max(1.0)), n / (2.0 * (n - pos).max(1.0)))
            }
        }
    }

    /// Per-sample `C_i`.
    pub fn per_sample(&self, c: f64, y: &[bool]) -> Vec<f64> {
        let (wp, wn) = self.weights(y);
        y.iter().map(|&b| c * if b { wp } else { wn }).collect()
    }
}

/// Hyperparameters of a C-SVC. Validate with [`SvmParams::check`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SvmParams {
    /// Penalty.
    pub c: f64,
    /// Kernel.
    pub kernel: Kernel,
    /// Stopping tolerance on the maximal KKT violation (libsvm `eps`, scikit-learn `tol`).
    pub tol: f64,
    /// libsvm's shrinking heuristic.
    pub shrinking: bool,
    /// Class weights.
    pub class_weight: ClassWeight,
    /// Kernel column cache in MiB, used when the full kernel matrix would not fit.
    pub cache_mb: f64,
    /// Platt-scale the decision values with this many internal CV folds (`None`: no
    /// probabilities; `Some(k)` as scikit-learn's `probability=True` with k = 5).
    pub probability_folds: Option<usize>,
}

impl Default for SvmParams {
    /// scikit-learn's `SVC()` defaults except the kernel width, which has no data-free default.
    fn default() -> Self {
        Self {
            c: 1.0,
            kernel: Kernel::Rbf { gamma: 1.0 },
            tol: 1e-3,
            shrinking: true,
            class_weight: ClassWeight::Uniform,
            cache_mb: 200.0,
            probability_folds: None,
        }
    }
}

/// [`SvmParams`] that passed validation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidSvmParams(SvmParams);

impl ParamGuard for SvmParams {
    type Checked = ValidSvmParams;

    fn check(&self) -> std::result::Result<ValidSvmParams, ParamError> {
        positive("C", self.c)?;
        positive("tol", self.tol)?;
        positive("cache_mb", self.cache_mb)?;
        if let Kernel::Rbf { gamma } = self.kernel {
            positive("gamma", gamma)?;
        }
        if let ClassWeight::Manual {
            positive: p,
            negative: n,
        } = self.class_weight
        {
            positive("class_weight.positive", p)?;
            positive("class_weight.negative", n)?;
        }
        if let Some(k) = self.probability_folds {
            if k < 2 {
                return Err(ParamError::new(
                    "probability_folds",
                    k,
                    "needs at least 2 folds",
                ));
            }
        }
        Ok(ValidSvmParams(*self))
    }
}

impl ValidSvmParams {
    /// The parameters.
    pub fn params(&self) -> &SvmParams {
        &self.0
    }
}

/// A trained C-SVC: `f(x) = sum_i dual_coef_i k(sv_i, x) - rho`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SvmModel {
    /// Kernel.
    pub kernel: Kernel,
    /// Support vectors, one per row.
    #[serde(with = "crate::mat_serde")]
    pub support_vectors: Mat<f64>,
    /// `alpha_i * y_i` per support vector.
    pub dual_coef: Vec<f64>,
    /// Offset.
    pub rho: f64,
    /// Indices of the support vectors in the training set.
    pub support: Vec<usize>,
    /// Platt scaling of the decisions, when trained with probabilities.
    pub platt: Option<Platt>,
    /// Solver report.
    pub iterations: usize,
    /// Whether the solver met its tolerance.
    pub converged: bool,
}

impl SvmModel {
    /// Feature length.
    pub fn n_features(&self) -> usize {
        self.support_vectors.ncols()
    }

    /// `P(positive | x)` from the Platt sigmoid; `None` when the model has no calibration.
    pub fn probability(&self, x: MatRef<'_, f64>) -> Result<Option<Vec<f64>>> {
        let Some(platt) = self.platt else {
            return Ok(None);
        };
        Ok(Some(
            self.decision_function(x)?
                .into_iter()
                .map(|d| platt.probability(d))
                .collect(),
        ))
    }
}

impl Predict for SvmModel {
    fn decision_function(&self, x: MatRef<'_, f64>) -> Result<Vec<f64>> {
        check_features(x, self.n_features())?;
        let k = self
            .kernel
            .matrix(x, self.support_vectors.as_ref(), Par::Seq);
        let coef = faer::ColRef::from_slice(&self.dual_coef);
        let mut out = faer::Col::<f64>::zeros(x.nrows());
        matmul(
            out.as_mut(),
            Accum::Replace,
            k.as_ref(),
            coef,
            1.0,
            Par::Seq,
        );
        Ok(out.iter().map(|v| v - self.rho).collect())
    }
}

impl Fit for ValidSvmParams {
    type Model = SvmModel;

    fn fit(&self, x: MatRef<'_, f64>, y: &[bool]) -> Result<SvmModel> {
        check_training_set(x, y)?;
        let p = &self.0;
        let c = p.class_weight.per_sample(p.c, y);
        let n = x.nrows();
        let full_bytes = (n * n * 8) as f64;
        let sol = if full_bytes <= p.cache_mb * 1024.0 * 1024.0 {
            let k = p.kernel.matrix(x, x, Par::Seq);
            let mut cols = Precomputed::from_mat(k.as_ref());
            solve(&mut cols, y, &c, p.tol, p.shrinking, None)
        } else {
            let mut cols = Cached::new(x, p.kernel, p.cache_mb);
            solve(&mut cols, y, &c, p.tol, p.shrinking, None)
        };
        let mut model = sol.into_model(x, y, p.kernel);
        if let Some(folds) = p.probability_folds {
            model.platt = Some(self.platt_from_cv(x, y, folds)?);
        }
        Ok(model)
    }
}

impl ValidSvmParams {
    /// Platt sigmoid fitted on out-of-fold decision values (stratified, unshuffled folds),
    /// as libsvm's `svm_binary_svc_probability` does with its internal cross-validation.
    fn platt_from_cv(&self, x: MatRef<'_, f64>, y: &[bool], folds: usize) -> Result<Platt> {
        let folds = folds
            .min(y.iter().filter(|&&b| b).count())
            .min(y.iter().filter(|&&b| !b).count());
        let mut inner = self.0;
        inner.probability_folds = None;
        let inner = ValidSvmParams(inner);
        let dec = if folds >= 2 {
            let test_fold = crate::cv::stratified_kfold(y, folds, None)?;
            crate::cv::out_of_fold_decisions(&test_fold, |train, test| {
                let yt: Vec<bool> = train.iter().map(|&i| y[i]).collect();
                inner
                    .fit(select_rows(x, train).as_ref(), &yt)?
                    .decision_function(select_rows(x, test).as_ref())
            })?
        } else {
            inner.fit(x, y)?.decision_function(x)?
        };
        Ok(Platt::fit(&dec, y))
    }
}

/// The rows `idx` of `x`.
pub fn select_rows(x: MatRef<'_, f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(idx.len(), x.ncols(), |i, j| x[(idx[i], j)])
}

/// Source of kernel columns for the solver.
pub(crate) trait Columns {
    fn len(&self) -> usize;
    /// `K(i, i)`.
    fn diag(&self, i: usize) -> f64;
    /// Column `i` of the kernel matrix.
    fn col(&mut self, i: usize) -> &[f64];
    /// Columns `i` and `j` together.
    fn pair(&mut self, i: usize, j: usize) -> (&[f64], &[f64]);
}

/// A full kernel matrix, column `i` at `k[i n .. (i + 1) n]` (symmetric, so rows = columns).
#[derive(Debug)]
pub(crate) struct Precomputed {
    k: Vec<f64>,
    n: usize,
}

impl Precomputed {
    pub(crate) fn from_mat(k: MatRef<'_, f64>) -> Self {
        let n = k.nrows();
        let mut v = Vec::with_capacity(n * n);
        for j in 0..n {
            v.extend((0..n).map(|i| k[(i, j)]));
        }
        Self { k: v, n }
    }

    /// From a column-major square buffer.
    pub(crate) fn from_vec(k: Vec<f64>, n: usize) -> Self {
        debug_assert_eq!(k.len(), n * n);
        Self { k, n }
    }
}

impl Columns for Precomputed {
    fn len(&self) -> usize {
        self.n
    }
    fn diag(&self, i: usize) -> f64 {
        self.k[i * self.n + i]
    }
    fn col(&mut self, i: usize) -> &[f64] {
        &self.k[i * self.n..(i + 1) * self.n]
    }
    fn pair(&mut self, i: usize, j: usize) -> (&[f64], &[f64]) {
        (
            &self.k[i * self.n..(i + 1) * self.n],
            &self.k[j * self.n..(j + 1) * self.n],
        )
    }
}

/// Kernel columns computed on demand, least recently used evicted.
#[derive(Debug)]
pub(crate) struct Cached<'a> {
    x: MatRef<'a, f64>,
    sq: Vec<f64>,
    kernel: Kernel,
    diag: Vec<f64>,
    slots: Vec<Vec<f64>>,
    owner: Vec<usize>,
    slot_of: Vec<usize>,
    last_used: Vec<u64>,
    clock: u64,
}

impl<'a> Cached<'a> {
    pub(crate) fn new(x: MatRef<'a, f64>, kernel: Kernel, cache_mb: f64) -> Self {
        let n = x.nrows();
        let per_col = (n * 8).max(1) as f64;
        let n_slots = ((cache_mb * 1024.0 * 1024.0 / per_col) as usize).clamp(2, n.max(2));
        let sq = squared_norms(x);
        let diag = (0..n)
            .map(|i| match kernel {
                Kernel::Linear => sq[i],
                Kernel::Rbf { .. } => 1.0,
            })
            .collect();
        Self {
            x,
            sq,
            kernel,
            diag,
            slots: Vec::with_capacity(n_slots),
            owner: Vec::with_capacity(n_slots),
            slot_of: vec![usize::MAX; n],
            last_used: Vec::with_capacity(n_slots),
            clock: 0,
        }
    }

    fn ensure(&mut self, i: usize, keep: usize) -> usize {
        self.clock += 1;
        if self.slot_of[i] != usize::MAX {
            let s = self.slot_of[i];
            self.last_used[s] = self.clock;
            return s;
        }
        let n = self.x.nrows();
        let s = if self.slots.len() < self.slots.capacity() {
            self.slots.push(vec![0.0; n]);
            self.owner.push(usize::MAX);
            self.last_used.push(0);
            self.slots.len() - 1
        } else {
            let keep_slot = if keep == usize::MAX {
                usize::MAX
            } else {
                self.slot_of[keep]
            };
            let victim = (0..self.slots.len())
                .filter(|&s| s != keep_slot)
                .min_by_key(|&s| self.last_used[s])
                .unwrap_or(0);
            self.slot_of[self.owner[victim]] = usize::MAX;
            victim
        };
        let xi = self.x.subrows(i, 1);
        let out = faer::MatMut::from_column_major_slice_mut(&mut self.slots[s], n, 1);
        self.kernel
            .matrix_into(self.x, xi, &self.sq, &self.sq[i..=i], out, Par::Seq);
        self.owner[s] = i;
        self.slot_of[i] = s;
        self.last_used[s] = self.clock;
        s
    }
}

impl Columns for Cached<'_> {
    fn len(&self) -> usize {
        self.x.nrows()
    }
    fn diag(&self, i: usize) -> f64 {
        self.diag[i]
    }
    fn col(&mut self, i: usize) -> &[f64] {
        let s = self.ensure(i, usize::MAX);
        &self.slots[s]
    }
    fn pair(&mut self, i: usize, j: usize) -> (&[f64], &[f64]) {
        let si = self.ensure(i, usize::MAX);
        let sj = self.ensure(j, i);
        (&self.slots[si], &self.slots[sj])
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bound {
    Lower,
    Upper,
    Free,
}

/// The dual solution of a C-SVC.
#[derive(Clone, Debug)]
pub(crate) struct DualSolution {
    pub alpha: Vec<f64>,
    pub rho: f64,
    pub iterations: usize,
    pub converged: bool,
}

impl DualSolution {
    fn into_model(self, x: MatRef<'_, f64>, y: &[bool], kernel: Kernel) -> SvmModel {
        let support: Vec<usize> = (0..y.len()).filter(|&i| self.alpha[i] > 0.0).collect();
        SvmModel {
            kernel,
            support_vectors: select_rows(x, &support),
            dual_coef: support
                .iter()
                .map(|&i| if y[i] { self.alpha[i] } else { -self.alpha[i] })
                .collect(),
            rho: self.rho,
            support,
            platt: None,
            iterations: self.iterations,
            converged: self.converged,
        }
    }

    /// Decision values for rows given by their kernel against the training set
    /// (`k_test[t][j] = k(x_t, x_j)`, column-major `n_test x n_train`).
    pub(crate) fn decision_from_kernel(&self, y: &[bool], k_test: MatRef<'_, f64>) -> Vec<f64> {
        let mut out = vec![-self.rho; k_test.nrows()];
        for (j, &a) in self.alpha.iter().enumerate() {
            if a > 0.0 {
                let coef = if y[j] { a } else { -a };
                let col = k_test.col(j);
                for (o, kv) in out.iter_mut().zip(col.iter()) {
                    *o += coef * kv;
                }
            }
        }
        out
    }
}

/// Solves `min 1/2 a'Qa - e'a, 0 <= a_i <= C_i, y'a = 0` with `Q_ij = y_i y_j K_ij`.
/// `alpha0` warm-starts from a feasible point (e.g. the solution for a smaller C).
pub(crate) fn solve(
    k: &mut impl Columns,
    y: &[bool],
    c: &[f64],
    eps: f64,
    shrinking: bool,
    alpha0: Option<&[f64]>,
) -> DualSolution {
    let n = k.len();
    let ys: Vec<f64> = y.iter().map(|&b| if b { 1.0 } else { -1.0 }).collect();
    let qd: Vec<f64> = (0..n).map(|i| k.diag(i)).collect();
    let mut alpha: Vec<f64> = match alpha0 {
        Some(a) => a.iter().zip(c).map(|(&a, &ci)| a.clamp(0.0, ci)).collect(),
        None => vec![0.0; n],
    };
    let status_of = |a: f64, ci: f64| {
        if a >= ci {
            Bound::Upper
        } else if a <= 0.0 {
            Bound::Lower
        } else {
            Bound::Free
        }
    };
    let mut status: Vec<Bound> = (0..n).map(|i| status_of(alpha[i], c[i])).collect();
    let mut g = vec![-1.0; n];
    let mut g_bar = vec![0.0; n];
    for i in 0..n {
        if status[i] != Bound::Lower {
            let col = k.col(i);
            let (ai, yi) = (alpha[i], ys[i]);
            for j in 0..n {
                g[j] += ai * yi * ys[j] * col[j];
            }
            if status[i] == Bound::Upper {
                for j in 0..n {
                    g_bar[j] += c[i] * yi * ys[j] * col[j];
                }
            }
        }
    }

    let mut active: Vec<usize> = (0..n).collect();
    let mut unshrink = false;
    let max_iter = 10_000_000usize.max(100 * n);
    let mut iter = 0usize;
    let mut counter = n.min(1000) + 1;
    let mut converged = true;

    let reconstruct = |k: &mut dyn FnMut(usize) -> Vec<f64>,
                       active: &[usize],
                       g: &mut [f64],
                       g_bar: &[f64],
                       alpha: &[f64],
                       status: &[Bound]| {
        if active.len() == n {
            return;
        }
        let mut is_active = vec![false; n];
        for &i in active {
            is_active[i] = true;
        }
        let inactive: Vec<usize> = (0..n).filter(|&i| !is_active[i]).collect();
        for &i in &inactive {
            g[i] = g_bar[i] - 1.0;
        }
        for &j in active {
            if status[j] == Bound::Free {
                let col = k(j);
                for &i in &inactive {
                    g[i] += alpha[j] * ys[i] * ys[j] * col[i];
                }
            }
        }
    };

    loop {
        if iter >= max_iter {
            converged = false;
            break;
        }
        counter -= 1;
        if counter == 0 {
            counter = n.min(1000);
            if shrinking {
                // libsvm's do_shrinking.
                let (mut gmax1, mut gmax2) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
                for &i in &active {
                    if ys[i] > 0.0 {
                        if status[i] != Bound::Upper {
                            gmax1 = gmax1.max(-g[i]);
                        }
                        if status[i] != Bound::Lower {
                            gmax2 = gmax2.max(g[i]);
                        }
                    } else {
                        if status[i] != Bound::Upper {
                            gmax2 = gmax2.max(-g[i]);
                        }
                        if status[i] != Bound::Lower {
                            gmax1 = gmax1.max(g[i]);
                        }
                    }
                }
                if !unshrink && gmax1 + gmax2 <= eps * 10.0 {
                    unshrink = true;
                    reconstruct(
                        &mut |j| k.col(j).to_vec(),
                        &active,
                        &mut g,
                        &g_bar,
                        &alpha,
                        &status,
                    );
                    active = (0..n).collect();
                }
                // Keep i unless libsvm's be_shrunk says it is stuck at its bound.
                let shrunk = |i: usize| match status[i] {
                    Bound::Upper => -g[i] > if ys[i] > 0.0 { gmax1 } else { gmax2 },
                    Bound::Lower => g[i] > if ys[i] > 0.0 { gmax2 } else { gmax1 },
                    Bound::Free => false,
                };
                active.retain(|&i| !shrunk(i));
            }
        }

        let mut pair = select_working_set(k, &active, &ys, &g, &qd, &status, eps);
        if pair.is_none() && active.len() < n {
            reconstruct(
                &mut |j| k.col(j).to_vec(),
                &active,
                &mut g,
                &g_bar,
                &alpha,
                &status,
            );
            active = (0..n).collect();
            pair = select_working_set(k, &active, &ys, &g, &qd, &status, eps);
            counter = 1;
        }
        let Some((i, j)) = pair else {
            break;
        };
        iter += 1;

        let (ci, cj) = (c[i], c[j]);
        let (old_ai, old_aj) = (alpha[i], alpha[j]);
        let (col_i, col_j) = k.pair(i, j);
        let kij = col_i[j];
        let quad = {
            let q = qd[i] + qd[j] - 2.0 * kij;
            if q <= 0.0 {
                TAU
            } else {
                q
            }
        };
        if ys[i] != ys[j] {
            let delta = (-g[i] - g[j]) / quad;
            let diff = alpha[i] - alpha[j];
            alpha[i] += delta;
            alpha[j] += delta;
            if diff > 0.0 {
                if alpha[j] < 0.0 {
                    alpha[j] = 0.0;
                    alpha[i] = diff;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = -diff;
            }
            if diff > ci - cj {
                if alpha[i] > ci {
                    alpha[i] = ci;
                    alpha[j] = ci - diff;
                }
            } else if alpha[j] > cj {
                alpha[j] = cj;
                alpha[i] = cj + diff;
            }
        } else {
            let delta = (g[i] - g[j]) / quad;
            let sum = alpha[i] + alpha[j];
            alpha[i] -= delta;
            alpha[j] += delta;
            if sum > ci {
                if alpha[i] > ci {
                    alpha[i] = ci;
                    alpha[j] = sum - ci;
                }
            } else if alpha[j] < 0.0 {
                alpha[j] = 0.0;
                alpha[i] = sum;
            }
            if sum > cj {
                if alpha[j] > cj {
                    alpha[j] = cj;
                    alpha[i] = sum - cj;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = sum;
            }
        }
        let dai = (alpha[i] - old_ai) * ys[i];
        let daj = (alpha[j] - old_aj) * ys[j];
        for &t in &active {
            g[t] += ys[t] * (col_i[t] * dai + col_j[t] * daj);
        }
        let (ui, uj) = (status[i] == Bound::Upper, status[j] == Bound::Upper);
        status[i] = status_of(alpha[i], ci);
        status[j] = status_of(alpha[j], cj);
        if ui != (status[i] == Bound::Upper) {
            let s = if ui { -ci } else { ci } * ys[i];
            for t in 0..n {
                g_bar[t] += s * ys[t] * col_i[t];
            }
        }
        if uj != (status[j] == Bound::Upper) {
            let s = if uj { -cj } else { cj } * ys[j];
            for t in 0..n {
                g_bar[t] += s * ys[t] * col_j[t];
            }
        }
    }
    if active.len() < n {
        reconstruct(
            &mut |j| k.col(j).to_vec(),
            &active,
            &mut g,
            &g_bar,
            &alpha,
            &status,
        );
    }

    // rho: mean of y_i G_i over free variables, else the middle of the feasible interval.
    let (mut ub, mut lb, mut sum_free, mut nr_free) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
    for i in 0..n {
        let yg = ys[i] * g[i];
        match status[i] {
            Bound::Upper => {
                if ys[i] < 0.0 {
                    ub = ub.min(yg);
                } else {
                    lb = lb.max(yg);
                }
            }
            Bound::Lower => {
                if ys[i] > 0.0 {
                    ub = ub.min(yg);
                } else {
                    lb = lb.max(yg);
                }
            }
            Bound::Free => {
                nr_free += 1;
                sum_free += yg;
            }
        }
    }
    let rho = if nr_free > 0 {
        sum_free / nr_free as f64
    } else {
        (ub + lb) / 2.0
    };
    DualSolution {
        alpha,
        rho,
        iterations: iter,
        converged,
    }
}

/// libsvm's WSS 3: `i` maximises the violation, `j` the second-order decrease.
fn select_working_set(
    k: &mut impl Columns,
    active: &[usize],
    ys: &[f64],
    g: &[f64],
    qd: &[f64],
    status: &[Bound],
    eps: f64,
) -> Option<(usize, usize)> {
    let mut gmax = f64::NEG_INFINITY;
    let mut gmax_idx = None;
    for &t in active {
        if ys[t] > 0.0 {
            if status[t] != Bound::Upper && -g[t] >= gmax {
                gmax = -g[t];
                gmax_idx = Some(t);
            }
        } else if status[t] != Bound::Lower && g[t] >= gmax {
            gmax = g[t];
            gmax_idx = Some(t);
        }
    }
    let i = gmax_idx?;
    let col_i = k.col(i);
    let mut gmax2 = f64::NEG_INFINITY;
    let mut gmin_idx = None;
    let mut obj_diff_min = f64::INFINITY;
    for &j in active {
        let grad_diff = if ys[j] > 0.0 {
            if status[j] == Bound::Lower {
                continue;
            }
            gmax2 = gmax2.max(g[j]);
            gmax + g[j]
        } else {
            if status[j] == Bound::Upper {
                continue;
            }
            gmax2 = gmax2.max(-g[j]);
            gmax - g[j]
        };
        if grad_diff > 0.0 {
            let q = qd[i] + qd[j] - 2.0 * col_i[j];
            let quad = if q > 0.0 { q } else { TAU };
            let obj_diff = -(grad_diff * grad_diff) / quad;
            if obj_diff <= obj_diff_min {
                gmin_idx = Some(j);
                obj_diff_min = obj_diff;
            }
        }
    }
    if gmax + gmax2 < eps {
        return None;
    }
    gmin_idx.map(|j| (i, j))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LearnError;

    fn two_blobs() -> (Mat<f64>, Vec<bool>) {
        // Deterministic, overlapping blobs around (-1, -1) and (1, 1).
        let n = 60;
        let x = Mat::from_fn(n, 2, |i, j| {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            let t = (i as f64 * 0.61803 + j as f64 * 0.41421).fract() * 2.4 - 1.2;
            s + t
        });
        let y = (0..n).map(|i| i % 2 == 0).collect();
        (x, y)
    }

    #[test]
    fn separates_and_satisfies_kkt() {
        let (x, y) = two_blobs();
        let p = SvmParams {
            c: 2.0,
            kernel: Kernel::rbf_gamma(0.5).unwrap(),
            tol: 1e-8,
            ..Default::default()
        }
        .check()
        .unwrap();
        let m = p.fit(x.as_ref(), &y).unwrap();
        assert!(m.converged);
        // Equality constraint: sum alpha_i y_i = 0.
        let s: f64 = m.dual_coef.iter().sum();
        assert!(s.abs() < 1e-9, "{s}");
        // Box constraints.
        assert!(m.dual_coef.iter().all(|a| a.abs() <= 2.0 + 1e-12));
        // KKT: margin SVs (0 < alpha < C) sit on y f(x) = 1.
        let f = m.decision_function(x.as_ref()).unwrap();
        for (k, &i) in m.support.iter().enumerate() {
            let a = m.dual_coef[k].abs();
            let yf = if y[i] { f[i] } else { -f[i] };
            if a > 1e-6 && a < 2.0 - 1e-6 {
                assert!((yf - 1.0).abs() < 1e-6, "sample {i}: y f = {yf}");
            }
        }
        let acc = f.iter().zip(&y).filter(|(d, &l)| (**d > 0.0) == l).count();
        assert!(acc as f64 / y.len() as f64 > 0.8);
    }

    #[test]
    fn cache_and_shrinking_do_not_change_the_solution() {
        let (x, y) = two_blobs();
        let base = SvmParams {
            c: 1.0,
            kernel: Kernel::rbf_gamma(0.7).unwrap(),
            tol: 1e-9,
            ..Default::default()
        };
        let full = base.check().unwrap().fit(x.as_ref(), &y).unwrap();
        let tiny_cache = SvmParams {
            cache_mb: 0.001,
            ..base
        };
        let cached = tiny_cache.check().unwrap().fit(x.as_ref(), &y).unwrap();
        let no_shrink = SvmParams {
            shrinking: false,
            ..base
        };
        let plain = no_shrink.check().unwrap().fit(x.as_ref(), &y).unwrap();
        let (a, b, c) = (
            full.decision_function(x.as_ref()).unwrap(),
            cached.decision_function(x.as_ref()).unwrap(),
            plain.decision_function(x.as_ref()).unwrap(),
        );
        for i in 0..a.len() {
            assert!((a[i] - b[i]).abs() < 1e-6 && (a[i] - c[i]).abs() < 1e-6);
        }
    }

    #[test]
    fn warm_start_reaches_the_same_optimum() {
        let (x, y) = two_blobs();
        let kern = Kernel::rbf_gamma(0.5).unwrap();
        let k = kern.matrix(x.as_ref(), x.as_ref(), Par::Seq);
        let c1 = vec![0.5; y.len()];
        let c2 = vec![3.0; y.len()];
        let s1 = solve(
            &mut Precomputed::from_mat(k.as_ref()),
            &y,
            &c1,
            1e-9,
            true,
            None,
        );
        let cold = solve(
            &mut Precomputed::from_mat(k.as_ref()),
            &y,
            &c2,
            1e-9,
            true,
            None,
        );
        let warm = solve(
            &mut Precomputed::from_mat(k.as_ref()),
            &y,
            &c2,
            1e-9,
            true,
            Some(&s1.alpha),
        );
        let dc = cold.decision_from_kernel(&y, k.as_ref());
        let dw = warm.decision_from_kernel(&y, k.as_ref());
        for i in 0..dc.len() {
            assert!((dc[i] - dw[i]).abs() < 1e-6);
        }
        println!(
            "iterations: cold {}, warm {}",
            cold.iterations, warm.iterations
        );
        assert!(warm.converged && cold.converged);
    }

    #[test]
    fn class_weights() {
        let y = [true, false, false, false];
        assert_eq!(ClassWeight::Balanced.weights(&y), (2.0, 4.0 / 6.0));
        assert_eq!(
            ClassWeight::Manual {
                positive: 3.0,
                negative: 1.0
            }
            .per_sample(2.0, &y),
            vec![6.0, 2.0, 2.0, 2.0]
        );
    }

    #[test]
    fn bad_inputs_are_named() {
        let (x, y) = two_blobs();
        let p = SvmParams::default().check().unwrap();
        assert!(matches!(
            p.fit(x.as_ref(), &vec![true; y.len()]),
            Err(LearnError::OneClass { .. })
        ));
        assert!(matches!(
            p.fit(x.as_ref(), &y[..3]),
            Err(LearnError::Sizes { .. })
        ));
        let mut bad = x.clone();
        bad[(4, 1)] = f64::NAN;
        assert_eq!(
            p.fit(bad.as_ref(), &y).unwrap_err().to_string(),
            "sample 4, feature 1 is NaN: features must be finite"
        );
        assert!(SvmParams {
            c: -1.0,
            ..Default::default()
        }
        .check()
        .is_err());
        let m = p.fit(x.as_ref(), &y).unwrap();
        let wrong = Mat::<f64>::zeros(2, 5);
        assert!(m
            .decision_function(wrong.as_ref())
            .unwrap_err()
            .to_string()
            .contains("expects 2 features"));
    }
}
