//! How much the torque readings vary from one 10 Hz row to the next, recorded against replayed,
//! by joint speed: what the real sensors carry beyond the simulated dynamics, and the noise
//! line `running + per_speed · |q̇|` that adds it (`[sensor] torque_noise_running_nm`,
//! `torque_noise_per_speed`).
//!
//! Over consecutive free-motion rows of a replayed cut (recorded and simulated at the same
//! times, on consecutive simulated rows), per joint and bin of the joint speed (the recorded
//! one over the driver's velocity scale: the true speed the simulated noise grows with): the
//! variation `sqrt(E[Δτ²] / 2)` of the recorded readings and of the simulated expected
//! readings (no sensor noise), and their excess `sqrt(rec² − sim² − known²)` over what a
//! generated reading already varies by ([`KnownVariation`]: the parked white noise and the
//! drifting model error's row-to-row share; negative when the simulation with those varies
//! more). White noise of std σ adds σ² to `E[Δτ²] / 2`, so the excess is the std of the white
//! noise the generated readings lack.

use crate::dataset::N_JOINTS;
use crate::sim::scenario::{Scenario, SensorConfig};
use serde::{Deserialize, Serialize};

/// Upper edges of the speed bins, rad/s (the last is open).
pub const BIN_EDGES_RAD_PER_S: [f64; 7] = [0.01, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3];
/// Bins.
pub const BINS: usize = BIN_EDGES_RAD_PER_S.len() + 1;
/// Rows a bin needs to enter the fit.
pub const MIN_BIN_ROWS: usize = 30;
/// Consecutive rows further apart than this are not a pair, s.
pub const MAX_PAIR_GAP_S: f64 = 0.15;

/// What a generated reading varies by from one row to the next besides the simulated
/// dynamics, per joint, N·m (as `sqrt(E[Δτ²] / 2)`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KnownVariation {
    /// The parked white noise (`torque_noise_nm`).
    pub parked_nm: [f64; N_JOINTS],
    /// The drifting model error over one row: `torque_drift_nm · sqrt(1 − exp(−Δt / τ))` for its
    /// unit Ornstein–Uhlenbeck process of correlation time `τ` (`torque_drift_corr_s`).
    pub drift_row_nm: [f64; N_JOINTS],
}

impl KnownVariation {
    /// The known variation of a scenario's sensor at rows `row_dt_s` apart.
    pub fn of(sensor: &SensorConfig, row_dt_s: f64) -> KnownVariation {
        let share = (1.0 - crate::sim::sensor::drift_decay(row_dt_s, sensor.torque_drift_corr_s)).sqrt();
        KnownVariation { parked_nm: sensor.torque_noise_nm, drift_row_nm: sensor.torque_drift_nm.map(|d| d * share) }
    }

    /// The known variation of a scenario's sensor at its output rate.
    pub fn of_scenario(scenario: &Scenario) -> KnownVariation {
        KnownVariation::of(&scenario.sensor, 1.0 / scenario.physics.sample_rate_hz)
    }

    /// None (what a fit that knows nothing subtracts).
    pub fn none() -> KnownVariation {
        KnownVariation { parked_nm: [0.0; N_JOINTS], drift_row_nm: [0.0; N_JOINTS] }
    }

    fn squared(&self, j: usize) -> f64 {
        self.parked_nm[j].powi(2) + self.drift_row_nm[j].powi(2)
    }
}

/// Sums per joint and bin: `[pairs, Σ speed, Σ Δτ_recorded², Σ Δτ_simulated²]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sums {
    /// `sums[joint][bin]`.
    pub sums: [[[f64; 4]; BINS]; N_JOINTS],
}

fn bin(speed: f64) -> usize {
    BIN_EDGES_RAD_PER_S.iter().position(|&e| speed < e).unwrap_or(BINS - 1)
}

impl Sums {
    /// Adds one pair of consecutive rows of joint `j`: the joint speed at the second row and
    /// both readings' changes between them.
    pub fn add(&mut self, j: usize, speed_rad_per_s: f64, d_recorded_nm: f64, d_simulated_nm: f64) {
        let s = &mut self.sums[j][bin(speed_rad_per_s.abs())];
        s[0] += 1.0;
        s[1] += speed_rad_per_s.abs();
        s[2] += d_recorded_nm * d_recorded_nm;
        s[3] += d_simulated_nm * d_simulated_nm;
    }

    /// Adds the sums of `o`.
    pub fn merge(&mut self, o: &Sums) {
        for (a, b) in self.sums.iter_mut().flatten().zip(o.sums.iter().flatten()) {
            for k in 0..4 {
                a[k] += b[k];
            }
        }
    }

    /// The per-joint table and noise line, the `known` variation taken as already there.
    pub fn report(&self, known: &KnownVariation) -> Vec<JointVariation> {
        self.sums
            .iter()
            .enumerate()
            .map(|(j, bins)| {
                let rows: Vec<BinVariation> = bins
                    .iter()
                    .filter(|s| s[0] > 0.0)
                    .map(|s| {
                        let (rec, sim) = ((s[2] / (2.0 * s[0])).sqrt(), (s[3] / (2.0 * s[0])).sqrt());
                        let ex2 = rec * rec - sim * sim - known.squared(j);
                        BinVariation { pairs: s[0] as usize, mean_speed_rad_per_s: s[1] / s[0], recorded_nm: rec, simulated_nm: sim, excess_nm: ex2.signum() * ex2.abs().sqrt() }
                    })
                    .collect();
                let (running_nm, per_speed) = fit_line(&rows);
                JointVariation { bins: rows, running_nm, per_speed }
            })
            .collect()
    }
}

/// One speed bin of one joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinVariation {
    /// Row pairs.
    pub pairs: usize,
    /// Mean recorded joint speed, rad/s.
    pub mean_speed_rad_per_s: f64,
    /// Recorded reading variation, N·m.
    pub recorded_nm: f64,
    /// Simulated (expected reading) variation, N·m.
    pub simulated_nm: f64,
    /// Excess std over the simulated variation and the known one, N·m (negative: those vary
    /// more).
    pub excess_nm: f64,
}

/// One joint: its bins and the fitted noise line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointVariation {
    /// Bins with pairs, by speed.
    pub bins: Vec<BinVariation>,
    /// Noise at rest of the line, N·m (≥ 0).
    pub running_nm: f64,
    /// Its growth with speed, N·m per rad/s (≥ 0).
    pub per_speed: f64,
}

/// Least squares of `excess⁺ ≈ a + b · speed` over the bins with at least [`MIN_BIN_ROWS`]
/// pairs, weighted by pairs, with `a, b ≥ 0` (a negative coefficient is refitted at zero);
/// `excess⁺` is the excess clipped at 0 (a simulation that varies more cannot be fixed by noise).
pub fn fit_line(bins: &[BinVariation]) -> (f64, f64) {
    let pts: Vec<(f64, f64, f64)> = bins.iter().filter(|b| b.pairs >= MIN_BIN_ROWS).map(|b| (b.pairs as f64, b.mean_speed_rad_per_s, b.excess_nm.max(0.0))).collect();
    if pts.is_empty() {
        return (0.0, 0.0);
    }
    let (sw, sx, sy, sxx, sxy) = pts.iter().fold((0.0, 0.0, 0.0, 0.0, 0.0), |a, &(w, x, y)| (a.0 + w, a.1 + w * x, a.2 + w * y, a.3 + w * x * x, a.4 + w * x * y));
    // One speed alone (or all bins at one speed) determines no slope: the determinant is then
    // zero up to rounding, so it is judged relative to its terms.
    let det = sw * sxx - sx * sx;
    let (a, b) = if det > 1e-9 * sw * sxx { ((sxx * sy - sx * sxy) / det, (sw * sxy - sx * sy) / det) } else { (sy / sw, 0.0) };
    if a < 0.0 {
        (0.0, if sxx > 0.0 { (sxy / sxx).max(0.0) } else { 0.0 })
    } else if b < 0.0 {
        (sy / sw, 0.0)
    } else {
        (a, b)
    }
}
