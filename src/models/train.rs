//! Training: Adam (candle's AdamW with weight decay 0), mini-batches of 128 shuffled by a
//! seeded generator each epoch, early stopping on the validation loss, and the best epoch's
//! weights restored at the end.

use super::Model;
use crate::seed;
use candle_core::{Device, Result, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarMap};
use indicatif::ProgressBar;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Optimisation settings (the paper's: Adam 5e-4, batch 128).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Upper bound on epochs. (default: 300)
    pub max_epochs: usize,
    /// Stop after this many epochs without a new best validation loss. (default: 20)
    pub patience: usize,
    /// Mini-batch size. (default: 128)
    pub batch_size: usize,
    /// Adam learning rate. (default: 5e-4)
    pub learning_rate: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self { max_epochs: 300, patience: 20, batch_size: 128, learning_rate: 5e-4 }
    }
}

/// What happened during training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs run.
    pub epochs_run: usize,
    /// Epoch (1-based) whose weights were kept.
    pub best_epoch: usize,
    /// Validation loss of the kept weights.
    pub best_val_loss: f64,
    /// Mean training loss per epoch.
    pub train_loss: Vec<f64>,
    /// Validation loss per epoch.
    pub val_loss: Vec<f64>,
    /// VQ-VAE codes restarted over the whole run.
    pub dead_codes_restarted: usize,
}

/// Normalised inputs and targets of one split, row-major.
#[derive(Clone, Copy, Debug)]
pub struct Data<'a> {
    /// Inputs, `n × input_dim`.
    pub x: &'a [f32],
    /// Targets, `n × 12`.
    pub y: &'a [f32],
    /// Input size.
    pub input_dim: usize,
    /// Target size.
    pub target_dim: usize,
}

impl Data<'_> {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.x.len().checked_div(self.input_dim).unwrap_or(0)
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn tensors(&self) -> Result<(Tensor, Tensor)> {
        let n = self.len();
        Ok((Tensor::from_slice(self.x, (n, self.input_dim), &Device::Cpu)?, Tensor::from_slice(self.y, (n, self.target_dim), &Device::Cpu)?))
    }
}

/// Mean deterministic loss over `data` (VAE at `z = μ`), in chunks.
pub fn evaluate_loss(model: &Model, data: Data) -> Result<f64> {
    let (x, y) = data.tensors()?;
    let n = data.len();
    let mut total = 0.0;
    for start in (0..n).step_by(4096) {
        let len = (n - start).min(4096);
        let l = model.loss(&x.narrow(0, start, len)?, &y.narrow(0, start, len)?, None)?;
        total += l.total.to_scalar::<f32>()? as f64 * len as f64;
    }
    Ok(total / n.max(1) as f64)
}

fn snapshot(varmap: &VarMap) -> Result<HashMap<String, Tensor>> {
    let data = varmap.data().lock().expect("varmap lock");
    data.iter().map(|(k, v)| Ok((k.clone(), v.as_tensor().copy()?))).collect()
}

fn restore(varmap: &VarMap, snap: &HashMap<String, Tensor>) -> Result<()> {
    let data = varmap.data().lock().expect("varmap lock");
    for (k, v) in data.iter() {
        if let Some(t) = snap.get(k) {
            v.set(t)?;
        }
    }
    Ok(())
}

/// Trains `model` on `train`, early-stopping on `val`; the best epoch's weights are restored.
///
/// `progress` advances by one per epoch (its length is set to `cfg.max_epochs`).
pub fn train(model: &Model, varmap: &VarMap, train: Data, val: Data, cfg: &TrainConfig, seed_value: u64, progress: &ProgressBar) -> Result<TrainReport> {
    if train.is_empty() || val.is_empty() {
        candle_core::bail!("training needs non-empty training and validation sets ({} / {} windows)", train.len(), val.len());
    }
    let params = ParamsAdamW { lr: cfg.learning_rate, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 };
    let mut opt = AdamW::new(model.trainable_vars(varmap), params)?;
    let (x, y) = train.tensors()?;
    let n = train.len();
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut shuffle_rng = seed::rng(seed_value, "train/shuffle");
    let mut noise_rng = seed::rng(seed_value, "train/noise");
    let mut code_rng = seed::rng(seed_value, "train/dead-codes");
    let mut report = TrainReport { epochs_run: 0, best_epoch: 0, best_val_loss: f64::INFINITY, train_loss: Vec::new(), val_loss: Vec::new(), dead_codes_restarted: 0 };
    let mut best = snapshot(varmap)?;
    progress.set_length(cfg.max_epochs as u64);
    for epoch in 1..=cfg.max_epochs {
        order.shuffle(&mut shuffle_rng);
        let mut sum = 0.0;
        let mut last_batch = None;
        for chunk in order.chunks(cfg.batch_size.max(1)) {
            let idx = Tensor::from_slice(chunk, chunk.len(), &Device::Cpu)?;
            let (xb, yb) = (x.index_select(&idx, 0)?, y.index_select(&idx, 0)?);
            let loss = model.loss(&xb, &yb, Some(&mut noise_rng))?;
            opt.backward_step(&loss.total)?;
            model.after_step()?;
            sum += loss.total.to_scalar::<f32>()? as f64 * chunk.len() as f64;
            last_batch = Some(xb);
        }
        if let Some(xb) = &last_batch {
            report.dead_codes_restarted += model.after_epoch(xb, &mut code_rng)?;
        }
        let train_loss = sum / n as f64;
        let val_loss = evaluate_loss(model, val)?;
        if !train_loss.is_finite() || !val_loss.is_finite() {
            candle_core::bail!("training diverged at epoch {epoch}: train loss {train_loss}, validation loss {val_loss}");
        }
        report.train_loss.push(train_loss);
        report.val_loss.push(val_loss);
        report.epochs_run = epoch;
        if val_loss < report.best_val_loss {
            report.best_val_loss = val_loss;
            report.best_epoch = epoch;
            best = snapshot(varmap)?;
        }
        progress.inc(1);
        progress.set_message(format!("epoch {epoch} val {val_loss:.4} best {:.4}@{}", report.best_val_loss, report.best_epoch));
        if epoch - report.best_epoch >= cfg.patience {
            break;
        }
    }
    restore(varmap, &best)?;
    Ok(report)
}
