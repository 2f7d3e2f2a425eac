//! Intervals over the real test cuts for `sim2real` and `ablate` (issue 14): every score is the
//! mean over seeds with its std and a 95 % bootstrap interval that resamples whole test cuts;
//! differences between two regimes are paired by seed and by resampled cut.

use super::curves::Scores;
use crate::dataset::{Task, Windows, TARGET_DIM};
use crate::eval::classify::headline;
use crate::eval::metrics::{f1_of_pairs, rmse_of_row_sums};
use crate::eval::uncertainty::{estimate, paired_estimate, Estimate, Run};
use crate::seed::derive_seed;
use std::collections::BTreeMap;

/// The real test windows' source cuts and true labels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TestSet {
    /// Source cut of every test window.
    pub cut: Vec<usize>,
    /// True class of every test window, per task name.
    pub truth: BTreeMap<String, Vec<usize>>,
}

impl TestSet {
    /// The cuts and labels of `w`.
    pub fn of(w: &Windows) -> TestSet {
        TestSet { cut: w.cut.clone(), truth: Task::ALL.iter().map(|&t| (t.name().to_string(), w.labels(t))).collect() }
    }
}

/// The task a metric names (`cutting`, `material`, `thickness`); `None` for `prediction`.
fn task_of(metric: &str) -> Option<Task> {
    Task::ALL.into_iter().find(|t| t.name() == metric)
}

fn seed_of(metric: &str) -> u64 {
    derive_seed(0, &format!("bootstrap/sim2real/{metric}"))
}

/// `(truth, predicted class)` of every test window, one run per seed; `None` when a run lacks
/// the task.
fn class_runs(test: &TestSet, task: Task, scores: &[Scores]) -> Option<Vec<Run<(usize, usize)>>> {
    let truth = test.truth.get(task.name())?;
    scores.iter().map(|s| s.test_pred.get(task.name()).map(|p| Run { cut: test.cut.clone(), rows: truth.iter().copied().zip(p.iter().copied()).collect() })).collect()
}

/// The squared prediction error of every test window, one run per seed; `None` when a run
/// has no prediction output.
fn squared_runs(test: &TestSet, scores: &[Scores]) -> Option<Vec<Run<f64>>> {
    scores.iter().map(|s| (!s.test_sq.is_empty()).then(|| Run { cut: test.cut.clone(), rows: s.test_sq.clone() })).collect()
}

fn rmse(rows: &[f64]) -> f64 {
    rmse_of_row_sums(rows.iter().copied(), rows.len(), TARGET_DIM)
}

/// `metric` over the runs `scores` (one per seed) on `test`; `None` when a run lacks it.
pub fn metric_estimate(test: &TestSet, metric: &str, scores: &[Scores]) -> Option<Estimate> {
    match task_of(metric) {
        Some(task) => Some(estimate(&class_runs(test, task, scores)?, seed_of(metric), |r| headline(task, &f1_of_pairs(r, task.n_classes())))),
        None => Some(estimate(&squared_runs(test, scores)?, seed_of(metric), rmse)),
    }
}

/// `metric` of `a` minus that of `b`, paired by seed (run `i` of each) and by resampled cut.
pub fn paired_metric_estimate(test: &TestSet, metric: &str, a: &[Scores], b: &[Scores]) -> Option<Estimate> {
    let n = a.len().min(b.len());
    if n == 0 {
        return None;
    }
    let (a, b) = (&a[..n], &b[..n]);
    match task_of(metric) {
        Some(task) => Some(paired_estimate(&class_runs(test, task, a)?, &class_runs(test, task, b)?, seed_of(metric), |r| headline(task, &f1_of_pairs(r, task.n_classes())))),
        None => Some(paired_estimate(&squared_runs(test, a)?, &squared_runs(test, b)?, seed_of(metric), rmse)),
    }
}

/// An estimate as `mean ± std [lo, hi]`, for tables.
pub fn cell(e: &Estimate) -> String {
    format!("{:.3} ± {:.3} [{:.3}, {:.3}]", e.mean, e.std, e.ci95.lo, e.ci95.hi)
}

/// A difference as `+mean [lo, hi]`, starred when the interval excludes 0.
pub fn delta_cell(e: &Estimate) -> String {
    format!("{:+.3} [{:+.3}, {:+.3}]{}", e.mean, e.ci95.lo, e.ci95.hi, if e.ci95.excludes_zero() { " *" } else { "" })
}
