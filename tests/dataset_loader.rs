//! The loader accepts the dataset layout with any number of specimens and repetitions, and
//! rejects each class of bad input with an error naming the file, the line and the field.

mod common;

use common::{replace_line, write_cut, write_dataset};
use cutbench::dataset::{load_root, DatasetError};
use std::path::Path;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn loads_any_number_of_specimens_and_repetitions() {
    let d = tmp();
    // Specimen 3 has 2 repetitions, specimen 10 has 4, and numbering is not contiguous.
    for r in 1..=2 {
        write_cut(d.path(), 3, r, 20, 0, 2);
    }
    for r in [1, 2, 5, 11] {
        write_cut(d.path(), 10, r, 15, 2, 3);
    }
    let ds = load_root(d.path()).unwrap();
    assert_eq!(ds.cuts.len(), 6);
    assert_eq!(ds.specimens(), vec![3, 10]);
    // Sorted numerically, not lexically (11 after 5).
    let reps: Vec<u32> = ds.cuts.iter().filter(|c| c.specimen == 10).map(|c| c.repetition).collect();
    assert_eq!(reps, vec![1, 2, 5, 11]);
    assert_eq!(ds.n_rows(), 2 * 20 + 4 * 15);
    let c = &ds.cuts[0];
    assert_eq!((c.material, c.thickness), (0, 2));
    assert_eq!(c.position_rad.len(), 20);
    // Row 0 of joint 3 as written by the fixture.
    let expected = 1.0 + 0.5 * 2.0 + 0.2 * (3.0f64 * 0.7 + 0.3 + 2.0).sin();
    assert!((c.position_rad[0][2] - expected).abs() < 1e-12);
    assert!(c.cutting.iter().any(|&f| f) && c.cutting.iter().any(|&f| !f));
}

#[test]
fn denormal_velocities_read_as_zero() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    replace_line(&dir.join("joint_2.csv"), 1, "1.5,-4.891454401121671e-47,-0.39,0.0,0.0,0.0,0.0");
    for j in [1, 3, 4, 5, 6] {
        let f = dir.join(format!("joint_{j}.csv"));
        let text = std::fs::read_to_string(&f).unwrap();
        let first = text.lines().next().unwrap().to_string();
        let mut cols: Vec<&str> = first.split(',').collect();
        cols[3] = "0.0";
        cols[4] = "0.0";
        replace_line(&f, 1, &cols.join(","));
    }
    let ds = load_root(d.path()).unwrap();
    assert_eq!(ds.cuts[0].velocity_rad_per_s[0][1], 0.0);
}

fn err(root: &Path) -> DatasetError {
    load_root(root).expect_err("bad input must be rejected")
}

fn assert_names(e: &DatasetError, parts: &[&str]) {
    let msg = e.to_string();
    for p in parts {
        assert!(msg.contains(p), "error message {msg:?} should contain {p:?}");
    }
}

#[test]
fn missing_root_says_how_to_get_the_data() {
    let d = tmp();
    let e = err(&d.path().join("nowhere"));
    assert!(matches!(e, DatasetError::MissingRoot { .. }));
    assert_names(&e, &["nowhere", "github.com/McGill-AML/aml_robot_cutting_dataset", "CUTBENCH_REAL_DATA", "--real"]);
}

#[test]
fn empty_data_folder_has_no_cuts() {
    let d = tmp();
    std::fs::create_dir_all(d.path().join("data")).unwrap();
    assert!(matches!(err(d.path()), DatasetError::NoCuts { .. }));
}

#[test]
fn malformed_folder_names_are_rejected() {
    let d = tmp();
    write_cut(d.path(), 1, 1, 10, 0, 0);
    std::fs::create_dir_all(d.path().join("data/cut_1/cut_2_1")).unwrap();
    let e = err(d.path());
    assert!(matches!(e, DatasetError::BadFolderName { .. }), "{e}");
    assert_names(&e, &["cut_2_1", "cut_C_R"]);
}

#[test]
fn missing_joint_file() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    std::fs::remove_file(dir.join("joint_4.csv")).unwrap();
    let e = err(d.path());
    assert!(matches!(e, DatasetError::MissingJoint { .. }));
    assert_names(&e, &["joint_4.csv"]);
}

#[test]
fn truncated_file_reports_line_and_column_count() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    let f = dir.join("joint_2.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    // Cut the file in the middle of line 7.
    let cut_at = text.lines().take(6).map(|l| l.len() + 1).sum::<usize>() + 10;
    std::fs::write(&f, &text[..cut_at]).unwrap();
    let e = err(d.path());
    match &e {
        DatasetError::ColumnCount { line, found, .. } => {
            assert_eq!(*line, 7);
            assert!(*found < 7);
        }
        other => panic!("expected ColumnCount, got {other}"),
    }
    assert_names(&e, &["joint_2.csv:7", "expected 7"]);
}

#[test]
fn non_numeric_field_is_named() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    replace_line(&dir.join("joint_5.csv"), 3, "1.0,abc,0.5,0.2,0.0,0.0,0.0");
    let e = err(d.path());
    assert!(matches!(e, DatasetError::NotNumeric { line: 3, field: "velocity_rad_per_s", .. }), "{e}");
    assert_names(&e, &["joint_5.csv:3", "velocity_rad_per_s", "abc"]);
}

#[test]
fn nan_and_infinity_are_rejected() {
    for bad in ["NaN", "inf", "-inf"] {
        let d = tmp();
        let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
        replace_line(&dir.join("joint_1.csv"), 4, &format!("1.0,0.1,{bad},0.3,0.0,0.0,0.0"));
        let e = err(d.path());
        assert!(matches!(e, DatasetError::NonFinite { line: 4, field: "torque_nm", .. }), "{bad}: {e}");
        assert_names(&e, &["joint_1.csv:4", "torque_nm", "finite"]);
    }
}

#[test]
fn time_going_backwards_is_rejected() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    // Line 5 holds t = 0.4; write 0.05.
    replace_line(&dir.join("joint_1.csv"), 5, "1.0,0.1,0.5,0.05,0.0,0.0,0.0");
    let e = err(d.path());
    assert!(matches!(e, DatasetError::TimeDecreasing { line: 5, .. }), "{e}");
    assert_names(&e, &["joint_1.csv:5", "non-decreasing"]);
}

#[test]
fn unequal_row_counts_are_rejected() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    let f = dir.join("joint_6.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    let shorter: String = text.lines().take(8).map(|l| format!("{l}\n")).collect();
    std::fs::write(&f, shorter).unwrap();
    let e = err(d.path());
    assert!(matches!(e, DatasetError::RowCountMismatch { rows: 8, expected: 10, .. }), "{e}");
    assert_names(&e, &["joint_6.csv", "8 rows", "10"]);
}

#[test]
fn joints_must_share_time_and_flag() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    replace_line(&dir.join("joint_3.csv"), 2, "1.0,0.1,0.5,0.15,0.0,0.0,0.0");
    let e = err(d.path());
    assert!(matches!(e, DatasetError::JointDisagreement { line: 2, field: "time_s", .. }), "{e}");
}

#[test]
fn labels_out_of_range_are_rejected() {
    for (line, col_text, field) in [
        (2, "1.0,0.1,0.5,0.1,2.0,0.0,0.0", "cutting_flag"),
        (2, "1.0,0.1,0.5,0.1,0.0,7.0,0.0", "material_label"),
        (2, "1.0,0.1,0.5,0.1,0.0,0.0,-1.0", "thickness_label"),
        (2, "1.0,0.1,0.5,0.1,0.0,0.5,0.0", "material_label"),
        // One past the largest code, on the first row.
        (2, "1.0,0.1,0.5,0.1,0.0,5.0,0.0", "material_label"),
        (2, "1.0,0.1,0.5,0.1,0.0,0.0,5.0", "thickness_label"),
    ] {
        let d = tmp();
        let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
        replace_line(&dir.join("joint_1.csv"), line, col_text);
        let e = err(d.path());
        assert!(matches!(&e, DatasetError::LabelOutOfRange { field: f, .. } if *f == field), "{col_text}: {e}");
        assert_names(&e, &["joint_1.csv:2", field]);
    }
}

#[test]
fn a_label_out_of_range_on_a_later_row_is_named_as_such() {
    // Rows after the first are checked against the label ranges too, not only against the first
    // row: material code 5 (one past LVL…Hardwood) on line 6 is out of range, not a change.
    for (col_text, field) in [("1.0,0.1,0.5,0.5,0.0,5.0,0.0", "material_label"), ("1.0,0.1,0.5,0.5,0.0,0.0,5.0", "thickness_label")] {
        let d = tmp();
        let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
        replace_line(&dir.join("joint_2.csv"), 6, col_text);
        let e = err(d.path());
        assert!(matches!(&e, DatasetError::LabelOutOfRange { line: 6, field: f, .. } if *f == field), "{col_text}: {e}");
        assert_names(&e, &["joint_2.csv:6", field]);
    }
}

#[test]
fn labels_must_be_constant_within_a_cut() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 1, 3);
    replace_line(&dir.join("joint_2.csv"), 6, "1.0,0.1,0.5,0.5,0.0,2.0,3.0");
    let e = err(d.path());
    assert!(matches!(e, DatasetError::LabelNotConstant { line: 6, field: "material_label", .. }), "{e}");
    assert_names(&e, &["joint_2.csv:6", "constant"]);
}

#[test]
fn a_specimen_keeps_its_labels_across_cuts() {
    let d = tmp();
    write_cut(d.path(), 4, 1, 10, 0, 3);
    write_cut(d.path(), 4, 2, 10, 1, 3);
    let e = err(d.path());
    assert!(matches!(e, DatasetError::SpecimenLabelConflict { specimen: 4, .. }), "{e}");
}

#[test]
fn empty_file_is_rejected() {
    let d = tmp();
    let dir = write_cut(d.path(), 1, 1, 10, 0, 0);
    std::fs::write(dir.join("joint_1.csv"), "").unwrap();
    let e = err(d.path());
    assert!(matches!(e, DatasetError::Empty { .. }), "{e}");
}

#[test]
fn the_real_dataset_loads_and_validates() {
    let root = common::real_root();
    let ds = load_root(&root).unwrap();
    assert_eq!(ds.specimens(), (1..=12).collect::<Vec<u32>>());
    // Label table of the dataset README.
    let labels: Vec<(u32, usize, usize)> = ds
        .specimens()
        .iter()
        .map(|&s| {
            let c = ds.cuts.iter().find(|c| c.specimen == s).unwrap();
            (s, c.material, c.thickness)
        })
        .collect();
    assert_eq!(labels[0], (1, 0, 0));
    assert_eq!(labels[4], (5, 0, 4));
    assert_eq!(labels[11], (12, 4, 3));
    let flagged = ds.cuts.iter().flat_map(|c| &c.cutting).filter(|&&f| f).count() as f64 / ds.n_rows() as f64;
    assert!((0.10..0.20).contains(&flagged), "about 15 % of rows are flagged cutting, got {flagged}");
    let _ = write_dataset; // shared fixture used by other test files
}

#[test]
fn fixture_forces_lose_the_median_of_their_first_two_seconds_per_axis() {
    use cutbench::dataset::ft::{is_contact, read_forces};
    // 200 Hz: 0.8 s at one offset, 1.2 s at another (the median of the first 2 s), then 1 s of
    // force; each axis with its own offsets.
    let d = tmp();
    let p = d.path().join("cut_1_1.csv");
    let mut text = String::new();
    for i in 0..600 {
        let (fx, fy, fz) = match i {
            0..160 => (1.0, -4.0, 0.5),
            160..400 => (3.0, -2.0, 1.5),
            _ => (5.0, 1.0, 2.5),
        };
        text.push_str(&format!("{fx},{fy},{fz},0,0,0,1000.0,1000.0\n"));
    }
    std::fs::write(&p, text).unwrap();
    let f = read_forces(&p).unwrap();
    assert_eq!(f.len(), 600);
    assert_eq!(f[500], [2.0, 3.0, 1.0], "force after the bias window");
    assert_eq!(f[200], [0.0, 0.0, 0.0], "inside the majority of the bias window");
    assert_eq!(f[0], [-2.0, -2.0, -1.0], "the first samples");
    // Six columns (forces and torques, without the logger's two) are enough; five are not.
    std::fs::write(&p, "1,2,3,0,0,0\n").unwrap();
    assert_eq!(read_forces(&p).unwrap(), vec![[0.0, 0.0, 0.0]]);
    std::fs::write(&p, "1,2,3,0,0\n").unwrap();
    assert!(read_forces(&p).unwrap_err().to_string().contains("cut_1_1.csv:1"));
    // A non-finite force names its line and axis.
    std::fs::write(&p, "1,2,3,0,0,0\n1,2,3,0,0,0\n1,NaN,3,0,0,0\n").unwrap();
    let e = read_forces(&p).unwrap_err().to_string();
    assert!(e.contains("cut_1_1.csv:3") && e.contains("fy_n"), "{e}");
    // The contact rule's thresholds: mean force above 3 N and vibration above 1.5 N, both.
    assert!(is_contact(3.01, 1.51) && !is_contact(2.99, 10.0) && !is_contact(10.0, 1.49) && !is_contact(3.0, 1.5));
}

/// A cut whose joints move at speeds spread over 0…0.08 rad/s (10 Hz), its velocity read with
/// white noise `sigma` and reported as 0 within `band`.
fn read_cut(rep: u32, band: f64, sigma: f64, seed: u64) -> cutbench::dataset::Cut {
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = cutbench::seed::rng(seed, "zero-velocity-test");
    let n = 4000;
    let (mut q, mut pos, mut vel) = ([0.0; 6], Vec::new(), Vec::new());
    for i in 0..n {
        // A slow sweep of the speed, per joint out of phase.
        let v: [f64; 6] = std::array::from_fn(|j| 0.04 + 0.04 * ((i as f64 * 0.003) + j as f64).sin());
        for j in 0..6 {
            q[j] += v[j] * 0.1;
        }
        pos.push(q);
        vel.push(std::array::from_fn(|j| {
            let xi: f64 = StandardNormal.sample(&mut rng);
            let r = v[j] + sigma * xi;
            if r.abs() < band {
                0.0
            } else {
                r
            }
        }));
    }
    cutbench::dataset::Cut {
        specimen: 1,
        repetition: rep,
        path: "x".into(),
        material: 0,
        thickness: 0,
        time_s: (0..n).map(|i| i as f64 * 0.1).collect(),
        position_rad: pos,
        velocity_rad_per_s: vel,
        torque_nm: vec![[0.0; 6]; n],
        cutting: vec![false; n],
    }
}

#[test]
fn zero_velocity_readings_are_binned_by_speed_and_the_dead_band_is_recovered() {
    use cutbench::dataset::zero_velocity::{fit_dead_band, position_speeds, zero_bins, SPEED_BINS_RAD_PER_S};
    // Speeds from the positions: a constant 0.1 rad/s everywhere, ends included.
    let mut c = read_cut(1, 0.0, 0.0, 1);
    for (i, p) in c.position_rad.iter_mut().enumerate() {
        *p = [0.01 * i as f64; 6];
    }
    assert!(position_speeds(&c).iter().all(|s| s.iter().all(|v| (v - 0.1).abs() < 1e-9)));
    // "Real": a band of 0.006 rad/s on noise of 0.004; "synthetic": the same arm without a band.
    let real = [read_cut(1, 0.006, 0.004, 2), read_cut(3, 0.006, 0.004, 3)];
    let syn = [read_cut(1, 0.0, 0.004, 4)];
    let (r, y): (Vec<_>, Vec<_>) = (real.iter().collect(), syn.iter().collect());
    let bins = zero_bins(&r, [0.0; 6]);
    // Zeros are likely at low speed and absent fast; every row is counted once per joint.
    assert!(bins.fraction(0, 0) > 0.5 && bins.fraction(0, SPEED_BINS_RAD_PER_S.len() - 2) == 0.0, "{bins:?}");
    assert_eq!(bins.rows[0].iter().sum::<usize>(), 8000);
    assert_eq!(zero_bins(&y, [0.0; 6]).zeros, [[0; 6]; 6], "no band, no zero");
    let band = fit_dead_band(&r, &y);
    for (j, d) in band.iter().enumerate() {
        assert!((d - 0.006).abs() <= 0.0008, "joint {}: fitted band {d}, true 0.006", j + 1);
    }
    // Read through the fitted band, the synthetic cut reads zero as often as the real ones.
    let through = zero_bins(&y, band);
    assert!((through.overall(0) - bins.overall(0)).abs() < 0.01, "{} vs {}", through.overall(0), bins.overall(0));
}

#[test]
fn the_dead_band_fit_weights_each_speed_bin_by_its_real_rows() {
    use cutbench::dataset::zero_velocity::fit_dead_band;
    // 900 slow rows (0.002 rad/s) and 100 fast ones (0.07 rad/s). Synthetic readings spread
    // evenly over 0–0.01 rad/s in both bins; the real ones read zero in half the slow rows and in
    // none of the fast. With a band d the synthetic zero fraction is d / 0.01 in both bins, so
    // the row-weighted squared error 900 (F − 0.5)² + 100 F² is least at F = 0.45 (d = 0.0045);
    // unweighted it would be F = 0.25 (issue 15: a mutant that dropped the weights survived).
    let cut = |velocity: &dyn Fn(usize, bool) -> f64| {
        let (slow, fast) = (900, 100);
        let n = slow + fast;
        let mut q = 0.0;
        let mut pos = Vec::new();
        for i in 0..n {
            q += if i < slow { 0.0002 } else { 0.007 };
            pos.push([q; 6]);
        }
        cutbench::dataset::Cut {
            specimen: 1,
            repetition: 1,
            path: "x".into(),
            material: 0,
            thickness: 0,
            time_s: (0..n).map(|i| i as f64 * 0.1).collect(),
            position_rad: pos,
            velocity_rad_per_s: (0..n).map(|i| [velocity(if i < slow { i } else { i - slow }, i < slow); 6]).collect(),
            torque_nm: vec![[0.0; 6]; n],
            cutting: vec![false; n],
        }
    };
    let syn = cut(&|k, slow| 0.01 * (k as f64 + 0.5) / if slow { 900.0 } else { 100.0 });
    let real = cut(&|k, slow| if slow && k % 2 == 0 { 0.0 } else { 0.05 });
    let band = fit_dead_band(&[&real], &[&syn]);
    for (j, d) in band.iter().enumerate() {
        assert!((d - 0.0045).abs() <= 0.0003, "joint {}: band {d}, the row-weighted optimum 0.0045", j + 1);
    }
    // The readings' RMS per bin, zeros included (compare's standing-still row): rows 0–898 are in
    // the slowest bin (row 899's central difference reaches into the fast rows), 449 of them
    // reading 0.05; the 100 fast rows all read 0.05.
    let z = cutbench::dataset::zero_velocity::zero_bins(&[&real], [0.0; 6]);
    assert_eq!((z.rows[0][0], z.rows[0][4]), (899, 100));
    assert!((z.rms(0, 0) - 0.05 * (449.0f64 / 899.0).sqrt()).abs() < 1e-12 && (z.rms(0, 4) - 0.05).abs() < 1e-12, "{} {}", z.rms(0, 0), z.rms(0, 4));
}

/// A one-row cut of `specimen` starting at `q`.
fn start_cut(specimen: u32, repetition: u32, q: [f64; 6]) -> cutbench::dataset::Cut {
    cutbench::dataset::Cut {
        specimen,
        repetition,
        path: "x".into(),
        material: 0,
        thickness: 0,
        time_s: vec![0.0],
        position_rad: vec![q],
        velocity_rad_per_s: vec![[0.0; 6]],
        torque_nm: vec![[0.0; 6]],
        cutting: vec![false],
    }
}

#[test]
fn the_start_pose_spread_is_recovered_and_a_correlated_fit_scores_held_out_cuts_higher() {
    use cutbench::dataset::start_pose::start_spread;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = cutbench::seed::rng(3, "start-pose-test");
    // Two specimens with different mean poses; j4 and j5 move against each other (rho -0.9),
    // the rest independently.
    let (std, rho) = ([0.05, 0.07, 0.1, 0.08, 0.12, 0.2], -0.9_f64);
    let mut cuts = Vec::new();
    for rep in 1..=400 {
        for (specimen, base) in [(1, 4.3), (2, 4.4)] {
            let z: [f64; 6] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
            let x = [z[0], z[1], z[2], z[3], rho * z[3] + (1.0 - rho * rho).sqrt() * z[4], z[5]];
            cuts.push(start_cut(specimen, rep, std::array::from_fn(|j| base + j as f64 + std[j] * x[j])));
        }
    }
    let all: Vec<&cutbench::dataset::Cut> = cuts.iter().collect();
    let s = start_spread(&all).unwrap();
    assert_eq!((s.cuts, s.specimens), (800, 2));
    for j in 0..6 {
        assert!((s.std_rad[j] / std[j] - 1.0).abs() < 0.07, "joint {j}: std {} vs {}", s.std_rad[j], std[j]);
    }
    assert!((s.mean_by_specimen_rad[&2][0] - 4.4).abs() < 0.01, "specimen means are removed, not pooled");
    assert!((s.correlation[3][4] - rho).abs() < 0.03 && s.correlation[4][3] == s.correlation[3][4], "j4/j5 {}", s.correlation[3][4]);
    assert!(s.correlation[0][5].abs() < 0.1 && (s.correlation[2][2] - 1.0).abs() < 1e-12, "{:?}", s.correlation);
    // Held out: fit on odd repetitions, score the even ones.
    let (odd, even): (Vec<_>, Vec<_>) = all.iter().partition(|c| c.repetition % 2 == 1);
    let h = start_spread(&odd).unwrap().held_out(&even).unwrap();
    assert_eq!(h.cuts, 400);
    // The exact gain in expected log-density from knowing rho: -0.5 ln(1 - rho^2) = 0.83 nats.
    let gain = h.log_likelihood_correlated - h.log_likelihood_independent;
    assert!((gain - 0.83).abs() < 0.15, "log-likelihood gain {gain}");
    assert!((h.inside_p90_correlated - 0.9).abs() < 0.05, "the correlated fit is calibrated: {}", h.inside_p90_correlated);
    // A cut of a specimen the fit has not seen is not scored; too few cuts give no spread.
    assert!(start_spread(&odd).unwrap().held_out(&[&start_cut(9, 1, [0.0; 6])]).is_none());
    assert!(start_spread(&all[..3]).is_none());
    // Two specimens need four cuts: two degrees of freedom after their means (the boundary).
    assert_eq!(start_spread(&all[..4]).map(|s| (s.cuts, s.specimens)), Some((4, 2)));
    // Three specimens need five (specimens + 2, not twice the specimens).
    let third: Vec<cutbench::dataset::Cut> = (1..=3).map(|rep| start_cut(3, rep, [4.5 + 0.01 * rep as f64; 6])).collect();
    let three: Vec<&cutbench::dataset::Cut> = all[..2].iter().copied().chain(third.iter()).collect();
    assert!(start_spread(&three[..4]).is_none());
    assert_eq!(start_spread(&three).map(|s| (s.cuts, s.specimens)), Some((5, 3)));
}

fn lateral_cut(repetition: u32, x: &[f64], flags: &[bool]) -> cutbench::dataset::Cut {
    cutbench::dataset::Cut {
        specimen: 4,
        repetition,
        path: std::path::PathBuf::from("x"),
        material: 0,
        thickness: 3,
        time_s: (0..x.len()).map(|i| 0.1 * i as f64).collect(),
        position_rad: x.iter().map(|&v| [v, 0.0, 0.0, 0.0, 0.0, 0.0]).collect(),
        velocity_rad_per_s: vec![[0.0; 6]; x.len()],
        torque_nm: vec![[0.0; 6]; x.len()],
        cutting: flags.to_vec(),
    }
}

#[test]
fn the_motion_across_the_feed_is_measured_from_the_first_to_the_last_flagged_row() {
    use cutbench::dataset::lateral::{by_specimen, lateral_motion};
    // x = j1 here; the big moves before and after the flagged span do not count, an unflagged row
    // inside it does: range 0.03 − (−0.02) = 0.05 m, path 0.01 + 0.03 + 0.05 + 0.03 = 0.12 m over
    // 0.4 s.
    let x = [0.5, 0.4, 0.0, 0.01, -0.02, 0.03, 0.0, 0.9];
    let f = [false, false, true, true, false, true, true, false];
    let a = lateral_cut(1, &x, &f);
    let b = lateral_cut(2, &[0.0, 0.0, 0.01, 0.0], &[false, true, true, false]);
    let single = lateral_cut(3, &x, &[false, false, false, true, false, false, false, false]);
    let none = lateral_cut(5, &x, &[false; 8]);
    let m = lateral_motion(&[&a, &b, &single, &none], |q| q[0]);
    assert_eq!(m.len(), 2, "a cut needs two flagged rows: {m:?}");
    assert!((m[0].range_m - 0.05).abs() < 1e-12 && (m[0].speed_m_per_s - 0.3).abs() < 1e-12, "{:?}", m[0]);
    assert!((m[1].range_m - 0.01).abs() < 1e-12 && (m[1].speed_m_per_s - 0.1).abs() < 1e-12, "{:?}", m[1]);
    let s = &by_specimen(&m)[&4];
    assert_eq!(s.cuts, 2);
    assert!((s.range_median_m - 0.03).abs() < 1e-12 && (s.speed_median_m_per_s - 0.2).abs() < 1e-12, "{s:?}");
    assert_eq!(s.range_odd_even_m, (Some(m[0].range_m), Some(m[1].range_m)));
    let only_odd = by_specimen(&m[..1]);
    assert_eq!(only_odd[&4].range_odd_even_m.1, None);
}
