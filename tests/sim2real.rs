//! The sim-to-real measurements on inputs with known answers: Wasserstein distance, AUC, the
//! label study's lag detection, and the gap of a dataset against itself.

mod common;

use cutbench::eval::distance::{auc, wasserstein1};
use cutbench::sim2real::{gap, labels};

#[test]
fn wasserstein_distance_by_hand() {
    assert_eq!(wasserstein1(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(0.0));
    // A shift by d moves the distribution by exactly d.
    assert!((wasserstein1(&[0.0, 0.5, 4.0], &[-1.5, -1.0, 2.5]).unwrap() - 1.5).abs() < 1e-12);
    // Different sizes: {0, 1} vs {0}: half the mass moves by 1.
    assert!((wasserstein1(&[0.0, 1.0], &[0.0]).unwrap() - 0.5).abs() < 1e-12);
    // {0} vs {1, 1, 1}: everything moves by 1.
    assert!((wasserstein1(&[0.0], &[1.0, 1.0, 1.0]).unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(wasserstein1(&[], &[1.0]), None);
}

#[test]
fn auc_by_hand() {
    assert_eq!(auc(&[0.1, 0.2, 0.8, 0.9], &[false, false, true, true]), Some(1.0));
    assert_eq!(auc(&[0.9, 0.8, 0.2, 0.1], &[false, false, true, true]), Some(0.0));
    assert_eq!(auc(&[0.5, 0.5, 0.5, 0.5], &[false, true, false, true]), Some(0.5));
    assert_eq!(auc(&[0.5, 0.7], &[true, true]), None);
}

#[test]
fn label_study_finds_the_flags_lag() {
    // Ground truth on rows 10..20 of a 40-row cut; the flag is the same band 2 rows late.
    let truth: Vec<bool> = (0..40).map(|i| (10..20).contains(&i)).collect();
    let flag: Vec<bool> = (0..40).map(|i| (12..22).contains(&i)).collect();
    let a = labels::agreement(&[(truth, flag)]);
    assert!((a.precision - 0.8).abs() < 1e-12 && (a.recall - 0.8).abs() < 1e-12, "{a:?}");
    assert_eq!(a.best_lag_rows, 2);
    assert!((a.f1_at_best_lag - 1.0).abs() < 1e-12);
}

#[test]
fn a_dataset_has_no_gap_to_itself() {
    let d = tempfile::tempdir().unwrap();
    common::write_dataset(d.path(), &[(1, 0, 0), (2, 1, 1)], 4, 30);
    let ds = cutbench::dataset::load_root(d.path()).unwrap();
    let g = gap::gap(&ds, &ds, 0, 400).unwrap();
    for phases in g.w1.values() {
        for v in phases.values() {
            assert!(v.iter().all(|&x| x == 0.0), "{v:?}");
        }
    }
    assert_eq!(g.w1_episode_rows, 0.0);
    let (even, odd) = gap::halves(&ds);
    assert_eq!((even.cuts.len(), odd.cuts.len()), (4, 4));
    assert!(even.cuts.iter().all(|c| c.repetition % 2 == 1), "even positions are repetitions 1, 3");
}
