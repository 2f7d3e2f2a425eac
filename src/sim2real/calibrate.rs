//! `cutbench calibrate`: fit unobserved simulator parameters to the real data with a
//! derivative-free optimiser (argmin's Nelder–Mead). Calibrated so far: the LVL contact's
//! cutting-resistance scale and stall force, against the fixture F/T data — the objective is
//! the mean squared log ratio of the simulated to the real mean contact force per LVL specimen,
//! with the simulation driven by the real bags' recorded commands (see [`super::replay`]).
//! The result is written as a calibrated specimen file beside a `calibration.json` with the
//! before/after figures.

use super::bag::read_bag;
use super::replay::replay;
use crate::dataset::ft::ft_stats;
use crate::sim::dist::{Dist, Param};
use crate::sim::generate::Plan;
use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

struct Problem<'a> {
    f: &'a (dyn Fn(&[f64]) -> f64 + Sync),
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok((self.f)(p))
    }
}

/// Minimises `f` from `x0` with Nelder–Mead (initial simplex `x0` and `x0 + step_i e_i`),
/// at most `max_iters` iterations; returns the best point and value.
pub fn nelder_mead(f: &(dyn Fn(&[f64]) -> f64 + Sync), x0: &[f64], step: &[f64], max_iters: u64) -> Result<(Vec<f64>, f64), String> {
    let mut simplex = vec![x0.to_vec()];
    for (i, s) in step.iter().enumerate() {
        let mut x = x0.to_vec();
        x[i] += s;
        simplex.push(x);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-8).map_err(|e| e.to_string())?;
    let res = Executor::new(Problem { f }, solver).configure(|s| s.max_iters(max_iters)).run().map_err(|e| e.to_string())?;
    let state = res.state();
    let best = state.best_param.clone().ok_or("Nelder–Mead returned no parameter")?;
    Ok((best, state.best_cost))
}

/// The outcome of a calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Material calibrated.
    pub material: String,
    /// Bags replayed per evaluation.
    pub bags: Vec<String>,
    /// Real mean contact force per specimen (F/T), N.
    pub real_force_n: BTreeMap<u32, f64>,
    /// Simulated mean contact force per specimen before calibration, N.
    pub before_force_n: BTreeMap<u32, f64>,
    /// The same after calibration, N.
    pub after_force_n: BTreeMap<u32, f64>,
    /// Objective (mean squared log force ratio) before.
    pub before_loss: f64,
    /// Objective after.
    pub after_loss: f64,
    /// Fitted cutting resistance (centre), N·s/m².
    pub cutting_resistance_n_s_per_m2: f64,
    /// Fitted stall force (centre), N.
    pub stall_force_n: f64,
}

fn normal(mean: f64, rel_std: f64, min_rel: f64) -> Param {
    Param::Dist(Dist::Normal { mean, std: rel_std * mean, min: Some(min_rel * mean), max: None })
}

/// Calibrates the LVL contact on the real root and writes `OUT/lvl.toml` and
/// `OUT/calibration.json`. `reps` bags per specimen are replayed per evaluation.
pub fn calibrate_lvl(plan: &Plan, real: &Path, out: &Path, reps: usize, max_iters: u64) -> Result<Calibration, String> {
    let lvl = plan.catalogue.materials.iter().position(|m| m.material_label == 0).ok_or("no LVL specimen file (material_label 0)")?;
    let targets: BTreeMap<u32, f64> = ft_stats(real)
        .map_err(|e| e.to_string())?
        .into_iter()
        .filter(|(_, eps)| !eps.is_empty())
        .map(|(s, eps)| (s, eps.iter().map(|e| e.force_mean_n).sum::<f64>() / eps.len() as f64))
        .collect();
    let specimens = plan.catalogue.specimens();
    let mut bags: Vec<(u32, u32, PathBuf)> = Vec::new();
    for &spec in targets.keys() {
        for rep in 1..=reps as u32 {
            let p = real.join("robot_data").join(format!("cut_{spec}")).join(format!("cut_{spec}_{rep}.bag"));
            if p.is_file() && specimens.iter().any(|s| s.number == spec && s.material == lvl) {
                bags.push((spec, rep, p));
            }
        }
    }
    if bags.is_empty() {
        return Err(format!("{}: no LVL bags with F/T data to calibrate on", real.display()));
    }
    let loaded: Vec<(u32, u32, PathBuf, super::bag::Bag)> = bags.iter().map(|(s, r, p)| read_bag(p).map(|b| (*s, *r, p.clone(), b)).map_err(|e| e.to_string())).collect::<Result<_, _>>()?;
    let c0 = plan.catalogue.materials[lvl].contact.cutting_resistance_n_s_per_m2.center();
    let s0 = plan.catalogue.materials[lvl].contact.stall_force_n.center();
    let simulate = |theta: &[f64]| -> BTreeMap<u32, f64> {
        let mut p2 = Plan { scenario: plan.scenario.clone(), path: plan.path.clone(), catalogue: plan.catalogue.clone(), robot: plan.robot.clone(), specimens: plan.specimens.clone() };
        let c = &mut p2.catalogue.materials[lvl].contact;
        c.cutting_resistance_n_s_per_m2 = Param::Value(c0 * theta[0].exp());
        c.stall_force_n = Param::Value(theta[1].max(1.0));
        let forces: Vec<(u32, f64)> = loaded
            .par_iter()
            .filter_map(|(s, r, p, b)| {
                let spec = specimens.iter().find(|x| x.number == *s)?;
                let rep = replay(&p2, b, spec, *r, p)?;
                (rep.summary.engaged_force_mean_n > 0.0).then_some((*s, rep.summary.engaged_force_mean_n))
            })
            .collect();
        let mut per: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for (s, f) in forces {
            per.entry(s).or_default().push(f);
        }
        per.into_iter().map(|(s, v)| (s, v.iter().sum::<f64>() / v.len() as f64)).collect()
    };
    let loss_of = |sim: &BTreeMap<u32, f64>| -> f64 {
        targets.iter().map(|(s, t)| sim.get(s).map(|f| (f / t).ln().powi(2)).unwrap_or(4.0)).sum::<f64>() / targets.len() as f64
    };
    let objective = |theta: &[f64]| loss_of(&simulate(theta));
    let x0 = [0.0, s0];
    let before = simulate(&x0);
    let (best, after_loss) = nelder_mead(&objective, &x0, &[0.4, 6.0], max_iters)?;
    let after = simulate(&best);
    let fitted_c = c0 * best[0].exp();
    let fitted_s = best[1].max(1.0);
    let mut material = plan.catalogue.materials[lvl].clone();
    material.contact.cutting_resistance_n_s_per_m2 = normal(fitted_c, 0.3, 0.3);
    material.contact.stall_force_n = Param::Dist(Dist::Normal { mean: fitted_s, std: 3.0, min: Some(8.0), max: None });
    material.calibration = format!(
        "Calibrated by `cutbench calibrate` on {} LVL bags: cutting resistance and stall force fitted (Nelder-Mead) so that the replayed mean contact force per specimen matches the fixture F/T; mean squared log force ratio {:.3} -> {:.3}. Other values as in the uncalibrated file.",
        loaded.len(),
        loss_of(&before),
        after_loss
    );
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let toml = toml::to_string(&material).map_err(|e| e.to_string())?;
    crate::io::write_atomic(&out.join("lvl.toml"), toml.as_bytes()).map_err(|e| e.to_string())?;
    let cal = Calibration {
        material: material.name.clone(),
        bags: loaded.iter().map(|(s, r, _, _)| format!("cut_{s}_{r}")).collect(),
        real_force_n: targets.clone(),
        before_force_n: before.clone(),
        after_force_n: after,
        before_loss: loss_of(&before),
        after_loss,
        cutting_resistance_n_s_per_m2: fitted_c,
        stall_force_n: fitted_s,
    };
    crate::io::write_atomic(&out.join("calibration.json"), serde_json::to_string_pretty(&cal).expect("serialisable").as_bytes()).map_err(|e| e.to_string())?;
    Ok(cal)
}
