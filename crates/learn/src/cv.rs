//! Cross-validation splits, out-of-fold decisions and binary metrics. Below every model:
//! the SVM's own calibration uses these folds, and [`crate::grid`] searches over them.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use socialteach_types::params::ParamError;

/// Stratified k-fold: the test fold of every sample.
///
/// Unshuffled (`seed = None`) it assigns folds exactly as scikit-learn's `StratifiedKFold`
/// (>= 0.22): classes in order of first appearance, the sorted labels dealt round-robin to
/// count each fold's share of each class, then each class's samples, in order, filled into
/// folds 0, 1, ... With a seed, each class's fold list is shuffled (our own generator, so
/// not numpy's permutation).
pub fn stratified_kfold(y: &[bool], k: usize, seed: Option<u64>) -> Result<Vec<usize>> {
    if k < 2 {
        return Err(LearnError::Param(ParamError::new(
            "folds",
            k,
            "needs at least 2 folds",
        )));
    }
    // Class codes by first appearance.
    let first = y.first().copied().unwrap_or(false);
    let code = |b: bool| usize::from(b != first);
    let counts = [
        y.iter().filter(|&&b| code(b) == 0).count(),
        y.iter().filter(|&&b| code(b) == 1).count(),
    ];
    if counts.iter().any(|&c| c > 0 && c < k) || y.len() < k {
        return Err(LearnError::TooFewPerClass {
            folds: k,
            first: counts[0],
            second: counts[1],
        });
    }
    // Sorted codes: counts[0] zeros then counts[1] ones; fold i gets every k-th from i.
    let n = y.len();
    let mut allocation = vec![[0usize; 2]; k];
    for (pos, _) in (0..n).enumerate() {
        let c = usize::from(pos >= counts[0]);
        allocation[pos % k][c] += 1;
    }
    let mut rng = seed.map(rand::rngs::SmallRng::seed_from_u64);
    let mut test_fold = vec![0usize; n];
    for class in 0..2 {
        let mut folds: Vec<usize> = allocation
            .iter()
            .enumerate()
            .flat_map(|(f, a)| std::iter::repeat_n(f, a[class]))
            .collect();
        if let Some(rng) = rng.as_mut() {
            folds.shuffle(rng);
        }
        let members = (0..n).filter(|&i| code(y[i]) == class);
        for (i, f) in members.zip(folds) {
            test_fold[i] = f;
        }
    }
    Ok(test_fold)
}

/// Out-of-fold decision values: for each fold `f`, `fit_decide(train, test)` trains on the
/// samples outside `f` and returns decisions for the samples of `f`.
pub fn out_of_fold_decisions(
    test_fold: &[usize],
    mut fit_decide: impl FnMut(&[usize], &[usize]) -> Result<Vec<f64>>,
) -> Result<Vec<f64>> {
    let n_folds = test_fold.iter().max().map_or(0, |m| m + 1);
    let mut dec = vec![0.0; test_fold.len()];
    for f in 0..n_folds {
        let (train, test): (Vec<usize>, Vec<usize>) =
            (0..test_fold.len()).partition(|&i| test_fold[i] != f);
        let d = fit_decide(&train, &test)?;
        if d.len() != test.len() {
            return Err(LearnError::FoldDecisions {
                fold: f,
                decisions: d.len(),
                samples: test.len(),
            });
        }
        for (k, &i) in test.iter().enumerate() {
            dec[i] = d[k];
        }
    }
    Ok(dec)
}

/// Per-fold metrics of out-of-fold decisions (`decision > 0` = positive).
pub fn fold_metrics(y: &[bool], test_fold: &[usize], decisions: &[f64]) -> Vec<BinaryMetrics> {
    let n_folds = test_fold.iter().max().map_or(0, |m| m + 1);
    (0..n_folds)
        .map(|f| {
            let idx: Vec<usize> = (0..y.len()).filter(|&i| test_fold[i] == f).collect();
            let truth: Vec<bool> = idx.iter().map(|&i| y[i]).collect();
            let pred: Vec<bool> = idx.iter().map(|&i| decisions[i] > 0.0).collect();
            BinaryMetrics::new(&truth, &pred)
        })
        .collect()
}

/// Leave-groups-out trials: in each of `trials`, `n_test_groups` distinct groups (e.g.
/// participants) are drawn without replacement for testing, the rest train. The paper's
/// hand-selection protocol is 24 participants, 5 test, 5 trials.
pub fn leave_groups_out(
    groups: &[u32],
    n_test_groups: usize,
    trials: usize,
    seed: u64,
) -> Result<Vec<(Vec<usize>, Vec<usize>)>> {
    let mut unique: Vec<u32> = groups.to_vec();
    unique.sort_unstable();
    unique.dedup();
    if n_test_groups == 0 || n_test_groups >= unique.len() {
        return Err(LearnError::Groups {
            held_out: n_test_groups,
            groups: unique.len(),
        });
    }
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    Ok((0..trials)
        .map(|_| {
            let mut g = unique.clone();
            g.shuffle(&mut rng);
            let test: std::collections::HashSet<u32> = g[..n_test_groups].iter().copied().collect();
            (0..groups.len()).partition(|&i| !test.contains(&groups[i]))
        })
        .collect())
}

/// Accuracy, precision, recall and F1 of the positive class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinaryMetrics {
    /// Share of right decisions.
    pub accuracy: f64,
    /// Share of positive decisions that are right.
    pub precision: f64,
    /// Share of positives found.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
}

impl BinaryMetrics {
    /// Precision, recall and F1 are 0 when undefined (scikit-learn's `zero_division=0`).
    pub fn new(truth: &[bool], pred: &[bool]) -> Self {
        let (mut tp, mut fp, mut fneg, mut tn) = (0.0, 0.0, 0.0, 0.0);
        for (&t, &p) in truth.iter().zip(pred) {
            match (t, p) {
                (true, true) => tp += 1.0,
                (false, true) => fp += 1.0,
                (true, false) => fneg += 1.0,
                (false, false) => tn += 1.0,
            }
        }
        let div = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        let precision = div(tp, tp + fp);
        let recall = div(tp, tp + fneg);
        BinaryMetrics {
            accuracy: div(tp + tn, tp + tn + fp + fneg),
            precision,
            recall,
            f1: div(2.0 * precision * recall, precision + recall),
        }
    }
}

/// Mean and population standard deviation (numpy's default, as scikit-learn's `cv_results_`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

impl MeanStd {
    /// Of `values`.
    pub fn of(values: &[f64]) -> Self {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        MeanStd {
            mean,
            std: var.sqrt(),
        }
    }
}

/// Mean and std of each metric over folds or trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Accuracy.
    pub accuracy: MeanStd,
    /// Precision.
    pub precision: MeanStd,
    /// Recall.
    pub recall: MeanStd,
    /// F1.
    pub f1: MeanStd,
}

impl MetricsSummary {
    /// Over `per_split`.
    pub fn of(per_split: &[BinaryMetrics]) -> Self {
        let pick = |f: fn(&BinaryMetrics) -> f64| {
            MeanStd::of(&per_split.iter().map(f).collect::<Vec<_>>())
        };
        MetricsSummary {
            accuracy: pick(|m| m.accuracy),
            precision: pick(|m| m.precision),
            recall: pick(|m| m.recall),
            f1: pick(|m| m.f1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stratified_folds_balance_classes() {
        let y: Vec<bool> = (0..23).map(|i| i % 3 == 0).collect();
        let f = stratified_kfold(&y, 5, None).unwrap();
        for fold in 0..5 {
            let pos = (0..23).filter(|&i| f[i] == fold && y[i]).count();
            let neg = (0..23).filter(|&i| f[i] == fold && !y[i]).count();
            assert!(
                (1..=2).contains(&pos) && (3..=4).contains(&neg),
                "{fold}: {pos} {neg}"
            );
        }
        assert!(stratified_kfold(&y, 1, None).is_err());
        assert!(stratified_kfold(&y[..6], 5, None).is_err());
        let shuffled = stratified_kfold(&y, 5, Some(3)).unwrap();
        let mut a = f.clone();
        let mut b = shuffled.clone();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
    }

    #[test]
    fn leave_groups_out_holds_out_whole_groups() {
        let groups: Vec<u32> = (0..240).map(|i| i / 10).collect();
        let trials = leave_groups_out(&groups, 5, 5, 1).unwrap();
        assert_eq!(trials.len(), 5);
        for (train, test) in &trials {
            assert_eq!(test.len(), 50);
            assert_eq!(train.len() + test.len(), 240);
            let tg: std::collections::HashSet<u32> = test.iter().map(|&i| groups[i]).collect();
            assert_eq!(tg.len(), 5);
            assert!(train.iter().all(|i| !tg.contains(&groups[*i])));
        }
        assert!(leave_groups_out(&groups, 24, 1, 0).is_err());
    }

    #[test]
    fn metrics_known_values() {
        let t = [true, true, false, false, true];
        let p = [true, false, true, false, true];
        let m = BinaryMetrics::new(&t, &p);
        assert!((m.accuracy - 0.6).abs() < 1e-12);
        assert!((m.precision - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.recall - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.f1 - 2.0 / 3.0).abs() < 1e-12);
        let none = BinaryMetrics::new(&[false, false], &[false, false]);
        assert_eq!((none.precision, none.recall, none.f1), (0.0, 0.0, 0.0));
        let s = MeanStd::of(&[1.0, 0.0]);
        assert_eq!((s.mean, s.std), (0.5, 0.5));
    }
}
