//! Scenarios as data: a TOML file in `scenarios/` naming the specimens and repetitions, the
//! robot, the physics step and sampling rate, the start poses, the rod geometry, the
//! controller, the operator, the sensors, which parameter families are randomised, and the
//! seed. Every parameter is a number or a distribution ([`super::dist`]); unknown fields and
//! impossible values are errors naming the file and the field.
//!
//! Parameter families (for `randomize` and ablations): `contact_stiffness` (Kp),
//! `contact_damping` (Kd), `removal` (cutting resistance, edge force, stall force),
//! `vibration` (vibration ratio, tangential coefficient), `operator_speed`,
//! `operator_timing`, `controller`, `sensor_noise`, `geometry`. A family left out of
//! `randomize` is fixed at the centre of each of its distributions.

use super::contact::{ContactSample, RodGeometry};
use super::controller::{ControllerSample, IdentifiedController};
use super::dist::Param;
use super::identified::IdentifiedModel;
use super::operator::{Adjustment, OperatorSample};
use super::sensor::SensorSample;
use super::specimen::{Catalogue, Specimen, SpecimenError};
use crate::data_file::{self, DataFileError};
use crate::robot::RobotSpec;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// All parameter families.
pub const FAMILIES: [&str; 9] = ["contact_stiffness", "contact_damping", "removal", "vibration", "operator_speed", "operator_timing", "controller", "sensor_noise", "geometry"];

/// Which specimens a scenario runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SpecimenSelection {
    /// `"real"` (the 12 of the real dataset) or `"all"` (all 25).
    Named(String),
    /// Explicit specimen numbers.
    List(Vec<u32>),
}

/// Physics and sampling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Physics step, s.
    pub dt_s: f64,
    /// Joint-state sampling rate of the output, Hz (the dataset: 10).
    pub sample_rate_hz: f64,
    /// Operator command rate, Hz (the joystick stream: 100).
    pub control_rate_hz: f64,
    /// Longest episode, s.
    pub max_duration_s: f64,
    /// Substeps rapier's solver splits each physics step into (its `num_solver_iterations`):
    /// the multibody's mass matrix, forward kinematics and velocities are updated once per
    /// substep, most of a step's cost. The arm's servo torques are held over the step whatever
    /// the count, so more substeps only refine the integration of gravity, inertia and the
    /// implicit damping inside it. (default: [`DEFAULT_SOLVER_SUBSTEPS`]; rapier's own 4 costs
    /// 2.5–3× the generation time; one substep's trajectories are within 0.5 mrad and 0.03 N·m
    /// RMS of eight substeps' in free motion, and replayed real cuts within 4 mrad of four
    /// substeps' in 70 of 72 — docs/results.md "One solver substep")
    #[serde(default = "default_solver_substeps")]
    pub solver_substeps: usize,
}

/// The solver substeps of a scenario that does not name them.
pub const DEFAULT_SOLVER_SUBSTEPS: usize = 1;

fn default_solver_substeps() -> usize {
    DEFAULT_SOLVER_SUBSTEPS
}

/// Start poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// Nominal start joint positions, rad (driver convention).
    pub joint_positions_rad: [f64; 6],
    /// Start joint positions of particular specimens (keys: specimen numbers), rad; the real
    /// sessions differ in the arm's configuration, most in the wrist. (default: none, every
    /// specimen starts from `joint_positions_rad`)
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub joint_positions_by_specimen_rad: std::collections::BTreeMap<String, [f64; 6]>,
    /// Random offsets of the six joints added to the start configuration before the tool is
    /// placed by `tool_offset_m` (the tool keeps the perturbed orientation), rad. (default:
    /// none)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_offset_rad: Option<[Param; 6]>,
    /// Correlation of those six offsets (symmetric, positive definite, unit diagonal; every
    /// offset then an untruncated normal): the real start poses of a specimen vary together,
    /// as the operator places the tool and the wrist angles compensate one another
    /// ([`super::start_offsets`]; fitted by `cutbench compare`, "Start pose"). (default:
    /// independent offsets)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_offset_correlation: Option<[[f64; 6]; 6]>,
    /// Random offset of the start tool position, m, per base axis.
    pub tool_offset_m: [Param; 3],
    /// Each further repetition of a specimen cuts this much lower, m.
    pub slice_step_m: f64,
    /// Slices per rod before a fresh rod (the height resets).
    pub slices_per_rod: u32,
}

/// Rod and blade geometry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RodConfig {
    /// Feed distance from the start pose to first contact, m.
    pub contact_distance_m: Param,
    /// Lateral distance from the rod's far side to the blade rim, m: the rod is clamped
    /// beside the blade's path so the rim sweeps across it (the real cuts travel 17–24 mm in
    /// contact for 5–11 mm rods). The rod centre sits at `R − t/2 − margin` on the −x side.
    pub rim_margin_m: Param,
    /// Blade radius, m.
    pub blade_radius_m: f64,
    /// Blade thickness, m.
    pub blade_thickness_m: f64,
    /// Rod length above the blade plane (the slice), m.
    pub slice_height_m: f64,
    /// Free rod length below the blade plane down to the clamp, m.
    pub clamp_depth_m: f64,
    /// The heights the rod is cut at, from the top down, a piece per repetition: the operator
    /// starts where the previous cut was and moves the blade down to the next height during
    /// the approach ([`CutLevels`]; fitted by `cutbench compare`, "Cut heights"). (default:
    /// none, every cut at its start height)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_levels: Option<CutLevels>,
    /// What the rod is placed relative to. (default: `start`)
    #[serde(default)]
    pub anchor: RodAnchor,
}

/// Where the rod stands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RodAnchor {
    /// `contact_distance_m` ahead of the blade at each cut's own start pose: every cut's start
    /// offset moves the rod with it.
    #[default]
    Start,
    /// `contact_distance_m` ahead of the blade at the specimen's nominal start pose: the rod
    /// stays in its fixture and the operator drives to it from wherever the cut starts (the
    /// real first contacts spread by 7 mm in x and y within a specimen, the start poses by 10 and
    /// 22 mm), aiming across the feed near the rod.
    Nominal,
}

pub use crate::dataset::cut_heights::CutLevels;

/// Controller settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Command-to-motion gain in x and y.
    pub gain_xy: Param,
    /// Command-to-motion gain in z.
    pub gain_z: Param,
    /// Command-to-motion gain of angular commands.
    pub gain_angular: Param,
    /// Dead time, s.
    pub dead_time_s: Param,
    /// First-order lag, s.
    pub lag_s: Param,
    /// DLS damping.
    pub dls_damping: f64,
    /// Joint servo bandwidth, Hz.
    pub servo_bandwidth_hz: f64,
    /// Joint servo damping ratio.
    pub servo_damping_ratio: f64,
    /// Gain of the correction towards the integrated tool pose, 1/s.
    pub pose_feedback_per_s: f64,
    /// The identified firmware, servo and torque model (`cutbench identify`): a file path
    /// (relative to the scenario file, like `robot.urdf`) or the model inline. When present the
    /// simulator uses it instead of the hand-set controller above (whose gains, dead time, lag,
    /// DLS damping and pose feedback are then unused), and the robot's payload is the
    /// identified one. (default: none, the hand-set controller)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identified: Option<IdentifiedRef>,
}

/// An identified-arm model named by a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum IdentifiedRef {
    /// A file, resolved when the scenario's plan is loaded.
    File(PathBuf),
    /// The model itself.
    Loaded(Box<IdentifiedModel>),
}

impl IdentifiedRef {
    /// The model, once loaded.
    pub fn model(&self) -> Option<&IdentifiedModel> {
        match self {
            IdentifiedRef::Loaded(m) => Some(m),
            IdentifiedRef::File(_) => None,
        }
    }
}

/// Operator settings (the speeds come from the specimen's `[feed]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    /// Distance before the rod at which the operator slows to the feed speed, m.
    pub slow_down_distance_m: Param,
    /// Sideways (x) component of the feed direction per unit of −y.
    pub direction_x: Param,
    /// Vertical (z) component of the feed direction per unit of −y.
    pub direction_z: Param,
    /// Longest pass before a retract, s.
    pub pass_patience_s: Param,
    /// Reaction time to a stall, s.
    pub reaction_time_s: Param,
    /// Retract distance between passes, m.
    pub retry_back_off_m: Param,
    /// Share of the stall force at which the operator has eased the feed to a stop: they feed
    /// by the tool's sound, `v = v_feed (1 − F/(h F_s))⁺`. (default: none, a steady feed)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_hold_share: Option<Param>,
    /// Retract speed, m/s.
    pub retract_speed_m_per_s: Param,
    /// Final retract duration, s.
    pub retract_duration_s: Param,
    /// Still time before and after, s.
    pub idle_s: Param,
    /// Passes after which the operator gives up and retracts (the real data's maximum: 7).
    pub max_passes: usize,
    /// Corrective moves besides the feed (`[[operator.adjustments]]`). (default: none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub adjustments: Vec<Adjustment>,
}

/// Sensor settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// White noise std per joint, N·m.
    pub torque_noise_nm: [f64; 6],
    /// Further white noise while the tool runs, per joint, N·m: what the readings of an arm at
    /// work carry beyond the parked noise (`cutbench replay` reports it, "torque reading
    /// variation"). Adds in quadrature. (default: 0)
    #[serde(default)]
    pub torque_noise_running_nm: [f64; 6],
    /// And its growth with the joint's speed, N·m per rad/s (the std is
    /// `torque_noise_running_nm + torque_noise_per_speed · |q̇|`). (default: 0)
    #[serde(default)]
    pub torque_noise_per_speed: [f64; 6],
    /// Multiplier of the noise std.
    pub torque_noise_scale: Param,
    /// Bias per joint, N·m.
    pub torque_bias_nm: [Param; 6],
    /// Model-error std per joint, N·m.
    pub torque_drift_nm: [f64; 6],
    /// Model-error correlation time, s.
    pub torque_drift_corr_s: f64,
    /// Quantisation, N·m.
    pub torque_quantization_nm: f64,
    /// Torque low-pass cut-off, Hz.
    pub torque_filter_hz: f64,
    /// Reported / true velocity.
    pub velocity_scale: Param,
    /// Velocity noise std once a joint moves (full at 0.02 rad/s, none at rest), rad/s.
    /// (default: 0)
    #[serde(default)]
    pub velocity_noise_rad_per_s: [f64; 6],
    /// Further velocity noise std per rad/s of joint speed. (default: 0)
    #[serde(default)]
    pub velocity_noise_per_speed: [f64; 6],
    /// The driver reports a velocity of exactly 0 when its (noisy) reading is within this band,
    /// rad/s. (default: 0)
    #[serde(default)]
    pub velocity_dead_band_rad_per_s: [f64; 6],
    /// Velocity noise std of a joint that stands still, rad/s: the least std at any speed (the
    /// real driver reads a still joint as 0 or about ±0.01 rad/s; `cutbench compare` reports the
    /// real reading's RMS in its lowest speed bin). (default: 0)
    #[serde(default)]
    pub velocity_noise_floor_rad_per_s: [f64; 6],
}

/// A scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it is for.
    pub description: String,
    /// Seed of every random draw.
    pub seed: u64,
    /// Specimens to run.
    pub specimens: SpecimenSelection,
    /// Repetitions per specimen.
    pub repetitions: u32,
    /// Folder of specimen files, relative to the scenario file.
    #[serde(default = "default_specimens_dir")]
    pub specimens_dir: PathBuf,
    /// Randomised parameter families (default: all).
    #[serde(default = "all_families")]
    pub randomize: Vec<String>,
    /// Robot model.
    #[serde(default)]
    pub robot: RobotSpec,
    /// Physics.
    pub physics: PhysicsConfig,
    /// Start poses.
    pub start: StartConfig,
    /// Rod geometry.
    pub rod: RodConfig,
    /// Controller.
    pub controller: ControllerConfig,
    /// Operator.
    pub operator: OperatorConfig,
    /// Sensors.
    pub sensor: SensorConfig,
}

fn default_specimens_dir() -> PathBuf {
    PathBuf::from("../specimens")
}

fn all_families() -> Vec<String> {
    FAMILIES.iter().map(|s| s.to_string()).collect()
}

/// A scenario that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Unreadable, malformed, or out-of-range file.
    #[error(transparent)]
    File(#[from] DataFileError),
    /// The specimen catalogue failed.
    #[error(transparent)]
    Specimen(#[from] SpecimenError),
}

/// Everything sampled for one episode (recorded in the manifest).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParams {
    /// Specimen number.
    pub specimen: u32,
    /// Repetition number.
    pub repetition: u32,
    /// Material name.
    pub material: String,
    /// Material label.
    pub material_label: usize,
    /// Thickness label.
    pub thickness_label: usize,
    /// Seed of the episode's own random streams.
    pub seed: u64,
    /// Start joint positions, rad (after IK).
    pub start_q_rad: [f64; 6],
    /// Start tool position target, m.
    pub start_tool_m: [f64; 3],
    /// Contact parameters.
    pub contact: ContactSample,
    /// Rod geometry.
    pub rod: RodGeometry,
    /// Rod lateral offset of its centre from the blade path, m.
    pub lateral_offset_m: f64,
    /// Distance from the rod's far side to the blade rim, m.
    pub rim_margin_m: f64,
    /// Feed distance to first contact, m.
    pub contact_distance_m: f64,
    /// The rod's cut heights (`rod.cut_levels`), centred on the blade at `nominal_start_q_rad`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_levels: Option<CutLevels>,
    /// The specimen's start pose before the random offsets, rad.
    #[serde(default)]
    pub nominal_start_q_rad: [f64; 6],
    /// What the rod is placed relative to (`rod.anchor`).
    #[serde(default)]
    pub rod_anchor: RodAnchor,
    /// The blade height the operator moves to during the approach, m ([`super::episode::place`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut_height_m: Option<f64>,
    /// Controller.
    pub controller: ControllerSample,
    /// Operator.
    pub operator: OperatorSample,
    /// Sensors.
    pub sensor: SensorSample,
}

impl Scenario {
    /// Parses and validates scenario text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let s: Scenario = data_file::parse_toml(text, path)?;
        s.validate(path)?;
        Ok(s)
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        Self::parse(&data_file::read(path)?, path)
    }

    /// Checks every field's range and the family names; errors name `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let bad = |field: &str, problem: String| Err(ScenarioError::from(DataFileError::invalid(path, field, problem)));
        for f in &self.randomize {
            if !FAMILIES.contains(&f.as_str()) {
                return bad("randomize", format!("unknown family `{f}`, expected one of {FAMILIES:?}"));
            }
        }
        if let SpecimenSelection::Named(n) = &self.specimens {
            if n != "real" && n != "all" {
                return bad("specimens", format!("`{n}`: expected \"real\", \"all\" or a list of specimen numbers"));
            }
        }
        if self.repetitions == 0 {
            return bad("repetitions", "0: expected at least 1".into());
        }
        let p = &self.physics;
        if !(1..=16).contains(&p.solver_substeps) {
            return bad("physics.solver_substeps", format!("{}: expected 1 to 16", p.solver_substeps));
        }
        if !(p.dt_s > 0.0 && p.dt_s <= 0.01) {
            return bad("physics.dt_s", format!("{} s: expected 0 < dt_s <= 0.01", p.dt_s));
        }
        if !(p.sample_rate_hz > 0.0 && 1.0 / p.sample_rate_hz >= p.dt_s) {
            return bad("physics.sample_rate_hz", format!("{}: expected > 0 and no faster than the physics step", p.sample_rate_hz));
        }
        if !(p.control_rate_hz > 0.0 && 1.0 / p.control_rate_hz >= p.dt_s) {
            return bad("physics.control_rate_hz", format!("{}: expected > 0 and no faster than the physics step", p.control_rate_hz));
        }
        if !(p.max_duration_s > 0.0) {
            return bad("physics.max_duration_s", format!("{}: expected > 0", p.max_duration_s));
        }
        let r = &self.rod;
        for (f, v) in [("rod.blade_radius_m", r.blade_radius_m), ("rod.blade_thickness_m", r.blade_thickness_m), ("rod.slice_height_m", r.slice_height_m), ("rod.clamp_depth_m", r.clamp_depth_m)] {
            if !(v > 0.0) {
                return bad(f, format!("{v}: expected > 0"));
            }
        }
        let c = &self.controller;
        if let Some(m) = c.identified.as_ref().and_then(IdentifiedRef::model) {
            m.validate(path)?;
        }
        if !(c.servo_bandwidth_hz > 0.0 && c.servo_damping_ratio > 0.0 && c.dls_damping >= 0.0) {
            return bad("controller", "servo_bandwidth_hz and servo_damping_ratio must be > 0, dls_damping >= 0".into());
        }
        if !(self.sensor.torque_filter_hz > 0.0 && self.sensor.torque_drift_corr_s > 0.0 && self.sensor.torque_quantization_nm >= 0.0) {
            return bad("sensor", "torque_filter_hz and torque_drift_corr_s must be > 0, torque_quantization_nm >= 0".into());
        }
        if self.sensor.velocity_noise_rad_per_s.iter().chain(&self.sensor.velocity_noise_per_speed).any(|v| !(*v >= 0.0 && v.is_finite())) {
            return bad("sensor.velocity_noise_rad_per_s", "velocity noise levels must be >= 0".into());
        }
        if self.sensor.velocity_noise_floor_rad_per_s.iter().any(|v| !(*v >= 0.0 && v.is_finite())) {
            return bad("sensor.velocity_noise_floor_rad_per_s", "velocity noise floors must be >= 0".into());
        }
        if self.sensor.velocity_dead_band_rad_per_s.iter().any(|v| !(*v >= 0.0 && v.is_finite())) {
            return bad("sensor.velocity_dead_band_rad_per_s", "velocity dead bands must be >= 0".into());
        }
        if self.sensor.torque_noise_nm.iter().chain(&self.sensor.torque_drift_nm).any(|v| !(*v >= 0.0)) {
            return bad("sensor.torque_noise_nm", "noise and drift levels must be >= 0".into());
        }
        for (field, v) in [("torque_noise_running_nm", &self.sensor.torque_noise_running_nm), ("torque_noise_per_speed", &self.sensor.torque_noise_per_speed)] {
            if let Some((j, x)) = v.iter().enumerate().find(|(_, x)| !(**x >= 0.0 && x.is_finite())) {
                return bad(&format!("sensor.{field}[{j}]"), format!("{x}: expected a finite noise level >= 0"));
            }
        }
        if let Some(l) = &r.cut_levels {
            if l.count < 2 || !(l.spacing_m > 0.0 && l.spacing_m.is_finite()) {
                return bad("rod.cut_levels", format!("count {} and spacing_m {}: expected count >= 2 and spacing_m > 0", l.count, l.spacing_m));
            }
            if (l.count - 1) as f64 * l.spacing_m > r.clamp_depth_m {
                return bad("rod.cut_levels", format!("{} levels {} m apart span more than the rod's clamp_depth_m {}", l.count, l.spacing_m, r.clamp_depth_m));
            }
        }
        let mut params: Vec<(&str, &Param, f64)> = vec![
            ("rod.contact_distance_m", &r.contact_distance_m, 0.0),
            ("rod.rim_margin_m", &r.rim_margin_m, -1e-300),
            ("controller.gain_xy", &c.gain_xy, 0.0),
            ("controller.gain_z", &c.gain_z, 0.0),
            ("controller.gain_angular", &c.gain_angular, 0.0),
            ("controller.dead_time_s", &c.dead_time_s, -1e-300),
            ("controller.lag_s", &c.lag_s, -1e-300),
            ("operator.pass_patience_s", &self.operator.pass_patience_s, 0.0),
            ("operator.reaction_time_s", &self.operator.reaction_time_s, -1e-300),
            ("operator.retry_back_off_m", &self.operator.retry_back_off_m, 0.0),
            ("operator.retract_speed_m_per_s", &self.operator.retract_speed_m_per_s, 0.0),
            ("operator.retract_duration_s", &self.operator.retract_duration_s, -1e-300),
            ("operator.idle_s", &self.operator.idle_s, -1e-300),
            ("operator.slow_down_distance_m", &self.operator.slow_down_distance_m, -1e-300),
            ("sensor.torque_noise_scale", &self.sensor.torque_noise_scale, -1e-300),
            ("sensor.velocity_scale", &self.sensor.velocity_scale, 0.0),
        ];
        if let Some(p) = &self.operator.load_hold_share {
            params.push(("operator.load_hold_share", p, 0.0));
        }
        for (field, param, min_exclusive) in params {
            if let Some(problem) = param.problem() {
                return bad(field, problem);
            }
            let lo = param.support().0;
            if !(lo > min_exclusive) {
                return bad(field, format!("can take the value {lo}, expected {}", if min_exclusive < 0.0 { ">= 0" } else { "> 0" }));
            }
        }
        for (i, a) in self.operator.adjustments.iter().enumerate() {
            if let Some(problem) = a.problem() {
                return bad(&format!("operator.adjustments[{i}]"), problem);
            }
        }
        for (k, q) in &self.start.joint_positions_by_specimen_rad {
            if k.parse::<u32>().is_err() || q.iter().any(|v| !v.is_finite()) {
                return bad(&format!("start.joint_positions_by_specimen_rad.{k}"), "expected a specimen number and six finite angles".into());
            }
        }
        // Signed parameters (any sign is valid): only their own consistency.
        let signed: [(&str, &Param); 5] = [
            ("start.tool_offset_m[0]", &self.start.tool_offset_m[0]),
            ("start.tool_offset_m[1]", &self.start.tool_offset_m[1]),
            ("start.tool_offset_m[2]", &self.start.tool_offset_m[2]),
            ("operator.direction_x", &self.operator.direction_x),
            ("operator.direction_z", &self.operator.direction_z),
        ];
        for (field, param) in signed {
            if let Some(problem) = param.problem() {
                return bad(field, problem);
            }
        }
        for (i, w) in self.start.joint_offset_rad.iter().flatten().enumerate() {
            if let Some(problem) = w.problem() {
                return bad(&format!("start.joint_offset_rad[{i}]"), problem);
            }
        }
        if let Some(c) = &self.start.joint_offset_correlation {
            if let Some((field, problem)) = super::start_offsets::correlation_problem(self.start.joint_offset_rad.as_ref(), c) {
                return bad(&field, problem);
            }
        }
        for (i, b) in self.sensor.torque_bias_nm.iter().enumerate() {
            if let Some(problem) = b.problem() {
                return bad(&format!("sensor.torque_bias_nm[{i}]"), problem);
            }
        }
        Ok(())
    }

    /// The folder a scenario's relative paths (`robot.urdf`, `specimens_dir`,
    /// `controller.identified`) refer to: the folder of the scenario file itself, so a
    /// scenario copied elsewhere keeps working when its paths are written relative to it
    /// (`scenarios/x.toml` names `../robots/…`).
    pub fn base_dir(path: &Path) -> PathBuf {
        path.parent().map(Path::to_path_buf).filter(|p| !p.as_os_str().is_empty()).unwrap_or_else(|| PathBuf::from("."))
    }

    /// The specimens this scenario runs, from `catalogue`.
    pub fn selected_specimens(&self, catalogue: &Catalogue, path: &Path) -> Result<Vec<Specimen>, ScenarioError> {
        let all = catalogue.specimens();
        Ok(match &self.specimens {
            SpecimenSelection::Named(n) if n == "real" => all.into_iter().filter(|s| s.in_real_dataset).collect(),
            SpecimenSelection::Named(_) => all,
            SpecimenSelection::List(numbers) => {
                let mut out = Vec::new();
                for n in numbers {
                    match all.iter().find(|s| s.number == *n) {
                        Some(s) => out.push(s.clone()),
                        None => return Err(DataFileError::invalid(path, "specimens", format!("specimen {n} is in no file of the specimen folder")).into()),
                    }
                }
                out
            }
        })
    }

    /// Draws one value of `p`, or its centre if `family` is not randomised.
    fn draw(&self, p: &Param, family: &str, set: &BTreeSet<&str>, rng: &mut StdRng) -> f64 {
        if set.contains(family) {
            p.sample(rng)
        } else {
            p.center()
        }
    }

    /// Samples the parameters of one episode (everything but the start IK, filled by the caller).
    pub fn sample_episode(&self, catalogue: &Catalogue, specimen: &Specimen, repetition: u32) -> EpisodeParams {
        let set: BTreeSet<&str> = self.randomize.iter().map(String::as_str).collect();
        let seed = crate::seed::derive_seed(self.seed, &format!("episode/{}/{}", specimen.number, repetition));
        let mut rng = crate::seed::rng(seed, "parameters");
        let m = &catalogue.materials[specimen.material];
        let c = &m.contact;
        let mut d = |p: &Param, fam: &str| self.draw(p, fam, &set, &mut rng);
        let mut contact = ContactSample {
            kp_n_per_m2: d(&c.kp_n_per_m2, "contact_stiffness"),
            kd_n_s_per_m2: d(&c.kd_n_s_per_m2, "contact_damping"),
            cutting_resistance_n_s_per_m2: d(&c.cutting_resistance_n_s_per_m2, "removal"),
            edge_force_n_per_m: d(&c.edge_force_n_per_m, "removal"),
            stall_force_n: d(&c.stall_force_n, "removal"),
            tangential_coeff: d(&c.tangential_coeff, "vibration"),
            face_force_ratio: d(&c.face_force_ratio, "vibration"),
            vibration_rms_ratio: d(&c.vibration_rms_ratio, "vibration"),
            vibration_corr_time_s: d(&c.vibration_corr_time_s, "vibration"),
            speed_droop: 0.0,
            resistance_width_exponent: 0.0,
        };
        let o = &self.operator;
        let f = &m.feed;
        let mut operator = OperatorSample {
            joystick_max_m_per_s: d(&f.joystick_max_m_per_s, "operator_speed"),
            approach_speed_m_per_s: d(&f.approach_speed_m_per_s, "operator_speed"),
            feed_speed_m_per_s: d(&f.feed_speed_m_per_s, "operator_speed"),
            slow_down_distance_m: d(&o.slow_down_distance_m, "operator_timing"),
            direction_xz: [d(&o.direction_x, "operator_timing"), d(&o.direction_z, "operator_timing")],
            pass_patience_s: d(&o.pass_patience_s, "operator_timing"),
            reaction_time_s: d(&o.reaction_time_s, "operator_timing"),
            retry_back_off_m: d(&o.retry_back_off_m, "operator_timing"),
            // Drawn last (below), only when the scenario names it.
            load_hold_share: 0.0,
            retract_speed_m_per_s: d(&o.retract_speed_m_per_s, "operator_speed"),
            retract_duration_s: d(&o.retract_duration_s, "operator_timing"),
            idle_s: d(&o.idle_s, "operator_timing"),
            max_passes: o.max_passes,
            // Random corrective moves are part of the operator's timing: with that family fixed
            // at its centre the operator makes none.
            adjustments: if set.contains("operator_timing") { f.adjustments_over(&o.adjustments) } else { Vec::new() },
        };
        let k = &self.controller;
        let (gxy, gz, ga) = (d(&k.gain_xy, "controller"), d(&k.gain_z, "controller"), d(&k.gain_angular, "controller"));
        let controller = ControllerSample {
            gain: [gxy, gxy, gz, ga, ga, ga],
            dead_time_s: d(&k.dead_time_s, "controller"),
            lag_s: d(&k.lag_s, "controller"),
            dls_damping: k.dls_damping,
            servo_bandwidth_hz: k.servo_bandwidth_hz,
            servo_damping_ratio: k.servo_damping_ratio,
            pose_feedback_per_s: k.pose_feedback_per_s,
            identified: k.identified.as_ref().and_then(IdentifiedRef::model).map(|m| IdentifiedController { firmware: m.firmware.clone(), servo: m.servo.clone(), torque: m.torque.clone() }),
        };
        let s = &self.sensor;
        let scale = d(&s.torque_noise_scale, "sensor_noise");
        let mut bias = [0.0; 6];
        for (b, p) in bias.iter_mut().zip(&s.torque_bias_nm) {
            *b = d(p, "sensor_noise");
        }
        let sensor = SensorSample {
            torque_noise_nm: s.torque_noise_nm.map(|v| v * scale),
            torque_noise_running_nm: s.torque_noise_running_nm.map(|v| v * scale),
            torque_noise_per_speed: s.torque_noise_per_speed.map(|v| v * scale),
            torque_bias_nm: bias,
            torque_drift_nm: s.torque_drift_nm,
            torque_drift_corr_s: s.torque_drift_corr_s,
            torque_quantization_nm: s.torque_quantization_nm,
            torque_filter_hz: s.torque_filter_hz,
            velocity_scale: d(&s.velocity_scale, "sensor_noise"),
            velocity_noise_rad_per_s: s.velocity_noise_rad_per_s,
            velocity_noise_per_speed: s.velocity_noise_per_speed,
            velocity_dead_band_rad_per_s: s.velocity_dead_band_rad_per_s,
            velocity_noise_floor_rad_per_s: s.velocity_noise_floor_rad_per_s,
        };
        let offset = [d(&self.start.tool_offset_m[0], "geometry"), d(&self.start.tool_offset_m[1], "geometry"), d(&self.start.tool_offset_m[2], "geometry")];
        let margin = d(&self.rod.rim_margin_m, "geometry");
        // The rod stands on the −x side of the blade path (as the sign of the real j1 cutting
        // torque indicates).
        let lateral = -(self.rod.blade_radius_m - 0.5 * specimen.thickness_m - margin).max(0.0);
        let contact_distance = d(&self.rod.contact_distance_m, "geometry");
        let mut start_q = self.start.joint_positions_by_specimen_rad.get(&specimen.number.to_string()).copied().unwrap_or(self.start.joint_positions_rad);
        let nominal_start_q_rad = start_q;
        if let Some(w) = &self.start.joint_offset_rad {
            let offsets = super::start_offsets::sample(w, self.start.joint_offset_correlation.as_ref(), set.contains("geometry"), &mut rng);
            for (q, o) in start_q.iter_mut().zip(offsets) {
                *q += o;
            }
        }
        // Drawn last and only when the material names it, so every other draw of an episode is
        // the same with and without it.
        if let Some(p) = &c.speed_droop {
            contact.speed_droop = self.draw(p, "removal", &set, &mut rng);
        }
        if let Some(p) = &c.resistance_width_exponent {
            contact.resistance_width_exponent = self.draw(p, "removal", &set, &mut rng);
        }
        if let Some(p) = &self.operator.load_hold_share {
            operator.load_hold_share = self.draw(p, "operator_timing", &set, &mut rng);
        }
        let slice = (repetition.saturating_sub(1) % self.start.slices_per_rod.max(1)) as f64;
        EpisodeParams {
            specimen: specimen.number,
            repetition,
            material: specimen.material_name.clone(),
            material_label: specimen.material_label,
            thickness_label: specimen.thickness_label,
            seed,
            start_q_rad: start_q,
            start_tool_m: [offset[0], offset[1], offset[2] - slice * self.start.slice_step_m],
            contact,
            rod: RodGeometry {
                center_xy_m: [0.0, 0.0],
                top_z_m: 0.0,
                bottom_z_m: 0.0,
                thickness_m: specimen.thickness_m,
                blade_radius_m: self.rod.blade_radius_m,
                blade_thickness_m: self.rod.blade_thickness_m,
            },
            lateral_offset_m: lateral,
            rim_margin_m: margin,
            contact_distance_m: contact_distance,
            cut_levels: self.rod.cut_levels,
            nominal_start_q_rad,
            rod_anchor: self.rod.anchor,
            cut_height_m: None,
            controller,
            operator,
            sensor,
        }
    }
}

/// One sampled scalar of an episode, as a regression target of the ablation.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamValue {
    /// Field name with its unit, e.g. `kp_n_per_m2`.
    pub name: &'static str,
    /// The sampled value.
    pub value: f64,
    /// Spread over decades (log-normal): regress its log10.
    pub log_scale: bool,
}

/// The scalars `family` draws for an episode (see [`Scenario::sample_episode`]), in a fixed
/// order; empty for an unknown family.
pub fn family_values(p: &EpisodeParams, family: &str) -> Vec<ParamValue> {
    let v = |name, value| ParamValue { name, value, log_scale: false };
    let log = |name, value| ParamValue { name, value, log_scale: true };
    let (c, o, k, s) = (&p.contact, &p.operator, &p.controller, &p.sensor);
    match family {
        "contact_stiffness" => vec![log("kp_n_per_m2", c.kp_n_per_m2)],
        "contact_damping" => vec![log("kd_n_s_per_m2", c.kd_n_s_per_m2)],
        // The speed droop last: 0 (no probe, a constant target) unless a material draws it.
        "removal" => vec![
            v("cutting_resistance_n_s_per_m2", c.cutting_resistance_n_s_per_m2),
            v("edge_force_n_per_m", c.edge_force_n_per_m),
            v("stall_force_n", c.stall_force_n),
            v("speed_droop", c.speed_droop),
        ],
        "vibration" => vec![
            v("tangential_coeff", c.tangential_coeff),
            v("face_force_ratio", c.face_force_ratio),
            v("vibration_rms_ratio", c.vibration_rms_ratio),
            v("vibration_corr_time_s", c.vibration_corr_time_s),
        ],
        "operator_speed" => vec![
            v("joystick_max_m_per_s", o.joystick_max_m_per_s),
            v("approach_speed_m_per_s", o.approach_speed_m_per_s),
            v("feed_speed_m_per_s", o.feed_speed_m_per_s),
            v("retract_speed_m_per_s", o.retract_speed_m_per_s),
        ],
        "operator_timing" => vec![
            v("slow_down_distance_m", o.slow_down_distance_m),
            v("direction_x", o.direction_xz[0]),
            v("direction_z", o.direction_xz[1]),
            log("pass_patience_s", o.pass_patience_s),
            v("reaction_time_s", o.reaction_time_s),
            v("retry_back_off_m", o.retry_back_off_m),
            v("retract_duration_s", o.retract_duration_s),
            v("idle_s", o.idle_s),
        ],
        "controller" => vec![v("gain_xy", k.gain[0]), v("gain_z", k.gain[2]), v("gain_angular", k.gain[3]), v("dead_time_s", k.dead_time_s), v("lag_s", k.lag_s)],
        "sensor_noise" => {
            let mut out = vec![v("torque_noise_j1_nm", s.torque_noise_nm[0])];
            const BIAS: [&str; 6] = ["torque_bias_j1_nm", "torque_bias_j2_nm", "torque_bias_j3_nm", "torque_bias_j4_nm", "torque_bias_j5_nm", "torque_bias_j6_nm"];
            out.extend(BIAS.iter().zip(s.torque_bias_nm).map(|(n, b)| v(n, b)));
            out.push(v("velocity_scale", s.velocity_scale));
            out
        }
        "geometry" => vec![v("start_tool_x_m", p.start_tool_m[0]), v("start_tool_y_m", p.start_tool_m[1]), v("rim_margin_m", p.rim_margin_m), v("contact_distance_m", p.contact_distance_m)],
        _ => Vec::new(),
    }
}
