//! `cutbench calibrate`: fit the simulator's unobserved parameters to the real data with a
//! derivative-free optimiser (argmin's Nelder–Mead), through bags replayed with the operator's
//! recorded commands ([`super::replay`]):
//!
//! 1. **Controller** — the damping λ of the damped least-squares inverse, on the free-motion
//!    replay RMSE of positions, velocities and torques ([`free_motion_loss`]); skipped when the
//!    scenario uses the identified firmware (`cutbench identify`), which has no such parameter.
//! 2. **Sensor model** — the torque bias per joint: the scenario's centre plus the mean
//!    free-motion residual (recorded − simulated) over the replayed cuts; its spread is the
//!    cut-to-cut std ([`sensor`]).
//! 3. **Contact, per material** — the cutting-resistance scale (the removal law's slope, which
//!    sets the contact force at a given feed), one log-scale parameter per material searched
//!    within a factor 10, fitted on the F/T force for LVL and on the joint-torque signature for
//!    the solid woods ([`objective`]); adopted only when inside the range and ≥ 10 % better;
//!    its spread over specimens or bags is estimated from each unit's own optimum
//!    ([`optim::unit_spread`]). Kp and Kd are not fitted: the replay's force and torques do not
//!    identify them (the reference's spring-damper fit has R² ≤ 0.19; the ablation's probes
//!    agree), so they keep their wide ranges. The stall force is not fitted either: in a replay
//!    the recorded commands decide the retracts, so it only sets how far the arm presses; in
//!    generation it drives the operator's retracts.
//! 4. **Per stage** ([`STAGES`]: as given, controller + sensor, all) — the replay RMSE per joint
//!    (free motion, contact), and optionally the gap report (W1, classifier AUC) of a dataset
//!    generated with the stage's parameters against the real data.
//!
//! The operator model is not fitted here: its speeds and timings are observed directly in the
//! bags' commands and already are the centres of the scenario and specimen distributions
//! (`../shared/reference/real_cuts.md`).
//!
//! Output: calibrated material files `OUT/<material>.toml` (every material of the catalogue, so
//! `OUT` is a complete specimen folder) and `OUT/calibration/` with `calibration.json`,
//! `calibration.md`, `replay_torque.png` and `scenario.toml` (the scenario with the calibrated
//! sensor, pointing at `OUT`).

pub mod objective;
pub mod optim;
pub mod sensor;

pub use objective::{load_cases, loss, signature, units, BagCase, Objective};
pub use optim::{nelder_mead, unit_spread, OptimError};
pub use sensor::{fit_bias, free_residual, BiasFit};

use super::replay::Errors;
use crate::dataset::ft::ft_stats;
use crate::dataset::N_JOINTS;
use crate::sim::dist::{Dist, Param};
use crate::sim::generate::{generate_plan, GenerateArgs, Plan};
use crate::sim::scenario::Scenario;
use crate::sim::specimen::Catalogue;
use crate::sim2real::error::Sim2RealError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What to run.
pub struct CalibrateArgs<'a> {
    /// The scenario (and its catalogue) to calibrate.
    pub plan: &'a Plan,
    /// Real root (bags under `robot_data/`, F/T under `ft_data/`, CSVs under `data/`).
    pub real: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Bags per specimen replayed (0: all).
    pub reps: usize,
    /// Nelder–Mead iterations per material.
    pub max_iters: u64,
    /// Repetitions per specimen of the before/after gap datasets (0: no gap report).
    pub gap_repetitions: u32,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Progress bars.
    pub progress: bool,
}

/// One unit of a material's fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitFit {
    /// `cut_C` (F/T) or `cut_C_R` (torque signature).
    pub unit: String,
    /// Real value (N for F/T; N·m for the signature norm).
    pub target: f64,
    /// Simulated response before calibration.
    pub before: Option<f64>,
    /// After.
    pub after: Option<f64>,
}

/// One material's contact fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialFit {
    /// Material name.
    pub material: String,
    /// `ft_force` or `joint_torque_signature`.
    pub objective: String,
    /// Bags replayed per evaluation.
    pub bags: usize,
    /// Objective evaluations.
    pub evaluations: usize,
    /// Units.
    pub units: Vec<UnitFit>,
    /// Loss before.
    pub before_loss: f64,
    /// Loss after.
    pub after_loss: f64,
    /// Cutting-resistance centre before, N·s/m².
    pub cutting_resistance_before_n_s_per_m2: f64,
    /// Fitted centre, N·s/m².
    pub cutting_resistance_after_n_s_per_m2: f64,
    /// Relative spread of the per-unit optima (None: not estimable).
    pub relative_spread: Option<f64>,
    /// d ln(response) / d ln(resistance) at the optimum.
    pub sensitivity: Option<f64>,
    /// Replay torque RMSE of the material's bags, summed over joints and phases, before, N·m.
    pub torque_rmse_sum_before_nm: f64,
    /// The same at the best scale, N·m.
    pub torque_rmse_sum_after_nm: f64,
    /// Written into the material file: the optimum lies inside the search range (a factor
    /// [`RESISTANCE_BOUND`].exp() either way), lowers the loss by at least 10 % and does not
    /// raise the replay torque RMSE of the same bags.
    pub adopted: bool,
}

/// Half-width of the cutting-resistance search, in ln units (a factor 10 either way).
pub const RESISTANCE_BOUND: f64 = std::f64::consts::LN_10;

/// The controller fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerFit {
    /// DLS damping before.
    pub dls_damping_before: f64,
    /// Fitted.
    pub dls_damping_after: f64,
    /// Per channel (position rad, velocity rad/s, torque N·m), the sum over joints of the
    /// pooled free-motion replay RMSE before.
    pub free_rmse_sum_before: [f64; 3],
    /// After.
    pub free_rmse_sum_after: [f64; 3],
    /// The objective after ([`free_motion_loss`]; 1 before by construction).
    pub loss_after: f64,
    /// Objective evaluations (each replays every bag).
    pub evaluations: usize,
    /// Skipped: the scenario uses the identified firmware, which has no DLS damping.
    #[serde(default)]
    pub skipped: bool,
}

/// Per channel (position, velocity, torque), the sum over joints of the pooled free-motion
/// replay RMSE of `outcomes`.
pub fn free_rmse_sums(outcomes: &[Option<objective::Outcome>]) -> [f64; 3] {
    let r = pooled(outcomes).rmse();
    super::replay::CHANNELS.map(|ch| r.get(ch).and_then(|p| p.get("free")).map(|v| v.iter().sum::<f64>()).filter(|v: &f64| v.is_finite()).unwrap_or(f64::INFINITY))
}

/// The controller objective: the mean over the three channels of the free-motion RMSE sum
/// relative to `reference` (the uncalibrated replay), so that a damping that straightens the
/// positions but spoils velocities or torques is not preferred.
pub fn free_motion_loss(sums: &[f64; 3], reference: &[f64; 3]) -> f64 {
    sums.iter().zip(reference).map(|(s, r)| s / r.max(1e-12)).sum::<f64>() / 3.0
}

/// A gap report in brief.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GapSummary {
    /// Classifier two-sample AUC.
    pub classifier_auc: Option<f64>,
    /// Torque W1 per joint, free motion, N·m.
    pub w1_torque_free_nm: [f64; N_JOINTS],
    /// Torque W1 per joint, flagged rows, N·m.
    pub w1_torque_contact_nm: [f64; N_JOINTS],
    /// W1 of rows per cut.
    pub w1_episode_rows: f64,
    /// W1 of the flagged fraction per cut.
    pub w1_flag_fraction: f64,
}

impl From<&super::gap::Gap> for GapSummary {
    fn from(g: &super::gap::Gap) -> Self {
        let t = |ph: &str| g.w1.get("torque").and_then(|p| p.get(ph)).copied().unwrap_or([f64::NAN; N_JOINTS]);
        GapSummary { classifier_auc: g.classifier_auc, w1_torque_free_nm: t("free"), w1_torque_contact_nm: t("contact"), w1_episode_rows: g.w1_episode_rows, w1_flag_fraction: g.w1_flag_fraction }
    }
}

/// Everything `calibrate` measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Scenario calibrated.
    pub scenario: String,
    /// Bags replayed in the before/after passes.
    pub bags: usize,
    /// DLS damping fit.
    pub controller: ControllerFit,
    /// Torque bias fit.
    pub sensor: BiasFit,
    /// Contact fits.
    pub materials: Vec<MaterialFit>,
    /// Per stage ([`STAGES`]), the replay RMSE `[channel][phase][joint]`.
    pub replay: Vec<(String, BTreeMap<String, BTreeMap<String, [f64; N_JOINTS]>>)>,
    /// Per stage, the gap of a dataset generated with its parameters (empty without a gap run).
    pub gap: Vec<(String, GapSummary)>,
    /// Real against real (even vs odd repetitions).
    pub gap_floor: Option<GapSummary>,
}

/// The stages compared: the scenario as given, with the controller and sensor calibrated, and
/// with the adopted contact fits as well.
pub const STAGES: [&str; 3] = ["before", "controller+sensor", "after"];

fn plan_with(plan: &Plan, scenario: Scenario, catalogue: Catalogue) -> Plan {
    Plan { scenario, path: plan.path.clone(), catalogue, robot: plan.robot.clone(), specimens: plan.specimens.clone() }
}

fn pooled(outcomes: &[Option<objective::Outcome>]) -> Errors {
    let mut e = Errors::default();
    for o in outcomes.iter().flatten() {
        e.merge(&o.errors);
    }
    e
}

fn bar(show: bool, len: u64) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::with_draw_target(Some(len), crate::progress::target(show));
    pb.set_style(indicatif::ProgressStyle::with_template("calibrate [{bar:30}] {pos}/~{len} bag replays ({elapsed}) {msg}").unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()));
    pb
}

/// Runs the calibration and writes its files (all at the end, each atomically).
pub fn calibrate(args: &CalibrateArgs) -> Result<Calibration, Sim2RealError> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or_else(rayon::current_num_threads)).build()?;
    pool.install(|| run(args))
}

fn run(args: &CalibrateArgs) -> Result<Calibration, Sim2RealError> {
    let plan = args.plan;
    let specimens = plan.catalogue.specimens();
    let cases = load_cases(&args.real, &specimens, args.reps)?;
    let all: Vec<&BagCase> = cases.iter().collect();
    let ft_targets: BTreeMap<u32, f64> =
        ft_stats(&args.real)?.into_iter().filter(|(_, eps)| !eps.is_empty()).map(|(s, eps)| (s, eps.iter().map(|e| e.force_mean_n).sum::<f64>() / eps.len() as f64)).collect();
    let pb = bar(args.progress, (all.len() * (2 * args.max_iters as usize + 4) * 2) as u64);

    // 1. Controller: the DLS damping, on the free-motion joint position RMSE.
    pb.set_message("controller: DLS damping");
    let lambda0 = plan.scenario.controller.dls_damping;
    let ctrl_evals = std::sync::atomic::AtomicUsize::new(0);
    let with_lambda = |theta: f64| {
        let mut s = plan.scenario.clone();
        s.controller.dls_damping = lambda0 * theta.exp();
        s
    };
    let ctrl_replay = |theta: f64| {
        ctrl_evals.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        objective::replay_cases(&plan_with(plan, with_lambda(theta), plan.catalogue.clone()), &all, &specimens, &pb)
    };
    let before = ctrl_replay(0.0);
    let reference = free_rmse_sums(&before);
    // With the identified firmware (`cutbench identify`) the hand-set DLS damping is not used:
    // there is nothing to fit here.
    let (best, loss_after) = if plan.scenario.controller.identified.is_some() {
        (vec![0.0], 1.0)
    } else {
        nelder_mead(&|x: &[f64]| free_motion_loss(&free_rmse_sums(&ctrl_replay(x[0])), &reference), &[0.0], &[1.0], args.max_iters)?
    };
    let mut scenario = with_lambda(best[0]);

    // 2. Sensor bias from the free-motion residuals (with the calibrated controller).
    pb.set_message("sensor: torque bias");
    let tuned = objective::replay_cases(&plan_with(plan, scenario.clone(), plan.catalogue.clone()), &all, &specimens, &pb);
    let controller = ControllerFit {
        dls_damping_before: lambda0,
        dls_damping_after: lambda0 * best[0].exp(),
        free_rmse_sum_before: reference,
        free_rmse_sum_after: free_rmse_sums(&tuned),
        loss_after,
        evaluations: ctrl_evals.load(std::sync::atomic::Ordering::Relaxed),
        skipped: plan.scenario.controller.identified.is_some(),
    };
    let residuals: Vec<[f64; N_JOINTS]> = tuned.iter().flatten().filter_map(|o| o.free_residual).collect();
    let centre: [f64; N_JOINTS] = std::array::from_fn(|j| plan.scenario.sensor.torque_bias_nm[j].center());
    let bias = fit_bias(centre, &residuals).ok_or_else(|| Sim2RealError::data(&args.real, "no replayed cut has free-motion rows"))?;
    for j in 0..N_JOINTS {
        scenario.sensor.torque_bias_nm[j] = Param::Dist(Dist::Normal { mean: bias.after_nm[j], std: bias.residual_std_nm[j].max(1e-3), min: None, max: None });
    }

    // 3. Contact per material.
    let mut catalogue = plan.catalogue.clone();
    let mut fits = Vec::new();
    for (mi, material) in plan.catalogue.materials.iter().enumerate() {
        let mine: Vec<&BagCase> = cases.iter().filter(|c| specimens.iter().any(|s| s.number == c.specimen && s.material == mi)).collect();
        if mine.is_empty() {
            continue;
        }
        let obj = if mine.iter().any(|c| ft_targets.contains_key(&c.specimen)) { Objective::FtForce } else { Objective::TorqueSignature };
        let c0 = material.contact.cutting_resistance_n_s_per_m2.center();
        let evals = std::sync::atomic::AtomicUsize::new(0);
        let eval = |theta: f64| {
            evals.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let mut cat = catalogue.clone();
            cat.materials[mi].contact.cutting_resistance_n_s_per_m2 = Param::Value(c0 * theta.exp());
            let p = plan_with(plan, scenario.clone(), cat);
            let outcomes = objective::replay_cases(&p, &mine, &specimens, &pb);
            let torque = pooled(&outcomes).rmse().get("torque").map(|p| p.values().flat_map(|v| v.iter()).sum::<f64>()).unwrap_or(f64::INFINITY);
            (units(obj, &mine, &outcomes, &ft_targets), torque)
        };
        pb.set_message(format!("{}: {}", material.name, obj.name()));
        let (u_before, torque_before) = eval(0.0);
        if u_before.is_empty() {
            continue;
        }
        // The scale is searched within a factor 10 of the file's centre (a quadratic penalty
        // outside keeps the simplex inside).
        let f = |x: &[f64]| {
            let t = x[0].clamp(-RESISTANCE_BOUND, RESISTANCE_BOUND);
            loss(&eval(t).0) + (x[0] - t).powi(2)
        };
        let (best, _) = nelder_mead(&f, &[0.0], &[0.4], args.max_iters)?;
        let theta = best[0].clamp(-RESISTANCE_BOUND, RESISTANCE_BOUND);
        let (u_after, torque_after) = eval(theta);
        let after_loss = loss(&u_after);
        let before_loss = loss(&u_before);
        // Adopted only when identified (inside the bounds, at least 10 % better) and not at the
        // expense of the replay's joint torques on the same bags.
        let adopted = theta.abs() < RESISTANCE_BOUND - 1e-3 && after_loss <= 0.9 * before_loss && torque_after <= torque_before;
        let delta = 0.3;
        let u_step = eval(theta + delta).0;
        let targets: Vec<f64> = u_after.iter().map(|u| u.1).collect();
        let spread = unit_spread(&targets, &u_after.iter().map(|u| u.2).collect::<Vec<_>>(), &u_step.iter().map(|u| u.2).collect::<Vec<_>>(), delta);
        let c_best = c0 * theta.exp();
        let fit = MaterialFit {
            material: material.name.clone(),
            objective: obj.name().into(),
            bags: mine.len(),
            evaluations: evals.load(std::sync::atomic::Ordering::Relaxed),
            units: u_before.iter().zip(&u_after).map(|(b, a)| UnitFit { unit: b.0.clone(), target: b.1, before: b.2, after: a.2 }).collect(),
            before_loss,
            after_loss,
            cutting_resistance_before_n_s_per_m2: c0,
            cutting_resistance_after_n_s_per_m2: c_best,
            relative_spread: spread.map(|s| s.0),
            sensitivity: spread.map(|s| s.1),
            torque_rmse_sum_before_nm: torque_before,
            torque_rmse_sum_after_nm: torque_after,
            adopted,
        };
        let m = &mut catalogue.materials[mi];
        if adopted {
            let rel = spread.map(|s| s.0).unwrap_or_else(|| match &material.contact.cutting_resistance_n_s_per_m2 {
                Param::Dist(Dist::Normal { std, mean, .. }) if *mean > 0.0 => std / mean,
                _ => 0.3,
            });
            m.contact.cutting_resistance_n_s_per_m2 = Param::Dist(Dist::Normal { mean: c_best, std: rel.clamp(0.05, 1.0) * c_best, min: Some(0.3 * c_best), max: None });
        }
        m.calibration = format!(
            "{}\n`cutbench calibrate` on {} bags ({}): cutting_resistance_n_s_per_m2 centre {:.0}, best {:.0} (Nelder-Mead on a log scale within x/10), loss {:.3} -> {:.3}; {}.",
            material.calibration.trim_end(),
            mine.len(),
            obj.name(),
            c0,
            c_best,
            before_loss,
            after_loss,
            if adopted {
                format!(
                    "adopted, spread = the per-{} optima's relative std ({})",
                    if obj == Objective::FtForce { "specimen" } else { "bag" },
                    spread.map(|s| format!("{:.2}", s.0)).unwrap_or_else(|| "not estimable: kept the file's".into())
                )
            } else {
                "not adopted (at the search bound, < 10 % better, or worse replay torques): the file's value is kept".into()
            }
        );
        fits.push(fit);
    }
    let plan2 = plan_with(plan, scenario.clone(), catalogue.clone());

    // 4. Replay per stage.
    pb.set_message("after: replaying every bag");
    let plan1 = plan_with(plan, scenario.clone(), plan.catalogue.clone());
    let mid = objective::replay_cases(&plan1, &all, &specimens, &pb);
    let after = objective::replay_cases(&plan2, &all, &specimens, &pb);
    pb.finish_and_clear();
    let stage_plans = [plan, &plan1, &plan2];

    // 5. Gap per stage.
    let mut gap = Vec::new();
    let mut gap_floor = None;
    if args.gap_repetitions > 0 {
        let real = crate::dataset::load_root(&args.real)?;
        let (even, odd) = super::gap::halves(&real);
        gap_floor = Some(GapSummary::from(&super::gap::gap(&even, &odd, 0, 4000)?));
        for (label, p) in STAGES.iter().zip(stage_plans) {
            let mut s = p.scenario.clone();
            s.name = format!("{}-calibrate-{}", s.name, label.replace('+', "-"));
            s.repetitions = args.gap_repetitions;
            let derived = p.derive(s)?;
            // This run's own artefact: regenerated, never resumed from an earlier calibration.
            let root = args.out.join("calibration").join("data").join(label.replace('+', "-"));
            if root.exists() {
                std::fs::remove_dir_all(&root).map_err(crate::io::FileError::at(&root))?;
            }
            if args.progress {
                eprintln!("calibrate: generating the {label} dataset ({} episodes)", derived.episodes().len());
            }
            generate_plan(&derived, &GenerateArgs { scenario: p.path.clone(), out: root.clone(), seed: None, threads: args.threads, shard: None, progress: args.progress, force: false })?;
            let syn = crate::dataset::load_root(&root)?;
            gap.push((label.to_string(), GapSummary::from(&super::gap::gap(&real, &syn, 0, 4000)?)));
        }
    }
    let cal = Calibration {
        scenario: plan.scenario.name.clone(),
        bags: all.len(),
        controller,
        sensor: bias,
        materials: fits,
        replay: STAGES.iter().zip([&before, &mid, &after]).map(|(l, o)| (l.to_string(), pooled(o).rmse())).collect(),
        gap,
        gap_floor,
    };
    write(args, &cal, &plan2)?;
    Ok(cal)
}

fn write(args: &CalibrateArgs, cal: &Calibration, calibrated: &Plan) -> Result<(), Sim2RealError> {
    let out = &args.out;
    let dir = out.join("calibration");
    crate::io::create_dir_all(&dir)?;
    let put = |p: PathBuf, bytes: &[u8]| crate::io::write_file(&p, bytes);
    for (m, src) in calibrated.catalogue.materials.iter().zip(&calibrated.catalogue.paths) {
        let name = src.file_name().map(PathBuf::from).unwrap_or_else(|| PathBuf::from(format!("{}.toml", m.name.to_lowercase())));
        put(out.join(name), toml::to_string(m)?.as_bytes())?;
    }
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut s = calibrated.scenario.clone();
    s.name = format!("{}-calibrated", s.name);
    s.specimens_dir = abs(out);
    s.robot.urdf = abs(&Scenario::base_dir(&calibrated.path).join(&s.robot.urdf));
    let header = format!("# {} with the torque bias calibrated by `cutbench calibrate`; specimens from {}.\n", calibrated.scenario.name, s.specimens_dir.display());
    put(dir.join("scenario.toml"), (header + &toml::to_string(&s)?).as_bytes())?;
    put(dir.join("calibration.json"), serde_json::to_string_pretty(cal).expect("serialisable").as_bytes())?;
    put(dir.join("calibration.md"), markdown(cal).as_bytes())?;
    let groups: Vec<crate::plot::BarGroup> = (0..N_JOINTS)
        .map(|j| crate::plot::BarGroup {
            category: format!("j{}", j + 1),
            values: ["free", "contact"]
                .iter()
                .flat_map(|ph| [cal.replay.first(), cal.replay.last()].map(|r| r.and_then(|r| r.1.get("torque")).and_then(|p| p.get(*ph)).map(|v| v[j]).unwrap_or(f64::NAN)))
                .collect(),
        })
        .collect();
    let names = ["free: before", "free: after", "contact: before", "contact: after"].map(String::from);
    crate::plot::bar_chart(&dir.join("replay_torque.png"), "Replay torque RMSE per joint, before and after calibration", "RMSE (N·m)", &names, &groups)?;
    Ok(())
}

fn fmt6(v: &[f64; N_JOINTS]) -> String {
    v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(" / ")
}

/// The report as Markdown.
pub fn markdown(c: &Calibration) -> String {
    let k = &c.controller;
    let (kb, ka) = (&k.free_rmse_sum_before, &k.free_rmse_sum_after);
    let mut s = format!(
        "# Calibration of `{}` ({} bags replayed)\n\n## Controller: DLS damping\n\nObjective: the mean over position, velocity and torque of the free-motion replay RMSE (summed over joints) relative to the uncalibrated one; {} evaluations.\n\n| | before | after |\n|---|---|---|\n| dls_damping | {:.3} | {:.3} |\n| Σ_j position RMSE (rad) | {:.3} | {:.3} |\n| Σ_j velocity RMSE (rad/s) | {:.3} | {:.3} |\n| Σ_j torque RMSE (N·m) | {:.3} | {:.3} |\n| objective | 1 | {:.3} |\n\n## Sensor: torque bias per joint (N·m), j1 / … / j6\n\n| | value |\n|---|---|\n",
        c.scenario, c.bags, k.evaluations, k.dls_damping_before, k.dls_damping_after, kb[0], ka[0], kb[1], ka[1], kb[2], ka[2], k.loss_after
    );
    if k.skipped {
        s = s.replacen("\n\n## Sensor:", "\n\nSkipped: the scenario uses the identified firmware (`cutbench identify`), which has no DLS damping; the table is the replay as given.\n\n## Sensor:", 1);
    }
    let b = &c.sensor;
    let _ = writeln!(
        s,
        "| centre before | {} |\n| free-motion residual, mean over {} cuts | {} |\n| cut-to-cut std | {} |\n| centre after | {} |",
        fmt6(&b.before_nm),
        b.cuts,
        fmt6(&b.residual_mean_nm),
        fmt6(&b.residual_std_nm),
        fmt6(&b.after_nm)
    );
    s.push_str("\n## Contact: cutting resistance per material\n\nAdopted into the material file only when the optimum is inside the search range (×/÷10), lowers the loss by ≥ 10 % and does not raise the replay torque RMSE (Σ over joints and phases) of the same bags.\n\n| material | objective | bags | evaluations | centre before (N·s/m²) | best | adopted | relative spread | loss before | at best | torque RMSE Σ before (N·m) | at best |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &c.materials {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.0} | {:.0} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} |",
            m.material,
            m.objective,
            m.bags,
            m.evaluations,
            m.cutting_resistance_before_n_s_per_m2,
            m.cutting_resistance_after_n_s_per_m2,
            if m.adopted { "yes" } else { "no" },
            m.relative_spread.map(|v| format!("{v:.2}")).unwrap_or_else(|| "—".into()),
            m.before_loss,
            m.after_loss,
            m.torque_rmse_sum_before_nm,
            m.torque_rmse_sum_after_nm
        );
    }
    s.push_str("\n| material | unit | real | before | at best |\n|---|---|---|---|---|\n");
    let o = |v: Option<f64>| v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "—".into());
    for m in &c.materials {
        for u in &m.units {
            let _ = writeln!(s, "| {} | {} | {:.2} | {} | {} |", m.material, u.unit, u.target, o(u.before), o(u.after));
        }
    }
    let heads: Vec<&str> = c.replay.iter().map(|r| r.0.as_str()).collect();
    let _ = writeln!(s, "\n## Replay RMSE per stage, j1 / … / j6 (position rad, velocity rad/s, torque N·m)\n\n| channel | phase | {} |\n|---|---|{}", heads.join(" | "), "---|".repeat(heads.len()));
    for ch in super::replay::CHANNELS {
        for ph in super::replay::PHASES {
            let cells: Vec<String> = c.replay.iter().map(|r| r.1.get(ch).and_then(|p| p.get(ph)).map(fmt6).unwrap_or_else(|| "—".into())).collect();
            let _ = writeln!(s, "| {ch} | {ph} | {} |", cells.join(" | "));
        }
    }
    if !c.gap.is_empty() {
        let f = c.gap_floor.as_ref();
        let heads: Vec<&str> = c.gap.iter().map(|g| g.0.as_str()).collect();
        let _ = writeln!(s, "\n## Gap of data generated at each stage against the real data\n\n| statistic | {} | real vs real |\n|---|{}---|", heads.join(" | "), "---|".repeat(heads.len()));
        let row = |name: &str, v: &dyn Fn(&GapSummary) -> String| {
            let cells: Vec<String> = c.gap.iter().map(|g| v(&g.1)).collect();
            format!("| {name} | {} | {} |\n", cells.join(" | "), f.map(v).unwrap_or_default())
        };
        s.push_str(&row("classifier two-sample AUC", &|g| g.classifier_auc.map(|v| format!("{v:.3}")).unwrap_or_else(|| "—".into())));
        s.push_str(&row("torque W1, free (N·m)", &|g| fmt6(&g.w1_torque_free_nm)));
        s.push_str(&row("torque W1, contact (N·m)", &|g| fmt6(&g.w1_torque_contact_nm)));
        s.push_str(&row("W1 rows per cut", &|g| format!("{:.1}", g.w1_episode_rows)));
        s.push_str(&row("W1 flagged fraction", &|g| format!("{:.3}", g.w1_flag_fraction)));
    }
    s
}
