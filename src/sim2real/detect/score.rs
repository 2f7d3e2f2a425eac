//! Scoring a detector against a reference labelling: precision, recall and F1 over rows, and the
//! onset delay of each reference contact event (the detector's nearest event onset within
//! [`ONSET_WINDOW_S`]; events it never flags in that window are counted as missed).

use crate::eval::uncertainty::{ci95, Interval};
use crate::sim2real::blade_force::event_onsets;
use serde::{Deserialize, Serialize};

/// A detector onset further than this from a reference onset does not match it, s.
pub const ONSET_WINDOW_S: f64 = 1.0;

/// Row counts of one comparison.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// False negatives.
    pub fn_: usize,
    /// True negatives.
    pub tn: usize,
}

impl Counts {
    /// Adds the rows of one cut.
    pub fn add(&mut self, truth: &[bool], pred: &[bool]) {
        for (t, p) in truth.iter().zip(pred) {
            match (t, p) {
                (true, true) => self.tp += 1,
                (false, true) => self.fp += 1,
                (true, false) => self.fn_ += 1,
                (false, false) => self.tn += 1,
            }
        }
    }

    /// Precision (0 when nothing is predicted).
    pub fn precision(&self) -> f64 {
        if self.tp + self.fp > 0 {
            self.tp as f64 / (self.tp + self.fp) as f64
        } else {
            0.0
        }
    }

    /// Recall (0 when nothing is true).
    pub fn recall(&self) -> f64 {
        if self.tp + self.fn_ > 0 {
            self.tp as f64 / (self.tp + self.fn_) as f64
        } else {
            0.0
        }
    }

    /// F1 of the positive class.
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        }
    }
}

/// Onset delays (detector − reference, s) of the reference events of one cut that the detector
/// matches, and the number it misses. Events are runs merged like the blade-force events.
pub fn onset_delays(time_s: &[f64], truth: &[bool], pred: &[bool]) -> (Vec<f64>, usize) {
    let det = event_onsets(time_s, pred);
    let mut delays = Vec::new();
    let mut missed = 0;
    for t in event_onsets(time_s, truth) {
        match det.iter().map(|d| d - t).filter(|d| d.abs() <= ONSET_WINDOW_S).min_by(|a, b| a.abs().total_cmp(&b.abs())) {
            Some(d) => delays.push(d),
            None => missed += 1,
        }
    }
    (delays, missed)
}

/// The scores of one detector on a set of cuts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Score {
    /// Cuts scored.
    pub cuts: usize,
    /// Rows scored.
    pub rows: usize,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// 95 % bootstrap interval of the F1, resampling whole cuts (1,000 replicates, seed 0).
    pub f1_ci95: Interval,
    /// Reference contact events.
    pub events: usize,
    /// Events the detector never flags within [`ONSET_WINDOW_S`].
    pub missed_events: usize,
    /// Median onset delay of the matched events, s.
    pub onset_delay_median_s: f64,
    /// Mean |onset delay|, s.
    pub onset_delay_mean_abs_s: f64,
}

/// Scores `pred` against `truth` over cuts `(time, truth, pred)`.
pub fn score(cuts: &[(&[f64], &[bool], &[bool])]) -> Score {
    let mut c = Counts::default();
    let mut per_cut = Vec::with_capacity(cuts.len());
    let mut delays = Vec::new();
    let mut missed = 0;
    for (t, truth, pred) in cuts {
        let mut one = Counts::default();
        one.add(truth, pred);
        per_cut.push(one);
        (c.tp, c.fp, c.fn_, c.tn) = (c.tp + one.tp, c.fp + one.fp, c.fn_ + one.fn_, c.tn + one.tn);
        let (d, m) = onset_delays(t, truth, pred);
        delays.extend(d);
        missed += m;
    }
    let mut sorted = delays.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.is_empty() {
        f64::NAN
    } else if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    Score {
        cuts: cuts.len(),
        rows: c.tp + c.fp + c.fn_ + c.tn,
        precision: c.precision(),
        recall: c.recall(),
        f1: c.f1(),
        f1_ci95: ci95(cuts.len(), 0, |pick| pooled_f1(&per_cut, pick)),
        events: delays.len() + missed,
        missed_events: missed,
        onset_delay_median_s: median,
        onset_delay_mean_abs_s: if delays.is_empty() { f64::NAN } else { delays.iter().map(|d| d.abs()).sum::<f64>() / delays.len() as f64 },
    }
}

/// A paired difference of F1 between two detectors on the same cuts, with its 95 % bootstrap
/// interval (both detectors scored on the same resampled cuts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairedDelta {
    /// F1(a) − F1(b) on all cuts.
    pub delta: f64,
    /// Its 95 % interval over cuts.
    pub ci95: Interval,
}

/// F1(`a`) − F1(`b`), each a list of `(truth, pred)` over the same cuts in the same order.
pub fn paired_f1_delta(a: &[(&[bool], &[bool])], b: &[(&[bool], &[bool])]) -> PairedDelta {
    let counts = |v: &[(&[bool], &[bool])]| {
        v.iter()
            .map(|(t, p)| {
                let mut c = Counts::default();
                c.add(t, p);
                c
            })
            .collect::<Vec<_>>()
    };
    let (ca, cb) = (counts(a), counts(b));
    let all: Vec<usize> = (0..ca.len().min(cb.len())).collect();
    PairedDelta { delta: pooled_f1(&ca, &all) - pooled_f1(&cb, &all), ci95: ci95(all.len(), 0, |pick| pooled_f1(&ca, pick) - pooled_f1(&cb, pick)) }
}

/// The F1 of the rows of the cuts `pick` (with repeats) pooled.
fn pooled_f1(per_cut: &[Counts], pick: &[usize]) -> f64 {
    let mut s = Counts::default();
    for &i in pick {
        let o = per_cut[i];
        (s.tp, s.fp, s.fn_, s.tn) = (s.tp + o.tp, s.fp + o.fp, s.fn_ + o.fn_, s.tn + o.tn);
    }
    s.f1()
}
