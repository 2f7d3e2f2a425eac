//! Zero-mean, unit-std normalisation, fitted on training windows only and saved with a model.
//!
//! Inputs are normalised per channel (18 channels: position, velocity, torque of six joints),
//! with one mean and std per channel shared by all `H` steps of a window, so that the same
//! statistics serve the MLP models (flattened windows) and the LSTM (sequences). Prediction
//! targets are the per-step change of the next positions and velocities (`next − last`),
//! normalised per output; a prediction in physical units is `last + delta·std + mean`.

use super::windows::{Windows, CHANNELS, TARGET_DIM};
use serde::{Deserialize, Serialize};

/// Smallest std used; channels that are constant in training get std 1.
const MIN_STD: f64 = 1e-12;

/// Per-channel input statistics and per-output target statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Mean of each of the 18 input channels (physical units).
    pub input_mean: Vec<f64>,
    /// Std of each input channel.
    pub input_std: Vec<f64>,
    /// Mean of each of the 12 target deltas (rad, rad/s).
    pub target_mean: Vec<f64>,
    /// Std of each target delta.
    pub target_std: Vec<f64>,
    /// Number of training windows the statistics come from.
    pub n_fit: usize,
}

fn mean_std(sum: &[f64], sum_sq: &[f64], n: f64) -> (Vec<f64>, Vec<f64>) {
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let std = sum_sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| {
            let var = (q / n - m * m).max(0.0);
            let s = var.sqrt();
            if s > MIN_STD {
                s
            } else {
                1.0
            }
        })
        .collect();
    (mean, std)
}

impl Normalizer {
    /// Fits the statistics on `train` (never on validation or test windows).
    ///
    /// Returns `None` when `train` is empty.
    pub fn fit(train: &Windows) -> Option<Normalizer> {
        if train.is_empty() {
            return None;
        }
        // Two passes (mean, then centred squares) for accuracy on large offsets such as
        // joint positions near 5 rad.
        let rows = train.x.len() / CHANNELS;
        let mut sum = [0.0; CHANNELS];
        for row in train.x.chunks_exact(CHANNELS) {
            for (s, v) in sum.iter_mut().zip(row) {
                *s += v;
            }
        }
        let input_mean: Vec<f64> = sum.iter().map(|s| s / rows as f64).collect();
        let mut sq = vec![0.0; CHANNELS];
        for row in train.x.chunks_exact(CHANNELS) {
            for ((q, v), m) in sq.iter_mut().zip(row).zip(&input_mean) {
                *q += (v - m) * (v - m);
            }
        }
        let (_, input_std) = mean_std(&[0.0; CHANNELS], &sq, rows as f64);
        let deltas = target_deltas(train);
        let n = train.len() as f64;
        let mut tsum = vec![0.0; TARGET_DIM];
        let mut tsq = vec![0.0; TARGET_DIM];
        for row in deltas.chunks_exact(TARGET_DIM) {
            for k in 0..TARGET_DIM {
                tsum[k] += row[k];
                tsq[k] += row[k] * row[k];
            }
        }
        let (target_mean, target_std) = mean_std(&tsum, &tsq, n);
        Some(Normalizer { input_mean, input_std, target_mean, target_std, n_fit: train.len() })
    }

    /// Normalised inputs as f32, same layout as [`Windows::x`].
    pub fn inputs(&self, w: &Windows) -> Vec<f32> {
        w.x.chunks_exact(CHANNELS).flat_map(|row| row.iter().enumerate().map(|(c, v)| ((v - self.input_mean[c]) / self.input_std[c]) as f32).collect::<Vec<_>>()).collect()
    }

    /// Normalised inputs as f64 (for the SVM baseline on raw windows).
    pub fn inputs_f64(&self, w: &Windows) -> Vec<f64> {
        w.x.chunks_exact(CHANNELS).flat_map(|row| row.iter().enumerate().map(|(c, v)| (v - self.input_mean[c]) / self.input_std[c]).collect::<Vec<_>>()).collect()
    }

    /// Normalised target deltas as f32, `len × 12`.
    pub fn targets(&self, w: &Windows) -> Vec<f32> {
        target_deltas(w).chunks_exact(TARGET_DIM).flat_map(|row| (0..TARGET_DIM).map(|k| ((row[k] - self.target_mean[k]) / self.target_std[k]) as f32).collect::<Vec<_>>()).collect()
    }

    /// Turns normalised predicted deltas back into next positions and velocities (physical units).
    pub fn predictions_to_physical(&self, w: &Windows, delta_norm: &[f32]) -> Vec<f64> {
        delta_norm
            .chunks_exact(TARGET_DIM)
            .zip(w.last.chunks_exact(TARGET_DIM))
            .flat_map(|(d, last)| (0..TARGET_DIM).map(|k| last[k] + d[k] as f64 * self.target_std[k] + self.target_mean[k]).collect::<Vec<_>>())
            .collect()
    }
}

/// `next − last` for every window, `len × 12`.
pub fn target_deltas(w: &Windows) -> Vec<f64> {
    w.next.iter().zip(&w.last).map(|(n, l)| n - l).collect()
}
