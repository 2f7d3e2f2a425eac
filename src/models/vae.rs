//! Variational autoencoder over joint-state windows (the paper's VAE).
//!
//! Encoder: MLP `input_dim → 40 → 40`, ReLU, then two linear heads giving the mean `μ` and
//! log-variance `log σ²` of a Gaussian latent of size `latent_dim`. Decoders, chosen by
//! [`Decoder`]: reconstruction `latent → 40 → 40 → input_dim`, prediction
//! `latent → 40 → 40 → 12` (next positions and velocities, as normalised deltas), or both.
//!
//! Loss per batch: mean squared error of each decoder head (mean over batch and outputs,
//! summed over heads) plus `β · KL`, with `KL = mean over batch of Σ_j ½(μ² + σ² − log σ² − 1)`.
//! Training draws `z = μ + σ·ε` with `ε` supplied by the caller from a seeded generator;
//! evaluation and the SVM use `μ`.
//!
//! Shapes: input `(batch, input_dim)`, latent `(batch, latent_dim)`.

use super::heads::Heads;
use super::mlp::Mlp;
use super::{Decoder, Loss};
use candle_core::{Result, Tensor, D};
use candle_nn::{linear, Linear, Module, VarBuilder};
use serde::{Deserialize, Serialize};

/// VAE hyper-parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeConfig {
    /// Input size `H·18`.
    pub input_dim: usize,
    /// Latent size `d`. (default: 11)
    pub latent_dim: usize,
    /// Hidden layer sizes of encoder and decoders. (default: [40, 40])
    pub hidden: Vec<usize>,
    /// KL weight β. (default: 0.1)
    pub beta: f64,
    /// Which decoder heads to train. (default: both)
    pub decoder: Decoder,
    /// Prediction output size. (default: 12)
    pub target_dim: usize,
}

impl Default for VaeConfig {
    fn default() -> Self {
        Self { input_dim: 90, latent_dim: 11, hidden: vec![40, 40], beta: 0.1, decoder: Decoder::Both, target_dim: 12 }
    }
}

/// The VAE.
#[derive(Clone, Debug)]
pub struct Vae {
    encoder: Mlp,
    mu: Linear,
    logvar: Linear,
    heads: Heads,
    cfg: VaeConfig,
}

impl Vae {
    /// Builds the VAE; weights under `encoder`, `mu`, `logvar`, `reconstruction`, `prediction`.
    pub fn new(cfg: &VaeConfig, vb: VarBuilder) -> Result<Self> {
        let last = *cfg.hidden.last().unwrap_or(&cfg.input_dim);
        let enc_hidden = &cfg.hidden[..cfg.hidden.len().saturating_sub(1)];
        let encoder = Mlp::new(cfg.input_dim, enc_hidden, last, vb.pp("encoder"))?;
        let mu = linear(last, cfg.latent_dim, vb.pp("mu"))?;
        let logvar = linear(last, cfg.latent_dim, vb.pp("logvar"))?;
        let heads = Heads::new(cfg.decoder, cfg.latent_dim, &cfg.hidden, cfg.input_dim, cfg.target_dim, vb)?;
        Ok(Self { encoder, mu, logvar, heads, cfg: cfg.clone() })
    }

    /// The configuration.
    pub fn config(&self) -> &VaeConfig {
        &self.cfg
    }

    /// `(μ, log σ²)`, each `(batch, latent_dim)`.
    pub fn encode(&self, x: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = self.encoder.forward(x)?.relu()?;
        Ok((self.mu.forward(&h)?, self.logvar.forward(&h)?))
    }

    /// The latent mean, used by the SVM.
    pub fn latent(&self, x: &Tensor) -> Result<Tensor> {
        Ok(self.encode(x)?.0)
    }

    /// Predicted normalised deltas from the latent mean, if the model has a prediction head.
    pub fn predict(&self, x: &Tensor) -> Result<Option<Tensor>> {
        self.heads.predict(&self.latent(x)?)
    }

    /// Reconstruction from the latent mean, if the model has a reconstruction head.
    pub fn reconstruct(&self, x: &Tensor) -> Result<Option<Tensor>> {
        self.heads.reconstruct(&self.latent(x)?)
    }

    /// Loss on a batch. `eps` (same shape as the latent) samples `z = μ + σ·ε`; `None` uses `z = μ`.
    pub fn loss(&self, x: &Tensor, y: &Tensor, eps: Option<&Tensor>) -> Result<Loss> {
        let (mu, logvar) = self.encode(x)?;
        let z = match eps {
            Some(e) => (&mu + (logvar.affine(0.5, 0.0)?.exp()? * e)?)?,
            None => mu.clone(),
        };
        let (mut total, mut parts) = self.heads.losses(&z, x, y)?;
        // KL(q(z|x) || N(0, I)) summed over latent dims, mean over batch.
        let kl = ((mu.sqr()? + logvar.exp()? - &logvar)?.affine(0.5, -0.5)?.sum(D::Minus1)?).mean_all()?;
        total = (total + kl.affine(self.cfg.beta, 0.0)?)?;
        parts.push(("kl", kl));
        Ok(Loss { total, parts })
    }
}
