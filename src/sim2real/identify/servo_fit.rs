//! Fitting the servo: each measured joint position against the firmware's reference delayed
//! by `delay_s`, passed through a first-order lag `lag_s` and a stiction band `play_rad` (per
//! joint, Nelder–Mead), with a constant per-joint offset removed (the servo's small
//! steady-state error, mean over the fitted cuts, reported but not simulated).
//!
//! The band is what makes the real joints stand still: a real joint stops 2–5 mrad short of a
//! reference that stops, holds that error for seconds, and stays put while a slow reference
//! moves within it (a quarter to half of the 0.1 s steps whose reference moves at
//! 0.01–0.02 rad/s show no measured motion). [`ServoFit::still`] scores exactly that on the
//! held-out cuts.

use super::data::IdCut;
use crate::sim::firmware::{play, ServoParams, MAX_PLAY_RAD};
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
    /// Held-out RMSE per joint of the servo fitted without a band (delay and lag only), rad.
    #[serde(default)]
    pub rmse_without_play_rad: [f64; 6],
    /// How often a joint stands still while its reference moves, held out.
    #[serde(default)]
    pub still: StillShare,
}

/// A joint "stands still" over a 0.1 s step of its states when it moves less than
/// [`STILL_RAD`]; counted over the steps whose reference moves at 0.005–0.05 rad/s (slow,
/// where the band matters; the real joints: 0.1–0.5 of them).
pub const STILL_RAD: f64 = 0.0005;

/// Share of slow-reference steps with the joint standing still, per joint, held out.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StillShare {
    /// Steps counted per joint.
    pub steps: [usize; 6],
    /// Measured.
    pub measured: [f64; 6],
    /// The servo model without a band.
    pub without_play: [f64; 6],
    /// The fitted servo.
    pub fitted: [f64; 6],
}

/// The servo model's position of joint `j` at every joint state after the first 0.5 s, with
/// the reference there when `with_reference` (else 0; the fit's loss does not need it):
/// `(time, model, reference, measured)`.
fn predicted(cut: &IdCut, j: usize, delay: f64, lag: f64, band: f64, with_reference: bool) -> Vec<(f64, f64, f64, f64)> {
    let t0 = cut.ref_t[0];
    let t1 = *cut.ref_t.last().expect("references");
    let n = ((t1 - t0) / DT_S).ceil() as usize + 1;
    let a = if lag > 0.0 { 1.0 - (-DT_S / lag).exp() } else { 1.0 };
    let mut y = cut.ref_q[0][j];
    let mut held = y;
    let mut out_y = Vec::with_capacity(n);
    let mut out_r = Vec::with_capacity(if with_reference { n } else { 0 });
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
        held = play(held, y, band);
        out_y.push(held);
        // The undelayed reference at t (for the still-share's reference speed).
        if with_reference {
            out_r.push(reference_at(cut, j, t));
        }
    }
    cut.states
        .iter()
        .filter(|s| s.time_s >= t0 + 0.5 && s.time_s <= t1)
        .map(|s| {
            let x = ((s.time_s - t0) / DT_S).min((n - 1) as f64);
            let i = (x.floor() as usize).min(n.saturating_sub(2));
            let f = x - i as f64;
            let lerp = |v: &[f64]| (1.0 - f) * v[i] + f * v[(i + 1).min(n - 1)];
            (s.time_s, lerp(&out_y), if with_reference { lerp(&out_r) } else { 0.0 }, s.position_rad[j])
        })
        .collect()
}

/// The reference of joint `j` at time `t`, linear between references.
fn reference_at(cut: &IdCut, j: usize, t: f64) -> f64 {
    let k = cut.ref_t.partition_point(|x| *x <= t);
    if k == 0 {
        return cut.ref_q[0][j];
    }
    if k >= cut.ref_t.len() {
        return cut.ref_q[cut.ref_t.len() - 1][j];
    }
    let f = (t - cut.ref_t[k - 1]) / (cut.ref_t[k] - cut.ref_t[k - 1]);
    (1.0 - f) * cut.ref_q[k - 1][j] + f * cut.ref_q[k][j]
}

/// `(predicted − measured)` of joint `j` at every joint state after the first 0.5 s.
fn residuals(cut: &IdCut, j: usize, delay: f64, lag: f64, band: f64) -> Vec<f64> {
    predicted(cut, j, delay, lag, band, false).into_iter().map(|(_, y, _, m)| y - m).collect()
}

/// Over 0.1 s steps of `cut`'s states (0.08–0.13 s apart) whose reference moves at
/// 0.005–0.05 rad/s: `(steps, measured still, model still)`.
fn still_counts(cut: &IdCut, j: usize, delay: f64, lag: f64, band: f64) -> (usize, usize, usize) {
    let p = predicted(cut, j, delay, lag, band, true);
    let (mut n, mut meas, mut model) = (0, 0, 0);
    let mut k = 0;
    while k < p.len() {
        let k2 = k + p[k..].partition_point(|x| x.0 < p[k].0 + 0.1);
        if k2 >= p.len() {
            break;
        }
        let dt = p[k2].0 - p[k].0;
        let speed = (p[k2].2 - p[k].2).abs() / dt;
        if (0.08..0.13).contains(&dt) && (0.005..0.05).contains(&speed) {
            n += 1;
            meas += usize::from((p[k2].3 - p[k].3).abs() < STILL_RAD);
            model += usize::from((p[k2].1 - p[k].1).abs() < STILL_RAD);
        }
        k = k2;
    }
    (n, meas, model)
}

fn stats(cuts: &[&IdCut], j: usize, delay: f64, lag: f64, band: f64) -> (f64, f64, usize) {
    let r: Vec<Vec<f64>> = cuts.par_iter().map(|c| residuals(c, j, delay, lag, band)).collect();
    let all: Vec<f64> = r.into_iter().flatten().collect();
    let n = all.len().max(1) as f64;
    let mean = all.iter().sum::<f64>() / n;
    (mean, all.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n, all.len())
}

/// Fits every joint's delay, lag and band on `train`, scores on `test`.
pub fn fit(train: &[&IdCut], test: &[&IdCut], max_iters: u64) -> Result<ServoFit, super::IdentifyError> {
    let (mut delay, mut lag, mut band) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    let (mut offset, mut rmse, mut rmse0, mut rmse_np) = ([0.0; 6], [0.0; 6], [0.0; 6], [0.0; 6]);
    let mut still = StillShare::default();
    for j in 0..6 {
        // Without a band first (the model before the band; and the band's starting point).
        let f = |x: &[f64]| stats(train, j, x[0].clamp(0.0, 0.5), x[1].clamp(0.0, 1.0), 0.0).1;
        let (x, _) = nelder_mead(&f, &[0.02, 0.06], &[0.03, 0.04], max_iters)?;
        let (d0, l0) = (x[0].clamp(0.0, 0.5), x[1].clamp(0.0, 1.0));
        let f = |x: &[f64]| stats(train, j, x[0].clamp(0.0, 0.5), x[1].clamp(0.0, 1.0), x[2].clamp(0.0, MAX_PLAY_RAD)).1;
        let (x, _) = nelder_mead(&f, &[d0, l0, 0.002], &[0.01, 0.02, 0.002], max_iters)?;
        delay[j] = x[0].clamp(0.0, 0.5);
        lag[j] = x[1].clamp(0.0, 1.0);
        band[j] = x[2].clamp(0.0, MAX_PLAY_RAD);
        offset[j] = stats(train, j, delay[j], lag[j], band[j]).0;
        let held = |d: f64, l: f64, b: f64, o: f64| {
            let all: Vec<f64> = test.par_iter().flat_map(|c| residuals(c, j, d, l, b)).collect();
            (all.iter().map(|e| (e - o).powi(2)).sum::<f64>() / all.len().max(1) as f64).sqrt()
        };
        rmse[j] = held(delay[j], lag[j], band[j], offset[j]);
        rmse0[j] = held(0.0, 0.0, 0.0, 0.0);
        rmse_np[j] = held(d0, l0, 0.0, stats(train, j, d0, l0, 0.0).0);
        let count = |d: f64, l: f64, b: f64| test.par_iter().map(|c| still_counts(c, j, d, l, b)).reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        let (n, meas, fitted) = count(delay[j], lag[j], band[j]);
        let (_, _, without) = count(d0, l0, 0.0);
        let share = |k: usize| k as f64 / n.max(1) as f64;
        (still.steps[j], still.measured[j], still.fitted[j], still.without_play[j]) = (n, share(meas), share(fitted), share(without));
    }
    Ok(ServoFit { params: ServoParams { delay_s: delay, lag_s: lag, play_rad: band }, offset_rad: offset.map(|v| -v), rmse_no_lag_rad: rmse0, rmse_rad: rmse, rmse_without_play_rad: rmse_np, still })
}
