//! Distances between distributions for the sim-to-real gap: the 1-Wasserstein distance of two
//! empirical 1-D samples, and the ROC AUC of a score separating two classes.

/// 1-Wasserstein distance `∫ |F_a(x) − F_b(x)| dx` between the empirical distributions of `a`
/// and `b` (exact; NaNs are ignored). `None` when either sample is empty.
///
/// ```
/// use cutbench::eval::distance::wasserstein1;
/// // Shifting a sample by 2 moves it by exactly 2.
/// assert!((wasserstein1(&[0.0, 1.0, 5.0], &[2.0, 3.0, 7.0]).unwrap() - 2.0).abs() < 1e-12);
/// ```
pub fn wasserstein1(a: &[f64], b: &[f64]) -> Option<f64> {
    let mut a: Vec<f64> = a.iter().copied().filter(|v| !v.is_nan()).collect();
    let mut b: Vec<f64> = b.iter().copied().filter(|v| !v.is_nan()).collect();
    if a.is_empty() || b.is_empty() {
        return None;
    }
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j) = (0usize, 0usize);
    let mut x = a[0].min(b[0]);
    let mut total = 0.0;
    while i < a.len() || j < b.len() {
        let next = match (a.get(i), b.get(j)) {
            (Some(&u), Some(&v)) => u.min(v),
            (Some(&u), None) => u,
            (None, Some(&v)) => v,
            (None, None) => break,
        };
        total += (i as f64 / na - j as f64 / nb).abs() * (next - x);
        x = next;
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
    }
    Some(total)
}

/// ROC AUC of `scores` for `positive` labels: the probability that a random positive scores
/// higher than a random negative (ties count one half). `None` without both classes.
///
/// ```
/// use cutbench::eval::distance::auc;
/// assert_eq!(auc(&[0.1, 0.4, 0.35, 0.8], &[false, false, true, true]), Some(0.75));
/// ```
pub fn auc(scores: &[f64], positive: &[bool]) -> Option<f64> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&x, &y| scores[x].total_cmp(&scores[y]));
    let n_pos = positive.iter().filter(|&&p| p).count();
    let n_neg = positive.len() - n_pos;
    if n_pos == 0 || n_neg == 0 {
        return None;
    }
    // Mann–Whitney U with average ranks for ties.
    let mut rank_sum = 0.0;
    let mut k = 0;
    while k < idx.len() {
        let mut e = k;
        while e + 1 < idx.len() && scores[idx[e + 1]] == scores[idx[k]] {
            e += 1;
        }
        let avg = (k + e) as f64 / 2.0 + 1.0;
        for &i in &idx[k..=e] {
            if positive[i] {
                rank_sum += avg;
            }
        }
        k = e + 1;
    }
    let u = rank_sum - (n_pos * (n_pos + 1)) as f64 / 2.0;
    Some(u / (n_pos * n_neg) as f64)
}
