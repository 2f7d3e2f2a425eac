//! Sliding windows over cuts: the model input is the last `H` rows of positions, velocities
//! and torques of the six joints (`3·6·H` values), the prediction target is the next row's
//! positions and velocities (`2·6` values), and the labels are those of the window's last row.
//!
//! Layout of one input window, row-major: for each of the `H` steps (oldest first), the 18
//! channels `[position_rad j1..j6, velocity_rad_per_s j1..j6, torque_nm j1..j6]`.
//!
//! The real export drops rows in which every joint is slower than 0.02 rad/s, so consecutive
//! rows can be far more than 0.1 s apart. A window "spans a gap" when any step inside it, or
//! the step to its target, is longer than [`WindowConfig::max_step_s`]; [`GapPolicy`] says
//! whether such windows are kept (the paper's behaviour) or skipped.

use super::loader::{Cut, Dataset, N_JOINTS};
use serde::{Deserialize, Serialize};

/// Channels per step: position, velocity and torque of six joints.
pub const CHANNELS: usize = 3 * N_JOINTS;
/// Prediction target size: next positions and velocities of six joints.
pub const TARGET_DIM: usize = 2 * N_JOINTS;

/// What to do with windows that span a time gap of the export.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GapPolicy {
    /// Keep every window (the paper's behaviour). (default)
    #[default]
    Keep,
    /// Drop windows in which any step, including the one to the target, exceeds `max_step_s`.
    Skip,
}

/// How windows are cut from the dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindowConfig {
    /// History length `H` in rows (10 Hz). (default: 5, see docs/results.md "Window length")
    pub history_steps: usize,
    /// Treatment of windows across export gaps. (default: keep)
    pub gap_policy: GapPolicy,
    /// A step longer than this is a gap, s. (default: 0.15)
    pub max_step_s: f64,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self { history_steps: 5, gap_policy: GapPolicy::Keep, max_step_s: 0.15 }
    }
}

/// A set of windows, with their raw (physical-unit) inputs and targets.
#[derive(Clone, Debug, Default)]
pub struct Windows {
    /// History length `H`.
    pub history_steps: usize,
    /// Raw inputs, `len × (H·18)`, row-major, layout in the module doc.
    pub x: Vec<f64>,
    /// Next-row positions and velocities, `len × 12` (`[position j1..j6, velocity j1..j6]`).
    pub next: Vec<f64>,
    /// Last-row positions and velocities, `len × 12` (the persistence prediction).
    pub last: Vec<f64>,
    /// Cutting flag of the last row.
    pub cutting: Vec<bool>,
    /// Material label.
    pub material: Vec<usize>,
    /// Thickness label.
    pub thickness: Vec<usize>,
    /// Index of the source cut in its dataset.
    pub cut: Vec<usize>,
    /// Specimen number of the source cut.
    pub specimen: Vec<u32>,
    /// Row of the cut at which the window ends.
    pub end_row: Vec<usize>,
    /// Whether the window spans an export gap.
    pub spans_gap: Vec<bool>,
}

impl Windows {
    /// Number of windows.
    pub fn len(&self) -> usize {
        self.cutting.len()
    }

    /// True when there are no windows.
    pub fn is_empty(&self) -> bool {
        self.cutting.is_empty()
    }

    /// Input size `H·18`.
    pub fn input_dim(&self) -> usize {
        self.history_steps * CHANNELS
    }

    /// Labels of one task, as class indices.
    pub fn labels(&self, task: super::labels::Task) -> Vec<usize> {
        use super::labels::Task;
        match task {
            Task::Cutting => self.cutting.iter().map(|&c| c as usize).collect(),
            Task::Material => self.material.clone(),
            Task::Thickness => self.thickness.clone(),
        }
    }

    /// The windows at `idx`, in that order.
    pub fn subset(&self, idx: &[usize]) -> Windows {
        let d = self.input_dim();
        let mut out = Windows { history_steps: self.history_steps, ..Default::default() };
        for &i in idx {
            out.x.extend_from_slice(&self.x[i * d..(i + 1) * d]);
            out.next.extend_from_slice(&self.next[i * TARGET_DIM..(i + 1) * TARGET_DIM]);
            out.last.extend_from_slice(&self.last[i * TARGET_DIM..(i + 1) * TARGET_DIM]);
            out.cutting.push(self.cutting[i]);
            out.material.push(self.material[i]);
            out.thickness.push(self.thickness[i]);
            out.cut.push(self.cut[i]);
            out.specimen.push(self.specimen[i]);
            out.end_row.push(self.end_row[i]);
            out.spans_gap.push(self.spans_gap[i]);
        }
        out
    }

    /// Appends every window of `other` (same history length).
    pub fn append(&mut self, other: Windows) {
        debug_assert_eq!(self.history_steps, other.history_steps);
        self.x.extend(other.x);
        self.next.extend(other.next);
        self.last.extend(other.last);
        self.cutting.extend(other.cutting);
        self.material.extend(other.material);
        self.thickness.extend(other.thickness);
        self.cut.extend(other.cut);
        self.specimen.extend(other.specimen);
        self.end_row.extend(other.end_row);
        self.spans_gap.extend(other.spans_gap);
    }

    /// Fraction of windows spanning an export gap.
    pub fn gap_fraction(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        self.spans_gap.iter().filter(|&&g| g).count() as f64 / self.len() as f64
    }
}

/// One row's 18 channels (position, velocity, torque of the six joints).
pub fn channels(cut: &Cut, row: usize) -> [f64; CHANNELS] {
    let mut c = [0.0; CHANNELS];
    c[..N_JOINTS].copy_from_slice(&cut.position_rad[row]);
    c[N_JOINTS..2 * N_JOINTS].copy_from_slice(&cut.velocity_rad_per_s[row]);
    c[2 * N_JOINTS..].copy_from_slice(&cut.torque_nm[row]);
    c
}

/// Cuts every window of every cut of `dataset`. A cut with fewer than `H + 1` rows yields none.
pub fn make_windows(dataset: &Dataset, cfg: &WindowConfig) -> Windows {
    let h = cfg.history_steps.max(1);
    let mut w = Windows { history_steps: h, ..Default::default() };
    for (ci, cut) in dataset.cuts.iter().enumerate() {
        let n = cut.len();
        if n < h + 1 {
            continue;
        }
        for end in (h - 1)..(n - 1) {
            let start = end + 1 - h;
            let gap = (start + 1..=end + 1).any(|r| cut.time_s[r] - cut.time_s[r - 1] > cfg.max_step_s);
            if gap && cfg.gap_policy == GapPolicy::Skip {
                continue;
            }
            for r in start..=end {
                w.x.extend_from_slice(&channels(cut, r));
            }
            w.next.extend_from_slice(&cut.position_rad[end + 1]);
            w.next.extend_from_slice(&cut.velocity_rad_per_s[end + 1]);
            w.last.extend_from_slice(&cut.position_rad[end]);
            w.last.extend_from_slice(&cut.velocity_rad_per_s[end]);
            w.cutting.push(cut.cutting[end]);
            w.material.push(cut.material);
            w.thickness.push(cut.thickness);
            w.cut.push(ci);
            w.specimen.push(cut.specimen);
            w.end_row.push(end);
            w.spans_gap.push(gap);
        }
    }
    w
}
