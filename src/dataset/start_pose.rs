//! How the arm's start pose varies from cut to cut of one specimen. The operator places the
//! tool, not the joints: in the real cuts the wrist angles that leave the tool's orientation
//! unchanged move together (j4 against j5: correlation −0.94; j3 with j4 −0.79 and with j5
//! +0.81), so the tool axis of a start pose stays within 2–5° of its specimen's mean while the
//! joints spread by 0.05–0.20 rad. Drawn independently, the same joint spreads tilt the tool
//! 8–14° and the start position three times as far in x.
//!
//! Here: the within-specimen spread of any root's first joint states (each cut's deviation from
//! its specimen's mean, pooled), the statistic `start.joint_offset_rad` and
//! `start.joint_offset_correlation` of a scenario are fitted to, and a held-out check of a fit by
//! the Gaussian log-likelihood of other cuts' start poses (with and without the correlation).

use super::{Cut, N_JOINTS};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

type Mat6 = SMatrix<f64, N_JOINTS, N_JOINTS>;
type Vec6 = SVector<f64, N_JOINTS>;

/// The 90 % quantile of χ² with six degrees of freedom: a start pose whose squared Mahalanobis
/// distance is below it lies inside the fit's 90 % ellipsoid.
const CHI2_6_P90: f64 = 10.644_640_675_668_422;

/// Within-specimen spread of the first joint state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartSpread {
    /// Cuts used.
    pub cuts: usize,
    /// Specimens they belong to.
    pub specimens: usize,
    /// Each specimen's mean first joint state, rad.
    pub mean_by_specimen_rad: BTreeMap<u32, [f64; N_JOINTS]>,
    /// Pooled standard deviation of the deviations from the specimen means (divisor: cuts −
    /// specimens), rad.
    pub std_rad: [f64; N_JOINTS],
    /// Their correlation matrix.
    pub correlation: [[f64; N_JOINTS]; N_JOINTS],
}

/// Log-likelihood of held-out start poses under a fitted spread (their deviations from the fit's
/// specimen means).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StartHeldOut {
    /// Held-out cuts scored (those of specimens the fit has).
    pub cuts: usize,
    /// Mean log-density per cut, nats, under the fitted covariance.
    pub log_likelihood_correlated: f64,
    /// The same with the correlation dropped (independent joints, the same stds).
    pub log_likelihood_independent: f64,
    /// Share of the held-out cuts inside the fit's 90 % ellipsoid, with the correlation.
    pub inside_p90_correlated: f64,
    /// The same, independent joints.
    pub inside_p90_independent: f64,
}

fn first(c: &Cut) -> Option<Vec6> {
    c.position_rad.first().map(|q| Vec6::from_column_slice(q))
}

fn means(cuts: &[&Cut]) -> BTreeMap<u32, Vec6> {
    let mut sums: BTreeMap<u32, (Vec6, usize)> = BTreeMap::new();
    for c in cuts {
        if let Some(q) = first(c) {
            let e = sums.entry(c.specimen).or_insert((Vec6::zeros(), 0));
            e.0 += q;
            e.1 += 1;
        }
    }
    sums.into_iter().map(|(k, (s, n))| (k, s / n as f64)).collect()
}

/// The within-specimen spread of `cuts`' first joint states; `None` when fewer cuts than
/// specimens + 2 have a row (no spread to estimate).
pub fn start_spread(cuts: &[&Cut]) -> Option<StartSpread> {
    let mean = means(cuts);
    let deviations: Vec<Vec6> = cuts.iter().filter_map(|c| Some(first(c)? - mean.get(&c.specimen)?)).collect();
    if deviations.len() < mean.len() + 2 {
        return None;
    }
    let dof = (deviations.len() - mean.len()) as f64;
    let cov = deviations.iter().fold(Mat6::zeros(), |a, d| a + d * d.transpose()) / dof;
    let std: [f64; N_JOINTS] = std::array::from_fn(|i| cov[(i, i)].sqrt());
    let correlation = std::array::from_fn(|i| std::array::from_fn(|j| if std[i] > 0.0 && std[j] > 0.0 { cov[(i, j)] / (std[i] * std[j]) } else { f64::from(u8::from(i == j)) }));
    Some(StartSpread { cuts: deviations.len(), specimens: mean.len(), mean_by_specimen_rad: mean.into_iter().map(|(k, m)| (k, m.into())).collect(), std_rad: std, correlation })
}

impl StartSpread {
    /// Covariance, rad², with the correlation or without it.
    fn covariance(&self, correlated: bool) -> Mat6 {
        Mat6::from_fn(|i, j| if correlated || i == j { self.correlation[i][j] * self.std_rad[i] * self.std_rad[j] } else { 0.0 })
    }

    /// Scores `cuts` (not those the spread was fitted to) against it; `None` when none of them
    /// belongs to a fitted specimen or the covariance is singular.
    pub fn held_out(&self, cuts: &[&Cut]) -> Option<StartHeldOut> {
        let deviations: Vec<Vec6> = cuts.iter().filter_map(|c| Some(first(c)? - Vec6::from(*self.mean_by_specimen_rad.get(&c.specimen)?))).collect();
        if deviations.is_empty() {
            return None;
        }
        let score = |correlated: bool| -> Option<(f64, f64)> {
            let chol = self.covariance(correlated).cholesky()?;
            let log_det: f64 = 2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
            let (mut ll, mut inside) = (0.0, 0usize);
            for d in &deviations {
                let m2 = d.dot(&chol.solve(d));
                ll += -0.5 * (m2 + log_det + N_JOINTS as f64 * (2.0 * std::f64::consts::PI).ln());
                inside += usize::from(m2 <= CHI2_6_P90);
            }
            let n = deviations.len() as f64;
            Some((ll / n, inside as f64 / n))
        };
        let (llc, inc) = score(true)?;
        let (lli, ini) = score(false)?;
        Some(StartHeldOut { cuts: deviations.len(), log_likelihood_correlated: llc, log_likelihood_independent: lli, inside_p90_correlated: inc, inside_p90_independent: ini })
    }
}
