//! Grid search over `C` x `gamma` for the RBF C-SVC, scored by accuracy on cross-validation
//! folds (above [`crate::svm`] and [`crate::cv`]).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use faer::{Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::check_training_set;
use crate::cv::MeanStd;
use crate::error::{LearnError, Result};
use crate::kernel::squared_distances;
use crate::svm::{solve, ClassWeight, Precomputed};
use socialteach_types::params::ParamError;

/// Grid search over `C` x `gamma` for the RBF C-SVC, scored by accuracy on each fold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSearch {
    /// C values.
    pub cs: Vec<f64>,
    /// Gamma values.
    pub gammas: Vec<f64>,
    /// Test fold of every sample (from [`crate::cv::stratified_kfold`] or your own grouping).
    pub test_fold: Vec<usize>,
    /// The SVM's stopping tolerance.
    pub tol: f64,
    /// The SVM's class weights.
    pub class_weight: ClassWeight,
    /// Worker threads (1 = sequential).
    pub threads: usize,
}

/// One grid point's scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    /// C.
    pub c: f64,
    /// Gamma.
    pub gamma: f64,
    /// Accuracy on each test fold.
    pub fold_accuracy: Vec<f64>,
    /// Their mean.
    pub mean_accuracy: f64,
    /// Their population standard deviation.
    pub std_accuracy: f64,
}

/// Every grid point's scores and the best one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridReport {
    /// In scikit-learn's `ParameterGrid` order: `C` outer, `gamma` inner.
    pub points: Vec<GridPoint>,
    /// The best point (highest mean accuracy, first on ties, as scikit-learn).
    pub best_index: usize,
}

impl GridReport {
    /// The best point.
    pub fn best(&self) -> &GridPoint {
        &self.points[self.best_index]
    }
}

impl GridSearch {
    /// Runs the search. Speed comes from sharing work that scikit-learn repeats per fit:
    /// pairwise distances once, one kernel matrix per (gamma, fold), and the C values of a
    /// (gamma, fold) solved in increasing order, each warm-started from the previous solution.
    /// Ties go to the first grid point, as `GridSearchCV`'s `best_index_`.
    pub fn run(&self, x: MatRef<'_, f64>, y: &[bool]) -> Result<GridReport> {
        check_training_set(x, y)?;
        if self.test_fold.len() != y.len() {
            return Err(LearnError::Sizes {
                left: "samples",
                left_len: y.len(),
                right: "fold labels",
                right_len: self.test_fold.len(),
            });
        }
        for (name, v) in self
            .cs
            .iter()
            .map(|&c| ("C", c))
            .chain(self.gammas.iter().map(|&g| ("gamma", g)))
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(LearnError::Param(ParamError::new(
                    name,
                    v,
                    "grid values must be finite and > 0",
                )));
            }
        }
        if self.cs.is_empty() || self.gammas.is_empty() {
            return Err(LearnError::Empty { what: "the grid" });
        }
        let n_folds = self.test_fold.iter().max().map_or(0, |m| m + 1);
        let dist = squared_distances(x, Par::Seq);
        // C values in increasing order for warm starts, remembered by grid position.
        let mut c_order: Vec<usize> = (0..self.cs.len()).collect();
        c_order.sort_by(|&a, &b| self.cs[a].total_cmp(&self.cs[b]));

        let tasks: Vec<(usize, usize)> = (0..self.gammas.len())
            .flat_map(|g| (0..n_folds).map(move |f| (g, f)))
            .collect();
        // accuracy[g][f][c]
        let results = Mutex::new(vec![
            vec![vec![0.0; self.cs.len()]; n_folds];
            self.gammas.len()
        ]);
        let next = AtomicUsize::new(0);
        let worker = || loop {
            let t = next.fetch_add(1, Ordering::Relaxed);
            let Some(&(g, f)) = tasks.get(t) else { break };
            let acc = self.fold_accuracies(&dist, y, self.gammas[g], f, &c_order);
            if let Ok(mut r) = results.lock() {
                r[g][f] = acc;
            }
        };
        std::thread::scope(|s| {
            for _ in 1..self.threads.max(1) {
                s.spawn(worker);
            }
            worker();
        });
        let acc = results.into_inner().map_err(|_| LearnError::Worker {
            what: "grid-search",
        })?;

        let mut points = Vec::with_capacity(self.cs.len() * self.gammas.len());
        for (ci, &c) in self.cs.iter().enumerate() {
            for (gi, &gamma) in self.gammas.iter().enumerate() {
                let fold_accuracy: Vec<f64> = (0..n_folds).map(|f| acc[gi][f][ci]).collect();
                let ms = MeanStd::of(&fold_accuracy);
                points.push(GridPoint {
                    c,
                    gamma,
                    fold_accuracy,
                    mean_accuracy: ms.mean,
                    std_accuracy: ms.std,
                });
            }
        }
        let mut best_index = 0;
        for (i, p) in points.iter().enumerate() {
            if p.mean_accuracy > points[best_index].mean_accuracy {
                best_index = i;
            }
        }
        Ok(GridReport { points, best_index })
    }

    /// Accuracy on fold `f` for every C (indexed by grid position).
    fn fold_accuracies(
        &self,
        dist: &Mat<f64>,
        y: &[bool],
        gamma: f64,
        f: usize,
        c_order: &[usize],
    ) -> Vec<f64> {
        let (train, test): (Vec<usize>, Vec<usize>) =
            (0..y.len()).partition(|&i| self.test_fold[i] != f);
        let yt: Vec<bool> = train.iter().map(|&i| y[i]).collect();
        let ys: Vec<bool> = test.iter().map(|&i| y[i]).collect();
        let nt = train.len();
        let mut k_train = Vec::with_capacity(nt * nt);
        for &j in &train {
            k_train.extend(train.iter().map(|&i| (-gamma * dist[(i, j)]).exp()));
        }
        let k_test = Mat::from_fn(test.len(), nt, |a, b| {
            (-gamma * dist[(test[a], train[b])]).exp()
        });
        let mut cols = Precomputed::from_vec(k_train, nt);
        let mut out = vec![0.0; self.cs.len()];
        let mut warm: Option<Vec<f64>> = None;
        for &ci in c_order {
            let c = self.class_weight.per_sample(self.cs[ci], &yt);
            let sol = solve(&mut cols, &yt, &c, self.tol, true, warm.as_deref());
            let dec = sol.decision_from_kernel(&yt, k_test.as_ref());
            let correct = dec
                .iter()
                .zip(&ys)
                .filter(|(d, &l)| (**d > 0.0) == l)
                .count();
            out[ci] = correct as f64 / ys.len().max(1) as f64;
            warm = Some(sol.alpha);
        }
        out
    }
}

/// `n` values evenly spaced over `[lo, hi]` (numpy's `linspace`).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => {
            let step = (hi - lo) / (n - 1) as f64;
            (0..n)
                .map(|i| if i == n - 1 { hi } else { lo + step * i as f64 })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_matches_numpy() {
        assert_eq!(linspace(3.0, 10.0, 3), vec![3.0, 6.5, 10.0]);
        assert_eq!(linspace(1.0, 2.0, 1), vec![1.0]);
    }
}
