//! Loading and checking a robot description: the URDF file, which of its joints are the six
//! arm joints, and which links are the tool frame and the saw blade.

use super::saturation::Limits;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which parts of a URDF the simulator uses (the `[robot]` table of a scenario).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// URDF file, relative to the scenario file or absolute.
    /// (default: ../robots/kinova_j2n6s300_saw/j2n6s300_saw.urdf, for a scenario in a folder beside robots/)
    pub urdf: PathBuf,
    /// The six arm joints, base to wrist. (default: j2n6s300_joint_1 … _6)
    pub joints: Vec<String>,
    /// Link whose origin is the driver's tool point (Cartesian commands refer to it).
    /// (default: j2n6s300_end_effector)
    pub tool_link: String,
    /// Link whose origin is the saw blade's centre and whose z axis is the blade axis.
    /// (default: saw_blade)
    pub blade_link: String,
    /// Armature of each arm joint, kg·m²: the actuator's rotor inertia reflected through its
    /// gearbox, added to the joint-space inertia (MuJoCo's `armature`). It is why the geared
    /// arm barely yields to the blade's force spikes. Kinova publishes neither rotor inertia
    /// nor gear ratios; a harmonic-drive actuator of this size reflects 0.1–0.8 kg·m² (rotor
    /// 1–3·10⁻⁵ kg·m² × ratio 100–160, squared), and the real wrist's accelerations (up to
    /// 8.6 rad/s² at 10 Hz with a 6.8 N·m peak torque) bound the wrist's below 0.8, which
    /// rules out dm_control's 2 kg·m²; from 0.3 on the servo overshoots the joint speed limits.
    /// (default: 0.2 each, chosen within those bounds, not identified)
    pub armature_kg_m2: [f64; 6],
    /// How many times its rated peak torque (the URDF's effort limit) an actuator resists when
    /// the load drives it backwards or it holds still (the gearbox's friction carries the
    /// difference); when it drives the load it delivers at most its peak. From the real arm's
    /// torque sensors: of the rows reading above the wrist's 6.8 N·m peak, 79 % (j4) and 93 %
    /// (j5) are backdriven; driving, the wrist reads at most 7.7–8.1 N·m, resisting up to
    /// 16.0 N·m (2.35×; 1.87× on the even repetitions alone, so this is a lower bound on the
    /// real capacity). (default: 2.35)
    pub backdrive_torque_ratio: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            urdf: PathBuf::from("../robots/kinova_j2n6s300_saw/j2n6s300_saw.urdf"),
            joints: (1..=6).map(|i| format!("j2n6s300_joint_{i}")).collect(),
            tool_link: "j2n6s300_end_effector".into(),
            blade_link: "saw_blade".into(),
            armature_kg_m2: [0.2; 6],
            backdrive_torque_ratio: 2.35,
        }
    }
}

/// A robot description that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        message: String,
    },
    /// urdf-rs rejected the XML.
    #[error("{path}: malformed URDF: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// urdf-rs's message.
        message: String,
    },
    /// A named joint or link is missing.
    #[error("{path}: no {kind} named `{name}` (expected by the scenario's [robot] table)")]
    Missing {
        /// The file.
        path: PathBuf,
        /// "joint" or "link".
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A value is out of range.
    #[error("{path}: {element} `{name}`: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// "joint", "link" or "table".
        element: &'static str,
        /// Its name.
        name: String,
        /// What is wrong.
        problem: String,
    },
}

/// A checked robot description.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// Where it was read from.
    pub path: PathBuf,
    /// The parsed URDF.
    pub urdf: urdf_rs::Robot,
    /// Which parts are used.
    pub spec: RobotSpec,
    /// Velocity limit of each arm joint, rad/s.
    pub velocity_limit_rad_per_s: [f64; 6],
    /// Effort limit of each arm joint, N·m.
    pub effort_limit_nm: [f64; 6],
}

impl RobotModel {
    /// Reads, parses and checks the URDF named by `spec` (relative paths against `base`).
    pub fn load(spec: &RobotSpec, base: &Path) -> Result<RobotModel, RobotError> {
        let path = if spec.urdf.is_absolute() { spec.urdf.clone() } else { base.join(&spec.urdf) };
        let text = std::fs::read_to_string(&path).map_err(|e| RobotError::Io { path: path.clone(), message: e.to_string() })?;
        Self::parse(&text, &path, spec)
    }

    /// Parses and checks URDF text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path, spec: &RobotSpec) -> Result<RobotModel, RobotError> {
        let urdf = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse { path: path.to_path_buf(), message: e.to_string() })?;
        if spec.joints.len() != 6 {
            return Err(RobotError::Invalid {
                path: path.to_path_buf(),
                element: "joint",
                name: spec.joints.join(","),
                problem: format!("the scenario lists {} arm joints, expected 6", spec.joints.len()),
            });
        }
        let mut velocity = [0.0; 6];
        let mut effort = [0.0; 6];
        for (i, name) in spec.joints.iter().enumerate() {
            let j = urdf.joints.iter().find(|j| &j.name == name).ok_or_else(|| RobotError::Missing { path: path.to_path_buf(), kind: "joint", name: name.clone() })?;
            let bad = |problem: String| RobotError::Invalid { path: path.to_path_buf(), element: "joint", name: name.clone(), problem };
            if !matches!(j.joint_type, urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous) {
                return Err(bad(format!("type {:?}, expected revolute or continuous", j.joint_type)));
            }
            if !(j.limit.velocity > 0.0) {
                return Err(bad(format!("limit velocity {} must be > 0 rad/s", j.limit.velocity)));
            }
            if !(j.limit.effort > 0.0) {
                return Err(bad(format!("limit effort {} must be > 0 N·m", j.limit.effort)));
            }
            velocity[i] = j.limit.velocity;
            effort[i] = j.limit.effort;
        }
        for (name, a) in spec.joints.iter().zip(spec.armature_kg_m2) {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(RobotError::Invalid { path: path.to_path_buf(), element: "joint", name: name.clone(), problem: format!("[robot] armature_kg_m2 {a} must be >= 0 kg·m²") });
            }
        }
        let r = spec.backdrive_torque_ratio;
        if !(r >= 1.0 && r.is_finite()) {
            return Err(RobotError::Invalid {
                path: path.to_path_buf(),
                element: "table",
                name: "[robot]".into(),
                problem: format!("backdrive_torque_ratio {r} must be >= 1 (a gearbox resists at least what its motor drives)"),
            });
        }
        for link in [&spec.tool_link, &spec.blade_link] {
            if !urdf.links.iter().any(|l| &l.name == link) {
                return Err(RobotError::Missing { path: path.to_path_buf(), kind: "link", name: link.clone() });
            }
        }
        for l in &urdf.links {
            let m = l.inertial.mass.value;
            let i = &l.inertial.inertia;
            let bad = |problem: String| RobotError::Invalid { path: path.to_path_buf(), element: "link", name: l.name.clone(), problem };
            if !(m >= 0.0 && m.is_finite()) {
                return Err(bad(format!("mass {m} kg must be >= 0")));
            }
            if [i.ixx, i.iyy, i.izz].iter().any(|v| !(*v >= 0.0 && v.is_finite())) {
                return Err(bad(format!("inertia diagonal ({}, {}, {}) must be >= 0", i.ixx, i.iyy, i.izz)));
            }
        }
        Ok(RobotModel { path: path.to_path_buf(), urdf, spec: spec.clone(), velocity_limit_rad_per_s: velocity, effort_limit_nm: effort })
    }

    /// What each arm joint's actuator can deliver: its effort limit while driving, and
    /// `backdrive_torque_ratio` times that while the load drives it backwards or it holds still.
    pub fn torque_limits(&self) -> Limits {
        Limits { drive_nm: self.effort_limit_nm, hold_nm: self.effort_limit_nm.map(|e| e * self.spec.backdrive_torque_ratio) }
    }

    /// The model with link `link`'s inertial replaced by a payload of `mass_kg` at `com_m` (in
    /// the link's frame); its inertia tensor is scaled with the mass.
    pub fn with_payload(mut self, link: &str, mass_kg: f64, com_m: [f64; 3]) -> Result<RobotModel, RobotError> {
        let path = self.path.clone();
        let l = self.urdf.links.iter_mut().find(|l| l.name == link).ok_or_else(|| RobotError::Missing { path: path.clone(), kind: "link", name: link.to_string() })?;
        if !(mass_kg > 0.0 && mass_kg.is_finite()) {
            return Err(RobotError::Invalid { path, element: "link", name: link.to_string(), problem: format!("identified payload mass {mass_kg} kg must be > 0") });
        }
        let old = l.inertial.mass.value;
        let scale = if old > 0.0 { mass_kg / old } else { 1.0 };
        let i = &mut l.inertial.inertia;
        for v in [&mut i.ixx, &mut i.iyy, &mut i.izz, &mut i.ixy, &mut i.ixz, &mut i.iyz] {
            *v *= scale;
        }
        l.inertial.mass.value = mass_kg;
        l.inertial.origin.xyz = urdf_rs::Vec3(com_m);
        Ok(self)
    }
}
