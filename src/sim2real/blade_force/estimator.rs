//! The blade force of one cut from its joint torques.
//!
//! In quasi-static contact the actuators balance gravity, the arm's own motion and friction
//! (the free-motion torque model of `cutbench identify`) plus the force the wood exerts on the
//! blade. A force `F` that the blade exerts **on the wood** (what the fixture's F/T sensor
//! reads) at the blade centre `p` shows in joint `j` (axis `a_j` through `o_j`) as
//! `τ_j − τ_model,j = (a_j × (p − o_j)) · F`, i.e. `τ_res = J_vᵀ F`. Six residuals, three
//! unknowns: `F` is their weighted least-squares solution, each joint weighted by the inverse
//! of its free-motion residual scale.
//!
//! The model's offsets are not exact for one cut (the sensors' bias changes from cut to cut by
//! the identified spread), so each cut's own median residual over its free-motion rows (more
//! than [`FREE_MARGIN_S`] from any flagged row) is removed first.

use crate::dataset::Cut;
use crate::robot::dynamics::{Dynamics, GRAVITY_M_PER_S2};
use crate::robot::Kinematics;
use crate::sim::identified::TorqueModel;
use nalgebra::{Matrix3, Vector3};

/// Rows this close (s) to a flagged row are not free motion.
pub const FREE_MARGIN_S: f64 = 1.0;
/// Fewer free rows than this: the cut's offset is the median over all its rows.
const MIN_FREE_ROWS: usize = 10;
/// Smallest residual scale a joint is given, N·m (a floor against a zero weight).
const MIN_SIGMA_NM: f64 = 0.01;

/// The torque model, the arm's geometry and the per-joint weights.
#[derive(Debug)]
pub struct BladeForceEstimator {
    dynamics: Dynamics,
    kinematics: Kinematics,
    torque: TorqueModel,
}

/// The residuals of one cut: measured − model torque, the cut's own offset removed.
#[derive(Clone, Debug, PartialEq)]
pub struct CutResiduals {
    /// Residual per row, N·m.
    pub residual_nm: Vec<[f64; 6]>,
    /// Whether a row is free motion (far from any flagged row).
    pub free: Vec<bool>,
    /// The offset removed (median residual over the free rows), N·m.
    pub offset_nm: [f64; 6],
}

/// Which rows of `cut` are free motion: more than [`FREE_MARGIN_S`] from every flagged row.
pub fn free_rows(cut: &Cut) -> Vec<bool> {
    let flagged: Vec<f64> = cut.time_s.iter().zip(&cut.cutting).filter(|(_, f)| **f).map(|(t, _)| *t).collect();
    cut.time_s.iter().map(|t| flagged.iter().all(|tf| (t - tf).abs() > FREE_MARGIN_S)).collect()
}

/// The median, 0 for no value (an offset nobody measured is none).
fn median(v: Vec<f64>) -> f64 {
    let m = crate::eval::metrics::median(v);
    if m.is_nan() {
        0.0
    } else {
        m
    }
}

/// Joint speeds and accelerations by central differences of the positions (what the torque
/// model was fitted with); one-sided at the ends.
fn derivatives(cut: &Cut, i: usize) -> ([f64; 6], [f64; 6]) {
    let n = cut.len();
    if n < 3 {
        return ([0.0; 6], [0.0; 6]);
    }
    let i = i.clamp(1, n - 2);
    let (t, q) = (&cut.time_s, &cut.position_rad);
    let (dt0, dt1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
    if !(dt0 > 0.0 && dt1 > 0.0) {
        return ([0.0; 6], [0.0; 6]);
    }
    let qd = std::array::from_fn(|j| (q[i + 1][j] - q[i - 1][j]) / (dt0 + dt1));
    let qdd = std::array::from_fn(|j| 2.0 * ((q[i + 1][j] - q[i][j]) / dt1 - (q[i][j] - q[i - 1][j]) / dt0) / (dt0 + dt1));
    (qd, qdd)
}

impl BladeForceEstimator {
    /// An estimator for an arm whose rigid-body model (`dynamics`, with the identified payload)
    /// and blade frame (`kinematics`) are given, with the identified free-motion `torque` model.
    pub fn new(dynamics: Dynamics, kinematics: Kinematics, torque: TorqueModel) -> BladeForceEstimator {
        BladeForceEstimator { dynamics, kinematics, torque }
    }

    /// The free-motion model torque at one state, N·m.
    pub fn model_torque_nm(&self, q: &[f64; 6], qd: &[f64; 6], qdd: &[f64; 6]) -> [f64; 6] {
        let tau = self.dynamics.inverse_dynamics(q, qd, qdd, GRAVITY_M_PER_S2);
        let f = self.torque.friction_nm(qd);
        std::array::from_fn(|j| tau[j] + self.torque.offset_nm[j] + f[j])
    }

    /// Measured − model torque of every row, the cut's own offset removed.
    pub fn residuals(&self, cut: &Cut) -> CutResiduals {
        let free = free_rows(cut);
        let mut residual_nm: Vec<[f64; 6]> = (0..cut.len())
            .map(|i| {
                let (qd, qdd) = derivatives(cut, i);
                let m = self.model_torque_nm(&cut.position_rad[i], &qd, &qdd);
                std::array::from_fn(|j| cut.torque_nm[i][j] - m[j])
            })
            .collect();
        let use_free = free.iter().filter(|f| **f).count() >= MIN_FREE_ROWS;
        let offset_nm = std::array::from_fn(|j| median(residual_nm.iter().zip(&free).filter(|(_, f)| !use_free || **f).map(|(r, _)| r[j]).collect()));
        for r in &mut residual_nm {
            for j in 0..6 {
                r[j] -= offset_nm[j];
            }
        }
        CutResiduals { residual_nm, free, offset_nm }
    }

    /// Causal residuals (row `i` uses rows `0..=i` only): joint speeds from the measured
    /// velocity column, accelerations by a backward difference, and the offset at row `i` the
    /// median residual over rows `0..=min(i, offset_rows − 1)` (the approach, before contact).
    pub fn causal_residuals(&self, cut: &Cut, offset_rows: usize) -> Vec<[f64; 6]> {
        let raw: Vec<[f64; 6]> = (0..cut.len())
            .map(|i| {
                let qd = cut.velocity_rad_per_s[i];
                let qdd: [f64; 6] = if i > 0 && cut.time_s[i] > cut.time_s[i - 1] {
                    let dt = cut.time_s[i] - cut.time_s[i - 1];
                    std::array::from_fn(|j| (qd[j] - cut.velocity_rad_per_s[i - 1][j]) / dt)
                } else {
                    [0.0; 6]
                };
                let m = self.model_torque_nm(&cut.position_rad[i], &qd, &qdd);
                std::array::from_fn(|j| cut.torque_nm[i][j] - m[j])
            })
            .collect();
        let k = offset_rows.max(1);
        let mut out = Vec::with_capacity(raw.len());
        let mut offset = [0.0; 6];
        for (i, r) in raw.iter().enumerate() {
            if i < k {
                offset = std::array::from_fn(|j| median(raw[..=i].iter().map(|x| x[j]).collect()));
            }
            out.push(std::array::from_fn(|j| r[j] - offset[j]));
        }
        out
    }

    /// `J_v` at the blade centre: column `j` is `a_j × (p − o_j)` (base frame).
    pub fn blade_jacobian(&self, q: &[f64; 6]) -> [[f64; 3]; 6] {
        let p = Vector3::from(self.kinematics.blade(q).position);
        let frames = self.dynamics.frames(q);
        std::array::from_fn(|j| {
            let (_, o, a) = &frames[j];
            let c = a.cross(&(p - o));
            [c.x, c.y, c.z]
        })
    }

    /// The force on the wood (base frame, N) that best explains the residual `r` at `q`,
    /// each joint weighted by `1 / sigma_nm`.
    pub fn force_from_residual(&self, q: &[f64; 6], r: &[f64; 6], sigma_nm: &[f64; 6]) -> [f64; 3] {
        let cols = self.blade_jacobian(q);
        let mut a = Matrix3::<f64>::zeros();
        let mut b = Vector3::<f64>::zeros();
        for j in 0..6 {
            let w = 1.0 / sigma_nm[j].max(MIN_SIGMA_NM).powi(2);
            let c = Vector3::from(cols[j]);
            a += w * c * c.transpose();
            b += w * r[j] * c;
        }
        a.lu().solve(&b).map(|x| [x.x, x.y, x.z]).unwrap_or([f64::NAN; 3])
    }

    /// The force on the wood per row of `cut` (N, base frame).
    pub fn estimate(&self, cut: &Cut, sigma_nm: &[f64; 6]) -> Vec<[f64; 3]> {
        let res = self.residuals(cut);
        cut.position_rad.iter().zip(&res.residual_nm).map(|(q, r)| self.force_from_residual(q, r, sigma_nm)).collect()
    }
}

/// The per-joint residual scale over the free rows of `cuts` (RMS, N·m): the weights of the
/// least-squares force.
pub fn residual_sigma(residuals: &[CutResiduals]) -> [f64; 6] {
    let mut s = [0.0; 6];
    let mut n = 0usize;
    for c in residuals {
        for (r, f) in c.residual_nm.iter().zip(&c.free) {
            if *f {
                for j in 0..6 {
                    s[j] += r[j] * r[j];
                }
                n += 1;
            }
        }
    }
    s.map(|v| if n > 0 { (v / n as f64).sqrt().max(MIN_SIGMA_NM) } else { 1.0 })
}

/// |v|.
pub fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
