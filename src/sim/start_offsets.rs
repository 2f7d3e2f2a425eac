//! The random offsets of the start joint angles, independent or correlated.
//!
//! The real start poses of one specimen spread by 0.05–0.20 rad per joint, but not
//! independently: the operator places the tool, so the wrist angles move together and the tool
//! axis stays within a few degrees (`crate::dataset::start_pose`). With
//! `start.joint_offset_correlation` the six normal offsets are drawn jointly: `z` six standard
//! normals, `x = L z` with `L L^T` the correlation (Cholesky), offset `i = mean_i + std_i x_i`.

use super::dist::{Dist, Param};
use nalgebra::{SMatrix, SVector};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Largest asymmetry accepted in a correlation matrix (its entries are written to 2–3 digits).
const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// The problem with a correlation for these offsets, as (field, what was expected); `None` when
/// it is usable.
pub fn correlation_problem(offsets: Option<&[Param; 6]>, correlation: &[[f64; 6]; 6]) -> Option<(String, String)> {
    let field = "start.joint_offset_correlation";
    let Some(offsets) = offsets else {
        return Some((field.into(), "a correlation needs start.joint_offset_rad (six normal offsets)".into()));
    };
    for (i, p) in offsets.iter().enumerate() {
        if !matches!(p, Param::Dist(Dist::Normal { min: None, max: None, .. })) {
            return Some((format!("start.joint_offset_rad[{i}]"), "with start.joint_offset_correlation every offset must be an untruncated normal (dist = \"normal\", no min or max)".into()));
        }
    }
    for i in 0..6 {
        for j in 0..6 {
            let (v, w) = (correlation[i][j], correlation[j][i]);
            let at = format!("{field}[{i}][{j}]");
            if !v.is_finite() || !(-1.0..=1.0).contains(&v) {
                return Some((at, format!("{v}: expected a finite correlation in [-1, 1]")));
            }
            if i == j && v != 1.0 {
                return Some((at, format!("{v}: expected 1 on the diagonal")));
            }
            if (v - w).abs() > SYMMETRY_TOLERANCE {
                return Some((at, format!("{v} but [{j}][{i}] is {w}: expected a symmetric matrix")));
            }
        }
    }
    if cholesky(correlation).is_none() {
        return Some((field.into(), "not positive definite: expected the correlation matrix of six joints (fitted by `cutbench compare`, \"Start pose\")".into()));
    }
    None
}

fn cholesky(c: &[[f64; 6]; 6]) -> Option<SMatrix<f64, 6, 6>> {
    SMatrix::<f64, 6, 6>::from_fn(|i, j| c[i][j]).cholesky().map(|ch| ch.l())
}

/// Draws the six offsets, rad: each from its own distribution when `correlation` is `None`
/// (in joint order, one draw each), jointly normal otherwise; the centres when `randomise` is
/// false. The caller has checked [`correlation_problem`].
pub fn sample<R: Rng + ?Sized>(offsets: &[Param; 6], correlation: Option<&[[f64; 6]; 6]>, randomise: bool, rng: &mut R) -> [f64; 6] {
    if !randomise {
        return offsets.each_ref().map(Param::center);
    }
    let Some(l) = correlation.and_then(cholesky) else {
        return offsets.each_ref().map(|p| p.sample(rng));
    };
    let z = SVector::<f64, 6>::from_fn(|_, _| StandardNormal.sample(rng));
    let x = l * z;
    std::array::from_fn(|i| match &offsets[i] {
        Param::Dist(Dist::Normal { mean, std, .. }) => mean + std * x[i],
        p => p.center(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn normal(std: f64) -> Param {
        Param::Dist(Dist::Normal { mean: 0.0, std, min: None, max: None })
    }

    fn identity() -> [[f64; 6]; 6] {
        std::array::from_fn(|i| std::array::from_fn(|j| f64::from(u8::from(i == j))))
    }

    #[test]
    fn correlated_offsets_have_the_given_stds_and_correlation() {
        let offsets = [normal(0.05), normal(0.07), normal(0.1), normal(0.08), normal(0.12), normal(0.2)];
        let mut c = identity();
        // j3 against j4, j4 against j5, so j3 with j5 (as in the real start poses).
        (c[3][4], c[4][3], c[2][3], c[3][2], c[2][4], c[4][2]) = (-0.9, -0.9, -0.6, -0.6, 0.5, 0.5);
        assert_eq!(correlation_problem(Some(&offsets), &c), None);
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let draws: Vec<[f64; 6]> = (0..20_000).map(|_| sample(&offsets, Some(&c), true, &mut rng)).collect();
        let n = draws.len() as f64;
        let std = |i: usize| (draws.iter().map(|d| d[i] * d[i]).sum::<f64>() / n).sqrt();
        let corr = |i: usize, j: usize| draws.iter().map(|d| d[i] * d[j]).sum::<f64>() / n / (std(i) * std(j));
        for (i, s) in [0.05, 0.07, 0.1, 0.08, 0.12, 0.2].into_iter().enumerate() {
            assert!((std(i) / s - 1.0).abs() < 0.03, "joint {i}: std {} vs {s}", std(i));
        }
        assert!((corr(3, 4) + 0.9).abs() < 0.02, "j4/j5 {}", corr(3, 4));
        assert!((corr(2, 3) + 0.6).abs() < 0.03, "j3/j4 {}", corr(2, 3));
        assert!(corr(0, 5).abs() < 0.03, "j1/j6 {}", corr(0, 5));
        // Not randomised: the means, and no draw.
        assert_eq!(sample(&offsets, Some(&c), false, &mut rng), [0.0; 6]);
    }

    #[test]
    fn unusable_correlations_are_refused_with_the_entry() {
        let offsets = [normal(0.1), normal(0.1), normal(0.1), normal(0.1), normal(0.1), normal(0.1)];
        let eye = identity();
        let mut asym = eye;
        asym[1][2] = 0.3;
        assert_eq!(correlation_problem(Some(&offsets), &asym).unwrap().0, "start.joint_offset_correlation[1][2]");
        let mut diag = eye;
        diag[4][4] = 0.9;
        assert!(correlation_problem(Some(&offsets), &diag).unwrap().1.contains("diagonal"));
        let mut indefinite = eye;
        (indefinite[0][1], indefinite[1][0], indefinite[0][2], indefinite[2][0], indefinite[1][2], indefinite[2][1]) = (0.9, 0.9, 0.9, 0.9, -0.9, -0.9);
        assert!(correlation_problem(Some(&offsets), &indefinite).unwrap().1.contains("positive definite"));
        let mut truncated = offsets.clone();
        truncated[3] = Param::Dist(Dist::Normal { mean: 0.0, std: 0.1, min: Some(-0.2), max: None });
        assert_eq!(correlation_problem(Some(&truncated), &eye).unwrap().0, "start.joint_offset_rad[3]");
        assert!(correlation_problem(None, &eye).is_some());
    }
}
