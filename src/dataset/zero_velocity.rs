//! The driver's zero velocity readings. The real Jaco driver reports a joint velocity of 0
//! (written as a denormal such as ±4.9e-47) in about one row in ten for j1, j4, j5 and j6 —
//! single rows, mid-motion, even while cutting — and the chance of a zero falls with the joint's
//! speed: about 0.45 below 0.01 rad/s, 0.15 at 0.01–0.02, 0.02 at 0.02–0.05, none above 0.1.
//! A dead band on a noisy velocity reading behaves so (`sensor.velocity_dead_band_rad_per_s`).
//!
//! Here: the zero fraction per joint and speed bin of any root, the speed taken from the
//! positions (central difference over the neighbouring rows, so real and synthetic alike), and
//! the dead band that makes a synthetic root generated without one match a real root bin by
//! bin. The band changes neither the dynamics nor any random draw (the noise is drawn before
//! it), so one generation without a band serves every band.

use super::{Cut, N_JOINTS};
use serde::{Deserialize, Serialize};

/// A reported velocity below this is a zero reading, rad/s (the smallest real non-zero reading
/// is 1.1e-4 rad/s).
pub const ZERO_VELOCITY_RAD_PER_S: f64 = 1e-6;

/// Lower edges of the joint-speed bins, rad/s (the last bin is open).
pub const SPEED_BINS_RAD_PER_S: [f64; 6] = [0.0, 0.005, 0.01, 0.02, 0.05, 0.1];

/// Dead bands tried by [`fit_dead_band`], rad/s: 0 to 0.03 in steps of 0.0002.
const BAND_STEP_RAD_PER_S: f64 = 0.0002;
const BAND_STEPS: usize = 150;

/// Zero readings per joint and speed bin.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ZeroBins {
    /// Rows per joint and bin.
    pub rows: [[usize; SPEED_BINS_RAD_PER_S.len()]; N_JOINTS],
    /// Of those, rows reading zero.
    pub zeros: [[usize; SPEED_BINS_RAD_PER_S.len()]; N_JOINTS],
    /// Sum of the squared readings, (rad/s)².
    #[serde(default)]
    pub sum_sq: [[f64; SPEED_BINS_RAD_PER_S.len()]; N_JOINTS],
}

impl ZeroBins {
    /// Zero fraction of joint `j` in bin `b` (NaN for an empty bin).
    pub fn fraction(&self, j: usize, b: usize) -> f64 {
        self.zeros[j][b] as f64 / self.rows[j][b] as f64
    }

    /// RMS of joint `j`'s readings in bin `b`, zeros included, rad/s (NaN for an empty bin):
    /// in the lowest bin, the reading of a joint that stands still.
    pub fn rms(&self, j: usize, b: usize) -> f64 {
        (self.sum_sq[j][b] / self.rows[j][b] as f64).sqrt()
    }

    /// Zero fraction of joint `j` over all rows.
    pub fn overall(&self, j: usize) -> f64 {
        self.zeros[j].iter().sum::<usize>() as f64 / self.rows[j].iter().sum::<usize>().max(1) as f64
    }
}

/// Each row's joint speeds from the positions, rad/s: central difference over the neighbouring
/// rows (one-sided at the ends; 0 for a one-row cut).
pub fn position_speeds(c: &Cut) -> Vec<[f64; N_JOINTS]> {
    let n = c.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
            let dt = c.time_s[b] - c.time_s[a];
            std::array::from_fn(|j| if b > a && dt > 0.0 { ((c.position_rad[b][j] - c.position_rad[a][j]) / dt).abs() } else { 0.0 })
        })
        .collect()
}

fn bin_of(speed: f64) -> usize {
    SPEED_BINS_RAD_PER_S.iter().rposition(|&lo| speed >= lo).unwrap_or(0)
}

/// Zero readings of `cuts` by joint speed, a reading counting as zero when below `band[j]`
/// (at least [`ZERO_VELOCITY_RAD_PER_S`]).
pub fn zero_bins(cuts: &[&Cut], band: [f64; N_JOINTS]) -> ZeroBins {
    let mut z = ZeroBins::default();
    for c in cuts {
        for (s, v) in position_speeds(c).iter().zip(&c.velocity_rad_per_s) {
            for j in 0..N_JOINTS {
                let b = bin_of(s[j]);
                z.rows[j][b] += 1;
                z.sum_sq[j][b] += v[j] * v[j];
                if v[j].abs() < band[j].max(ZERO_VELOCITY_RAD_PER_S) {
                    z.zeros[j][b] += 1;
                }
            }
        }
    }
    z
}

/// The dead band per joint that makes `synthetic` (generated without one) read zero as often as
/// `real` in every speed bin: the band of the grid minimising the squared difference of the
/// zero fractions, weighted by the real rows in each bin.
pub fn fit_dead_band(real: &[&Cut], synthetic: &[&Cut]) -> [f64; N_JOINTS] {
    let target = zero_bins(real, [0.0; N_JOINTS]);
    // Per joint and bin, the synthetic readings' magnitudes, sorted: the zero count at band d
    // is the number below d.
    let mut mags: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); SPEED_BINS_RAD_PER_S.len()]; N_JOINTS];
    for c in synthetic {
        for (s, v) in position_speeds(c).iter().zip(&c.velocity_rad_per_s) {
            for j in 0..N_JOINTS {
                mags[j][bin_of(s[j])].push(v[j].abs());
            }
        }
    }
    for m in mags.iter_mut().flatten() {
        m.sort_by(f64::total_cmp);
    }
    std::array::from_fn(|j| {
        let cost = |d: f64| -> f64 {
            (0..SPEED_BINS_RAD_PER_S.len())
                .filter(|&b| target.rows[j][b] > 0 && !mags[j][b].is_empty())
                .map(|b| {
                    let below = mags[j][b].partition_point(|&x| x < d.max(ZERO_VELOCITY_RAD_PER_S));
                    let e = below as f64 / mags[j][b].len() as f64 - target.fraction(j, b);
                    target.rows[j][b] as f64 * e * e
                })
                .sum()
        };
        let mut best = (f64::INFINITY, 0.0);
        for k in 0..=BAND_STEPS {
            let d = k as f64 * BAND_STEP_RAD_PER_S;
            let c = cost(d);
            if c < best.0 {
                best = (c, d);
            }
        }
        best.1
    })
}
