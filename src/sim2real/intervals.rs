//! Intervals over the real test cuts for `sim2real` and `ablate` (issue 14): every score is the
//! mean over seeds with its std and a 95 % bootstrap interval that resamples whole test cuts;
//! differences between two regimes are paired by seed and by resampled cut.

use super::curves::Scores;
use crate::dataset::{Task, Windows, TARGET_DIM};
use crate::eval::classify::headline;
use crate::eval::metrics::f1_scores;
use crate::eval::uncertainty::{estimate, Estimate, Run};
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

/// What one test window contributes: the predicted class per task, or the squared prediction
/// error summed over the 12 outputs (real target-std units).
#[derive(Clone, Copy, Debug)]
enum Row {
    Class(usize, usize),
    Squared(f64),
}

fn score_rows(rows: &[Row], n_classes: usize, task: Option<Task>) -> f64 {
    match task {
        Some(task) => {
            let (t, p): (Vec<usize>, Vec<usize>) = rows.iter().filter_map(|r| if let Row::Class(t, p) = r { Some((*t, *p)) } else { None }).unzip();
            headline(task, &f1_scores(&t, &p, n_classes))
        }
        None => (rows.iter().map(|r| if let Row::Squared(s) = r { *s } else { 0.0 }).sum::<f64>() / (rows.len() * TARGET_DIM).max(1) as f64).sqrt(),
    }
}

/// The task a metric names (`cutting`, `material`, `thickness`); `None` for `prediction`.
fn task_of(metric: &str) -> Option<Task> {
    Task::ALL.into_iter().find(|t| t.name() == metric)
}

fn rows_of(test: &TestSet, metric: &str, s: &Scores) -> Option<Vec<Row>> {
    match task_of(metric) {
        Some(_) => {
            let (truth, pred) = (test.truth.get(metric)?, s.test_pred.get(metric)?);
            Some(truth.iter().zip(pred).map(|(&t, &p)| Row::Class(t, p)).collect())
        }
        None => (!s.test_sq.is_empty()).then(|| s.test_sq.iter().map(|&q| Row::Squared(q)).collect()),
    }
}

fn seed_of(metric: &str) -> u64 {
    derive_seed(0, &format!("bootstrap/sim2real/{metric}"))
}

/// `metric` over the runs `scores` (one per seed) on `test`; `None` when a run lacks it.
pub fn metric_estimate(test: &TestSet, metric: &str, scores: &[Scores]) -> Option<Estimate> {
    let runs: Vec<Run<Row>> = scores.iter().map(|s| rows_of(test, metric, s).map(|rows| Run { cut: test.cut.clone(), rows })).collect::<Option<_>>()?;
    let (task, k) = (task_of(metric), task_of(metric).map(|t| t.n_classes()).unwrap_or(0));
    Some(estimate(&runs, seed_of(metric), |rows| score_rows(rows, k, task)))
}

/// `metric` of `a` minus that of `b`, paired by seed (run `i` of each) and by resampled cut.
pub fn paired_estimate(test: &TestSet, metric: &str, a: &[Scores], b: &[Scores]) -> Option<Estimate> {
    let runs: Vec<Run<(Row, Row)>> =
        a.iter().zip(b).map(|(x, y)| Some(Run { cut: test.cut.clone(), rows: rows_of(test, metric, x)?.into_iter().zip(rows_of(test, metric, y)?).collect() })).collect::<Option<_>>()?;
    if runs.is_empty() {
        return None;
    }
    let (task, k) = (task_of(metric), task_of(metric).map(|t| t.n_classes()).unwrap_or(0));
    Some(estimate(&runs, seed_of(metric), |rows| {
        let (p, q): (Vec<Row>, Vec<Row>) = rows.iter().copied().unzip();
        score_rows(&p, k, task) - score_rows(&q, k, task)
    }))
}

/// An estimate as `mean [lo, hi]` with the seed std, for tables.
pub fn cell(e: &Estimate) -> String {
    format!("{:.3} ± {:.3} [{:.3}, {:.3}]", e.mean, e.std, e.ci95.lo, e.ci95.hi)
}

/// A difference as `+mean [lo, hi]`, starred when the interval excludes 0.
pub fn delta_cell(e: &Estimate) -> String {
    format!("{:+.3} [{:+.3}, {:+.3}]{}", e.mean, e.ci95.lo, e.ci95.hi, if e.ci95.excludes_zero() { " *" } else { "" })
}
