//! F1 and RMSE against hand-computed values. Each expected value was also checked with
//! scikit-learn 1.x: `f1_score(y, p, average=...)`, `accuracy_score(y, p)`.

use cutbench::eval::metrics::{f1_scores, mse, pearson, rmse, rmse_columns, rmse_of_row_sums};

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-12, "{a} vs {b}");
}

#[test]
fn multiclass_f1_by_hand() {
    // class 0: tp 1, fp 1, fn 1 → 0.5; class 1: tp 2, fp 1 → 0.8; class 2: tp 1, fn 1 → 2/3.
    let s = f1_scores(&[0, 0, 1, 1, 2, 2], &[0, 1, 1, 1, 2, 0], 3);
    close(s.macro_avg, (0.5 + 0.8 + 2.0 / 3.0) / 3.0);
    close(s.weighted, (0.5 + 0.8 + 2.0 / 3.0) / 3.0);
    close(s.accuracy, 4.0 / 6.0);
    assert_eq!(s.per_class, vec![Some(0.5), Some(0.8), Some(2.0 / 3.0)]);
}

#[test]
fn weighted_differs_from_macro_with_unequal_support() {
    // class 0 (support 3): tp 2, fn 1 → 0.8; class 1 (support 1): tp 1, fp 1 → 2/3.
    let s = f1_scores(&[0, 0, 0, 1], &[0, 0, 1, 1], 2);
    close(s.binary, 2.0 / 3.0);
    close(s.macro_avg, (0.8 + 2.0 / 3.0) / 2.0);
    close(s.weighted, (3.0 * 0.8 + 2.0 / 3.0) / 4.0);
    close(s.accuracy, 0.75);
}

#[test]
fn absent_classes_are_left_out_and_undefined_scores_are_zero() {
    // Class 1 never occurs; class 2 is predicted once but never true → F1 0 (zero_division=0).
    let s = f1_scores(&[0, 0], &[0, 2], 3);
    assert_eq!(s.per_class[1], None);
    close(s.per_class[0].unwrap(), 2.0 / 3.0);
    close(s.per_class[2].unwrap(), 0.0);
    close(s.macro_avg, (2.0 / 3.0) / 2.0);
    close(s.weighted, 2.0 / 3.0);
    // No positives at all: binary F1 is 0, not NaN.
    let none = f1_scores(&[0, 0, 0], &[0, 0, 0], 2);
    close(none.binary, 0.0);
    close(none.accuracy, 1.0);
}

#[test]
fn rmse_by_hand() {
    close(rmse(&[1.0, 2.0, 3.0], &[1.0, 2.0, 5.0]), (4.0f64 / 3.0).sqrt());
    close(mse(&[1.0, 2.0, 3.0], &[1.0, 2.0, 5.0]), 4.0 / 3.0);
    // Columns 1..3 of two rows of width 3: errors (0, 2) and (1, 0).
    close(rmse_columns(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], &[9.0, 1.0, 4.0, 9.0, 3.0, 5.0], 3, 1..3), (5.0f64 / 4.0).sqrt());
    // From per-row sums of squared errors: rows (0, 2, 0) and (1, 0, 0) sum to 4 and 1 over 6 entries.
    close(rmse_of_row_sums([4.0, 1.0].into_iter(), 2, 3), (5.0f64 / 6.0).sqrt());
    close(rmse_of_row_sums(std::iter::empty(), 0, 3), 0.0);
}

#[test]
fn the_cut_bootstrap_interval_covers_the_mean_at_about_its_level_and_is_seeded() {
    use cutbench::eval::uncertainty::{bootstrap_groups, ci95, percentile_interval};
    use rand_distr::{Distribution, Normal};
    // 400 datasets of 30 cuts from N(2, 1): the 95 % interval of the mean covers 2 in about 95 %.
    let mut r = cutbench::seed::rng(7, "coverage");
    let normal = Normal::new(2.0, 1.0).unwrap();
    let mut covered = 0;
    for trial in 0..400 {
        let x: Vec<f64> = (0..30).map(|_| normal.sample(&mut r)).collect();
        let mean = |pick: &[usize]| pick.iter().map(|&i| x[i]).sum::<f64>() / pick.len() as f64;
        let iv = percentile_interval(&bootstrap_groups(x.len(), 400, trial, mean), 0.95);
        assert!(iv.lo < iv.hi);
        covered += iv.contains(2.0) as usize;
    }
    let rate = covered as f64 / 400.0;
    assert!((0.90..=0.985).contains(&rate), "coverage {rate}");
    // Same seed, same interval; another seed, another; a constant statistic, a point.
    let x: Vec<f64> = (0..20).map(|i| (i as f64).sin()).collect();
    let mean = |pick: &[usize]| pick.iter().map(|&i| x[i]).sum::<f64>() / pick.len() as f64;
    assert_eq!(ci95(20, 3, mean), ci95(20, 3, mean));
    assert_ne!(ci95(20, 3, mean), ci95(20, 4, mean));
    let c = ci95(20, 3, |_| 0.5);
    assert_eq!((c.lo, c.hi), (0.5, 0.5));
    assert!(c.excludes_zero() && !ci95(20, 3, |_| 0.0).excludes_zero());
    // Percentiles by interpolation: 0..=100 gives 2.5 and 97.5.
    let v: Vec<f64> = (0..=100).map(f64::from).collect();
    let iv = percentile_interval(&v, 0.95);
    assert!((iv.lo - 2.5).abs() < 1e-12 && (iv.hi - 97.5).abs() < 1e-12, "{iv:?}");
}

#[test]
fn grouped_folds_put_every_cut_in_one_fold_and_spread_each_specimen() {
    use cutbench::eval::uncertainty::grouped_folds;
    // 5 specimens with 3, 7, 13, 15 and 4 cuts.
    let mut cuts = Vec::new();
    let mut id = 0;
    for (s, n) in [(1u32, 3usize), (2, 7), (3, 13), (4, 15), (5, 4)] {
        for _ in 0..n {
            cuts.push((id, s));
            id += 1;
        }
    }
    let folds = grouped_folds(&cuts, 5, 11);
    assert_eq!(folds.len(), 5);
    let mut all: Vec<usize> = folds.iter().flatten().copied().collect();
    all.sort_unstable();
    assert_eq!(all, (0..id).collect::<Vec<_>>(), "every cut in exactly one fold");
    let sizes: Vec<usize> = folds.iter().map(Vec::len).collect();
    assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1, "{sizes:?}");
    for s in 1..=5u32 {
        let per: Vec<usize> = folds.iter().map(|f| f.iter().filter(|c| cuts[**c].1 == s).count()).collect();
        assert!(per.iter().max().unwrap() - per.iter().min().unwrap() <= 1, "specimen {s}: {per:?}");
    }
    assert_eq!(grouped_folds(&cuts, 5, 11), folds, "seeded");
    assert_ne!(grouped_folds(&cuts, 5, 12), folds);
}

#[test]
fn a_paired_f1_difference_is_significant_only_when_one_detector_is_better_on_most_cuts() {
    use cutbench::sim2real::detect::score::paired_f1_delta;
    // 20 cuts of 10 rows, half in contact; `good` errs on one row per cut, `bad` on three.
    let truth: Vec<Vec<bool>> = (0..20).map(|_| (0..10).map(|r| r < 5).collect()).collect();
    let flip = |n: usize| -> Vec<Vec<bool>> { truth.iter().map(|t| t.iter().enumerate().map(|(r, &v)| if r < n { !v } else { v }).collect()).collect() };
    let (good, bad) = (flip(1), flip(3));
    let pairs = |p: &[Vec<bool>]| -> Vec<(Vec<bool>, Vec<bool>)> { truth.iter().cloned().zip(p.iter().cloned()).collect() };
    let (g, b) = (pairs(&good), pairs(&bad));
    fn view(v: &[(Vec<bool>, Vec<bool>)]) -> Vec<(&[bool], &[bool])> {
        v.iter().map(|(t, p)| (t.as_slice(), p.as_slice())).collect()
    }
    let d = paired_f1_delta(&view(&g), &view(&b));
    assert!(d.delta > 0.0 && d.ci95.excludes_zero(), "{d:?}");
    let same = paired_f1_delta(&view(&g), &view(&g));
    assert_eq!(same.delta, 0.0);
    assert!(!same.ci95.excludes_zero());
}

#[test]
fn pca_finds_the_known_directions_their_variances_and_a_fixed_sign() {
    use cutbench::eval::pca::Pca;
    // 3-D points: variance 9 along (3, 4, 0)/5, variance 1 along z, none along (4, −3, 0)/5; mean (1, 2, 3).
    let mut x = Vec::new();
    // s = ±3 and t = ±1 in patterns of period 2 and 4: zero mean, uncorrelated over 48 rows.
    for i in 0..48 {
        let (s, t) = (if i % 2 == 0 { 3.0 } else { -3.0 }, if (i / 2) % 2 == 0 { 1.0 } else { -1.0 });
        x.extend([1.0 + 0.6 * s, 2.0 + 0.8 * s, 3.0 + t]);
    }
    let p = Pca::fit(&x, 3, 2).unwrap();
    let n = 48.0;
    let mean = |k: usize| x.iter().skip(k).step_by(3).sum::<f64>() / n;
    for k in 0..3 {
        assert!((p.mean[k] - mean(k)).abs() < 1e-12);
    }
    assert_eq!(p.components.len(), 2);
    // Unit components, first along (0.6, 0.8, 0) with its largest entry positive, second along z.
    let c0 = &p.components[0];
    assert!((c0[0] - 0.6).abs() < 1e-9 && (c0[1] - 0.8).abs() < 1e-9 && c0[2].abs() < 1e-6, "{c0:?}");
    assert!(p.components[1][2] > 0.999, "{:?}", p.components[1]);
    // Explained variances: the sample variances (n − 1) of the data along those directions.
    let proj = p.transform(&x);
    let var = |k: usize| {
        let m = proj.iter().map(|r| r[k]).sum::<f64>() / n;
        proj.iter().map(|r| (r[k] - m).powi(2)).sum::<f64>() / (n - 1.0)
    };
    assert!((p.explained_variance[0] - var(0)).abs() < 1e-9 && (p.explained_variance[1] - var(1)).abs() < 1e-9, "{:?}", p.explained_variance);
    assert!((p.explained_variance[0] - 9.0 * n / (n - 1.0)).abs() < 1e-9 && (p.explained_variance[1] - n / (n - 1.0)).abs() < 1e-9);
    // The projection of the mean is the origin; of the mean + the first direction, (1, 0).
    let t = p.transform(&[1.6, 2.8, 3.0, 1.0, 2.0, 3.0]);
    assert!((t[0][0] - 1.0).abs() < 1e-9 && t[0][1].abs() < 1e-6 && t[1][0].abs() < 1e-12, "{t:?}");
    // Entries of equal size: the first decides the sign.
    let d: Vec<f64> = (0..8)
        .flat_map(|i| {
            let v = i as f64 - 3.5;
            [v, -v]
        })
        .collect();
    let c = &Pca::fit(&d, 2, 1).unwrap().components[0];
    assert!(c[0] > 0.0 && c[1] < 0.0 && (c[0].abs() - c[1].abs()).abs() < 1e-15, "{c:?}");
    // k above dim is clamped; empty input gives none.
    assert_eq!(Pca::fit(&x, 3, 5).unwrap().components.len(), 3);
    assert!(Pca::fit(&[], 3, 2).is_none());
    assert!(Pca::fit(&[1.0, 2.0], 3, 2).is_none());
}

#[test]
fn an_estimate_over_runs_averages_them_and_its_cut_interval_covers_at_about_its_level() {
    use cutbench::eval::uncertainty::{estimate, mean_std, Run};
    use rand_distr::{Distribution, Normal};
    let mean = |rows: &[f64]| rows.iter().sum::<f64>() / rows.len() as f64;
    // Three runs on the same 25 cuts of 4 rows each, every cut's rows sharing one N(1, 1)
    // offset (rows of a cut are not independent) plus a run-specific shift: the interval of
    // the run mean covers the truth (1 + mean shift = 1) at about 95 %, whatever the shifts.
    let mut r = cutbench::seed::rng(5, "estimate-coverage");
    let normal = Normal::new(1.0, 1.0).unwrap();
    let mut covered = 0;
    for trial in 0..200 {
        let offsets: Vec<f64> = (0..25).map(|_| normal.sample(&mut r)).collect();
        let runs: Vec<Run<f64>> = [-0.1, 0.0, 0.1]
            .iter()
            .map(|&shift| Run { cut: (0..100).map(|i| 10 + i / 4).collect(), rows: (0..100).map(|i| offsets[i / 4] + shift + 0.01 * (i % 4) as f64 - 0.015).collect() })
            .collect();
        let e = estimate(&runs, trial, mean);
        assert_eq!((e.runs, e.cuts), (3, 25));
        assert!((e.std - 0.1).abs() < 1e-9, "std over the runs: {}", e.std);
        covered += e.ci95.contains(1.0) as usize;
    }
    let rate = covered as f64 / 200.0;
    assert!((0.88..=0.99).contains(&rate), "coverage {rate}");
    // Runs on disjoint cuts (each fold's validation cuts): the mean is the mean of the runs'
    // scores; a replicate scores each run only on its own drawn cuts (with 20 cuts each, every
    // replicate draws some of both, and each run's score is constant on any draw of its cuts).
    let a = Run { cut: (0..20).collect(), rows: vec![0.0; 20] };
    let b = Run { cut: (20..40).collect(), rows: vec![1.0; 20] };
    let e = estimate(&[a.clone(), b], 1, mean);
    assert_eq!((e.mean, e.cuts), (0.5, 40));
    assert_eq!((e.ci95.lo, e.ci95.hi), (0.5, 0.5));
    // A replicate that draws none of a run's cuts leaves it out instead of scoring it on nothing.
    let tiny = Run { cut: vec![99], rows: vec![1.0] };
    let e = estimate(&[a, tiny], 1, mean);
    assert!(e.ci95.lo == 0.0 && e.ci95.hi == 0.5, "{:?}", e.ci95);
    assert_eq!(mean_std(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
    assert_eq!(mean_std(&[4.0]), (4.0, 0.0));
    // The ablation's R² over seeds reports the same sample std as every other ± (it gave the
    // population std, smaller by √(2/3) with three seeds).
    let m = cutbench::sim2real::curves::MeanStd::of(&[1.0, 2.0, 3.0]);
    assert_eq!((m.mean, m.std), (2.0, 1.0));
}

#[test]
fn pearson_correlation_by_hand_on_series_with_a_mean() {
    // a = 1 2 3 4, b = 1 3 2 5: deviations −1.5 −0.5 0.5 1.5 and −1.75 0.25 −0.75 2.25;
    // Σ ab = 5.5, Σ a² = 5, Σ b² = 8.75, r = 5.5 / √43.75.
    let r = pearson(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 5.0]);
    assert!((r - 5.5 / 43.75f64.sqrt()).abs() < 1e-12, "{r}");
    // An affine image correlates ±1 whatever its offset; only the first min(len) values count.
    assert!((pearson(&[1.0, 2.0, 4.0], &[105.0, 108.0, 114.0, -7.0]) - 1.0).abs() < 1e-12);
    assert!((pearson(&[1.0, 2.0, 4.0], &[-1.0, -3.0, -7.0]) + 1.0).abs() < 1e-12);
    assert!(pearson(&[1.0, 2.0], &[3.0, 3.0]).is_nan() && pearson(&[1.0], &[2.0]).is_nan());
    // Two points are enough: they lie on a line (issue 15: `n < 2` → `n <= 2` survived).
    assert!((pearson(&[1.0, 2.0], &[3.0, 5.0]) - 1.0).abs() < 1e-12 && (pearson(&[1.0, 2.0], &[5.0, 3.0]) + 1.0).abs() < 1e-12);
}
