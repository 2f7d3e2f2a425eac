//! Principal component analysis for the 2-D latent-space plots (the paper's Figs. 3c and 4c):
//! centre the rows, take the covariance matrix and its symmetric eigendecomposition
//! (nalgebra), project onto the leading components.

use nalgebra::{DMatrix, SymmetricEigen};

/// The leading `k` principal components of row-major `n × dim` data.
#[derive(Clone, Debug)]
pub struct Pca {
    /// Column means.
    pub mean: Vec<f64>,
    /// Components, `k` rows of `dim`, by decreasing variance.
    pub components: Vec<Vec<f64>>,
    /// Variance explained by each component.
    pub explained_variance: Vec<f64>,
}

impl Pca {
    /// Fits `k` components (fewer if `dim < k`). Returns `None` for empty input.
    pub fn fit(x: &[f64], dim: usize, k: usize) -> Option<Pca> {
        if dim == 0 || x.len() < dim {
            return None;
        }
        let n = x.len() / dim;
        let mut mean = vec![0.0; dim];
        for row in x.chunks_exact(dim) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += v / n as f64;
            }
        }
        let mut cov = DMatrix::<f64>::zeros(dim, dim);
        for row in x.chunks_exact(dim) {
            for i in 0..dim {
                let a = row[i] - mean[i];
                for j in i..dim {
                    cov[(i, j)] += a * (row[j] - mean[j]);
                }
            }
        }
        for i in 0..dim {
            for j in i..dim {
                let v = cov[(i, j)] / (n.max(2) - 1) as f64;
                cov[(i, j)] = v;
                cov[(j, i)] = v;
            }
        }
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
        let k = k.min(dim);
        let components = order[..k]
            .iter()
            .map(|&c| {
                let mut v: Vec<f64> = eig.eigenvectors.column(c).iter().copied().collect();
                // Fix the sign so the output is reproducible: largest |entry| positive.
                let big = v.iter().copied().fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m });
                if big < 0.0 {
                    v.iter_mut().for_each(|e| *e = -*e);
                }
                v
            })
            .collect();
        let explained_variance = order[..k].iter().map(|&c| eig.eigenvalues[c].max(0.0)).collect();
        Some(Pca { mean, components, explained_variance })
    }

    /// Projects row-major `n × dim` data onto the components: `n × k`.
    pub fn transform(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let dim = self.mean.len();
        x.chunks_exact(dim).map(|row| self.components.iter().map(|c| c.iter().zip(row).zip(&self.mean).map(|((w, v), m)| w * (v - m)).sum()).collect()).collect()
    }
}
