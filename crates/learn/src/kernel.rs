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

use crate::error::Result;
use crate::Scalar;

/// A kernel function.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Kernel {
    /// `k(x, y) = x . y`
    Linear,
    /// `k(x, y) = exp(-gamma |x - y|^2)`
    Rbf {
        /// The width `gamma`.
        gamma: f64,
    },
}

impl Kernel {
    /// RBF kernel in scikit-learn's parametrisation.
    pub fn rbf_gamma(gamma: f64) -> Result<Self> {
        crate::check_positive("gamma", gamma)?;
        Ok(Kernel::Rbf { gamma })
    }

    /// Gaussian kernel in FALKON's parametrisation (`gamma = 1 / (2 sigma^2)`).
    pub fn gaussian_sigma(sigma: f64) -> Result<Self> {
        crate::check_positive("sigma", sigma)?;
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
        // Few features: squared distances directly (one pass, and no |a|^2 + |b|^2 - 2ab
        // cancellation); otherwise through a matrix product.
        let direct = matches!(self, Kernel::Rbf { .. }) && a.ncols() <= 8;
        if !direct {
            matmul(
                out.rb_mut(),
                Accum::Replace,
                a,
                b.transpose(),
                T::one(),
                par,
            );
        }
        if let Kernel::Rbf { gamma } = self {
            let a_cols: Vec<Vec<f64>> = if direct {
                (0..a.ncols())
                    .map(|k| (0..a.nrows()).map(|i| a[(i, k)].to_f64()).collect())
                    .collect()
            } else {
                Vec::new()
            };
            let rbf = |block: faer::MatMut<'_, T>, col0: usize| {
                // One run-time-dispatched operation so every loop of the block is compiled
                // for the CPU (a closure passed to `dispatch` is not reliably inlined there).
                pulp::Arch::new().dispatch(RbfBlock {
                    block,
                    col0,
                    gamma: *gamma,
                    a_cols: direct.then_some(a_cols.as_slice()),
                    a_sq,
                    b,
                    b_sq,
                });
            };
            let threads = par.degree().max(1);
            let cols = out.ncols();
            if threads == 1 || out.nrows() * cols < 1 << 16 {
                rbf(out, 0);
            } else {
                // Split the columns between threads.
                let per = cols.div_ceil(threads);
                std::thread::scope(|s| {
                    let mut rest = out;
                    let mut col0 = 0;
                    while rest.ncols() > per {
                        let (head, tail) = rest.split_at_col_mut(per);
                        let rbf = &rbf;
                        s.spawn(move || rbf(head, col0));
                        col0 += per;
                        rest = tail;
                    }
                    rbf(rest, col0);
                });
            }
        }
    }
}

/// The RBF values of one block of columns of a kernel matrix: from the squared distances
/// computed directly (`a_cols`, the columns of `a`) or from the dot products already in
/// `block`.
struct RbfBlock<'a, 'b, T: Scalar> {
    block: faer::MatMut<'b, T>,
    col0: usize,
    gamma: f64,
    a_cols: Option<&'a [Vec<f64>]>,
    a_sq: &'a [T],
    b: MatRef<'a, T>,
    b_sq: &'a [T],
}

impl<T: Scalar> pulp::WithSimd for RbfBlock<'_, '_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let RbfBlock {
            mut block,
            col0,
            gamma,
            a_cols,
            a_sq,
            b,
            b_sq,
        } = self;
        let g = T::from_f64(gamma);
        let mut arg = vec![0.0f64; block.nrows()];
        for j in 0..block.ncols() {
            let mut col = block.rb_mut().col_mut(j);
            match a_cols {
                Some(a_cols) => {
                    arg.fill(0.0);
                    for (k, ak) in a_cols.iter().enumerate() {
                        let bk = b[(col0 + j, k)].to_f64();
                        for (acc, &v) in arg.iter_mut().zip(ak) {
                            *acc += (v - bk) * (v - bk);
                        }
                    }
                    for acc in arg.iter_mut() {
                        *acc *= -gamma;
                    }
                }
                None => {
                    let bj = b_sq[col0 + j];
                    match col.rb_mut().try_as_col_major_mut() {
                        Some(c) => {
                            for ((a, &dot), &asq) in
                                arg.iter_mut().zip(c.as_slice_mut().iter()).zip(a_sq)
                            {
                                *a = -(g * (asq + bj - (dot + dot)).max(T::zero())).to_f64();
                            }
                        }
                        None => {
                            for (i, a) in arg.iter_mut().enumerate() {
                                let dot = col[i];
                                *a = -(g * (a_sq[i] + bj - (dot + dot)).max(T::zero())).to_f64();
                            }
                        }
                    }
                }
            }
            exp_kernel(&mut arg);
            match col.rb_mut().try_as_col_major_mut() {
                Some(c) => {
                    for (o, a) in c.as_slice_mut().iter_mut().zip(&arg) {
                        *o = T::from_f64(*a);
                    }
                }
                None => {
                    for (i, a) in arg.iter().enumerate() {
                        col[i] = T::from_f64(*a);
                    }
                }
            }
        }
    }
}

/// `exp` of every value, for arguments `<= 0` (kernel values), in a form the compiler
/// vectorises: Cody-Waite reduction `x = n ln2 + r`, `|r| <= ln2 / 2`, a degree-12 Taylor
/// polynomial (truncation below 2e-16 relative), and `2^n` built from the exponent bits.
/// Within 2 ulp of `f64::exp`; arguments below -708 give 0 (the true value is < 4e-308).
/// Written by hand because libm's scalar `exp` was the largest cost of kernel matrices.
pub fn exp_in_place(v: &mut [f64]) {
    // Compiled for the best instruction set the CPU has (AVX2 + FMA when present), checked at
    // run time by pulp; the baseline build would be SSE2 only.
    pulp::Arch::new().dispatch(
        #[inline(always)]
        || exp_kernel(v),
    );
}

#[inline(always)]
fn exp_kernel(v: &mut [f64]) {
    if has_fma() {
        exp_poly::<true>(v)
    } else {
        exp_poly::<false>(v)
    }
}

/// Whether the CPU fuses multiply-add (then the polynomial's steps are single instructions).
#[inline(always)]
fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(target_arch = "aarch64")]
    {
        true
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    {
        false
    }
}

#[inline(always)]
fn exp_poly<const FMA: bool>(v: &mut [f64]) {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 * 2^52: adding it rounds to an integer kept in the low mantissa bits.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    // 1/12!, 1/11!, ..., 1/2!, 1, 1: Horner's coefficients from the highest degree.
    const C: [f64; 13] = [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    #[inline(always)]
    fn fmadd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
        if FMA {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }
    for x in v.iter_mut() {
        let xc = x.clamp(-708.0, 0.0);
        let t = xc * LOG2E + MAGIC;
        let n = t - MAGIC;
        let r = (xc - n * LN2_HI) - n * LN2_LO;
        let mut p = C[0];
        for &c in &C[1..] {
            p = fmadd::<FMA>(p, r, c);
        }
        // t = MAGIC + n exactly, so n is the difference of the bit patterns; only u64 add and
        // shift (no 64-bit arithmetic shift, which SSE2 lacks) so the loop vectorises.
        let bits = t.to_bits().wrapping_sub(MAGIC.to_bits()).wrapping_add(1023);
        let scale = f64::from_bits(bits << 52);
        let e = p * scale;
        *x = if *x < -708.0 { 0.0 } else { e };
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

/// scikit-learn's `gamma="scale"`: `1 / (n_features * X.var())`, the variance over every entry
/// of `x` (one sample per row); 1 when `x` has no spread.
pub fn gamma_scale(x: MatRef<'_, f64>) -> f64 {
    let n = (x.nrows() * x.ncols()) as f64;
    let entries = || (0..x.ncols()).flat_map(move |j| (0..x.nrows()).map(move |i| x[(i, j)]));
    let mean = entries().sum::<f64>() / n;
    let var = entries().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    if var > 0.0 {
        1.0 / (x.ncols() as f64 * var)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn gamma_scale_is_scikit_learns() {
        // X = [[1, 2], [3, 5], [0, 4]]: mean 2.5, X.var() = 17.5 / 6, so
        // 1 / (X.shape[1] * X.var()) = 6 / 35 (numpy: 0.17142857142857143).
        let x = faer::mat![[1.0, 2.0], [3.0, 5.0], [0.0, 4.0]];
        assert!((super::gamma_scale(x.as_ref()) - 6.0 / 35.0).abs() < 1e-15);
        assert_eq!(
            super::gamma_scale(faer::Mat::<f64>::ones(3, 2).as_ref()),
            1.0
        );
    }

    use super::*;

    #[test]
    fn exp_matches_std() {
        let mut worst: f64 = 0.0;
        let xs: Vec<f64> = (0..200_001)
            .map(|i| -(i as f64) * 0.0037)
            .chain([0.0, -1e-300, -707.9, -708.5, -1e9])
            .collect();
        let mut v = xs.clone();
        exp_in_place(&mut v);
        for (x, e) in xs.iter().zip(&v) {
            let want = x.exp();
            if want > 1e-300 {
                worst = worst.max(((e - want) / want).abs());
            } else {
                assert!(*e < 1e-300);
            }
        }
        assert!(worst < 5e-16, "relative error {worst:e}");
    }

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
