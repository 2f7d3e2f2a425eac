//! How far the blade moves across the feed while a cut is on. The feed is along −y in the
//! robot's base frame, so "across" is base x: the real operators steer the blade sideways in the
//! cut (joystick pulses, at the joystick maximum on LVL), which turns j1 and carries the blade
//! over the rod's width. Measured here from the joint states alone (the caller's kinematics
//! gives the blade's x), so a real and a synthetic root are measured alike.
//!
//! Per cut, over its flagged span (first to last flagged row): the range of the blade's x and its
//! mean speed across the feed (the summed |Δx| over the span's duration).

use super::{Cut, N_JOINTS};
use crate::eval::metrics::median;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One cut's motion across the feed over its flagged span.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LateralMotion {
    /// Specimen.
    pub specimen: u32,
    /// Repetition.
    pub repetition: u32,
    /// Largest minus smallest blade x over the span, m.
    pub range_m: f64,
    /// Summed |Δx| over the span's duration, m/s.
    pub speed_m_per_s: f64,
}

/// The motion of every cut whose flagged span covers at least two rows; `blade_x_m` is the blade
/// centre's base-frame x for a joint state.
pub fn lateral_motion(cuts: &[&Cut], blade_x_m: impl Fn(&[f64; N_JOINTS]) -> f64) -> Vec<LateralMotion> {
    cuts.iter()
        .filter_map(|c| {
            let first = c.cutting.iter().position(|&f| f)?;
            let last = c.cutting.iter().rposition(|&f| f)?;
            let duration = c.time_s[last] - c.time_s[first];
            if last == first || !(duration > 0.0) {
                return None;
            }
            let x: Vec<f64> = c.position_rad[first..=last].iter().map(&blade_x_m).collect();
            let (lo, hi) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            let path: f64 = x.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
            Some(LateralMotion { specimen: c.specimen, repetition: c.repetition, range_m: hi - lo, speed_m_per_s: path / duration })
        })
        .collect()
}

/// The motion of a specimen's cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LateralStats {
    /// Cuts measured.
    pub cuts: usize,
    /// Median range, m.
    pub range_median_m: f64,
    /// Median range of the cuts of odd / even repetitions, m (`None` for a half without cuts):
    /// how much two halves of one session differ.
    pub range_odd_even_m: (Option<f64>, Option<f64>),
    /// Median speed across the feed, m/s.
    pub speed_median_m_per_s: f64,
}

/// Per specimen, the statistics of `motion`.
pub fn by_specimen(motion: &[LateralMotion]) -> BTreeMap<u32, LateralStats> {
    let mut groups: BTreeMap<u32, Vec<&LateralMotion>> = BTreeMap::new();
    for m in motion {
        groups.entry(m.specimen).or_default().push(m);
    }
    groups
        .into_iter()
        .map(|(k, g)| {
            let range = |keep: &dyn Fn(u32) -> bool| Some(median(g.iter().filter(|m| keep(m.repetition)).map(|m| m.range_m).collect())).filter(|v| !v.is_nan());
            let stats = LateralStats {
                cuts: g.len(),
                range_median_m: median(g.iter().map(|m| m.range_m).collect()),
                range_odd_even_m: (range(&|r| r % 2 == 1), range(&|r| r % 2 == 0)),
                speed_median_m_per_s: median(g.iter().map(|m| m.speed_m_per_s).collect()),
            };
            (k, stats)
        })
        .collect()
}
