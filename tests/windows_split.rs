//! Windowing, the split protocols and normalisation.

mod common;

use common::{replace_line, write_cut, write_dataset};
use cutbench::dataset::*;
use std::collections::BTreeSet;

fn dataset(specimens: &[(u32, usize, usize)], reps: u32, rows: usize) -> (tempfile::TempDir, Dataset) {
    let d = tempfile::tempdir().unwrap();
    write_dataset(d.path(), specimens, reps, rows);
    let ds = load_root(d.path()).unwrap();
    (d, ds)
}

const SPECIMENS: [(u32, usize, usize); 4] = [(1, 0, 0), (2, 0, 1), (6, 1, 1), (12, 4, 3)];

#[test]
fn windows_hold_the_last_h_rows_and_the_next_row() {
    let (_d, ds) = dataset(&SPECIMENS[..1], 1, 12);
    let cfg = WindowConfig { history_steps: 5, ..Default::default() };
    let w = make_windows(&ds, &cfg);
    // A cut of n rows gives n − H windows (each needs a next row).
    assert_eq!(w.len(), 12 - 5);
    assert_eq!(w.input_dim(), 5 * 18);
    let cut = &ds.cuts[0];
    // Window 2 ends at row 6 and starts at row 2; step k, channel layout [pos, vel, tau] × 6.
    let k = 2;
    let x = &w.x[k * 90..(k + 1) * 90];
    for step in 0..5 {
        let row = 2 + step;
        for j in 0..6 {
            assert_eq!(x[step * 18 + j], cut.position_rad[row][j]);
            assert_eq!(x[step * 18 + 6 + j], cut.velocity_rad_per_s[row][j]);
            assert_eq!(x[step * 18 + 12 + j], cut.torque_nm[row][j]);
        }
    }
    assert_eq!(w.end_row[k], 6);
    assert_eq!(&w.next[k * 12..k * 12 + 6], &cut.position_rad[7]);
    assert_eq!(&w.next[k * 12 + 6..k * 12 + 12], &cut.velocity_rad_per_s[7]);
    assert_eq!(&w.last[k * 12..k * 12 + 6], &cut.position_rad[6]);
    assert_eq!(w.cutting[k], cut.cutting[6]);
}

#[test]
fn short_cuts_give_no_windows_and_h_is_configurable() {
    let (_d, ds) = dataset(&SPECIMENS[..1], 1, 5);
    assert_eq!(make_windows(&ds, &WindowConfig { history_steps: 5, ..Default::default() }).len(), 0);
    let w1 = make_windows(&ds, &WindowConfig { history_steps: 1, ..Default::default() });
    assert_eq!((w1.len(), w1.input_dim()), (4, 18));
}

#[test]
fn gaps_are_detected_and_can_be_skipped() {
    let d = tempfile::tempdir().unwrap();
    let dir = write_cut(d.path(), 1, 1, 12, 0, 0);
    // Shift every row from line 8 on by +1 s in all joint files: one 1.1 s step between rows 6 and 7.
    for j in 1..=6 {
        let f = dir.join(format!("joint_{j}.csv"));
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate().skip(7).collect::<Vec<_>>() {
            let mut cols: Vec<String> = line.split(',').map(String::from).collect();
            let t: f64 = cols[3].parse().unwrap();
            cols[3] = format!("{}", t + 1.0);
            replace_line(&f, i + 1, &cols.join(","));
        }
    }
    let ds = load_root(d.path()).unwrap();
    let keep = make_windows(&ds, &WindowConfig { history_steps: 3, ..Default::default() });
    // A window ending at row e (H = 3) covers the steps (e−2→e−1), (e−1→e) and, to its
    // target, (e→e+1): the 6→7 gap is inside the windows ending at rows 6, 7 and 8.
    let spanning: Vec<usize> = keep.end_row.iter().zip(&keep.spans_gap).filter(|(_, &g)| g).map(|(&e, _)| e).collect();
    assert_eq!(spanning, vec![6, 7, 8]);
    assert!((keep.gap_fraction() - 3.0 / keep.len() as f64).abs() < 1e-12, "the share `reproduce` reports: {}", keep.gap_fraction());
    let skip = make_windows(&ds, &WindowConfig { history_steps: 3, gap_policy: GapPolicy::Skip, ..Default::default() });
    assert_eq!(skip.len(), keep.len() - 3);
    assert!(skip.spans_gap.iter().all(|&g| !g) && skip.gap_fraction() == 0.0);
}

fn cuts_of(w: &Windows, idx: &[usize]) -> BTreeSet<usize> {
    idx.iter().map(|&i| w.cut[i]).collect()
}

#[test]
fn random_split_is_80_10_10_disjoint_and_seeded() {
    let (_d, ds) = dataset(&SPECIMENS, 5, 30);
    let w = make_windows(&ds, &WindowConfig::default());
    let s = split(&w, Protocol::Random, Fractions::default(), 3);
    let n = w.len();
    assert_eq!(s.train.len() + s.val.len() + s.test.len(), n);
    assert_eq!(s.test.len(), (n as f64 * 0.1).round() as usize);
    assert_eq!(s.val.len(), (n as f64 * 0.1).round() as usize);
    let all: BTreeSet<usize> = s.train.iter().chain(&s.val).chain(&s.test).copied().collect();
    assert_eq!(all.len(), n);
    assert_eq!(s, split(&w, Protocol::Random, Fractions::default(), 3));
    assert_ne!(s, split(&w, Protocol::Random, Fractions::default(), 4));
    // This is the leak: cuts appear in both training and test.
    assert!(!cuts_of(&w, &s.train).is_disjoint(&cuts_of(&w, &s.test)));
}

#[test]
fn by_cut_never_puts_a_cut_in_two_splits_and_is_stratified() {
    let (_d, ds) = dataset(&SPECIMENS, 7, 25);
    let w = make_windows(&ds, &WindowConfig::default());
    for seed in 0..5 {
        let s = split(&w, Protocol::ByCut, Fractions::default(), seed);
        let (tr, va, te) = (cuts_of(&w, &s.train), cuts_of(&w, &s.val), cuts_of(&w, &s.test));
        assert!(tr.is_disjoint(&va) && tr.is_disjoint(&te) && va.is_disjoint(&te), "seed {seed}");
        // Every specimen contributes one validation and one test cut (round(0.1·7) = 1, at least 1).
        for &(spec, _, _) in &SPECIMENS {
            let count = |set: &BTreeSet<usize>| set.iter().filter(|&&c| ds.cuts[c].specimen == spec).count();
            assert_eq!((count(&tr), count(&va), count(&te)), (5, 1, 1), "specimen {spec}, seed {seed}");
        }
        // Whole cuts: every window of a test cut is in the test split.
        for &c in &te {
            let windows_of_cut = w.cut.iter().filter(|&&x| x == c).count();
            assert_eq!(s.test.iter().filter(|&&i| w.cut[i] == c).count(), windows_of_cut);
        }
    }
    let a = split(&w, Protocol::ByCut, Fractions::default(), 1);
    let b = split(&w, Protocol::ByCut, Fractions::default(), 2);
    assert_eq!(a, split(&w, Protocol::ByCut, Fractions::default(), 1));
    assert_ne!(cuts_of(&w, &a.test), cuts_of(&w, &b.test), "different seeds choose different cuts");
}

#[test]
fn last_cuts_holds_out_the_last_repetitions() {
    let (_d, ds) = dataset(&SPECIMENS, 6, 25);
    let w = make_windows(&ds, &WindowConfig::default());
    let s = split(&w, Protocol::LastCuts, Fractions::default(), 0);
    for &c in &cuts_of(&w, &s.test) {
        assert_eq!(ds.cuts[c].repetition, 6);
    }
    for &c in &cuts_of(&w, &s.val) {
        assert_eq!(ds.cuts[c].repetition, 5);
    }
}

#[test]
fn a_separate_test_root_uses_train_and_validation_only() {
    let (_d, ds) = dataset(&SPECIMENS, 4, 25);
    let w = make_windows(&ds, &WindowConfig::default());
    let s = split(&w, Protocol::ByCut, Fractions { val: 0.1, test: 0.0 }, 0);
    assert!(s.test.is_empty());
    assert_eq!(s.train.len() + s.val.len(), w.len());
}

#[test]
fn normaliser_is_fitted_on_training_windows_only() {
    let (_d, ds) = dataset(&SPECIMENS, 5, 30);
    let w = make_windows(&ds, &WindowConfig::default());
    let s = split(&w, Protocol::ByCut, Fractions::default(), 0);
    let train = w.subset(&s.train);
    let norm = Normalizer::fit(&train).unwrap();
    assert_eq!(norm.n_fit, train.len());
    // Changing the test windows does not change the statistics.
    let mut test = w.subset(&s.test);
    test.x.iter_mut().for_each(|v| *v += 100.0);
    assert_eq!(Normalizer::fit(&train).unwrap(), norm);
    // Hand check of channel 0 (joint 1 position): mean and population std over every row of every training window.
    let vals: Vec<f64> = train.x.chunks_exact(CHANNELS).map(|r| r[0]).collect();
    let mean = vals.iter().sum::<f64>() / vals.len() as f64;
    let std = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
    assert!((norm.input_mean[0] - mean).abs() < 1e-12 && (norm.input_std[0] - std).abs() < 1e-12);
    // Normalised training inputs have zero mean and unit std per channel.
    let z = norm.inputs(&train);
    for c in 0..CHANNELS {
        let col: Vec<f64> = z.chunks_exact(CHANNELS).map(|r| r[c] as f64).collect();
        let m = col.iter().sum::<f64>() / col.len() as f64;
        let sd = (col.iter().map(|v| (v - m).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
        assert!(m.abs() < 1e-4 && (sd - 1.0).abs() < 1e-3, "channel {c}: mean {m}, std {sd}");
    }
    // Round trip of targets: predicting the exact normalised deltas recovers the next rows.
    let t = norm.targets(&train);
    let back = norm.predictions_to_physical(&train, &t);
    for (a, b) in back.iter().zip(&train.next) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

fn mem_cut(rows: usize, flagged: &[usize]) -> Cut {
    Cut {
        specimen: 1,
        repetition: 1,
        path: std::path::PathBuf::from("mem"),
        material: 0,
        thickness: 0,
        time_s: (0..rows).map(|r| r as f64 * 0.1).collect(),
        position_rad: (0..rows).map(|r| [r as f64; 6]).collect(),
        velocity_rad_per_s: (0..rows).map(|r| [0.5 * r as f64; 6]).collect(),
        torque_nm: (0..rows).map(|r| [2.0 * r as f64; 6]).collect(),
        cutting: (0..rows).map(|r| flagged.contains(&r)).collect(),
    }
}

#[test]
fn a_window_takes_the_flag_of_its_last_row_and_the_next_rows_targets() {
    // The flag changes exactly at one window's last row (issue 15: a window labelled with the
    // next row's flag went unnoticed): only the window ending at row 6 is cutting.
    let ds = Dataset { root: std::path::PathBuf::from("mem"), cuts: vec![mem_cut(12, &[6])] };
    let w = make_windows(&ds, &WindowConfig { history_steps: 3, ..Default::default() });
    for i in 0..w.len() {
        let end = w.end_row[i];
        assert_eq!(w.cutting[i], end == 6, "window ending at row {end}");
        // Targets: row end + 1 (positions = row index, velocities = half of it).
        assert_eq!(&w.next[12 * i..12 * i + 6], &[(end + 1) as f64; 6]);
        assert_eq!(&w.next[12 * i + 6..12 * i + 12], &[0.5 * (end + 1) as f64; 6]);
        assert_eq!(&w.last[12 * i..12 * i + 6], &[end as f64; 6]);
    }
    assert_eq!(w.cutting.iter().filter(|c| **c).count(), 1);
}

#[test]
fn a_constant_channel_normalises_to_finite_zeros() {
    // Every joint torque constant: std 0 → the guard keeps the scale at 1 and values finite.
    let mut c = mem_cut(10, &[]);
    c.torque_nm = vec![[3.0; 6]; 10];
    let ds = Dataset { root: std::path::PathBuf::from("mem"), cuts: vec![c] };
    let w = make_windows(&ds, &WindowConfig { history_steps: 2, ..Default::default() });
    let n = Normalizer::fit(&w).unwrap();
    let x = n.inputs(&w);
    assert!(x.iter().all(|v| v.is_finite()), "normalised inputs are finite");
    // Torque channels are the last 6 of each 18-channel step.
    for row in x.chunks_exact(18) {
        assert!(row[12..].iter().all(|v| *v == 0.0), "a constant channel normalises to 0: {:?}", &row[12..]);
    }
    assert!(n.input_std[12..].iter().all(|s| *s == 1.0));
}

#[test]
fn the_heuristic_flag_marks_the_rows_of_a_known_contact_on_joints_1_3_4_5() {
    use cutbench::dataset::heuristic::cutting_flag;
    // 60 rows; on the `loud` joints the contact (large torque oscillation) on rows 20..=39 and a
    // small ripple elsewhere; the other joints hold a constant torque.
    let contact = 20..40;
    let series = |loud: &[usize]| -> Vec<[f64; 6]> {
        (0..60)
            .map(|i| {
                let t = i as f64;
                std::array::from_fn(|j| match (loud.contains(&j), contact.contains(&i)) {
                    (true, true) => (2.1 * t + j as f64).sin(),
                    (true, false) => 0.01 * (1.3 * t + j as f64).sin(),
                    (false, _) => 0.5 * j as f64,
                })
            })
            .collect()
    };
    let flag = cutting_flag(&series(&[0, 2, 3, 4]));
    assert!(!flag[0]);
    for (i, f) in flag.iter().enumerate() {
        // Rows whose 5-row window lies inside the contact are flagged; rows whose window holds no contact row are not.
        if i >= contact.start + 4 && i < contact.end {
            assert!(*f, "row {i} inside the contact is not flagged");
        }
        if i < contact.start || i >= contact.end + 4 {
            assert!(!*f, "row {i} outside the contact is flagged");
        }
    }
    // The flag needs all four joints: one quiet flag joint, or the contact on joints 2 and 6
    // (not flag joints), flags nothing.
    assert!(cutting_flag(&series(&[0, 2, 3])).iter().all(|f| !f));
    assert!(cutting_flag(&series(&[1, 5])).iter().all(|f| !f));
    assert!(cutting_flag(&series(&[0, 1, 2, 3, 4, 5])).iter().filter(|f| **f).count() >= 16);
}
