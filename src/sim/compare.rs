//! `cutbench compare`: statistics of a real and a synthetic dataset root side by side, per
//! specimen and per joint — episode lengths, cutting fractions, joint position ranges,
//! velocity magnitudes and torque levels in free motion and while flagged cutting — as
//! `compare.json`, `compare.md` and bar-chart overlays.

use crate::dataset::cut_heights::{self, HeightMoves, LevelsFit, LevelsHeldOut};
use crate::dataset::ft::FtEpisode;
use crate::dataset::lateral::{self, LateralStats};
use crate::dataset::start_pose::{self, StartHeldOut, StartSpread};
use crate::dataset::zero_velocity::{self, ZeroBins, SPEED_BINS_RAD_PER_S};
use crate::dataset::{Cut, Dataset, N_JOINTS};
use crate::eval::metrics::median;
use crate::plot::{bar_chart, BarGroup, PlotError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Statistics of one group of cuts (a specimen, or everything).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupStats {
    /// Cuts.
    pub cuts: usize,
    /// Mean rows per cut.
    pub rows_mean: f64,
    /// Std of rows per cut.
    pub rows_std: f64,
    /// Median rows per cut.
    #[serde(default)]
    pub rows_median: f64,
    /// Fraction of rows flagged cutting.
    pub cutting_fraction: f64,
    /// Minimum joint position, rad.
    pub position_min_rad: [f64; N_JOINTS],
    /// Maximum joint position, rad.
    pub position_max_rad: [f64; N_JOINTS],
    /// Standard deviation of the joint position over all rows, rad.
    #[serde(default)]
    pub position_std_rad: [f64; N_JOINTS],
    /// Mean |velocity|, rad/s.
    pub speed_mean_rad_per_s: [f64; N_JOINTS],
    /// Mean torque over rows not flagged cutting, N·m.
    pub torque_free_nm: [f64; N_JOINTS],
    /// Mean torque over rows flagged cutting, N·m (NaN if none).
    pub torque_cutting_nm: [f64; N_JOINTS],
    /// Mean |τ − per-cut median| over flagged rows, N·m: the cutting torque signature.
    pub torque_dev_cutting_nm: [f64; N_JOINTS],
    /// The same over unflagged rows.
    pub torque_dev_free_nm: [f64; N_JOINTS],
}

/// Statistics of `cuts`.
pub fn group_stats(cuts: &[&Cut]) -> GroupStats {
    let mut s = GroupStats { cuts: cuts.len(), ..Default::default() };
    if cuts.is_empty() {
        return s;
    }
    let rows: Vec<f64> = cuts.iter().map(|c| c.len() as f64).collect();
    s.rows_mean = rows.iter().sum::<f64>() / rows.len() as f64;
    s.rows_std = (rows.iter().map(|r| (r - s.rows_mean).powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
    s.rows_median = median(rows);
    let total: usize = cuts.iter().map(|c| c.len()).sum();
    s.cutting_fraction = cuts.iter().flat_map(|c| &c.cutting).filter(|&&f| f).count() as f64 / total.max(1) as f64;
    for j in 0..N_JOINTS {
        let pos = cuts.iter().flat_map(|c| c.position_rad.iter().map(move |p| p[j]));
        s.position_min_rad[j] = pos.clone().fold(f64::INFINITY, f64::min);
        s.position_max_rad[j] = pos.clone().fold(f64::NEG_INFINITY, f64::max);
        let m = pos.clone().sum::<f64>() / total as f64;
        s.position_std_rad[j] = (pos.map(|p| (p - m).powi(2)).sum::<f64>() / total as f64).sqrt();
        s.speed_mean_rad_per_s[j] = cuts.iter().flat_map(|c| c.velocity_rad_per_s.iter().map(move |v| v[j].abs())).sum::<f64>() / total as f64;
        let (mut free, mut cut, mut dfree, mut dcut) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for c in cuts {
            let med = median(c.torque_nm.iter().map(|t| t[j]).collect());
            for (t, &f) in c.torque_nm.iter().zip(&c.cutting) {
                if f {
                    cut.push(t[j]);
                    dcut.push((t[j] - med).abs());
                } else {
                    free.push(t[j]);
                    dfree.push((t[j] - med).abs());
                }
            }
        }
        let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        s.torque_free_nm[j] = mean(&free);
        s.torque_cutting_nm[j] = mean(&cut);
        s.torque_dev_free_nm[j] = mean(&dfree);
        s.torque_dev_cutting_nm[j] = mean(&dcut);
    }
    s
}

/// Per-specimen and overall statistics of a root.
pub fn dataset_stats(ds: &Dataset) -> (BTreeMap<u32, GroupStats>, GroupStats) {
    let mut per = BTreeMap::new();
    for spec in ds.specimens() {
        let cuts: Vec<&Cut> = ds.cuts.iter().filter(|c| c.specimen == spec).collect();
        per.insert(spec, group_stats(&cuts));
    }
    let all: Vec<&Cut> = ds.cuts.iter().collect();
    (per, group_stats(&all))
}

/// Blade-contact statistics of one specimen (means over episodes with contact).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactStats {
    /// Episodes with contact.
    pub episodes: usize,
    /// Mean |F| while in contact, N.
    pub force_mean_n: f64,
    /// The same per mm of thickness, N/mm.
    pub force_per_mm_n: f64,
    /// Blade vibration, RMS about the 0.1 s mean, N.
    pub vibration_rms_n: f64,
    /// Lag-1 autocorrelation of the force at 200 Hz about the 0.1 s mean (how fast the
    /// vibration is: white −0.053, slower vibration higher; `crate::dataset::ft::Lag1`).
    /// Mean over the episodes that had an interior contact window (`None`: none had).
    #[serde(default)]
    pub vibration_lag1: Option<f64>,
    /// Downward over horizontal force on the wood (`crate::dataset::ft::VerticalShare`), mean
    /// over the episodes (`None`: no episode had one).
    #[serde(default)]
    pub vertical_share: Option<f64>,
    /// Contact time per episode, s.
    pub contact_time_s: f64,
}

/// Mean of the values present (`None`: none).
fn mean_of(values: impl Iterator<Item = f64>) -> Option<f64> {
    let v: Vec<f64> = values.collect();
    (!v.is_empty()).then(|| crate::eval::uncertainty::mean_std(&v).0)
}

fn contact_stats(eps: &[FtEpisode], thickness_m: f64) -> ContactStats {
    let n = eps.len().max(1) as f64;
    let mean = |f: fn(&FtEpisode) -> f64| eps.iter().map(f).sum::<f64>() / n;
    let force = mean(|e| e.force_mean_n);
    ContactStats {
        episodes: eps.len(),
        force_mean_n: force,
        force_per_mm_n: force / (thickness_m * 1000.0),
        vibration_rms_n: mean(|e| e.vibration_rms_n),
        vibration_lag1: mean_of(eps.iter().filter_map(|e| e.vibration_lag1)),
        vertical_share: mean_of(eps.iter().filter_map(|e| e.vertical_share)),
        contact_time_s: mean(|e| e.contact_time_s),
    }
}

/// Contact force statistics per specimen: the real fixture's F/T files (LVL only) against the
/// synthetic episodes' force on the blade (`episode.json`).
pub fn contact_comparison(real: &Dataset, synthetic: &Dataset) -> Result<BTreeMap<u32, (Option<ContactStats>, Option<ContactStats>)>, crate::dataset::DatasetError> {
    let thickness = |ds: &Dataset, spec: u32| ds.cuts.iter().find(|c| c.specimen == spec).map(|c| crate::dataset::labels::THICKNESS_M[c.thickness]);
    let mut out: BTreeMap<u32, (Option<ContactStats>, Option<ContactStats>)> = BTreeMap::new();
    for (spec, eps) in crate::dataset::ft::ft_stats(&real.root)? {
        if let (false, Some(t)) = (eps.is_empty(), thickness(real, spec)) {
            out.entry(spec).or_default().0 = Some(contact_stats(&eps, t));
        }
    }
    for spec in synthetic.specimens() {
        let mut e = Vec::new();
        for c in synthetic.cuts.iter().filter(|c| c.specimen == spec) {
            let p = c.path.join("episode.json");
            let Ok(text) = std::fs::read_to_string(&p) else { continue };
            let Ok(rec) = serde_json::from_str::<super::generate::EpisodeRecord>(&text) else { continue };
            let m = &rec.summary;
            if m.contact_time_s > 0.0 {
                e.push(FtEpisode {
                    force_mean_n: m.engaged_force_mean_n,
                    vibration_rms_n: m.engaged_vibration_rms_n,
                    vibration_lag1: m.engaged_vibration_lag1,
                    vertical_share: m.engaged_vertical_share,
                    contact_time_s: m.contact_time_s,
                });
            }
        }
        if let (false, Some(t)) = (e.is_empty(), thickness(synthetic, spec)) {
            out.entry(spec).or_default().1 = Some(contact_stats(&e, t));
        }
    }
    Ok(out)
}

/// The comparison of two roots.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Real root.
    pub real: String,
    /// Synthetic root.
    pub synthetic: String,
    /// Per specimen: (real, synthetic); a side is missing when the root lacks that specimen.
    pub specimens: BTreeMap<u32, (Option<GroupStats>, Option<GroupStats>)>,
    /// Over all cuts.
    pub overall: (GroupStats, GroupStats),
    /// Blade contact per specimen: (real F/T, synthetic).
    pub contact: BTreeMap<u32, (Option<ContactStats>, Option<ContactStats>)>,
    /// The blade force estimated from each root's joint torques (`cutbench forces`), when a
    /// torque model was given.
    #[serde(default)]
    pub torque_force: Option<TorqueForce>,
    /// Zero velocity readings by joint speed.
    #[serde(default)]
    pub zero_velocity: ZeroVelocity,
    /// How the start pose varies within a specimen, both roots; `None` when a root has too few
    /// cuts.
    #[serde(default)]
    pub start_pose: Option<StartPose>,
    /// Where on the rod the cuts are made, both roots (filled by the caller, who has the
    /// kinematics: [`cut_heights_of`]).
    #[serde(default)]
    pub cut_heights: Option<CutHeights>,
    /// How the cuts are made in passes, per specimen (real, synthetic) (filled by the caller,
    /// who has the F/T alignment and the kinematics: `crate::sim2real::passes`).
    #[serde(default)]
    pub passes: Option<BTreeMap<u32, (Option<super::passes::PassStats>, Option<super::passes::PassStats>)>>,
    /// How far the blade moves across the feed over the flagged span, per specimen (real,
    /// synthetic) (filled by the caller, who has the kinematics: [`lateral_of`]).
    #[serde(default)]
    pub lateral: Option<BTreeMap<u32, (Option<LateralStats>, Option<LateralStats>)>>,
}

/// The lateral-motion section of two roots; `kin` gives the blade's base-frame x.
pub fn lateral_of(kin: &crate::robot::Kinematics, real: &Dataset, synthetic: &Dataset) -> BTreeMap<u32, (Option<LateralStats>, Option<LateralStats>)> {
    let x = |q: &[f64; N_JOINTS]| kin.blade(q).position[0];
    let of = |d: &Dataset| lateral::by_specimen(&lateral::lateral_motion(&d.cuts.iter().collect::<Vec<_>>(), x));
    side_by_side(&of(real), &of(synthetic))
}

/// Two roots' per-specimen values side by side; a specimen appears when either root has it.
fn side_by_side<T: Clone>(real: &BTreeMap<u32, T>, synthetic: &BTreeMap<u32, T>) -> BTreeMap<u32, (Option<T>, Option<T>)> {
    real.keys().chain(synthetic.keys()).map(|k| (*k, (real.get(k).cloned(), synthetic.get(k).cloned()))).collect()
}

/// The blade's move from start to cut height in both roots, and the rod's cut levels fitted on
/// the real cuts ([`cut_heights`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutHeights {
    /// Real root.
    pub real: HeightMoves,
    /// Synthetic root.
    pub synthetic: HeightMoves,
    /// Levels fitted on every real cut (what a scenario's `rod.cut_levels` is).
    pub fit: Option<LevelsFit>,
    /// Fits on whole real specimens scored on the others.
    pub held_out: Option<LevelsHeldOut>,
}

/// The cut-height section of two roots; `kin` gives the blade's height.
pub fn cut_heights_of(kin: &crate::robot::Kinematics, real: &Dataset, synthetic: &Dataset) -> CutHeights {
    let z = |q: &[f64; N_JOINTS]| kin.blade(q).position[2];
    let r = cut_heights::cut_heights(&real.cuts.iter().collect::<Vec<_>>(), z);
    let y = cut_heights::cut_heights(&synthetic.cuts.iter().collect::<Vec<_>>(), z);
    CutHeights { real: cut_heights::moves(&r), synthetic: cut_heights::moves(&y), fit: cut_heights::fit_levels(&r), held_out: cut_heights::held_out(&r) }
}

/// The within-specimen start-pose spread of both roots ([`start_pose`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartPose {
    /// Real root, every cut (what a scenario's `start.joint_offset_rad` and
    /// `start.joint_offset_correlation` are fitted to).
    pub real: StartSpread,
    /// Synthetic root.
    pub synthetic: StartSpread,
    /// The spread fitted on the real cuts of odd repetitions, scored on the even ones.
    pub held_out: Option<StartHeldOut>,
}

/// Zero velocity readings of both roots by joint speed ([`zero_velocity`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ZeroVelocity {
    /// Real root.
    pub real: ZeroBins,
    /// Synthetic root.
    pub synthetic: ZeroBins,
    /// When the synthetic root reads no zero at all (generated without a dead band): the band
    /// that matches the real zero readings bin by bin, fitted on the real cuts of odd
    /// repetitions and checked on the even ones.
    pub fit: Option<DeadBandFit>,
}

/// A dead band fitted by [`zero_velocity::fit_dead_band`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeadBandFit {
    /// Band per joint, rad/s.
    pub band_rad_per_s: [f64; N_JOINTS],
    /// The real cuts of even repetitions (not fitted).
    pub held_out_real: ZeroBins,
    /// The synthetic root read through the band.
    pub synthetic_with_band: ZeroBins,
}

/// The joint-torque force estimate of both roots (`crate::sim2real::blade_force`): the same
/// estimator on real and synthetic torques, so the comparison is in what the torques carry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TorqueForce {
    /// F/T force = scale × estimate, fitted on the real LVL cuts of odd repetitions (None: the
    /// real root has no F/T files).
    pub real_scale: Option<f64>,
    /// Per specimen: mean estimate on flagged rows, N, (real, synthetic), unscaled.
    pub flagged_mean_n: BTreeMap<u32, (Option<f64>, Option<f64>)>,
    /// Per specimen: the synthetic root's true mean force on contact rows, N (F/T-equivalent).
    pub synthetic_truth_n: BTreeMap<u32, f64>,
}

impl TorqueForce {
    /// Of the specimens with an estimate on both roots, how many have a synthetic / real ratio
    /// within [`FORCE_BAND`]: `(within, specimens)`.
    pub fn within_band(&self) -> (usize, usize) {
        let ratios: Vec<f64> = self.flagged_mean_n.values().filter_map(|(r, y)| r.zip(*y)).filter(|(r, _)| *r > 0.0).map(|(r, y)| y / r).collect();
        (ratios.iter().filter(|&&x| x >= FORCE_BAND.0 && x <= FORCE_BAND.1).count(), ratios.len())
    }
}

/// Compares two loaded roots.
pub fn compare(real: &Dataset, synthetic: &Dataset) -> Result<Comparison, crate::dataset::DatasetError> {
    let (rp, ra) = dataset_stats(real);
    let (sp, sa) = dataset_stats(synthetic);
    let specimens = side_by_side(&rp, &sp);
    let contact = contact_comparison(real, synthetic)?;
    let (r, y): (Vec<&Cut>, Vec<&Cut>) = (real.cuts.iter().collect(), synthetic.cuts.iter().collect());
    let mut zero = ZeroVelocity { real: zero_velocity::zero_bins(&r, [0.0; N_JOINTS]), synthetic: zero_velocity::zero_bins(&y, [0.0; N_JOINTS]), fit: None };
    let (odd, even): (Vec<&Cut>, Vec<&Cut>) = r.iter().partition(|c| c.repetition % 2 == 1);
    if zero.synthetic.zeros.iter().flatten().all(|&n| n == 0) && !odd.is_empty() && !even.is_empty() && !y.is_empty() {
        let band = zero_velocity::fit_dead_band(&odd, &y);
        zero.fit = Some(DeadBandFit { band_rad_per_s: band, held_out_real: zero_velocity::zero_bins(&even, [0.0; N_JOINTS]), synthetic_with_band: zero_velocity::zero_bins(&y, band) });
    }
    let start = match (start_pose::start_spread(&r), start_pose::start_spread(&y)) {
        (Some(real), Some(synthetic)) => Some(StartPose { real, synthetic, held_out: start_pose::start_spread(&odd).and_then(|fit| fit.held_out(&even)) }),
        _ => None,
    };
    Ok(Comparison {
        real: real.root.display().to_string(),
        synthetic: synthetic.root.display().to_string(),
        specimens,
        overall: (ra, sa),
        contact,
        torque_force: None,
        zero_velocity: zero,
        start_pose: start,
        cut_heights: None,
        passes: None,
        lateral: None,
    })
}

fn j6(v: &[f64; N_JOINTS], prec: usize) -> String {
    v.iter().map(|x| format!("{x:.prec$}")).collect::<Vec<_>>().join(" / ")
}

/// The comparison as Markdown tables.
pub fn markdown(c: &Comparison) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Real vs synthetic\n\nReal: `{}`; synthetic: `{}`.\n", c.real, c.synthetic);
    let _ = writeln!(s, "## Per specimen\n\n| specimen | cuts real / syn | rows per cut real / syn | median rows real / syn | cutting fraction real / syn | synthetic / real: median rows, cutting fraction |\n|---|---|---|---|---|---|");
    for (k, (r, y)) in &c.specimens {
        let ratios = match (r, y) {
            (Some(r), Some(y)) => {
                let (rows, flags) = ratios(r, y);
                format!("{rows:.2}, {flags:.2}")
            }
            _ => "—".into(),
        };
        let _ = writeln!(
            s,
            "| {k} | {} / {} | {} / {} | {} / {} | {} / {} | {ratios} |",
            cell(r, &|g| g.cuts.to_string()),
            cell(y, &|g| g.cuts.to_string()),
            cell(r, &|g| format!("{:.1} ± {:.1}", g.rows_mean, g.rows_std)),
            cell(y, &|g| format!("{:.1} ± {:.1}", g.rows_mean, g.rows_std)),
            cell(r, &|g| format!("{:.1}", g.rows_median)),
            cell(y, &|g| format!("{:.1}", g.rows_median)),
            cell(r, &|g| format!("{:.3}", g.cutting_fraction)),
            cell(y, &|g| format!("{:.3}", g.cutting_fraction)),
        );
    }
    let b = specimen_bands(&c.specimens);
    let _ = writeln!(
        s,
        "\nWithin the target bands (median rows per cut {:.2}–{:.2}× and cutting fraction {:.2}–{:.2}× the real specimen's; issue 9): rows {} of {} specimens, cutting fraction {} of {}.",
        ROWS_BAND.0, ROWS_BAND.1, FLAG_BAND.0, FLAG_BAND.1, b.rows_within, b.specimens, b.flags_within, b.specimens
    );
    let (r, y) = &c.overall;
    let _ = writeln!(s, "\n## Per joint, all cuts (j1 / … / j6)\n\n| statistic | real | synthetic |\n|---|---|---|");
    let rows: [(&str, &dyn Fn(&GroupStats) -> String); 8] = [
        ("position min (rad)", &|g| j6(&g.position_min_rad, 2)),
        ("position max (rad)", &|g| j6(&g.position_max_rad, 2)),
        ("position std (rad)", &|g| j6(&g.position_std_rad, 3)),
        ("mean speed (rad/s)", &|g| j6(&g.speed_mean_rad_per_s, 3)),
        ("mean torque, free (N·m)", &|g| j6(&g.torque_free_nm, 2)),
        ("mean torque, cutting (N·m)", &|g| j6(&g.torque_cutting_nm, 2)),
        ("|τ − median|, free (N·m)", &|g| j6(&g.torque_dev_free_nm, 2)),
        ("|τ − median|, cutting (N·m)", &|g| j6(&g.torque_dev_cutting_nm, 2)),
    ];
    for (name, f) in rows {
        let _ = writeln!(s, "| {name} | {} | {} |", f(r), f(y));
    }
    let ratio = |a: &[f64; N_JOINTS], b: &[f64; N_JOINTS]| -> [f64; N_JOINTS] { std::array::from_fn(|j| b[j] / a[j]) };
    let _ = writeln!(s, "| position std, synthetic / real | | {} |", j6(&ratio(&r.position_std_rad, &y.position_std_rad), 2));
    let _ = writeln!(s, "| mean speed, synthetic / real | | {} |", j6(&ratio(&r.speed_mean_rad_per_s, &y.speed_mean_rad_per_s), 2));
    let _ = writeln!(s, "\n## Blade contact force per specimen (real: fixture F/T, LVL only; synthetic: force on the blade)\n\n| specimen | episodes real / syn | mean \\|F\\| in contact (N) real / syn | per mm (N/mm) real / syn | vibration RMS (N) real / syn | vibration lag-1 at 200 Hz real / syn | down / across (−Fz / \\|Fxy\\|) real / syn | contact time (s) real / syn |\n|---|---|---|---|---|---|---|---|");
    for (k, (r, y)) in &c.contact {
        let _ = writeln!(
            s,
            "| {k} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} |",
            cell(r, &|g| g.episodes.to_string()),
            cell(y, &|g| g.episodes.to_string()),
            cell(r, &|g| format!("{:.1}", g.force_mean_n)),
            cell(y, &|g| format!("{:.1}", g.force_mean_n)),
            cell(r, &|g| format!("{:.2}", g.force_per_mm_n)),
            cell(y, &|g| format!("{:.2}", g.force_per_mm_n)),
            cell(r, &|g| format!("{:.1}", g.vibration_rms_n)),
            cell(y, &|g| format!("{:.1}", g.vibration_rms_n)),
            cell(r, &|g| g.vibration_lag1.map_or("—".into(), |v| format!("{v:.2}"))),
            cell(y, &|g| g.vibration_lag1.map_or("—".into(), |v| format!("{v:.2}"))),
            cell(r, &|g| g.vertical_share.map_or("—".into(), |v| format!("{v:.2}"))),
            cell(y, &|g| g.vertical_share.map_or("—".into(), |v| format!("{v:.2}"))),
            cell(r, &|g| format!("{:.2}", g.contact_time_s)),
            cell(y, &|g| format!("{:.2}", g.contact_time_s)),
        );
    }
    if let Some(tf) = &c.torque_force {
        let scale = tf.real_scale.map_or("no F/T files in the real root".to_string(), |v| format!("F/T = {v:.2} × the real estimate (fitted on the real LVL cuts of odd repetitions)"));
        let _ = writeln!(s, "\n## Blade force from the joint torques per specimen (`cutbench forces`: τ − τ_model = Jᵀ F, both roots alike)\n\nMean |F| on flagged rows, unscaled: what the torques carry. {scale}.\n\n| specimen | real (N) | synthetic (N) | synthetic / real | real × scale (N) | synthetic true force on contact rows (N) |\n|---|---|---|---|---|---|");
        let v = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.1}"));
        for (k, (r, y)) in &tf.flagged_mean_n {
            let ratio = match (r, y) {
                (Some(r), Some(y)) => format!("{:.3}", y / r),
                _ => "—".into(),
            };
            let _ = writeln!(s, "| {k} | {} | {} | {ratio} | {} | {} |", v(*r), v(*y), v(r.zip(tf.real_scale).map(|(r, s)| r * s)), v(tf.synthetic_truth_n.get(k).copied()));
        }
        let (within, n) = tf.within_band();
        let _ = writeln!(
            s,
            "\nWithin {:.2}–{:.2}× of the real torque-carried force (issue 9's force bar, judged by the joint torques of both roots: the fixture F/T reads about 2.2× what the arm's torques carry, docs/results.md): {within} of {n} specimens.",
            FORCE_BAND.0, FORCE_BAND.1
        );
    }
    zero_velocity_section(&mut s, &c.zero_velocity);
    if let Some(p) = &c.start_pose {
        start_pose_section(&mut s, p);
    }
    if let Some(h) = &c.cut_heights {
        cut_heights_section(&mut s, h);
    }
    if let Some(p) = &c.passes {
        passes_section(&mut s, p);
    }
    if let Some(l) = &c.lateral {
        lateral_section(&mut s, l);
    }
    let _ = writeln!(
        s,
        "\nRows per cut overall: real {:.1} ± {:.1}, synthetic {:.1} ± {:.1}; cutting fraction real {:.3}, synthetic {:.3}.",
        r.rows_mean, r.rows_std, y.rows_mean, y.rows_std, r.cutting_fraction, y.cutting_fraction
    );
    s
}

/// The passes table (`super::passes`).
fn passes_section(s: &mut String, p: &BTreeMap<u32, (Option<super::passes::PassStats>, Option<super::passes::PassStats>)>) {
    let _ = writeln!(
        s,
        "\n## Passes (contact from the F/T windows; real: LVL cuts with an aligned fixture log, synthetic: the simulated F/T)\n\nAn event is a run of contact rows, gaps of up to {} rows merged and runs shorter than {} rows dropped (as the blade-force events); a contact row of an event moves forward or back when the blade's feed coordinate (forward kinematics, along its direction in the second before the first contact) changes faster than {:.0} mm/s. Medians over cuts (first to last) and over gaps; the back share and forces pool the contact rows.\n\n| specimen | cuts real / syn | events per cut real / syn | first to last contact (s) real / syn | gap between events (s) real / syn | contact rows moving back real / syn | mean \\|F\\| moving forward (N) real / syn | mean \\|F\\| moving back (N) real / syn |\n|---|---|---|---|---|---|---|---|",
        crate::sim2real::blade_force::EVENT_GAP_ROWS,
        crate::sim2real::blade_force::EVENT_MIN_ROWS,
        super::passes::MOVING_M_PER_S * 1e3
    );
    let o = |v: Option<f64>, prec: usize| v.map_or("—".to_string(), |v| format!("{v:.prec$}"));
    for (k, (r, y)) in p {
        let _ = writeln!(
            s,
            "| {k} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} | {} / {} |",
            cell(r, &|g| g.cuts.to_string()),
            cell(y, &|g| g.cuts.to_string()),
            cell(r, &|g| format!("{:.2}", g.events_per_cut)),
            cell(y, &|g| format!("{:.2}", g.events_per_cut)),
            cell(r, &|g| o(g.first_to_last_s, 1)),
            cell(y, &|g| o(g.first_to_last_s, 1)),
            cell(r, &|g| o(g.gap_s, 2)),
            cell(y, &|g| o(g.gap_s, 2)),
            cell(r, &|g| o(g.back_share, 2)),
            cell(y, &|g| o(g.back_share, 2)),
            cell(r, &|g| o(g.force_forward_n, 1)),
            cell(y, &|g| o(g.force_forward_n, 1)),
            cell(r, &|g| o(g.force_back_n, 1)),
            cell(y, &|g| o(g.force_back_n, 1)),
        );
    }
}

/// Issue 9's bar on a specimen's median episode length, synthetic / real.
pub const ROWS_BAND: (f64, f64) = (0.8, 1.25);
/// Issue 9's bar on a specimen's flagged (cutting) fraction, synthetic / real.
pub const FLAG_BAND: (f64, f64) = (0.7, 1.43);

/// Issue 9's bar on a specimen's blade force, synthetic / real, judged by the joint-torque
/// estimate of both roots ([`TorqueForce`]): the fixture F/T reads about 2.2× the force the real
/// arm's torques carry, and the simulated torques carry exactly the simulated force, so the
/// torques are the reference (docs/results.md, "The force reference").
pub const FORCE_BAND: (f64, f64) = (0.85, 1.15);

/// How many specimens (of those in both roots) are within [`ROWS_BAND`] and [`FLAG_BAND`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Bands {
    /// Specimens in both roots.
    pub specimens: usize,
    /// Of them, median rows per cut within [`ROWS_BAND`] of the real.
    pub rows_within: usize,
    /// Of them, cutting fraction within [`FLAG_BAND`] of the real.
    pub flags_within: usize,
}

/// A specimen's synthetic / real median rows per cut and cutting fraction.
fn ratios(real: &GroupStats, synthetic: &GroupStats) -> (f64, f64) {
    (synthetic.rows_median / real.rows_median, synthetic.cutting_fraction / real.cutting_fraction)
}

/// Counts the specimens within issue 9's bars.
pub fn specimen_bands(specimens: &BTreeMap<u32, (Option<GroupStats>, Option<GroupStats>)>) -> Bands {
    let within = |x: f64, (lo, hi): (f64, f64)| x >= lo && x <= hi;
    let mut b = Bands::default();
    for (r, y) in specimens.values().filter_map(|(r, y)| r.as_ref().zip(y.as_ref())) {
        let (rows, flags) = ratios(r, y);
        b.specimens += 1;
        b.rows_within += within(rows, ROWS_BAND) as usize;
        b.flags_within += within(flags, FLAG_BAND) as usize;
    }
    b
}

/// A table cell: `w` of a side's statistics, or a dash when that root lacks the group.
fn cell<T>(g: &Option<T>, w: &dyn Fn(&T) -> String) -> String {
    g.as_ref().map(w).unwrap_or_else(|| "—".into())
}

/// The lateral-motion table (`crate::dataset::lateral`).
fn lateral_section(s: &mut String, l: &BTreeMap<u32, (Option<LateralStats>, Option<LateralStats>)>) {
    let _ = writeln!(
        s,
        "\n## Across the feed (the blade's base-frame x over the flagged span, forward kinematics of the joint states)\n\nMedians over cuts: the range of x from the first to the last flagged row, the real cuts' odd / even repetitions apart (how much two halves of one session differ), and the mean speed across the feed (summed |Δx| over the span).\n\n| specimen | cuts real / syn | x range (mm) real / syn | real odd / even (mm) | speed across (mm/s) real / syn |\n|---|---|---|---|---|"
    );
    let mm = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{:.1}", 1e3 * v));
    for (k, (r, y)) in l {
        let _ = writeln!(
            s,
            "| {k} | {} / {} | {} / {} | {} | {} / {} |",
            cell(r, &|g| g.cuts.to_string()),
            cell(y, &|g| g.cuts.to_string()),
            cell(r, &|g| mm(Some(g.range_median_m))),
            cell(y, &|g| mm(Some(g.range_median_m))),
            cell(r, &|g| format!("{} / {}", mm(g.range_odd_even_m.0), mm(g.range_odd_even_m.1))),
            cell(r, &|g| mm(Some(g.speed_median_m_per_s))),
            cell(y, &|g| mm(Some(g.speed_median_m_per_s))),
        );
    }
}

/// The cut-height table: the blade's move from the first row to the first flagged row, the
/// held-out score of the level model and the scenario line fitted on every real cut.
fn cut_heights_section(s: &mut String, h: &CutHeights) {
    let mm = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.1}", 1000.0 * v));
    let corr = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
    let _ = writeln!(
        s,
        "\n## Cut height (blade height at the first flagged row minus at the first row; a move is > {:.0} mm)\n\n| | cuts | moving down | moving up | median down (mm) | median up (mm) | corr(start height, move) |\n|---|---|---|---|---|---|---|",
        1000.0 * cut_heights::MOVE_THRESHOLD_M
    );
    for (name, m) in [("real", &h.real), ("synthetic", &h.synthetic)] {
        let _ = writeln!(s, "| {name} | {} | {:.2} | {:.2} | {} | {} | {} |", m.cuts, m.down_share, m.up_share, mm(m.median_down_m), mm(m.median_up_m), corr(m.start_move_correlation));
    }
    if let Some(o) = &h.held_out {
        let _ = writeln!(
            s,
            "\nLevels fitted on the real cuts of odd-numbered specimens and scored on the even ones, and the other way round ({} cuts): the cut height predicted from the start height, RMS error {:.1} mm (median |error| {:.1} mm) against {:.1} mm ({:.1}) for cutting at the start height.",
            o.cuts,
            1000.0 * o.rmse_levels_m,
            1000.0 * o.median_abs_levels_m,
            1000.0 * o.rmse_start_m,
            1000.0 * o.median_abs_start_m
        );
    }
    if let Some(f) = &h.fit {
        let _ = writeln!(
            s,
            "\nThe scenario line fitted on every real cut (`[rod]`; {} downward steps between consecutive repetitions, {} cuts moving down, {} up):\n\n```toml\ncut_levels = {{ count = {}, spacing_m = {:.4} }}\n```",
            f.steps_down, f.moves_down, f.moves_up, f.levels.count, f.levels.spacing_m
        );
    }
}

/// The start-pose table: per joint the within-specimen std and correlations of both roots, the
/// held-out score of an odd-repetition fit, and the scenario lines fitted on every real cut.
fn start_pose_section(s: &mut String, p: &StartPose) {
    let (r, y) = (&p.real, &p.synthetic);
    let _ = writeln!(
        s,
        "\n## Start pose within a specimen (first joint state minus its specimen's mean; real {} cuts of {} specimens, synthetic {} of {})\n\n| | j1 | j2 | j3 | j4 | j5 | j6 |\n|---|---|---|---|---|---|---|",
        r.cuts, r.specimens, y.cuts, y.specimens
    );
    let row = |v: &[f64; N_JOINTS], w: &[f64; N_JOINTS], prec: usize| v.iter().zip(w).map(|(a, b)| format!("{a:.prec$} / {b:.prec$}")).collect::<Vec<_>>().join(" | ");
    let _ = writeln!(s, "| std (rad), real / syn | {} |", row(&r.std_rad, &y.std_rad, 3));
    for i in 0..N_JOINTS {
        let _ = writeln!(s, "| correlation with j{}, real / syn | {} |", i + 1, row(&r.correlation[i], &y.correlation[i], 2));
    }
    if let Some(h) = &p.held_out {
        let _ = writeln!(
            s,
            "\nFitted on the real cuts of odd repetitions, scored on the {} cuts of even ones: mean log-likelihood per cut {:.2} nats with the correlation, {:.2} with independent joints; inside the fit's 90 % ellipsoid {:.2} / {:.2}.",
            h.cuts, h.log_likelihood_correlated, h.log_likelihood_independent, h.inside_p90_correlated, h.inside_p90_independent
        );
    }
    let offsets = r.std_rad.iter().map(|v| format!("  {{ dist = \"normal\", mean = 0.0, std = {v:.3} }},\n")).collect::<String>();
    let corr = r.correlation.iter().map(|row| format!("  [{}],\n", row.iter().map(|v| format!("{v:5.2}")).collect::<Vec<_>>().join(", "))).collect::<String>();
    let _ = writeln!(s, "\nThe scenario lines fitted on every real cut (`[start]`):\n\n```toml\njoint_offset_rad = [\n{offsets}]\njoint_offset_correlation = [\n{corr}]\n```");
}

/// The zero-velocity table: per speed bin, the zero fraction and the share of rows, j1…j6.
fn zero_velocity_section(s: &mut String, z: &ZeroVelocity) {
    let bin_name = |b: usize| match SPEED_BINS_RAD_PER_S.get(b + 1) {
        Some(hi) => format!("{}–{}", SPEED_BINS_RAD_PER_S[b], hi),
        None => format!("≥ {}", SPEED_BINS_RAD_PER_S[b]),
    };
    let table = |s: &mut String, a: &ZeroBins, b: &ZeroBins| {
        let _ = writeln!(s, "| joint speed (rad/s) | zero readings j1…j6, real / syn | share of rows j1…j6, real / syn |\n|---|---|---|");
        let num = |v: f64, prec: usize| if v.is_finite() { format!("{v:.prec$}") } else { "—".into() };
        let pair_at = |f: &dyn Fn(&ZeroBins, usize) -> f64, prec: usize| (0..N_JOINTS).map(|j| format!("{}/{}", num(f(a, j), prec), num(f(b, j), prec))).collect::<Vec<_>>().join(" ");
        let pair = |f: &dyn Fn(&ZeroBins, usize) -> f64| pair_at(f, 2);
        for bin in 0..SPEED_BINS_RAD_PER_S.len() {
            let share = |z: &ZeroBins, j: usize| z.rows[j][bin] as f64 / z.rows[j].iter().sum::<usize>().max(1) as f64;
            let _ = writeln!(s, "| {} | {} | {} |", bin_name(bin), pair(&|z, j| z.fraction(j, bin)), pair(&share));
        }
        let _ = writeln!(s, "| all rows | {} | |", pair_at(&|z, j| z.overall(j), 3));
        let _ = writeln!(s, "| reading RMS in the {} bin (rad/s; a joint standing still) | {} | |", bin_name(0), pair_at(&|z, j| z.rms(j, 0), 4));
    };
    let _ = writeln!(s, "\n## Zero velocity readings by joint speed (speed from the positions, central difference)\n");
    table(s, &z.real, &z.synthetic);
    if let Some(f) = &z.fit {
        let band = f.band_rad_per_s.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", ");
        let _ = writeln!(s, "\nThe synthetic root reads no zero velocity (generated without a dead band). The band that matches the real zero readings bin by bin, fitted on the real cuts of odd repetitions: `velocity_dead_band_rad_per_s = [{band}]`. Held out, the real cuts of even repetitions against the synthetic root read through it:\n");
        table(s, &f.held_out_real, &f.synthetic_with_band);
    }
}

/// Writes `compare.json`, `compare.md` and the overlay plots into `out`.
pub fn write(c: &Comparison, out: &Path) -> Result<Vec<PathBuf>, CompareError> {
    crate::io::create_dir_all(out)?;
    let mut written = Vec::new();
    for (name, bytes) in [("compare.json", serde_json::to_string_pretty(c).expect("serialisable").into_bytes()), ("compare.md", markdown(c).into_bytes())] {
        let p = out.join(name);
        crate::io::write_file(&p, &bytes)?;
        written.push(p);
    }
    let names = vec!["real".to_string(), "synthetic".to_string()];
    let spec_groups = |f: &dyn Fn(&GroupStats) -> f64| -> Vec<BarGroup> {
        c.specimens.iter().map(|(k, (r, y))| BarGroup { category: format!("cut_{k}"), values: vec![r.as_ref().map(f).unwrap_or(f64::NAN), y.as_ref().map(f).unwrap_or(f64::NAN)] }).collect()
    };
    let joint_groups = |f: &dyn Fn(&GroupStats) -> [f64; N_JOINTS]| -> Vec<BarGroup> {
        (0..N_JOINTS).map(|j| BarGroup { category: format!("j{}", j + 1), values: vec![f(&c.overall.0)[j], f(&c.overall.1)[j]] }).collect()
    };
    let plots: Vec<(&str, &str, &str, Vec<BarGroup>)> = vec![
        ("compare_rows_per_cut.png", "Rows per cut (10 Hz, after trimming)", "rows", spec_groups(&|g| g.rows_mean)),
        ("compare_cutting_fraction.png", "Fraction of rows flagged cutting", "fraction", spec_groups(&|g| g.cutting_fraction)),
        ("compare_speed.png", "Mean joint speed, all cuts", "rad/s", joint_groups(&|g| g.speed_mean_rad_per_s)),
        ("compare_torque_signature.png", "Cutting torque signature: mean |τ − median| while flagged", "N·m", joint_groups(&|g| g.torque_dev_cutting_nm)),
        ("compare_torque_free.png", "Mean torque in free motion", "N·m", joint_groups(&|g| g.torque_free_nm)),
    ];
    if let Some(tf) = &c.torque_force {
        let groups: Vec<BarGroup> = tf.flagged_mean_n.iter().map(|(k, (r, y))| BarGroup { category: format!("cut_{k}"), values: vec![r.unwrap_or(f64::NAN), y.unwrap_or(f64::NAN)] }).collect();
        let p = out.join("compare_torque_force.png");
        bar_chart(&p, "Blade force from the joint torques, mean on flagged rows (unscaled)", "|F| [N]", &names, &groups)?;
        written.push(p);
    }
    for (file, title, y, groups) in plots {
        let p = out.join(file);
        bar_chart(&p, title, y, &names, &groups)?;
        written.push(p);
    }
    Ok(written)
}

/// [`write`] plus the contact-force overlay of [`show_contact`] when the real root has F/T data.
pub fn write_all(c: &Comparison, real: &Dataset, synthetic: &Dataset, out: &Path) -> Result<Vec<PathBuf>, CompareError> {
    let mut written = write(c, out)?;
    if c.contact.values().any(|(r, _)| r.is_some()) {
        show_contact(real, synthetic, out)?;
        written.push(out.join("compare_contact_force.png"));
    }
    Ok(written)
}

/// A comparison that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A root's F/T or contact file could not be read.
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    /// Plotting failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Intervals `[t0, t1)` of rows flagged cutting.
fn flagged_spans(c: &Cut) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut start = None;
    for (i, &f) in c.cutting.iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(c.time_s[i]),
            (false, Some(t0)) => {
                spans.push((t0, c.time_s[i]));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(t0), Some(&t1)) = (start, c.time_s.last()) {
        spans.push((t0, t1 + 0.1));
    }
    spans
}

/// Draws `synthetic` next to `real`: positions, velocities and torques of the six joints
/// (3 × 6 panels), with the synthetic cut's flagged rows shaded.
pub fn show_episode(real: &Cut, synthetic: &Cut, out: &Path) -> Result<(), PlotError> {
    use crate::plot::{time_series_grid, Panel, Trace};
    let mut panels = Vec::new();
    let channels: [(&str, &str, fn(&Cut, usize, usize) -> f64); 3] =
        [("position", "rad", |c, r, j| c.position_rad[r][j]), ("velocity", "rad/s", |c, r, j| c.velocity_rad_per_s[r][j]), ("torque", "N·m", |c, r, j| c.torque_nm[r][j])];
    for (name, unit, get) in channels {
        for j in 0..N_JOINTS {
            let trace = |label: &str, c: &Cut| Trace { name: label.to_string(), t_s: c.time_s.clone(), values: (0..c.len()).map(|r| get(c, r, j)).collect() };
            panels.push(Panel {
                title: format!("j{} {name}", j + 1),
                y_label: unit.into(),
                traces: vec![trace(&format!("real {}", real.name()), real), trace(&format!("synthetic {}", synthetic.name()), synthetic)],
            });
        }
    }
    time_series_grid(out, &format!("{} (real) vs {} (synthetic); shaded: synthetic rows flagged cutting", real.name(), synthetic.name()), &panels, N_JOINTS, &flagged_spans(synthetic))
}

/// Aligned mean force trace: 0.1 s samples from 1 s before to 4 s after the first contact
/// window of each episode, averaged over episodes (NaN where no episode has a sample).
fn aligned_mean(traces: &[Vec<(f64, f64)>]) -> Vec<f64> {
    let (before, after) = (10usize, 40usize);
    let mut sum = vec![0.0; before + after];
    let mut n = vec![0usize; before + after];
    for t in traces {
        let Some(i0) = t.iter().position(|&(m, v)| crate::dataset::ft::is_contact(m, v)) else { continue };
        for k in 0..before + after {
            let i = i0 as isize + k as isize - before as isize;
            if i >= 0 && (i as usize) < t.len() {
                sum[k] += t[i as usize].0;
                n[k] += 1;
            }
        }
    }
    sum.iter().zip(&n).map(|(s, &c)| if c > 0 { s / c as f64 } else { f64::NAN }).collect()
}

/// Plots, per specimen with F/T data in the real root, the mean contact force (0.1 s means,
/// aligned at the first contact window) of the real fixture sensor and of the synthetic cuts'
/// F/T-equivalent force (`contact.csv`): the flat top, its level and its thickness scaling.
pub fn show_contact(real: &Dataset, synthetic: &Dataset, out: &Path) -> Result<(), CompareError> {
    use crate::plot::{time_series_grid, Panel, Trace};
    let ft_dir = real.root.join(crate::dataset::layout::FT_DIR);
    let mut panels = Vec::new();
    for spec in real.specimens() {
        let dir = ft_dir.join(format!("cut_{spec}"));
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        let mut files: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "csv")).collect();
        files.sort();
        let mut real_traces = Vec::new();
        for f in files {
            let forces = crate::dataset::ft::read_forces(&f)?;
            real_traces.push(crate::dataset::ft::windows(&forces));
        }
        let mut syn_traces = Vec::new();
        for c in synthetic.cuts.iter().filter(|c| c.specimen == spec) {
            let rows = crate::dataset::layout::cut_contact(c)?;
            if let Some(rows) = rows {
                syn_traces.push(rows.iter().map(|r| (r.ft_force_n, r.ft_vibration_n)).collect());
            }
        }
        let real_mean = aligned_mean(&real_traces);
        if real_mean.iter().all(|v| v.is_nan()) {
            continue;
        }
        let t_s: Vec<f64> = (0..real_mean.len()).map(|k| k as f64 * 0.1 - 1.0).collect();
        let thickness = real.cuts.iter().find(|c| c.specimen == spec).map(|c| crate::dataset::labels::THICKNESS_NAMES[c.thickness]).unwrap_or("");
        panels.push(Panel {
            title: format!("cut_{spec} ({thickness}), {} real / {} synthetic cuts", real_traces.len(), syn_traces.len()),
            y_label: "|F| (N), 0.1 s mean".into(),
            traces: vec![Trace { name: "real fixture F/T".into(), t_s: t_s.clone(), values: real_mean }, Trace { name: "synthetic".into(), t_s, values: aligned_mean(&syn_traces) }],
        });
    }
    let p = out.join("compare_contact_force.png");
    time_series_grid(&p, "Contact force aligned at the first contact window, mean over cuts", &panels, panels.len().clamp(1, 5), &[])?;
    Ok(())
}
