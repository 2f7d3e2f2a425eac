//! The pass statistics ([`crate::sim::passes`]) of a real and a synthetic root: real contact
//! from the fixture F/T aligned to each cut (LVL; cuts whose alignment is too poor are left
//! out), synthetic contact from the simulated F/T in `contact.csv`, both judged by the same
//! window rule (`crate::dataset::ft::is_contact`).

use super::blade_force::{CutForce, ForceError};
use super::detect::labels::ft_labels_of;
use crate::dataset::layout::synthetic_contact;
use crate::dataset::{Dataset, DatasetError};
use crate::robot::Kinematics;
use crate::sim::passes::{cut_passes, stats, CutPasses, CutTrace, PassStats};
use std::collections::BTreeMap;

/// Per specimen: (real, synthetic).
pub type PassComparison = BTreeMap<u32, (Option<PassStats>, Option<PassStats>)>;

fn blade_xy(kin: &Kinematics, q: &[[f64; 6]]) -> Vec<[f64; 2]> {
    q.iter()
        .map(|q| {
            let p = kin.blade(q).position;
            [p[0], p[1]]
        })
        .collect()
}

/// The passes of every real cut with a usable F/T alignment, by specimen, from the root's force
/// estimate (`blade_force::report` or `estimate_root`).
pub fn real_passes(forces: &[CutForce], kin: &Kinematics, ds: &Dataset) -> Result<BTreeMap<u32, Vec<CutPasses>>, ForceError> {
    let mut out: BTreeMap<u32, Vec<CutPasses>> = BTreeMap::new();
    for l in ft_labels_of(ds, forces)?.into_iter().filter(|l| l.used) {
        let c = &ds.cuts[l.index];
        let trace = CutTrace { time_s: c.time_s.clone(), contact: l.contact, force_n: l.ft_force_n, blade_xy_m: blade_xy(kin, &c.position_rad) };
        out.entry(c.specimen).or_default().push(cut_passes(&trace));
    }
    Ok(out)
}

/// The passes of every synthetic cut (each needs its `contact.csv`), by specimen.
pub fn synthetic_passes(kin: &Kinematics, ds: &Dataset) -> Result<BTreeMap<u32, Vec<CutPasses>>, DatasetError> {
    let mut out: BTreeMap<u32, Vec<CutPasses>> = BTreeMap::new();
    for (c, rows) in ds.cuts.iter().zip(synthetic_contact(ds)?) {
        let trace = CutTrace {
            time_s: c.time_s.clone(),
            contact: rows.iter().map(|r| crate::dataset::ft::is_contact(r.ft_force_n, r.ft_vibration_n)).collect(),
            force_n: rows.iter().map(|r| r.ft_force_n).collect(),
            blade_xy_m: blade_xy(kin, &c.position_rad),
        };
        out.entry(c.specimen).or_default().push(cut_passes(&trace));
    }
    Ok(out)
}

/// Both roots side by side; a specimen appears when either root has it.
pub fn comparison(real_forces: &[CutForce], kin: &Kinematics, real: &Dataset, synthetic: &Dataset) -> Result<PassComparison, ForceError> {
    let r = real_passes(real_forces, kin, real)?;
    let y = synthetic_passes(kin, synthetic)?;
    let keys: std::collections::BTreeSet<u32> = r.keys().chain(y.keys()).copied().collect();
    Ok(keys.into_iter().map(|k| (k, (r.get(&k).and_then(|v| stats(v)), y.get(&k).and_then(|v| stats(v))))).collect())
}
