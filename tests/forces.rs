//! The blade force from the joint torques (`cutbench forces`): the estimator recovers a known
//! force applied to the simulated arm, recovers the simulator's own contact force from the
//! simulated torques, aligns a shifted F/T log, and on the real LVL cuts it holds out it agrees
//! with the fixture's F/T sensor (at one scale, with which the F/T comes mostly within its rated
//! range).

mod common;

use cutbench::robot::{Arm, Dynamics, Kinematics};
use cutbench::sim::generate::{generate, GenerateArgs, Plan};
use cutbench::sim::identified::TorqueModel;
use cutbench::sim2real::blade_force::{self, align, estimator::BladeForceEstimator, ForceError};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn no_friction_no_offset(t: &TorqueModel) -> TorqueModel {
    TorqueModel { offset_nm: [0.0; 6], viscous_nm_s_per_rad: [0.0; 6], coulomb_nm: [0.0; 6], ..t.clone() }
}

#[test]
fn a_known_force_on_the_simulated_blade_is_recovered_from_the_held_torques() {
    let plan = Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    let torque = plan.scenario.controller.identified.as_ref().and_then(|r| r.model()).unwrap().torque.clone();
    let est = BladeForceEstimator::new(Dynamics::new(&plan.robot).unwrap(), Kinematics::new(&plan.robot).unwrap(), no_friction_no_offset(&torque));
    let q0 = plan.scenario.start.joint_positions_rad;
    for on_blade in [[6.0, -9.0, 14.0], [-20.0, 5.0, 0.0], [0.0, 0.0, -25.0]] {
        // Hold the pose with a stiff PD plus gravity compensation while the force acts.
        let mut arm = Arm::new(&plan.robot, &q0, 0.001, 4);
        arm.step(&[0.0; 6], [0.0; 3], [0.0; 3]);
        arm.set_q(&q0);
        // Gains from each joint's inertia (5 Hz, critically damped; the damping is the solver's
        // implicit one, which a settled arm does not feel).
        let inertia = arm.joint_inertia();
        let w = 2.0 * std::f64::consts::PI * 5.0;
        arm.set_joint_damping(&inertia.map(|i| 2.0 * i * w));
        let mut tau = [0.0; 6];
        for _ in 0..4000 {
            let (q, g) = (arm.q(), arm.gravity_torque());
            tau = std::array::from_fn(|j| g[j] + inertia[j] * w * w * (q0[j] - q[j]));
            arm.step(&tau, on_blade, [0.0; 3]);
        }
        let q = arm.q();
        assert!(arm.qd().iter().all(|v| v.abs() < 1e-3), "settled: {:?}", arm.qd());
        let model = est.model_torque_nm(&q, &[0.0; 6], &[0.0; 6]);
        let r: [f64; 6] = std::array::from_fn(|j| tau[j] - model[j]);
        let f = est.force_from_residual(&q, &r, &[1.0; 6]);
        // The estimate is the force on the wood: the reaction to the force on the blade.
        for k in 0..3 {
            assert!((f[k] + on_blade[k]).abs() < 0.03 * 25.0, "applied {on_blade:?} on the blade, estimated {f:?} on the wood");
        }
    }
}

#[test]
fn the_simulators_contact_force_is_recovered_from_its_torques() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("syn");
    generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: out.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    let (est, prov) = blade_force::estimator_for(&root().join("scenarios/smoke.toml")).unwrap();
    let ds = cutbench::dataset::load_root(&out).unwrap();
    let (r, forces) = blade_force::report(&est, &prov, &ds).unwrap();
    assert!(r.scale.is_none() && r.ft_cuts.is_empty() && r.ft_rated_range.is_none(), "a synthetic root has no F/T files");
    assert_eq!(forces.len(), ds.cuts.len());
    for (f, c) in forces.iter().zip(&ds.cuts) {
        assert_eq!(f.force_n.len(), c.len(), "one force per row");
    }
    for p in &r.specimens {
        let t = p.truth.as_ref().expect("contact.csv read");
        assert!(t.contact_rows > 5, "{t:?}");
        assert!(t.level_error_pct.abs() < 30.0, "cut_{}: level {t:?}", p.specimen);
        assert!(t.correlation > 0.7, "cut_{}: correlation {t:?}", p.specimen);
        assert!(p.free_mean_n < 0.5 * t.truth_mean_n, "the free-motion floor is well below contact: {p:?}");
        // The blade presses the wood down by the face force, μ_v times the in-plane force, and
        // the estimate says so: the vertical share of its mean vector on flagged rows follows
        // the episodes' sampled μ_v.
        let ratios: Vec<f64> = ds.cuts.iter().filter(|c| c.specimen == p.specimen).map(|c| common::episode_face_ratio(&c.path)).collect();
        let want = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let [x, y, z] = p.flagged_mean_vector_n;
        assert!((-z / x.hypot(y) - want).abs() < 0.15, "cut_{}: sampled face ratio {want:.2}, mean force on the wood {:?}", p.specimen, p.flagged_mean_vector_n);
    }
    // Files: one CSV per cut with a header and one line per row.
    let written = blade_force::write(&dir.path().join("forces"), &r, &forces).unwrap();
    assert!(written.iter().any(|p| p.ends_with("forces_per_specimen.png")));
    let c = &ds.cuts[0];
    let text = std::fs::read_to_string(dir.path().join("forces/forces").join(format!("{}.csv", c.name()))).unwrap();
    assert_eq!(text.lines().next(), Some("time_s,fx_n,fy_n,fz_n,force_n"));
    assert_eq!(text.lines().count(), c.len() + 1);
}

#[test]
fn a_shifted_force_log_is_aligned_at_its_offset() {
    // Robot rows at 10 Hz with jitter; a contact bump at 6.2 s; the F/T log starts 3.7 s earlier.
    let time_s: Vec<f64> = (0..150).map(|k| k as f64 * 0.1 + 0.004 * ((k * 7) % 5) as f64).collect();
    let bump = |t: f64| {
        if (6.2..7.4).contains(&t) {
            15.0 + 5.0 * (t - 6.2)
        } else if (11.0..11.6).contains(&t) {
            8.0
        } else {
            0.3
        }
    };
    let mag: Vec<f64> = time_s.iter().map(|&t| bump(t)).collect();
    let windows: Vec<(f64, f64)> = (0..200).map(|w| w as f64 * 0.1 + 0.05 - 3.7).map(|t| (bump(t) + 0.1 * (t * 3.0).sin(), if bump(t) > 1.0 { 5.0 } else { 0.2 })).collect();
    let a = align::align(&windows, &time_s, &mag).unwrap();
    assert!((a.offset_s - (-3.7)).abs() <= 0.1 + 1e-9, "{a:?}");
    assert!(a.ncc > 0.95, "{a:?}");
    assert_eq!(align::window_at(&a, windows.len(), 6.5).map(|k| align::is_contact(&windows[k])), Some(true));
    assert!(align::align(&windows[..10], &time_s, &mag).is_none(), "too little overlap");
}

#[test]
fn a_scenario_without_an_identified_arm_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/smoke.toml")).unwrap();
    let text: String = text.lines().filter(|l| !l.starts_with("identified =")).map(|l| format!("{l}\n")).collect();
    std::fs::create_dir_all(dir.path().join("scenarios")).unwrap();
    for sub in ["robots", "specimens"] {
        std::os::unix::fs::symlink(root().join(sub), dir.path().join(sub)).unwrap();
    }
    let p = dir.path().join("scenarios/hand.toml");
    std::fs::write(&p, text).unwrap();
    let e = blade_force::estimator_for(&p).unwrap_err();
    assert!(matches!(e, ForceError::NoTorqueModel { .. }), "{e}");
    assert!(e.to_string().contains("hand.toml") && e.to_string().contains("identified"), "{e}");
}

fn real_report() -> blade_force::ForceReport {
    let (est, prov) = blade_force::estimator_for(&root().join("scenarios/paper_twin.toml")).unwrap();
    let ds = cutbench::dataset::load_root(&common::real_root()).unwrap();
    blade_force::report(&est, &prov, &ds).unwrap().0
}

#[test]
fn on_held_out_real_lvl_cuts_the_estimate_follows_the_fixture_sensor() {
    let r = real_report();
    let scale = r.scale.as_ref().expect("the real root has F/T files with contact");
    assert!(scale.cuts >= 20, "{scale:?}");
    // The torques carry well under the F/T force (the joint-torque sensing sees about half).
    assert!((1.5..3.0).contains(&scale.value), "{scale:?}");
    let held = r.ft_held_out.as_ref().unwrap();
    assert!(held.cuts_aligned >= 20 && held.cuts_not_aligned <= 3, "{held:?}");
    assert!(held.level_error_pct.abs() < 20.0, "{held:?}");
    assert!(held.ncc_median > 0.8, "{held:?}");
    assert!(held.onset_delay_mean_abs_s < 0.2 && held.events >= 30, "{held:?}");
    // As recorded, the F/T reads beyond its sensor's rated range in nearly every log (measured:
    // 9,914 samples in 63 of 64); at the force the joint torques carry, in few (353 in 24).
    let rr = r.ft_rated_range.as_ref().unwrap();
    assert!(rr.files >= 50 && rr.beyond_as_recorded.1 as f64 > 0.9 * rr.files as f64, "{rr:?}");
    assert!(rr.beyond_at_scale.1 < rr.files / 2 && rr.beyond_at_scale.0 * 10 < rr.beyond_as_recorded.0, "{rr:?}");
    // Only LVL files hold cutting forces; the fitted cuts are odd repetitions only.
    assert!(r.ft_cuts.iter().all(|c| c.cut.starts_with("cut_1_") || c.cut.starts_with("cut_2_") || c.cut.starts_with("cut_3_") || c.cut.starts_with("cut_4_") || c.cut.starts_with("cut_5_")));
    assert!(r.ft_cuts.iter().all(|c| c.fitted == (c.cut.rsplit('_').next().unwrap().parse::<u32>().unwrap() % 2 == 1)));
    // Thick LVL carries more force than thin, on the estimate alone (no F/T used).
    let flagged = |s: u32| r.specimens.iter().find(|p| p.specimen == s).unwrap().flagged_scaled_mean_n;
    assert!(flagged(4) > 1.5 * flagged(1) && flagged(5) > 1.5 * flagged(1), "{:?}", r.specimens);
    assert!(r.specimens.iter().all(|p| p.flagged_mean_n > 2.0 * p.free_mean_n), "contact stands out of the floor everywhere");
    // The real blade presses the wood down as well as along the feed: a vertical component of at
    // least a third of the horizontal one on every specimen (the simulator's face force, `contact.face_force_ratio`).
    for p in &r.specimens {
        let [x, y, z] = p.flagged_mean_vector_n;
        assert!(z < -0.33 * x.hypot(y), "cut_{}: mean force on the wood {:?}", p.specimen, p.flagged_mean_vector_n);
    }
}

#[test]
fn a_corrupt_force_file_is_an_error_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let real = common::real_root();
    // A root with one real cut and its F/T file, whose line 40 is broken.
    let cut = dir.path().join("data/cut_2/cut_2_1");
    std::fs::create_dir_all(&cut).unwrap();
    for j in 1..=6 {
        std::fs::copy(real.join(format!("data/cut_2/cut_2_1/joint_{j}.csv")), cut.join(format!("joint_{j}.csv"))).unwrap();
    }
    let ft = dir.path().join("ft_sensor_data/cut_2");
    std::fs::create_dir_all(&ft).unwrap();
    std::fs::copy(real.join("ft_sensor_data/cut_2/cut_2_1.csv"), ft.join("cut_2_1.csv")).unwrap();
    common::replace_line(&ft.join("cut_2_1.csv"), 40, "0.1,abc,0.3,0,0,0,0,0");
    let (est, prov) = blade_force::estimator_for(&root().join("scenarios/paper_twin.toml")).unwrap();
    let ds = cutbench::dataset::load_root(dir.path()).unwrap();
    let e = blade_force::report(&est, &prov, &ds).unwrap_err().to_string();
    assert!(e.contains("cut_2_1.csv") && e.contains("40"), "{e}");
}

#[test]
fn the_real_thick_lvl_cuts_take_several_passes_and_bear_on_the_blade_while_it_backs_out() {
    // The real passes from the aligned fixture log (`compare`'s passes section): 3/16 in LVL is
    // cut in about one event with the blade moving forward; 3/8 and 7/16 in take two to three or
    // more, and a large share of their contact rows has the blade moving back with a force near
    // the forward one (measured: 2.62 / 3.08 events, 0.43 / 0.52 of the rows, 22.7 / 23.3 N
    // against 25 / 31 N).
    let (est, _) = blade_force::estimator_for(&root().join("scenarios/paper_twin.toml")).unwrap();
    let ds = cutbench::dataset::load_root(&common::real_root()).unwrap();
    let plan = cutbench::sim::plan::Plan::load(&root().join("scenarios/paper_twin.toml"), None).unwrap();
    let kin = cutbench::robot::Kinematics::new(&plan.robot).unwrap();
    let p = cutbench::sim2real::passes::real_passes(&blade_force::estimate_root(&est, &ds).0, &kin, &ds).unwrap();
    let s = |k: u32| cutbench::sim::passes::stats(&p[&k]).unwrap();
    assert_eq!(p.keys().copied().collect::<Vec<_>>(), vec![1, 2, 3, 4, 5], "only LVL has cutting force in its F/T logs");
    assert!(s(1).events_per_cut < 1.6 && s(1).back_share.unwrap() < 0.15, "{:?}", s(1));
    for k in [4, 5] {
        let t = s(k);
        assert!(t.events_per_cut > 2.3 && t.first_to_last_s.unwrap() > 4.0, "{k}: {t:?}");
        assert!(t.back_share.unwrap() > 0.35, "{k}: {t:?}");
        assert!(t.force_back_n.unwrap() > 0.6 * t.force_forward_n.unwrap(), "{k}: {t:?}");
    }
}
