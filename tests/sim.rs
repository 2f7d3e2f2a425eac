//! The simulator: robot model (FK against the facts sheet, Jacobian against finite
//! differences, holding still under gravity with the torque sensor reading the gravity
//! torques), the blade contact (sign, magnitude, thickness scaling, completion, stall), data
//! files (bad inputs), and the generator (determinism across threads and shards, resume).

mod common;

use cutbench::robot::{Arm, Kinematics, RobotModel, RobotSpec};
use cutbench::sim::contact::{ContactSample, Cut, RodGeometry};
use cutbench::sim::generate::{generate, GenerateArgs};
use cutbench::sim::scenario::Scenario;
use cutbench::sim::specimen::{Catalogue, Material};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn model() -> RobotModel {
    RobotModel::load(&RobotSpec::default(), &root().join("scenarios")).unwrap()
}

/// cut_1_1 row 0 of the real data.
const Q_START: [f64; 6] = [4.336656, 3.368865, 2.313884, 5.291665, 2.561576, -1.065482];
/// The SRDF "Home" pose.
const Q_HOME: [f64; 6] = [4.8047, 2.9248, 1.0020, 4.2032, 1.4458, 1.3233];

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
}

#[test]
fn forward_kinematics_matches_the_facts_sheet() {
    // ../shared/reference/jaco2_j2n6s300.md §3.1 and §3.3 (which match the robot's own tool_pose).
    let kin = Kinematics::new(&model()).unwrap();
    let tool = kin.tool(&Q_START).position;
    assert!(close3(tool, [0.112, -0.389, 0.564], 0.002), "start tool point {tool:?}");
    let home = kin.tool(&Q_HOME).position;
    assert!(close3(home, [0.213, -0.257, 0.507], 0.003), "home tool point {home:?}");
    let candle = kin.tool(&[std::f64::consts::PI; 6]).position;
    assert!(close3(candle, [0.0, 0.259, 0.877], 0.002), "all-180° tool point {candle:?}");
    // The tool axis at the start pose points almost straight down: (0.012, −0.133, −0.991).
    let z = kin.tool(&Q_START).z_axis();
    assert!(close3(z, [0.012, -0.133, -0.991], 0.01), "tool z axis {z:?}");
}

#[test]
fn rapier_plant_and_k_model_agree_on_the_blade_pose() {
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    for q in [Q_START, Q_HOME, [4.0, 3.0, 2.0, 5.0, 2.0, -1.0]] {
        let arm = Arm::new(&m, &q, 0.001, 4);
        let (c, _) = arm.blade_frame();
        let k = kin.blade(&q).position;
        assert!(close3(c, k, 1e-4), "rapier {c:?} vs k {k:?}");
        let qa = arm.q();
        assert!((0..6).all(|i| (qa[i] - q[i]).abs() < 1e-5), "joint coordinates are the URDF angles");
    }
}

#[test]
fn tool_jacobian_matches_finite_differences() {
    let kin = Kinematics::new(&model()).unwrap();
    let j = kin.tool_jacobian(&Q_START);
    let h = 1e-6;
    for c in 0..6 {
        let mut qp = Q_START;
        let mut qm = Q_START;
        qp[c] += h;
        qm[c] -= h;
        let (p, m) = (kin.tool(&qp).position, kin.tool(&qm).position);
        for r in 0..3 {
            let fd = (p[r] - m[r]) / (2.0 * h);
            assert!((fd - j[r][c]).abs() < 1e-6, "J[{r}][{c}] = {} vs finite difference {fd}", j[r][c]);
        }
    }
}

/// The plant at the real start pose (masses settled by one step) and the controller of an
/// episode with the given command gains, at dt = 1 ms.
/// The arm of `m` at the start pose, at rest, stepped once (so its inertias are valid).
fn settled_arm(m: &RobotModel) -> Arm {
    settled_arm_at(m, cutbench::sim::scenario::DEFAULT_SOLVER_SUBSTEPS)
}

/// [`settled_arm`] with `substeps` solver substeps per step.
fn settled_arm_at(m: &RobotModel, substeps: usize) -> Arm {
    let mut arm = Arm::new(m, &Q_START, 0.001, substeps);
    arm.step(&[0.0; 6], [0.0; 3], [0.0; 3]);
    arm.set_q(&Q_START);
    arm
}

/// The shipped robot model with `spec`'s changes.
fn model_with(spec: RobotSpec) -> RobotModel {
    RobotModel::load(&spec, &root().join("scenarios")).unwrap()
}

fn arm_and_controller(gain: [f64; 6]) -> (Kinematics, Arm, cutbench::sim::controller::Controller, f64) {
    use cutbench::sim::controller::{Controller, ControllerSample};
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    let dt = 0.001;
    let mut arm = settled_arm(&m);
    let params = ControllerSample { gain, dead_time_s: 0.08, lag_s: 0.12, dls_damping: 0.02, servo_bandwidth_hz: 15.0, servo_damping_ratio: 1.0, pose_feedback_per_s: 2.0, identified: None };
    let ctrl = Controller::new(params, Q_START, arm.joint_inertia(), m.velocity_limit_rad_per_s, m.effort_limit_nm, dt);
    arm.set_joint_damping(&ctrl.damping());
    (kin, arm, ctrl, dt)
}

#[test]
fn the_arm_holds_still_under_gravity_and_reads_the_gravity_torques() {
    // One episode's controller and plant with a zero command for 1 s: no drift, and the
    // actuator torque equals the model's gravity torque (the torque sensor's true value).
    let (kin, mut arm, mut ctrl, dt) = arm_and_controller([0.77; 6]);
    let mut tau = [0.0; 6];
    for _ in 0..1000 {
        let (explicit, total) = ctrl.step(&kin, arm.gravity_torque(), [0.0; 6], arm.q(), arm.qd(), dt);
        tau = total;
        arm.step(&explicit, [0.0; 3], [0.0; 3]);
    }
    let q = arm.q();
    for i in 0..6 {
        assert!((q[i] - Q_START[i]).abs() < 1e-3, "joint {} drifted by {} rad", i + 1, q[i] - Q_START[i]);
    }
    let g = arm.gravity_torque();
    for i in 0..6 {
        assert!((tau[i] - g[i]).abs() < 0.02, "joint {}: torque {} vs gravity {}", i + 1, tau[i], g[i]);
    }
    // And the gravity torques are those of the facts sheet's static check (URDF model at row 0):
    // (0, −11.27, 7.88, 0.91, −0.09, 0) N·m.
    let expected = [0.0, -11.27, 7.88, 0.91, -0.09, 0.0];
    for i in 0..6 {
        assert!((g[i] - expected[i]).abs() < 0.05, "joint {}: gravity {} vs {}", i + 1, g[i], expected[i]);
    }
}

#[test]
fn the_controller_tracks_a_commanded_twist() {
    let (kin, mut arm, mut ctrl, dt) = arm_and_controller([0.77, 0.77, 0.31, 0.77, 0.77, 0.77]);
    let y0 = kin.tool(&arm.q()).position[1];
    let mut y_at_1s = 0.0;
    for step in 0..2000 {
        let (explicit, _) = ctrl.step(&kin, arm.gravity_torque(), [0.0, -0.05, 0.0, 0.0, 0.0, 0.0], arm.q(), arm.qd(), dt);
        arm.step(&explicit, [0.0; 3], [0.0; 3]);
        if step == 999 {
            y_at_1s = kin.tool(&arm.q()).position[1];
        }
    }
    let y2 = kin.tool(&arm.q()).position[1];
    // Steady state: 0.77 × 0.05 m/s along −y.
    let v = (y2 - y_at_1s) / 1.0;
    assert!((v + 0.77 * 0.05).abs() < 0.003, "tool speed {v} m/s, expected {}", -0.77 * 0.05);
    // The dead time and lag: 0.08 s of nothing, then a first-order lag of 0.12 s, so in the first
    // second the tool covers v (T − d − τ (1 − e^{−(T−d)/τ})) = 30.8 mm, not the 35.4 mm of the
    // dead time alone or the 38.5 mm of a perfect tracker.
    let (d, tau, v): (f64, f64, f64) = (0.08, 0.12, 0.77 * 0.05);
    let expected = v * ((1.0 - d) - tau * (1.0 - (-(1.0 - d) / tau).exp()));
    assert!(((y0 - y_at_1s) - expected).abs() < 0.002, "moved {:.4} m in the first second, a lag of {tau} s after {d} s gives {expected:.4}", y0 - y_at_1s);
}

#[test]
fn the_hand_set_controller_brings_a_knocked_tool_back_to_its_pose_reference() {
    // Holding still (zero command), the arm is knocked: j1 turned by 0.02 rad (about 1 cm at
    // the tool) and turned about the vertical. The servo and the pose feedback bring the tool back
    // to its position and orientation; a feedback of the wrong sign would drag the reference after
    // the knock instead (issue 15: the orientation feedback's sign flipped survived).
    let (kin, mut arm, mut ctrl, dt) = arm_and_controller([0.77; 6]);
    let (p0, r0) = {
        let t = kin.tool(&arm.q());
        (t.position, t.rotation)
    };
    for step in 0..3000 {
        if step == 200 {
            let mut q = arm.q();
            q[0] += 0.02;
            arm.set_q(&q);
        }
        let (explicit, _) = ctrl.step(&kin, arm.gravity_torque(), [0.0; 6], arm.q(), arm.qd(), dt);
        arm.step(&explicit, [0.0; 3], [0.0; 3]);
    }
    let tool = kin.tool(&arm.q());
    let p = tool.position;
    let off = ((p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2) + (p[2] - p0[2]).powi(2)).sqrt();
    assert!(off < 0.1e-3, "the tool is {:.2} mm from its pose 2.8 s after the knock", off * 1e3);
    // And its orientation: the angle of R₀ᵀ R from tr = 1 + 2 cos θ.
    let trace: f64 = (0..3).map(|c| (0..3).map(|r| r0[r][c] * tool.rotation[r][c]).sum::<f64>()).sum();
    let angle = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    assert!(angle < 1e-3, "the tool is turned {angle:.4} rad from its pose 2.8 s after the knock");
}

fn contact(kp: f64, resistance: f64, stall: f64) -> ContactSample {
    ContactSample {
        kp_n_per_m2: kp,
        kd_n_s_per_m2: 0.0,
        cutting_resistance_n_s_per_m2: resistance,
        edge_force_n_per_m: 500.0,
        stall_force_n: stall,
        tangential_coeff: 0.3,
        face_force_ratio: 0.0,
        vibration_rms_ratio: 0.0,
        vibration_corr_time_s: 0.004,
        speed_droop: 0.0,
        resistance_width_exponent: 0.0,
    }
}

fn rod(t: f64) -> RodGeometry {
    RodGeometry { center_xy_m: [0.0, -0.1], top_z_m: 0.03, bottom_z_m: -0.1, thickness_m: t, blade_radius_m: 0.0159, blade_thickness_m: 0.0007 }
}

/// Feeds the blade along −y at `v` for `secs`; returns (mean force over the engaged steps, severed).
fn feed(cut: &mut Cut, v: f64, secs: f64) -> (f64, f64, bool) {
    let mut rng = cutbench::seed::rng(0, "test");
    let mut y = -0.1 + 0.5 * cut.rod.thickness_m + cut.rod.blade_radius_m + 0.001;
    let (mut sum, mut n, mut fy_sign) = (0.0, 0, 0.0);
    for _ in 0..(secs / 0.001) as usize {
        let o = cut.step([0.0, y, 0.0], [0.0, -v, 0.0], [0.0, 0.0, 1.0], 0.001, &mut rng);
        if o.engaged_width_m > 0.0 {
            sum += o.normal_force_n;
            n += 1;
            fy_sign += o.force_n[1];
        }
        y -= v * 0.001;
    }
    (sum / n.max(1) as f64, fy_sign, cut.severed)
}

#[test]
fn contact_force_resists_the_feed_scales_with_thickness_and_the_cut_completes() {
    let v = 0.04;
    // Steady flat-top force = w (f_edge + c v) with w = t: for t = 9.525 mm, c = 37,500:
    // 0.009525 × (500 + 1500) = 19.05 N.
    let mut thick = Cut::new(contact(3e5, 37_500.0, 1e9), rod(0.009525));
    let (f_thick, fy, severed) = feed(&mut thick, v, 1.5);
    assert!(severed, "a steady feed cuts through");
    assert!(fy > 0.0, "the wood pushes the blade back along +y (against the −y feed)");
    let mut thin = Cut::new(contact(3e5, 37_500.0, 1e9), rod(0.0047625));
    let (f_thin, _, _) = feed(&mut thin, v, 1.5);
    let ratio = f_thick / f_thin;
    assert!((1.6..2.4).contains(&ratio), "force doubles with thickness, got {f_thick:.2} / {f_thin:.2} N");
    assert!((10.0..20.5).contains(&f_thick), "mean engaged force {f_thick:.2} N (flat top 19 N after a spring-up)");
    // A stiffer material (higher cutting resistance) gives a larger force.
    let mut stiff = Cut::new(contact(3e5, 60_000.0, 1e9), rod(0.009525));
    assert!(feed(&mut stiff, v, 1.5).0 > f_thick);
}

#[test]
fn the_face_force_presses_the_wood_down_along_the_disc_axis_and_does_not_resist_the_feed() {
    // The same cut with and without the face force: identical in the blade's plane (same cut
    // front, same severing step), plus μ_v |F_h| along the axis's upward side.
    let mut c = contact(3e5, 37_500.0, 1e9);
    c.face_force_ratio = 0.5;
    let t = 0.009525;
    let (mut plain, mut face) = (Cut::new(contact(3e5, 37_500.0, 1e9), rod(t)), Cut::new(c, rod(t)));
    let mut rng = cutbench::seed::rng(0, "test");
    let tilt = [0.0, 0.2f64.sin(), -0.2f64.cos()]; // tilted 0.2 rad about x, pointing down
    let mut y = -0.1 + 0.5 * t + 0.0159 + 0.001;
    let mut engaged = 0;
    for _ in 0..1500 {
        let a = plain.step([0.0, y, 0.0], [0.0, -0.04, 0.0], tilt, 0.001, &mut rng);
        let b = face.step([0.0, y, 0.0], [0.0, -0.04, 0.0], tilt, 0.001, &mut rng);
        assert_eq!((a.normal_force_n, a.engaged_width_m, a.stalled), (b.normal_force_n, b.engaged_width_m, b.stalled));
        assert_eq!(plain.front_m, face.front_m, "the face force does not change the cut");
        assert_eq!(a.force_n[2], 0.0, "without it the force lies in the blade's plane");
        if a.engaged_width_m > 0.0 {
            engaged += 1;
            let fh = a.force_n[0].hypot(a.force_n[1]);
            // Along the axis's upward side (0, −sin 0.2, cos 0.2): up on the blade, down on the wood.
            let extra = [b.force_n[0] - a.force_n[0], b.force_n[1] - a.force_n[1], b.force_n[2]];
            let up = [0.0, -0.2f64.sin(), 0.2f64.cos()];
            for k in 0..3 {
                assert!((extra[k] - 0.5 * fh * up[k]).abs() < 1e-9 * fh.max(1.0), "step force {:?} vs {:?}", b.force_n, a.force_n);
            }
            // Applied at the engaged rim: it adds a torque about the blade centre perpendicular to itself.
            let dt = [b.torque_nm[0] - a.torque_nm[0], b.torque_nm[1] - a.torque_nm[1], b.torque_nm[2] - a.torque_nm[2]];
            assert!((dt[0] * up[0] + dt[1] * up[1] + dt[2] * up[2]).abs() < 1e-9 * fh.max(1.0));
            assert!(dt[0].abs() > 0.2 * 0.0159 * 0.5 * fh, "the rim lever of the face force: {dt:?}");
        }
        y -= 0.04 * 0.001;
    }
    assert!(engaged > 100 && plain.severed && face.severed);
}

#[test]
fn a_stalled_saw_does_not_cut_through_in_one_short_pass() {
    // Stall force far below the flat-top force: the front advances only slowly.
    let mut cut = Cut::new(contact(3e5, 37_500.0, 6.0), rod(0.009525));
    let (_, _, severed) = feed(&mut cut, 0.04, 0.6);
    assert!(!severed, "a stalled saw needs more passes");
    assert!(cut.progress() > 0.0 && cut.progress() < 1.0);
}

#[test]
fn the_tools_speed_droop_slows_the_front_past_its_maximum_power_force_and_stops_it_at_the_stall_force() {
    let (w, stall) = (0.009525, 40.0);
    let mut c = contact(3e5, 60_000.0, stall);
    let cap = c.clone();
    c.speed_droop = 1.0;
    // Without droop the front speed grows with the force up to the stall force and stays there.
    let v = |p: &ContactSample, f: f64| p.front_speed_m_per_s(f, w);
    assert!((v(&cap, 30.0) - (30.0 / w - 500.0) / 60_000.0).abs() < 1e-15);
    assert_eq!(v(&cap, 50.0), v(&cap, stall), "capped at the stall force");
    // With it (a linear torque–speed line) the rim speed falls as 1 − F/F_s: the front speed is
    // (F/w − f_edge)(1 − F/F_s)/c, largest at F* = (F_s + f_edge w)/2, zero at and above F_s.
    let f_star = 0.5 * (stall + 500.0 * w);
    assert!((v(&c, 30.0) - (30.0 / w - 500.0) * (1.0 - 30.0 / stall) / 60_000.0).abs() < 1e-15);
    assert!(v(&c, f_star) > v(&c, f_star - 1.0) && v(&c, f_star) > v(&c, f_star + 1.0), "the maximum-power force");
    let v_max = (stall - 500.0 * w).powi(2) / (4.0 * w * stall * 60_000.0);
    assert!((v(&c, f_star) - v_max).abs() < 1e-12, "{} vs {v_max}", v(&c, f_star));
    assert_eq!((v(&c, stall), v(&c, 2.0 * stall)), (0.0, 0.0), "a stalled tool removes nothing");
    // The fastest feed it keeps up with falls with the thickness: a thicker rod bogs it down sooner.
    assert!(c.front_speed_m_per_s(0.5 * (stall + 500.0 * 0.0111), 0.0111) < v_max);
    assert_eq!(c.front_speed_m_per_s(10.0, 0.0), 0.0, "no engaged edge, no cut");
    // In a cut: fed at 40 mm/s, over v_max (13.6 mm/s here), the drooping tool stalls and does not
    // cut through in a pass that the capped law (front at 61.7 mm/s at the stall force) completes.
    assert!((v_max - 0.01358).abs() < 1e-5, "{v_max}");
    assert!((v(&cap, stall) - (stall / w - 500.0) / 60_000.0).abs() < 1e-15 && v(&cap, stall) > 0.06);
    // A small droop leaves the speed rising up to the stall force (its F* lies beyond it).
    let mut slight = cap.clone();
    slight.speed_droop = 0.4;
    assert!(0.5 * (stall / 0.4 + 500.0 * w) > stall);
    assert!(v(&slight, stall) > v(&slight, stall - 1.0) && v(&slight, stall) > 0.0, "peaks at the stall force");
    let (mut capped, mut drooping) = (Cut::new(cap, rod(w)), Cut::new(c, rod(w)));
    let (_, _, capped_severed) = feed(&mut capped, 0.04, 1.2);
    let mut rng = cutbench::seed::rng(0, "test");
    let mut y = -0.1 + 0.5 * w + 0.0159 + 0.001;
    let mut stalled = false;
    for _ in 0..1200 {
        stalled |= drooping.step([0.0, y, 0.0], [0.0, -0.04, 0.0], [0.0, 0.0, 1.0], 0.001, &mut rng).stalled;
        y -= 0.04 * 0.001;
    }
    assert!(capped_severed && !drooping.severed && stalled, "capped severed {capped_severed}, drooping severed {} stalled {stalled}", drooping.severed);
    assert!(drooping.progress() > 0.0 && drooping.progress() < capped.progress());
}

#[test]
fn a_blade_backed_out_of_the_kerf_leaves_the_cut_wood_cut_and_the_next_pass_resumes_at_the_front() {
    // A first pass stops part of the way through; the operator backs the blade out along the
    // kerf (the disc still inside the rod's volume for most of it) and feeds again.
    let (t, v, dt) = (0.009525, 0.04, 0.001);
    let mut cut = Cut::new(contact(3e5, 37_500.0, 1e9), rod(t));
    let mut rng = cutbench::seed::rng(0, "test");
    let axis = [0.0, 0.0, 1.0];
    let feed_of = |y: f64| -(y + 0.1);
    let mut y = -0.1 + 0.5 * t + 0.0159 + 0.001;
    for _ in 0..300 {
        cut.step([0.0, y, 0.0], [0.0, -v, 0.0], axis, dt, &mut rng);
        y -= v * dt;
    }
    let progress = cut.progress();
    assert!(progress > 0.1 && progress < 0.9 && !cut.severed, "a partial first pass: progress {progress:.2}");
    let (mut in_kerf, mut front) = (0, cut.front_m);
    for _ in 0..500 {
        y += v * dt;
        in_kerf += cut.overlaps([0.0, y, 0.0], axis) as usize;
        cut.step([0.0, y, 0.0], [0.0, v, 0.0], axis, dt, &mut rng);
        assert!(cut.front_m >= front, "backing out at {:.1} mm, the cut front moved back from {:.2} to {:.2} mm", feed_of(y) * 1e3, front * 1e3, cut.front_m * 1e3);
        front = cut.front_m;
    }
    assert!(in_kerf > 100 && feed_of(y) < front - 0.01, "the disc backed out through the kerf ({in_kerf} steps inside the rod's volume) and clear of the front");
    let mut first_contact = None;
    for _ in 0..1000 {
        let o = cut.step([0.0, y, 0.0], [0.0, -v, 0.0], axis, dt, &mut rng);
        if o.engaged_width_m > 0.0 && first_contact.is_none() {
            first_contact = Some(feed_of(y));
        }
        y -= v * dt;
    }
    let at = first_contact.expect("the second pass reaches the wood");
    assert!((at - front).abs() <= v * dt + 1e-9, "the second pass meets the wood at the front ({:.2} mm), not at {:.2} mm", front * 1e3, at * 1e3);
    assert!(cut.progress() > progress, "and cuts on from there");
}

fn scenario_text() -> String {
    std::fs::read_to_string(root().join("scenarios/smoke.toml")).unwrap()
}

#[test]
fn every_shipped_scenario_and_specimen_file_loads() {
    let cat = Catalogue::from_dir(&root().join("specimens")).unwrap();
    let all = cat.specimens();
    assert_eq!(all.len(), 25, "5 materials × 5 thicknesses");
    assert_eq!(all.iter().filter(|s| s.in_real_dataset).count(), 12);
    let numbers: Vec<u32> = all.iter().map(|s| s.number).collect();
    assert_eq!(numbers, (1..=25).collect::<Vec<u32>>());
    // The contact law fitted at the torque level (`paper_twin_passes`): the same materials.
    let torque_level = Catalogue::from_dir(&root().join("specimens/torque_level")).unwrap();
    assert_eq!(torque_level.specimens().iter().map(|s| s.number).collect::<Vec<u32>>(), numbers);
    assert!(torque_level.materials.iter().all(|m| m.contact.speed_droop.is_some() && m.contact.resistance_width_exponent.is_some()));
    for entry in std::fs::read_dir(root().join("scenarios")).unwrap() {
        let p = entry.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("reproduce_") || name.starts_with("sim2real") || name.starts_with("ablate") {
            continue;
        }
        let s = Scenario::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
        let sel = s.selected_specimens(&cat, &p).unwrap();
        match s.name.as_str() {
            "paper_twin" => assert_eq!((sel.len(), s.repetitions), (12, 15)),
            "full_grid" => assert_eq!(sel.len(), 25),
            _ => assert!(!sel.is_empty()),
        }
    }
}

#[test]
fn bad_data_files_name_the_file_and_field() {
    let lvl = std::fs::read_to_string(root().join("specimens/lvl.toml")).unwrap();
    let p = Path::new("specimens/lvl.toml");
    let negative = lvl.replace("kp_n_per_m2 = { dist = \"lognormal\", median = 3.0e5, sigma = 0.5, min = 5.0e4, max = 3.0e6 }", "kp_n_per_m2 = -2.0e5");
    let e = Material::parse(&negative, p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("contact.kp_n_per_m2") && e.contains("-200000"), "{e}");
    let empty = lvl.replace("edge_force_n_per_m = { dist = \"uniform\", min = 300.0, max = 700.0 }", "edge_force_n_per_m = { dist = \"uniform\", min = 700.0, max = 300.0 }");
    let e = Material::parse(&empty, p).unwrap_err().to_string();
    assert!(e.contains("edge_force_n_per_m") && e.contains("empty range"), "{e}");
    // A NaN bound of a truncated distribution is refused (every comparison would let it through).
    let nan_bound = lvl.replace("stall_force_n = { dist = \"normal\", mean = 24.0, std = 3.0, min = 8.0 }", "stall_force_n = { dist = \"normal\", mean = 24.0, std = 3.0, min = nan }");
    let e = Material::parse(&nan_bound, p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("stall_force_n") && e.contains("line 19") && e.contains("`min` is NaN"), "{e}");
    let unknown = lvl.replace("[contact]", "[contact]\nkp_newton_per_m = 3.0");
    let e = Material::parse(&unknown, p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("kp_newton_per_m"), "{e}");
    let missing: String = lvl.lines().filter(|l| !l.starts_with("face_force_ratio")).map(|l| format!("{l}\n")).collect();
    let e = Material::parse(&missing, p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("face_force_ratio"), "a material file written before the face force names the missing field: {e}");
    let text = lvl.replace("stall_force_n = { dist = \"normal\", mean = 24.0, std = 3.0, min = 8.0 }", "stall_force_n = \"24 N\"");
    let e = Material::parse(&text, p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("expected a number or a table with dist"), "{e}");
    let integer = lvl.replace("stall_force_n = { dist = \"normal\", mean = 24.0, std = 3.0, min = 8.0 }", "stall_force_n = 24");
    assert_eq!(Material::parse(&integer, p).unwrap().contact.stall_force_n, 24.0.into(), "a TOML integer is a number");
    for (droop, expected) in [
        ("1.5", "expected <= 1"),
        ("-0.2", "expected >= 0"),
        ("{ dist = \"normal\", mean = 0.8, std = 0.1, min = 0.0 }", "can take the value inf, expected <= 1"),
        ("nan", "not finite"),
        ("{ dist = \"normal\", mean = 0.8, std = 0.1, min = 0.0, max = nan }", "`max` is NaN"),
    ] {
        let e = Material::parse(&lvl.replace("[contact]\n", &format!("[contact]\nspeed_droop = {droop}\n")), p).unwrap_err().to_string();
        assert!(e.contains("lvl.toml") && e.contains("speed_droop") && e.contains(expected), "{droop}: {e}");
    }
    let droop = Material::parse(&lvl.replace("[contact]\n", "[contact]\nspeed_droop = { dist = \"uniform\", min = 0.5, max = 1.0 }\n"), p).unwrap();
    assert_eq!(droop.contact.speed_droop.map(|d| d.support()), Some((0.5, 1.0)));
    assert_eq!(Material::parse(&lvl, p).unwrap().contact.speed_droop, None, "optional: files without it keep the capped law");
    let thickness = lvl.replacen("label = 0 ", "label = 9 ", 1);
    let e = Material::parse(&thickness, p).unwrap_err().to_string();
    assert!(e.contains("thickness[0].label"), "{e}");
    let sp = Path::new("scenarios/smoke.toml");
    let e = Scenario::parse(&scenario_text().replace("dt_s = 0.001 ", "dt_s = -0.001 "), sp).unwrap_err().to_string();
    assert!(e.contains("smoke.toml") && e.contains("physics.dt_s"), "{e}");
    for bad in ["0", "17"] {
        let e = Scenario::parse(&scenario_text().replace("dt_s = 0.001 ", &format!("solver_substeps = {bad}\ndt_s = 0.001 ")), sp).unwrap_err().to_string();
        assert!(e.contains("smoke.toml") && e.contains("physics.solver_substeps") && e.contains("1 to 16"), "{bad}: {e}");
    }
    let two = Scenario::parse(&scenario_text().replace("dt_s = 0.001 ", "solver_substeps = 2\ndt_s = 0.001 "), sp).unwrap();
    assert_eq!((two.physics.solver_substeps, Scenario::parse(&scenario_text(), sp).unwrap().physics.solver_substeps), (2, 1), "read when given, 1 when not");
    let e = Scenario::parse(&scenario_text().replace("randomize = [\"contact_stiffness\",", "randomize = [\"stiffnes\","), sp).unwrap_err().to_string();
    assert!(e.contains("stiffnes"), "{e}");
    let e = Scenario::parse(&scenario_text().replace("[rod]", "[rod]\nradius = 1.0"), sp).unwrap_err().to_string();
    assert!(e.contains("radius"), "{e}");
    // A finite negative noise floor is refused, not only an infinite one.
    let floor = "velocity_noise_floor_rad_per_s = [0.0079, 0.0111, 0.0233, 0.0110, 0.0120, 0.0086]";
    assert!(scenario_text().contains(floor));
    let e = Scenario::parse(&scenario_text().replace(floor, "velocity_noise_floor_rad_per_s = [0.0079, -0.0111, 0.0233, 0.0110, 0.0120, 0.0086]"), sp).unwrap_err().to_string();
    assert!(e.contains("smoke.toml") && e.contains("velocity_noise_floor_rad_per_s") && e.contains(">= 0"), "{e}");
    // The running arm's torque noise is refused when negative or not finite, the joint named.
    let running = "torque_noise_per_speed = [0.91, 1.53, 1.03, 0.46, 0.33, 0.30]";
    assert!(scenario_text().contains(running));
    for bad in ["[0.91, 1.53, -1.03, 0.46, 0.33, 0.30]", "[0.91, 1.53, nan, 0.46, 0.33, 0.30]", "[0.91, 1.53, inf, 0.46, 0.33, 0.30]"] {
        let e = Scenario::parse(&scenario_text().replace(running, &format!("torque_noise_per_speed = {bad}")), sp).unwrap_err().to_string();
        assert!(e.contains("smoke.toml") && e.contains("sensor.torque_noise_per_speed[2]") && e.contains(">= 0"), "{e}");
    }
    let level = "torque_noise_running_nm = [0.000, 0.098, 0.027, 0.000, 0.038, 0.067]";
    assert!(scenario_text().contains(level));
    let e = Scenario::parse(&scenario_text().replace(level, "torque_noise_running_nm = [0.0, 0.1, 0.0, 0.0, 0.0, -0.07]"), sp).unwrap_err().to_string();
    assert!(e.contains("sensor.torque_noise_running_nm[5]") && e.contains(">= 0"), "{e}");
    // A torque filter or drift correlation time of zero is refused, not only a negative one.
    for (line, field) in [("torque_filter_hz = 20.0", "torque_filter_hz = 0.0"), ("torque_drift_corr_s = 1.0", "torque_drift_corr_s = 0.0")] {
        assert!(scenario_text().contains(line), "{line}");
        let e = Scenario::parse(&scenario_text().replace(line, field), sp).unwrap_err().to_string();
        assert!(e.contains("smoke.toml") && e.contains("sensor") && e.contains("must be > 0"), "{field}: {e}");
    }
    // A malformed URDF and a URDF without the arm joints.
    let e = RobotModel::parse("<robot name=\"x\"><link name=", Path::new("robots/bad.urdf"), &RobotSpec::default()).unwrap_err().to_string();
    assert!(e.contains("bad.urdf") && e.contains("malformed"), "{e}");
    let e = RobotModel::parse("<robot name=\"x\"><link name=\"a\"/></robot>", Path::new("robots/empty.urdf"), &RobotSpec::default()).unwrap_err().to_string();
    assert!(e.contains("empty.urdf") && e.contains("j2n6s300_joint_1"), "{e}");
}

fn run(out: &Path, threads: usize, shard: Option<(usize, usize)>) {
    generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: out.to_path_buf(), seed: None, threads: Some(threads), shard, progress: false, force: false }).unwrap();
}

fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn generation_is_byte_identical_across_threads_and_shards_and_resumes() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (d.path().join("t1"), d.path().join("t2"), d.path().join("shards"));
    run(&a, 1, None);
    run(&b, 2, None);
    run(&c, 1, Some((2, 2)));
    run(&c, 2, Some((1, 2)));
    let ta = tree(&a);
    assert_eq!(ta.len(), 4 * 8 + 2, "4 cuts × (6 joints + contact + episode) + manifest + its lock");
    assert!(ta == tree(&b), "thread count changed the output");
    assert!(ta == tree(&c), "sharding changed the output");
    // The real loader reads the synthetic root, and labels mean the same thing.
    let ds = cutbench::dataset::load_root(&a).unwrap();
    assert_eq!(ds.cuts.len(), 4);
    assert_eq!((ds.cuts[2].material, ds.cuts[2].thickness), (4, 3), "cut_12 = Hardwood 3/8 in");
    // Resume: delete one cut and a rerun simulates only that one, with the same bytes.
    std::fs::remove_dir_all(a.join("data/cut_12/cut_12_2")).unwrap();
    let r = generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: a.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    assert_eq!((r.simulated, r.skipped), (1, 3));
    assert!(ta == tree(&a));
    // Cuts touch the wood: ground-truth contact and the heuristic flag both fire somewhere.
    let m = &r.manifest;
    assert!(m.episodes.iter().all(|e| e.summary.contact_fraction > 0.0), "every episode reaches the rod");
    assert!(m.episodes.iter().all(|e| e.summary.rows > 20));
    // The F/T-equivalent signal of a cut: finite, never negative, vibrating while in contact.
    let rows = cutbench::dataset::layout::read_contact(&a.join("data/cut_1/cut_1_1")).unwrap().unwrap();
    assert!(rows.iter().all(|r| r.ft_vibration_n.is_finite() && r.ft_vibration_n >= 0.0 && r.ft_force_n >= 0.0));
    let in_contact: Vec<f64> = rows.iter().filter(|r| r.contact).map(|r| r.ft_vibration_n).collect();
    assert!(in_contact.iter().cloned().fold(0.0, f64::max) > 0.5, "no vibration in contact: {in_contact:?}");
    assert!(m.episodes.iter().all(|e| e.summary.engaged_vibration_rms_n > 0.0));
    // Ground-truth engaged time: positive, within the episode, no longer than its contact rows.
    for e in &m.episodes {
        let s = &e.summary;
        let contact_rows_s = s.contact_fraction * s.rows as f64 * 0.1;
        assert!(s.engaged_time_s > 0.0 && s.engaged_time_s <= s.duration_s && s.engaged_time_s <= contact_rows_s + 0.1 + 1e-9, "{s:?}");
    }
}

#[test]
fn thicker_rods_give_larger_cutting_torques() {
    // Same scenario, randomisation off, 3/16 in vs 7/16 in LVL: the blade force that the joint
    // torques carry (the `forces` estimate τ − τ_model = Jᵀ F on flagged rows) grows with
    // thickness, and so do the raw j1 and j4 torque signatures (mean |τ − median| over rows in
    // ground-truth contact), though less: they also carry the arm's motion, and the bounded
    // wrist actuators yield to the thick stock's force peaks.
    let d = tempfile::tempdir().unwrap();
    let text = scenario_text().replace("specimens = [1, 12]", "specimens = [1, 5]").replace("repetitions = 2", "repetitions = 3").replace(
        "randomize = [\"contact_stiffness\", \"contact_damping\", \"removal\", \"vibration\", \"operator_speed\", \"operator_timing\", \"controller\", \"sensor_noise\", \"geometry\"]",
        "randomize = []",
    );
    let scenarios = d.path().join("scenarios");
    std::fs::create_dir_all(&scenarios).unwrap();
    for sub in ["specimens", "robots"] {
        let src = root().join(sub);
        let dst = d.path().join(sub);
        copy_dir(&src, &dst);
    }
    let path = scenarios.join("thick_thin.toml");
    std::fs::write(&path, text).unwrap();
    let out = d.path().join("out");
    generate(&GenerateArgs { scenario: path.clone(), out: out.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    let ds = cutbench::dataset::load_root(&out).unwrap();
    let signature = |spec: u32, j: usize| -> f64 {
        let (mut s, mut n) = (0.0, 0);
        for c in ds.cuts.iter().filter(|c| c.specimen == spec) {
            let contact = std::fs::read_to_string(c.path.join("contact.csv")).unwrap();
            let flags: Vec<bool> = contact.lines().skip(1).map(|l| l.split(',').nth(1) == Some("1")).collect();
            let mut t: Vec<f64> = c.torque_nm.iter().map(|r| r[j]).collect();
            t.sort_by(f64::total_cmp);
            let med = t[t.len() / 2];
            for (row, &f) in c.torque_nm.iter().zip(&flags) {
                if f {
                    s += (row[j] - med).abs();
                    n += 1;
                }
            }
        }
        assert!(n > 0, "specimen {spec} never touched the wood");
        s / n as f64
    };
    for j in [0, 3] {
        let (thin, thick) = (signature(1, j), signature(5, j));
        assert!(thick > thin, "joint {}: thin {thin:.3} N·m, thick {thick:.3} N·m", j + 1);
    }
    let (est, _) = cutbench::sim2real::blade_force::estimator_for(&path).unwrap();
    let (forces, _) = cutbench::sim2real::blade_force::estimate_root(&est, &ds);
    let carried = |spec: u32| -> f64 {
        let (mut s, mut n) = (0.0, 0);
        for f in forces.iter().filter(|f| f.specimen == spec) {
            for (m, &fl) in f.magnitude_n().iter().zip(&f.flagged) {
                if fl {
                    s += m;
                    n += 1;
                }
            }
        }
        s / n.max(1) as f64
    };
    // (Real: 3.5× from 3/16 to 7/16 in; here 1.29× (session 22; 1.33× with rapier's own fixed
    // links: three cuts of each, so the contact's outcome moves with any change of the plant's
    // rounding), the wrist drive bound caps the thick stock's force, docs/results.md "What caps
    // the thick-stock force".)
    let (thin, thick) = (carried(1), carried(5));
    assert!(thick > 1.2 * thin, "force carried by the torques: thin {thin:.2} N, thick {thick:.2} N");
}

fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let to = dst.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &to);
        } else {
            std::fs::copy(&p, &to).unwrap();
        }
    }
}

#[test]
fn a_folder_of_another_seed_is_not_resumed_into() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("g");
    let args = |seed| GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: out.clone(), seed, threads: Some(2), shard: Some((1, 4)), progress: false, force: false };
    generate(&args(None)).unwrap();
    let e = generate(&args(Some(99))).unwrap_err().to_string();
    assert!(e.contains("manifest.json") && e.contains("seed 99") && e.contains("another --out"), "{e}");
}

#[test]
fn compare_and_show_episode_write_their_outputs() {
    use cutbench::sim::compare;
    let d = tempfile::tempdir().unwrap();
    let syn = d.path().join("syn");
    generate(&GenerateArgs { scenario: root().join("scenarios/smoke.toml"), out: syn.clone(), seed: None, threads: Some(2), shard: None, progress: false, force: false }).unwrap();
    let synthetic = cutbench::dataset::load_root(&syn).unwrap();
    // The synthetic root against itself: identical statistics on both sides.
    let c = compare::compare(&synthetic, &synthetic).unwrap();
    assert_eq!(c.specimens.len(), 2);
    for (r, s) in c.specimens.values() {
        assert_eq!(r, s);
    }
    assert_eq!(c.overall.0.rows_mean, c.overall.1.rows_mean);
    let mut rows: Vec<usize> = synthetic.cuts.iter().map(|c| c.len()).collect();
    rows.sort();
    let n = rows.len();
    let middle = if n % 2 == 1 { rows[n / 2] as f64 } else { 0.5 * (rows[n / 2 - 1] + rows[n / 2]) as f64 };
    assert_eq!(c.overall.1.rows_median, middle, "{n} cuts: {rows:?}");
    assert_eq!(compare::specimen_bands(&c.specimens), compare::Bands { specimens: 2, rows_within: 2, flags_within: 2 });
    // Contact statistics come from episode.json on the synthetic side.
    assert!(c.contact.values().all(|(_, s)| s.as_ref().is_some_and(|s| s.force_mean_n > 0.0)));
    let lag1: Vec<f64> = c.contact.values().filter_map(|(_, s)| s.as_ref().and_then(|s| s.vibration_lag1)).collect();
    assert!(!lag1.is_empty());
    // The shipped specimens' vibration is white at the F/T's 5 ms sampling, as the real F/T
    // reads it (lag-1 −0.15 on LVL); the 4 ms process of earlier files read +0.2 here.
    assert!(lag1.iter().all(|&r| (-0.3..0.1).contains(&r)), "synthetic vibration lag-1: {lag1:?}");
    // The F/T-equivalent vertical share measures the face force: per episode the sampled ratio
    // μ_v, less what the disc's tilt θ turns sideways (μ cos θ / (1 + μ sin θ)); compare
    // reports the episodes' mean.
    for (spec, (_, y)) in &c.contact {
        let mut shares = Vec::new();
        for cut in synthetic.cuts.iter().filter(|c| c.specimen == *spec) {
            let mu = common::episode_face_ratio(&cut.path);
            let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(cut.path.join("episode.json")).unwrap()).unwrap();
            let share = v["summary"]["engaged_vertical_share"].as_f64().expect("contact windows");
            assert!(share * mu > 0.0 && share.abs() <= mu.abs() + 0.01 && share.abs() >= 0.75 * mu.abs(), "{}: sampled face ratio {mu:.3}, F/T-equivalent share {share:.3}", cut.name());
            shares.push(share);
        }
        let got = y.as_ref().and_then(|y| y.vertical_share).expect("contact windows");
        assert!((got - shares.iter().sum::<f64>() / shares.len() as f64).abs() < 1e-12, "specimen {spec}");
    }
    // The shipped dead band makes the driver's zero velocity readings, slow rows most; a root
    // that has them is not offered a band fit.
    let z = &c.zero_velocity;
    assert!(z.synthetic.zeros.iter().flatten().sum::<usize>() > 5 && z.fit.is_none(), "{z:?}");
    assert!(z.synthetic.fraction(0, 0) > z.synthetic.fraction(0, 4), "{z:?}");
    let out = d.path().join("cmp");
    let files = compare::write(&c, &out).unwrap();
    assert!(files.iter().all(|f| f.is_file()), "{files:?}");
    assert!(std::fs::read_to_string(out.join("compare.md")).unwrap().contains("| 12 |"));
    let png = d.path().join("ep.png");
    compare::show_episode(&synthetic.cuts[0], &synthetic.cuts[1], &png).unwrap();
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // The passes: every smoke cut is severed, so it has a contact event; the contact rows are
    // those the F/T window rule judges in contact.csv, each either forward, still or back.
    let kin = cutbench::robot::Kinematics::new(&cutbench::sim::plan::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap().robot).unwrap();
    let passes = cutbench::sim2real::passes::synthetic_passes(&kin, &synthetic).unwrap();
    for cut in &synthetic.cuts {
        let rows = cutbench::dataset::layout::read_contact(&cut.path).unwrap().unwrap();
        let judged: Vec<bool> = rows.iter().map(|r| cutbench::dataset::ft::is_contact(r.ft_force_n, r.ft_vibration_n)).collect();
        let i = synthetic.cuts.iter().filter(|c| c.specimen == cut.specimen).position(|c| c.path == cut.path).unwrap();
        let p = &passes[&cut.specimen][i];
        assert!(!p.events.is_empty(), "{}", cut.name());
        // The judged rows of the events are counted, each forward, still or back; a judged row
        // outside every event is a lone one.
        let inside = |k: usize| p.events.iter().any(|&(a, b)| a <= k && k <= b);
        let n = judged.len();
        assert_eq!(p.rows_forward_still_back.iter().sum::<usize>(), (0..n).filter(|&k| judged[k] && inside(k)).count(), "{}", cut.name());
        assert!((0..n).filter(|&k| judged[k] && !inside(k)).all(|k| !((k > 0 && judged[k - 1]) || (k + 1 < n && judged[k + 1]))), "{}", cut.name());
        assert!(p.events.iter().all(|(a, b)| b > a), "{}: single rows are no event", cut.name());
    }
    // A contact.csv a row short is an error naming it, not a cut silently left out.
    let short = synthetic.cuts[1].path.join("contact.csv");
    let text = std::fs::read_to_string(&short).unwrap();
    std::fs::write(&short, text.lines().take(text.lines().count() - 1).map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    for e in [cutbench::sim2real::passes::synthetic_passes(&kin, &synthetic).unwrap_err().to_string(), cutbench::sim2real::labels::study(&synthetic).unwrap_err().to_string()] {
        assert!(e.contains(&synthetic.cuts[1].name()) && e.contains("contact.csv") && e.contains("rows"), "{e}");
        assert!(!e.contains("line"), "a whole-file problem names no line: {e}");
    }
    // A bad value names its line (the header is line 1).
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[2].split(',').map(String::from).collect();
    fields[1] = "2".into();
    lines[2] = fields.join(",");
    std::fs::write(&short, lines.iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    let e = cutbench::sim2real::labels::study(&synthetic).unwrap_err().to_string();
    assert!(e.contains("contact.csv, line 3") && e.contains("expected 0 or 1"), "{e}");
    std::fs::write(&short, text).unwrap();
    std::fs::remove_file(synthetic.cuts[0].path.join("contact.csv")).unwrap();
    let e = cutbench::sim2real::passes::synthetic_passes(&kin, &synthetic).unwrap_err().to_string();
    assert!(e.contains("contact.csv") && e.contains(&synthetic.cuts[0].name()), "{e}");
}

#[test]
fn issue_9s_bars_count_the_specimens_within_them_by_median_rows_and_flagged_fraction() {
    use cutbench::sim::compare::{specimen_bands, Bands, GroupStats};
    // The real specimen: median 100 rows (mean 140: a long tail), 10 % of its rows flagged.
    let g = |median: f64, mean: f64, flagged: f64| GroupStats { cuts: 5, rows_median: median, rows_mean: mean, cutting_fraction: flagged, ..Default::default() };
    let real = g(100.0, 140.0, 0.10);
    let specimens = std::collections::BTreeMap::from([
        (1, (Some(real.clone()), Some(g(80.0, 100.0, 0.071)))),  // both just inside
        (2, (Some(real.clone()), Some(g(125.0, 125.0, 0.142)))), // both just inside
        (3, (Some(real.clone()), Some(g(79.0, 140.0, 0.069)))),  // both just outside (the mean would be in)
        (4, (Some(real.clone()), Some(g(126.0, 100.0, 0.144)))), // both just outside
        (5, (Some(real.clone()), Some(g(100.0, 100.0, 0.30)))),  // rows in, flags out
        (6, (Some(real.clone()), None)),                         // not in both roots: not counted
    ]);
    assert_eq!(specimen_bands(&specimens), Bands { specimens: 5, rows_within: 3, flags_within: 2 });
}

#[test]
fn issue_9s_force_bar_counts_the_specimens_whose_torque_carried_force_is_within_15_percent() {
    use cutbench::sim::compare::TorqueForce;
    let tf = TorqueForce {
        real_scale: Some(2.2),
        flagged_mean_n: std::collections::BTreeMap::from([
            (1, (Some(10.0), Some(8.6))),  // 0.86: inside
            (2, (Some(10.0), Some(11.4))), // 1.14: inside
            (3, (Some(10.0), Some(8.4))),  // 0.84: outside
            (4, (Some(4.0), Some(4.7))),   // 1.175: outside
            (5, (Some(10.0), None)),       // not in both roots: not counted
            (6, (Some(0.0), Some(1.0))),   // no real force to compare with: not counted
        ]),
        synthetic_truth_n: Default::default(),
    };
    assert_eq!(tf.within_band(), (2, 4));
}

#[test]
fn compare_reads_the_real_fixture_force_sensor() {
    // A 200 Hz F/T file with 0.6 s of a 10 N force with ±4 N vibration in the middle, pressing
    // the rod down by 5 N.
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("ft_sensor_data/cut_1");
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::new();
    for i in 0..1200 {
        let t = i as f64 / 200.0;
        let on = (3.0..3.6).contains(&t);
        let fx = if on { 10.0 + if i % 2 == 0 { 4.0 } else { -4.0 } } else { 0.0 };
        let fz = if on { -5.0 } else { 0.0 };
        text.push_str(&format!("{fx:.3},0.000,{fz:.3},0.000,0.000,0.000,1000.0,1000.0\n"));
    }
    std::fs::write(dir.join("cut_1_1.csv"), text).unwrap();
    let e = cutbench::dataset::ft::ft_episode(&dir.join("cut_1_1.csv")).unwrap().unwrap();
    assert!((e.force_mean_n - 125.0f64.sqrt()).abs() < 1e-9, "{e:?}");
    assert!((e.vertical_share.unwrap() - 0.5).abs() < 1e-9, "5 N down against 10 N across: {e:?}");
    assert!((e.contact_time_s - 0.6).abs() < 1e-9);
    // Per-axis std over 20 samples of ±4: 4·√(20/19).
    assert!((e.vibration_rms_n - 4.0 * (20.0f64 / 19.0).sqrt()).abs() < 1e-9, "{e:?}");
    // A vibration that flips sign every sample: 19 of 20 neighbour products are −16, squares 16.
    assert!((e.vibration_lag1.unwrap() + 19.0 / 20.0).abs() < 1e-9, "{e:?}");
    std::fs::write(dir.join("cut_1_2.csv"), "0.1,0.2\n").unwrap();
    let err = cutbench::dataset::ft::ft_stats(d.path()).unwrap_err().to_string();
    assert!(err.contains("cut_1_2.csv:1"), "{err}");
}

#[test]
fn the_contact_damping_term_resists_closing_and_vanishes_when_the_blade_backs_out() {
    // Damping only (Kp = 0) and a cut front that cannot move (huge resistance): the normal force
    // is Kd × closing speed × engaged width — it grows with the closing speed and is zero when
    // the blade moves back out (issue 15: the sign of this term was untested).
    let mut c = contact(0.0, 1e12, 1e9);
    c.kd_n_s_per_m2 = 2000.0;
    c.tangential_coeff = 0.0;
    let t = 0.009525;
    let force = |v: f64| {
        let mut cut = Cut::new(c.clone(), rod(t));
        let y = -0.1 + 0.5 * t + 0.0159 - 0.002;
        let mut rng = cutbench::seed::rng(0, "test");
        let o = cut.step([0.0, y, 0.0], [0.0, -v, 0.0], [0.0, 0.0, 1.0], 0.001, &mut rng);
        (o.normal_force_n, o.engaged_width_m)
    };
    let (f1, w) = force(0.02);
    let (f2, _) = force(0.04);
    let (f_out, _) = force(-0.04);
    assert!(w > 0.0, "the blade is in the wood");
    assert!((f1 - 2000.0 * 0.02 * w).abs() < 1e-9, "Kd v w = {} N, got {f1}", 2000.0 * 0.02 * w);
    assert!((f2 - 2.0 * f1).abs() < 1e-9, "doubling the closing speed doubles the force");
    assert_eq!(f_out, 0.0, "backing out: no pull");
}

#[test]
fn the_blade_spin_adds_a_tangential_force_perpendicular_to_the_normal_one() {
    // The blade 6 mm off the rod's centre line and 2 mm into the wood, at rest, no damping, face
    // force or vibration: the spin adds μ_t N along (−z) × n, the rim velocity of a disc turning
    // clockwise seen from above, with N the normal force and n = −F₀ / N the strips' mean
    // outward normal (F₀ the in-plane normal force): d = μ_t (F₀y, −F₀x) (issue 15: the
    // tangential y-component was untested).
    let t = 0.009525;
    let at = |mu: f64| {
        let mut c = contact(3e5, 1e12, 1e9);
        c.tangential_coeff = mu;
        let mut cut = Cut::new(c, rod(t));
        let y = -0.1 + 0.5 * t + 0.0159 - 0.002;
        let mut rng = cutbench::seed::rng(0, "test");
        cut.step([-0.006, y, 0.0], [0.0; 3], [0.0, 0.0, 1.0], 0.001, &mut rng)
    };
    let (plain, spun) = (at(0.0), at(0.4));
    let normal = plain.normal_force_n;
    assert!(normal > 1.0 && (spun.normal_force_n - normal).abs() < 1e-12, "{plain:?}");
    let f0 = plain.force_n[0].hypot(plain.force_n[1]);
    let (nx, ny) = (-plain.force_n[0] / f0, -plain.force_n[1] / f0);
    assert!(nx.abs() > 0.2 && ny.abs() > 0.2, "an oblique normal, so both components are tested: {nx} {ny}");
    let d = [spun.force_n[0] - plain.force_n[0], spun.force_n[1] - plain.force_n[1]];
    assert!((d[0] - 0.4 * plain.force_n[1]).abs() < 1e-9 && (d[1] + 0.4 * plain.force_n[0]).abs() < 1e-9, "d {d:?}, normal {normal}, n ({nx}, {ny})");
    assert!(spun.torque_nm[2].abs() > 0.0 && plain.torque_nm[2] == 0.0, "the spin's force has a moment about the disc axis");
}

#[test]
fn the_face_force_lies_along_the_unit_disc_axis_whatever_its_length_or_sense() {
    // A tilted disc (axis with a y component, given unnormalised and pointing down): the face
    // force μ_v |F_h| is added along the *unit* axis turned to face up, so scaling or flipping
    // the axis changes nothing (issue 15: a mutant that scaled the axis's y component instead of
    // normalising it survived, as every test used a unit vertical axis).
    let t = 0.009525;
    let at = |ratio: f64, axis: [f64; 3]| {
        let mut c = contact(3e5, 1e12, 1e9);
        c.face_force_ratio = ratio;
        let mut cut = Cut::new(c, rod(t));
        let y = -0.1 + 0.5 * t + 0.0159 - 0.002;
        let mut rng = cutbench::seed::rng(0, "test");
        cut.step([-0.003, y, 0.0], [0.0; 3], axis, 0.001, &mut rng)
    };
    let tilted = [0.0, 0.5, 2.0];
    let plain = at(0.0, tilted);
    let faced = at(0.3, tilted);
    assert!(plain.normal_force_n > 1.0, "the tilted disc is in the wood: {plain:?}");
    let fh = plain.force_n[0].hypot(plain.force_n[1]);
    let n = (0.5f64 * 0.5 + 2.0 * 2.0).sqrt();
    let want = [0.0, 0.3 * fh * 0.5 / n, 0.3 * fh * 2.0 / n];
    let d: Vec<f64> = (0..3).map(|i| faced.force_n[i] - plain.force_n[i]).collect();
    for i in 0..3 {
        assert!((d[i] - want[i]).abs() < 1e-9, "face force {d:?}, want {want:?}");
    }
    for other in [[0.0, 1.5, 6.0], [0.0, -0.5, -2.0], [0.0, -0.05, -0.2]] {
        let o = at(0.3, other);
        for i in 0..3 {
            assert!((o.force_n[i] - faced.force_n[i]).abs() < 1e-9, "axis {other:?}: {:?} vs {:?}", o.force_n, faced.force_n);
        }
    }
}

#[test]
fn the_face_force_turns_the_blade_about_the_engaged_rim_of_a_tilted_disc() {
    // With no spin friction, the in-plane force is radial (no torque about the disc centre) and
    // the torque is that of the face force alone, applied at the engaged rim r = R n (n the
    // outward rim normal, opposite the in-plane force): τ = r × F_face, every component, for a
    // disc tilted about both horizontal axes (issue 15: a sign flip in τ_z survived, as the
    // face tests looked at the force only).
    let t = 0.009525;
    let radius = 0.0159;
    let mut c = contact(3e5, 1e12, 1e9);
    c.tangential_coeff = 0.0;
    c.face_force_ratio = 0.4;
    let mut cut = Cut::new(c, rod(t));
    let y = -0.1 + 0.5 * t + radius - 0.002;
    let mut rng = cutbench::seed::rng(0, "test");
    let raw = [0.3f64, 0.5, 2.0];
    let o = cut.step([-0.004, y, 0.0], [0.0; 3], raw, 0.001, &mut rng);
    assert!(o.normal_force_n > 1.0, "the tilted disc is in the wood: {o:?}");
    let len = (raw[0] * raw[0] + raw[1] * raw[1] + raw[2] * raw[2]).sqrt();
    let a = raw.map(|v| v / len);
    // The face force is the part along the axis; the in-plane force has no z component.
    let face = a.map(|v| v * o.force_n[2] / a[2]);
    let inplane = [o.force_n[0] - face[0], o.force_n[1] - face[1]];
    let h = inplane[0].hypot(inplane[1]);
    assert!((face.iter().map(|v| v * v).sum::<f64>().sqrt() - 0.4 * h).abs() < 1e-9 * h, "face force μ_v |F_h|");
    // The rim point: the force-weighted mean of the engaged strips' rim points, R Σ fᵢ nᵢ / Σ fᵢ
    // (the in-plane force is −Σ fᵢ nᵢ).
    let r = [-radius * inplane[0] / o.normal_force_n, -radius * inplane[1] / o.normal_force_n, 0.0];
    let want = [r[1] * face[2] - r[2] * face[1], r[2] * face[0] - r[0] * face[2], r[0] * face[1] - r[1] * face[0]];
    assert!(want[2].abs() > 1e-3 * want[0].abs().max(want[1].abs()), "the case has a z torque to check: {want:?}");
    for i in 0..3 {
        assert!((o.torque_nm[i] - want[i]).abs() < 1e-9, "torque {:?}, want r × F_face = {want:?}", o.torque_nm);
    }
}

#[test]
fn each_rows_contact_force_is_the_mean_normal_force_since_the_previous_row() {
    // `contact_force_n` (contact.csv) averages the normal force over the row's physics steps: a
    // row with no contact since the previous one reads 0, and the rows in the wood read forces of
    // the size the F/T-equivalent estimate sees, not a vanishing fraction of them.
    let plan = cutbench::sim::generate::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    let ep = plan.simulate(&plan.specimens[0], 1).unwrap();
    assert!(ep.raw_rows.iter().all(|r| r.contact_force_n.is_finite() && r.contact_force_n >= 0.0));
    assert!(ep.raw_rows.iter().filter(|r| !r.contact).all(|r| r.contact_force_n == 0.0), "no contact, no force");
    let in_wood: Vec<f64> = ep.raw_rows.iter().filter(|r| r.contact).map(|r| r.contact_force_n).collect();
    assert!(!in_wood.is_empty(), "the smoke episode cuts");
    let peak = in_wood.iter().cloned().fold(0.0, f64::max);
    assert!(peak > 2.0 && peak < 200.0, "peak row force {peak:.3} N");
}

#[test]
fn episodes_that_differ_only_by_repetition_differ() {
    // The episode seed must depend on the repetition (issue 15: only an ablation test caught it).
    let plan = cutbench::sim::generate::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    let spec = &plan.specimens[0];
    let a = plan.scenario.sample_episode(&plan.catalogue, spec, 1);
    let b = plan.scenario.sample_episode(&plan.catalogue, spec, 2);
    assert_ne!(a.seed, b.seed);
    assert_ne!(a.contact, b.contact, "contact parameters are drawn per episode");
    assert_ne!(a.start_q_rad, b.start_q_rad, "start poses are drawn per episode");
}

#[test]
fn a_materials_speed_droop_is_drawn_per_episode_after_every_other_parameter() {
    let mut plan = cutbench::sim::generate::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    let spec = plan.specimens[0].clone();
    let before: Vec<_> = (1..=3).map(|r| plan.scenario.sample_episode(&plan.catalogue, &spec, r)).collect();
    assert!(before.iter().all(|p| p.contact.speed_droop == 0.0), "no speed_droop in the file: the capped law");
    let droop: cutbench::sim::dist::Param = toml::from_str::<BTreeMap<String, cutbench::sim::dist::Param>>("d = { dist = \"uniform\", min = 0.5, max = 1.0 }").unwrap().remove("d").unwrap();
    plan.catalogue.materials[spec.material].contact.speed_droop = Some(droop);
    let after: Vec<_> = (1..=3).map(|r| plan.scenario.sample_episode(&plan.catalogue, &spec, r)).collect();
    let drawn: Vec<f64> = after.iter().map(|p| p.contact.speed_droop).collect();
    // The ablation's probes see it with the removal family.
    let listed = cutbench::sim::scenario::family_values(&after[0], "removal");
    assert_eq!(listed.last().map(|p| (p.name, p.value)), Some(("speed_droop", drawn[0])));
    assert!(drawn.iter().all(|d| (0.5..=1.0).contains(d)) && drawn[0] != drawn[1], "{drawn:?}");
    for (a, b) in before.iter().zip(&after) {
        let mut b = b.clone();
        b.contact.speed_droop = 0.0;
        assert_eq!(*a, b, "drawn last: every other draw of the episode is unchanged");
    }
}

/// Per joint pair the correlation of the start angles the scenario `text` draws for specimen 0 over `n`
/// repetitions, and the median angle between each start pose's tool axis and their mean, degrees.
fn start_pose_spread(text: &str, n: u32) -> ([[f64; 6]; 6], f64) {
    let path = root().join("scenarios/start_spread.toml");
    let scenario = Scenario::parse(text, &path).unwrap();
    let catalogue = Catalogue::from_dir(&root().join("specimens")).unwrap();
    let specimens = scenario.selected_specimens(&catalogue, &path).unwrap();
    let q: Vec<[f64; 6]> = (1..=n).map(|r| scenario.sample_episode(&catalogue, &specimens[0], r).start_q_rad).collect();
    let mean: [f64; 6] = std::array::from_fn(|j| q.iter().map(|v| v[j]).sum::<f64>() / n as f64);
    let cov = |i: usize, j: usize| q.iter().map(|v| (v[i] - mean[i]) * (v[j] - mean[j])).sum::<f64>() / n as f64;
    let corr = std::array::from_fn(|i| std::array::from_fn(|j| cov(i, j) / (cov(i, i) * cov(j, j)).sqrt()));
    let kin = Kinematics::new(&model()).unwrap();
    let axes: Vec<[f64; 3]> = q.iter().map(|v| kin.tool(v).z_axis()).collect();
    let m: [f64; 3] = std::array::from_fn(|k| axes.iter().map(|a| a[k]).sum::<f64>());
    let norm = m.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut angles: Vec<f64> = axes.iter().map(|a| (a.iter().zip(&m).map(|(x, y)| x * y).sum::<f64>() / norm).clamp(-1.0, 1.0).acos().to_degrees()).collect();
    angles.sort_by(f64::total_cmp);
    (corr, angles[angles.len() / 2])
}

#[test]
fn correlated_start_offsets_keep_the_tool_axis_as_the_real_operator_does() {
    let text = scenario_text();
    assert!(text.contains("joint_offset_correlation"), "smoke.toml draws correlated start offsets");
    let (corr, tilt) = start_pose_spread(&text, 600);
    assert!((corr[3][4] + 0.94).abs() < 0.03, "j4/j5 correlation {} (file: -0.94)", corr[3][4]);
    assert!((corr[2][4] - 0.81).abs() < 0.05, "j3/j5 correlation {} (file: 0.81)", corr[2][4]);
    let start = text.find("joint_offset_correlation").unwrap();
    let end = start + text[start..].find("\n]\n").unwrap() + 3;
    let independent = format!("{}{}", &text[..start], &text[end..]);
    let (corr_i, tilt_i) = start_pose_spread(&independent, 600);
    assert!(corr_i[3][4].abs() < 0.1, "without the correlation the offsets are independent: {}", corr_i[3][4]);
    // The real cuts: the tool axis within 2.3 degrees of its specimen's mean (median); drawn
    // independently, the same joint spreads tilt it about three times as far.
    assert!(tilt < 3.5 && tilt_i > 2.0 * tilt, "median tool-axis tilt {tilt:.2} deg correlated, {tilt_i:.2} independent");
}

#[test]
fn an_unusable_start_offset_correlation_is_refused_naming_the_entry() {
    let text = scenario_text();
    let row4 = "[-0.36,  0.10, -0.79,  1.00, -0.94,  0.44]";
    assert!(text.contains(row4));
    let e = Scenario::parse(&text.replacen(row4, "[-0.36,  0.10, -0.79,  1.00, -0.50,  0.44]", 1), Path::new("scenarios/c.toml")).unwrap_err().to_string();
    assert!(e.contains("c.toml") && e.contains("start.joint_offset_correlation[3][4]") && e.contains("symmetric"), "{e}");
    let truncated = text.replacen("{ dist = \"normal\", mean = 0.0, std = 0.085 }", "{ dist = \"normal\", mean = 0.0, std = 0.085, max = 0.2 }", 1);
    let e = Scenario::parse(&truncated, Path::new("scenarios/c.toml")).unwrap_err().to_string();
    assert!(e.contains("start.joint_offset_rad[3]") && e.contains("untruncated normal"), "{e}");
    let strong = text.replace("-0.94", "-0.999").replace("-0.79", "0.79");
    let e = Scenario::parse(&strong, Path::new("scenarios/c.toml")).unwrap_err().to_string();
    assert!(e.contains("positive definite"), "{e}");
}

#[test]
fn the_operator_takes_the_blade_down_to_the_next_cut_height_before_the_first_contact() {
    let plan = cutbench::sim::generate::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    let levels = plan.scenario.rod.cut_levels.expect("smoke.toml cuts the rod on levels");
    let kin = Kinematics::new(&plan.robot).unwrap();
    let spec = &plan.specimens[0];
    // The first repetitions whose start is not on the lowest level (those move down a piece).
    let mut moved = 0;
    for rep in 1..=12 {
        let mut params = plan.scenario.sample_episode(&plan.catalogue, spec, rep);
        cutbench::sim::episode::place(&mut params, &kin);
        let start_z = kin.blade(&params.start_q_rad).position[2];
        let target = params.cut_height_m.expect("placed with its cut height");
        let nominal = params.nominal_start_q_rad;
        assert_eq!(target, levels.target_z_m(kin.blade(&nominal).position[2], start_z));
        if target == start_z {
            assert!(start_z < kin.blade(&nominal).position[2] - 0.5 * levels.spacing_m * (levels.count as f64 - 2.0), "only a start nearest the lowest level stays");
            continue;
        }
        assert!(target < start_z, "a cut moves down to the next level");
        let ep = cutbench::sim::episode::run(&plan.scenario, &plan.robot, &kin, params);
        let first = ep.rows.iter().find(|r| r.contact).expect("the blade reaches the rod");
        let z = kin.blade(&first.position_rad).position[2];
        assert!((z - target).abs() < 0.004, "rep {rep}: first contact at {z:.4} m, cut height {target:.4}, start {start_z:.4}");
        moved += 1;
        if moved == 2 {
            return;
        }
    }
    panic!("fewer than two of 12 repetitions moved down a level");
}

#[test]
fn a_rod_in_its_fixture_stays_put_whatever_the_start_pose_and_the_operator_still_reaches_it() {
    let text = scenario_text();
    assert!(text.contains("anchor = \"nominal\""), "smoke.toml keeps the rod in its fixture");
    let path = root().join("scenarios/anchor.toml");
    let kin = Kinematics::new(&model()).unwrap();
    let catalogue = Catalogue::from_dir(&root().join("specimens")).unwrap();
    // Per repetition: the start blade's x and the rod centre's x, for a rod in its fixture and
    // for one placed ahead of each start.
    let rods = |text: &str| -> Vec<(f64, f64, cutbench::sim::scenario::EpisodeParams)> {
        let scenario = Scenario::parse(text, &path).unwrap();
        let spec = scenario.selected_specimens(&catalogue, &path).unwrap()[0].clone();
        (1..=8)
            .map(|r| {
                let mut p = scenario.sample_episode(&catalogue, &spec, r);
                cutbench::sim::episode::place(&mut p, &kin);
                (kin.blade(&p.start_q_rad).position[0], p.rod.center_xy_m[0] - p.lateral_offset_m, p)
            })
            .collect()
    };
    let spread = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
    let fixed = rods(&text);
    let moving = rods(&text.replace("anchor = \"nominal\"", "anchor = \"start\""));
    let starts: Vec<f64> = fixed.iter().map(|r| r.0).collect();
    assert!(spread(&starts) > 0.01, "the start poses spread: {starts:?}");
    assert!(spread(&fixed.iter().map(|r| r.1).collect::<Vec<_>>()) < 1e-9, "the fixture does not move with the start");
    let offsets: Vec<f64> = moving.iter().map(|r| r.1 - r.0).collect();
    assert!(spread(&offsets) < 0.5 * spread(&starts), "placed ahead of each start, the rod follows it: {offsets:?} vs starts {starts:?}");
    // The start farthest off the rod's line across the feed still cuts.
    let far = fixed.iter().max_by(|a, b| (a.0 - a.1).abs().total_cmp(&(b.0 - b.1).abs())).unwrap();
    assert!((far.0 - far.1).abs() > 0.005, "a start off the line: {:.4}", far.0 - far.1);
    let scenario = Scenario::parse(&text, &path).unwrap();
    let ep = cutbench::sim::episode::run(&scenario, &model(), &kin, far.2.clone());
    assert!(!ep.summary.missed && ep.rows.iter().any(|r| r.contact), "the operator aims at the rod and cuts it: {:?}", ep.summary);
}

#[test]
fn unusable_cut_levels_are_refused_naming_the_field() {
    let text = scenario_text();
    let line = "cut_levels = { count = 3, spacing_m = 0.0287 }";
    assert!(text.contains(line));
    for (bad, expect) in [
        ("cut_levels = { count = 1, spacing_m = 0.0287 }", "count >= 2"),
        ("cut_levels = { count = 3, spacing_m = -0.01 }", "spacing_m > 0"),
        ("cut_levels = { count = 9, spacing_m = 0.0287 }", "clamp_depth_m"),
    ] {
        let e = Scenario::parse(&text.replace(line, bad), Path::new("scenarios/levels.toml")).unwrap_err().to_string();
        assert!(e.contains("levels.toml") && e.contains("rod.cut_levels") && e.contains(expect), "{e}");
    }
    let e = Scenario::parse(&text.replace(line, "cut_levels = { count = 3, spacing = 0.0287 }"), Path::new("scenarios/levels.toml")).unwrap_err().to_string();
    assert!(e.contains("levels.toml") && e.contains("spacing"), "{e}");
}

#[test]
fn the_real_cuts_step_down_the_rod_and_the_fitted_levels_predict_held_out_specimens() {
    let real = cutbench::dataset::load_root(&common::real_root()).unwrap();
    let kin = Kinematics::new(&model()).unwrap();
    let cuts: Vec<_> = real.cuts.iter().collect();
    let h = cutbench::dataset::cut_heights::cut_heights(&cuts, |q| kin.blade(q).position[2]);
    let fit = cutbench::dataset::cut_heights::fit_levels(&h).unwrap();
    // The shipped scenarios carry this fit.
    assert_eq!(fit.levels.count, 3, "{fit:?}");
    assert!((fit.levels.spacing_m - 0.0287).abs() < 0.0005, "{fit:?}");
    let m = cutbench::dataset::cut_heights::moves(&h);
    assert!(m.down_share > 0.5 && m.up_share > 0.25 && m.start_move_correlation.unwrap() < -0.6, "{m:?}");
    let held = cutbench::dataset::cut_heights::held_out(&h).unwrap();
    assert!(held.median_abs_levels_m < 0.7 * held.median_abs_start_m && held.rmse_levels_m < held.rmse_start_m, "{held:?}");
}

/// `cutbench generate` of the smoke scenario into `out` as a separate process with `env`.
fn generate_process(out: &Path, env: &[(&str, String)]) -> std::process::Child {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench"));
    c.args(["generate", "--no-progress", "--threads", "1", "--scenario"]).arg(root().join("scenarios/smoke.toml")).arg("--out").arg(out);
    for v in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "JOB_COMPLETION_INDEX", "CUTBENCH_SHARD_COUNT"] {
        c.env_remove(v);
    }
    c.envs(env.iter().map(|(k, v)| (*k, v.clone()))).stderr(std::process::Stdio::piped()).stdout(std::process::Stdio::null());
    c.spawn().unwrap()
}

fn verify(dir: &Path, extra: &[&str]) -> (bool, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench")).arg("verify").arg(dir).args(extra).output().unwrap();
    (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

#[test]
fn slurm_and_kubernetes_shards_run_at_once_into_one_folder_give_the_unsharded_bytes_and_verify_names_what_is_missing() {
    let d = tempfile::tempdir().unwrap();
    let whole = d.path().join("whole");
    run(&whole, 2, None);
    assert!(verify(&whole, &[]).0);
    // A SLURM array --array=1-3 and a Kubernetes Indexed Job of 2 completions, all shards at once.
    let slurm = d.path().join("slurm");
    let jobs: Vec<_> = (1..=3).map(|id| generate_process(&slurm, &[("SLURM_ARRAY_TASK_ID", id.to_string()), ("SLURM_ARRAY_TASK_COUNT", "3".into()), ("SLURM_ARRAY_TASK_MIN", "1".into())])).collect();
    for (i, j) in jobs.into_iter().enumerate() {
        let o = j.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains(&format!("shard {}/3 (from SLURM_ARRAY_TASK_ID", i + 1)), "{err}");
    }
    let k8s = d.path().join("k8s");
    let jobs: Vec<_> = (0..2).map(|i| generate_process(&k8s, &[("JOB_COMPLETION_INDEX", i.to_string()), ("CUTBENCH_SHARD_COUNT", "2".into())])).collect();
    for j in jobs {
        let o = j.wait_with_output().unwrap();
        assert!(o.status.success() && String::from_utf8_lossy(&o.stderr).contains("(from JOB_COMPLETION_INDEX"), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let t = tree(&whole);
    assert!(t == tree(&slurm), "SLURM shards differ from one unsharded run");
    assert!(t == tree(&k8s), "Kubernetes shards differ from one unsharded run");
    let (ok, out) = verify(&slurm, &["--shards", "3"]);
    assert!(ok, "{out}");
    assert!(out.contains("4/4 episodes complete"), "{out}");
    // A deleted episode and a truncated file: verify fails and names them and their shards.
    std::fs::remove_dir_all(slurm.join("data/cut_12/cut_12_1")).unwrap();
    let f = slurm.join("data/cut_1/cut_1_2/joint_4.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    std::fs::write(&f, &text[..text.len() / 2]).unwrap();
    let (ok, out) = verify(&slurm, &["--shards", "3"]);
    assert!(!ok, "{out}");
    assert!(out.contains("2/4 episodes complete"), "{out}");
    assert!(out.contains("cut_12_1 (shard 3/3): missing"), "{out}");
    assert!(out.contains("cut_1_2 (shard 2/3): joint_4.csv: changed or cut short"), "{out}");
    assert!(out.contains("rerun shards 2,3 of 3"), "{out}");
    // Rerunning those shards repairs the root.
    for id in [2, 3] {
        let o = generate_process(&slurm, &[("SLURM_ARRAY_TASK_ID", id.to_string()), ("SLURM_ARRAY_TASK_COUNT", "3".into()), ("SLURM_ARRAY_TASK_MIN", "1".into())]).wait_with_output().unwrap();
        assert!(o.status.success());
    }
    assert!(verify(&slurm, &[]).0);
    assert!(t == tree(&slurm));
    // Not a generated root, and a malformed shard variable: clear errors.
    let (ok, out) = verify(d.path(), &[]);
    assert!(!ok && out.contains("manifest.json") && out.contains("not a cutbench generated root"), "{out}");
    let o = generate_process(&d.path().join("bad"), &[("JOB_COMPLETION_INDEX", "0".into())]).wait_with_output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("CUTBENCH_SHARD_COUNT"));
    assert!(!d.path().join("bad").exists(), "nothing is written before the shard is known");
}

#[test]
fn the_shard_comes_from_the_flag_then_slurm_then_kubernetes() {
    use cutbench::sim::shard::{resolve, shard_of, ShardSource};
    let env = |pairs: &'static [(&'static str, &'static str)]| move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
    assert_eq!(resolve(None, env(&[])).unwrap(), None);
    let s = resolve(Some((2, 5)), env(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")])).unwrap().unwrap();
    assert_eq!((s.k, s.n, s.source), (2, 5, ShardSource::Flag));
    let s = resolve(None, env(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")])).unwrap().unwrap();
    assert_eq!((s.k, s.n, s.source), (1, 3, ShardSource::Slurm));
    let s = resolve(None, env(&[("SLURM_ARRAY_TASK_ID", "7"), ("SLURM_ARRAY_TASK_COUNT", "4"), ("SLURM_ARRAY_TASK_MIN", "5")])).unwrap().unwrap();
    assert_eq!((s.k, s.n), (3, 4));
    let s = resolve(None, env(&[("JOB_COMPLETION_INDEX", "3"), ("CUTBENCH_SHARD_COUNT", "4")])).unwrap().unwrap();
    assert_eq!((s.k, s.n, s.source), (4, 4, ShardSource::Kubernetes));
    for (bad, names) in [
        (&[("SLURM_ARRAY_TASK_ID", "2")][..], "SLURM_ARRAY_TASK_COUNT"),
        (&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "2")][..], "SLURM_ARRAY_TASK_ID=x"),
        (&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "3")][..], "outside 1..=3"),
        (&[("JOB_COMPLETION_INDEX", "4"), ("CUTBENCH_SHARD_COUNT", "4")][..], "outside 1..=4"),
        (&[("JOB_COMPLETION_INDEX", "1")][..], "CUTBENCH_SHARD_COUNT"),
    ] {
        let pairs: &'static [(&'static str, &'static str)] = Box::leak(bad.to_vec().into_boxed_slice());
        let e = resolve(None, env(pairs)).unwrap_err();
        assert!(e.contains(names), "{e}");
    }
    // Shard K of N generates the episodes at positions i % N == K − 1.
    assert_eq!((0..7).map(|i| shard_of(i, 3)).collect::<Vec<_>>(), vec![1, 2, 3, 1, 2, 3, 1]);
}

#[test]
fn the_shipped_slurm_script_runs_a_shard_and_the_kubernetes_job_counts_its_shards() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let o = std::process::Command::new("bash")
        .arg(root().join("deploy/slurm/generate.sbatch"))
        .arg(root().join("scenarios/smoke.toml"))
        .arg(&out)
        .env("CUTBENCH", env!("CARGO_BIN_EXE_cutbench"))
        .envs([("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "2"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_CPUS_PER_TASK", "1")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("shard 2/2 (from SLURM"), "{err}");
    let m: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["episodes"].as_array().unwrap().len(), 2, "shard 2 of 2 of the smoke scenario's 4 episodes");
    // The Job's shard count is its number of completions, and it runs `generate`.
    let job = std::fs::read_to_string(root().join("deploy/kubernetes/generate-job.yaml")).unwrap();
    let value_after = |key: &str| job.split(key).nth(1).and_then(|r| r.split_whitespace().next()).map(|v| v.trim_matches('"').to_string());
    assert_eq!(value_after("completions:"), value_after("CUTBENCH_SHARD_COUNT\n              value:"));
    assert!(job.contains("completionMode: Indexed") && job.contains("- generate"));
}

#[test]
fn export_npz_of_a_synthetic_root_carries_the_ground_truth_contact_and_refuses_bad_input() {
    let d = tempfile::tempdir().unwrap();
    let syn = d.path().join("syn");
    run(&syn, 2, None);
    let exp = d.path().join("npz");
    let cmd = |args: &[&str]| std::process::Command::new(env!("CARGO_BIN_EXE_cutbench")).args(args).output().unwrap();
    let o = cmd(&["export", "--format", "npz", "--history-steps", "3", "--root", syn.to_str().unwrap(), "--out", exp.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a: std::collections::BTreeMap<String, candle_core::Tensor> = candle_core::Tensor::read_npz(exp.join("windows.npz")).unwrap().into_iter().collect();
    assert_eq!(a["x"].dims()[1..], [3, 18]);
    // Each window's contact label is contact.csv's at the window's last row, of its own cut.
    let (spec, rep, end, contact): (Vec<i64>, Vec<i64>, Vec<i64>, Vec<u8>) =
        (a["specimen"].to_vec1().unwrap(), a["repetition"].to_vec1().unwrap(), a["end_row"].to_vec1().unwrap(), a["contact"].to_vec1().unwrap());
    assert!(contact.contains(&1) && contact.contains(&0));
    for i in 0..contact.len() {
        let rows = cutbench::dataset::layout::read_contact(&cutbench::dataset::layout::cut_dir(&syn, spec[i] as u32, rep[i] as u32)).unwrap().unwrap();
        assert_eq!(rows[end[i] as usize].contact as u8, contact[i], "window {i}");
    }
    // The raw window ends at the row it names: its last position of joint 1 is that row's.
    let cut = cutbench::dataset::loader::load_cut(&cutbench::dataset::layout::cut_dir(&syn, spec[0] as u32, rep[0] as u32), spec[0] as u32, rep[0] as u32).unwrap();
    let x0: Vec<f64> = a["x"].get(0).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert_eq!(x0[2 * 18], cut.position_rad[end[0] as usize][0]);
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(exp.join("windows.json")).unwrap()).unwrap();
    assert_eq!(meta["arrays"]["contact"]["shape"][0].as_u64().unwrap() as usize, contact.len());
    // An existing --out, a root that is not a dataset, an unknown format: clear errors, nothing written.
    let o = cmd(&["export", "--format", "npz", "--root", syn.to_str().unwrap(), "--out", exp.to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not empty"), "{}", String::from_utf8_lossy(&o.stderr));
    // The library's own check (not only the CLI's): a file is refused, the path named once.
    let file = d.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    let e = cutbench::export::check_out(&file).unwrap_err().to_string();
    assert!(e.contains("is a file") && e.matches("a_file").count() == 1, "{e}");
    let o = cmd(&["export", "--format", "npz", "--root", d.path().join("nothing").to_str().unwrap(), "--out", d.path().join("e2").to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not found"));
    assert!(!d.path().join("e2").exists());
    let o = cmd(&["export", "--format", "hdf5", "--root", syn.to_str().unwrap(), "--out", d.path().join("e3").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("hdf5") && err.contains("npz"), "{err}");
}

#[test]
fn export_lerobot_round_trips_to_the_source_csvs() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let d = tempfile::tempdir().unwrap();
    let syn = d.path().join("syn");
    run(&syn, 2, None);
    let out = d.path().join("lerobot");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench")).args(["export", "--format", "lerobot", "--root"]).arg(&syn).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap()).unwrap();
    assert_eq!(info["codebase_version"], "v3.0");
    assert_eq!(info["total_episodes"], 4);
    // Every frame of the data file against the joint files and contact.csv it came from.
    let rows = |p: &Path| -> Vec<BTreeMap<String, Field>> {
        let r = SerializedFileReader::new(std::fs::File::open(p).unwrap()).unwrap();
        r.get_row_iter(None).unwrap().map(|row| row.unwrap().get_column_iter().map(|(k, v)| (k.clone(), v.clone())).collect()).collect()
    };
    let frames = rows(&out.join("data/chunk-000/file-000.parquet"));
    let episodes = rows(&out.join("meta/episodes/chunk-000/file-000.parquet"));
    assert_eq!(frames.len() as u64, info["total_frames"].as_u64().unwrap());
    let long = |f: &Field| if let Field::Long(v) = f { *v } else { panic!("{f:?} is not an int64") };
    let list = |f: &Field| -> Vec<f32> {
        let Field::ListInternal(l) = f else { panic!("{f:?} is not a list") };
        l.elements().iter().map(|e| if let Field::Float(x) = e { *x } else { panic!("{e:?}") }).collect()
    };
    let data = cutbench::dataset::load_root(&syn).unwrap();
    let mut checked = 0;
    for ep in &episodes {
        let (spec, rep) = (long(&ep["specimen"]) as u32, long(&ep["repetition"]) as u32);
        let cut = data.cuts.iter().find(|c| c.specimen == spec && c.repetition == rep).unwrap();
        let contact = cutbench::dataset::layout::read_contact(&cut.path).unwrap().unwrap();
        let (from, to) = (long(&ep["dataset_from_index"]) as usize, long(&ep["dataset_to_index"]) as usize);
        assert_eq!(to - from, cut.time_s.len());
        for (r, f) in frames[from..to].iter().enumerate() {
            let f32s = |v: &[f64; 6]| v.iter().map(|&x| x as f32).collect::<Vec<_>>();
            assert_eq!(list(&f["observation.state"]), f32s(&cut.position_rad[r]));
            assert_eq!(list(&f["observation.velocity"]), f32s(&cut.velocity_rad_per_s[r]));
            assert_eq!(list(&f["observation.effort"]), f32s(&cut.torque_nm[r]));
            assert_eq!(f["timestamp"], Field::Float(cut.time_s[r] as f32));
            assert_eq!(long(&f["cutting"]), cut.cutting[r] as i64);
            assert_eq!(long(&f["material"]), cut.material as i64);
            assert_eq!(long(&f["thickness"]), cut.thickness as i64);
            assert_eq!(long(&f["contact"]), contact[r].contact as i64);
            assert_eq!((long(&f["frame_index"]), long(&f["index"])), (r as i64, (from + r) as i64));
            assert_eq!(long(&f["episode_index"]), long(&ep["episode_index"]));
            checked += 1;
        }
    }
    assert_eq!(checked, frames.len());
    // The task of an episode is its specimen's; stats cover every feature.
    let tasks = rows(&out.join("meta/tasks.parquet"));
    assert!(tasks.iter().any(|t| t["__index_level_0__"] == Field::Str("cut a 3/8 in Hardwood rod".into())), "{tasks:?}");
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("meta/stats.json")).unwrap()).unwrap();
    for k in info["features"].as_object().unwrap().keys() {
        assert!(stats[k]["count"][0].as_u64() == Some(frames.len() as u64), "stats of {k}");
    }
    // An existing output is refused.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cutbench")).args(["export", "--format", "lerobot", "--root"]).arg(&syn).arg("--out").arg(&out).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not empty"));
}

#[test]
fn the_hand_set_controller_moves_the_tool_at_gain_times_command() {
    use cutbench::sim::controller::ControllerSample;
    let c = ControllerSample {
        gain: [0.9, 1.1, 0.7, 1.0, 1.0, 1.0],
        dead_time_s: 0.1,
        lag_s: 0.1,
        dls_damping: 0.05,
        servo_bandwidth_hz: 8.0,
        servo_damping_ratio: 0.9,
        pose_feedback_per_s: 0.0,
        identified: None,
    };
    let v = c.steady_velocity(&[0.02, -0.01, -0.05, 0.3, 0.0, 0.0]);
    let want = [0.9 * 0.02, 1.1 * -0.01, 0.7 * -0.05];
    for k in 0..3 {
        assert!((v[k] - want[k]).abs() < 1e-15, "{v:?} vs {want:?}");
    }
    assert_eq!(c.steady_velocity(&[0.0; 6]), [0.0; 3]);
}

/// Sensors without noise, bias or drift: a 2 Hz torque filter, the driver's velocity scale.
fn noiseless_sensor() -> cutbench::sim::sensor::SensorSample {
    cutbench::sim::sensor::SensorSample {
        torque_noise_nm: [0.0; 6],
        torque_noise_running_nm: [0.0; 6],
        torque_noise_per_speed: [0.0; 6],
        torque_bias_nm: [0.0; 6],
        torque_drift_nm: [0.0; 6],
        torque_drift_corr_s: 0.5,
        torque_quantization_nm: 0.0,
        torque_filter_hz: 2.0,
        velocity_scale: 1.07,
        velocity_noise_rad_per_s: [0.0; 6],
        velocity_noise_per_speed: [0.0; 6],
        velocity_dead_band_rad_per_s: [0.0; 6],
        velocity_noise_floor_rad_per_s: [0.0; 6],
    }
}

#[test]
fn torque_sensors_filter_bias_drift_and_quantise_as_configured() {
    use cutbench::sim::sensor::Sensors;
    let base = noiseless_sensor();
    let mut rng = cutbench::seed::rng(5, "sensor-test");
    let dt = 0.001;
    // A torque step through the first-order low-pass: 1 − e^{−1} of it after one time constant.
    let mut s = Sensors::new(base.clone());
    s.update(&[0.0; 6], dt, &mut rng);
    let tau_s = 1.0 / (2.0 * std::f64::consts::PI * base.torque_filter_hz);
    for _ in 0..(tau_s / dt).round() as usize {
        s.update(&[1.0, 2.0, 0.0, 0.0, 0.0, -1.0], dt, &mut rng);
    }
    let r = s.read_torque(&[0.0; 6], &mut rng);
    let k = 1.0 - (-1.0f64).exp();
    assert!((r[0] - k).abs() < 0.01 && (r[1] - 2.0 * k).abs() < 0.02 && (r[5] + k).abs() < 0.01, "{r:?}");
    // Bias adds, quantisation rounds to its step.
    let mut p = base.clone();
    p.torque_bias_nm = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
    p.torque_quantization_nm = 0.25;
    let mut s = Sensors::new(p);
    s.update(&[1.1, 0.0, 0.0, 0.0, 0.0, 0.0], dt, &mut rng);
    assert_eq!(s.read_torque(&[0.0; 6], &mut rng)[0], 1.5, "1.1 + 0.5 rounded to 0.25 steps");
    // The drift is a stationary process of the configured std.
    let mut p = base.clone();
    p.torque_drift_nm = [0.2; 6];
    let mut s = Sensors::new(p);
    let mut readings = Vec::new();
    for step in 0..300_000 {
        s.update(&[0.0; 6], dt, &mut rng);
        if step % 100 == 0 && step > 5_000 {
            readings.push(s.read_torque(&[0.0; 6], &mut rng)[2]);
        }
    }
    let m = readings.iter().sum::<f64>() / readings.len() as f64;
    let sd = (readings.iter().map(|v| (v - m).powi(2)).sum::<f64>() / readings.len() as f64).sqrt();
    assert!((sd - 0.2).abs() < 0.05, "drift std {sd}, configured 0.2");
    // Velocities are scaled like the driver's and exact without noise.
    assert_eq!(s.read_velocity(&[0.5, 0.0, 0.0, 0.0, 0.0, -0.1], &mut rng)[0], 0.5 * 1.07);
    // With noise: none on a still joint, the configured std once it moves (plus the per-speed part).
    let mut p = base.clone();
    p.velocity_noise_rad_per_s = [0.01; 6];
    p.velocity_noise_per_speed = [0.1; 6];
    let s = Sensors::new(p);
    let qd = [0.0, 0.01, 0.2, 0.0, 0.0, 0.0];
    let reads: Vec<[f64; 6]> = (0..20_000).map(|_| s.read_velocity(&qd, &mut rng)).collect();
    let sd = |j: usize| {
        let m = reads.iter().map(|r| r[j]).sum::<f64>() / reads.len() as f64;
        assert!((m - qd[j] * 1.07).abs() < 1e-3, "joint {j}: mean {m}");
        (reads.iter().map(|r| (r[j] - m).powi(2)).sum::<f64>() / reads.len() as f64).sqrt()
    };
    assert_eq!(sd(0), 0.0);
    assert!((sd(1) - (0.005 + 0.001)).abs() < 0.0005, "{}", sd(1));
    assert!((sd(2) - (0.01 + 0.02)).abs() < 0.002, "{}", sd(2));
    // The dead band: a reading within ±d is reported as exactly 0, one outside it untouched.
    // Without noise: a deterministic cut at d / scale.
    let mut p = base.clone();
    p.velocity_dead_band_rad_per_s = [0.01; 6];
    let s = Sensors::new(p.clone());
    let r = s.read_velocity(&[0.009, -0.009, 0.0095, 0.0093, -0.02, 0.5], &mut rng);
    assert_eq!(r, [0.0, 0.0, 0.0095 * 1.07, 0.0, -0.02 * 1.07, 0.5 * 1.07], "cut at 0.01 / 1.07 = 0.00935 rad/s");
    // With noise: the zero fraction is P(|s v + σ ξ| < d), falling with the speed.
    p.velocity_noise_rad_per_s = [0.01; 6];
    let s = Sensors::new(p.clone());
    let qd = [0.0, 0.005, 0.01, 0.02, 0.05, 0.2];
    let reads: Vec<[f64; 6]> = (0..20_000).map(|_| s.read_velocity(&qd, &mut rng)).collect();
    let zeros: Vec<f64> = (0..6).map(|j| reads.iter().filter(|r| r[j] == 0.0).count() as f64 / reads.len() as f64).collect();
    // σ = 0.01 · min(v / 0.02, 1): joint 2 at 0.005 rad/s has σ 0.0025, P(|0.00535 + 0.0025 ξ| < 0.01) = Φ(1.86) − Φ(−6.1) ≈ 0.969.
    assert_eq!(zeros[0], 1.0, "a still joint reads 0");
    assert!((zeros[1] - 0.969).abs() < 0.01, "{zeros:?}");
    // Joint 4 at 0.02 rad/s: P(|0.0214 + 0.01 ξ| < 0.01) = Φ(−1.14) − Φ(−3.14) ≈ 0.126.
    assert!((zeros[3] - 0.126).abs() < 0.01, "{zeros:?}");
    assert!(zeros.windows(2).all(|w| w[1] <= w[0]) && zeros[5] == 0.0, "{zeros:?}");
    assert!(reads.iter().all(|r| r.iter().all(|v| *v == 0.0 || v.abs() >= 0.01)), "no reading inside the band survives");
    // A noise floor: a still joint reads noise of that std, and the band zeroes part of it,
    // P(|0.008 ξ| < 0.01) = 2 Φ(1.25) − 1 ≈ 0.789; a fast joint keeps its larger noise.
    p.velocity_noise_floor_rad_per_s = [0.008; 6];
    p.velocity_dead_band_rad_per_s = [0.0, 0.01, 0.0, 0.0, 0.0, 0.0];
    let s = Sensors::new(p);
    let reads: Vec<[f64; 6]> = (0..20_000).map(|_| s.read_velocity(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.2], &mut rng)).collect();
    let n = reads.len() as f64;
    let rms = |j: usize| (reads.iter().map(|r| r[j] * r[j]).sum::<f64>() / n).sqrt();
    assert!((rms(0) / 0.008 - 1.0).abs() < 0.03, "still joint, floor only: rms {}", rms(0));
    let zero1 = reads.iter().filter(|r| r[1] == 0.0).count() as f64 / n;
    assert!((zero1 - 0.789).abs() < 0.01, "floor and band: zero fraction {zero1}");
    let fast = (reads.iter().map(|r| (r[5] - 0.2 * 1.07).powi(2)).sum::<f64>() / n).sqrt();
    // Joint 6 at 0.2 rad/s: its noise is 0.01 · min(0.2 / 0.02, 1) = 0.01 (no per-speed term
    // here), above the floor, and stays so.
    assert!((fast / 0.01 - 1.0).abs() < 0.03, "the floor does not change a larger noise: {fast}");
}

#[test]
fn a_running_arm_reads_more_torque_noise_the_faster_its_joint_turns() {
    use cutbench::sim::sensor::{SensorSample, Sensors};
    let quiet = SensorSample { torque_noise_nm: [0.02; 6], torque_filter_hz: 20.0, ..noiseless_sensor() };
    let std_at = |p: &SensorSample, qd: f64| {
        let mut rng = cutbench::seed::rng(9, "running-noise");
        let mut s = Sensors::new(p.clone());
        s.update(&[1.0; 6], 0.001, &mut rng);
        let r: Vec<f64> = (0..40_000).map(|_| s.read_torque(&[qd; 6], &mut rng)[5]).collect();
        let m = r.iter().sum::<f64>() / r.len() as f64;
        (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
    };
    // Without the running terms the reading does not depend on the speed, to the bit.
    let mut a = Sensors::new(quiet.clone());
    let mut b = Sensors::new(quiet.clone());
    let (mut ra, mut rb) = (cutbench::seed::rng(3, "x"), cutbench::seed::rng(3, "x"));
    a.update(&[0.5; 6], 0.001, &mut ra);
    b.update(&[0.5; 6], 0.001, &mut rb);
    assert_eq!(a.read_torque(&[0.0; 6], &mut ra), b.read_torque(&[0.7; 6], &mut rb));
    // With them: the parked noise and `running + per_speed · |q̇|` in quadrature.
    let mut p = quiet.clone();
    p.torque_noise_running_nm = [0.07; 6];
    p.torque_noise_per_speed = [0.3; 6];
    for (qd, want) in [(0.0, 0.02f64.hypot(0.07)), (0.5, 0.02f64.hypot(0.07 + 0.15)), (-0.5, 0.02f64.hypot(0.22))] {
        let sd = std_at(&p, qd);
        assert!((sd / want - 1.0).abs() < 0.03, "at {qd} rad/s: std {sd:.4}, expected {want:.4}");
    }
    // The expected reading has no random part: two draws agree, and equal the filtered torque.
    let mut e = Sensors::new(p.expected());
    let mut rng = cutbench::seed::rng(4, "expected");
    e.update(&[1.25; 6], 0.001, &mut rng);
    assert_eq!(e.read_torque(&[0.4; 6], &mut rng), [1.25; 6]);
    assert_eq!(e.read_torque(&[0.4; 6], &mut rng), [1.25; 6]);
}

#[test]
fn a_control_rate_faster_than_the_physics_step_is_refused() {
    let text = scenario_text().replace("control_rate_hz = 100.0", "control_rate_hz = 5000.0");
    assert!(text.contains("5000.0"));
    let e = Scenario::parse(&text, Path::new("scenarios/fast.toml")).unwrap_err().to_string();
    assert!(e.contains("fast.toml") && e.contains("control_rate_hz") && e.contains("no faster than the physics step"), "{e}");
}

#[test]
fn a_twist_beyond_the_joint_speed_limits_is_scaled_down_to_them() {
    let (kin, mut arm, mut ctrl, dt) = arm_and_controller([1.0; 6]);
    let limit = model().velocity_limit_rad_per_s;
    let mut worst: f64 = 0.0;
    for _ in 0..1500 {
        let (explicit, _) = ctrl.step(&kin, arm.gravity_torque(), [0.0, -2.0, 1.0, 0.0, 0.0, 0.0], arm.q(), arm.qd(), dt);
        arm.step(&explicit, [0.0; 3], [0.0; 3]);
        let qd = arm.qd();
        worst = worst.max((0..6).map(|i| qd[i].abs() / limit[i]).fold(0.0, f64::max));
    }
    // The fastest joint runs near its limit (the command asks for far more), never well above.
    assert!(worst > 0.7 && worst < 1.15, "fastest joint at {worst:.2} × its limit");
}

fn model_with_armature(a: f64) -> RobotModel {
    model_with(RobotSpec { armature_kg_m2: [a; 6], ..RobotSpec::default() })
}

#[test]
fn the_armature_adds_to_the_joint_inertia_and_the_torque_sensor_does_not_feel_it() {
    // The armature adds to each joint's inertia and slows the response to a torque; the torque
    // at the actuator's output (what its sensor reads: applied − armature × q̈) is what the links
    // alone needed — applied to the same arm without armature, it gives the same motion.
    let start = |a: f64| settled_arm(&model_with_armature(a));
    let (mut bare, mut geared) = (start(0.0), start(0.4));
    let (i0, i) = (bare.joint_inertia(), geared.joint_inertia());
    for j in 0..6 {
        assert!(i[j] >= i0[j] + 0.4 - 1e-6, "joint {} inertia {:.4} → {:.4} kg·m² with 0.4 of armature", j + 1, i0[j], i[j]);
    }
    // Hold against gravity and push joints 1 and 4.
    let mut applied = geared.gravity_torque();
    applied[0] += 2.0;
    applied[3] += 0.5;
    let before = geared.qd();
    geared.step(&applied, [0.0; 3], [0.0; 3]);
    let qd_geared = geared.qd();
    let rotor = geared.rotor_torque();
    assert_eq!(start(0.0).rotor_torque(), [0.0; 6], "no armature, no rotor torque");
    for j in 0..6 {
        assert!((rotor[j] - 0.4 * (qd_geared[j] - before[j]) / 0.001).abs() < 1e-9, "rotor torque = armature × q̈");
    }
    let output: [f64; 6] = std::array::from_fn(|j| applied[j] - rotor[j]);
    let mut free = start(0.0);
    free.step(&applied, [0.0; 3], [0.0; 3]);
    bare.step(&output, [0.0; 3], [0.0; 3]);
    let (fast, same) = (free.qd(), bare.qd());
    assert!(qd_geared[0].abs() < 0.5 * fast[0].abs(), "the rotor slows joint 1: {:.5} vs {:.5} rad/s after one step", qd_geared[0], fast[0]);
    for j in 0..6 {
        assert!((same[j] - qd_geared[j]).abs() < 0.02 * qd_geared[0].abs() + 1e-7, "joint {}: {:.6} (output torque on the bare arm) vs {:.6} (geared arm)", j + 1, same[j], qd_geared[j]);
    }
}

#[test]
fn the_armature_keeps_the_wrist_from_being_knocked_by_a_blade_impulse() {
    // A 20 ms, 100 N sideways blow on the blade (a vibration spike at first contact) while the
    // servo holds the start pose: with the actuators' reflected rotor inertia the wrist
    // barely moves; without it the 6.8 N·m wrist actuators saturate and the wrist is thrown.
    use cutbench::sim::controller::{Controller, ControllerSample};
    let peak_wrist_speed = |a: f64| {
        let m = model_with_armature(a);
        let kin = Kinematics::new(&m).unwrap();
        let mut arm = settled_arm(&m);
        let params =
            ControllerSample { gain: [1.0; 6], dead_time_s: 0.0, lag_s: 0.05, dls_damping: 0.02, servo_bandwidth_hz: 30.0, servo_damping_ratio: 4.0, pose_feedback_per_s: 0.0, identified: None };
        let mut ctrl = Controller::new(params, Q_START, arm.joint_inertia(), m.velocity_limit_rad_per_s, m.effort_limit_nm, 0.001);
        arm.set_joint_damping(&ctrl.damping());
        let mut peak: f64 = 0.0;
        for step in 0..300 {
            let (explicit, _) = ctrl.step(&kin, arm.gravity_torque(), [0.0; 6], arm.q(), arm.qd(), 0.001);
            let f = if (50..70).contains(&step) { [100.0, 0.0, 0.0] } else { [0.0; 3] };
            arm.step(&explicit, f, [0.0; 3]);
            peak = peak.max(arm.qd()[3..].iter().fold(0.0, |m, v| m.max(v.abs())));
        }
        peak
    };
    let (bare, geared) = (peak_wrist_speed(0.0), peak_wrist_speed(0.2));
    assert!(geared < 0.5 * bare, "peak wrist speed {bare:.3} rad/s without armature, {geared:.3} with");
    // Its motors bounded (peak 6.8 N·m, 2.35× that resisting), the geared wrist is still knocked
    // to 1.1 rad/s by this long blow; without the armature, to 3.8.
    assert!(geared < 1.5 * 0.8378, "the geared wrist stays below 1.5× its rated speed (0.84 rad/s): {geared:.3} rad/s");
}

#[test]
fn a_knocked_joint_is_brought_back_at_no_more_than_its_rated_speed() {
    // The shipped servo (30 Hz, damping ratio 4) holds the start pose; the wrist's j4 starts
    // 0.3 rad off it. As a plain PD it would come back at K_p / K_d × the error (7 rad/s asked,
    // 2.3 reached within the 6.8 N·m peak, measured); the cascade's speed command is bounded by the
    // joint's rated speed (0.84 rad/s), so it returns at that speed, and it does return.
    use cutbench::sim::controller::{Controller, ControllerSample};
    let m = model();
    let kin = Kinematics::new(&m).unwrap();
    let mut arm = settled_arm(&m);
    let params = ControllerSample { gain: [1.0; 6], dead_time_s: 0.0, lag_s: 0.05, dls_damping: 0.02, servo_bandwidth_hz: 30.0, servo_damping_ratio: 4.0, pose_feedback_per_s: 0.0, identified: None };
    let mut ctrl = Controller::new(params, Q_START, arm.joint_inertia(), m.velocity_limit_rad_per_s, m.effort_limit_nm, 0.001);
    arm.set_joint_damping(&ctrl.damping());
    let mut knocked = Q_START;
    knocked[3] += 0.3;
    arm.set_q(&knocked);
    let rated = m.velocity_limit_rad_per_s[3];
    let (mut peak, mut back_at) = (0.0f64, None);
    for step in 0..1000 {
        let (explicit, _) = ctrl.step(&kin, arm.gravity_torque(), [0.0; 6], arm.q(), arm.qd(), 0.001);
        arm.step(&explicit, [0.0; 3], [0.0; 3]);
        peak = peak.max(arm.qd()[3].abs());
        if back_at.is_none() && (arm.q()[3] - Q_START[3]).abs() < 0.01 {
            back_at = Some(step);
        }
    }
    assert!(peak <= 1.02 * rated, "j4 came back at up to {peak:.3} rad/s, rated {rated:.3}");
    assert!(peak >= 0.95 * rated, "j4 came back at {peak:.3} rad/s: the bound, not the servo, should set the speed");
    let back_s = back_at.expect("j4 returns to its reference") as f64 * 0.001;
    assert!(back_s < 0.3 / rated + 0.15, "back after {back_s:.3} s");
    assert!((arm.q()[3] - Q_START[3]).abs() < 2e-3 && arm.qd()[3].abs() < 0.02, "j4 settles at its reference: {:.4} rad, {:.4} rad/s", arm.q()[3] - Q_START[3], arm.qd()[3]);
}

#[test]
fn the_blade_velocity_is_the_rate_of_the_blade_position() {
    // A 300 N blow on the blade and 20 N·m beyond j4's peak (which the plant cuts to a bound,
    // correcting velocities and positions after rapier's step), no damping: every torque is
    // constant over the step, so each of rapier's n substeps adds the same velocity and moves
    // the positions with its end velocity — the blade's displacement over a step is its start
    // velocity plus (n + 1) / 2n of the step's change (5/8 at rapier's 4 substeps). The velocity
    // reported after each step must give it. The formula takes the blade's path as straight over
    // a step; at one substep, where it predicts the end velocity itself, the path's curvature
    // (this blow spins j3 up to 6 rad/s) shows: the displacement rate is the forward-kinematics
    // tangent at the step's mid configuration and `blade_velocity` the tangent at its end, both
    // to 5 digits (session 20, checked against `k`), which differ by more than the tolerance. At
    // rapier's 4 substeps the formula holds within it, so the test runs at 4.
    const SUBSTEPS: usize = 4;
    let mut arm = settled_arm_at(&model_with(RobotSpec::default()), SUBSTEPS);
    arm.set_joint_damping(&[0.0; 6]);
    let dt = arm.dt_s();
    let mut checked = 0;
    for step in 0..30 {
        let (c0, _) = arm.blade_frame();
        let v0 = arm.blade_velocity();
        let mut tau = arm.gravity_torque();
        tau[3] += 20.0;
        arm.step(&tau, [0.0, 300.0, 0.0], [0.0; 3]);
        let m4 = arm.motor_torque()[3];
        assert!([6.8, 6.8 * RobotSpec::default().backdrive_torque_ratio].iter().any(|b| (m4 - b).abs() < 1e-6), "step {step}: j4 motor {m4}, not at a bound");
        let (c1, _) = arm.blade_frame();
        let v1 = arm.blade_velocity();
        for k in 0..3 {
            let rate = (c1[k] - c0[k]) / dt;
            let n = SUBSTEPS as f64;
            let expected = v0[k] + (n + 1.0) / (2.0 * n) * (v1[k] - v0[k]);
            // Blade positions are f32 (~6e-8 m at 0.5 m): the rate is good to ~1e-4 m/s; and the
            // path curves within a step (its direction turns by |v| dt / r), 1e-3 |v| here.
            let speed = v1.iter().map(|v| v * v).sum::<f64>().sqrt();
            let tol = 2e-4 + 0.02 * (v1[k] - v0[k]).abs() + 1e-3 * speed;
            assert!((rate - expected).abs() < tol, "step {step}, axis {k}: displacement rate {rate:.5} m/s, velocities {:.5} → {:.5}", v0[k], v1[k]);
            checked += usize::from((v1[k] - v0[k]).abs() > 0.02);
        }
    }
    assert!(checked >= 60, "the blow accelerates the blade ({checked} checks with a velocity change)");
}

fn held_arm(damping: f64, backdrive_torque_ratio: f64) -> Arm {
    let mut arm = settled_arm(&model_with(RobotSpec { backdrive_torque_ratio, ..RobotSpec::default() }));
    arm.set_joint_damping(&[damping; 6]);
    arm
}

/// Holds the arm against gravity under a 300 N blow on the blade for 60 steps; returns the
/// largest |motor torque| / peak of each joint and the first step at which a motor was at
/// `ratio` × its peak, with those joints, the motor torques, the velocities and the positions after it.
type Saturated = (usize, Vec<usize>, [f64; 6], [f64; 6], [f64; 6]);
fn blow(arm: &mut Arm, ratio: f64) -> ([f64; 6], Option<Saturated>) {
    let peak = model().effort_limit_nm;
    let (mut worst, mut first) = ([0.0f64; 6], None);
    for step in 0..60 {
        let tau = arm.gravity_torque();
        arm.step(&tau, [0.0, 300.0, 0.0], [0.0; 3]);
        let m = arm.motor_torque();
        (0..6).for_each(|j| worst[j] = worst[j].max(m[j].abs() / peak[j]));
        let at: Vec<usize> = (0..6).filter(|&j| (m[j].abs() - ratio * peak[j]).abs() < 1e-6 * peak[j]).collect();
        if first.is_none() && !at.is_empty() {
            first = Some((step, at, m, arm.qd(), arm.q()));
        }
    }
    (worst, first)
}

#[test]
fn the_implicit_servo_damping_never_drives_a_motor_past_its_peak_torque() {
    // A stiffly damped arm held against gravity takes a 300 N blow on the blade: the damping
    // that rapier integrates implicitly would answer with more than the wrist motors' 6.8 N·m.
    // With no backdrive margin (ratio 1) every motor stays within its peak, the first to
    // saturate sits exactly at it, and the bounded step moves the arm as a step in which that
    // motor is a torque source at its peak (its damping off) does.
    let mut arm = held_arm(40.0, 1.0);
    let (worst, first) = blow(&mut arm, 1.0);
    assert!(worst.iter().all(|&w| w <= 1.0 + 1e-6), "largest motor torque / peak {worst:?}");
    let (k, saturated, motor, qd_bounded, q_bounded) = first.expect("the blow saturates a motor");
    let mut source = held_arm(40.0, 1.0);
    for _ in 0..k {
        let tau = source.gravity_torque();
        source.step(&tau, [0.0, 300.0, 0.0], [0.0; 3]);
    }
    let mut tau = source.gravity_torque();
    let mut damping = [40.0; 6];
    for &j in &saturated {
        damping[j] = 0.0;
        tau[j] = motor[j];
    }
    source.set_joint_damping(&damping);
    source.step(&tau, [0.0, 300.0, 0.0], [0.0; 3]);
    let (qd_source, q_source) = (source.qd(), source.q());
    let scale = qd_source.iter().fold(1e-3, |m: f64, v| m.max(v.abs()));
    for j in 0..6 {
        assert!((qd_bounded[j] - qd_source[j]).abs() < 2e-3 * scale, "step {k}, joint {}: {:.6} (bounded) vs {:.6} rad/s (torque source)", j + 1, qd_bounded[j], qd_source[j]);
        // Positions too, to a few f32 steps at ~5 rad (4.8e-7): the correction moves the wrist
        // by ~6e-6 rad in this step, so a missing position correction fails here.
        assert!((q_bounded[j] - q_source[j]).abs() < 3e-6, "step {k}, joint {}: {:.7} (bounded) vs {:.7} rad (torque source)", j + 1, q_bounded[j], q_source[j]);
    }
}

#[test]
fn a_motor_driving_its_joint_delivers_no_more_than_its_peak() {
    // With the default backdrive margin, a torque beyond the peak in the direction the joint
    // moves is cut to the peak itself, not to the backdrive capacity.
    let peak = model().effort_limit_nm;
    let mut arm = held_arm(0.0, RobotSpec::default().backdrive_torque_ratio);
    for step in 0..5 {
        let mut tau = arm.gravity_torque();
        tau[3] += 20.0;
        arm.step(&tau, [0.0; 3], [0.0; 3]);
        let m = arm.motor_torque();
        assert!((m[3] - peak[3]).abs() < 1e-6 * peak[3], "step {step}: joint 4 drives with {:.3} N·m, peak {:.1}", m[3], peak[3]);
        assert!(arm.qd()[3] > 0.0, "joint 4 is driven forwards");
    }
}

#[test]
fn a_backdriven_motor_resists_up_to_its_backdrive_ratio_times_its_peak() {
    // The same blow on the default arm: the wrist motors, driven backwards by the blade, resist
    // with more than their rated 6.8 N·m (as the real wrist's sensors read, up to 16 N·m), never
    // more than the backdrive ratio allows; and they yield less than with no margin.
    let ratio = RobotSpec::default().backdrive_torque_ratio;
    let mut arm = held_arm(40.0, ratio);
    let (worst, first) = blow(&mut arm, ratio);
    assert!(worst.iter().all(|&w| w <= ratio * (1.0 + 1e-6)), "largest motor torque / peak {worst:?}");
    let (_, saturated, ..) = first.expect("the blow saturates a motor at its backdrive capacity");
    assert!(saturated.iter().all(|&j| j >= 3), "the wrist saturates first: joints {saturated:?}");
    let mut weak = held_arm(40.0, 1.0);
    blow(&mut weak, 1.0);
    let wrist = |a: &Arm| a.q()[3..].iter().zip(&Q_START[3..]).fold(0.0f64, |m, (q, q0)| m.max((q - q0).abs()));
    assert!(wrist(&arm) < 0.8 * wrist(&weak), "wrist knocked {:.4} rad with the margin, {:.4} without", wrist(&arm), wrist(&weak));
}

#[test]
fn a_backdrive_ratio_below_one_is_refused() {
    let spec = RobotSpec { backdrive_torque_ratio: 0.5, ..RobotSpec::default() };
    let e = RobotModel::load(&spec, &root().join("scenarios")).unwrap_err().to_string();
    assert!(e.contains("backdrive_torque_ratio") && e.contains(">= 1") && e.contains("[robot]"), "{e}");
}

#[test]
fn a_negative_armature_is_refused_naming_the_field_and_joint() {
    let spec = RobotSpec { armature_kg_m2: [0.2, 0.2, -0.1, 0.2, 0.2, 0.2], ..RobotSpec::default() };
    let e = RobotModel::load(&spec, &root().join("scenarios")).unwrap_err().to_string();
    assert!(e.contains("armature_kg_m2") && e.contains("j2n6s300_joint_3") && e.contains(">= 0"), "{e}");
}

#[test]
fn a_folder_holding_only_another_shards_write_probe_is_taken_as_ours() {
    // Shards started at the same moment: one probes the new folder's writability while another
    // checks that the folder is its own (the SLURM test caught this race under load).
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join(".cutbench-write-check-4242"), "").unwrap();
    std::fs::write(d.path().join(".manifest.lock"), "").unwrap();
    cutbench::sim::generate::check_output(d.path(), false).unwrap();
    std::fs::write(d.path().join("notes.txt"), "mine").unwrap();
    let e = cutbench::sim::generate::check_output(d.path(), false).unwrap_err().to_string();
    assert!(e.contains("not empty"), "{e}");
}

#[test]
fn a_recorded_command_stream_is_read_at_the_control_rate_and_held_between_ticks() {
    // The joystick stream is sampled at `control_rate_hz` (100 Hz in the scenarios) and held: a
    // stream that repeats a 2 ms burst at the start of every 10 ms period drives the arm exactly as
    // the burst held all the time (issue 15: a mutant that made the control period `1/rate % dt`,
    // i.e. every physics step, survived).
    use cutbench::sim::episode::{place, run_with, Driver};
    let plan = cutbench::sim::generate::Plan::load(&root().join("scenarios/smoke.toml"), None).unwrap();
    assert_eq!(plan.scenario.physics.control_rate_hz, 100.0);
    let kin = Kinematics::new(&plan.robot).unwrap();
    let mut params = plan.scenario.sample_episode(&plan.catalogue, &plan.specimens[0], 1);
    place(&mut params, &kin);
    // No wood: free motion only.
    params.rod.center_xy_m = [10.0, 10.0];
    // The hand-set controller uses the command it is given at every physics step (the identified
    // firmware samples it again at its own 100 Hz loop, which would hide the control rate).
    params.controller.identified = None;
    let v = [0.04, 0.0, 0.0, 0.0, 0.0, 0.0];
    let duration_s = 1.0;
    let held = vec![(0.0, v)];
    let mut bursts = Vec::new();
    for k in 0..100 {
        let t = 0.01 * k as f64;
        bursts.push(((t - 0.0005).max(0.0), v));
        bursts.push((t + 0.002, [0.0; 6]));
    }
    let run = |commands: &[(f64, [f64; 6])]| run_with(&plan.scenario, &plan.robot, &kin, params.clone(), Driver::Recorded { commands, duration_s });
    let (a, b) = (run(&held), run(&bursts));
    let moved = kin.blade(&a.raw_rows.last().unwrap().position_rad).position[0] - kin.blade(&a.raw_rows[0].position_rad).position[0];
    assert!(moved > 0.01, "the held command moves the blade along +x: {moved:.4} m");
    assert_eq!(a.raw_rows.len(), b.raw_rows.len());
    for (ra, rb) in a.raw_rows.iter().zip(&b.raw_rows) {
        assert_eq!(ra.position_rad, rb.position_rad, "row at {:.1} s differs", ra.time_s);
    }
}

#[test]
fn a_materials_corrective_moves_replace_the_scenarios_of_the_same_axis_and_phase() {
    use cutbench::sim::operator::{AdjustPhase, Axis};
    let path = root().join("scenarios/paper_twin.toml");
    let scenario = Scenario::from_file(&path).unwrap();
    let mut catalogue = Catalogue::from_dir(&root().join("specimens")).unwrap();
    let base = scenario.operator.adjustments.clone();
    let x_feed = base.iter().position(|a| a.axis == Axis::X && a.phase == AdjustPhase::Feed).expect("paper_twin has an x adjustment in the feed");
    let mut wider = base[x_feed].clone();
    wider.max_excursion = 0.03;
    wider.rate_per_s = 1.5;
    let mut extra = base.iter().find(|a| a.axis == Axis::Wx).unwrap().clone();
    extra.phase = AdjustPhase::Feed;
    assert!(!base.iter().any(|a| a.axis == Axis::Wx && a.phase == AdjustPhase::Feed), "paper_twin has no wx adjustment in the feed");
    let lvl = catalogue.materials.iter().position(|m| m.name == "LVL").unwrap();
    catalogue.materials[lvl].feed.adjustments = vec![wider.clone(), extra.clone()];
    let specimens = scenario.selected_specimens(&catalogue, &path).unwrap();
    let of = |material: &str| {
        let spec = specimens.iter().find(|s| s.material_name == material).unwrap();
        scenario.sample_episode(&catalogue, spec, 1).operator.adjustments
    };
    let mut want = base.clone();
    want[x_feed] = wider;
    want.push(extra);
    assert_eq!(of("LVL"), want, "LVL: the x feed adjustment replaced in place, the wx one added");
    assert_eq!(of("Maple"), base, "a material without its own keeps the scenario's");
}

#[test]
fn a_bad_corrective_move_in_a_material_file_names_the_file_and_field() {
    let lvl = std::fs::read_to_string(root().join("specimens/lvl.toml")).unwrap();
    let p = Path::new("specimens/lvl.toml");
    let adjustment = |axis: &str, fraction: f64| {
        format!("\n[[feed.adjustments]]\naxis = \"{axis}\"\nphase = \"feed\"\nrate_per_s = 0.9\nduration_s = {{ dist = \"lognormal\", median = 0.3, sigma = 0.7, max = 3.0 }}\nspeed_fraction_of_joystick = {{ dist = \"uniform\", min = 0.5, max = 1.0 }}\npositive_fraction = {fraction}\nmax_excursion = 0.03\n")
    };
    let good = format!("{lvl}{}", adjustment("x", 0.5));
    let m = Material::parse(&good, p).unwrap();
    assert_eq!(m.feed.adjustments.len(), 1);
    assert_eq!(m.feed.adjustments[0].max_excursion, 0.03);
    let e = Material::parse(&format!("{lvl}{}", adjustment("x", 1.5)), p).unwrap_err().to_string();
    assert!(e.contains("lvl.toml") && e.contains("feed.adjustments[0]") && e.contains("positive_fraction"), "{e}");
    let e = Material::parse(&format!("{good}{}", adjustment("x", 0.4)), p).unwrap_err().to_string();
    assert!(e.contains("feed.adjustments[1]") && e.contains("feed.adjustments[0]"), "one per axis and phase: {e}");
    let e = Material::parse(&format!("{lvl}{}", adjustment("wx", 0.5)), p).unwrap_err().to_string();
    assert!(e.contains("feed.adjustments[0]") && e.contains("speed_rad_per_s"), "an angular axis needs an angular speed: {e}");
}

#[test]
fn the_torque_noise_scale_multiplies_every_joints_noise() {
    // `sensor.torque_noise_scale` scales the per-joint noise of `torque_noise_nm` (issue 15: a
    // mutant dividing by it survived, as the shipped 0.8–1.2 range cannot tell the two apart).
    let path = root().join("scenarios/smoke.toml");
    let text = scenario_text();
    let line = "torque_noise_scale = { dist = \"uniform\", min = 0.8, max = 1.2 }";
    assert!(text.contains(line));
    let catalogue = Catalogue::from_dir(&root().join("specimens")).unwrap();
    let noise = |scale: &str| {
        let s = Scenario::parse(&text.replace(line, &format!("torque_noise_scale = {scale}")), &path).unwrap();
        let spec = s.selected_specimens(&catalogue, &path).unwrap()[0].clone();
        (s.sensor.torque_noise_nm, s.sample_episode(&catalogue, &spec, 1).sensor.torque_noise_nm)
    };
    let (base, doubled) = noise("2.0");
    assert!(base.iter().all(|&v| v > 0.0), "{base:?}");
    for (b, d) in base.iter().zip(&doubled) {
        assert!((d - 2.0 * b).abs() < 1e-15, "scale 2: {doubled:?} from {base:?}");
    }
    let (_, quiet) = noise("0.25");
    for (b, q) in base.iter().zip(&quiet) {
        assert!((q - 0.25 * b).abs() < 1e-15, "scale 0.25: {quiet:?} from {base:?}");
    }
}

#[test]
fn a_resistance_growing_with_the_engaged_width_slows_wide_cuts_and_speeds_narrow_ones_within_its_bounds() {
    use cutbench::sim::contact::RESISTANCE_REFERENCE_WIDTH_M as W_REF;
    let flat = contact(3e5, 60_000.0, 40.0);
    let mut growing = flat.clone();
    growing.resistance_width_exponent = 2.0;
    // Equal force per metre of engaged edge: the same front speed at the reference width, a
    // quarter of it at twice that width, four times it at half.
    let per_m = 1500.0;
    let v = |p: &ContactSample, w: f64| p.front_speed_m_per_s(per_m * w, w);
    assert!((v(&growing, W_REF) - v(&flat, W_REF)).abs() < 1e-15);
    assert!((v(&growing, 2.0 * W_REF) - 0.25 * v(&flat, 2.0 * W_REF)).abs() < 1e-15);
    assert!((v(&growing, 0.5 * W_REF) - 4.0 * v(&flat, 0.5 * W_REF)).abs() < 1e-14);
    assert!(v(&flat, W_REF) > 0.0 && (W_REF - 0.0079375).abs() < 1e-12, "5/16 in");
    // The removal rate (front speed × width) at a fixed force per width falls with the width.
    assert!(v(&growing, 0.0111) * 0.0111 < v(&growing, 0.00476) * 0.00476);
    // A strip or two engaged (the rim entering the wood): the ratio is held at its lower bound,
    // so the resistance does not vanish, and likewise above the upper one.
    let (lo, hi) = cutbench::sim::contact::RESISTANCE_WIDTH_RATIO_BOUNDS;
    let one_strip = 0.00476 / 24.0;
    assert!((v(&growing, one_strip) - v(&flat, one_strip) / (lo * lo)).abs() < 1e-12 * v(&flat, one_strip).max(1.0));
    assert!((v(&growing, 3.0 * W_REF) - v(&flat, 3.0 * W_REF) / (hi * hi)).abs() < 1e-15);
}

#[test]
fn an_operator_who_feeds_by_the_tools_sound_eases_the_feed_as_the_load_nears_the_hold_share() {
    use cutbench::sim::operator::feed_share;
    assert_eq!(feed_share(0.0, 1.0), 1.0);
    assert_eq!(feed_share(0.5, 1.0), 0.5);
    assert_eq!(feed_share(0.3, 0.6), 0.5);
    assert_eq!((feed_share(1.0, 1.0), feed_share(2.0, 1.0)), (0.0, 0.0), "at and past the hold share: no push");
    assert_eq!(feed_share(5.0, 0.0), 1.0, "hold 0: a steady feed whatever the load");
    // Bad values are the scenario's error, naming the field.
    let sp = Path::new("scenarios/smoke.toml");
    for hold in ["0.0", "-1.0", "nan"] {
        let bad = scenario_text().replacen("retry_back_off_m =", &format!("load_hold_share = {hold}\nretry_back_off_m ="), 1);
        let e = Scenario::parse(&bad, sp).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("operator.load_hold_share") && e.contains("smoke.toml"), "{hold}: {e}");
    }
    let ok = Scenario::parse(&scenario_text().replacen("retry_back_off_m =", "load_hold_share = 0.8\nretry_back_off_m =", 1), sp).unwrap();
    assert_eq!(ok.operator.load_hold_share.map(|p| p.center()), Some(0.8));
    assert_eq!(Scenario::parse(&scenario_text(), sp).unwrap().operator.load_hold_share, None, "optional: a steady feed");
}

/// Contact events of an episode at 10 Hz, as `compare` and `forces` count them.
fn contact_events(ep: &cutbench::sim::episode::Episode) -> usize {
    let on: Vec<bool> = ep.rows.iter().map(|r| r.contact).collect();
    cutbench::sim2real::blade_force::events(&on).len()
}

#[test]
fn the_torque_level_contact_law_with_a_listening_operator_cuts_thick_lvl_in_passes() {
    // docs/results.md, session 25: `paper_twin_passes` (the material files of
    // specimens/torque_level: the tool's speed droop, a resistance growing as the square of the
    // engaged width, torque-level stall forces; an operator who eases the feed with the load)
    // cuts the 7/16 in LVL rod in several passes where `paper_twin`'s law cuts it in one, and the
    // 3/16 in rod still in one.
    let load = |f: &str| cutbench::sim::generate::Plan::load(&root().join("scenarios").join(f), None).unwrap();
    let (shipped, passes) = (load("paper_twin.toml"), load("paper_twin_passes.toml"));
    let lvl = passes.catalogue.materials.iter().find(|m| m.name == "LVL").unwrap();
    assert!(lvl.contact.speed_droop.is_some() && lvl.contact.resistance_width_exponent.is_some() && passes.scenario.operator.load_hold_share.is_some());
    assert!(shipped.catalogue.materials.iter().all(|m| m.contact.resistance_width_exponent.is_none()) && shipped.scenario.operator.load_hold_share.is_none());
    let spec = |p: &cutbench::sim::generate::Plan, n: u32| p.specimens.iter().find(|s| s.number == n).unwrap().clone();
    let events = |p: &cutbench::sim::generate::Plan, n: u32| -> Vec<usize> { (1..=6).map(|r| contact_events(&p.simulate(&spec(p, n), r).unwrap())).collect() };
    let mean = |v: &[usize]| v.iter().sum::<usize>() as f64 / v.len() as f64;
    let (thick, thin, thick_shipped) = (events(&passes, 5), events(&passes, 1), events(&shipped, 5));
    assert!(mean(&thick) >= 2.0 && mean(&thick) >= 2.0 * mean(&thick_shipped), "7/16 in events per cut: {thick:?}, paper_twin {thick_shipped:?}");
    assert!(mean(&thin) <= 1.5, "3/16 in events per cut: {thin:?}");
}

#[test]
fn a_materials_resistance_width_exponent_is_optional_and_not_negative() {
    let p = Path::new("specimens/lvl.toml");
    let lvl = std::fs::read_to_string(root().join(p)).unwrap();
    for (alpha, expected) in
        [("-0.5", "expected >= 0"), ("nan", "not finite"), ("4.5", "expected <= 4"), ("{ dist = \"normal\", mean = 2.0, std = 0.5, min = 0.0 }", "can take the value inf, expected <= 4")]
    {
        let e = Material::parse(&lvl.replace("[contact]\n", &format!("[contact]\nresistance_width_exponent = {alpha}\n")), p).unwrap_err().to_string();
        assert!(e.contains("lvl.toml") && e.contains("contact.resistance_width_exponent") && e.contains(expected), "{alpha}: {e}");
    }
    let two = Material::parse(&lvl.replace("[contact]\n", "[contact]\nresistance_width_exponent = 2.0\n"), p).unwrap();
    assert_eq!(two.contact.resistance_width_exponent.map(|a| a.center()), Some(2.0));
    assert_eq!(Material::parse(&lvl, p).unwrap().contact.resistance_width_exponent, None, "optional: the resistance does not grow");
}
