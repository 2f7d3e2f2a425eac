//! Uncertainty over whole cuts (issue 14): the percentile bootstrap that resamples cuts, not
//! windows or rows (rows of one cut are not independent), and grouped k-fold over cuts,
//! stratified by specimen, for model selection.

use crate::seed::rng;
use rand::seq::SliceRandom;
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Bootstrap replicates used by default.
pub const BOOTSTRAP_REPLICATES: usize = 1000;

/// A two-sided interval `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Default for Interval {
    /// Not measured: NaN bounds.
    fn default() -> Self {
        Interval { lo: f64::NAN, hi: f64::NAN }
    }
}

impl Interval {
    /// Whether `x` lies inside (bounds included).
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// Whether the interval excludes zero: a difference it bounds is significant at its level.
    pub fn excludes_zero(&self) -> bool {
        self.lo > 0.0 || self.hi < 0.0
    }
}

/// The `statistic` of `n_groups` groups (cuts) resampled with replacement `replicates` times:
/// `statistic` gets the chosen group indices (with repeats) and returns the value on them.
/// Deterministic for a `seed`.
pub fn bootstrap_groups(n_groups: usize, replicates: usize, seed: u64, statistic: impl Fn(&[usize]) -> f64) -> Vec<f64> {
    let mut r = rng(seed, "bootstrap");
    let mut pick = vec![0usize; n_groups];
    (0..replicates)
        .map(|_| {
            for p in pick.iter_mut() {
                *p = r.random_range(0..n_groups.max(1));
            }
            statistic(&pick)
        })
        .collect()
}

/// The central `level` percentile interval of `values` (NaN values ignored; NaN bounds when
/// none is finite), by linear interpolation between order statistics.
pub fn percentile_interval(values: &[f64], level: f64) -> Interval {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Interval { lo: f64::NAN, hi: f64::NAN };
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (v.len() - 1) as f64;
        let (i, frac) = (pos.floor() as usize, pos - pos.floor());
        if i + 1 < v.len() {
            v[i] + frac * (v[i + 1] - v[i])
        } else {
            v[i]
        }
    };
    let tail = (1.0 - level) / 2.0;
    Interval { lo: q(tail), hi: q(1.0 - tail) }
}

/// The 95 % percentile-bootstrap interval of `statistic` over `n_groups` cuts.
pub fn ci95(n_groups: usize, seed: u64, statistic: impl Fn(&[usize]) -> f64) -> Interval {
    percentile_interval(&bootstrap_groups(n_groups, BOOTSTRAP_REPLICATES, seed, statistic), 0.95)
}

/// Grouped k-fold over cuts, stratified by specimen: each specimen's cuts are shuffled (seeded)
/// and dealt to the folds in turn, so every cut is in exactly one fold and each fold holds a
/// near-equal share of every specimen. `cuts` are `(cut id, specimen)`; returns the cut ids of
/// each fold (validation fold `k` trains on the others).
pub fn grouped_folds(cuts: &[(usize, u32)], k: usize, seed: u64) -> Vec<Vec<usize>> {
    let k = k.max(1);
    let mut by_specimen: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for &(c, s) in cuts {
        by_specimen.entry(s).or_default().push(c);
    }
    let mut folds = vec![Vec::new(); k];
    let mut r = rng(seed, "grouped-folds");
    let mut next = 0;
    for ids in by_specimen.values_mut() {
        ids.sort_unstable();
        ids.dedup();
        ids.shuffle(&mut r);
        // Start each specimen where the previous one stopped, so fold sizes stay balanced.
        for &c in ids.iter() {
            folds[next % k].push(c);
            next += 1;
        }
    }
    for f in &mut folds {
        f.sort_unstable();
    }
    folds
}

/// The rows one run (a fold's or a seed's model) scored, each tagged with the cut it comes from.
#[derive(Clone, Debug, Default)]
pub struct Run<T> {
    /// Source cut of every row.
    pub cut: Vec<usize>,
    /// What was measured on every row (a label pair, squared errors, …).
    pub rows: Vec<T>,
}

/// A score over several runs: its mean and spread over the runs, and a 95 % bootstrap interval
/// over the scored cuts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Mean of the runs' scores.
    pub mean: f64,
    /// Sample std of the runs' scores (0 for one run).
    pub std: f64,
    /// 95 % percentile-bootstrap interval of the mean: whole cuts resampled with replacement,
    /// every run scored on the resampled cuts it holds, the scores averaged.
    pub ci95: Interval,
    /// Runs averaged.
    pub runs: usize,
    /// Distinct cuts scored (over all runs).
    pub cuts: usize,
}

/// The mean and sample std of `v` (std 0 for fewer than two values; NaN mean when empty).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let std = if v.len() < 2 { 0.0 } else { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() };
    (mean, std)
}

/// [`Estimate`] of `metric` over `runs`. Runs may score the same cuts (models of several
/// seeds or folds on one test set) or different ones (each fold's validation cuts): a bootstrap
/// replicate draws as many cuts as the runs hold in all, with replacement, and scores every run
/// on the drawn cuts it holds (a cut drawn twice counts twice); runs that hold none are left out
/// of that replicate. Deterministic for a `seed`.
pub fn estimate<T: Clone>(runs: &[Run<T>], seed: u64, metric: impl Fn(&[T]) -> f64) -> Estimate {
    let scores: Vec<f64> = runs.iter().map(|r| metric(&r.rows)).collect();
    let (mean, std) = mean_std(&scores);
    let mut cuts: Vec<usize> = runs.iter().flat_map(|r| r.cut.iter().copied()).collect();
    cuts.sort_unstable();
    cuts.dedup();
    // rows_of[run][position of the cut in `cuts`] = that run's rows of the cut
    let rows_of: Vec<Vec<Vec<usize>>> = runs
        .iter()
        .map(|r| {
            let mut by = vec![Vec::new(); cuts.len()];
            for (i, c) in r.cut.iter().enumerate() {
                by[cuts.binary_search(c).expect("collected above")].push(i);
            }
            by
        })
        .collect();
    let replicates = bootstrap_groups(cuts.len(), BOOTSTRAP_REPLICATES, seed, |pick| {
        let mut total = 0.0;
        let mut used = 0usize;
        for (run, by) in runs.iter().zip(&rows_of) {
            let rows: Vec<T> = pick.iter().flat_map(|&c| by[c].iter().map(|&i| run.rows[i].clone())).collect();
            if !rows.is_empty() {
                total += metric(&rows);
                used += 1;
            }
        }
        if used == 0 {
            f64::NAN
        } else {
            total / used as f64
        }
    });
    Estimate { mean, std, ci95: percentile_interval(&replicates, 0.95), runs: runs.len(), cuts: cuts.len() }
}

/// [`Estimate`] of `metric(a) − metric(b)`: run `i` of `a` paired with run `i` of `b` (the same
/// cuts, row by row), both scored on the same resampled cuts.
pub fn paired_estimate<T: Clone>(a: &[Run<T>], b: &[Run<T>], seed: u64, metric: impl Fn(&[T]) -> f64) -> Estimate {
    let runs: Vec<Run<(T, T)>> = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            debug_assert_eq!(x.cut, y.cut, "paired runs score the same rows");
            Run { cut: x.cut.clone(), rows: x.rows.iter().cloned().zip(y.rows.iter().cloned()).collect() }
        })
        .collect();
    estimate(&runs, seed, |rows| {
        let (p, q): (Vec<T>, Vec<T>) = rows.iter().cloned().unzip();
        metric(&p) - metric(&q)
    })
}
