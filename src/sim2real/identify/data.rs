//! The recordings `identify` fits: per bag, the operator's commands, the firmware's joint
//! reference (`joint_command`) with its forward kinematics, the measured joint states, and the
//! cut phase (from the export's heuristic flag) that separates free motion from contact.

use super::IdentifyError;
use crate::dataset::heuristic::{cutting_flag, kept_rows};
use crate::robot::{Kinematics, RobotModel};
use crate::sim2real::bag::{read_bag, Bag, JointState};
use std::path::{Path, PathBuf};

/// Free motion excludes this much time around the flagged rows, s.
pub const CONTACT_MARGIN_S: f64 = 1.0;

/// One recorded cut, times in seconds from its first joint reference.
#[derive(Clone, Debug)]
pub struct IdCut {
    /// Specimen number.
    pub specimen: u32,
    /// Repetition number.
    pub repetition: u32,
    /// The bag.
    pub path: PathBuf,
    /// Commanded twists `(t, [vx, vy, vz, wx, wy, wz])`, held until the next.
    pub commands: Vec<(f64, [f64; 6])>,
    /// Times of the firmware reference, s.
    pub ref_t: Vec<f64>,
    /// Firmware joint reference, rad.
    pub ref_q: Vec<[f64; 6]>,
    /// Tool position of the reference (forward kinematics), m.
    pub ref_p: Vec<[f64; 3]>,
    /// Tool rotation of the reference (row-major).
    pub ref_r: Vec<[[f64; 3]; 3]>,
    /// Measured joint states (header times, same time base).
    pub states: Vec<JointState>,
    /// The cut phase `(first flagged row − margin, last flagged row + margin)`, if any row is
    /// flagged.
    pub contact_window: Option<(f64, f64)>,
}

impl IdCut {
    /// `cut_C_R`.
    pub fn name(&self) -> String {
        format!("cut_{}_{}", self.specimen, self.repetition)
    }

    /// Whether time `t` is in free motion (outside the cut phase).
    pub fn free(&self, t: f64) -> bool {
        self.contact_window.is_none_or(|(a, b)| t < a || t > b)
    }

    /// The largest |angular command| in `[t0, t1]` (including the command held at `t0`).
    pub fn angular_command_max(&self, t0: f64, t1: f64) -> f64 {
        let start = self.commands.partition_point(|(t, _)| *t <= t0).saturating_sub(1);
        self.commands[start..].iter().take_while(|(t, _)| *t <= t1).map(|(_, c)| c[3].abs().max(c[4].abs()).max(c[5].abs())).fold(0.0, f64::max)
    }

    /// The command held at time `t`.
    pub fn command_at(&self, t: f64) -> [f64; 6] {
        let i = self.commands.partition_point(|(tc, _)| *tc <= t);
        if i == 0 {
            [0.0; 6]
        } else {
            self.commands[i - 1].1
        }
    }
}

/// Builds the cut of `bag` (specimen `specimen`, repetition `repetition`).
pub fn cut_from_bag(bag: &Bag, specimen: u32, repetition: u32, path: &Path, kin: &Kinematics) -> Result<IdCut, IdentifyError> {
    let bad = |what: &str| IdentifyError::Data { path: path.to_path_buf(), problem: what.to_string() };
    if bag.joint_commands.len() < 2 {
        return Err(bad("no /j2n6s300_driver/out/joint_command messages (the firmware's joint reference); identify needs them"));
    }
    if bag.joint_states.len() < 2 {
        return Err(bad("no /j2n6s300_driver/out/joint_state messages"));
    }
    let t0 = bag.joint_commands[0].0;
    let mut ref_t = Vec::new();
    let mut ref_q = Vec::new();
    for (t, q) in &bag.joint_commands {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(bad(&format!("joint_command at {t:.3} s is not finite")));
        }
        if let Some(&last) = ref_t.last() {
            if t - t0 <= last {
                continue;
            }
        }
        ref_t.push(t - t0);
        ref_q.push(*q);
    }
    let (ref_p, ref_r) = ref_q
        .iter()
        .map(|q| {
            let f = kin.tool(q);
            (f.position, f.rotation)
        })
        .unzip();
    let states: Vec<JointState> = bag.joint_states.iter().map(|s| JointState { time_s: s.time_s - t0, ..s.clone() }).collect();
    if states.iter().any(|s| s.position_rad.iter().chain(&s.velocity_rad_per_s).chain(&s.effort_nm).any(|v| !v.is_finite())) {
        return Err(bad("a joint state is not finite"));
    }
    let keep = kept_rows(&states.iter().map(|s| s.velocity_rad_per_s).collect::<Vec<_>>());
    let flags = cutting_flag(&keep.iter().map(|&i| states[i].effort_nm).collect::<Vec<_>>());
    let flagged: Vec<f64> = keep.iter().zip(&flags).filter(|(_, f)| **f).map(|(&i, _)| states[i].time_s).collect();
    let contact_window = match (flagged.first(), flagged.last()) {
        (Some(a), Some(b)) => Some((a - CONTACT_MARGIN_S, b + CONTACT_MARGIN_S)),
        _ => None,
    };
    let commands = bag.commands.iter().map(|(t, c)| (t - t0, *c)).collect();
    Ok(IdCut { specimen, repetition, path: path.to_path_buf(), commands, ref_t, ref_q, ref_p, ref_r, states, contact_window })
}

/// Every bag `robot_data/cut_C/cut_C_R.bag` under `real`, sorted by specimen and repetition.
pub fn find_bags(real: &Path) -> Result<Vec<(u32, u32, PathBuf)>, IdentifyError> {
    let dir = real.join(crate::dataset::layout::BAG_DIR);
    let io =
        |p: &Path, e: std::io::Error| IdentifyError::Data { path: p.to_path_buf(), problem: format!("cannot read the folder: {e} (expected the real dataset's robot_data/cut_C/cut_C_R.bag layout)") };
    let mut bags = Vec::new();
    for e in std::fs::read_dir(&dir).map_err(|e| io(&dir, e))?.flatten() {
        let p = e.path();
        let Some(spec) = p.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("cut_")).and_then(|n| n.parse::<u32>().ok()) else { continue };
        for f in std::fs::read_dir(&p).map_err(|e| io(&p, e))?.flatten() {
            let fp = f.path();
            let stem = fp.file_stem().and_then(|n| n.to_str()).unwrap_or("");
            let rep = stem.strip_prefix(&format!("cut_{spec}_")).and_then(|n| n.parse::<u32>().ok());
            if let (Some(rep), true) = (rep, fp.extension().is_some_and(|x| x == "bag")) {
                bags.push((spec, rep, fp));
            }
        }
    }
    bags.sort();
    if bags.is_empty() {
        return Err(IdentifyError::Data { path: dir, problem: "no bags cut_C/cut_C_R.bag found".into() });
    }
    Ok(bags)
}

/// Reads every bag under `real` (in parallel, one kinematic model per worker).
pub fn load_cuts(real: &Path, model: &RobotModel) -> Result<Vec<IdCut>, IdentifyError> {
    use rayon::prelude::*;
    let bags = find_bags(real)?;
    Kinematics::new(model)?;
    bags.par_iter()
        .map_init(
            || Kinematics::new(model),
            |kin, (s, r, p)| {
                let kin = kin.as_ref().map_err(|e| IdentifyError::Data { path: p.clone(), problem: format!("kinematic model: {e}") })?;
                let bag = read_bag(p)?;
                cut_from_bag(&bag, *s, *r, p, kin)
            },
        )
        .collect()
}
