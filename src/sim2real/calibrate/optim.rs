//! The optimiser (argmin's Nelder–Mead) and the per-unit spread of a one-parameter fit.

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;

/// The optimiser failed (argmin's message).
#[derive(Debug, thiserror::Error)]
#[error("Nelder–Mead: {0}")]
pub struct OptimError(pub String);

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
pub fn nelder_mead(f: &(dyn Fn(&[f64]) -> f64 + Sync), x0: &[f64], step: &[f64], max_iters: u64) -> Result<(Vec<f64>, f64), OptimError> {
    let mut simplex = vec![x0.to_vec()];
    for (i, s) in step.iter().enumerate() {
        let mut x = x0.to_vec();
        x[i] += s;
        simplex.push(x);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-8).map_err(|e| OptimError(e.to_string()))?;
    let res = Executor::new(Problem { f }, solver).configure(|s| s.max_iters(max_iters)).run().map_err(|e| OptimError(e.to_string()))?;
    let state = res.state();
    let best = state.best_param.clone().ok_or_else(|| OptimError("returned no parameter".into()))?;
    Ok((best, state.best_cost))
}

/// The spread of a one-parameter log-scale fit over its units (specimens or bags).
///
/// With a unit's response `R_u(θ)` and target `T_u`, and the pooled log-sensitivity
/// `α = mean_u [ln R_u(θ* + δ) − ln R_u(θ*)] / δ`, each unit's own optimum is
/// `θ_u = θ* + ln(T_u / R_u(θ*)) / α`; returned: the population std of the `θ_u` (the relative
/// spread of the fitted scale) and `α`. `None` when fewer than two units respond or the
/// response does not move with the parameter (`|α| < 0.05`).
pub fn unit_spread(targets: &[f64], at_best: &[Option<f64>], at_step: &[Option<f64>], delta: f64) -> Option<(f64, f64)> {
    let pairs: Vec<(f64, f64, f64)> = targets
        .iter()
        .zip(at_best.iter().zip(at_step))
        .filter_map(|(&t, (a, b))| match (a, b) {
            (Some(a), Some(b)) if *a > 0.0 && *b > 0.0 && t > 0.0 => Some((t, *a, *b)),
            _ => None,
        })
        .collect();
    if pairs.len() < 2 {
        return None;
    }
    let alpha = pairs.iter().map(|(_, a, b)| (b / a).ln() / delta).sum::<f64>() / pairs.len() as f64;
    if alpha.abs() < 0.05 {
        return None;
    }
    let theta: Vec<f64> = pairs.iter().map(|(t, a, _)| (t / a).ln() / alpha).collect();
    let m = theta.iter().sum::<f64>() / theta.len() as f64;
    Some(((theta.iter().map(|x| (x - m).powi(2)).sum::<f64>() / theta.len() as f64).sqrt(), alpha))
}
