//! Issue 8: the arm identified from its recordings. The firmware model (command conditioning,
//! the redundancy rule), the inverse dynamics, and the identification itself on data simulated
//! with known parameters (firmware map, servo lag, payload, offsets, friction); the shipped
//! identified file loads and drives the simulator; bad or missing bags are clear errors.

use cutbench::robot::dynamics::GRAVITY_M_PER_S2;
use cutbench::robot::{Arm, Dynamics, Kinematics, RobotModel, RobotSpec};
use cutbench::sim::firmware::{joint_speeds, FirmwareParams, ServoParams, TwistFilter};
use cutbench::sim::identified::TorqueModel;
use cutbench::sim2real::bag::JointState;
use cutbench::sim2real::identify::data::IdCut;
use cutbench::sim2real::identify::firmware_fit::{self, Map};
use cutbench::sim2real::identify::{servo_fit, torque_fit};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn model() -> RobotModel {
    RobotModel::load(&RobotSpec::default(), &root().join("scenarios")).unwrap()
}

/// The mean first joint state of the real bags.
const Q0: [f64; 6] = [4.337, 3.221, 2.055, 5.444, 2.308, -0.544];

fn truth() -> FirmwareParams {
    FirmwareParams {
        loop_period_s: 0.01,
        dead_time_s: 0.04,
        lag_s: 0.07,
        gain_xy: 0.8,
        gain_z_down: 0.75,
        gain_z_up: 0.45,
        gain_angular: 0.35,
        dead_band_linear_m_per_s: 0.004,
        dead_band_angular_rad_per_s: 0.05,
        damping: 0.03,
        singular_threshold: 0.03,
        yaw_hold: 0.8,
        yaw_follow_j1: -0.35,
    }
}

#[test]
fn the_command_filter_has_the_dead_band_gain_delay_and_lag_it_is_given() {
    let p = truth();
    let mut f = TwistFilter::new(&p);
    // A step of 0.05 m/s in −y and 0.3 rad/s about tool x at t = 0.
    let cmd = [0.0, -0.05, 0.0, 0.3, 0.0, 0.0];
    let mut out = Vec::new();
    for _ in 0..200 {
        out.push(f.step(&cmd));
    }
    // Nothing before the dead time (4 loops), then a first-order rise to gain × (|u| − dead band).
    assert_eq!(out[2][1], 0.0);
    let final_y = out[199][1];
    assert!((final_y - (-0.8 * (0.05 - 0.004))).abs() < 1e-6, "steady y {final_y}");
    assert!((out[199][3] - 0.35 * (0.3 - 0.05)).abs() < 1e-6);
    // One lag after the dead time: 63 % of the way.
    let k = ((0.04 + 0.07) / 0.01) as usize;
    let frac = out[k][1] / final_y;
    assert!((frac - 0.632).abs() < 0.08, "fraction after one lag {frac}");
    // Up and down differ.
    let up = p.condition(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0])[2];
    let down = p.condition(&[0.0, 0.0, -0.1, 0.0, 0.0, 0.0])[2];
    assert!((up - 0.45 * 0.096).abs() < 1e-12 && (down + 0.75 * 0.096).abs() < 1e-12);
}

#[test]
fn the_redundancy_rule_realises_the_translation_holds_the_tilt_and_yaws_by_its_rule() {
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    let mut p = truth();
    p.damping = 0.0;
    p.singular_threshold = 0.0;
    let big = [1e9; 6];
    for v in [[0.0, -0.05, 0.0], [0.03, 0.0, 0.0], [0.0, 0.0, 0.02], [0.02, -0.03, -0.01]] {
        let qd = joint_speeds(&p, &kin, &Q0, &[v[0], v[1], v[2], 0.0, 0.0, 0.0], &big);
        let (f, j) = kin.tool_frame_and_jacobian(&Q0);
        let tw: Vec<f64> = (0..6).map(|r| (0..6).map(|c| j[r][c] * qd[c]).sum()).collect();
        for a in 0..3 {
            assert!((tw[a] - v[a]).abs() < 1e-9, "translation {a}: {} vs {}", tw[a], v[a]);
        }
        // Tool-frame angular velocity: tilt (x, y) held, yaw not.
        let w: Vec<f64> = (0..3).map(|a| (0..3).map(|b| f.rotation[b][a] * tw[3 + b]).sum()).collect();
        assert!(w[0].abs() < 1e-9 && w[1].abs() < 1e-9, "tilt rate {w:?}");
        // Joint 6 = 0.8 × the yaw-holding speed − 0.35 q̇1.
        let mut hold = p.clone();
        hold.yaw_hold = 1.0;
        hold.yaw_follow_j1 = 0.0;
        let qh = joint_speeds(&hold, &kin, &Q0, &[v[0], v[1], v[2], 0.0, 0.0, 0.0], &big);
        assert!((qd[5] - (0.8 * qh[5] - 0.35 * qh[0])).abs() < 1e-9);
        assert!(qd.iter().zip(&qh).take(5).all(|(a, b)| (a - b).abs() < 1e-12), "joints 1–5 do not depend on the yaw rule");
    }
    // Speed limits scale every joint together.
    let lim = [0.01; 6];
    let qd = joint_speeds(&p, &kin, &Q0, &[0.0, -0.05, 0.0, 0.0, 0.0, 0.0], &lim);
    assert!(qd.iter().all(|v| v.abs() <= 0.01 + 1e-12) && qd.iter().any(|v| (v.abs() - 0.01).abs() < 1e-12));
}

#[test]
fn inverse_dynamics_at_rest_equals_the_physics_engines_gravity_torque() {
    // Two independent computations: recursive Newton–Euler on the URDF, and rapier's bodies.
    let m = model();
    let d = Dynamics::new(&m).unwrap();
    for q in [Q0, [4.8047, 2.9248, 1.0020, 4.2032, 1.4458, 1.3233]] {
        let mut arm = Arm::new(&m, &q, 0.001, 4);
        arm.step(&[0.0; 6], [0.0; 3], [0.0; 3]);
        arm.set_q(&q);
        let g = arm.gravity_torque();
        let t = d.inverse_dynamics(&q, &[0.0; 6], &[0.0; 6], GRAVITY_M_PER_S2);
        for j in 0..6 {
            assert!((g[j] - t[j]).abs() < 2e-3, "joint {}: rapier {} vs RNEA {}", j + 1, g[j], t[j]);
        }
        // The regressor reproduces the payload's share.
        let fr = d.frames(&q);
        let b = d.bodies.iter().position(|b| b.name == "saw_fixture").unwrap();
        let y = d.gravity_regressor(&fr, b, GRAVITY_M_PER_S2);
        let body = &d.bodies[b];
        let theta = [body.mass_kg, body.mass_kg * body.com_m.x, body.mass_kg * body.com_m.y, body.mass_kg * body.com_m.z];
        let without = m.clone().with_payload("saw_fixture", 1e-9, [0.0; 3]).unwrap();
        let t0 = Dynamics::new(&without).unwrap().inverse_dynamics(&q, &[0.0; 6], &[0.0; 6], GRAVITY_M_PER_S2);
        for j in 0..6 {
            let share: f64 = (0..4).map(|k| y[j][k] * theta[k]).sum();
            assert!((t[j] - t0[j] - share).abs() < 1e-6, "joint {} payload share", j + 1);
        }
    }
    // Moving: inertia makes the torque differ from the static one by M q̈.
    let moving = d.inverse_dynamics(&Q0, &[0.0; 6], &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 3]);
    assert!(moving[0] > 0.1, "joint-1 inertia about the vertical axis must be positive: {}", moving[0]);
}

/// Joystick-like commands for `secs` seconds: held segments on y (mostly), x, ±z and tilt.
fn commands(rng: &mut StdRng, secs: f64) -> Vec<(f64, [f64; 6])> {
    let mut out = Vec::new();
    let mut t = 1.0;
    let mut dir = -1.0;
    while t < secs - 1.0 {
        let len = rng.random_range(0.3..1.5);
        let mut c = [0.0; 6];
        match rng.random_range(0..10) {
            0..=4 => {
                c[1] = dir * rng.random_range(0.02..0.08);
                dir = -dir;
            }
            5 => c[0] = rng.random_range(-0.06..0.06),
            6 => c[2] = rng.random_range(0.02..0.07),
            7 => c[2] = -rng.random_range(0.02..0.07),
            8 => c[3 + rng.random_range(0..2)] = rng.random_range(-0.4..0.4),
            _ => {}
        }
        let steps = (len / 0.01) as usize;
        for k in 0..steps {
            out.push((t + k as f64 * 0.01, c));
        }
        t += len;
    }
    out.push((t, [0.0; 6]));
    out
}

/// A cut simulated with known firmware, servo and torque models.
fn synthetic_cut(fw: &FirmwareParams, servo: &ServoParams, torque: &TorqueModel, dyn_true: &Dynamics, kin: &Kinematics, vl: &[f64; 6], rep: u32, seed: u64) -> IdCut {
    let mut rng = StdRng::seed_from_u64(seed);
    let secs = 14.0;
    // Start poses spread over the wrist and elbow, so that gravity excites the payload.
    let q0: [f64; 6] = std::array::from_fn(|j| Q0[j] + if (1..5).contains(&j) { rng.random_range(-0.35..0.35) } else { 0.0 });
    let ref_t: Vec<f64> = (0..(secs / 0.1) as usize).map(|k| k as f64 * 0.1).collect();
    let mut cut = IdCut {
        specimen: 1,
        repetition: rep,
        path: PathBuf::from(format!("cut_1_{rep}.bag")),
        commands: commands(&mut rng, secs),
        ref_q: vec![q0; ref_t.len()],
        ref_p: Vec::new(),
        ref_r: Vec::new(),
        ref_t,
        states: Vec::new(),
        contact_window: None,
    };
    cut.ref_q = firmware_fit::open_loop(&Map::Identified(fw.clone()), &cut, kin, vl);
    (cut.ref_p, cut.ref_r) = cut
        .ref_q
        .iter()
        .map(|q| {
            let f = kin.tool(q);
            (f.position, f.rotation)
        })
        .unzip();
    // The servo at 1 ms: delayed, lagged reference (linear between references) through the
    // stiction band.
    let dt = 0.001;
    let n = (secs / dt) as usize;
    let mut y = q0;
    let mut held = q0;
    let mut traj = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 * dt;
        let mut r = [0.0; 6];
        for j in 0..6 {
            let td = (t - servo.delay_s[j]).max(0.0);
            let k = ((td / 0.1).floor() as usize).min(cut.ref_t.len() - 2);
            let f = ((td - cut.ref_t[k]) / 0.1).clamp(0.0, 1.0);
            r[j] = (1.0 - f) * cut.ref_q[k][j] + f * cut.ref_q[k + 1][j];
            y[j] += (1.0 - (-dt / servo.lag_s[j]).exp()) * (r[j] - y[j]);
            held[j] = cutbench::sim::firmware::play(held[j], y[j], servo.play_rad[j]);
        }
        traj.push(held);
    }
    // Joint states every 0.1 s (offset 0.05 s), torque from the true dynamics + offset + friction.
    let at = |t: f64| traj[((t / dt) as usize).min(n - 1)];
    for k in 1..(secs / 0.1) as usize - 1 {
        let t = k as f64 * 0.1 + 0.05;
        let (a, q, b) = (at(t - 0.1), at(t), at(t + 0.1));
        let qd: [f64; 6] = std::array::from_fn(|j| (b[j] - a[j]) / 0.2);
        let qdd: [f64; 6] = std::array::from_fn(|j| (b[j] - 2.0 * q[j] + a[j]) / 0.01);
        let tau = dyn_true.inverse_dynamics(&q, &qd, &qdd, GRAVITY_M_PER_S2);
        let f = torque.friction_nm(&qd);
        let effort = std::array::from_fn(|j| tau[j] + torque.offset_nm[j] + f[j] + 0.01 * rng.random_range(-1.0..1.0));
        cut.states.push(JointState { time_s: t, position_rad: q, velocity_rad_per_s: qd, effort_nm: effort });
    }
    cut
}

#[test]
fn identification_recovers_known_firmware_servo_and_torque_parameters() {
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    let vl = m.velocity_limit_rad_per_s;
    let fw = truth();
    let servo = ServoParams { delay_s: [0.0, 0.02, 0.015, 0.01, 0.01, 0.0], lag_s: [0.1, 0.06, 0.05, 0.06, 0.05, 0.08], play_rad: [0.002, 0.001, 0.0015, 0.0035, 0.003, 0.004] };
    let torque = TorqueModel {
        payload_link: "saw_fixture".into(),
        payload_mass_kg: 1.55,
        payload_com_m: [0.01, 0.0, -0.14],
        offset_nm: [-0.2, 0.9, 0.1, -1.2, 0.3, -0.9],
        offset_spread_nm: [0.0; 6],
        viscous_nm_s_per_rad: [0.0, 0.4, 0.5, 0.1, 0.05, 0.03],
        coulomb_nm: [0.06, 0.0, 0.0, 0.0, 0.03, 0.01],
        coulomb_speed_rad_per_s: 0.01,
    };
    let true_model = m.clone().with_payload("saw_fixture", torque.payload_mass_kg, torque.payload_com_m).unwrap();
    let dyn_true = Dynamics::new(&true_model).unwrap();
    let cuts: Vec<IdCut> = (1..=12).map(|r| synthetic_cut(&fw, &servo, &torque, &dyn_true, &kin, &vl, r, 100 + r as u64)).collect();
    let train: Vec<&IdCut> = cuts.iter().filter(|c| c.repetition % 2 == 1).collect();
    let test: Vec<&IdCut> = cuts.iter().filter(|c| c.repetition % 2 == 0).collect();

    let fit = firmware_fit::fit(&train, &test, &m, 0.02, 300, &|_| {}).unwrap();
    let p = &fit.params;
    let close = |name: &str, got: f64, want: f64, tol: f64| assert!((got - want).abs() <= tol, "{name}: fitted {got}, true {want}");
    close("dead_time_s", p.dead_time_s, fw.dead_time_s, 0.01);
    close("lag_s", p.lag_s, fw.lag_s, 0.01);
    close("gain_xy", p.gain_xy, fw.gain_xy, 0.02);
    close("gain_z_down", p.gain_z_down, fw.gain_z_down, 0.03);
    close("gain_z_up", p.gain_z_up, fw.gain_z_up, 0.03);
    close("dead_band_linear", p.dead_band_linear_m_per_s, fw.dead_band_linear_m_per_s, 0.002);
    close("gain_angular", p.gain_angular, fw.gain_angular, 0.05);
    close("yaw_hold", p.yaw_hold, fw.yaw_hold, 0.03);
    close("yaw_follow_j1", p.yaw_follow_j1, fw.yaw_follow_j1, 0.03);
    // The identified structure explains the held-out reference speeds (the data have no
    // angular-command-free ambiguity): R² ≥ 0.99 on every joint.
    assert!(fit.redundancy.identified.r2.iter().all(|r| *r > 0.99), "R² {:?}", fit.redundancy.identified.r2);
    // And it beats the hand-set map on the wrist, open loop over whole held-out cuts.
    let ident = firmware_fit::open_loop_error(&Map::Identified(p.clone()), &test, &m);
    assert!(ident.pooled_rmse_rad.iter().all(|e| *e < 0.02), "identified open-loop RMSE {:?}", ident.pooled_rmse_rad);

    let s = servo_fit::fit(&train, &test, 200).unwrap();
    for j in 0..6 {
        close(&format!("servo delay + lag j{}", j + 1), s.params.delay_s[j] + s.params.lag_s[j], servo.delay_s[j] + servo.lag_s[j], 0.012);
        assert!(s.rmse_rad[j] < 0.5 * s.rmse_no_lag_rad[j], "servo j{} RMSE {} vs no lag {}", j + 1, s.rmse_rad[j], s.rmse_no_lag_rad[j]);
        close(&format!("servo stiction band j{}", j + 1), s.params.play_rad[j], servo.play_rad[j], 0.0006);
        assert!(s.rmse_rad[j] < s.rmse_without_play_rad[j], "servo j{}: the band lowers the held-out error ({} vs {})", j + 1, s.rmse_rad[j], s.rmse_without_play_rad[j]);
    }

    let nominal = Dynamics::new(&m).unwrap();
    let t = torque_fit::fit(&train, &test, &nominal, "saw_fixture", [0.0; 6]).unwrap();
    close("payload mass", t.model.payload_mass_kg, torque.payload_mass_kg, 0.05);
    for j in 0..6 {
        close(&format!("viscous j{}", j + 1), t.model.viscous_nm_s_per_rad[j], torque.viscous_nm_s_per_rad[j], 0.05);
        assert!(t.rmse_after_nm[j] < 0.05, "held-out torque RMSE j{} {}", j + 1, t.rmse_after_nm[j]);
        assert!(t.rmse_after_nm[j] < t.rmse_before_nm[j], "the fit must beat the URDF without offsets on j{}", j + 1);
    }
}

#[test]
fn the_shipped_identified_file_loads_and_drives_the_simulator() {
    use cutbench::sim::generate::Plan;
    use cutbench::sim::identified::IdentifiedModel;
    use cutbench::sim::scenario::IdentifiedRef;
    let file = root().join("robots/kinova_j2n6s300_saw/identified_aml.toml");
    let model = IdentifiedModel::from_file(&file).unwrap();
    assert!(model.provenance.cuts_held_out > 0 && model.provenance.cuts_fitted > 0);
    let plan = Plan::load(&root().join("scenarios/paper_twin.toml"), None).unwrap();
    match &plan.scenario.controller.identified {
        Some(IdentifiedRef::Loaded(m)) => assert_eq!(**m, model),
        other => panic!("paper_twin must load the identified model, got {other:?}"),
    }
    // The plant carries the identified payload.
    let fixture = plan.robot.urdf.links.iter().find(|l| l.name == "saw_fixture").unwrap();
    assert_eq!(fixture.inertial.mass.value, model.torque.payload_mass_kg);
    // Every episode's controller is the identified one, and it moves the firmware reference.
    let spec = &plan.specimens[0];
    let p = plan.scenario.sample_episode(&plan.catalogue, spec, 1);
    let ident = p.controller.identified.clone().expect("episode controller is identified");
    assert_eq!(ident.firmware, model.firmware);
    let kin = Kinematics::new(&plan.robot).unwrap();
    let mut ctrl = cutbench::sim::controller::Controller::new(p.controller.clone(), Q0, [0.1; 6], plan.robot.velocity_limit_rad_per_s, plan.robot.effort_limit_nm, 0.001);
    for _ in 0..1000 {
        ctrl.step(&kin, [0.0; 6], [0.0, -0.05, 0.0, 0.0, 0.0, 0.0], Q0, [0.0; 6], 0.001);
    }
    let q = ctrl.firmware_reference().unwrap();
    let moved = kin.tool(&q).position[1] - kin.tool(&Q0).position[1];
    // 1 s of −0.05 m/s: gain × (0.05 − dead band) × (1 s − dead time − lag), roughly.
    let expect = -model.firmware.gain_xy * (0.05 - model.firmware.dead_band_linear_m_per_s) * (1.0 - model.firmware.dead_time_s - model.firmware.lag_s);
    assert!((moved - expect).abs() < 0.004, "tool moved {moved} m in y, expected about {expect}");
}

#[test]
fn bad_or_missing_bags_are_clear_errors() {
    use cutbench::sim::scenario::Scenario;
    use cutbench::sim2real::bag::{write_bag, Bag};
    use cutbench::sim2real::identify::{identify, IdentifyArgs};
    let scenario_path = root().join("scenarios/paper_twin.toml");
    let scenario = Scenario::from_file(&scenario_path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let args = |real: PathBuf| IdentifyArgs { real, scenario: &scenario, scenario_path: scenario_path.clone(), out: dir.path().join("out"), max_iters: 5, progress: false };
    // No robot_data folder.
    let e = identify(&args(dir.path().join("nowhere"))).unwrap_err().to_string();
    assert!(e.contains("nowhere") && e.contains("robot_data"), "{e}");
    // A bag without the firmware's joint reference.
    let bags = dir.path().join("real/robot_data/cut_1");
    std::fs::create_dir_all(&bags).unwrap();
    let bag = Bag {
        commands: vec![(1.0, [0.0; 6])],
        joint_states: (0..3).map(|i| JointState { time_s: 1.0 + 0.1 * i as f64, position_rad: Q0, velocity_rad_per_s: [0.0; 6], effort_nm: [0.0; 6] }).collect(),
        joint_commands: Vec::new(),
    };
    write_bag(&bags.join("cut_1_1.bag"), &bag).unwrap();
    let e = identify(&args(dir.path().join("real"))).unwrap_err().to_string();
    assert!(e.contains("cut_1_1.bag") && e.contains("joint_command"), "{e}");
    // A bag that is not a bag.
    std::fs::write(bags.join("cut_1_1.bag"), b"not a bag").unwrap();
    let e = identify(&args(dir.path().join("real"))).unwrap_err().to_string();
    assert!(e.contains("cut_1_1.bag"), "{e}");
    // Only odd repetitions: nothing to hold out.
    let mut b2 = bag.clone();
    b2.joint_commands = (0..3).map(|i| (1.0 + 0.1 * i as f64, Q0)).collect();
    write_bag(&bags.join("cut_1_1.bag"), &b2).unwrap();
    let e = identify(&args(dir.path().join("real"))).unwrap_err().to_string();
    assert!(e.contains("even") && e.contains("odd"), "{e}");
}

#[test]
fn a_bag_round_trips_the_firmware_reference() {
    use cutbench::sim2real::bag::{read_bag, write_bag, Bag};
    let dir = tempfile::tempdir().unwrap();
    let bag = Bag {
        commands: vec![(1.0, [0.0, -0.05, 0.0, 0.0, 0.0, 0.0])],
        joint_states: vec![JointState { time_s: 1.0, position_rad: Q0, velocity_rad_per_s: [0.0; 6], effort_nm: [0.0; 6] }],
        joint_commands: vec![(1.0, Q0), (1.1, [4.3, 3.2, 2.0, 5.4, 2.3, -0.5])],
    };
    let p = dir.path().join("b.bag");
    write_bag(&p, &bag).unwrap();
    let back = read_bag(&p).unwrap();
    assert_eq!(back.joint_commands.len(), 2);
    for (a, b) in back.joint_commands.iter().zip(&bag.joint_commands) {
        assert!((a.0 - b.0).abs() < 1e-6);
        // Degrees as f32 on the wire.
        assert!(a.1.iter().zip(&b.1).all(|(x, y)| (x - y).abs() < 1e-5), "{:?} vs {:?}", a.1, b.1);
    }
}

#[test]
fn identification_of_the_real_bags_reads_the_firmware_reference() {
    // On a real bag: the firmware reference exists at 10 Hz and the servo follows it within a
    // degree (../shared/reference/kinova_firmware.md §3: 0.2–0.7° RMS).
    let real = std::env::var("CUTBENCH_REAL_DATA").map(PathBuf::from).unwrap_or_else(|_| root().join("../shared/datasets/aml_robot_cutting_dataset"));
    let path = real.join("robot_data/cut_4/cut_4_2.bag");
    assert!(path.is_file(), "the real dataset is missing: clone https://github.com/McGill-AML/aml_robot_cutting_dataset and set CUTBENCH_REAL_DATA (looked for {})", path.display());
    let bag = cutbench::sim2real::bag::read_bag(&path).unwrap();
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    let cut = cutbench::sim2real::identify::data::cut_from_bag(&bag, 4, 2, &path, &kin).unwrap();
    assert!(cut.ref_t.len() > 100);
    let dt = (cut.ref_t.last().unwrap() - cut.ref_t[0]) / (cut.ref_t.len() - 1) as f64;
    assert!((dt - 0.1).abs() < 0.005, "reference period {dt}");
    let mut se = [0.0; 6];
    let mut n = 0;
    for s in &cut.states {
        let k = cut.ref_t.partition_point(|t| *t <= s.time_s);
        if k == 0 || k >= cut.ref_t.len() {
            continue;
        }
        for j in 0..6 {
            se[j] += (cut.ref_q[k - 1][j] - s.position_rad[j]).powi(2);
        }
        n += 1;
    }
    for (j, v) in se.iter().enumerate() {
        let rms_deg = (v / n as f64).sqrt().to_degrees();
        assert!(rms_deg < 1.5, "joint {} follows its reference within {rms_deg}°", j + 1);
    }
    assert!(cut.contact_window.is_some(), "cut_4_2 has flagged rows");
}

#[test]
fn identify_on_the_real_bags_reproduces_the_shipped_file_with_any_thread_count() {
    use cutbench::sim::identified::IdentifiedModel;
    use cutbench::sim::scenario::Scenario;
    use cutbench::sim2real::identify::{identify, IdentifyArgs};
    let real = std::env::var("CUTBENCH_REAL_DATA").map(PathBuf::from).unwrap_or_else(|_| root().join("../shared/datasets/aml_robot_cutting_dataset"));
    assert!(real.join("robot_data").is_dir(), "the real dataset is missing: clone https://github.com/McGill-AML/aml_robot_cutting_dataset and set CUTBENCH_REAL_DATA (looked in {})", real.display());
    let scenario_path = root().join("scenarios/paper_twin.toml");
    let scenario = Scenario::from_file(&scenario_path).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let args = IdentifyArgs { real: real.clone(), scenario: &scenario, scenario_path, out: dir.path().to_path_buf(), max_iters: 150, progress: false };
    let run = |threads: usize| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| identify(&args).unwrap());
    let one = run(1);
    let two = run(2);
    assert_eq!(one.model.to_toml(), two.model.to_toml(), "same bytes whatever the thread count");
    let shipped = IdentifiedModel::from_file(&root().join("robots/kinova_j2n6s300_saw/identified_aml.toml")).unwrap();
    // Everything but the line naming the code version that produced it.
    let mut fitted = two.model.clone();
    fitted.provenance.produced_by = shipped.provenance.produced_by.clone();
    if real == root().join("../shared/datasets/aml_robot_cutting_dataset") {
        fitted.provenance.data = shipped.provenance.data.clone();
    }
    assert_eq!(fitted.firmware, shipped.firmware, "robots/kinova_j2n6s300_saw/identified_aml.toml is not what `cutbench identify` fits now: rerun it and copy OUT/identified.toml");
    assert_eq!(fitted.servo, shipped.servo);
    assert_eq!(fitted.torque, shipped.torque);
    // The held-out claims of the file hold: the identified reference beats the hand-set map on
    // every wrist joint, open loop over whole held-out cuts.
    let hand = &two.reference_held_out[1].1.pooled_rmse_rad;
    let ident = &two.reference_held_out[2].1.pooled_rmse_rad;
    for j in 3..6 {
        assert!(ident[j] < 0.6 * hand[j], "joint {}: identified {} vs hand-set {}", j + 1, ident[j], hand[j]);
    }
    // The figures are written and not blank.
    cutbench::sim2real::identify::write(dir.path(), &two, &args).unwrap();
    for f in ["reference_heldout.png", "torque_heldout.png", "reference_errors.png", "torque_errors.png", "identified.toml", "identify.md"] {
        let len = std::fs::metadata(dir.path().join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{f}: {len} bytes");
    }
}
