//! Aligning the fixture's F/T log (about 200 Hz, its own clock, started before the robot's)
//! to a cut's 10 Hz joint states, by the force itself: the F/T force of each 0.1 s window
//! against the torque-estimated force, resampled on a 0.1 s grid of the cut's time, at the
//! offset of largest normalised cross-correlation (NCC). The NCC is the alignment's quality:
//! a cut whose best NCC is below [`MIN_NCC`] is reported and not used.

use crate::dataset::ft;

/// Alignments with a lower normalised cross-correlation are not used.
pub const MIN_NCC: f64 = 0.5;
/// Windows the two series must share at the chosen offset.
const MIN_OVERLAP: usize = 30;
/// Grid step, s (the F/T window length).
pub const STEP_S: f64 = 0.1;

/// The F/T windows of one file mapped onto a cut.
#[derive(Clone, Debug, PartialEq)]
pub struct Alignment {
    /// Cut time of the F/T file's first sample, s (`t_cut = t_ft + offset_s`).
    pub offset_s: f64,
    /// Normalised cross-correlation at that offset.
    pub ncc: f64,
}

/// F/T windows as `(|mean force|, vibration)`, the output of [`ft::windows`].
pub type FtWindows = Vec<(f64, f64)>;

fn interp(t: &[f64], v: &[f64], x: f64) -> f64 {
    let i = t.partition_point(|&ti| ti <= x);
    if i == 0 {
        return v[0];
    }
    if i >= t.len() {
        return v[t.len() - 1];
    }
    let (t0, t1) = (t[i - 1], t[i]);
    let w = if t1 > t0 { (x - t0) / (t1 - t0) } else { 0.0 };
    v[i - 1] + w * (v[i] - v[i - 1])
}

/// `(start, values)`: the estimated force magnitude resampled at `start + k·STEP_S`.
pub fn resample(time_s: &[f64], magnitude_n: &[f64]) -> (f64, Vec<f64>) {
    if time_s.is_empty() {
        return (0.0, Vec::new());
    }
    let (t0, t1) = (time_s[0], time_s[time_s.len() - 1]);
    let n = ((t1 - t0) / STEP_S).floor() as usize + 1;
    (t0, (0..n).map(|k| interp(time_s, magnitude_n, t0 + k as f64 * STEP_S)).collect())
}

/// The offset that best aligns the F/T windows `ft_windows` with the estimated force
/// `magnitude_n` at the cut's `time_s`; `None` when no offset overlaps enough windows or
/// either series is constant. The F/T file's strongest window must land inside the cut.
pub fn align(ft_windows: &[(f64, f64)], time_s: &[f64], magnitude_n: &[f64]) -> Option<Alignment> {
    let (start, est) = resample(time_s, magnitude_n);
    let ftm: Vec<f64> = ft_windows.iter().map(|w| w.0).collect();
    let peak = ftm.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i)?;
    let (nf, ne) = (ftm.len() as isize, est.len() as isize);
    let mut best: Option<(f64, isize)> = None;
    // Window w of the F/T file sits at grid index w + lag.
    for lag in (-nf + 1)..ne {
        let p = peak as isize + lag;
        if p < 0 || p >= ne {
            continue;
        }
        let lo = 0.max(-lag);
        let hi = nf.min(ne - lag);
        if hi - lo < MIN_OVERLAP as isize {
            continue;
        }
        let a = &ftm[lo as usize..hi as usize];
        let b = &est[(lo + lag) as usize..(hi + lag) as usize];
        let c = crate::eval::metrics::pearson(a, b);
        if c.is_finite() && best.is_none_or(|(bc, _)| c > bc) {
            best = Some((c, lag));
        }
    }
    best.map(|(c, lag)| Alignment { offset_s: start + lag as f64 * STEP_S, ncc: c })
}

/// The F/T window that covers cut time `t` under `al` (index into the windows), if any.
pub fn window_at(al: &Alignment, n_windows: usize, t: f64) -> Option<usize> {
    let k = ((t - al.offset_s) / STEP_S).round();
    (k >= 0.0 && (k as usize) < n_windows).then_some(k as usize)
}

/// Whether an F/T window is contact (the dataset F/T rule, [`ft::is_contact`]).
pub fn is_contact(w: &(f64, f64)) -> bool {
    ft::is_contact(w.0, w.1)
}
