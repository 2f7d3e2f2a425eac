//! What a material's contact fit minimises, through bags replayed with the recorded commands:
//!
//! * `ft_force` (LVL, the only material with cutting force on the fixture's F/T sensor): one
//!   unit per specimen, response = the replay's mean engaged contact force averaged over the
//!   specimen's bags, target = the F/T mean force while engaged over the specimen's episodes;
//! * `joint_torque_signature` (solid woods, whose F/T files hold no cutting force): one unit per
//!   bag, signature = per joint, the flagged rows' torque minus the torque just before each
//!   contact ([`signature`]; constant offsets such as a gravity-model error cancel); response =
//!   the simulated signature projected on the recorded one, target = the recorded one's norm.
//!
//! Loss = mean over units of ln(response / target)²; a unit whose response is missing or not
//! positive counts as a factor e² off (loss 4).

use crate::dataset::{Cut, N_JOINTS};
use crate::sim::generate::Plan;
use crate::sim::specimen::Specimen;
use crate::sim2real::bag::{read_bag, Bag};
use crate::sim2real::error::Sim2RealError;
use crate::sim2real::replay::{replay, Errors};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A bag to replay.
pub struct BagCase {
    /// Specimen number.
    pub specimen: u32,
    /// Repetition.
    pub repetition: u32,
    /// The file.
    pub path: PathBuf,
    /// Its content.
    pub bag: Bag,
}

/// The first `reps` repetitions (by number) of every specimen of the catalogue with a bag
/// under `real/robot_data` (all of them when `reps` is 0).
pub fn load_cases(real: &std::path::Path, specimens: &[Specimen], reps: usize) -> Result<Vec<BagCase>, Sim2RealError> {
    let mut out = Vec::new();
    for s in specimens {
        let dir = real.join(crate::dataset::layout::BAG_DIR).join(format!("cut_{}", s.number));
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        let mut found: Vec<(u32, PathBuf)> = rd
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "bag"))
            .filter_map(|p| p.file_stem().and_then(|n| n.to_str()).and_then(|n| n.rsplit('_').next()).and_then(|r| r.parse().ok()).map(|r| (r, p.clone())))
            .collect();
        found.sort();
        if reps > 0 {
            found.truncate(reps);
        }
        for (r, p) in found {
            let bag = read_bag(&p)?;
            out.push(BagCase { specimen: s.number, repetition: r, path: p, bag });
        }
    }
    if out.is_empty() {
        return Err(Sim2RealError::data(real, "no bags under robot_data/cut_C/ for the catalogue's specimens"));
    }
    Ok(out)
}

/// What the objectives and reports need of one replayed bag.
pub struct Outcome {
    /// Specimen number.
    pub specimen: u32,
    /// Replay's mean engaged contact force, N (0 without engagement).
    pub engaged_force_n: f64,
    /// Simulated torque signature.
    pub sim_signature: Option<[f64; N_JOINTS]>,
    /// Recorded torque signature.
    pub real_signature: Option<[f64; N_JOINTS]>,
    /// Free-motion torque residual, recorded − simulated.
    pub free_residual: Option<[f64; N_JOINTS]>,
    /// Replay errors.
    pub errors: Errors,
}

/// Unflagged rows averaged as the baseline of a contact segment.
pub const BASELINE_ROWS: usize = 5;

/// The contact torque signature of a cut: over its flagged rows, the mean of the torque minus
/// the baseline of the row's contact segment (a maximal run of flagged rows) — the mean of the
/// up to [`BASELINE_ROWS`] unflagged rows just before it (just after it for a segment at the
/// start). A local baseline: the pose, hence the gravity torque, changes little across it.
pub fn signature(c: &Cut) -> Option<[f64; N_JOINTS]> {
    let n = c.len();
    let mut sum = [0.0; N_JOINTS];
    let mut count = 0usize;
    let mut r = 0;
    while r < n {
        if !c.cutting[r] {
            r += 1;
            continue;
        }
        let start = r;
        while r < n && c.cutting[r] {
            r += 1;
        }
        let before: Vec<usize> = (0..start).rev().filter(|&i| !c.cutting[i]).take(BASELINE_ROWS).collect();
        let base_rows = if before.is_empty() { (r..n).filter(|&i| !c.cutting[i]).take(BASELINE_ROWS).collect() } else { before };
        if base_rows.is_empty() {
            continue;
        }
        let base: [f64; N_JOINTS] = std::array::from_fn(|j| base_rows.iter().map(|&i| c.torque_nm[i][j]).sum::<f64>() / base_rows.len() as f64);
        for row in start..r {
            for j in 0..N_JOINTS {
                sum[j] += c.torque_nm[row][j] - base[j];
            }
            count += 1;
        }
    }
    (count > 0).then(|| sum.map(|v| v / count as f64))
}

/// Replays `cases` (in parallel, results in order) with `plan`.
pub fn replay_cases(plan: &Plan, cases: &[&BagCase], specimens: &[Specimen], pb: &indicatif::ProgressBar) -> Vec<Option<Outcome>> {
    cases
        .par_iter()
        .map(|c| {
            let spec = specimens.iter().find(|s| s.number == c.specimen)?;
            let r = replay(plan, &c.bag, spec, c.repetition, &c.path);
            pb.inc(1);
            let r = r?;
            Some(Outcome {
                specimen: c.specimen,
                engaged_force_n: r.summary.engaged_force_mean_n,
                sim_signature: signature(&r.simulated),
                real_signature: signature(&r.recorded),
                free_residual: super::sensor::free_residual(&r.recorded, &r.simulated),
                errors: r.errors,
            })
        })
        .collect()
}

/// Which objective a material is fitted on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// F/T mean engaged force per specimen.
    FtForce,
    /// Joint-torque signature per bag.
    TorqueSignature,
}

impl Objective {
    /// Name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Objective::FtForce => "ft_force",
            Objective::TorqueSignature => "joint_torque_signature",
        }
    }
}

/// Units of an objective: `(name, target, response)` from replayed outcomes (in the order of
/// the cases); `ft_targets` are the F/T mean forces per specimen.
pub fn units(objective: Objective, cases: &[&BagCase], outcomes: &[Option<Outcome>], ft_targets: &BTreeMap<u32, f64>) -> Vec<(String, f64, Option<f64>)> {
    match objective {
        Objective::FtForce => {
            let mut per: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
            for o in outcomes.iter().flatten() {
                if o.engaged_force_n > 0.0 {
                    per.entry(o.specimen).or_default().push(o.engaged_force_n);
                }
            }
            let specs: Vec<u32> = cases.iter().map(|c| c.specimen).filter(|s| ft_targets.contains_key(s)).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
            specs.into_iter().map(|s| (format!("cut_{s}"), ft_targets[&s], per.get(&s).map(|v| v.iter().sum::<f64>() / v.len() as f64))).collect()
        }
        Objective::TorqueSignature => cases
            .iter()
            .zip(outcomes)
            .filter_map(|(c, o)| {
                let real = o.as_ref().and_then(|o| o.real_signature)?;
                let norm = real.iter().map(|v| v * v).sum::<f64>().sqrt();
                (norm > 1e-9).then(|| {
                    let resp = o.as_ref().and_then(|o| o.sim_signature).map(|s| s.iter().zip(&real).map(|(a, b)| a * b).sum::<f64>() / norm);
                    (format!("cut_{}_{}", c.specimen, c.repetition), norm, resp)
                })
            })
            .collect(),
    }
}

/// The loss of a set of units.
pub fn loss(units: &[(String, f64, Option<f64>)]) -> f64 {
    if units.is_empty() {
        return f64::INFINITY;
    }
    units.iter().map(|(_, t, r)| r.filter(|r| *r > 0.0).map(|r| (r / t).ln().powi(2)).unwrap_or(4.0)).sum::<f64>() / units.len() as f64
}
