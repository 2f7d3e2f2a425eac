//! Real contact labels from the fixture's F/T sensor (LVL cuts): the F/T log aligned to the cut
//! by the blade force estimated from the joint torques (`blade_force::align`, one time offset
//! per cut, its quality the normalised cross-correlation), then each joint-state row labelled
//! contact when its aligned 0.1 s F/T window is contact by the dataset's F/T rule (mean |F| > 3 N
//! and vibration > 1.5 N, `dataset::ft::is_contact`). Cuts whose alignment is poor (NCC below
//! `align::MIN_NCC`) are listed and get no labels.

use crate::dataset::Dataset;
use crate::sim2real::blade_force::{self, align, estimator::BladeForceEstimator, ForceError};
use serde::{Deserialize, Serialize};

/// The F/T labels of one cut.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FtLabels {
    /// `cut_C_R`.
    pub cut: String,
    /// Index of the cut in its dataset.
    #[serde(skip)]
    pub index: usize,
    /// Cut time of the F/T log's start, s.
    pub offset_s: f64,
    /// Normalised cross-correlation of the alignment.
    pub ncc: f64,
    /// Whether the labels are used (NCC ≥ `align::MIN_NCC`).
    pub used: bool,
    /// Contact per row.
    #[serde(skip)]
    pub contact: Vec<bool>,
    /// The aligned F/T |mean force| per row, N (NaN where the log does not cover the row).
    #[serde(skip)]
    pub ft_force_n: Vec<f64>,
}

/// The F/T labels of every cut of `ds` that has an F/T log with contact in it.
pub fn ft_labels(est: &BladeForceEstimator, ds: &Dataset) -> Result<Vec<FtLabels>, ForceError> {
    ft_labels_of(ds, &blade_force::estimate_root(est, ds).0)
}

/// [`ft_labels`] from the root's force estimate already made (`blade_force::report`'s).
pub fn ft_labels_of(ds: &Dataset, forces: &[blade_force::CutForce]) -> Result<Vec<FtLabels>, ForceError> {
    let mut out = Vec::new();
    for (index, f) in forces.iter().enumerate() {
        let Some((al, w)) = blade_force::ft_alignment(&ds.root, f)? else { continue };
        let at: Vec<Option<usize>> = f.time_s.iter().map(|&t| align::window_at(&al, w.len(), t)).collect();
        out.push(FtLabels {
            cut: f.name.clone(),
            index,
            offset_s: al.offset_s,
            ncc: al.ncc,
            used: al.ncc >= align::MIN_NCC,
            contact: at.iter().map(|k| k.is_some_and(|k| align::is_contact(&w[k]))).collect(),
            ft_force_n: at.iter().map(|k| k.map_or(f64::NAN, |k| w[k].0)).collect(),
        });
    }
    Ok(out)
}

/// `time_s,contact,ft_force_n`, one line per joint-state row.
pub fn csv(time_s: &[f64], l: &FtLabels) -> String {
    let mut s = String::from("time_s,contact,ft_force_n\n");
    for ((t, c), f) in time_s.iter().zip(&l.contact).zip(&l.ft_force_n) {
        s.push_str(&format!("{t},{},{}\n", *c as u8, if f.is_finite() { format!("{f:.3}") } else { String::new() }));
    }
    s
}
