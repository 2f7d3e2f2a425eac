//! The specimen fixture's force/torque sensor files, `ROOT/ft_sensor_data/cut_C/cut_C_R.csv`
//! (about 200 Hz, no header, columns Fx Fy Fz (N), Tx Ty Tz (N·m), then two logger columns), and
//! the contact statistics the simulator is calibrated against (`real_cuts.md` §3):
//! bias = median of the first 2 s; in 0.1 s windows (20 samples), contact where the magnitude
//! of the mean bias-removed force exceeds 3 N **and** the vibration (norm of the per-axis std)
//! exceeds 1.5 N. Reported per episode: mean |F| and mean vibration over contact windows, the
//! vibration's lag-1 autocorrelation (how fast it is, [`Lag1`]), the vertical share of the force
//! ([`VerticalShare`]) and the contact time. Only LVL
//! (cuts 1–5) holds cutting forces; the solid-wood files do not.
//!
//! Limitation: the robot's active window is not used (it needs the bags), so handling spikes
//! while the arm is idle can count as contact.

use super::error::DatasetError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Samples per second of the F/T logger.
pub const FT_RATE_HZ: f64 = 200.0;

/// Contact statistics of one F/T file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FtEpisode {
    /// Mean |F| over contact windows, N.
    pub force_mean_n: f64,
    /// Mean vibration over contact windows, N.
    pub vibration_rms_n: f64,
    /// Lag-1 (5 ms) autocorrelation of the force about each contact window's mean, pooled over
    /// the three axes and the interior contact windows ([`Lag1`]); `None` without one.
    pub vibration_lag1: Option<f64>,
    /// How hard the blade presses the wood down against how hard across, over the contact
    /// windows ([`VerticalShare`]); `None` without contact.
    #[serde(default)]
    pub vertical_share: Option<f64>,
    /// Contact time, s.
    pub contact_time_s: f64,
}

/// The vertical share of the force on the wood over contact windows: mean of the windows'
/// downward mean force (−Fz) over mean of their horizontal mean force (|Fx, Fy|). The real F/T
/// (z up, the force the rod applies to it) reads about 0.5 on LVL.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VerticalShare {
    down_n: f64,
    horizontal_n: f64,
}

impl VerticalShare {
    /// Adds a contact window's mean force on the wood, N.
    pub fn push(&mut self, mean_on_wood_n: [f64; 3]) {
        self.down_n -= mean_on_wood_n[2];
        self.horizontal_n += mean_on_wood_n[0].hypot(mean_on_wood_n[1]);
    }

    /// The share (`None` without a horizontal force).
    pub fn value(&self) -> Option<f64> {
        (self.horizontal_n > 0.0).then(|| self.down_n / self.horizontal_n)
    }
}

/// Lag-1 autocorrelation of a vibration, pooled over windows: `Σ r_t·r_{t+1}` and `Σ r_t²` of
/// the forces about each window's mean, over the three axes. The window mean removes the slow
/// force, so white noise gives −1/(n − 1) (−0.053 for the 20 samples of a 0.1 s F/T window) and
/// an Ornstein–Uhlenbeck vibration of correlation time τ sampled every Δ about e^(−Δ/τ) less that
/// bias: it tells whether the vibration reaching the fixture is slower than the sampling. The
/// F/T statistics pool interior contact windows (both neighbours in contact too), so that the
/// force's rise and fall at the edges of contact do not read as slow vibration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lag1 {
    cross: f64,
    square: f64,
}

impl Lag1 {
    /// Adds one window of forces.
    pub fn add(&mut self, window: &[[f64; 3]]) {
        let n = window.len();
        for k in 0..3 {
            let mean = window.iter().map(|v| v[k]).sum::<f64>() / n.max(1) as f64;
            for t in 0..n {
                let r = window[t][k] - mean;
                self.square += r * r;
                if t + 1 < n {
                    self.cross += r * (window[t + 1][k] - mean);
                }
            }
        }
    }

    /// The pooled autocorrelation (`None` when no window had any vibration).
    pub fn value(&self) -> Option<f64> {
        (self.square > 0.0).then(|| self.cross / self.square)
    }
}

/// Reads the forces (N) of one F/T file, bias removed (median of the first 2 s).
pub fn read_forces(path: &Path) -> Result<Vec<[f64; 3]>, DatasetError> {
    let mut f = read_raw_forces(path)?;
    remove_bias(&mut f);
    Ok(f)
}

/// Removes each axis's bias from forces read as recorded: the median of the first 2 s.
pub fn remove_bias(f: &mut [[f64; 3]]) {
    let bias_n = (2.0 * FT_RATE_HZ) as usize;
    let mut bias = [0.0; 3];
    for (k, b) in bias.iter_mut().enumerate() {
        let mut c: Vec<f64> = f.iter().take(bias_n).map(|v| v[k]).collect();
        c.sort_by(f64::total_cmp);
        *b = if c.is_empty() { 0.0 } else { c[c.len() / 2] };
    }
    for v in f.iter_mut() {
        for k in 0..3 {
            v[k] -= bias[k];
        }
    }
}

/// Reads the forces (N) of one F/T file as recorded.
pub fn read_raw_forces(path: &Path) -> Result<Vec<[f64; 3]>, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?;
    let mut f: Vec<[f64; 3]> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() < 6 {
            return Err(DatasetError::ColumnCount { path: path.to_path_buf(), line: i + 1, found: cols.len() });
        }
        let mut v = [0.0; 3];
        for (k, name) in ["fx_n", "fy_n", "fz_n"].iter().enumerate() {
            let x: f64 = cols[k].trim().parse().map_err(|_| DatasetError::NotNumeric { path: path.to_path_buf(), line: i + 1, field: name, text: cols[k].trim().into() })?;
            if !x.is_finite() {
                return Err(DatasetError::NonFinite { path: path.to_path_buf(), line: i + 1, field: name, value: x });
            }
            v[k] = x;
        }
        f.push(v);
    }
    Ok(f)
}

/// The force channels' rated range of the fixture's sensor, N: an ATI Mini40 (SI-20-1), ±20 N
/// on Fx and Fy, ±60 N on Fz, as the dataset's own README lists it (its torque range, ±1 N·m,
/// is not read here).
pub const RATED_RANGE_N: [f64; 3] = [20.0, 20.0, 60.0];

/// Samples of a force log `forces` (N, as recorded: the rated range bounds the sensor's whole
/// load) with any channel beyond [`RATED_RANGE_N`] once divided by `divisor` (1: as recorded).
pub fn beyond_rated_range(forces: &[[f64; 3]], divisor: f64) -> usize {
    forces.iter().filter(|v| (0..3).any(|k| (v[k] / divisor).abs() > RATED_RANGE_N[k])).count()
}

/// [`Lag1`] over the *interior* contact windows of a stream of windows: a window counts when it
/// and both its neighbours are contact, so it is added when the next window's verdict arrives.
/// One rule for the real F/T files ([`ft_episode`]) and the simulated force
/// (`crate::sim::episode`).
#[derive(Clone, Debug, Default)]
pub struct InteriorLag1 {
    lag: Lag1,
    /// The previous window's samples, waiting for the next verdict.
    previous: Vec<[f64; 3]>,
    /// Contact verdicts of the two windows before the current one.
    before: [bool; 2],
}

impl InteriorLag1 {
    /// The next window of forces and whether it is contact.
    pub fn push(&mut self, window: &[[f64; 3]], contact: bool) {
        if self.before == [true, true] && contact {
            self.lag.add(&self.previous);
        }
        self.before = [self.before[1], contact];
        self.previous.clear();
        self.previous.extend_from_slice(window);
    }

    /// The pooled autocorrelation ([`Lag1::value`]).
    pub fn value(&self) -> Option<f64> {
        self.lag.value()
    }
}

/// Samples in a 0.1 s F/T window.
pub const WINDOW: usize = (0.1 * FT_RATE_HZ) as usize;

/// 0.1 s windows of bias-removed forces: `(|mean force|, vibration)` per window, N.
pub fn windows(forces: &[[f64; 3]]) -> Vec<(f64, f64)> {
    forces.chunks_exact(WINDOW).map(window_stats).collect()
}

/// The mean force of a window, N.
pub fn window_mean(chunk: &[[f64; 3]]) -> [f64; 3] {
    let w = chunk.len() as f64;
    let mut mean = [0.0; 3];
    for v in chunk {
        for k in 0..3 {
            mean[k] += v[k] / w;
        }
    }
    mean
}

/// `(|mean force|, vibration)` of one window of forces, N.
pub fn window_stats(chunk: &[[f64; 3]]) -> (f64, f64) {
    let w = chunk.len() as f64;
    let mean = window_mean(chunk);
    let var: f64 = (0..3).map(|k| chunk.iter().map(|v| (v[k] - mean[k]).powi(2)).sum::<f64>() / (w - 1.0)).sum();
    ((mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]).sqrt(), var.sqrt())
}

/// Whether a 0.1 s window is contact: mean force above 3 N and vibration above 1.5 N.
pub fn is_contact(mean_n: f64, vibration_n: f64) -> bool {
    mean_n > 3.0 && vibration_n > 1.5
}

/// The real F/T estimator over a stream of 0.1 s windows of the force on the wood: each window
/// judged by [`is_contact`], the contact windows' mean |F|, vibration, lag-1 ([`InteriorLag1`])
/// and vertical share ([`VerticalShare`]) accumulated. One owner for the real files
/// ([`ft_episode`]) and the simulator's blade force (`crate::sim::episode`).
#[derive(Clone, Debug, Default)]
pub struct FtWindows {
    force_sum_n: f64,
    vibration_sum_n: f64,
    contact_windows: usize,
    lag: InteriorLag1,
    share: VerticalShare,
}

impl FtWindows {
    /// Judges and accumulates one window; returns its `(|mean force|, vibration, contact)`.
    pub fn push(&mut self, chunk: &[[f64; 3]]) -> (f64, f64, bool) {
        let (m, vib) = window_stats(chunk);
        let contact = is_contact(m, vib);
        if contact {
            self.force_sum_n += m;
            self.vibration_sum_n += vib;
            self.contact_windows += 1;
            self.share.push(window_mean(chunk));
        }
        self.lag.push(chunk, contact);
        (m, vib, contact)
    }

    /// Contact windows so far.
    pub fn contact_windows(&self) -> usize {
        self.contact_windows
    }

    /// The statistics over the contact windows, with `window_s` per window (`None`: no contact).
    pub fn episode(&self, window_s: f64) -> Option<FtEpisode> {
        let n = self.contact_windows;
        (n > 0).then(|| FtEpisode {
            force_mean_n: self.force_sum_n / n as f64,
            vibration_rms_n: self.vibration_sum_n / n as f64,
            vibration_lag1: self.lag.value(),
            vertical_share: self.share.value(),
            contact_time_s: n as f64 * window_s,
        })
    }
}

/// Reads one F/T file and computes its contact statistics (`None`: no contact window).
pub fn ft_episode(path: &Path) -> Result<Option<FtEpisode>, DatasetError> {
    let forces = read_forces(path)?;
    let mut windows = FtWindows::default();
    for chunk in forces.chunks_exact(WINDOW) {
        windows.push(chunk);
    }
    Ok(windows.episode(0.1))
}

/// Per specimen, the contact statistics of every F/T file with contact under `root`.
/// Returns an empty map when the root has no `ft_sensor_data/` folder.
pub fn ft_stats(root: &Path) -> Result<BTreeMap<u32, Vec<FtEpisode>>, DatasetError> {
    let dir = root.join(super::layout::FT_DIR);
    let mut out = BTreeMap::new();
    if !dir.is_dir() {
        return Ok(out);
    }
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| DatasetError::Io { path: p, source }
    };
    for e in std::fs::read_dir(&dir).map_err(io(&dir))? {
        let spec_dir = e.map_err(io(&dir))?.path();
        let Some(spec) = spec_dir.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("cut_")).and_then(|n| n.parse::<u32>().ok()) else { continue };
        let mut files: Vec<_> = std::fs::read_dir(&spec_dir).map_err(io(&spec_dir))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "csv")).collect();
        files.sort();
        let mut eps = Vec::new();
        for f in files {
            if let Some(s) = ft_episode(&f)? {
                eps.push(s);
            }
        }
        out.insert(spec, eps);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// Pooled lag-1 autocorrelation over 0.1 s windows of an Ornstein–Uhlenbeck vibration
    /// (correlation time `tau_s`, sampled at the F/T rate) on a slow ramp.
    fn ou_lag1(tau_s: f64, seed: u64) -> f64 {
        let mut rng = StdRng::seed_from_u64(seed);
        let a = if tau_s > 0.0 { (-1.0 / (FT_RATE_HZ * tau_s)).exp() } else { 0.0 };
        let mut x = [0.0; 3];
        let forces: Vec<[f64; 3]> = (0..40_000)
            .map(|t| {
                for v in &mut x {
                    let xi: f64 = StandardNormal.sample(&mut rng);
                    *v = a * *v + (1.0 - a * a).sqrt() * xi;
                }
                let slow = 20.0 + 5.0 * (t as f64 / 400.0).sin();
                [slow + 10.0 * x[0], 0.5 * slow + 10.0 * x[1], 10.0 * x[2]]
            })
            .collect();
        let mut lag = Lag1::default();
        for w in forces.chunks_exact(WINDOW) {
            lag.add(w);
        }
        lag.value().unwrap()
    }

    #[test]
    fn white_vibration_gives_the_window_mean_bias_whatever_the_slow_force() {
        let r = ou_lag1(0.0, 1);
        let bias = -1.0 / (WINDOW as f64 - 1.0);
        assert!((r - bias).abs() < 0.01, "white: {r}, expected {bias}");
    }

    #[test]
    fn slower_vibration_reads_as_larger_lag1() {
        // 5 ms sampling: a 4 ms process keeps e^(−1.25) = 0.29 of itself from sample to sample,
        // a 20 ms one e^(−0.25) = 0.78 (both less the window-mean bias).
        let (fast, mid, slow) = (ou_lag1(0.0005, 2), ou_lag1(0.004, 3), ou_lag1(0.02, 4));
        assert!(fast < 0.0, "0.5 ms: {fast}");
        assert!((0.15..0.29).contains(&mid), "4 ms: {mid}");
        assert!((0.55..0.78).contains(&slow), "20 ms: {slow}");
        assert!(fast < mid && mid < slow);
    }

    #[test]
    fn only_windows_with_contact_on_both_sides_count() {
        // Windows of a flip-flop vibration (lag-1 −19/20) and of a ramp (positive lag-1): only the
        // middle one of three contact windows is interior.
        let flip: Vec<[f64; 3]> = (0..WINDOW).map(|t| [if t % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0]).collect();
        let ramp: Vec<[f64; 3]> = (0..WINDOW).map(|t| [t as f64, 0.0, 0.0]).collect();
        let mut lag = InteriorLag1::default();
        for (w, contact) in [(&ramp, false), (&ramp, true), (&flip, true), (&ramp, true), (&flip, false)] {
            lag.push(w, contact);
        }
        assert!((lag.value().unwrap() + 19.0 / 20.0).abs() < 1e-12, "{:?}", lag.value());
        let mut none = InteriorLag1::default();
        for contact in [true, true, false, true, true] {
            none.push(&flip, contact);
        }
        assert_eq!(none.value(), None, "no window has contact on both sides");
    }

    #[test]
    fn samples_beyond_the_sensors_rated_range_are_counted_on_any_channel_as_recorded_or_divided() {
        let f = [[0.0, 0.0, 0.0], [21.0, 0.0, 0.0], [0.0, -20.5, 0.0], [0.0, 0.0, 59.0], [0.0, 0.0, -61.0], [19.9, 19.9, 59.9], [44.0, 0.0, 0.0]];
        assert_eq!(beyond_rated_range(&f, 1.0), 4);
        assert_eq!(beyond_rated_range(&f, 2.0), 1);
        assert_eq!(beyond_rated_range(&f, 2.5), 0);
    }

    #[test]
    fn a_constant_window_has_no_vibration() {
        let mut lag = Lag1::default();
        lag.add(&vec![[3.0, -2.0, 1.0]; WINDOW]);
        assert_eq!(lag, Lag1::default());
        assert_eq!(lag.value(), None);
    }
}
