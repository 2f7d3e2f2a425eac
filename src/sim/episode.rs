//! One synthetic cut: the operator drives the simulated arm through approach, cut (with
//! retract-and-retry passes when the saw stalls) and retract, at the physics step; joint
//! states are sampled at the output rate, then labelled and trimmed exactly like the real
//! export ([`crate::dataset::heuristic`]).

use super::contact::{ContactOutput, Cut};
use super::controller::Controller;
use super::operator::{Operator, Perception, Phase};
use super::scenario::{EpisodeParams, RodAnchor, Scenario};
use super::sensor::Sensors;
use crate::dataset::heuristic::{cutting_flag, kept_rows};
use crate::robot::{Arm, Kinematics, RobotModel};
use serde::{Deserialize, Serialize};

/// One sampled row (before trimming).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Time since the episode start, s.
    pub time_s: f64,
    /// Joint positions, rad.
    pub position_rad: [f64; 6],
    /// Reported joint velocities, rad/s.
    pub velocity_rad_per_s: [f64; 6],
    /// Reported joint torques, N·m.
    pub torque_nm: [f64; 6],
    /// Ground truth: the blade was in the wood at any step since the previous row.
    pub contact: bool,
    /// Mean normal contact force since the previous row (before vibration), N.
    pub contact_force_n: f64,
    /// |mean force vector| on the blade since the previous row (with vibration): the
    /// fixture F/T sensor's 0.1 s mean, N.
    pub ft_force_n: f64,
    /// Vibration since the previous row (norm of the per-axis std of the force), N.
    pub ft_vibration_n: f64,
}

/// What happened in an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Rows kept after trimming.
    pub rows: usize,
    /// Passes (contact events started by the operator).
    pub passes: usize,
    /// Retract-and-retry events.
    pub retries: usize,
    /// Whether the slice came off.
    pub severed: bool,
    /// Whether the operator gave up an approach that never reached the wood.
    pub missed: bool,
    /// Fraction of kept rows with ground-truth contact.
    pub contact_fraction: f64,
    /// Fraction of kept rows flagged by the heuristic.
    pub flag_fraction: f64,
    /// Physics steps simulated.
    pub steps: usize,
    /// Mean |F| on the blade over 0.1 s contact windows, by the real F/T estimator, N.
    pub engaged_force_mean_n: f64,
    /// Mean vibration (norm of the per-axis std within 0.1 s) over those windows, N.
    pub engaged_vibration_rms_n: f64,
    /// Lag-1 autocorrelation of the force sampled at the F/T rate (200 Hz) about each window's
    /// mean, over the interior contact windows (`crate::dataset::ft::InteriorLag1`, as on the
    /// real F/T).
    #[serde(default)]
    pub engaged_vibration_lag1: Option<f64>,
    /// Downward over horizontal force on the wood over those windows
    /// (`crate::dataset::ft::VerticalShare`, as on the real F/T).
    #[serde(default)]
    pub engaged_vertical_share: Option<f64>,
    /// Time in contact by that estimator (0.1 s per window), s.
    pub contact_time_s: f64,
    /// Time the blade was in the wood (ground truth), s.
    pub engaged_time_s: f64,
}

/// A simulated, labelled, trimmed episode.
#[derive(Clone, Debug)]
pub struct Episode {
    /// The parameters it was run with.
    pub params: EpisodeParams,
    /// Kept rows, time re-based to the first kept row.
    pub rows: Vec<Row>,
    /// The heuristic flag of each kept row.
    pub flag: Vec<bool>,
    /// Summary.
    pub summary: EpisodeSummary,
    /// Every sampled row before trimming, time from the episode start (replay compares these).
    pub raw_rows: Vec<Row>,
}

/// Places the start pose and rod for `params` (fills `start_q_rad`, `start_tool_m`, `rod`).
pub fn place(params: &mut EpisodeParams, kin: &Kinematics) {
    let q0 = params.start_q_rad;
    let nominal = kin.tool(&q0).position;
    let target = [nominal[0] + params.start_tool_m[0], nominal[1] + params.start_tool_m[1], nominal[2] + params.start_tool_m[2]];
    if let Some(q) = kin.ik_tool_position(&q0, target) {
        params.start_q_rad = q;
    }
    params.start_tool_m = kin.tool(&params.start_q_rad).position;
    let start_blade = kin.blade(&params.start_q_rad).position;
    let nominal_blade = kin.blade(&params.nominal_start_q_rad).position;
    let (blade, drift_x) = match params.rod_anchor {
        // The operator aims along their feed direction: the rod sits beside where the blade
        // will be when it arrives, not where it starts.
        RodAnchor::Start => (start_blade, feed_drift_x(params) * params.contact_distance_m),
        // A rod in its fixture is where it is: the operator aims at it instead.
        RodAnchor::Nominal => (nominal_blade, 0.0),
    };
    let r = &mut params.rod;
    let near_face_y = blade[1] - r.blade_radius_m - params.contact_distance_m;
    r.center_xy_m = [blade[0] + drift_x + params.lateral_offset_m, near_face_y - 0.5 * r.thickness_m];
    r.top_z_m = blade[2] + 0.0;
    r.bottom_z_m = blade[2];
    params.cut_height_m = params.cut_levels.map(|levels| levels.target_z_m(nominal_blade[2], start_blade[2]));
}

/// Sideways drift per unit of feed of the episode's steady feed command (x over −y).
fn feed_drift_x(params: &EpisodeParams) -> f64 {
    let feed = Operator::new(params.operator.clone(), params.seed).linear(params.operator.feed_speed_m_per_s, 1.0);
    let v = params.controller.steady_velocity(&feed);
    if v[1].abs() > 1e-9 {
        -v[0] / v[1]
    } else {
        0.0
    }
}

/// Share of the approach distance the operator covers before moving to the cut height (the
/// real descents to the next height: 16 % done at a quarter of the way to first contact, 76 %
/// at half, 98 % at three quarters; 88 cuts, `docs/results.md`).
pub const HEIGHT_MOVE_AFTER_APPROACH_SHARE: f64 = 0.25;

/// Who commands the arm.
#[derive(Clone, Copy, Debug)]
pub enum Driver<'a> {
    /// The operator model of the episode's parameters.
    Operator,
    /// A recorded command stream `(time since the episode start in s, twist)`, held between
    /// samples (zero-order hold), for `duration_s`.
    Recorded {
        /// The commands, by time.
        commands: &'a [(f64, [f64; 6])],
        /// How long to simulate, s.
        duration_s: f64,
    },
}

/// Runs one episode of `scenario` with `params` (already [`place`]d) on `model`.
pub fn run(scenario: &Scenario, model: &RobotModel, kin: &Kinematics, params: EpisodeParams) -> Episode {
    run_with(scenario, model, kin, params, Driver::Operator)
}

/// Runs one episode driven by `driver`.
pub fn run_with(scenario: &Scenario, model: &RobotModel, kin: &Kinematics, mut params: EpisodeParams, driver: Driver) -> Episode {
    let dt = scenario.physics.dt_s;
    let rod_cfg = &scenario.rod;
    params.rod.top_z_m = params.rod.bottom_z_m + rod_cfg.slice_height_m;
    params.rod.bottom_z_m -= rod_cfg.clamp_depth_m;
    let mut rng = crate::seed::rng(params.seed, "episode");
    let mut arm = Arm::new(model, &params.start_q_rad, dt, scenario.physics.solver_substeps);
    // One settling step so rapier's mass properties are in place, then hold the start pose.
    arm.step(&[0.0; 6], [0.0; 3], [0.0; 3]);
    arm.set_q(&params.start_q_rad);
    let inertia = arm.joint_inertia();
    let mut ctrl = Controller::new(params.controller.clone(), params.start_q_rad, inertia, model.velocity_limit_rad_per_s, model.effort_limit_nm, dt);
    arm.set_joint_damping(&ctrl.damping());
    let mut sensors = Sensors::new(params.sensor.clone());
    let mut cut = Cut::new(params.contact.clone(), params.rod.clone());
    let mut operator = Operator::new(params.operator.clone(), params.seed);
    let control_every = ((1.0 / scenario.physics.control_rate_hz) / dt).round().max(1.0) as usize;
    let sample_every = ((1.0 / scenario.physics.sample_rate_hz) / dt).round().max(1.0) as usize;
    let max_steps = match driver {
        Driver::Operator => (scenario.physics.max_duration_s / dt).ceil() as usize,
        Driver::Recorded { duration_s, .. } => (duration_s / dt).ceil() as usize,
    };
    // The operator's aiming line: from the blade's start along the steady direction of the feed
    // command (as the rod was placed, [`place`]).
    let (aim_start, _) = arm.blade_frame();
    // A rod in its fixture: the line runs from the blade's start to where the blade meets the
    // rod as placed.
    let aim_drift_x = match params.rod_anchor {
        RodAnchor::Start => feed_drift_x(&params),
        RodAnchor::Nominal => {
            let contact_y = params.rod.center_xy_m[1] + 0.5 * params.rod.thickness_m + params.rod.blade_radius_m;
            let contact_x = params.rod.center_xy_m[0] - params.lateral_offset_m;
            if (aim_start[1] - contact_y).abs() > 1e-6 {
                (contact_x - aim_start[0]) / (aim_start[1] - contact_y)
            } else {
                0.0
            }
        }
    };
    let mut next_cmd = 0usize;
    let mut cmd = [0.0; 6];
    let mut last = ContactOutput::default();
    let mut rows = Vec::new();
    let (mut contact_since_row, mut force_sum, mut force_n) = (false, 0.0, 0usize);
    // F/T-equivalent force statistics: the force on the blade (the reaction the fixture's sensor
    // would read) sampled as the F/T logger samples it, each row's 0.1 s window judged and
    // measured by the real data's own estimator (`crate::dataset::ft`), including the
    // vibration's autocorrelation over interior contact windows.
    let mut engaged_steps = 0usize;
    let ft_every = ((1.0 / (crate::dataset::ft::FT_RATE_HZ * dt)).round() as usize).max(1);
    let (mut row_ft, mut ft) = (Vec::with_capacity(sample_every / ft_every + 1), crate::dataset::ft::FtWindows::default());
    let mut step = 0;
    while step < max_steps && (operator.phase != Phase::Done || !matches!(driver, Driver::Operator)) {
        let t = step as f64 * dt;
        let (center, axis) = arm.blade_frame();
        if step % control_every == 0 {
            let gap = -(center[1] - params.rod.center_xy_m[1]) - (-0.5 * params.rod.thickness_m) + params.rod.blade_radius_m;
            let perception = Perception {
                time_s: t,
                gap_m: gap,
                engaged: last.engaged_width_m > 0.0,
                stalled: last.stalled,
                load_share: last.normal_force_n / params.contact.stall_force_n,
                severed: cut.severed,
                tool_y_m: center[1],
                pass_width_m: params.rod.thickness_m + 2.0 * params.rod.blade_radius_m,
                aim_error_xz_m: [center[0] - (aim_start[0] + aim_drift_x * (aim_start[1] - center[1])), center[2] - aim_start[2]],
                height_error_m: params.cut_height_m.filter(|_| gap > -(1.0 - HEIGHT_MOVE_AFTER_APPROACH_SHARE) * params.contact_distance_m).map(|z| center[2] - z),
            };
            cmd = match driver {
                Driver::Operator => operator.command(&perception),
                Driver::Recorded { commands, .. } => {
                    while next_cmd < commands.len() && commands[next_cmd].0 <= t {
                        cmd = commands[next_cmd].1;
                        next_cmd += 1;
                    }
                    cmd
                }
            };
        }
        let q = arm.q();
        let qd = arm.qd();
        let gravity = arm.gravity_torque();
        let (explicit, _) = ctrl.step(kin, gravity, cmd, q, qd, dt);
        last = cut.step(center, arm.blade_velocity(), axis, dt, &mut rng);
        contact_since_row |= last.engaged_width_m > 0.0;
        if step % ft_every == 0 {
            // The fixture reads the force on the wood: the reaction of the force on the blade.
            row_ft.push(last.force_n.map(|f| -f));
        }
        if last.engaged_width_m > 0.0 {
            engaged_steps += 1;
        }
        force_sum += last.normal_force_n;
        force_n += 1;
        // The identified torque model's joint friction is part of what the real sensors read.
        let friction = match &params.controller.identified {
            Some(m) => m.torque.friction_nm(&qd),
            None => [0.0; 6],
        };
        arm.step(&explicit, last.force_n, last.torque_nm);
        // What each torque sensor reads: the torque the actuator delivered at its output in this
        // step (the servo damping rapier integrated implicitly included, bounded by what the
        // motor can deliver; the rotor's share not).
        let output = arm.output_torque();
        let tau: [f64; 6] = std::array::from_fn(|i| output[i] + friction[i]);
        sensors.update(&tau, dt, &mut rng);
        step += 1;
        if step % sample_every == 0 {
            // The real F/T estimator: a 0.1 s window is contact when its mean force exceeds 3 N
            // and its vibration (norm of per-axis std) 1.5 N.
            let (m, vibration, _) = ft.push(&row_ft);
            row_ft.clear();
            rows.push(Row {
                time_s: step as f64 * dt,
                position_rad: arm.q(),
                velocity_rad_per_s: sensors.read_velocity(&arm.qd(), &mut rng),
                torque_nm: sensors.read_torque(&arm.qd(), &mut rng),
                contact: contact_since_row,
                contact_force_n: force_sum / force_n.max(1) as f64,
                ft_force_n: m,
                ft_vibration_n: vibration,
            });
            contact_since_row = false;
            force_sum = 0.0;
            force_n = 0;
        }
    }
    let duration_s = step as f64 * dt;
    let keep = kept_rows(&rows.iter().map(|r| r.velocity_rad_per_s).collect::<Vec<_>>());
    // The export computes the flag on the rows it keeps (checked against the bags: 99.7 % of
    // the real flags this way, 94.7 % when computed before the still rows are dropped).
    let t0 = keep.first().map(|&i| rows[i].time_s).unwrap_or(0.0);
    let mut kept = Vec::with_capacity(keep.len());
    for &i in &keep {
        let mut r = rows[i].clone();
        r.time_s -= t0;
        kept.push(r);
    }
    let flag = cutting_flag(&kept.iter().map(|r| r.torque_nm).collect::<Vec<_>>());
    let n = kept.len().max(1) as f64;
    let ft_stats = ft.episode(sample_every as f64 * dt);
    let summary = EpisodeSummary {
        duration_s,
        rows: kept.len(),
        passes: operator.passes,
        retries: operator.retries,
        severed: cut.severed,
        missed: operator.missed,
        contact_fraction: kept.iter().filter(|r| r.contact).count() as f64 / n,
        flag_fraction: flag.iter().filter(|&&f| f).count() as f64 / n,
        steps: step,
        engaged_force_mean_n: ft_stats.as_ref().map_or(0.0, |e| e.force_mean_n),
        engaged_vibration_rms_n: ft_stats.as_ref().map_or(0.0, |e| e.vibration_rms_n),
        engaged_vibration_lag1: ft_stats.as_ref().and_then(|e| e.vibration_lag1),
        engaged_vertical_share: ft_stats.as_ref().and_then(|e| e.vertical_share),
        contact_time_s: ft.contact_windows() as f64 * sample_every as f64 * dt,
        engaged_time_s: engaged_steps as f64 * dt,
    };
    Episode { params, rows: kept, flag, summary, raw_rows: rows }
}
