//! Fitting the servo: each measured joint position against the firmware's reference delayed
//! by `delay_s` and passed through a first-order lag `lag_s` (per joint, Nelder–Mead), with a
//! constant per-joint offset removed (the servo's small steady-state error, mean over the
//! fitted cuts, reported but not simulated).

use super::data::IdCut;
use crate::sim::firmware::ServoParams;
use crate::sim2real::calibrate::nelder_mead;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

const DT_S: f64 = 0.002;

/// The servo fit and its errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ServoFit {
    /// Fitted delay and lag.
    pub params: ServoParams,
    /// Steady offset measured − reference per joint, rad (fitted cuts).
    pub offset_rad: [f64; 6],
    /// Held-out RMSE per joint of "measured = reference at the same time", rad.
    pub rmse_no_lag_rad: [f64; 6],
    /// Held-out RMSE per joint of the fitted servo, rad.
    pub rmse_rad: [f64; 6],
}

/// `(predicted − measured)` of joint `j` at every joint state after the first 0.5 s.
fn residuals(cut: &IdCut, j: usize, delay: f64, lag: f64) -> Vec<f64> {
    let t0 = cut.ref_t[0];
    let t1 = *cut.ref_t.last().expect("references");
    let n = ((t1 - t0) / DT_S).ceil() as usize + 1;
    let a = if lag > 0.0 { 1.0 - (-DT_S / lag).exp() } else { 1.0 };
    let mut y = cut.ref_q[0][j];
    let mut out_t = Vec::with_capacity(n);
    let mut out_y = Vec::with_capacity(n);
    let mut k = 0;
    for i in 0..n {
        let t = t0 + i as f64 * DT_S;
        let td = t - delay;
        while k + 1 < cut.ref_t.len() && cut.ref_t[k + 1] <= td {
            k += 1;
        }
        let r = if td <= cut.ref_t[0] {
            cut.ref_q[0][j]
        } else if k + 1 >= cut.ref_t.len() {
            cut.ref_q[k][j]
        } else {
            let f = (td - cut.ref_t[k]) / (cut.ref_t[k + 1] - cut.ref_t[k]);
            (1.0 - f) * cut.ref_q[k][j] + f * cut.ref_q[k + 1][j]
        };
        y += a * (r - y);
        out_t.push(t);
        out_y.push(y);
    }
    cut.states
        .iter()
        .filter(|s| s.time_s >= t0 + 0.5 && s.time_s <= t1)
        .map(|s| {
            let x = ((s.time_s - t0) / DT_S).min((n - 1) as f64);
            let i = (x.floor() as usize).min(n.saturating_sub(2));
            let f = x - i as f64;
            (1.0 - f) * out_y[i] + f * out_y[(i + 1).min(n - 1)] - s.position_rad[j]
        })
        .collect()
}

fn stats(cuts: &[&IdCut], j: usize, delay: f64, lag: f64) -> (f64, f64, usize) {
    let r: Vec<Vec<f64>> = cuts.par_iter().map(|c| residuals(c, j, delay, lag)).collect();
    let all: Vec<f64> = r.into_iter().flatten().collect();
    let n = all.len().max(1) as f64;
    let mean = all.iter().sum::<f64>() / n;
    (mean, all.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n, all.len())
}

/// Fits every joint's delay and lag on `train`, scores on `test`.
pub fn fit(train: &[&IdCut], test: &[&IdCut], max_iters: u64) -> Result<ServoFit, super::IdentifyError> {
    let mut delay = [0.0; 6];
    let mut lag = [0.0; 6];
    let mut offset = [0.0; 6];
    let mut rmse = [0.0; 6];
    let mut rmse0 = [0.0; 6];
    for j in 0..6 {
        let f = |x: &[f64]| stats(train, j, x[0].clamp(0.0, 0.5), x[1].clamp(0.0, 1.0)).1;
        let (x, _) = nelder_mead(&f, &[0.02, 0.06], &[0.03, 0.04], max_iters)?;
        delay[j] = x[0].clamp(0.0, 0.5);
        lag[j] = x[1].clamp(0.0, 1.0);
        offset[j] = stats(train, j, delay[j], lag[j]).0;
        let held = |d: f64, l: f64, o: f64| {
            let all: Vec<f64> = test.par_iter().flat_map(|c| residuals(c, j, d, l)).collect();
            (all.iter().map(|e| (e - o).powi(2)).sum::<f64>() / all.len().max(1) as f64).sqrt()
        };
        rmse[j] = held(delay[j], lag[j], offset[j]);
        rmse0[j] = held(0.0, 0.0, 0.0);
    }
    Ok(ServoFit { params: ServoParams { delay_s: delay, lag_s: lag }, offset_rad: offset.map(|v| -v), rmse_no_lag_rad: rmse0, rmse_rad: rmse })
}
