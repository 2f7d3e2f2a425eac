//! `cutbench forces`: the blade force of every cut of a root, real or synthetic, estimated
//! from its joint torques ([`estimator`]: `τ − τ_model = J_vᵀ F` with the free-motion torque
//! model of `cutbench identify`), checked against what the root knows:
//!
//! * a **real root with F/T files** (LVL): each F/T log is aligned to its cut ([`align`]); the
//!   one scale between the torque-estimated and the F/T force is fitted on the cuts of odd
//!   repetitions and the estimate is scored on the cuts of even repetitions (level on the F/T
//!   contact windows, correlation, onset delay of each contact);
//! * a **synthetic root** (`contact.csv`): the estimate against the simulator's true force on
//!   the blade (the F/T-equivalent 0.1 s mean), with no scale fitted;
//! * every root: per specimen, the mean estimated force on the rows the heuristic flags as
//!   cutting, and per mm of thickness — the force of the solid woods, which no sensor measured.
//!
//! Output: `OUT/forces/cut_C_R.csv` (`time_s,fx_n,fy_n,fz_n,force_n`, one row per joint-state
//! row, the force the blade exerts on the wood in the robot's base frame, unscaled),
//! `OUT/forces.json`, `OUT/forces.md` and figures.

pub mod align;
pub mod estimator;

use crate::dataset::labels::{MATERIALS, THICKNESS_M, THICKNESS_NAMES};
use crate::dataset::{Cut, Dataset, DatasetError};
use crate::eval::metrics::{median, pearson};
use crate::plot::{self, BarGroup, Panel, Trace};
use crate::robot::{Dynamics, Kinematics};
use crate::sim::generate::Plan;
use crate::sim::scenario::IdentifiedRef;
use align::Alignment;
use estimator::{norm, BladeForceEstimator};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A force estimate above this (N, on the F/T scale) starts a contact event for the onset check.
pub const ONSET_THRESHOLD_N: f64 = 3.0;
/// Contact events of the estimate: rows whose unscaled estimate exceeds this (N, about three
/// times the free-motion floor), runs closer than [`EVENT_GAP_ROWS`] merged, runs shorter than
/// [`EVENT_MIN_ROWS`] dropped. On the real LVL cuts this reproduces the F/T's events per cut
/// and contact time (forces.md).
pub const EVENT_THRESHOLD_N: f64 = 2.5;
/// Runs of contact rows separated by at most this many rows are one event.
pub const EVENT_GAP_ROWS: usize = 2;
/// Shortest event, rows.
pub const EVENT_MIN_ROWS: usize = 2;

/// `[start, end)` row ranges of the runs of `on`, gaps of at most [`EVENT_GAP_ROWS`] merged,
/// runs shorter than [`EVENT_MIN_ROWS`] dropped.
pub fn events(on: &[bool]) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut i = 0;
    while i < on.len() {
        if !on[i] {
            i += 1;
            continue;
        }
        let j = (i..on.len()).find(|&j| !on[j]).unwrap_or(on.len());
        match runs.last_mut() {
            Some(last) if i - last.1 <= EVENT_GAP_ROWS => last.1 = j,
            _ => runs.push((i, j)),
        }
        i = j;
    }
    runs.retain(|(a, b)| b - a >= EVENT_MIN_ROWS);
    runs
}

/// Onsets (cut time, s) of the [`events`] of `on`.
pub fn event_onsets(time_s: &[f64], on: &[bool]) -> Vec<f64> {
    events(on).into_iter().map(|(a, _)| time_s[a]).collect()
}

/// Contact events of a group of cuts, from the estimate.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EventStats {
    /// Events per cut.
    pub per_cut: f64,
    /// Contact time per cut (rows in events × their spacing), s.
    pub contact_time_per_cut_s: f64,
    /// Mean event duration, s.
    pub duration_mean_s: f64,
    /// Mean unscaled estimate over event rows, N.
    pub force_mean_n: f64,
    /// Mean over events of the largest unscaled estimate, N.
    pub peak_mean_n: f64,
}

/// The events of `cuts` by the estimate.
pub fn event_stats(cuts: &[&CutForce]) -> EventStats {
    let (mut n, mut time, mut fsum, mut frows, mut peaks) = (0usize, 0.0, 0.0, 0usize, 0.0);
    for c in cuts {
        let m = c.magnitude_n();
        let on: Vec<bool> = m.iter().map(|v| *v > EVENT_THRESHOLD_N).collect();
        for (a, b) in events(&on) {
            n += 1;
            let dt = if b < c.time_s.len() { c.time_s[b] - c.time_s[a] } else { c.time_s[b - 1] - c.time_s[a] + 0.1 };
            time += dt;
            fsum += m[a..b].iter().sum::<f64>();
            frows += b - a;
            peaks += m[a..b].iter().copied().fold(0.0, f64::max);
        }
    }
    let k = cuts.len().max(1) as f64;
    EventStats {
        per_cut: n as f64 / k,
        contact_time_per_cut_s: time / k,
        duration_mean_s: if n > 0 { time / n as f64 } else { f64::NAN },
        force_mean_n: if frows > 0 { fsum / frows as f64 } else { f64::NAN },
        peak_mean_n: if n > 0 { peaks / n as f64 } else { f64::NAN },
    }
}

/// Why the force estimate failed.
#[derive(Debug, thiserror::Error)]
pub enum ForceError {
    /// The root could not be read.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The scenario (robot, identified model) could not be loaded.
    #[error(transparent)]
    Scenario(#[from] crate::sim::plan::PlanError),
    /// The scenario names no identified arm, so there is no torque model.
    #[error("{path}: the scenario names no identified arm ([controller] identified = \"…\"); the force estimate needs its free-motion torque model")]
    NoTorqueModel {
        /// The scenario.
        path: PathBuf,
    },
    /// The robot model failed.
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    /// Writing the output failed.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
}

/// What to estimate.
#[derive(Clone, Debug)]
pub struct ForcesArgs {
    /// The dataset root (real or synthetic).
    pub root: PathBuf,
    /// The scenario whose robot and identified arm are used.
    pub scenario: PathBuf,
}

/// The estimated force of one cut.
#[derive(Clone, Debug, PartialEq)]
pub struct CutForce {
    /// `cut_C_R`.
    pub name: String,
    /// Specimen.
    pub specimen: u32,
    /// Repetition.
    pub repetition: u32,
    /// Row times, s.
    pub time_s: Vec<f64>,
    /// Force on the wood per row (base frame), N, unscaled.
    pub force_n: Vec<[f64; 3]>,
    /// The dataset's cutting flag per row.
    pub flagged: Vec<bool>,
    /// Free-motion rows.
    pub free: Vec<bool>,
}

impl CutForce {
    /// |F| per row, N.
    pub fn magnitude_n(&self) -> Vec<f64> {
        self.force_n.iter().map(norm).collect()
    }
}

/// The F/T check of one cut.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FtCut {
    /// `cut_C_R`.
    pub cut: String,
    /// Used to fit the scale (odd repetition) or held out.
    pub fitted: bool,
    /// Cut time of the F/T file's start, s (None: not aligned).
    pub offset_s: Option<f64>,
    /// Normalised cross-correlation at the offset (the alignment's quality).
    pub ncc: f64,
    /// Whether the alignment is used (NCC ≥ [`align::MIN_NCC`]).
    pub aligned: bool,
    /// Rows whose F/T window is contact.
    pub contact_rows: usize,
    /// Mean F/T |F| on those rows, N.
    pub ft_mean_n: f64,
    /// Mean unscaled estimate on those rows, N.
    pub estimate_mean_n: f64,
    /// Per contact event of the F/T: (estimate onset − F/T onset), s; events the estimate never
    /// reaches are left out.
    pub onset_delay_s: Vec<f64>,
    /// Contact events of the F/T (its contact windows on the cut's rows, same merging rule).
    pub ft_events: usize,
    /// Contact events of the estimate ([`events`]).
    pub estimate_events: usize,
}

/// The scale between the torque estimate and the F/T force.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    /// F/T force = `value` × unscaled estimate (ratio of the sums over the F/T contact rows of
    /// the fitting cuts).
    pub value: f64,
    /// Cuts it was fitted on.
    pub cuts: usize,
    /// Rows.
    pub rows: usize,
}

/// The held-out F/T check of one specimen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpecimenFt {
    /// Held-out cuts aligned (and not).
    pub cuts_aligned: usize,
    /// Held-out cuts whose alignment failed.
    pub cuts_not_aligned: usize,
    /// Mean F/T |F| on the F/T contact rows, N.
    pub ft_mean_n: f64,
    /// Mean unscaled estimate on those rows, N.
    pub estimate_mean_n: f64,
    /// Mean scaled estimate on those rows, N.
    pub scaled_mean_n: f64,
    /// (scaled − F/T) / F/T, %.
    pub level_error_pct: f64,
    /// Median alignment NCC (the correlation of the two forces over the cut).
    pub ncc_median: f64,
    /// Median onset delay over contact events, s.
    pub onset_delay_median_s: f64,
    /// Mean |onset delay|, s.
    pub onset_delay_mean_abs_s: f64,
    /// Contact events with an onset.
    pub events: usize,
    /// F/T contact events per aligned cut.
    pub ft_events_per_cut: f64,
    /// Estimate contact events per aligned cut.
    pub estimate_events_per_cut: f64,
}

/// The estimate against the simulator's truth for one specimen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpecimenTruth {
    /// Cuts with a `contact.csv`.
    pub cuts: usize,
    /// Rows in contact.
    pub contact_rows: usize,
    /// Mean true |F| (F/T-equivalent 0.1 s mean) on contact rows, N.
    pub truth_mean_n: f64,
    /// Mean unscaled estimate on those rows, N.
    pub estimate_mean_n: f64,
    /// (estimate − truth) / truth, %.
    pub level_error_pct: f64,
    /// Pearson correlation of estimate and truth over every row.
    pub correlation: f64,
}

/// Per specimen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpecimenForce {
    /// Specimen number.
    pub specimen: u32,
    /// Material name.
    pub material: String,
    /// Thickness name.
    pub thickness: String,
    /// Cuts.
    pub cuts: usize,
    /// Rows flagged cutting.
    pub flagged_rows: usize,
    /// Mean unscaled estimate on flagged rows, N.
    pub flagged_mean_n: f64,
    /// Mean force vector on the wood over flagged rows, base frame (x, y, z), unscaled, N: its
    /// direction — the simulated contact force is horizontal, the real one is not.
    #[serde(default)]
    pub flagged_mean_vector_n: [f64; 3],
    /// The same on the F/T scale (× the scale; equal to the unscaled one when none was fitted).
    pub flagged_scaled_mean_n: f64,
    /// Scaled, per mm of thickness, N/mm.
    pub flagged_scaled_per_mm_n: f64,
    /// Mean unscaled estimate on free rows (the estimate's floor), N.
    pub free_mean_n: f64,
    /// Contact events by the estimate.
    pub events: EventStats,
    /// Held-out F/T check (specimens with F/T files).
    pub ft: Option<SpecimenFt>,
    /// Against the simulator's truth (synthetic roots).
    pub truth: Option<SpecimenTruth>,
}

/// The whole estimate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceReport {
    /// The root.
    pub root: PathBuf,
    /// The torque model used (the identified file's provenance line).
    pub torque_model: String,
    /// Per-joint residual scale in free motion (the weights' inverse), N·m.
    pub sigma_nm: [f64; 6],
    /// The scale fitted on the F/T files (None: the root has none).
    pub scale: Option<Scale>,
    /// The same scale with the force from joints 1–3 alone.
    pub scale_shoulder_elbow: Option<f64>,
    /// Per cut with an F/T file.
    pub ft_cuts: Vec<FtCut>,
    /// Per specimen.
    pub specimens: Vec<SpecimenForce>,
    /// The held-out F/T check over every specimen with F/T files.
    pub ft_held_out: Option<SpecimenFt>,
    /// The F/T logs with contact against the sensor's rated range, as recorded and at the force
    /// the joint torques carry (None: no scale fitted).
    #[serde(default)]
    pub ft_rated_range: Option<RatedRange>,
}

/// F/T samples beyond the sensor's rated (calibrated) range ([`crate::dataset::ft::RATED_RANGE_N`])
/// over the logs with contact: as recorded, and divided by the fitted scale. The sensor still
/// reports loads beyond that range (its overload limits lie far higher), so this alone does not
/// show a reading wrong; it shows how far the logs leave the calibrated range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RatedRange {
    /// Logs checked (those with contact).
    pub files: usize,
    /// Samples in them.
    pub samples: usize,
    /// Samples beyond the range as recorded, and the logs with any.
    pub beyond_as_recorded: (usize, usize),
    /// The same with every reading divided by the scale.
    pub beyond_at_scale: (usize, usize),
    /// The scale used, F/T over estimate.
    pub scale: f64,
}

impl RatedRange {
    fn of(logs: &[Vec<[f64; 3]>], scale: f64) -> RatedRange {
        let count = |div: f64| {
            let n: Vec<usize> = logs.iter().map(|l| crate::dataset::ft::beyond_rated_range(l, div)).collect();
            (n.iter().sum(), n.iter().filter(|&&c| c > 0).count())
        };
        RatedRange { files: logs.len(), samples: logs.iter().map(Vec::len).sum(), beyond_as_recorded: count(1.0), beyond_at_scale: count(scale), scale }
    }
}

/// The estimator of a scenario's robot and identified arm.
pub fn estimator_for(scenario: &Path) -> Result<(BladeForceEstimator, String), ForceError> {
    let plan = Plan::load(scenario, None)?;
    let Some(m) = plan.scenario.controller.identified.as_ref().and_then(IdentifiedRef::model) else {
        return Err(ForceError::NoTorqueModel { path: scenario.to_path_buf() });
    };
    let dynamics = Dynamics::new(&plan.robot)?;
    let kinematics = Kinematics::new(&plan.robot)?;
    Ok((BladeForceEstimator::new(dynamics, kinematics, m.torque.clone()), m.provenance.produced_by.clone()))
}

/// Estimates every cut of `ds`: the forces and the residual scale used as weights.
pub fn estimate_root(est: &BladeForceEstimator, ds: &Dataset) -> (Vec<CutForce>, [f64; 6]) {
    let res: Vec<_> = ds.cuts.iter().map(|c| est.residuals(c)).collect();
    let sigma = estimator::residual_sigma(&res);
    let forces = ds
        .cuts
        .iter()
        .zip(&res)
        .map(|(c, r)| CutForce {
            name: c.name(),
            specimen: c.specimen,
            repetition: c.repetition,
            time_s: c.time_s.clone(),
            force_n: c.position_rad.iter().zip(&r.residual_nm).map(|(q, x)| est.force_from_residual(q, x, &sigma)).collect(),
            flagged: c.cutting.clone(),
            free: r.free.clone(),
        })
        .collect();
    (forces, sigma)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n > 0 {
        s / n as f64
    } else {
        f64::NAN
    }
}

/// The F/T file of a cut, if the root has one.
fn ft_path(root: &Path, f: &CutForce) -> PathBuf {
    crate::dataset::layout::ft_path(root, f.specimen, f.repetition)
}

/// The 0.1 s windows of a cut's F/T log, or None when the root has no F/T file for the cut or
/// the file holds no contact window (no cutting force in it: the solid woods' files).
fn ft_windows_of(root: &Path, f: &CutForce) -> Result<Option<Vec<(f64, f64)>>, ForceError> {
    Ok(ft_log_of(root, f)?.map(|(_, w)| w))
}

/// A cut's F/T log with contact: its samples as recorded and the 0.1 s windows of the
/// bias-removed ones.
fn ft_log_of(root: &Path, f: &CutForce) -> Result<Option<(Vec<[f64; 3]>, Vec<(f64, f64)>)>, ForceError> {
    let p = ft_path(root, f);
    if !p.is_file() {
        return Ok(None);
    }
    let raw = crate::dataset::ft::read_raw_forces(&p)?;
    let mut unbiased = raw.clone();
    crate::dataset::ft::remove_bias(&mut unbiased);
    let w = crate::dataset::ft::windows(&unbiased);
    Ok(w.iter().any(align::is_contact).then_some((raw, w)))
}

/// The F/T log of a cut aligned to it: `(alignment, windows)`, or None when there is no log
/// with contact ([`ft_windows_of`]) or no alignment. The alignment's NCC says whether to use
/// it ([`align::MIN_NCC`]).
pub fn ft_alignment(root: &Path, f: &CutForce) -> Result<Option<(Alignment, Vec<(f64, f64)>)>, ForceError> {
    Ok(ft_windows_of(root, f)?.and_then(|w| align::align(&w, &f.time_s, &f.magnitude_n()).map(|a| (a, w))))
}

/// Onsets (cut time, s) of runs of `active` rows.
pub fn onsets(time_s: &[f64], active: &[bool]) -> Vec<f64> {
    (0..active.len()).filter(|&i| active[i] && (i == 0 || !active[i - 1])).map(|i| time_s[i]).collect()
}

/// Measures one cut's F/T windows, aligned by `al`, against the unscaled estimate (onsets with
/// the estimate scaled by `scale`).
fn check_ft(f: &CutForce, windows: &[(f64, f64)], al: Option<&Alignment>, scale: f64) -> FtCut {
    let mag = f.magnitude_n();
    let mut out = FtCut {
        cut: f.name.clone(),
        fitted: f.repetition % 2 == 1,
        offset_s: al.as_ref().map(|a| a.offset_s),
        ncc: al.as_ref().map_or(f64::NAN, |a| a.ncc),
        aligned: false,
        contact_rows: 0,
        ft_mean_n: f64::NAN,
        estimate_mean_n: f64::NAN,
        onset_delay_s: Vec::new(),
        ft_events: 0,
        estimate_events: 0,
    };
    let Some(a) = al.filter(|a| a.ncc >= align::MIN_NCC) else { return out };
    out.aligned = true;
    let ft_contact: Vec<bool> = f.time_s.iter().map(|&t| align::window_at(a, windows.len(), t).is_some_and(|k| align::is_contact(&windows[k]))).collect();
    let pairs: Vec<(f64, f64)> = f.time_s.iter().zip(&mag).zip(&ft_contact).filter(|(_, c)| **c).filter_map(|((&t, &m), _)| align::window_at(a, windows.len(), t).map(|k| (windows[k].0, m))).collect();
    out.contact_rows = pairs.len();
    out.ft_events = events(&ft_contact).len();
    out.estimate_events = events(&mag.iter().map(|v| *v > EVENT_THRESHOLD_N).collect::<Vec<_>>()).len();
    out.ft_mean_n = mean(pairs.iter().map(|p| p.0));
    out.estimate_mean_n = mean(pairs.iter().map(|p| p.1));
    // Onsets: each F/T contact event against the first estimate onset within ±1 s of it.
    let est_active: Vec<bool> = (0..mag.len()).map(|i| scale * mag[i] > ONSET_THRESHOLD_N && (i + 1 >= mag.len() || scale * mag[i + 1] > ONSET_THRESHOLD_N)).collect();
    let est_on = onsets(&f.time_s, &est_active);
    for t in onsets(&f.time_s, &ft_contact) {
        if let Some(d) = est_on.iter().map(|e| e - t).filter(|d| d.abs() <= 1.0).min_by(|a, b| a.abs().total_cmp(&b.abs())) {
            out.onset_delay_s.push(d);
        }
    }
    out
}

/// The contact truth of a synthetic cut (`contact.csv`): `(contact, F/T-equivalent |F|)` per
/// row, or None when the cut has none (a real root); an error when it does not match the rows.
fn truth(cut: &Cut) -> Result<Option<Vec<(bool, f64)>>, DatasetError> {
    Ok(crate::dataset::layout::cut_contact(cut)?.map(|rows| rows.iter().map(|r| (r.contact, r.ft_force_n)).collect()))
}

/// The held-out F/T check over `held` cuts, the estimate scaled by `s`.
fn summarise_ft(held: &[&FtCut], s: f64) -> SpecimenFt {
    let ok: Vec<&&FtCut> = held.iter().filter(|c| c.aligned && c.contact_rows > 0).collect();
    let rows: f64 = ok.iter().map(|c| c.contact_rows as f64).sum();
    let ftm = ok.iter().map(|c| c.ft_mean_n * c.contact_rows as f64).sum::<f64>() / rows;
    let em = ok.iter().map(|c| c.estimate_mean_n * c.contact_rows as f64).sum::<f64>() / rows;
    let delays: Vec<f64> = ok.iter().flat_map(|c| c.onset_delay_s.clone()).collect();
    SpecimenFt {
        cuts_aligned: ok.len(),
        cuts_not_aligned: held.len() - ok.len(),
        ft_mean_n: ftm,
        estimate_mean_n: em,
        scaled_mean_n: s * em,
        level_error_pct: 100.0 * (s * em - ftm) / ftm,
        ncc_median: median(ok.iter().map(|c| c.ncc).collect()),
        onset_delay_median_s: median(delays.clone()),
        onset_delay_mean_abs_s: mean(delays.iter().map(|d| d.abs())),
        events: delays.len(),
        ft_events_per_cut: ok.iter().map(|c| c.ft_events as f64).sum::<f64>() / ok.len().max(1) as f64,
        estimate_events_per_cut: ok.iter().map(|c| c.estimate_events as f64).sum::<f64>() / ok.len().max(1) as f64,
    }
}

/// Runs the estimate on a loaded root.
pub fn report(est: &BladeForceEstimator, torque_model: &str, ds: &Dataset) -> Result<(ForceReport, Vec<CutForce>), ForceError> {
    let (forces, sigma_nm) = estimate_root(est, ds);
    // F/T: read and align every file, fit the scale on odd repetitions.
    let mut ft_windows: BTreeMap<String, (Vec<(f64, f64)>, Option<Alignment>)> = BTreeMap::new();
    let mut logs: Vec<Vec<[f64; 3]>> = Vec::new();
    for f in &forces {
        if let Some((samples, w)) = ft_log_of(&ds.root, f)? {
            let al = align::align(&w, &f.time_s, &f.magnitude_n());
            ft_windows.insert(f.name.clone(), (w, al));
            logs.push(samples);
        }
    }
    let check_all = |scale: f64| -> Vec<FtCut> { forces.iter().filter_map(|f| ft_windows.get(&f.name).map(|(w, al)| check_ft(f, w, al.as_ref(), scale))).collect() };
    let mut ft_cuts = check_all(1.0);
    let fit: Vec<&FtCut> = ft_cuts.iter().filter(|c| c.fitted && c.aligned && c.contact_rows > 0).collect();
    let scale = (!fit.is_empty()).then(|| {
        let rows: usize = fit.iter().map(|c| c.contact_rows).sum();
        let ft: f64 = fit.iter().map(|c| c.ft_mean_n * c.contact_rows as f64).sum();
        let e: f64 = fit.iter().map(|c| c.estimate_mean_n * c.contact_rows as f64).sum();
        Scale { value: ft / e, cuts: fit.len(), rows }
    });
    let s = scale.as_ref().map_or(1.0, |s| s.value);
    if scale.is_some() {
        ft_cuts = check_all(s);
    }
    // The same scale from the shoulder and elbow joints alone (j1–j3): the wrist's lever arm,
    // the least certain part of the geometry (blade 0.26–0.35 m below the flange), drops out.
    let scale_shoulder_elbow = scale.as_ref().map(|_| {
        let mut sig = sigma_nm;
        sig[3..].iter_mut().for_each(|v| *v = 1e6);
        let (ft, e) = ds
            .cuts
            .iter()
            .zip(&forces)
            .filter(|(_, f)| f.repetition % 2 == 1)
            .filter_map(|(c, f)| {
                let (w, _) = ft_windows.get(&f.name)?;
                let alt = CutForce { force_n: est.estimate(c, &sig), ..f.clone() };
                let fc = check_ft(&alt, w, align::align(w, &alt.time_s, &alt.magnitude_n()).as_ref(), 1.0);
                (fc.aligned && fc.contact_rows > 0).then_some((fc.ft_mean_n * fc.contact_rows as f64, fc.estimate_mean_n * fc.contact_rows as f64))
            })
            .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
        ft / e
    });
    let mut specimens = Vec::new();
    for spec in ds.specimens() {
        let cuts: Vec<(&Cut, &CutForce)> = ds.cuts.iter().zip(&forces).filter(|(c, _)| c.specimen == spec).collect();
        let first = cuts[0].0;
        let flagged: Vec<f64> = cuts.iter().flat_map(|(_, f)| f.magnitude_n().into_iter().zip(f.flagged.clone()).filter(|p| p.1).map(|p| p.0)).collect();
        let free = mean(cuts.iter().flat_map(|(_, f)| f.magnitude_n().into_iter().zip(f.free.clone()).filter(|p| p.1).map(|p| p.0)));
        let fm = mean(flagged.iter().copied());
        let flagged_vectors: Vec<[f64; 3]> = cuts.iter().flat_map(|(_, f)| f.force_n.iter().zip(&f.flagged).filter(|p| *p.1).map(|p| *p.0)).collect();
        let flagged_mean_vector_n: [f64; 3] = std::array::from_fn(|k| mean(flagged_vectors.iter().map(|v| v[k])));
        let held: Vec<&FtCut> = ft_cuts.iter().filter(|c| !c.fitted && cuts.iter().any(|(_, f)| f.name == c.cut)).collect();
        let ft = (!held.is_empty() && scale.is_some()).then(|| summarise_ft(&held, s));
        let mut truths: Vec<(Vec<(bool, f64)>, Vec<f64>)> = Vec::new();
        for (c, f) in &cuts {
            if let Some(t) = truth(c)? {
                truths.push((t, f.magnitude_n()));
            }
        }
        let truth = (!truths.is_empty()).then(|| {
            let on: Vec<(f64, f64)> = truths.iter().flat_map(|(t, m)| t.iter().zip(m).filter(|(t, _)| t.0).map(|(t, m)| (t.1, *m))).collect();
            let (tm, em) = (mean(on.iter().map(|p| p.0)), mean(on.iter().map(|p| p.1)));
            let all_t: Vec<f64> = truths.iter().flat_map(|(t, _)| t.iter().map(|x| x.1)).collect();
            let all_e: Vec<f64> = truths.iter().flat_map(|(_, m)| m.clone()).collect();
            SpecimenTruth { cuts: truths.len(), contact_rows: on.len(), truth_mean_n: tm, estimate_mean_n: em, level_error_pct: 100.0 * (em - tm) / tm, correlation: pearson(&all_t, &all_e) }
        });
        specimens.push(SpecimenForce {
            specimen: spec,
            material: MATERIALS[first.material].to_string(),
            thickness: THICKNESS_NAMES[first.thickness].to_string(),
            cuts: cuts.len(),
            flagged_rows: flagged.len(),
            flagged_mean_n: fm,
            flagged_mean_vector_n,
            flagged_scaled_mean_n: s * fm,
            flagged_scaled_per_mm_n: s * fm / (THICKNESS_M[first.thickness] * 1000.0),
            free_mean_n: free,
            events: event_stats(&cuts.iter().map(|(_, f)| *f).collect::<Vec<_>>()),
            ft,
            truth,
        });
    }
    let held: Vec<&FtCut> = ft_cuts.iter().filter(|c| !c.fitted).collect();
    let ft_held_out = (!held.is_empty() && scale.is_some()).then(|| summarise_ft(&held, s));
    let ft_rated_range = scale.as_ref().map(|_| RatedRange::of(&logs, s));
    Ok((ForceReport { root: ds.root.clone(), torque_model: torque_model.to_string(), sigma_nm, scale, scale_shoulder_elbow, ft_cuts, specimens, ft_held_out, ft_rated_range }, forces))
}

fn f1(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.1}")
    } else {
        "—".into()
    }
}

/// One row of the held-out F/T table.
fn ft_row(name: &str, f: &SpecimenFt) -> String {
    format!(
        "| {name} | {} / {} | {} | {} / {} | {:+.0} % | {:.2} | {:+.2}, {:.2}, {} | {:.2} / {:.2} |",
        f.cuts_aligned,
        f.cuts_not_aligned,
        f1(f.ft_mean_n),
        f1(f.estimate_mean_n),
        f1(f.scaled_mean_n),
        f.level_error_pct,
        f.ncc_median,
        f.onset_delay_median_s,
        f.onset_delay_mean_abs_s,
        f.events,
        f.ft_events_per_cut,
        f.estimate_events_per_cut
    )
}

/// The report as Markdown.
pub fn markdown(r: &ForceReport) -> String {
    let mut s = format!("# Blade force from the joint torques: {}\n\n", r.root.display());
    let _ =
        writeln!(s, "Force on the wood = weighted least squares of `τ − τ_model = J_vᵀ F` at the blade centre, each cut's free-motion median residual removed. Torque model: {}.\n", r.torque_model);
    let _ = writeln!(s, "Joint weights 1/σ, σ (free-motion residual RMS, N·m): {}.\n", r.sigma_nm.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(" "));
    match &r.scale {
        Some(sc) => {
            let _ = writeln!(s, "**Scale to the F/T force: {:.3}** (F/T = scale × estimate; ratio of sums over the F/T contact rows of {} cuts of odd repetitions, {} rows). Scored below on the cuts of even repetitions. The joint torques carry {:.2} of the force the fixture measures; from joints 1–3 alone (no wrist lever arm) the scale is {:.2}.\n", sc.value, sc.cuts, sc.rows, 1.0 / sc.value, r.scale_shoulder_elbow.unwrap_or(f64::NAN));
        }
        None => {
            let _ = writeln!(s, "No F/T file with contact in this root: no scale fitted (scaled = unscaled).\n");
        }
    }
    if let Some(rr) = &r.ft_rated_range {
        let [fx, fy, fz] = crate::dataset::ft::RATED_RANGE_N;
        let _ = writeln!(
            s,
            "**The F/T against its rated range** (±{fx} N Fx, ±{fy} N Fy, ±{fz} N Fz, the ATI Mini40 of the dataset's README; readings as recorded, bias included): {} of {} samples ({:.2} %) in {} of {} logs with contact lie beyond it; divided by the scale {:.3} (the force the joint torques carry), {} samples in {} logs.\n",
            rr.beyond_as_recorded.0,
            rr.samples,
            100.0 * rr.beyond_as_recorded.0 as f64 / rr.samples.max(1) as f64,
            rr.beyond_as_recorded.1,
            rr.files,
            rr.scale,
            rr.beyond_at_scale.0,
            rr.beyond_at_scale.1
        );
    }
    let _ = writeln!(s, "| specimen | cuts | flagged rows | mean \\|F\\| flagged (N) unscaled / scaled | scaled per mm (N/mm) | mean F flagged, x / y / z base frame (N) unscaled | free-motion floor (N) |\n|---|---|---|---|---|---|---|");
    for p in &r.specimens {
        let [x, y, z] = p.flagged_mean_vector_n;
        let _ = writeln!(
            s,
            "| cut_{} {} {} | {} | {} | {} / {} | {:.2} | {} / {} / {} | {} |",
            p.specimen,
            p.material,
            p.thickness,
            p.cuts,
            p.flagged_rows,
            f1(p.flagged_mean_n),
            f1(p.flagged_scaled_mean_n),
            p.flagged_scaled_per_mm_n,
            f1(x),
            f1(y),
            f1(z),
            f1(p.free_mean_n)
        );
    }
    let _ = writeln!(s, "\n## Contact events by the estimate (unscaled \\|F\\| > {EVENT_THRESHOLD_N} N, gaps ≤ {EVENT_GAP_ROWS} rows merged, ≥ {EVENT_MIN_ROWS} rows)\n\n| specimen | events per cut | contact time per cut (s) | event duration (s) | mean \\|F\\| in events (N) unscaled / scaled | mean event peak (N) unscaled |\n|---|---|---|---|---|---|");
    let sc = r.scale.as_ref().map_or(1.0, |s| s.value);
    for p in &r.specimens {
        let e = &p.events;
        let _ = writeln!(
            s,
            "| cut_{} {} {} | {:.2} | {:.2} | {:.2} | {} / {} | {} |",
            p.specimen,
            p.material,
            p.thickness,
            e.per_cut,
            e.contact_time_per_cut_s,
            e.duration_mean_s,
            f1(e.force_mean_n),
            f1(sc * e.force_mean_n),
            f1(e.peak_mean_n)
        );
    }
    if r.specimens.iter().any(|p| p.ft.is_some()) {
        let _ = writeln!(s, "\n## Held out: against the fixture F/T (cuts of even repetitions)\n\n| specimen | cuts aligned / not | F/T mean in contact (N) | estimate unscaled / scaled (N) | level error | median NCC | onset delay (s): median, mean \\|·\\|, events | events per cut F/T / estimate |\n|---|---|---|---|---|---|---|---|");
        for p in &r.specimens {
            if let Some(f) = &p.ft {
                let _ = writeln!(s, "{}", ft_row(&format!("cut_{} {} {}", p.specimen, p.material, p.thickness), f));
            }
        }
        if let Some(f) = &r.ft_held_out {
            let _ = writeln!(s, "{}", ft_row("**all**", f));
        }
        let bad: Vec<String> = r.ft_cuts.iter().filter(|c| !c.aligned).map(|c| format!("{} (NCC {:.2})", c.cut, c.ncc)).collect();
        let _ = writeln!(s, "\nNot aligned (NCC < {}, not used): {}.", align::MIN_NCC, if bad.is_empty() { "none".to_string() } else { bad.join(", ") });
    }
    if r.specimens.iter().any(|p| p.truth.is_some()) {
        let _ = writeln!(s, "\n## Against the simulator's true blade force (`contact.csv`, unscaled)\n\n| specimen | cuts | contact rows | true mean (N) | estimate (N) | level error | correlation |\n|---|---|---|---|---|---|---|");
        for p in &r.specimens {
            if let Some(t) = &p.truth {
                let _ = writeln!(
                    s,
                    "| cut_{} {} {} | {} | {} | {} | {} | {:+.0} % | {:.2} |",
                    p.specimen,
                    p.material,
                    p.thickness,
                    t.cuts,
                    t.contact_rows,
                    f1(t.truth_mean_n),
                    f1(t.estimate_mean_n),
                    t.level_error_pct,
                    t.correlation
                );
            }
        }
    }
    s
}

/// Writes `OUT/forces/cut_C_R.csv`, `forces.json`, `forces.md` and the figures.
pub fn write(out: &Path, r: &ForceReport, forces: &[CutForce]) -> Result<Vec<PathBuf>, ForceError> {
    let dir = out.join("forces");
    crate::io::create_dir_all(&dir)?;
    let mut written = Vec::new();
    let mut put = |p: PathBuf, text: &str| -> Result<(), ForceError> {
        crate::io::write_file(&p, text.as_bytes())?;
        written.push(p);
        Ok(())
    };
    for f in forces {
        let mut t = String::from("time_s,fx_n,fy_n,fz_n,force_n\n");
        for (time, v) in f.time_s.iter().zip(&f.force_n) {
            let _ = writeln!(t, "{time},{:.4},{:.4},{:.4},{:.4}", v[0], v[1], v[2], norm(v));
        }
        put(dir.join(format!("{}.csv", f.name)), &t)?;
    }
    put(out.join("forces.json"), &serde_json::to_string_pretty(r).expect("serialisable"))?;
    put(out.join("forces.md"), &markdown(r))?;
    let s = r.scale.as_ref().map_or(1.0, |s| s.value);
    let mut names = vec![if r.scale.is_some() { "torque estimate (scaled)".to_string() } else { "torque estimate".to_string() }];
    let mut groups: Vec<BarGroup> = r.specimens.iter().map(|p| BarGroup { category: format!("cut_{}", p.specimen), values: vec![p.flagged_scaled_mean_n] }).collect();
    if r.specimens.iter().any(|p| p.ft.is_some()) {
        names.push("F/T, held out (F/T contact rows)".into());
        names.push("scaled estimate, same rows".into());
        for (g, p) in groups.iter_mut().zip(&r.specimens) {
            g.values.push(p.ft.as_ref().map_or(f64::NAN, |f| f.ft_mean_n));
            g.values.push(p.ft.as_ref().map_or(f64::NAN, |f| f.scaled_mean_n));
        }
    }
    if r.specimens.iter().any(|p| p.truth.is_some()) {
        names.push("simulator truth (contact rows)".into());
        names.push("estimate, same rows".into());
        for (g, p) in groups.iter_mut().zip(&r.specimens) {
            g.values.push(p.truth.as_ref().map_or(f64::NAN, |t| t.truth_mean_n));
            g.values.push(p.truth.as_ref().map_or(f64::NAN, |t| t.estimate_mean_n));
        }
    }
    let p = out.join("forces_per_specimen.png");
    plot::bar_chart(&p, "Blade force from the joint torques, per specimen (mean on flagged rows unless said)", "|F| [N]", &names, &groups)?;
    written.push(p);
    // One held-out F/T cut per specimen (the median NCC), force against time.
    let mut panels = Vec::new();
    for p in r.specimens.iter().filter(|p| p.ft.is_some()) {
        let mut cands: Vec<&FtCut> = r.ft_cuts.iter().filter(|c| !c.fitted && c.aligned && forces.iter().any(|f| f.name == c.cut && f.specimen == p.specimen)).collect();
        cands.sort_by(|a, b| a.ncc.total_cmp(&b.ncc).then(a.cut.cmp(&b.cut)));
        let Some(c) = cands.get(cands.len() / 2) else { continue };
        let Some(f) = forces.iter().find(|f| f.name == c.cut) else { continue };
        let windows = crate::dataset::ft::windows(&crate::dataset::ft::read_forces(&ft_path(&r.root, f))?);
        let off = c.offset_s.unwrap_or(0.0);
        let (t0, t1) = (f.time_s[0], f.time_s[f.time_s.len() - 1]);
        let (tf, vf): (Vec<f64>, Vec<f64>) = windows.iter().enumerate().map(|(k, w)| (off + k as f64 * align::STEP_S, w.0)).filter(|(t, _)| *t >= t0 && *t <= t1).unzip();
        panels.push(Panel {
            title: format!("{} ({} {}, held out; NCC {:.2})", c.cut, p.material, p.thickness, c.ncc),
            y_label: "|F| [N]".into(),
            traces: vec![
                Trace { name: "fixture F/T (0.1 s mean, aligned)".into(), t_s: tf, values: vf },
                Trace { name: "joint-torque estimate, scaled".into(), t_s: f.time_s.clone(), values: f.magnitude_n().iter().map(|m| s * m).collect() },
            ],
        });
    }
    if !panels.is_empty() {
        let p = out.join("forces_heldout_ft.png");
        plot::time_series_grid(&p, "Blade force: the joint-torque estimate against the fixture F/T on held-out cuts", &panels, panels.len().min(3), &[])?;
        written.push(p);
    }
    Ok(written)
}

/// The two roots' estimates side by side, for `cutbench compare`.
pub fn torque_force(real: &ForceReport, synthetic: &ForceReport) -> crate::sim::compare::TorqueForce {
    let mut flagged_mean_n: BTreeMap<u32, (Option<f64>, Option<f64>)> = BTreeMap::new();
    for p in &real.specimens {
        flagged_mean_n.entry(p.specimen).or_default().0 = Some(p.flagged_mean_n).filter(|v| v.is_finite());
    }
    for p in &synthetic.specimens {
        flagged_mean_n.entry(p.specimen).or_default().1 = Some(p.flagged_mean_n).filter(|v| v.is_finite());
    }
    let synthetic_truth_n = synthetic.specimens.iter().filter_map(|p| p.truth.as_ref().map(|t| (p.specimen, t.truth_mean_n))).collect();
    crate::sim::compare::TorqueForce { real_scale: real.scale.as_ref().map(|s| s.value), flagged_mean_n, synthetic_truth_n }
}

/// Loads the root and the scenario and runs [`report`].
pub fn run(args: &ForcesArgs) -> Result<(ForceReport, Vec<CutForce>), ForceError> {
    let (est, provenance) = estimator_for(&args.scenario)?;
    let ds = crate::dataset::load_root(&args.root)?;
    report(&est, &provenance, &ds)
}
