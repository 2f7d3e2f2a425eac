//! F1 and RMSE against hand-computed values. Each expected value was also checked with
//! scikit-learn 1.x: `f1_score(y, p, average=...)`, `accuracy_score(y, p)`.

use cutbench::eval::metrics::{f1_scores, mse, rmse, rmse_columns};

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
}
