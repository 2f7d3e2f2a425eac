//! The latent models of the paper and the LSTM baseline, in candle, with seeded
//! initialisation, training with early stopping, and safetensors checkpoints.
//!
//! Every model takes normalised windows `(batch, H·18)` and normalised prediction targets
//! `(batch, 12)` (see [`crate::dataset::normalize`]).

pub mod checkpoint;
pub mod heads;
pub mod init;
pub mod lstm;
mod lstm_layer;
pub mod mlp;
pub mod train;
pub mod vae;
pub mod vqvae;

use candle_core::{DType, Device, Result, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

pub use lstm::{Lstm, LstmConfig};
pub use vae::{Vae, VaeConfig};
pub use vqvae::{VqVae, VqVaeConfig};

/// Which decoder heads a latent model has (the paper's three setups).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Decoder {
    /// Reconstruct the input window (`H·18` outputs).
    Reconstruction,
    /// Predict the next positions and velocities (12 outputs).
    Prediction,
    /// Both heads, losses summed.
    Both,
}

impl Decoder {
    /// All setups, in report order.
    pub const ALL: [Decoder; 3] = [Decoder::Reconstruction, Decoder::Prediction, Decoder::Both];

    /// True when the model has a reconstruction head.
    pub fn reconstructs(self) -> bool {
        matches!(self, Decoder::Reconstruction | Decoder::Both)
    }

    /// True when the model has a prediction head.
    pub fn predicts(self) -> bool {
        matches!(self, Decoder::Prediction | Decoder::Both)
    }

    /// Name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Decoder::Reconstruction => "reconstruction",
            Decoder::Prediction => "prediction",
            Decoder::Both => "both",
        }
    }
}

/// A batch loss: the total to minimise and its named parts (for logging).
#[derive(Debug)]
pub struct Loss {
    /// Scalar total.
    pub total: Tensor,
    /// Named scalar parts (`reconstruction`, `prediction`, `kl`, `commitment`).
    pub parts: Vec<(&'static str, Tensor)>,
}

/// The configuration of any model; what a checkpoint stores to rebuild it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ModelSpec {
    /// A VAE.
    Vae(VaeConfig),
    /// A VQ-VAE.
    VqVae(VqVaeConfig),
    /// The LSTM baseline.
    Lstm(LstmConfig),
}

impl ModelSpec {
    /// Short label, e.g. `vae d=11 β=0.1 both`.
    pub fn label(&self) -> String {
        match self {
            ModelSpec::Vae(c) => format!("vae d={} beta={} {}", c.latent_dim, c.beta, c.decoder.name()),
            ModelSpec::VqVae(c) => format!("vqvae {}x{}{} {}", c.code_dim, c.n_codes, if c.codes_per_window > 1 { format!(" M={}", c.codes_per_window) } else { String::new() }, c.decoder.name()),
            ModelSpec::Lstm(c) => format!("lstm {}x{}", c.layers, c.hidden),
        }
    }
}

/// A built model.
#[derive(Debug)]
pub enum Model {
    /// A VAE.
    Vae(Vae),
    /// A VQ-VAE.
    VqVae(VqVae),
    /// The LSTM baseline.
    Lstm(Lstm),
}

/// Builds the model of `spec` with seeded weights; returns it with its variables.
pub fn build(spec: &ModelSpec, seed: u64) -> Result<(Model, VarMap)> {
    let varmap = VarMap::new();
    let model = build_in(spec, &varmap)?;
    init::seeded_init(&varmap, seed)?;
    if let Model::VqVae(m) = &model {
        m.reset_ema()?;
    }
    Ok((model, varmap))
}

/// Builds the model of `spec` on the variables of `varmap` (created if missing).
pub fn build_in(spec: &ModelSpec, varmap: &VarMap) -> Result<Model> {
    let vb = VarBuilder::from_varmap(varmap, DType::F32, &Device::Cpu);
    Ok(match spec {
        ModelSpec::Vae(c) => Model::Vae(Vae::new(c, vb)?),
        ModelSpec::VqVae(c) => Model::VqVae(VqVae::new(c, vb)?),
        ModelSpec::Lstm(c) => Model::Lstm(Lstm::new(c, vb)?),
    })
}

impl Model {
    /// Loss on a batch. With `rng` (training), the VAE samples its latent and the VQ-VAE
    /// records its assignment for the EMA update; without it the loss is deterministic.
    pub fn loss(&self, x: &Tensor, y: &Tensor, rng: Option<&mut StdRng>) -> Result<Loss> {
        match self {
            Model::Vae(m) => match rng {
                Some(rng) => {
                    let (b, d) = (x.dim(0)?, m.config().latent_dim);
                    let eps: Vec<f32> = (0..b * d).map(|_| StandardNormal.sample(rng)).collect();
                    let eps = Tensor::from_vec(eps, (b, d), x.device())?;
                    m.loss(x, y, Some(&eps))
                }
                None => m.loss(x, y, None),
            },
            Model::VqVae(m) => m.loss(x, y, rng.is_some()),
            Model::Lstm(m) => m.loss(x, y),
        }
    }

    /// Work after each optimiser step (the VQ-VAE's codebook EMA).
    pub fn after_step(&self) -> Result<()> {
        match self {
            Model::VqVae(m) => m.ema_update(),
            _ => Ok(()),
        }
    }

    /// Work after each epoch (the VQ-VAE's dead-code restarts); returns codes restarted.
    pub fn after_epoch(&self, last_batch: &Tensor, rng: &mut StdRng) -> Result<usize> {
        match self {
            Model::VqVae(m) => m.restart_dead_codes(last_batch, rng),
            _ => Ok(0),
        }
    }

    /// The latent used by the SVM (VAE: `μ`; VQ-VAE: quantised codes); `None` for the LSTM.
    pub fn latent(&self, x: &Tensor) -> Result<Option<Tensor>> {
        match self {
            Model::Vae(m) => Ok(Some(m.latent(x)?)),
            Model::VqVae(m) => Ok(Some(m.latent(x)?)),
            Model::Lstm(_) => Ok(None),
        }
    }

    /// Predicted normalised deltas, when the model has a prediction output.
    pub fn predict(&self, x: &Tensor) -> Result<Option<Tensor>> {
        match self {
            Model::Vae(m) => m.predict(x),
            Model::VqVae(m) => m.predict(x),
            Model::Lstm(m) => Ok(Some(m.predict(x)?)),
        }
    }

    /// Variables the optimiser trains (all but the VQ-VAE codebook, which follows its EMA).
    pub fn trainable_vars(&self, varmap: &VarMap) -> Vec<Var> {
        let data = varmap.data().lock().expect("varmap lock");
        let mut names: Vec<&String> = data.keys().filter(|n| n.as_str() != "codebook").collect();
        names.sort();
        names.into_iter().map(|n| data[n].clone()).collect()
    }
}

/// Applies `f` to `x` (`n × dim`, row-major) in chunks and concatenates the rows of the results.
pub fn map_rows(x: &[f32], dim: usize, mut f: impl FnMut(&Tensor) -> Result<Option<Tensor>>) -> Result<Option<(Vec<f32>, usize)>> {
    const CHUNK: usize = 4096;
    let n = x.len().checked_div(dim).unwrap_or(0);
    let mut out = Vec::new();
    let mut out_dim = 0;
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let t = Tensor::from_slice(&x[start * dim..end * dim], (end - start, dim), &Device::Cpu)?;
        match f(&t)? {
            Some(r) => {
                out_dim = r.dim(1)?;
                out.extend(r.flatten_all()?.to_vec1::<f32>()?);
            }
            None => return Ok(None),
        }
    }
    Ok(Some((out, out_dim)))
}
