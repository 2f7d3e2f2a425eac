//! The torque sensor's bias: the mean free-motion torque residual (recorded − simulated) of
//! replayed cuts, per joint. The bias absorbs whatever constant offset the simulated reading
//! has — sensor offset and the mean of the dynamics model's error alike.

use crate::dataset::{Cut, N_JOINTS};
use serde::{Deserialize, Serialize};

/// The fitted bias.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BiasFit {
    /// Cuts used.
    pub cuts: usize,
    /// Bias centre before, N·m.
    pub before_nm: [f64; N_JOINTS],
    /// Mean over cuts of the per-cut mean free-motion residual, N·m.
    pub residual_mean_nm: [f64; N_JOINTS],
    /// Std over cuts of the same (the episode-to-episode spread of the bias), N·m.
    pub residual_std_nm: [f64; N_JOINTS],
    /// Fitted centre: before + residual mean, N·m.
    pub after_nm: [f64; N_JOINTS],
}

/// Mean over the free-motion (unflagged) rows of `recorded − simulated` torque, per joint;
/// `None` without free rows or with cuts of different lengths.
pub fn free_residual(recorded: &Cut, simulated: &Cut) -> Option<[f64; N_JOINTS]> {
    if recorded.len() != simulated.len() {
        return None;
    }
    let rows: Vec<usize> = (0..recorded.len()).filter(|&r| !recorded.cutting[r]).collect();
    if rows.is_empty() {
        return None;
    }
    let mut m = [0.0; N_JOINTS];
    for &r in &rows {
        for (j, v) in m.iter_mut().enumerate() {
            *v += recorded.torque_nm[r][j] - simulated.torque_nm[r][j];
        }
    }
    Some(m.map(|v| v / rows.len() as f64))
}

/// Fits the bias from per-cut residual means; `None` without cuts.
pub fn fit_bias(before_nm: [f64; N_JOINTS], per_cut: &[[f64; N_JOINTS]]) -> Option<BiasFit> {
    if per_cut.is_empty() {
        return None;
    }
    let n = per_cut.len() as f64;
    let mut mean = [0.0; N_JOINTS];
    let mut std = [0.0; N_JOINTS];
    for j in 0..N_JOINTS {
        mean[j] = per_cut.iter().map(|r| r[j]).sum::<f64>() / n;
        std[j] = (per_cut.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n).sqrt();
    }
    let after = std::array::from_fn(|j| before_nm[j] + mean[j]);
    Some(BiasFit { cuts: per_cut.len(), before_nm, residual_mean_nm: mean, residual_std_nm: std, after_nm: after })
}
