//! The dataset's export rules, so that synthetic cuts are labelled and trimmed exactly like the
//! real ones.
//!
//! * Cutting flag: the trailing 5-sample rolling standard deviation (sample std, ddof = 1) of
//!   each joint's torque, for joints 1, 3, 4 and 5; a row is flagged when all four exceed
//!   their mean over the whole series; the first row is 0 (and so are the rows before the
//!   first full window).
//! * Trimming: rows start at the first sample in which any joint moves faster than 0.02 rad/s,
//!   and every later sample in which all joints are at or below 0.02 rad/s is dropped.
//!
//! Applied to the real CSV rows (the rows the export keeps), this flag reproduces 13,036 of
//! the 13,076 stored flags (99.7 %); computed on the bags' joint states before the still rows
//! are dropped it reproduces only 94.7 % (tests/sim2real.rs), so the export computed it on the
//! kept rows, and so does the generator. The trimming rule itself reproduces the CSV's row
//! count of every bag tested exactly.

use super::loader::N_JOINTS;

/// Joints (0-based) whose torque variability makes up the flag: joints 1, 3, 4, 5.
pub const FLAG_JOINTS: [usize; 4] = [0, 2, 3, 4];
/// Rolling window of the flag, rows.
pub const FLAG_WINDOW: usize = 5;
/// Speed threshold of the trimming, rad/s.
pub const STILL_THRESHOLD_RAD_PER_S: f64 = 0.02;

/// The heuristic cutting flag of a torque series (`rows × 6`).
pub fn cutting_flag(torque_nm: &[[f64; N_JOINTS]]) -> Vec<bool> {
    let n = torque_nm.len();
    let mut flag = vec![n > 0; n];
    for &j in &FLAG_JOINTS {
        let mut rs = vec![f64::NAN; n];
        for (i, r) in rs.iter_mut().enumerate().skip(FLAG_WINDOW - 1) {
            let w = &torque_nm[i + 1 - FLAG_WINDOW..=i];
            let mean = w.iter().map(|row| row[j]).sum::<f64>() / FLAG_WINDOW as f64;
            let var = w.iter().map(|row| (row[j] - mean).powi(2)).sum::<f64>() / (FLAG_WINDOW - 1) as f64;
            *r = var.sqrt();
        }
        let valid: Vec<f64> = rs.iter().copied().filter(|v| v.is_finite()).collect();
        let mean = if valid.is_empty() { f64::INFINITY } else { valid.iter().sum::<f64>() / valid.len() as f64 };
        for (f, r) in flag.iter_mut().zip(&rs) {
            *f &= r.is_finite() && *r > mean;
        }
    }
    if let Some(f) = flag.first_mut() {
        *f = false;
    }
    flag
}

/// Indices of the rows the export keeps, given per-row joint velocities.
pub fn kept_rows(velocity_rad_per_s: &[[f64; N_JOINTS]]) -> Vec<usize> {
    let moving = |v: &[f64; N_JOINTS]| v.iter().any(|x| x.abs() > STILL_THRESHOLD_RAD_PER_S);
    match velocity_rad_per_s.iter().position(|v| v.iter().any(|x| x.abs() >= STILL_THRESHOLD_RAD_PER_S)) {
        None => Vec::new(),
        Some(first) => std::iter::once(first).chain((first + 1..velocity_rad_per_s.len()).filter(|&i| moving(&velocity_rad_per_s[i]))).collect(),
    }
}
