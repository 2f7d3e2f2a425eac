//! Fitting the free-motion torque model, the classic dynamic-parameter identification:
//! measured torque = rigid-body dynamics of the URDF (recursive Newton–Euler,
//! [`crate::robot::Dynamics`]) with the payload's mass and first moment as unknowns (the torque
//! is linear in them), plus a per-joint offset and per-joint viscous and Coulomb friction, by
//! least squares over free-motion rows (outside the cut phase).
//!
//! The payload is weakly identified: the arm works in a small region of its workspace, where
//! the payload's gravity torque changes little and looks like an offset. So its parameters get
//! a Gaussian prior around the URDF's values (the facts sheet's static estimate, 0.1 kg and
//! 0.02 kg·m standard deviations), and every 10 rows of a cut count as one observation (the
//! residuals are correlated over about a second), so that the data move the payload only where
//! they inform it.
//! Friction coefficients are kept non-negative (a negative one is fixed at 0 and the rest
//! refitted).

use super::data::IdCut;
use crate::robot::dynamics::{Dynamics, GRAVITY_M_PER_S2};
use crate::sim::identified::TorqueModel;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Coulomb smoothing speed, rad/s.
pub const COULOMB_SPEED_RAD_PER_S: f64 = 0.01;
/// Assumed torque noise per row for the prior's weight, N·m.
const SIGMA_TORQUE_NM: f64 = 0.25;
/// Rows of a cut that count as one independent observation (the real residuals stay correlated
/// over about a second, 10 rows).
const CORRELATED_ROWS: f64 = 10.0;
/// Prior standard deviations of the payload `[m, m c_x, m c_y, m c_z]`.
const PRIOR_SD: [f64; 4] = [0.1, 0.02, 0.02, 0.02];

/// One free-motion row.
struct Row {
    cut: usize,
    known: [f64; 6],
    y: [[f64; 4]; 6],
    qd: [f64; 6],
    tau: [f64; 6],
}

fn rows(cuts: &[&IdCut], dyn_: &Dynamics, payload: usize) -> Vec<Row> {
    let theta0 = first_moment(dyn_, payload);
    let mut out = Vec::new();
    for (ci, cut) in cuts.iter().enumerate() {
        let s = &cut.states;
        for i in 1..s.len().saturating_sub(1) {
            if !cut.free(s[i].time_s) {
                continue;
            }
            let (dt0, dt1) = (s[i].time_s - s[i - 1].time_s, s[i + 1].time_s - s[i].time_s);
            if !(dt0 > 0.0 && dt1 > 0.0 && dt0 < 0.2 && dt1 < 0.2) {
                continue;
            }
            let q = s[i].position_rad;
            let qd: [f64; 6] = std::array::from_fn(|j| (s[i + 1].position_rad[j] - s[i - 1].position_rad[j]) / (dt0 + dt1));
            let qdd: [f64; 6] = std::array::from_fn(|j| 2.0 * ((s[i + 1].position_rad[j] - q[j]) / dt1 - (q[j] - s[i - 1].position_rad[j]) / dt0) / (dt0 + dt1));
            let fr = dyn_.frames(&q);
            let y = dyn_.gravity_regressor(&fr, payload, GRAVITY_M_PER_S2);
            let full = dyn_.inverse_dynamics(&q, &qd, &qdd, GRAVITY_M_PER_S2);
            let known = std::array::from_fn(|j| full[j] - (0..4).map(|k| y[j][k] * theta0[k]).sum::<f64>());
            out.push(Row { cut: ci, known, y, qd, tau: s[i].effort_nm });
        }
    }
    out
}

fn first_moment(d: &Dynamics, b: usize) -> [f64; 4] {
    let body = &d.bodies[b];
    [body.mass_kg, body.mass_kg * body.com_m.x, body.mass_kg * body.com_m.y, body.mass_kg * body.com_m.z]
}

/// Unknowns: payload (4), offsets (6), viscous (6), Coulomb (6).
const N: usize = 22;

fn features(r: &Row, j: usize) -> [f64; N] {
    let mut x = [0.0; N];
    x[..4].copy_from_slice(&r.y[j]);
    x[4 + j] = 1.0;
    x[10 + j] = r.qd[j];
    x[16 + j] = (r.qd[j] / COULOMB_SPEED_RAD_PER_S).tanh();
    x
}

fn predict(x: &[f64; N], r: &Row) -> [f64; 6] {
    std::array::from_fn(|j| r.known[j] + features(r, j).iter().zip(x).map(|(a, b)| a * b).sum::<f64>())
}

fn solve(rows: &[Row], n_cuts: usize, theta0: &[f64; 4], fixed_zero: &[bool; N]) -> [f64; N] {
    let mut per_cut = vec![0usize; n_cuts];
    for r in rows {
        per_cut[r.cut] += 1;
    }
    let mut a = DMatrix::<f64>::zeros(N, N);
    let mut b = DVector::<f64>::zeros(N);
    for r in rows {
        let w = 1.0 / (SIGMA_TORQUE_NM * SIGMA_TORQUE_NM * (per_cut[r.cut] as f64).min(CORRELATED_ROWS));
        for j in 0..6 {
            let x = features(r, j);
            let y = r.tau[j] - r.known[j];
            for p in 0..N {
                if x[p] == 0.0 {
                    continue;
                }
                b[p] += w * x[p] * y;
                for q in 0..N {
                    a[(p, q)] += w * x[p] * x[q];
                }
            }
        }
    }
    for k in 0..4 {
        let w = 1.0 / (PRIOR_SD[k] * PRIOR_SD[k]);
        a[(k, k)] += w;
        b[k] += w * theta0[k];
    }
    for p in 0..N {
        a[(p, p)] += 1e-9;
        if fixed_zero[p] {
            for q in 0..N {
                a[(p, q)] = 0.0;
                a[(q, p)] = 0.0;
            }
            a[(p, p)] = 1.0;
            b[p] = 0.0;
        }
    }
    let x = a.lu().solve(&b).unwrap_or_else(|| DVector::zeros(N));
    std::array::from_fn(|i| x[i])
}

/// The torque fit and its held-out errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorqueFit {
    /// The model.
    pub model: TorqueModel,
    /// Prior (URDF) payload mass, kg, and centre of mass, m.
    pub prior_payload: (f64, [f64; 3]),
    /// Free-motion rows fitted and held out.
    pub rows: (usize, usize),
    /// Held-out RMSE per joint, N·m, of the hand-set model: URDF dynamics + the scenario's
    /// torque-bias centres.
    pub rmse_before_nm: [f64; 6],
    /// Held-out RMSE per joint of the identified model.
    pub rmse_after_nm: [f64; 6],
    /// Held-out RMSE per joint once each cut's own mean residual is removed (what a per-cut
    /// sensor bias of the fitted spread leaves), N·m.
    pub rmse_after_per_cut_offset_nm: [f64; 6],
}

fn rmse(rows: &[Row], n_cuts: usize, pred: impl Fn(&Row) -> [f64; 6], per_cut: bool) -> [f64; 6] {
    let mut mean = vec![[0.0; 6]; n_cuts];
    let mut cnt = vec![0usize; n_cuts];
    if per_cut {
        for r in rows {
            let p = pred(r);
            for j in 0..6 {
                mean[r.cut][j] += r.tau[j] - p[j];
            }
            cnt[r.cut] += 1;
        }
        for (m, c) in mean.iter_mut().zip(&cnt) {
            m.iter_mut().for_each(|v| *v /= (*c).max(1) as f64);
        }
    }
    let mut s = [0.0; 6];
    for r in rows {
        let p = pred(r);
        for j in 0..6 {
            s[j] += (r.tau[j] - p[j] - mean[r.cut][j]).powi(2);
        }
    }
    s.map(|v| (v / rows.len().max(1) as f64).sqrt())
}

/// Fits on `train`, scores on `test`. `payload_link` names the payload body; `bias_before` is
/// the hand-set sensor bias (the "before" model's offsets).
pub fn fit(train: &[&IdCut], test: &[&IdCut], dyn_: &Dynamics, payload_link: &str, bias_before: [f64; 6]) -> Result<TorqueFit, super::IdentifyError> {
    let payload = dyn_.bodies.iter().position(|b| b.name == payload_link).ok_or_else(|| super::IdentifyError::Fit(format!("the robot has no body `{payload_link}` to carry the payload")))?;
    let theta0 = first_moment(dyn_, payload);
    let tr = rows(train, dyn_, payload);
    let te = rows(test, dyn_, payload);
    if tr.is_empty() || te.is_empty() {
        return Err(super::IdentifyError::Fit("no free-motion joint states to fit the torque model".into()));
    }
    let mut fixed = [false; N];
    let mut x = solve(&tr, train.len(), &theta0, &fixed);
    loop {
        let neg: Vec<usize> = (10..N).filter(|&p| !fixed[p] && x[p] < 0.0).collect();
        if neg.is_empty() {
            break;
        }
        for p in neg {
            fixed[p] = true;
        }
        x = solve(&tr, train.len(), &theta0, &fixed);
    }
    // Cut-to-cut spread of the offset: std over fitted cuts of each cut's mean residual.
    let mut mean = vec![[0.0; 6]; train.len()];
    let mut cnt = vec![0usize; train.len()];
    for r in &tr {
        let p = predict(&x, r);
        for j in 0..6 {
            mean[r.cut][j] += r.tau[j] - p[j];
        }
        cnt[r.cut] += 1;
    }
    let used: Vec<[f64; 6]> = mean.iter().zip(&cnt).filter(|(_, c)| **c > 0).map(|(m, c)| m.map(|v| v / *c as f64)).collect();
    let spread = std::array::from_fn(|j| {
        let mu = used.iter().map(|m| m[j]).sum::<f64>() / used.len().max(1) as f64;
        (used.iter().map(|m| (m[j] - mu).powi(2)).sum::<f64>() / used.len().max(1) as f64).sqrt()
    });
    let m = x[0];
    let com = if m > 1e-6 { [x[1] / m, x[2] / m, x[3] / m] } else { [0.0; 3] };
    let model = TorqueModel {
        payload_link: payload_link.to_string(),
        payload_mass_kg: m,
        payload_com_m: com,
        offset_nm: std::array::from_fn(|j| x[4 + j]),
        offset_spread_nm: spread,
        viscous_nm_s_per_rad: std::array::from_fn(|j| x[10 + j]),
        coulomb_nm: std::array::from_fn(|j| x[16 + j]),
        coulomb_speed_rad_per_s: COULOMB_SPEED_RAD_PER_S,
    };
    let before = |r: &Row| -> [f64; 6] { std::array::from_fn(|j| r.known[j] + (0..4).map(|k| r.y[j][k] * theta0[k]).sum::<f64>() + bias_before[j]) };
    let after = |r: &Row| predict(&x, r);
    let b0 = &dyn_.bodies[payload];
    Ok(TorqueFit {
        prior_payload: (b0.mass_kg, [b0.com_m.x, b0.com_m.y, b0.com_m.z]),
        rows: (tr.len(), te.len()),
        rmse_before_nm: rmse(&te, test.len(), before, false),
        rmse_after_nm: rmse(&te, test.len(), after, false),
        rmse_after_per_cut_offset_nm: rmse(&te, test.len(), after, true),
        model,
    })
}

/// The identified torque at one measured state (for figures).
pub fn predict_state(model: &TorqueModel, dyn_: &Dynamics, q: &[f64; 6], qd: &[f64; 6], qdd: &[f64; 6]) -> [f64; 6] {
    let tau = dyn_.inverse_dynamics(q, qd, qdd, GRAVITY_M_PER_S2);
    let f = model.friction_nm(qd);
    std::array::from_fn(|j| tau[j] + model.offset_nm[j] + f[j])
}
