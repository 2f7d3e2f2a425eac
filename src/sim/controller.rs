//! The arm's controller, in one of two forms:
//!
//! * **identified** (the default of the shipped scenarios): the firmware map and servo lag that
//!   `cutbench identify` fitted to the real bags ([`super::firmware`]), tracked by the joint
//!   servos below;
//! * **hand-set** (kept for comparison):
//!
//! a Cartesian velocity controller that behaves like the Kinova driver under joystick
//! teleoperation, measured from the bags (`real_cuts.md` §6): the commanded tool twist is
//! delayed (dead time ≈ 0.08 s), passed through a first-order lag (0.10–0.15 s) and scaled
//! (x, y ≈ 0.77; z tracks worse), then mapped to joint velocities with the damped
//! least-squares inverse of the tool Jacobian, `q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ v`, where `v` is the
//! filtered twist plus a weak correction towards the tool pose obtained by integrating that
//! twist (the firmware holds the pose a zero command asks for), scaled down
//! uniformly to respect the joint velocity limits. Each joint servo integrates its velocity
//! reference and applies `τ = g(q) + K_p (q_ref − q) + K_d (q̇_ref − q̇)`, with the gravity
//! feed-forward from the model, as a position loop over a velocity loop whose speed command is
//! bounded by the joint's rated speed, clamped to the actuator's peak torque. The `−K_d q̇` part is
//! integrated implicitly by the physics engine (joint damping), the rest is applied
//! explicitly, so stiff servos stay stable at a 1 ms step; the plant bounds the sum by what the
//! motor can deliver and reports it (`crate::robot::Arm::motor_torque`).

use super::firmware::{Firmware, FirmwareParams, ServoFilter, ServoParams};
use super::identified::TorqueModel;
use crate::robot::Kinematics;
use std::collections::VecDeque;

/// The identified firmware and servo of the real arm (`cutbench identify`), used instead of the
/// hand-set damped least-squares controller when a scenario names an identified file.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IdentifiedController {
    /// The firmware's twist → joint reference map.
    pub firmware: FirmwareParams,
    /// The servo's reference → joint position lag.
    pub servo: ServoParams,
    /// The free-motion torque model (its friction is part of what the torque sensors read).
    pub torque: TorqueModel,
}

/// Sampled controller behaviour of one episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControllerSample {
    /// Per-axis gain from command to motion `[x, y, z, wx, wy, wz]`.
    pub gain: [f64; 6],
    /// Dead time, s.
    pub dead_time_s: f64,
    /// First-order lag time constant, s.
    pub lag_s: f64,
    /// DLS damping λ (m/s per rad/s scale).
    pub dls_damping: f64,
    /// Servo natural frequency, Hz.
    pub servo_bandwidth_hz: f64,
    /// Servo damping ratio.
    pub servo_damping_ratio: f64,
    /// Gain of the correction towards the integrated tool pose, 1/s.
    pub pose_feedback_per_s: f64,
    /// The identified firmware and servo; when present, `gain`, `dead_time_s`, `lag_s`,
    /// `dls_damping` and `pose_feedback_per_s` are not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identified: Option<IdentifiedController>,
}

impl ControllerSample {
    /// The steady tool velocity a constant command `cmd` produces (base frame, m/s): the
    /// gains, and with the identified firmware its dead band.
    pub fn steady_velocity(&self, cmd: &[f64; 6]) -> [f64; 3] {
        match &self.identified {
            Some(m) => {
                let v = m.firmware.condition(cmd);
                [v[0], v[1], v[2]]
            }
            None => [self.gain[0] * cmd[0], self.gain[1] * cmd[1], self.gain[2] * cmd[2]],
        }
    }
}

/// The identified model's state inside the controller.
#[derive(Debug)]
struct IdentifiedState {
    firmware: Firmware,
    servo: ServoFilter,
    loop_every: usize,
    steps: usize,
    tick_q: [f64; 6],
}

/// The controller state.
#[derive(Debug)]
pub struct Controller {
    /// Parameters.
    pub params: ControllerSample,
    delay: VecDeque<[f64; 6]>,
    filtered: [f64; 6],
    q_ref: [f64; 6],
    kp: [f64; 6],
    kd: [f64; 6],
    velocity_limit: [f64; 6],
    effort_limit: [f64; 6],
    /// Joint velocity reference of the last step, rad/s.
    pub qd_ref: [f64; 6],
    /// Reference tool position, m, and rotation (row-major), integrated from the twist.
    pose_ref: Option<([f64; 3], [[f64; 3]; 3])>,
    identified: Option<IdentifiedState>,
}

/// Rotation matrix of `w·dt` (Rodrigues), row-major.
fn rotation(w: [f64; 3], dt: f64) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt() * dt;
    if th < 1e-12 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let k = [w[0] * dt / th, w[1] * dt / th, w[2] * dt / th];
    let (s, c) = th.sin_cos();
    let v = 1.0 - c;
    [
        [c + k[0] * k[0] * v, k[0] * k[1] * v - k[2] * s, k[0] * k[2] * v + k[1] * s],
        [k[1] * k[0] * v + k[2] * s, c + k[1] * k[1] * v, k[1] * k[2] * v - k[0] * s],
        [k[2] * k[0] * v - k[1] * s, k[2] * k[1] * v + k[0] * s, c + k[2] * k[2] * v],
    ]
}

fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut o = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            o[r][c] = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    o
}

/// Solves the 6×6 system `a x = b` by Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> [f64; 6] {
    for col in 0..6 {
        let piv = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, piv);
        b.swap(col, piv);
        let d = a[col][col];
        if d.abs() < 1e-15 {
            continue;
        }
        for r in col + 1..6 {
            let f = a[r][col] / d;
            for c in col..6 {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for r in (0..6).rev() {
        let s: f64 = (r + 1..6).map(|c| a[r][c] * x[c]).sum();
        x[r] = if a[r][r].abs() < 1e-15 { 0.0 } else { (b[r] - s) / a[r][r] };
    }
    x
}

/// Damped least-squares joint velocities for tool twist `v`.
pub fn dls(j: &[[f64; 6]; 6], v: &[f64; 6], lambda: f64) -> [f64; 6] {
    let mut jjt = [[0.0; 6]; 6];
    for r in 0..6 {
        for c in 0..6 {
            jjt[r][c] = (0..6).map(|k| j[r][k] * j[c][k]).sum::<f64>() + if r == c { lambda * lambda } else { 0.0 };
        }
    }
    let y = solve6(jjt, *v);
    let mut qd = [0.0; 6];
    for (k, o) in qd.iter_mut().enumerate() {
        *o = (0..6).map(|r| j[r][k] * y[r]).sum();
    }
    qd
}

impl Controller {
    /// A controller holding `q0`, with servo gains sized from the joint inertia `inertia`, its
    /// speed commands within `velocity_limit` and its torque commands within `effort_limit`.
    pub fn new(params: ControllerSample, q0: [f64; 6], inertia: [f64; 6], velocity_limit: [f64; 6], effort_limit: [f64; 6], dt_s: f64) -> Controller {
        let wn = 2.0 * std::f64::consts::PI * params.servo_bandwidth_hz;
        let kp = inertia.map(|i| i * wn * wn);
        let kd = inertia.map(|i| 2.0 * params.servo_damping_ratio * wn * i);
        let delay_steps = (params.dead_time_s / dt_s).round() as usize;
        // The PD servo itself lags a ramp by 2ζ/ωn; the identified lag is what is left.
        let pd_lag_s = 2.0 * params.servo_damping_ratio / wn;
        let identified = params.identified.as_ref().map(|m| IdentifiedState {
            firmware: Firmware::new(m.firmware.clone(), q0),
            servo: ServoFilter::new(&m.servo, q0, dt_s, pd_lag_s),
            loop_every: ((m.firmware.loop_period_s / dt_s).round() as usize).max(1),
            steps: 0,
            tick_q: q0,
        });
        Controller {
            params,
            delay: std::iter::repeat_n([0.0; 6], delay_steps).collect(),
            filtered: [0.0; 6],
            q_ref: q0,
            kp,
            kd,
            velocity_limit,
            effort_limit,
            qd_ref: [0.0; 6],
            pose_ref: None,
            identified,
        }
    }

    /// The firmware's joint reference (the real `joint_command`) when the identified model is
    /// used.
    pub fn firmware_reference(&self) -> Option<[f64; 6]> {
        self.identified.as_ref().map(|s| s.firmware.q_ref)
    }

    /// The identified model's reference for this physics step: the firmware runs every
    /// `loop_every` steps, its reference is ramped in between, then delayed and lagged by the
    /// servo model. Returns the servo target and its speed.
    fn identified_target(&mut self, kin: &Kinematics, cmd: [f64; 6], dt_s: f64) -> Option<([f64; 6], [f64; 6])> {
        let vl = self.velocity_limit;
        let s = self.identified.as_mut()?;
        if s.steps % s.loop_every == 0 {
            s.tick_q = s.firmware.q_ref;
            s.firmware.step(kin, &cmd, &vl);
        }
        let k = (s.steps % s.loop_every + 1) as f64 * dt_s;
        s.steps += 1;
        let ramp: [f64; 6] = std::array::from_fn(|i| s.tick_q[i] + s.firmware.qd_ref[i] * k);
        let target = s.servo.step(&ramp, dt_s);
        Some((target, s.servo.out_speed))
    }

    /// The servo damping `K_d` per joint (to be integrated implicitly by the plant).
    pub fn damping(&self) -> [f64; 6] {
        self.kd
    }

    /// One control step. Returns `(explicit, total)`: the torque to apply explicitly (the
    /// plant adds `−K_d q̇` implicitly) and the total actuator torque `τ` (what the joint
    /// torque sensor measures), for command `cmd` given the measured `q`, `qd`.
    pub fn step(&mut self, kin: &Kinematics, gravity_model: [f64; 6], cmd: [f64; 6], q: [f64; 6], qd: [f64; 6], dt_s: f64) -> ([f64; 6], [f64; 6]) {
        if let Some((target, speed)) = self.identified_target(kin, cmd, dt_s) {
            self.q_ref = target;
            self.qd_ref = speed;
            return self.servo(gravity_model, q, qd);
        }
        self.delay.push_back(cmd);
        let delayed = self.delay.pop_front().unwrap_or(cmd);
        let a = if self.params.lag_s > 0.0 { 1.0 - (-dt_s / self.params.lag_s).exp() } else { 1.0 };
        for k in 0..6 {
            self.filtered[k] += a * (self.params.gain[k] * delayed[k] - self.filtered[k]);
        }
        let tool = kin.tool(&q);
        let (mut p_ref, mut r_ref) = self.pose_ref.unwrap_or((tool.position, tool.rotation));
        for k in 0..3 {
            p_ref[k] += self.filtered[k] * dt_s;
        }
        r_ref = matmul(&rotation([self.filtered[3], self.filtered[4], self.filtered[5]], dt_s), &r_ref);
        self.pose_ref = Some((p_ref, r_ref));
        // Orientation error ½ Σ_i r_i × r_ref,i over the frame's axes (columns).
        let mut e_rot = [0.0; 3];
        for c in 0..3 {
            let a = [tool.rotation[0][c], tool.rotation[1][c], tool.rotation[2][c]];
            let b = [r_ref[0][c], r_ref[1][c], r_ref[2][c]];
            e_rot[0] += 0.5 * (a[1] * b[2] - a[2] * b[1]);
            e_rot[1] += 0.5 * (a[2] * b[0] - a[0] * b[2]);
            e_rot[2] += 0.5 * (a[0] * b[1] - a[1] * b[0]);
        }
        let kf = self.params.pose_feedback_per_s;
        let mut v = self.filtered;
        for k in 0..3 {
            v[k] += kf * (p_ref[k] - tool.position[k]);
            v[3 + k] += kf * e_rot[k];
        }
        let j = kin.tool_jacobian(&q);
        let mut qd_ref = dls(&j, &v, self.params.dls_damping);
        let worst = (0..6).map(|i| qd_ref[i].abs() / self.velocity_limit[i]).fold(0.0, f64::max);
        if worst > 1.0 {
            qd_ref.iter_mut().for_each(|v| *v /= worst);
        }
        for i in 0..6 {
            self.q_ref[i] += qd_ref[i] * dt_s;
        }
        self.qd_ref = qd_ref;
        self.servo(gravity_model, q, qd)
    }

    /// The joint servos on `q_ref`, `qd_ref`: `(explicit, total)` torques as in [`Controller::step`].
    ///
    /// Each servo is a cascade, as in the actuator: the position loop asks the velocity loop for
    /// `q̇_ref + (K_p / K_d)(q_ref − q)`, within the joint's rated speed (the URDF velocity
    /// limit, the datasheet's maximum), and the velocity loop applies `K_d` times the speed
    /// error. Unsaturated this is the PD `K_p (q_ref − q) + K_d (q̇_ref − q̇)`; a joint knocked
    /// off its reference is brought back at most at the rated speed, not at `K_p / K_d` times
    /// the error.
    fn servo(&self, gravity_model: [f64; 6], q: [f64; 6], qd: [f64; 6]) -> ([f64; 6], [f64; 6]) {
        let mut total = [0.0; 6];
        let mut explicit = [0.0; 6];
        for i in 0..6 {
            let error = self.q_ref[i] - q[i];
            // Without damping there is no velocity loop: the plain PD.
            let (speed_cmd, position_term) =
                if self.kd[i] > 0.0 { ((self.qd_ref[i] + self.kp[i] / self.kd[i] * error).clamp(-self.velocity_limit[i], self.velocity_limit[i]), 0.0) } else { (self.qd_ref[i], self.kp[i] * error) };
            // The command is bounded by the motor's peak in either direction; what a backdriven
            // gearbox resists with beyond it is passive, and the plant adds it through the
            // implicit damping, within its own bound ([`crate::robot::Arm::step`]).
            total[i] = (gravity_model[i] + position_term + self.kd[i] * (speed_cmd - qd[i])).clamp(-self.effort_limit[i], self.effort_limit[i]);
            explicit[i] = total[i] + self.kd[i] * qd[i];
        }
        (explicit, total)
    }
}

#[cfg(test)]
mod tests {
    use super::{matmul, rotation, Controller, ControllerSample};

    #[test]
    fn the_servo_cascade_is_the_pd_until_its_speed_command_saturates() {
        let params =
            ControllerSample { gain: [1.0; 6], dead_time_s: 0.0, lag_s: 0.1, dls_damping: 0.02, servo_bandwidth_hz: 10.0, servo_damping_ratio: 1.0, pose_feedback_per_s: 0.0, identified: None };
        let mut c = Controller::new(params, [0.0; 6], [0.5; 6], [0.8; 6], [1000.0; 6], 0.001);
        let (kp, kd) = (c.kp[0], c.kd[0]);
        c.qd_ref = [0.1; 6];
        // Errors of 1 mrad: speed command 0.1 + 31.4 × 0.001 ≈ 0.13 rad/s, within 0.8: the PD.
        let q = [-0.001; 6];
        let qd = [0.05; 6];
        let (explicit, total) = c.servo([0.3; 6], q, qd);
        let pd = 0.3 + kp * 0.001 + kd * (0.1 - 0.05);
        assert!((total[0] - pd).abs() < 1e-9 && (explicit[0] - (pd + kd * 0.05)).abs() < 1e-9, "{total:?} vs {pd}");
        // Errors of 0.1 rad: the command saturates at 0.8 rad/s, whatever the error beyond.
        let (_, far) = c.servo([0.3; 6], [-0.1; 6], qd);
        let (_, farther) = c.servo([0.3; 6], [-1.0; 6], qd);
        let sat = 0.3 + kd * (0.8 - 0.05);
        assert!((far[0] - sat).abs() < 1e-9 && (farther[0] - sat).abs() < 1e-9, "{} {} vs {sat}", far[0], farther[0]);
        // And the other way.
        let (_, back) = c.servo([0.3; 6], [1.0; 6], qd);
        assert!((back[0] - (0.3 + kd * (-0.8 - 0.05))).abs() < 1e-9, "{}", back[0]);
    }

    fn close(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> bool {
        a.iter().flatten().zip(b.iter().flatten()).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn rotation_is_rodrigues_and_composes() {
        let quarter_z = rotation([0.0, 0.0, std::f64::consts::FRAC_PI_2], 1.0);
        assert!(close(&quarter_z, &[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), "{quarter_z:?}");
        let quarter_x = rotation([std::f64::consts::PI, 0.0, 0.0], 0.5);
        assert!(close(&quarter_x, &[[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]), "{quarter_x:?}");
        // A generic axis: orthonormal, and two steps are one step of twice the time.
        let w = [0.3, -0.5, 0.8];
        let r = rotation(w, 0.2);
        let rt = [[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]];
        assert!(close(&matmul(&r, &rt), &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]));
        assert!(close(&matmul(&r, &r), &rotation(w, 0.4)));
        // The axis itself does not move.
        let axis: Vec<f64> = (0..3).map(|i| (0..3).map(|k| r[i][k] * w[k]).sum()).collect();
        assert!(axis.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-12), "{axis:?}");
        assert_eq!(rotation([0.0; 3], 1.0), [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
