//! `cutbench replay`: drive the simulated arm with the operator's recorded Cartesian velocity
//! commands from the recorded start configuration, and compare the simulated joint states with
//! the recorded ones — the sharpest test of the controller and contact models.
//!
//! The rod is placed where the recorded cut starts: at the simulated blade's position at the
//! time of the first row the export's heuristic flags (from a first, rod-free pass up to that
//! time), beside the blade path as in the scenarios. Every other parameter is the centre of the scenario's distributions.
//! Rows compared: those the export keeps (moving rows), at the recorded joint-state times
//! (nearest simulated 10 Hz sample); phase `contact` = the export's flag, `free` = rows outside
//! the cut phase (more than 1 s before the first or after the last flagged row), `cut_unflagged`
//! = the rest (inside the cut phase, not flagged: where the flag misses contact).
//!
//! The simulated readings are the sensor model's expected reading (no white noise, no drifting
//! model error: [`crate::sim::sensor::SensorSample::expected`]); how much more the recorded
//! readings vary from row to row is [`super::reading_variation`]'s table.

use super::bag::{read_bag, Bag, BagError};
use super::reading_variation;
use crate::dataset::heuristic::{cutting_flag, kept_rows};
use crate::dataset::lateral::{by_specimen, lateral_motion, LateralMotion, LateralStats};
use crate::dataset::{Cut, N_JOINTS};
use crate::robot::Kinematics;
use crate::sim::episode::{self, Driver};
use crate::sim::generate::{GenerateError, Plan};
use crate::sim::specimen::Specimen;
use crate::sim2real::error::Sim2RealError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Channels compared.
pub const CHANNELS: [&str; 3] = ["position", "velocity", "torque"];
/// Phases compared.
pub const PHASES: [&str; 3] = ["free", "contact", "cut_unflagged"];
/// The cut phase extends this far beyond the first and last flagged rows, s.
pub const CUT_PHASE_MARGIN_S: f64 = 1.0;

/// Squared-error sums per channel, phase and joint, with row counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Errors {
    /// `sq[channel][phase][joint]`.
    pub sq: BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>>,
    /// Rows per phase.
    pub rows: BTreeMap<String, usize>,
    /// Row-to-row variation of the torque readings in free motion, recorded and simulated.
    #[serde(default)]
    pub torque_variation: reading_variation::Sums,
}

impl Errors {
    fn add(&mut self, channel: &str, phase: &str, j: usize, e: f64) {
        self.sq.entry(channel.into()).or_default().entry(phase.into()).or_insert([0.0; N_JOINTS])[j] += e * e;
    }

    /// Adds the sums and counts of `o`.
    pub fn merge(&mut self, o: &Errors) {
        for (c, p) in &o.sq {
            for (ph, v) in p {
                let t = self.sq.entry(c.clone()).or_default().entry(ph.clone()).or_insert([0.0; N_JOINTS]);
                for j in 0..N_JOINTS {
                    t[j] += v[j];
                }
            }
        }
        for (ph, n) in &o.rows {
            *self.rows.entry(ph.clone()).or_default() += n;
        }
        self.torque_variation.merge(&o.torque_variation);
    }

    /// RMSE per channel, phase and joint.
    pub fn rmse(&self) -> BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>> {
        self.sq
            .iter()
            .map(|(c, p)| {
                (
                    c.clone(),
                    p.iter()
                        .map(|(ph, v)| {
                            let n = *self.rows.get(ph).unwrap_or(&0) as f64;
                            (ph.clone(), v.map(|x| if n > 0.0 { (x / n).sqrt() } else { f64::NAN }))
                        })
                        .collect(),
                )
            })
            .collect()
    }
}

/// A replayed cut: the recorded and the simulated joint states at the compared rows.
pub struct Replayed {
    /// Recorded rows (export-kept), with the export's flag.
    pub recorded: Cut,
    /// Simulated rows at the same times.
    pub simulated: Cut,
    /// Errors.
    pub errors: Errors,
    /// The simulated episode's summary (contact force statistics among them).
    pub summary: crate::sim::episode::EpisodeSummary,
    /// How far the blade moves across the feed over the recorded flagged span, recorded and
    /// simulated (`None` with fewer than two flagged rows).
    pub across_feed: Option<AcrossFeed>,
}

/// The blade's motion across the feed over a cut's flagged span ([`crate::dataset::lateral`]),
/// recorded and replayed: whether the simulated arm carries the blade sideways as the real one
/// did under the same commands.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AcrossFeed {
    /// The recorded joint states.
    pub recorded: LateralMotion,
    /// The simulated ones.
    pub simulated: LateralMotion,
}

fn cut_of(name_specimen: u32, repetition: u32, path: &Path, material: usize, thickness: usize) -> Cut {
    Cut {
        specimen: name_specimen,
        repetition,
        path: path.to_path_buf(),
        material,
        thickness,
        time_s: Vec::new(),
        position_rad: Vec::new(),
        velocity_rad_per_s: Vec::new(),
        torque_nm: Vec::new(),
        cutting: Vec::new(),
    }
}

/// Where a replayed bag's specimen and repetition came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Identity {
    /// The bag's file name, `cut_C_R.bag`.
    FileName,
    /// `--specimen` and `--repetition`.
    Flags,
}

/// The specimen and repetition of the bag at `path`: from its file name `cut_C_R.bag`, or from
/// the flags when the name does not say; flags that contradict the name are an error.
pub fn bag_identity(path: &Path, specimen: Option<u32>, repetition: Option<u32>) -> Result<(u32, u32, Identity), Sim2RealError> {
    let from_name = path
        .file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_suffix(".bag"))
        .and_then(|n| n.strip_prefix("cut_"))
        .and_then(|n| n.split_once('_'))
        .and_then(|(c, r)| Some((c.parse::<u32>().ok()?, r.parse::<u32>().ok()?)));
    match (from_name, specimen, repetition) {
        (Some((c, r)), s, p) => {
            if s.is_some_and(|s| s != c) || p.is_some_and(|p| p != r) {
                return Err(Sim2RealError::data(
                    path,
                    format!(
                        "the file name says specimen {c} repetition {r}, but --specimen {} --repetition {} were given",
                        s.map_or("-".into(), |v| v.to_string()),
                        p.map_or("-".into(), |v| v.to_string())
                    ),
                ));
            }
            Ok((c, r, Identity::FileName))
        }
        (None, Some(c), Some(r)) => Ok((c, r, Identity::Flags)),
        (None, _, _) => Err(Sim2RealError::data(path, "the file name is not cut_C_R.bag, so pass the cut it records with --specimen C --repetition R")),
    }
}

/// Checks a bag against the real root's export of cut `cut_C_R`: the export's first row must be
/// one of the bag's joint states (positions within 1e-4 rad). `Ok(false)` when the root has no
/// export of that cut (nothing to check against).
pub fn check_against_export(bag: &Bag, real: &Path, specimen: u32, repetition: u32) -> Result<bool, Sim2RealError> {
    let dir = crate::dataset::layout::cut_dir(real, specimen, repetition);
    if !dir.is_dir() {
        return Ok(false);
    }
    let cut = crate::dataset::loader::load_cut(&dir, specimen, repetition)?;
    let q0 = cut.position_rad[0];
    if bag.joint_states.iter().any(|js| js.position_rad.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-4)) {
        Ok(true)
    } else {
        Err(Sim2RealError::data(&dir, format!("the bag's joint states do not contain this export's first row: is the bag really cut_{specimen}_{repetition}?")))
    }
}

/// Replays one bag of `specimen` with the plan's scenario.
pub fn replay(plan: &Plan, bag: &Bag, specimen: &Specimen, repetition: u32, path: &Path) -> Option<Replayed> {
    let js = &bag.joint_states;
    let t0 = js.first()?.time_s;
    let kin = Kinematics::new(&plan.robot).ok()?;
    let mut scenario = plan.scenario.clone();
    scenario.randomize.clear();
    let mut params = scenario.sample_episode(&plan.catalogue, specimen, repetition);
    params.start_q_rad = js[0].position_rad;
    params.start_tool_m = kin.tool(&params.start_q_rad).position;
    // A replay predicts what the real sensors read: their expected reading, not one draw of
    // their noise (which would only add its own variance to every error).
    params.sensor = params.sensor.expected();
    // The export's rows and labels (the flag on the kept rows, as the export computes it).
    let keep = kept_rows(&js.iter().map(|j| j.velocity_rad_per_s).collect::<Vec<_>>());
    keep.first()?;
    let flags = cutting_flag(&keep.iter().map(|&i| js[i].effort_nm).collect::<Vec<_>>());
    let commands: Vec<(f64, [f64; 6])> = bag.commands.iter().map(|(t, c)| (t - t0, *c)).collect();
    let dt_row = 1.0 / scenario.physics.sample_rate_hz;
    let row_at = |tau: f64, n: usize| ((tau / dt_row).round() as usize).saturating_sub(1).min(n.saturating_sub(1));
    // The rod goes where the *simulated* blade is when the recording's first flag is raised: a
    // first pass without a rod, up to that time, gives the simulated arm's pose there (the
    // open-loop replay drifts by centimetres at the wrist, which would make the blade miss a
    // rod placed at the recorded blade position).
    params.rod.center_xy_m = [10.0, 10.0];
    if let Some(k) = flags.iter().position(|&f| f) {
        let tau = js[keep[k]].time_s - t0;
        let free = episode::run_with(&scenario, &plan.robot, &kin, params.clone(), Driver::Recorded { commands: &commands, duration_s: tau + 2.0 * dt_row });
        let q = free.raw_rows.get(row_at(tau, free.raw_rows.len())).map(|r| r.position_rad).unwrap_or(js[keep[k]].position_rad);
        let blade = kin.blade(&q).position;
        let r = &mut params.rod;
        let near_face_y = blade[1] - r.blade_radius_m;
        r.center_xy_m = [blade[0] + params.lateral_offset_m, near_face_y - 0.5 * r.thickness_m];
        r.bottom_z_m = blade[2];
        r.top_z_m = blade[2];
    }
    let duration = js.last()?.time_s - t0 + 0.1;
    let ep = episode::run_with(&scenario, &plan.robot, &kin, params, Driver::Recorded { commands: &commands, duration_s: duration });
    let (mut rec, mut sim) =
        (cut_of(specimen.number, repetition, path, specimen.material_label, specimen.thickness_label), cut_of(specimen.number, repetition, path, specimen.material_label, specimen.thickness_label));
    let mut errors = Errors::default();
    let flagged_t: Vec<f64> = keep.iter().zip(&flags).filter(|(_, f)| **f).map(|(&i, _)| js[i].time_s - t0).collect();
    let cut_phase = |tau: f64| match (flagged_t.first(), flagged_t.last()) {
        (Some(a), Some(b)) => tau >= a - CUT_PHASE_MARGIN_S && tau <= b + CUT_PHASE_MARGIN_S,
        _ => false,
    };
    // The previous compared row, when in free motion: (time, simulated row, recorded torque,
    // simulated torque). A pair needs consecutive simulated rows too (the recorded timestamps
    // jitter: two of the 3,386 pairs of session 22's fitted cuts did not map to them).
    let mut last_free: Option<(f64, usize, [f64; N_JOINTS], [f64; N_JOINTS])> = None;
    // The speed the simulated noise grows with is the true joint speed; the driver reports it
    // scaled (`[sensor] velocity_scale`, its centre here).
    let velocity_scale = scenario.sensor.velocity_scale.center();
    for (n, &i) in keep.iter().enumerate() {
        let tau = js[i].time_s - t0;
        let k = row_at(tau, ep.raw_rows.len());
        let Some(s) = ep.raw_rows.get(k) else { continue };
        let flag = flags[n];
        let phase = if flag {
            "contact"
        } else if cut_phase(tau) {
            "cut_unflagged"
        } else {
            "free"
        };
        *errors.rows.entry(phase.into()).or_default() += 1;
        if phase == "free" {
            if let Some((_, _, rec_prev, sim_prev)) = last_free.filter(|(t_prev, k_prev, _, _)| tau - t_prev <= reading_variation::MAX_PAIR_GAP_S && *k_prev + 1 == k) {
                for j in 0..N_JOINTS {
                    errors.torque_variation.add(j, js[i].velocity_rad_per_s[j] / velocity_scale, js[i].effort_nm[j] - rec_prev[j], s.torque_nm[j] - sim_prev[j]);
                }
            }
            last_free = Some((tau, k, js[i].effort_nm, s.torque_nm));
        } else {
            last_free = None;
        }
        for j in 0..N_JOINTS {
            errors.add("position", phase, j, s.position_rad[j] - js[i].position_rad[j]);
            errors.add("velocity", phase, j, s.velocity_rad_per_s[j] - js[i].velocity_rad_per_s[j]);
            errors.add("torque", phase, j, s.torque_nm[j] - js[i].effort_nm[j]);
        }
        for (c, src_q, src_v, src_t) in [(&mut rec, js[i].position_rad, js[i].velocity_rad_per_s, js[i].effort_nm), (&mut sim, s.position_rad, s.velocity_rad_per_s, s.torque_nm)] {
            c.time_s.push(tau);
            c.position_rad.push(src_q);
            c.velocity_rad_per_s.push(src_v);
            c.torque_nm.push(src_t);
            c.cutting.push(flag);
        }
    }
    let x = |q: &[f64; N_JOINTS]| kin.blade(q).position[0];
    let across_feed = match (lateral_motion(&[&rec], x).first(), lateral_motion(&[&sim], x).first()) {
        (Some(&recorded), Some(&simulated)) => Some(AcrossFeed { recorded, simulated }),
        _ => None,
    };
    Some(Replayed { recorded: rec, simulated: sim, errors, summary: ep.summary, across_feed })
}

/// One replayed cut in `replay.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutReplay {
    /// `cut_C_R`.
    pub cut: String,
    /// RMSE per channel, phase and joint.
    pub rmse: BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>>,
    /// Rows compared per phase.
    pub rows: BTreeMap<String, usize>,
    /// The blade's motion across the feed, recorded and simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub across_feed: Option<AcrossFeed>,
}

impl CutReplay {
    /// The `replay.json` entry of a replayed cut.
    pub fn of(cut: String, r: &Replayed) -> CutReplay {
        CutReplay { cut, rmse: r.errors.rmse(), rows: r.errors.rows.clone(), across_feed: r.across_feed }
    }
}

/// Per specimen, the median motion across the feed of the replayed cuts: (recorded, simulated).
pub fn across_feed_by_specimen(per_cut: &[CutReplay]) -> BTreeMap<u32, (LateralStats, LateralStats)> {
    let (rec, sim): (Vec<LateralMotion>, Vec<LateralMotion>) = per_cut.iter().filter_map(|c| c.across_feed).map(|a| (a.recorded, a.simulated)).unzip();
    let (rec, sim) = (by_specimen(&rec), by_specimen(&sim));
    rec.into_iter().filter_map(|(k, r)| sim.get(&k).map(|s| (k, (r, s.clone())))).collect()
}

/// Which bags `replay --all` replays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BagSelection {
    /// Every bag.
    All,
    /// The cuts `identify` holds out (even repetitions).
    HeldOut,
    /// The cuts `identify` fits (odd repetitions).
    Fitted,
}

/// Replays the bags under `real/robot_data` that `which` selects; returns the pooled errors and
/// the per-cut figures.
pub fn replay_all(plan: &Plan, real: &Path, which: BagSelection, progress: bool) -> Result<(Errors, Vec<CutReplay>), BagError> {
    let dir = real.join(crate::dataset::layout::BAG_DIR);
    let mut bags: Vec<(u32, u32, PathBuf)> = Vec::new();
    let rd = std::fs::read_dir(&dir).map_err(|e| BagError::Open { path: dir.clone(), message: e.to_string() })?;
    for e in rd.flatten() {
        let p = e.path();
        let Some(spec) = p.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("cut_")).and_then(|n| n.parse::<u32>().ok()) else { continue };
        for f in std::fs::read_dir(&p).map_err(|e| BagError::Open { path: p.clone(), message: e.to_string() })?.flatten() {
            let fp = f.path();
            let rep = fp.file_stem().and_then(|n| n.to_str()).and_then(|n| n.rsplit('_').next()).and_then(|n| n.parse::<u32>().ok());
            if let (Some(rep), true) = (rep, fp.extension().is_some_and(|x| x == "bag")) {
                let keep = match which {
                    BagSelection::All => true,
                    BagSelection::HeldOut => rep % 2 == 0,
                    BagSelection::Fitted => rep % 2 == 1,
                };
                if !keep {
                    continue;
                }
                bags.push((spec, rep, fp));
            }
        }
    }
    bags.sort();
    let specimens = plan.catalogue.specimens();
    let pb = indicatif::ProgressBar::with_draw_target(Some(bags.len() as u64), crate::progress::target(progress));
    let results: Vec<Result<Option<(CutReplay, Errors)>, BagError>> = bags
        .par_iter()
        .map(|(spec, rep, path)| {
            let bag = read_bag(path)?;
            let Some(s) = specimens.iter().find(|s| s.number == *spec) else { return Ok(None) };
            let r = replay(plan, &bag, s, *rep, path);
            pb.inc(1);
            Ok(r.map(|r| (CutReplay::of(format!("cut_{spec}_{rep}"), &r), r.errors)))
        })
        .collect();
    pb.finish_and_clear();
    let mut pooled = Errors::default();
    let mut per_cut = Vec::new();
    for r in results {
        if let Some((c, e)) = r? {
            pooled.merge(&e);
            per_cut.push(c);
        }
    }
    Ok((pooled, per_cut))
}

/// Writes `replay.json` (`rmse.<channel>.<phase>` = six per-joint values, pooled over all
/// compared rows; `rows`; `per_cut`; `torque_reading_variation`, the recorded readings' excess
/// variation over the simulated ones and what the scenario's sensor already varies by,
/// `known`) into `out`.
pub fn write(out: &Path, pooled: &Errors, per_cut: &[CutReplay], known: &reading_variation::KnownVariation) -> Result<(), GenerateError> {
    std::fs::create_dir_all(out).map_err(|source| GenerateError::Io { path: out.to_path_buf(), source })?;
    let json = serde_json::json!({
        "rmse": pooled.rmse(),
        "rows": pooled.rows,
        "units": "position rad, velocity rad/s, torque N·m; phase contact = the export's heuristic flag, free = outside the cut phase (first flag − 1 s … last flag + 1 s), cut_unflagged = inside it, not flagged",
        "per_cut": per_cut,
        "torque_reading_variation": {
            "about": "free motion, consecutive rows (recorded and simulated): sqrt(E[dtau^2]/2) of the recorded and the simulated expected readings by joint speed (recorded / the centre of the scenario's velocity_scale); excess = sqrt(recorded^2 - simulated^2 - parked^2 - drift_row^2), parked = the scenario's torque_noise_nm, drift_row = torque_drift_nm * sqrt(1 - exp(-row dt / torque_drift_corr_s)) (negative: the simulation varies more); fit: excess ~ running_nm + per_speed * speed over bins with at least 30 pairs",
            "bin_edges_rad_per_s": reading_variation::BIN_EDGES_RAD_PER_S,
            "parked_noise_nm": known.parked_nm,
            "drift_row_nm": known.drift_row_nm,
            "joints": pooled.torque_variation.report(known),
        },
        "across_feed_by_specimen": across_feed_by_specimen(per_cut).into_iter().map(|(k, (r, s))| (format!("cut_{k}"), serde_json::json!({ "recorded": r, "simulated": s }))).collect::<serde_json::Map<_, _>>(),
    });
    let p = out.join("replay.json");
    crate::io::write_atomic(&p, serde_json::to_string_pretty(&json).expect("serialisable").as_bytes()).map_err(|source| GenerateError::Io { path: p, source })
}
