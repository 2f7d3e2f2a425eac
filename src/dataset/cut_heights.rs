//! Where on the rod each cut is made. The real operator cuts a rod from the top down, a piece
//! per repetition, and starts each cut where the previous one was: the blade's height at the
//! first flagged row of repetition `r` is the start height of repetition `r + 1` (median
//! difference 0.4 mm), the cuts step down by 29 mm (median, 83 steps) and jump back up on a
//! fresh rod (49 steps). So in most cuts the tool moves down by a piece during the approach —
//! which changes how the wrist moves on the way (it has to tilt less to hold the tool's
//! orientation when the path descends) — and a cut's height is anticorrelated with where it
//! started.
//!
//! Here: each cut's start and cut height (from the joint states through the caller's
//! kinematics), the statistics of the move between them, the level model
//! ([`CutLevels`], `rod.cut_levels` of a scenario) fitted to consecutive repetitions, and a
//! held-out check of a fit: how well it predicts the cut height of other specimens' cuts from
//! their start heights, against cutting at the start height.

use super::{Cut, N_JOINTS};
use crate::eval::metrics;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A move between start and cut height smaller than this is no move, m.
pub const MOVE_THRESHOLD_M: f64 = 0.01;

/// The cut heights of a rod: `count` levels `spacing_m` apart, centred on the blade's height at
/// the specimen's nominal start pose. A cut starting nearest level `k` (the height of the
/// previous cut) is made at level `k + 1`. One starting nearest the lowest level is made on a
/// fresh rod at the top in the real sessions, reached by a fast upward move that the identified
/// firmware does not reproduce (it stops most upward moves): the model keeps that cut at its
/// start height.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CutLevels {
    /// Number of heights per rod (at least 2).
    pub count: u32,
    /// Height between consecutive cuts (the piece length), m.
    pub spacing_m: f64,
}

impl CutLevels {
    /// The height at which a cut starting at blade height `start_z_m` is made, for levels
    /// centred on `centre_z_m`.
    pub fn target_z_m(&self, centre_z_m: f64, start_z_m: f64) -> f64 {
        let last = self.count.max(1) as f64 - 1.0;
        let level = |k: f64| centre_z_m + (0.5 * last - k) * self.spacing_m;
        let nearest = (0.5 * last - (start_z_m - centre_z_m) / self.spacing_m).round().clamp(0.0, last);
        if nearest < last {
            level(nearest + 1.0)
        } else {
            start_z_m
        }
    }
}

/// One cut's heights: the blade at the first row and at the first flagged row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutHeight {
    /// Specimen.
    pub specimen: u32,
    /// Repetition.
    pub repetition: u32,
    /// Blade height at the first row, m.
    pub start_z_m: f64,
    /// Blade height at the first flagged row, m.
    pub cut_z_m: f64,
}

/// The heights of every cut that has a flagged row; `blade_z_m` is the blade centre's height
/// for a joint state.
pub fn cut_heights(cuts: &[&Cut], blade_z_m: impl Fn(&[f64; N_JOINTS]) -> f64) -> Vec<CutHeight> {
    cuts.iter()
        .filter_map(|c| {
            let first = c.cutting.iter().position(|&f| f)?;
            Some(CutHeight { specimen: c.specimen, repetition: c.repetition, start_z_m: blade_z_m(c.position_rad.first()?), cut_z_m: blade_z_m(&c.position_rad[first]) })
        })
        .collect()
}

/// How the blade's height changes from the start to the cut.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HeightMoves {
    /// Cuts with a flagged row.
    pub cuts: usize,
    /// Share moving down by more than [`MOVE_THRESHOLD_M`].
    pub down_share: f64,
    /// Share moving up by more than it.
    pub up_share: f64,
    /// Median downward move, m (positive; `None` without one).
    pub median_down_m: Option<f64>,
    /// Median upward move, m.
    pub median_up_m: Option<f64>,
    /// Correlation of the start height (minus its specimen's mean) with the move.
    pub start_move_correlation: Option<f64>,
}

/// The moves of `heights`.
pub fn moves(heights: &[CutHeight]) -> HeightMoves {
    let n = heights.len();
    if n == 0 {
        return HeightMoves::default();
    }
    let dz: Vec<f64> = heights.iter().map(|h| h.cut_z_m - h.start_z_m).collect();
    let down: Vec<f64> = dz.iter().filter(|&&d| d < -MOVE_THRESHOLD_M).map(|d| -d).collect();
    let up: Vec<f64> = dz.iter().copied().filter(|&d| d > MOVE_THRESHOLD_M).collect();
    let mean_start = mean_start_by_specimen(heights);
    let start: Vec<f64> = heights.iter().map(|h| h.start_z_m - mean_start[&h.specimen]).collect();
    HeightMoves {
        cuts: n,
        down_share: down.len() as f64 / n as f64,
        up_share: up.len() as f64 / n as f64,
        median_down_m: median(down),
        median_up_m: median(up),
        start_move_correlation: correlation(&start, &dz),
    }
}

/// Levels fitted to a session's cuts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelsFit {
    /// The fit: spacing = the median downward step between the cut heights of consecutive
    /// repetitions of a specimen; count = 1 + cuts moving down per cut moving up (a rod's
    /// pieces: every fresh rod is one move up), rounded.
    pub levels: CutLevels,
    /// Downward steps between consecutive repetitions (by more than [`MOVE_THRESHOLD_M`]).
    pub steps_down: usize,
    /// Cuts moving down from their start to their cut height.
    pub moves_down: usize,
    /// Cuts moving up (fresh rods).
    pub moves_up: usize,
}

/// Fits [`CutLevels`] to `heights` (`None` without a downward step or an upward move).
pub fn fit_levels(heights: &[CutHeight]) -> Option<LevelsFit> {
    let mut by_specimen: BTreeMap<u32, BTreeMap<u32, f64>> = BTreeMap::new();
    for h in heights {
        by_specimen.entry(h.specimen).or_default().insert(h.repetition, h.cut_z_m);
    }
    let mut down = Vec::new();
    for reps in by_specimen.values() {
        for ((r0, z0), (r1, z1)) in reps.iter().zip(reps.iter().skip(1)) {
            if *r1 == r0 + 1 && z1 - z0 < -MOVE_THRESHOLD_M {
                down.push(z0 - z1);
            }
        }
    }
    let moves_down = heights.iter().filter(|h| h.cut_z_m - h.start_z_m < -MOVE_THRESHOLD_M).count();
    let moves_up = heights.iter().filter(|h| h.cut_z_m - h.start_z_m > MOVE_THRESHOLD_M).count();
    if moves_up == 0 {
        return None;
    }
    let count = (1.0 + moves_down as f64 / moves_up as f64).round().max(2.0) as u32;
    let steps_down = down.len();
    Some(LevelsFit { levels: CutLevels { count, spacing_m: median(down)? }, steps_down, moves_down, moves_up })
}

/// Cut heights of held-out cuts predicted from their start heights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelsHeldOut {
    /// Held-out cuts scored.
    pub cuts: usize,
    /// RMS error of the level model's cut height, m.
    pub rmse_levels_m: f64,
    /// RMS error of cutting at the start height (no level model), m.
    pub rmse_start_m: f64,
    /// Median absolute error of the level model, m.
    pub median_abs_levels_m: f64,
    /// Median absolute error of cutting at the start height, m.
    pub median_abs_start_m: f64,
}

/// Fits on the cuts of odd-numbered specimens and scores on the even ones, and the other way
/// round, pooled (whole specimens held out: a fit needs consecutive repetitions). Each
/// specimen's levels are centred on its mean start height, as a scenario centres them on the
/// specimen's mean start pose.
pub fn held_out(heights: &[CutHeight]) -> Option<LevelsHeldOut> {
    let mut err_levels = Vec::new();
    let mut err_start = Vec::new();
    for parity in [1, 0] {
        let (fit_on, score_on): (Vec<CutHeight>, Vec<CutHeight>) = heights.iter().partition(|h| h.specimen % 2 == parity);
        let Some(fit) = fit_levels(&fit_on) else { continue };
        let centre = mean_start_by_specimen(&score_on);
        for h in &score_on {
            err_levels.push(fit.levels.target_z_m(centre[&h.specimen], h.start_z_m) - h.cut_z_m);
            err_start.push(h.start_z_m - h.cut_z_m);
        }
    }
    if err_levels.is_empty() {
        return None;
    }
    let rms = |e: &[f64]| (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    Some(LevelsHeldOut {
        cuts: err_levels.len(),
        rmse_levels_m: rms(&err_levels),
        rmse_start_m: rms(&err_start),
        median_abs_levels_m: median(err_levels.iter().map(|e| e.abs()).collect())?,
        median_abs_start_m: median(err_start.iter().map(|e| e.abs()).collect())?,
    })
}

/// Each specimen's mean start height, m.
fn mean_start_by_specimen(heights: &[CutHeight]) -> BTreeMap<u32, f64> {
    let mut sums: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    for h in heights {
        let e = sums.entry(h.specimen).or_default();
        e.0 += h.start_z_m;
        e.1 += 1;
    }
    sums.into_iter().map(|(s, (sum, k))| (s, sum / k as f64)).collect()
}

fn median(v: Vec<f64>) -> Option<f64> {
    Some(metrics::median(v)).filter(|m| !m.is_nan())
}

fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    Some(metrics::pearson(a, b)).filter(|r| !r.is_nan())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEVELS: CutLevels = CutLevels { count: 3, spacing_m: 0.03 };

    #[test]
    fn a_cut_goes_one_level_down_and_stays_on_the_lowest() {
        // Levels at 0.53, 0.50, 0.47 around 0.50.
        assert!((LEVELS.target_z_m(0.5, 0.531) - 0.50).abs() < 1e-12);
        assert!((LEVELS.target_z_m(0.5, 0.495) - 0.47).abs() < 1e-12);
        assert!((LEVELS.target_z_m(0.5, 0.60) - 0.50).abs() < 1e-12, "above the top: nearest the top level");
        assert_eq!(LEVELS.target_z_m(0.5, 0.468), 0.468, "the lowest level: a fresh rod, cut where it starts");
        assert_eq!(LEVELS.target_z_m(0.5, 0.30), 0.30);
    }

    fn h(specimen: u32, repetition: u32, start_z_m: f64, cut_z_m: f64) -> CutHeight {
        CutHeight { specimen, repetition, start_z_m, cut_z_m }
    }

    /// Two specimens cut on three levels 30 mm apart, top down twice, each cut starting where
    /// the last one was.
    fn session() -> Vec<CutHeight> {
        let mut out = Vec::new();
        for s in [1, 2] {
            let mut start = 0.47;
            for (r, z) in [0.53, 0.50, 0.47, 0.53, 0.50, 0.47].into_iter().enumerate() {
                out.push(h(s, r as u32 + 1, start, z));
                start = z;
            }
        }
        out
    }

    #[test]
    fn the_fit_recovers_the_levels_of_a_session() {
        let fit = fit_levels(&session()).unwrap();
        assert_eq!((fit.levels.count, fit.steps_down, fit.moves_down, fit.moves_up), (3, 8, 8, 4));
        assert!((fit.levels.spacing_m - 0.03).abs() < 1e-12);
        // A gap in the repetitions is not a step.
        let mut gappy = session();
        gappy.retain(|c| c.repetition != 2);
        assert_eq!(fit_levels(&gappy).unwrap().steps_down, 4);
        assert!(fit_levels(&[h(1, 1, 0.53, 0.50), h(1, 2, 0.50, 0.47)]).is_none(), "no upward move: no fit");
    }

    #[test]
    fn a_move_or_step_of_exactly_the_threshold_is_none() {
        // Moves of exactly MOVE_THRESHOLD_M down (rep 1) and up (rep 4), and a step of exactly it
        // between reps 3 and 4, are not "more than" it (issue 15: `<` → `<=` survived). The
        // differences are exact in binary: 0.02 = 2 × 0.01.
        let hs = [h(1, 1, 0.0, -0.01), h(1, 2, -0.01, 0.05), h(1, 3, 0.05, 0.02), h(1, 4, 0.0, 0.01)];
        let fit = fit_levels(&hs).unwrap();
        assert_eq!((fit.moves_down, fit.moves_up, fit.steps_down), (1, 1, 1));
        let m = moves(&hs);
        assert!((m.down_share - 0.25).abs() < 1e-12 && (m.up_share - 0.25).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn held_out_specimens_are_predicted_better_than_by_their_start_heights() {
        let held = held_out(&session()).unwrap();
        assert_eq!(held.cuts, 12);
        assert!(held.rmse_levels_m < held.rmse_start_m, "{held:?}");
        assert!(held.median_abs_levels_m < 1e-9, "every downward cut exact: {held:?}");
        assert!((held.median_abs_start_m - 0.03).abs() < 1e-9);
    }

    #[test]
    fn moves_count_both_directions_and_their_correlation_with_the_start() {
        let m = moves(&session());
        assert_eq!(m.cuts, 12);
        assert!((m.down_share - 8.0 / 12.0).abs() < 1e-12 && (m.up_share - 4.0 / 12.0).abs() < 1e-12);
        assert!((m.median_down_m.unwrap() - 0.03).abs() < 1e-9 && (m.median_up_m.unwrap() - 0.06).abs() < 1e-9);
        assert!(m.start_move_correlation.unwrap() < -0.8, "{m:?}");
        assert_eq!(moves(&[]), HeightMoves::default());
    }
}
