//! Fitting the firmware map ([`crate::sim::firmware`]) to the firmware's own answer, the
//! recorded joint reference, in four stages:
//!
//! 1. **Linear conditioning** (dead time, lag, x/y and z gains, dead band): the reference tool
//!    point's displacement over each 0.1 s interval against the filtered commanded velocity
//!    integrated over it, Huber loss, Nelder–Mead. One-step: every interval starts from the
//!    recorded reference, so errors do not accumulate.
//! 2. **Angular conditioning** (gain, dead band): the reference's tilt (tool-frame rotation
//!    about x and y) over intervals near angular commands.
//! 3. **Redundancy**: given the reference's own tool velocity and tilt rate, joints 1–5 follow
//!    from the five translation and tilt rows (no parameter; reported as how much it explains);
//!    the yaw rule `q̇6 = yaw_hold q̇6,hold + yaw_follow_j1 q̇1` by linear least squares.
//! 4. **Open loop** (evaluation only): the whole map integrated over whole cuts from the first
//!    recorded reference, as a replay does ([`open_loop_error`]). Nothing is tuned on it: tuning
//!    the damping or the upward gain to it was tried and degenerates (it damps the wrist
//!    everywhere, or switches upward moves off), because it trades realistic motion for less
//!    drift on the cuts whose upward moves the firmware stopped.
//!
//! The damping near singular poses is not fitted either: it acts only below the 1st
//! percentile of the smallest singular value seen in the data (stage 3), where the firmware was
//! never observed, and keeps the integration away from singular poses.

use super::data::IdCut;
use crate::robot::Kinematics;
use crate::sim::controller::dls;
use crate::sim::firmware::{joint_speeds, Firmware, FirmwareParams, TwistFilter};
use crate::sim2real::calibrate::nelder_mead;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// A starting point: the hand-set controller's measured values where they exist.
pub fn initial() -> FirmwareParams {
    FirmwareParams {
        loop_period_s: 0.01,
        dead_time_s: 0.05,
        lag_s: 0.1,
        gain_xy: 0.77,
        gain_z_down: 0.77,
        gain_z_up: 0.4,
        gain_angular: 0.6,
        dead_band_linear_m_per_s: 0.002,
        dead_band_angular_rad_per_s: 0.1,
        damping: 0.05,
        singular_threshold: 0.05,
        yaw_hold: 1.0,
        yaw_follow_j1: 0.0,
    }
}

/// Commands on the firmware's loop grid, zero-order hold, from 1 s before the first reference.
struct Grid {
    t0: f64,
    dt: f64,
    u: Vec<[f64; 6]>,
}

fn grid(cut: &IdCut, dt: f64) -> Grid {
    let t0 = cut.ref_t[0] - 1.0;
    let t1 = *cut.ref_t.last().expect("a cut has references");
    let n = ((t1 - t0) / dt).ceil() as usize + 1;
    let mut u = Vec::with_capacity(n);
    let mut k = 0;
    let mut cur = [0.0; 6];
    for i in 0..n {
        let t = t0 + i as f64 * dt;
        while k < cut.commands.len() && cut.commands[k].0 <= t {
            cur = cut.commands[k].1;
            k += 1;
        }
        u.push(cur);
    }
    Grid { t0, dt, u }
}

impl Grid {
    /// Cumulative integral of the filtered twist at the grid times.
    fn integral(&self, p: &FirmwareParams) -> Vec<[f64; 6]> {
        let mut f = TwistFilter::new(p);
        let mut c = vec![[0.0; 6]; self.u.len() + 1];
        for (i, u) in self.u.iter().enumerate() {
            let v = f.step(u);
            c[i + 1] = std::array::from_fn(|k| c[i][k] + v[k] * self.dt);
        }
        c
    }

    /// Linear interpolation of a cumulative series at time `t`.
    fn at(&self, c: &[[f64; 6]], t: f64) -> [f64; 6] {
        let x = ((t - self.t0) / self.dt).clamp(0.0, (c.len() - 1) as f64);
        let i = (x.floor() as usize).min(c.len() - 2);
        let f = x - i as f64;
        std::array::from_fn(|k| (1.0 - f) * c[i][k] + f * c[i + 1][k])
    }
}

fn huber(r: f64, d: f64) -> f64 {
    if r.abs() <= d {
        0.5 * r * r
    } else {
        d * (r.abs() - 0.5 * d)
    }
}

/// Rotation vector of the rotation matrix `m` (row-major), rad.
pub fn rotvec(m: &[[f64; 3]; 3]) -> [f64; 3] {
    let c = ((m[0][0] + m[1][1] + m[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
    let th = c.acos();
    let v = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]];
    if th < 1e-9 {
        return [0.5 * v[0], 0.5 * v[1], 0.5 * v[2]];
    }
    let s = th / (2.0 * th.sin());
    [v[0] * s, v[1] * s, v[2] * s]
}

fn rel(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    // aᵀ b
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[k][r] * b[k][c]).sum()))
}

/// One-step intervals of a cut: `(k, dt)` for consecutive references 0.05–0.16 s apart.
fn intervals(cut: &IdCut) -> impl Iterator<Item = (usize, f64)> + '_ {
    (0..cut.ref_t.len().saturating_sub(1)).map(move |k| (k, cut.ref_t[k + 1] - cut.ref_t[k])).filter(|(_, dt)| (0.05..=0.16).contains(dt))
}

struct Prepared<'a> {
    cut: &'a IdCut,
    grid: Grid,
}

fn prepare<'a>(cuts: &[&'a IdCut], dt: f64) -> Vec<Prepared<'a>> {
    cuts.iter().map(|c| Prepared { cut: c, grid: grid(c, dt) }).collect()
}

/// Stage 1 and 2 losses.
fn linear_loss(p: &FirmwareParams, data: &[Prepared]) -> f64 {
    data.par_iter()
        .map(|d| {
            let c = d.grid.integral(p);
            let mut s = 0.0;
            for (k, _) in intervals(d.cut) {
                let (a, b) = (d.grid.at(&c, d.cut.ref_t[k]), d.grid.at(&c, d.cut.ref_t[k + 1]));
                for ax in 0..3 {
                    let pred = b[ax] - a[ax];
                    let real = d.cut.ref_p[k + 1][ax] - d.cut.ref_p[k][ax];
                    s += huber(pred - real, 1e-3);
                }
            }
            s
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum() // summed in cut order: the same bytes whatever the thread count
}

fn angular_loss(p: &FirmwareParams, data: &[Prepared]) -> f64 {
    data.par_iter()
        .map(|d| {
            let c = d.grid.integral(p);
            let mut s = 0.0;
            for (k, _) in intervals(d.cut) {
                let (t0, t1) = (d.cut.ref_t[k], d.cut.ref_t[k + 1]);
                if d.cut.angular_command_max(t0 - 0.5, t1) == 0.0 {
                    continue;
                }
                let (a, b) = (d.grid.at(&c, t0), d.grid.at(&c, t1));
                let w = rotvec(&rel(&d.cut.ref_r[k], &d.cut.ref_r[k + 1]));
                for ax in 0..2 {
                    s += huber(b[3 + ax] - a[3 + ax] - w[ax], 5e-3);
                }
            }
            s
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum() // summed in cut order: the same bytes whatever the thread count
}

/// Per-joint one-step statistics of a joint-speed predictor.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SpeedFit {
    /// RMSE per joint, rad/s.
    pub rmse_rad_per_s: [f64; 6],
    /// R² per joint (1 − SSE / Σ q̇²; 0 = no better than predicting no motion).
    pub r2: [f64; 6],
    /// Intervals scored.
    pub intervals: usize,
}

fn score(pairs: &[([f64; 6], [f64; 6])]) -> SpeedFit {
    let n = pairs.len().max(1) as f64;
    let mut sse = [0.0; 6];
    let mut sst = [0.0; 6];
    for (pred, real) in pairs {
        for j in 0..6 {
            sse[j] += (pred[j] - real[j]).powi(2);
            sst[j] += real[j].powi(2);
        }
    }
    SpeedFit { rmse_rad_per_s: sse.map(|s| (s / n).sqrt()), r2: std::array::from_fn(|j| if sst[j] > 0.0 { 1.0 - sse[j] / sst[j] } else { f64::NAN }), intervals: pairs.len() }
}

/// Reference speed samples without angular commands: `(q_mid, q̇, tool twist of the reference)`.
fn speed_samples(cuts: &[&IdCut], kin: &Kinematics) -> Vec<([f64; 6], [f64; 6], [f64; 6], [[f64; 6]; 6], [[f64; 3]; 3])> {
    let mut out = Vec::new();
    for cut in cuts {
        for (k, dt) in intervals(cut) {
            if cut.angular_command_max(cut.ref_t[k] - 0.5, cut.ref_t[k + 1]) > 0.0 {
                continue;
            }
            let qd: [f64; 6] = std::array::from_fn(|j| (cut.ref_q[k + 1][j] - cut.ref_q[k][j]) / dt);
            if qd.iter().all(|v| v.abs() < 1e-3) {
                continue;
            }
            let q: [f64; 6] = std::array::from_fn(|j| 0.5 * (cut.ref_q[k + 1][j] + cut.ref_q[k][j]));
            let (f, jac) = kin.tool_frame_and_jacobian(&q);
            let mut tw = [0.0; 6];
            for r in 0..6 {
                let base: f64 = (0..6).map(|c| jac[r][c] * qd[c]).sum();
                tw[r] = base;
            }
            // Angular part in the tool frame.
            let wb = [tw[3], tw[4], tw[5]];
            for a in 0..3 {
                tw[3 + a] = (0..3).map(|b| f.rotation[b][a] * wb[b]).sum();
            }
            out.push((q, qd, tw, jac, f.rotation));
        }
    }
    out
}

/// Stage 3 result: what the redundancy structure explains, and the yaw rule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RedundancyFit {
    /// Predicting no motion.
    pub zero: SpeedFit,
    /// The hand-set controller's map: damped least squares on the 6 × 6 Jacobian, orientation
    /// held (base frame), its damping.
    pub hand_set_dls: SpeedFit,
    /// An exact 6 × 6 inverse holding the orientation.
    pub exact_6x6: SpeedFit,
    /// The identified structure (joints 1–5 from translation and tilt; joint 6 by the yaw rule).
    pub identified: SpeedFit,
    /// Yaw rule coefficients `(yaw_hold, yaw_follow_j1)`.
    pub yaw_rule: (f64, f64),
    /// 1st percentile of the five-row matrix's smallest singular value over the fitted
    /// references, m: the firmware is never seen closer to a singular pose, so its behaviour
    /// there is not identified; the model damps only below this.
    pub singular_value_p1: f64,
}

/// Stage 3 on `train`, scored on `test`.
pub fn fit_redundancy(train: &[&IdCut], test: &[&IdCut], kin: &Kinematics, hand_set_damping: f64) -> RedundancyFit {
    let none = FirmwareParams { damping: 0.0, singular_threshold: 0.0, yaw_hold: 1.0, yaw_follow_j1: 0.0, ..initial() };
    let big = [1e9; 6];
    // Yaw rule: regress the firmware's q̇6 on the yaw-holding q̇6 and q̇1 (through the origin).
    let mut ata = [[0.0; 2]; 2];
    let mut atb = [0.0; 2];
    let mut smin = Vec::new();
    for (q, qd, tw, _, _) in speed_samples(train, kin) {
        smin.push(crate::sim::firmware::min_singular_value(kin, &q));
        // The joint-6 speed that would hold the yaw (and the tilt) for the reference's own
        // tool velocity.
        let held = joint_speeds(&none, kin, &q, &[tw[0], tw[1], tw[2], 0.0, 0.0, 0.0], &big);
        let x = [held[5], held[0]];
        for r in 0..2 {
            for c in 0..2 {
                ata[r][c] += x[r] * x[c];
            }
            atb[r] += x[r] * qd[5];
        }
    }
    let det = ata[0][0] * ata[1][1] - ata[0][1] * ata[1][0];
    let yaw = if det.abs() > 1e-12 { ((atb[0] * ata[1][1] - atb[1] * ata[0][1]) / det, (ata[0][0] * atb[1] - ata[1][0] * atb[0]) / det) } else { (1.0, 0.0) };
    let fitted = FirmwareParams { yaw_hold: yaw.0, yaw_follow_j1: yaw.1, ..none };
    let samples = speed_samples(test, kin);
    let mut zero = Vec::new();
    let mut hand = Vec::new();
    let mut exact = Vec::new();
    let mut ident = Vec::new();
    for (q, qd, tw, jac, _) in &samples {
        zero.push(([0.0; 6], *qd));
        // Base-frame target with the orientation held.
        let target = [tw[0], tw[1], tw[2], 0.0, 0.0, 0.0];
        hand.push((dls(jac, &target, hand_set_damping), *qd));
        exact.push((dls(jac, &target, 0.0), *qd));
        ident.push((joint_speeds(&fitted, kin, q, &[tw[0], tw[1], tw[2], 0.0, 0.0, 0.0], &big), *qd));
    }
    smin.sort_by(f64::total_cmp);
    let singular_value_p1 = smin.get(smin.len() / 100).copied().unwrap_or(0.0);
    RedundancyFit { zero: score(&zero), hand_set_dls: score(&hand), exact_6x6: score(&exact), identified: score(&ident), yaw_rule: yaw, singular_value_p1 }
}

/// How the command is mapped in an open-loop run.
#[derive(Clone, Debug)]
pub enum Map {
    /// The identified firmware.
    Identified(FirmwareParams),
    /// The hand-set controller without its pose feedback: its filter (same form, its gains,
    /// dead time and lag), then DLS on the 6 × 6 Jacobian with the orientation held in the base
    /// frame, damping λ.
    HandSet(FirmwareParams, f64),
}

/// The joint reference integrated open loop over a whole cut from its first recorded
/// reference, at the recorded reference times.
pub fn open_loop(map: &Map, cut: &IdCut, kin: &Kinematics, velocity_limit: &[f64; 6]) -> Vec<[f64; 6]> {
    let p = match map {
        Map::Identified(p) | Map::HandSet(p, _) => p,
    };
    let g = grid(cut, p.loop_period_s);
    let mut fw = Firmware::new(p.clone(), cut.ref_q[0]);
    let mut filter = TwistFilter::new(p);
    let mut q = cut.ref_q[0];
    let mut out = Vec::with_capacity(cut.ref_t.len());
    let mut k = 0;
    for (i, u) in g.u.iter().enumerate() {
        let t = g.t0 + i as f64 * g.dt;
        while k < cut.ref_t.len() && cut.ref_t[k] <= t {
            out.push(q);
            k += 1;
        }
        if t < cut.ref_t[0] {
            // Before the first reference the arm is held: only the filter runs.
            match map {
                Map::Identified(_) => {
                    fw.step(kin, u, velocity_limit);
                    fw.q_ref = cut.ref_q[0];
                }
                Map::HandSet(..) => {
                    filter.step(u);
                }
            }
            continue;
        }
        q = match map {
            Map::Identified(_) => fw.step(kin, u, velocity_limit),
            Map::HandSet(_, lambda) => {
                let tw = filter.step(u);
                if tw.iter().any(|v| v.abs() > 1e-9) {
                    let (f, jac) = kin.tool_frame_and_jacobian(&q);
                    let w: [f64; 3] = std::array::from_fn(|a| (0..3).map(|b| f.rotation[a][b] * tw[3 + b]).sum());
                    let mut qd = dls(&jac, &[tw[0], tw[1], tw[2], w[0], w[1], w[2]], *lambda);
                    let worst = (0..6).map(|j| qd[j].abs() / velocity_limit[j]).fold(0.0, f64::max);
                    if worst > 1.0 {
                        qd.iter_mut().for_each(|v| *v /= worst);
                    }
                    std::array::from_fn(|j| q[j] + qd[j] * g.dt)
                } else {
                    q
                }
            }
        };
    }
    while out.len() < cut.ref_t.len() {
        out.push(q);
    }
    out
}

/// Open-loop errors per joint: pooled RMSE over all references of `cuts`, and each cut's RMSE.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenLoopError {
    /// Pooled RMSE per joint, rad.
    pub pooled_rmse_rad: [f64; 6],
    /// Median over cuts of the per-cut RMSE, rad.
    pub median_cut_rmse_rad: [f64; 6],
    /// `(cut, RMSE per joint)`.
    pub per_cut: Vec<(String, [f64; 6])>,
}

/// Open-loop error of `map` on `cuts`.
pub fn open_loop_error(map: &Map, cuts: &[&IdCut], model: &crate::robot::RobotModel) -> OpenLoopError {
    let vl = model.velocity_limit_rad_per_s;
    let per: Vec<(String, [f64; 6], usize)> = cuts
        .par_iter()
        .map_init(
            || Kinematics::new(model).expect("checked when the plan was loaded"),
            |kin, cut| {
                let q = open_loop(map, cut, kin, &vl);
                let mut s = [0.0; 6];
                for (a, b) in q.iter().zip(&cut.ref_q) {
                    for j in 0..6 {
                        s[j] += (a[j] - b[j]).powi(2);
                    }
                }
                (cut.name(), s, q.len())
            },
        )
        .collect();
    let n: usize = per.iter().map(|p| p.2).sum();
    let pooled = std::array::from_fn(|j| (per.iter().map(|p| p.1[j]).sum::<f64>() / n.max(1) as f64).sqrt());
    let per_cut: Vec<(String, [f64; 6])> = per.iter().map(|(c, s, n)| (c.clone(), s.map(|v| (v / (*n).max(1) as f64).sqrt()))).collect();
    let median = std::array::from_fn(|j| {
        let mut v: Vec<f64> = per_cut.iter().map(|p| p.1[j]).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            f64::NAN
        } else {
            v[v.len() / 2]
        }
    });
    OpenLoopError { pooled_rmse_rad: pooled, median_cut_rmse_rad: median, per_cut }
}

/// Stage summaries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FirmwareFit {
    /// The fitted map.
    pub params: FirmwareParams,
    /// The map after the one-step stages 1–3 (before the open-loop stage).
    pub one_step: FirmwareParams,
    /// Stage 1: one-step RMSE of the reference tool displacement per 0.1 s on held-out cuts,
    /// m, `(no motion, fitted)`, per axis.
    pub linear_step_rmse_m: ([f64; 3], [f64; 3]),
    /// Stage 2: one-step RMSE of the reference tilt per interval near angular commands,
    /// rad, `(no motion, fitted)`, about tool x and y.
    pub angular_step_rmse_rad: ([f64; 2], [f64; 2]),
    /// Stage 3.
    pub redundancy: RedundancyFit,
}

fn step_rmse(p: &FirmwareParams, data: &[Prepared]) -> ([f64; 3], [f64; 3], [f64; 2], [f64; 2]) {
    let (mut z, mut e, mut n) = ([0.0; 3], [0.0; 3], 0usize);
    let (mut za, mut ea, mut na) = ([0.0; 2], [0.0; 2], 0usize);
    for d in data {
        let c = d.grid.integral(p);
        for (k, _) in intervals(d.cut) {
            let (t0, t1) = (d.cut.ref_t[k], d.cut.ref_t[k + 1]);
            let (a, b) = (d.grid.at(&c, t0), d.grid.at(&c, t1));
            for ax in 0..3 {
                let real = d.cut.ref_p[k + 1][ax] - d.cut.ref_p[k][ax];
                z[ax] += real * real;
                e[ax] += (b[ax] - a[ax] - real).powi(2);
            }
            n += 1;
            if d.cut.angular_command_max(t0 - 0.5, t1) > 0.0 {
                let w = rotvec(&rel(&d.cut.ref_r[k], &d.cut.ref_r[k + 1]));
                for ax in 0..2 {
                    za[ax] += w[ax] * w[ax];
                    ea[ax] += (b[3 + ax] - a[3 + ax] - w[ax]).powi(2);
                }
                na += 1;
            }
        }
    }
    let r3 = |v: [f64; 3]| v.map(|x| (x / n.max(1) as f64).sqrt());
    let r2 = |v: [f64; 2]| v.map(|x| (x / na.max(1) as f64).sqrt());
    (r3(z), r3(e), r2(za), r2(ea))
}

/// Fits the firmware map on `train` and scores each stage on `test`. `progress` gets a message
/// per stage.
pub fn fit(train: &[&IdCut], test: &[&IdCut], model: &crate::robot::RobotModel, hand_set_damping: f64, max_iters: u64, progress: &dyn Fn(&str)) -> Result<FirmwareFit, super::IdentifyError> {
    let kin = Kinematics::new(model)?;
    let mut p = initial();
    let tr = prepare(train, p.loop_period_s);
    let te = prepare(test, p.loop_period_s);
    // Stage 1: dead time, lag, gains, linear dead band.
    progress("firmware 1/4: linear conditioning");
    let clamp1 = |x: &[f64]| FirmwareParams {
        dead_time_s: x[0].clamp(0.0, 0.3),
        lag_s: x[1].clamp(0.005, 0.5),
        gain_xy: x[2].clamp(0.1, 1.5),
        gain_z_down: x[3].clamp(0.0, 1.5),
        gain_z_up: x[4].clamp(0.0, 1.5),
        dead_band_linear_m_per_s: x[5].clamp(0.0, 0.03),
        ..p.clone()
    };
    let f1 = |x: &[f64]| linear_loss(&clamp1(x), &tr);
    let (x1, _) = nelder_mead(&f1, &[p.dead_time_s, p.lag_s, p.gain_xy, p.gain_z_down, p.gain_z_up, p.dead_band_linear_m_per_s], &[0.02, 0.03, 0.05, 0.1, 0.1, 0.003], max_iters)?;
    p = clamp1(&x1);
    // Stage 2: angular gain and dead band.
    progress("firmware 2/4: angular conditioning");
    let clamp2 = |x: &[f64]| FirmwareParams { gain_angular: x[0].clamp(0.0, 1.5), dead_band_angular_rad_per_s: x[1].clamp(0.0, 0.3), ..p.clone() };
    let f2 = |x: &[f64]| angular_loss(&clamp2(x), &tr);
    let (x2, _) = nelder_mead(&f2, &[p.gain_angular, p.dead_band_angular_rad_per_s], &[0.1, 0.03], max_iters)?;
    p = clamp2(&x2);
    let (z_lin, e_lin, z_ang, e_ang) = step_rmse(&p, &te);
    // Stage 3: redundancy and yaw rule.
    progress("firmware 3/4: redundancy");
    let redundancy = fit_redundancy(train, test, &kin, hand_set_damping);
    p.yaw_hold = redundancy.yaw_rule.0;
    p.yaw_follow_j1 = redundancy.yaw_rule.1;
    // Damping only where the firmware was never observed (below the 1st percentile of the
    // smallest singular value): it keeps the integration away from singular poses without
    // changing the identified behaviour where the data are. (Fitting the damping to the
    // open-loop error instead damps the wrist everywhere: it trades realistic wrist motion for
    // less drift on cuts whose upward moves the firmware stopped.)
    p.singular_threshold = redundancy.singular_value_p1;
    p.damping = redundancy.singular_value_p1;
    let one_step = p.clone();
    Ok(FirmwareFit { params: p, one_step, linear_step_rmse_m: (z_lin, e_lin), angular_step_rmse_rad: (z_ang, e_ang), redundancy })
}
