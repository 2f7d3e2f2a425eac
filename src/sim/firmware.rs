//! The Jaco 2 firmware's Cartesian velocity mode, as identified from the real bags
//! (`cutbench identify`, [`crate::sim2real::identify`]): how a commanded tool twist becomes the
//! joint reference the arm's actuators track (`/out/joint_command` in every bag).
//!
//! The firmware is closed; its map was identified from its own answer. The model, per 10 ms
//! loop of the arm's DSP:
//!
//! 1. **Command conditioning.** Each component of the twist `[v_x, v_y, v_z]` (base frame,
//!    m/s) and `[ω_x, ω_y, ω_z]` (tool frame, rad/s) loses a subtractive dead band, is scaled
//!    by a gain (`gain_xy`; `gain_z_down` and `gain_z_up`, for the firmware moves the tool
//!    down readily and up reluctantly, often stopping an upward move while the command
//!    persists, a behaviour no kinematic quantity in the data predicts; `gain_angular`), delayed by `dead_time_s` and passed
//!    through a first-order lag `lag_s`.
//! 2. **Redundancy resolution.** Joint 6 turns about the tool axis through the tool point, so
//!    it changes neither the tool position nor the direction of the tool axis: joints 1–5 are
//!    set by the three translation rows and the two tilt rows (tool-frame `ω_x`, `ω_y`) of the
//!    tool Jacobian, solved exactly away from singular poses and by damped least squares near
//!    them (`damping`, `singular_threshold`: the firmware slows down near singular poses rather
//!    than turning the wrist fast, as Kinova's staff describe it). Joint 6 holds the tool's yaw
//!    only in part: `q̇6 = yaw_hold · q̇6,hold + yaw_follow_j1 · q̇1`, where `q̇6,hold` is the
//!    joint-6 speed that would keep the yaw exactly (measured: the real tool yaws with joint 1,
//!    so the firmware does not hold orientation; an exact 6 × 6 inverse turns joint 6 too much).
//! 3. **Limits.** The joint speeds are scaled down together to the joints' speed limits.
//! 4. **Integration.** The reference integrates its own speed: it is open loop, as the real
//!    `cartesian_command` (the forward kinematics of `joint_command`) drifts in orientation.
//!
//! The servo then follows the reference with a per-joint dead time and first-order lag
//! ([`ServoParams`]), which the simulator realises with its PD joint servo
//! ([`super::controller`]).

use crate::robot::Kinematics;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The identified firmware map (every field in SI units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FirmwareParams {
    /// Period of the firmware loop, s (the Jaco 2 DSP: 0.01).
    pub loop_period_s: f64,
    /// Dead time from command to reference, s.
    pub dead_time_s: f64,
    /// First-order lag of the commanded twist, s.
    pub lag_s: f64,
    /// Reference speed / command in x and y (base frame).
    pub gain_xy: f64,
    /// Reference speed / command in −z (moving down).
    pub gain_z_down: f64,
    /// Reference speed / command in +z (moving up: the mean effect of the firmware's stops).
    pub gain_z_up: f64,
    /// Reference angular speed / command (tool frame).
    pub gain_angular: f64,
    /// Subtractive dead band of each linear component, m/s.
    pub dead_band_linear_m_per_s: f64,
    /// Subtractive dead band of each angular component, rad/s.
    pub dead_band_angular_rad_per_s: f64,
    /// Largest damping of the least-squares solve for joints 1–5 (units of the Jacobian: m),
    /// reached at a singular pose.
    pub damping: f64,
    /// Smallest singular value of the five-row Jacobian below which the damping acts, m: the
    /// damping is `damping · sqrt(1 − (σ_min / singular_threshold)²)` below it and 0 above, so
    /// the firmware tracks exactly away from singular poses and slows near them.
    pub singular_threshold: f64,
    /// Share of the yaw-holding joint-6 speed the firmware applies.
    pub yaw_hold: f64,
    /// Joint-6 speed per joint-1 speed added to it.
    pub yaw_follow_j1: f64,
}

impl FirmwareParams {
    /// A field that is out of range, with what is expected.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        let checks: [(&'static str, f64, bool); 13] = [
            ("loop_period_s", self.loop_period_s, self.loop_period_s > 0.0 && self.loop_period_s <= 0.1),
            ("dead_time_s", self.dead_time_s, self.dead_time_s >= 0.0 && self.dead_time_s <= 1.0),
            ("lag_s", self.lag_s, self.lag_s >= 0.0 && self.lag_s <= 2.0),
            ("gain_xy", self.gain_xy, self.gain_xy >= 0.0 && self.gain_xy <= 2.0),
            ("gain_z_down", self.gain_z_down, self.gain_z_down >= 0.0 && self.gain_z_down <= 2.0),
            ("gain_z_up", self.gain_z_up, self.gain_z_up >= 0.0 && self.gain_z_up <= 2.0),
            ("gain_angular", self.gain_angular, self.gain_angular >= 0.0 && self.gain_angular <= 2.0),
            ("dead_band_linear_m_per_s", self.dead_band_linear_m_per_s, self.dead_band_linear_m_per_s >= 0.0),
            ("dead_band_angular_rad_per_s", self.dead_band_angular_rad_per_s, self.dead_band_angular_rad_per_s >= 0.0),
            ("damping", self.damping, self.damping >= 0.0 && self.damping < 1.0),
            ("singular_threshold", self.singular_threshold, self.singular_threshold >= 0.0 && self.singular_threshold < 1.0),
            ("yaw_hold", self.yaw_hold, self.yaw_hold.is_finite()),
            ("yaw_follow_j1", self.yaw_follow_j1, self.yaw_follow_j1.is_finite()),
        ];
        checks.iter().find(|(_, v, ok)| !(*ok && v.is_finite())).map(|(f, v, _)| (*f, format!("{v} is out of range")))
    }

    /// Per-component gains `[x, y, z, ωx, ωy, ωz]` for a command `cmd` (the z gain depends on
    /// its sign).
    pub fn gains(&self, cmd: &[f64; 6]) -> [f64; 6] {
        let gz = if cmd[2] > 0.0 { self.gain_z_up } else { self.gain_z_down };
        [self.gain_xy, self.gain_xy, gz, self.gain_angular, self.gain_angular, self.gain_angular]
    }

    /// The twist after the dead band and the gain (before delay and lag).
    pub fn condition(&self, cmd: &[f64; 6]) -> [f64; 6] {
        let g = self.gains(cmd);
        let mut out = [0.0; 6];
        for k in 0..6 {
            let db = if k < 3 { self.dead_band_linear_m_per_s } else { self.dead_band_angular_rad_per_s };
            out[k] = g[k] * cmd[k].signum() * (cmd[k].abs() - db).max(0.0);
        }
        out
    }
}

/// The servo: each joint follows the firmware reference after a dead time and a first-order lag,
/// and sticks within a band: the real joint stops a few mrad short of a reference that stops
/// and holds there, and does not move until the reference leaves the band again (static
/// friction of the geared actuator against its position loop; a play operator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoParams {
    /// Dead time per joint, s.
    pub delay_s: [f64; 6],
    /// First-order lag per joint, s.
    pub lag_s: [f64; 6],
    /// Half-width of each joint's stiction band, rad: the joint holds its position until the
    /// lagged reference is further than this from it, then follows it at this distance.
    /// (default: 0, no band)
    #[serde(default)]
    pub play_rad: [f64; 6],
}

impl ServoParams {
    /// A field that is out of range.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if let Some(v) = self.delay_s.iter().find(|v| !(**v >= 0.0 && **v <= 1.0)) {
            return Some(("delay_s", format!("{v} s: expected 0 ≤ delay ≤ 1")));
        }
        if let Some(v) = self.lag_s.iter().find(|v| !(**v >= 0.0 && **v <= 2.0)) {
            return Some(("lag_s", format!("{v} s: expected 0 ≤ lag ≤ 2")));
        }
        if let Some(v) = self.play_rad.iter().find(|v| !(**v >= 0.0 && **v <= MAX_PLAY_RAD)) {
            return Some(("play_rad", format!("{v} rad: expected 0 ≤ play ≤ {MAX_PLAY_RAD}")));
        }
        None
    }
}

/// The five-row matrix of the redundancy rule at `q` (translation and tool-frame tilt rows,
/// joints 1–5), with the tool-frame angular rows of the full Jacobian.
fn rows5(kin: &Kinematics, q: &[f64; 6]) -> (SMatrix<f64, 5, 5>, [[f64; 6]; 3]) {
    let (tool, j) = kin.tool_frame_and_jacobian(q);
    let r = tool.rotation;
    let mut jw = [[0.0; 6]; 3];
    for (a, row) in jw.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|b| r[b][a] * j[3 + b][c]).sum();
        }
    }
    let mut a = SMatrix::<f64, 5, 5>::zeros();
    for c in 0..5 {
        for rr in 0..3 {
            a[(rr, c)] = j[rr][c];
        }
        a[(3, c)] = jw[0][c];
        a[(4, c)] = jw[1][c];
    }
    (a, jw)
}

/// The smallest singular value of the five-row matrix of the redundancy rule at `q`, m.
pub fn min_singular_value(kin: &Kinematics, q: &[f64; 6]) -> f64 {
    rows5(kin, q).0.singular_values().min()
}

/// Joint speeds that realise the filtered twist `twist` (`[v]` base frame, `[ω]` tool frame) at
/// the reference `q`, by the firmware's redundancy rule; scaled to `velocity_limit`.
pub fn joint_speeds(p: &FirmwareParams, kin: &Kinematics, q: &[f64; 6], twist: &[f64; 6], velocity_limit: &[f64; 6]) -> [f64; 6] {
    let (a, jw) = rows5(kin, q);
    let b = SVector::<f64, 5>::new(twist[0], twist[1], twist[2], twist[3], twist[4]);
    let smin = a.singular_values().min();
    let lambda2 = if smin < p.singular_threshold { p.damping * p.damping * (1.0 - (smin / p.singular_threshold).powi(2)) } else { 0.0 };
    let aat = a * a.transpose() + SMatrix::<f64, 5, 5>::identity() * (lambda2 + 1e-10);
    let y = aat.lu().solve(&b).unwrap_or_else(SVector::<f64, 5>::zeros);
    let q15 = a.transpose() * y;
    let yaw15: f64 = (0..5).map(|c| jw[2][c] * q15[c]).sum();
    let q6_hold = if jw[2][5].abs() > 1e-9 { (twist[5] - yaw15) / jw[2][5] } else { 0.0 };
    let mut qd = [q15[0], q15[1], q15[2], q15[3], q15[4], p.yaw_hold * q6_hold + p.yaw_follow_j1 * q15[0]];
    let worst = (0..6).map(|i| qd[i].abs() / velocity_limit[i].max(1e-9)).fold(0.0, f64::max);
    if worst > 1.0 {
        qd.iter_mut().for_each(|v| *v /= worst);
    }
    if qd.iter().any(|v| !v.is_finite()) {
        return [0.0; 6];
    }
    qd
}

/// Command conditioning (step 1): dead band, gain, dead time and first-order lag, stepped
/// once per firmware loop.
#[derive(Clone, Debug)]
pub struct TwistFilter {
    params: FirmwareParams,
    delay: VecDeque<[f64; 6]>,
    delay_frac: f64,
    /// The filtered twist (`[v]` base frame m/s, `[ω]` tool frame rad/s).
    pub filtered: [f64; 6],
}

impl TwistFilter {
    /// A filter at rest.
    pub fn new(params: &FirmwareParams) -> TwistFilter {
        let steps = params.dead_time_s / params.loop_period_s;
        let whole = steps.floor() as usize;
        TwistFilter { params: params.clone(), delay: std::iter::repeat_n([0.0; 6], whole + 1).collect(), delay_frac: steps - whole as f64, filtered: [0.0; 6] }
    }

    /// One loop with command `cmd`; returns the filtered twist.
    pub fn step(&mut self, cmd: &[f64; 6]) -> [f64; 6] {
        let p = &self.params;
        self.delay.push_back(p.condition(cmd));
        // The delay line holds whole+1 past values: interpolate between the two oldest.
        let (old, newer) = (self.delay[0], self.delay[1.min(self.delay.len() - 1)]);
        self.delay.pop_front();
        let f = self.delay_frac;
        let a = if p.lag_s > 0.0 { 1.0 - (-p.loop_period_s / p.lag_s).exp() } else { 1.0 };
        for k in 0..6 {
            let delayed = (1.0 - f) * newer[k] + f * old[k];
            self.filtered[k] += a * (delayed - self.filtered[k]);
        }
        self.filtered
    }
}

/// The firmware's state: the command filter and the joint reference it integrates.
#[derive(Clone, Debug)]
pub struct Firmware {
    /// Parameters.
    pub params: FirmwareParams,
    filter: TwistFilter,
    /// Joint reference, rad.
    pub q_ref: [f64; 6],
    /// Joint reference speed of the last loop, rad/s.
    pub qd_ref: [f64; 6],
}

impl Firmware {
    /// A firmware holding `q0`.
    pub fn new(params: FirmwareParams, q0: [f64; 6]) -> Firmware {
        Firmware { filter: TwistFilter::new(&params), q_ref: q0, qd_ref: [0.0; 6], params }
    }

    /// The filtered twist of the last loop (`[v]` base frame, `[ω]` tool frame).
    pub fn filtered_twist(&self) -> [f64; 6] {
        self.filter.filtered
    }

    /// One firmware loop with command `cmd`: returns the new reference.
    pub fn step(&mut self, kin: &Kinematics, cmd: &[f64; 6], velocity_limit: &[f64; 6]) -> [f64; 6] {
        let twist = self.filter.step(cmd);
        self.qd_ref = if twist.iter().any(|v| v.abs() > 1e-9) { joint_speeds(&self.params, kin, &self.q_ref, &twist, velocity_limit) } else { [0.0; 6] };
        let dt = self.params.loop_period_s;
        for i in 0..6 {
            self.q_ref[i] += self.qd_ref[i] * dt;
        }
        self.q_ref
    }
}

/// Largest stiction band accepted, rad (the real joints: 1–5 mrad).
pub const MAX_PLAY_RAD: f64 = 0.05;

/// The play operator: `held` moves only as far as it must to stay within `band` of `input`.
pub fn play(held: f64, input: f64, band: f64) -> f64 {
    held.clamp(input - band, input + band)
}

/// A per-joint dead time, first-order lag and stiction band on a sampled signal (the servo of
/// [`ServoParams`]), stepped at a fixed `dt_s`.
#[derive(Clone, Debug)]
pub struct ServoFilter {
    delay: Vec<VecDeque<f64>>,
    a: [f64; 6],
    play_rad: [f64; 6],
    /// The lagged reference before the band, rad.
    lagged: [f64; 6],
    /// Output, rad.
    pub out: [f64; 6],
    /// Output speed of the last step, rad/s.
    pub out_speed: [f64; 6],
}

impl ServoFilter {
    /// A filter at rest at `q0`; `extra_lag_s` is subtracted from each joint's lag (the lag
    /// the plant's own servo adds).
    pub fn new(p: &ServoParams, q0: [f64; 6], dt_s: f64, extra_lag_s: f64) -> ServoFilter {
        let delay = (0..6).map(|i| std::iter::repeat_n(q0[i], (p.delay_s[i] / dt_s).round() as usize + 1).collect()).collect();
        let a = std::array::from_fn(|i| {
            let lag = (p.lag_s[i] - extra_lag_s).max(0.0);
            if lag > 0.0 {
                1.0 - (-dt_s / lag).exp()
            } else {
                1.0
            }
        });
        ServoFilter { delay, a, play_rad: p.play_rad, lagged: q0, out: q0, out_speed: [0.0; 6] }
    }

    /// Feeds one sample of the reference; returns the filtered output.
    pub fn step(&mut self, q_ref: &[f64; 6], dt_s: f64) -> [f64; 6] {
        for i in 0..6 {
            self.delay[i].push_back(q_ref[i]);
            let d = self.delay[i].pop_front().unwrap_or(q_ref[i]);
            self.lagged[i] += self.a[i] * (d - self.lagged[i]);
            let next = play(self.out[i], self.lagged[i], self.play_rad[i]);
            self.out_speed[i] = (next - self.out[i]) / dt_s;
            self.out[i] = next;
        }
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_servo_band_stops_short_holds_and_moves_only_when_the_reference_leaves_it() {
        let b = 0.003;
        let p = ServoParams { delay_s: [0.0; 6], lag_s: [0.0; 6], play_rad: [b, 0.0, 0.0, 0.0, 0.0, 0.0] };
        let dt = 0.001;
        let mut f = ServoFilter::new(&p, [0.0; 6], dt, 0.0);
        // A ramp to 0.01 rad, then held (the delay line holds one sample): the banded joint
        // trails by the band, the other tracks exactly.
        let feed = |f: &mut ServoFilter, r: f64| {
            f.step(&[r, r, 0.0, 0.0, 0.0, 0.0], dt);
            f.step(&[r, r, 0.0, 0.0, 0.0, 0.0], dt);
        };
        for i in 1..=1000 {
            feed(&mut f, 0.01 * i as f64 / 1000.0);
        }
        assert!((f.out[0] - (0.01 - b)).abs() < 1e-12 && f.out[1] == 0.01, "{:?}", f.out);
        // The reference backs off by less than the band's width: the joint holds, speed 0.
        feed(&mut f, 0.01 - 1.5 * b);
        assert_eq!((f.out[0], f.out_speed[0]), (0.01 - b, 0.0));
        // Further than the whole width: it follows at the band's distance, the other way.
        f.step(&[0.01 - 3.0 * b; 6], dt);
        f.step(&[0.01 - 3.0 * b; 6], dt);
        assert!((f.out[0] - (0.01 - 2.0 * b)).abs() < 1e-12 && f.out_speed[0] < 0.0, "{:?} {:?}", f.out, f.out_speed);
    }

    #[test]
    fn without_a_band_the_servo_is_the_delayed_first_order_lag() {
        let p = ServoParams { delay_s: [0.002; 6], lag_s: [0.05; 6], play_rad: [0.0; 6] };
        let dt = 0.001;
        let mut f = ServoFilter::new(&p, [0.1; 6], dt, 0.0);
        let a = 1.0 - (-dt / 0.05f64).exp();
        let (mut y, mut line) = (0.1, std::collections::VecDeque::from(vec![0.1; 3]));
        for i in 0..200 {
            let r = 0.1 + (i as f64 * 0.03).sin();
            line.push_back(r);
            y += a * (line.pop_front().unwrap() - y);
            assert_eq!(f.step(&[r; 6], dt)[3], y, "step {i}");
        }
    }
}
