//! The calibration: its pieces on inputs with known answers, and `calibrate` end to end on a
//! two-bag copy of the real data (symlinks, read-only).

mod common;

use cutbench::dataset::Cut;
use cutbench::sim2real::calibrate::{fit_bias, free_residual, loss, signature, unit_spread};
use std::path::{Path, PathBuf};

fn cut(torque_j1: &[f64], flags: &[bool]) -> Cut {
    let n = torque_j1.len();
    Cut {
        specimen: 1,
        repetition: 1,
        path: PathBuf::from("x"),
        material: 0,
        thickness: 0,
        time_s: (0..n).map(|i| i as f64 * 0.1).collect(),
        position_rad: vec![[0.0; 6]; n],
        velocity_rad_per_s: vec![[0.0; 6]; n],
        torque_nm: torque_j1.iter().map(|&t| [t, 2.0 * t, 0.0, 0.0, 0.0, 0.0]).collect(),
        cutting: flags.to_vec(),
    }
}

#[test]
fn the_signature_is_measured_against_the_torque_just_before_each_contact() {
    // A slow ramp (the pose changing) with two contacts of +3 and +1 N·m on top.
    let ramp: Vec<f64> = (0..40).map(|i| 0.1 * i as f64).collect();
    let mut flags = vec![false; 40];
    let mut tau = ramp.clone();
    for i in 10..14 {
        flags[i] = true;
        tau[i] += 3.0;
    }
    for i in 30..34 {
        flags[i] = true;
        tau[i] += 1.0;
    }
    let s = signature(&cut(&tau, &flags)).unwrap();
    // Baseline: the 5 rows before each segment (mean ramp 0.1·(i−3)); over a segment the ramp
    // adds 0.1·(k + 3) for its k-th row: 3 + 0.1·4.5 and 1 + 0.1·4.5 → mean 2.45.
    assert!((s[0] - 2.45).abs() < 1e-9, "{s:?}");
    assert!((s[1] - 4.9).abs() < 1e-9 && s[2] == 0.0);
    // A global baseline (all free rows) would have mixed in the ramp's 2 N·m of pose change.
    assert_eq!(signature(&cut(&tau, &[false; 40])), None);
}

#[test]
fn the_bias_fit_adds_the_mean_free_motion_residual() {
    let flags: Vec<bool> = (0..10).map(|i| i >= 8).collect();
    let rec = cut(&[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 9.0, 9.0], &flags);
    let sim = cut(&[0.5; 10], &flags);
    let r = free_residual(&rec, &sim).unwrap();
    assert!((r[0] - 0.5).abs() < 1e-12 && (r[1] - 1.0).abs() < 1e-12, "contact rows are left out: {r:?}");
    let fit = fit_bias([0.1; 6], &[[0.2, 0.0, 0.0, 0.0, 0.0, 0.0], [0.6, 0.0, 0.0, 0.0, 0.0, 0.0]]).unwrap();
    assert!((fit.residual_mean_nm[0] - 0.4).abs() < 1e-12 && (fit.residual_std_nm[0] - 0.2).abs() < 1e-12);
    assert!((fit.after_nm[0] - 0.5).abs() < 1e-12 && (fit.after_nm[1] - 0.1).abs() < 1e-12);
    assert!(fit_bias([0.0; 6], &[]).is_none());
}

#[test]
fn the_unit_spread_recovers_each_units_own_optimum() {
    // Response R_u(θ) = k_u e^{αθ} with α = 0.5; unit optima θ_u = ln(T_u / k_u) / α.
    let alpha: f64 = 0.5;
    let k = [1.0, 2.0, 4.0];
    let t = [2.0, 2.0, 2.0];
    let delta: f64 = 0.3;
    let at_best: Vec<Option<f64>> = k.iter().map(|&k| Some(k)).collect();
    let at_step: Vec<Option<f64>> = k.iter().map(|&k| Some(k * (alpha * delta).exp())).collect();
    let (sd, a) = unit_spread(&t, &at_best, &at_step, delta).unwrap();
    let theta: Vec<f64> = k.iter().zip(&t).map(|(k, t)| (t / k).ln() / alpha).collect();
    let m = theta.iter().sum::<f64>() / 3.0;
    let want = (theta.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 3.0).sqrt();
    assert!((a - alpha).abs() < 1e-9 && (sd - want).abs() < 1e-9, "{sd} {a}");
    // Insensitive responses or fewer than two units: no spread.
    assert!(unit_spread(&t, &at_best, &at_best, delta).is_none());
    assert!(unit_spread(&t[..1], &at_best[..1], &at_step[..1], delta).is_none());
    // The controller objective is 1 at its reference.
    assert!((cutbench::sim2real::calibrate::free_motion_loss(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-12);
    assert!((cutbench::sim2real::calibrate::free_motion_loss(&[0.5, 2.0, 6.0], &[1.0, 2.0, 3.0]) - 3.5 / 3.0).abs() < 1e-12);
    // The loss: exact units cost 0, a missing or negative response costs 4.
    assert_eq!(loss(&[("a".into(), 2.0, Some(2.0))]), 0.0);
    assert_eq!(loss(&[("a".into(), 2.0, None), ("b".into(), 2.0, Some(-1.0))]), 4.0);
}

fn link(from: &Path, to: &Path) {
    std::fs::create_dir_all(to.parent().unwrap()).unwrap();
    std::os::unix::fs::symlink(from, to).unwrap();
}

#[test]
fn calibrate_runs_end_to_end_and_writes_a_usable_specimen_folder_and_scenario() {
    let real = common::real_root();
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("real");
    // Two bags: LVL 3/16 (with its F/T files) and Maple 1/4.
    for (c, r) in [(1, 1), (6, 1)] {
        link(&real.join(format!("robot_data/cut_{c}/cut_{c}_{r}.bag")), &root.join(format!("robot_data/cut_{c}/cut_{c}_{r}.bag")));
    }
    link(&real.join("ft_sensor_data/cut_1"), &root.join("ft_sensor_data/cut_1"));
    let out = d.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["calibrate", "--no-progress", "--reps", "1", "--max-iters", "2", "--gap-repetitions", "0", "--real"])
        .arg(&root)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "lvl.toml",
        "maple.toml",
        "oak.toml",
        "birch.toml",
        "hardwood.toml",
        "calibration/calibration.json",
        "calibration/calibration.md",
        "calibration/replay_torque.png",
        "calibration/scenario.toml",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("calibration/calibration.json")).unwrap()).unwrap();
    assert_eq!(c["bags"], 2);
    let objectives: Vec<(&str, &str)> = c["materials"].as_array().unwrap().iter().map(|m| (m["material"].as_str().unwrap(), m["objective"].as_str().unwrap())).collect();
    assert_eq!(objectives, [("LVL", "ft_force"), ("Maple", "joint_torque_signature")]);
    let k = &c["controller"];
    assert!(k["loss_after"].as_f64().unwrap() <= 1.0 + 1e-12, "the optimiser never returns worse than its start");
    // The calibrated scenario loads, reads the calibrated folder, and carries the fits.
    let plan = cutbench::sim::generate::Plan::load(&out.join("calibration/scenario.toml"), None).unwrap();
    assert_eq!(plan.scenario.specimens_dir, std::path::absolute(&out).unwrap());
    assert!((plan.scenario.controller.dls_damping - k["dls_damping_after"].as_f64().unwrap()).abs() < 1e-12);
    for j in 0..6 {
        let want = c["sensor"]["after_nm"][j].as_f64().unwrap();
        assert!((plan.scenario.sensor.torque_bias_nm[j].center() - want).abs() < 1e-9);
        let before = c["sensor"]["before_nm"][j].as_f64().unwrap() + c["sensor"]["residual_mean_nm"][j].as_f64().unwrap();
        assert!((before - want).abs() < 1e-9);
    }
    for m in c["materials"].as_array().unwrap() {
        let file = plan.catalogue.materials.iter().find(|x| x.name == m["material"].as_str().unwrap()).unwrap();
        let centre = file.contact.cutting_resistance_n_s_per_m2.center();
        let want = if m["adopted"].as_bool().unwrap() { m["cutting_resistance_after_n_s_per_m2"].as_f64() } else { m["cutting_resistance_before_n_s_per_m2"].as_f64() };
        assert!((centre - want.unwrap()).abs() < 1e-6 * centre, "{}: {centre} vs {want:?}", file.name);
        assert!(file.calibration.contains("cutbench calibrate"));
    }
}
