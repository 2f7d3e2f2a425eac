//! Actuator saturation inside the physics step.
//!
//! Each joint servo's damping `d` is integrated implicitly by rapier (for stability at the 1 kHz
//! step), so what a motor delivers over a step, `τ − d q̄̇` (`q̄̇ = Δq / dt`, the mean of the
//! substeps' end velocities on which rapier's implicit damping acts), depends on how the joint
//! moves within the step. When the blade knocks the arm within a step, that damping answers with
//! more than the motor can deliver — a real motor cannot. What it can deliver, `E` ([`Limits`]),
//! is its peak while it drives its joint and more while the load drives it backwards (the
//! gearbox's friction helps it hold). After the trial step the plant therefore makes every joint
//! whose motor torque is beyond its bound a torque source at the bound: the extra torque `c`
//! (held over the step, on the saturated set `S` only) solves
//!
//! `c_S − D_S (P c)_S / dt = ±E_S − τ⁰_S`,
//!
//! where `τ⁰` is the trial step's motor torque and `P` maps a torque held over the step to the
//! change of joint position over it (the plant is linear in the applied torque within one
//! step, so this is exact up to the step's own linearisation). `S` and the bounds are then
//! revisited until they agree with the corrected step ([`bound`]).

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};

/// How the joint velocities and positions at the end of a step respond to a torque held over it.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResponse {
    /// Velocity change per unit torque, rad/s per N·m.
    pub velocity: Matrix6<f64>,
    /// Position change per unit torque, rad per N·m.
    pub position: Matrix6<f64>,
    /// The step, s.
    pub dt_s: f64,
}

impl StepResponse {
    /// The response of `substeps` semi-implicit substeps of `h_s` each, as rapier integrates a
    /// multibody: with `B = h A⁻¹` (`A` the mass matrix augmented with armature and `h D`, as
    /// rapier factors it; `b` is `B`), `Δv_{k+1} = Δv_k + B (c − D Δv_k)` and `Δq_{k+1} = Δq_k +
    /// h Δv_{k+1}`.
    pub fn of_substeps(b: &Matrix6<f64>, damping_nm_s_per_rad: &[f64; 6], substeps: usize, h_s: f64) -> StepResponse {
        let d = Matrix6::from_diagonal(&Vector6::from_column_slice(damping_nm_s_per_rad));
        let decay = Matrix6::identity() - b * d;
        let (mut velocity, mut position) = (Matrix6::zeros(), Matrix6::zeros());
        for _ in 0..substeps {
            velocity = decay * velocity + b;
            position += velocity * h_s;
        }
        StepResponse { velocity, position, dt_s: h_s * substeps as f64 }
    }
}

/// What bounding the motors changed in a step.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounded {
    /// Torque each motor delivered, N·m (within its peak).
    pub motor_nm: [f64; 6],
    /// Change of joint velocities at the step's end, rad/s.
    pub dqd_rad_per_s: [f64; 6],
    /// Change of joint positions, rad.
    pub dq_rad: [f64; 6],
}

/// The bound on each motor's torque: `drive_nm` while it drives its joint (torque and the
/// step's mean velocity of one sign), `hold_nm` while the load drives it backwards or it holds
/// still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Peak torque when driving, N·m.
    pub drive_nm: [f64; 6],
    /// Torque the gearbox resists with when backdriven or still, N·m.
    pub hold_nm: [f64; 6],
}

impl Limits {
    /// Joint `i`'s bound for a motor torque `motor_nm` at mean velocity `mean_rad_per_s`.
    pub fn of(&self, i: usize, motor_nm: f64, mean_rad_per_s: f64) -> f64 {
        if motor_nm * mean_rad_per_s > 0.0 {
            self.drive_nm[i]
        } else {
            self.hold_nm[i]
        }
    }
}

/// Bounds the trial step's motor torques `motor_nm` (`τ − d q̄̇`, at the substeps' mean velocity
/// `mean_rad_per_s`) by `limits`; `None` when none is beyond its bound (or the correction's
/// system is singular, which a plant with positive inertia never gives). The step's `response`
/// is asked for only when a motor is beyond its bound (it costs a factorised solve per joint).
///
/// The saturated set is revisited after every solve, as an active set: a joint the others'
/// correction pushes over its bound joins it, one whose own correction would push it outwards
/// (it is within its bound without it) leaves it, and a joint whose mean velocity the correction
/// reverses takes the bound of its new regime — once, so that a joint held near standstill
/// between the two bounds keeps the larger (holding) one instead of alternating.
pub fn bound(motor_nm: &[f64; 6], mean_rad_per_s: &[f64; 6], limits: &Limits, damping_nm_s_per_rad: &[f64; 6], response: impl FnOnce() -> StepResponse) -> Option<Bounded> {
    // The joints over their bound, each with the torque it is held at.
    let saturated = |m: &[f64; 6], v: &[f64; 6], i: usize| (m[i].abs() > limits.of(i, m[i], v[i]) * (1.0 + 1e-9)).then(|| (i, m[i].signum() * limits.of(i, m[i], v[i])));
    let mut target: Vec<(usize, f64)> = (0..6).filter_map(|i| saturated(motor_nm, mean_rad_per_s, i)).collect();
    if target.is_empty() {
        return None;
    }
    let response = response();
    let mut switched = [false; 6];
    let r = response.position / response.dt_s;
    let mut solution = None;
    // Every pass changes the set or a bound; the cap only guards against a cycle of releases
    // (then the last solve stands).
    for _ in 0..24 {
        let n = target.len();
        let k = DMatrix::from_fn(n, n, |a, b| f64::from(u8::from(a == b)) - damping_nm_s_per_rad[target[a].0] * r[(target[a].0, target[b].0)]);
        let rhs = DVector::from_fn(n, |a, _| target[a].1 - motor_nm[target[a].0]);
        let c_s = k.lu().solve(&rhs)?;
        let mut c = Vector6::zeros();
        for (a, &(i, _)) in target.iter().enumerate() {
            c[i] = c_s[a];
        }
        let dv_mean = r * c;
        let motor: [f64; 6] = std::array::from_fn(|i| motor_nm[i] + c[i] - damping_nm_s_per_rad[i] * dv_mean[i]);
        let mean: [f64; 6] = std::array::from_fn(|i| mean_rad_per_s[i] + dv_mean[i]);
        let mut changed = false;
        let mut next = Vec::with_capacity(6);
        for &(i, t) in &target {
            if c[i] * t > 0.0 {
                changed = true;
                continue;
            }
            let regime = t.signum() * limits.of(i, t, mean[i]);
            if regime != t && !switched[i] {
                switched[i] = true;
                changed = true;
                next.push((i, regime));
            } else {
                next.push((i, t));
            }
        }
        for i in (0..6).filter(|i| !target.iter().any(|t| t.0 == *i)) {
            if let Some(held) = saturated(&motor, &mean, i) {
                changed = true;
                next.push(held);
            }
        }
        let (dv, dq) = (response.velocity * c, response.position * c);
        solution = Some(Bounded { motor_nm: motor, dqd_rad_per_s: std::array::from_fn(|i| dv[i]), dq_rad: std::array::from_fn(|i| dq[i]) });
        if !changed || next.is_empty() {
            break;
        }
        target = next;
    }
    solution
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two uncoupled joints of inertia 0.5 and 0.2 kg·m², one 1 ms substep.
    fn response(coupling: f64, damping: &[f64; 6]) -> StepResponse {
        let h = 0.001;
        let mut m = Matrix6::from_diagonal(&Vector6::new(0.5, 0.2, 1.0, 1.0, 1.0, 1.0));
        m[(0, 1)] = coupling;
        m[(1, 0)] = coupling;
        let a = m + Matrix6::from_diagonal(&Vector6::from_column_slice(damping)) * h;
        StepResponse::of_substeps(&(a.try_inverse().unwrap() * h), damping, 1, h)
    }

    fn flat(peak_nm: f64) -> Limits {
        Limits { drive_nm: [peak_nm; 6], hold_nm: [peak_nm; 6] }
    }

    #[test]
    fn a_driving_motor_that_the_correction_reverses_holds_at_the_larger_bound() {
        // One joint (I = 0.5, d = 10) driving slowly backwards (motor −20 N·m, mean velocity
        // −0.001 rad/s): over its 6.8 N·m driving peak. Bringing it to −6.8 would let the load
        // reverse the joint (mean velocity +0.025), which makes it backdriven, so it ends at the
        // holding bound −16 instead, and stays backdriven there.
        let damping = [10.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = response(0.0, &damping);
        let limits = Limits { drive_nm: [6.8; 6], hold_nm: [16.0; 6] };
        let mean = [-0.001, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = bound(&[-20.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mean, &limits, &damping, || r.clone()).unwrap();
        assert!((b.motor_nm[0] + 16.0).abs() < 1e-9, "{:?}", b.motor_nm);
        let mean_after = mean[0] + b.dq_rad[0] / r.dt_s;
        assert!(mean_after > 0.0, "{mean_after}");
        // Backdriven from the start: the holding bound at once.
        let b = bound(&[-20.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.001, 0.0, 0.0, 0.0, 0.0, 0.0], &limits, &damping, || r.clone()).unwrap();
        assert!((b.motor_nm[0] + 16.0).abs() < 1e-9, "{:?}", b.motor_nm);
    }

    #[test]
    fn within_the_peak_nothing_changes() {
        let r = response(0.0, &[10.0; 6]);
        assert_eq!(bound(&[1.0, -2.0, 0.0, 0.0, 0.0, 0.0], &[0.1; 6], &flat(3.0), &[10.0; 6], || r.clone()), None);
    }

    #[test]
    fn a_motor_over_its_peak_is_brought_to_it_with_the_damping_accounted() {
        // One joint, I = 0.5, d = 10, one implicit step: v⁺ = v + h (τ − d v⁺) / I. The trial
        // motor torque 5 N·m is over the 3 N·m peak; the bounded one is exactly 3, and the
        // velocity change is that of the extra torque through the damped response.
        let damping = [10.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let r = response(0.0, &damping);
        let b = bound(&[5.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.1; 6], &flat(3.0), &damping, || r.clone()).unwrap();
        assert!((b.motor_nm[0] - 3.0).abs() < 1e-12, "{:?}", b.motor_nm);
        let per_nm = 0.001 / (0.5 + 10.0 * 0.001);
        let c = -2.0 / (1.0 - 10.0 * per_nm);
        assert!((b.dqd_rad_per_s[0] - c * per_nm).abs() < 1e-12, "{} vs {}", b.dqd_rad_per_s[0], c * per_nm);
        assert!((b.dq_rad[0] - 0.001 * c * per_nm).abs() < 1e-15);
        assert_eq!(b.motor_nm[1..], [0.0; 5]);
    }

    #[test]
    fn a_joint_the_correction_pushes_over_its_peak_saturates_too() {
        // Coupled joints: bounding joint 1 (its motor −8 → −3 N·m) moves joint 2, whose damping
        // then answers with more than its peak; both end at their peaks.
        let damping = [20.0, 400.0, 0.0, 0.0, 0.0, 0.0];
        let r = response(0.25, &damping);
        let trial = [-8.0, 2.9, 0.0, 0.0, 0.0, 0.0];
        let b = bound(&trial, &[0.0; 6], &flat(3.0), &damping, || r.clone()).unwrap();
        assert!((b.motor_nm[0] + 3.0).abs() < 1e-9 && (b.motor_nm[1] - 3.0).abs() < 1e-9, "{:?}", b.motor_nm);
    }

    #[test]
    fn substeps_integrate_the_response() {
        // No damping: n substeps of h give Δv = n h / I per N·m and Δq = h² n (n + 1) / 2 / I.
        let b = Matrix6::identity() * (0.00025 / 0.5);
        let r = StepResponse::of_substeps(&b, &[0.0; 6], 4, 0.00025);
        assert!((r.velocity[(0, 0)] - 0.001 / 0.5).abs() < 1e-15);
        assert!((r.position[(0, 0)] - 0.00025 * 0.00025 * 10.0 / 0.5).abs() < 1e-15);
    }
}
