//! Vector-quantised VAE over joint-state windows (the paper's VQ-VAE, "Dim × Num" = `D × K`).
//!
//! Encoder: MLP `input_dim → 40 → 40 → M·D`. Its output is split into `M` vectors of size `D`
//! (`codes_per_window`; the paper's literal model is `M = 1`), each replaced by its nearest of
//! the `K` codebook vectors. Gradients pass the quantiser with the straight-through estimator
//! `z = z_e + sg(z_q − z_e)`. Loss: decoder MSE(s) plus `commitment · ‖z_e − sg(z_q)‖²`
//! (mean). The codebook is not trained by the optimiser but by exponential moving averages of
//! the encoder outputs assigned to each code (van den Oord et al. 2017, appendix; the plain
//! codebook-loss version was seen to diverge on this data), with Laplace smoothing.
//!
//! Dead codes: after every epoch, codes that no window used during that epoch are restarted
//! at a randomly chosen (seeded) encoder output of the last batch, so the whole codebook stays
//! in use. [`VqVae::restart_dead_codes`] reports how many were restarted.
//!
//! Shapes: input `(batch, input_dim)`, latent (the quantised codes) `(batch, M·D)`.

use super::heads::Heads;
use super::mlp::Mlp;
use super::{Decoder, Loss};
use candle_core::{Result, Tensor, Var, D};
use candle_nn::{Module, VarBuilder};
use rand::rngs::StdRng;
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

/// VQ-VAE hyper-parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VqVaeConfig {
    /// Input size `H·18`.
    pub input_dim: usize,
    /// Code dimension `D`. (default: 6)
    pub code_dim: usize,
    /// Codebook size `K`. (default: 8)
    pub n_codes: usize,
    /// Codes per window `M`; the paper's literal VQ-VAE is 1. (default: 1)
    pub codes_per_window: usize,
    /// Hidden layer sizes. (default: [40, 40])
    pub hidden: Vec<usize>,
    /// Commitment loss weight. (default: 0.25)
    pub commitment: f64,
    /// EMA decay of the codebook updates. (default: 0.99)
    pub ema_decay: f64,
    /// Which decoder heads to train. (default: both)
    pub decoder: Decoder,
    /// Prediction output size. (default: 12)
    pub target_dim: usize,
}

impl Default for VqVaeConfig {
    fn default() -> Self {
        Self { input_dim: 90, code_dim: 6, n_codes: 8, codes_per_window: 1, hidden: vec![40, 40], commitment: 0.25, ema_decay: 0.99, decoder: Decoder::Both, target_dim: 12 }
    }
}

impl VqVaeConfig {
    /// Latent size `M·D`.
    pub fn latent_dim(&self) -> usize {
        self.code_dim * self.codes_per_window
    }
}

/// Moving-average state of the codebook and the last training batch's assignment.
#[derive(Debug, Default)]
struct EmaState {
    cluster_size: Vec<f32>,
    embed_sum: Vec<f32>,
    usage: Vec<u64>,
    /// Encoder outputs `(b·M) × D` and their codes, from the last training forward pass.
    last: Option<(Vec<f32>, Vec<u32>)>,
}

/// The VQ-VAE.
#[derive(Debug)]
pub struct VqVae {
    encoder: Mlp,
    codebook: Var,
    heads: Heads,
    ema: Mutex<EmaState>,
    cfg: VqVaeConfig,
}

impl VqVae {
    /// Builds the model; weights under `encoder`, `codebook`, `reconstruction`, `prediction`.
    /// The codebook variable is returned by [`VqVae::codebook_var`] so that the caller keeps it
    /// out of the optimiser.
    pub fn new(cfg: &VqVaeConfig, vb: VarBuilder) -> Result<Self> {
        let latent = cfg.latent_dim();
        let encoder = Mlp::new(cfg.input_dim, &cfg.hidden, latent, vb.pp("encoder"))?;
        let cb = vb.get_with_hints((cfg.n_codes, cfg.code_dim), "codebook", candle_nn::Init::Const(0.0))?;
        let codebook = Var::from_tensor(&cb)?;
        let heads = Heads::new(cfg.decoder, latent, &cfg.hidden, cfg.input_dim, cfg.target_dim, vb)?;
        Ok(Self { encoder, codebook, heads, ema: Mutex::new(EmaState::default()), cfg: cfg.clone() })
    }

    /// The configuration.
    pub fn config(&self) -> &VqVaeConfig {
        &self.cfg
    }

    /// The codebook tensor `(K, D)`.
    pub fn codebook(&self) -> &Tensor {
        self.codebook.as_tensor()
    }

    /// Starts EMA tracking from the current codebook (call after initialisation or loading).
    pub fn reset_ema(&self) -> Result<()> {
        let k = self.cfg.n_codes;
        let mut ema = self.ema.lock().expect("ema lock");
        ema.cluster_size = vec![1.0; k];
        ema.embed_sum = self.codebook.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        ema.usage = vec![0; k];
        ema.last = None;
        Ok(())
    }

    /// Encoder output `(batch·M, D)`.
    fn encode_flat(&self, x: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        self.encoder.forward(x)?.reshape((b * self.cfg.codes_per_window, self.cfg.code_dim))
    }

    /// Nearest code index of each row of `ze` `(n, D)`.
    fn nearest(&self, ze: &Tensor) -> Result<Tensor> {
        let e = self.codebook.as_tensor();
        let d = (ze.sqr()?.sum_keepdim(1)?.broadcast_sub(&ze.matmul(&e.t()?)?.affine(2.0, 0.0)?)?).broadcast_add(&e.sqr()?.sum(1)?.unsqueeze(0)?)?;
        d.argmin(D::Minus1)
    }

    /// Code indices `(batch, M)`.
    pub fn codes(&self, x: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        self.nearest(&self.encode_flat(x)?)?.reshape((b, self.cfg.codes_per_window))
    }

    /// The quantised latent `(batch, M·D)`, used by the SVM.
    pub fn latent(&self, x: &Tensor) -> Result<Tensor> {
        let b = x.dim(0)?;
        let ze = self.encode_flat(x)?;
        let idx = self.nearest(&ze)?;
        self.codebook.as_tensor().index_select(&idx, 0)?.reshape((b, self.cfg.latent_dim()))
    }

    /// Predicted normalised deltas, if the model has a prediction head.
    pub fn predict(&self, x: &Tensor) -> Result<Option<Tensor>> {
        self.heads.predict(&self.latent(x)?)
    }

    /// Reconstruction, if the model has a reconstruction head.
    pub fn reconstruct(&self, x: &Tensor) -> Result<Option<Tensor>> {
        self.heads.reconstruct(&self.latent(x)?)
    }

    /// Loss on a batch; with `train`, remembers the assignment for [`VqVae::ema_update`].
    pub fn loss(&self, x: &Tensor, y: &Tensor, train: bool) -> Result<Loss> {
        let b = x.dim(0)?;
        let ze = self.encode_flat(x)?;
        let idx = self.nearest(&ze)?;
        let zq = self.codebook.as_tensor().index_select(&idx, 0)?;
        let z = (&ze + (&zq - &ze)?.detach())?.reshape((b, self.cfg.latent_dim()))?;
        let (mut total, mut parts) = self.heads.losses(&z, x, y)?;
        let commit = candle_nn::loss::mse(&ze, &zq.detach())?;
        total = (total + commit.affine(self.cfg.commitment, 0.0)?)?;
        parts.push(("commitment", commit));
        if train {
            let ze_host = ze.detach().flatten_all()?.to_vec1::<f32>()?;
            let idx_host = idx.to_vec1::<u32>()?;
            self.ema.lock().expect("ema lock").last = Some((ze_host, idx_host));
        }
        Ok(Loss { total, parts })
    }

    /// Moves the codes towards the mean of the encoder outputs assigned to them in the last
    /// training batch (exponential moving average with Laplace smoothing).
    pub fn ema_update(&self) -> Result<()> {
        let (k, dim) = (self.cfg.n_codes, self.cfg.code_dim);
        let decay = self.cfg.ema_decay as f32;
        let mut ema = self.ema.lock().expect("ema lock");
        let Some((ze, idx)) = ema.last.take() else { return Ok(()) };
        let mut counts = vec![0f32; k];
        let mut sums = vec![0f32; k * dim];
        for (row, &c) in ze.chunks_exact(dim).zip(&idx) {
            let c = c as usize;
            counts[c] += 1.0;
            ema.usage[c] += 1;
            for (s, v) in sums[c * dim..(c + 1) * dim].iter_mut().zip(row) {
                *s += v;
            }
        }
        for c in 0..k {
            ema.cluster_size[c] = decay * ema.cluster_size[c] + (1.0 - decay) * counts[c];
            for j in 0..dim {
                ema.embed_sum[c * dim + j] = decay * ema.embed_sum[c * dim + j] + (1.0 - decay) * sums[c * dim + j];
            }
        }
        let n: f32 = ema.cluster_size.iter().sum();
        let eps = 1e-5f32;
        let mut codebook = vec![0f32; k * dim];
        for c in 0..k {
            let size = (ema.cluster_size[c] + eps) / (n + k as f32 * eps) * n;
            for j in 0..dim {
                codebook[c * dim + j] = ema.embed_sum[c * dim + j] / size;
            }
        }
        drop(ema);
        self.codebook.set(&Tensor::from_vec(codebook, (k, dim), self.codebook.device())?)
    }

    /// Restarts the codes unused since the last call at random encoder outputs of `x`
    /// (normally the last training batch); returns how many were restarted.
    pub fn restart_dead_codes(&self, x: &Tensor, rng: &mut StdRng) -> Result<usize> {
        let (k, dim) = (self.cfg.n_codes, self.cfg.code_dim);
        let ze = self.encode_flat(x)?.flatten_all()?.to_vec1::<f32>()?;
        let rows = ze.len() / dim;
        let mut codebook = self.codebook.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        let mut ema = self.ema.lock().expect("ema lock");
        let mut restarted = 0;
        for c in 0..k {
            if ema.usage[c] == 0 && rows > 0 {
                let r = rng.random_range(0..rows);
                codebook[c * dim..(c + 1) * dim].copy_from_slice(&ze[r * dim..(r + 1) * dim]);
                ema.cluster_size[c] = 1.0;
                ema.embed_sum[c * dim..(c + 1) * dim].copy_from_slice(&ze[r * dim..(r + 1) * dim]);
                restarted += 1;
            }
        }
        ema.usage.iter_mut().for_each(|u| *u = 0);
        drop(ema);
        if restarted > 0 {
            self.codebook.set(&Tensor::from_vec(codebook, (k, dim), self.codebook.device())?)?;
        }
        Ok(restarted)
    }

    /// Number of distinct codes used on `x` (codebook usage), and the perplexity of their use.
    pub fn usage(&self, x: &Tensor) -> Result<(usize, f64)> {
        let idx = self.nearest(&self.encode_flat(x)?)?.to_vec1::<u32>()?;
        let mut counts = vec![0usize; self.cfg.n_codes];
        for &i in &idx {
            counts[i as usize] += 1;
        }
        let n = idx.len().max(1) as f64;
        let entropy: f64 = counts
            .iter()
            .filter(|&&c| c > 0)
            .map(|&c| {
                let p = c as f64 / n;
                -p * p.ln()
            })
            .sum();
        Ok((counts.iter().filter(|&&c| c > 0).count(), entropy.exp()))
    }
}
