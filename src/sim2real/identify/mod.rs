//! `cutbench identify`: the real arm identified from its own recordings. From every bag of a
//! real root it fits
//!
//! * the **firmware map** (commanded twist → joint reference, against the recorded
//!   `joint_command`; [`firmware_fit`]),
//! * the **servo** (joint reference → measured joint positions: dead time and lag per joint;
//!   [`servo_fit`]),
//! * the **free-motion torque model** (rigid-body dynamics of the URDF with the payload, per-joint
//!   offsets and friction; [`torque_fit`]),
//!
//! on the cuts of odd repetitions, and scores everything on the cuts of even repetitions, which
//! no fit sees (whole cuts held out, every specimen in both halves). Output: `OUT/identified.toml`
//! (the data file scenarios name, with its provenance), `OUT/identify.json`, `OUT/identify.md`
//! and figures (`reference_heldout.png`, `torque_heldout.png`, `reference_errors.png`,
//! `torque_errors.png`).

pub mod data;
pub mod firmware_fit;
pub mod servo_fit;
pub mod torque_fit;

use crate::plot::{self, BarGroup, Panel, Trace};
use crate::robot::{Dynamics, Kinematics, RobotModel};
use crate::sim::identified::{IdentifiedModel, Provenance};
use crate::sim::scenario::Scenario;
use data::IdCut;
use firmware_fit::{FirmwareFit, Map, OpenLoopError};
use serde::{Deserialize, Serialize};
use servo_fit::ServoFit;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use torque_fit::TorqueFit;

/// The torque-sensor biases of the facts sheet (`jaco2_j2n6s300.md` §4, pre-motion fit), the
/// hand-set sensor model's centres: the "before" torque model's offsets, N·m.
pub const HAND_SET_BIAS_NM: [f64; 6] = [-0.2, 1.1, -0.1, -1.2, 0.25, -0.94];

/// Why identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A bag could not be read.
    #[error(transparent)]
    Bag(#[from] crate::sim2real::bag::BagError),
    /// A bag or folder does not hold what identification needs.
    #[error("{path}: {problem}")]
    Data {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The robot model failed.
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    /// A fit has nothing to fit.
    #[error("{0}")]
    Fit(String),
    /// The optimiser failed.
    #[error(transparent)]
    Optimiser(#[from] crate::sim2real::calibrate::OptimError),
    /// Writing the output failed.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

/// What to run.
pub struct IdentifyArgs<'a> {
    /// Real dataset root.
    pub real: PathBuf,
    /// The scenario whose robot is identified and whose hand-set controller is the baseline.
    pub scenario: &'a Scenario,
    /// Its file (paths resolve against its project root).
    pub scenario_path: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Nelder–Mead iterations per stage.
    pub max_iters: u64,
    /// Progress on stderr.
    pub progress: bool,
}

/// Everything measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identification {
    /// Split rule.
    pub split: String,
    /// Cuts fitted.
    pub fitted: Vec<String>,
    /// Cuts held out.
    pub held_out: Vec<String>,
    /// Firmware stages.
    pub firmware: FirmwareFit,
    /// Held-out open-loop error of the joint reference: no motion, the hand-set controller's
    /// map, the identified firmware.
    pub reference_held_out: [(String, OpenLoopError); 3],
    /// Servo.
    pub servo: ServoFit,
    /// Torque model.
    pub torque: TorqueFit,
    /// The data file written.
    pub model: IdentifiedModel,
}

/// The hand-set controller's map (its filter and DLS damping), from the scenario's centres.
pub fn hand_set_map(s: &Scenario) -> Map {
    let c = &s.controller;
    let mut p = firmware_fit::initial();
    p.gain_xy = c.gain_xy.center();
    p.gain_z_down = c.gain_z.center();
    p.gain_z_up = c.gain_z.center();
    p.gain_angular = c.gain_angular.center();
    p.dead_time_s = c.dead_time_s.center();
    p.lag_s = c.lag_s.center();
    p.dead_band_linear_m_per_s = 0.0;
    p.dead_band_angular_rad_per_s = 0.0;
    Map::HandSet(p, c.dls_damping)
}

/// Runs the identification.
pub fn identify(args: &IdentifyArgs) -> Result<Identification, IdentifyError> {
    let base = Scenario::base_dir(&args.scenario_path);
    // The nominal URDF (not an already identified payload): the fit's prior.
    let model = RobotModel::load(&args.scenario.robot, &base)?;
    let kin = Kinematics::new(&model)?;
    let dynamics = Dynamics::new(&model)?;
    let pb = indicatif::ProgressBar::with_draw_target(None, crate::progress::target(args.progress));
    pb.enable_steady_tick(std::time::Duration::from_millis(200));
    pb.set_message("reading bags");
    let cuts = data::load_cuts(&args.real, &model)?;
    let train: Vec<&IdCut> = cuts.iter().filter(|c| c.repetition % 2 == 1).collect();
    let test: Vec<&IdCut> = cuts.iter().filter(|c| c.repetition % 2 == 0).collect();
    if train.is_empty() || test.is_empty() {
        return Err(IdentifyError::Data {
            path: args.real.join(crate::dataset::layout::BAG_DIR),
            problem: format!("{} cuts of odd and {} of even repetitions: identify fits on odd repetitions and scores on even ones, and needs both", train.len(), test.len()),
        });
    }
    let say = |m: &str| pb.set_message(m.to_string());
    let hand = hand_set_map(args.scenario);
    let hand_damping = match &hand {
        Map::HandSet(_, l) => *l,
        Map::Identified(_) => 0.0,
    };
    let firmware = firmware_fit::fit(&train, &test, &model, hand_damping, args.max_iters, &say)?;
    say("held-out open loop");
    let mut zero = firmware.params.clone();
    zero.gain_xy = 0.0;
    zero.gain_z_down = 0.0;
    zero.gain_z_up = 0.0;
    zero.gain_angular = 0.0;
    let reference_held_out = [
        ("no motion".to_string(), firmware_fit::open_loop_error(&Map::Identified(zero), &test, &model)),
        ("hand-set controller".to_string(), firmware_fit::open_loop_error(&hand, &test, &model)),
        ("identified firmware".to_string(), firmware_fit::open_loop_error(&Map::Identified(firmware.params.clone()), &test, &model)),
    ];
    say("servo");
    let servo = servo_fit::fit(&train, &test, args.max_iters)?;
    say("torque model");
    let payload_link = "saw_fixture";
    let torque = torque_fit::fit(&train, &test, &dynamics, payload_link, HAND_SET_BIAS_NM)?;
    pb.finish_and_clear();
    let names = |v: &[&IdCut]| v.iter().map(|c| c.name()).collect::<Vec<_>>();
    let model_file = IdentifiedModel {
        provenance: Provenance {
            produced_by: format!("cutbench identify --real {} ({})", args.real.display(), crate::sim::generate::code_version()),
            data: format!("{} bags of {} (AML Robot Cutting Dataset)", cuts.len(), args.real.display()),
            split: "fitted on odd repetitions, held out: even repetitions (whole cuts, every specimen)".into(),
            cuts_fitted: train.len(),
            cuts_held_out: test.len(),
            reference_rmse_held_out_rad: reference_held_out[2].1.pooled_rmse_rad,
            servo_rmse_held_out_rad: servo.rmse_rad,
            torque_rmse_held_out_nm: torque.rmse_after_nm,
        },
        firmware: firmware.params.clone(),
        servo: servo.params.clone(),
        torque: torque.model.clone(),
    };
    let _ = &kin;
    Ok(Identification { split: model_file.provenance.split.clone(), fitted: names(&train), held_out: names(&test), firmware, reference_held_out, servo, torque, model: model_file })
}

fn row(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(" ")
}

/// The Markdown report.
pub fn markdown(id: &Identification) -> String {
    let mut s = String::new();
    let f = &id.firmware;
    let p = &f.params;
    let _ = writeln!(
        s,
        "# Identification of the arm from its recordings\n\nSplit: {} ({} cuts fitted, {} held out). Every figure below is on the held-out cuts.\n",
        id.split,
        id.fitted.len(),
        id.held_out.len()
    );
    let _ = writeln!(s, "## Firmware: commanded twist → joint reference (`joint_command`)\n");
    let _ = writeln!(
        s,
        "| parameter | value |\n|---|---|\n| dead time (s) | {:.4} |\n| lag (s) | {:.4} |\n| gain x, y | {:.3} |\n| gain −z (down) | {:.3} |\n| gain +z (up) | {:.3} |\n| gain angular | {:.3} |\n| dead band linear (m/s) | {:.4} |\n| dead band angular (rad/s) | {:.3} |\n| DLS damping near singular poses (m) | {:.4} |\n| singular-value threshold (m) | {:.4} |\n| yaw hold | {:.3} |\n| yaw follows j1 | {:.3} |\n",
        p.dead_time_s, p.lag_s, p.gain_xy, p.gain_z_down, p.gain_z_up, p.gain_angular, p.dead_band_linear_m_per_s, p.dead_band_angular_rad_per_s, p.damping, p.singular_threshold, p.yaw_hold, p.yaw_follow_j1
    );
    let (z, e) = &f.linear_step_rmse_m;
    let (za, ea) = &f.angular_step_rmse_rad;
    let _ = writeln!(s, "The damping acts only below the 1st percentile of the smallest singular value seen in the fitted references ({:.4} m).\n", f.redundancy.singular_value_p1);
    let _ = writeln!(s, "Stage 1 — tool displacement per 0.1 s, RMSE x y z (mm): no motion {}, fitted {}.", row(&z.map(|v| v * 1e3)), row(&e.map(|v| v * 1e3)));
    let _ = writeln!(s, "Stage 2 — tilt per 0.1 s near angular commands, RMSE about tool x, y (mrad): no motion {}, fitted {}.\n", row(&za.map(|v| v * 1e3)), row(&ea.map(|v| v * 1e3)));
    let r = &f.redundancy;
    let _ = writeln!(
        s,
        "Stage 3 — joint speeds of the reference from its own tool velocity (intervals without angular commands, {} held out):\n\n| map | RMSE j1…j6 (rad/s) | R² j1…j6 |\n|---|---|---|",
        r.identified.intervals
    );
    for (name, v) in [
        ("no motion", &r.zero),
        ("hand-set DLS (6 × 6, orientation held)", &r.hand_set_dls),
        ("exact 6 × 6 inverse", &r.exact_6x6),
        ("identified (j1–j5 from translation + tilt, yaw rule)", &r.identified),
    ] {
        let _ = writeln!(s, "| {name} | {} | {} |", row(&v.rmse_rad_per_s), row(&v.r2));
    }
    let _ = writeln!(s, "\nStage 4 — open loop over whole cuts (evaluation only). Held-out joint-reference error (rad):\n\n| map | pooled RMSE j1…j6 | median per-cut RMSE j1…j6 |\n|---|---|---|");
    for (name, e) in &id.reference_held_out {
        let _ = writeln!(s, "| {name} | {} | {} |", row(&e.pooled_rmse_rad), row(&e.median_cut_rmse_rad));
    }
    let sv = &id.servo;
    let mrad = |v: &[f64; 6]| v.map(|x| format!("{:.2}", x * 1e3)).join(" | ");
    let share = |v: &[f64; 6]| v.map(|x| format!("{x:.2}")).join(" | ");
    let _ = writeln!(
        s,
        "\n## Servo: joint reference → measured position\n\n| joint | 1 | 2 | 3 | 4 | 5 | 6 |\n|---|---|---|---|---|---|---|\n| dead time (s) | {} |\n| lag (s) | {} |\n| stiction band, half-width (mrad) | {} |\n| steady offset (mrad) | {} |\n| RMSE, no lag (mrad) | {} |\n| RMSE, delay and lag only (mrad) | {} |\n| RMSE, fitted (mrad) | {} |\n| held-out 0.1 s steps with the reference at 0.005–0.05 rad/s | {} |\n| … the joint still (< {} mrad), measured | {} |\n| … still, delay and lag only | {} |\n| … still, fitted | {} |",
        sv.params.delay_s.map(|v| format!("{v:.3}")).join(" | "),
        sv.params.lag_s.map(|v| format!("{v:.3}")).join(" | "),
        mrad(&sv.params.play_rad),
        mrad(&sv.offset_rad),
        mrad(&sv.rmse_no_lag_rad),
        mrad(&sv.rmse_without_play_rad),
        mrad(&sv.rmse_rad),
        sv.still.steps.map(|v| v.to_string()).join(" | "),
        servo_fit::STILL_RAD * 1e3,
        share(&sv.still.measured),
        share(&sv.still.without_play),
        share(&sv.still.fitted),
    );
    let t = &id.torque;
    let m = &t.model;
    let _ = writeln!(
        s,
        "\n## Torque model in free motion ({} rows fitted, {} held out)\n\nPayload on `{}`: {:.3} kg at ({:.4}, {:.4}, {:.4}) m (prior: {:.3} kg at ({:.4}, {:.4}, {:.4}) m).\n",
        t.rows.0,
        t.rows.1,
        m.payload_link,
        m.payload_mass_kg,
        m.payload_com_m[0],
        m.payload_com_m[1],
        m.payload_com_m[2],
        t.prior_payload.0,
        t.prior_payload.1[0],
        t.prior_payload.1[1],
        t.prior_payload.1[2]
    );
    let _ = writeln!(s, "| joint | 1 | 2 | 3 | 4 | 5 | 6 |\n|---|---|---|---|---|---|---|\n| offset (N·m) | {} |\n| offset spread over cuts (N·m) | {} |\n| viscous (N·m·s/rad) | {} |\n| Coulomb (N·m) | {} |\n| RMSE before: URDF + hand-set bias (N·m) | {} |\n| RMSE identified (N·m) | {} |\n| RMSE identified, each cut's offset removed (N·m) | {} |",
        m.offset_nm.map(|v| format!("{v:.3}")).join(" | "), m.offset_spread_nm.map(|v| format!("{v:.3}")).join(" | "), m.viscous_nm_s_per_rad.map(|v| format!("{v:.3}")).join(" | "), m.coulomb_nm.map(|v| format!("{v:.3}")).join(" | "),
        t.rmse_before_nm.map(|v| format!("{v:.3}")).join(" | "), t.rmse_after_nm.map(|v| format!("{v:.3}")).join(" | "), t.rmse_after_per_cut_offset_nm.map(|v| format!("{v:.3}")).join(" | "));
    s
}

fn joints_groups(series: &[[f64; 6]]) -> Vec<BarGroup> {
    (0..6).map(|j| BarGroup { category: format!("j{}", j + 1), values: series.iter().map(|s| s[j]).collect() }).collect()
}

/// Writes the model, the report and the figures into `out`; `cuts` are re-read for the figures.
pub fn write(out: &Path, id: &Identification, args: &IdentifyArgs) -> Result<(), IdentifyError> {
    crate::io::create_dir_all(out)?;
    let put = |name: &str, text: &str| {
        let p = out.join(name);
        crate::io::write_file(&p, text.as_bytes())
    };
    put("identified.toml", &format!("# The Kinova Jaco 2 of the AML Robot Cutting Dataset, identified from its recordings.\n# Written by `cutbench identify`; see identify.md beside it for every stage and its held-out errors.\n\n{}", id.model.to_toml()))?;
    put("identify.json", &serde_json::to_string_pretty(id).expect("serialisable"))?;
    put("identify.md", &markdown(id))?;
    let ref_names: Vec<String> = id.reference_held_out.iter().map(|(n, _)| n.clone()).collect();
    plot::bar_chart(
        &out.join("reference_errors.png"),
        "Held-out joint-reference error, open loop over whole cuts",
        "pooled RMSE [rad]",
        &ref_names,
        &joints_groups(&id.reference_held_out.iter().map(|(_, e)| e.pooled_rmse_rad).collect::<Vec<_>>()),
    )?;
    plot::bar_chart(
        &out.join("torque_errors.png"),
        "Held-out free-motion torque error",
        "RMSE [N m]",
        &["URDF + hand-set bias".to_string(), "identified".to_string(), "identified, per-cut offset removed".to_string()],
        &joints_groups(&[id.torque.rmse_before_nm, id.torque.rmse_after_nm, id.torque.rmse_after_per_cut_offset_nm]),
    )?;
    // One held-out cut: the one whose identified reference error is the median.
    let ident = &id.reference_held_out[2].1;
    let mut order: Vec<&(String, [f64; 6])> = ident.per_cut.iter().collect();
    order.sort_by(|a, b| a.1.iter().sum::<f64>().total_cmp(&b.1.iter().sum::<f64>()).then(a.0.cmp(&b.0)));
    let Some((name, _)) = order.get(order.len() / 2).copied() else { return Ok(()) };
    let base = Scenario::base_dir(&args.scenario_path);
    let model = RobotModel::load(&args.scenario.robot, &base)?;
    let kin = Kinematics::new(&model)?;
    let (spec, rep) = name.strip_prefix("cut_").and_then(|n| n.split_once('_')).and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?))).unwrap_or((0, 0));
    let path = crate::dataset::layout::bag_path(&args.real, spec, rep);
    let bag = crate::sim2real::bag::read_bag(&path)?;
    let cut = data::cut_from_bag(&bag, spec, rep, &path, &kin)?;
    let vl = model.velocity_limit_rad_per_s;
    let hand = hand_set_map(args.scenario);
    let ident_q = firmware_fit::open_loop(&Map::Identified(id.model.firmware.clone()), &cut, &kin, &vl);
    let hand_q = firmware_fit::open_loop(&hand, &cut, &kin, &vl);
    let panels: Vec<Panel> = (0..6)
        .map(|j| Panel {
            title: format!("joint {}", j + 1),
            y_label: "reference [rad]".into(),
            traces: vec![
                Trace { name: "recorded joint_command".into(), t_s: cut.ref_t.clone(), values: cut.ref_q.iter().map(|q| q[j]).collect() },
                Trace { name: "identified firmware".into(), t_s: cut.ref_t.clone(), values: ident_q.iter().map(|q| q[j]).collect() },
                Trace { name: "hand-set controller".into(), t_s: cut.ref_t.clone(), values: hand_q.iter().map(|q| q[j]).collect() },
            ],
        })
        .collect();
    let shade: Vec<(f64, f64)> = cut.contact_window.into_iter().collect();
    plot::time_series_grid(&out.join("reference_heldout.png"), &format!("{name} (held out): joint reference, open loop from the recorded commands"), &panels, 3, &shade)?;
    let ident_model = model.clone().with_payload(&id.model.torque.payload_link, id.model.torque.payload_mass_kg, id.model.torque.payload_com_m)?;
    let dyn_id = Dynamics::new(&ident_model)?;
    let dyn_0 = Dynamics::new(&model)?;
    let s = &cut.states;
    let (mut t, mut meas, mut before, mut after) = (Vec::new(), vec![Vec::new(); 6], vec![Vec::new(); 6], vec![Vec::new(); 6]);
    for i in 1..s.len().saturating_sub(1) {
        let (dt0, dt1) = (s[i].time_s - s[i - 1].time_s, s[i + 1].time_s - s[i].time_s);
        if !(dt0 > 0.0 && dt1 > 0.0) {
            continue;
        }
        let q = s[i].position_rad;
        let qd: [f64; 6] = std::array::from_fn(|j| (s[i + 1].position_rad[j] - s[i - 1].position_rad[j]) / (dt0 + dt1));
        let qdd: [f64; 6] = std::array::from_fn(|j| 2.0 * ((s[i + 1].position_rad[j] - q[j]) / dt1 - (q[j] - s[i - 1].position_rad[j]) / dt0) / (dt0 + dt1));
        let a = torque_fit::predict_state(&id.model.torque, &dyn_id, &q, &qd, &qdd);
        let b = dyn_0.inverse_dynamics(&q, &qd, &qdd, crate::robot::dynamics::GRAVITY_M_PER_S2);
        t.push(s[i].time_s);
        for j in 0..6 {
            meas[j].push(s[i].effort_nm[j]);
            after[j].push(a[j]);
            before[j].push(b[j] + HAND_SET_BIAS_NM[j]);
        }
    }
    let panels: Vec<Panel> = (0..6)
        .map(|j| Panel {
            title: format!("joint {}", j + 1),
            y_label: "torque [N m]".into(),
            traces: vec![
                Trace { name: "measured".into(), t_s: t.clone(), values: meas[j].clone() },
                Trace { name: "URDF + hand-set bias".into(), t_s: t.clone(), values: before[j].clone() },
                Trace { name: "identified".into(), t_s: t.clone(), values: after[j].clone() },
            ],
        })
        .collect();
    plot::time_series_grid(&out.join("torque_heldout.png"), &format!("{name} (held out): torque from the measured motion (shaded: cut phase, not fitted)"), &panels, 3, &shade)?;
    Ok(())
}
