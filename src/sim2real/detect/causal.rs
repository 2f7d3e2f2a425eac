//! Causal detector inputs: one window per row, made of that row and the `H − 1` rows before it
//! (a cut's first row repeated before its start), so a detector's output at row `i` depends on
//! rows `0..=i` only; and the causal blade-force estimate.

use crate::dataset::windows::channels;
use crate::dataset::{Cut, Windows};
use crate::sim2real::blade_force::estimator::{norm, BladeForceEstimator};

/// Rows at a cut's start whose residual median is the causal force estimate's offset (2 s of
/// approach at 10 Hz; every real cut moves for longer than that before it cuts).
pub const FORCE_OFFSET_ROWS: usize = 20;

/// One window per row of each of `cuts`, labelled by `labels[k][row]` (same shapes as the
/// cuts). The prediction targets are the current row (unused by detectors; they keep the
/// normaliser's target statistics finite). `cut` holds the index into `cuts`.
pub fn windows(cuts: &[&Cut], labels: &[Vec<bool>], h: usize) -> Windows {
    let h = h.max(1);
    let mut w = Windows { history_steps: h, ..Default::default() };
    for (k, (cut, lab)) in cuts.iter().zip(labels).enumerate() {
        for end in 0..cut.len() {
            for step in 0..h {
                let r = (end + step + 1).saturating_sub(h);
                w.x.extend_from_slice(&channels(cut, r));
            }
            let pv = [cut.position_rad[end], cut.velocity_rad_per_s[end]].concat();
            w.next.extend_from_slice(&pv);
            w.last.extend_from_slice(&pv);
            w.cutting.push(lab[end]);
            w.material.push(cut.material);
            w.thickness.push(cut.thickness);
            w.cut.push(k);
            w.specimen.push(cut.specimen);
            w.end_row.push(end);
            w.spans_gap.push(false);
        }
    }
    w
}

/// The causal blade-force magnitude of every row of `cut`, N (unscaled; see
/// [`BladeForceEstimator::causal_residuals`]).
pub fn force_n(est: &BladeForceEstimator, cut: &Cut, sigma_nm: &[f64; 6]) -> Vec<f64> {
    est.causal_residuals(cut, FORCE_OFFSET_ROWS).iter().zip(&cut.position_rad).map(|(r, q)| norm(&est.force_from_residual(q, r, sigma_nm))).collect()
}
