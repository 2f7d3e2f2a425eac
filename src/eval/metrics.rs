//! Classification and regression metrics, with the averaging always named.
//!
//! * binary F1 — F1 of the positive class (cutting = 1), as scikit-learn's
//!   `f1_score(average="binary")`;
//! * macro F1 — unweighted mean of per-class F1 over the classes present in the true or
//!   predicted labels (`average="macro"`);
//! * weighted F1 — per-class F1 weighted by true-class support (`average="weighted"`);
//! * accuracy.
//!
//! A class with no true and no predicted samples is left out of the averages; a class whose
//! precision or recall is undefined (0/0) scores F1 = 0, as scikit-learn does with
//! `zero_division=0`.

use serde::{Deserialize, Serialize};

/// F1 scores of one prediction, under every averaging.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct F1Scores {
    /// F1 of class 1 (only meaningful for binary tasks).
    pub binary: f64,
    /// Unweighted mean over classes.
    pub macro_avg: f64,
    /// Support-weighted mean over classes.
    pub weighted: f64,
    /// Fraction correct.
    pub accuracy: f64,
    /// Per-class F1, indexed by class (classes absent from both labels get `None`).
    pub per_class: Vec<Option<f64>>,
}

/// Computes all F1 variants for labels in `0..n_classes`.
///
/// ```
/// use cutbench::eval::metrics::f1_scores;
/// // tp = 2, fp = 1, fn = 1 for class 1 → precision 2/3, recall 2/3, F1 2/3.
/// let s = f1_scores(&[1, 1, 1, 0, 0], &[1, 1, 0, 1, 0], 2);
/// assert!((s.binary - 2.0 / 3.0).abs() < 1e-12);
/// ```
pub fn f1_scores(truth: &[usize], pred: &[usize], n_classes: usize) -> F1Scores {
    assert_eq!(truth.len(), pred.len(), "truth and prediction lengths differ");
    let k = n_classes.max(truth.iter().chain(pred).map(|&c| c + 1).max().unwrap_or(0));
    let mut tp = vec![0usize; k];
    let mut fp = vec![0usize; k];
    let mut fn_ = vec![0usize; k];
    let mut correct = 0;
    for (&t, &p) in truth.iter().zip(pred) {
        if t == p {
            tp[t] += 1;
            correct += 1;
        } else {
            fp[p] += 1;
            fn_[t] += 1;
        }
    }
    let f1 = |c: usize| -> f64 {
        let denom = 2 * tp[c] + fp[c] + fn_[c];
        if denom == 0 {
            0.0
        } else {
            2.0 * tp[c] as f64 / denom as f64
        }
    };
    let per_class: Vec<Option<f64>> = (0..k).map(|c| if tp[c] + fp[c] + fn_[c] == 0 { None } else { Some(f1(c)) }).collect();
    let present: Vec<f64> = per_class.iter().flatten().copied().collect();
    let macro_avg = if present.is_empty() { 0.0 } else { present.iter().sum::<f64>() / present.len() as f64 };
    let n = truth.len();
    let weighted = if n == 0 { 0.0 } else { (0..k).map(|c| f1(c) * (tp[c] + fn_[c]) as f64).sum::<f64>() / n as f64 };
    F1Scores { binary: if k > 1 { f1(1) } else { 0.0 }, macro_avg, weighted, accuracy: if n == 0 { 0.0 } else { correct as f64 / n as f64 }, per_class }
}

/// [`f1_scores`] of `(truth, prediction)` pairs.
pub fn f1_of_pairs(rows: &[(usize, usize)], n_classes: usize) -> F1Scores {
    let (t, p): (Vec<usize>, Vec<usize>) = rows.iter().copied().unzip();
    f1_scores(&t, &p, n_classes)
}

/// RMSE from per-row sums of squared errors, each over `width` outputs.
pub fn rmse_of_row_sums(sums: impl Iterator<Item = f64>, rows: usize, width: usize) -> f64 {
    (sums.sum::<f64>() / (rows * width).max(1) as f64).sqrt()
}

/// Root mean squared error over all entries.
///
/// ```
/// use cutbench::eval::metrics::rmse;
/// assert!((rmse(&[1.0, 2.0], &[1.0, 4.0]) - 2f64.sqrt()).abs() < 1e-12);
/// ```
pub fn rmse(pred: &[f64], truth: &[f64]) -> f64 {
    mse(pred, truth).sqrt()
}

/// Mean squared error over all entries.
pub fn mse(pred: &[f64], truth: &[f64]) -> f64 {
    assert_eq!(pred.len(), truth.len(), "prediction and truth lengths differ");
    if pred.is_empty() {
        return 0.0;
    }
    pred.iter().zip(truth).map(|(p, t)| (p - t) * (p - t)).sum::<f64>() / pred.len() as f64
}

/// RMSE restricted to columns `cols` of row-major `n × dim` matrices.
pub fn rmse_columns(pred: &[f64], truth: &[f64], dim: usize, cols: std::ops::Range<usize>) -> f64 {
    let (p, t): (Vec<f64>, Vec<f64>) = pred.chunks_exact(dim).zip(truth.chunks_exact(dim)).flat_map(|(p, t)| cols.clone().map(move |c| (p[c], t[c]))).unzip();
    rmse(&p, &t)
}

/// The median of `v` (the mean of the two middle values for an even count); NaN when empty.
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Pearson correlation of the first `min(a.len(), b.len())` values; NaN for fewer than two or
/// when either series is constant.
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return f64::NAN;
    }
    let (ma, mb) = (a[..n].iter().sum::<f64>() / n as f64, b[..n].iter().sum::<f64>() / n as f64);
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        ab += (a[i] - ma) * (b[i] - mb);
        aa += (a[i] - ma).powi(2);
        bb += (b[i] - mb).powi(2);
    }
    if aa > 0.0 && bb > 0.0 {
        ab / (aa * bb).sqrt()
    } else {
        f64::NAN
    }
}
