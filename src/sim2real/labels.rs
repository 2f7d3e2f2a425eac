//! The label study: on synthetic cuts, where the simulator knows when the blade is in the
//! wood (`contact.csv`), how well does the dataset's heuristic cutting flag agree with it?
//! Precision, recall and F1 of the flag against ground truth, and the lag (in rows) at which
//! the flag agrees best (the flag's trailing rolling window makes it late).

use crate::dataset::Dataset;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Largest lag tried, rows.
pub const MAX_LAG: usize = 4;

/// Agreement of the flag with ground truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// Rows compared.
    pub rows: usize,
    /// Fraction of rows in ground-truth contact.
    pub contact_fraction: f64,
    /// Fraction of rows flagged.
    pub flag_fraction: f64,
    /// Precision of the flag.
    pub precision: f64,
    /// Recall of the flag.
    pub recall: f64,
    /// F1 of the flag.
    pub f1: f64,
    /// Lag (rows the flag is late) with the best F1.
    pub best_lag_rows: usize,
    /// F1 when the flag is shifted back by that lag.
    pub f1_at_best_lag: f64,
}

fn prf(pairs: &[(bool, bool)]) -> (f64, f64, f64) {
    let tp = pairs.iter().filter(|(t, p)| *t && *p).count() as f64;
    let fp = pairs.iter().filter(|(t, p)| !*t && *p).count() as f64;
    let fn_ = pairs.iter().filter(|(t, p)| *t && !*p).count() as f64;
    let precision = if tp + fp > 0.0 { tp / (tp + fp) } else { 0.0 };
    let recall = if tp + fn_ > 0.0 { tp / (tp + fn_) } else { 0.0 };
    let f1 = if 2.0 * tp + fp + fn_ > 0.0 { 2.0 * tp / (2.0 * tp + fp + fn_) } else { 0.0 };
    (precision, recall, f1)
}

/// Agreement over cuts given as `(ground truth, flag)` per row.
pub fn agreement(cuts: &[(Vec<bool>, Vec<bool>)]) -> Agreement {
    let pairs = |lag: usize| -> Vec<(bool, bool)> { cuts.iter().flat_map(|(t, f)| (0..t.len().saturating_sub(lag)).map(move |i| (t[i], f[i + lag]))).collect() };
    let base = pairs(0);
    let (precision, recall, f1) = prf(&base);
    let (best_lag_rows, f1_at_best_lag) = (0..=MAX_LAG).map(|k| (k, prf(&pairs(k)).2)).fold((0, f64::NEG_INFINITY), |b, x| if x.1 > b.1 { x } else { b });
    let n = base.len().max(1) as f64;
    Agreement {
        rows: base.len(),
        contact_fraction: base.iter().filter(|p| p.0).count() as f64 / n,
        flag_fraction: base.iter().filter(|p| p.1).count() as f64 / n,
        precision,
        recall,
        f1,
        best_lag_rows,
        f1_at_best_lag,
    }
}

/// Every cut's ground truth from `contact.csv` with its flag; cuts without one (real cuts) are
/// skipped; a malformed file, or one whose rows are not the joint files', is an error.
pub fn ground_truth(ds: &Dataset) -> Result<BTreeMap<u32, Vec<(Vec<bool>, Vec<bool>)>>, crate::dataset::DatasetError> {
    let mut out: BTreeMap<u32, Vec<(Vec<bool>, Vec<bool>)>> = BTreeMap::new();
    for c in &ds.cuts {
        let Some(rows) = crate::dataset::layout::cut_contact(c)? else { continue };
        out.entry(c.specimen).or_default().push((rows.iter().map(|r| r.contact).collect(), c.cutting.clone()));
    }
    Ok(out)
}

/// Per specimen and overall agreement of a synthetic root.
pub fn study(ds: &Dataset) -> Result<(BTreeMap<u32, Agreement>, Agreement), crate::dataset::DatasetError> {
    let gt = ground_truth(ds)?;
    let all: Vec<(Vec<bool>, Vec<bool>)> = gt.values().flatten().cloned().collect();
    Ok((gt.iter().map(|(s, v)| (*s, agreement(v))).collect(), agreement(&all)))
}

/// The study as a Markdown table.
pub fn markdown(per: &BTreeMap<u32, Agreement>, all: &Agreement) -> String {
    let mut s = String::from("# Heuristic cutting flag vs ground-truth contact (synthetic)\n\n| specimen | rows | contact / flag fraction | precision | recall | F1 | best lag (rows) | F1 at best lag |\n|---|---|---|---|---|---|---|---|\n");
    let row = |name: String, a: &Agreement| {
        format!("| {name} | {} | {:.3} / {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.3} |\n", a.rows, a.contact_fraction, a.flag_fraction, a.precision, a.recall, a.f1, a.best_lag_rows, a.f1_at_best_lag)
    };
    for (k, a) in per {
        s.push_str(&row(format!("cut_{k}"), a));
    }
    s.push_str(&row("all".into(), all));
    let _ = writeln!(s);
    s
}

/// Writes `labels.json` (`per_specimen`, `all`) and `labels.md`.
pub fn write(out: &std::path::Path, per: &BTreeMap<u32, Agreement>, all: &Agreement) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    let json = serde_json::json!({ "per_specimen": per, "all": all });
    crate::io::write_atomic(&out.join("labels.json"), serde_json::to_string_pretty(&json).expect("serialisable").as_bytes())?;
    crate::io::write_atomic(&out.join("labels.md"), markdown(per, all).as_bytes())
}
